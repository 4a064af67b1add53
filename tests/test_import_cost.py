"""python-can loads asammdf (and pandas) at ``import can``; our processes defer it to the MF4 code."""

from __future__ import annotations

import subprocess
import sys


def _run(code: str) -> str:
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


def test_the_nodes_and_inspect_import_python_can_without_asammdf():
    out = _run(
        "import sys\n"
        "import hil.nodes.plant_node, hil.nodes.ecu_node, hil.cli.inspect, can\n"
        "print('asammdf' in sys.modules, 'pandas' in sys.modules, can.io.mf4.asammdf is None)"
    )
    assert out == "False False True"


def test_python_can_without_our_package_is_left_alone():
    out = _run("import sys, can\nprint('asammdf' in sys.modules, can.io.mf4.asammdf is not None)")
    assert out == "True True"  # asammdf is installed: python-can's own behaviour, unchanged


def test_mf4_works_after_the_deferral(tmp_path):
    path = tmp_path / "x.mf4"
    out = _run(
        "import can, hil\n"
        "from hil.logs.candump import LogFrame\n"
        f"path = {str(path)!r}\n"
        "import hil.logs.mf4 as mf4\n"
        "frames = [LogFrame(line=k + 1, timestamp_ns=1_199_145_600_000_000_000 + k * 1_000_000, "
        "timestamp_text='', channel='can0', arbitration_id=0x100 + k, is_extended=False, "
        "is_fd=True, brs=True, dlc=12, data=bytes([k] * 12)) for k in range(3)]\n"
        "assert mf4.write_mf4(frames, path) == 3\n"
        "got = list(can.LogReader(path))\n"  # python-can's own MF4Reader, reloaded with asammdf
        "print(len(got), [hex(m.arbitration_id) for m in got], got[0].is_fd, got[0].bitrate_switch)"
    )
    assert out == "3 ['0x100', '0x101', '0x102'] True True"
