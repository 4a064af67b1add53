"""The XCP slave driven by pyxcp's ``Master`` over a python-can virtual bus, set up as pyxcp's
documentation has it for CAN (its traitlets configuration through
``create_application_from_config``: transport CAN, CAN FD on, the identifiers
``XCP_CMD_FRAME_ID``/``XCP_RES_FRAME_ID``), the bus handed in as ``transport_layer_interface``
(pyxcp's way for a user-supplied python-can bus). The slave (the Python one, and the C host
twin through ctypes) runs on its test application in a 1 ms loop of its own, as a task would:
the commands received, the application's memory set for the tick, ``xcp_event`` with the tick
as the timestamp, the frames sent. The DAQ list is pyxcp's own high-level ``DaqList`` (no A2L
needed: the measurements are given by address and type), received by a ``DaqOnlinePolicy``.
"""

from __future__ import annotations

import logging
import struct
import threading
import time
import uuid

import can
import pytest
from pyxcp.config import create_application_from_config
from pyxcp.daq_stim import DaqList, DaqOnlinePolicy
from pyxcp.master import Master
from pyxcp.master.errorhandler import SystemExit as PyxcpError  # what its error handler raises
from xcp_app import CAL_BASE, ID_NAME, RAM_BASE, HostSlave, PySlave, reference_byte

from firmware_py import xcp as x
from firmware_py.messages import XCP_CMD_FRAME_ID, XCP_RES_FRAME_ID
from hil.twin import build as build_c

TX_PER_TICK = 4  # frames the loop sends per 1 ms run (mailboxes)
DAQ_RECORDS = 50  # records of the 1 ms list to wait for
WAIT_S = 20.0


def tick_values(t: int) -> bytes:
    """What the loop's 'ECU' writes at RAM_BASE for tick ``t``: u32 7t, i16 -t, u8 t, pad, u64 t << 20."""
    return struct.pack("<IhBxQ", (7 * t) & 0xFFFFFFFF, -(t & 0x7FFF), t & 0xFF, t << 20)


def slave_loop(slave, channel: str, stop: threading.Event, ready: threading.Event) -> None:
    bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    ready.set()
    tick = 0
    nxt = time.monotonic()
    try:
        while not stop.is_set():
            while (m := bus.recv(0)) is not None:
                if m.arbitration_id == XCP_CMD_FRAME_ID:
                    slave.rx(bytes(m.data))
            tick += 1
            slave.poke(0, tick_values(tick))
            slave.event(x.XCP_EVENT_1MS, tick)
            for _ in range(TX_PER_TICK):
                frame = slave.tx()
                if not frame:
                    break
                bus.send(
                    can.Message(
                        arbitration_id=XCP_RES_FRAME_ID,
                        data=frame,
                        is_fd=True,
                        is_extended_id=False,
                        bitrate_switch=True,
                    )
                )
            nxt += 0.001
            time.sleep(max(0.0, nxt - time.monotonic()))
    finally:
        bus.shutdown()


class Records(DaqOnlinePolicy):
    """Every record pyxcp decodes: ``(list, slave timestamp in ns, values)``."""

    def __init__(self, daq_lists) -> None:
        # with a logger given pyxcp does not look for its command-line application (whose
        # configuration would say PID_OFF): no PID_OFF, as its fallback without one has it
        super().__init__(daq_lists, logger=logging.getLogger("test_xcp_pyxcp"))
        self.pid_off = False
        self.records = []
        self.lock = threading.Lock()

    def initialize(self):
        pass

    def finalize(self):
        pass

    def on_daq_list(self, daq_list, timestamp0, timestamp1, payload):
        with self.lock:
            self.records.append((daq_list, timestamp1, list(payload)))

    def count(self, daq_list: int) -> int:
        with self.lock:
            return sum(1 for r in self.records if r[0] == daq_list)


def make_slave(kind: str, c_build_dir):
    if kind == "python":
        return PySlave()
    reason = build_c.zig_missing_reason()
    if reason is not None:
        pytest.fail(reason, pytrace=False)
    return HostSlave(build_c.load_host(c_build_dir))


@pytest.mark.parametrize("kind", ["python", "c-host"])
def test_pyxcp_master_measures_and_calibrates(kind, c_build_dir):
    slave = make_slave(kind, c_build_dir)
    channel = f"xcp-{uuid.uuid4().hex}"
    stop, ready = threading.Event(), threading.Event()
    thread = threading.Thread(target=slave_loop, args=(slave, channel, stop, ready))
    thread.start()
    ready.wait()
    config = create_application_from_config(
        {
            "Transport": {
                "CAN": {
                    "interface": "virtual",
                    "channel": channel,
                    "fd": True,
                    "can_id_master": XCP_CMD_FRAME_ID,
                    "can_id_slave": XCP_RES_FRAME_ID,
                }
            }
        }
    )
    daq_lists = [
        DaqList(
            name="fast",
            event_num=x.XCP_EVENT_1MS,
            stim=False,
            enable_timestamps=True,
            measurements=[
                ("counter7", RAM_BASE, 0, "U32"),
                ("neg", RAM_BASE + 4, 0, "I16"),
                ("byte", RAM_BASE + 6, 0, "U8"),
                ("wide", RAM_BASE + 8, 0, "U64"),
            ],
            priority=0,
            prescaler=1,
        ),
        DaqList(
            name="slow",
            event_num=x.XCP_EVENT_1MS,
            stim=False,
            enable_timestamps=False,
            measurements=[("counter7", RAM_BASE, 0, "U32"), ("wide", RAM_BASE + 8, 0, "U64")],
            priority=0,
            prescaler=10,
        ),
    ]
    policy = Records(daq_lists)
    bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    try:
        with Master("can", config=config, policy=policy, transport_layer_interface=bus) as master:
            conn = master.connect()
            assert (conn.maxCto, conn.maxDto) == (x.XCP_MAX_CTO, x.XCP_MAX_DTO)
            assert conn.resource.daq and conn.resource.calpag and not conn.resource.pgm
            assert conn.commModeBasic.byteOrder == "INTEL" and conn.commModeBasic.addressGranularity == "BYTE"
            status = master.getStatus()
            assert not status.sessionStatus.daqRunning
            info = master.getCommModeInfo()
            assert (info.maxBs, info.minSt, info.xcpDriverVersionNumber) == (0, 0, x.XCP_DRIVER_VERSION)
            assert master.identifier(1) == ID_NAME.decode()

            master.setMta(RAM_BASE + 0x200)
            master.download(bytes(range(1, 41)))
            master.setMta(RAM_BASE + 0x200)
            assert master.upload(40)[:40] == bytes(range(1, 41))
            assert master.shortUpload(4, RAM_BASE + 0x204) == bytes(range(5, 9))

            master.setMta(CAL_BASE)
            master.download(b"\x55\x66")
            assert master.shortUpload(3, CAL_BASE) == bytes([0x55, 0x66, reference_byte(2)])
            master.setCalPage(x.XCP_PAGE_MODE_XCP | x.XCP_PAGE_MODE_ECU, 0, 1)
            assert master.getCalPage(x.XCP_PAGE_MODE_XCP, 0) == 1
            assert master.getCalPage(x.XCP_PAGE_MODE_ECU, 0) == 1
            assert master.shortUpload(3, CAL_BASE) == bytes(reference_byte(i) for i in range(3))
            master.setMta(CAL_BASE)
            with pytest.raises(PyxcpError) as refused:  # the reference page is read-only
                master.download(b"\x00")
            assert str(refused.value.error_code) == "ERR_ACCESS_DENIED"
            master.setCalPage(x.XCP_PAGE_MODE_XCP | x.XCP_PAGE_MODE_ECU, 0, 0)
            assert master.getCalPage(x.XCP_PAGE_MODE_XCP, 0) == 0
            assert master.shortUpload(2, CAL_BASE) == b"\x55\x66"
            master.copyCalPage(0, 1, 0, 0)
            assert master.shortUpload(2, CAL_BASE) == bytes(reference_byte(i) for i in range(2))

            daq_info = master.getDaqInfo()  # processor, resolution, and the event channels by name
            assert daq_info["valid"] == {"processor": True, "resolution": True, "events": True}
            assert daq_info["processor"]["properties"]["configType"] == "DYNAMIC"
            assert daq_info["processor"]["maxDaq"] == x.XCP_DAQ_LISTS_MAX
            assert daq_info["resolution"]["maxOdtEntrySizeDaq"] == x.XCP_ODT_ENTRY_SIZE_MAX
            assert daq_info["resolution"]["timestampMode"]["unit"] == "DAQ_TIMESTAMP_UNIT_1MS"
            [event] = daq_info["channels"]
            assert (event["name"], event["cycle"], event["unit"]) == ("1ms", 1, "EVENT_CHANNEL_TIME_UNIT_1MS")

            policy.setup()
            assert policy.first_pids() == [0, 1]
            policy.start()
            deadline = time.monotonic() + WAIT_S
            while (policy.count(0) < DAQ_RECORDS or policy.count(1) < 3) and time.monotonic() < deadline:
                time.sleep(0.01)
            assert master.getStatus().sessionStatus.daqRunning
            clock = master.getDaqClock().timestamp
            policy.stop()
            assert not master.getStatus().sessionStatus.daqRunning
            master.disconnect()
    finally:
        stop.set()
        thread.join()
        bus.shutdown()

    # pyxcp orders a record's values as it packed the ODTs (headers) and gives the slave's
    # timestamps in ns from the list's first record
    names = [[name for name, _type in d.headers] for d in daq_lists]
    fast = [(ts, dict(zip(names[0], v, strict=True))) for daq, ts, v in policy.records if daq == 0]
    slow = [dict(zip(names[1], v, strict=True)) for daq, _ts, v in policy.records if daq == 1]
    assert len(fast) >= DAQ_RECORDS and len(slow) >= 3
    first = fast[0][1]["wide"] >> 20  # the first record's tick
    ticks = []
    for ts, values in fast:
        assert ts % 1_000_000 == 0  # whole 1 ms ticks
        tick = first + ts // 1_000_000
        want = struct.unpack("<IhBxQ", tick_values(tick))
        assert values == dict(zip(("counter7", "neg", "byte", "wide"), want, strict=True)), tick
        ticks.append(tick)
    assert ticks == sorted(set(ticks))
    assert ticks[DAQ_RECORDS - 1] <= clock  # GET_DAQ_CLOCK came after these records were sampled
    for values in slow:  # every tenth tick, one tick's values whole
        assert values["counter7"] == (7 * (values["wide"] >> 20)) & 0xFFFFFFFF
