"""The XCP slave's C twin (``firmware_c/xcp.[ch]``) bit-exact with ``firmware_py/xcp.py``.

The header's constants are the Python module's; the structs have the Python's layout; then
seeded random streams of command frames (every command, right and wrong parameters, short and
padded frames, whole DAQ set-ups that then run), event calls with their timestamps, the test
application's RAM changing between them, and the frames sent (some drained, some left to
overflow the DTO queue) go through the Python slave and the C one (host library, UBSan build,
Cortex-M4 in the emulator), each on its test application (``tests/xcp_app.py``,
``firmware_c/test/xcp_test_app.c``), every answer, every frame sent, the slave's whole state and
the application's memory and pages compared after every call; and the C functions given NULL.
"""

from __future__ import annotations

import ctypes
import random
import re
import struct

import pytest
from twins import load_twin
from xcp_app import CAL_BASE, CAL_SIZE, ID_ADDR, RAM_BASE, RAM_SIZE, AppState, HostSlave, PySlave, flat_state

from firmware_py import xcp as x
from hil.twin import build as build_c
from hil.twin import pil

IMPLEMENTATIONS = ("c-host", "c-host-ubsan", "c-m4")
STREAMS = {"c-host": 30, "c-host-ubsan": 10, "c-m4": 3}
CALLS = 400
PIL_FRAME_MAX = 72  # firmware_c/pil/pil_xcp.c's PIL_XCP_FRAME_MAX
_LOADED: dict = {}
_DEFINE_RE = re.compile(r"^#define (XCP_[A-Z0-9_]+) \(?(-?0x[0-9A-Fa-f]+|-?\d+)u?\)?$", re.M)


def test_the_header_mirrors_the_python_constants():
    text = (build_c.FIRMWARE_C_DIR / "xcp.h").read_text()
    header = {key: int(value, 0) for key, value in _DEFINE_RE.findall(text)}
    python = {
        name: value
        for name, value in vars(x).items()
        if re.fullmatch(r"XCP_[A-Z0-9_]+", name) and isinstance(value, int)
    }
    assert header == python
    assert {"XCP_MAX_CTO", "XCP_DAQ_PROPERTIES", "XCP_CC_ALLOC_ODT_ENTRY", "XCP_ERR_DAQ_CONFIG"} <= set(
        header
    )


def test_the_c_structs_have_the_pythons_layout(c_build_dir):
    lib = build_c.load_host(c_build_dir)
    for name in ("xcp_slave_t", "xcp_config_t"):
        assert lib.sizeof(name) == ctypes.sizeof(build_c.ctypes_struct(name)), name


def test_the_c_functions_refuse_null_pointers(c_build_dir):
    twin = build_c.load_host(c_build_dir, sanitize=True)
    lib = twin.lib
    slave = HostSlave(twin)
    cfg = twin.struct_types["xcp_config_t"](cal_segments=1)
    frame = (ctypes.c_uint8 * 2)(x.XCP_CC_CONNECT, 0)
    out = (ctypes.c_uint8 * x.XCP_MAX_CTO)()
    assert lib.xcp_init(None, ctypes.byref(cfg)) == x.XCP_E_NULL
    assert lib.xcp_init(ctypes.byref(slave.slave), None) == x.XCP_E_NULL
    assert lib.xcp_rx_frame(None, ctypes.byref(slave.table), frame, 2) == 0
    assert lib.xcp_rx_frame(ctypes.byref(slave.slave), None, frame, 2) == 0
    assert lib.xcp_rx_frame(ctypes.byref(slave.slave), ctypes.byref(slave.table), None, 2) == 0
    lib.xcp_event(None, ctypes.byref(slave.table), 0, 1)
    lib.xcp_event(ctypes.byref(slave.slave), None, 0, 1)
    assert lib.xcp_tx_frame(None, out) == 0
    assert lib.xcp_tx_frame(ctypes.byref(slave.slave), None) == 0
    assert slave.fields() == PySlave().fields()  # nothing changed


class PilSlave:
    """The same on the emulated Cortex-M4 (``pil_xcp_*`` of ``firmware_c/pil/pil_xcp.c``)."""

    def __init__(self, target: pil.PilTwin) -> None:
        self.target = target
        self.slave_t = build_c.ctypes_struct("xcp_slave_t", ctypes.c_uint32)
        target.ecu_init()  # the whole MCU reset
        target.uc.mem_write(target._addr("pil_xcp_cfg"), bytes([1]))
        target._run("pil_xcp_init")
        assert target._read_i32("pil_xcp_ret") == x.XCP_OK

    def rx(self, data: bytes) -> int:
        self.target.uc.mem_write(self.target._addr("pil_xcp_data"), bytes(data[:PIL_FRAME_MAX]))
        self.target._write_u32("pil_xcp_len", len(data))
        self.target._run("pil_xcp_rx")
        return self.target._read_i32("pil_xcp_ret")

    def event(self, event: int, timestamp: int) -> None:
        self.target._write_u32("pil_xcp_event", event)
        self.target._write_u32("pil_xcp_timestamp", timestamp)
        self.target._run("pil_xcp_event_run")

    def tx(self) -> bytes:
        self.target._run("pil_xcp_tx")
        n = self.target._read_i32("pil_xcp_ret")
        return self.target._read("pil_xcp_out", n) if n > 0 else b""

    def poke(self, offset: int, data: bytes) -> None:
        self.target.uc.mem_write(self.target._addr("pil_xcp_app") + offset, data)

    def fields(self) -> dict:
        raw = self.target._read("pil_xcp_slave", ctypes.sizeof(self.slave_t))
        app = AppState.from_buffer_copy(self.target._read("pil_xcp_app", ctypes.sizeof(AppState)))
        return flat_state(self.slave_t.from_buffer_copy(raw)) | AppState.fields(app)


def load(name: str, build_dir):
    return load_twin(name, build_dir, _LOADED)


COMMANDS = sorted(v for n, v in vars(x).items() if n.startswith("XCP_CC_"))


def _addr(rng: random.Random) -> tuple[int, int]:
    """An address and extension: mostly the test application's, sometimes not."""
    kind = rng.random()
    if kind < 0.5:
        return RAM_BASE + rng.randrange(RAM_SIZE + 8) - 4, 0
    if kind < 0.75:
        return CAL_BASE + rng.randrange(CAL_SIZE + 8) - 4, 0
    if kind < 0.85:
        return ID_ADDR, 0
    if kind < 0.92:
        return rng.randrange(5), x.XCP_EXT_SLAVE
    return rng.getrandbits(32), rng.randrange(256)


def random_command(rng: random.Random) -> bytes:
    code = rng.choice(COMMANDS)
    if rng.random() < 0.05:
        code = rng.randrange(256)
    small = lambda: rng.choice((0, 0, 1, 1, 2, 3, 4, 5, 16, 17, 255))  # noqa: E731
    if code in (x.XCP_CC_SET_MTA, x.XCP_CC_SHORT_UPLOAD):
        addr, ext = _addr(rng)
        body = bytes([rng.randrange(66), 0, ext]) + struct.pack("<I", addr & 0xFFFFFFFF)
    elif code == x.XCP_CC_WRITE_DAQ:
        addr, ext = _addr(rng)
        bit = 0xFF if rng.random() < 0.9 else rng.randrange(256)
        body = bytes([bit, rng.choice((1, 2, 4, 8, 0, 59, 60, 63)), ext]) + struct.pack(
            "<I", addr & 0xFFFFFFFF
        )
    elif code == x.XCP_CC_DOWNLOAD:
        size = rng.choice((1, 2, 4, 8, 62, 63, 0))
        body = bytes([size]) + bytes(rng.randrange(256) for _ in range(min(size, 62) - rng.choice((0, 0, 1))))
    elif code in (x.XCP_CC_ALLOC_ODT, x.XCP_CC_ALLOC_ODT_ENTRY, x.XCP_CC_SET_DAQ_PTR):
        body = bytes([0, small(), 0, small(), small()])
    elif code == x.XCP_CC_SET_DAQ_LIST_MODE:
        mode = rng.choice((0, 0x10, 0x10, 0x02, 0x20))
        body = bytes([mode, small(), 0, rng.choice((0, 0, 1)), 0, rng.choice((1, 1, 2, 3, 0)), small()])
    elif code == x.XCP_CC_START_STOP_DAQ_LIST:
        body = bytes([rng.choice((0, 1, 2, 2, 3)), small(), 0])
    elif code in (x.XCP_CC_SET_CAL_PAGE, x.XCP_CC_GET_CAL_PAGE, x.XCP_CC_COPY_CAL_PAGE):
        mode = rng.choice((1, 2, 3, 0x83, 0, 4))
        body = bytes(
            [mode, rng.choice((0, 0, 1)), rng.choice((0, 1, 2)), rng.choice((0, 0, 1)), rng.choice((0, 1))]
        )
    else:
        body = bytes([small(), 0, small(), 0, small(), small(), small()])
    frame = bytes([code]) + body
    cut = rng.random()
    if cut < 0.1:
        frame = frame[: rng.randrange(1, len(frame) + 1)]
    elif cut < 0.2:
        frame += bytes(rng.choice((0, 0xCC)) for _ in range(rng.randrange(12)))  # padding
    elif cut < 0.22:
        frame = frame + bytes(70 - len(frame))  # longer than a frame
    return frame


def daq_setup(rng: random.Random) -> list[bytes]:
    """A whole set-up that runs: FREE_DAQ, allocation, entries, modes, start."""
    lists = []
    for _ in range(rng.randrange(1, 4)):
        lists.append(
            [[_addr_entry(rng) for _ in range(rng.randrange(1, 4))] for _ in range(rng.randrange(1, 4))]
        )
    frames = [bytes([x.XCP_CC_FREE_DAQ]), bytes([x.XCP_CC_ALLOC_DAQ, 0, len(lists), 0])]
    frames += [bytes([x.XCP_CC_ALLOC_ODT, 0, d, 0, len(odts)]) for d, odts in enumerate(lists)]
    for d, odts in enumerate(lists):
        frames += [bytes([x.XCP_CC_ALLOC_ODT_ENTRY, 0, d, 0, o, len(e)]) for o, e in enumerate(odts)]
    for d, odts in enumerate(lists):
        for o, entries in enumerate(odts):
            frames.append(bytes([x.XCP_CC_SET_DAQ_PTR, 0, d, 0, o, 0]))
            frames += [bytes([x.XCP_CC_WRITE_DAQ, 0xFF, n, 0, *struct.pack("<I", a)]) for a, n in entries]
        mode = rng.choice((0, x.XCP_DAQ_MODE_TIMESTAMP))
        frames.append(bytes([x.XCP_CC_SET_DAQ_LIST_MODE, mode, d, 0, 0, 0, rng.choice((1, 1, 2, 5)), 0]))
        frames.append(bytes([x.XCP_CC_START_STOP_DAQ_LIST, 2, d, 0]))
    frames.append(bytes([x.XCP_CC_START_STOP_SYNCH, 1]))
    return frames


def _addr_entry(rng: random.Random) -> tuple[int, int]:
    size = rng.choice((1, 2, 4, 8, 16))
    if rng.random() < 0.7:
        return RAM_BASE + rng.randrange(RAM_SIZE - size), size
    return CAL_BASE + rng.randrange(CAL_SIZE - size), size


@pytest.mark.parametrize("impl", IMPLEMENTATIONS)
def test_random_command_streams_give_the_pythons_frames(impl, c_build_dir):
    target = load(impl, c_build_dir)
    for stream in range(STREAMS[impl]):
        rng = random.Random(f"xcp-{stream}")
        py = PySlave()
        c = PilSlave(target) if impl == "c-m4" else HostSlave(target)
        timestamp = rng.getrandbits(32)
        connect = bytes([x.XCP_CC_CONNECT, 0])
        assert c.rx(connect) == py.rx(connect) == 8
        for call in range(CALLS):
            where = f"{impl} stream {stream} call {call}"
            kind = rng.random()
            if kind < 0.2:  # task runs: the application's RAM changes, the event, some frames sent
                for _ in range(rng.choice((1, 1, 3, 20))):
                    offset = rng.randrange(RAM_SIZE - 16)
                    data = bytes(rng.randrange(256) for _ in range(16))
                    py.poke(offset, data)
                    c.poke(offset, data)
                    event = 0 if rng.random() < 0.95 else 1
                    timestamp = (timestamp + 1) & 0xFFFFFFFF
                    py.event(event, timestamp)
                    c.event(event, timestamp)
                    for _ in range(rng.choice((0, 1, 2, 2, 8))):
                        want = py.tx()
                        assert c.tx() == want, where
                assert c.fields() == py.fields(), where
                continue
            if kind < 0.24:
                frames = daq_setup(rng)
            elif kind < 0.32:  # connect again (after a DISCONNECT the rest is ignored)
                frames = [bytes([x.XCP_CC_CONNECT, rng.choice((0, 0, 1, 2))])]
            else:
                frames = [random_command(rng)]
            for frame in frames:
                want = py.rx(frame)
                assert c.rx(frame) == want, f"{where}: {frame.hex()}"
                if rng.random() < 0.9:
                    want = py.tx()
                    assert c.tx() == want, f"{where}: {frame.hex()}"
            assert c.fields() == py.fields(), where
