/* Cortex-M4 memory map of the processor-in-the-loop harness (hil/port/pil.py):
 * 1 MiB flash at 0x00000000 (vector table, code, constants, .data's load image), its sector
 * at 0x000E0000 the calibration block ECU_CAL (.ecu_cal, the XCP reference page);
 * 128 KiB SRAM at 0x20000000 (.data, .bss, the stack growing down from the top), with the
 * XCP window .xcp_ram at 0x20018000: the ECU state, then the working page. The fixed
 * addresses are firmware_py/xcp_map.py's (the A2L's); tests/test_a2l.py checks the ELF. */
MEMORY
{
    FLASH     (rx)  : ORIGIN = 0x00000000, LENGTH = 0xE0000
    CAL_FLASH (r)   : ORIGIN = 0x000E0000, LENGTH = 64K
    RAM       (rwx) : ORIGIN = 0x20000000, LENGTH = 96K
    XCP_RAM   (rw)  : ORIGIN = 0x20018000, LENGTH = 16K
    STACK     (rw)  : ORIGIN = 0x2001C000, LENGTH = 16K
}

ENTRY(Reset_Handler)
_estack = ORIGIN(STACK) + LENGTH(STACK);

SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > FLASH
    .text : { . = ALIGN(4); *(.text*) . = ALIGN(4); } > FLASH
    .rodata : { . = ALIGN(4); *(.rodata*) . = ALIGN(4); } > FLASH
    .ecu_cal : { KEEP(*(.ecu_cal)) . = ALIGN(4); } > CAL_FLASH
    .ARM.exidx : { *(.ARM.exidx*) } > FLASH
    .data : { . = ALIGN(4); _sdata = .; *(.data*) . = ALIGN(4); _edata = .; } > RAM AT > FLASH
    _sidata = LOADADDR(.data);
    .bss (NOLOAD) : { . = ALIGN(4); _sbss = .; *(.bss*) *(COMMON) . = ALIGN(4); _ebss = .; } > RAM
    .xcp_ram (NOLOAD) : {
        _sxcp = .;
        KEEP(*(.xcp_ram.state))
        . = _sxcp + 0x400;
        KEEP(*(.xcp_ram.cal_work))
        . = ALIGN(4);
        _excp = .;
    } > XCP_RAM
}
