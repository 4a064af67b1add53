"""``hil sim``: offline MIL runs, passive and semi-active, per scenario; writes summary, report, figures."""

from __future__ import annotations

import shlex
import time
from pathlib import Path

from hil.analysis import report
from hil.analysis.describe import describe
from hil.analysis.sensitivity import VARIANTS, sensitivity
from hil.cli.outdir import REPORT_NAME, SUMMARY_NAME, check_scenario_names
from hil.control.family import CONTROLLERS as FAMILY
from hil.control.reference import PassiveController, SkyhookReference
from hil.errors import CliError
from hil.progress import Progress
from hil.sim.mil import run_mil
from plant.models import PAPER
from plant.mr_damper import MRDamper
from plant.scenario import BUILTIN_SCENARIOS, load_scenario
from plant.vehicle import DEFAULT_SUBSTEPS

DEFAULT_OUT = Path("out/sim")
#: The plant models (``plant.models.MODELS``), named here so that ``hil --help`` loads no plant.
MODEL_CHOICES = ("paper", "vehicle")
#: ``reference`` (the paper's modified skyhook in float64), ``firmware`` (the integer firmware,
#: SIL) and the float laws of the family (``hil.control.family.CONTROLLERS``).
CONTROLLERS = ("reference", "firmware", *(n for n in FAMILY if n != "skyhook_modified"))


def add_subparser(subparsers) -> None:
    parser = subparsers.add_parser(
        "sim",
        help="offline MIL run of passive and semi-active cars over the paper's tests",
        description="Run passive (OE dampers) and semi-active (MR dampers, modified skyhook "
        "and current generator) for each scenario and write DIR/summary.json, DIR/report.md "
        "and PNG figures.",
    )
    parser.add_argument(
        "--scenario",
        default="all",
        help="roll, pitch, combined, all (default) or a path to a scenario TOML file; "
        "repeat with commas: roll,pitch",
    )
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output directory ({DEFAULT_OUT})")
    parser.add_argument(
        "--substeps",
        type=int,
        default=DEFAULT_SUBSTEPS,
        help=f"RK4 sub-steps per 1 ms period (default: {DEFAULT_SUBSTEPS})",
    )
    parser.add_argument(
        "--controller",
        choices=CONTROLLERS,
        default="reference",
        help="semi-active controller: reference, the paper's modified skyhook in float64 "
        "(default); firmware, the integer firmware behind a simulated bus (SIL); or one of the "
        "float laws of docs/model.md, 'Controller family', through the same current generator",
    )
    add_model_arguments(parser)
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument(
        "--no-sensitivity", action="store_true", help="skip the sensitivity runs of the report"
    )
    parser.add_argument(
        "--quiet", action="store_true", help="no progress bar (it is drawn only on a terminal anyway)"
    )
    parser.set_defaults(func=_do_sim)


def add_model_arguments(parser) -> None:
    """``--model`` and ``--supply-v``, shared by ``hil sim`` and ``hil run``."""
    parser.add_argument(
        "--model",
        choices=MODEL_CHOICES,
        default=None,
        help="plant model: paper (the paper's car) or vehicle (lift-off and enveloping tyre, end "
        "stops, coil on a 12 V driver; docs/model.md); default: each scenario's own (paper for the "
        "built-ins)",
    )
    parser.add_argument(
        "--supply-v",
        type=float,
        default=None,
        metavar="V",
        help="supply voltage of the coil driver of a model that has one (vehicle: 12 V by default)",
    )


def model_words(args) -> list[str]:
    """The ``--model`` / ``--supply-v`` words of a canonical command line."""
    words = [] if args.model is None else ["--model", args.model]
    return words + ([] if args.supply_v is None else ["--supply-v", f"{args.supply_v:g}"])


#: Highest coil supply voltage accepted (V): a 48 V vehicle system's upper limit, rounded up.
SUPPLY_MAX_V = 60.0


def model_for(scenario, name: str | None, supply_v: float | None):
    """The plant model of a run: ``name`` or the scenario's, on ``supply_v`` volts if given."""
    from plant.models import get_model  # imported when used: keeps ``hil --help`` fast

    model = get_model(scenario.model if name is None else name)
    if supply_v is None:
        return model
    if model.coil is None:
        raise CliError(f"--supply-v: the {model.name} model has no coil driver (use --model vehicle)")
    if not 0.0 < supply_v <= SUPPLY_MAX_V:
        raise CliError(f"--supply-v: {supply_v:g} V is outside 0 .. {SUPPLY_MAX_V:g} V")
    return model.with_supply(supply_v)


def scenario_names(spec: str) -> list[str]:
    if spec == "all":
        return list(BUILTIN_SCENARIOS)
    names = [s for s in spec.split(",") if s]
    if not names:
        raise CliError("--scenario: empty")
    return names


def canonical_command(args) -> str:
    """The command line that reproduces this run (written into the report and figures)."""
    words = ["hil", "sim"]
    if args.scenario != "all":
        words += ["--scenario", args.scenario]
    words += ["--out", str(args.out)]
    if args.substeps != DEFAULT_SUBSTEPS:
        words += ["--substeps", str(args.substeps)]
    if args.controller != "reference":
        words += ["--controller", args.controller]
    words += model_words(args)
    words += ["--no-figures"] if args.no_figures else []
    words += ["--no-sensitivity"] if args.no_sensitivity else []
    return " ".join(shlex.quote(w) for w in words)


class _Dampers:
    """One :class:`~plant.mr_damper.MRDamper` per damper design of the run's models."""

    def __init__(self) -> None:
        self._by_design: dict = {}

    def of(self, model):
        if model.damper not in self._by_design:
            self._by_design[model.damper] = MRDamper.from_design(model.damper)
        return self._by_design[model.damper]


def _firmware_calibration(model) -> str:
    """The committed firmware calibration of ``model``'s damper (refused for a custom damper)."""
    from hil.sim.sil import SilError, calibration_for  # imported when used

    try:
        return calibration_for(model)
    except SilError as exc:
        raise CliError(f"--controller firmware: {exc}") from exc


def _semi_controller(controller: str, damper, model):
    """The semi-active controller of a run: the float reference on ``damper``'s map, or the
    firmware built with the calibration of ``model``'s damper."""
    if controller == "firmware":
        from hil.sim.sil import FirmwareController  # imported when used

        return FirmwareController(calibration=_firmware_calibration(model))
    if controller in FAMILY:
        return FAMILY[controller](damper.characteristic_curves())
    return SkyhookReference(damper.characteristic_curves())


def _steps(args, model) -> int:
    """Progress steps of one scenario: runs, sensitivity variants, the figures."""
    steps = 2 + (args.controller == "firmware") + 2 * (model.name != "paper") + (not args.no_figures)
    if not args.no_sensitivity and args.controller not in FAMILY:
        steps += len(VARIANTS)
    return steps


def _scenario(args, sc, model, dampers, out_dir: Path, command: str, bar) -> dict:
    """Passive and semi-active runs of one scenario and everything beside them: its summary block."""
    damper = dampers.of(model)
    semi_ctrl = _semi_controller(args.controller, damper, model)
    passive = run_mil(sc, PassiveController(), n_substeps=args.substeps, model=model)
    semi = run_mil(sc, semi_ctrl, damper=damper, n_substeps=args.substeps, model=model)
    bar.update(2)
    block = report.scenario_summary(passive, semi, damper)
    if args.controller == "firmware":
        ref_ctrl = SkyhookReference(damper.characteristic_curves())
        ref = run_mil(sc, ref_ctrl, damper=damper, n_substeps=args.substeps, model=model)
        block["reference_comparison"] = report.reference_comparison(
            block, report.scenario_summary(passive, ref)
        )
        bar.update()
    if semi.model.name != "paper":  # the paper model beside it: its own damper and map, same road
        paper = dampers.of(PAPER)
        paper_ctrl = _semi_controller(args.controller, paper, PAPER)
        paper_passive = run_mil(sc, PassiveController(), n_substeps=args.substeps, model=PAPER)
        paper_semi = run_mil(sc, paper_ctrl, damper=paper, n_substeps=args.substeps, model=PAPER)
        block["paper_model"] = report.scenario_summary(paper_passive, paper_semi)["improvement_pct"]
        bar.update(2)
    block["description"] = describe(sc)
    block["source"] = sc.source
    if args.controller in FAMILY:
        block["sensitivity_skipped"] = (
            f"they vary the paper's modified skyhook, not the `{args.controller}` law of this run"
        )
    elif not args.no_sensitivity:
        block["sensitivity"] = sensitivity(sc, damper, model=model, progress=bar.update)
    if not args.no_figures:
        block["figures"] = report.write_figures(passive, semi, out_dir, command)
        bar.update()
    return block


def _do_sim(args) -> int:
    if args.substeps < 1:
        raise CliError(f"--substeps: must be >= 1, got {args.substeps}")
    scenarios = [load_scenario(name) for name in scenario_names(args.scenario)]
    check_scenario_names((sc.name, sc.source) for sc in scenarios)
    out_dir: Path = args.out
    out_dir.mkdir(parents=True, exist_ok=True)
    command = canonical_command(args)
    models = {sc.name: model_for(sc, args.model, args.supply_v) for sc in scenarios}
    if args.controller == "firmware":
        for model in models.values():
            _firmware_calibration(model)  # a custom damper has none: refused before any run
    dampers = _Dampers()
    first = dampers.of(next(iter(models.values())))
    summary = report.new_summary(command, args.controller, args.substeps, first.coil_time_constant_s)
    total = sum(_steps(args, models[sc.name]) for sc in scenarios)
    with Progress(total, "hil sim", quiet=args.quiet) as bar:
        for sc in scenarios:
            bar.set_description(f"hil sim {sc.name}")
            t0 = time.perf_counter()
            block = _scenario(args, sc, models[sc.name], dampers, out_dir, command, bar)
            summary["scenarios"][sc.name] = block
            imp = block["improvement_pct"]
            bar.write(
                f"{sc.name:>9}: heave {imp['heave']:+6.1f} %, jerk {imp['jerk']:+6.1f} %, "
                f"accel {imp['body_accel']:+6.1f} %, max current "
                f"{block['semi_active']['current_a']['max']:.3f} A  ({time.perf_counter() - t0:.1f} s)"
            )
    report.write_summary(summary, out_dir / SUMMARY_NAME)
    report.write_report(summary, out_dir / REPORT_NAME)
    for line in written_lines(out_dir, summary):
        print(line)
    return 0


def written_lines(out_dir: Path, summary: dict) -> list[str]:
    """The closing lines: every file the run wrote, grouped, and how to read its percentages."""
    figures = [f for block in summary["scenarios"].values() for f in block.get("figures", [])]
    lines = [f"wrote {out_dir / SUMMARY_NAME}, {out_dir / REPORT_NAME}"]
    if figures:
        lines.append(f"wrote {len(figures)} figures in {out_dir}: {', '.join(figures)}")
    lines.append(IMPROVEMENT_NOTE)
    return lines


#: How every improvement percentage of the command line and the report reads.
IMPROVEMENT_NOTE = (
    "improvement % = 100 (passive RMS - semi-active RMS) / passive RMS: positive means the "
    "semi-active car is better (smaller), negative worse"
)
