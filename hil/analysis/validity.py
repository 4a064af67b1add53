"""Whether a HIL run's numbers can be trusted: the run's own evidence held against them.

A run is *valid* when nothing it recorded contradicts the numbers it reports. Each check
below turns one kind of evidence into a sentence; a run with no sentence is valid.

* **Deadlines** (realtime): more missed deadlines, or more late commands, than the
  limit (:data:`DEADLINE_MISS_LIMIT_PCT` of the ticks, ``hil run --max-missed-pct``):
  the plant then integrated with commands the ECU computed for another tick.
* **Lost frames**: any frame the bus dropped for a client (the udsbus hub's counters),
  and, with no fault inserted, a log that holds fewer (or more) sensor or command frames
  than the plant and the ECU sent.
* **Foreign frames**: frames whose identifier is not in the database, frames of wrong
  length, and, with no fault inserted, E2E CRC errors, repeated or out-of-sequence
  counters in the log (a second sender of our identifiers shows as these).
* **Errors with no fault inserted**: the ECU's receive error counters (CRC, counter,
  timeout, lost, stale, range, length), the ECU leaving RUN for DEGRADED or FAILSAFE,
  commands the plant rejected, the damper driver's fail-safe.
* **Non-finite states**: a NaN or infinite value in the truth trace (tick and output named).

With faults inserted the errors they are meant to cause are the point of the run, so the
checks that a fault explains are left out and the fault table reports them instead;
lost frames on the bus and non-finite states are never explained by a fault.
"""

from __future__ import annotations

import numpy as np

from firmware_py.messages import ECU_STATE_DEGRADED, ECU_STATE_FAILSAFE
from hil.analysis.fault_table import read_jsonl
from plant.vehicle import OUTPUT_COLUMNS

#: Realtime: the share of ticks that may miss their deadline (or get a late command), %.
DEADLINE_MISS_LIMIT_PCT = 0.1
#: The ECU's receive error counters (``ecu_stats.json``) that a clean run keeps at zero.
ECU_ERROR_COUNTERS = (
    "crc_err_count",
    "counter_err_count",
    "timeout_count",
    "lost_frame_count",
    "stale_count",
    "range_err_count",
    "length_err_count",
    "rx_overflow",
    "tx_errors",
)
ECU_BAD_STATES = {ECU_STATE_DEGRADED: "DEGRADED", ECU_STATE_FAILSAFE: "FAILSAFE"}
SENSOR_MESSAGE = "PLANT_SENSORS"
COMMAND_MESSAGE = "ECU_DAMPER_CMD"
NAMES_SHOWN = 6


def _nonzero(counts: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in counts.items() if v)


def deadline_reasons(plant: dict, limit_pct: float) -> list[str]:
    """Realtime deadlines and late commands against the limit."""
    if plant.get("mode") != "realtime":
        return []
    ticks = int(plant.get("ticks_done", 0)) + 1
    reasons = []
    for key, what in (("missed_deadlines", "deadlines missed"), ("late_commands", "commands late")):
        count = int(plant.get(key, 0))
        pct = 100.0 * count / ticks
        if pct > limit_pct:
            reasons.append(f"{count} of {ticks} ticks had {what} ({pct:.2f} %, limit {limit_pct:g} %)")
    return reasons


def bus_drop_reasons(hub: dict | None) -> list[str]:
    """Frames the udsbus hub dropped for any client (a full receive queue)."""
    if not hub:
        return []
    if "unavailable" in hub:
        why = hub["unavailable"]
        return [f"the bus's hub did not report its counters ({why}): lost frames cannot be ruled out"]
    total = int(hub.get("drops_total", 0))
    if total == 0:
        return []
    logger = hub.get("logger_client_id")
    clients = hub.get("clients", []) + hub.get("departed_with_drops", [])

    def who(c: dict) -> str:
        name = "logger" if c.get("client_id") == logger else f"client {c.get('client_id')}"
        return f"{name} (pid {c.get('pid')})"

    parts = [f"{who(c)}: {c['drops']}" for c in clients if c.get("drops")]
    causes = [f"{who(c)} sent {c['drops_caused']} of them" for c in clients if c.get("drops_caused")]
    if causes:
        parts.append("; ".join(causes))
    scope = "" if hub.get("private") else " (a shared bus: some may be other users' frames)"
    return [f"the bus dropped {total} frames{scope}" + (": " + ", ".join(parts) if parts else "")]


def log_reasons(report, *, faults: bool, sensors_sent: int | None, commands_sent: int | None) -> list[str]:
    """The log against the database and the nodes' own counts (an :class:`InspectReport`)."""
    reasons = []
    by_name = {m.name: m for m in report.messages}
    unknown = [m for m in report.messages if not m.known]
    if unknown:
        total = sum(m.count for m in unknown)
        ids = ", ".join(m.name for m in unknown[:NAMES_SHOWN]) + (
            ", ..." if len(unknown) > NAMES_SHOWN else ""
        )
        reasons.append(f"{total} foreign frames in the log (identifiers not in the database: {ids})")
    wrong_length = {m.name: m.wrong_length for m in report.messages if m.known and m.wrong_length}
    if wrong_length:
        reasons.append(f"frames of the wrong length in the log: {_nonzero(wrong_length)}")
    if report.error_frames:
        reasons.append(f"{report.error_frames} error frames in the log")
    if faults:
        return reasons
    e2e = {}
    for m in report.messages:
        if m.e2e is None:
            continue
        e = m.e2e
        counts = {"CRC errors": e.crc_errors, "repeated": e.repeated, "out of sequence": e.wrong_sequence}
        counts["lost"] = e.lost_frames
        if any(counts.values()):
            e2e[m.name] = _nonzero(counts)
    if e2e:
        reasons.append(
            "E2E check of the log with no fault inserted: "
            + "; ".join(f"{name}: {text}" for name, text in e2e.items())
            + " (a second sender, or frames lost or reordered)"
        )
    for name, sent in ((SENSOR_MESSAGE, sensors_sent), (COMMAND_MESSAGE, commands_sent)):
        logged = by_name[name].count if name in by_name else 0
        if sent is not None and logged != sent:
            reasons.append(f"the log holds {logged} {name} frames, the sender sent {sent}")
    return reasons


def node_reasons(plant: dict, ecu_runs: list[dict], ecu_states: list[int], *, faults: bool) -> list[str]:
    """Errors the nodes counted in a run without faults."""
    if faults:
        return []
    reasons = []
    for i, ecu in enumerate(ecu_runs):
        counts = {k: int(ecu.get(k, 0)) for k in ECU_ERROR_COUNTERS}
        if any(counts.values()):
            which = "ECU" if len(ecu_runs) == 1 else f"ECU run {i + 1}"
            reasons.append(f"{which} counted receive errors with no fault inserted: {_nonzero(counts)}")
    bad = sorted({ECU_BAD_STATES[s] for s in ecu_states if s in ECU_BAD_STATES})
    if bad:
        reasons.append(f"the ECU entered {' and '.join(bad)} with no fault inserted")
    rejected = {k: int(v) for k, v in plant.get("commands_rejected", {}).items()}
    if any(rejected.values()):
        reasons.append(f"the plant rejected commands with no fault inserted: {_nonzero(rejected)}")
    entries = int(plant.get("driver", {}).get("fail_safe_entries", 0))
    if entries:
        ticks = plant["driver"].get("ticks_in_fail_safe", 0)
        reasons.append(
            f"the damper driver fell back to its fail-safe current {entries} times ({ticks} ticks) "
            "with no fault inserted"
        )
    return reasons


def calibration_reasons(ecu_runs: list[dict], model, plant_damper: str | None = None) -> list[str]:
    """The plant node must simulate ``model``'s damper (``plant_damper``: the design it reports,
    None when it reports none), and the ECU run the calibration of that damper: its tables' digest
    against the committed calibration of ``model``'s damper
    (:func:`hil.twin.calibration.calibration_for_model`).

    An ECU that reports no digest (one not started by ``hil run``) is not checked here.
    """
    from hil.twin.calibration import CalibrationError, calibration_for_model, load_calibration

    reasons = []
    if plant_damper is not None and plant_damper != model.damper_name:
        reasons.append(
            f"the plant node simulated the {plant_damper} damper, but the run's {model.name} model has "
            f"the {model.damper_name} design"
        )
    try:
        expected = load_calibration(calibration_for_model(model))
    except CalibrationError as exc:
        return [*reasons, f"the ECU's calibration cannot be checked: {exc}"]
    for ecu in ecu_runs:
        digest = ecu.get("calibration_digest")
        if digest is not None and digest != expected.digest:
            reasons.append(
                f"the ECU ran calibration {ecu.get('calibration')!r} (tables {digest}), but the plant's "
                f"damper is the {model.damper_name} design, whose calibration {expected.name!r} has "
                f"tables {expected.digest}: its commands are for another damper"
            )
    return reasons


def non_finite_reasons(trace: np.ndarray, label: str) -> list[str]:
    """The first tick of ``trace`` (rows = ticks) with a NaN or infinite output, and which."""
    finite = np.isfinite(trace)
    if finite.all():
        return []
    tick = int(np.argmin(finite.all(axis=1)))
    names = [OUTPUT_COLUMNS[j][0] for j in np.flatnonzero(~finite[tick])]
    shown = ", ".join(names[:NAMES_SHOWN]) + (", ..." if len(names) > NAMES_SHOWN else "")
    return [f"the {label} state went non-finite at tick {tick}: {shown}"]


def ecu_states(events_paths) -> list[int]:
    """Every ECU state recorded in the nodes' event files (``ecu_events*.jsonl``)."""
    return [int(ev["state"]) for path in events_paths for ev in read_jsonl(path) if "state" in ev]


def verdict(reasons: list[str]) -> dict:
    """The ``validity`` block of ``summary.json``."""
    return {"valid": not reasons, "reasons": list(reasons)}
