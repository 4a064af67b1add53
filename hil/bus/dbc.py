"""Location of the bus database ``dbc/suspension.dbc`` shipped with the project."""

from __future__ import annotations

from pathlib import Path

from hil.data import shipped_path

DBC_NAME = "suspension.dbc"


def dbc_path() -> Path:
    """The bus database: the checkout's ``dbc/suspension.dbc``, or the copy a wheel installed
    (:func:`hil.data.shipped_path`)."""
    return shipped_path("dbc") / DBC_NAME


#: :func:`dbc_path`, for the modules that name it as a default.
DBC_PATH = dbc_path()
