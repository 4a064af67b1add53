"""The build step of the package (its metadata is in pyproject.toml): the repository's
top-level ``dbc/`` and ``firmware_c/`` go into the wheel as package data under ``hil/_data/``,
where :func:`hil.data.shipped_path` finds them. An editable install reads the checkout's own
directories instead, so it copies nothing."""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
#: Shipped directory -> the file patterns it ships (every file git tracks there).
SHIPPED = {"dbc": ("*.dbc", "*.a2l"), "firmware_c": ("*.c", "*.h", "*.ld", "*.md")}
DATA_DIR = Path("hil", "_data")  # hil.data.DATA_DIR inside hil.data.PACKAGE


class BuildPyWithData(build_py):
    """``build_py`` that also copies the shipped directories into the build tree."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        for name, patterns in SHIPPED.items():
            for source in sorted({p for pattern in patterns for p in (ROOT / name).rglob(pattern)}):
                target = Path(self.build_lib, DATA_DIR, source.relative_to(ROOT))
                self.mkpath(str(target.parent))
                self.copy_file(str(source), str(target))


setup(cmdclass={"build_py": BuildPyWithData})
