"""``hil run`` as a new user meets it: its help, its extra log formats and its closing lines."""

from __future__ import annotations

import json
import subprocess
import sys

from hil.faults.spec import KINDS
from hil.logs.candump import read_candump_log
from hil.logs.formats import read_frames

SHORT = """name = "short"
duration_s = 0.3
speed_kmh = 20.0

[[bump]]
track = "left"
front_axle_arrival_s = 0.1
length_m = 0.40
height_m = 0.075
"""


def _hil(*args, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "hil", *args], capture_output=True, text=True, timeout=timeout
    )


def test_the_help_explains_modes_fault_kinds_comma_lists_and_defaults():
    text = " ".join(_hil("run", "--help").stdout.split())
    assert "lockstep (default): simulated time" in text and "realtime: 1 ms ticks of the wall clock" in text
    assert f"kinds: {', '.join(KINDS)}" in text
    assert "separated by commas (roll,pitch)" in text
    assert "(default: candump only)" in text


def test_extra_log_formats_and_the_closing_lines_name_every_file(bus_dir, tmp_path):
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT)
    out = tmp_path / "o"
    proc = _hil("run", "--scenario", str(scenario), "--out", str(out), "--log-format", "blf,mf4,blf")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""  # no progress noise off a terminal
    lines = proc.stdout.splitlines()
    run_dir = out / "short"
    files = sorted(p.name for p in run_dir.iterdir())
    assert f"wrote {len(files)} files in {run_dir}: {', '.join(files)}" in lines
    assert {"can.log", "can.blf", "can.mf4", "truth.csv", "ecu_stats.json"} <= set(files)
    assert any(line.startswith("wrote 4 figures in") for line in lines)
    assert any("positive means the semi-active car is better" in line for line in lines)
    reference = read_candump_log(run_dir / "can.log")
    for name in ("can.blf", "can.mf4"):
        frames = read_frames(run_dir / name)
        assert [(f.arbitration_id, f.data) for f in frames] == [(f.arbitration_id, f.data) for f in reference]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenarios"]["short"]["hil"]["logs"] == ["short/can.log", "short/can.blf", "short/can.mf4"]
    assert "--log-format blf,mf4" in summary["config"]["command"]


def test_an_unknown_log_format_is_one_line_and_exit_status_2(tmp_path):
    proc = _hil("run", "--log-format", "trc", "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert "formats are candump, asc, blf, mf4" in proc.stderr and "Traceback" not in proc.stderr
