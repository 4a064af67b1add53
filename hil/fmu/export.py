"""``hil fmu``'s export: the plant as ``MRSuspensionPlant.fmu``, built by pythonfmu, made reproducible.

pythonfmu's builder (``FmuBuilder.build_FMU``, what ``pythonfmu build -f script.py [project
files]`` runs) packs the slave script (:mod:`hil.fmu.slave`, as
``resources/mr_suspension_plant.py``), the project files beside it
(``resources/mr_suspension_plant.json``: model, scenario, package version, sources
fingerprint; ``resources/scenario.toml``: the scenario's text), its own runtime
(``resources/pythonfmu/``) and its prebuilt binaries (``binaries/linux64``,
``binaries/win64``). Its archive differs between two exports of the same thing: its
modelDescription.xml has a generationDateAndTime and a random GUID (the slave's ``to_xml``
leaves the date out and derives the GUID from the content), and its zip entries carry
file times and the file system's order. :func:`normalise_zip` rewrites the archive with
the entries sorted, every time 1980-01-01 00:00, the same permissions, deflated: two
exports of one scenario and model from the same sources are byte-identical.
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from hil.files import write_bytes_atomic
from hil.fmu import slave as slave_module
from hil.fmu.variables import FMU_FILE_NAME, variables
from plant.scenario import BUILTIN_SCENARIOS, ScenarioError, load_scenario

#: The script's name inside the FMU (its module name in the importing Python).
SCRIPT_NAME = "mr_suspension_plant.py"
#: Zip entry time of every file of the FMU (the zip format's earliest).
ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)
_FILE_MODE = 0o644


@dataclass(frozen=True)
class Exported:
    """What :func:`export_fmu` wrote."""

    path: Path
    model: str
    scenario: str
    n_variables: int
    model_description: bytes


def _package_version() -> str | None:
    from importlib import metadata

    try:
        return metadata.version("mr-suspension-hil")
    except metadata.PackageNotFoundError:  # running from a source tree that is not installed
        return None


def scenario_text(name_or_path: str) -> str:
    """The TOML text of a built-in scenario or a scenario file (validated by ``load_scenario`` first)."""
    if name_or_path in BUILTIN_SCENARIOS:
        return resources.files("plant.scenarios").joinpath(f"{name_or_path}.toml").read_text(encoding="utf-8")
    try:
        return Path(name_or_path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:  # the file changed since load_scenario read it
        raise ScenarioError(f"scenario {name_or_path}: cannot read ({exc})") from None


def normalise_zip(src: Path, dst: Path) -> None:
    """Rewrite the archive ``src`` as ``dst``: entries sorted (modelDescription.xml first), fixed times."""
    with zipfile.ZipFile(src) as zin:
        names = sorted(zin.namelist(), key=lambda n: (n != "modelDescription.xml", n))
        with zipfile.ZipFile(dst, "w") as zout:
            for name in names:
                info = zipfile.ZipInfo(name, date_time=ZIP_EPOCH)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.create_system = 3  # unix, so the permissions below are read as such
                info.external_attr = _FILE_MODE << 16
                zout.writestr(info, zin.read(name), compresslevel=9)


def export_fmu(out_dir: Path, *, model: str | None = None, scenario: str = "roll") -> Exported:
    """Export the plant on ``scenario`` with ``model`` (default: the scenario's) into ``out_dir``.

    Raises :class:`plant.scenario.ScenarioError` for a scenario that does not load and
    ``ValueError`` for an unknown model.
    """
    from pythonfmu import FmuBuilder

    sc = load_scenario(scenario)
    text = scenario_text(scenario)  # read before anything is written
    model_name = model if model is not None else (sc.model if isinstance(sc.model, str) else sc.model.name)
    variables(model_name, sc.name)  # checks the model's name
    config = {
        "format": slave_module.CONFIG_FORMAT,
        "model": model_name,
        "scenario": sc.name,
        "duration_s": sc.duration_s,
        "package_version": _package_version(),
        "sources_sha256": slave_module.sources_fingerprint(),
    }
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="hil-fmu-") as tmp:
        src = Path(tmp) / "src"
        src.mkdir()
        script = src / SCRIPT_NAME
        shutil.copyfile(slave_module.__file__, script)
        (src / slave_module.CONFIG_FILE).write_text(json.dumps(config, indent=1, sort_keys=True) + "\n")
        (src / slave_module.SCENARIO_FILE).write_text(text, encoding="utf-8")
        built = Path(tmp) / "build"
        path_before = list(sys.path)
        try:
            fmu = FmuBuilder.build_FMU(
                script,
                dest=built,
                project_files=[src / slave_module.CONFIG_FILE, src / slave_module.SCENARIO_FILE],
            )
        finally:  # the builder imports the script from its folder: leave no trace of it
            sys.path[:] = path_before
            sys.modules.pop(script.stem, None)
        normalised = Path(tmp) / FMU_FILE_NAME
        normalise_zip(fmu, normalised)
        data = normalised.read_bytes()
        with zipfile.ZipFile(normalised) as z:
            description = z.read("modelDescription.xml")
    target = out_dir / FMU_FILE_NAME
    write_bytes_atomic(target, data)
    return Exported(target, model_name, sc.name, len(variables(model_name, sc.name)), description)
