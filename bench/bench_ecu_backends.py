"""Time per ``ecu_step`` of the ECU node's firmware backends (``hil-ecu --ecu python|c|pil``).

Run by hand: ``python bench/bench_ecu_backends.py [--passes N] [--build-dir DIR]``. Each
backend (:func:`hil.twin.backends.open_firmware`, the paper calibration) replays the 5001
committed golden ticks (``tests/files/vectors/roll/ticks.csv``) from ``ecu_init`` through
the interface the node calls, frames as ``[(can_id, bytes)]`` in and out; an untimed pass
first checks that every backend sends the golden frames. Prints the best pass per backend,
the time per step and its ratio to the 1 ms control period and to the Python firmware; then the
same with the diagnostic task after every step (``diag_step`` on the same frames, as the node
runs it, no requests: its monitors and the fault memory every task run) and the ratio of the two
in the same run.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from hil.port import vectors
from hil.twin.backends import ECU_BACKENDS, open_firmware
from hil.twin.calibration import load_calibration

GOLDEN = Path(__file__).resolve().parents[1] / "tests" / "files" / "vectors" / "roll" / vectors.TICKS_FILE
PERIOD_S = 1e-3


def _pass(firmware, stream) -> tuple[float, list]:
    state = firmware.ecu_init()
    sent = []
    t0 = time.perf_counter()
    for rx in stream:
        sent.append(firmware.ecu_step(state, rx))
    return time.perf_counter() - t0, sent


def _pass_diag(firmware, stream) -> float:
    state = firmware.ecu_init()
    diag, _ = firmware.diag_init(None)
    t0 = time.perf_counter()
    for rx in stream:
        firmware.ecu_step(state, rx)
        firmware.diag_step(diag, state, rx)
        firmware.diag_nv_image(diag)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--passes", type=int, default=5)
    parser.add_argument("--build-dir", type=Path, default=None)
    args = parser.parse_args(argv)
    rows = vectors.read_csv(GOLDEN)
    stream = [vectors.parse_frames(r["rx"]) for r in rows]
    golden = [r["tx"] for r in rows]
    build_dir = args.build_dir or Path(tempfile.mkdtemp(prefix="bench-ecu-"))
    calibration = load_calibration("paper")
    per_step, per_step_diag = {}, {}
    for kind in ECU_BACKENDS:
        firmware = open_firmware(kind, calibration, build_dir)
        _, sent = _pass(firmware, stream)
        if [vectors.format_frames(tx) for tx in sent] != golden:
            raise SystemExit(f"{kind}: the frames differ from the golden vectors")
        best, with_diag = float("inf"), float("inf")
        for _ in range(args.passes):  # interleaved: the ratio of the two within the same minutes
            best = min(best, _pass(firmware, stream)[0])
            with_diag = min(with_diag, _pass_diag(firmware, stream))
        firmware.close()
        per_step[kind] = best / len(stream)
        per_step_diag[kind] = with_diag / len(stream)
    print(f"{len(stream)} golden ticks, best of {args.passes} passes")
    print(f"{'backend':8s} {'per step':>10s} {'of 1 ms':>8s} {'python / this':>14s}")
    for kind, t in per_step.items():
        print(f"{kind:8s} {t * 1e6:8.1f} us {100 * t / PERIOD_S:7.1f} % {per_step['python'] / t:14.2f}")
    print(f"{'backend':8s} {'+ diag':>10s} {'of 1 ms':>8s} {'with / without':>15s}")
    for kind, t in per_step_diag.items():
        print(f"{kind:8s} {t * 1e6:8.1f} us {100 * t / PERIOD_S:7.1f} % {t / per_step[kind]:15.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
