"""C emitter of the calibration: ``firmware_c/calibration.h`` and ``.c`` from ``calibration_tables``.

The same source as ``firmware_py/calibration.py`` (:func:`hil.port.calibration.calibration_tables`
of the damper map) gives the C twin's tables, so the two firmwares can never be built with
different numbers; the E2E Data ID lists come from ``firmware_py/e2e.py`` (which the DBC's
``E2EDataIDList`` attribute is checked against). Layout of the generated files:

* ``calibration.h``: every scalar as a ``#define`` with its C type (the C types of the
  porting table in ``docs/porting.md``), the table sizes ``CAL_NUM_VELOCITY`` and
  ``CAL_NUM_CURVES``, ``extern const`` declarations of the three tables, and each Data ID
  list as ``E2E_DATA_ID_LIST_<MESSAGE>_INIT``, a brace initialiser of the
  ``E2E_P02ConfigType`` objects of ``messages.c`` (whose ``data_id_list`` is an array
  member, so the list lives in flash once, inside its configuration);
* ``calibration.c``: the three table definitions. ``CAL_FORCE_MN`` is ``[CAL_NUM_CURVES]
  [CAL_NUM_VELOCITY]``, row ``k`` the curve at ``CAL_CURRENT_MA[k]``; the current generator
  gets it as ``&CAL_FORCE_MN[0][0]``, so curve ``k`` at breakpoint ``j`` is element
  ``k * CAL_NUM_VELOCITY + j`` (row-major).

Deterministic text, no timestamp: ``tests/test_c_twin.py`` regenerates both files and fails
when the committed copies are stale (``python -m hil.port.calibration_c`` rewrites them; a
``hil calibrate`` that writes both is the CLI's job).
"""

from __future__ import annotations

import sys
from pathlib import Path

from firmware_py import e2e
from hil.port.calibration import (
    CALIBRATION_ARRAY_C_TYPES,
    CALIBRATION_PATHS,
    calibration_tables,
    map_command,
)
from hil.twin.build import FIRMWARE_C_DIR  # noqa: F401 (re-exported)
from plant.mr_damper import DamperMap, MRDamper

#: Where the committed C tables of each plant model's damper live.
CALIBRATION_C_DIRS = {"paper": FIRMWARE_C_DIR, "vehicle": FIRMWARE_C_DIR / "vehicle"}
HEADER_NAME = "calibration.h"
SOURCE_NAME = "calibration.c"
MODULE_COMMAND = "python -m hil.port.calibration_c"
VALUES_PER_LINE = 8

#: C type of every scalar (``None``: a plain literal, used in array sizes and ``#if``).
SCALAR_C_TYPES = {
    "CAL_VELOCITY_LSB_UM_PER_S": "int32_t",
    "CAL_FORCE_LSB_MN": "int32_t",
    "CAL_NUM_VELOCITY": None,
    "CAL_NUM_CURVES": None,
    "CAL_SKYHOOK_CMS_NSPM": "int32_t",
    "CAL_SKYHOOK_ALPHA_Q15": "int32_t",
    "CAL_SKYHOOK_GAIN_REL_MN_PER_LSB": "int32_t",
    "CAL_SKYHOOK_GAIN_ABS_MN_PER_LSB": "int32_t",
    "CAL_CURRENT_GEN_BLEND_VELOCITY_RAW": "uint16_t",
    "CAL_CURRENT_MIN_MA": "uint16_t",
    "CAL_CURRENT_MAX_MA": "uint16_t",
    "CAL_SENSOR_DEGRADED_TICKS": "uint16_t",
    "CAL_SENSOR_FAILSAFE_TICKS": "uint16_t",
    "CAL_SENSOR_RECOVER_FRAMES": "uint16_t",
    "CAL_FALLBACK_CURRENT_MA": "uint16_t",
    "CAL_SENSOR_TICK_MAX_ADVANCE": "uint16_t",
    "CAL_SENSOR_VELOCITY_MAX_RAW": "int16_t",
}
SCALAR_COMMENTS = {
    "CAL_VELOCITY_LSB_UM_PER_S": "velocity LSB, um/s (the DBC's)",
    "CAL_FORCE_LSB_MN": "force LSB, mN",
    "CAL_NUM_VELOCITY": "breakpoints of the map",
    "CAL_NUM_CURVES": "characteristic curves (currents)",
    "CAL_SKYHOOK_CMS_NSPM": "documentation: Cms, N s/m",
    "CAL_SKYHOOK_ALPHA_Q15": "documentation: alpha in q15",
    "CAL_SKYHOOK_GAIN_REL_MN_PER_LSB": "Cms * alpha, mN per 500 um/s",
    "CAL_SKYHOOK_GAIN_ABS_MN_PER_LSB": "Cms * (1 - alpha), mN per 500 um/s",
    "CAL_CURRENT_GEN_BLEND_VELOCITY_RAW": "low-velocity blend, 500 um/s LSB",
    "CAL_CURRENT_MIN_MA": "command limit, mA",
    "CAL_CURRENT_MAX_MA": "command limit, mA",
    "CAL_SENSOR_DEGRADED_TICKS": "N: ticks without a valid sensor frame -> DEGRADED",
    "CAL_SENSOR_FAILSAFE_TICKS": "M: further such ticks -> FAILSAFE",
    "CAL_SENSOR_RECOVER_FRAMES": "K: consecutive valid frames -> RUN",
    "CAL_FALLBACK_CURRENT_MA": "command in INIT and FAILSAFE, mA",
    "CAL_SENSOR_TICK_MAX_ADVANCE": "PLANT_SENSORS_Tick must advance by 1..this, else stale",
    "CAL_SENSOR_VELOCITY_MAX_RAW": "|BodyVel|, |WheelVel| <= this, 500 um/s LSB",
}
#: The per-message Data ID lists of ``firmware_py/e2e.py``, in frame-identifier order.
DATA_ID_LISTS = (
    "E2E_DATA_ID_LIST_PLANT_SENSORS",
    "E2E_DATA_ID_LIST_ECU_DAMPER_CMD",
    "E2E_DATA_ID_LIST_ECU_STATUS",
    "E2E_DATA_ID_LIST_PLANT_STATUS",
)
ARRAY_COMMENTS = {
    "CAL_VELOCITY_RAW": "damper velocity breakpoints dZu - dZs, 500 um/s LSB, strictly increasing",
    "CAL_CURRENT_MA": "current of each curve, mA, strictly increasing",
    "CAL_FORCE_MN": "damper force on the body, mN; row k at CAL_CURRENT_MA[k] (row-major)",
}


class CalibrationCError(ValueError):
    """A value does not fit the C type the generated file declares for it."""


_RANGES = {
    "int16_t": (-(1 << 15), (1 << 15) - 1),
    "uint16_t": (0, (1 << 16) - 1),
    "int32_t": (-(1 << 31), (1 << 31) - 1),
    "uint8_t": (0, (1 << 8) - 1),
}


def _literal(value: int, c_type: str | None) -> str:
    """A C literal of ``value`` in ``c_type``; ``INT32_MIN`` style values need no special case here."""
    if c_type is not None:
        lo, hi = _RANGES[c_type]
        if not lo <= value <= hi:
            raise CalibrationCError(f"{value} does not fit {c_type}")
    if c_type is None:
        return f"{value}u"
    if c_type.startswith("u"):
        return f"(({c_type}){value}u)"
    if value < 0:
        return f"(({c_type})({value}))"
    return f"(({c_type}){value})"


def _array_lines(values, c_type: str, indent: str = "    ") -> list[str]:
    lo, hi = _RANGES[c_type]
    for v in values:
        if not lo <= v <= hi:
            raise CalibrationCError(f"table value {v} does not fit {c_type}")
    suffix = "u" if c_type.startswith("u") else ""
    items = [f"{v}{suffix}" for v in values]
    return [
        indent + ", ".join(items[i : i + VALUES_PER_LINE]) + ","
        for i in range(0, len(items), VALUES_PER_LINE)
    ]


def _origin(damper_map: DamperMap, model: str = "paper") -> str:
    command = map_command(damper_map, model)
    return (
        f" * Generated by `{MODULE_COMMAND}` from calibration_tables() of\n"
        f" * hil/port/calibration.py (the damper map of `{command}`, the same source as\n"
        f" * firmware_py/{CALIBRATION_PATHS[model].name}) and the Data ID lists of firmware_py/e2e.py.\n"
        " * Do not edit: regenerate; tests/test_c_twin.py fails when this file is stale.\n"
    )


def calibration_c_sources(damper_map: DamperMap, model: str = "paper") -> tuple[str, str]:
    """Texts of ``calibration.h`` and ``calibration.c`` for ``damper_map`` (deterministic);
    ``model``: the plant model whose damper ``damper_map`` is."""
    t = calibration_tables(damper_map)
    t = {"CAL_VELOCITY_LSB_UM_PER_S": 500, "CAL_FORCE_LSB_MN": 1, **t}
    n_v, n_c = t["CAL_NUM_VELOCITY"], t["CAL_NUM_CURVES"]
    origin = _origin(damper_map, model)
    h = [
        "/**",
        " * @file calibration.h",
        " * @brief ECU calibration: damper map, skyhook gains, command limits, state-machine",
        f" *        constants, E2E Data ID lists (twin of firmware_py/{CALIBRATION_PATHS[model].name}).",
        " *",
        origin.rstrip("\n"),
        " *",
        " * Units: velocity 500 um/s (the DBC LSB), force 1 mN, current 1 mA, skyhook gains mN",
        " * per velocity LSB (1 mN/LSB = 2 N s/m).",
        " */",
        "#ifndef FIRMWARE_C_CALIBRATION_H",
        "#define FIRMWARE_C_CALIBRATION_H",
        "",
        "#include <stdint.h>",
        "",
        "#ifdef __cplusplus",
        'extern "C" {',
        "#endif",
        "",
    ]
    for name, c_type in SCALAR_C_TYPES.items():
        h.append(f"#define {name} {_literal(t[name], c_type)} /**< {SCALAR_COMMENTS[name]} */")
        if name == "CAL_NUM_CURVES":
            h.append("")
            for array, dims in (
                ("CAL_VELOCITY_RAW", "[CAL_NUM_VELOCITY]"),
                ("CAL_CURRENT_MA", "[CAL_NUM_CURVES]"),
                ("CAL_FORCE_MN", "[CAL_NUM_CURVES][CAL_NUM_VELOCITY]"),
            ):
                h.append(f"/** {ARRAY_COMMENTS[array]} */")
                h.append(f"extern const {CALIBRATION_ARRAY_C_TYPES[array]} {array}{dims};")
            h.append("")
    h.append("")
    h.append("/* E2E Profile 2 Data ID lists, indexed by the 4-bit counter (firmware_py/e2e.py) */")
    for name in DATA_ID_LISTS:
        ids = getattr(e2e, name)
        if len(ids) != e2e.E2E_P02_DATA_ID_LIST_LENGTH:
            raise CalibrationCError(f"{name} has {len(ids)} entries, not {e2e.E2E_P02_DATA_ID_LIST_LENGTH}")
        body = ", ".join(f"0x{v:02X}u" for v in ids)
        h.append(f"#define {name}_INIT {{{body}}}")
    h += ["", "#ifdef __cplusplus", "}", "#endif", "", "#endif /* FIRMWARE_C_CALIBRATION_H */", ""]

    c = [
        "/**",
        " * @file calibration.c",
        " * @brief The calibration tables declared in calibration.h.",
        " *",
        origin.rstrip("\n"),
        " */",
        '#include "calibration.h"',
        "",
        "/* clang-format off */",
        f"const int16_t CAL_VELOCITY_RAW[CAL_NUM_VELOCITY] = {{ /* {n_v} */",
        *_array_lines(t["CAL_VELOCITY_RAW"], "int16_t"),
        "};",
        "",
        f"const uint16_t CAL_CURRENT_MA[CAL_NUM_CURVES] = {{ /* {n_c} */",
        *_array_lines(t["CAL_CURRENT_MA"], "uint16_t"),
        "};",
        "",
        "const int32_t CAL_FORCE_MN[CAL_NUM_CURVES][CAL_NUM_VELOCITY] = {",
    ]
    for current, row in zip(t["CAL_CURRENT_MA"], t["CAL_FORCE_MN"], strict=True):
        c.append(f"    {{ /* {current} mA */")
        c += _array_lines(row, "int32_t", indent="        ")
        c.append("    },")
    c += ["};", "/* clang-format on */", ""]
    return "\n".join(h), "\n".join(c)


def write_calibration_c(
    damper_map: DamperMap, out_dir: Path = FIRMWARE_C_DIR, model: str = "paper"
) -> list[Path]:
    """Write ``calibration.h`` and ``calibration.c`` into ``out_dir``; return their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    header, source = calibration_c_sources(damper_map, model)
    paths = [out_dir / HEADER_NAME, out_dir / SOURCE_NAME]
    paths[0].write_text(header)
    paths[1].write_text(source)
    return paths


def main(argv: list[str] | None = None) -> int:
    """``python -m hil.port.calibration_c [DIR]``: write the paper map's C calibration."""
    args = sys.argv[1:] if argv is None else argv
    out_dir = Path(args[0]) if args else FIRMWARE_C_DIR
    for path in write_calibration_c(MRDamper.from_design().characteristic_curves(), out_dir):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
