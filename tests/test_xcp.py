"""The XCP slave (``firmware_py/xcp.py``) command by command on the test application
(``tests/xcp_app.py``): every positive answer byte for byte, each error it gives, the DAQ pool's
allocation sequence, sampling (PIDs, timestamps, prescalers, values tick by tick), the DTO
queue's overload, page switching, and random command frames (hypothesis)."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from xcp_app import CAL_BASE, ID_ADDR, ID_NAME, RAM_BASE, RAM_SIZE, XcpTestApp, reference_byte

from firmware_py import xcp as x
from firmware_py.isotp import isotp_can_dl_ok, isotp_padded_length

ERROR_CODES = {
    value for name, value in vars(x).items() if name.startswith("XCP_ERR_") and isinstance(value, int)
}


class Session:
    def __init__(self, connect: bool = True) -> None:
        self.slave = x.XcpSlave()
        self.app = XcpTestApp()
        assert x.xcp_init(self.slave, x.XcpConfig(1)) == x.XCP_OK
        if connect:
            self.ok(x.XCP_CC_CONNECT, 0)

    def send(self, *cmd) -> bytes:
        """The frame answering ``cmd`` (padded), b"" for none; nothing else may be pending."""
        data = list(cmd)
        x.xcp_rx_frame(self.slave, self.app, data, len(data))
        return self.tx()

    def tx(self) -> bytes:
        out = [0] * x.XCP_MAX_CTO
        n = x.xcp_tx_frame(self.slave, out)
        return bytes(out[:n])

    def drain(self) -> list[bytes]:
        frames = []
        while frame := self.tx():
            frames.append(frame)
        return frames

    def ok(self, *cmd) -> bytes:
        frame = self.send(*cmd)
        assert frame[:1] == b"\xff", f"{bytes(cmd).hex()} -> {frame.hex()}"
        return frame

    def err(self, *cmd) -> int:
        frame = self.send(*cmd)
        assert frame[:1] == b"\xfe", f"{bytes(cmd).hex()} -> {frame.hex()}"
        return frame[1]

    def set_mta(self, addr: int, ext: int = 0) -> None:
        self.ok(x.XCP_CC_SET_MTA, 0, 0, ext, *struct.pack("<I", addr))

    def upload(self, n: int) -> bytes:
        return self.ok(x.XCP_CC_UPLOAD, n)[1 : 1 + n]

    def daq(self, lists) -> None:
        """Allocate and write ``lists``: per list its ODTs, per ODT its entries ``(addr, size)``."""
        self.ok(x.XCP_CC_FREE_DAQ)
        self.ok(x.XCP_CC_ALLOC_DAQ, 0, *struct.pack("<H", len(lists)))
        for d, odts in enumerate(lists):
            self.ok(x.XCP_CC_ALLOC_ODT, 0, *struct.pack("<H", d), len(odts))
        for d, odts in enumerate(lists):
            for o, entries in enumerate(odts):
                self.ok(x.XCP_CC_ALLOC_ODT_ENTRY, 0, *struct.pack("<H", d), o, len(entries))
        for d, odts in enumerate(lists):
            for o, entries in enumerate(odts):
                self.ok(x.XCP_CC_SET_DAQ_PTR, 0, *struct.pack("<H", d), o, 0)
                for addr, size in entries:
                    self.ok(x.XCP_CC_WRITE_DAQ, 0xFF, size, 0, *struct.pack("<I", addr))

    def mode(self, daq: int, mode: int, prescaler: int = 1, event: int = 0) -> None:
        self.ok(x.XCP_CC_SET_DAQ_LIST_MODE, mode, *struct.pack("<HH", daq, event), prescaler, 0)

    def event(self, timestamp: int) -> None:
        x.xcp_event(self.slave, self.app, x.XCP_EVENT_1MS, timestamp)


def padded(*data) -> bytes:
    raw = bytes(data)
    return raw + bytes(isotp_padded_length(len(raw)) - len(raw))


def test_connect_and_the_session_commands_answer_the_chosen_parameters():
    s = Session(connect=False)
    assert s.send(x.XCP_CC_GET_STATUS) == b""  # not connected: ignored
    assert s.send(x.XCP_CC_CONNECT, 0) == bytes([0xFF, 0x05, 0x80, 64, 64, 0, 1, 1])
    assert s.send(x.XCP_CC_CONNECT, 1)[:1] == b"\xff"  # user-defined mode, and again while connected
    assert s.send(x.XCP_CC_GET_STATUS) == padded(0xFF, 0, 0, 0, 0, 0)
    assert s.send(x.XCP_CC_SYNCH) == padded(0xFE, x.XCP_ERR_CMD_SYNCH)
    assert s.send(x.XCP_CC_GET_COMM_MODE_INFO) == bytes([0xFF, 0, 0, 0, 0, 0, 0, 0x10])
    assert s.send(x.XCP_CC_GET_PAG_PROCESSOR_INFO) == padded(0xFF, 1, 0)
    assert s.send(x.XCP_CC_DISCONNECT) == padded(0xFF)
    assert s.send(x.XCP_CC_GET_STATUS) == b""
    assert s.send(x.XCP_CC_CONNECT, 2) == padded(0xFE, x.XCP_ERR_OUT_OF_RANGE)
    assert s.send(x.XCP_CC_CONNECT) == padded(0xFE, x.XCP_ERR_CMD_SYNTAX)
    assert s.slave.connected == 0
    assert s.send() == b"" and s.slave.resp_len == 0


#: DOWNLOAD_NEXT, SHORT_DOWNLOAD, MODIFY_BITS, GET_SEED, UNLOCK, BUILD_CHECKSUM, GET_SEGMENT_INFO,
#: GET_PAGE_INFO, CLEAR_DAQ_LIST, WRITE_DAQ_MULTIPLE, GET_DAQ_LIST_INFO, PROGRAM_START, and 0x00.
UNSUPPORTED = (0xEF, 0xED, 0xEC, 0xF8, 0xF7, 0xF3, 0xE8, 0xE7, 0xE3, 0xC7, 0xD8, 0xD2, 0x00)


@pytest.mark.parametrize("code", UNSUPPORTED)
def test_commands_not_supported_are_cmd_unknown(code):
    assert Session().err(code, 0, 0, 0, 0, 0, 0, 0) == x.XCP_ERR_CMD_UNKNOWN


#: Each command with parameters and its length: one byte less is ERR_CMD_SYNTAX.
LENGTHS = {
    x.XCP_CC_GET_ID: 2,
    x.XCP_CC_SET_MTA: 8,
    x.XCP_CC_UPLOAD: 2,
    x.XCP_CC_SHORT_UPLOAD: 8,
    x.XCP_CC_DOWNLOAD: 2,
    x.XCP_CC_SET_CAL_PAGE: 4,
    x.XCP_CC_GET_CAL_PAGE: 3,
    x.XCP_CC_COPY_CAL_PAGE: 5,
    x.XCP_CC_ALLOC_DAQ: 4,
    x.XCP_CC_ALLOC_ODT: 5,
    x.XCP_CC_ALLOC_ODT_ENTRY: 6,
    x.XCP_CC_SET_DAQ_PTR: 6,
    x.XCP_CC_WRITE_DAQ: 8,
    x.XCP_CC_SET_DAQ_LIST_MODE: 8,
    x.XCP_CC_GET_DAQ_LIST_MODE: 4,
    x.XCP_CC_START_STOP_DAQ_LIST: 4,
    x.XCP_CC_START_STOP_SYNCH: 2,
    x.XCP_CC_GET_DAQ_EVENT_INFO: 4,
}


@pytest.mark.parametrize(("code", "length"), LENGTHS.items(), ids=[f"{c:02x}" for c in LENGTHS])
def test_a_command_short_of_its_parameters_is_cmd_syntax(code, length):
    assert Session().err(code, *bytes(length - 2)) == x.XCP_ERR_CMD_SYNTAX


def test_a_frame_longer_than_max_cto_is_cmd_syntax():
    assert Session().err(x.XCP_CC_GET_STATUS, *bytes(x.XCP_MAX_CTO)) == x.XCP_ERR_CMD_SYNTAX


def test_get_id_gives_the_name_by_upload():
    s = Session()
    frame = s.ok(x.XCP_CC_GET_ID, 1)
    assert frame == bytes([0xFF, x.XCP_GET_ID_MODE_UPLOAD, 0, 0, *struct.pack("<I", len(ID_NAME))])
    assert (s.slave.mta_addr, s.slave.mta_ext) == (ID_ADDR, 0)
    assert s.upload(len(ID_NAME)) == ID_NAME
    assert s.ok(x.XCP_CC_GET_ID, 0)[4:8] == bytes(4)  # no ASCII text: length 0


def test_set_mta_upload_and_short_upload():
    s = Session()
    s.app.ram[:80] = bytes(range(80))
    s.set_mta(RAM_BASE + 3)
    assert s.upload(5) == bytes(range(3, 8))
    assert s.upload(63) == bytes(range(8, 71))  # the MTA moved on
    assert s.slave.mta_addr == RAM_BASE + 71
    for n in (0, 64):
        assert s.err(x.XCP_CC_UPLOAD, n) == x.XCP_ERR_OUT_OF_RANGE
    s.set_mta(RAM_BASE + RAM_SIZE - 2)
    assert s.err(x.XCP_CC_UPLOAD, 3) == x.XCP_ERR_ACCESS_DENIED
    assert s.slave.mta_addr == RAM_BASE + RAM_SIZE - 2  # unchanged by the failure
    s.set_mta(RAM_BASE, ext=1)
    assert s.err(x.XCP_CC_UPLOAD, 1) == x.XCP_ERR_ACCESS_DENIED
    frame = s.ok(x.XCP_CC_SHORT_UPLOAD, 4, 0, 0, *struct.pack("<I", RAM_BASE + 10))
    assert frame[1:5] == bytes(range(10, 14)) and s.slave.mta_addr == RAM_BASE + 14
    assert s.err(x.XCP_CC_SHORT_UPLOAD, 64, 0, 0, *struct.pack("<I", RAM_BASE)) == x.XCP_ERR_OUT_OF_RANGE
    assert s.err(x.XCP_CC_SHORT_UPLOAD, 1, 0, 0, *struct.pack("<I", 0x40000000)) == x.XCP_ERR_ACCESS_DENIED


def test_download_then_upload_back():
    s = Session()
    data = bytes(range(100, 162))  # 62 bytes: a whole frame
    s.set_mta(RAM_BASE + 0x100)
    assert s.send(x.XCP_CC_DOWNLOAD, len(data), *data) == padded(0xFF)
    assert s.ok(x.XCP_CC_DOWNLOAD, 2, 0xAA, 0xBB, 0xCC, 0xCC)  # padding after the data is ignored
    s.set_mta(RAM_BASE + 0x100)
    assert s.upload(63) == data + b"\xaa"
    assert s.err(x.XCP_CC_DOWNLOAD, 4, 1, 2, 3) == x.XCP_ERR_CMD_SYNTAX  # fewer bytes than it says
    assert s.err(x.XCP_CC_DOWNLOAD, 63, *bytes(63)[:62]) == x.XCP_ERR_OUT_OF_RANGE
    assert s.err(x.XCP_CC_DOWNLOAD, 0) == x.XCP_ERR_OUT_OF_RANGE
    s.set_mta(0x40000000)
    assert s.err(x.XCP_CC_DOWNLOAD, 1, 7) == x.XCP_ERR_ACCESS_DENIED


def test_pages_switch_between_the_working_and_the_reference_page():
    s = Session()
    s.set_mta(CAL_BASE)
    assert s.ok(x.XCP_CC_DOWNLOAD, 2, 0x11, 0x22)  # the working page
    s.set_mta(CAL_BASE)
    assert s.upload(3) == bytes([0x11, 0x22, reference_byte(2)])
    assert s.ok(x.XCP_CC_SET_CAL_PAGE, x.XCP_PAGE_MODE_XCP, 0, 1)
    assert s.send(x.XCP_CC_GET_CAL_PAGE, x.XCP_PAGE_MODE_XCP, 0) == padded(0xFF, 0, 0, 1)
    assert s.send(x.XCP_CC_GET_CAL_PAGE, x.XCP_PAGE_MODE_ECU, 0) == padded(0xFF, 0, 0, 0)
    s.set_mta(CAL_BASE)
    assert s.upload(3) == bytes(reference_byte(i) for i in range(3))
    s.set_mta(CAL_BASE)
    assert s.err(x.XCP_CC_DOWNLOAD, 1, 0) == x.XCP_ERR_ACCESS_DENIED  # the reference is read-only
    assert s.ok(x.XCP_CC_SET_CAL_PAGE, x.XCP_PAGE_MODE_ALL | x.XCP_PAGE_MODE_ECU | x.XCP_PAGE_MODE_XCP, 9, 0)
    assert (s.app.ecu_page, s.app.xcp_page) == (0, 0)  # every segment: the number is ignored
    assert s.ok(x.XCP_CC_COPY_CAL_PAGE, 0, 1, 0, 0)  # reference onto working
    s.set_mta(CAL_BASE)
    assert s.upload(2) == bytes(reference_byte(i) for i in range(2))
    assert s.err(x.XCP_CC_COPY_CAL_PAGE, 0, 0, 0, 1) == x.XCP_ERR_WRITE_PROTECTED
    assert s.err(x.XCP_CC_COPY_CAL_PAGE, 0, 2, 0, 0) == x.XCP_ERR_PAGE_NOT_VALID
    assert s.err(x.XCP_CC_COPY_CAL_PAGE, 1, 1, 0, 0) == x.XCP_ERR_SEGMENT_NOT_VALID
    assert s.err(x.XCP_CC_SET_CAL_PAGE, x.XCP_PAGE_MODE_XCP, 0, 2) == x.XCP_ERR_PAGE_NOT_VALID
    assert s.err(x.XCP_CC_SET_CAL_PAGE, x.XCP_PAGE_MODE_XCP, 1, 0) == x.XCP_ERR_SEGMENT_NOT_VALID
    for mode in (0x00, 0x04, 0x80):
        assert s.err(x.XCP_CC_SET_CAL_PAGE, mode, 0, 0) == x.XCP_ERR_MODE_NOT_VALID
    for mode in (0x00, 0x03, 0x80):
        assert s.err(x.XCP_CC_GET_CAL_PAGE, mode, 0) == x.XCP_ERR_MODE_NOT_VALID
    assert s.err(x.XCP_CC_GET_CAL_PAGE, x.XCP_PAGE_MODE_ECU, 1) == x.XCP_ERR_SEGMENT_NOT_VALID


def test_the_daq_information_commands():
    s = Session()
    assert s.send(x.XCP_CC_GET_DAQ_PROCESSOR_INFO) == bytes([0xFF, 0x93, 4, 0, 1, 0, 0, 0])
    assert s.send(x.XCP_CC_GET_DAQ_RESOLUTION_INFO) == bytes([0xFF, 1, 59, 1, 0, 0x64, 1, 0])
    assert s.send(x.XCP_CC_GET_DAQ_EVENT_INFO, 0, 0, 0) == padded(0xFF, 0x84, 4, 3, 1, 6, 0)
    assert s.upload(3) == b"1ms"  # the name at the MTA the answer set
    assert s.err(x.XCP_CC_UPLOAD, 1) == x.XCP_ERR_ACCESS_DENIED  # past its end
    assert s.err(x.XCP_CC_DOWNLOAD, 1, 0) == x.XCP_ERR_ACCESS_DENIED  # the slave's own bytes
    assert s.err(x.XCP_CC_GET_DAQ_EVENT_INFO, 0, 1, 0) == x.XCP_ERR_OUT_OF_RANGE
    s.event(0x12345678)
    assert s.send(x.XCP_CC_GET_DAQ_CLOCK) == bytes([0xFF, 0, 0, 0, 0x78, 0x56, 0x34, 0x12])


def test_the_allocation_sequence_and_the_pools_limits():
    s = Session()
    assert s.err(x.XCP_CC_ALLOC_ODT, 0, 0, 0, 1) == x.XCP_ERR_SEQUENCE  # no lists yet
    assert s.err(x.XCP_CC_ALLOC_ODT_ENTRY, 0, 0, 0, 0, 1) == x.XCP_ERR_SEQUENCE
    assert s.err(x.XCP_CC_ALLOC_DAQ, 0, 0, 0) == x.XCP_ERR_OUT_OF_RANGE
    assert s.err(x.XCP_CC_ALLOC_DAQ, 0, 5, 0) == x.XCP_ERR_MEMORY_OVERFLOW
    assert s.ok(x.XCP_CC_ALLOC_DAQ, 0, 2, 0)
    assert s.err(x.XCP_CC_ALLOC_DAQ, 0, 1, 0) == x.XCP_ERR_SEQUENCE  # only after FREE_DAQ
    assert s.err(x.XCP_CC_ALLOC_ODT_ENTRY, 0, 0, 0, 0, 1) == x.XCP_ERR_SEQUENCE  # ODTs first
    assert s.err(x.XCP_CC_ALLOC_ODT, 0, 2, 0, 1) == x.XCP_ERR_OUT_OF_RANGE  # no list 2
    assert s.err(x.XCP_CC_ALLOC_ODT, 0, 0, 0, 0) == x.XCP_ERR_OUT_OF_RANGE
    assert s.err(x.XCP_CC_ALLOC_ODT, 0, 0, 0, 17) == x.XCP_ERR_MEMORY_OVERFLOW
    assert s.ok(x.XCP_CC_ALLOC_ODT, 0, 0, 0, 15)
    assert s.err(x.XCP_CC_ALLOC_ODT, 0, 0, 0, 1) == x.XCP_ERR_SEQUENCE  # list 0 has its ODTs
    assert s.err(x.XCP_CC_ALLOC_ODT, 0, 1, 0, 2) == x.XCP_ERR_MEMORY_OVERFLOW
    assert s.ok(x.XCP_CC_ALLOC_ODT, 0, 1, 0, 1)
    assert s.err(x.XCP_CC_ALLOC_ODT_ENTRY, 0, 1, 0, 1, 1) == x.XCP_ERR_OUT_OF_RANGE  # list 1 has 1 ODT
    assert s.err(x.XCP_CC_ALLOC_ODT_ENTRY, 0, 0, 0, 0, 65) == x.XCP_ERR_MEMORY_OVERFLOW
    assert s.ok(x.XCP_CC_ALLOC_ODT_ENTRY, 0, 0, 0, 0, 63)
    assert s.err(x.XCP_CC_ALLOC_ODT_ENTRY, 0, 0, 0, 0, 1) == x.XCP_ERR_SEQUENCE  # allocated
    assert s.err(x.XCP_CC_ALLOC_ODT_ENTRY, 0, 1, 0, 0, 2) == x.XCP_ERR_MEMORY_OVERFLOW
    assert s.ok(x.XCP_CC_ALLOC_ODT_ENTRY, 0, 1, 0, 0, 1)
    assert s.err(x.XCP_CC_ALLOC_ODT, 0, 1, 0, 1) == x.XCP_ERR_SEQUENCE  # after the entries
    assert (s.slave.daq_count, s.slave.odt_count, s.slave.entry_count) == (2, 16, 64)
    assert s.ok(x.XCP_CC_FREE_DAQ)
    assert (s.slave.daq_count, s.slave.odt_count, s.slave.entry_count, s.slave.alloc) == (0, 0, 0, 0)
    assert s.ok(x.XCP_CC_ALLOC_DAQ, 0, 4, 0)


def test_write_daq_checks_the_pointer_the_entry_and_the_odt():
    s = Session()
    s.ok(x.XCP_CC_ALLOC_DAQ, 0, 1, 0)
    s.ok(x.XCP_CC_ALLOC_ODT, 0, 0, 0, 2)
    s.ok(x.XCP_CC_ALLOC_ODT_ENTRY, 0, 0, 0, 0, 2)
    s.ok(x.XCP_CC_ALLOC_ODT_ENTRY, 0, 0, 0, 1, 2)
    addr = struct.pack("<I", RAM_BASE)
    assert s.err(x.XCP_CC_WRITE_DAQ, 0xFF, 4, 0, *addr) == x.XCP_ERR_SEQUENCE  # no pointer
    assert s.err(x.XCP_CC_SET_DAQ_PTR, 0, 0, 0, 2, 0) == x.XCP_ERR_OUT_OF_RANGE
    assert s.err(x.XCP_CC_SET_DAQ_PTR, 0, 0, 0, 0, 2) == x.XCP_ERR_OUT_OF_RANGE
    assert s.err(x.XCP_CC_SET_DAQ_PTR, 0, 1, 0, 0, 0) == x.XCP_ERR_OUT_OF_RANGE
    s.ok(x.XCP_CC_SET_DAQ_PTR, 0, 0, 0, 0, 0)
    for bit_offset, size in ((0xFF, 0), (0xFF, 60), (0, 4)):
        assert s.err(x.XCP_CC_WRITE_DAQ, bit_offset, size, 0, *addr) == x.XCP_ERR_OUT_OF_RANGE
    assert s.err(x.XCP_CC_WRITE_DAQ, 0xFF, 4, 1, *addr) == x.XCP_ERR_ACCESS_DENIED
    far = struct.pack("<I", RAM_BASE + RAM_SIZE - 2)
    assert s.err(x.XCP_CC_WRITE_DAQ, 0xFF, 4, 0, *far) == x.XCP_ERR_ACCESS_DENIED
    s.ok(x.XCP_CC_WRITE_DAQ, 0xFF, 59, 0, *addr)
    assert s.err(x.XCP_CC_WRITE_DAQ, 0xFF, 5, 0, *addr) == x.XCP_ERR_DAQ_CONFIG  # 64 bytes in the ODT
    s.ok(x.XCP_CC_WRITE_DAQ, 0xFF, 4, 0, *addr)  # 63: fits without a timestamp
    assert s.err(x.XCP_CC_WRITE_DAQ, 0xFF, 1, 0, *addr) == x.XCP_ERR_OUT_OF_RANGE  # past the ODT's end
    s.ok(x.XCP_CC_SET_DAQ_PTR, 0, 0, 0, 1, 0)
    s.ok(x.XCP_CC_WRITE_DAQ, 0xFF, 1, 0, *addr)
    s.mode(0, x.XCP_DAQ_MODE_TIMESTAMP)
    assert s.err(x.XCP_CC_START_STOP_DAQ_LIST, 1, 0, 0) == x.XCP_ERR_DAQ_CONFIG  # an entry unwritten
    s.ok(x.XCP_CC_WRITE_DAQ, 0xFF, 1, 0, *addr)
    assert s.err(x.XCP_CC_START_STOP_DAQ_LIST, 1, 0, 0) == x.XCP_ERR_DAQ_CONFIG  # 63 + 4 in ODT 0
    s.mode(0, 0)
    assert s.send(x.XCP_CC_START_STOP_DAQ_LIST, 1, 0, 0) == padded(0xFF, 0)


def test_daq_list_mode_and_the_errors_of_a_running_list():
    s = Session()
    s.daq([[[(RAM_BASE, 4)]], [[(RAM_BASE + 4, 2)], [(RAM_BASE + 8, 1)]]])
    assert s.err(x.XCP_CC_START_STOP_DAQ_LIST, 2, 0, 0) == x.XCP_ERR_DAQ_CONFIG  # no event yet
    assert s.err(x.XCP_CC_SET_DAQ_LIST_MODE, 0, 0, 0, 1, 0, 1, 0) == x.XCP_ERR_OUT_OF_RANGE  # event 1
    assert s.err(x.XCP_CC_SET_DAQ_LIST_MODE, 0, 0, 0, 0, 0, 0, 0) == x.XCP_ERR_OUT_OF_RANGE  # prescaler 0
    for mode in (0x01, 0x02, 0x08, 0x20):
        assert s.err(x.XCP_CC_SET_DAQ_LIST_MODE, mode, 0, 0, 0, 0, 1, 0) == x.XCP_ERR_MODE_NOT_VALID
    assert s.err(x.XCP_CC_SET_DAQ_LIST_MODE, 0, 2, 0, 0, 0, 1, 0) == x.XCP_ERR_OUT_OF_RANGE
    s.ok(x.XCP_CC_SET_DAQ_LIST_MODE, x.XCP_DAQ_MODE_TIMESTAMP, 1, 0, 0, 0, 3, 7)
    assert s.send(x.XCP_CC_GET_DAQ_LIST_MODE, 0, 1, 0) == bytes([0xFF, 0x10, 0, 0, 0, 0, 3, 7])
    assert s.send(x.XCP_CC_GET_DAQ_LIST_MODE, 0, 0, 0) == bytes([0xFF, 0, 0, 0, 0xFF, 0xFF, 1, 0])
    assert s.err(x.XCP_CC_GET_DAQ_LIST_MODE, 0, 2, 0) == x.XCP_ERR_OUT_OF_RANGE
    assert s.err(x.XCP_CC_START_STOP_DAQ_LIST, 3, 1, 0) == x.XCP_ERR_MODE_NOT_VALID
    assert s.err(x.XCP_CC_START_STOP_DAQ_LIST, 0, 2, 0) == x.XCP_ERR_OUT_OF_RANGE
    assert s.send(x.XCP_CC_START_STOP_DAQ_LIST, 2, 1, 0) == padded(0xFF, 1)  # select: FIRST_PID 1
    assert s.send(x.XCP_CC_GET_DAQ_LIST_MODE, 0, 1, 0)[1] == 0x11
    assert s.err(x.XCP_CC_START_STOP_SYNCH, 3) == x.XCP_ERR_MODE_NOT_VALID
    s.ok(x.XCP_CC_SET_DAQ_PTR, 0, 1, 0, 0, 0)  # a pointer into list 1, set before it runs
    s.ok(x.XCP_CC_START_STOP_SYNCH, x.XCP_SYNCH_START_SELECTED)
    assert s.err(x.XCP_CC_WRITE_DAQ, 0xFF, 1, 0, *struct.pack("<I", RAM_BASE)) == x.XCP_ERR_DAQ_ACTIVE
    assert s.send(x.XCP_CC_GET_DAQ_LIST_MODE, 0, 1, 0)[1] == 0x50  # running, no longer selected
    assert s.send(x.XCP_CC_GET_STATUS)[1] == x.XCP_SESSION_DAQ_RUNNING
    assert s.err(x.XCP_CC_ALLOC_DAQ, 0, 1, 0) == x.XCP_ERR_DAQ_ACTIVE
    assert s.err(x.XCP_CC_ALLOC_ODT, 0, 0, 0, 1) == x.XCP_ERR_DAQ_ACTIVE
    assert s.err(x.XCP_CC_ALLOC_ODT_ENTRY, 0, 0, 0, 0, 1) == x.XCP_ERR_DAQ_ACTIVE
    assert s.err(x.XCP_CC_SET_DAQ_PTR, 0, 1, 0, 0, 0) == x.XCP_ERR_DAQ_ACTIVE
    assert s.err(x.XCP_CC_SET_DAQ_LIST_MODE, 0, 1, 0, 0, 0, 1, 0) == x.XCP_ERR_DAQ_ACTIVE
    s.ok(x.XCP_CC_SET_DAQ_PTR, 0, 0, 0, 0, 0)  # list 0 is not running
    s.ok(x.XCP_CC_WRITE_DAQ, 0xFF, 2, 0, *struct.pack("<I", RAM_BASE))
    s.ok(x.XCP_CC_START_STOP_SYNCH, x.XCP_SYNCH_STOP_ALL)
    assert s.send(x.XCP_CC_GET_STATUS)[1] == 0


def test_sampling_values_timestamps_pids_and_prescalers_tick_by_tick():
    s = Session()
    s.daq(
        [
            [[(RAM_BASE, 4), (RAM_BASE + 8, 2)], [(RAM_BASE + 16, 8)]],  # ODTs 0 and 1
            [[(CAL_BASE, 3)]],  # ODT 2
        ]
    )
    s.mode(0, x.XCP_DAQ_MODE_TIMESTAMP)
    s.mode(1, 0, prescaler=3)
    assert s.send(x.XCP_CC_START_STOP_DAQ_LIST, 2, 0, 0)[1] == 0
    assert s.send(x.XCP_CC_START_STOP_DAQ_LIST, 2, 1, 0)[1] == 2
    s.ok(x.XCP_CC_START_STOP_SYNCH, x.XCP_SYNCH_START_SELECTED)
    for tick in range(1, 10):
        s.app.ram[0:4] = struct.pack("<I", tick * 1000)
        s.app.ram[8:10] = struct.pack("<h", -tick)
        s.app.ram[16:24] = struct.pack("<q", tick << 40)
        s.app.working[0:3] = bytes([tick, tick + 1, tick + 2])
        s.event(100 + tick)
        frames = s.drain()
        want = [
            padded(0, *struct.pack("<IIh", 100 + tick, tick * 1000, -tick)),
            padded(1, *struct.pack("<q", tick << 40)),  # 9 bytes: padded to 12
        ]
        if tick % 3 == 0:
            want.append(padded(2, tick, tick + 1, tick + 2))
        assert frames == want, tick
        assert all(isotp_can_dl_ok(len(f)) for f in frames)
    s.ok(x.XCP_CC_START_STOP_DAQ_LIST, 0, 0, 0)  # list 0 stopped, list 1 still runs
    for tick in range(10, 13):
        s.event(100 + tick)
    assert [f[0] for f in s.drain()] == [2]


def test_the_answer_goes_before_the_dtos_and_an_overload_drops_whole_samples():
    s = Session()
    s.daq([[[(RAM_BASE, 1)], [(RAM_BASE + 1, 1)], [(RAM_BASE + 2, 1)]]])  # 3 DTOs per sample
    s.mode(0, 0)
    s.ok(x.XCP_CC_START_STOP_DAQ_LIST, 1, 0, 0)
    for tick in range(6):  # 18 DTOs for 16 places: the sixth sample does not fit
        s.app.ram[0:3] = bytes([tick] * 3)
        s.event(tick)
    assert (s.slave.q_count, s.slave.overload_count, s.slave.overload_pending) == (15, 1, 1)
    x.xcp_rx_frame(s.slave, s.app, [x.XCP_CC_GET_STATUS], 1)
    frames = s.drain()
    assert frames[0][0] == 0xFF and frames[0][1] == x.XCP_SESSION_DAQ_RUNNING
    assert frames[1] == padded(x.XCP_PID_EV, x.XCP_EV_DAQ_OVERLOAD)
    assert [(f[0], f[1]) for f in frames[2:]] == [(odt, tick) for tick in range(5) for odt in range(3)]
    s.event(6)
    assert len(s.drain()) == 3 and s.slave.overload_pending == 0


def test_disconnect_and_free_daq_stop_the_lists_and_empty_the_queue():
    s = Session()
    s.daq([[[(RAM_BASE, 2)]]])
    s.mode(0, 0)
    s.ok(x.XCP_CC_START_STOP_DAQ_LIST, 1, 0, 0)
    s.event(1)
    assert s.ok(x.XCP_CC_FREE_DAQ) and s.drain() == []
    s.event(2)
    assert s.drain() == []
    s.daq([[[(RAM_BASE, 2)]]])
    s.mode(0, 0)
    s.ok(x.XCP_CC_START_STOP_DAQ_LIST, 1, 0, 0)
    assert s.ok(x.XCP_CC_DISCONNECT)
    s.event(3)
    assert s.drain() == [] and s.slave.daq_count == 0


COMMANDS = sorted(v for n, v in vars(x).items() if n.startswith("XCP_CC_"))


@settings(max_examples=400, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.one_of(st.sampled_from(COMMANDS), st.integers(0, 255)),
            st.binary(max_size=70),
            st.booleans(),
        ),
        max_size=40,
    )
)
def test_random_command_frames_give_a_valid_packet_or_none(frames):
    s = Session()
    for code, tail, event in frames:
        data = bytes([code]) + tail
        n = x.xcp_rx_frame(s.slave, s.app, list(data), len(data))
        if event:
            s.event(len(tail))
        out = s.drain()
        if n == 0:
            assert all(f[0] < 0xFC for f in out) or out[:1] == [padded(0xFD, x.XCP_EV_DAQ_OVERLOAD)]
            continue
        answer = out[0]
        assert isotp_can_dl_ok(len(answer))
        if answer[0] == x.XCP_PID_ERR:
            assert answer[1] in ERROR_CODES
        else:
            assert answer[0] == x.XCP_PID_RES
        for f in out[1:]:
            assert isotp_can_dl_ok(len(f)) and (f[0] < x.XCP_ODTS_MAX or f[:2] == b"\xfd\x06")
