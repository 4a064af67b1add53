"""The ``hil`` command: one subcommand per module in :mod:`hil.cli`.

Only the subcommand named on the command line is imported (``hil inspect`` never loads
numpy, numba or matplotlib, which the simulation commands need): the full list is built
for ``hil --help`` and for a name that is not a subcommand.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from hil.errors import CliError

#: Subcommand modules, in help order. Each has ``add_subparser(subparsers)``.
SUBCOMMANDS = (
    "run",
    "sim",
    "sweep",
    "inspect",
    "convert",
    "replay",
    "calibrate",
    "vectors",
    "footprint",
    "busload",
    "bus",
    "fmu",
)


def package_version() -> str:
    """The installed distribution's version (``pyproject.toml``), or ``unknown`` when not installed."""
    from importlib import metadata

    try:
        return metadata.version("mr-suspension-hil")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser with every subcommand, or with ``only`` that one (what ``main`` runs)."""
    parser = argparse.ArgumentParser(
        prog="hil",
        description="HIL toolkit for semi-active (MR damper) suspension ECUs.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for name in SUBCOMMANDS if only is None else (only,):
        try:
            module = importlib.import_module(f"hil.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"hil.cli.{name}":
                continue
            raise
        module.add_subparser(subparsers)
    return parser


def discard_stdout() -> None:
    """Point stdout at /dev/null after its reader went away (BrokenPipeError).

    What is still buffered, and anything printed later, then goes nowhere instead of
    failing again at the interpreter's flush at exit ("Exception ignored ... BrokenPipeError").
    """
    try:
        stdout_fd = sys.stdout.fileno()
    except (AttributeError, ValueError, OSError):  # stdout replaced by an object without a file
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 -- lives until the interpreter exits
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, stdout_fd)
    finally:
        os.close(devnull)


def _is_scenario_error(exc: BaseException) -> bool:
    """A ``plant.scenario.ScenarioError``, checked without importing the plant (it may not be loaded).

    The plant imports nothing from the host tools, so its input error cannot be a
    :class:`~hil.errors.CliError`; it is the one input error of another package.
    """
    scenario = sys.modules.get("plant.scenario")
    return scenario is not None and isinstance(exc, scenario.ScenarioError)


def os_error_line(exc: OSError) -> str:
    """``PATH: reason`` of an ``OSError``: ``[Errno 21] Is a directory: 'x'`` reads ``x: Is a directory``."""
    if isinstance(exc, CliError) or not exc.strerror:
        return str(exc)
    where = f"{exc.filename}: " if exc.filename is not None else ""
    return f"{where}{exc.strerror}"


def error_line(exc: BaseException) -> tuple[str, int] | None:
    """``(message, exit status)`` of an exception that is the user's, not a bug; else ``None``.

    The user's: the project's errors (:class:`~hil.errors.CliError`, with their own exit
    status), a scenario file's (:class:`plant.scenario.ScenarioError`), and an ``OSError``
    (a file that cannot be read or written, a full disk). Anything else - a ``ValueError`` or
    ``KeyError`` raised by our own code - is a bug and keeps its traceback.
    """
    if isinstance(exc, CliError):
        message = os_error_line(exc) if isinstance(exc, OSError) else str(exc)
        return message, exc.exit_status
    if _is_scenario_error(exc):
        return str(exc), 2
    if isinstance(exc, OSError):
        return os_error_line(exc), 2
    return None


def one_line(text: str) -> str:
    """The first line of ``text`` (an error message is one line; a quoted file may bring more)."""
    lines = text.strip().splitlines()
    return lines[0] if lines else text


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    named = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(named if named in SUBCOMMANDS else None)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:
        # stdout piped into e.g. head, which exited: end quietly with status 0, as
        # coreutils do (before OSError, of which BrokenPipeError is a subclass)
        discard_stdout()
        return 0
    except KeyboardInterrupt:
        print(f"hil {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        known = error_line(exc)
        if known is None:
            raise  # a bug: the traceback is what a report of it needs
        message, status = known
        print(f"hil {args.command}: error: {one_line(message)}", file=sys.stderr)
        return status


if __name__ == "__main__":
    sys.exit(main())
