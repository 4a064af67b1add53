"""Generate ``firmware_c/xcp_map.h``: the memory map of ``firmware_py/xcp_map.py`` and the readable
ranges of ``ecu_state_t`` (:func:`hil.twin.xcp_memory.runs`) for the C app ``firmware_c/xcp_app.c``.

``python -m hil.port.xcp_map_c [OUT]`` writes it (default: the committed file);
``tests/test_a2l.py`` fails when the committed file is not what this writes. Each range is
``{target offset, offsetof(ecu_state_t, <its first field>), length}``: the compiler gives the
host's offset, so one table serves the host library and the Cortex-M4 image (where it equals
the target offset).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from firmware_py import xcp_map
from hil.files import write_atomic
from hil.twin.build import FIRMWARE_C_DIR
from hil.twin.xcp_memory import runs

OUT = FIRMWARE_C_DIR / "xcp_map.h"
#: The map's constants the header carries, in the module's order.
CONSTANTS = tuple(
    name for name in vars(xcp_map) if name.isupper() and isinstance(getattr(xcp_map, name), int)
)
#: The names of the harness's symbols are not the firmware's: only these strings go into C.
STRINGS = ("XCP_ID_A2L_NAME",)


def header() -> str:
    """The text of ``firmware_c/xcp_map.h``."""
    lines = [
        "/**",
        " * @file xcp_map.h",
        " * @brief The ECU's memory map for XCP (generated from firmware_py/xcp_map.py by",
        " *        python -m hil.port.xcp_map_c; do not edit).",
        " *",
        " * Addresses are the Cortex-M4 target's (address extension XCP_ADDR_EXT); XCP_STATE_RUNS_INIT",
        " * initialises the ranges of ecu_state_t that XCP may read (no pointer in them): target",
        " * offset, offset in this build's ecu_state_t, length (hil/twin/xcp_memory.py).",
        " */",
        "#ifndef FIRMWARE_C_XCP_MAP_H",
        "#define FIRMWARE_C_XCP_MAP_H",
        "",
        "#include <stddef.h>",
        "",
        '#include "fw_types.h"',
        "",
    ]
    for name in CONSTANTS:
        value = getattr(xcp_map, name)
        lines.append(f"#define {name} 0x{value:X}u")
    for name in STRINGS:
        lines.append(f'#define {name} "{getattr(xcp_map, name)}"')
    state_runs = runs("ecu_state_t")
    lines += [
        "",
        f"#define XCP_STATE_NUM_RUNS {len(state_runs)}u",
        "#define XCP_STATE_RUNS_INIT \\",
        "    { \\",
    ]
    for i, run in enumerate(state_runs):
        comma = "," if i + 1 < len(state_runs) else ""
        lines.append(
            f"        {{{run.offset}u, offsetof(ecu_state_t, {run.first}), {run.length}u}}{comma} \\"
        )
    lines += ["    }", "", "#endif /* FIRMWARE_C_XCP_MAP_H */", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m hil.port.xcp_map_c", description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=OUT, help=f"the header to write (default {OUT})")
    args = p.parse_args(argv)
    if args.out.is_dir():
        p.error(f"--out {args.out}: is a directory")
    if not args.out.parent.is_dir():
        p.error(f"--out {args.out}: no directory {args.out.parent}")
    write_atomic(args.out, header())
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
