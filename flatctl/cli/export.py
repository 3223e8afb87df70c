"""``flatctl export c``: the generated C controllers, for a flight-controller build."""

from __future__ import annotations

from pathlib import Path

import click

from .errors import BadInput, EnvironmentFailure, debug_option, guarded

#: The targets of ``--target``: the host's compiler, or the Crazyflie's processor class.
TARGETS = ("host", "cortex-m4f")
#: Records per controller of ``--emulate``.
EMULATE_RECORDS = 300


@click.group("export")
def command() -> None:
    """Export the generated controllers (C99 for a flight controller)."""


@command.command("c")
@click.option(
    "--out",
    type=click.Path(file_okay=True, dir_okay=True, path_type=Path),
    required=True,
    help="Folder to write: new, empty, or holding a previous flatctl export (other files are left alone).",
)
@click.option(
    "--controller",
    "controllers",
    type=click.Choice(["snap", "mellinger", "lee"]),
    multiple=True,
    help="Controller(s) to export (repeatable; default: all three).",
)
@click.option(
    "--target",
    type=click.Choice(TARGETS),
    default="host",
    show_default=True,
    help="cortex-m4f: also cross-compile for the Crazyflie's processor (thumbv7em, FPv4-SP, hard-float ABI, "
    "single precision, -O2 and -Os, -Werror) into DIR/cortex-m4f/ with the QEMU harness, and report code size, "
    "worst-case stack (libm included) and the absence of double-precision code.  Needs the Debian packages "
    "gcc-arm-none-eabi and libnewlib-arm-none-eabi.",
)
@click.option(
    "--check/--no-check",
    default=False,
    show_default=True,
    help="--target host: compile the exported sources with the system compiler (-std=c99 -Wall -Wextra -Werror "
    "-pedantic -Wdouble-promotion), in double and in float (-DFLATCTL_USE_FLOAT).",
)
@click.option(
    "--emulate/--no-emulate",
    default=False,
    show_default=True,
    help=f"--target cortex-m4f: run each harness under qemu-system-arm (mps2-an386, Cortex-M4 with FPU) on "
    f"{EMULATE_RECORDS} seeded states and compare with the host's float build (statuses, bit patterns, libm); "
    "print instructions per step and the stack used.  Needs qemu-system-arm and a host C compiler.",
)
@debug_option
def c(out: Path, controllers: tuple[str, ...], target: str, check: bool, emulate: bool, debug: bool = False) -> None:
    """Write a header and a source per controller, the common header and a README (how to build them
    into a flight controller, e.g. a Crazyflie out-of-tree controller); with --target cortex-m4f, the
    cross-compiled build and its measurements too."""
    from ..export import CONTROLLERS, CompilerError, OutputError, export_c
    from ..export.compiler import check_compiles, find_compiler
    from ..export.sources import check_destination

    chosen = tuple(dict.fromkeys(controllers)) or CONTROLLERS
    if target == "cortex-m4f" and check:
        raise BadInput("--check compiles with the host compiler (--target host); --target cortex-m4f cross-compiles")
    if target == "host" and emulate:
        raise BadInput("--emulate runs the Cortex-M4F build: it needs --target cortex-m4f")
    try:
        check_destination(out)
        if check:
            find_compiler()
    except OutputError as exc:
        raise click.UsageError(str(exc)) from None
    except CompilerError as exc:
        raise click.UsageError(f"--check: {exc}") from None
    if target == "cortex-m4f":
        _cortex_m4f(out, chosen, emulate, debug)
        return
    try:
        written = export_c(out, chosen)
    except OutputError as exc:
        raise click.UsageError(str(exc)) from None
    click.echo(f"exported {', '.join(chosen)} to {out} ({len(written)} files: {', '.join(p.name for p in written)})")
    if check:
        files = [p.name for p in written if p.suffix == ".c"]
        for precision, defines in (("double", ()), ("float", ("-DFLATCTL_USE_FLOAT",))):
            try:
                check_compiles(out, files, defines)
            except CompilerError as exc:
                raise click.ClickException(str(exc)) from exc
            click.echo(f"compiles   : {', '.join(files)} in {precision} (-std=c99 -Wall -Wextra -Werror -pedantic)")


def _cortex_m4f(out: Path, chosen: tuple[str, ...], emulate: bool, debug: bool) -> None:
    from ..export import CompilerError
    from ..export.cortex_m4f import FLAGS, Toolchain, ToolchainError, export_cortex_m4f

    try:
        toolchain = Toolchain.find()
        emulator = None
        if emulate:
            from ..export.compiler import find_compiler
            from ..export.emulator import Emulator

            emulator = Emulator.find()
            find_compiler()
    except ToolchainError as exc:
        raise EnvironmentFailure(f"--target cortex-m4f: {exc}") from None
    except CompilerError as exc:
        raise EnvironmentFailure(f"--emulate: {str(exc).splitlines()[0]}") from None
    written, build = guarded(debug, lambda: export_cortex_m4f(out, chosen, toolchain=toolchain))
    click.echo(f"exported {', '.join(chosen)} to {out} ({len(written)} files; the Cortex-M4F build in {build.folder})")
    click.echo(f"compiler   : {build.toolchain.version}, newlib {build.toolchain.newlib}")
    click.echo(f"flags      : {' '.join(FLAGS)} (-O2, -Os)")
    budget = build.budget
    click.echo(f"budget     : {budget.flash} B of flash (with libm), {budget.stack} B of stack per controller")
    for b in build.builds:
        ok = "within budget" if b.within(budget) else "OVER BUDGET"
        double = "no double" if not b.double else f"DOUBLE: {', '.join(b.double[:3])}"
        click.echo(
            f"  {b.controller:9s} {b.optimization}: object text {b.object.text} B, data {b.object.data}, bss "
            f"{b.object.bss}; with libm {b.linked.flash} B; stack <= {b.stack.bytes} B "
            f"({' -> '.join(f for f, _ in b.stack.chain)}); {double}; {ok}"
        )
    if emulator is not None:
        guarded(debug, lambda: _emulate(build, emulator))
    if any(b.double or not b.within(budget) for b in build.builds):
        raise EnvironmentFailure("the Cortex-M4F build has double-precision code or is over budget (see above)")


def _emulate(build, emulator) -> None:
    from ..controllers.specs import LeeSpec, MellingerSpec, SnapSpec
    from ..export.c_backend import config_struct, memory_struct, reference_struct, state_struct
    from ..export.emulator import compare_with_host, run_harness, seeded_inputs

    specs = {"snap": SnapSpec(), "mellinger": MellingerSpec(), "lee": LeeSpec()}
    state, reference, memory = seeded_inputs(EMULATE_RECORDS, seed=0)
    click.echo(f"emulated   : {emulator.version}, {EMULATE_RECORDS} seeded states per controller (default gains)")
    for b in build.builds:
        ctrl = specs[b.controller].build()
        mem = memory if b.controller == "snap" else None
        run = run_harness(
            build.path(b, "harness"),
            b.controller,
            config_struct(ctrl, "float")[0],
            state_struct(state, "float"),
            reference_struct(reference, "float"),
            memory_struct(mem, "float") if mem is not None else None,
            emulator=emulator,
        )
        cmp = compare_with_host(run, ctrl, state, reference, mem, calls=b.undefined)
        n = EMULATE_RECORDS
        libm = ", ".join(f"{fn} {int((u > 0).sum())} differ (<= {int(u.max())} ulp)" for fn, u in cmp.libm_ulps.items())
        click.echo(
            f"  {b.controller:9s} {b.optimization}: statuses equal {int(cmp.status_equal.sum())}/{n}, "
            f"bit-identical to the host float build {int(cmp.identical.sum())}/{n} "
            f"(libm: {libm}; max rel. difference {cmp.max_relative:.1e}); instructions per step "
            f"{run.instructions.min()}..{run.instructions.max()} (mean {run.instructions.mean():.0f}); "
            f"stack used {run.stack.max()} B (bound {b.stack.bytes} B)"
        )
        if not cmp.status_equal.all() or not (cmp.identical | ~cmp.libm_equal).all():
            raise RuntimeError(
                f"{b.controller} {b.optimization}: the emulated step differs from the host float build where "
                "both C libraries agree"
            )
