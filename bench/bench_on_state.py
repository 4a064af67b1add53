"""The two-state laws' on-state: the table of docs/model.md ("Controller family").

Run by hand: ``python bench/bench_on_state.py`` (under a minute on one core after the kernels
are compiled). On the example road (``plant/scenarios/iso8608_c.toml``: ISO 8608 class C, seed
1, 72 km/h, 10 s), both models, ideal sensing, the compiled loop at 8 sub-steps: Wk RMS at the
CG and on the floor at the driver's seat, the peak coil current and the largest difference of
the seven RMS metrics (``hil.analysis.metrics.RMS_METRICS``) between 8 and 16 sub-steps
(relative to the 8-sub-step run), for on-off skyhook, ADD and SH-ADD with the on-state of
before (the steepest secant of the map's 3 A curve, ``map_c_max_nspm``) and the car's
(``ON_STATE_C_NSPM``), beside the passive car.
"""

from __future__ import annotations

import dataclasses

from _timing import no_options  # beside this file: python bench/bench_on_state.py

from hil.analysis.metrics import RMS_METRICS, run_metrics
from hil.analysis.ride import ride_metrics
from hil.control.family import (
    ON_STATE_C_NSPM,
    AccelerationDrivenDamper,
    MixedSkyhookADD,
    SkyhookOnOff,
    map_c_max_nspm,
)
from hil.control.reference import PassiveController
from hil.sim.compiled import run_compiled
from plant.models import damper_for, get_model
from plant.scenario import load_scenario

EXAMPLE = "plant/scenarios/iso8608_c.toml"


def largest_rms_difference(run, ref) -> float:
    a, b = run_metrics(run)["rms"], run_metrics(ref)["rms"]
    return max(abs(a[m] - b[m]) / b[m] for m in RMS_METRICS if b[m] != 0.0)


def wk(run) -> tuple[float, float]:
    comfort = ride_metrics(run)["comfort"]
    return comfort["cg_vertical"]["weighted_rms_mps2"], comfort["seat_vertical"]["weighted_rms_mps2"]


def main() -> None:
    print(
        "| model | law | on-state | CG Wk (m/s^2) | floor-at-seat Wk (m/s^2) | peak current (A) "
        "| 8 vs 16 sub-steps |"
    )
    print("| --- | --- | --- | ---: | ---: | ---: | ---: |")
    for model_name in ("paper", "vehicle"):
        model = get_model(model_name)
        curves = damper_for(model).characteristic_curves()
        sc = dataclasses.replace(load_scenario(EXAMPLE), model=model_name)
        cg, floor = wk(run_compiled(sc, PassiveController(), model=model))
        print(f"| {model_name} | passive (OE) | | {cg:.3f} | {floor:.3f} | | |")
        secant = map_c_max_nspm(curves)
        for law in (SkyhookOnOff, AccelerationDrivenDamper, MixedSkyhookADD):
            for label, c_max in (
                (f"map secant {secant:.3g} N s/m", secant),
                (f"{ON_STATE_C_NSPM:g} N s/m", None),
            ):
                r8 = run_compiled(sc, law(curves, c_max=c_max), model=model, n_substeps=8)
                r16 = run_compiled(sc, law(curves, c_max=c_max), model=model, n_substeps=16)
                cg, floor = wk(r8)
                print(
                    f"| {model_name} | `{law.name}` | {label} | {cg:.3f} | {floor:.3f} | "
                    f"{r8.corners('current').max():.2f} | {100 * largest_rms_difference(r16, r8):.3f} % |"
                )


if __name__ == "__main__":
    no_options(__doc__)
    main()
