"""``hil a2l``: write the ECU's A2L (ASAP2 1.71) from the firmware's description of its memory."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.errors import CliError


def _do_a2l(args: argparse.Namespace) -> int:
    from hil.files import check_output, write_atomic
    from hil.port.a2l import a2l_text, written_by_us
    from hil.twin.calibration import load_calibration

    out = Path(args.out)
    check_output(out)
    if not written_by_us(out):
        raise CliError(f"{out}: exists and was not written by hil a2l (not overwritten)")
    calibration = load_calibration(args.calibration)
    write_atomic(out, a2l_text(calibration.block, calibration.name))
    print(f"wrote {out} (calibration {calibration.name})")
    return 0


def add_subparser(subparsers) -> argparse.ArgumentParser:
    """Register the ``a2l`` subcommand on an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "a2l",
        help="write the ECU's A2L file (measurements, calibration, XCP on CAN FD)",
        description="Write the A2L (ASAM MCD-2 MC, ASAP2 1.71) of the ECU: a MEASUREMENT per field "
        "of ecu_state_t, a CHARACTERISTIC per field of the calibration block (the damper map as a "
        "MAP on its axes), their COMPU_METHODs, the calibration segment's reference and working "
        "pages and the XCP on CAN FD parameters, at the Cortex-M4 target's fixed addresses "
        "(firmware_py/xcp_map.py). The committed dbc/ecu.a2l is this for the paper calibration. "
        "A file that exists and was not written by hil a2l is not overwritten.",
    )
    parser.add_argument("--out", required=True, help="the A2L file to write")
    parser.add_argument(
        "--calibration",
        default="paper",
        help="the calibration whose map axes the file describes: paper (default), vehicle, or a "
        "generated PATH.py (hil calibrate)",
    )
    parser.set_defaults(func=_do_a2l)
    return parser
