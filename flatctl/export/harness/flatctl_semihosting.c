/*
 * flatctl Cortex-M4F harness: ARM semihosting (console, files, exit) for QEMU.
 * Written by flatctl export c --target cortex-m4f (package data of flatctl/export/harness/).
 */

#include "flatctl_semihosting.h"

enum {
    SYS_OPEN = 0x01,
    SYS_CLOSE = 0x02,
    SYS_WRITE0 = 0x04,
    SYS_READ = 0x06,
    SYS_GET_CMDLINE = 0x15,
    SYS_EXIT_EXTENDED = 0x20,
    ADP_STOPPED_APPLICATION_EXIT = 0x20026
};

static int semihosting_call(int operation, void *argument)
{
    register int r0 __asm__("r0") = operation;
    register void *r1 __asm__("r1") = argument;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void flatctl_sh_write0(const char *text)
{
    semihosting_call(SYS_WRITE0, (void *)text);
}

int flatctl_sh_open_read(const char *path)
{
    uint32_t length = 0;
    uint32_t block[3];
    while (path[length] != '\0') {
        length++;
    }
    block[0] = (uint32_t)path;
    block[1] = 1; /* "rb" */
    block[2] = length;
    return semihosting_call(SYS_OPEN, block);
}

int flatctl_sh_read(int handle, void *buffer, uint32_t n)
{
    uint32_t block[3];
    block[0] = (uint32_t)handle;
    block[1] = (uint32_t)buffer;
    block[2] = n;
    return semihosting_call(SYS_READ, block) == 0 ? 0 : -1; /* returns the bytes not read */
}

void flatctl_sh_close(int handle)
{
    uint32_t block[1];
    block[0] = (uint32_t)handle;
    semihosting_call(SYS_CLOSE, block);
}

int flatctl_sh_cmdline(char *buffer, uint32_t size)
{
    uint32_t block[2];
    block[0] = (uint32_t)buffer;
    block[1] = size;
    return semihosting_call(SYS_GET_CMDLINE, block) == 0 ? 0 : -1;
}

void flatctl_sh_exit(int status)
{
    uint32_t block[2];
    block[0] = ADP_STOPPED_APPLICATION_EXIT;
    block[1] = (uint32_t)status;
    for (;;) {
        semihosting_call(SYS_EXIT_EXTENDED, block);
    }
}
