"""PNG figures like the paper's Figs 13-25: time histories, force tracking, current, energy spectra."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; never opens a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hil.analysis.explain import law_label  # noqa: E402
from hil.analysis.metrics import (  # noqa: E402
    RIDE_BAND_HZ,
    RMS_METRICS,
    SPECTRUM_MAX_HZ,
    energy_spectral_density,
    metric_series,
    peak_frequency_hz,
    resolution_hz,
)
from hil.sim.mil import RunResult  # noqa: E402
from plant.params import CORNERS  # noqa: E402

TITLES = {
    "jerk": "body jerk",
    "body_accel": "body vertical acceleration",
    "heave": "body heave",
    "roll_rate": "roll rate",
    "roll_angle": "roll angle",
    "pitch_rate": "pitch rate",
    "pitch_angle": "pitch angle",
}
DPI = 110


def _footer(fig, command: str) -> None:
    fig.text(0.01, 0.005, f"produced by: {command}", fontsize=7, color="0.4")


def _save(fig, path: Path) -> Path:
    # no timestamp or software version in the PNG metadata: the files are reproducible
    fig.savefig(path, dpi=DPI, metadata={"Software": None})
    plt.close(fig)
    return path


#: A panel is drawn on a symmetric-log axis when the semi-active peak exceeds the passive peak
#: by this factor: on a linear axis the passive trace would be a flat line at that scale.
SYMLOG_PEAK_RATIO = 5.0


def _moving(passive: np.ndarray, semi: np.ndarray) -> bool:
    return bool(np.any(passive != 0.0) or np.any(semi != 0.0))


def body_motion(passive: RunResult, semi: RunResult, out_dir: Path, command: str) -> Path:
    """Time histories passive vs semi-active of every Table metric that moves (Figs 13, 17, 22).

    A metric that is zero throughout both runs (roll in the pitch test) gets no panel; the
    title says which were left out. A panel whose semi-active peak is more than
    :data:`SYMLOG_PEAK_RATIO` times the passive one is drawn on a symmetric-log axis (linear
    within the decade above the passive RMS), so that both traces stay readable; its y label says so.
    """
    series = {m: (metric_series(passive, m), metric_series(semi, m)) for m in RMS_METRICS}
    metrics = [m for m, (p, s) in series.items() if _moving(p, s)]
    still = [TITLES[m] for m in RMS_METRICS if m not in metrics]
    fig, axes = plt.subplots(len(metrics), 1, figsize=(8, 2.0 * len(metrics)), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for ax, metric in zip(axes, metrics, strict=True):
        p_y, s_y = series[metric]
        for run, y, style, z in ((semi, s_y, "-", 2), (passive, p_y, "--", 3)):  # passive on top
            t = run.col("t")[-y.size :]
            ax.plot(t, y, style, lw=0.9, label=run.controller.replace("_", "-"), zorder=z)
        unit = RMS_METRICS[metric][1]
        p_peak, s_peak = float(np.abs(p_y).max()), float(np.abs(s_y).max())
        if p_peak > 0.0 and s_peak > SYMLOG_PEAK_RATIO * p_peak:
            rms = float(np.sqrt(np.mean(p_y * p_y))) or p_peak
            ax.set_yscale("symlog", linthresh=10.0 ** math.ceil(math.log10(rms)))  # a decade: clean ticks
            unit += ", symlog"
        ax.set_ylabel(f"{TITLES[metric]}\n[{unit}]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    title = f"{semi.scenario} test: body motion at the CG"
    if still:
        title += f"\n(zero in both runs, not drawn: {', '.join(still)})"
    fig.suptitle(title, fontsize=10 if still else None)
    fig.tight_layout(rect=(0, 0.02, 1, 0.98))
    _footer(fig, command)
    return _save(fig, out_dir / f"{semi.scenario}_body_motion.png")


def force_tracking(semi: RunResult, out_dir: Path, command: str) -> Path:
    """Desired vs produced damper force per corner (Figs 14, 18, 23); the legend and the title
    name the law that asked for the force (the run's controller, :func:`hil.analysis.explain.law_label`)."""
    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    t = semi.col("t")
    force = semi.corners("damper_force")
    law = law_label(semi.controller)
    for c, ax in enumerate(axes):
        ax.plot(t, semi.desired_force_n[:, c], "--", lw=0.9, label=f"desired ({law})")
        ax.plot(t, force[:, c], "-", lw=0.9, label="produced (MR damper)")
        ax.set_ylabel(f"{CORNERS[c]} [N]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{semi.scenario} test: force tracking, {law}")
    fig.tight_layout(rect=(0, 0.02, 1, 0.98))
    _footer(fig, command)
    return _save(fig, out_dir / f"{semi.scenario}_force_tracking.png")


def current(semi: RunResult, out_dir: Path, command: str) -> Path:
    """Coil current command and response per corner (Figs 15, 19, 24)."""
    fig, axes = plt.subplots(4, 1, figsize=(8, 7), sharex=True)
    t = semi.col("t")
    i = semi.corners("current")
    cmd = semi.corners("current_cmd")
    for c, ax in enumerate(axes):
        ax.plot(t, cmd[:, c], lw=0.7, color="0.6", label="command")
        ax.plot(t, i[:, c], lw=0.9, label="coil current")
        ax.set_ylabel(f"{CORNERS[c]} [A]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{semi.scenario} test: current from the current generator")
    fig.tight_layout(rect=(0, 0.02, 1, 0.98))
    _footer(fig, command)
    return _save(fig, out_dir / f"{semi.scenario}_current.png")


def _squared(unit: str) -> str:
    return f"({unit})^2" if "/" in unit else f"{unit}^2"


def periodograms(passive: RunResult, semi: RunResult, out_dir: Path, command: str) -> Path:
    """Energy spectral densities passive vs semi-active of every Table metric (Figs 16, 20-21, 25).

    The spectra of :func:`hil.analysis.metrics.energy_spectral_density` (no mean removed)
    over 0-25 Hz; grey below the resolution ``1 / T``, where nothing is resolved; a dot
    on each reported peak (:func:`hil.analysis.metrics.peak_frequency_hz`).
    """
    metrics = list(RMS_METRICS)
    fig, axes = plt.subplots(4, 2, figsize=(9, 10))
    fs = 1.0 / semi.period_s
    df_hz = resolution_hz(semi.trace.shape[0], fs)
    for ax, metric in zip(axes.flat, metrics, strict=False):
        for run, style in ((passive, "--"), (semi, "-")):
            x = metric_series(run, metric)
            f, esd = energy_spectral_density(x, fs)
            keep = f <= SPECTRUM_MAX_HZ
            (line,) = ax.plot(f[keep], esd[keep], style, lw=0.9, label=run.controller.replace("_", "-"))
            f_peak = peak_frequency_hz(x, fs) if np.any(x) else None
            if f_peak is not None:
                ax.plot([f_peak], [np.interp(f_peak, f, esd)], "o", ms=3.5, color=line.get_color())
        ax.axvspan(0.0, df_hz, color="0.5", alpha=0.35, lw=0)
        ax.axvline(df_hz, color="0.5", lw=0.6, ls=":")
        ax.axvspan(*RIDE_BAND_HZ, color="g", alpha=0.07, lw=0)
        ax.set_xlim(0.0, SPECTRUM_MAX_HZ)
        ax.set_title(TITLES[metric], fontsize=9)
        ax.set_xlabel("frequency [Hz]", fontsize=8)
        ax.set_ylabel(f"ESD [{_squared(RMS_METRICS[metric][1])} s/Hz]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    axes.flat[-1].axis("off")
    fig.suptitle(
        f"{semi.scenario} test: energy spectral densities, no mean removed\n"
        f"(grey: below the resolution 1/T = {df_hz:.2f} Hz; green: 0-2 Hz; dots: peaks reported)",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.02, 1, 0.98))
    _footer(fig, command)
    return _save(fig, out_dir / f"{semi.scenario}_periodograms.png")


def all_figures(passive: RunResult, semi: RunResult, out_dir: Path, command: str) -> list[Path]:
    return [
        body_motion(passive, semi, out_dir, command),
        force_tracking(semi, out_dir, command),
        current(semi, out_dir, command),
        periodograms(passive, semi, out_dir, command),
    ]


def hil_figure(stats: dict, scenario: str, out_dir: Path, command: str) -> Path:
    """HIL run: frames per message, rejected and late commands, command latency distribution."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    names = sorted(stats["frames"])
    ax1.bar(names, [stats["frames"][n] for n in names], color="0.5")
    p = stats["plant"]
    rej = p["commands_rejected"]
    ax1.set_title(
        f"frames logged; rejected commands: CRC {rej['crc']}, counter {rej['counter']}, "
        f"length {rej['length']}, range {rej['range']}; late {p['late_commands']}",
        fontsize=8,
    )
    ecu = stats.get("ecu") or {}
    errs = {k.removesuffix("_count"): v for k, v in ecu.items() if k.endswith("_count") and v}
    ax1.set_xlabel(
        "ECU receive errors: " + (", ".join(f"{k} {v}" for k, v in errs.items()) or "none"), fontsize=8
    )
    ax1.set_ylabel("frames in the log")
    ax1.tick_params(axis="x", labelsize=7, rotation=20)
    lat = p["command_latency_s"]
    if lat["histogram_us"]:
        edges = lat["histogram_edges_us"]
        ax2.stairs(lat["histogram_us"], edges, fill=True, alpha=0.6)
        ax2.set_yscale("log")
        ax2.set_ylabel("commands")
        ax2.set_xlabel("sensor frame sent -> command received [us] (wall clock)")
        ax2.set_title(
            f"command latency: p50 {1e6 * lat['p50']:.0f} us, p99 {1e6 * lat['p99']:.0f} us", fontsize=9
        )
    load = stats["measured_bus_load_pct"]
    fig.suptitle(f"{scenario} HIL run ({p['mode']}), measured bus load {load:.1f} %" if load else scenario)
    fig.tight_layout(rect=(0, 0.04, 1, 0.95))
    _footer(fig, command)
    return _save(fig, out_dir / f"{scenario}_hil.png")
