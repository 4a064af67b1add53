"""Figures of a sweep's table: comfort against road holding (a grid: with each controller's
Pareto front), carpet plots over two swept axes, metrics against one swept axis, and the spread
of a Monte Carlo sample's metrics per controller and road class.

Each takes the valid rows only and says in its text how many rows that is; every number in a
title comes from the table. Each ``*_figure`` function returns the figure (what the tests read);
:func:`write_figures` writes them.
"""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.patches  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hil.files import write_bytes_atomic  # noqa: E402

COMFORT_COLUMN = "cg_wk_rms_mps2"
HOLDING_COLUMN = "tyre_load_rms_over_static"
COMFORT_LABEL = "ISO 2631-1 Wk-weighted RMS vertical acceleration at the CG (m/s$^2$)"
HOLDING_LABEL = "dynamic tyre load RMS / static load, pooled over the corners (-)"
PARETO_NAME = "comfort_vs_road_holding.png"
#: Parameter columns that a carpet plot may take as an axis (a road seed is a replicate, not a design axis).
CARPET_EXCLUDED = ("index", "road_seed", "n_substeps", "adaptive_substeps")
#: Units of the parameter columns, for axis labels.
UNITS = {
    "speed_kmh": "km/h",
    "duration_s": "s",
    "body_mass_kg": "kg",
    "ixx_kgm2": "kg m$^2$",
    "iyy_kgm2": "kg m$^2$",
    "ks_npm": "N/m",
    "cs_nspm": "N s/m",
    "kt_npm": "N/m",
    "mu_kg": "kg",
    "gain_alpha": "-",
    "gain_cms_nspm": "N s/m",
    "gain_c_max_nspm": "N s/m",
    "gain_c_min_nspm": "N s/m",
    "gain_c_sky_nspm": "N s/m",
    "gain_c_gnd_nspm": "N s/m",
    "gain_alpha_radps": "rad/s",
    "gain_v_blend_mps": "m/s",
}
DPI = 120


def _save(fig, path: Path) -> None:
    """The PNG written whole (a temporary file, then a rename), as every output of a sweep."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    write_bytes_atomic(path, buf.getvalue())


def pareto_front(x, y) -> np.ndarray:
    """Indices of the points not dominated when both ``x`` and ``y`` are better smaller, by ``x``.

    A point dominates another when it is no worse in both and better in one; equal points
    do not dominate each other, so both stay on the front.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    keep = []
    for i in range(x.size):
        no_worse = (x <= x[i]) & (y <= y[i])
        better = (x < x[i]) | (y < y[i])
        if not np.any(no_worse & better):
            keep.append(i)
    keep = np.array(keep, dtype=int)
    return keep[np.lexsort((y[keep], x[keep]))] if keep.size else keep


def _valid(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r["valid"] and r[COMFORT_COLUMN] is not None and r[HOLDING_COLUMN] is not None]


def road_group(row: dict) -> str:
    """The road of a row as the figures tell roads apart: ``class B`` for an ISO 8608 row, else its road."""
    return f"class {row['road_class']}" if row.get("road_class") else str(row.get("road"))


def _groups(rows: list[dict]) -> list[str]:
    return sorted(dict.fromkeys(road_group(r) for r in rows))


MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def comfort_vs_road_holding_figure(rows: list[dict], title: str, fronts: bool = True):
    """Scatter of every valid row, one colour per controller, one marker per road (class); with
    ``fronts``, each controller's Pareto front as a line. Returns ``(figure, fronts)``: per
    controller the row indices on its front (in order of road holding)."""
    valid = _valid(rows)
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    roads = _groups(valid)
    fig, ax = plt.subplots(figsize=(8.0, 5.5))
    out = {}
    for k, ctl in enumerate(controllers):
        mine = [r for r in valid if r["controller"] == ctl]
        if not mine:
            continue
        x = np.array([r[HOLDING_COLUMN] for r in mine])
        y = np.array([r[COMFORT_COLUMN] for r in mine])
        colour = f"C{k % 10}"
        front = pareto_front(x, y)
        label = f"{ctl} ({len(mine)} runs" + (f", {front.size} on the front)" if fronts else ")")
        for m, road in enumerate(roads):
            at = [i for i, r in enumerate(mine) if road_group(r) == road]
            if at:
                ax.scatter(
                    x[at], y[at], s=16, color=colour, alpha=0.6, marker=MARKERS[m % len(MARKERS)], label=label
                )
                label = None
        if fronts:
            out[ctl] = [mine[i]["index"] for i in front]
            ax.plot(x[front], y[front], "-", color=colour, lw=1.5, drawstyle="steps-post")
    if len(roads) > 1:  # the markers' key, in grey
        for m, road in enumerate(roads):
            ax.scatter([], [], color="0.4", marker=MARKERS[m % len(MARKERS)], label=road)
    ax.set_xlabel(HOLDING_LABEL)
    ax.set_ylabel(COMFORT_LABEL)
    n_invalid = len(rows) - len(valid)
    ax.set_title(
        f"{title}: {len(valid)} valid runs of {len(rows)}"
        + (f" ({n_invalid} not valid, not shown)" if n_invalid else "")
        + (
            "\nlines: Pareto front per controller (lower left is better in both)"
            if fronts
            else "\none point per sampled run; markers: road"
        ),
        fontsize=10,
    )
    if valid:
        ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig, out


def comfort_vs_road_holding(rows: list[dict], path: Path, title: str, fronts: bool = True) -> dict:
    """:func:`comfort_vs_road_holding_figure` written to ``path``; returns the fronts."""
    fig, out = comfort_vs_road_holding_figure(rows, title, fronts)
    _save(fig, path)
    return out


#: The metrics of the spread figure (a Monte Carlo sweep), with their labels.
SPREAD_METRICS = {
    "cg_wk_rms_mps2": "Wk RMS at the CG (m/s$^2$)",
    "seat_wk_rms_mps2": "Wk RMS at the seat (m/s$^2$)",
    "roll_we_rms_radps2": "We RMS roll (rad/s$^2$)",
    "tyre_load_rms_over_static": "dynamic tyre load RMS / static (-)",
    "travel_peak_m": "peak suspension travel (m)",
    "peak_current_a": "peak coil current (A)",
}
SPREAD_NAME = "spread.png"


def spread_figure(rows: list[dict], title: str):
    """One panel per metric of :data:`SPREAD_METRICS` that has a value: a box per controller
    and road (class), the roads side by side in their colours, every run a dot over its box.

    Returns ``(figure, groups)``: per metric, ``{(controller, road): values}`` of the valid rows.
    """
    valid = [r for r in rows if r["valid"]]
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    roads = _groups(valid) or ["-"]
    metrics = [m for m in SPREAD_METRICS if any(r.get(m) is not None for r in valid)] or [COMFORT_COLUMN]
    ncols = min(3, len(metrics))
    nrows = -(-len(metrics) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.6 * nrows + 0.8), squeeze=False)
    width = 0.8 / len(roads)
    groups: dict[str, dict] = {}
    for ax, metric in zip(axes.flat, metrics, strict=False):
        groups[metric] = {}
        for j, road in enumerate(roads):
            offset = -0.4 + width * (j + 0.5)
            for i, ctl in enumerate(controllers):
                values = [r[metric] for r in valid if r["controller"] == ctl and road_group(r) == road]
                values = [v for v in values if v is not None]
                if not values:
                    continue
                groups[metric][(ctl, road)] = values
                colour = f"C{j % 10}"
                ax.boxplot(
                    [values],
                    positions=[i + offset],
                    widths=width * 0.8,
                    patch_artist=True,
                    showfliers=False,
                    boxprops={"facecolor": colour, "alpha": 0.35, "edgecolor": colour},
                    medianprops={"color": colour, "lw": 2},
                    whiskerprops={"color": colour},
                    capprops={"color": colour},
                )
                jitter = np.linspace(-0.25, 0.25, len(values)) * width if len(values) > 1 else np.zeros(1)
                ax.plot(i + offset + jitter, values, ".", color=colour, ms=4, alpha=0.8)
        ax.set_xticks(range(len(controllers)))
        ax.set_xticklabels(controllers, fontsize=8, rotation=15)
        ax.set_xlim(-0.6, len(controllers) - 0.4)
        ax.set_ylabel(SPREAD_METRICS.get(metric, metric), fontsize=8)
        ax.grid(True, axis="y", alpha=0.3)
    for ax in list(axes.flat)[len(metrics) :]:
        ax.set_visible(False)
    Patch = matplotlib.patches.Patch
    handles = [Patch(facecolor=f"C{j % 10}", alpha=0.5, label=r) for j, r in enumerate(roads)]
    fig.legend(handles=handles, loc="upper right", fontsize=8, title="road")
    n_invalid = len(rows) - len(valid)
    fig.suptitle(
        f"{title}: spread of {len(valid)} valid runs of {len(rows)}"
        + (f" ({n_invalid} not valid, not shown)" if n_invalid else "")
        + "\nbox: quartiles and median, whiskers: 1.5 IQR, dots: every run",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 0.92, 1))
    return fig, groups


def carpet_axes(rows: list[dict], parameter_columns) -> list[str]:
    """The numeric parameter columns with more than one value among ``rows``."""
    out = []
    for col in parameter_columns:
        if col in CARPET_EXCLUDED or col not in UNITS:
            continue
        values = {r[col] for r in rows if r[col] is not None}
        if len(values) > 1:
            out.append(col)
    return out


def _label(col: str) -> str:
    name = col[len("gain_") :] + " (gain)" if col.startswith("gain_") else col
    return f"{name} ({UNITS[col]})"


def _pad(ax, xs, ys) -> None:
    """Limits a little beyond the grid's outer values, so that a marker on its edge (the star of
    the lowest cell, the dots of the grid) is drawn whole, not cut by the axes."""
    for values, set_lim in ((xs, ax.set_xlim), (ys, ax.set_ylim)):
        lo, hi = float(values[0]), float(values[-1])
        pad = 0.06 * (hi - lo) if hi > lo else 0.5 * max(abs(lo), 1.0)
        set_lim(lo - pad, hi + pad)


def carpet(rows: list[dict], xcol: str, ycol: str, path: Path, title: str) -> None:
    """:func:`carpet_figure` written to ``path``."""
    _save(carpet_figure(rows, xcol, ycol, title), path)


def carpet_figure(rows: list[dict], xcol: str, ycol: str, title: str):
    """Comfort and road holding over two swept axes: the mean over the rows of each cell, valid rows only."""
    xs = sorted({r[xcol] for r in rows})
    ys = sorted({r[ycol] for r in rows})
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.5))
    counts = np.zeros((len(ys), len(xs)), dtype=int)
    totals = np.zeros((len(ys), len(xs)), dtype=int)
    for r in rows:
        totals[ys.index(r[ycol]), xs.index(r[xcol])] += 1
    for ax, col, label in (
        (axes[0], COMFORT_COLUMN, "Wk RMS at the CG (m/s$^2$)"),
        (axes[1], HOLDING_COLUMN, "dynamic tyre load RMS / static (-)"),
    ):
        grid = np.full((len(ys), len(xs)), np.nan)
        sums = np.zeros_like(grid)
        counts[:] = 0
        for r in rows:  # in row order: a fixed summation order
            if r["valid"] and r[col] is not None:
                i, j = ys.index(r[ycol]), xs.index(r[xcol])
                sums[i, j] += r[col]
                counts[i, j] += 1
        filled = counts > 0
        grid[filled] = sums[filled] / counts[filled]
        if len(xs) > 1 and len(ys) > 1 and np.all(filled):
            cs = ax.contourf(xs, ys, grid, levels=12, cmap="viridis")
            ax.contour(xs, ys, grid, levels=cs.levels, colors="k", linewidths=0.4)
        else:
            cs = ax.pcolormesh(xs, ys, grid, shading="nearest", cmap="viridis")
        ax.plot(*np.meshgrid(xs, ys), "k.", ms=3)
        if len(xs) > 1 and len(ys) > 1 and np.all(filled):
            _pad(ax, xs, ys)  # contourf fills the grid's own extent; pcolormesh has half a cell
        fig.colorbar(cs, ax=ax, label=label)
        ax.set_xlabel(_label(xcol))
        ax.set_ylabel(_label(ycol))
        best = np.unravel_index(np.nanargmin(grid), grid.shape) if np.any(filled) else None
        if best is not None:
            ax.plot(xs[best[1]], ys[best[0]], "r*", ms=12, zorder=5)
            ax.set_title(
                f"lowest {grid[best]:.4g} at {xcol}={xs[best[1]]:g}, {ycol}={ys[best[0]]:g} (red star)",
                fontsize=8,
            )
    per_cell = sorted(set(totals.ravel().tolist()))
    cells = "run" if per_cell == [1] else "runs (mean of the valid ones)"
    fig.suptitle(
        f"{title}: {len(rows)} runs on {len(xs)} x {len(ys)} cells, "
        f"{'/'.join(map(str, per_cell))} {cells} per cell",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def versus_figure(rows: list[dict], xcol: str, title: str):
    """Comfort and road holding against one swept axis (a gain): every valid run a dot, the mean
    over the runs of each value a line (its replicates: road seeds), the lowest mean a star."""
    xs = sorted({r[xcol] for r in rows if r[xcol] is not None})
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.2))
    for ax, col, label in (
        (axes[0], COMFORT_COLUMN, "Wk RMS at the CG (m/s$^2$)"),
        (axes[1], HOLDING_COLUMN, "dynamic tyre load RMS / static (-)"),
    ):
        points = [(r[xcol], r[col]) for r in rows if r["valid"] and r[col] is not None]
        means = []
        for x in xs:
            values = [v for xv, v in points if xv == x]  # in row order: a fixed summation order
            means.append(sum(values) / len(values) if values else np.nan)
        means = np.array(means)
        if points:
            px, py = zip(*points, strict=True)
            ax.plot(px, py, "o", color="C0", ms=4, alpha=0.5, label="run")
        ax.plot(xs, means, "-", color="C1", lw=1.5, label="mean over the runs of a value")
        if np.any(np.isfinite(means)):
            k = int(np.nanargmin(means))
            ax.plot(xs[k], means[k], "r*", ms=12, zorder=5, label="lowest mean")
            ax.set_title(f"lowest mean {means[k]:.4g} at {xcol}={xs[k]:g}", fontsize=8)
        ax.set_xlabel(_label(xcol))
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    n_valid = sum(1 for r in rows if r["valid"])
    fig.suptitle(f"{title}: {n_valid} valid runs of {len(rows)} over {len(xs)} values of {xcol}", fontsize=10)
    fig.tight_layout()
    return fig


def write_figures(
    rows: list[dict], parameter_columns, out_dir: Path, sweep_name: str, grid: bool
) -> list[str]:
    """Every figure of the table into ``out_dir``; returns the file names.

    A grid: comfort against road holding with each controller's Pareto front; per controller,
    a carpet plot over its two numeric swept axes, or comfort and road holding against its one
    swept axis (a one-gain sweep). A Monte Carlo sample (no cells, no design to choose): the
    spread of each metric per controller and road class, and the scatter without fronts.
    """
    out_dir = Path(out_dir)
    names = [PARETO_NAME]
    comfort_vs_road_holding(rows, out_dir / PARETO_NAME, sweep_name, fronts=grid)
    if not grid:
        fig, _ = spread_figure(rows, sweep_name)
        _save(fig, out_dir / SPREAD_NAME)
        return [*names, SPREAD_NAME]
    for ctl in dict.fromkeys(r["controller"] for r in rows):
        mine = [r for r in rows if r["controller"] == ctl]
        axes = carpet_axes(mine, parameter_columns)
        if len(axes) == 2:
            name = f"carpet_{ctl}.png"
            carpet(mine, axes[0], axes[1], out_dir / name, f"{sweep_name}, {ctl}")
        elif len(axes) == 1:
            name = f"{ctl}_vs_{axes[0]}.png"
            _save(versus_figure(mine, axes[0], f"{sweep_name}, {ctl}"), out_dir / name)
        else:
            continue
        names.append(name)
    return names
