"""The C build cache shared by concurrent builders (pytest-xdist workers, two ``hil run``).

Two builders of the same output take turns on its lock: the second finds the first's output
and compiles nothing; a reader never sees a half-written output (it is renamed into place).
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

from hil.twin import build

FAKE_COMPILE_S = 0.5


def test_two_builders_of_one_output_compile_it_once(tmp_path, monkeypatch):
    calls: list[list[str]] = []

    def fake_zig_cc(args, cwd):
        calls.append(list(args))
        out = Path(args[args.index("-o") + 1])
        time.sleep(FAKE_COMPILE_S)  # long enough for the other builder to arrive meanwhile
        out.write_bytes(b"library")

    monkeypatch.setattr(build, "run_zig_cc", fake_zig_cc)
    start = threading.Barrier(2)
    results: list[Path] = []

    def builder():
        start.wait()
        results.append(build.build_host_library(tmp_path))

    threads = [threading.Thread(target=builder) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(calls) == 1, "the second builder compiled the output again"
    assert len(results) == 2 and results[0] == results[1]
    assert results[0].read_bytes() == b"library"
    assert not list(tmp_path.glob("*.tmp*"))  # no partial output left


def test_a_failed_build_leaves_no_output_and_the_next_builder_retries(tmp_path, monkeypatch):
    attempts = []

    def failing_zig_cc(args, cwd):
        attempts.append(1)
        raise build.BuildError("zig cc failed: error: boom")

    monkeypatch.setattr(build, "run_zig_cc", failing_zig_cc)
    for _ in range(2):
        try:
            build.build_host_library(tmp_path)
        except build.BuildError as exc:
            assert "boom" in str(exc)
        else:
            raise AssertionError("the failing build returned an output")
    assert len(attempts) == 2  # a failure is not cached
    assert not list(tmp_path.glob("libfirmware_c-*.so"))
