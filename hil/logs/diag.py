"""Diagnostic and calibration traffic in a log: UDS on ISO-TP and XCP on CAN FD (``hil inspect``).

The frames of the database's diagnostic messages (:attr:`hil.bus.dbc.MessageLayout.is_diagnostic`:
``PayloadProtocol`` ``UDS`` or ``XCP``) carry no signals; :class:`DiagDecoder` reads them per
identifier, one direction each, and keeps counts only (memory grows with the kinds of messages
seen, not with the log):

* **ISO-TP** (ISO 15765-2:2016, CAN FD, normal addressing): single frames (``SF_DL`` in the low
  nibble up to a CAN_DL of 8; above it the escape, byte 0 zero and ``SF_DL`` in byte 1), first
  frames (12-bit ``FF_DL``, or 0 and the 32-bit escape in bytes 2..5), consecutive frames (SN
  1..15, 0, ...; each as long as the first frame, the last one shorter) and flow controls (CTS,
  WAIT, OVFLW) are put back together into messages. A reception ends in an ISO-TP error: a
  CF with the wrong SN (``N_WRONG_SN``), a single or first frame before the last CF (a missing
  CF: ``N_UNEXP_PDU``), more than ``N_Cr`` between CFs (``N_TIMEOUT_CR``), a CF of the wrong
  length; a CF with no reception and a message still open at the end of the log are errors too.
* **UDS** (ISO 14229-1): each complete message is named: a request by its service and
  sub-function (the suppress-positive-response bit said), DID or routine; a positive response
  likewise; a negative response by its service and NRC. The names are udsoncan's own tables
  (``BaseService.from_request_id``, the services' sub-function classes,
  ``ResponseCode.get_name``, ``DataIdentifier.name_from_id``), the ECU's identifiers are
  ``firmware_py.dids``'s constants.
* **XCP** (ASAM MCD-1 XCP 1.5 on CAN FD): on the command identifier, each command by name; on the
  response identifier RES (the command it answers), ERR with its error code's name, EV with the
  event's, SERV, and the DAQ DTOs counted per ODT PID (0x00..0xFB).

A frame that no rule reads (empty, not a CAN FD length, an unknown PCI type, a bad ``SF_DL`` or
``FF_DL``, a flow control too short or of an unknown flow status, an XCP packet of an unknown
command) is a *bad frame*, counted by what is wrong with it; it never raises.
:func:`frame_problem` is the same check on one frame alone, for the run's verdict.

The XCP names are written out here, not imported from pyxcp: importing ``pyxcp.types`` runs
``pyxcp/__init__.py``, which installs rich's pretty printer and traceback handler in the process
(``sys.displayhook``, ``sys.excepthook``) and imports the whole master and its transports (about
2 s); ``tests/test_inspect_diag.py`` checks these tables against pyxcp's ``Command``, ``XcpError``
and ``Event``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

from firmware_py import isotp as tp
from hil.bus.load import PAYLOAD_UDS, PAYLOAD_XCP
from hil.logs.frame import LogFrame

#: The database's ``PayloadProtocol`` values this module reads (:mod:`hil.bus.load`).
PROTOCOL_UDS = PAYLOAD_UDS
PROTOCOL_XCP = PAYLOAD_XCP
#: The bytes of a message kept while it is received: the ISO-TP endpoint's buffer, more than any
#: name needs; a longer message (the 32-bit FF_DL escape) is counted to its end, not kept.
KEPT_BYTES = tp.ISOTP_BUF_SIZE
NS_PER_MS = 1_000_000
#: N_Cr, the longest wait for the next consecutive frame (ISO 15765-2's 1000 ms, the endpoint's).
N_CR_MS = tp.IsotpConfig().n_cr_ms
SF_CLASSIC_MAX_DL = 8  # up to this CAN_DL a single frame's SF_DL is the low nibble of byte 0
FF_ESCAPE_HEADER = 6  # PCI, 0x00, then the 32-bit FF_DL
FF_HEADER = 2
FC_MIN_BYTES = 3
UDS_NEGATIVE_RESPONSE = 0x7F
UDS_RESPONSE_OFFSET = 0x40
UDS_SUPPRESS_POS_RSP = 0x80
UDS_SUBFUNCTION_MASK = 0x7F
# XCP packet identifiers of the slave's packets (ASAM XCP part 2): below them, DAQ DTOs
XCP_PID_RES = 0xFF
XCP_PID_ERR = 0xFE
XCP_PID_EV = 0xFD
XCP_PID_SERV = 0xFC
XCP_DTO_PID_MAX = 0xFB
XCP_LEVEL_1_COMMAND = 0xC0
XCP_LEVEL_1_DBG = 0xFC
FLOW_STATUS_NAMES = {tp.ISOTP_FS_CTS: "CTS", tp.ISOTP_FS_WAIT: "WAIT", tp.ISOTP_FS_OVFLW: "OVFLW"}

XCP_COMMANDS = {
    0xFF: "CONNECT",
    0xFE: "DISCONNECT",
    0xFD: "GET_STATUS",
    0xFC: "SYNCH",
    0xFB: "GET_COMM_MODE_INFO",
    0xFA: "GET_ID",
    0xF9: "SET_REQUEST",
    0xF8: "GET_SEED",
    0xF7: "UNLOCK",
    0xF6: "SET_MTA",
    0xF5: "UPLOAD",
    0xF4: "SHORT_UPLOAD",
    0xF3: "BUILD_CHECKSUM",
    0xF2: "TRANSPORT_LAYER_CMD",
    0xF1: "USER_CMD",
    0xF0: "DOWNLOAD",
    0xEF: "DOWNLOAD_NEXT",
    0xEE: "DOWNLOAD_MAX",
    0xED: "SHORT_DOWNLOAD",
    0xEC: "MODIFY_BITS",
    0xEB: "SET_CAL_PAGE",
    0xEA: "GET_CAL_PAGE",
    0xE9: "GET_PAG_PROCESSOR_INFO",
    0xE8: "GET_SEGMENT_INFO",
    0xE7: "GET_PAGE_INFO",
    0xE6: "SET_SEGMENT_MODE",
    0xE5: "GET_SEGMENT_MODE",
    0xE4: "COPY_CAL_PAGE",
    0xE3: "CLEAR_DAQ_LIST",
    0xE2: "SET_DAQ_PTR",
    0xE1: "WRITE_DAQ",
    0xE0: "SET_DAQ_LIST_MODE",
    0xDF: "GET_DAQ_LIST_MODE",
    0xDE: "START_STOP_DAQ_LIST",
    0xDD: "START_STOP_SYNCH",
    0xDC: "GET_DAQ_CLOCK",
    0xDB: "READ_DAQ",
    0xDA: "GET_DAQ_PROCESSOR_INFO",
    0xD9: "GET_DAQ_RESOLUTION_INFO",
    0xD8: "GET_DAQ_LIST_INFO",
    0xD7: "GET_DAQ_EVENT_INFO",
    0xD6: "FREE_DAQ",
    0xD5: "ALLOC_DAQ",
    0xD4: "ALLOC_ODT",
    0xD3: "ALLOC_ODT_ENTRY",
    0xD2: "PROGRAM_START",
    0xD1: "PROGRAM_CLEAR",
    0xD0: "PROGRAM",
    0xCF: "PROGRAM_RESET",
    0xCE: "GET_PGM_PROCESSOR_INFO",
    0xCD: "GET_SECTOR_INFO",
    0xCC: "PROGRAM_PREPARE",
    0xCB: "PROGRAM_FORMAT",
    0xCA: "PROGRAM_NEXT",
    0xC9: "PROGRAM_MAX",
    0xC8: "PROGRAM_VERIFY",
    0xC7: "WRITE_DAQ_MULTIPLE",
    0xC6: "TIME_CORRELATION_PROPERTIES",
    0xC5: "DTO_CTR_PROPERTIES",
}
XCP_LEVEL_1_COMMANDS = {
    0x00: "GET_VERSION",
    0x01: "SET_DAQ_PACKED_MODE",
    0x02: "GET_DAQ_PACKED_MODE",
}
XCP_DBG_COMMANDS = {
    0x00: "DBG_ATTACH",
    0x01: "DBG_GET_VENDOR_INFO",
    0x02: "DBG_GET_MODE_INFO",
    0x03: "DBG_GET_JTAG_ID",
    0x04: "DBG_HALT_AFTER_RESET",
    0x05: "DBG_GET_HWIO_INFO",
    0x06: "DBG_SET_HWIO_EVENT",
    0x07: "DBG_HWIO_CONTROL",
    0x08: "DBG_EXCLUSIVE_TARGET_ACCESS",
    0x09: "DBG_SEQUENCE_MULTIPLE",
    0x0A: "DBG_LLT",
    0x0B: "DBG_READ_MODIFY_WRITE",
    0x0C: "DBG_WRITE",
    0x0D: "DBG_WRITE_NEXT",
    0x0E: "DBG_WRITE_CAN1",
    0x0F: "DBG_WRITE_CAN2",
    0x10: "DBG_WRITE_CAN_NEXT",
    0x11: "DBG_READ",
    0x12: "DBG_READ_CAN1",
    0x13: "DBG_READ_CAN2",
    0x14: "DBG_GET_TRI_DESC_TBL",
    0x15: "DBG_LLBT",
}
XCP_ERRORS = {
    0x00: "ERR_CMD_SYNCH",
    0x10: "ERR_CMD_BUSY",
    0x11: "ERR_DAQ_ACTIVE",
    0x12: "ERR_PGM_ACTIVE",
    0x20: "ERR_CMD_UNKNOWN",
    0x21: "ERR_CMD_SYNTAX",
    0x22: "ERR_OUT_OF_RANGE",
    0x23: "ERR_WRITE_PROTECTED",
    0x24: "ERR_ACCESS_DENIED",
    0x25: "ERR_ACCESS_LOCKED",
    0x26: "ERR_PAGE_NOT_VALID",
    0x27: "ERR_MODE_NOT_VALID",
    0x28: "ERR_SEGMENT_NOT_VALID",
    0x29: "ERR_SEQUENCE",
    0x2A: "ERR_DAQ_CONFIG",
    0x30: "ERR_MEMORY_OVERFLOW",
    0x31: "ERR_GENERIC",
    0x32: "ERR_VERIFY",
    0x33: "ERR_RESOURCE_TEMPORARY_NOT_ACCESSIBLE",
}
XCP_EVENTS = {
    0x00: "EV_RESUME_MODE",
    0x01: "EV_CLEAR_DAQ",
    0x02: "EV_STORE_DAQ",
    0x03: "EV_STORE_CAL",
    0x05: "EV_CMD_PENDING",
    0x06: "EV_DAQ_OVERLOAD",
    0x07: "EV_SESSION_TERMINATED",
    0x08: "EV_TIME_SYNC",
    0x09: "EV_STIM_TIMEOUT",
    0x0A: "EV_SLEEP",
    0x0B: "EV_WAKE_UP",
    0x0C: "EV_ECU_STATE_CHANGE",
    0xFE: "EV_USER",
    0xFF: "EV_TRANSPORT",
}


def _count(counter: dict[str, int], key: str, n: int = 1) -> None:
    counter[key] = counter.get(key, 0) + n


@dataclass
class DiagStats:
    """What one diagnostic identifier (one direction) carried; every dict counts by name."""

    name: str
    frame_id: int
    protocol: str
    is_extended: bool = False
    frames: int = 0
    #: Frames no rule reads, by what is wrong with them (module doc).
    bad_frames: dict[str, int] = field(default_factory=dict)
    # ISO-TP
    single_frames: int = 0
    first_frames: int = 0
    consecutive_frames: int = 0
    flow_controls: dict[str, int] = field(default_factory=dict)  # by flow status
    isotp_errors: dict[str, int] = field(default_factory=dict)
    # UDS: every complete message by its name, and the summary counts
    uds: dict[str, int] = field(default_factory=dict)
    requests: int = 0
    positive: int = 0
    negative: dict[str, int] = field(default_factory=dict)  # by NRC name
    unknown: int = 0  # complete messages of no UDS service
    # XCP
    commands: dict[str, int] = field(default_factory=dict)
    responses: dict[str, int] = field(default_factory=dict)  # RES, by the command answered
    xcp_errors: dict[str, int] = field(default_factory=dict)
    events: dict[str, int] = field(default_factory=dict)
    service_requests: int = 0
    dto: dict[int, int] = field(default_factory=dict)  # DAQ DTOs by ODT PID

    @property
    def id_text(self) -> str:
        return f"0x{self.frame_id:08X}" if self.is_extended else f"0x{self.frame_id:03X}"

    @property
    def messages(self) -> int:
        """Complete UDS messages, or XCP packets read."""
        if self.protocol == PROTOCOL_UDS:
            return sum(self.uds.values())
        return (
            sum(self.commands.values())
            + sum(self.responses.values())
            + sum(self.xcp_errors.values())
            + sum(self.events.values())
            + self.service_requests
            + sum(self.dto.values())
        )

    @property
    def negatives(self) -> int:
        return sum(self.negative.values())


# --- UDS names: udsoncan's tables --------------------------------------------------------------


@functools.cache
def _udsoncan():
    """udsoncan's service base, response codes and identifier names (imported when first used)."""
    from udsoncan.BaseService import BaseService, BaseSubfunction
    from udsoncan.common.dids import DataIdentifier
    from udsoncan.common.Routine import Routine
    from udsoncan.ResponseCode import ResponseCode

    return BaseService, BaseSubfunction, DataIdentifier, Routine, ResponseCode


@functools.cache
def _ecu_did_names() -> dict[int, str]:
    """The ECU's own identifiers by number: ``firmware_py.dids``'s ``DID_*`` constants."""
    from firmware_py import dids

    return {
        value: name
        for name, value in vars(dids).items()
        if name.startswith("DID_") and isinstance(value, int)
    }


def did_name(did: int) -> str:
    """``0xF190 DID_VIN``: the ECU's name of an identifier, else udsoncan's."""
    name = _ecu_did_names().get(did)
    if name is None:
        name = _udsoncan()[2].name_from_id(did)
    return f"0x{did:04X}" + (f" {name}" if name else "")


def nrc_name(code: int) -> str:
    """The name of a negative response code, udsoncan's ``ResponseCode.get_name`` (e.g. ``InvalidKey``)."""
    return f"{_udsoncan()[4].get_name(code)} (0x{code:02X})"


@functools.cache
def _service(sid: int, response: bool):
    base = _udsoncan()[0]
    return base.from_response_id(sid) if response else base.from_request_id(sid)


def _subfunction_name(service, value: int) -> str:
    """udsoncan's name of a sub-function of ``service`` (its sub-function class), or hex."""
    subfunction = _udsoncan()[1]
    if service.get_name() == "SecurityAccess":
        mode = "requestSeed" if value % 2 else "sendKey"
        return f"{mode} level {(value + 1) // 2} (0x{value:02X})"
    for attr in vars(service).values():
        if isinstance(attr, type) and issubclass(attr, subfunction):
            name = attr.get_name(value)
            if not name.startswith("Custom"):
                return f"{name} (0x{value:02X})"
    return f"0x{value:02X}"


def _uds_detail(service, payload, response: bool) -> str:
    """What follows the service in a message's name: its sub-function, DID or routine."""
    name = service.get_name()
    body = payload[1:]
    if service.use_subfunction() and body:
        sub = body[0]
        text = _subfunction_name(service, sub & UDS_SUBFUNCTION_MASK)
        if sub & UDS_SUPPRESS_POS_RSP and not response:
            text += ", suppressPosRsp"
        if name == "RoutineControl" and len(body) >= 3:
            routine = body[1] << 8 | body[2]
            text += f" routine 0x{routine:04X}"
            routine_name = _udsoncan()[3].name_from_id(routine)
            if routine_name:
                text += f" {routine_name}"
        return " " + text
    if name in ("ReadDataByIdentifier", "WriteDataByIdentifier") and len(body) >= 2:
        if name == "ReadDataByIdentifier" and not response:
            dids = [body[i] << 8 | body[i + 1] for i in range(0, len(body) - 1, 2)]
            return " " + ", ".join(did_name(d) for d in dids)
        return " " + did_name(body[0] << 8 | body[1])  # the answer's (first) identifier
    if name == "ClearDiagnosticInformation" and len(body) >= 3 and not response:
        return f" group 0x{body[0] << 16 | body[1] << 8 | body[2]:06X}"
    return ""


def uds_message_name(payload) -> tuple[str, str]:
    """``(kind, name)`` of a complete UDS message: kind ``request``, ``positive``, ``negative`` or
    ``unknown``; e.g. ``("negative", "SecurityAccess (0x27): InvalidKey (0x35)")``."""
    sid = payload[0]
    if sid == UDS_NEGATIVE_RESPONSE:
        if len(payload) < 3:
            return "unknown", f"negative response cut short ({len(payload)} of 3 bytes)"
        service = _service(payload[1], False)
        what = f"{service.get_name()} (0x{payload[1]:02X})" if service else f"service 0x{payload[1]:02X}"
        return "negative", f"{what}: {nrc_name(payload[2])}"
    response = _service(sid, True)
    if response is not None:
        return "positive", f"{response.get_name()} (0x{sid:02X}){_uds_detail(response, payload, True)}"
    request = _service(sid, False)
    if request is not None:
        return "request", f"{request.get_name()} (0x{sid:02X}){_uds_detail(request, payload, False)}"
    return "unknown", f"unknown service 0x{sid:02X}"


# --- ISO-TP ------------------------------------------------------------------------------------


def _isotp_frame_problem(data) -> str | None:
    """What makes ``data`` no ISO-TP frame on CAN FD, or None (the stateless checks)."""
    n = len(data)
    if n == 0:
        return "empty frame"
    if not tp.isotp_can_dl_ok(n):
        return f"{n} bytes is not a CAN FD length"
    pci = data[0] >> 4
    if pci == tp.ISOTP_PCI_SF:
        if n <= SF_CLASSIC_MAX_DL:
            sf_dl = data[0] & 0x0F
            return None if 1 <= sf_dl <= n - 1 else f"SF_DL {sf_dl} in a frame of {n} bytes"
        if data[0] != 0:
            return f"SF of {n} bytes without the escape (byte 0 0x{data[0]:02X})"
        return None if 1 <= data[1] <= n - 2 else f"SF_DL {data[1]} in a frame of {n} bytes"
    if pci == tp.ISOTP_PCI_FF:
        if n < SF_CLASSIC_MAX_DL:
            return f"first frame of {n} bytes (8 at least)"
        ff_dl = (data[0] & 0x0F) << 8 | data[1]
        if ff_dl == 0:
            ff_dl = data[2] << 24 | data[3] << 16 | data[4] << 8 | data[5]
            if ff_dl <= tp.ISOTP_FF_DL_12BIT_MAX:
                return f"escape FF_DL {ff_dl} (above 4095 only)"
        if ff_dl <= _sf_capacity(n):
            return f"FF_DL {ff_dl} fits a single frame of {n} bytes"
        return None
    if pci == tp.ISOTP_PCI_CF:
        return None
    if pci == tp.ISOTP_PCI_FC:
        if n < FC_MIN_BYTES:
            return f"flow control of {n} bytes (3 at least)"
        fs = data[0] & 0x0F
        return None if fs in FLOW_STATUS_NAMES else f"flow status {fs}"
    return f"PCI type {pci}"


def _sf_capacity(can_dl: int) -> int:
    return can_dl - 1 if can_dl <= SF_CLASSIC_MAX_DL else can_dl - 2


class _IsotpReceiver:
    """One direction's reassembly (module doc): the message in progress and its state."""

    def __init__(self, stats: DiagStats) -> None:
        self.stats = stats
        self.buf: bytearray | None = None  # the message being received (its first KEPT_BYTES)
        self.received = 0  # its bytes received
        self.size = 0
        self.rx_dl = 0
        self.next_sn = 0
        self.last_ns = 0

    def _error(self, name: str) -> None:
        _count(self.stats.isotp_errors, name)
        self.buf = None

    def _complete(self, payload) -> None:
        kind, name = uds_message_name(payload)
        s = self.stats
        _count(s.uds, f"{kind} {name}" if kind != "unknown" else name)
        if kind == "request":
            s.requests += 1
        elif kind == "positive":
            s.positive += 1
        elif kind == "negative":
            _count(s.negative, name.rsplit(": ", 1)[1])
        else:
            s.unknown += 1

    def frame(self, frame: LogFrame) -> None:
        data = frame.data
        s = self.stats
        problem = _isotp_frame_problem(data)
        if problem is not None:
            _count(s.bad_frames, problem)
            return
        n = len(data)
        pci = data[0] >> 4
        if pci == tp.ISOTP_PCI_FC:
            _count(s.flow_controls, FLOW_STATUS_NAMES[data[0] & 0x0F])
            return
        if pci in (tp.ISOTP_PCI_SF, tp.ISOTP_PCI_FF) and self.buf is not None:
            self._error("missing CF (a single or first frame before the last CF, N_UNEXP_PDU)")
        if pci == tp.ISOTP_PCI_SF:
            s.single_frames += 1
            if n <= SF_CLASSIC_MAX_DL:
                self._complete(data[1 : 1 + (data[0] & 0x0F)])
            else:
                self._complete(data[2 : 2 + data[1]])
            return
        if pci == tp.ISOTP_PCI_FF:
            s.first_frames += 1
            ff_dl = (data[0] & 0x0F) << 8 | data[1]
            start = FF_HEADER
            if ff_dl == 0:
                ff_dl = data[2] << 24 | data[3] << 16 | data[4] << 8 | data[5]
                start = FF_ESCAPE_HEADER
            self.buf = bytearray(data[start:])
            self.received = len(self.buf)
            self.size, self.rx_dl, self.next_sn, self.last_ns = ff_dl, n, 1, frame.timestamp_ns
            return
        s.consecutive_frames += 1
        if self.buf is None:
            self._error("CF without a first frame")
            return
        if frame.timestamp_ns - self.last_ns > N_CR_MS * NS_PER_MS:
            self._error(f"CF after more than N_Cr ({N_CR_MS} ms, N_TIMEOUT_CR)")
            return
        sn = data[0] & 0x0F
        if sn != self.next_sn:
            self._error(f"wrong SN (N_WRONG_SN: {sn} for {self.next_sn})")
            return
        remaining = self.size - self.received
        last = remaining <= self.rx_dl - 1
        if (not last and n != self.rx_dl) or (last and (n > self.rx_dl or n - 1 < remaining)):
            self._error(f"CF of {n} bytes (RX_DL {self.rx_dl}, {remaining} bytes to come)")
            return
        taken = min(remaining, n - 1)
        if len(self.buf) < KEPT_BYTES:
            self.buf += data[1 : 1 + min(taken, KEPT_BYTES - len(self.buf))]
        self.received += taken
        self.next_sn = (sn + 1) & 0x0F
        self.last_ns = frame.timestamp_ns
        if self.received >= self.size:
            payload, self.buf = self.buf, None
            self._complete(payload)

    def finish(self) -> None:
        if self.buf is not None:
            self._error("incomplete at the end of the log")


# --- XCP ---------------------------------------------------------------------------------------


def xcp_command_name(data) -> str | None:
    """The name of the XCP command packet ``data`` (its code, a level-1 code after 0xC0), or None."""
    if not data:
        return None
    if data[0] == XCP_LEVEL_1_COMMAND:
        if len(data) < 2:
            return None
        if data[1] == XCP_LEVEL_1_DBG:
            return XCP_DBG_COMMANDS.get(data[2]) if len(data) >= 3 else None
        return XCP_LEVEL_1_COMMANDS.get(data[1])
    return XCP_COMMANDS.get(data[0])


def _xcp_frame_problem(data, command_channel: bool) -> str | None:
    n = len(data)
    if n == 0:
        return "empty frame"
    if not tp.isotp_can_dl_ok(n):
        return f"{n} bytes is not a CAN FD length"
    if command_channel:
        return None if xcp_command_name(data) is not None else f"unknown command 0x{data[0]:02X}"
    if data[0] in (XCP_PID_ERR, XCP_PID_EV, XCP_PID_SERV) and n < 2:
        return f"packet 0x{data[0]:02X} of 1 byte (its code missing)"
    return None


class _XcpReader:
    """One XCP identifier: commands (master to slave), or the slave's packets."""

    def __init__(self, stats: DiagStats, command_channel: bool, decoder: DiagDecoder) -> None:
        self.stats = stats
        self.command_channel = command_channel
        self.decoder = decoder

    def frame(self, frame: LogFrame) -> None:
        data = frame.data
        s = self.stats
        problem = _xcp_frame_problem(data, self.command_channel)
        if problem is not None:
            _count(s.bad_frames, problem)
            return
        if self.command_channel:
            name = xcp_command_name(data)
            _count(s.commands, name)
            self.decoder.last_xcp_command = name
            return
        pid = data[0]
        if pid == XCP_PID_RES:
            _count(s.responses, self.decoder.last_xcp_command or "no command seen")
        elif pid == XCP_PID_ERR:
            code = data[1]
            _count(s.xcp_errors, f"{XCP_ERRORS.get(code, 'unknown error')} (0x{code:02X})")
        elif pid == XCP_PID_EV:
            code = data[1]
            _count(s.events, f"{XCP_EVENTS.get(code, 'unknown event')} (0x{code:02X})")
        elif pid == XCP_PID_SERV:
            s.service_requests += 1
        else:
            s.dto[pid] = s.dto.get(pid, 0) + 1

    def finish(self) -> None:
        pass


def frame_problem(protocol: str, data, *, command_channel: bool = False) -> str | None:
    """What makes ``data`` no frame of ``protocol`` (``"UDS"``: an ISO-TP frame; ``"XCP"``: a
    packet, ``command_channel`` the master's), or None: the checks of one frame alone."""
    if protocol == PROTOCOL_UDS:
        return _isotp_frame_problem(data)
    return _xcp_frame_problem(data, command_channel)


def xcp_command_channels(db) -> set[tuple[int, bool]]:
    """The XCP messages of a cantools database that carry the master's commands: those whose
    senders send no message of signals (the slave, the ECU, sends its cyclic frames too)."""
    from hil.bus.load import is_diagnostic, message_payload_protocol

    cyclic_senders = {s for m in db.messages if not is_diagnostic(m) for s in m.senders}
    return {
        (m.frame_id, bool(m.is_extended_frame))
        for m in db.messages
        if message_payload_protocol(m) == PROTOCOL_XCP and not cyclic_senders & set(m.senders)
    }


class DiagDecoder:
    """Feeds the frames of the diagnostic identifiers to their readers (:meth:`frame`), and gives
    the statistics (:meth:`finish`)."""

    def __init__(self) -> None:
        self.readers: dict[tuple[int, bool], _IsotpReceiver | _XcpReader] = {}
        self.last_xcp_command: str | None = None

    def frame(self, frame: LogFrame, name: str, protocol: str, command_channel: bool = False) -> None:
        """One frame of the diagnostic message ``name`` (of ``frame``'s identifier), read as
        ``protocol`` (``"UDS"`` or ``"XCP"``; ``command_channel``: the XCP master's commands)."""
        key = (frame.arbitration_id, frame.is_extended)
        reader = self.readers.get(key)
        if reader is None:
            stats = DiagStats(name, frame.arbitration_id, protocol, is_extended=frame.is_extended)
            if protocol == PROTOCOL_UDS:
                reader = _IsotpReceiver(stats)
            else:
                reader = _XcpReader(stats, command_channel, self)
            self.readers[key] = reader
        reader.stats.frames += 1
        if frame.is_remote:
            _count(reader.stats.bad_frames, "remote frame")
            return
        reader.frame(frame)

    def finish(self) -> list[DiagStats]:
        """The statistics by identifier (a message still open at the end counted as an error)."""
        for reader in self.readers.values():
            reader.finish()
        return [self.readers[key].stats for key in sorted(self.readers)]
