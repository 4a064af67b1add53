"""The exported FMU in FMPy: start-up with a cold and a warm numba cache, and its cost per step.

Run by hand::

    python bench/bench_fmu.py [--ticks 5000]

Exports the default FMU (paper, roll) into a temporary directory, then in fresh processes
(FMPy's low-level API, the float reference controller closing the loop tick by tick as
``run_mil`` does) times fmi2Instantiate .. fmi2ExitInitializationMode, the first doStep
and the remaining doSteps; the cold run points ``NUMBA_CACHE_DIR`` and
``HIL_KERNEL_CACHE_DIR`` at empty directories, so every plant kernel compiles in it.
The same loop through ``run_mil`` in the warm process gives the ratio FMU / MIL per tick.
Prints a markdown table.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import json, sys, time, dataclasses
import numpy as np
t0 = time.perf_counter()
import fmpy
from fmpy.fmi2 import FMU2Slave
from hil.control.reference import SkyhookReference
from hil.sim.mil import make_plant, run_mil
from plant.scenario import load_scenario
from plant.vehicle import Sensors
path, ticks = sys.argv[1], int(sys.argv[2])
t_import = time.perf_counter() - t0
md = fmpy.read_model_description(path)
vr = {v.name: v.valueReference for v in md.modelVariables}
unzip = fmpy.extract(path)
sc = dataclasses.replace(load_scenario("roll"), duration_s=ticks * 1e-3)
curves = make_plant(sc, True).damper.characteristic_curves()
t0 = time.perf_counter()
fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="bench")
fmu.instantiate()
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.exitInitializationMode()
t_init = time.perf_counter() - t0
sens = [vr[f"{p}_{c}"] for p in ("BodyVel", "WheelVel") for c in ("FL", "FR", "RL", "RR")]
inp = [vr[f"coil_current_cmd_{c}"] for c in ("FL", "FR", "RL", "RR")]
ctl = SkyhookReference(curves)
ctl.reset()
def tick(k):
    s = fmu.getReal(sens)
    fmu.setReal(inp, list(ctl.step(Sensors(np.array(s[:4]), np.array(s[4:])))))
    fmu.doStep(k * 1e-3, 1e-3)
t0 = time.perf_counter()
tick(0)
t_first = time.perf_counter() - t0
t0 = time.perf_counter()
for k in range(1, ticks):
    tick(k)
t_rest = time.perf_counter() - t0
fmu.terminate()
fmu.freeInstance()
t0 = time.perf_counter()
run_mil(sc, SkyhookReference(curves))
t_mil = time.perf_counter() - t0
print(json.dumps(dict(import_s=t_import, init_s=t_init, first_step_s=t_first,
                      per_step_s=t_rest / (ticks - 1), mil_per_tick_s=t_mil / ticks)))
"""


def _child(path: Path, ticks: int, env: dict) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(path), str(ticks)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--ticks", type=int, default=5000, help="1 ms steps per run (default 5000, the roll test)"
    )
    args = parser.parse_args(argv)
    from importlib import metadata

    from hil.fmu.export import export_fmu

    with tempfile.TemporaryDirectory(prefix="bench-fmu-") as tmp:
        path = export_fmu(Path(tmp) / "fmu").path
        cold_env = dict(os.environ, NUMBA_CACHE_DIR=f"{tmp}/numba", HIL_KERNEL_CACHE_DIR=f"{tmp}/kernels")
        cold = _child(path, args.ticks, cold_env)
        _child(path, args.ticks, dict(os.environ))  # fills the caches, if the user's were empty
        warm = _child(path, args.ticks, dict(os.environ))
    cpu = platform.processor() or platform.machine()
    with contextlib.suppress(OSError, StopIteration):
        cpu = next(ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name"))
    print(
        f"Machine: {cpu} ({platform.machine()}), {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, numba {metadata.version('numba')}, pythonfmu "
        f"{metadata.version('pythonfmu')}, fmpy {metadata.version('fmpy')}. "
        f"Date: {datetime.date.today().isoformat()}. {args.ticks} ticks.\n"
    )
    print("| numba cache | instantiate .. exitInitializationMode (s) | first doStep (s) | per doStep (ms) |")
    print("| --- | ---: | ---: | ---: |")
    for name, r in (("cold (empty)", cold), ("warm", warm)):
        print(f"| {name} | {r['init_s']:.2f} | {r['first_step_s']:.2f} | {1e3 * r['per_step_s']:.3f} |")
    ratio = warm["per_step_s"] / warm["mil_per_tick_s"]
    print(
        f"\nClosed loop per tick, warm: FMU through FMPy {1e3 * warm['per_step_s']:.3f} ms, "
        f"run_mil {1e3 * warm['mil_per_tick_s']:.3f} ms: ratio {ratio:.1f}."
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
