"""The files shipped beside the code: the CAN database ``dbc/`` and the C twin's sources ``firmware_c/``.

In a checkout, and in an editable install (``pip install -e .``), they are the repository's
top-level ``dbc/`` and ``firmware_c/``. A wheel carries the same files as package data under
``hil/_data/`` (copied there by the build step in ``setup.py``), read with
:mod:`importlib.resources`. :func:`shipped_path` is the one place that knows both: the copy
that came with the ``hil`` package being run if there is one, else the checkout's.

It returns a real file-system path, since cantools and zig take paths: when the package is
imported from a zip archive, the directory is extracted once per process into a temporary
directory removed at exit.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import sys
import tempfile
from importlib import resources
from pathlib import Path

PACKAGE = "hil"
#: Where a wheel keeps the shipped directories, inside :data:`PACKAGE` (setup.py writes them).
DATA_DIR = "_data"
#: The repository's top-level directories that a wheel ships.
SHIPPED = ("dbc", "firmware_c")

_extracted = contextlib.ExitStack()
atexit.register(_extracted.close)


def checkout_dir() -> Path:
    """The directory holding the ``hil`` package: a checkout's root, or site-packages."""
    return Path(__file__).resolve().parent.parent


def _copy_tree(source, dest: Path) -> None:
    """Copy a :class:`importlib.resources.abc.Traversable` directory into ``dest``."""
    dest.mkdir(parents=True, exist_ok=True)
    for item in source.iterdir():
        if item.is_dir():
            _copy_tree(item, dest / item.name)
        else:
            (dest / item.name).write_bytes(item.read_bytes())


@functools.cache
def shipped_path(name: str) -> Path:
    """The real path of the shipped directory ``name`` (one of :data:`SHIPPED`)."""
    if name not in SHIPPED:
        raise ValueError(f"{name!r} is not shipped with the package (one of {', '.join(SHIPPED)})")
    packaged = resources.files(PACKAGE) / DATA_DIR / name
    if not packaged.is_dir():  # a checkout or an editable install: the repository's directory
        return checkout_dir() / name
    if isinstance(packaged, Path):  # an installed wheel: a directory on disk
        return packaged
    if sys.version_info >= (3, 12):  # as_file extracts directories from 3.12 on
        return _extracted.enter_context(resources.as_file(packaged))
    tmp = Path(_extracted.enter_context(tempfile.TemporaryDirectory(prefix="mr-suspension-hil-")))
    _copy_tree(packaged, tmp / name)
    return tmp / name
