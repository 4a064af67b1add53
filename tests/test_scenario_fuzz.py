"""Scenario files fuzzed: mutated valid files and random TOML load cleanly or raise ScenarioError."""

from __future__ import annotations

import sys
from importlib import resources

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from plant.scenario import BUILTIN_SCENARIOS, ScenarioError, load_scenario

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SETTINGS = settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
VALID = [resources.files("plant.scenarios").joinpath(f"{n}.toml").read_text() for n in BUILTIN_SCENARIOS]


def _load(tmp_path, text: str) -> None:
    path = tmp_path / "fuzz.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        load_scenario(path)
    except ScenarioError:
        pass  # a clean refusal; any other exception fails the test


@st.composite
def mutated(draw) -> str:
    text = draw(st.sampled_from(VALID))
    for _ in range(draw(st.integers(1, 4))):
        pos = draw(st.integers(0, len(text)))
        edit = draw(st.sampled_from(("delete", "insert", "replace")))
        piece = draw(st.sampled_from(["[", "]", "{", "}", "=", '"', "\n", "0", "-1", "1e308", "nan", "inf"]))
        if edit == "delete":
            text = text[:pos] + text[pos + draw(st.integers(1, 20)) :]
        elif edit == "insert":
            text = text[:pos] + piece + text[pos:]
        else:
            text = text[:pos] + piece + text[pos + 1 :]
    return text


@pytest.mark.filterwarnings("ignore")
@SETTINGS
@given(text=mutated())
def test_a_mutated_valid_scenario_loads_or_is_a_scenario_error(tmp_path, text):
    _load(tmp_path, text)


TEXT = st.characters(blacklist_categories=("Cs",))  # TOML text is Unicode scalar values
SCALARS = (
    st.booleans()
    | st.integers(-(2**63), 2**63 - 1)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(TEXT, max_size=12)
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(st.text(TEXT, min_size=1, max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)
FIELDS = st.sampled_from(
    ["name", "description", "model", "duration_s", "speed_kmh", "speed_mps", "bump", "road", "fault"]
)
BUMP = st.dictionaries(
    st.sampled_from(["track", "front_axle_arrival_s", "start_m", "length_m", "height_m", "kind", "x"]),
    VALUES,
    max_size=6,
)


def _toml(value) -> str:
    """A TOML document of a dict (tomllib has no writer: inline tables and arrays only)."""

    def one(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return (
                "nan"
                if v != v
                else ("inf" if v == float("inf") else "-inf" if v == -float("inf") else repr(v))
            )
        if isinstance(v, int):
            return str(v)
        if isinstance(v, str):
            return (
                '"'
                + "".join(c if c.isprintable() and c not in '"\\' else f"\\U{ord(c):08x}" for c in v)
                + '"'
            )
        if isinstance(v, list):
            return "[" + ", ".join(one(x) for x in v) + "]"
        return "{" + ", ".join(f"{one(k)} = {one(x)}" for k, x in v.items()) + "}"

    return "".join(f"{one(k)} = {one(v)}\n" for k, v in value.items())


@pytest.mark.filterwarnings("ignore")
@SETTINGS
@given(
    data=st.fixed_dictionaries(
        {"name": st.just("fuzz") | SCALARS, "duration_s": st.just(1.0) | SCALARS},
        optional={
            "speed_kmh": st.just(20.0) | SCALARS,
            "speed_mps": SCALARS,
            "bump": st.lists(BUMP, max_size=3) | VALUES,
            "road": st.dictionaries(
                st.sampled_from(["kind", "left", "right", "class", "seed", "track"]), VALUES
            )
            | VALUES,
            "fault": VALUES,
        },
    ),
    extra=st.dictionaries(FIELDS | st.text(TEXT, min_size=1, max_size=6), VALUES, max_size=2),
)
def test_random_toml_structures_load_or_are_a_scenario_error(tmp_path, data, extra):
    text = _toml({**extra, **data})
    tomllib.loads(text)  # the generator writes TOML; a failure here is the test's own
    _load(tmp_path, text)
