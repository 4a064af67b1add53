"""Processor-in-the-loop: the C twin built for Cortex-M4, run in unicorn: :mod:`hil.twin.pil`.

The runner lives in :mod:`hil.twin.pil`, below the ECU node that runs it
(``hil-ecu --ecu pil``); this module re-exports its names for the port tools, the tests and
the benchmarks (``from hil.port import pil``).
"""

from __future__ import annotations

from hil.twin.pil import (
    COMPILER_RT_PREFIXES,
    CONSTANT_FIELDS,
    FLASH_BASE,
    FLASH_SIZE,
    HARNESS_PREFIXES,
    HARNESS_SOURCE,
    LINKER_SCRIPT,
    MAX_INSTRUCTIONS_PER_CALL,
    PIL_CALLS,
    PIL_DIR,
    PIL_OUTPUTS,
    RAM_BASE,
    RAM_SIZE,
    SECTIONS,
    STACK_PAINT,
    STACK_PAINT_BYTES,
    STOP_ADDRESS,
    PilError,
    PilTwin,
    build_pil_elf,
    elf_breakdown,
    elf_sections,
    elf_symbols,
    load_pil,
    missing_reason,
)

__all__ = [
    "COMPILER_RT_PREFIXES",
    "CONSTANT_FIELDS",
    "FLASH_BASE",
    "FLASH_SIZE",
    "HARNESS_PREFIXES",
    "HARNESS_SOURCE",
    "LINKER_SCRIPT",
    "MAX_INSTRUCTIONS_PER_CALL",
    "PIL_CALLS",
    "PIL_DIR",
    "PIL_OUTPUTS",
    "RAM_BASE",
    "RAM_SIZE",
    "SECTIONS",
    "STACK_PAINT",
    "STACK_PAINT_BYTES",
    "STOP_ADDRESS",
    "PilError",
    "PilTwin",
    "build_pil_elf",
    "elf_breakdown",
    "elf_sections",
    "elf_symbols",
    "load_pil",
    "missing_reason",
]
