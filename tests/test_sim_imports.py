"""What ``hil sim`` imports, and where: the command's own process imports neither scipy.signal (the
metrics import it when they first filter or find peaks) nor matplotlib nor python-can before its
first run; the figures' copy, forked before the cars run, imports matplotlib while they run and
never python-can; the periodograms take the peaks the runs' metrics found, the same figure."""

from __future__ import annotations

import ast
import subprocess
import sys

import pytest

from hil.analysis import figures
from hil.analysis.metrics import run_metrics
from hil.sim.runs import PASSIVE, controller_for, simulate
from plant.scenario import load_scenario
from plant.vehicle import DEFAULT_SUBSTEPS

HEAVY = ("scipy.signal", "scipy.stats", "matplotlib", "can")


def _imported(code: str) -> list[str]:
    code += f"\nprint(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    argv = [sys.executable, "-c", "import sys\n" + code]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return ast.literal_eval(proc.stdout.strip().splitlines()[-1])


def test_the_sim_command_imports_no_heavy_module_before_its_first_run():
    assert _imported("import hil.cli.sim, hil.signals") == []


def test_the_figures_import_matplotlib_and_not_python_can():
    """python-can comes with hil.faults, which the figures import where they shade fault windows
    (tests/test_figures.py: a kill's window still ends where it should)."""
    assert _imported("import hil.analysis.figures") == ["matplotlib"]


@pytest.fixture(scope="module")
def roll_runs():
    """The two cars of ``hil sim --scenario roll``, built as it builds them (hil.sim.runs)."""
    sc = load_scenario("roll")
    return tuple(
        simulate(sc, controller_for(name, "paper"), model="paper", n_substeps=DEFAULT_SUBSTEPS)
        for name in (PASSIVE, "reference")
    )


def test_the_periodograms_on_the_metrics_peaks_are_the_same_png(roll_runs, tmp_path):
    passive, semi = roll_runs
    (tmp_path / "found").mkdir()
    (tmp_path / "given").mkdir()
    found = figures.periodograms(passive, semi, tmp_path / "found", "a command")
    peaks = (run_metrics(passive)["peak_hz"], run_metrics(semi)["peak_hz"])
    assert any(f is not None for f in peaks[1].values())  # dots to draw
    given = figures.periodograms(passive, semi, tmp_path / "given", "a command", peaks_hz=peaks)
    assert found.read_bytes() == given.read_bytes()
    moved = ({m: (f + 1.0 if f else f) for m, f in peaks[0].items()}, peaks[1])
    other = figures.periodograms(passive, semi, tmp_path / "given", "a command", peaks_hz=moved)
    assert other.read_bytes() != found.read_bytes()  # the peaks given are the ones drawn
