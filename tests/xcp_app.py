"""The XCP slave's test application (the C twin's ``firmware_c/test/xcp_test_app.c``): what the
tests plug into ``firmware_py/xcp.py`` in place of the ECU's memory map.

* RAM: ``RAM_SIZE`` (4 KiB) bytes at ``RAM_BASE`` (0x20000000), extension 0, read and written
  freely; the identification (GET_ID type 1, ``ID_NAME``) lies in it at ``ID_ADDR``.
* One calibration segment (0): ``CAL_SIZE`` bytes at ``CAL_BASE``, page 0 the working page
  (RAM), page 1 the reference page (read-only, ``reference_byte(i)``); the ECU and XCP each
  access the page SET_CAL_PAGE chose (both 0 at start). COPY_CAL_PAGE copies a page onto
  the working page only (ERR_WRITE_PROTECTED onto the reference).

And the slaves the tests drive with one interface (``rx``, ``event``, ``tx``, ``poke`` into the
RAM, ``fields``): :class:`PySlave` (the Python slave on :class:`XcpTestApp`) and
:class:`HostSlave` (the C host library's on its ``xcp_test_app_t``, :class:`AppState`).
"""

from __future__ import annotations

import ctypes

from firmware_py import xcp as x
from hil.twin import build as build_c

RAM_BASE = 0x20000000
RAM_SIZE = 4096
CAL_BASE = 0x10000000
CAL_SIZE = 256
CAL_SEGMENTS = 1
PAGE_WORKING = 0
PAGE_REFERENCE = 1
ID_TYPE_ASAM_NAME = 1
ID_NAME = b"xcptest"
ID_ADDR = RAM_BASE + 0xF00


def reference_byte(i: int) -> int:
    return (i * 7 + 3) & 0xFF


class XcpTestApp(x.XcpApp):
    def __init__(self) -> None:
        self.ram = bytearray(RAM_SIZE)
        self.ram[ID_ADDR - RAM_BASE : ID_ADDR - RAM_BASE + len(ID_NAME)] = ID_NAME
        self.reference = bytes(reference_byte(i) for i in range(CAL_SIZE))
        self.working = bytearray(self.reference)
        self.ecu_page = PAGE_WORKING
        self.xcp_page = PAGE_WORKING

    def _where(self, addr: int, ext: int, n: int):
        if ext != 0:
            return None
        if RAM_BASE <= addr and addr + n <= RAM_BASE + RAM_SIZE:
            return "ram", addr - RAM_BASE
        if CAL_BASE <= addr and addr + n <= CAL_BASE + CAL_SIZE:
            return "cal", addr - CAL_BASE
        return None

    def read(self, addr, ext, n, out, pos):
        where = self._where(addr, ext, n)
        if where is None:
            return 0
        area, off = where
        page = self.working if self.xcp_page == PAGE_WORKING else self.reference
        src = self.ram if area == "ram" else page
        out[pos : pos + n] = src[off : off + n]
        return 1

    def write(self, addr, ext, data, pos, n):
        where = self._where(addr, ext, n)
        if where is None:
            return 0
        area, off = where
        if area == "ram":
            self.ram[off : off + n] = bytes(data[pos : pos + n])
            return 1
        if self.xcp_page != PAGE_WORKING:
            return 0
        self.working[off : off + n] = bytes(data[pos : pos + n])
        return 1

    def set_cal_page(self, segment, page, mode):
        if page > PAGE_REFERENCE:
            return x.XCP_ERR_PAGE_NOT_VALID
        if mode & x.XCP_PAGE_MODE_ECU:
            self.ecu_page = page
        if mode & x.XCP_PAGE_MODE_XCP:
            self.xcp_page = page
        return x.XCP_OK

    def get_cal_page(self, segment, mode):
        return self.ecu_page if mode == x.XCP_PAGE_MODE_ECU else self.xcp_page

    def copy_cal_page(self, src_segment, src_page, dst_segment, dst_page):
        if src_page > PAGE_REFERENCE or dst_page > PAGE_REFERENCE:
            return x.XCP_ERR_PAGE_NOT_VALID
        if dst_page != PAGE_WORKING:
            return x.XCP_ERR_WRITE_PROTECTED
        if src_page == PAGE_REFERENCE:
            self.working[:] = self.reference
        return x.XCP_OK

    def get_id(self, id_type):
        if id_type == ID_TYPE_ASAM_NAME:
            return len(ID_NAME), ID_ADDR, 0
        return 0, 0, 0

    def fields(self) -> dict:
        return {
            "ram": bytes(self.ram),
            "working": bytes(self.working),
            "ecu_page": self.ecu_page,
            "xcp_page": self.xcp_page,
        }


class AppState(ctypes.Structure):
    """``xcp_test_app_t`` (``firmware_c/test/xcp_test_app.h``)."""

    _fields_ = [
        ("ram", ctypes.c_uint8 * RAM_SIZE),
        ("working", ctypes.c_uint8 * CAL_SIZE),
        ("reference", ctypes.c_uint8 * CAL_SIZE),
        ("ecu_page", ctypes.c_uint8),
        ("xcp_page", ctypes.c_uint8),
    ]

    def fields(self) -> dict:
        return {
            "ram": bytes(self.ram),
            "working": bytes(self.working),
            "ecu_page": self.ecu_page,
            "xcp_page": self.xcp_page,
        }


def flat_state(obj) -> dict:
    """The slave's state (Python or ctypes) as ``{field: int or list}``."""
    out = {}
    for name in x.XcpSlave.C_TYPES:
        value = getattr(obj, name)
        out[name] = list(value) if not isinstance(value, int) else value
    return out


class PySlave:
    def __init__(self) -> None:
        self.slave = x.XcpSlave()
        self.app = XcpTestApp()
        assert x.xcp_init(self.slave, x.XcpConfig(1)) == x.XCP_OK

    def rx(self, data: bytes) -> int:
        return x.xcp_rx_frame(self.slave, self.app, list(data), len(data))

    def event(self, event: int, timestamp: int) -> None:
        x.xcp_event(self.slave, self.app, event, timestamp)

    def tx(self) -> bytes:
        out = [0] * x.XCP_MAX_CTO
        n = x.xcp_tx_frame(self.slave, out)
        return bytes(out[:n])

    def poke(self, offset: int, data: bytes) -> None:
        self.app.ram[offset : offset + len(data)] = data

    def fields(self) -> dict:
        return flat_state(self.slave) | self.app.fields()


class HostSlave:
    def __init__(self, lib: build_c.CTwin) -> None:
        self.lib = lib.lib
        self.slave = lib.struct_types["xcp_slave_t"]()
        self.app = AppState()
        self.table = build_c.XcpAppTable()
        self.lib.xcp_test_app_init(ctypes.byref(self.app))
        self.lib.xcp_test_app_bind(ctypes.byref(self.table), ctypes.byref(self.app))
        cfg = lib.struct_types["xcp_config_t"](cal_segments=1)
        assert self.lib.xcp_init(ctypes.byref(self.slave), ctypes.byref(cfg)) == x.XCP_OK

    def rx(self, data: bytes) -> int:
        buf = (ctypes.c_uint8 * max(len(data), 1)).from_buffer_copy(data or b"\0")
        return self.lib.xcp_rx_frame(ctypes.byref(self.slave), ctypes.byref(self.table), buf, len(data))

    def event(self, event: int, timestamp: int) -> None:
        self.lib.xcp_event(ctypes.byref(self.slave), ctypes.byref(self.table), event, timestamp)

    def tx(self) -> bytes:
        out = (ctypes.c_uint8 * x.XCP_MAX_CTO)()
        n = self.lib.xcp_tx_frame(ctypes.byref(self.slave), out)
        return bytes(out[:n])

    def poke(self, offset: int, data: bytes) -> None:
        ctypes.memmove(ctypes.addressof(self.app.ram) + offset, data, len(data))

    def fields(self) -> dict:
        return flat_state(self.slave) | self.app.fields()
