"""The report's figures draw what moves, keep both traces readable and label every axis."""

from __future__ import annotations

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
