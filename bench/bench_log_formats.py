"""Conversion time, file size, ``hil inspect``'s wall time and peak memory per log format, at two sizes.

Run by hand::

    python bench/bench_log_formats.py [--size-mb 25] [--compare-mb 5] [--tmp DIR]

For each size it writes the realistic candump ``-L`` log of ``bench/bench_inspect.py``
(``dbc/suspension.dbc`` traffic, CAN FD with BRS, E2E-protected), converts it to ASC,
BLF and MF4 with ``hil convert`` (a child process, timed: the command as users run it),
then runs ``hil inspect LOG --json`` on the candump log and on each conversion as a
child process and reports its wall time and peak resident set size (``ru_maxrss`` of
that child). This process imports no log format and converts nothing itself: a child's
``ru_maxrss`` starts from its parent's size at the fork, so a large parent would hide
the child's own peak.
The JSON of every conversion must equal the candump log's (but for the log's name and
the channel, ``can0`` in all of them), or the benchmark stops. The last lines give, per
format, the ratio of the peaks at the two sizes: about 1 when memory does not grow with
the log.
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_inspect import BYTES_PER_MB, _machine, run_inspect, write_log  # noqa: E402

FORMAT_NAMES = ("candump", "asc", "blf", "mf4")
EXTENSIONS = {"candump": ".log", "asc": ".asc", "blf": ".blf", "mf4": ".mf4"}


def measure(size_mb: float, tmp: str | None) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_log_formats_", dir=tmp) as d:
        log = Path(d) / "big.log"
        _, lines = write_log(log, size_mb)
        reference = None
        for name in FORMAT_NAMES:
            path = log
            convert_s = 0.0
            if name != "candump":
                path = log.with_suffix(EXTENSIONS[name])
                start = time.perf_counter()
                argv = [sys.executable, "-m", "hil", "convert", str(log), "--to", name, "--out", str(path)]
                subprocess.run(argv, check=True, stdout=subprocess.DEVNULL)
                convert_s = time.perf_counter() - start
            out_json = Path(d) / f"{name}.json"
            wall, rss = run_inspect("hil", path, out_json, csv=False)
            stats = json.loads(out_json.read_text())
            stats.pop("log")
            stats.pop("channel")
            if reference is None:
                reference = stats
            elif stats != reference:
                raise SystemExit(f"hil inspect on {path.name} differs from the candump log's statistics")
            rows.append(
                {
                    "format": name,
                    "log_mb": log.stat().st_size / BYTES_PER_MB,
                    "frames": lines,
                    "file_mb": path.stat().st_size / BYTES_PER_MB,
                    "convert_s": convert_s,
                    "inspect_s": wall,
                    "peak_rss_mb": rss / BYTES_PER_MB,
                }
            )
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size-mb", type=float, default=25.0, help="candump log size of the main run")
    parser.add_argument("--compare-mb", type=float, default=5.0, help="the smaller size, for the ratio")
    parser.add_argument("--tmp", help="directory for the logs (default: the system's)")
    args = parser.parse_args(argv)
    print(f"machine: {_machine()}")
    print(f"date: {datetime.date.today().isoformat()}")
    print("| format | candump (MB) | frames | file (MB) | convert (s) | inspect (s) | inspect peak (MB) |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    peaks: dict[str, list[float]] = {}
    for size in (args.size_mb, args.compare_mb):
        for r in measure(size, args.tmp):
            peaks.setdefault(r["format"], []).append(r["peak_rss_mb"])
            print(
                f"| {r['format']} | {r['log_mb']:.1f} | {r['frames']} | {r['file_mb']:.1f} | "
                f"{r['convert_s']:.1f} | {r['inspect_s']:.2f} | {r['peak_rss_mb']:.1f} |"
            )
    for name, (big, small) in peaks.items():
        print(f"{name}: peak RSS at {args.size_mb:g} MB / at {args.compare_mb:g} MB = {big / small:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
