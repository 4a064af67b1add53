"""No process of ``hil sweep``'s local pool outlives the command, however the command dies."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

#: Rows enough to keep two workers busy well past the moment of the kill.
LONG = """
name = "long"
[parameters]
controller = ["skyhook_modified", "passive", "groundhook"]
road = "roll"
speed_kmh = 20.0
duration_s = 5.0
body_mass_kg = [1000.0, 1100.0, 1185.0, 1200.0, 1300.0, 1400.0]
"""
START_TIMEOUT_S = 120.0
END_TIMEOUT_S = 30.0


def _session(sid: int) -> list[psutil.Process]:
    out = []
    for proc in psutil.process_iter():
        try:
            if os.getsid(proc.pid) == sid and proc.status() != psutil.STATUS_ZOMBIE:
                out.append(proc)
        except (OSError, psutil.Error):
            continue
    return out


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the pool's guard is Linux's prctl")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_a_killed_sweep_leaves_no_process_behind(tmp_path: Path, sig):
    path = tmp_path / "long.toml"
    path.write_text(LONG)
    out = tmp_path / "out"
    command = [
        sys.executable,
        "-m",
        "hil",
        "sweep",
        str(path),
        "--out",
        str(out),
        "--workers",
        "2",
        "--quiet",
    ]
    sweep = subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    tree: list[psutil.Process] = []
    try:
        root = psutil.Process(sweep.pid)
        deadline = time.monotonic() + START_TIMEOUT_S
        # the fork server, the resource tracker and both workers, the workers busy with rows
        while time.monotonic() < deadline and sweep.poll() is None:
            tree = root.children(recursive=True)
            if len(tree) >= 4 and (out / "runs").is_dir():
                break
            time.sleep(0.2)
        assert len(tree) >= 4, [p.cmdline() for p in tree]
        assert sweep.poll() is None, "the sweep ended before it was killed: give it more rows"
        os.kill(sweep.pid, sig)
        assert sweep.wait(timeout=END_TIMEOUT_S) == -sig
        gone, alive = psutil.wait_procs(tree, timeout=END_TIMEOUT_S)
        alive = [p for p in alive if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
        assert not alive, [(p.pid, " ".join(p.cmdline())[:80]) for p in alive]
        assert not _session(sweep.pid)
    finally:
        for proc in [*tree, *_session(sweep.pid)]:  # this test's own processes, by pid
            try:
                proc.kill()
            except psutil.Error:
                pass
        if sweep.poll() is None:
            sweep.kill()
            sweep.wait()
