"""Worst-case CAN / CAN FD bus load of a database, from its cycle times and bit rates.

Frame layout (ISO 11898-1:2015, clause 10.4 "frame formats" and 10.5 "frame coding"):

* Classical base frame: SOF, 11-bit identifier, RTR, IDE, r0, 4-bit DLC, data, 15-bit
  CRC -- the 34 + 8n bits from SOF to the end of the CRC sequence are subject to bit
  stuffing -- then CRC delimiter, ACK slot, ACK delimiter, 7-bit EOF and the 3-bit
  intermission (13 bits, not stuffed). Extended frames add SRR, IDE and 18 identifier
  bits (54 + 8n stuffed bits). With the worst case of one stuff bit after the first five
  bits and then after every four, a frame takes ``8n + 47 + floor((34 + 8n - 1) / 4)``
  bit times (base format), the formula of Davis, Burns, Bril and Lukkien, "Controller
  Area Network (CAN) schedulability analysis: refuted, revisited and revised",
  Real-Time Systems 35 (2007), eq. (1).
* CAN FD (ISO) base frame, arbitration phase at the nominal bit rate: SOF, 11-bit
  identifier, RRS, IDE, FDF, res and BRS (17 bits; 36 with the extended identifier,
  SRR, IDE and 18 more identifier bits). Data phase, at the data bit rate when BRS is
  set: ESI, 4-bit DLC and the data field. Dynamic stuffing runs from SOF to the end of
  the data field, so its worst case is ``floor((L - 1) / 4)`` stuff bits over those L
  bits; the ``floor((17 - 1) / 4)`` that fit in the arbitration field are charged at the
  nominal rate, the rest at the data rate (the slowest placement). Then the stuff count
  (3-bit Gray code plus parity) and the CRC (17 bits up to 16 data bytes, 21 bits
  above), with fixed stuff bits: one before the stuff count and one after every four
  bits, i.e. ``ceil((4 + crc_bits) / 4)`` = 6 (CRC17) or 7 (CRC21). Back at the nominal
  rate: CRC delimiter, ACK slot, ACK delimiter, EOF and intermission (13 bits). The
  stuffing rules of the FD CRC field are described in Vector's CAN FD e-learning
  ("Bit stuffing for CAN FD") and in Hartwich/Mutter, "Advantages of CAN FD error
  detection mechanisms compared to Classical CAN", iCC 2015.

BRS and the CRC delimiter are counted whole at the nominal rate (the rate switches at
their sample points), which errs on the safe side. The load of a cyclic message is its
frame time divided by its cycle time; the total is the sum, the share of bus time the
database needs with every frame at its worst-case length.

A run senses the car one way or another, and the frames of one way are never on the bus
with those of the other: the message attribute ``SensingSet`` (ENUM ``"all"``, ``"ideal"``,
``"production"``, default ``"all"``) says which set a message belongs to. The worst case is
that of one sensing set: the messages of ``"all"`` plus those of the set. A database without
the attribute puts every message in every set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from hil.errors import DamagedFileError
from plant.sensing import IDEAL, SENSINGS

NOMINAL_BITRATE_DEFAULT = 500_000
DATA_BITRATE_DEFAULT = 2_000_000

CLASSIC_MAX_DLC_BYTES = 8
FD_DATA_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
FD_CRC17_MAX_BYTES = 16
CRC15_BITS = 15
CRC17_BITS = 17
CRC21_BITS = 21

# Classical frame: bits subject to stuffing before the data field, and after it.
CLASSIC_STUFFED_HEADER_BITS_BASE = 1 + 11 + 1 + 1 + 1 + 4  # SOF ID RTR IDE r0 DLC
CLASSIC_STUFFED_HEADER_BITS_EXTENDED = 1 + 11 + 1 + 1 + 18 + 1 + 1 + 1 + 4  # + SRR IDE ID r1
# CRC delimiter, ACK slot, ACK delimiter, EOF, intermission: never stuffed.
TRAILER_BITS = 1 + 1 + 1 + 7 + 3

# CAN FD arbitration phase, all stuffed: SOF ID RRS IDE FDF res BRS.
FD_ARBITRATION_BITS_BASE = 1 + 11 + 1 + 1 + 1 + 1 + 1
FD_ARBITRATION_BITS_EXTENDED = 1 + 11 + 1 + 1 + 18 + 1 + 1 + 1 + 1  # + SRR IDE ext-ID
FD_CONTROL_DATA_PHASE_BITS = 1 + 4  # ESI, DLC
FD_STUFF_COUNT_BITS = 4  # 3-bit Gray-coded count plus parity
FD_FIXED_STUFF_INTERVAL = 4

#: The message attribute naming the sensing set a message belongs to, its common value, and
#: the sets a run chooses from (``ideal``: the plant's exact velocities, PLANT_SENSORS;
#: ``production``: the car's sensors, PLANT_CHASSIS_SENSORS).
SENSING_SET_ATTRIBUTE = "SensingSet"
SENSING_SET_ALL = "all"
SENSING_SETS = SENSINGS
SENSING_SET_DEFAULT = IDEAL

#: The message attribute saying how a message's payload is read: ``Signals`` (the DBC's signals,
#: a cyclic frame of its own length), ``UDS`` (ISO-TP N_PDUs carrying UDS, ISO 15765-2 and
#: ISO 14229-1) or ``XCP`` (XCP on CAN packets); the last two are event-driven, of any CAN FD
#: length up to the message's, and have no signals (:func:`is_diagnostic`).
PAYLOAD_PROTOCOL_ATTRIBUTE = "PayloadProtocol"
PAYLOAD_SIGNALS = "Signals"
PAYLOAD_UDS = "UDS"
PAYLOAD_XCP = "XCP"
PAYLOAD_PROTOCOLS = (PAYLOAD_SIGNALS, PAYLOAD_UDS, PAYLOAD_XCP)

DYNAMIC_STUFF_INTERVAL = 4
BITS_PER_BYTE = 8


class BusLoadError(ValueError):
    """A frame or database that the bus-load model cannot describe."""


class DatabaseError(DamagedFileError):
    """A CAN database that is not a DBC file cantools reads, or that states a bus that cannot be
    (a bit rate that is not a positive integer): one line naming the file, exit status 2."""


#: Characters of a cantools parse error kept in the one-line message (it quotes the bad line).
DATABASE_ERROR_CHARS = 200


def _one_line(text: str) -> str:
    line = next((ln for ln in str(text).splitlines() if ln.strip()), "")
    line = "".join(c if c.isprintable() else "?" for c in line)
    return line if len(line) <= DATABASE_ERROR_CHARS else line[:DATABASE_ERROR_CHARS] + "..."


def load_database(path, *, strict: bool = True):
    """The cantools database of the DBC file at ``path``, its bit rates checked (:func:`bus_load`).

    The file is read as a DBC whatever its extension (cantools would refuse a ``.log`` as
    "expected database format ..."); a file that is not one, a binary file, a database
    cantools refuses (``strict``: overlapping signals, ...) and a ``Baudrate`` or
    ``BaudrateCANFD`` that is not a positive integer raise :class:`DatabaseError`.
    """
    import cantools

    path = Path(path)
    if not path.is_file():
        raise DatabaseError(f"no such database file: {path}")
    try:
        db = cantools.database.load_file(str(path), database_format="dbc", strict=strict)
    except UnicodeDecodeError as exc:
        raise DatabaseError(f"{path}: not a DBC database (a binary file: {exc.reason})") from None
    except (cantools.errors.Error, ValueError, KeyError, IndexError, TypeError, AttributeError) as exc:
        raise DatabaseError(f"{path}: not a DBC database cantools reads ({_one_line(exc)})") from None
    for name, default in (("Baudrate", NOMINAL_BITRATE_DEFAULT), ("BaudrateCANFD", DATA_BITRATE_DEFAULT)):
        _database_bitrate(db, name, default, path)
    return db


def _database_bitrate(db, name: str, default: int, where="the database") -> int:
    """The bit rate the database's attribute ``name`` states, or ``default``; :class:`DatabaseError`
    if it states one that is not a positive integer (a bit rate of 0 would divide by zero)."""
    value = _db_attribute(db, name, default)
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not (math.isfinite(number) and number.is_integer() and number > 0):
        raise DatabaseError(
            f"{where}: {name} {value!r} is not a bit rate (a whole, positive number of bit/s)"
        )
    return int(number)


def _worst_case_stuff_bits(stuffed_bits: int) -> int:
    # One stuff bit after the first five equal bits, then one after every four more.
    return max(0, (stuffed_bits - 1) // DYNAMIC_STUFF_INTERVAL)


def frame_bits(dlc_bytes: int, *, fd: bool = True, extended: bool = False) -> tuple[int, int]:
    """Worst-case bit counts of one data frame: ``(nominal_phase_bits, data_phase_bits)``.

    ``dlc_bytes`` is the data length in bytes (0..8 classical; one of
    ``FD_DATA_LENGTHS`` for CAN FD). For a classical frame all bits are nominal and the
    second element is 0. Bit stuffing is counted at its worst case, see module doc.
    """
    if fd:
        if dlc_bytes not in FD_DATA_LENGTHS:
            raise BusLoadError(f"{dlc_bytes} bytes is not a CAN FD data length")
        arbitration = FD_ARBITRATION_BITS_EXTENDED if extended else FD_ARBITRATION_BITS_BASE
        data_phase = FD_CONTROL_DATA_PHASE_BITS + BITS_PER_BYTE * dlc_bytes
        stuff_total = _worst_case_stuff_bits(arbitration + data_phase)
        stuff_arbitration = _worst_case_stuff_bits(arbitration)
        stuff_data = stuff_total - stuff_arbitration
        crc_bits = CRC17_BITS if dlc_bytes <= FD_CRC17_MAX_BYTES else CRC21_BITS
        crc_field = FD_STUFF_COUNT_BITS + crc_bits
        fixed_stuff = -(-crc_field // FD_FIXED_STUFF_INTERVAL)  # ceil
        nominal = arbitration + stuff_arbitration + TRAILER_BITS
        data = data_phase + stuff_data + crc_field + fixed_stuff
        return nominal, data
    if dlc_bytes < 0 or dlc_bytes > CLASSIC_MAX_DLC_BYTES:
        raise BusLoadError(f"{dlc_bytes} bytes is not a classical CAN data length")
    header = CLASSIC_STUFFED_HEADER_BITS_EXTENDED if extended else CLASSIC_STUFFED_HEADER_BITS_BASE
    stuffed = header + BITS_PER_BYTE * dlc_bytes + CRC15_BITS
    return stuffed + _worst_case_stuff_bits(stuffed) + TRAILER_BITS, 0


def frame_time_s(
    dlc_bytes: int,
    *,
    fd: bool = True,
    brs: bool = True,
    extended: bool = False,
    nominal_bitrate: int = NOMINAL_BITRATE_DEFAULT,
    data_bitrate: int = DATA_BITRATE_DEFAULT,
) -> float:
    """Worst-case transmission time in seconds of one data frame, intermission included.

    ``brs`` selects the data bit rate for the data phase of an FD frame; without it (or
    for a classical frame) every bit is sent at ``nominal_bitrate`` (bit/s).
    """
    nominal_bits, data_bits = frame_bits(dlc_bytes, fd=fd, extended=extended)
    if fd and brs:
        return nominal_bits / nominal_bitrate + data_bits / data_bitrate
    return (nominal_bits + data_bits) / nominal_bitrate


@dataclass(frozen=True)
class MessageLoad:
    """Worst-case bus time of one cyclic message."""

    name: str
    frame_id: int
    dlc_bytes: int
    cycle_time_ms: int
    is_fd: bool
    brs: bool
    nominal_bits: int
    data_bits: int
    frame_time_s: float
    load: float  # fraction of bus time, 0..1


@dataclass(frozen=True)
class BusLoadReport:
    """Per-message and total worst-case bus load of a database."""

    nominal_bitrate: int
    data_bitrate: int
    messages: list[MessageLoad] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  # messages without a cycle time
    #: Bit rates neither given nor in the database, taken as the defaults: attribute names.
    assumed: list[str] = field(default_factory=list)
    #: The sensing set counted (see the module doc).
    sensing: str = SENSING_SET_DEFAULT
    #: Messages of the other sensing set, not counted.
    excluded: list[str] = field(default_factory=list)
    #: Diagnostic and calibration messages (:func:`is_diagnostic`), event-driven: not in the
    #: total, their cases apart (:func:`format_diag_report`).
    event_driven: list[str] = field(default_factory=list)

    @property
    def assumed_text(self) -> str | None:
        """One line saying which bit rates were assumed, or None when the database states both."""
        if not self.assumed:
            return None
        rates = {
            "Baudrate": f"{self.nominal_bitrate / 1e3:g} kbit/s nominal",
            "BaudrateCANFD": f"{self.data_bitrate / 1e6:g} Mbit/s data phase",
        }
        return (
            f"assumed {' and '.join(rates[a] for a in self.assumed)}: the database has no "
            f"{' or '.join(self.assumed)} attribute"
        )

    @property
    def total_load(self) -> float:
        """Sum of the per-message loads (fraction of bus time)."""
        return sum(m.load for m in self.messages)


def _db_attribute(db, name: str, default):
    dbc = getattr(db, "dbc", None)
    if dbc is None or name not in dbc.attributes:
        return default
    return dbc.attributes[name].value


def _message_attribute(message, name: str):
    """A message's value of the DBC attribute ``name``, else the attribute definition's default,
    else None (the database neither sets nor defines it); and the definition (or None)."""
    dbc = getattr(message, "dbc", None)
    if dbc is None:
        return None, None
    definition = (getattr(dbc, "attribute_definitions", None) or {}).get(name)
    if name in dbc.attributes:
        return dbc.attributes[name].value, definition
    return (None if definition is None else definition.default_value), definition


def _message_brs(message, bus_is_fd: bool) -> bool:
    if not (bus_is_fd and message.is_fd):
        return False
    value, definition = _message_attribute(message, "CANFD_BRS")
    if value is None and definition is None:
        return True  # neither set nor defined: FD frames switch the rate
    return str(value) == "1"


def message_sensing_set(message) -> str:
    """The sensing set of a cantools message: its ``SensingSet`` attribute, the attribute's
    default, or ``"all"`` when the database does not define the attribute."""
    value, definition = _message_attribute(message, SENSING_SET_ATTRIBUTE)
    if definition is None:
        return SENSING_SET_ALL
    choices = definition.choices or []
    if isinstance(value, int) and not isinstance(value, bool) and 0 <= value < len(choices):
        value = choices[value]  # cantools keeps an ENUM value given as its index
    value = str(value).strip('"')
    if value != SENSING_SET_ALL and value not in SENSING_SETS:
        raise BusLoadError(
            f"message {message.name}: {SENSING_SET_ATTRIBUTE} {value!r} is not one of "
            f"{', '.join((SENSING_SET_ALL, *SENSING_SETS))}"
        )
    return value


def message_payload_protocol(message) -> str:
    """How a cantools message's payload is read: its ``PayloadProtocol`` attribute (module doc),
    the attribute's default, or ``"Signals"`` when the database does not define it."""
    value, definition = _message_attribute(message, PAYLOAD_PROTOCOL_ATTRIBUTE)
    if definition is None:
        return PAYLOAD_SIGNALS
    choices = definition.choices or []
    if isinstance(value, int) and not isinstance(value, bool) and 0 <= value < len(choices):
        value = choices[value]  # cantools keeps an ENUM value given as its index
    value = str(value).strip('"')
    if value not in PAYLOAD_PROTOCOLS:
        raise BusLoadError(
            f"message {message.name}: {PAYLOAD_PROTOCOL_ATTRIBUTE} {value!r} is not one of "
            f"{', '.join(PAYLOAD_PROTOCOLS)}"
        )
    return value


def is_diagnostic(message) -> bool:
    """Whether a cantools message carries diagnostic or calibration packets (UDS on ISO-TP, XCP):
    event-driven, any CAN FD length up to the message's, no signals, no E2E."""
    return message_payload_protocol(message) != PAYLOAD_SIGNALS


def in_sensing_set(message, sensing: str) -> bool:
    """Whether ``message`` is on the bus of a run with sensing set ``sensing``."""
    return message_sensing_set(message) in (SENSING_SET_ALL, sensing)


def bus_load(
    db,
    *,
    nominal_bitrate: int | None = None,
    data_bitrate: int | None = None,
    sensing: str = SENSING_SET_DEFAULT,
) -> BusLoadReport:
    """Worst-case bus load of a cantools database, for one sensing set.

    Bit rates come from the DBC attributes ``Baudrate`` and ``BaudrateCANFD`` unless
    given; the BRS flag from the message attribute ``CANFD_BRS`` (default: on for FD
    frames). Only the messages of ``sensing`` (and of every set) are counted, the others
    are listed in ``excluded``; see the module doc. Messages without a cycle time are
    listed in ``skipped``. A database bit rate that is not a positive integer raises
    :class:`DatabaseError`, a given one or an unknown sensing set :class:`BusLoadError`.
    """
    if sensing not in SENSING_SETS:
        raise BusLoadError(f"sensing set {sensing!r} is not one of {', '.join(SENSING_SETS)}")
    assumed = []
    if nominal_bitrate is None:
        nominal_bitrate = _database_bitrate(db, "Baudrate", NOMINAL_BITRATE_DEFAULT)
        if _db_attribute(db, "Baudrate", None) is None:
            assumed.append("Baudrate")
    if data_bitrate is None:
        data_bitrate = _database_bitrate(db, "BaudrateCANFD", DATA_BITRATE_DEFAULT)
        if _db_attribute(db, "BaudrateCANFD", None) is None:
            assumed.append("BaudrateCANFD")
    if not nominal_bitrate > 0 or not data_bitrate > 0:
        raise BusLoadError(f"bit rates must be positive: {nominal_bitrate} and {data_bitrate} bit/s")
    bus_is_fd = str(_db_attribute(db, "BusType", "CAN FD")) == "CAN FD" or any(m.is_fd for m in db.messages)
    rows = []
    skipped = []
    excluded = []
    event_driven = []
    for message in sorted(db.messages, key=lambda m: m.frame_id):
        if not in_sensing_set(message, sensing):
            excluded.append(message.name)
            continue
        if is_diagnostic(message):
            event_driven.append(message.name)
            continue
        if not message.cycle_time:
            skipped.append(message.name)
            continue
        brs = _message_brs(message, bus_is_fd)
        nominal_bits, data_bits = frame_bits(
            message.length, fd=message.is_fd, extended=message.is_extended_frame
        )
        t = frame_time_s(
            message.length,
            fd=message.is_fd,
            brs=brs,
            extended=message.is_extended_frame,
            nominal_bitrate=nominal_bitrate,
            data_bitrate=data_bitrate,
        )
        rows.append(
            MessageLoad(
                name=message.name,
                frame_id=message.frame_id,
                dlc_bytes=message.length,
                cycle_time_ms=message.cycle_time,
                is_fd=message.is_fd,
                brs=brs,
                nominal_bits=nominal_bits,
                data_bits=data_bits,
                frame_time_s=t,
                load=t / (message.cycle_time * 1e-3),
            )
        )
    return BusLoadReport(
        nominal_bitrate, data_bitrate, rows, skipped, assumed, sensing, excluded, event_driven
    )


def format_report(report: BusLoadReport) -> str:
    """The report as a Markdown table followed by the total, and for a sensing set other than
    the default a line naming the set and the messages of the other set it leaves out (the
    default set's report reads as it did before sensing sets existed)."""
    lines = [
        f"Worst-case bus load at {report.nominal_bitrate / 1e3:g} kbit/s nominal, "
        f"{report.data_bitrate / 1e6:g} Mbit/s data phase (bit stuffing counted)"
        + (f"; {report.assumed_text}" if report.assumed else ""),
        "",
        "| message | ID | bytes | cycle (ms) | FD/BRS | bits (nominal + data) | frame time (us) | load (%) |",
        "| --- | --- | ---: | ---: | --- | ---: | ---: | ---: |",
    ]
    for m in report.messages:
        kind = ("FD" + ("/BRS" if m.brs else "")) if m.is_fd else "classic"
        lines.append(
            f"| {m.name} | 0x{m.frame_id:03X} | {m.dlc_bytes} | {m.cycle_time_ms} | {kind} "
            f"| {m.nominal_bits} + {m.data_bits} | {m.frame_time_s * 1e6:.1f} "
            f"| {m.load * 100:.2f} |"
        )
    lines.append(f"| **total** | | | | | | | **{report.total_load * 100:.2f}** |")
    if report.skipped:
        lines.append("")
        lines.append("Not cyclic (no GenMsgCycleTime), not counted: " + ", ".join(report.skipped))
    if report.event_driven:
        lines.append("")
        names = ", ".join(report.event_driven)
        lines.append(f"Diagnostic and calibration frames (event-driven), not in the total: {names}")
    if report.excluded and report.sensing != SENSING_SET_DEFAULT:
        lines.append("")
        lines.append(
            f"Sensing set {report.sensing}; not on its bus, not counted: " + ", ".join(report.excluded)
        )
    return "\n".join(lines)


# --- Diagnostic and calibration traffic ------------------------------------------------------
#
# The frames of UDS (on ISO-TP) and XCP are event-driven: no cycle time, so :func:`bus_load`
# lists them apart (``event_driven``) and its total is the cyclic traffic's. What they add is a
# case of its own: a set of frames that repeats every ``period_ms``, or, with no period, that
# goes back to back (ISO-TP with STmin 0 and block size 0 hands the frames over as fast as the
# bus takes them). Identifiers put them below every cyclic frame, so they never delay a cyclic
# frame by more than one frame of theirs (arbitration does not preempt a frame on the wire).

#: The worst-case share of bus time the database may need, cyclic frames and a diagnostic case.
BUS_LOAD_BUDGET = 0.50
#: The XCP DTO the cases take: MAX_DTO 64, a CAN FD frame's data, the ODT's PID in its first byte
#: (identification field "absolute ODT number"), so 63 bytes of measurements per ODT.
XCP_MAX_DTO = 64
XCP_DTO_PID_BYTES = 1


@dataclass(frozen=True)
class DiagCase:
    """A diagnostic or calibration traffic case: frames of DBC messages, and how often they come."""

    name: str
    #: ``(message name, data bytes)`` of every frame of the case, in the order they are sent.
    frames: tuple[tuple[str, int], ...]
    #: The frames repeat every ``period_ms``; None: they go back to back, once (a burst).
    period_ms: float | None


@dataclass(frozen=True)
class DiagCaseLoad:
    """What one :class:`DiagCase` adds to the cyclic load of a :class:`BusLoadReport`."""

    case: DiagCase
    bus_time_s: float  # the case's frames, worst-case stuffing
    #: The load the case adds: its bus time per period; for a burst, all the bus time the
    #: cyclic frames leave, for ``burst_s``.
    load: float
    total: float  # cyclic plus this case, at most 1 (a full bus)
    burst_s: float | None  # a burst's duration at the cyclic load (the frames fill the rest)

    @property
    def within_budget(self) -> bool:
        return self.total <= BUS_LOAD_BUDGET


def isotp_frame_lengths(size: int, tx_dl: int | None = None) -> list[int]:
    """The CAN data lengths of the frames the firmware's ISO-TP endpoint sends for a message of
    ``size`` bytes (``firmware_py.isotp``, its default config, ``tx_dl`` if given), a flow
    control CTS with block size 0 answering its first frame."""
    from firmware_py import isotp as tp

    cfg = tp.IsotpConfig()
    if tx_dl is not None:
        cfg.tx_dl = tx_dl
    ep = tp.Isotp()
    if tp.isotp_reset(ep, cfg) != tp.ISOTP_OK or tp.isotp_send(ep, bytes(size), size) != tp.ISOTP_OK:
        raise BusLoadError(f"the ISO-TP endpoint does not send a message of {size} bytes")
    out = bytearray(tp.ISOTP_CAN_DL_MAX)
    cts = bytes([tp.ISOTP_PCI_FC << 4 | tp.ISOTP_FS_CTS, 0, 0, 0, 0, 0, 0, 0])
    lengths = []
    while True:
        _, dl = tp.isotp_tx_frame(ep, out)
        if dl == 0:
            if ep.tx_state != tp.ISOTP_TX_WAIT_FC:
                return lengths
            tp.isotp_rx_frame(ep, cts)
            continue
        lengths.append(dl)


def isotp_flow_control_length() -> int:
    """The CAN data length of a flow control frame (padded to 8, ``firmware_py.isotp``)."""
    from firmware_py import isotp as tp

    return tp.isotp_padded_length(3)


def uds_response_case(
    size: int, st_min_ms: int, *, response: str, request: str, name: str | None = None
) -> DiagCase:
    """A UDS response of ``size`` bytes on message ``response`` with the tester's flow control on
    ``request``: with ``st_min_ms`` 0 the whole message back to back (a burst), else one
    consecutive frame every ``st_min_ms`` (the case is then the steady part: one CF per STmin)."""
    lengths = isotp_frame_lengths(size)
    if st_min_ms == 0:
        frames = [(response, lengths[0])]
        if len(lengths) > 1:
            frames.append((request, isotp_flow_control_length()))
        frames += [(response, n) for n in lengths[1:]]
        label = name or f"UDS response of {size} bytes, STmin 0 (back to back)"
        return DiagCase(label, tuple(frames), None)
    label = name or f"UDS response of {size} bytes, STmin {st_min_ms} ms"
    return DiagCase(label, ((response, max(lengths)),), float(st_min_ms))


def xcp_daq_case(odts: int, period_ms: float, *, message: str, dto_bytes: int = XCP_MAX_DTO) -> DiagCase:
    """An XCP DAQ list of ``odts`` ODTs, each a DTO of ``dto_bytes``, sent every ``period_ms``."""
    return DiagCase(
        f"XCP DAQ, {odts} ODT{'s' if odts != 1 else ''} of {dto_bytes} bytes every {period_ms:g} ms",
        tuple((message, dto_bytes) for _ in range(odts)),
        float(period_ms),
    )


def _message_by_name(db, name: str):
    found = next((m for m in db.messages if m.name == name), None)
    if found is None:
        raise BusLoadError(f"the database has no message {name}")
    return found


def diag_case_load(db, report: BusLoadReport, case: DiagCase) -> DiagCaseLoad:
    """What ``case`` adds to ``report`` (the cyclic load of ``db`` at the report's bit rates)."""
    bus_is_fd = str(_db_attribute(db, "BusType", "CAN FD")) == "CAN FD" or any(m.is_fd for m in db.messages)
    bus_time = 0.0
    for name, n in case.frames:
        message = _message_by_name(db, name)
        bus_time += frame_time_s(
            n,
            fd=message.is_fd,
            brs=_message_brs(message, bus_is_fd),
            extended=message.is_extended_frame,
            nominal_bitrate=report.nominal_bitrate,
            data_bitrate=report.data_bitrate,
        )
    cyclic = report.total_load
    if case.period_ms is None:
        free = 1.0 - cyclic
        burst = bus_time / free if free > 0 else math.inf
        return DiagCaseLoad(case, bus_time, max(0.0, free), 1.0, burst)
    load = bus_time / (case.period_ms * 1e-3)
    return DiagCaseLoad(case, bus_time, load, min(1.0, cyclic + load), None)


def longest_diag_frame_s(db, report: BusLoadReport) -> float:
    """The bus time of the longest diagnostic or calibration frame: the most one delays a frame
    of higher priority that becomes ready while it is on the wire."""
    bus_is_fd = str(_db_attribute(db, "BusType", "CAN FD")) == "CAN FD" or any(m.is_fd for m in db.messages)
    times = [
        frame_time_s(
            m.length,
            fd=m.is_fd,
            brs=_message_brs(m, bus_is_fd),
            extended=m.is_extended_frame,
            nominal_bitrate=report.nominal_bitrate,
            data_bitrate=report.data_bitrate,
        )
        for m in db.messages
        if is_diagnostic(m)
    ]
    return max(times, default=0.0)


#: The measurements the default XCP case's DAQ list carries: what an engineer tuning the damper
#: law watches, its inputs and outputs, as the ECU's identifiers hold them (firmware_py.dids):
#: the coil currents, the state bits, the velocities the law reads and the desired forces.
XCP_WATCHED_DIDS = ("DID_CURRENTS", "DID_STATES", "DID_VELOCITIES", "DID_FORCES")


def xcp_watched_odts() -> tuple[int, int]:
    """``(bytes, ODTs)`` of the default DAQ list: the bytes of :data:`XCP_WATCHED_DIDS` in DTOs of
    :data:`XCP_MAX_DTO` with a one-byte PID."""
    from firmware_py import dids

    size = sum(dids.did_size(getattr(dids, name)) for name in XCP_WATCHED_DIDS)
    per_odt = XCP_MAX_DTO - XCP_DTO_PID_BYTES
    return size, -(-size // per_odt)


def _diag_message_name(db, frame_id: int) -> str | None:
    """The name of the diagnostic message of the 11-bit ``frame_id``, None if the database has none."""
    found = next((m for m in db.messages if m.frame_id == frame_id and not m.is_extended_frame), None)
    return found.name if found is not None and is_diagnostic(found) else None


def _smallest_period_ms(frame_s: float, room: float) -> int | None:
    """The shortest whole number of ms at which frames of ``frame_s`` each fit in ``room`` of the bus."""
    if room <= 0:
        return None
    return max(1, math.ceil(frame_s / room * 1e3 - 1e-9))


def default_diag_cases(db, report: BusLoadReport) -> list[DiagCase]:
    """The cases ``hil busload`` prints: a 4095-byte UDS response (the ISO-TP buffer's largest) back
    to back, and at the smallest STmin in whole ms that keeps the budget; the XCP DAQ list of
    :func:`xcp_watched_odts` every 1 ms, and at the shortest period in whole ms within the budget.
    Only the cases whose messages the database has (the firmware's identifiers, as diagnostic
    messages); none for a database without them."""
    from firmware_py.isotp import ISOTP_BUF_SIZE
    from firmware_py.messages import DIAG_REQ_PHYS_FRAME_ID, DIAG_RESP_PHYS_FRAME_ID, XCP_RES_FRAME_ID

    response = _diag_message_name(db, DIAG_RESP_PHYS_FRAME_ID)
    request = _diag_message_name(db, DIAG_REQ_PHYS_FRAME_ID)
    xcp = _diag_message_name(db, XCP_RES_FRAME_ID)
    room = BUS_LOAD_BUDGET - report.total_load
    cases = []
    if response is not None and request is not None:
        cases.append(uds_response_case(ISOTP_BUF_SIZE, 0, response=response, request=request))
        steady = uds_response_case(ISOTP_BUF_SIZE, 1, response=response, request=request)
        st_min = _smallest_period_ms(diag_case_load(db, report, steady).bus_time_s, room)
        if st_min is not None:
            cases.append(uds_response_case(ISOTP_BUF_SIZE, st_min, response=response, request=request))
    if xcp is not None:
        _, odts = xcp_watched_odts()
        cases.append(xcp_daq_case(odts, 1, message=xcp))
        daq = diag_case_load(db, report, cases[-1])
        period = _smallest_period_ms(daq.bus_time_s, room)
        if period is not None and period != 1:
            cases.append(xcp_daq_case(odts, period, message=xcp))
    return cases


#: The most ODTs a DAQ list's DTOs can name with a one-byte PID (0x00..0xFB).
XCP_ODTS_MAX = 0xFC
#: The largest STmin in ms (0x00..0x7F, ISO 15765-2).
ISOTP_STMIN_MS_MAX = 0x7F


def custom_diag_cases(
    db,
    *,
    uds_size: int | None = None,
    st_min_ms: int = 0,
    daq_odts: int | None = None,
    daq_period_ms: float = 1.0,
) -> list[DiagCase]:
    """The cases asked for: a UDS response of ``uds_size`` bytes at ``st_min_ms``, an XCP DAQ list of
    ``daq_odts`` ODTs every ``daq_period_ms``; :class:`BusLoadError` for a value out of range or
    a database without the firmware's diagnostic identifiers."""
    from firmware_py.isotp import ISOTP_BUF_SIZE
    from firmware_py.messages import DIAG_REQ_PHYS_FRAME_ID, DIAG_RESP_PHYS_FRAME_ID, XCP_RES_FRAME_ID

    cases = []
    if uds_size is not None:
        if not 1 <= uds_size <= ISOTP_BUF_SIZE:
            raise BusLoadError(
                f"a UDS response of {uds_size} bytes: the ISO-TP endpoint sends 1..{ISOTP_BUF_SIZE}"
            )
        if not 0 <= st_min_ms <= ISOTP_STMIN_MS_MAX:
            raise BusLoadError(f"STmin {st_min_ms} ms is not 0..{ISOTP_STMIN_MS_MAX} ms")
        response = _diag_message_name(db, DIAG_RESP_PHYS_FRAME_ID)
        request = _diag_message_name(db, DIAG_REQ_PHYS_FRAME_ID)
        if response is None or request is None:
            raise BusLoadError("the database has no UDS messages of the firmware's identifiers")
        cases.append(uds_response_case(uds_size, st_min_ms, response=response, request=request))
    if daq_odts is not None:
        if not 1 <= daq_odts <= XCP_ODTS_MAX:
            raise BusLoadError(f"{daq_odts} ODTs: a DAQ list with a one-byte PID has 1..{XCP_ODTS_MAX}")
        if not (math.isfinite(daq_period_ms) and daq_period_ms > 0):
            raise BusLoadError(f"a DAQ period of {daq_period_ms} ms is not a positive time")
        xcp = _diag_message_name(db, XCP_RES_FRAME_ID)
        if xcp is None:
            raise BusLoadError("the database has no XCP message of the firmware's identifiers")
        cases.append(xcp_daq_case(daq_odts, daq_period_ms, message=xcp))
    return cases


def format_diag_report(db, report: BusLoadReport, cases: list[DiagCase] | None = None) -> str:
    """The diagnostic and calibration cases (:func:`default_diag_cases` if none are given), each
    alone on top of the cyclic load of ``report``, as a Markdown table and the lines that say what
    it means."""
    if cases is None:
        cases = default_diag_cases(db, report)
    if not cases:
        return ""
    loads = [diag_case_load(db, report, case) for case in cases]
    budget = BUS_LOAD_BUDGET * 100
    lines = [
        f"Diagnostic and calibration traffic (event-driven, not in the total): each case alone on top "
        f"of the cyclic {report.total_load * 100:.2f} %, budget {budget:g} %",
        "",
        "| case | frames (bytes) | bus time (us) | every | load added (%) | total (%) | within budget |",
        "| --- | --- | ---: | --- | ---: | ---: | --- |",
    ]
    for c in loads:
        counts: dict[tuple[str, int], int] = {}
        for key in c.case.frames:
            counts[key] = counts.get(key, 0) + 1
        frames = ", ".join(f"{n} x {name} ({size})" for (name, size), n in counts.items())
        every = "back to back" if c.case.period_ms is None else f"{c.case.period_ms:g} ms"
        lines.append(
            f"| {c.case.name} | {frames} | {c.bus_time_s * 1e6:.1f} | {every} | {c.load * 100:.2f} "
            f"| {c.total * 100:.2f} | {'yes' if c.within_budget else 'no'} |"
        )
    lines.append("")
    for c in loads:
        if c.burst_s is not None:
            lines.append(
                f"{c.case.name}: the frames fill the {c.load * 100:.2f} % of bus time the cyclic frames "
                f"leave, for {c.burst_s * 1e3:.1f} ms; the cyclic frames keep their slots "
                "(lower identifiers)."
            )
    longest = max(m.length for m in db.messages if is_diagnostic(m))
    lines.append(
        f"A diagnostic or calibration frame delays a cyclic frame by at most its own bus time, "
        f"{longest_diag_frame_s(db, report) * 1e6:.1f} us for {longest} bytes (arbitration does not "
        "preempt a frame on the wire)."
    )
    return "\n".join(lines)
