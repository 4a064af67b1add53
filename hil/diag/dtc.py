"""DTCs as people write them: ``C1100-87`` for the three bytes 0x510087 (ISO 15031-6 / SAE J2012).

The two-byte code's bits 15..14 are the system (P powertrain, C chassis, B body, U network),
bits 13..12 the first digit (0..3), then three hexadecimal digits; the third byte is the
failure type (SAE J2012-DA), after a dash. The events' meanings are in ``docs/diagnostics.md``
("Events and DTCs"), checked against ``firmware_py/dem.py`` by ``tests/test_dem.py``.
"""

from __future__ import annotations

from firmware_py.dem import DEM_EVENTS, DEM_UDS_STATUS_CDTC, DEM_UDS_STATUS_PDTC, DEM_UDS_STATUS_TF

SYSTEMS = "PCBU"
#: The status bits a stored or active DTC has (what a run's summary lists).
REPORTED_STATUS_MASK = DEM_UDS_STATUS_TF | DEM_UDS_STATUS_PDTC | DEM_UDS_STATUS_CDTC


def dtc_text(dtc: int) -> str:
    """``C1100-87`` for 0x510087; a value outside 24 bits is refused (ValueError)."""
    if not 0 <= dtc <= 0xFFFFFF:
        raise ValueError(f"a DTC is 3 bytes, got {dtc:#x}")
    code = dtc >> 8
    return f"{SYSTEMS[code >> 14]}{(code >> 12) & 0x3}{code & 0xFFF:03X}-{dtc & 0xFF:02X}"


def reported_dtcs(status) -> dict[str, int]:
    """``{DTC text: status byte}`` of the events whose status has TF, PDTC or CDTC, in event order;
    ``status`` is the fault memory's per-event status bytes (``dem_state_t.status``)."""
    return {
        dtc_text(cfg.dtc): int(status[event])
        for event, cfg in enumerate(DEM_EVENTS)
        if int(status[event]) & REPORTED_STATUS_MASK
    }


def status_word(status: int) -> str:
    """What a status byte says first: ``confirmed``, ``pending``, ``failing`` or ``stored``."""
    if status & DEM_UDS_STATUS_CDTC:
        return "confirmed"
    if status & DEM_UDS_STATUS_PDTC:
        return "pending"
    if status & DEM_UDS_STATUS_TF:
        return "failing"
    return "stored"


def dtcs_phrase(dtcs: dict[str, int]) -> str:
    """``C1100-87 confirmed (0xAE), ...`` of :func:`reported_dtcs`'s result; ``none`` when empty."""
    if not dtcs:
        return "none"
    return ", ".join(f"{text} {status_word(status)} (0x{status:02X})" for text, status in dtcs.items())
