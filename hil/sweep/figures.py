"""Figures of a sweep's table: comfort against road holding with each controller's Pareto front, carpet plots.

Both take the valid rows only and say in their text how many rows that is; every number in a
title comes from the table.
"""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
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


def comfort_vs_road_holding(rows: list[dict], path: Path, title: str) -> dict:
    """Scatter of every valid row, one colour per controller, each controller's Pareto front as a line.

    Returns per controller the row indices on its front (in order of road holding).
    """
    valid = _valid(rows)
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    fig, ax = plt.subplots(figsize=(8.0, 5.5))
    fronts = {}
    for k, ctl in enumerate(controllers):
        mine = [r for r in valid if r["controller"] == ctl]
        if not mine:
            continue
        x = np.array([r[HOLDING_COLUMN] for r in mine])
        y = np.array([r[COMFORT_COLUMN] for r in mine])
        colour = f"C{k % 10}"
        front = pareto_front(x, y)
        fronts[ctl] = [mine[i]["index"] for i in front]
        ax.scatter(
            x, y, s=14, color=colour, alpha=0.5, label=f"{ctl} ({len(mine)} runs, {front.size} on the front)"
        )
        ax.plot(x[front], y[front], "-", color=colour, lw=1.5, drawstyle="steps-post")
    ax.set_xlabel(HOLDING_LABEL)
    ax.set_ylabel(COMFORT_LABEL)
    n_invalid = len(rows) - len(valid)
    ax.set_title(
        f"{title}: {len(valid)} valid runs of {len(rows)}"
        + (f" ({n_invalid} not valid, not shown)" if n_invalid else "")
        + "\nlines: Pareto front per controller (lower left is better in both)",
        fontsize=10,
    )
    if fronts:
        ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    _save(fig, path)
    return fronts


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


def carpet(rows: list[dict], xcol: str, ycol: str, path: Path, title: str) -> None:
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
        fig.colorbar(cs, ax=ax, label=label)
        ax.set_xlabel(_label(xcol))
        ax.set_ylabel(_label(ycol))
        best = np.unravel_index(np.nanargmin(grid), grid.shape) if np.any(filled) else None
        if best is not None:
            ax.plot(xs[best[1]], ys[best[0]], "r*", ms=12)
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
    _save(fig, path)


def write_figures(
    rows: list[dict], parameter_columns, out_dir: Path, sweep_name: str, grid: bool
) -> list[str]:
    """Every figure of the table into ``out_dir``; returns the file names.

    The carpet plots, one per controller that has exactly two numeric swept axes, are drawn
    for a grid only (a Monte Carlo sample has no cells).
    """
    out_dir = Path(out_dir)
    names = [PARETO_NAME]
    comfort_vs_road_holding(rows, out_dir / PARETO_NAME, sweep_name)
    for ctl in dict.fromkeys(r["controller"] for r in rows) if grid else ():
        mine = [r for r in rows if r["controller"] == ctl]
        axes = carpet_axes(mine, parameter_columns)
        if len(axes) != 2:
            continue
        name = f"carpet_{ctl}.png"
        carpet(mine, axes[0], axes[1], out_dir / name, f"{sweep_name}, {ctl}")
        names.append(name)
    return names
