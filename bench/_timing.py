"""What the benchmarks share: the timing loop of the command-line ones (``bench_startup.py``,
``bench_hil_sim.py``), the machine line every one prints (:func:`machine`) and the command line of
the ones that take no options (:func:`no_options`).

Each command runs as a fresh process, ``python ARGS`` from a temporary directory, with the tree
``root`` first on ``PYTHONPATH``. :func:`alternate` runs one warm-up of each tree first
(byte-compiled modules, the compiled kernels in their cache), then ``repeats`` rounds of one run of
each tree in turn, so that the load of a shared machine falls on all the trees alike.
:func:`run_python` times one run: wall clock, and CPU time (user + system of the process and
the children it waited for).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path


def tree_env(root: Path) -> dict:
    """This process's environment with the tree ``root`` first on ``PYTHONPATH``."""
    path = os.pathsep.join(p for p in (str(root), os.environ.get("PYTHONPATH")) if p)
    return dict(os.environ, PYTHONPATH=path)


def run_python(argv: list[str], root: Path, work: Path, who: str) -> tuple[float, float]:
    """Wall and CPU time (s) of one ``python ARGV`` run in ``work`` on the tree ``root``; a failed
    run ends the benchmark (``who``: the benchmark's name, in the message)."""
    env = tree_env(root)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, *argv], cwd=work, env=env, capture_output=True, text=True, check=False
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{who}: python {' '.join(argv)} failed ({proc.returncode}): {proc.stderr[-500:]}")
    return wall, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime


def alternate(once, roots: list[Path], repeats: int) -> dict[Path, list]:
    """``once(root)`` for each tree: one warm-up each, then ``repeats`` rounds of one run of each
    tree in turn; the runs' results per tree (the warm-ups left out)."""
    for root in roots:
        once(root)  # warm-up
    runs: dict[Path, list] = {root: [] for root in roots}
    for _ in range(repeats):
        for root in roots:
            runs[root].append(once(root))
    return runs


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} CPUs, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}"
    )


def commit(root: Path) -> str:
    proc = subprocess.run(
        ["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
    )
    return proc.stdout.strip() or "not a git checkout"


def load() -> str:
    """The load average (1, 5, 15 min)."""
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def header(roots: list[Path], load_before: str, repeats: int) -> str:
    """The lines above a table: the machine, each tree's commit, the date and the load."""
    lines = [f"Machine: {machine()}."]
    lines += [f"Tree {n + 1}: {root} at {commit(root)}." for n, root in enumerate(roots)]
    lines.append(
        f"Date: {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC; load average "
        f"(1, 5, 15 min) before {load_before}, after {load()}; median of {repeats} runs each.\n"
    )
    return "\n".join(lines)


def no_options(doc: str, argv: list[str] | None = None) -> None:
    """The command line of a benchmark that takes no options: ``--help`` prints ``doc`` and exits,
    anything else is refused (argparse's one-line error, exit status 2), before any work."""
    first, _, rest = doc.partition("\n")
    parser = argparse.ArgumentParser(
        description=first, epilog=rest.strip() or None, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.parse_args(argv)
