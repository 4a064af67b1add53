"""``hil busload``: print the worst-case bus load of the CAN database."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.bus import dbc
from hil.bus.dbc import DBC_PATH
from hil.bus.load import (
    SENSING_SET_DEFAULT,
    SENSING_SETS,
    BusLoadError,
    bus_load,
    custom_diag_cases,
    format_diag_report,
    format_report,
)
from hil.errors import CliError


def _do_busload(args: argparse.Namespace) -> int:
    import cantools  # imported when used: keeps ``hil --help`` fast

    if not Path(args.dbc).is_file():
        raise CliError(f"no such database file: {args.dbc}")
    try:
        # the shipped database is the one every host tool shares; another is read by its
        # extension (a KCD, ARXML or SYM database too)
        db = dbc.database() if Path(args.dbc) == DBC_PATH else cantools.database.load_file(str(args.dbc))
        report = bus_load(db, sensing=args.sensing)
        # the diagnostic and calibration cases, for a database that has their frames
        custom = custom_diag_cases(
            db,
            uds_size=args.uds_size,
            st_min_ms=args.st_min,
            daq_odts=args.daq_odts,
            daq_period_ms=args.daq_period,
        )
        diag = format_diag_report(db, report, custom or None) if report.event_driven else ""
    except (cantools.database.UnsupportedDatabaseFormatError, BusLoadError, ValueError) as exc:
        # ValueError: an extension cantools does not know, text that is not UTF-8
        raise CliError(f"{args.dbc}: {exc}") from None
    print(f"Database: {args.dbc}")
    print(format_report(report))
    if diag:
        print()
        print(diag)
    return 0


def add_subparser(subparsers) -> argparse.ArgumentParser:
    """Register the ``busload`` subcommand on an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "busload",
        help="worst-case CAN FD bus load of the database",
        description="Compute the worst-case bus load (bit stuffing counted) of every "
        "cyclic message of a DBC at its stated bit rates, and the total, for one sensing set "
        '(the messages whose SensingSet attribute is "all" or that set; a database without '
        "the attribute: every message); then, for a database with diagnostic and calibration "
        "frames (PayloadProtocol UDS or XCP), what a long UDS response and an XCP DAQ list add.",
    )
    parser.add_argument(
        "--dbc",
        type=Path,
        default=DBC_PATH,
        help=f"database file (default: {DBC_PATH})",
    )
    parser.add_argument(
        "--sensing",
        choices=SENSING_SETS,
        default=SENSING_SET_DEFAULT,
        help="sensing set: ideal (PLANT_SENSORS, the plant's exact velocities) or production "
        f"(PLANT_CHASSIS_SENSORS, the car's sensors); default: {SENSING_SET_DEFAULT}",
    )
    parser.add_argument(
        "--uds-size",
        type=int,
        metavar="BYTES",
        help="diagnostic case in place of the defaults: a UDS response of BYTES (1..4095), at --st-min",
    )
    parser.add_argument(
        "--st-min",
        type=int,
        default=0,
        metavar="MS",
        help="the STmin of --uds-size in ms, 0..127 (default 0: back to back; else one "
        "consecutive frame every MS)",
    )
    parser.add_argument(
        "--daq-odts",
        type=int,
        metavar="N",
        help="diagnostic case in place of the defaults: an XCP DAQ list of N ODTs (1..252) of "
        "64-byte DTOs, every --daq-period",
    )
    parser.add_argument(
        "--daq-period",
        type=float,
        default=1.0,
        metavar="MS",
        help="the period of --daq-odts in ms (default 1)",
    )
    parser.set_defaults(func=_do_busload)
    return parser
