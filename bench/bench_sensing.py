"""Benchmark: what production sensing costs a float law's run (``hil sim``, a ``hil sweep`` row).

Run by hand: ``python bench/bench_sensing.py [N]`` (default 5). Results go into
docs/benchmarks.md with the machine and the date.

The same law (continuous skyhook, the family's gains) over the same 5 s of an ISO 8608 class C
road at 72 km/h on the ``vehicle`` model, through :func:`hil.sim.runs.simulate` as ``hil sim``
and every sweep row run it, with ideal sensing (the compiled closed loop) and with production
sensing (:class:`hil.sim.estimated.EstimatedSensing`: the plant's sensors sampled every tick
and the firmware's integer estimator in Python, on ``run_mil``). Each is run once to compile
its kernels, then N times; the medians and their ratio are printed, measured in one process.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

from hil.sim.runs import controller_for, simulate
from plant.scenario import scenario_from_dict

LAW = "skyhook_continuous"
MODEL = "vehicle"
DURATION_S = 5.0


def scenario():
    return scenario_from_dict(
        {
            "name": "bench_sensing",
            "duration_s": DURATION_S,
            "speed_kmh": 72.0,
            "road": {"kind": "iso8608", "class": "C", "seed": 1},
        },
        "bench_sensing",
    )


def median_s(sensing: str, n: int) -> float:
    sc = scenario()
    simulate(sc, controller_for(LAW, MODEL, sensing=sensing), model=MODEL, n_substeps=8)  # compile
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        simulate(sc, controller_for(LAW, MODEL, sensing=sensing), model=MODEL, n_substeps=8)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "n", nargs="?", type=int, default=5, help="runs of each sensing, median taken (default: 5)"
    )
    n = parser.parse_args(argv).n
    if n < 1:
        parser.error(f"n: must be at least 1, got {n}")
    machine = platform.processor() or platform.machine()
    print(f"{machine}, {os.cpu_count()} CPUs, python {platform.python_version()}")
    ideal = median_s("ideal", n)
    production = median_s("production", n)
    print(f"{LAW} on {MODEL}, {DURATION_S:g} s of ISO 8608 C at 72 km/h, median of {n}:")
    print(f"  ideal sensing (compiled loop): {1e3 * ideal:8.1f} ms  ({DURATION_S / ideal:7.0f}x real time)")
    print(
        f"  production sensing (run_mil): {1e3 * production:8.1f} ms  "
        f"({DURATION_S / production:7.1f}x real time)"
    )
    print(f"  production / ideal: {production / ideal:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
