"""The manoeuvres on the ``vehicle`` model: passive, every law, body control and the firmware, side by side.

``python -m hil.analysis.manoeuvre_results --out docs/results_vehicle/manoeuvres.md`` runs, every
run a MIL run of the ``vehicle`` model (:func:`hil.sim.mil.run_mil`) with its production sensing
(the laws on the firmware estimator's velocities, :class:`hil.sim.estimated.EstimatedSensing`):

* the passive car's roll gradient (step steer) and pitch gradients (brake, accelerate) from the
  runs (:mod:`hil.analysis.manoeuvre`), beside the closed form (:mod:`plant.load_transfer`) and
  the published range (:func:`hil.analysis.manoeuvre.check_passive`);
* per manoeuvre (:data:`MANOEUVRES`: the four built-in ones and the lane change on an ISO 8608
  class C road): the passive car on the digressive OE damper and on the linear one, every law of
  :data:`LAWS` without body control and those of :data:`BODY_CONTROL_LAWS` with it
  (:class:`hil.control.body_control.BodyControlled`), and the integer firmware
  (:class:`hil.sim.sil.FirmwareController` on the ``vehicle`` calibration) with its body control
  and with the ``bc_*`` fields of its block zeroed (off);
* what body control costs in ride: the ISO 8608 class C road at 72 km/h straight, Wk at the seat
  pan, the firmware and the modified skyhook each with and without body control;
* each ``vehicle`` part switched off alone (:data:`PARTS`) on the lane change and the brake,
  passive and the modified skyhook.

Every sentence of the document is computed from the runs; the document carries the digest of
its inputs (:func:`input_digest`), and ``tests/test_manoeuvre_results.py`` fails when the sources
changed since it was written, or when one of its rows, recomputed, differs.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import sys
from pathlib import Path

import numpy as np

from firmware_py.body_control import BC_CAL_FIELDS
from hil.analysis import thermal
from hil.analysis.manoeuvre import PASSENGER_CAR_RANGES_DEG_PER_G, check_passive, manoeuvre_metrics
from hil.analysis.ride import ride_metrics
from hil.analysis.sources import imported_closure, sources_digest
from hil.files import write_atomic, write_bytes_atomic
from hil.sim.mil import run_driver, run_mil
from hil.sim.runs import controller_for
from hil.sim.sil import FirmwareController
from hil.twin.calibration import CALIBRATIONS, block_with, load_calibration
from plant import load_transfer, manoeuvre
from plant.models import VEHICLE
from plant.params import PAPER_PARAMS
from plant.scenario import load_scenario, scenario_from_dict
from plant.vehicle import CONTROL_PERIOD_S

MODEL = VEHICLE
SENSING = "production"
#: The float laws (``hil.sim.runs.controller_for`` names).
LAWS = ("skyhook_modified", "skyhook_continuous", "groundhook", "hybrid", "skyhook_onoff", "add", "sh_add")
#: The laws also run with body control: every law (the whole document then takes about 8 minutes
#: of one core, 486 s of CPU when measured, the limit this document allows itself; with fewer,
#: keep skyhook_modified, skyhook_continuous and groundhook).
BODY_CONTROL_LAWS = LAWS
#: The lane change driven on an ISO 8608 class C road (seed 1, both tracks coherent).
ISO_LANE_CHANGE = "lane_change_iso_c"
MANOEUVRES = ("lane_change", "step_steer", "brake", "accelerate", ISO_LANE_CHANGE)
#: The ride-cost road: the built-in ISO 8608 class C scenario at 72 km/h, its constant-speed driver.
RIDE_ROAD = "iso8608_c"
#: Each ``vehicle`` part switched off alone (ModelConfig field -> its "off" value), and the runs.
PARTS = {
    "load_transfer": None,
    "anti_roll_bars": None,
    "tyre_damping": None,
    "roll_inertia_kgm2": None,
    "field_lag": None,
    "hysteresis": None,
    "thermal": None,
    "oe_digressive": False,
    "seat": False,
}
PART_MANOEUVRES = ("lane_change", "brake")
PART_CONTROLLERS = ("passive", "skyhook_modified")
#: The gradient each manoeuvre defines, and the closed form's arguments.
GRADIENTS = {
    "roll_gradient": ("step_steer", "roll_gradient_deg_per_g"),
    "pitch_gradient_brake": ("brake", "pitch_gradient_brake_deg_per_g"),
    "pitch_gradient_accelerate": ("accelerate", "pitch_gradient_accelerate_deg_per_g"),
}
PASSIVE = "passive"
PASSIVE_LINEAR = "passive_linear"
FIRMWARE = "firmware"
FIRMWARE_OFF = "firmware_bc_off"
BC = " + body control"
#: Packages and modules whose change makes the document stale (digest in its header).
#: The sources the document is computed by, but the firmware's: of it, the modules they import
#: (:func:`~hil.analysis.sources.imported_closure`), so that a firmware module no run of the
#: document uses (the diagnostic task, XCP) leaves it fresh.
INPUTS_BESIDE_FIRMWARE = (
    "plant",
    "hil.sim",
    "hil.control",
    "hil.twin.calibration",
    "hil.analysis.ride",
    "hil.analysis.seat",
    "hil.analysis.manoeuvre",
    "hil.analysis.metrics",
    "hil.analysis.thermal",
    "hil.analysis.manoeuvre_results",
)
INPUTS = (
    *INPUTS_BESIDE_FIRMWARE,
    *imported_closure(INPUTS_BESIDE_FIRMWARE, roots=tuple(module for module, _ in CALIBRATIONS.values())),
)
FIGURES = ("manoeuvres_lane_change_roll.png", "manoeuvres_brake_pitch.png")
COLUMNS = (
    ("peak_roll_deg", "peak roll (deg)", 2),
    ("peak_roll_rate_dps", "peak roll rate (deg/s)", 1),
    ("peak_pitch_deg", "peak pitch (deg)", 2),
    ("peak_pitch_rate_dps", "peak pitch rate (deg/s)", 1),
    ("min_tyre_load_n", "min tyre load (N)", 0),
    ("ltr", "peak LTR", 3),
    ("wk_seat", "Wk seat pan (m/s^2)", 4),
)


def input_digest() -> str:
    """:func:`~hil.analysis.sources.sources_digest` of the sources of :data:`INPUTS`."""
    return sources_digest(INPUTS, ("*.py", "*.toml"))


def _builtin_table(name: str) -> dict:
    """The table of the scenario file ``plant/scenarios/<name>.toml``."""
    from importlib import resources

    import tomllib

    return tomllib.loads(resources.files("plant.scenarios").joinpath(f"{name}.toml").read_text())


def scenario(name: str):
    """The scenario of a manoeuvre of :data:`MANOEUVRES` or of :data:`RIDE_ROAD`."""
    if name == RIDE_ROAD:
        return scenario_from_dict(_builtin_table(RIDE_ROAD), RIDE_ROAD)
    if name == ISO_LANE_CHANGE:
        table = _builtin_table("lane_change")
        table["name"] = ISO_LANE_CHANGE
        table["description"] = table["description"] + ", on an ISO 8608 class C road"
        table["road"] = {
            "kind": "iso8608",
            "class": "C",
            "seed": 1,
            "band_cycles_per_m": [0.011, 2.83],
            "coherence": "isotropic",
        }
        return scenario_from_dict(table, ISO_LANE_CHANGE)
    return load_scenario(name)


def firmware_calibration(body_control: bool):
    """The ``vehicle`` calibration, its body control on (as committed) or off (``bc_*`` zeroed)."""
    cal = load_calibration("vehicle")
    if body_control:
        return cal
    return dataclasses.replace(cal, block=block_with(cal.block, **{f: 0 for f in BC_CAL_FIELDS}))


def controller(label: str, sc, model=MODEL):
    """``(controller, model)`` of a row label: passive, passive_linear, a law (``+ body control``),
    firmware or firmware_bc_off."""
    driver = sc.driver if sc.driver is not None else run_driver(sc, sc.n_ticks, CONTROL_PERIOD_S)
    if label == PASSIVE:
        return controller_for("passive", model), model
    if label == PASSIVE_LINEAR:
        return controller_for("passive", model), model.replace(oe_digressive=False)
    if label in (FIRMWARE, FIRMWARE_OFF):
        return FirmwareController(calibration=firmware_calibration(label == FIRMWARE), sensing=SENSING), model
    law = label.removesuffix(BC)
    return controller_for(
        law, model, sensing=SENSING, body_control=driver if label.endswith(BC) else None
    ), model


def metrics_of(run, sc) -> dict:
    """The columns of a row (:data:`COLUMNS`) of one run, and where its Wk was taken."""
    m = manoeuvre_metrics(run, sc.driver) if sc.driver is not None else None
    comfort = ride_metrics(run)["comfort"]
    at = "seat_pan_vertical" if "seat_pan_vertical" in comfort else "seat_vertical"
    out = {
        "wk_seat": comfort[at]["weighted_rms_mps2"],
        "wk_at": "seat pan" if at == "seat_pan_vertical" else "floor",
    }
    if m is not None:
        out.update(
            peak_roll_deg=m.peak_roll_deg,
            peak_roll_rate_dps=m.peak_roll_rate_dps,
            peak_pitch_deg=m.peak_pitch_deg,
            peak_pitch_rate_dps=m.peak_pitch_rate_dps,
            min_tyre_load_n=min(m.tyre_load_min_n.values()),
            ltr=m.load_transfer_ratio_peak,
            metrics=m,
        )
    return out


def run_row(name: str, label: str, model=MODEL, keep: bool = False) -> dict:
    """One run of manoeuvre ``name`` by row ``label`` on ``model``; ``keep``: with its run."""
    sc = scenario(name)
    ctrl, used = controller(label, sc, model)
    run = run_mil(sc, ctrl, model=used)
    out = metrics_of(run, sc)
    if keep:
        out["run"] = run
    return out


def labels() -> tuple[str, ...]:
    return (
        PASSIVE,
        PASSIVE_LINEAR,
        *(x for law in LAWS for x in ((law, law + BC) if law in BODY_CONTROL_LAWS else (law,))),
        FIRMWARE,
        FIRMWARE_OFF,
    )


#: The runs whose traces are drawn (manoeuvre -> row labels).
DRAWN = {
    "lane_change": (PASSIVE, "skyhook_modified", "skyhook_modified" + BC),
    "brake": (PASSIVE, "skyhook_modified", "skyhook_modified" + BC, FIRMWARE),
}


def evaluate(progress=None) -> dict:
    say = progress or (lambda _s: None)
    man = {}
    for name in MANOEUVRES:
        man[name] = {}
        for label in labels():
            say(f"{name}: {label}")
            man[name][label] = run_row(name, label, keep=label in DRAWN.get(name, ()))
    ride = {}
    for label in (PASSIVE, FIRMWARE, FIRMWARE_OFF, "skyhook_modified", "skyhook_modified" + BC):
        say(f"{RIDE_ROAD}: {label}")
        ride[label] = run_row(RIDE_ROAD, label)
    parts = {}
    for part, off in PARTS.items():
        model = MODEL.replace(**{part: off})
        for name in PART_MANOEUVRES:
            for label in PART_CONTROLLERS:
                say(f"{part} off: {name}: {label}")
                parts[(part, name, label)] = run_row(name, label, model)
    say("thermal: 600 s, with and without the thermal part")
    road = thermal.rough_road()
    hot = thermal.thermal_run(road, MODEL)
    cold = thermal.thermal_run(road, MODEL.replace(thermal=None))
    say("ISO 3888-2: the entry speeds down from 80 km/h")
    entry = manoeuvre.entry_speed_scan()
    return {"manoeuvres": man, "ride": ride, "parts": parts, "thermal": (hot, cold, road), "entry": entry}


def _cells(r: dict) -> str:
    return " | ".join(f"{r[key]:.{nd}f}" for key, _t, nd in COLUMNS)


def _label_text(label: str) -> str:
    return {
        PASSIVE: "passive, digressive OE",
        PASSIVE_LINEAR: "passive, linear OE",
        FIRMWARE: "firmware (SIL), body control on",
        FIRMWARE_OFF: "firmware (SIL), body control off",
    }.get(label, f"`{label.removesuffix(BC)}`" + (BC if label.endswith(BC) else ""))


def manoeuvre_rows(name: str, rows: dict) -> list[str]:
    return [f"| {_label_text(label)} | {_cells(r)} |" for label, r in rows.items()]


def _pct(base: float, value: float) -> float | None:
    """Change of ``value`` against ``base`` (%); None when ``base`` is 0 (no change to scale)."""
    return 100.0 * (value - base) / base if base else None


def _signed(x: float | None) -> str:
    return "n/a" if x is None else f"{x:+.1f} %"


def entry_speed_lines(scan) -> list[str]:
    """ISO 3888-2's result: the table of :func:`plant.manoeuvre.entry_speed_scan` and its reading."""
    L = [
        "| entry speed (km/h) | least clearance from the cones (m) | planned line's clearance (m) "
        "| cone touched |"
    ]
    L.append("| ---: | ---: | ---: | --- |")
    for speed, clearance, planned in scan:
        L.append(f"| {speed:.0f} | {clearance:.3f} | {planned:.3f} | {'yes' if clearance < 0.0 else 'no'} |")
    L.append("")
    top, best = scan[0], scan[-1]
    planned_ok = [s for s, _c, planned in scan if planned >= 0.0]
    text = (
        f"At {top[0]:.0f} km/h, the test speed the public implementations and the press's moose tests "
        "start from (`plant.manoeuvre.ISO3888_2_SPEED_KMH`; the standard's own text was not at hand), "
        f"the car {'touches a cone' if top[1] < 0.0 else 'touches no cone'} (least clearance "
        f"{top[1]:.3f} m). The highest entry speed, in {manoeuvre.ENTRY_SCAN_STEP_KMH:g} km/h steps, at "
        f"which no cone is touched is {best[0]:.0f} km/h (clearance {best[1]:.3f} m): that is this car's "
        "and this driver's ISO 3888-2 result. "
    )
    share = f"{manoeuvre.DLC_PLAN_AY_SHARE:g} mu g (`plant.manoeuvre.DLC_PLAN_AY_SHARE`)"
    if planned_ok and max(planned_ok) > best[0]:
        text += (
            f"A line through the cones within {share} exists up to {max(planned_ok):.0f} km/h: above "
            f"{best[0]:.0f} km/h it is the driver model, not the car's grip, that fails to follow it. "
        )
    elif planned_ok:
        text += f"No line within {share} exists above {best[0]:.0f} km/h: the car's grip sets the result. "
    else:
        text += f"No line through the cones within {share} exists at any speed tried. "
    text += (
        f"The built-in `lane_change` runs at {manoeuvre.DLC_SPEED_KMH:g} km/h "
        f"(`plant.manoeuvre.DLC_SPEED_KMH`)."
    )
    L.append(text)
    return L


def gradient_rows(results: dict) -> list[str]:
    rows = []
    for grad, (name, _attr) in GRADIENTS.items():
        m = results["manoeuvres"][name][PASSIVE]["metrics"]
        value, low, high, inside = check_passive(m)[grad]
        closed = _closed_form(grad)
        band = "none found" if low is None else f"{low:g} .. {high:g}"
        verdict = "unchecked" if inside is None else ("inside" if inside else "outside")
        rows.append(
            f"| {grad.replace('_', ' ')} (`{name}`) | {value:.2f} | {closed:.2f} | "
            f"{_signed(_pct(closed, value))} | {band} | {verdict} |"
        )
    return rows


def _closed_form(grad: str) -> float:
    if grad == "roll_gradient":
        return load_transfer.roll_gradient_deg_per_g(PAPER_PARAMS, MODEL)
    return load_transfer.pitch_gradient_deg_per_g(PAPER_PARAMS, MODEL, grad == "pitch_gradient_brake")


def ride_rows(results: dict) -> list[str]:
    ride = results["ride"]
    base = ride[PASSIVE]["wk_seat"]
    return [
        f"| {_label_text(label)} | {r['wk_seat']:.4f} | {_signed(_pct(base, r['wk_seat']))} |"
        for label, r in ride.items()
    ]


def part_rows(results: dict) -> list[str]:
    rows = []
    man = results["manoeuvres"]
    for (part, name, label), r in results["parts"].items():
        base = man[name][label]
        cells = " | ".join(
            f"{r[key]:.{nd}f} ({_signed(_pct(base[key], r[key]))})"
            if key != "wk_seat"
            else f"{r[key]:.{nd}f} ({_signed(_pct(base[key], r[key]))}, {r['wk_at']})"
            for key, _t, nd in COLUMNS
        )
        rows.append(f"| {part} | `{name}` | {_label_text(label)} | {cells} |")
    return rows


def _figures(results: dict, out_dir: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def save(fig, name):
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
        plt.close(fig)
        write_bytes_atomic(out_dir / name, buf.getvalue())

    man = results["manoeuvres"]
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for label in DRAWN["lane_change"]:
        run = man["lane_change"][label]["run"]
        t = np.arange(run.trace.shape[0]) * run.period_s
        axes[0].plot(t, np.degrees(run.col("roll")), lw=0.9, label=_label_text(label).replace("`", ""))
        axes[1].plot(t, np.degrees(run.col("roll_rate")), lw=0.9)
    axes[0].set_ylabel("roll (deg)")
    axes[1].set_ylabel("roll rate (deg/s)")
    axes[1].set_xlabel("time (s)")
    axes[0].legend(fontsize=8)
    axes[0].set_title("ISO 3888-2 double lane change, vehicle model, production sensing")
    save(fig, FIGURES[0])
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for label in DRAWN["brake"]:
        run = man["brake"][label]["run"]
        t = np.arange(run.trace.shape[0]) * run.period_s
        axes[0].plot(t, np.degrees(run.col("pitch")), lw=0.9, label=_label_text(label).replace("`", ""))
        axes[1].plot(t, np.degrees(run.col("pitch_rate")), lw=0.9)
    axes[0].set_ylabel("pitch (deg, nose down +)")
    axes[1].set_ylabel("pitch rate (deg/s)")
    axes[1].set_xlabel("time (s)")
    axes[0].legend(fontsize=8)
    axes[0].set_title("Straight-line stop from 100 km/h, vehicle model, production sensing")
    save(fig, FIGURES[1])


def _names(xs) -> str:
    return ", ".join(xs) if xs else "none"


#: The quantities a change sentence names (key of a row, words).
CHANGED = (
    ("peak_roll_deg", "peak roll angle"),
    ("peak_roll_rate_dps", "peak roll rate"),
    ("peak_pitch_deg", "peak pitch angle"),
    ("peak_pitch_rate_dps", "peak pitch rate"),
    ("wk_seat", "Wk at the seat pan"),
)


def _changes(a: dict, b: dict) -> str:
    """``b`` against ``a``, in words: "peak roll angle by -6.0 %, ..., and Wk at the seat pan by ...";
    a quantity that is 0 in both (no roll in a straight stop) is named as left at 0."""
    parts = []
    kept = []
    for key, text in CHANGED:
        change = _pct(a[key], b[key])
        if change is not None:
            parts.append(f"{text} by {_signed(change)}")
        elif b[key] == a[key]:
            kept.append(text)
        else:
            parts.append(f"{text} from {a[key]:g} to {b[key]:g}")
    if kept:
        parts.append(f"leaves the {' and the '.join(kept)} at 0")
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]


def manoeuvre_prose(name: str, rows: dict) -> list[str]:
    p = rows[PASSIVE]
    L = []
    plain = {law: rows[law] for law in LAWS}
    best = min(plain, key=lambda law: plain[law]["peak_roll_rate_dps"])
    best_p = min(plain, key=lambda law: plain[law]["peak_pitch_rate_dps"])
    L.append(
        f"Of the laws without body control `{best}` has the least peak roll rate "
        f"({plain[best]['peak_roll_rate_dps']:.1f} deg/s, "
        f"{_signed(_pct(p['peak_roll_rate_dps'], plain[best]['peak_roll_rate_dps']))} against the passive "
        f"car on the digressive OE damper), `{best_p}` the least peak pitch rate "
        f"({plain[best_p]['peak_pitch_rate_dps']:.1f} deg/s, "
        f"{_signed(_pct(p['peak_pitch_rate_dps'], plain[best_p]['peak_pitch_rate_dps']))})."
    )
    with_bc = {law: rows[law + BC] for law in BODY_CONTROL_LAWS}
    best_bc = min(with_bc, key=lambda law: with_bc[law]["peak_roll_rate_dps"])
    L.append(
        f"With body control `{best_bc}` has the least peak roll rate "
        f"({with_bc[best_bc]['peak_roll_rate_dps']:.1f} deg/s, "
        f"{_signed(_pct(p['peak_roll_rate_dps'], with_bc[best_bc]['peak_roll_rate_dps']))})."
    )
    worse = [f"`{law}`" for law in LAWS if rows[law]["peak_roll_rate_dps"] > p["peak_roll_rate_dps"]]
    L.append(f"Laws whose peak roll rate exceeds the passive car's: {_names(worse)}.")
    for law in BODY_CONTROL_LAWS:
        L.append(f"Body control changes `{law}`'s {_changes(rows[law], rows[law + BC])}.")
    L.append(
        "The firmware's body control (on against the block with its `bc_*` fields zeroed) changes its "
        f"{_changes(rows[FIRMWARE_OFF], rows[FIRMWARE])}."
    )
    L.append(
        "The linear OE damper against the digressive one changes the passive car's "
        f"{_changes(p, rows[PASSIVE_LINEAR])}."
    )
    return L


def render(results: dict, digest: str) -> str:
    man = results["manoeuvres"]
    L = ["# Manoeuvres on the `vehicle` model: passive, the laws, body control and the firmware", ""]
    L.append(
        "Generated by `python -m hil.analysis.manoeuvre_results --out docs/results_vehicle/manoeuvres.md` "
        f"from the sources of digest `{digest}` (`hil.analysis.manoeuvre_results.input_digest`; "
        "`tests/test_manoeuvre_results.py` fails when they changed, or when a row recomputed differs). "
        "Every number and every sentence below is computed by that run; the runs are described in the "
        "module's docstring. MIL runs of the `vehicle` model at 1 kHz; every controller reads the "
        "model's production sensing (the float laws the firmware estimator's velocities, "
        "`hil.sim.estimated.EstimatedSensing`; the firmware its own estimator), the sensors of "
        "`plant/sensors.py` with the scenario's sensor seed."
    )
    L.append("")
    L.append("## The passive car's gradients")
    L.append("")
    L.append(
        "From the steady part of the passive car's (digressive OE damper) step steer, stop and "
        "full-throttle run (`hil.analysis.manoeuvre`), beside the steady state in closed form "
        "(`plant/load_transfer.py`) and the range published for passenger cars "
        "(`hil.analysis.manoeuvre.PASSENGER_CAR_RANGES_DEG_PER_G`), deg/g."
    )
    L.append("")
    L.append("| gradient | run | closed form | run against closed form | published range | verdict |")
    L.append("| --- | ---: | ---: | ---: | --- | --- |")
    L += gradient_rows(results)
    L.append("")
    for grad, (name, _a) in GRADIENTS.items():
        value, low, high, inside = check_passive(man[name][PASSIVE]["metrics"])[grad]
        text = grad.replace("_", " ")
        if inside is None:
            L.append(f"The {text} ({value:.2f} deg/g) has no published range to check it against.")
        else:
            L.append(
                f"The {text} ({value:.2f} deg/g) is {'inside' if inside else 'outside'} the published "
                f"range {low:g} to {high:g} deg/g."
            )
    assert set(PASSENGER_CAR_RANGES_DEG_PER_G) == set(GRADIENTS)
    L.append("")
    L.append("## ISO 3888-2: the highest entry speed")
    L.append("")
    L.append(
        "The double lane change of the passive car's planar motion (`plant.manoeuvre.entry_speed_scan`: "
        "the single-track car and its preview driver, the accelerator released at the entry, the body's "
        "outline against the cone lines), from the test speed of `plant.manoeuvre.ISO3888_2_SPEED_KMH` down "
        "to the first speed that passes."
    )
    L.append("")
    L += entry_speed_lines(results["entry"])
    L.append("")
    L.append("## Each manoeuvre: passive, the laws, body control, the firmware")
    L.append("")
    L.append(
        "Peaks over the whole run (absolute values); the least total tyre load of any corner; the "
        "largest lateral load transfer ratio |LTR| of the car; the ISO 2631-1 Wk-weighted RMS at the "
        "driver's seat pan (`hil.analysis.ride.ride_metrics`). Every law of `"
        + "`, `".join(LAWS)
        + "` runs without body control; "
        + (
            "each runs with it too"
            if set(BODY_CONTROL_LAWS) == set(LAWS)
            else "body control is run with `" + "`, `".join(BODY_CONTROL_LAWS) + "` only"
        )
        + ". The firmware "
        "is the integer ECU (SIL) on the `vehicle` calibration, body control on as committed and off "
        "(the block's `bc_*` fields zeroed)."
    )
    L.append("")
    header = "| controller | " + " | ".join(t for _k, t, _n in COLUMNS) + " |"
    rule = "| --- |" + " ---: |" * len(COLUMNS)
    for name, rows in man.items():
        sc = scenario(name)
        L.append(f"### `{name}`: {sc.description}")
        L.append("")
        L.append(header)
        L.append(rule)
        L += manoeuvre_rows(name, rows)
        L.append("")
        L += manoeuvre_prose(name, rows)
        L.append("")
    L.append(f"![roll over the lane change]({FIGURES[0]})")
    L.append("")
    L.append(f"![pitch over the stop]({FIGURES[1]})")
    L.append("")
    L.append("## What body control costs in ride")
    L.append("")
    ride = results["ride"]
    L.append(
        f"The built-in `{RIDE_ROAD}` scenario ({scenario(RIDE_ROAD).description}), straight at its "
        "constant speed, on the `vehicle` model; Wk RMS at the seat pan (m/s^2) and against the passive car."
    )
    L.append("")
    L.append("| controller | Wk seat pan | against passive |")
    L.append("| --- | ---: | ---: |")
    L += ride_rows(results)
    L.append("")
    fw = _pct(ride[FIRMWARE_OFF]["wk_seat"], ride[FIRMWARE]["wk_seat"])
    sh = _pct(ride["skyhook_modified"]["wk_seat"], ride["skyhook_modified" + BC]["wk_seat"])
    L.append(
        f"On this road body control changes the firmware's Wk at the seat pan by {_signed(fw)} and the "
        f"float modified skyhook's by {_signed(sh)}."
    )
    L.append("")
    L.append("## Each part's effect on the manoeuvres")
    L.append("")
    L.append(
        "The `vehicle` model with one part switched off (`plant.models.VEHICLE.replace(part=None)`, "
        "`oe_digressive` and `seat` False, `roll_inertia_kgm2` None: the paper's roll inertia) on the "
        "lane change and the stop, passive and the modified skyhook in production sensing; each value "
        "with its change against the full `vehicle` model's row above (Wk at the seat pan, on the "
        "floor at the seat point where the seat is off)."
    )
    L.append("")
    L.append("| part off | manoeuvre | controller | " + " | ".join(t for _k, t, _n in COLUMNS) + " |")
    L.append("| --- | --- | --- |" + " ---: |" * len(COLUMNS))
    L += part_rows(results)
    L.append("")
    for name in PART_MANOEUVRES:
        for label in PART_CONTROLLERS:
            base = man[name][label]
            for key, text in (
                ("peak_roll_rate_dps", "peak roll rate"),
                ("peak_pitch_rate_dps", "peak pitch rate"),
            ):
                effect = {part: _pct(base[key], results["parts"][(part, name, label)][key]) for part in PARTS}
                moved = {part: x for part, x in effect.items() if x is not None}
                if not moved:
                    L.append(f"On `{name}`, {_label_text(label)}: the full model's {text} is 0.")
                    continue
                top = max(moved, key=lambda p: abs(moved[p]))
                L.append(
                    f"On `{name}`, {_label_text(label)}: switching off `{top}` changes the {text} most "
                    f"({_signed(moved[top])})."
                )
    L.append("")
    L.append("## The dampers' temperature")
    L.append("")
    hot, cold, road = results["thermal"]
    L.append(
        "The 10-minute rough-road run of `python -m hil.analysis.thermal` (`hil.analysis.thermal`: the "
        "float reference skyhook, exact velocities, its map at the design temperature; then the same "
        "run with the `thermal` part off, the dampers held at their reference temperature). Force "
        f"tracking: the RMS of desired minus damper force over the first and the last {thermal.WINDOW_S:g} s."
    )
    L.append("")
    L.append(thermal.report(hot, cold, road))
    L.append("")
    rise = hot.temperature_rise_k
    grow_hot = [
        _pct(a, b) for a, b in zip(hot.tracking_rms_n("start"), hot.tracking_rms_n("end"), strict=True)
    ]
    grow_cold = [
        _pct(a, b) for a, b in zip(cold.tracking_rms_n("start"), cold.tracking_rms_n("end"), strict=True)
    ]
    L.append(
        f"The dampers heat by {rise.min():.1f} to {rise.max():.1f} K in {road.duration_s:g} s. "
        f"From the first to the last {thermal.WINDOW_S:g} s the tracking error changes by "
        f"{min(grow_hot):+.1f} to "
        f"{max(grow_hot):+.1f} % per corner with the temperature a state, by {min(grow_cold):+.1f} to "
        f"{max(grow_cold):+.1f} % with the dampers held at their reference temperature."
    )
    L.append("")
    return "\n".join(L)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m hil.analysis.manoeuvre_results", description=__doc__.splitlines()[0]
    )
    p.add_argument("--out", type=Path, required=True, help="write the Markdown here; the figures beside it")
    args = p.parse_args(argv)
    if args.out.is_dir() or not args.out.parent.is_dir():
        p.error(f"--out {args.out}: not a file in an existing directory")
    results = evaluate(progress=lambda s: print(s, file=sys.stderr))
    _figures(results, args.out.parent)
    write_atomic(args.out, render(results, input_digest()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
