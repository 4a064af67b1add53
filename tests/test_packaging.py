"""Package metadata: an SPDX licence the build backend takes without a deprecation warning, a version."""

from __future__ import annotations

import subprocess
import sys
from importlib import metadata
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent


def test_the_licence_is_an_spdx_string_with_a_backend_that_reads_it():
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert pyproject["project"]["license"] == "MIT"  # a TABLE is deprecated since setuptools 77
    requires = pyproject["build-system"]["requires"]
    assert "setuptools>=77" in requires  # the first setuptools that reads an SPDX string (PEP 639)
    assert "MIT License" in (ROOT / "LICENSE").read_text().splitlines()[0]


def test_hil_version_prints_the_installed_version():
    proc = subprocess.run(
        [sys.executable, "-m", "hil", "--version"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"hil {metadata.version('mr-suspension-hil')}"
