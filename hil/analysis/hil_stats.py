"""HIL run statistics from its log's inspection and the nodes' JSON: frames, bus load, the nodes' counters.

The log is read and checked once per run (:func:`hil.logs.inspect.inspect_log`, against the
bus database); :func:`hil_stats` takes that inspection, so the frame counts and the bus load
of the report are those of the same pass the verdict checks. The bus load is the frames'
worst-case bus time (:func:`hil.logs.inspect.log_frame_time_s`, at the database's bit rates,
each frame's own FD, BRS and identifier format) over the log's span.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hil.logs.candump import NS_PER_S
from hil.logs.inspect import InspectReport

#: The ``frames`` entry of the error frames of a log (controller reports, not messages).
ERROR_FRAMES_NAME = "error frames"


def frame_counts(report: InspectReport) -> dict[str, int]:
    """Frames of the log by message name; an identifier the database lacks by its hex number
    (``0x6F1``), error frames as :data:`ERROR_FRAMES_NAME`."""
    counts: dict[str, int] = {}
    for ms in report.messages:
        name = ms.name if ms.known else f"0x{ms.frame_id:X}"
        counts[name] = counts.get(name, 0) + ms.count
    if report.error_frames:
        counts[ERROR_FRAMES_NAME] = report.error_frames
    return counts


def hil_stats(
    report: InspectReport | None, plant_stats_path: Path, ecu_stats_path: Path | None = None
) -> dict:
    """Frames, bus load and the nodes' statistics of a HIL run (the report's and ``summary.json``'s
    ``hil`` block); the plant's per-tick timing stays in ``plant_stats.json`` (:func:`hil_timing`).

    ``report`` is the inspection of the run's log; None when the log cannot be read (the
    verdict says why): the log's figures are then None, not numbers of a log nobody read.
    """
    plant = json.loads(Path(plant_stats_path).read_text())
    plant.pop("timing", None)
    ecu = {}
    if ecu_stats_path is not None and Path(ecu_stats_path).is_file():
        ecu = json.loads(Path(ecu_stats_path).read_text())
    if report is None:
        return {
            "frames": {},
            "frames_total": None,
            "duration_s": None,
            "measured_bus_load_pct": None,
            "plant": plant,
            "ecu": ecu,
        }
    # the span as the difference of the first and last timestamps, each a float in seconds
    duration = report.last_ns / NS_PER_S - report.first_ns / NS_PER_S if report.frames > 1 else 0.0
    return {
        "frames": frame_counts(report),
        "frames_total": report.frames,
        "duration_s": duration,
        "measured_bus_load_pct": 100.0 * report.bus_time_s / duration if duration > 0 else None,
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
