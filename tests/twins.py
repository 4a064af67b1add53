"""The C twin's builds for the twin tests: the host library, its UBSan build, the Cortex-M4 image."""

from __future__ import annotations

import pytest

from hil.twin import build as build_c
from hil.twin import pil


def load_twin(name: str, build_dir, cache: dict):
    """``c-host``, ``c-host-ubsan`` or ``c-m4``, built (or reused) once per ``cache`` (a test
    module's own: each module's emulated MCU is its own); a missing toolchain or a failed build
    fails the test in one line."""
    if name not in cache:
        reason = build_c.zig_missing_reason() or (pil.missing_reason() if name == "c-m4" else None)
        if reason is not None:
            pytest.fail(reason, pytrace=False)
        try:
            if name == "c-m4":
                cache[name] = pil.load_pil(build_dir)
            else:
                cache[name] = build_c.load_host(build_dir, sanitize=name == "c-host-ubsan")
        except (build_c.BuildError, pil.PilError) as exc:
            pytest.fail(str(exc), pytrace=False)
    return cache[name]
