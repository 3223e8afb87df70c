"""The same flight in flatctl and in RotorPy: wall-time ratio (the rotorpy extra).

One 10 s flight of the Crazyflie (RotorPy's parameters, motor dynamics tau_m = 72 ms and
aerodynamics) with the matched-bandwidth Lee controller on the helix w = 0.5 rad/s, 10 ms control:
flatctl's ``simulate`` (RK4 1 ms, rotor lag exact; one vehicle, and one vehicle of a batch of 256)
against RotorPy's ``simulate`` (its default ``solve_ivp`` RK45, rtol 1e-3, over each 10 ms step)
through :func:`flatctl.plants.rotorpy.fly_rotorpy`.  Best of a few rounds each, in one process.

Run: python -m analysis.benchmarks.rotorpy
"""

from __future__ import annotations

from ._common import best_of, pin_blas, write

pin_blas()

import os  # noqa: E402

import numpy as np  # noqa: E402

from flatctl.plants.rotorpy import fly_rotorpy  # noqa: E402
from flatctl.simulation import SimConfig, simulate  # noqa: E402
from flatctl.studies.robustness import matched_designs  # noqa: E402
from flatctl.trajectories import Helix  # noqa: E402
from flatctl.vehicle import CRAZYFLIE_2X, Effects  # noqa: E402


def main() -> None:
    import importlib.metadata

    params = CRAZYFLIE_2X.params
    effects = Effects(rotor=CRAZYFLIE_2X.rotor, aero=CRAZYFLIE_2X.aero)
    spec = next(d.spec for d in matched_designs(params) if d.key == "lee")
    ref = Helix(0.5)
    load_before = os.getloadavg()
    one = best_of(lambda: simulate(spec.build(params), ref, params, config=SimConfig(record=False), effects=effects), 5)
    batch = Helix(np.full(256, 0.5))
    many = best_of(
        lambda: simulate(spec.build(params), batch, params, config=SimConfig(record=False), effects=effects), 3
    )
    rp = best_of(lambda: fly_rotorpy(spec.build(params), ref, params, effects), 2)
    load_after = os.getloadavg()
    rows = [
        ["flatctl simulate, 1 vehicle", f"{1e3 * one:.1f}", f"{rp / one:.0f}"],
        ["flatctl simulate, 1 of a batch of 256", f"{1e3 * many / 256:.2f}", f"{rp / (many / 256):.0f}"],
        [f"RotorPy {importlib.metadata.version('rotorpy')} simulate (RK45 default)", f"{1e3 * rp:.0f}", "1"],
    ]
    notes = [
        f"Flight: {spec.label}, helix w = 0.5 rad/s, 10 s, Crazyflie with tau_m = {CRAZYFLIE_2X.tau_m * 1e3:g} ms and "
        "RotorPy's aerodynamics; 1000 controller steps in both.",
        "RotorPy's time includes its simulator loop (IMU, motion capture and estimator calls it makes every step) "
        "and the flatctl controller behind its controller interface (the adapter); the controller step itself is "
        "the same compiled code in both.",
        f"Load average before: {', '.join(f'{x:.2f}' for x in load_before)}; after: "
        f"{', '.join(f'{x:.2f}' for x in load_after)} (shared machine: rerun on a quiet one for the record).",
    ]
    write(
        "rotorpy",
        "The same flight in flatctl and in RotorPy",
        "python -m analysis.benchmarks.rotorpy",
        rows,
        ["simulator", "wall time per flight [ms]", "RotorPy / this"],
        notes,
        {
            "flatctl_one_s": one,
            "flatctl_batch256_per_vehicle_s": many / 256,
            "rotorpy_s": rp,
            "ratio_one": rp / one,
            "ratio_batch": rp / (many / 256),
            "load_before": load_before,
            "load_after": load_after,
        },  # fmt: skip
    )


if __name__ == "__main__":
    from analysis.benchmarks._common import parse_command_line

    parse_command_line("analysis.benchmarks.rotorpy", __doc__)
    main()
