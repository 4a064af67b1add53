"""``ecu_calibrate``: a live change of the block the ECU runs on (XCP's working page), taking effect at
the next tick and keeping the run's state; refusals that change nothing; the C twin the same."""

from __future__ import annotations

import copy

import pytest
from test_ecu import Plant

from firmware_py.calibration import ECU_CAL
from firmware_py.current_generator import current_gen_i32
from firmware_py.ecu import ECU_INIT_E_CALIBRATION, ecu_calibrate, ecu_init, ecu_step
from firmware_py.ecu_cal import (
    ECU_INIT_E_CAL_LAYOUT,
    ECU_INIT_E_CAL_VERSION,
    ECU_SENSING_PRODUCTION,
    ecu_cal_image,
)
from firmware_py.messages import ECU_STATE_RUN, unpack_ecu_damper_cmd
from firmware_py.skyhook import SKYHOOK_GAIN_MAX_MN_PER_LSB, skyhook_force_i32
from hil.port import vectors
from hil.twin import build as build_c

BODY = [300, -200, 120, -40]
WHEEL = [-400, 300, 20, 600]


def softer() -> object:
    """The committed block with half the skyhook gains and every map force 10 % lower (a page an
    engineer edited: its CRC is still the original's)."""
    cal = copy.deepcopy(ECU_CAL)
    cal.skyhook_gain_rel_mn_per_lsb //= 2
    cal.skyhook_gain_abs_mn_per_lsb //= 2
    cal.force_mn = tuple(tuple(f - f // 10 for f in curve) for curve in cal.force_mn)
    return cal


def running():
    state, plant = ecu_init(ECU_CAL), Plant()
    for _ in range(3):
        ecu_step(state, [plant.sensors(BODY, WHEEL)])
    assert state.state == ECU_STATE_RUN
    return state, plant


def command(tx):
    return unpack_ecu_damper_cmd(next(d for i, d in tx if i == 0x101)).current_ma


def test_the_next_tick_runs_on_the_new_block_and_the_run_goes_on():
    state, plant = running()
    before = vectors.state_fields(state)
    new = softer()
    assert ecu_calibrate(state, new) == 0
    after = vectors.state_fields(state)
    assert after == before  # every run-time field kept (vectors' state, without the instances)
    assert state.skyhook.gain_rel_mn_per_lsb == new.skyhook_gain_rel_mn_per_lsb
    assert state.current_gen.p_force_mn is new.force_mn
    assert state.cal is new and state.body_control.cal is new
    got = command(ecu_step(state, [plant.sensors(BODY, WHEEL)]))
    want = [
        current_gen_i32(state.current_gen, skyhook_force_i32(state.skyhook, b, w), w - b)[0]
        for b, w in zip(BODY, WHEEL, strict=True)
    ]
    assert got == want
    fresh, fresh_plant = ecu_init(ECU_CAL), Plant()  # the old block's command differs
    for _ in range(4):
        old = command(ecu_step(fresh, [fresh_plant.sensors(BODY, WHEEL)]))
    assert old != got
    assert (
        state.state == ECU_STATE_RUN and state.valid_frames == 3
    )  # nothing restarted (4 frames, the first E2E INITIAL)


def _bad(change):
    cal = copy.deepcopy(ECU_CAL)
    change(cal)
    return cal


@pytest.mark.parametrize(
    "cal, code",
    [
        (_bad(lambda c: setattr(c, "format_version", c.format_version + 1)), ECU_INIT_E_CAL_VERSION),
        (_bad(lambda c: setattr(c, "num_velocity", c.max_velocity + 1)), ECU_INIT_E_CAL_LAYOUT),
        (_bad(lambda c: setattr(c, "sensing", ECU_SENSING_PRODUCTION)), ECU_INIT_E_CALIBRATION),
        (
            _bad(lambda c: setattr(c, "skyhook_gain_abs_mn_per_lsb", SKYHOOK_GAIN_MAX_MN_PER_LSB + 1)),
            ECU_INIT_E_CALIBRATION,
        ),
        (
            _bad(lambda c: setattr(c, "velocity_raw", (c.velocity_raw[0],) + tuple(c.velocity_raw[:-1]))),
            ECU_INIT_E_CALIBRATION,
        ),
    ],
    ids=["version", "layout", "sensing", "gain", "map"],
)
def test_a_refused_block_changes_nothing(cal, code):
    state, _ = running()
    before = vectors.state_fields(state)
    running_cal = state.cal
    assert ecu_calibrate(state, cal) == code
    assert vectors.state_fields(state) == before and state.cal is running_cal


def test_the_crc_is_not_checked_live():
    cal = softer()
    assert cal.crc == ECU_CAL.crc  # the copied page keeps the original's CRC, now wrong
    state, _ = running()
    assert ecu_calibrate(state, cal) == 0


@pytest.mark.parametrize("sanitize", [False, True], ids=["c-host", "c-host-ubsan"])
def test_the_c_twin_calibrates_live_bit_exact(sanitize, c_build_dir):
    twin = build_c.load_host(c_build_dir, sanitize=sanitize)
    py, plant = ecu_init(ECU_CAL), Plant()
    c = twin.ecu_init(bytes(ecu_cal_image(ECU_CAL)))
    new, bad = (
        softer(),
        _bad(lambda x: setattr(x, "skyhook_gain_rel_mn_per_lsb", SKYHOOK_GAIN_MAX_MN_PER_LSB + 1)),
    )
    for k in range(40):
        if k == 10:
            assert twin.ecu_calibrate(c, bytes(ecu_cal_image(bad))) == ecu_calibrate(py, bad) != 0
        if k == 20:
            assert twin.ecu_calibrate(c, bytes(ecu_cal_image(new))) == ecu_calibrate(py, new) == 0
        if k == 30:
            assert twin.ecu_calibrate(c, bytes(ecu_cal_image(ECU_CAL))) == ecu_calibrate(py, ECU_CAL) == 0
        rx = [plant.sensors([b + 7 * k for b in BODY], WHEEL)]
        assert twin.ecu_step(c, rx) == ecu_step(py, rx), k
        got = twin.fields(c)
        want = vectors.state_fields(py)
        assert {k2: got[k2] for k2 in want} == want, k
