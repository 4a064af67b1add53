"""Road scenarios as data: TOML files that a user can copy and edit, and the three built-in paper tests.

File format (every field is checked; unknown fields are errors)::

    name = "roll"                     # required: 1-64 of A-Z a-z 0-9 _ - . (a directory name)
    description = "..."               # optional, text
    model = "paper"                   # optional: the plant model, paper (default) or vehicle
    sensing = "production"            # optional: ideal | production (default: the model's,
                                      # paper ideal, vehicle production; plant.sensing)
    sensor_seed = 0                   # optional: seed of the production sensors, 0 .. 2^63 - 1 (0)
    duration_s = 5.0                  # required, 0.001 .. 600 s, a whole number of 1 ms ticks
    speed_kmh = 20.0                  # exactly one of speed_kmh / speed_mps, 0.1 .. 70 m/s
                                      # (optional with a [manoeuvre], see below)

    [[bump]]                          # zero to 1000 rectangular bumps
    track = "left"                    # left | right | both
    front_axle_arrival_s = 0.5        # exactly one of front_axle_arrival_s / start_m, within the run
    length_m = 0.40                   # 0.01 m .. the road the run covers, along the direction of travel
    height_m = 0.075                  # |height| <= 0.3 m (negative = pothole)

    [[fault]]                         # zero or more faults for `hil run` (docs/faults.md)
    kind = "drop"
    message = "ECU_DAMPER_CMD"
    start_tick = 2000
    end_tick = 2050

    [[diag]]                          # zero or more diagnostic steps for `hil run`
    at_s = 1.0                        # (docs/diagnostics.md, "Scripted steps"; hil/diag/steps.py)
    request = "22 01 01"
    expect = "62 01 01"

    [road.left]                       # optional explicit profile for a track that has no bump
    distance_m = [0.0, 10.0, 10.0]    # non-decreasing; repeat a distance for a step
    height_m   = [0.0, 0.0, 0.02]

or, instead of ``[[bump]]`` and ``[road.left]`` / ``[road.right]``, one road of a kind
(docs/model.md, "Roads")::

    [road]
    kind = "iso8608"                  # ISO 8608 random road on both tracks (plant.iso8608)
    class = "C"                       # A .. H
    seed = 1                          # 0 .. 2^63 - 1: the same seed, the same road
    band_cycles_per_m = [0.011, 2.83] # optional, within 0.011 .. 2.83 cycles/m
    coherence = "isotropic"           # optional: isotropic | independent | identical

    [road]
    kind = "hump"                     # (1 - cos) speed hump; also "pothole", "step"
    track = "both"                    # left | right | both (the other track is flat)
    front_axle_arrival_s = 0.5        # exactly one of front_axle_arrival_s / start_m
    length_m = 3.7                    # hump, pothole: 0.01 m .. L
    height_m = 0.08                   # hump, step: |height| <= 0.3 m
    # pothole: depth_m = 0.05 (0 < depth <= 0.3 m), shape = "cosine" | "rectangular"

    [road]
    kind = "sine_sweep"               # a sine in time at the run's speed, its frequency swept
    track = "both"
    amplitude_m = 0.01                # 0 < amplitude <= 0.3 m
    start_hz = 0.5                    # 0.1 .. 50 Hz, both ends
    end_hz = 20.0
    law = "log"                       # optional: linear (default) | log
    front_axle_arrival_s = 0.0        # optional (default 0), or start_m
    sweep_s = 30.0                    # optional: default to the end of the run

or a manoeuvre of the driver (:mod:`plant.manoeuvre`; ``docs/model.md``, "Manoeuvres"),
combinable with any road but a ``sine_sweep``::

    [manoeuvre]
    kind = "double_lane_change"       # ISO 3888-2; or step_steer | brake | accelerate
    speed_kmh = 65.0                  # optional (or speed_mps): the initial speed, else the kind's
    entry_m = 30.0                    # double_lane_change: the course's entry (>= 10 m)
    vehicle_width_m = 1.70            # double_lane_change: sets the lanes, 1.4 .. 2.55 m
    # step_steer: lateral_accel_mps2 = 4.0, steer_rate_dps = 400.0 (200 .. 500),
    #             start_s = 1.0, direction = "left" | "right"
    # brake:      deceleration_mps2 = 7.2 (<= mu g), start_s = 1.0, pressure_rise_s = 0.25
    # accelerate: throttle = 1.0 (0 .. 1], start_s = 1.0, pedal_rise_s = 0.2

With a ``[manoeuvre]`` the top-level ``speed_kmh`` / ``speed_mps`` is optional and, if given,
must equal the manoeuvre's initial speed; the road must cover the driver's distance, and a
``front_axle_arrival_s`` is the driver's distance at that time.

The front axle is at road distance 0 at t = 0 (see :mod:`plant.road`). Every value has
a physical limit (the constants below and in :mod:`plant.road`; ``docs/model.md``,
"Limits"); a value outside it is a :class:`ScenarioError` naming the field, the value
and the limit.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from plant import iso8608, manoeuvre
from plant.driver import DriverInputs
from plant.models import DEFAULT_MODEL, MODELS, ModelConfig
from plant.road import (
    BUMP_COUNT_MAX,
    BUMP_LENGTH_MIN_M,
    POTHOLE_SHAPES,
    PROFILE_MARGIN_M,
    PROFILE_POINTS_MAX,
    ROAD_HEIGHT_MAX_M,
    SWEEP_LAWS,
    Profile,
    Road,
    cosine_hump,
    pothole,
    rectangular_bumps,
    sine_sweep,
    step,
    sweep_points,
)
from plant.sensing import DEFAULT_SENSOR_SEED, SensingError, check_sensing, check_sensor_seed
from plant.vehicle import CONTROL_PERIOD_S, N_OUTPUTS

BUILTIN_SCENARIOS = ("roll", "pitch", "combined")
#: The built-in manoeuvre scenarios (``model = "vehicle"``), loadable by name like the paper's
#: tests but not among the scenarios ``hil run`` and ``hil sim`` run by default.
MANOEUVRE_SCENARIOS = ("lane_change", "step_steer", "brake", "accelerate")
KMH_TO_MPS = 1.0 / 3.6

# --- limits (docs/model.md, "Limits") ------------------------------------------------------
#: Longest scenario name: it is a directory and a file-name stem under ``--out``; 64 characters
#: keep every path well inside file-system limits and the report's tables readable.
NAME_MAX_CHARS = 64
#: A name is letters, digits, ``_``, ``-`` and ``.``, starting with a letter, digit or ``_``
#: (not ``.``: hidden files, ``..``; not ``-``: read as an option by command-line tools).
NAME_PATTERN = re.compile(rf"[A-Za-z0-9_][A-Za-z0-9_.-]{{0,{NAME_MAX_CHARS - 1}}}")
#: Bytes of one float64 output.
FLOAT64_BYTES = 8
#: The truth trace holds every output of plant.vehicle.OUTPUT_COLUMNS as float64 per tick:
#: 54 columns, 432 bytes per tick, in memory for the whole run.
TRACE_BYTES_PER_TICK = N_OUTPUTS * FLOAT64_BYTES
#: Longest run (s): 600 000 ticks, 259 MB per truth trace; ``hil run`` holds up to four
#: (the plant node's, the HIL trace read back, the passive and the fault-free reference
#: runs), about 1 GB, and write it as CSV; a soak of 300 s has been run (docs/benchmarks.md).
DURATION_MAX_S = 600.0
#: Shortest run (s): one control period.
DURATION_MIN_S = CONTROL_PERIOD_S
#: Most ticks (1 ms control periods) in a run, the length of every per-tick array.
TICKS_MAX = round(DURATION_MAX_S / CONTROL_PERIOD_S)
#: A duration must be a whole number of ticks to within this fraction of a tick, so that
#: ``round(duration_s / 1 ms)`` (what the plant runs) is the duration asked for.
DURATION_TICK_TOLERANCE = 1e-6
#: Highest speed (m/s), about 250 km/h, a fast road car's top speed: the ride model has no
#: aerodynamic load and no speed-dependent tyre, and beyond it nothing in it is meant to hold.
SPEED_MAX_MPS = 70.0
#: Lowest speed (m/s), 0.36 km/h: slower, a bump test is quasi-static (and towards 1e-5 m/s the
#: 1 nm road-edge read-ahead, plant.vehicle.EDGE_TOLERANCE_M, would span a 0.125 ms sub-step).
SPEED_MIN_MPS = 0.1
#: Longest road a run can cover (m): the front axle at the top speed for the longest run.
ROAD_LENGTH_MAX_M = SPEED_MAX_MPS * DURATION_MAX_S

#: A value exactly at a limit passes in spite of the rounding of unit conversions
#: (252 km/h is 70 m/s) and of speed x duration; relative.
LIMIT_REL_TOLERANCE = 1e-9
#: Longest text of a refused value quoted in an error message (characters).
SHOWN_CHARS_MAX = 80

#: Largest ``seed`` of an ``iso8608`` road: TOML integers are signed 64-bit.
SEED_MAX = 2**63 - 1
#: Lowest frequency of a sine sweep (Hz): a tenth of the body modes (about 1 Hz); slower the car
#: just follows the road, quasi-statically.
SWEEP_FREQ_MIN_HZ = 0.1
#: Highest frequency of a sine sweep (Hz): over three times the wheel hop (about 10-15 Hz), and
#: still 20 samples per cycle at the 1 ms control period.
SWEEP_FREQ_MAX_HZ = 50.0
ROAD_KINDS = ("iso8608", "hump", "pothole", "step", "sine_sweep")
_POSITION_FIELDS = ("front_axle_arrival_s", "start_m")
_ROAD_KIND_FIELDS = {
    "iso8608": {"kind", "class", "seed", "band_cycles_per_m", "coherence"},
    "hump": {"kind", "track", *_POSITION_FIELDS, "length_m", "height_m"},
    "pothole": {"kind", "track", *_POSITION_FIELDS, "length_m", "depth_m", "shape"},
    "step": {"kind", "track", *_POSITION_FIELDS, "height_m"},
    "sine_sweep": {"kind", "track", *_POSITION_FIELDS, "amplitude_m", "start_hz", "end_hz", "law", "sweep_s"},
}
_ROAD_KIND_REQUIRED = {
    "iso8608": ("class", "seed"),
    "hump": ("track", "length_m", "height_m"),
    "pothole": ("track", "length_m", "depth_m"),
    "step": ("track", "height_m"),
    "sine_sweep": ("track", "amplitude_m", "start_hz", "end_hz"),
}

_TOP_FIELDS = {
    "name",
    "description",
    "model",
    "sensing",
    "sensor_seed",
    "duration_s",
    "speed_kmh",
    "speed_mps",
    "bump",
    "road",
    "fault",
    "diag",
    "manoeuvre",
}
_BUMP_FIELDS = {"track", "front_axle_arrival_s", "start_m", "length_m", "height_m"}
_PROFILE_FIELDS = {"distance_m", "height_m"}

_SPEED_MAX_REASON = "about 250 km/h; the ride model has no aerodynamic load and no speed-dependent tyre"
_SPEED_MIN_REASON = "slower, a bump test is quasi-static, no longer a ride test"
_HEIGHT_REASON = "suspension travel and the point-contact tyre model end there"
_ROAD_REASON = "the road the run covers, speed x duration or a manoeuvre's distance"


class ScenarioError(ValueError):
    """A scenario file is missing, unreadable or invalid; the message names the field."""


def _shown(value) -> str:
    """``repr(value)``, one line, shortened to :data:`SHOWN_CHARS_MAX` characters."""
    text = repr(value)
    return text if len(text) <= SHOWN_CHARS_MAX else text[:SHOWN_CHARS_MAX] + "..."


def _num(value: float) -> str:
    return f"{value:.10g}"


def _above(value: float, limit: float) -> bool:
    return value > limit + LIMIT_REL_TOLERANCE * abs(limit)


def _below(value: float, limit: float) -> bool:
    return value < limit - LIMIT_REL_TOLERANCE * abs(limit)


def _check_min(value: float, low: float, field: str, unit: str, why: str) -> None:
    """``value >= low`` (to :data:`LIMIT_REL_TOLERANCE`), else a one-line error."""
    if _below(value, low):
        raise ScenarioError(f"{field}: {_num(value)} {unit} is below the limit of {_num(low)} {unit} ({why})")


def _check_max(value: float, high: float, field: str, unit: str, why: str) -> None:
    """``value <= high`` (to :data:`LIMIT_REL_TOLERANCE`), else a one-line error."""
    if _above(value, high):
        raise ScenarioError(
            f"{field}: {_num(value)} {unit} is above the limit of {_num(high)} {unit} ({why})"
        )


def _check_range(value: float, low: float, high: float, field: str, unit: str, why_low: str, why_high: str):
    _check_min(value, low, field, unit, why_low)
    _check_max(value, high, field, unit, why_high)


def _check_before(value: float, end: float, field: str, unit: str, what: str) -> None:
    """``value < end`` exactly: a bump at or after the end of the run is never met."""
    if value >= end:
        raise ScenarioError(
            f"{field}: {_num(value)} {unit} is not before the end of {what}, {_num(end)} {unit} "
            "(no wheel would meet the bump)"
        )


def _check_height(value: float, field: str) -> None:
    _check_range(value, -ROAD_HEIGHT_MAX_M, ROAD_HEIGHT_MAX_M, field, "m", _HEIGHT_REASON, _HEIGHT_REASON)


def check_name(name) -> str:
    """``name`` if it is a safe directory and file-name stem (see :data:`NAME_PATTERN`)."""
    if not isinstance(name, str):
        raise ScenarioError(f"name: must be text, got {_shown(name)}")
    if NAME_PATTERN.fullmatch(name) is None or ".." in name:
        raise ScenarioError(
            f"name: {_shown(name)} is not allowed: it names a directory and files under --out, so use "
            f"1-{NAME_MAX_CHARS} letters, digits, '_', '-' or '.', starting with a letter, digit or '_', "
            "and no '..'"
        )
    return name


def check_model(model) -> str | ModelConfig:
    """``model`` if it names a plant model of :data:`plant.models.MODELS` (or is a ModelConfig)."""
    if isinstance(model, ModelConfig):
        return model
    if not isinstance(model, str) or model not in MODELS:
        raise ScenarioError(f"model: {_shown(model)} is not a plant model (allowed: {sorted(MODELS)})")
    return model


def check_duration(duration_s: float, field: str = "duration_s") -> int:
    """The number of 1 ms ticks of a run of ``duration_s``, if that is within the limits."""
    _check_range(
        duration_s,
        DURATION_MIN_S,
        DURATION_MAX_S,
        field,
        "s",
        "a run is at least one 1 ms control period",
        f"the plant holds its trace in memory, {TRACE_BYTES_PER_TICK} bytes per 1 ms tick",
    )
    ticks = duration_s / CONTROL_PERIOD_S
    if abs(ticks - round(ticks)) > DURATION_TICK_TOLERANCE:
        raise ScenarioError(
            f"{field}: {_num(duration_s)} s is not a whole number of 1 ms ticks ({_num(ticks)} ticks)"
        )
    return round(ticks)


def check_speed(speed: float, field: str = "speed_mps") -> None:
    """``speed`` (in the unit of ``field``: ``speed_kmh`` or ``speed_mps``) within the limits."""
    scale, unit = (KMH_TO_MPS, "km/h") if field == "speed_kmh" else (1.0, "m/s")
    low, high = SPEED_MIN_MPS / scale, SPEED_MAX_MPS / scale
    why_high = _SPEED_MAX_REASON if unit == "m/s" else f"{_num(SPEED_MAX_MPS)} m/s, {_SPEED_MAX_REASON}"
    _check_range(speed, low, high, field, unit, _SPEED_MIN_REASON, why_high)


@dataclass(frozen=True)
class Scenario:
    """A road, a speed and a run length.

    The name, the duration and the speed are checked against the limits here too, so that
    a scenario built in code names no path outside the output directory either.
    """

    name: str
    road: Road
    duration_s: float
    description: str = ""
    source: str = "<built-in>"
    faults: tuple = ()
    """The ``[[fault]]`` tables, as written (``hil run`` parses and checks them)."""
    model: str | ModelConfig = DEFAULT_MODEL
    """The plant model: a name of :data:`plant.models.MODELS` (``paper``, ``vehicle``) or,
    from code, a :class:`~plant.models.ModelConfig`."""
    sensing: str | None = None
    """``ideal`` or ``production`` (:mod:`plant.sensing`); None: the model's default."""
    sensor_seed: int = DEFAULT_SENSOR_SEED
    """The seed of the production sensors (:class:`plant.sensors.SensorSet`)."""
    driver: DriverInputs | None = None
    """The driver's inputs over the run (:class:`plant.driver.DriverInputs`); None: the road's
    constant speed straight ahead."""
    diag: tuple = ()
    """The ``[[diag]]`` tables, as written: ``hil run``'s scripted diagnostic steps (``hil/diag/steps.py``
    parses and checks them; the plant does not read them)."""

    def __post_init__(self):
        check_name(self.name)
        check_model(self.model)
        try:
            if self.sensing is not None:
                check_sensing(self.sensing)
            check_sensor_seed(self.sensor_seed)
        except SensingError as exc:
            raise ScenarioError(str(exc)) from None
        check_duration(self.duration_s)
        check_speed(self.road.speed_mps)
        if self.driver is not None:
            _check_driver(self.driver, self.n_ticks)

    @property
    def speed_mps(self) -> float:
        return self.road.speed_mps

    @property
    def n_ticks(self) -> int:
        """The run's 1 ms control periods, ``round(duration_s / CONTROL_PERIOD_S)``."""
        return round(self.duration_s / CONTROL_PERIOD_S)


def _finite(value, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{field}: must be a finite number, got {_shown(value)}")
    return float(value)


def _number(table: dict, key: str, where: str, *, positive: bool) -> float:
    value = _finite(table[key], f"{where}{key}")
    if positive and value <= 0:
        raise ScenarioError(f"{where}{key}: must be > 0, got {table[key]!r}")
    return value


def _check_fields(table, allowed: set, where: str) -> None:
    if not isinstance(table, dict):
        raise ScenarioError(f"{where.rstrip('.')}: must be a table")
    unknown = sorted(set(table) - allowed)
    if unknown:
        key = unknown[0]
        if not key.isprintable() or len(key) > SHOWN_CHARS_MAX:
            key = _shown(key)
        raise ScenarioError(f"{where}{key}: unknown field (allowed: {sorted(allowed)})")


def _one_of(table: dict, keys: tuple[str, str], where: str) -> str:
    present = [k for k in keys if k in table]
    if len(present) != 1:
        raise ScenarioError(f"{where}{keys[0]}: give exactly one of {keys[0]} or {keys[1]}")
    return present[0]


def _bump(
    bump, where: str, speed_mps: float, duration_s: float, road_m: float, driver=None
) -> tuple[str, tuple]:
    """``(track, (start_m, length_m, height_m))`` of one ``[[bump]]`` table, checked."""
    _check_fields(bump, _BUMP_FIELDS, where)
    for key in ("track", "length_m", "height_m"):
        if key not in bump:
            raise ScenarioError(f"{where}{key}: required field is missing")
    track = bump["track"]
    if track not in ("left", "right", "both"):
        raise ScenarioError(f"{where}track: must be left, right or both, got {_shown(track)}")
    pos_key = _one_of(bump, ("front_axle_arrival_s", "start_m"), where)
    pos = _number(bump, pos_key, where, positive=False)
    if pos_key == "front_axle_arrival_s":
        why = "the front axle is at the start of the road at t = 0"
        _check_min(pos, 0.0, f"{where}{pos_key}", "s", why)
        _check_before(pos, duration_s, f"{where}{pos_key}", "s", "the run")
        start_m = _distance_at(pos, speed_mps, driver)
    else:
        why = "the front axle is at distance 0 at t = 0"
        _check_min(pos, 0.0, f"{where}{pos_key}", "m", why)
        _check_before(pos, road_m, f"{where}{pos_key}", "m", _ROAD_REASON)
        start_m = pos
    length = _number(bump, "length_m", where, positive=True)
    _check_range(
        length,
        BUMP_LENGTH_MIN_M,
        road_m,
        f"{where}length_m",
        "m",
        "a shorter bump is an impulse a real tyre's contact patch bridges",
        f"{_ROAD_REASON}; a longer bump is a step: give it as a [road] profile",
    )
    height = _number(bump, "height_m", where, positive=False)
    _check_height(height, f"{where}height_m")
    return track, (start_m, length, height)


def _profile(table, where: str, road_m: float) -> Profile:
    """One ``[road.left]`` / ``[road.right]`` table as a :class:`Profile`, checked."""
    _check_fields(table, _PROFILE_FIELDS, where)
    for key in sorted(_PROFILE_FIELDS):
        if key not in table:
            raise ScenarioError(f"{where}{key}: required field is missing")
        values = table[key]
        if not isinstance(values, list) or not 1 <= len(values) <= PROFILE_POINTS_MAX:
            size = len(values) if isinstance(values, list) else _shown(values)
            raise ScenarioError(
                f"{where}{key}: must be an array of 1 to {PROFILE_POINTS_MAX} numbers, got {size}"
            )
    distance, height = table["distance_m"], table["height_m"]
    if len(distance) != len(height):
        raise ScenarioError(
            f"{where}height_m: needs one value per distance_m, got {len(height)} for {len(distance)}"
        )
    low, high = -PROFILE_MARGIN_M, road_m + PROFILE_MARGIN_M
    why = f"{_ROAD_REASON} = {_num(road_m)} m, and {_num(PROFILE_MARGIN_M)} m either side"
    for n, (s_m, z_m) in enumerate(zip(distance, height, strict=True)):
        s_field, z_field = f"{where}distance_m[{n}]", f"{where}height_m[{n}]"
        _check_range(_finite(s_m, s_field), low, high, s_field, "m", why, why)
        _check_height(_finite(z_m, z_field), z_field)
    try:
        return Profile(distance, height)
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f"{where}distance_m: {exc}") from None


def _position_m(
    table: dict, where: str, speed_mps: float, duration_s: float, road_m: float, driver=None
) -> float:
    """Start (m) of a road event from ``front_axle_arrival_s`` or ``start_m`` (0 if neither, for a sweep)."""
    if not any(k in table for k in _POSITION_FIELDS):
        return 0.0
    key = _one_of(table, _POSITION_FIELDS, where)
    pos = _number(table, key, where, positive=False)
    if key == "front_axle_arrival_s":
        _check_min(pos, 0.0, f"{where}{key}", "s", "the front axle is at the start of the road at t = 0")
        _check_before(pos, duration_s, f"{where}{key}", "s", "the run")
        return _distance_at(pos, speed_mps, driver)
    _check_min(pos, 0.0, f"{where}{key}", "m", "the front axle is at distance 0 at t = 0")
    _check_before(pos, road_m, f"{where}{key}", "m", _ROAD_REASON)
    return pos


def _choice(table: dict, key: str, allowed: tuple, where: str, default=None) -> str:
    value = table.get(key, default)
    if value not in allowed:
        raise ScenarioError(f"{where}{key}: must be one of {list(allowed)}, got {_shown(value)}")
    return value


def _event_length(table: dict, where: str, road_m: float) -> float:
    length = _number(table, "length_m", where, positive=True)
    _check_range(
        length,
        BUMP_LENGTH_MIN_M,
        road_m,
        f"{where}length_m",
        "m",
        "a shorter event is an impulse a real tyre's contact patch bridges",
        f'{_ROAD_REASON}; a longer one is a step: give it as kind = "step"',
    )
    return length


def _iso8608_road(table: dict, where: str, road_m: float) -> tuple[Profile, Profile]:
    road_class = _choice(table, "class", iso8608.ROAD_CLASSES, where)
    seed = table["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
        raise ScenarioError(f"{where}seed: must be a whole number 0 .. 2^63 - 1, got {_shown(seed)}")
    band = table.get("band_cycles_per_m", list(iso8608.BAND_DEFAULT_CYCLES_PER_M))
    if not isinstance(band, list) or len(band) != 2:
        raise ScenarioError(f"{where}band_cycles_per_m: must be [low, high] in cycles/m, got {_shown(band)}")
    low = _finite(band[0], f"{where}band_cycles_per_m[0]")
    high = _finite(band[1], f"{where}band_cycles_per_m[1]")
    why_low = "longer wavelengths are the road's grade, not roughness (ISO 8608 band)"
    why_high = "shorter wavelengths are enveloped by the tyre's contact patch (ISO 8608 band)"
    _check_min(low, iso8608.BAND_LOW_MIN_CYCLES_PER_M, f"{where}band_cycles_per_m[0]", "cycles/m", why_low)
    _check_max(high, iso8608.BAND_HIGH_MAX_CYCLES_PER_M, f"{where}band_cycles_per_m[1]", "cycles/m", why_high)
    if not low < high:
        raise ScenarioError(f"{where}band_cycles_per_m: low {_num(low)} must be below high {_num(high)}")
    model = _choice(table, "coherence", iso8608.COHERENCE_MODELS, where, "isotropic")
    left, right = iso8608.iso8608_tracks(
        road_class, seed, -PROFILE_MARGIN_M, road_m + PROFILE_MARGIN_M, (low, high), model
    )
    left, right = iso8608.fade_in(left), iso8608.fade_in(right)
    peak = max(np.max(np.abs(left.height_m)), np.max(np.abs(right.height_m)))
    if peak > ROAD_HEIGHT_MAX_M:
        raise ScenarioError(
            f"{where}class: class {road_class} with seed {seed} reaches {_num(peak)} m, above the limit of "
            f"{_num(ROAD_HEIGHT_MAX_M)} m ({_HEIGHT_REASON}); raise band_cycles_per_m[0] "
            "or take a smoother class"
        )
    return left, right


def _sweep_road(table: dict, where: str, start_m: float, speed_mps: float, duration_s: float) -> Profile:
    amplitude = _number(table, "amplitude_m", where, positive=True)
    _check_height(amplitude, f"{where}amplitude_m")
    freqs = []
    for key in ("start_hz", "end_hz"):
        f_hz = _number(table, key, where, positive=True)
        _check_range(
            f_hz,
            SWEEP_FREQ_MIN_HZ,
            SWEEP_FREQ_MAX_HZ,
            f"{where}{key}",
            "Hz",
            "slower the car follows the road quasi-statically",
            "over three times the wheel hop, 20 samples per cycle at 1 ms",
        )
        freqs.append(f_hz)
    law = _choice(table, "law", SWEEP_LAWS, where, "linear")
    start_s = start_m / speed_mps
    left_s = duration_s - start_s
    sweep_s = _number(table, "sweep_s", where, positive=True) if "sweep_s" in table else left_s
    _check_max(sweep_s, left_s, f"{where}sweep_s", "s", "the run after the sweep's start")
    points = sweep_points(freqs[0], freqs[1], sweep_s)
    if points > PROFILE_POINTS_MAX:
        raise ScenarioError(
            f"{where}sweep_s: {points} breakpoints is above the limit of {PROFILE_POINTS_MAX} "
            "(shorten the sweep or lower its top frequency)"
        )
    return sine_sweep(start_m, amplitude, freqs[0], freqs[1], sweep_s, speed_mps, law)


def _road_of_kind(
    table: dict, speed_mps: float, duration_s: float, road_m: float, driver=None
) -> tuple[Profile, Profile]:
    """Left and right profiles of a ``[road]`` table with a ``kind``, checked."""
    where = "road."
    kind = _choice(table, "kind", ROAD_KINDS, where)
    if kind == "sine_sweep" and driver is not None:
        raise ScenarioError(
            f"{where}kind: a sine_sweep is a sine in time at a constant speed; it cannot be combined with a "
            "[manoeuvre] (give the road as a profile)"
        )
    _check_fields(table, _ROAD_KIND_FIELDS[kind], where)
    for key in _ROAD_KIND_REQUIRED[kind]:
        if key not in table:
            raise ScenarioError(f"{where}{key}: required field is missing (kind = {kind!r})")
    if kind == "iso8608":
        return _iso8608_road(table, where, road_m)
    track = _choice(table, "track", ("left", "right", "both"), where)
    if kind != "sine_sweep" and not any(k in table for k in _POSITION_FIELDS):
        raise ScenarioError(
            f"{where}front_axle_arrival_s: give exactly one of front_axle_arrival_s or start_m"
        )
    start_m = _position_m(table, where, speed_mps, duration_s, road_m, driver)
    if kind == "hump":
        length = _event_length(table, where, road_m)
        height = _number(table, "height_m", where, positive=False)
        _check_height(height, f"{where}height_m")
        event = cosine_hump(start_m, length, height)
    elif kind == "pothole":
        length = _event_length(table, where, road_m)
        depth = _number(table, "depth_m", where, positive=True)
        _check_height(depth, f"{where}depth_m")
        event = pothole(start_m, length, depth, _choice(table, "shape", POTHOLE_SHAPES, where, "cosine"))
    elif kind == "step":
        height = _number(table, "height_m", where, positive=False)
        _check_height(height, f"{where}height_m")
        event = step(start_m, height)
    else:
        event = _sweep_road(table, where, start_m, speed_mps, duration_s)
    flat = Profile.flat()
    return (event if track in ("left", "both") else flat), (event if track in ("right", "both") else flat)


# --- manoeuvres (plant.manoeuvre) ------------------------------------------------------------
MANOEUVRE_KINDS = ("double_lane_change", "step_steer", "brake", "accelerate")
_MANOEUVRE_COMMON = {"kind", "speed_kmh", "speed_mps"}
_MANOEUVRE_FIELDS = {
    "double_lane_change": _MANOEUVRE_COMMON | {"entry_m", "vehicle_width_m"},
    "step_steer": _MANOEUVRE_COMMON | {"lateral_accel_mps2", "steer_rate_dps", "start_s", "direction"},
    "brake": _MANOEUVRE_COMMON | {"deceleration_mps2", "start_s", "pressure_rise_s"},
    "accelerate": _MANOEUVRE_COMMON | {"throttle", "start_s", "pedal_rise_s"},
}
#: Each kind's initial speed (km/h) when the table gives none.
MANOEUVRE_SPEED_KMH = {
    "double_lane_change": manoeuvre.DLC_SPEED_KMH,
    "step_steer": manoeuvre.STEP_STEER_SPEED_KMH,
    "brake": manoeuvre.BRAKE_SPEED_KMH,
    "accelerate": manoeuvre.ACCELERATE_SPEED_KMH,
}
#: Longest pedal ramp (s): a pedal pressed more slowly is a different manoeuvre (a gentle stop).
PEDAL_RISE_MAX_S = 2.0
#: Narrowest and widest car (m) of the lane change: ISO 3888-2 is for passenger cars and light
#: commercial vehicles up to 3.5 t; 1.4 m is a city car's width, 2.55 m the legal width limit in
#: the EU (Directive 96/53/EC).
VEHICLE_WIDTH_RANGE_M = (1.4, 2.55)
#: Shortest run-up (m) before the lane change: the planned line holds lane 1's centre until
#: 10 m before the course (plant.manoeuvre.plan_lane_change).
DLC_ENTRY_MIN_M = 10.0
#: Largest steady lateral acceleration of a step steer, a share of the friction limit ``mu g``:
#: the single-track model is linear up to its axles' friction limit.
STEP_STEER_AY_SHARE_MAX = 0.8


def _check_driver(driver, n_ticks: int) -> None:
    """A scenario's driver covers its ticks at the control period."""
    if not isinstance(driver, DriverInputs):
        raise ScenarioError(f"driver: must be a DriverInputs, got {type(driver).__name__}")
    if abs(driver.period_s - CONTROL_PERIOD_S) > 1e-12 or driver.n_ticks != n_ticks:
        raise ScenarioError(
            f"driver: {driver.n_ticks} ticks of {_num(driver.period_s)} s, the run has {n_ticks} of "
            f"{_num(CONTROL_PERIOD_S)} s"
        )


def _start_s(table: dict, where: str, duration_s: float) -> float:
    value = _number(table, "start_s", where, positive=False) if "start_s" in table else 1.0
    _check_min(value, 0.0, f"{where}start_s", "s", "the run starts at 0 s")
    if value >= duration_s:
        raise ScenarioError(
            f"{where}start_s: {_num(value)} s is not before the end of the run, {_num(duration_s)} s"
        )
    return value


def _rise_s(table: dict, key: str, where: str, default: float) -> float:
    value = _number(table, key, where, positive=False) if key in table else default
    _check_range(
        value, 0.0, PEDAL_RISE_MAX_S, f"{where}{key}", "s", "0 is a step", "slower is a gentler manoeuvre"
    )
    return value


def _manoeuvre(table, duration_s: float, n_ticks: int) -> tuple[DriverInputs, float, dict]:
    """``(driver, initial speed m/s, what the generator chose)`` of a ``[manoeuvre]`` table, checked."""
    where = "manoeuvre."
    if not isinstance(table, dict):
        raise ScenarioError("manoeuvre: must be a table ([manoeuvre])")
    kind = _choice(table, "kind", MANOEUVRE_KINDS, where)
    _check_fields(table, _MANOEUVRE_FIELDS[kind], where)
    present = [k for k in ("speed_kmh", "speed_mps") if k in table]
    if len(present) > 1:
        raise ScenarioError(f"{where}speed_kmh: give at most one of speed_kmh or speed_mps")
    if present:
        key = present[0]
        speed = _number(table, key, where, positive=True)
        _check_manoeuvre_speed(speed, key, where)
        speed_mps = speed * KMH_TO_MPS if key == "speed_kmh" else speed
    else:
        speed_mps = MANOEUVRE_SPEED_KMH[kind] * KMH_TO_MPS
    speed_kmh = speed_mps / KMH_TO_MPS
    p = manoeuvre.PARAMS
    friction_g = p.friction * manoeuvre.GRAVITY_MPS2
    if kind == "double_lane_change":
        entry = (
            _number(table, "entry_m", where, positive=False) if "entry_m" in table else manoeuvre.DLC_ENTRY_M
        )
        _check_min(entry, DLC_ENTRY_MIN_M, f"{where}entry_m", "m", "the car settles on lane 1's line first")
        width = (
            _number(table, "vehicle_width_m", where, positive=True) if "vehicle_width_m" in table else None
        )
        if width is not None:
            _check_range(
                width,
                *VEHICLE_WIDTH_RANGE_M,
                f"{where}vehicle_width_m",
                "m",
                "narrower than a city car",
                "wider than the EU's 2.55 m limit",
            )
            p = manoeuvre.SingleTrackParams(vehicle_width_m=width)
        course_end = entry + sum(manoeuvre.ISO3888_2_SECTIONS_M) + p.cg_to_rear_m + p.rear_overhang_m
        if speed_mps * duration_s < course_end:
            raise ScenarioError(
                f"duration_s: {_num(duration_s)} s at {_num(speed_kmh)} km/h does not reach the course's end "
                f"({_num(course_end)} m from the start, the car's rear past its last cone)"
            )
        run = manoeuvre.double_lane_change(n_ticks, speed_kmh=speed_kmh, entry_m=entry, params=p)
        if run.driver.distance_m[-1] < course_end:
            raise ScenarioError(
                f"duration_s: the car covers {_num(run.driver.distance_m[-1])} m, short of the course's end "
                f"({_num(course_end)} m); lengthen the run"
            )
        clearance = run.info["cone_clearance_m"]
        if clearance < 0.0:
            raise ScenarioError(
                f"{where}speed_kmh: at {_num(speed_kmh)} km/h the driver touches a cone "
                f"({_num(round(clearance, 3))} m inside a cone line); lower the entry speed (the default "
                f"car passes at {_num(manoeuvre.DLC_SPEED_KMH)} km/h)"
            )
    elif kind == "step_steer":
        ay_max = STEP_STEER_AY_SHARE_MAX * friction_g
        ay = (
            _number(table, "lateral_accel_mps2", where, positive=True)
            if "lateral_accel_mps2" in table
            else (manoeuvre.STEP_STEER_AY_MPS2)
        )
        _check_max(
            ay,
            ay_max,
            f"{where}lateral_accel_mps2",
            "m/s^2",
            f"{STEP_STEER_AY_SHARE_MAX:g} mu g, the linear single-track model's range",
        )
        rate = (
            _number(table, "steer_rate_dps", where, positive=True)
            if "steer_rate_dps" in table
            else (manoeuvre.STEP_STEER_RATE_DPS)
        )
        low, high = manoeuvre.STEP_STEER_RATE_RANGE_DPS
        _check_range(
            rate,
            low,
            high,
            f"{where}steer_rate_dps",
            "deg/s",
            "ISO 7401's step input: 200 to 500 deg/s",
            "ISO 7401's step input: 200 to 500 deg/s",
        )
        start = _start_s(table, where, duration_s)
        direction = _choice(table, "direction", ("left", "right"), where, "left")
        run = manoeuvre.step_steer(
            n_ticks,
            speed_kmh=speed_kmh,
            lateral_accel_mps2=ay,
            steer_rate_dps=rate,
            start_s=start,
            direction=direction,
        )
    elif kind == "brake":
        decel = (
            _number(table, "deceleration_mps2", where, positive=True)
            if "deceleration_mps2" in table
            else (manoeuvre.BRAKE_FRICTION_SHARE * friction_g)
        )
        _check_max(decel, friction_g, f"{where}deceleration_mps2", "m/s^2", "mu g, the tyres' friction limit")
        start = _start_s(table, where, duration_s)
        rise = _rise_s(table, "pressure_rise_s", where, manoeuvre.BRAKE_RISE_S)
        run = manoeuvre.brake(
            n_ticks, speed_kmh=speed_kmh, deceleration_mps2=decel, start_s=start, pressure_rise_s=rise
        )
    else:
        throttle = _number(table, "throttle", where, positive=True) if "throttle" in table else 1.0
        _check_max(throttle, 1.0, f"{where}throttle", "", "the pedal's full travel")
        start = _start_s(table, where, duration_s)
        rise = _rise_s(table, "pedal_rise_s", where, manoeuvre.PEDAL_RISE_S)
        run = manoeuvre.accelerate(
            n_ticks, speed_kmh=speed_kmh, throttle=throttle, start_s=start, pedal_rise_s=rise
        )
        if run.driver.speed_mps[-1] > SPEED_MAX_MPS * (1 + LIMIT_REL_TOLERANCE):
            raise ScenarioError(
                f"duration_s: the car reaches {_num(run.driver.speed_mps[-1])} m/s, above the limit of "
                f"{_num(SPEED_MAX_MPS)} m/s ({_SPEED_MAX_REASON}); shorten the run"
            )
    return run.driver, speed_mps, dict(run.info, kind=kind)


def _check_manoeuvre_speed(speed: float, key: str, where: str) -> None:
    try:
        check_speed(speed, key)
    except ScenarioError as exc:
        raise ScenarioError(f"{where}{exc}") from None


def _distance_at(time_s: float, speed_mps: float, driver: DriverInputs | None) -> float:
    """Road distance (m) of the front axle at ``time_s``: ``speed x t``, or the driver's distance."""
    if driver is None:
        return time_s * speed_mps
    return float(np.interp(time_s, driver.t_s, driver.distance_m))


def scenario_from_dict(data: dict, source: str = "<dict>") -> Scenario:
    """Build and validate a :class:`Scenario` from parsed TOML."""
    _check_fields(data, _TOP_FIELDS, "")
    for key in ("name", "duration_s"):
        if key not in data:
            raise ScenarioError(f"{key}: required field is missing")
    name = check_name(data["name"])
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError(f"description: must be text, got {_shown(description)}")
    model = data.get("model", DEFAULT_MODEL)
    if not isinstance(model, str):  # a file names a model; a ModelConfig comes only from code
        raise ScenarioError(f"model: must be text, one of {sorted(MODELS)}, got {_shown(model)}")
    check_model(model)
    sensing = data.get("sensing")
    sensor_seed = data.get("sensor_seed", DEFAULT_SENSOR_SEED)
    try:
        if sensing is not None:
            check_sensing(sensing)
        check_sensor_seed(sensor_seed)
    except SensingError as exc:
        raise ScenarioError(str(exc)) from None
    duration = _number(data, "duration_s", "", positive=True)
    n_ticks = check_duration(duration)
    driver = None
    if "manoeuvre" in data:
        # the manoeuvre sets the initial speed; a top-level speed, if given, must be the same
        driver, speed_mps, _info = _manoeuvre(data["manoeuvre"], duration, n_ticks)
        present = [k for k in ("speed_kmh", "speed_mps") if k in data]
        if len(present) > 1:
            raise ScenarioError("speed_kmh: give at most one of speed_kmh or speed_mps")
        if present:
            key = present[0]
            speed = _number(data, key, "", positive=True)
            top_mps = speed * KMH_TO_MPS if key == "speed_kmh" else speed
            if abs(top_mps - speed_mps) > LIMIT_REL_TOLERANCE * speed_mps:
                unit, scale = ("km/h", 1 / KMH_TO_MPS) if key == "speed_kmh" else ("m/s", 1.0)
                raise ScenarioError(
                    f"{key}: {_num(speed)} {unit} contradicts the manoeuvre's initial speed, "
                    f"{_num(speed_mps * scale)} {unit} (a manoeuvre sets its own speed: drop {key} "
                    "or make them equal)"
                )
        road_m = float(driver.distance_m[-1])
    else:
        speed_key = _one_of(data, ("speed_kmh", "speed_mps"), "")
        speed = _number(data, speed_key, "", positive=True)
        check_speed(speed, speed_key)
        speed_mps = speed * KMH_TO_MPS if speed_key == "speed_kmh" else speed
        road_m = speed_mps * duration

    bumps = {"left": [], "right": []}
    bump_list = data.get("bump", [])
    if not isinstance(bump_list, list):
        raise ScenarioError("bump: must be an array of tables ([[bump]])")
    if len(bump_list) > BUMP_COUNT_MAX:
        raise ScenarioError(
            f"bump: {len(bump_list)} bumps is above the limit of {BUMP_COUNT_MAX} "
            "(a road with more features is a profile: give it as [road.left] / [road.right])"
        )
    for n, bump in enumerate(bump_list):
        track, geometry = _bump(bump, f"bump[{n}].", speed_mps, duration, road_m, driver)
        for side in ("left", "right") if track == "both" else (track,):
            bumps[side].append(geometry)

    road_tables = data.get("road", {})
    if isinstance(road_tables, dict) and "kind" in road_tables:
        if bump_list:
            raise ScenarioError("bump: [[bump]] tables cannot be combined with a [road] of a kind; use one")
        left, right = _road_of_kind(road_tables, speed_mps, duration, road_m, driver)
        road_tables, bumps, profiles = {}, {"left": [], "right": []}, {"left": left, "right": right}
    else:
        _check_fields(road_tables, {"left", "right"}, "road.")
        profiles = {}
    for side in ("left", "right"):
        if side in profiles:
            continue
        if side in road_tables:
            where = f"road.{side}."
            if bumps[side]:
                raise ScenarioError(f"{where}distance_m: this track already has bumps; use one")
            profiles[side] = _profile(road_tables[side], where, road_m)
        else:
            try:
                profiles[side] = rectangular_bumps(bumps[side])
            except ValueError as exc:
                raise ScenarioError(f"bump: {exc} on the {side} track") from None
    road = Road(profiles["left"], profiles["right"], speed_mps)
    faults = data.get("fault", [])
    if not isinstance(faults, list) or not all(isinstance(f, dict) for f in faults):
        raise ScenarioError("fault: must be an array of tables ([[fault]])")
    diag = data.get("diag", [])
    if not isinstance(diag, list) or not all(isinstance(d, dict) for d in diag):
        raise ScenarioError("diag: must be an array of tables ([[diag]])")
    return Scenario(
        name,
        road,
        duration,
        description,
        source,
        tuple(faults),
        model,
        sensing,
        sensor_seed,
        driver,
        tuple(diag),
    )


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name (``roll``, ``pitch``, ``combined``, or a manoeuvre of
    :data:`MANOEUVRE_SCENARIOS`) or a TOML file by path."""
    text_name = str(name_or_path)
    if text_name in BUILTIN_SCENARIOS or text_name in MANOEUVRE_SCENARIOS:
        text = resources.files("plant.scenarios").joinpath(f"{text_name}.toml").read_text()
        source = f"<built-in {text_name}>"
    else:
        path = Path(name_or_path)
        if path.exists() and not path.is_file():
            kind = "a directory" if path.is_dir() else "not a regular file"
            raise ScenarioError(f"scenario {text_name!r}: is {kind}, not a scenario TOML file")
        if not path.is_file():
            raise ScenarioError(
                f"scenario {text_name!r}: no such file and not one of "
                f"{[*BUILTIN_SCENARIOS, *MANOEUVRE_SCENARIOS]}"
            )
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"scenario {path}: cannot read ({exc})") from None
        source = str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario {source}: invalid TOML ({exc})") from None
    except RecursionError:  # tomllib parses nested arrays and inline tables recursively
        raise ScenarioError(f"scenario {source}: invalid TOML (arrays or tables nested too deep)") from None
    try:
        return scenario_from_dict(data, source)
    except ScenarioError as exc:
        raise ScenarioError(f"scenario {source}: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"scenario {source}: a value is nested too deep") from None
