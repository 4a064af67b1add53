"""HIL run statistics from its candump log and the plant node's JSON: frames, errors, latency, bus load."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hil.bus.load import frame_time_s

LINE_FIELDS = 3
KNOWN_IDS = {0x100: "PLANT_SENSORS", 0x101: "ECU_DAMPER_CMD", 0x200: "ECU_STATUS", 0x201: "PLANT_STATUS"}


def log_frames(path: Path):
    """``(timestamp_s, can_id, dlc_bytes, is_fd)`` of every line of a candump ``-L`` log."""
    out = []
    for line in Path(path).read_text(encoding="ascii").splitlines():
        stamp, _channel, frame = line.split()[:LINE_FIELDS]
        ident, _, rest = frame.partition("#")
        fd = rest.startswith("#")
        data = rest[2:] if fd else rest
        out.append((float(stamp.strip("()")), int(ident, 16), len(data) // 2, fd))
    return out


def hil_stats(log_path: Path, plant_stats_path: Path, ecu_stats_path: Path | None = None) -> dict:
    """Frames, bus load and the nodes' statistics of a HIL run (the report's and ``summary.json``'s
    ``hil`` block); the plant's per-tick timing stays in ``plant_stats.json`` (:func:`hil_timing`)."""
    frames = log_frames(log_path)
    plant = json.loads(Path(plant_stats_path).read_text())
    plant.pop("timing", None)
    ecu = {}
    if ecu_stats_path is not None and Path(ecu_stats_path).is_file():
        ecu = json.loads(Path(ecu_stats_path).read_text())
    counts: dict[str, int] = {}
    busy_s = 0.0
    for _t, can_id, dlc, fd in frames:
        name = KNOWN_IDS.get(can_id, f"0x{can_id:X}")
        counts[name] = counts.get(name, 0) + 1
        busy_s += frame_time_s(dlc, fd=fd, brs=fd)
    duration = (frames[-1][0] - frames[0][0]) if len(frames) > 1 else 0.0
    return {
        "frames": counts,
        "frames_total": len(frames),
        "duration_s": duration,
        "measured_bus_load_pct": 100.0 * busy_s / duration if duration > 0 else None,
        "plant": plant,
        "ecu": ecu,
    }


def hil_timing(plant_stats_path: Path) -> dict | None:
    """The plant node's per-tick timing of a HIL run, for the HIL figure: ``period_s`` (the
    deadline), ``latency_tick`` and ``latency_us`` (each command latency and the tick it
    answers), ``late_command_ticks`` and ``missed_deadline_ticks``; None when the plant's
    statistics have none (a node of a version that did not record them)."""
    timing = json.loads(Path(plant_stats_path).read_text()).get("timing")
    if not isinstance(timing, dict):
        return None
    return {
        "period_s": float(timing["period_s"]),
        "latency_tick": np.asarray(timing["latency_tick"], dtype=np.int64),
        "latency_us": np.asarray(timing["latency_us"], dtype=float),
        "late_command_ticks": np.asarray(timing["late_command_ticks"], dtype=np.int64),
        "missed_deadline_ticks": np.asarray(timing["missed_deadline_ticks"], dtype=np.int64),
    }
