"""The report's prose, computed: every number in a sentence comes from the run's own ``summary.json``.

Each function takes the summary (``hil sim`` or ``hil run``) and returns Markdown
paragraphs, or nothing when the run holds nothing they could speak of: paper prose only
for the paper's own tests, variants only when they were run, HIL timing only for HIL
runs. No sentence is fixed text that a run could contradict; the one statement about the
paper alone (Table 1's swap) is a fact of the paper's text, shown when its roll test is.
"""

from __future__ import annotations

import math

from hil.analysis.metrics import RMS_METRICS
from hil.analysis.paper import PAPER_RANGES, PAPER_TABLES

ROW_NAMES = {
    "jerk": "jerk",
    "body_accel": "vertical acceleration",
    "heave": "heave",
    "roll_rate": "roll rate",
    "roll_angle": "roll angle",
    "pitch_rate": "pitch rate",
    "pitch_angle": "pitch angle",
}
RIDE_BAND_TEXT = "0-2 Hz"


def _span(values, fmt: str = ".0f", unit: str = "") -> str:
    """``a`` or ``a-b`` (``a to b`` when a is negative) of the finite values, formatted."""
    vals = sorted(v for v in values if v is not None and math.isfinite(v))
    if not vals:
        return "n/a"
    lo, hi = format(vals[0], fmt), format(vals[-1], fmt)
    text = lo if lo == hi else (f"{lo} to {hi}" if vals[0] < 0 else f"{lo}-{hi}")
    return text + unit


def _paper_blocks(summary: dict) -> dict:
    return {n: b for n, b in summary["scenarios"].items() if n in PAPER_TABLES and "paper" in b}


def _join(words: list[str]) -> str:
    if len(words) <= 1:
        return "".join(words)
    return ", ".join(words[:-1]) + " and " + words[-1]


def absolute_values(summary: dict) -> list[str]:
    """How far our absolute RMS values lie from the paper's (the paper states no units)."""
    blocks = _paper_blocks(summary)
    if not blocks:
        return []
    ratios = {"passive": [], "semi_active": []}
    for block in blocks.values():
        for metric, (pp, ps, _pi) in _paper_rows(block).items():
            for side, paper_value in (("passive", pp), ("semi_active", ps)):
                ours = block[side]["rms"][metric]
                if ours:
                    ratios[side].append(paper_value / ours)
    text = (
        f"**Absolute values.** The paper's RMS values are {_span(ratios['passive'], '.0f')} times ours "
        f"in the passive column and {_span(ratios['semi_active'], '.0f')} times in the semi-active "
        f"column, over the {len(blocks)} paper test{'s' if len(blocks) > 1 else ''} run here. The paper "
        "states neither units, nor RMS window, nor sample rate, nor how its bump was built; we use SI "
        "units and every 1 kHz sample of the run, on the road each test's description gives."
    )
    peaks = [b["passive"].get("extremes", {}).get("heave_abs_max_m") for b in blocks.values()]
    peaks_s = [b["semi_active"].get("extremes", {}).get("heave_abs_max_m") for b in blocks.values()]
    paper_heave = [PAPER_TABLES[n]["heave"][0] for n in blocks if "heave" in PAPER_TABLES[n]]
    if any(p is not None for p in peaks):
        text += (
            f" Our body heave peaks at {_span([1e3 * p for p in peaks if p is not None], '.1f', ' mm')} "
            f"passive and {_span([1e3 * p for p in peaks_s if p is not None], '.1f', ' mm')} semi-active, "
            f"while the paper's passive heave RMS is {_span(paper_heave, '.2f')} (in its unstated unit): "
            "an RMS cannot exceed the peak, so the absolute values are not comparable, and we compare "
            "the improvements and their signs."
        )
    return [text]


def _paper_rows(block: dict) -> dict:
    """The paper's rows of one scenario block: metric -> (passive, semi_active, improvement)."""
    return {m: (v["passive"], v["semi_active"], v["improvement_pct"]) for m, v in block["paper"].items()}


def directions(summary: dict) -> list[str]:
    """Which improvements agree in sign with the paper's, and by how much they differ."""
    blocks = _paper_blocks(summary)
    if not blocks:
        return []
    agree, disagree = [], []
    for metric in RMS_METRICS:
        ours = [b["improvement_pct"][metric] for b in blocks.values() if metric in b["paper"]]
        paper = [b["paper"][metric]["improvement_pct"] for b in blocks.values() if metric in b["paper"]]
        if not ours:
            continue
        pairs = [(o, p) for o, p in zip(ours, paper, strict=True) if o is not None and p is not None]
        if not pairs:
            continue
        same = all((o > 0) == (p > 0) for o, p in pairs)
        text = f"{ROW_NAMES[metric]} {_span(ours, '.0f', ' %')} against {_span(paper, '.0f', ' %')}"
        (agree if same else disagree).append(text)
    out = []
    if agree:
        out.append(
            "**Where the semi-active car agrees with the paper.** The improvement has the paper's sign "
            f"in every paper test for {_join(agree)} (ours against the paper's; positive = better)."
        )
    if disagree:
        out.append(
            "**Where it does not.** The sign differs in at least one test for "
            f"{_join(disagree)}. We keep the paper's law and gains and do not tune them toward its numbers."
        )
    return out


def variants(summary: dict) -> list[str]:
    """What the sensitivity variants move, when they were run (``hil sim``)."""
    rows = []
    for name, block in summary["scenarios"].items():
        sens = block.get("sensitivity")
        if not sens or "baseline" not in sens:
            continue
        base = sens["baseline"]["improvement_pct"]
        moves = []
        for variant, result in sens.items():
            if variant == "baseline":
                continue
            imp = result["improvement_pct"]
            deltas = {
                m: imp[m] - base[m]
                for m in base
                if isinstance(imp.get(m), float)
                and isinstance(base[m], float)
                and math.isfinite(imp[m] - base[m])
            }
            if not deltas:
                continue
            metric = max(deltas, key=lambda m: abs(deltas[m]))
            moves.append(f"`{variant}` moves {ROW_NAMES[metric]} most ({deltas[metric]:+.1f} pp)")
        if moves:
            rows.append(f"{name}: " + "; ".join(moves))
    if not rows:
        return []
    return [
        "**Sensitivity variants.** Against the baseline, the variant that moves each test's "
        "improvements the most, per variant: " + ". ".join(rows) + "."
    ]


def models(summary: dict) -> list[str]:
    """The `vehicle` model against the `paper` model, and each part's share, from the part variants."""
    parts = ("lift_off", "envelope", "stops", "coil_12v", "damper_12v")
    rows = []
    for name, block in summary["scenarios"].items():
        base = block.get("paper_model")
        if base is None:
            continue
        ours = block["improvement_pct"]
        text = f"{name}: heave {_span([base['heave']], '.1f')} -> {_span([ours['heave']], '.1f')} %, "
        text += f"jerk {_span([base['jerk']], '.1f')} -> {_span([ours['jerk']], '.1f')} %"
        sens = block.get("sensitivity", {})
        alone = []
        for part in parts:
            if part in sens:
                imp = sens[part]["improvement_pct"]
                alone.append(f"`{part}` alone {imp['heave'] - base['heave']:+.1f} pp heave")
        if alone:
            text += " (" + ", ".join(alone) + ")"
        rows.append(text)
    if not rows:
        return []
    return [
        f"**The `{next(b['model'] for b in summary['scenarios'].values() if 'paper_model' in b)}` model "
        "against the `paper` model** (improvement %, paper model -> this model; each part added alone "
        "to the paper model in parentheses): " + "; ".join(rows) + "."
    ]


def currents_and_forces(summary: dict) -> list[str]:
    """Our damper force, velocity and current ranges beside the paper's reported ranges."""
    blocks = _paper_blocks(summary)
    if not blocks:
        return []
    fmin = [b["semi_active"]["damper_force_n"]["min"] for b in blocks.values()]
    fmax = [b["semi_active"]["damper_force_n"]["max"] for b in blocks.values()]
    vel = [
        max(-b["semi_active"]["damper_vel_mps"]["min"], b["semi_active"]["damper_vel_mps"]["max"])
        for b in blocks.values()
    ]
    cur = [b["semi_active"]["current_a"]["max"] for b in blocks.values()]
    pfmin = [PAPER_RANGES[n]["damper_force_n"][0] for n in blocks]
    pfmax = [PAPER_RANGES[n]["damper_force_n"][1] for n in blocks]
    pcur = [PAPER_RANGES[n]["current_a"][1] for n in blocks]
    return [
        "**Currents and forces.** Our semi-active damper forces reach "
        f"{_span(fmin, '.0f')} N in rebound and {_span(fmax, '.0f')} N in compression (the paper: "
        f"{_span(pfmin, '.0f')} N and {_span(pfmax, '.0f')} N), at damper speeds up to "
        f"{_span(vel, '.1f', ' m/s')}. Our peak coil currents are {_span(cur, '.2f', ' A')}, the paper's "
        f"{_span(pcur, '.2f', ' A')}: the paper's damper curves are not published, so the current "
        "needed for a given force differs (docs/mr_damper.md)."
    ]


def spectra(summary: dict) -> list[str]:
    """Where the spectra peak, and which peaks lie outside the ride band."""
    inside, outside = [], []
    for name, block in summary["scenarios"].items():
        s = block["semi_active"]
        for metric in RMS_METRICS:
            f = s.get("peak_hz", {}).get(metric)
            if f is None:
                continue
            label = f"{ROW_NAMES[metric]} ({name}, {f:.2f} Hz)"
            (inside if s.get("peak_in_ride_band", {}).get(metric) else outside).append(label)
    if not inside and not outside:
        return []
    text = "**Spectral peaks.** "
    if inside:
        text += f"Semi-active peaks within {RIDE_BAND_TEXT}: {len(inside)} of {len(inside) + len(outside)}"
    if outside:
        text += ("; " if inside else "") + f"outside it: {_join(outside)}"
    return [text + "."]


def hil_timing(summary: dict) -> list[str]:
    """What the HIL statistics say about the bus run (``hil run`` only)."""
    out = []
    for name, block in summary["scenarios"].items():
        h = block.get("hil")
        if not h:
            continue
        p = h["plant"]
        ticks = int(p.get("ticks_done", 0)) + 1
        out.append(
            f"{name}: {h['frames_total']} frames in {p['mode']} mode, {p['late_commands']} late "
            f"commands and {p['missed_deadlines']} missed deadlines in {ticks} ticks"
        )
    if not out:
        return []
    return ["**The bus run.** " + "; ".join(out) + "."]


def table1_swap(summary: dict) -> list[str]:
    if "roll" not in _paper_blocks(summary):
        return []
    heave, roll = PAPER_TABLES["roll"]["heave"][2], PAPER_TABLES["roll"]["roll_angle"][2]
    return [
        f"**Table 1's swap.** The paper's Table 1 gives heave {heave:.2f} % and roll angle {roll:.2f} %; "
        "its text gives them the other way round. We list the table's values."
    ]


def custom_scenarios(summary: dict) -> list[str]:
    names = [n for n in summary["scenarios"] if n not in PAPER_TABLES]
    if not names:
        return []
    return [f"**No paper values** for {_join(names)}: the paper ran its three bump tests only."]


SECTIONS = (
    absolute_values,
    directions,
    variants,
    models,
    currents_and_forces,
    spectra,
    hil_timing,
    custom_scenarios,
    table1_swap,
)


def explanations(summary: dict) -> str:
    """The report's closing section, every paragraph computed from ``summary``."""
    paragraphs = [p for section in SECTIONS for p in section(summary)]
    return "\n\n".join(paragraphs)
