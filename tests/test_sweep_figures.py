"""The sweep's figures read back: their axes, artists and data, not only that a file exists."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.lines import Line2D
from matplotlib.patches import PathPatch

from hil.sweep import figures


def _mc_rows() -> list[dict]:
    rows = []
    for k in range(24):
        ctl = ("skyhook_modified", "skyhook_onoff")[k % 2]
        cls = ("B", "C")[(k // 2) % 2]
        rows.append(
            {
                "index": k,
                "controller": ctl,
                "road": "iso8608",
                "road_class": cls,
                "road_seed": k,
                "valid": k != 23,
                "cg_wk_rms_mps2": None if k == 23 else 0.5 + 0.01 * k + (0.5 if cls == "C" else 0.0),
                "tyre_load_rms_over_static": None if k == 23 else 0.2 + 0.003 * k,
                "peak_current_a": None if k == 23 else 1.0 + 0.05 * k,
            }
        )
    return rows


def test_a_monte_carlo_sweep_shows_the_spread_per_metric_controller_and_road_class():
    rows = _mc_rows()
    fig, groups = figures.spread_figure(rows, "mc")
    try:
        shown = [ax for ax in fig.axes if ax.get_visible()]
        # one panel per metric that has values: CG comfort, tyre load, current (others are absent)
        labels = [ax.get_ylabel() for ax in shown]
        assert labels == [figures.SPREAD_METRICS[m] for m in figures.SPREAD_METRICS if m in groups]
        assert set(groups) == {"cg_wk_rms_mps2", "tyre_load_rms_over_static", "peak_current_a"}
        for ax, metric in zip(shown, groups, strict=True):
            assert [t.get_text() for t in ax.get_xticklabels()] == ["skyhook_modified", "skyhook_onoff"]
            boxes = [p for p in ax.patches if isinstance(p, PathPatch)]
            assert len(boxes) == 4  # 2 controllers x 2 road classes
            # every valid run is a dot, and every box's median is its group's median
            dots = np.concatenate([ln.get_ydata() for ln in ax.lines if ln.get_marker() == "."])
            expected = [r[metric] for r in rows if r["valid"]]
            assert sorted(dots.tolist()) == sorted(expected)
            medians = sorted(
                float(ln.get_ydata()[0])
                for ln in ax.lines
                if ln.get_linewidth() == 2 and len(ln.get_xdata()) == 2
            )
            assert medians == pytest.approx(sorted(float(np.median(v)) for v in groups[metric].values()))
        cg = groups["cg_wk_rms_mps2"]
        assert set(cg) == {(c, f"class {k}") for c in ("skyhook_modified", "skyhook_onoff") for k in "BC"}
        assert sum(len(v) for v in cg.values()) == 23  # the row that is not valid is left out
        # road classes told apart: a legend entry and a colour each
        (legend,) = fig.legends
        assert [t.get_text() for t in legend.get_texts()] == ["class B", "class C"]
        colours = {tuple(np.round(h.get_facecolor(), 3)) for h in legend.legend_handles}
        assert len(colours) == 2
        assert "23 valid runs of 24 (1 not valid, not shown)" in fig._suptitle.get_text()
    finally:
        plt.close(fig)


def test_a_monte_carlo_scatter_has_no_fronts_and_marks_the_road_class():
    fig, fronts = figures.comfort_vs_road_holding_figure(_mc_rows(), "mc", fronts=False)
    try:
        (ax,) = fig.axes
        assert fronts == {} and not [ln for ln in ax.lines if ln.get_linestyle() == "-"]
        markers = {c.get_paths()[0].vertices.shape for c in ax.collections if c.get_offsets().size}
        assert len(markers) == 2  # a circle and a square: class B and class C
        assert "class B" in [t.get_text() for t in ax.get_legend().get_texts()]
    finally:
        plt.close(fig)


def _grid_rows(gains, seeds=(1, 2)) -> list[dict]:
    rows = []
    for g in gains:
        for s in seeds:
            k = len(rows)
            rows.append(
                {
                    "index": k,
                    "controller": "skyhook_modified",
                    "road": "iso8608",
                    "road_class": "C",
                    "road_seed": s,
                    "speed_kmh": 72.0,
                    "gain_cms_nspm": g,
                    "valid": True,
                    "cg_wk_rms_mps2": 0.4 + g / 10000.0 + 0.01 * s,
                    "tyre_load_rms_over_static": 0.3 - 0.4 * (g / 1e4) + 0.4 * (g / 1e4) ** 2 + 0.001 * s,
                }
            )
    return rows


def test_a_one_gain_sweep_plots_its_metrics_against_the_gain(tmp_path):
    gains = (1000.0, 2500.0, 5000.0, 10000.0)
    rows = _grid_rows(gains)
    names = figures.write_figures(rows, ("index", "speed_kmh", "gain_cms_nspm"), tmp_path, "one", grid=True)
    assert names == ["comfort_vs_road_holding.png", "skyhook_modified_vs_gain_cms_nspm.png"]
    fig = figures.versus_figure(rows, "gain_cms_nspm", "one")
    try:
        comfort, holding = fig.axes[:2]
        for ax, col in ((comfort, "cg_wk_rms_mps2"), (holding, "tyre_load_rms_over_static")):
            assert "cms_nspm" in ax.get_xlabel()
            (mean,) = [ln for ln in ax.lines if ln.get_linestyle() == "-"]
            assert mean.get_xdata().tolist() == list(gains)
            expected = [np.mean([r[col] for r in rows if r["gain_cms_nspm"] == g]) for g in gains]
            assert mean.get_ydata() == pytest.approx(expected)
            (star,) = [ln for ln in ax.lines if ln.get_marker() == "*"]
            k = int(np.argmin(expected))
            assert (star.get_xdata()[0], star.get_ydata()[0]) == pytest.approx((gains[k], expected[k]))
        assert "5000" in holding.get_title()  # the road-holding optimum is inside the range
    finally:
        plt.close(fig)


def test_the_carpet_star_is_drawn_whole_inside_the_axes(tmp_path, monkeypatch):
    rows = []
    for a in (0.25, 0.5, 0.75):
        for c in (2500.0, 5000.0, 10000.0):
            rows.append(
                {
                    "index": len(rows),
                    "controller": "skyhook_modified",
                    "gain_alpha": a,
                    "gain_cms_nspm": c,
                    "valid": True,
                    "cg_wk_rms_mps2": a + c / 10000.0,  # lowest at the corner (0.25, 2500)
                    "tyre_load_rms_over_static": 1.0 - a - c / 10000.0,  # at the other corner
                }
            )
    drawn = []
    monkeypatch.setattr(figures, "_save", lambda fig, path: drawn.append(fig))
    figures.carpet(rows, "gain_alpha", "gain_cms_nspm", tmp_path / "c.png", "t")
    (fig,) = drawn
    fig.canvas.draw()
    try:
        stars = []
        for ax in fig.axes:
            for ln in ax.lines:
                if isinstance(ln, Line2D) and ln.get_marker() == "*":
                    stars.append((ax, ln))
        assert len(stars) == 2
        corners = set()
        for ax, star in stars:
            x, y = star.get_xdata()[0], star.get_ydata()[0]
            corners.add((x, y))
            # the star's whole marker inside the axes, in display pixels
            px, py = ax.transData.transform((x, y))
            box = ax.get_window_extent()
            radius = star.get_markersize() / 72.0 * fig.dpi / 2
            assert box.x0 + radius <= px <= box.x1 - radius and box.y0 + radius <= py <= box.y1 - radius
        assert corners == {(0.25, 2500.0), (0.75, 10000.0)}
    finally:
        plt.close(fig)


def test_a_monte_carlo_sweep_writes_the_spread_figure(tmp_path):
    names = figures.write_figures(_mc_rows(), ("index", "road_seed"), tmp_path, "mc", grid=False)
    assert names == ["comfort_vs_road_holding.png", "spread.png"]
    assert plt.imread(tmp_path / "spread.png").shape[2] in (3, 4)
