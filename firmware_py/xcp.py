"""XCP slave of the ECU (ASAM MCD-1 XCP 1.x, transport layer XCP on CAN FD): calibration and measurement.

One packet per CAN FD frame, PID first (no XCP-on-CAN header): the caller hands
:func:`xcp_rx_frame` every frame received on ``XCP_CMD_FRAME_ID``, calls :func:`xcp_event` once
per 1 ms task run after the control step, and sends on ``XCP_RES_FRAME_ID`` what
:func:`xcp_tx_frame` gives until it gives 0 or its mailboxes are full: the pending response
first, then an ``EV_DAQ_OVERLOAD`` event packet if DTOs were dropped, then the queued DTOs.
What the slave reads and writes of the ECU is the application's (:class:`XcpApp`: the C twin's
``xcp_app_t``, a table of functions), so this module knows nothing of the ECU's memory layout.

Parameters (GET_COMM_MODE_INFO, GET_DAQ_PROCESSOR_INFO, GET_DAQ_RESOLUTION_INFO answer them):

* MAX_CTO = MAX_DTO = ``XCP_MAX_CTO`` = 64 bytes, a whole CAN FD frame; Intel byte order;
  address granularity BYTE; no block modes (UPLOAD of up to 63 bytes, DOWNLOAD of up to 62);
  protocol and transport layer version 1. Every frame sent is padded with ``XCP_PAD_BYTE`` to
  the next CAN FD length (``isotp_padded_length``: 8, 12, 16, 20, 24, 32, 48, 64); received
  commands may carry padding (bytes past a command's parameters are ignored).
* Addresses are 32-bit with an 8-bit extension, both the application's, except the extension
  ``XCP_EXT_SLAVE`` (0xFF), which the slave keeps for its own bytes: the event channel's name
  ("1ms", read by UPLOAD after GET_DAQ_EVENT_INFO).
* Calibration pages: ``cal_segments`` segments (:class:`XcpConfig`, GET_PAG_PROCESSOR_INFO),
  switched by the application; mode 0x80 (all segments) runs the application's
  ``set_cal_page`` on each segment; no freeze mode.
* Dynamic DAQ in a static pool: at most ``XCP_DAQ_LISTS_MAX`` (4) lists, ``XCP_ODTS_MAX`` (16)
  ODTs and ``XCP_ENTRIES_MAX`` (64) ODT entries in all (ERR_MEMORY_OVERFLOW beyond), allocated
  FREE_DAQ, ALLOC_DAQ, ALLOC_ODT, ALLOC_ODT_ENTRY in that order (ERR_SEQUENCE otherwise). An
  ODT entry is 1..``XCP_ODT_ENTRY_SIZE_MAX`` (59) bytes, whole bytes (bit offset 0xFF), and
  WRITE_DAQ reads it once to check access (ERR_ACCESS_DENIED); an ODT holds at most
  ``XCP_ODT_PAYLOAD_MAX`` (63) bytes, the first ODT of a time-stamped list 59 (ERR_DAQ_CONFIG
  at WRITE_DAQ or at the list's start). Identification field: the absolute ODT number (the
  PID; START_STOP_DAQ_LIST answers the list's first), so DTO PIDs are 0..15.
* One event channel, ``XCP_EVENT_1MS`` (0), "1ms", cyclic 1 ms, consistency per event channel
  (every list of the event is sampled in the one :func:`xcp_event` call). A list's prescaler
  (>= 1) samples every n-th event.
* Timestamps: 4 bytes in the first ODT of a list whose mode has TIMESTAMP (0x10; not fixed,
  each list chooses), unit 1 ms, one tick per unit: the ``timestamp`` the task passes to
  :func:`xcp_event` (its 1 ms run counter). GET_DAQ_CLOCK answers the last one passed.
* DTO queue: ``XCP_DTO_QUEUE_LEN`` (16) frames. A list's sample (all its ODTs) that does not
  fit whole is dropped, never blocks: the overload is counted and signalled with one
  ``EV_DAQ_OVERLOAD`` event packet (DAQ_PROPERTIES' OVERLOAD_EVENT) before the next DTO.

Commands: CONNECT (mode 0 or 1; a connect frees the DAQ lists), DISCONNECT (stops and frees
DAQ), GET_STATUS, SYNCH (answered ERR_CMD_SYNCH), GET_COMM_MODE_INFO, GET_ID (the
application's identifications, transferred by upload: MTA set), SET_MTA, UPLOAD, SHORT_UPLOAD,
DOWNLOAD, SET_CAL_PAGE, GET_CAL_PAGE, GET_PAG_PROCESSOR_INFO, COPY_CAL_PAGE, FREE_DAQ,
ALLOC_DAQ, ALLOC_ODT, ALLOC_ODT_ENTRY, SET_DAQ_PTR, WRITE_DAQ, SET_DAQ_LIST_MODE,
GET_DAQ_LIST_MODE, START_STOP_DAQ_LIST, START_STOP_SYNCH, GET_DAQ_PROCESSOR_INFO,
GET_DAQ_RESOLUTION_INFO, GET_DAQ_EVENT_INFO, GET_DAQ_CLOCK. Any other command (DOWNLOAD_NEXT,
SHORT_DOWNLOAD, MODIFY_BITS, GET_SEED/UNLOCK, BUILD_CHECKSUM, GET_SEGMENT_INFO, GET_PAGE_INFO,
CLEAR_DAQ_LIST, WRITE_DAQ_MULTIPLE, GET_DAQ_LIST_INFO, STIM, PGM, ...) is answered
ERR_CMD_UNKNOWN. Before CONNECT every other command is ignored (no answer, as the standard
has it). A command shorter than its parameters is ERR_CMD_SYNTAX; the other errors as each
handler says (ERR_OUT_OF_RANGE, ERR_ACCESS_DENIED, ERR_MODE_NOT_VALID, ERR_SEGMENT_NOT_VALID,
ERR_PAGE_NOT_VALID, ERR_SEQUENCE, ERR_DAQ_CONFIG, ERR_DAQ_ACTIVE, ERR_MEMORY_OVERFLOW).

Integer-only, no I/O; the C twin ``firmware_c/xcp.c``.
"""

from __future__ import annotations

from firmware_py.isotp import isotp_padded_length

# --- packet identifiers, command codes, error and event codes (ASAM MCD-1 XCP) ----------------
XCP_PID_RES = 0xFF
XCP_PID_ERR = 0xFE
XCP_PID_EV = 0xFD

XCP_CC_CONNECT = 0xFF
XCP_CC_DISCONNECT = 0xFE
XCP_CC_GET_STATUS = 0xFD
XCP_CC_SYNCH = 0xFC
XCP_CC_GET_COMM_MODE_INFO = 0xFB
XCP_CC_GET_ID = 0xFA
XCP_CC_SET_MTA = 0xF6
XCP_CC_UPLOAD = 0xF5
XCP_CC_SHORT_UPLOAD = 0xF4
XCP_CC_DOWNLOAD = 0xF0
XCP_CC_SET_CAL_PAGE = 0xEB
XCP_CC_GET_CAL_PAGE = 0xEA
XCP_CC_GET_PAG_PROCESSOR_INFO = 0xE9
XCP_CC_COPY_CAL_PAGE = 0xE4
XCP_CC_SET_DAQ_PTR = 0xE2
XCP_CC_WRITE_DAQ = 0xE1
XCP_CC_SET_DAQ_LIST_MODE = 0xE0
XCP_CC_GET_DAQ_LIST_MODE = 0xDF
XCP_CC_START_STOP_DAQ_LIST = 0xDE
XCP_CC_START_STOP_SYNCH = 0xDD
XCP_CC_GET_DAQ_CLOCK = 0xDC
XCP_CC_GET_DAQ_PROCESSOR_INFO = 0xDA
XCP_CC_GET_DAQ_RESOLUTION_INFO = 0xD9
XCP_CC_GET_DAQ_EVENT_INFO = 0xD7
XCP_CC_FREE_DAQ = 0xD6
XCP_CC_ALLOC_DAQ = 0xD5
XCP_CC_ALLOC_ODT = 0xD4
XCP_CC_ALLOC_ODT_ENTRY = 0xD3

XCP_OK = 0x00  # not an error code: the command succeeded
XCP_ERR_CMD_SYNCH = 0x00  # SYNCH's answer (an error packet by the standard)
XCP_ERR_DAQ_ACTIVE = 0x11
XCP_ERR_CMD_UNKNOWN = 0x20
XCP_ERR_CMD_SYNTAX = 0x21
XCP_ERR_OUT_OF_RANGE = 0x22
XCP_ERR_WRITE_PROTECTED = 0x23
XCP_ERR_ACCESS_DENIED = 0x24
XCP_ERR_PAGE_NOT_VALID = 0x26
XCP_ERR_MODE_NOT_VALID = 0x27
XCP_ERR_SEGMENT_NOT_VALID = 0x28
XCP_ERR_SEQUENCE = 0x29
XCP_ERR_DAQ_CONFIG = 0x2A
XCP_ERR_MEMORY_OVERFLOW = 0x30

XCP_EV_DAQ_OVERLOAD = 0x06

# --- the slave's parameters -------------------------------------------------------------------
XCP_MAX_CTO = 64  # a whole CAN FD frame
XCP_DTO_SHIFT = 6  # a DTO's place in the queue: its slot << 6
XCP_MAX_DTO = 1 << XCP_DTO_SHIFT  # 64
XCP_PROTOCOL_VERSION = 1  # major versions in CONNECT's answer
XCP_TRANSPORT_VERSION = 1
XCP_DRIVER_VERSION = 0x10  # GET_COMM_MODE_INFO: 1.0
XCP_RESOURCES = 0x05  # CAL/PAG (0x01) and DAQ (0x04); no STIM, PGM, DBG
XCP_COMM_MODE_BASIC = 0x80  # OPTIONAL (GET_COMM_MODE_INFO); Intel, BYTE granularity, no block mode
XCP_SESSION_DAQ_RUNNING = 0x40  # GET_STATUS' session status bit
XCP_CONNECT_MODE_USER = 0x01  # CONNECT modes 0 (normal) and 1 (user defined) are accepted
XCP_PAD_BYTE = 0x00
XCP_UPLOAD_MAX = XCP_MAX_CTO - 1  # bytes of one UPLOAD / SHORT_UPLOAD answer
XCP_DOWNLOAD_MAX = XCP_MAX_CTO - 2  # bytes of one DOWNLOAD

XCP_PAGE_MODE_ECU = 0x01
XCP_PAGE_MODE_XCP = 0x02
XCP_PAGE_MODE_ALL = 0x80

XCP_EXT_SLAVE = 0xFF  # the address extension of the slave's own bytes (the event channel's name)
XCP_GET_ID_MODE_UPLOAD = 0x00  # GET_ID's mode: the identification is read by UPLOAD at the MTA

XCP_DAQ_LISTS_MAX = 4
XCP_ODTS_MAX = 16  # in all lists
XCP_ENTRIES_MAX = 64  # in all ODTs
XCP_TIMESTAMP_SIZE = 4
XCP_ODT_PAYLOAD_MAX = XCP_MAX_DTO - 1  # bytes after the PID
XCP_ODT_ENTRY_SIZE_MAX = XCP_MAX_DTO - 1 - XCP_TIMESTAMP_SIZE  # fits any ODT, the first one too
XCP_DTO_QUEUE_LEN = 16
XCP_DAQ_PROPERTIES = 0x93  # dynamic (0x01), prescaler (0x02), timestamps (0x10), OVERLOAD_EVENT (0x80)
XCP_DAQ_KEY_BYTE = 0x00  # absolute ODT number, extension free per entry, default optimisation
XCP_TIMESTAMP_MODE = 0x64  # unit 1 ms (6 << 4), not fixed, 4 bytes (4)
XCP_TIMESTAMP_TICKS = 1
XCP_GRANULARITY_DAQ = 1

XCP_EVENT_1MS = 0  # the one event channel: the 1 ms task
XCP_EVENT_CHANNELS = 1
XCP_EVENT_PROPERTIES = 0x84  # DAQ (0x04), consistency per event channel (0x80)
XCP_EVENT_CYCLE = 1
XCP_EVENT_TIME_UNIT = 6  # 1 ms
XCP_EVENT_PRIORITY = 0
XCP_EVENT_NAME_LENGTH = 3  # "1ms" at address 0 of XCP_EXT_SLAVE

# SET_DAQ_LIST_MODE's mode and GET_DAQ_LIST_MODE's current mode (the slave stores the latter)
XCP_DAQ_MODE_SELECTED = 0x01
XCP_DAQ_MODE_TIMESTAMP = 0x10
XCP_DAQ_MODE_RUNNING = 0x40
XCP_START_STOP_STOP = 0
XCP_START_STOP_START = 1
XCP_START_STOP_SELECT = 2
XCP_SYNCH_STOP_ALL = 0
XCP_SYNCH_START_SELECTED = 1
XCP_SYNCH_STOP_SELECTED = 2

# allocation states: what the last allocation command was
XCP_ALLOC_FREE = 0
XCP_ALLOC_DAQ = 1
XCP_ALLOC_ODT = 2
XCP_ALLOC_ENTRY = 3
XCP_NONE = 0xFF  # no DAQ pointer
XCP_EVENT_NONE = 0xFFFF  # a list's event channel before SET_DAQ_LIST_MODE

XCP_E_NULL = -1  # C only: a NULL pointer (nothing changed)
XCP_APP_NOT_SUPPORTED = -1  # get_cal_page: no such segment


class XcpApp:
    """What the slave calls of the application (C: ``xcp_app_t``, a struct of function pointers).

    ``read(addr, ext, n, out, pos)``: 1 after copying the ``n`` bytes at ``addr`` (extension
    ``ext``) into ``out[pos:pos + n]``, 0 when they cannot be read (ERR_ACCESS_DENIED).
    ``write(addr, ext, data, pos, n)``: 1 after writing ``data[pos:pos + n]`` at ``addr``, 0 when
    the bytes cannot be written. ``set_cal_page(segment, page, mode)``: an error code
    (``XCP_OK``; ERR_PAGE_NOT_VALID, ERR_MODE_NOT_VALID, ...) for one segment, ``mode`` the ECU
    and/or XCP bits. ``get_cal_page(segment, mode)``: the page the ECU (mode 0x01) or XCP (0x02)
    accesses, or :data:`XCP_APP_NOT_SUPPORTED`. ``copy_cal_page(src_segment, src_page,
    dst_segment, dst_page)``: an error code. ``get_id(id_type)``: ``(length, addr, ext)`` of the
    identification of that type (GET_ID: 1 the ASAM-MC2 file name without path and extension),
    length 0 when there is none. The slave checks the segment number against ``cal_segments``
    before calling the page functions.
    """

    def read(self, addr: int, ext: int, n: int, out, pos: int) -> int:
        return 0

    def write(self, addr: int, ext: int, data, pos: int, n: int) -> int:
        return 0

    def set_cal_page(self, segment: int, page: int, mode: int) -> int:
        return XCP_ERR_PAGE_NOT_VALID

    def get_cal_page(self, segment: int, mode: int) -> int:
        return XCP_APP_NOT_SUPPORTED

    def copy_cal_page(self, src_segment: int, src_page: int, dst_segment: int, dst_page: int) -> int:
        return XCP_ERR_PAGE_NOT_VALID

    def get_id(self, id_type: int):
        return 0, 0, 0


class XcpConfig:
    """The slave's configuration (``xcp_config_t``)."""

    C_TYPE_NAME = "xcp_config_t"
    C_TYPES = {
        "cal_segments": "uint8_t",  # calibration segments of the application (0..255)
    }
    __slots__ = tuple(C_TYPES)

    def __init__(self, cal_segments: int = 1) -> None:
        self.cal_segments = cal_segments


class XcpSlave:
    """The slave's state (``xcp_slave_t``): the session, the DAQ pool, the response, the DTO queue."""

    C_TYPE_NAME = "xcp_slave_t"
    C_TYPES = {
        "mta_addr": "uint32_t",  # the memory transfer address
        "clock": "uint32_t",  # the last timestamp xcp_event was given (GET_DAQ_CLOCK)
        "entry_addr": f"uint32_t[{XCP_ENTRIES_MAX}]",
        "list_event": f"uint16_t[{XCP_DAQ_LISTS_MAX}]",  # XCP_EVENT_NONE before SET_DAQ_LIST_MODE
        "overload_count": "uint16_t",  # list samples dropped (saturating)
        "read_errors": "uint16_t",  # ODT entries the application could not read while sampling
        "connected": "uint8_t",
        "mta_ext": "uint8_t",
        "cal_segments": "uint8_t",
        "alloc": "uint8_t",  # XCP_ALLOC_*
        "daq_count": "uint8_t",
        "odt_count": "uint8_t",
        "entry_count": "uint8_t",
        "ptr_daq": "uint8_t",  # the DAQ pointer: list, absolute ODT (XCP_NONE: none), absolute entry
        "ptr_odt": "uint8_t",
        "ptr_entry": "uint8_t",
        "list_first_odt": f"uint8_t[{XCP_DAQ_LISTS_MAX}]",
        "list_odts": f"uint8_t[{XCP_DAQ_LISTS_MAX}]",
        "list_mode": f"uint8_t[{XCP_DAQ_LISTS_MAX}]",  # GET_DAQ_LIST_MODE's current mode
        "list_prescaler": f"uint8_t[{XCP_DAQ_LISTS_MAX}]",
        "list_count": f"uint8_t[{XCP_DAQ_LISTS_MAX}]",  # events since the list's last sample
        "list_priority": f"uint8_t[{XCP_DAQ_LISTS_MAX}]",
        "odt_first_entry": f"uint8_t[{XCP_ODTS_MAX}]",
        "odt_entries": f"uint8_t[{XCP_ODTS_MAX}]",
        "entry_ext": f"uint8_t[{XCP_ENTRIES_MAX}]",
        "entry_size": f"uint8_t[{XCP_ENTRIES_MAX}]",  # 0: not written yet
        "resp": f"uint8_t[{XCP_MAX_CTO}]",
        "resp_len": "uint8_t",  # 0: no response pending
        "overload_pending": "uint8_t",  # 1: EV_DAQ_OVERLOAD to send
        "q_head": "uint8_t",
        "q_count": "uint8_t",
        "dto_len": f"uint8_t[{XCP_DTO_QUEUE_LEN}]",
        "dto": f"uint8_t[{XCP_DTO_QUEUE_LEN << XCP_DTO_SHIFT}]",  # frame k at dto[k << XCP_DTO_SHIFT]
    }
    __slots__ = tuple(C_TYPES)

    def __init__(self) -> None:
        self.mta_addr = 0
        self.clock = 0
        self.entry_addr = [0] * XCP_ENTRIES_MAX
        self.list_event = [XCP_EVENT_NONE] * XCP_DAQ_LISTS_MAX
        self.overload_count = 0
        self.read_errors = 0
        self.connected = 0
        self.mta_ext = 0
        self.cal_segments = 0
        self.alloc = XCP_ALLOC_FREE
        self.daq_count = 0
        self.odt_count = 0
        self.entry_count = 0
        self.ptr_daq = XCP_NONE
        self.ptr_odt = XCP_NONE
        self.ptr_entry = XCP_NONE
        self.list_first_odt = [0] * XCP_DAQ_LISTS_MAX
        self.list_odts = [0] * XCP_DAQ_LISTS_MAX
        self.list_mode = [0] * XCP_DAQ_LISTS_MAX
        self.list_prescaler = [1] * XCP_DAQ_LISTS_MAX
        self.list_count = [0] * XCP_DAQ_LISTS_MAX
        self.list_priority = [0] * XCP_DAQ_LISTS_MAX
        self.odt_first_entry = [0] * XCP_ODTS_MAX
        self.odt_entries = [0] * XCP_ODTS_MAX
        self.entry_ext = [0] * XCP_ENTRIES_MAX
        self.entry_size = [0] * XCP_ENTRIES_MAX
        self.resp = [0] * XCP_MAX_CTO
        self.resp_len = 0
        self.overload_pending = 0
        self.q_head = 0
        self.q_count = 0
        self.dto_len = [0] * XCP_DTO_QUEUE_LEN
        self.dto = [0] * (XCP_DTO_QUEUE_LEN << XCP_DTO_SHIFT)


def _get_u16(data, pos: int) -> int:
    return data[pos] | (data[pos + 1] << 8)


def _get_u32(data, pos: int) -> int:
    return data[pos] | (data[pos + 1] << 8) | (data[pos + 2] << 16) | (data[pos + 3] << 24)


def _put_u16(out, pos: int, x: int) -> None:
    out[pos] = x & 0xFF
    out[pos + 1] = (x >> 8) & 0xFF


def _put_u32(out, pos: int, x: int) -> None:
    out[pos] = x & 0xFF
    out[pos + 1] = (x >> 8) & 0xFF
    out[pos + 2] = (x >> 16) & 0xFF
    out[pos + 3] = (x >> 24) & 0xFF


def _event_name_byte(i: int) -> int:
    """Byte ``i`` of the event channel's name "1ms" (conditions, not a table)."""
    if i == 0:
        return 0x31
    if i == 1:
        return 0x6D
    return 0x73


def _read(app, addr: int, ext: int, n: int, out, pos: int) -> int:
    """1 after reading ``n`` bytes at ``addr``/``ext`` into ``out[pos:]`` (the slave's own bytes
    for ``XCP_EXT_SLAVE``, else the application's), 0 when they cannot be read."""
    if ext != XCP_EXT_SLAVE:
        return 1 if app.read(addr, ext, n, out, pos) else 0
    if addr > XCP_EVENT_NAME_LENGTH or n > XCP_EVENT_NAME_LENGTH - addr:
        return 0
    i = 0
    while i < n:
        out[pos + i] = _event_name_byte(addr + i)
        i += 1
    return 1


def _free_daq(slave: XcpSlave) -> None:
    """No lists, ODTs or entries; nothing queued."""
    slave.alloc = XCP_ALLOC_FREE
    slave.daq_count = 0
    slave.odt_count = 0
    slave.entry_count = 0
    slave.ptr_daq = XCP_NONE
    slave.ptr_odt = XCP_NONE
    slave.ptr_entry = XCP_NONE
    k = 0
    while k < XCP_DAQ_LISTS_MAX:
        slave.list_first_odt[k] = 0
        slave.list_odts[k] = 0
        slave.list_mode[k] = 0
        slave.list_event[k] = XCP_EVENT_NONE
        slave.list_prescaler[k] = 1
        slave.list_count[k] = 0
        slave.list_priority[k] = 0
        k += 1
    k = 0
    while k < XCP_ODTS_MAX:
        slave.odt_first_entry[k] = 0
        slave.odt_entries[k] = 0
        k += 1
    k = 0
    while k < XCP_ENTRIES_MAX:
        slave.entry_addr[k] = 0
        slave.entry_ext[k] = 0
        slave.entry_size[k] = 0
        k += 1
    slave.q_head = 0
    slave.q_count = 0
    slave.overload_pending = 0


def xcp_init(slave: XcpSlave, cfg: XcpConfig) -> int:
    """Power-on: disconnected, no DAQ lists, nothing to send; ``XCP_OK``."""
    slave.connected = 0
    slave.mta_addr = 0
    slave.mta_ext = 0
    slave.clock = 0
    slave.overload_count = 0
    slave.read_errors = 0
    slave.cal_segments = cfg.cal_segments & 0xFF
    slave.resp_len = 0
    _free_daq(slave)
    return XCP_OK


def _daq_running(slave: XcpSlave) -> int:
    k = 0
    while k < slave.daq_count:
        if (slave.list_mode[k] & XCP_DAQ_MODE_RUNNING) != 0:
            return 1
        k += 1
    return 0


def _connect(slave: XcpSlave, cmd, n: int, resp) -> int:
    if n < 2:
        return -XCP_ERR_CMD_SYNTAX
    if cmd[1] > XCP_CONNECT_MODE_USER:
        return -XCP_ERR_OUT_OF_RANGE
    slave.connected = 1
    slave.mta_addr = 0
    slave.mta_ext = 0
    _free_daq(slave)
    resp[1] = XCP_RESOURCES
    resp[2] = XCP_COMM_MODE_BASIC
    resp[3] = XCP_MAX_CTO
    _put_u16(resp, 4, XCP_MAX_DTO)
    resp[6] = XCP_PROTOCOL_VERSION
    resp[7] = XCP_TRANSPORT_VERSION
    return 8


def _get_status(slave: XcpSlave, resp) -> int:
    resp[1] = XCP_SESSION_DAQ_RUNNING if _daq_running(slave) != 0 else 0
    resp[2] = 0  # no resource is protected
    resp[3] = 0  # state number (reserved)
    _put_u16(resp, 4, 0)  # session configuration id
    return 6


def _get_comm_mode_info(resp) -> int:
    resp[1] = 0
    resp[2] = 0  # COMM_MODE_OPTIONAL: no master block mode, no interleaved mode
    resp[3] = 0
    resp[4] = 0  # MAX_BS
    resp[5] = 0  # MIN_ST
    resp[6] = 0  # QUEUE_SIZE
    resp[7] = XCP_DRIVER_VERSION
    return 8


def _get_id(slave: XcpSlave, app, cmd, n: int, resp) -> int:
    if n < 2:
        return -XCP_ERR_CMD_SYNTAX
    length, addr, ext = app.get_id(cmd[1])
    if length > 0:
        slave.mta_addr = addr & 0xFFFFFFFF
        slave.mta_ext = ext & 0xFF
    resp[1] = XCP_GET_ID_MODE_UPLOAD
    resp[2] = 0
    resp[3] = 0
    _put_u32(resp, 4, length)
    return 8


def _set_mta(slave: XcpSlave, cmd, n: int) -> int:
    if n < 8:
        return -XCP_ERR_CMD_SYNTAX
    slave.mta_ext = cmd[3]
    slave.mta_addr = _get_u32(cmd, 4)
    return 1


def _upload(slave: XcpSlave, app, size: int, resp) -> int:
    """``size`` bytes at the MTA into the answer, the MTA moved past them."""
    if size < 1 or size > XCP_UPLOAD_MAX:
        return -XCP_ERR_OUT_OF_RANGE
    if _read(app, slave.mta_addr, slave.mta_ext, size, resp, 1) == 0:
        return -XCP_ERR_ACCESS_DENIED
    slave.mta_addr = (slave.mta_addr + size) & 0xFFFFFFFF
    return 1 + size


def _short_upload(slave: XcpSlave, app, cmd, n: int, resp) -> int:
    if n < 8:
        return -XCP_ERR_CMD_SYNTAX
    size = cmd[1]
    if size < 1 or size > XCP_UPLOAD_MAX:
        return -XCP_ERR_OUT_OF_RANGE
    slave.mta_ext = cmd[3]
    slave.mta_addr = _get_u32(cmd, 4)
    return _upload(slave, app, size, resp)


def _download(slave: XcpSlave, app, cmd, n: int) -> int:
    if n < 2:
        return -XCP_ERR_CMD_SYNTAX
    size = cmd[1]
    if size < 1 or size > XCP_DOWNLOAD_MAX:
        return -XCP_ERR_OUT_OF_RANGE
    if n < 2 + size:
        return -XCP_ERR_CMD_SYNTAX
    if slave.mta_ext == XCP_EXT_SLAVE or app.write(slave.mta_addr, slave.mta_ext, cmd, 2, size) == 0:
        return -XCP_ERR_ACCESS_DENIED
    slave.mta_addr = (slave.mta_addr + size) & 0xFFFFFFFF
    return 1


def _set_cal_page(slave: XcpSlave, app, cmd, n: int) -> int:
    if n < 4:
        return -XCP_ERR_CMD_SYNTAX
    mode = cmd[1]
    access = mode & (XCP_PAGE_MODE_ECU | XCP_PAGE_MODE_XCP)
    if access == 0 or (mode & ~(XCP_PAGE_MODE_ECU | XCP_PAGE_MODE_XCP | XCP_PAGE_MODE_ALL)) != 0:
        return -XCP_ERR_MODE_NOT_VALID
    if (mode & XCP_PAGE_MODE_ALL) == 0:
        if cmd[2] >= slave.cal_segments:
            return -XCP_ERR_SEGMENT_NOT_VALID
        err = app.set_cal_page(cmd[2], cmd[3], access)
        return -err if err != XCP_OK else 1
    segment = 0
    while segment < slave.cal_segments:
        err = app.set_cal_page(segment, cmd[3], access)
        if err != XCP_OK:
            return -err
        segment += 1
    return 1


def _get_cal_page(slave: XcpSlave, app, cmd, n: int, resp) -> int:
    if n < 3:
        return -XCP_ERR_CMD_SYNTAX
    if cmd[1] != XCP_PAGE_MODE_ECU and cmd[1] != XCP_PAGE_MODE_XCP:
        return -XCP_ERR_MODE_NOT_VALID
    if cmd[2] >= slave.cal_segments:
        return -XCP_ERR_SEGMENT_NOT_VALID
    page = app.get_cal_page(cmd[2], cmd[1])
    if page < 0 or page > 0xFF:
        return -XCP_ERR_SEGMENT_NOT_VALID
    resp[1] = 0
    resp[2] = 0
    resp[3] = page
    return 4


def _copy_cal_page(slave: XcpSlave, app, cmd, n: int) -> int:
    if n < 5:
        return -XCP_ERR_CMD_SYNTAX
    if cmd[1] >= slave.cal_segments or cmd[3] >= slave.cal_segments:
        return -XCP_ERR_SEGMENT_NOT_VALID
    err = app.copy_cal_page(cmd[1], cmd[2], cmd[3], cmd[4])
    return -err if err != XCP_OK else 1


def _alloc_daq(slave: XcpSlave, cmd, n: int) -> int:
    if n < 4:
        return -XCP_ERR_CMD_SYNTAX
    if _daq_running(slave) != 0:
        return -XCP_ERR_DAQ_ACTIVE
    if slave.alloc != XCP_ALLOC_FREE:
        return -XCP_ERR_SEQUENCE
    count = _get_u16(cmd, 2)
    if count == 0:
        return -XCP_ERR_OUT_OF_RANGE
    if count > XCP_DAQ_LISTS_MAX:
        return -XCP_ERR_MEMORY_OVERFLOW
    slave.daq_count = count
    slave.alloc = XCP_ALLOC_DAQ
    return 1


def _alloc_odt(slave: XcpSlave, cmd, n: int) -> int:
    if n < 5:
        return -XCP_ERR_CMD_SYNTAX
    if _daq_running(slave) != 0:
        return -XCP_ERR_DAQ_ACTIVE
    if slave.alloc != XCP_ALLOC_DAQ and slave.alloc != XCP_ALLOC_ODT:
        return -XCP_ERR_SEQUENCE
    daq = _get_u16(cmd, 2)
    count = cmd[4]
    if daq >= slave.daq_count or count == 0:
        return -XCP_ERR_OUT_OF_RANGE
    if slave.list_odts[daq] != 0:
        return -XCP_ERR_SEQUENCE
    if count > XCP_ODTS_MAX - slave.odt_count:
        return -XCP_ERR_MEMORY_OVERFLOW
    slave.list_first_odt[daq] = slave.odt_count
    slave.list_odts[daq] = count
    slave.odt_count += count
    slave.alloc = XCP_ALLOC_ODT
    return 1


def _alloc_odt_entry(slave: XcpSlave, cmd, n: int) -> int:
    if n < 6:
        return -XCP_ERR_CMD_SYNTAX
    if _daq_running(slave) != 0:
        return -XCP_ERR_DAQ_ACTIVE
    if slave.alloc != XCP_ALLOC_ODT and slave.alloc != XCP_ALLOC_ENTRY:
        return -XCP_ERR_SEQUENCE
    daq = _get_u16(cmd, 2)
    if daq >= slave.daq_count or cmd[4] >= slave.list_odts[daq] or cmd[5] == 0:
        return -XCP_ERR_OUT_OF_RANGE
    odt = slave.list_first_odt[daq] + cmd[4]
    if slave.odt_entries[odt] != 0:
        return -XCP_ERR_SEQUENCE
    if cmd[5] > XCP_ENTRIES_MAX - slave.entry_count:
        return -XCP_ERR_MEMORY_OVERFLOW
    slave.odt_first_entry[odt] = slave.entry_count
    slave.odt_entries[odt] = cmd[5]
    slave.entry_count += cmd[5]
    slave.alloc = XCP_ALLOC_ENTRY
    return 1


def _set_daq_ptr(slave: XcpSlave, cmd, n: int) -> int:
    if n < 6:
        return -XCP_ERR_CMD_SYNTAX
    daq = _get_u16(cmd, 2)
    if daq >= slave.daq_count or cmd[4] >= slave.list_odts[daq]:
        return -XCP_ERR_OUT_OF_RANGE
    odt = slave.list_first_odt[daq] + cmd[4]
    if cmd[5] >= slave.odt_entries[odt]:
        return -XCP_ERR_OUT_OF_RANGE
    if (slave.list_mode[daq] & XCP_DAQ_MODE_RUNNING) != 0:
        return -XCP_ERR_DAQ_ACTIVE
    slave.ptr_daq = daq
    slave.ptr_odt = odt
    slave.ptr_entry = slave.odt_first_entry[odt] + cmd[5]
    return 1


def _odt_size(slave: XcpSlave, odt: int, skip: int) -> int:
    """The bytes of the ODT's entries, entry ``skip`` (absolute) left out."""
    total = 0
    e = slave.odt_first_entry[odt]
    end = e + slave.odt_entries[odt]
    while e < end:
        if e != skip:
            total += slave.entry_size[e]
        e += 1
    return total


def _write_daq(slave: XcpSlave, app, cmd, n: int, resp) -> int:
    if n < 8:
        return -XCP_ERR_CMD_SYNTAX
    if slave.ptr_odt == XCP_NONE:
        return -XCP_ERR_SEQUENCE
    odt = slave.ptr_odt
    entry = slave.ptr_entry
    if entry >= slave.odt_first_entry[odt] + slave.odt_entries[odt]:
        return -XCP_ERR_OUT_OF_RANGE  # past the ODT's last entry
    if (slave.list_mode[slave.ptr_daq] & XCP_DAQ_MODE_RUNNING) != 0:
        return -XCP_ERR_DAQ_ACTIVE
    size = cmd[2]
    if cmd[1] != 0xFF or size < 1 or size > XCP_ODT_ENTRY_SIZE_MAX:
        return -XCP_ERR_OUT_OF_RANGE
    if _odt_size(slave, odt, entry) + size > XCP_ODT_PAYLOAD_MAX:
        return -XCP_ERR_DAQ_CONFIG
    addr = _get_u32(cmd, 4)
    if _read(app, addr, cmd[3], size, resp, 1) == 0:  # the answer's buffer as scratch
        return -XCP_ERR_ACCESS_DENIED
    slave.entry_addr[entry] = addr
    slave.entry_ext[entry] = cmd[3]
    slave.entry_size[entry] = size
    slave.ptr_entry = entry + 1
    return 1


def _set_daq_list_mode(slave: XcpSlave, cmd, n: int) -> int:
    if n < 8:
        return -XCP_ERR_CMD_SYNTAX
    daq = _get_u16(cmd, 2)
    if daq >= slave.daq_count:
        return -XCP_ERR_OUT_OF_RANGE
    if (slave.list_mode[daq] & XCP_DAQ_MODE_RUNNING) != 0:
        return -XCP_ERR_DAQ_ACTIVE
    if (cmd[1] & ~XCP_DAQ_MODE_TIMESTAMP) != 0:
        return -XCP_ERR_MODE_NOT_VALID  # alternating, STIM, DTO counter, PID_OFF: not supported
    if _get_u16(cmd, 4) >= XCP_EVENT_CHANNELS or cmd[6] == 0:
        return -XCP_ERR_OUT_OF_RANGE
    slave.list_mode[daq] = (slave.list_mode[daq] & XCP_DAQ_MODE_SELECTED) | cmd[1]
    slave.list_event[daq] = _get_u16(cmd, 4)
    slave.list_prescaler[daq] = cmd[6]
    slave.list_priority[daq] = cmd[7]
    return 1


def _get_daq_list_mode(slave: XcpSlave, cmd, n: int, resp) -> int:
    if n < 4:
        return -XCP_ERR_CMD_SYNTAX
    daq = _get_u16(cmd, 2)
    if daq >= slave.daq_count:
        return -XCP_ERR_OUT_OF_RANGE
    resp[1] = slave.list_mode[daq]
    resp[2] = 0
    resp[3] = 0
    _put_u16(resp, 4, slave.list_event[daq])
    resp[6] = slave.list_prescaler[daq]
    resp[7] = slave.list_priority[daq]
    return 8


def _list_config_ok(slave: XcpSlave, daq: int) -> int:
    """1 when the list can run: ODTs, an event channel, every entry written, the first ODT's
    entries with the timestamp within a DTO."""
    if slave.list_odts[daq] == 0 or slave.list_event[daq] == XCP_EVENT_NONE:
        return 0
    odt = slave.list_first_odt[daq]
    end = odt + slave.list_odts[daq]
    while odt < end:
        if slave.odt_entries[odt] == 0:
            return 0
        e = slave.odt_first_entry[odt]
        last = e + slave.odt_entries[odt]
        while e < last:
            if slave.entry_size[e] == 0:
                return 0
            e += 1
        odt += 1
    if (slave.list_mode[daq] & XCP_DAQ_MODE_TIMESTAMP) != 0:
        if _odt_size(slave, slave.list_first_odt[daq], XCP_NONE) + XCP_TIMESTAMP_SIZE > XCP_ODT_PAYLOAD_MAX:
            return 0
    return 1


def _start_stop_daq_list(slave: XcpSlave, cmd, n: int, resp) -> int:
    if n < 4:
        return -XCP_ERR_CMD_SYNTAX
    mode = cmd[1]
    daq = _get_u16(cmd, 2)
    if mode > XCP_START_STOP_SELECT:
        return -XCP_ERR_MODE_NOT_VALID
    if daq >= slave.daq_count:
        return -XCP_ERR_OUT_OF_RANGE
    if mode == XCP_START_STOP_STOP:
        slave.list_mode[daq] &= ~(XCP_DAQ_MODE_RUNNING | XCP_DAQ_MODE_SELECTED) & 0xFF
    else:
        if _list_config_ok(slave, daq) == 0:
            return -XCP_ERR_DAQ_CONFIG
        if mode == XCP_START_STOP_START:
            slave.list_mode[daq] |= XCP_DAQ_MODE_RUNNING
            slave.list_count[daq] = 0
        else:
            slave.list_mode[daq] |= XCP_DAQ_MODE_SELECTED
    resp[1] = slave.list_first_odt[daq]  # FIRST_PID
    return 2


def _start_stop_synch(slave: XcpSlave, cmd, n: int) -> int:
    if n < 2:
        return -XCP_ERR_CMD_SYNTAX
    mode = cmd[1]
    if mode > XCP_SYNCH_STOP_SELECTED:
        return -XCP_ERR_MODE_NOT_VALID
    k = 0
    while k < slave.daq_count:
        m = slave.list_mode[k]
        if mode == XCP_SYNCH_STOP_ALL:
            m &= ~(XCP_DAQ_MODE_RUNNING | XCP_DAQ_MODE_SELECTED) & 0xFF
        elif (m & XCP_DAQ_MODE_SELECTED) != 0:
            if mode == XCP_SYNCH_START_SELECTED:
                m |= XCP_DAQ_MODE_RUNNING
                slave.list_count[k] = 0
            else:
                m &= ~XCP_DAQ_MODE_RUNNING & 0xFF
            m &= ~XCP_DAQ_MODE_SELECTED & 0xFF
        slave.list_mode[k] = m
        k += 1
    return 1


def _get_daq_processor_info(resp) -> int:
    resp[1] = XCP_DAQ_PROPERTIES
    _put_u16(resp, 2, XCP_DAQ_LISTS_MAX)
    _put_u16(resp, 4, XCP_EVENT_CHANNELS)
    resp[6] = 0  # MIN_DAQ: no predefined lists
    resp[7] = XCP_DAQ_KEY_BYTE
    return 8


def _get_daq_resolution_info(resp) -> int:
    resp[1] = XCP_GRANULARITY_DAQ
    resp[2] = XCP_ODT_ENTRY_SIZE_MAX
    resp[3] = XCP_GRANULARITY_DAQ  # STIM: granularity 1, no entries (no STIM)
    resp[4] = 0
    resp[5] = XCP_TIMESTAMP_MODE
    _put_u16(resp, 6, XCP_TIMESTAMP_TICKS)
    return 8


def _get_daq_event_info(slave: XcpSlave, cmd, n: int, resp) -> int:
    if n < 4:
        return -XCP_ERR_CMD_SYNTAX
    if _get_u16(cmd, 2) >= XCP_EVENT_CHANNELS:
        return -XCP_ERR_OUT_OF_RANGE
    slave.mta_addr = 0  # the name, for UPLOAD
    slave.mta_ext = XCP_EXT_SLAVE
    resp[1] = XCP_EVENT_PROPERTIES
    resp[2] = XCP_DAQ_LISTS_MAX  # MAX_DAQ_LIST
    resp[3] = XCP_EVENT_NAME_LENGTH
    resp[4] = XCP_EVENT_CYCLE
    resp[5] = XCP_EVENT_TIME_UNIT
    resp[6] = XCP_EVENT_PRIORITY
    return 7


def _get_daq_clock(slave: XcpSlave, resp) -> int:
    resp[1] = 0
    resp[2] = 0  # TRIGGER_INFO (legacy format)
    resp[3] = 0  # PAYLOAD_FMT
    _put_u32(resp, 4, slave.clock)
    return 8


def _command(slave: XcpSlave, app, cmd, n: int, resp) -> int:
    """A connected slave's command: the answer's length (PID not yet written), or -error."""
    pid = cmd[0]
    if pid == XCP_CC_DISCONNECT:
        slave.connected = 0
        _free_daq(slave)
        return 1
    if pid == XCP_CC_GET_STATUS:
        return _get_status(slave, resp)
    if pid == XCP_CC_SYNCH:
        return -XCP_ERR_CMD_SYNCH
    if pid == XCP_CC_GET_COMM_MODE_INFO:
        return _get_comm_mode_info(resp)
    if pid == XCP_CC_GET_ID:
        return _get_id(slave, app, cmd, n, resp)
    if pid == XCP_CC_SET_MTA:
        return _set_mta(slave, cmd, n)
    if pid == XCP_CC_UPLOAD:
        if n < 2:
            return -XCP_ERR_CMD_SYNTAX
        return _upload(slave, app, cmd[1], resp)
    if pid == XCP_CC_SHORT_UPLOAD:
        return _short_upload(slave, app, cmd, n, resp)
    if pid == XCP_CC_DOWNLOAD:
        return _download(slave, app, cmd, n)
    if pid == XCP_CC_SET_CAL_PAGE:
        return _set_cal_page(slave, app, cmd, n)
    if pid == XCP_CC_GET_CAL_PAGE:
        return _get_cal_page(slave, app, cmd, n, resp)
    if pid == XCP_CC_GET_PAG_PROCESSOR_INFO:
        resp[1] = slave.cal_segments
        resp[2] = 0  # PAG_PROPERTIES: no freeze
        return 3
    if pid == XCP_CC_COPY_CAL_PAGE:
        return _copy_cal_page(slave, app, cmd, n)
    if pid == XCP_CC_FREE_DAQ:
        _free_daq(slave)
        return 1
    if pid == XCP_CC_ALLOC_DAQ:
        return _alloc_daq(slave, cmd, n)
    if pid == XCP_CC_ALLOC_ODT:
        return _alloc_odt(slave, cmd, n)
    if pid == XCP_CC_ALLOC_ODT_ENTRY:
        return _alloc_odt_entry(slave, cmd, n)
    if pid == XCP_CC_SET_DAQ_PTR:
        return _set_daq_ptr(slave, cmd, n)
    if pid == XCP_CC_WRITE_DAQ:
        return _write_daq(slave, app, cmd, n, resp)
    if pid == XCP_CC_SET_DAQ_LIST_MODE:
        return _set_daq_list_mode(slave, cmd, n)
    if pid == XCP_CC_GET_DAQ_LIST_MODE:
        return _get_daq_list_mode(slave, cmd, n, resp)
    if pid == XCP_CC_START_STOP_DAQ_LIST:
        return _start_stop_daq_list(slave, cmd, n, resp)
    if pid == XCP_CC_START_STOP_SYNCH:
        return _start_stop_synch(slave, cmd, n)
    if pid == XCP_CC_GET_DAQ_CLOCK:
        return _get_daq_clock(slave, resp)
    if pid == XCP_CC_GET_DAQ_PROCESSOR_INFO:
        return _get_daq_processor_info(resp)
    if pid == XCP_CC_GET_DAQ_RESOLUTION_INFO:
        return _get_daq_resolution_info(resp)
    if pid == XCP_CC_GET_DAQ_EVENT_INFO:
        return _get_daq_event_info(slave, cmd, n, resp)
    return -XCP_ERR_CMD_UNKNOWN


def xcp_rx_frame(slave: XcpSlave, app, data, n: int) -> int:
    """Handle the command in the frame ``data[:n]`` (its padding included) and keep its answer
    for :func:`xcp_tx_frame` (a response or an error packet; none before CONNECT or for an
    empty frame), in place of an answer not yet taken (the master waits for each answer before
    its next command). Returns the answer's length (0: none)."""
    if n < 1:
        return 0
    resp = slave.resp
    if data[0] == XCP_CC_CONNECT:
        length = _connect(slave, data, n, resp)
    elif slave.connected == 0:
        return 0
    elif n > XCP_MAX_CTO:
        length = -XCP_ERR_CMD_SYNTAX
    else:
        length = _command(slave, app, data, n, resp)
    if length > 0:
        resp[0] = XCP_PID_RES
    else:
        resp[0] = XCP_PID_ERR
        resp[1] = -length
        length = 2
    slave.resp_len = length
    return length


def xcp_event(slave: XcpSlave, app, event: int, timestamp: int) -> None:
    """One run of event channel ``event`` at ``timestamp`` (the 1 ms task's counter, after the
    control step): each running list of the event whose prescaler is due is sampled into DTOs,
    one per ODT, PID the absolute ODT number, the timestamp (4 bytes, Intel) after the first
    ODT's PID if the list has TIMESTAMP. A sample that does not fit the queue whole is dropped
    and the overload signalled."""
    slave.clock = timestamp & 0xFFFFFFFF
    k = 0
    while k < slave.daq_count:
        if (slave.list_mode[k] & XCP_DAQ_MODE_RUNNING) != 0 and slave.list_event[k] == event:
            slave.list_count[k] += 1
            if slave.list_count[k] >= slave.list_prescaler[k]:
                slave.list_count[k] = 0
                _sample_list(slave, app, k)
        k += 1


def _sample_list(slave: XcpSlave, app, daq: int) -> None:
    odts = slave.list_odts[daq]
    if odts > XCP_DTO_QUEUE_LEN - slave.q_count:
        if slave.overload_count < 0xFFFF:
            slave.overload_count += 1
        slave.overload_pending = 1
        return
    odt = slave.list_first_odt[daq]
    end = odt + odts
    while odt < end:
        slot = slave.q_head + slave.q_count
        if slot >= XCP_DTO_QUEUE_LEN:
            slot -= XCP_DTO_QUEUE_LEN
        base = slot << XCP_DTO_SHIFT
        dto = slave.dto
        dto[base] = odt
        pos = 1
        if odt == slave.list_first_odt[daq] and (slave.list_mode[daq] & XCP_DAQ_MODE_TIMESTAMP) != 0:
            _put_u32(dto, base + 1, slave.clock)
            pos = 1 + XCP_TIMESTAMP_SIZE
        e = slave.odt_first_entry[odt]
        last = e + slave.odt_entries[odt]
        while e < last:
            size = slave.entry_size[e]
            if _read(app, slave.entry_addr[e], slave.entry_ext[e], size, dto, base + pos) == 0:
                i = 0
                while i < size:
                    dto[base + pos + i] = 0
                    i += 1
                if slave.read_errors < 0xFFFF:
                    slave.read_errors += 1
            pos += size
            e += 1
        slave.dto_len[slot] = pos
        slave.q_count += 1
        odt += 1


def _pad(out, n: int) -> int:
    length = isotp_padded_length(n)
    i = n
    while i < length:
        out[i] = XCP_PAD_BYTE
        i += 1
    return length


def xcp_tx_frame(slave: XcpSlave, out) -> int:
    """The next frame to send into ``out`` (64 bytes): the pending answer, then EV_DAQ_OVERLOAD,
    then the oldest DTO; its length padded to a CAN FD length, 0 when there is nothing."""
    if slave.resp_len > 0:
        n = slave.resp_len
        i = 0
        while i < n:
            out[i] = slave.resp[i]
            i += 1
        slave.resp_len = 0
        return _pad(out, n)
    if slave.overload_pending != 0:
        slave.overload_pending = 0
        out[0] = XCP_PID_EV
        out[1] = XCP_EV_DAQ_OVERLOAD
        return _pad(out, 2)
    if slave.q_count == 0:
        return 0
    base = slave.q_head << XCP_DTO_SHIFT
    n = slave.dto_len[slave.q_head]
    i = 0
    while i < n:
        out[i] = slave.dto[base + i]
        i += 1
    slave.q_head += 1
    if slave.q_head >= XCP_DTO_QUEUE_LEN:
        slave.q_head = 0
    slave.q_count -= 1
    return _pad(out, n)
