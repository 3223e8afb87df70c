/*
 * flatctl Cortex-M4F harness: steps one generated controller on records prepared on the host
 * and prints every output over semihosting, with the instructions and the stack each step used.
 * Written by flatctl export c --target cortex-m4f (package data of flatctl/export/harness/);
 * flatctl/export/emulator.py writes the input file, runs QEMU and reads the output.
 *
 * Build with one of -DFLATCTL_HARNESS_SNAP, -DFLATCTL_HARNESS_MELLINGER, -DFLATCTL_HARNESS_LEE,
 * and -DFLATCTL_USE_FLOAT (the Cortex-M4F build).
 *
 * Input: the host file named by the semihosting command line (default flatctl_inputs.bin),
 * native little-endian layout:
 *   8 uint32: magic 0x54434C46 ("FLCT"), version 1, controller (1 snap, 2 mellinger, 3 lee),
 *             n, sizeof config, sizeof state, sizeof reference, sizeof memory (0: no memory);
 *   the config struct; then n records: state, reference [, memory].
 * Output, on the semihosting console, hexadecimal 32-bit words separated by spaces:
 *   "flatctl-harness 1 <controller> <n> <calibration ticks>"
 *   per record: "<i> <ticks> <stack bytes> <command words> [<memory_next words>]
 *                <atan2f(R[1][0], R[0][0])> <cosf(psi_T)> <sinf(psi_T)>"
 *   "end <n>"
 * ticks: SysTick (processor clock) counts over the call of the step, to be converted into
 * instructions by the host for QEMU's -icount (every instruction advances virtual time by
 * 2^shift ns); calibration: the ticks of an empty measurement.  stack: bytes below the
 * caller's stack pointer that the step (and the libm functions it called) wrote, found by
 * painting the stack before the step and looking for the deepest overwritten word after it.
 */

#include <math.h>
#include <stdint.h>

#include "flatctl_semihosting.h"

#if defined(FLATCTL_HARNESS_SNAP)
#include "flatctl_snap.h"
#define HARNESS_KIND 1u
typedef flatctl_snap_config_t harness_config_t;
typedef flatctl_snap_memory_t harness_memory_t;
#define HARNESS_MEMORY_SIZE sizeof(flatctl_snap_memory_t)
#elif defined(FLATCTL_HARNESS_MELLINGER)
#include "flatctl_mellinger.h"
#define HARNESS_KIND 2u
typedef flatctl_mellinger_config_t harness_config_t;
typedef struct {
    uint32_t none;
} harness_memory_t;
#define HARNESS_MEMORY_SIZE 0u
#elif defined(FLATCTL_HARNESS_LEE)
#include "flatctl_lee.h"
#define HARNESS_KIND 3u
typedef flatctl_lee_config_t harness_config_t;
typedef struct {
    uint32_t none;
} harness_memory_t;
#define HARNESS_MEMORY_SIZE 0u
#else
#error "define FLATCTL_HARNESS_SNAP, FLATCTL_HARNESS_MELLINGER or FLATCTL_HARNESS_LEE"
#endif

#define MAGIC 0x54434C46u
#define VERSION 1u
#define PAINT 0xC5A3E17Bu
#define PAINT_BYTES 4096u

/* SysTick: reload, current value (counts down at the processor clock), control */
#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

static char line[512];
static uint32_t line_len;

static void put_word(uint32_t v)
{
    int shift;
    for (shift = 28; shift >= 0; shift -= 4) {
        line[line_len++] = "0123456789abcdef"[(v >> shift) & 0xFu];
    }
    line[line_len++] = ' ';
}

static void put_words(const void *data, uint32_t size)
{
    const uint32_t *w = (const uint32_t *)data;
    uint32_t i;
    for (i = 0; i < size / 4u; i++) {
        put_word(w[i]);
    }
}

static void put_text(const char *text)
{
    while (*text != '\0') {
        line[line_len++] = *text++;
    }
}

static void end_line(void)
{
    if (line_len > 0u && line[line_len - 1u] == ' ') {
        line_len--;
    }
    line[line_len++] = '\n';
    line[line_len] = '\0';
    flatctl_sh_write0(line);
    line_len = 0u;
}

static uint32_t float_bits(float x)
{
    union {
        float f;
        uint32_t u;
    } v;
    v.f = x;
    return v.u;
}

static int fail(const char *why)
{
    put_text("flatctl harness: ");
    put_text(why);
    end_line();
    return 2;
}

static harness_config_t config;
static flatctl_state_t state;
static flatctl_flat_ref_t ref;
static harness_memory_t memory, memory_next;
static flatctl_command_t command;

static int step(void)
{
#if defined(FLATCTL_HARNESS_SNAP)
    return flatctl_snap_step(&config, &state, &ref, &memory, &command, &memory_next);
#elif defined(FLATCTL_HARNESS_MELLINGER)
    return flatctl_mellinger_step(&config, &state, &ref, &command);
#else
    return flatctl_lee_step(&config, &state, &ref, &command);
#endif
}

int main(void)
{
    static char path[256];
    uint32_t header[8];
    uint32_t i, n, t0, t1, calibration;
    int handle;
    const uint32_t want[8] = {MAGIC,
                              VERSION,
                              HARNESS_KIND,
                              0u,
                              sizeof(harness_config_t),
                              sizeof(flatctl_state_t),
                              sizeof(flatctl_flat_ref_t),
                              HARNESS_MEMORY_SIZE};

    if (flatctl_sh_cmdline(path, sizeof(path)) != 0 || path[0] == '\0') {
        const char *name = "flatctl_inputs.bin";
        for (i = 0; name[i] != '\0'; i++) {
            path[i] = name[i];
        }
        path[i] = '\0';
    }
    handle = flatctl_sh_open_read(path);
    if (handle < 0) {
        return fail("cannot open the input file");
    }
    if (flatctl_sh_read(handle, header, sizeof(header)) != 0) {
        return fail("short input file header");
    }
    for (i = 0; i < 8u; i++) {
        if (i != 3u && header[i] != want[i]) {
            return fail("input file does not match this build (magic, version, controller or struct sizes)");
        }
    }
    n = header[3];
    if (flatctl_sh_read(handle, &config, sizeof(config)) != 0) {
        return fail("short input file (config)");
    }

    SYST_RVR = 0x00FFFFFFu;
    SYST_CVR = 0u;
    SYST_CSR = 0x5u; /* enable, processor clock, no interrupt */
    t0 = SYST_CVR;
    t1 = SYST_CVR;
    calibration = (t0 - t1) & 0x00FFFFFFu;

    put_text("flatctl-harness ");
    put_word(VERSION);
    put_word(HARNESS_KIND);
    put_word(n);
    put_word(calibration);
    end_line();

    for (i = 0; i < n; i++) {
        uint32_t sp, deepest, used;
        volatile uint32_t *p;
        if (flatctl_sh_read(handle, &state, sizeof(state)) != 0 || flatctl_sh_read(handle, &ref, sizeof(ref)) != 0
            || (HARNESS_MEMORY_SIZE > 0u && flatctl_sh_read(handle, &memory, HARNESS_MEMORY_SIZE) != 0)) {
            return fail("short input file (records)");
        }
        /* paint the free stack below this frame (no call until the step: the paint stays intact) */
        __asm__ volatile("mov %0, sp" : "=r"(sp));
        for (p = (volatile uint32_t *)(sp - PAINT_BYTES); p < (volatile uint32_t *)sp; p++) {
            *p = PAINT;
        }
        t0 = SYST_CVR;
        step();
        t1 = SYST_CVR;
        for (p = (volatile uint32_t *)(sp - PAINT_BYTES); p < (volatile uint32_t *)sp && *p == PAINT; p++) {
        }
        deepest = (uint32_t)p;
        used = sp - deepest;
        put_word(i);
        put_word((t0 - t1) & 0x00FFFFFFu);
        put_word(used);
        put_words(&command, sizeof(command));
        put_words(&memory_next, HARNESS_MEMORY_SIZE);
        put_word(float_bits(atan2f(state.R[1][0], state.R[0][0])));
        put_word(float_bits(cosf(ref.psi)));
        put_word(float_bits(sinf(ref.psi)));
        end_line();
    }
    flatctl_sh_close(handle);
    put_text("end ");
    put_word(n);
    end_line();
    return 0;
}
