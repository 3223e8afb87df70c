/*
 * flatctl Cortex-M4F harness: vector table and reset handler (bare metal, no C library start-up).
 * Written by flatctl export c --target cortex-m4f (package data of flatctl/export/harness/).
 *
 * Reset: copy .data from flash, zero .bss, enable the FPU (CPACR: full access to CP10 and CP11;
 * without it the first floating-point instruction faults), run main and exit with its status
 * over semihosting.  Every fault prints one line and exits with status 3.
 */

#include <stdint.h>

#include "flatctl_semihosting.h"

extern uint32_t _flatctl_sdata, _flatctl_edata, _flatctl_ldata, _flatctl_sbss, _flatctl_ebss;
extern uint32_t _flatctl_stack_top;

int main(void);
void flatctl_reset(void);
void flatctl_fault(void);

#define CPACR (*(volatile uint32_t *)0xE000ED88u)

void flatctl_reset(void)
{
    const uint32_t *from = &_flatctl_ldata;
    uint32_t *to = &_flatctl_sdata;
    while (to < &_flatctl_edata) {
        *to++ = *from++;
    }
    for (to = &_flatctl_sbss; to < &_flatctl_ebss;) {
        *to++ = 0u;
    }
    CPACR |= 0xFu << 20; /* CP10, CP11: full access */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    flatctl_sh_exit(main());
}

void flatctl_fault(void)
{
    flatctl_sh_write0("flatctl harness: fault (HardFault, MemManage, BusFault or UsageFault)\n");
    flatctl_sh_exit(3);
}

/* Vector table: initial stack pointer, reset, and the system exceptions (NMI .. SysTick). */
typedef union {
    void *stack;
    void (*handler)(void);
} flatctl_vector_t;

__attribute__((section(".vectors"), used)) static const flatctl_vector_t vectors[16] = {
    {.stack = &_flatctl_stack_top},
    {.handler = flatctl_reset},
    {.handler = flatctl_fault}, /* NMI */
    {.handler = flatctl_fault}, /* HardFault */
    {.handler = flatctl_fault}, /* MemManage */
    {.handler = flatctl_fault}, /* BusFault */
    {.handler = flatctl_fault}, /* UsageFault */
    {.handler = 0},
    {.handler = 0},
    {.handler = 0},
    {.handler = 0},
    {.handler = flatctl_fault}, /* SVCall */
    {.handler = flatctl_fault}, /* DebugMonitor */
    {.handler = 0},
    {.handler = flatctl_fault}, /* PendSV */
    {.handler = flatctl_fault}, /* SysTick (its interrupt is never enabled) */
};
