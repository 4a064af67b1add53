"""The plant kernel against its C reference (``bench/plant_reference.c``, the passive ``paper``
car's equations written again in C): the traces are equal bit for bit, so the reference the
benchmark times the kernel against computes what the kernel computes, and the kernel's RK4
period (its stage loop around the inlined right-hand side) is the classical one the C file
spells out, stage by stage."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from hil.sim.compiled import make_plant
from plant.scenario import load_scenario

BENCH = Path(__file__).resolve().parent.parent / "bench" / "bench_plant_kernel.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_plant_kernel", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def reference(bench, tmp_path_factory):
    """The C reference, built with zig as the benchmark builds it."""
    return bench.build(tmp_path_factory.mktemp("plant_reference"))


@pytest.mark.parametrize("n_substeps", [1, 2, 3, 8])
@pytest.mark.parametrize("scenario", ["roll", "pitch", "combined"])
def test_the_kernel_is_its_c_reference_bit_for_bit(bench, reference, scenario, n_substeps):
    def plant():
        return make_plant(load_scenario(scenario), False, model="paper", n_substeps=n_substeps)

    ticks = load_scenario(scenario).n_ticks
    kernel = plant().run_open_loop(ticks)
    c = bench.run_reference(reference, plant(), ticks)
    assert kernel.shape == c.shape == (ticks, kernel.shape[1])
    assert np.isfinite(kernel).all() and np.abs(kernel[:, 1:7]).max() > 1e-3  # the car moved
    np.testing.assert_array_equal(kernel, c)
