"""The sweep file's parser on any input: a sweep or one line of :class:`SweepError`, nothing else."""

from __future__ import annotations

import math
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil.errors import CliError
from hil.sweep.spec import AXIS_ORDER, CONTROLLER_NAMES, GAINS, Sweep, SweepError, load_sweep, sweep_from_dict

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "docs" / "examples").glob("sweep*.toml"))
FUZZ = settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

_scalars = st.one_of(
    st.booleans(),
    st.integers(-3, 40),
    st.sampled_from([0, -1, 2**63 - 1, 2**63, 10**6, 100_001]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e308, -1e308, 5e-324, 0.001, 20.0, 1185.0]),
    st.text(max_size=8),
    st.sampled_from(
        [*CONTROLLER_NAMES, "paper", "vehicle", "iso8608", "roll", "pitch", "B", "Z", "fast", "\0", "a" * 300]
    ),
    st.sampled_from(["uniform", "normal", "choice", "grid", "monte_carlo", "../x.toml", "/"]),
)
_keys = st.one_of(
    st.sampled_from([*AXIS_ORDER, "dist", "low", "high", "mean", "std", "values", "x"]),
    st.sampled_from([g for table in GAINS.values() for g in table]),
)
_values = st.recursive(
    _scalars,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(_keys, inner, max_size=4),
    max_leaves=12,
)
_documents = st.fixed_dictionaries(
    {},
    optional={
        "name": st.one_of(st.sampled_from(["s", "a.b-c_1", "", "x" * 65]), _scalars),
        "description": _scalars,
        "mode": st.sampled_from(["grid", "monte_carlo", "other"]) | _scalars,
        "samples": _scalars,
        "seed": _scalars,
        "n_substeps": _scalars,
        "parameters": st.dictionaries(_keys, _values, max_size=8) | _scalars,
        "gains": st.dictionaries(st.sampled_from([*CONTROLLER_NAMES, "x"]), _values, max_size=3) | _scalars,
        "other": _scalars,
    },
)


def _one_line_or_sweep(call) -> None:
    try:
        result = call()
    except SweepError as exc:
        assert isinstance(exc, CliError)
        text = str(exc)
        assert text and "\n" not in text and len(text) < 2000, text
        return
    assert isinstance(result, Sweep)
    for case in result.cases:
        for value in case.params.values():
            assert not isinstance(value, float) or math.isfinite(value), case.params


@FUZZ
@given(data=_documents)
def test_any_parsed_definition_is_a_sweep_or_one_line(tmp_path_factory, data):
    base = tmp_path_factory.getbasetemp()
    _one_line_or_sweep(lambda: sweep_from_dict(data, base=base))


@FUZZ
@given(
    example=st.sampled_from(EXAMPLES),
    cut=st.integers(0, 4000),
    insert=st.text(alphabet='[]{}="., \n#\\abc0123456789-+eE', max_size=12),
)
def test_any_edit_of_an_example_file_is_a_sweep_or_one_line(tmp_path_factory, example, cut, insert):
    text = example.read_text()
    cut = min(cut, len(text))
    path = tmp_path_factory.mktemp("fuzz") / "s.toml"
    path.write_text(text[:cut] + insert + text[cut:])
    _one_line_or_sweep(lambda: load_sweep(path))


def test_a_file_nested_thousands_deep_is_one_line(tmp_path):
    for text in (
        "name = 's'\nx = " + "[" * 5000 + "]" * 5000 + "\n",
        "name = 's'\nx = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n",
    ):
        path = tmp_path / "deep.toml"
        path.write_text(text)
        _one_line_or_sweep(lambda path=path: load_sweep(path))


def _row(**parameters) -> dict:
    return {
        "name": "s",
        "parameters": {
            "controller": "passive",
            "road": "roll",
            "speed_kmh": 20.0,
            "duration_s": 1.0,
            **parameters,
        },
    }


def test_a_road_name_the_file_system_refuses_is_one_line_naming_the_field():
    for road in ("a" * 5000, "x\0y"):
        try:
            sweep_from_dict(_row(road=road))
        except SweepError as exc:
            assert str(exc).startswith("parameters.road: ")
        else:
            raise AssertionError("accepted")


def test_a_distribution_that_draws_a_non_finite_value_is_one_line():
    data = _row(ks_npm={"dist": "normal", "mean": 1e308, "std": 1e308})
    data.update(mode="monte_carlo", samples=50, seed=1)
    try:
        sweep_from_dict(data)
    except SweepError as exc:
        assert str(exc) == "parameters.ks_npm: the distribution drew inf, not a finite number"
    else:
        raise AssertionError("accepted")


def test_the_command_line_sets_a_monte_carlo_size_and_every_top_level_setting():
    from hil.sweep.spec import parse_override

    example = ROOT / "docs" / "examples" / "sweep_monte_carlo.toml"
    whole = load_sweep(example)
    overrides = dict(parse_override(p) for p in ("samples=8", "n_substeps=fast"))
    assert overrides == {"samples": 8, "n_substeps": "fast"}
    small = load_sweep(example, overrides)
    assert len(whole.cases) == 40 and len(small.cases) == 8
    # a sample does not depend on how many there are: the first 8 rows, now adaptive
    masses = [c.params["body_mass_kg"] for c in small.cases]
    assert masses == [c.params["body_mass_kg"] for c in whole.cases[:8]]
    assert {(c.params["n_substeps"], c.params["adaptive_substeps"]) for c in small.cases} == {(None, True)}
    other_seed = load_sweep(example, dict([parse_override("seed=2")]))
    assert other_seed.cases[0].params["body_mass_kg"] != whole.cases[0].params["body_mass_kg"]
    for text, message in (
        ("samples=8,9", "--param samples: a setting of the sweep takes one value"),
        ("samples=x", "--param samples: 'x' is not a number"),
        ("colour=red", "--param colour: unknown parameter"),
    ):
        try:
            parse_override(text)
        except SweepError as exc:
            assert str(exc).startswith(message), exc
        else:
            raise AssertionError(text)
    try:  # a grid has no sample size
        load_sweep(ROOT / "docs" / "examples" / "sweep_skyhook_gains.toml", {"samples": 8})
    except SweepError as exc:
        assert str(exc).endswith('samples: only for mode = "monte_carlo"'), exc
    else:
        raise AssertionError("accepted")
