"""pyxcp's ``Master`` against the ECU node (Python firmware and C twin): measure the live state at its
A2L addresses, watch it in a DAQ list on the 1 ms event, and calibrate while the car drives: the
working page, a gain downloaded into it taking effect at the next tick, a refused block, back to the
reference page; each change in the node's events and counters."""

from __future__ import annotations

import json
import struct

import pytest
from ecu_rig import Rig
from pyxcp.config import create_application_from_config
from pyxcp.daq_stim import DaqList
from pyxcp.master import Master
from test_xcp_pyxcp import Records

from firmware_py import xcp as x
from firmware_py.calibration import ECU_CAL
from firmware_py.messages import ECU_STATE_RUN, XCP_CMD_FRAME_ID, XCP_RES_FRAME_ID
from firmware_py.skyhook import SKYHOOK_GAIN_MAX_MN_PER_LSB
from firmware_py.xcp_map import (
    ECU_CAL_REF_ADDR,
    ECU_STATE_ADDR,
    XCP_CAL_PAGE_REFERENCE,
    XCP_CAL_PAGE_WORKING,
    XCP_CAL_SEGMENT,
)
from hil.twin.backends import open_firmware
from hil.twin.calibration import load_calibration
from hil.twin.xcp_memory import fields

BODY = [300, -200, 120, -40]
WHEEL = [-400, 300, 20, 600]
BOTH = x.XCP_PAGE_MODE_XCP | x.XCP_PAGE_MODE_ECU


def offset(c_name: str, field: str) -> int:
    return next(f.offset for f in fields(c_name) if f.name == field)


@pytest.mark.parametrize("kind", ["python", "c", "pil"])
def test_pyxcp_measures_and_calibrates_the_running_ecu(kind, c_build_dir, tmp_path):
    firmware = open_firmware(kind, load_calibration("paper"), c_build_dir)
    events = open(tmp_path / "events.jsonl", "w", encoding="ascii", buffering=1)
    gain_addr = ECU_CAL_REF_ADDR + offset("ecu_cal_t", "skyhook_gain_abs_mn_per_lsb")
    currents_addr = ECU_STATE_ADDR + offset("ecu_state_t", "current_ma")
    state_addr = ECU_STATE_ADDR + offset("ecu_state_t", "state")
    # the emulated Cortex-M4 takes most of a millisecond a task run: its plant sends every 3 ms,
    # so the node's receive queue never overflows (it would drop the master's commands)
    rig = Rig(firmware, "lockstep", 0.003 if kind == "pil" else 0.001, body=BODY, wheel=WHEEL)
    rig.node.events_file = events
    with rig:
        config = create_application_from_config(
            {
                "Transport": {
                    "CAN": {
                        "interface": "virtual",
                        "channel": rig.channel,
                        "fd": True,
                        "can_id_master": XCP_CMD_FRAME_ID,
                        "can_id_slave": XCP_RES_FRAME_ID,
                    }
                }
            }
        )
        daq = [
            DaqList(
                name="ecu",
                event_num=x.XCP_EVENT_1MS,
                stim=False,
                enable_timestamps=True,
                measurements=[
                    ("current_fl", currents_addr, 0, "U16"),
                    ("current_rr", currents_addr + 6, 0, "U16"),
                    ("state", state_addr, 0, "U8"),
                ],
                priority=0,
                prescaler=1,
            )
        ]
        policy = Records(daq)  # test_xcp_pyxcp's: every record pyxcp decodes
        bus = rig._bus()
        node = rig.node
        try:
            with Master("can", config=config, policy=policy, transport_layer_interface=bus) as master:
                master.connect()
                assert master.identifier(1) == "ecu"  # the A2L's name: dbc/ecu.a2l
                before = list(struct.unpack("<4H", master.shortUpload(8, currents_addr)))
                assert before == list(node.state.current_ma)
                assert master.shortUpload(1, state_addr) == bytes([ECU_STATE_RUN])

                # the working page: a copy of the reference; the ECU on it from the next tick
                assert master.getCalPage(x.XCP_PAGE_MODE_ECU, XCP_CAL_SEGMENT) == XCP_CAL_PAGE_REFERENCE
                master.setCalPage(BOTH, XCP_CAL_SEGMENT, XCP_CAL_PAGE_WORKING)
                rig.wait(lambda: node.xcp_calibrations == 1, "the working page taken")
                # half the body gain, downloaded into the page the ECU runs on
                half = ECU_CAL.skyhook_gain_abs_mn_per_lsb // 2
                master.setMta(gain_addr)
                master.download(struct.pack("<i", half))
                rig.wait(lambda: node.xcp_calibrations == 2, "the gain taken")
                assert node.state.skyhook.gain_abs_mn_per_lsb == half
                rig.wait(
                    lambda: list(struct.unpack("<4H", master.shortUpload(8, currents_addr))) != before,
                    "the commands follow the new gain",
                )
                # a gain ecu_calibrate refuses: the ECU stays on its block, the page says so
                master.setMta(gain_addr)
                master.download(struct.pack("<i", SKYHOOK_GAIN_MAX_MN_PER_LSB + 1))
                rig.wait(lambda: node.xcp_refused == 1, "the bad gain refused")
                assert node.state.skyhook.gain_abs_mn_per_lsb == half
                assert master.getCalPage(x.XCP_PAGE_MODE_ECU, XCP_CAL_SEGMENT) == XCP_CAL_PAGE_WORKING
                # DAQ on the 1 ms event: the currents the ECU commands (constant velocities: constant)
                policy.setup()
                policy.start()
                rig.wait(lambda: len(policy.records) >= 50, "50 DAQ records")
                policy.stop()
                now = list(node.state.current_ma)
                last = [values for _daq, _ts, values in policy.records[-10:]]
                assert all(r == [now[0], now[3], ECU_STATE_RUN] for r in last), last
                master.setCalPage(BOTH, XCP_CAL_SEGMENT, XCP_CAL_PAGE_REFERENCE)
                rig.wait(lambda: node.xcp_calibrations == 3, "back to the reference page")
                assert node.state.skyhook.gain_abs_mn_per_lsb == ECU_CAL.skyhook_gain_abs_mn_per_lsb
                master.disconnect()
        finally:
            bus.shutdown()
        counters = node.counters()
    events.close()
    assert counters["xcp"] == "on"
    assert (counters["xcp_calibrations"], counters["xcp_refused"]) == (3, 1)
    taken = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    taken = [(e["calibration"], e["rc"] == 0) for e in taken if "calibration" in e]
    assert taken == [("working", True), ("working", True), ("working", False), ("reference", True)]


def test_a_run_calibrated_live_is_said_so_by_the_verdict(tmp_path):
    from hil.analysis.validity import calibration_live_reasons, ecu_events, live_calibrations

    events = tmp_path / "ecu_events.jsonl"
    events.write_text(
        "\n".join(
            json.dumps(e)
            for e in (
                {"run": 0, "state": 0},
                {"run": 120, "calibration": "working", "rc": 0},
                {"run": 300, "calibration": "working", "rc": -3},
                {"run": 450, "calibration": "reference", "rc": 0},
            )
        )
        + "\n"
    )
    taken = live_calibrations(ecu_events([events]))
    assert taken == [(120, "working", 0), (300, "working", -3), (450, "reference", 0)]
    assert calibration_live_reasons(taken) == [
        "the ECU was calibrated live over XCP at task run 120 (working page), 450 (reference page): "
        "the run's numbers mix calibrations"
    ]
    assert calibration_live_reasons([(300, "working", -3)]) == []  # refused: the run kept its block
