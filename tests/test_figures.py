"""The report's figures draw what moves, keep both traces readable and label every axis."""

from __future__ import annotations

import numpy as np
import pytest

from hil.analysis import figures
from hil.control.reference import PassiveController, SkyhookReference
from hil.sim.mil import run_mil
from plant.models import damper_for
from plant.scenario import load_scenario


@pytest.fixture
def kept(monkeypatch):
    """The figures each function saved, kept open for inspection."""
    saved = []

    def keep(fig, path):
        fig.savefig(path, dpi=40)
        saved.append(fig)
        return path

    monkeypatch.setattr(figures, "_save", keep)
    return saved


@pytest.fixture(scope="module")
def pitch_runs():
    sc = load_scenario("pitch")
    damper = damper_for("paper")
    passive = run_mil(sc, PassiveController())
    semi = run_mil(sc, SkyhookReference(damper.characteristic_curves()), damper=damper)
    return passive, semi


SHORT_BUMP = """name = "short_bump"
duration_s = 0.6
speed_kmh = 20.0

[[bump]]
track = "left"
front_axle_arrival_s = 0.1
length_m = 0.40
height_m = 0.075
"""


@pytest.mark.parametrize(("law", "label"), [("groundhook", "groundhook"), ("sh_add", "SH-ADD")])
def test_the_force_tracking_legend_names_the_law_of_the_run(kept, tmp_path, law, label):
    from hil.control.family import CONTROLLERS

    path = tmp_path / "short.toml"
    path.write_text(SHORT_BUMP)
    damper = damper_for("paper")
    semi = run_mil(load_scenario(path), CONTROLLERS[law](damper.characteristic_curves()), damper=damper)
    assert semi.controller == law
    figures.force_tracking(semi, tmp_path, "hil sim")
    fig = kept[0]
    for ax, c in zip(fig.axes, range(4), strict=True):
        desired = next(line for line in ax.get_lines() if line.get_label().startswith("desired"))
        assert desired.get_label() == f"desired ({label})"
        assert (desired.get_ydata() == semi.desired_force_n[:, c]).all()
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend[0] == f"desired ({label})" and not any("skyhook)" in t for t in legend)
    assert fig._suptitle.get_text().endswith(f"force tracking, {label}")


def _panels(fig):
    return [ax for ax in fig.axes if ax.get_ylabel()]


def test_the_pitch_test_draws_no_empty_roll_panels(pitch_runs, kept, tmp_path):
    passive, semi = pitch_runs
    figures.body_motion(passive, semi, tmp_path, "hil sim")
    fig = kept[0]
    labels = [ax.get_ylabel().split("\n")[0] for ax in _panels(fig)]
    assert "roll rate" not in labels and "roll angle" not in labels
    assert labels == ["body jerk", "body vertical acceleration", "body heave", "pitch rate", "pitch angle"]
    assert "not drawn: roll rate, roll angle" in fig._suptitle.get_text()


def test_a_panel_where_semi_active_peaks_dwarf_passive_is_symlog(pitch_runs, kept, tmp_path):
    passive, semi = pitch_runs
    figures.body_motion(passive, semi, tmp_path, "hil sim")
    by_label = {ax.get_ylabel().split("\n")[0]: ax for ax in _panels(kept[0])}
    jerk = by_label["body jerk"]
    p_peak = abs(figures.metric_series(passive, "jerk")).max()
    s_peak = abs(figures.metric_series(semi, "jerk")).max()
    assert s_peak > figures.SYMLOG_PEAK_RATIO * p_peak  # the case: the semi-active jerk spikes
    assert jerk.get_yscale() == "symlog" and "symlog" in jerk.get_ylabel()
    assert by_label["body heave"].get_yscale() == "linear"
    # the passive trace is drawn above the semi-active one
    lines = {line.get_label(): line for line in jerk.get_lines()}
    assert lines["passive"].get_zorder() > lines["semi-active"].get_zorder()


def test_the_hil_figure_labels_its_axes_and_keeps_text_off_the_bars(kept, tmp_path):
    stats = {
        "frames": {"PLANT_SENSORS": 601, "ECU_DAMPER_CMD": 601, "PLANT_STATUS": 61},
        "plant": {
            "commands_rejected": {"crc": 0, "counter": 0, "length": 0, "range": 0},
            "late_commands": 0,
            "mode": "lockstep",
            "command_latency_s": {
                "histogram_us": [5, 3],
                "histogram_edges_us": [0, 10, 20],
                "p50": 8e-6,
                "p99": 1.9e-5,
            },
        },
        "ecu": {"crc_error_count": 2, "counter_error_count": 0},
        "measured_bus_load_pct": 12.5,
    }
    figures.hil_figure(stats, "roll", tmp_path, "hil run")
    ax1, ax2 = kept[0].axes[:2]
    assert ax1.get_ylabel() == "frames in the log" and ax2.get_ylabel() == "commands"
    assert ax1.get_xlabel() == "ECU receive errors: crc_error 2"
    assert not ax1.texts  # nothing written over the bars


def _hil_stats(mode: str, late: int, missed: int, ticks_done: int) -> dict:
    return {
        "frames": {"PLANT_SENSORS": ticks_done + 1, "ECU_DAMPER_CMD": ticks_done + 1},
        "plant": {
            "commands_rejected": {"crc": 0, "counter": 0, "length": 0, "range": 0},
            "late_commands": late,
            "missed_deadlines": missed,
            "ticks_done": ticks_done,
            "mode": mode,
            "command_latency_s": {
                "histogram_us": [5, 3],
                "histogram_edges_us": [0, 10, 20],
                "p50": 8e-6,
                "p99": 2e-5,
            },
        },
        "ecu": {},
        "measured_bus_load_pct": 12.5,
    }


def _timing(period_s: float, n: int, late=(), missed=()) -> dict:
    ticks = np.arange(n)
    return {
        "period_s": period_s,
        "latency_tick": ticks,
        "latency_us": 100.0 + 10.0 * (ticks % 7),
        "late_command_ticks": np.asarray(late, dtype=np.int64),
        "missed_deadline_ticks": np.asarray(missed, dtype=np.int64),
    }


def _fault_spans(ax) -> dict:
    return {
        p.get_gid().removeprefix(figures.FAULT_GID + ":"): (p.get_x(), p.get_x() + p.get_width())
        for p in ax.patches
        if (p.get_gid() or "").startswith(figures.FAULT_GID)
    }


@pytest.mark.parametrize("period_s", [0.001, 0.002])
def test_the_hil_figure_draws_the_runs_deadline_and_when_it_was_missed(kept, tmp_path, period_s):
    stats = _hil_stats("realtime", late=2, missed=3, ticks_done=599)
    timing = _timing(period_s, 600, late=[40, 41], missed=[100, 250, 251])
    figures.hil_figure(stats, "roll", tmp_path, "hil run", timing)
    _, hist, over_time = kept[0].axes[:3]
    (deadline,) = [line for line in hist.get_lines() if line.get_gid() == "deadline"]
    assert list(deadline.get_xdata()) == [1e6 * period_s] * 2  # a vertical line at the period, in us
    (deadline,) = [line for line in over_time.get_lines() if line.get_gid() == "deadline"]
    assert list(deadline.get_ydata()) == [1e6 * period_s] * 2
    lines = {line.get_gid(): line for line in over_time.get_lines()}
    assert list(lines["missed-deadlines"].get_xdata()) == pytest.approx(
        [100 * period_s, 250 * period_s, 251 * period_s]
    )
    assert list(lines["late-commands"].get_xdata()) == pytest.approx([40 * period_s, 41 * period_s])
    latency = next(line for line in over_time.get_lines() if line.get_label() == "command latency")
    assert list(latency.get_xdata()) == pytest.approx(list(timing["latency_tick"] * period_s))
    assert list(latency.get_ydata()) == list(timing["latency_us"])
    assert "3 missed deadlines in 600 ticks" in over_time.get_title()
    # the histogram is of the same latencies, the deadline inside its range
    assert sum(p.get_height() for p in hist.patches) == 600
    assert hist.get_xlim()[0] < 1e6 * period_s < hist.get_xlim()[1]


def test_fault_windows_are_the_faults_ticks():
    from hil.faults.spec import parse_faults

    faults = parse_faults(
        ["drop:ECU_DAMPER_CMD@100-150", "kill:ECU@250,restart=30", "freeze:PLANT_SENSORS.BodyVel_FL@500-"]
    )
    windows = figures.fault_windows(faults, 600, 0.002)
    assert [(w["start_tick"], w["end_tick"]) for w in windows] == [(100, 150), (250, 280), (500, 600)]
    assert [t for w in windows for t in (w["start_s"], w["end_s"])] == pytest.approx(
        [0.2, 0.3, 0.5, 0.56, 1.0, 1.2]
    )
    assert windows[0]["spec"] == faults[0].spec()
    (kill,) = figures.fault_windows(parse_faults(["kill:ECU@250"]), 600, 0.001)
    assert (kill["start_tick"], kill["end_tick"]) == (250, 600)  # never restarted: to the end


def test_a_fault_run_shades_its_windows_on_every_time_plot(pitch_runs, kept, tmp_path):
    from hil.faults.spec import parse_faults

    passive, semi = pitch_runs
    faults = parse_faults(["drop:ECU_DAMPER_CMD@1000-1050", "kill:ECU@2000,restart=200"])
    n_ticks = semi.trace.shape[0] - 1
    windows = figures.fault_windows(faults, n_ticks, semi.period_s)
    expected = {
        f.spec(): (w["start_tick"] * semi.period_s, w["end_tick"] * semi.period_s)
        for f, w in zip(faults, windows, strict=True)
    }
    assert expected[faults[1].spec()] == pytest.approx((2.0, 2.2))
    figures.body_motion(passive, semi, tmp_path, "hil run", windows)
    figures.current(semi, tmp_path, "hil run", windows)
    figures.hil_figure(
        _hil_stats("lockstep", 0, 0, n_ticks),
        "pitch",
        tmp_path,
        "hil run",
        _timing(semi.period_s, n_ticks + 1),
        windows,
    )
    body, cur, hil = kept
    time_axes = _panels(body) + [ax for ax in cur.axes if ax.get_ylabel()] + [hil.axes[2]]
    assert len(time_axes) == 5 + 4 + 1
    for ax in time_axes:
        spans = _fault_spans(ax)
        assert spans.keys() == expected.keys()
        for spec, (x0, x1) in spans.items():
            assert (x0, x1) == pytest.approx(expected[spec])
    assert not _fault_spans(hil.axes[0]) and not _fault_spans(hil.axes[1])  # not on the bars or histogram
    assert faults[0].spec() in body._suptitle.get_text()
    # a run without faults shades nothing
    kept.clear()
    figures.body_motion(passive, semi, tmp_path, "hil sim")
    assert not any(_fault_spans(ax) for ax in kept[0].axes)
