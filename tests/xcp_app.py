"""The XCP slave's test application (the C twin's ``firmware_c/test/xcp_test_app.c``): what the
tests plug into ``firmware_py/xcp.py`` in place of the ECU's memory map.

* RAM: ``RAM_SIZE`` (4 KiB) bytes at ``RAM_BASE`` (0x20000000), extension 0, read and written
  freely; the identification (GET_ID type 1, ``ID_NAME``) lies in it at ``ID_ADDR``.
* One calibration segment (0): ``CAL_SIZE`` bytes at ``CAL_BASE``, page 0 the working page
  (RAM), page 1 the reference page (read-only, ``reference_byte(i)``); the ECU and XCP each
  access the page SET_CAL_PAGE chose (both 0 at start). COPY_CAL_PAGE copies a page onto
  the working page only (ERR_WRITE_PROTECTED onto the reference).
"""

from __future__ import annotations

from firmware_py import xcp as x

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
