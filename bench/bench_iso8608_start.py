"""How an ISO 8608 run starts: the table of docs/model.md ("Roads", *Start*).

Run by hand: ``python bench/bench_iso8608_start.py`` (under a minute on one core, after the
kernels are compiled). For the example road (``plant/scenarios/iso8608_c.toml``: class C,
seed 1, 72 km/h, 10 s), both models, the passive car, the float reference and ADD (compiled
loop, ideal sensing), Wk RMS at the CG and at the floor under the driver's seat of

* the road as a scenario loads it (faded in over ``plant.iso8608.FADE_IN_M``),
* the same road not faded (the start before the fade), and
* the stationary value: the same 200 m of road as the last 10 s of a 30 s run, the car on
  the same seed's road for the 20 s before it,

and the fade lengths the choice of ``FADE_IN_M`` was made among.
"""

from __future__ import annotations

import dataclasses

from _timing import no_options  # beside this file: python bench/bench_iso8608_start.py

from hil.analysis.iso2631 import WK, weighted
from hil.analysis.ride import seat_vertical_accel
from hil.signals import rms
from hil.sim.compiled import make_controller, run_compiled
from plant import iso8608
from plant.models import damper_for, get_model
from plant.params import PAPER_PARAMS
from plant.road import Profile, Road
from plant.scenario import load_scenario

EXAMPLE = "plant/scenarios/iso8608_c.toml"
LEAD_IN_S = 20.0
FADES_M = (1.0, 2.0, 2.6, 3.0, 4.0)
FS_HZ = 1000.0


def wk(run, skip: int = 0, seat: bool = False) -> float:
    a = seat_vertical_accel(run) if seat else run.col("body_accel")
    return rms(weighted(a, FS_HZ, WK)[skip:])


def main() -> None:
    base = load_scenario(EXAMPLE)
    v, duration = base.speed_mps, base.duration_s
    heights = base.road.wheel_heights(0.0, PAPER_PARAMS.wheelbase_m)
    print("road under FL FR RL RR at t = 0 (mm):", " ".join(f"{1e3 * h + 0.0:.1f}" for h in heights))
    raw = iso8608.iso8608_tracks("C", 1, -10.0, v * duration + 10.0)
    lead = iso8608.iso8608_tracks("C", 1, -LEAD_IN_S * v - 10.0, v * duration + 10.0)
    shifted = [Profile(p.distance_m + LEAD_IN_S * v, p.height_m) for p in lead]
    print("| model | controller | Wk at | stationary | road not faded | faded |")
    print("| --- | --- | --- | ---: | ---: | ---: |")
    fade_rows = []
    for model_name in ("paper", "vehicle"):
        model = get_model(model_name)
        damper = damper_for(model)
        for law in ("passive", "semi_active", "add"):

            def run(road, dur, law=law, model=model, damper=damper, model_name=model_name):
                sc = dataclasses.replace(base, road=road, duration_s=dur, model=model_name)
                return run_compiled(sc, make_controller(law, damper), model=model)

            unfaded = run(Road(*raw, v), duration)
            faded = run(base.road, duration)
            stationary = run(Road(*shifted, v), LEAD_IN_S + duration)
            for seat in (False, True):
                st = wk(stationary, round(LEAD_IN_S * FS_HZ), seat)
                a, b = wk(unfaded, seat=seat), wk(faded, seat=seat)
                print(
                    f"| {model_name} | {law} | {'floor at the seat' if seat else 'CG'} | {st:.4f} | "
                    f"{a:.4f} ({100 * (a - st) / st:+.2f} %) | {b:.4f} ({100 * (b - st) / st:+.2f} %) |"
                )
            st = wk(stationary, round(LEAD_IN_S * FS_HZ))
            cells = []
            for length in FADES_M:
                r = run(Road(*(iso8608.fade_in(p, length) for p in raw), v), duration)
                cells.append(f"{length:g} m {100 * (wk(r) - st) / st:+.2f} %")
            fade_rows.append(f"{model_name} {law}, CG Wk against stationary: " + ", ".join(cells))
    print()
    print("\n".join(fade_rows))


if __name__ == "__main__":
    no_options(__doc__)
    main()
