"""Benchmark: MIL speed against real time, and the fixed-step plant against scipy's solve_ivp (RK45).

Run by hand (one core): ``taskset -c 0 python bench/bench_mil.py``. Results go into
docs/benchmarks.md with the machine and the date.

1. Semi-active MIL run of each built-in scenario (plant + float reference controller):
   simulated seconds per wall-clock second (best of ``REPEATS``).
2. The same passive model and scenario integrated by ``scipy.integrate.solve_ivp``
   (RK45, the linear state space of ``plant.linear`` with the road as input), with the
   loosest tolerance that keeps the heave within 1e-5 m of a fine reference at every
   1 ms sample; our fixed-step plant is held to the same bound. Reported: wall time of
   each and the speed ratio, measured in the same run.
"""

from __future__ import annotations

import platform
import time

import numpy as np
from _timing import no_options  # beside this file: python bench/bench_mil.py
from scipy.integrate import solve_ivp

from hil.control.reference import SkyhookReference
from hil.sim.mil import run_mil
from plant.linear import state_space
from plant.mr_damper import MRDamper
from plant.params import PAPER_PARAMS
from plant.scenario import BUILTIN_SCENARIOS, load_scenario
from plant.vehicle import COLUMN_INDEX, DEFAULT_SUBSTEPS, Plant

REPEATS = 5
HEAVE_TOLERANCE_M = 1e-5
RTOLS = [10.0**-k for k in range(3, 13)]


def best_time(fn, repeats=REPEATS):
    best = np.inf
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def mil_speed():
    damper = MRDamper.from_design()
    ctrl = SkyhookReference(damper.characteristic_curves())
    rows = []
    for name in BUILTIN_SCENARIOS:
        sc = load_scenario(name)
        run_mil(sc, ctrl, damper=damper)  # compile
        wall, _ = best_time(lambda sc=sc: run_mil(sc, ctrl, damper=damper))
        rows.append((name, sc.duration_s, wall, sc.duration_s / wall))
    return rows


def solve_ivp_heave(sc, rtol):
    a, b = state_space(PAPER_PARAMS)
    road = sc.road
    wb = PAPER_PARAMS.wheelbase_m

    def fun(t, y):
        return a @ y + b @ road.wheel_heights(t, wb)

    t_eval = np.arange(int(round(sc.duration_s * 1000)) + 1) * 1e-3
    sol = solve_ivp(
        fun, (0.0, sc.duration_s), np.zeros(14), method="RK45", t_eval=t_eval, rtol=rtol, atol=rtol * 1e-3
    )
    return sol.y[0]


def ours_heave(sc, n_substeps):
    plant = Plant(sc.road, PAPER_PARAMS, None, n_substeps=n_substeps)
    trace = plant.run_open_loop(int(round(sc.duration_s * 1000)))
    return np.concatenate([[0.0], trace[:, COLUMN_INDEX["heave"]]])


def versus_solve_ivp(name="pitch"):
    sc = load_scenario(name)
    reference = ours_heave(sc, 256)
    for n_sub in (1, 2, 4, 8):
        ours = ours_heave(sc, n_sub)
        ours_err = float(np.max(np.abs(ours - reference)))
        if ours_err <= HEAVE_TOLERANCE_M:
            break
    ours_wall, _ = best_time(lambda: ours_heave(sc, n_sub))
    default_wall, _ = best_time(lambda: ours_heave(sc, DEFAULT_SUBSTEPS))
    default_err = float(np.max(np.abs(ours_heave(sc, DEFAULT_SUBSTEPS) - reference)))
    for rtol in RTOLS:
        heave = solve_ivp_heave(sc, rtol)
        err = float(np.max(np.abs(heave - reference)))
        if err <= HEAVE_TOLERANCE_M:
            ivp_wall, _ = best_time(lambda rtol=rtol: solve_ivp_heave(sc, rtol), repeats=3)
            return dict(
                scenario=name,
                ours_wall_s=ours_wall,
                ours_err_m=ours_err,
                ours_sub=n_sub,
                default_wall_s=default_wall,
                default_err_m=default_err,
                ivp_rtol=rtol,
                ivp_wall_s=ivp_wall,
                ivp_err_m=err,
                ratio=ivp_wall / ours_wall,
            )
    raise RuntimeError("solve_ivp did not reach the tolerance")


def main():
    print(f"machine: {platform.machine()} {platform.processor() or ''} python {platform.python_version()}")
    print("| scenario | simulated (s) | wall (s) | times real time |")
    print("| --- | ---: | ---: | ---: |")
    for name, sim_s, wall, rt in mil_speed():
        print(f"| {name} semi-active MIL | {sim_s:.1f} | {wall:.3f} | {rt:.0f} |")
    r = versus_solve_ivp()
    print()
    print("| integrator | wall (s) | max heave error vs reference (m) |")
    print("| --- | ---: | ---: |")
    print(f"| ours, RK4 {r['ours_sub']} sub-step(s)/ms | {r['ours_wall_s']:.4f} | {r['ours_err_m']:.2e} |")
    print(
        f"| ours, RK4 {DEFAULT_SUBSTEPS} sub-steps/ms (the default) | {r['default_wall_s']:.4f} "
        f"| {r['default_err_m']:.2e} |"
    )
    print(f"| solve_ivp RK45 rtol={r['ivp_rtol']:.0e} | {r['ivp_wall_s']:.3f} | {r['ivp_err_m']:.2e} |")
    print(
        f"speed ratio solve_ivp / ours at the same accuracy: {r['ratio']:.1f}; "
        f"at the default sub-steps: {r['ivp_wall_s'] / r['default_wall_s']:.1f}"
    )


if __name__ == "__main__":
    no_options(__doc__)
    main()
