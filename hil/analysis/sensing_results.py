"""Ideal against production sensing on the ``vehicle`` model: estimation error and ride, side by side.

``python -m hil.analysis.sensing_results --out docs/results_sensing.md`` runs, every run a MIL
run of the ``vehicle`` model (:func:`hil.sim.mil.run_mil`):

* the ECU's own law, the integer firmware as a SIL controller (:class:`hil.sim.sil.FirmwareController`,
  the modified skyhook on the current generator), with ideal sensing (the plant's exact
  velocities in ``PLANT_SENSORS``) and with production sensing (``PLANT_CHASSIS_SENSORS``, the
  estimator of ``firmware_py/estimator.py``), on the paper's roll and pitch bumps and on ISO 8608
  classes B, C and D at 30, 72 and 120 km/h;
* every float law of :data:`ROAD_LAWS` on the same roads (:data:`FAMILY_ROADS`), with ideal
  sensing and on the firmware estimator's velocities and the accelerometers' acceleration
  (:class:`hil.sim.estimated.EstimatedSensing`); ADD's production runs also record the
  acceleration it switches on against the truth (:class:`AccelRecording`);
* the passive car (OE dampers) on every road, the reference of the improvements.

Estimation error (the firmware's production runs): the estimated absolute body velocity at each
damper and the relative (damper) velocity against the plant's exact ones, RMS and the gain and
phase of estimate / truth at the body modes and at wheel hop (``scipy.signal.csd`` / ``welch``).
Ride: ``hil.analysis.ride.ride_metrics`` (ISO 2631-1 Wk-weighted RMS and VDV at the CG and the
seat, dynamic tyre load, working space). Every sentence of the document is computed from the
runs; the document carries the digest of its inputs (:func:`input_digest`), and
``tests/test_sensing_results.py`` fails when the sources changed since it was written, or when
one of its rows, recomputed, differs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from hil.analysis.ride import ride_metrics
from hil.analysis.sources import imported_closure, sources_digest
from hil.files import write_atomic
from hil.signals import PROBE_HZ, gain_phase, rms
from hil.sim.estimated import EstimatedSensing
from hil.sim.mil import run_mil
from hil.sim.runs import controller_for
from hil.sim.sil import FirmwareController
from hil.twin.calibration import CALIBRATIONS
from plant.params import GRAVITY_MPS2
from plant.scenario import load_scenario, scenario_from_dict
from plant.vehicle import Sensors

MODEL = "vehicle"
BUMPS = ("roll", "pitch")
ISO_CLASSES = ("B", "C", "D")
ISO_SPEEDS_KMH = (30.0, 72.0, 120.0)
ISO_DURATION_S = 10.0
#: The absolute estimate's error is also given from this time on: after the estimator's
#: start-up (its high-pass settling from each unit's offset, 4 s being over three of the
#: cascade's time constants), the error a car that woke before it drove would see.
SETTLED_AFTER_S = 4.0
ISO_SEED = 1
#: The float laws compared on the estimator's velocities (``hil.control.family``).
ROAD_LAWS = ("skyhook_onoff", "skyhook_continuous", "groundhook", "hybrid", "add", "sh_add")
NPERSEG = 2048
FS_HZ = 1000.0
VELOCITY_LSB_MPS = 500e-6
#: Packages and modules whose change makes the document stale (digest in its header).
#: The sources the document is computed by, but the firmware's: of it, the modules they import
#: (:func:`~hil.analysis.sources.imported_closure`), so that a firmware module no run of the
#: document uses (the diagnostic task, XCP) leaves it fresh.
INPUTS_BESIDE_FIRMWARE = (
    "plant",
    "hil.sim",
    "hil.control",
    "hil.analysis.ride",
    "hil.analysis.sensing_results",
    "hil.signals",
)
INPUTS = (
    *INPUTS_BESIDE_FIRMWARE,
    *imported_closure(INPUTS_BESIDE_FIRMWARE, roots=tuple(module for module, _ in CALIBRATIONS.values())),
)


def input_digest() -> str:
    """:func:`~hil.analysis.sources.sources_digest` of the sources of :data:`INPUTS`."""
    return sources_digest(INPUTS)


def road(name: str):
    """The scenario of a road name: a built-in bump, or ``iso_<class>_<speed>``."""
    if name in BUMPS:
        return load_scenario(name)
    _iso, klass, speed = name.split("_")
    return scenario_from_dict(
        {
            "name": name,
            "duration_s": ISO_DURATION_S,
            "speed_kmh": float(speed),
            "road": {
                "kind": "iso8608",
                "class": klass,
                "seed": ISO_SEED,
                "band_cycles_per_m": [0.011, 2.83],
                "coherence": "isotropic",
            },
        },
        name,
    )


ROADS = (*BUMPS, *(f"iso_{k}_{int(v)}" for k in ISO_CLASSES for v in ISO_SPEEDS_KMH))
FAMILY_ROADS = ROADS
#: The law whose production runs record the body acceleration it switches on.
ACCEL_LAW = "add"


class Recording(FirmwareController):
    """The SIL firmware, keeping the estimate and the truth of every tick."""

    def reset(self) -> None:
        super().reset()
        self.rows: list = []

    def step(self, sensors: Sensors):
        command = super().step(sensors)
        self.rows.append(
            (
                np.array(self.state.body_vel_raw, dtype=float) * VELOCITY_LSB_MPS,
                np.array(self.state.wheel_vel_raw, dtype=float) * VELOCITY_LSB_MPS,
                np.asarray(sensors.body_vel_mps, dtype=float),
                np.asarray(sensors.wheel_vel_mps, dtype=float),
            )
        )
        return command


def ride_row(run) -> dict:
    m = ride_metrics(run)
    return {
        "wk_cg": m["comfort"]["cg_vertical"]["weighted_rms_mps2"],
        "wk_seat": m["comfort"]["seat_vertical"]["weighted_rms_mps2"],
        "vdv_seat": m["comfort"]["seat_vertical"]["vdv_mps1_75"],
        "tyre": m["road_holding"]["overall"]["dynamic_load_rms_over_static"],
        "travel": m["working_space"]["overall"]["travel_rms_m"],
    }


def firmware_runs(name: str) -> dict:
    """Passive, ideal and production runs of the firmware on road ``name``, with the error."""
    scenario = road(name)
    passive = run_mil(scenario, controller_for("passive", MODEL), model=MODEL)
    out = {"passive": ride_row(passive)}
    for sensing in ("ideal", "production"):
        rec = Recording(calibration=MODEL, sensing=sensing)
        run = run_mil(scenario, rec, model=MODEL)
        out[sensing] = ride_row(run)
        if sensing == "production":
            body = np.array([r[0] for r in rec.rows])
            wheel = np.array([r[1] for r in rec.rows])
            body_t = np.array([r[2] for r in rec.rows])
            wheel_t = np.array([r[3] for r in rec.rows])
            rel, rel_t = wheel - body, wheel_t - body_t
            late = slice(int(SETTLED_AFTER_S * FS_HZ), None)
            out["error"] = {
                "abs": (rms(body - body_t), rms(body_t), gain_phase(body_t, body, FS_HZ, NPERSEG)),
                # the random roads only: a bump is over by then, and its truth near 0
                "settled": None
                if name in BUMPS
                else {
                    "abs": rms(body[late] - body_t[late]) / rms(body_t[late]),
                    "rel": rms(rel[late] - rel_t[late]) / rms(rel_t[late]),
                },
                "rel": (rms(rel - rel_t), rms(rel_t), gain_phase(rel_t, rel, FS_HZ, NPERSEG)),
                "failed": int(rec.state.est.failed),
                "plaus_err_count": int(rec.state.est.plaus_err_count),
            }
    return out


class AccelRecording(EstimatedSensing):
    """The law on the estimator, keeping per tick the body acceleration at the dampers it is
    given (from the accelerometers), the backward difference of the estimated body velocity
    (what a law without the accelerometers' signal would form) and the truth (the plane of the
    exact specific force at the three points, less 1 g)."""

    def reset(self) -> None:
        super().reset()
        self.rows: list = []

    def estimate(self, sample) -> Sensors:
        out = super().estimate(sample)
        truth = self.plane_weights @ (np.asarray(sample.accel_true_mps2, dtype=float) - GRAVITY_MPS2)
        self.rows.append((out.body_acc_mps2, out.body_vel_mps, truth))
        return out


def accel_error(rec: AccelRecording) -> dict:
    """RMS error and sign agreement with the truth of the measured acceleration and of the
    differenced estimated velocity, pooled over the corners (the first tick left out)."""
    measured = np.array([r[0] for r in rec.rows])[1:]
    velocity = np.array([r[1] for r in rec.rows])
    truth = np.array([r[2] for r in rec.rows])[1:]
    differenced = np.diff(velocity, axis=0) * FS_HZ
    return {
        name: (rms(a - truth), rms(truth), float(np.mean(np.sign(a) == np.sign(truth))))
        for name, a in (("measured", measured), ("differenced", differenced))
    }


def family_runs(name: str) -> dict:
    scenario = road(name)
    out = {}
    for law in ROAD_LAWS:
        ideal = run_mil(scenario, controller_for(law, MODEL), model=MODEL)
        wrapped = (AccelRecording if law == ACCEL_LAW else EstimatedSensing)(
            controller_for(law, MODEL), MODEL
        )
        production = run_mil(scenario, wrapped, model=MODEL)
        out[law] = {"ideal": ride_row(ideal), "production": ride_row(production)}
        if law == ACCEL_LAW:
            out[law]["accel"] = accel_error(wrapped)
    return out


def evaluate(roads=ROADS, family_roads=FAMILY_ROADS, progress=None) -> dict:
    firmware, family = {}, {}
    for name in roads:
        if progress:
            progress(f"firmware {name}")
        firmware[name] = firmware_runs(name)
    for name in family_roads:
        if progress:
            progress(f"family {name}")
        family[name] = family_runs(name)
    return {"firmware": firmware, "family": family}


def _pct(passive: float, value: float) -> str:
    return f"{100.0 * (passive - value) / passive:+.1f}" if passive else "n/a"


def _kept(passive: float, ideal: float, production: float) -> float | None:
    """Share of the ideal improvement over passive that production sensing keeps; None when the
    law with ideal sensing is no better than passive (there is no improvement to keep)."""
    gain = passive - ideal
    return None if gain <= 0.0 else (passive - production) / gain


def _kept_text(k: float | None) -> str:
    return "none to keep" if k is None else f"{100.0 * k:.0f} %"


def _settled_text(settled: dict | None, kind: str) -> str:
    return "n/a (a bump)" if settled is None else f"{settled[kind]:.3f}"


def firmware_error_rows(results: dict) -> list[str]:
    rows = []
    for name, r in results["firmware"].items():
        for kind in ("abs", "rel"):
            err, truth, gp = r["error"][kind]
            (f1, g1, p1), (f2, g2, p2) = gp
            rows.append(
                f"| `{name}` | {'absolute dZs' if kind == 'abs' else 'relative dZu - dZs'} | {err:.4f} | "
                f"{truth:.4f} | {err / truth:.3f} | {_settled_text(r['error']['settled'], kind)} | "
                f"{g1:.3f} / {p1:+.1f} | {g2:.3f} / {p2:+.1f} |"
            )
    return rows


def _ride_cells(passive: dict, i: dict, q: dict) -> str:
    """The cells of a ride row: ideal and production Wk at the CG (improvement over ``passive``),
    the share kept, then ideal / production seat Wk, seat VDV, tyre load and travel."""
    p = passive["wk_cg"]
    return (
        f"{i['wk_cg']:.4f} ({_pct(p, i['wk_cg'])}) | {q['wk_cg']:.4f} ({_pct(p, q['wk_cg'])}) | "
        f"{_kept_text(_kept(p, i['wk_cg'], q['wk_cg']))} | "
        f"{i['wk_seat']:.4f} / {q['wk_seat']:.4f} | {i['vdv_seat']:.3f} / {q['vdv_seat']:.3f} | "
        f"{i['tyre']:.4f} / {q['tyre']:.4f} | {1e3 * i['travel']:.2f} / {1e3 * q['travel']:.2f} |"
    )


def firmware_ride_rows(results: dict) -> list[str]:
    return [
        f"| `{name}` | {r['passive']['wk_cg']:.4f} | {_ride_cells(r['passive'], r['ideal'], r['production'])}"
        for name, r in results["firmware"].items()
    ]


def family_rows(results: dict) -> list[str]:
    fw = results["firmware"]
    return [
        f"| `{name}` | `{law}` | {_ride_cells(fw[name]['passive'], r['ideal'], r['production'])}"
        for name, laws in results["family"].items()
        for law, r in laws.items()
    ]


def render(results: dict, digest: str) -> str:
    fw = results["firmware"]
    L = ["# Ideal and production sensing, side by side (`vehicle` model)", ""]
    L.append(
        "Generated by `python -m hil.analysis.sensing_results --out docs/results_sensing.md` from the "
        f"sources of digest `{digest}` (`hil.analysis.sensing_results.input_digest`; "
        "`tests/test_sensing_results.py` fails when they changed, or when a row recomputed differs). "
        "Every number and every sentence below is computed by that run; the runs are described in "
        "the module's docstring. MIL runs of the `vehicle` model at 1 kHz, the production sensors of "
        "`plant/sensors.py` with the scenario's sensor seed (0)."
    )
    L.append("")
    L.append("## Estimation error of the firmware's estimator (its production runs)")
    L.append("")
    L.append(
        "Estimate against the plant's exact velocity, pooled over the four corners; gain and phase "
        f"of estimate / truth (H1, `scipy.signal.csd` / `welch`, nperseg {NPERSEG}) at the bins "
        f"nearest {PROBE_HZ[0]:g} Hz (the body modes) and {PROBE_HZ[1]:g} Hz (wheel hop)."
    )
    L.append("")
    L.append(
        "| road | estimate | RMS error (m/s) | RMS truth (m/s) | error / truth | error / truth from "
        f"{SETTLED_AFTER_S:g} s | gain / phase (deg), ~1 Hz | gain / phase (deg), ~11 Hz |"
    )
    L.append("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    L += firmware_error_rows(results)
    L.append("")
    worst_abs = max(fw, key=lambda n: fw[n]["error"]["abs"][0] / fw[n]["error"]["abs"][1])
    worst_rel = max(fw, key=lambda n: fw[n]["error"]["rel"][0] / fw[n]["error"]["rel"][1])
    ratio_abs = fw[worst_abs]["error"]["abs"][0] / fw[worst_abs]["error"]["abs"][1]
    ratio_rel = fw[worst_rel]["error"]["rel"][0] / fw[worst_rel]["error"]["rel"][1]
    L.append(
        f"The largest relative error of the absolute estimate is on `{worst_abs}` ({ratio_abs:.2f} of the "
        f"truth's RMS), of the relative estimate on `{worst_rel}` ({ratio_rel:.2f})."
    )
    settled = {n: fw[n]["error"]["settled"]["abs"] for n in fw if fw[n]["error"]["settled"] is not None}
    if settled:
        whole = {n: fw[n]["error"]["abs"][0] / fw[n]["error"]["abs"][1] for n in settled}
        lower = [n for n in settled if settled[n] < whole[n]]
        L.append(
            f"On the random roads, from {SETTLED_AFTER_S:g} s on (the estimator starts with the run, "
            "on the road, so its high-pass first settles from each accelerometer's offset), the "
            f"absolute estimate's relative error is lower than over the whole run on {len(lower)} of "
            f"{len(settled)}, between {min(settled.values()):.2f} and {max(settled.values()):.2f} of "
            "the truth's RMS."
        )
    fired = [n for n in fw if fw[n]["error"]["plaus_err_count"]]
    L.append(
        "No sensor failed a plausibility check in any of these runs."
        if not fired
        else "Sensors failed a plausibility check in: " + ", ".join(f"`{n}`" for n in fired) + "."
    )
    L.append("")
    L.append("## Ride: the ECU's law (the firmware's modified skyhook), ideal and production sensing")
    L.append("")
    L.append(
        "ISO 2631-1 Wk-weighted RMS body acceleration (m/s^2) at the CG, passive (OE dampers) and "
        "semi-active with each sensing (improvement over passive, %); the share of the ideal "
        "improvement production sensing keeps (none to keep where the law with ideal sensing is not "
        "better than passive); then ideal / production: Wk RMS at the seat, VDV at "
        "the seat (m/s^1.75), dynamic tyre load RMS over static, suspension travel RMS (mm)."
    )
    L.append("")
    L.append(
        "| road | passive Wk CG | ideal Wk CG | production Wk CG | kept | Wk seat | VDV seat | tyre load "
        "| travel |"
    )
    L.append("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    L += firmware_ride_rows(results)
    L.append("")
    kept = {
        n: _kept(fw[n]["passive"]["wk_cg"], fw[n]["ideal"]["wk_cg"], fw[n]["production"]["wk_cg"]) for n in fw
    }
    valid = {n: k for n, k in kept.items() if k is not None}
    if not valid:
        L.append("The firmware improves on the passive car with ideal sensing on none of these roads.")
    else:
        lo = min(valid, key=valid.get)
        hi = max(valid, key=valid.get)
        share = (
            f"{_kept_text(valid[lo])} (`{lo}`)"
            if lo == hi
            else f"between {_kept_text(valid[lo])} (`{lo}`) and {_kept_text(valid[hi])} (`{hi}`)"
        )
        L.append(
            f"Where the firmware improves on the passive car with ideal sensing ({len(valid)} of {len(fw)} "
            f"roads), production sensing keeps {share} of that improvement of the CG's Wk RMS."
        )
    for sensing in ("ideal", "production"):
        worse = [n for n in fw if fw[n][sensing]["wk_cg"] >= fw[n]["passive"]["wk_cg"]]
        L.append(
            f"With {sensing} sensing the firmware is worse than the passive car at the CG on "
            + (", ".join(f"`{n}`" for n in worse) if worse else "no road")
            + "."
        )
    L.append("")
    if results["family"]:
        L.append("## Ride: the law family on the estimator's velocities")
        L.append("")
        L.append(
            "The float laws of `hil/control/family.py` with ideal sensing and on the velocities the "
            "firmware's estimator gives (`hil.sim.estimated.EstimatedSensing`, the estimator's integer "
            "code): Wk RMS at the CG (improvement over passive, %), the share of the ideal improvement "
            "kept, then ideal / production: Wk RMS at the seat, VDV at the seat (m/s^1.75), dynamic "
            "tyre load RMS over static, suspension travel RMS (mm). In production sensing ADD and SH-"
            "ADD switch on the body acceleration the accelerometers measure (less their running mean, "
            "carried to each damper by the body plane), with ideal sensing on the backward difference "
            "of the exact body velocity."
        )
        L.append("")
        L.append(
            "| road | law | ideal Wk CG | production Wk CG | kept | Wk seat | VDV seat | tyre load | travel |"
        )
        L.append("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
        L += family_rows(results)
        L.append("")
        losers = []
        for name, laws in results["family"].items():
            p = fw[name]["passive"]["wk_cg"]
            for law, r in laws.items():
                if r["ideal"]["wk_cg"] < p <= r["production"]["wk_cg"]:
                    losers.append(f"`{law}` on `{name}`")
        L.append(
            "Laws that beat the passive car with ideal sensing and lose that advantage with production "
            "sensing: " + (", ".join(losers) if losers else "none") + "."
        )
        L.append("")
        L += accel_section(results)
    return "\n".join(L)


def accel_rows(results: dict) -> list[str]:
    rows = []
    for name, laws in results["family"].items():
        a = laws[ACCEL_LAW]["accel"]
        (em, tm, sm), (ed, _td, sd) = a["measured"], a["differenced"]
        rows.append(
            f"| `{name}` | {tm:.3f} | {em:.3f} ({em / tm:.2f}) | {100 * sm:.1f} % | "
            f"{ed:.3f} ({ed / tm:.2f}) | {100 * sd:.1f} % |"
        )
    return rows


def accel_section(results: dict) -> list[str]:
    """The acceleration ADD switches on in its production runs, against the truth."""
    L = ["## The body acceleration ADD switches on (its production runs)", ""]
    L.append(
        "Per road, pooled over the corners: the RMS of the true body acceleration at the dampers "
        "(m/s^2), then the accelerometers' measured acceleration and the backward difference of the "
        "estimated body velocity (what ADD would form without the accelerometers): RMS error (m/s^2, "
        "and over the truth's RMS) and the share of ticks whose sign is the truth's (ADD's switch is "
        "the sign of the acceleration times the relative velocity)."
    )
    L.append("")
    L.append(
        "| road | truth RMS | measured: error | measured: sign right | differenced: error "
        "| differenced: sign right |"
    )
    L.append("| --- | ---: | ---: | ---: | ---: | ---: |")
    L += accel_rows(results)
    L.append("")
    fam = results["family"]
    better = [
        n
        for n in fam
        if fam[n][ACCEL_LAW]["accel"]["measured"][2] > fam[n][ACCEL_LAW]["accel"]["differenced"][2]
    ]
    L.append(
        f"The measured acceleration has the truth's sign more often than the differenced velocity on "
        f"{len(better)} of {len(fam)} roads."
    )
    L.append("")
    return L


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m hil.analysis.sensing_results", description=__doc__.splitlines()[0]
    )
    p.add_argument("--out", type=Path, help="write the Markdown here (default: standard output)")
    args = p.parse_args(argv)
    if args.out is not None and (args.out.is_dir() or not args.out.parent.is_dir()):
        p.error(f"--out {args.out}: not a file in an existing directory")
    text = render(evaluate(progress=lambda s: print(s, file=sys.stderr)), input_digest())
    if args.out is None:
        sys.stdout.write(text)
    else:
        write_atomic(args.out, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
