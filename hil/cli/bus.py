"""``hil bus``: run the udsbus hub of a channel in the foreground, or query a running one."""

from __future__ import annotations

import argparse
import math

from hil.errors import InputError


def _do_bus(args: argparse.Namespace) -> int:
    from hil.bus.udsbus import hub  # imported when used: keeps ``hil --help`` fast
    from hil.bus.udsbus.paths import check_channel

    try:
        check_channel(args.channel)
    except ValueError as exc:  # refused here, as every other input: hil bus: error: ..., status 2
        raise InputError(str(exc)) from None
    return hub.run(args)


def add_subparser(subparsers) -> argparse.ArgumentParser:
    """Register the ``bus`` subcommand on an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "bus",
        help="run the virtual CAN FD bus hub (udsbus) of a channel",
        description="Relay CAN (FD) frames between the processes that open "
        "can.Bus(interface='udsbus', channel=CHANNEL). Clients start a hub by themselves "
        "when none runs, and such a hub exits 2 s after its last client; started here it runs "
        "in the foreground, logging to stderr, until interrupted (Ctrl-C, SIGTERM) or, with "
        "--idle-s S, S seconds after its last client. --stats prints a running hub's "
        "statistics as JSON.",
    )
    from hil.bus.udsbus import hub  # imported once the command is named, not to list it

    hub.add_arguments(parser)
    for action in parser._actions:  # the foreground hub runs until interrupted
        if action.dest == "idle_s":
            action.default = math.inf
            action.help = "exit after this many seconds without clients (default: never, 'inf')"
    parser.set_defaults(func=_do_bus)
    return parser
