"""Errors of the host tools that reach the user as one line and exit status 2."""

from __future__ import annotations


class CliError(Exception):
    """A user-facing error: bad arguments or input. Printed as one line, exit status 2."""

    exit_status = 2


class DamagedFileError(CliError):
    """A log file or CAN database that is damaged or not of its format: one line, exit status 2.

    The log readers of :mod:`hil.logs` raise it (:class:`hil.logs.candump.LogFormatError`
    is one), and so does loading a database (:func:`hil.bus.load.load_database`), so every
    command that reads a log or a database gives the one-line error without catching it.
    Its message names the file, and where in it the damage is (a line, a frame, an offset).
    """


class RunFailed(CliError):
    """A run that could not complete (a node failed or was killed): one line, exit status 1."""

    exit_status = 1


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C so that every ``finally`` runs and no child is left."""
