"""The firmware an ECU node runs: ``python``, ``c`` (host library) or ``pil`` (Cortex-M4 in unicorn).

:func:`open_firmware` returns an object with the interface the node steps each tick:
``ecu_init() -> state``, ``ecu_step(state, rx_frames) -> tx_frames`` (frames as
``[(can_id, bytes)]``), ``name``, ``calibration`` (a :class:`~hil.twin.calibration.Calibration`),
``rx_capacity`` (frames one step takes at most; None: no limit of its own) and ``close()``.
The state has the field names of ``firmware_py.ecu.EcuState`` in every backend (a ctypes
``ecu_state_t`` for the C ones), so the node reads its state and counters the same way.

* ``python``: ``firmware_py.ecu``; another calibration than ``firmware_py/calibration.py``
  is installed with :func:`~hil.twin.calibration.built_with` for the backend's lifetime
  (the node's process runs one firmware).
* ``c``: ``firmware_c/`` built for the host with zig (:mod:`hil.twin.build`) from the
  calibration's C directory, loaded with ctypes.
* ``pil``: the same sources built for Cortex-M4 with the PIL harness, run instruction by
  instruction in unicorn (:mod:`hil.twin.pil`); its harness takes 16 frames per step.

Before the first step the C backends' ``CAL_VELOCITY_RAW``, ``CAL_CURRENT_MA`` and
``CAL_FORCE_MN`` are read back from the library (or the ELF) and compared with the Python
module's: a C calibration generated from another map than the module is refused
(:class:`FirmwareError`), never run. The scalars (gains, limits, state-machine constants)
are ``#define`` and cannot be read back; they come from the same generator
(``hil.port.calibration_c``), which ``tests/test_c_twin.py`` checks for staleness.
"""

from __future__ import annotations

import contextlib
import ctypes
from pathlib import Path

from hil.twin.build import BuildError, default_build_dir, load_host, zig_missing_reason
from hil.twin.calibration import Calibration, built_with, calibration_values

ECU_BACKENDS = ("python", "c", "pil")
DEFAULT_BACKEND = "python"
#: (name, ctypes element) of the tables compared with the Python module's.
CHECKED_TABLES = (
    ("CAL_VELOCITY_RAW", ctypes.c_int16),
    ("CAL_CURRENT_MA", ctypes.c_uint16),
    ("CAL_FORCE_MN", ctypes.c_int32),
)


class FirmwareError(RuntimeError):
    """A backend cannot run: toolchain missing, build failed, calibration refused (one line)."""


class PythonFirmware:
    """``firmware_py`` with the calibration ``calibration``."""

    name = "python"
    rx_capacity = None

    def __init__(self, calibration: Calibration) -> None:
        self.calibration = calibration
        self._stack = contextlib.ExitStack()
        if not calibration.is_build_default:
            self._stack.enter_context(built_with(calibration.module))

    def ecu_init(self):
        from firmware_py.ecu import EcuCalibrationError, ecu_init

        try:
            return ecu_init()
        except EcuCalibrationError as exc:
            raise FirmwareError(f"calibration {self.calibration.name!r}: {exc}") from None

    def ecu_step(self, state, rx_frames) -> list:
        from firmware_py.ecu import ecu_step

        return ecu_step(state, rx_frames)

    def close(self) -> None:
        self._stack.close()


def _flat(value) -> list[int]:
    out: list[int] = []
    for v in value:
        out.extend(_flat(v) if isinstance(v, (list, tuple)) else [v])
    return out


class _CFirmware:
    """A C twin (host library or emulated MCU) with its calibration, behind the node's interface."""

    def __init__(self, twin, calibration: Calibration) -> None:
        self.twin = twin
        self.name = twin.name
        self.calibration = calibration
        self.rx_capacity = None

    def ecu_init(self):
        try:
            state = self.twin.ecu_init()
        except (BuildError, RuntimeError) as exc:
            raise FirmwareError(
                f"{self.name} firmware, calibration {self.calibration.name!r}: {exc}"
            ) from None
        self.rx_capacity = getattr(self.twin, "rx_max", None)  # PIL: the harness's receive buffer
        return state

    def ecu_step(self, state, rx_frames) -> list:
        return self.twin.ecu_step(state, rx_frames)

    def close(self) -> None:
        pass


def _open_c(calibration: Calibration, build_dir: Path):
    return _checked(load_host(build_dir, calibration_dir=calibration.c_dir), calibration, "path")


def _open_pil(calibration: Calibration, build_dir: Path):
    from hil.twin import pil

    reason = pil.missing_reason()
    if reason is not None:
        raise FirmwareError(reason)
    return _checked(pil.PilTwin(pil.build_pil_elf(build_dir, calibration.c_dir)), calibration, "elf_path")


def _checked(twin, calibration: Calibration, path_attribute: str):
    """``twin`` behind the node's interface once its tables are the calibration's."""
    values = calibration_values(calibration.module)
    for name, ctype in CHECKED_TABLES:
        expected = _flat(values[name])
        if twin.table(name, ctype, len(expected)) != expected:
            raise FirmwareError(
                f"{getattr(twin, path_attribute)}: {name} differs from calibration {calibration.name!r}'s "
                f"Python module (regenerate the C calibration in {calibration.c_dir} from the same map)"
            )
    return _CFirmware(twin, calibration)


def open_firmware(kind: str, calibration: Calibration, build_dir: Path | None = None):
    """The firmware ``kind`` (``python``, ``c``, ``pil``) on ``calibration``, built into
    ``build_dir`` (default :func:`hil.twin.build.default_build_dir`) when it is C; raises
    :class:`FirmwareError` (one line) when it cannot run."""
    if kind == "python":
        return PythonFirmware(calibration)
    if kind not in ECU_BACKENDS:
        raise FirmwareError(f"unknown firmware {kind!r}: expected one of {', '.join(ECU_BACKENDS)}")
    reason = zig_missing_reason()
    if reason is not None:
        raise FirmwareError(f"--ecu {kind}: {reason}")
    build_dir = default_build_dir() if build_dir is None else Path(build_dir)
    try:
        return _open_c(calibration, build_dir) if kind == "c" else _open_pil(calibration, build_dir)
    except FirmwareError:
        raise
    except (BuildError, OSError, RuntimeError) as exc:  # the build, its directory, the emulator
        raise FirmwareError(f"--ecu {kind}: {exc}") from None
