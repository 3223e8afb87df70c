"""Symbolic derivations (sympy) of flatctl's equations.

Each topic module derives a set of equations of the paper, checks the printed
equations against the derivation, and generates the numeric kernels in
``flatctl/_generated/``.  Run them all with ``python -m derivations`` (or
``flatctl derive``); the derivation report goes to ``reports/derivations/README.md``.

Topics
------
model          rigid-body model and rotor mixing (eqs. rotors, translation, rotational)
translational  1. translational flatness chain r''', r''''
snap_map       2. snap map (eqs. proj_2) and the Snap control laws
heading        3. heading kinematics: psi_dot, omega_z (eq. om_k), alpha_z (eq. al_k)
flat_outputs   4. flat-output map (eqs. i_b, proj_1), attitude error e_R
helix          5. helix reference and sigma time scaling
control_laws   6. the Snap, Mellinger and Lee control laws, each defined once: generated for
               numba and CasADi (control_laws.py) and as C99 (c/)
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["GENERATED_DIR", "REPORT_DIR", "TOPICS", "generate_all"]

ROOT = Path(__file__).resolve().parents[1]
GENERATED_DIR = ROOT / "flatctl" / "_generated"
REPORT_DIR = ROOT / "reports" / "derivations"
TOPICS = ("model", "translational", "snap_map", "heading", "flat_outputs", "helix", "control_laws")


def generate_all(out_dir: Path):
    """Run every topic, writing generated modules into ``out_dir``; return the results."""
    import importlib

    from .codegen import generated_header, write_module

    results = []
    for name in TOPICS:
        module = importlib.import_module(f"{__name__}.{name}")
        results.append(module.generate(out_dir))
    files = sorted(f for r in results for f in r.files if "/" not in f and f.endswith(".py"))
    init = (
        generated_header("derivations/__init__.py", "index of the generated kernels")
        + '"""Kernels generated from the sympy derivations in ``derivations/``; no sympy at run time."""\n\n'
        f"MODULES = {tuple(f.removesuffix('.py') for f in files)!r}\n"
    )
    write_module(out_dir, "__init__.py", init)
    return results
