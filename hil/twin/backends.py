"""The firmware an ECU node runs: ``python``, ``c`` (host library) or ``pil`` (Cortex-M4 in unicorn).

:func:`open_firmware` returns an object with the interface the node steps each tick:
``ecu_init() -> state``, ``ecu_step(state, rx_frames) -> tx_frames`` (frames as
``[(can_id, bytes)]``), ``name``, ``calibration`` (a :class:`~hil.twin.calibration.Calibration`),
``rx_capacity`` (frames one step takes at most; None: no limit of its own) and ``close()``;
and the diagnostic task that runs after each ``ecu_step`` (``firmware_py/diag.py``):
``diag_init(image) -> (diag, nv_result)``, ``diag_step(diag, state, rx_frames) -> tx_frames``,
``diag_nv_image(diag) -> bytes | None`` (the task's non-volatile image, the fault memory's and
the identifiers' blocks, when one changed, which clears the change) and
``diag_reset_request(diag) -> UDS_RESET_*``; ``report_overrun(state, diag,
failed)``, the scheduler's verdict on the last task run (``diag_report_overrun``,
``ecu_report_overrun``; ``ecu_report_overrun(state)`` alone, for a replay), and ``cycles()``,
the emulated core's cycles so far (None but on ``pil`` opened with ``count_cycles``); and
``xcp_open(state)``, the XCP task on the state (:mod:`hil.twin.xcp_task`).
The state has the field names of ``firmware_py.ecu.EcuState`` in every backend (a ctypes
``ecu_state_t`` for the C ones), so the node reads its state and counters the same way.

The diagnostic object has the field names of ``firmware_py.diag.DiagState`` in every backend:
a ctypes ``diag_state_t`` for the C ones (``firmware_c/diag.c``), on ``pil`` the host copy of
the target's, read back after every call; there ``diag_init`` comes after ``ecu_init`` (which
resets the whole MCU, RAM included) and ``diag_step`` reuses the frames ``ecu_step`` put in the
harness's receive buffer.

Every backend hands the calibration's block to ``ecu_init``; nothing rewrites a firmware's
globals, so any number of firmwares with different calibrations can run in one process.

* ``python``: ``firmware_py.ecu.ecu_init(calibration.block)``.
* ``c``: ``firmware_c/`` built for the host with zig (:mod:`hil.twin.build`), loaded with
  ctypes; ``ecu_init`` gets the block's image in the library's memory (a buffer the backend
  keeps for the state's lifetime), so one library runs any block of its build's maxima.
* ``pil``: the same sources built for Cortex-M4 with the PIL harness, run instruction by
  instruction in unicorn (:mod:`hil.twin.pil`); the image is written into the target's RAM
  (``pil_cal``) and ``ecu_init`` runs on it; its harness takes 16 frames per step.

A block laid out for other maxima than the default build's (a map of more than 16 curves)
gets a build with ``-DECU_CAL_MAX_VELOCITY``/``-DECU_CAL_MAX_CURVES`` of its layout
(:func:`hil.twin.build.layout_defines`), a library of its own.

The C builds take the calibration's C directory, so their flash block ``ECU_CAL`` (the
``.ecu_cal`` section) is the calibration's too: before the first step its bytes are read back
from the library (or the ELF) and compared with the Python block's image; a C calibration
generated from another map than the module is refused (:class:`FirmwareError`), never run.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

from firmware_py import diag as fw_diag
from firmware_py import ecu as fw_ecu
from firmware_py import secoc_com as fw_secoc_com
from firmware_py.aes_cmac import CmacKey, cmac_init
from firmware_py.secoc import SECOC_NV_IMAGE_SIZE
from firmware_py.secoc_com import SECOC_COM_TX_SLOTS
from hil.twin.build import (
    BuildError,
    CanFrame,
    default_build_dir,
    frames_from_c,
    frames_to_c,
    layout_defines,
    load_host,
    zig_missing_reason,
)
from hil.twin.calibration import Calibration

ECU_BACKENDS = ("python", "c", "pil")
DEFAULT_BACKEND = "python"


class FirmwareError(RuntimeError):
    """A backend cannot run: toolchain missing, build failed, calibration refused (one line)."""


class PythonFirmware:
    """``firmware_py`` with the calibration ``calibration``."""

    name = "python"
    rx_capacity = None

    def __init__(self, calibration: Calibration) -> None:
        self.calibration = calibration

    def ecu_init(self):
        try:
            return fw_ecu.ecu_init(self.calibration.block)
        except fw_ecu.EcuCalibrationError as exc:
            raise FirmwareError(f"calibration {self.calibration.name!r}: {exc}") from None

    def ecu_step(self, state, rx_frames) -> list:
        return fw_ecu.ecu_step(state, rx_frames)

    def diag_init(self, image: bytes | None):
        diag = fw_diag.DiagState()
        return diag, fw_diag.diag_init(diag, image)

    def diag_step(self, diag, state, rx_frames) -> list:
        return fw_diag.diag_step(diag, state, rx_frames)

    def diag_nv_image(self, diag) -> bytes | None:
        return bytes(fw_diag.diag_nv_image(diag)) if fw_diag.diag_nv_dirty(diag) else None

    def diag_reset_request(self, diag) -> int:
        return diag.srv.reset_request

    def cycles(self) -> None:
        """None: the host runs the Python firmware at its own pace, no cycle is counted."""
        return None

    def ecu_report_overrun(self, state) -> None:
        """``ecu_report_overrun`` alone (``FltOverrun`` in the next ``ECU_STATUS``): a replay's."""
        fw_ecu.ecu_report_overrun(state)

    def ecu_report_secoc(self, state, fault, sync_req, failed_mac, failed_freshness, malformed) -> None:
        """``ecu_report_secoc`` alone (the SecOC fields of the next ``ECU_STATUS``): a replay's."""
        fw_ecu.ecu_report_secoc(state, fault, sync_req, failed_mac, failed_freshness, malformed)

    def report_overrun(self, state, diag, failed: bool) -> None:
        """The scheduler's verdict on the last task run: ``diag_report_overrun`` and, for a
        failure, ``ecu_report_overrun``."""
        if failed:
            fw_ecu.ecu_report_overrun(state)
        fw_diag.diag_report_overrun(diag, 1 if failed else 0)

    def xcp_open(self, state):
        from hil.twin.xcp_task import PyXcpTask

        return PyXcpTask(state)

    # -- the SecOC layer (firmware_py/secoc_com.py); the keys held here, never in the layer ------

    def secoc_init(self, secrets: list, image: bytes | None, mode: int) -> tuple:
        """``(layer, result)``: the keys of ``secrets`` (16 bytes each, in the order of
        ``SECOC_COM_DATA_ID``) into MAC contexts the backend keeps, and ``secoc_com_start``."""
        self._secoc_keys = []
        for secret in secrets:
            ctx = CmacKey()
            cmac_init(ctx, secret)
            self._secoc_keys.append(ctx)
        com = fw_secoc_com.SecocCom()
        return com, fw_secoc_com.secoc_com_start(com, image, mode)

    def secoc_rx(self, com, rx_frames) -> list:
        return fw_secoc_com.secoc_com_rx(com, self._secoc_keys, rx_frames)

    def secoc_tx(self, com, tx_frames) -> list:
        return fw_secoc_com.secoc_com_tx(com, self._secoc_keys, tx_frames)

    def secoc_peer_request(self, com) -> int:
        return fw_secoc_com.secoc_com_peer_request(com)

    def secoc_take_fault(self, com) -> int:
        return fw_secoc_com.secoc_com_take_fault(com)

    def report_secoc(self, state, diag, com, tested: bool) -> None:
        """The layer's report before a task run, as a port's main loop makes it:
        ``secoc_com_take_fault`` and ``secoc_com_failures`` into ``ecu_report_secoc`` (with the
        layer's ``sync_req``) and, when the layer verifies (``tested``), ``diag_report_secoc``."""
        fault = fw_secoc_com.secoc_com_take_fault(com)
        mac, fresh, bad = fw_secoc_com.secoc_com_failures(com)
        fw_ecu.ecu_report_secoc(state, fault, com.sync_req, mac, fresh, bad)
        if tested:
            fw_diag.diag_report_secoc(diag, fault)

    def secoc_nv_image(self, com) -> bytes | None:
        """The layer's non-volatile block when it is due (the dirty flags then cleared), else None."""
        if not fw_secoc_com.secoc_com_nv_due(com):
            return None
        buf = bytearray(SECOC_NV_IMAGE_SIZE)
        fw_secoc_com.secoc_com_nv_write(com, buf, SECOC_NV_IMAGE_SIZE)
        return bytes(buf)

    def secoc_state(self, com) -> dict:
        """Every field of the layer, flattened (no key material: the layer holds none)."""
        from hil.twin.build import flatten_py_struct

        return flatten_py_struct(com, "", {})

    def close(self) -> None:
        pass


class _CFirmware:
    """A C twin (host library or emulated MCU) with its calibration, behind the node's interface."""

    def __init__(self, twin, calibration: Calibration) -> None:
        self.twin = twin
        self.name = twin.name
        self.calibration = calibration
        self.rx_capacity = None

    def ecu_init(self):
        try:
            state = self.twin.ecu_init(self.calibration.image)
        except (BuildError, RuntimeError) as exc:
            raise FirmwareError(
                f"{self.name} firmware, calibration {self.calibration.name!r}: {exc}"
            ) from None
        self.rx_capacity = getattr(self.twin, "rx_max", None)  # PIL: the harness's receive buffer
        return state

    def ecu_step(self, state, rx_frames) -> list:
        return self.twin.ecu_step(state, rx_frames)

    def diag_init(self, image: bytes | None = None) -> tuple:
        try:
            return self.twin.diag_init(image)
        except (BuildError, RuntimeError) as exc:
            raise FirmwareError(f"{self.name} firmware: {exc}") from None

    def diag_step(self, diag, state, rx_frames) -> list:
        return self.twin.diag_step(diag, state, rx_frames)

    def diag_nv_image(self, diag) -> bytes | None:
        return self.twin.diag_nv_image(diag)

    def diag_reset_request(self, diag) -> int:
        return self.twin.diag_reset_request(diag)

    def report_overrun(self, state, diag, failed: bool) -> None:
        self.twin.report_overrun(diag, state, failed)

    def ecu_report_overrun(self, state) -> None:
        self.twin.ecu_report_overrun(state)

    def ecu_report_secoc(self, state, fault, sync_req, failed_mac, failed_freshness, malformed) -> None:
        self.twin.ecu_report_secoc(state, fault, sync_req, failed_mac, failed_freshness, malformed)

    def cycles(self) -> int | None:
        """The emulated core's worst-case cycles run so far (the cycle model,
        :mod:`hil.twin.m4_cycles`), or None: not counted (the host library; PIL without
        ``count_cycles``)."""
        if getattr(self.twin, "block_cycles", None) is None:
            return None
        return self.twin.cycles

    def xcp_open(self, state):
        """The XCP task on ``state``: the host library's, or the emulated Cortex-M4's."""
        from hil.twin.pil import PilTwin
        from hil.twin.xcp_task import CXcpTask, PilXcpTask

        if isinstance(self.twin, PilTwin):
            return PilXcpTask(self.twin)
        return CXcpTask(self.twin, state)

    # -- the SecOC layer (firmware_c/secoc_com.c); the keys held here, never in the layer ------

    def secoc_init(self, secrets: list, image: bytes | None, mode: int) -> tuple:
        """``(layer, result)``: the keys of ``secrets`` (16 bytes each, in the order of
        ``SECOC_COM_DATA_ID``) into ``cmac_key_t`` contexts the backend keeps, and
        ``secoc_com_start``. The layer is a ctypes ``secoc_com_t``: the host library's own, or on
        ``pil`` the host copy of the target's, read back after every call (there after
        :meth:`ecu_init`, whose machine reset clears the RAM)."""
        from hil.twin.pil import PilTwin

        if isinstance(self.twin, PilTwin):
            self._secoc = _PilSecocLayer(self.twin)
        else:
            self._secoc = _HostSecocLayer(self.twin)
        return self._secoc.init(secrets, image, mode)

    def secoc_rx(self, com, rx_frames) -> list:
        return self._secoc.rx(com, rx_frames)

    def secoc_tx(self, com, tx_frames) -> list:
        return self._secoc.tx(com, tx_frames)

    def secoc_peer_request(self, com) -> int:
        return self._secoc.call(com, "peer_request")

    def secoc_take_fault(self, com) -> int:
        return self._secoc.call(com, "take_fault")

    def report_secoc(self, state, diag, com, tested: bool) -> None:
        """The layer's report before a task run (``secoc_com_take_fault``, ``secoc_com_failures``,
        ``ecu_report_secoc`` and, when ``tested``, ``diag_report_secoc``), as the Python backend's."""
        self._secoc.report(state, diag, com, tested)

    def secoc_nv_image(self, com) -> bytes | None:
        """The layer's non-volatile block when it is due (the dirty flags then cleared), else None."""
        return self._secoc.nv_image(com)

    def secoc_state(self, com) -> dict:
        """Every field of the layer, flattened as the Python backend's (no key material)."""
        from hil.twin.build import flatten_struct

        return flatten_struct(com)

    def close(self) -> None:
        pass


class _HostSecocLayer:
    """The SecOC layer of the host library: the keys' ``cmac_key_t[9]`` and the layer's buffers."""

    def __init__(self, twin) -> None:
        self.twin = twin
        self.lib = twin.lib
        #: ``secoc_com_failures``'s three out-parameters, made once for every report
        self._counts = (ctypes.c_uint32(), ctypes.c_uint32(), ctypes.c_uint32())
        self._count_refs = tuple(ctypes.byref(n) for n in self._counts)
        self._out: dict[int, ctypes.Array] = {}  # the output arrays of secoc_com_rx/tx, by room

    def init(self, secrets: list, image: bytes | None, mode: int) -> tuple:
        from hil.twin.build import image_buffer

        self.keys = (self.twin.struct_types["cmac_key_t"] * len(secrets))()
        for i, secret in enumerate(secrets):
            key = (ctypes.c_uint8 * 16).from_buffer_copy(bytes(secret))
            if self.lib.cmac_init(ctypes.byref(self.keys[i]), key) != 0:
                raise FirmwareError(f"{self.twin.name} firmware: cmac_init refused key {i}")
        com = self.twin.new("secoc_com_t")
        buffer, length = image_buffer(image)
        return com, self.lib.secoc_com_start(ctypes.byref(com), buffer, length, mode & 0xFFFFFFFF)

    def _frames(self, function, com, frames, room: int) -> list:
        out = self._out.get(room)  # the layer writes its frames here; they are copied out below
        if out is None:
            out = self._out[room] = (CanFrame * max(room, 1))()
        n = function(ctypes.byref(com), self.keys, frames_to_c(frames), len(frames), out, room)
        return frames_from_c(out, n)

    def rx(self, com, frames) -> list:
        return self._frames(self.lib.secoc_com_rx, com, frames, len(frames))

    def tx(self, com, frames) -> list:
        return self._frames(self.lib.secoc_com_tx, com, frames, len(frames) + SECOC_COM_TX_SLOTS)

    def call(self, com, function: str) -> int:
        return getattr(self.lib, f"secoc_com_{function}")(ctypes.byref(com))

    def report(self, state, diag, com, tested: bool) -> None:
        lib = self.lib
        com_ref = ctypes.byref(com)
        fault = lib.secoc_com_take_fault(com_ref)
        rc = lib.secoc_com_failures(com_ref, *self._count_refs)
        if rc != 0:
            raise FirmwareError(f"{self.twin.name} firmware: secoc_com_failures returned {rc}")
        mac, fresh, bad = (n.value for n in self._counts)
        rc = lib.ecu_report_secoc(ctypes.byref(state), fault, com.sync_req, mac, fresh, bad)
        if rc != 0:
            raise FirmwareError(f"{self.twin.name} firmware: ecu_report_secoc returned {rc}")
        if tested:
            self.lib.diag_report_secoc(ctypes.byref(diag), fault)

    def nv_image(self, com) -> bytes | None:
        if self.lib.secoc_com_nv_due(ctypes.byref(com)) == 0:
            return None
        buf = (ctypes.c_uint8 * SECOC_NV_IMAGE_SIZE)()
        self.lib.secoc_com_nv_write(ctypes.byref(com), buf, SECOC_NV_IMAGE_SIZE)
        return bytes(buf)


class _PilSecocLayer:
    """The SecOC layer on the emulated Cortex-M4 (``firmware_c/pil/pil_secoc_com.c``): the keys
    and the layer in the target's RAM, ``com`` the host copy read back after every call."""

    def __init__(self, twin) -> None:
        self.twin = twin
        self.com = None

    def _read(self) -> None:
        data = self.twin.secoc_com_state()
        ctypes.memmove(ctypes.addressof(self.com), data, len(data))

    def _check(self, com) -> None:
        if com is None or com is not self.com:
            raise FirmwareError("the emulated MCU holds one SecOC layer: pass what its secoc_init returned")

    def init(self, secrets: list, image: bytes | None, mode: int) -> tuple:
        from hil.twin.build import ctypes_struct

        if self.twin.secoc_com_keys(secrets) != 0:
            raise FirmwareError("pil firmware: cmac_init refused a key")
        result = self.twin.secoc_com_start(image, mode)
        self.com = ctypes_struct("secoc_com_t", ctypes.c_uint32)()
        self._read()
        return self.com, result

    def rx(self, com, frames) -> list:
        self._check(com)
        out = self.twin.secoc_com_rx(frames, len(frames))
        self._read()
        return out

    def tx(self, com, frames) -> list:
        self._check(com)
        out = self.twin.secoc_com_tx(frames, len(frames) + SECOC_COM_TX_SLOTS)
        self._read()
        return out

    def call(self, com, function: str) -> int:
        self._check(com)
        result = self.twin.secoc_com_call(function)
        self._read()
        return result

    def report(self, state, diag, com, tested: bool) -> None:
        self._check(com)
        self.twin.secoc_com_report(diag, state, tested)
        self._read()

    def nv_image(self, com) -> bytes | None:
        self._check(com)
        if self.twin.secoc_com_call("nv_due") == 0:
            return None
        _rc, block = self.twin.secoc_com_nv_write(SECOC_NV_IMAGE_SIZE)
        self._read()
        return block


def _open_c(calibration: Calibration, build_dir: Path):
    defines = layout_defines(calibration.block.max_velocity, calibration.block.max_curves)
    return _checked(
        load_host(build_dir, calibration_dir=calibration.c_dir, defines=defines), calibration, "path"
    )


def _open_pil(calibration: Calibration, build_dir: Path, count_cycles: bool = False):
    from hil.twin import pil

    reason = pil.missing_reason()
    if reason is not None:
        raise FirmwareError(reason)
    defines = layout_defines(calibration.block.max_velocity, calibration.block.max_curves)
    elf = pil.build_pil_elf(build_dir, calibration.c_dir, defines)
    return _checked(pil.PilTwin(elf, count_cycles=count_cycles), calibration, "elf_path")


def _checked(twin, calibration: Calibration, path_attribute: str):
    """``twin`` behind the node's interface once its flash block is the calibration's.

    The flash block is compared with the generated module's own block (``module.ECU_CAL``, made
    with the C sources from the same map), not with ``calibration.block``: a node's calibration
    may be that block re-coded for another sensing (:func:`hil.twin.calibration.with_sensing`),
    which the firmware is given at its init (:meth:`_CFirmware.ecu_init`), as a block written
    into the calibration sector would be."""
    from firmware_py.ecu_cal import ecu_cal_image

    if twin.cal_image() != bytes(ecu_cal_image(calibration.module.ECU_CAL)):
        raise FirmwareError(
            f"{getattr(twin, path_attribute)}: its ECU_CAL block differs from calibration "
            f"{calibration.name!r}'s Python block (regenerate the C calibration in {calibration.c_dir} "
            "from the same map)"
        )
    return _CFirmware(twin, calibration)


def open_firmware(
    kind: str, calibration: Calibration, build_dir: Path | None = None, count_cycles: bool = False
):
    """The firmware ``kind`` (``python``, ``c``, ``pil``) on ``calibration``, built into
    ``build_dir`` (default :func:`hil.twin.build.default_build_dir`) when it is C; with
    ``count_cycles`` the PIL core counts the cycle model's cycles (``cycles()``: the ECU node's
    overrun monitor). Raises :class:`FirmwareError` (one line) when it cannot run."""
    if kind == "python":
        return PythonFirmware(calibration)
    if kind not in ECU_BACKENDS:
        raise FirmwareError(f"unknown firmware {kind!r}: expected one of {', '.join(ECU_BACKENDS)}")
    reason = zig_missing_reason()
    if reason is not None:
        raise FirmwareError(f"--ecu {kind}: {reason}")
    build_dir = default_build_dir() if build_dir is None else Path(build_dir)
    try:
        if kind == "c":
            return _open_c(calibration, build_dir)
        return _open_pil(calibration, build_dir, count_cycles)
    except FirmwareError:
        raise
    except (BuildError, OSError, RuntimeError) as exc:  # the build, its directory, the emulator
        raise FirmwareError(f"--ecu {kind}: {exc}") from None
