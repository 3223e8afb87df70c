/*
 * flatctl Cortex-M4F harness: linker script for QEMU's mps2-an386 board (Cortex-M4 with FPU).
 * Written by flatctl export c --target cortex-m4f (package data of flatctl/export/harness/).
 *
 * The board has 4 MB of SSRAM at 0x00000000 (code, vector table) and 4 MB at 0x20000000;
 * the harness uses only what the Crazyflie 2.x's STM32F405 has: 1 MB of flash and 128 KB of
 * SRAM, so a harness that links and runs here fits that processor's memory.
 */

MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 1024K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
}

ENTRY(flatctl_reset)

SECTIONS
{
    .text :
    {
        KEEP(*(.vectors))
        *(.text*)
        *(.rodata*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx :
    {
        *(.ARM.exidx*)
    } > FLASH

    .data :
    {
        _flatctl_sdata = .;
        *(.data*)
        . = ALIGN(4);
        _flatctl_edata = .;
    } > RAM AT > FLASH
    _flatctl_ldata = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        _flatctl_sbss = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        _flatctl_ebss = .;
    } > RAM

    /* the stack grows down from the top of RAM */
    _flatctl_stack_top = ORIGIN(RAM) + LENGTH(RAM);
}
