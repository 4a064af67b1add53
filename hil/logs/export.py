"""``hil inspect`` output: the report as Markdown text, JSON-ready data, and decoded frames as CSV."""

from __future__ import annotations

import csv
from collections.abc import Iterable
from decimal import Decimal
from itertools import islice

from hil.logs.decode import iter_decoded
from hil.logs.diag import PROTOCOL_UDS, DiagStats
from hil.logs.frame import NS_PER_S, LogFrame
from hil.logs.inspect import InspectReport, raw_value, value_names


def _fmt(value, spec: str = ".3f") -> str:
    return "-" if value is None else format(value, spec)


def _fmt_value(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, int):
        return str(value)
    return f"{value:.6g}"


def format_report(report: InspectReport) -> str:
    """The statistics as Markdown tables and summary lines."""
    lines = [
        f"Log: {report.log} (channel {report.channel}, {report.frames} frames, "
        f"duration {report.duration_s:.6f} s)",
        f"Database: {report.dbc} ({report.nominal_bitrate / 1e3:g} kbit/s nominal, "
        f"{report.data_bitrate / 1e6:g} Mbit/s data phase"
        + (f"; {report.bitrates_assumed_text}" if report.bitrates_assumed_text else "")
        + ")",
        "",
        "| message | ID | frames | rate (Hz) | cycle (ms) | period mean (ms) | jitter std (ms) "
        "| period min (ms) | period max (ms) | CRC err | repeated | wrong seq | lost | wrong len "
        "| undecoded | load (%) |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: "
        "| ---: | ---: | ---: |",
    ]
    duration = report.duration_s
    for m in report.messages:
        p = m.period_ms
        e = m.e2e
        e2e_cells = (
            [str(e.crc_errors), str(e.repeated), str(e.wrong_sequence), str(e.lost_frames)]
            if e is not None
            else ["-"] * 4
        )
        known_cells = [str(m.wrong_length), str(m.undecoded)] if m.known else ["-", "-"]
        load = m.bus_time_s / duration * 100 if duration > 0 else None
        lines.append(
            "| "
            + " | ".join(
                [
                    m.name,
                    m.id_text,
                    str(m.count),
                    _fmt(m.rate_hz, ".2f"),
                    _fmt(m.cycle_time_ms, "d"),
                    _fmt(p["mean"]),
                    _fmt(p["std"]),
                    _fmt(p["min"]),
                    _fmt(p["max"]),
                    *e2e_cells,
                    *known_cells,
                    _fmt(load, ".2f"),
                ]
            )
            + " |"
        )
    lines += [
        "",
        "| signal | unit | frames | min | max | named values (frames) |",
        "| --- | --- | ---: | ---: | ---: | --- |",
    ]
    for m in report.messages:
        for s in m.signals.values():
            named = ", ".join(f"{name} ({n})" for name, _, n in s.named_values) or ("none" if s.names else "")
            lines.append(
                f"| {m.name}.{s.name} | {s.unit} | {s.count} | {_fmt_value(s.minimum)} "
                f"| {_fmt_value(s.maximum)} | {named} |"
            )
    lines.append("")
    lines.append(
        f"Bus load (worst-case stuffing per frame): {_fmt(_pct(report.bus_load), '.2f')} % over "
        f"{duration:.6f} s; DBC worst case {report.dbc_worst_case_load * 100:.2f} %"
    )
    if report.worst_window_load is None:
        lines.append(f"Worst {report.window_s * 1e3:g} ms window: - (log shorter than the window)")
    else:
        lines.append(
            f"Worst {report.window_s * 1e3:g} ms window: {report.worst_window_load * 100:.2f} % "
            f"(starting {report.worst_window_start_s:.6f} s after the first frame)"
        )
    lines.append(f"Error frames: {report.error_frames} (error classes 0x{report.error_classes:08X})")
    if report.diagnostics:
        lines += ["", *format_diagnostics(report.diagnostics)]
    return "\n".join(lines)


def _named(counts: dict, empty: str = "none") -> str:
    return ", ".join(f"{name} {n}" for name, n in sorted(counts.items())) or empty


def diag_packets(d: DiagStats) -> list[tuple[str, int]]:
    """``(name, count)`` of every kind of UDS message or XCP packet an identifier carried."""
    if d.protocol == PROTOCOL_UDS:
        return sorted(d.uds.items())
    rows = [(f"command {name}", n) for name, n in sorted(d.commands.items())]
    rows += [(f"RES to {name}", n) for name, n in sorted(d.responses.items())]
    rows += [(f"ERR {name}", n) for name, n in sorted(d.xcp_errors.items())]
    rows += [(f"EV {name}", n) for name, n in sorted(d.events.items())]
    if d.service_requests:
        rows.append(("SERV", d.service_requests))
    rows += [(f"DAQ DTO, ODT PID 0x{pid:02X}", n) for pid, n in sorted(d.dto.items())]
    return rows


def format_diagnostics(diagnostics: list[DiagStats]) -> list[str]:
    """The diagnostic and calibration traffic (:mod:`hil.logs.diag`): a summary per identifier,
    every kind of message or packet with its count, and what went wrong, by name."""
    lines = [
        "Diagnostics and calibration (UDS on ISO-TP, XCP):",
        "",
        "| message | ID | protocol | frames | SF | FF | CF | FC | messages | requests | positive "
        "| negative | ISO-TP errors | XCP errors | bad frames |",
        "| --- | --- | --- |" + " ---: |" * 12,
    ]
    for d in diagnostics:
        uds = d.protocol == PROTOCOL_UDS
        isotp = [d.single_frames, d.first_frames, d.consecutive_frames, sum(d.flow_controls.values())]
        cells = [
            d.name,
            d.id_text,
            d.protocol,
            str(d.frames),
            *(str(n) if uds else "-" for n in isotp),
            str(d.messages),
            str(d.requests) if uds else "-",
            str(d.positive) if uds else "-",
            str(d.negatives) if uds else "-",
            str(sum(d.isotp_errors.values())) if uds else "-",
            "-" if uds else str(sum(d.xcp_errors.values())),
            str(sum(d.bad_frames.values())),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "| message | ID | UDS message or XCP packet | count |", "| --- | --- | --- | ---: |"]
    for d in diagnostics:
        for name, n in diag_packets(d):
            lines.append(f"| {d.name} | {d.id_text} | {name} | {n} |")
    lines.append("")
    for d in diagnostics:
        parts = []
        if d.protocol == PROTOCOL_UDS:
            parts.append(f"negative responses: {_named(d.negative)}")
            parts.append(f"ISO-TP errors: {_named(d.isotp_errors)}")
            if d.flow_controls:
                parts.append(f"flow controls: {_named(d.flow_controls)}")
        else:
            parts.append(f"XCP errors: {_named(d.xcp_errors)}")
        parts.append(f"bad frames: {_named(d.bad_frames)}")
        lines.append(f"{d.name} ({d.id_text}): " + "; ".join(parts))
    return lines


def _diag_dict(d: DiagStats) -> dict:
    out = {
        "name": d.name,
        "frame_id": d.frame_id,
        "is_extended": d.is_extended,
        "protocol": d.protocol,
        "frames": d.frames,
        "messages": d.messages,
        "bad_frames": dict(sorted(d.bad_frames.items())),
    }
    if d.protocol == PROTOCOL_UDS:
        out.update(
            single_frames=d.single_frames,
            first_frames=d.first_frames,
            consecutive_frames=d.consecutive_frames,
            flow_controls=dict(sorted(d.flow_controls.items())),
            isotp_errors=dict(sorted(d.isotp_errors.items())),
            requests=d.requests,
            positive=d.positive,
            negative=dict(sorted(d.negative.items())),
            unknown=d.unknown,
            uds=dict(sorted(d.uds.items())),
        )
    else:
        out.update(
            commands=dict(sorted(d.commands.items())),
            responses=dict(sorted(d.responses.items())),
            xcp_errors=dict(sorted(d.xcp_errors.items())),
            events=dict(sorted(d.events.items())),
            service_requests=d.service_requests,
            dto={f"0x{pid:02X}": n for pid, n in sorted(d.dto.items())},
        )
    return out


def _pct(x):
    return None if x is None else x * 100


def _signal_dict(s) -> dict:
    """One signal's statistics; with a value table, the named values seen and the frames of the others."""
    out = {"unit": s.unit, "count": s.count, "min": s.minimum, "max": s.maximum}
    if s.names:
        out["unnamed_count"] = s.unnamed
        out["named"] = [{"name": name, "raw": raw, "count": n} for name, raw, n in s.named_values]
    return out


def report_to_dict(report: InspectReport) -> dict:
    """The statistics as JSON-serialisable data (times in s or ms as named, loads as fractions)."""
    messages = []
    for m in report.messages:
        messages.append(
            {
                "name": m.name,
                "frame_id": m.frame_id,
                "is_extended": m.is_extended,
                "is_remote": m.is_remote,
                "known": m.known,
                "cycle_time_ms": m.cycle_time_ms,
                "dbc_length": m.dbc_length,
                "count": m.count,
                "rate_hz": m.rate_hz,
                "period_ms": m.period_ms,
                "wrong_length": m.wrong_length if m.known else None,
                "undecoded": m.undecoded if m.known else None,
                "bus_time_s": m.bus_time_s,
                "diagnostic": m.diagnostic,
                "e2e": None
                if m.e2e is None
                else {
                    "checked": m.e2e.checked,
                    "crc_errors": m.e2e.crc_errors,
                    "repeated": m.e2e.repeated,
                    "wrong_sequence": m.e2e.wrong_sequence,
                    "lost_frames": m.e2e.lost_frames,
                    "status": dict(sorted(m.e2e.status.items())),
                },
                "signals": {s.name: _signal_dict(s) for s in m.signals.values()},
            }
        )
    return {
        "log": report.log,
        "dbc": report.dbc,
        "channel": report.channel,
        "nominal_bitrate": report.nominal_bitrate,
        "data_bitrate": report.data_bitrate,
        "bitrates_assumed": list(report.bitrates_assumed),
        "frames": report.frames,
        "first_timestamp_s": report.first_ns / NS_PER_S,
        "duration_s": report.duration_s,
        "bus_time_s": report.bus_time_s,
        "bus_load": report.bus_load,
        "dbc_worst_case_load": report.dbc_worst_case_load,
        "window_s": report.window_s,
        "worst_window_load": report.worst_window_load,
        "worst_window_start_s": report.worst_window_start_s,
        "error_frames": report.error_frames,
        "error_classes": report.error_classes,
        "messages": messages,
        "diagnostics": [_diag_dict(d) for d in report.diagnostics],
    }


def _decimals(number) -> int:
    exponent = Decimal(str(number)).normalize().as_tuple().exponent
    return max(0, -exponent) if isinstance(exponent, int) else 0


def _csv_formatters(message) -> dict:
    out = {}
    for s in message.signals:
        digits = max(_decimals(s.scale), _decimals(s.offset))
        out[s.name] = (lambda v, d=digits: f"{v:.{d}f}") if digits else (lambda v: str(round(v)))
        names = value_names(s)
        if names:
            out[s.name + NAME_COLUMN] = lambda v, s=s, names=names: names.get(raw_value(s, v), "")
    return out


#: Suffix of the CSV column of a signal's value names (``MESSAGE.SIGNAL name``).
NAME_COLUMN = " name"


def csv_columns(db, report: InspectReport) -> list[tuple[str, str, str]]:
    """``(message, signal, header)`` per CSV signal column: DBC messages seen in the log, DBC order.

    A signal with a value table has a second column, ``MESSAGE.SIGNAL name``: its signal
    entry is ``SIGNAL name``.
    """
    present = {m.name for m in report.messages if m.known and any(s.count for s in m.signals.values())}
    cols = []
    for message in sorted(db.messages, key=lambda m: m.frame_id):
        if message.name not in present:
            continue
        for s in message.signals:
            header = f"{message.name}.{s.name}" + (f" [{s.unit}]" if s.unit else "")
            cols.append((message.name, s.name, header))
            if s.choices:
                cols.append((message.name, s.name + NAME_COLUMN, f"{message.name}.{s.name}{NAME_COLUMN}"))
    return cols


def decoded_frames(report: InspectReport) -> int:
    """Frames of the report that decoded: the rows :func:`write_csv` writes for it."""
    return sum(
        m.count - m.wrong_length - m.undecoded for m in report.messages if m.known and not m.diagnostic
    )


def write_csv(path, db, frames: Iterable[LogFrame], report: InspectReport) -> int:
    """Write every decoded frame as one CSV row, during one pass over ``frames``; returns the rows.

    Columns: ``timestamp [s]`` (as in the log), ``channel``, ``message``, then one column
    per signal of every message seen, named ``MESSAGE.SIGNAL [unit]``; empty where the
    row's message does not have the signal. Values are physical, with as many decimals
    as the signal's scale and offset need. A signal with a value table in the DBC has a
    column ``MESSAGE.SIGNAL name`` beside it: the name of the row's raw value, empty
    where the table does not name it (the number is in the signal's own column).

    The columns come from ``report``, so ``frames`` is a second pass over the log the
    report was made of (e.g. :func:`hil.logs.candump.iter_candump_log` again); only the
    first ``report.frames`` frames of the report's channel are read, so a log still being
    written gets the rows of the frames the statistics counted. No frame is kept.
    """
    cols = csv_columns(db, report)
    position = {(msg, sig): i for i, (msg, sig, _) in enumerate(cols)}
    formatters = {m.name: _csv_formatters(m) for m in db.messages}
    rows = 0
    channel_frames = islice((f for f in frames if f.channel == report.channel), report.frames)
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(["timestamp [s]", "channel", "message", *(h for _, _, h in cols)])
        for frame, message, signals in iter_decoded(db, channel_frames):
            cells = [""] * len(cols)
            fmt = formatters[message.name]
            for name, value in signals.items():
                i = position.get((message.name, name))
                if i is not None:
                    cells[i] = fmt[name](value)
                    j = position.get((message.name, name + NAME_COLUMN))
                    if j is not None:
                        cells[j] = fmt[name + NAME_COLUMN](value)
            writer.writerow([frame.timestamp_text, frame.channel, message.name, *cells])
            rows += 1
    return rows
