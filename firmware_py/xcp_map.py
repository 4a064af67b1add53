"""The ECU's memory map: what XCP reaches, at which fixed 32-bit address of the Cortex-M4 target.

Data only, read as a C header would be (``firmware_c/xcp_map.h`` is generated from it by
``python -m hil.port.xcp_map_c``, ``firmware_c/pil/cortex_m4.ld`` places the objects there, and
``tests/test_a2l.py`` checks both against the ELF's symbols). Every address is in address
extension ``XCP_ADDR_EXT`` (0: the one linear address space of the target); extension
``XCP_ADDR_EXT_ID`` holds the identification GET_ID names (the A2L file's name)::

    object                         address      room        section, ELF symbol (PIL image)
    ecu_state_t   measurements     0x20018000   0x0400 B    .xcp_ram     pil_state
    ecu_cal_t     working page     0x20018400   0x3C00 B    .xcp_ram     pil_cal_work (RAM copy)
    ecu_cal_t     reference page   0x000E0000   0x10000 B   .ecu_cal     ECU_CAL (flash)

The calibration segment (``XCP_CAL_SEGMENT``) is the reference page's address range; its two
pages are ``XCP_CAL_PAGE_WORKING`` (0, the RAM copy) and ``XCP_CAL_PAGE_REFERENCE`` (1, the
flash block); the ECU and XCP start on the reference page (the block ``ecu_init`` took). An
access to the segment's range goes to the page selected for XCP access (SET_CAL_PAGE); the
working page is also reachable at its own RAM address (the A2L's ``ADDRESS_MAPPING``). The
state is read-only; only the working page is written. The rooms are the slots the linker
script reserves: a struct that outgrows its room fails the link and the check of
``tests/test_a2l.py``, never moves an address.
"""

from __future__ import annotations

XCP_ADDR_EXT = 0  # the target's memory
XCP_ADDR_EXT_ID = 1  # the identifications of GET_ID, from address 0

# GET_ID type 1: the ASAM-MC2 (A2L) file's name without path and extension (dbc/ecu.a2l)
XCP_ID_TYPE_A2L_NAME = 1
XCP_ID_A2L_NAME = "ecu"

# .xcp_ram: a fixed RAM window (linker script region XCP_RAM)
XCP_RAM_ORIGIN = 0x2001_8000
XCP_RAM_LENGTH = 0x4000
ECU_STATE_ADDR = XCP_RAM_ORIGIN  # ecu_state_t: the MEASUREMENTs
ECU_STATE_ROOM = 0x0400
ECU_CAL_WORK_ADDR = XCP_RAM_ORIGIN + ECU_STATE_ROOM  # ecu_cal_t: the working page (RAM)
ECU_CAL_WORK_ROOM = XCP_RAM_LENGTH - ECU_STATE_ROOM

# .ecu_cal: the calibration flash sector (linker script region CAL_FLASH)
CAL_FLASH_ORIGIN = 0x000E_0000
CAL_FLASH_LENGTH = 0x1_0000
ECU_CAL_REF_ADDR = CAL_FLASH_ORIGIN  # ecu_cal_t ECU_CAL: the reference page (flash)

# The calibration segment and its pages (XCP SET_CAL_PAGE / GET_CAL_PAGE numbers)
XCP_CAL_SEGMENT = 0
XCP_CAL_NUM_SEGMENTS = 1
XCP_CAL_PAGE_WORKING = 0  # the RAM copy: read and write (page 0, as XCP slaves commonly number it)
XCP_CAL_PAGE_REFERENCE = 1  # ECU_CAL in flash: read only
XCP_CAL_NUM_PAGES = 2

# The objects of the harness's image at those addresses (ELF symbols of the PIL build)
ECU_STATE_SYMBOL = "pil_state"
ECU_CAL_WORK_SYMBOL = "pil_cal_work"
ECU_CAL_REF_SYMBOL = "ECU_CAL"
