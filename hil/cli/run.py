"""``hil run``, the main job: passive MIL and semi-active HIL (plant and ECU processes over CAN).

Exit status: 0 for a complete and valid run; :data:`EXIT_INVALID` (3) for a complete run
whose own evidence contradicts its numbers (``summary.json`` ``validity.reasons``); 1 for
a run that could not complete (a node failed or was killed, Ctrl-C, a full disk); 2 for
bad arguments or input.
"""

from __future__ import annotations

import argparse
import json
import shlex
import signal
import sys
import time
from pathlib import Path

import cantools
import numpy as np

from hil.analysis import figures, report, validity
from hil.analysis.describe import describe
from hil.analysis.fault_table import fault_table
from hil.analysis.hil_stats import hil_stats
from hil.analysis.metrics import run_metrics
from hil.bus.dbc import DBC_PATH
from hil.bus.lockstep import EPOCH_S, MODES_HELP, check_epoch
from hil.bus.udsbus.paths import check_channel
from hil.cli.outdir import REPORT_NAME, SUMMARY_NAME, OutputDir, check_scenario_names, run_entries
from hil.cli.sim import IMPROVEMENT_NOTE, add_model_arguments, model_for, model_words, scenario_names
from hil.control.reference import PassiveController
from hil.errors import CliError, InputError, RunFailed, Terminated
from hil.faults.inserter import unwrap_tick
from hil.faults.spec import KINDS, FaultSpecError, check_faults_in_run, faults_from_toml, parse_faults
from hil.logs.candump import LogFormatError, parse_candump_line, read_candump_log
from hil.logs.formats import write_formats
from hil.logs.inspect import inspect_frames
from hil.nodes.launch import calibration_for_model, node_cpus, prepare_ecu
from hil.nodes.plant_node import MODES, read_trace
from hil.nodes.run import ensure_bus_available, run_hil
from hil.progress import Progress
from hil.sim.mil import RunResult, run_mil
from hil.sim.sil import FirmwareController, calibration_for
from hil.twin.backends import ECU_BACKENDS, FirmwareError
from hil.twin.calibration import CalibrationError
from plant.models import damper_for
from plant.scenario import load_scenario
from plant.vehicle import CONTROL_PERIOD_S, DEFAULT_SUBSTEPS

DEFAULT_OUT = Path("out/run")
#: The log formats ``--log-format`` adds to the candump log (``hil.logs.formats``).
EXTRA_LOG_FORMATS = ("asc", "blf", "mf4")
EXIT_VALID = 0
EXIT_INVALID = 3
ECU_RESTART_STATS = "ecu_stats_restart.json"
EPILOG = (
    "exit status: 0 complete and valid; 3 complete but NOT VALID (the run's own evidence - "
    "lost or foreign frames, missed deadlines, errors with no fault inserted, non-finite "
    "states - contradicts its numbers; summary.json lists why); 1 incomplete; 2 bad input."
)


def _log_formats(text: str) -> tuple[str, ...]:
    names = [n for n in text.split(",") if n]
    extra = [n for n in names if n != "candump"]
    unknown = [n for n in extra if n not in EXTRA_LOG_FORMATS]
    if not names or unknown:
        raise argparse.ArgumentTypeError(
            f"{text!r}: formats are candump, {', '.join(EXTRA_LOG_FORMATS)} (comma-separated)"
        )
    return tuple(dict.fromkeys(extra))


def _channel(text: str) -> str:
    try:
        return check_channel(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _epoch(text: str) -> float:
    try:
        return check_epoch(float(text))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _percent(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0.0 <= value <= 100.0:
        raise argparse.ArgumentTypeError(f"{text}: must be between 0 and 100")
    return value


def add_subparser(subparsers) -> None:
    parser = subparsers.add_parser(
        "run",
        help="HIL: plant and ECU as separate processes over CAN, candump log, report",
        description="For each scenario: the passive car offline, the semi-active car as a "
        "plant process and an ECU process talking over CAN (a private virtual bus of this "
        "run's own unless configured otherwise), logged in candump -L format; then the "
        "validity verdict and the report.",
        epilog=EPILOG,
    )
    parser.add_argument(
        "--scenario",
        default="all",
        help="roll, pitch, combined, all (default), a scenario TOML file, or several of them "
        "separated by commas (roll,pitch)",
    )
    parser.add_argument("--mode", choices=MODES, default="lockstep", help=MODES_HELP)
    parser.add_argument(
        "--ecu",
        choices=ECU_BACKENDS,
        default="python",
        help="the ECU's firmware: python (default), c (the C twin firmware_c/ as a host library, "
        "built with zig) or pil (the C twin built for Cortex-M4, run in the unicorn emulator)",
    )
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output directory ({DEFAULT_OUT})")
    parser.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SPEC",
        help="insert a fault (repeatable), KIND:TARGET@FROM-TO[,option=value...], e.g. "
        f"drop:ECU_DAMPER_CMD@2000-2050; kinds: {', '.join(KINDS)} (docs/faults.md); added to "
        "the scenario file's [[fault]] tables (default: none)",
    )
    parser.add_argument(
        "--log-format",
        type=_log_formats,
        default=(),
        metavar="FORMAT[,FORMAT...]",
        help="also write each scenario's log as asc, blf and/or mf4 (comma list, e.g. blf,mf4), "
        "converted from the candump log, which is always written and is the reference "
        "(default: candump only)",
    )
    parser.add_argument(
        "--channel",
        type=_channel,
        default=None,
        help="run on this shared udsbus channel (e.g. vcan0, so that can.logger can join) "
        "instead of a private bus (default: a private udsbus channel of this run)",
    )
    parser.add_argument(
        "--epoch",
        type=_epoch,
        default=EPOCH_S,
        metavar="SECONDS",
        help=f"lockstep: Unix time of tick 0 in the log (default {EPOCH_S:.0f}, 2008-01-01 UTC)",
    )
    add_model_arguments(parser)
    parser.add_argument(
        "--max-missed-pct",
        type=_percent,
        default=validity.DEADLINE_MISS_LIMIT_PCT,
        metavar="PCT",
        help="realtime: a run missing more deadlines (or getting more late commands) than this "
        f"share of its ticks is not valid (default {validity.DEADLINE_MISS_LIMIT_PCT:g} %%)",
    )
    parser.add_argument(
        "--quiet", action="store_true", help="no progress bar (it is drawn only on a terminal anyway)"
    )
    parser.set_defaults(func=_do_run)


def canonical_command(args) -> str:
    words = ["hil", "run"]
    if args.scenario != "all":
        words += ["--scenario", args.scenario]
    if args.mode != "lockstep":
        words += ["--mode", args.mode]
    if args.ecu != "python":
        words += ["--ecu", args.ecu]
    words += ["--out", str(args.out)]
    for spec in args.fault:
        words += ["--fault", spec]
    if args.log_format:
        words += ["--log-format", ",".join(args.log_format)]
    if args.channel is not None:
        words += ["--channel", args.channel]
    if args.epoch != EPOCH_S:
        words += ["--epoch", repr(args.epoch)]
    words += model_words(args)
    if args.max_missed_pct != validity.DEADLINE_MISS_LIMIT_PCT:
        words += ["--max-missed-pct", f"{args.max_missed_pct:g}"]
    return " ".join(shlex.quote(w) for w in words)


def trace_run(name: str, path: Path, model) -> RunResult:
    trace = read_trace(path)
    return RunResult(name, "semi_active", CONTROL_PERIOD_S, trace, np.zeros((trace.shape[0], 4)), model)


def _ticks(scenario) -> int:
    """The plant's ``n_ticks``: it integrates ticks 0 .. N-1 and publishes N + 1 sensor frames."""
    return scenario.n_ticks


def _faults(args, scenario) -> list:
    try:
        faults = faults_from_toml(scenario.faults, scenario.source) + parse_faults(args.fault)
        check_faults_in_run(faults, _ticks(scenario), scenario.source)
    except FaultSpecError as exc:
        raise CliError(str(exc)) from None
    return faults


def _reason(exc: BaseException) -> str:
    if isinstance(exc, Terminated):
        return "interrupted (SIGTERM)"
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted (Ctrl-C)"
    if isinstance(exc, OSError):
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        return f"cannot write the run's output{where}: {exc.strerror or exc}"
    if isinstance(exc, CliError):
        return str(exc)
    return f"internal error: {type(exc).__name__}: {exc}"


def _do_run(args) -> int:
    scenarios = [load_scenario(n) for n in scenario_names(args.scenario)]
    check_scenario_names((sc.name, sc.source) for sc in scenarios)
    faults_per_scenario = {sc.name: _faults(args, sc) for sc in scenarios}
    ensure_bus_available(args.channel)
    try:
        node_cpus()  # $HIL_NODE_CPUS refused before anything runs, not when the first scenario starts
    except CliError as exc:
        raise InputError(str(exc)) from None
    _check_ecu(args, scenarios)
    command = canonical_command(args)
    damper = damper_for(model_for(scenarios[0], args.model, args.supply_v))
    controller = f"firmware over CAN ({args.mode})"
    with OutputDir(args.out) as out:
        run_dirs = {sc.name: out.child(sc.name) for sc in scenarios}
        out.begin(*run_entries(run_dirs))
        summary = report.new_summary(command, controller, DEFAULT_SUBSTEPS, damper.coil_time_constant_s)
        summary["complete"] = False
        previous_sigterm = signal.signal(signal.SIGTERM, _raise_terminated)
        error: BaseException | None = None
        current = None
        total = sum(_expected_frames(sc) for sc in scenarios)
        bar = Progress(total, "hil run", quiet=args.quiet, unit="frame")
        try:
            for sc in scenarios:
                current = sc
                _run_scenario(args, sc, faults_per_scenario[sc.name], out.path, command, summary, bar)
            summary["complete"] = True
        except BaseException as exc:  # recorded in the summary, then raised again below
            error = exc
            summary["reason"] = _reason(exc)
            summary["incomplete_scenario"] = _partial(run_dirs[current.name]) if current else None
        finally:
            signal.signal(signal.SIGTERM, previous_sigterm)
            bar.close()
        try:
            _finish(summary, out)
        except OSError as exc:
            first = f"{summary['reason']}; " if error is not None else ""
            raise RunFailed(
                f"{first}cannot write {exc.filename or out.path}: {exc.strerror or exc}"
            ) from None
    if error is not None:
        if isinstance(error, KeyboardInterrupt):
            raise error
        if isinstance(error, (RunFailed, OSError, CliError)):
            raise RunFailed(f"{summary['reason']} (summary: {out.path / SUMMARY_NAME})") from None
        raise error
    return EXIT_VALID if summary["validity"]["valid"] else EXIT_INVALID


def _finish(summary: dict, out: OutputDir) -> None:
    """The verdict over all scenarios, ``summary.json``, ``report.md`` if complete, the manifest."""
    reasons = []
    checked: list[str] = []
    if not summary["complete"]:
        reasons.append(f"incomplete: {summary['reason']}")
    for name, block in summary["scenarios"].items():
        v = block.get("validity", {"reasons": [], "checked": []})
        reasons += [f"{name}: {r}" for r in v["reasons"]]
        checked += [c for c in v["checked"] if c not in checked]
    summary["validity"] = {"valid": not reasons, "reasons": reasons, "checked": checked}
    out_dir = out.path
    try:
        report.write_summary(summary, out_dir / SUMMARY_NAME)
        if summary["complete"]:
            report.write_report(summary, out_dir / REPORT_NAME)
    finally:
        out.finish()
    if not summary["complete"]:
        return  # the caller's one-line error names the cause and the summary
    for line in written_lines(out_dir, summary):
        print(line)
    if summary["validity"]["valid"]:
        print("verdict: valid")
    else:
        print(f"verdict: NOT VALID ({len(reasons)} reasons, exit status {EXIT_INVALID}):", file=sys.stderr)
        for r in reasons:
            print(f"  {r}", file=sys.stderr)


def written_lines(out_dir: Path, summary: dict) -> list[str]:
    """The closing lines: every file the run wrote, by where it is, and how to read its percentages."""
    lines = [f"wrote {out_dir / SUMMARY_NAME}, {out_dir / REPORT_NAME}"]
    figures_written = [f for block in summary["scenarios"].values() for f in block.get("figures", [])]
    if figures_written:
        lines.append(f"wrote {len(figures_written)} figures in {out_dir}: {', '.join(figures_written)}")
    for name in summary["scenarios"]:
        run_dir = out_dir / name
        files = sorted(p.name for p in run_dir.iterdir() if p.is_file()) if run_dir.is_dir() else []
        lines.append(f"wrote {len(files)} files in {run_dir}: {', '.join(files)}")
    lines.append(IMPROVEMENT_NOTE)
    return lines


def _check_ecu(args, scenarios) -> None:
    """Build (or find) each scenario's firmware before anything runs: a missing toolchain or
    calibration is one line and exit status 2, not a failed run."""
    for calibration in sorted({calibration_for_model(args.model or sc.model) for sc in scenarios}):
        try:
            prepare_ecu(args.ecu, calibration)
        except (FirmwareError, CalibrationError) as exc:
            raise CliError(str(exc)) from None


def _raise_terminated(signum, frame):
    raise Terminated()


def _partial(run_dir: Path) -> dict:
    """What an interrupted scenario left: its log's frame count and last sensor tick."""
    log = run_dir / "can.log"
    frames = 0
    last_tick = None
    if log.is_file():
        with open(log, encoding="ascii", errors="replace") as f:
            for line in f:  # the frames carry 16 bits of the tick: unwrap from the start
                frames += 1
                parts = line.split()
                if len(parts) >= 3 and parts[2].startswith("100##") and len(parts[2]) >= 14:
                    data = parts[2][6:]
                    last_tick = unwrap_tick(int(data[6:8] + data[4:6], 16), 16, last_tick)
    return {
        "scenario": run_dir.name,
        "log": str(log),
        "frames_logged": frames,
        "last_sensor_tick": last_tick,
    }


def _inspect_log(log: Path):
    """``(InspectReport, None)`` of the run's log, or ``(None, why)`` if it is not a readable log."""
    db = cantools.database.load_file(str(DBC_PATH))
    try:
        return inspect_frames(read_candump_log(log), db, log=str(log), dbc=str(DBC_PATH)), None
    except LogFormatError as exc:
        why = str(exc)
    foreign = _foreign_ids(log, db)
    if foreign:
        why += f"; it holds frames with identifiers not in the database: {', '.join(foreign)}"
    return None, why


def _foreign_ids(log: Path, db) -> list[str]:
    """Identifiers of a log's frames that the database does not define, line by line, order ignored."""
    known = {(m.frame_id, bool(m.is_extended_frame)) for m in db.messages}
    found: set[tuple[int, bool]] = set()
    with open(log, encoding="ascii", errors="replace") as f:
        for lineno, line in enumerate(f, start=1):
            try:
                frame = parse_candump_line(line.strip(), lineno, log)
            except LogFormatError:
                continue
            key = (frame.arbitration_id, frame.is_extended)
            if not frame.is_error and key not in known:
                found.add(key)
    return [f"0x{i:08X}" if ext else f"0x{i:03X}" for i, ext in sorted(found)]


def _read_json(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None


def scenario_validity(
    paths: dict, semi: RunResult, passive: RunResult, *, mode: str, faults: bool, limit_pct: float
) -> dict:
    """The ``validity`` block of one scenario from what its run recorded (:mod:`hil.analysis.validity`)."""
    plant = json.loads(Path(paths["stats"]).read_text())
    ecu_stats = Path(paths["ecu_stats"])
    candidates = (ecu_stats, ecu_stats.with_name(ECU_RESTART_STATS))
    ecu_runs = [s for s in map(_read_json, candidates) if s is not None]
    log_report, log_error = _inspect_log(Path(paths["log"]))
    sensors_sent = int(plant["ticks_done"]) + 1 if plant.get("complete") else None
    commands_sent = None
    if len(ecu_runs) == 1:
        ecu = ecu_runs[0]
        commands_sent = int(ecu.get("commands_sent", int(ecu["task_runs"]) - int(ecu.get("tx_errors", 0))))
    checked = []
    reasons = []
    if mode == "realtime":
        checked.append(f"realtime deadlines and late commands (limit {limit_pct:g} %)")
        reasons += validity.deadline_reasons(plant, limit_pct)
    if paths.get("hub") is not None:
        checked.append("frames dropped by the bus")
        reasons += validity.bus_drop_reasons(paths["hub"])
    checked.append("the log against the database (identifiers, lengths, error frames)")
    if not faults:
        checked.append("the log's E2E and frame counts against the senders'")
        checked.append("the nodes' error counters, ECU states and damper fail-safe")
    if log_report is None:
        reasons.append(f"the log cannot be checked: {log_error}")
    else:
        reasons += validity.log_reasons(
            log_report, faults=faults, sensors_sent=sensors_sent, commands_sent=commands_sent
        )
    reasons += validity.node_reasons(plant, ecu_runs, validity.ecu_states(paths["ecu_events"]), faults=faults)
    checked.append("the plant's damper and the ECU's calibration against the run's model")
    reasons += validity.calibration_reasons(ecu_runs, semi.model, plant.get("damper"))
    checked.append("finite states")
    reasons += validity.non_finite_reasons(semi.trace, "plant")
    reasons += validity.non_finite_reasons(passive.trace, "passive car's")
    block = validity.verdict(reasons)
    block["checked"] = checked
    return block


#: Frames per tick of a fault-free run, for the progress bar's estimate: a sensor frame and its
#: command every tick, PLANT_STATUS and ECU_STATUS every tenth.
FRAMES_PER_TICK = 2.2


def _run_scenario(args, sc, faults, out_dir, command, summary, bar) -> None:
    """One scenario: HIL semi-active run, passive MIL run, verdict and report block into ``summary``."""
    t0 = time.perf_counter()
    run_dir = out_dir / sc.name
    bar.set_description(f"hil run {sc.name} ({args.mode})")
    done = bar.bar.n

    def progress(frames, start=done):
        bar.update(start + frames - bar.bar.n)

    paths = run_hil(
        sc,
        run_dir,
        mode=args.mode,
        progress=progress,
        faults=faults,
        shared_channel=args.channel,
        epoch_s=args.epoch,
        model=args.model,
        supply_v=args.supply_v,
        ecu=args.ecu,
    )
    bar.update(done + _expected_frames(sc) - bar.bar.n)  # the estimate's share of this scenario, done
    model = model_for(sc, args.model, args.supply_v)
    damper = damper_for(model)
    logs = write_formats(paths["log"], args.log_format, run_dir) if args.log_format else []
    semi = trace_run(sc.name, paths["trace"], model)
    if semi.trace.shape[0] != _ticks(sc) + 1:
        raise CliError(f"{sc.name}: the truth trace is incomplete ({semi.trace.shape[0]} rows)")
    passive = run_mil(sc, PassiveController(), model=model)
    block = report.scenario_summary(passive, semi, damper)
    block["description"] = describe(sc)
    block["hil"] = hil_stats(paths["log"], paths["stats"], paths["ecu_stats"])
    block["hil"]["log"] = str(paths["log"].relative_to(out_dir))
    block["hil"]["logs"] = [str(p.relative_to(out_dir)) for p in (paths["log"], *logs)]
    block["hil"]["bus"] = paths["bus"]
    block["hil"]["hub"] = paths["hub"]
    block["validity"] = scenario_validity(
        paths, semi, passive, mode=args.mode, faults=bool(faults), limit_pct=args.max_missed_pct
    )
    if faults:
        clean = run_mil(
            sc, FirmwareController(calibration=calibration_for(model)), damper=damper, model=model
        )
        block["faults"] = fault_table(
            faults, paths, semi.trace, semi.trace.shape[0] - 1, block["semi_active"], run_metrics(clean)
        )
    block["figures"] = [
        figures.body_motion(passive, semi, out_dir, command).name,
        figures.current(semi, out_dir, command).name,
        figures.periodograms(passive, semi, out_dir, command).name,
        figures.hil_figure(block["hil"], sc.name, out_dir, command).name,
    ]
    summary["scenarios"][sc.name] = block
    imp = block["improvement_pct"]
    verdict = (
        "valid" if block["validity"]["valid"] else f"NOT VALID ({len(block['validity']['reasons'])} reasons)"
    )
    bar.write(
        f"{sc.name:>9}: heave {imp['heave']:+6.1f} %, jerk {imp['jerk']:+6.1f} %, "
        f"{block['hil']['frames_total']} frames, {verdict} ({time.perf_counter() - t0:.1f} s)"
    )


def _expected_frames(sc) -> int:
    return int(round(_ticks(sc) * FRAMES_PER_TICK))
