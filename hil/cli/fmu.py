"""``hil fmu``: export the plant as an FMI 2.0 co-simulation FMU (``DIR/MRSuspensionPlant.fmu``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.errors import CliError

#: The plant models (``plant.models.MODELS``), named here so that ``hil --help`` loads no plant.
MODEL_CHOICES = ("paper", "vehicle")


def _do_fmu(args: argparse.Namespace) -> int:
    from hil.files import write_atomic
    from hil.fmu.export import export_fmu  # imported when used: keeps ``hil --help`` fast
    from hil.fmu.variables import markdown_table
    from plant.scenario import ScenarioError

    if args.variables_table is not None and not args.variables_table.parent.is_dir():
        raise CliError(f"--variables-table: no such directory: {args.variables_table.parent}")
    try:
        exported = export_fmu(args.out, model=args.model, scenario=args.scenario)
    except ScenarioError as exc:
        raise CliError(str(exc)) from None
    print(
        f"wrote {exported.path} (model {exported.model}, scenario {exported.scenario}, "
        f"{exported.n_variables} variables)"
    )
    if args.variables_table is not None:
        write_atomic(args.variables_table, markdown_table(exported.model_description))
        print(f"wrote {args.variables_table}")
    return 0


def add_subparser(subparsers) -> argparse.ArgumentParser:
    """Register the ``fmu`` subcommand on an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "fmu",
        help="export the plant as an FMI 2.0 co-simulation FMU",
        description="Export the plant (7-DOF car, MR dampers, one scenario's road) as "
        "DIR/MRSuspensionPlant.fmu, an FMI 2.0 co-simulation FMU built with pythonfmu: coil "
        "current commands in, sensors and truth out, 1 ms steps (docs/fmu.md). Running it "
        "needs a Python with this package installed.",
    )
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument(
        "--model",
        choices=MODEL_CHOICES,
        default=None,
        help="plant model (default: the scenario's, paper for the built-in ones)",
    )
    parser.add_argument(
        "--scenario",
        default="roll",
        help="roll (default), pitch, combined or a path to a scenario TOML file; embedded in the FMU",
    )
    parser.add_argument(
        "--variables-table",
        type=Path,
        default=None,
        metavar="FILE",
        help="also write the FMU's variables as a Markdown table (docs/fmu_variables.md)",
    )
    parser.set_defaults(func=_do_fmu)
    return parser
