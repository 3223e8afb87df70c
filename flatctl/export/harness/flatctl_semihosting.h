/*
 * flatctl Cortex-M4F harness: ARM semihosting (console, files, exit) for QEMU.
 * Written by flatctl export c --target cortex-m4f (package data of flatctl/export/harness/).
 *
 * Semihosting calls are "bkpt 0xab" with the operation in r0 and a pointer to its argument
 * block in r1 (ARM's "Semihosting for AArch32 and AArch64", version 2).  QEMU serves them with
 * -semihosting-config enable=on,target=native.
 */

#ifndef FLATCTL_SEMIHOSTING_H
#define FLATCTL_SEMIHOSTING_H

#include <stdint.h>

/** Write a NUL-terminated string to the semihosting console (SYS_WRITE0). */
void flatctl_sh_write0(const char *text);

/** Open a host file for reading in binary mode (SYS_OPEN, mode "rb"); -1 on failure. */
int flatctl_sh_open_read(const char *path);

/** Read exactly n bytes (SYS_READ); 0 on success, -1 on a short read. */
int flatctl_sh_read(int handle, void *buffer, uint32_t n);

/** Close a host file (SYS_CLOSE). */
void flatctl_sh_close(int handle);

/** The command line QEMU was given (-semihosting-config arg=...), NUL-terminated (SYS_GET_CMDLINE);
 *  0 on success. */
int flatctl_sh_cmdline(char *buffer, uint32_t size);

/** End the emulation with an exit status (SYS_EXIT_EXTENDED, ADP_Stopped_ApplicationExit). */
void flatctl_sh_exit(int status) __attribute__((noreturn));

#endif /* FLATCTL_SEMIHOSTING_H */
