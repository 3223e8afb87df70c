"""Validation of flatctl's plant in an independent physics engine (MuJoCo), ``flatctl validate``.

The paper validated its controllers in Gazebo, an engine its authors did not write.  flatctl's
results come from its own plant (:class:`~flatctl.simulation.plant.RK4Plant`); this module flies the
paper's experiment (every configuration of :func:`~flatctl.experiments.paper.paper_configurations`
over the helix sweep, with the same runner :func:`~flatctl.experiments.sweep.run_sweep`) on both
plants and on refined steps of both, and writes ``reports/validation/``:

* delta(w) and the breaking points from both plants side by side, and their differences;
* the integration-error budget that the differences are judged against: the 1 ms error of delta of
  each plant, estimated from a rerun at ``dt / refine`` (Richardson: for an order-q method the error of
  delta(h) is (delta(h) - delta(h/4)) / (1 - 4^-q)), and an order study of both integrators on a
  tumbling, torqued, thrusting body against an independent DOP853 reference (scipy);
* the same sweep with MuJoCo's default first-order integrator, to show how much delta depends on the
  integrator (the paper does not state Gazebo's).

A difference is *within the integration tolerance* when
``|delta_MuJoCo - delta_builtin| <= 2 (e_builtin + e_MuJoCo) delta_builtin + ROUNDING_FLOOR`` (e: relative
integration errors of delta): the factor 2 covers the estimate of each error, the floor the rounding of
the positions (delta is a difference of positions of about 1 m, whose last bit is 2.2e-16 m).
"""

from __future__ import annotations

import csv
import io
import json
import math
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import atomic_dir
from ..simulation.plant import Plant, RK4Plant
from ..simulation.simulator import SimConfig, VehicleStatus
from ..so3 import exp_map, hat
from ..vehicle.params import QuadParams, stack_params
from .paper import PaperConfiguration, paper_configurations
from .sweep import PAPER_OMEGAS, SweepResult, run_sweep

__all__ = [
    "BUILTIN",
    "BUILTIN_FINE",
    "MUJOCO",
    "MUJOCO_EULER",
    "MUJOCO_FINE",
    "ROUNDING_FLOOR",
    "ComparisonRow",
    "Headline",
    "OrderStudy",
    "ValidationExperiment",
    "ValidationRun",
    "ValidationSummary",
    "compare",
    "headline",
    "observed_order",
    "order_study",
    "render_readme",
    "run_validation",
    "validate",
]

#: Plant keys of a validation run.
BUILTIN, BUILTIN_FINE, MUJOCO, MUJOCO_FINE, MUJOCO_EULER = (
    "builtin",
    "builtin-fine",
    "mujoco",
    "mujoco-fine",
    "mujoco-euler",
)

#: Rounding floor of a difference of delta [m]: about 45 units in the last place of a position of 1 m
#: (2.2e-16 m each), what the two plants' different sums (and the quaternion round trip of R every 10 ms)
#: leave in positions after 1000 control periods.  Differences below 10x this are not counted as signal.
ROUNDING_FLOOR = 1e-14


@dataclass(frozen=True)
class ValidationExperiment:
    """Settings of the validation.

    Attributes
    ----------
    omegas : tuple of float
        Helix speeds [rad/s] (the paper's 0..2 step 0.1).
    params : QuadParams
        The vehicle (Table I, s_max = 300 rad/s).
    duration : float
        Helix duration T [s].
    dt_control : float
        Controller period [s] (the paper's 10 ms, zero-order hold).
    dt_physics : float
        Step of both plants [s] (1 ms); must divide ``dt_control``.
    refine : int
        The integration error of each plant is estimated from a rerun at ``dt_physics / refine``.
    euler : bool
        Also fly MuJoCo's default integrator (semi-implicit Euler) at ``dt_physics``.
    configurations : tuple of str or None
        Keys of :func:`paper_configurations` to fly (None: all).
    """

    omegas: tuple[float, ...] = PAPER_OMEGAS
    params: QuadParams = field(default_factory=QuadParams)
    duration: float = 10.0
    dt_control: float = 0.01
    dt_physics: float = 0.001
    refine: int = 4
    euler: bool = True
    configurations: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if len(self.omegas) < 1 or not all(math.isfinite(w) and w >= 0 for w in self.omegas):
            raise ValueError(f"ValidationExperiment.omegas must be finite helix speeds >= 0 rad/s, got {self.omegas!r}")
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"ValidationExperiment.duration must be finite and > 0 s, got {self.duration!r}")
        if isinstance(self.refine, bool) or not isinstance(self.refine, int) or self.refine < 2:
            raise ValueError(f"ValidationExperiment.refine must be an integer >= 2, got {self.refine!r}")
        SimConfig(dt_control=self.dt_control, dt_physics=self.dt_physics / self.refine)  # validates both steps
        if self.configurations is not None:
            known = {c.key for c in paper_configurations()}
            unknown = [k for k in self.configurations if k not in known]
            if unknown or not self.configurations:
                raise ValueError(f"ValidationExperiment.configurations: unknown {unknown}; choose from {sorted(known)}")

    @classmethod
    def quick(cls) -> ValidationExperiment:
        """A few helix speeds spanning the breaking points (previews)."""
        return cls(omegas=(0.0, 0.5, 1.0, 1.5))

    @property
    def dt_fine(self) -> float:
        return self.dt_physics / self.refine

    def plants(self) -> dict[str, Plant]:
        """The plants flown, by key (MuJoCo needs the ``mujoco`` extra)."""
        from ..plants.mujoco import MuJoCoIntegrator, MuJoCoPlant

        out: dict[str, Plant] = {
            BUILTIN: RK4Plant(self.dt_physics),
            MUJOCO: MuJoCoPlant(self.dt_physics),
            BUILTIN_FINE: RK4Plant(self.dt_fine),
            MUJOCO_FINE: MuJoCoPlant(self.dt_fine),
        }
        if self.euler:
            out[MUJOCO_EULER] = MuJoCoPlant(self.dt_physics, MuJoCoIntegrator.EULER)
        return out

    def selected(self) -> tuple[PaperConfiguration, ...]:
        cs = paper_configurations()
        return cs if self.configurations is None else tuple(c for c in cs if c.key in self.configurations)


# ----------------------------------------------------------------------------------- order study
@dataclass(frozen=True, eq=False)
class OrderStudy:
    """Errors of the plants against a DOP853 reference on one open-loop manoeuvre.

    The Table I vehicle starts at r = 0 with r_dot = (1, 0.5, 0) m/s, attitude exp(hat(0.3, -0.2, 0.5))
    and body rates omega = (3, -2, 5) rad/s, under a constant thrust 1.2 m g and body torque
    (2, -3, 1) mN m for 1 s (held in 10 ms periods, as in the simulator): it tumbles, so omega and
    its derivative are not parallel, and every term of the dynamics is exercised.

    Attributes
    ----------
    steps : tuple of float
        Integration steps h [s].
    errors : dict of str -> ndarray, shape (len(steps), 3)
        Per plant: |r - r_ref| [m], ||R - R_ref||_F, |omega - omega_ref| [rad/s] at t = 1 s.
    labels : dict of str -> str
    """

    steps: tuple[float, ...]
    errors: dict[str, np.ndarray]
    labels: dict[str, str]

    def orders(self, key: str) -> np.ndarray:
        """Observed orders log(e_i / e_{i+1}) / log(h_i / h_{i+1}), shape (len(steps) - 1, 3)."""
        e = self.errors[key]
        h = np.asarray(self.steps)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.log(e[:-1] / e[1:]) / np.log(h[:-1] / h[1:])[:, None]


ORDER_STEPS = (0.01, 0.005, 0.0025, 0.001, 0.0005)


def _reference_rhs(params: QuadParams, p: float, tau: np.ndarray):
    """Newton-Euler equations (translation, rotational) in plain numpy, independent of flatctl's kernels."""
    J = np.array([params.J_x, params.J_y, params.J_z])
    e3 = np.array([0.0, 0.0, 1.0])

    def f(_t, y):
        R = y[6:15].reshape(3, 3)
        w = y[15:18]
        return np.concatenate(
            [y[3:6], R[:, 2] * (p / params.m) - params.g * e3, (R @ hat(w)).ravel(), (tau - np.cross(w, J * w)) / J]
        )

    return f


def order_study(
    params: QuadParams = QuadParams(),
    steps: Sequence[float] = ORDER_STEPS,
    plants: dict[str, Callable[[float], Plant]] | None = None,
) -> OrderStudy:
    """Errors of each plant at each step against DOP853 (rtol 1e-13) on the tumbling manoeuvre."""
    from scipy.integrate import solve_ivp

    if plants is None:
        from ..plants.mujoco import MuJoCoIntegrator, MuJoCoPlant

        plants = {
            BUILTIN: RK4Plant,
            MUJOCO: MuJoCoPlant,
            MUJOCO_EULER: lambda h: MuJoCoPlant(h, MuJoCoIntegrator.EULER),
        }
    names = {BUILTIN: "flatctl RK4", MUJOCO: "MuJoCo RK4", MUJOCO_EULER: "MuJoCo semi-implicit Euler"}
    T, hold = 1.0, 0.01
    p = 1.2 * params.m * params.g
    tau = np.array([2e-3, -3e-3, 1e-3])
    x0 = np.zeros(18)
    x0[3:6] = (1.0, 0.5, 0.0)
    x0[6:15] = exp_map(np.array([0.3, -0.2, 0.5])).ravel()
    x0[15:18] = (3.0, -2.0, 5.0)
    ref = solve_ivp(_reference_rhs(params, p, tau), (0.0, T), x0, method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]
    pa = stack_params(params, 1)
    errors, labels = {}, {}
    for key, make in plants.items():
        e = np.empty((len(steps), 3))
        for i, h in enumerate(steps):
            plant = make(h)
            labels[key] = names.get(key, plant.describe().split(",")[0])
            x = x0[None].copy()
            for _ in range(int(round(T / hold))):
                plant.advance(x, np.array([p]), tau[None], pa, hold, np.ones(1, dtype=np.bool_))
            e[i] = (
                np.linalg.norm(x[0, 0:3] - ref[0:3]),
                np.linalg.norm(x[0, 6:15] - ref[6:15]),
                np.linalg.norm(x[0, 15:18] - ref[15:18]),
            )
        errors[key] = e
    return OrderStudy(tuple(steps), errors, labels)


# ------------------------------------------------------------------------------------------ runs
@dataclass(frozen=True, eq=False)
class ValidationRun:
    """Everything the validation measured.

    Attributes
    ----------
    experiment : ValidationExperiment
    configurations : tuple of PaperConfiguration
    sweeps : dict of str -> dict of str -> SweepResult
        ``sweeps[plant_key][config_key]``.
    seconds : dict of str -> float
        Wall time of each plant's sweeps [s] (all configurations).
    vehicle_steps : dict of str -> int
        Control periods advanced by each plant (vehicles x periods, up to the breaks).
    descriptions : dict of str -> str
        ``Plant.describe()`` of each plant.
    order : OrderStudy
    """

    experiment: ValidationExperiment
    configurations: tuple[PaperConfiguration, ...]
    sweeps: dict[str, dict[str, SweepResult]]
    seconds: dict[str, float]
    vehicle_steps: dict[str, int]
    descriptions: dict[str, str]
    order: OrderStudy


def _periods(sw: SweepResult, dt_control: float, K: int) -> int:
    tb = sw.result.t_break
    return int(sum(K if math.isnan(t) else int(round(t / dt_control)) for t in tb))


def run_validation(
    experiment: ValidationExperiment = ValidationExperiment(),
    progress: Callable[[str], None] | None = None,
) -> ValidationRun:
    """Fly the selected configurations over the sweep on every plant of ``experiment``."""
    e = experiment
    configs = e.selected()
    plants = e.plants()
    K = int(round(e.duration / e.dt_control))
    # warm-up (numba compilation of the built-in plant, MuJoCo model compilation) outside the timings
    for plant in plants.values():
        run_sweep(
            "warm-up",
            configs[0].spec,
            (0.5,),
            e.params,
            SimConfig(dt_control=e.dt_control, plant=plant, record=False),
            duration=5 * e.dt_control,
        )
    sweeps: dict[str, dict[str, SweepResult]] = {k: {} for k in plants}
    seconds = dict.fromkeys(plants, 0.0)
    steps = dict.fromkeys(plants, 0)
    for c in configs:
        for key, plant in plants.items():
            cfg = SimConfig(dt_control=e.dt_control, plant=plant, record=False)
            t0 = time.perf_counter()
            sw = run_sweep(c.label, c.spec, e.omegas, e.params, cfg, duration=e.duration)
            seconds[key] += time.perf_counter() - t0
            steps[key] += _periods(sw, e.dt_control, K)
            sweeps[key][c.key] = sw
            if progress:
                progress(f"{c.key} on {key}")
    order = order_study(e.params)
    if progress:
        progress("integrator order study")
    return ValidationRun(e, configs, sweeps, seconds, steps, {k: p.describe() for k, p in plants.items()}, order)


# ------------------------------------------------------------------------------------ comparison
@dataclass(frozen=True)
class ComparisonRow:
    """One configuration at one helix speed, on both plants.

    Attributes
    ----------
    config : str
    omega : float
        [rad/s]
    delta : dict of str -> float
        delta [m] per plant key (up to the break for broken runs).
    status : dict of str -> str
    t_break : dict of str -> float
        [s], nan if the run did not break.
    both_ok : bool
        Both plants at dt_physics tracked (the run is below the breaking point on both).
    rel_diff : float
        |delta_MuJoCo - delta_builtin| / delta_builtin at dt_physics (nan unless both_ok).
    rel_diff_fine : float
        The same at dt_physics / refine.
    err_builtin, err_mujoco : float
        Estimated relative integration error of delta at dt_physics (Richardson, order 4).
    tolerance : float
        2 (err_builtin + err_mujoco) + ROUNDING_FLOOR / delta_builtin (relative).
    rel_diff_euler : float
        |delta_MuJoCo-Euler - delta_builtin| / delta_builtin (nan if not flown or not both ok).
    """

    config: str
    omega: float
    delta: dict[str, float]
    status: dict[str, str]
    t_break: dict[str, float]
    both_ok: bool
    rel_diff: float
    rel_diff_fine: float
    err_builtin: float
    err_mujoco: float
    tolerance: float
    rel_diff_euler: float

    @property
    def within(self) -> bool:
        """True when the cross-plant difference is within the integration tolerance (or not comparable)."""
        return not self.both_ok or self.rel_diff <= self.tolerance


def _status(sw: SweepResult, i: int) -> str:
    return "ok" if sw.ok[i] else VehicleStatus(int(sw.result.status[i])).label


def _richardson(coarse: float, fine: float, refine: int, order: int = 4) -> float:
    """Relative error of ``coarse`` estimated from a run refined by ``refine`` (method of ``order``)."""
    return abs(coarse - fine) / (1.0 - float(refine) ** -order) / abs(fine) if fine != 0 else 0.0


def compare(run: ValidationRun) -> list[ComparisonRow]:
    """Every (configuration, helix speed) pair, compared across the plants."""
    rows = []
    r = run.experiment.refine
    for c in run.configurations:
        sw = {k: v[c.key] for k, v in run.sweeps.items()}
        for i, om in enumerate(sw[BUILTIN].omegas):
            delta = {k: float(s.delta[i]) for k, s in sw.items()}
            both_fine = bool(sw[BUILTIN_FINE].ok[i] and sw[MUJOCO_FINE].ok[i])
            both = bool(sw[BUILTIN].ok[i] and sw[MUJOCO].ok[i] and both_fine)
            nan = float("nan")
            b, m = delta[BUILTIN], delta[MUJOCO]
            if both and b > 0:
                rel = abs(m - b) / b
                bf, mf = delta[BUILTIN_FINE], delta[MUJOCO_FINE]
                rel_f = abs(mf - bf) / bf
                eb = _richardson(b, bf, r)
                em = _richardson(m, mf, r)
                tol = 2.0 * (eb + em) + ROUNDING_FLOOR / b
                eu = abs(delta[MUJOCO_EULER] - b) / b if MUJOCO_EULER in sw and sw[MUJOCO_EULER].ok[i] else nan
            else:
                rel = rel_f = eb = em = tol = eu = nan
            rows.append(
                ComparisonRow(
                    config=c.key,
                    omega=float(om),
                    delta=delta,
                    status={k: _status(s, i) for k, s in sw.items()},
                    t_break={k: float(s.result.t_break[i]) for k, s in sw.items()},
                    both_ok=both and b > 0,
                    rel_diff=rel,
                    rel_diff_fine=rel_f,
                    err_builtin=eb,
                    err_mujoco=em,
                    tolerance=tol,
                    rel_diff_euler=eu,
                )
            )
    return rows


def _omega_step(omegas: Sequence[float]) -> float:
    d = np.diff(np.sort(np.asarray(omegas, dtype=float)))
    return float(d.min()) if d.size else 0.0


def _bp_agree(a: float, b: float, step: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= step * (1 + 1e-9)


@dataclass(frozen=True)
class Headline:
    """The figures for the closing note."""

    max_rel_diff: float
    max_rel_diff_at: tuple[str, float]
    max_tolerance_ratio: float
    n_compared: int
    n_outside_tolerance: int
    breaking_points_agree: bool
    breaking_points_equal: bool
    max_t_break_diff: float
    max_rel_diff_euler: float
    euler_breaking_points_agree: bool


def headline(run: ValidationRun, rows: list[ComparisonRow] | None = None) -> Headline:
    rows = compare(run) if rows is None else rows
    cmp = [r for r in rows if r.both_ok]
    worst = max(cmp, key=lambda r: r.rel_diff) if cmp else None
    step = _omega_step(run.experiment.omegas)
    agree = equal = euler_agree = True
    for c in run.configurations:
        bb = run.sweeps[BUILTIN][c.key].breaking_point
        bm = run.sweeps[MUJOCO][c.key].breaking_point
        agree &= _bp_agree(bb, bm, step)
        equal &= _bp_agree(bb, bm, 0.0)
        if MUJOCO_EULER in run.sweeps:
            euler_agree &= _bp_agree(bb, run.sweeps[MUJOCO_EULER][c.key].breaking_point, step)
    tb = [
        abs(r.t_break[MUJOCO] - r.t_break[BUILTIN])
        for r in rows
        if not (math.isnan(r.t_break[MUJOCO]) or math.isnan(r.t_break[BUILTIN]))
    ]
    eul = [r.rel_diff_euler for r in cmp if not math.isnan(r.rel_diff_euler)]
    ratios = [r.rel_diff / (r.err_builtin + r.err_mujoco) for r in cmp if r.err_builtin + r.err_mujoco > 0]
    return Headline(
        max_rel_diff=worst.rel_diff if worst else float("nan"),
        max_rel_diff_at=(worst.config, worst.omega) if worst else ("", float("nan")),
        max_tolerance_ratio=max(ratios) if ratios else float("nan"),
        n_compared=len(cmp),
        n_outside_tolerance=sum(not r.within for r in cmp),
        breaking_points_agree=agree,
        breaking_points_equal=equal,
        max_t_break_diff=max(tb) if tb else 0.0,
        max_rel_diff_euler=max(eul) if eul else float("nan"),
        euler_breaking_points_agree=euler_agree,
    )


# ----------------------------------------------------------------------------------- the report
@dataclass(frozen=True)
class ValidationSummary:
    """What :func:`validate` wrote."""

    out_dir: Path
    run: ValidationRun
    headline: Headline
    seconds: float


def _num(v: float) -> float | None:
    return None if (v is None or math.isnan(v)) else float(v)


def _e(v: float, fmt: str = ".2e") -> str:
    return "-" if math.isnan(v) else format(v, fmt)


def _bp(v: float) -> str:
    return "none" if math.isnan(v) else f"{v:g}"


def _cell(row: ComparisonRow, key: str) -> str:
    return f"{row.delta[key]:.3e}" if row.status[key] == "ok" else f"✗ {row.t_break[key]:.2f} s"


def _machine() -> str:
    import mujoco
    import numba

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next((ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")), cpu)
    except OSError:
        pass
    return f"{cpu}, Python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}, mujoco {mujoco.__version__}"


def _results_json(run: ValidationRun, rows: list[ComparisonRow], head: Headline, seconds: float, command: str) -> dict:
    e = run.experiment
    return {
        "format": "flatctl plant validation v1",
        "command": command,
        "wall_time_s": seconds,
        "machine": _machine(),
        "experiment": {
            "omegas_rad_s": list(e.omegas),
            "duration_s": e.duration,
            "dt_control_s": e.dt_control,
            "dt_physics_s": e.dt_physics,
            "refine": e.refine,
            "rounding_floor_m": ROUNDING_FLOOR,
            "params": {k: getattr(e.params, k) for k in ("m", "g", "L", "J_x", "J_y", "J_z", "k_F", "k_M", "s_max")},
        },
        "plants": {
            k: {"describe": run.descriptions[k], "wall_time_s": run.seconds[k], "control_periods": run.vehicle_steps[k]}
            for k in run.sweeps
        },
        "headline": {
            "max_rel_diff_delta": _num(head.max_rel_diff),
            "max_rel_diff_at": {"config": head.max_rel_diff_at[0], "omega_rad_s": _num(head.max_rel_diff_at[1])},
            "max_diff_over_integration_error": _num(head.max_tolerance_ratio),
            "runs_compared": head.n_compared,
            "runs_outside_tolerance": head.n_outside_tolerance,
            "breaking_points_within_one_step": head.breaking_points_agree,
            "breaking_points_equal": head.breaking_points_equal,
            "max_t_break_diff_s": head.max_t_break_diff,
            "max_rel_diff_delta_mujoco_euler": _num(head.max_rel_diff_euler),
            "mujoco_euler_breaking_points_within_one_step": head.euler_breaking_points_agree,
        },
        "breaking_points_rad_s": {
            c.key: {k: _num(run.sweeps[k][c.key].breaking_point) for k in run.sweeps} for c in run.configurations
        },
        "order_study": {
            "steps_s": list(run.order.steps),
            "labels": run.order.labels,
            "errors": {
                k: {"r_m": v[:, 0].tolist(), "R_frobenius": v[:, 1].tolist(), "omega_rad_s": v[:, 2].tolist()}
                for k, v in run.order.errors.items()
            },
        },
        "runs": [
            {
                "config": r.config,
                "omega_rad_s": r.omega,
                "delta_m": r.delta,
                "status": r.status,
                "t_break_s": {k: _num(v) for k, v in r.t_break.items()},
                "compared": r.both_ok,
                "rel_diff": _num(r.rel_diff),
                "rel_diff_fine": _num(r.rel_diff_fine),
                "integration_error_builtin": _num(r.err_builtin),
                "integration_error_mujoco": _num(r.err_mujoco),
                "tolerance": _num(r.tolerance),
                "within_tolerance": r.within,
                "rel_diff_mujoco_euler": _num(r.rel_diff_euler),
            }
            for r in rows
        ],
    }


def _results_csv(run: ValidationRun, rows: list[ComparisonRow]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    keys = list(run.sweeps)
    w.writerow(
        [
            "config",
            "omega_rad_s",
            *(f"delta_{k}_m" for k in keys),
            *(f"status_{k}" for k in keys),
            *(f"t_break_{k}_s" for k in keys),
            "rel_diff",
            "rel_diff_fine",
            "integration_error_builtin",
            "integration_error_mujoco",
            "tolerance",
            "within_tolerance",
            "rel_diff_mujoco_euler",
        ]
    )
    for r in rows:
        w.writerow(
            [
                r.config,
                f"{r.omega:g}",
                *(repr(r.delta[k]) for k in keys),
                *(r.status[k] for k in keys),
                *("" if math.isnan(r.t_break[k]) else f"{r.t_break[k]:.2f}" for k in keys),
                *(
                    "" if math.isnan(v) else repr(v)
                    for v in (r.rel_diff, r.rel_diff_fine, r.err_builtin, r.err_mujoco, r.tolerance)
                ),
                "yes" if r.within else "no",
                "" if math.isnan(r.rel_diff_euler) else repr(r.rel_diff_euler),
            ]
        )
    return buf.getvalue()


FIGURES = {
    "delta_both_plants": "delta versus w on both plants (lines: flatctl's RK4; markers: MuJoCo RK4), breaking points X.",
    "relative_difference": "Relative difference of delta between the plants versus w, with the integration tolerance "
    "(left); MuJoCo's semi-implicit Euler versus flatctl's RK4 (right).",
    "integrator_order": "Errors of the plants' integrators against DOP853 on a tumbling body versus the step.",
}


def _figures(run: ValidationRun, rows: list[ComparisonRow], fig_dir: Path) -> None:
    from ..plots import plt, save_figure
    from .figures import STYLE

    fig, axes = plt.subplots(1, 2, figsize=(14, 5.5), sharey=True)
    for ax, kind in zip(axes, ("Snap", "Mellinger"), strict=True):
        for c in (c for c in run.configurations if c.controller == kind):
            color, ls, marker = STYLE.get(c.key, ("k", "-", "o"))
            b, m = run.sweeps[BUILTIN][c.key], run.sweeps[MUJOCO][c.key]
            d_b, d_m = np.maximum(b.delta, 1e-9), np.maximum(m.delta, 1e-9)
            ax.plot(b.omegas[b.ok], d_b[b.ok], color=color, ls=ls, lw=1.2, label=c.label)
            ax.plot(m.omegas[m.ok], d_m[m.ok], color=color, ls="none", marker=marker, ms=5, mfc="none")
            for sw, d, mk in ((b, d_b, "X"), (m, d_m, "P")):
                if not np.isnan(sw.breaking_point):
                    i = sw.index(sw.breaking_point)
                    ax.plot([sw.omegas[i]], [d[i]], color=color, marker=mk, ms=9, mec="k", ls="none")
        ax.set_yscale("log")
        ax.set_xlabel("helix angular speed w [rad/s]")
        ax.set_title(f"{kind}: delta, builtin (lines, X) and MuJoCo (markers, P)")
        ax.grid(alpha=0.3, which="both")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="lower right")
    axes[0].set_ylabel("delta [m]")
    save_figure(fig, fig_dir / "delta_both_plants.png")

    fig, axes = plt.subplots(1, 2, figsize=(14, 5.5))
    by = {}
    for r in rows:
        if r.both_ok:
            by.setdefault(r.config, []).append(r)
    floor = 1e-16
    for c in run.configurations:
        rs = by.get(c.key, [])
        if not rs:
            continue
        color, ls, marker = STYLE.get(c.key, ("k", "-", "o"))
        om = [r.omega for r in rs]
        axes[0].plot(om, [max(r.rel_diff, floor) for r in rs], color=color, ls=ls, marker=marker, ms=4, label=c.key)
        axes[0].plot(om, [r.tolerance for r in rs], color=color, ls=":", lw=0.8)
        eu = [(r.omega, r.rel_diff_euler) for r in rs if not math.isnan(r.rel_diff_euler)]
        if eu:
            axes[1].plot(*zip(*eu, strict=True), color=color, ls=ls, marker=marker, ms=4, label=c.key)
    axes[0].set_title(f"|delta_MuJoCo - delta_builtin| / delta_builtin (dotted: tolerance; zeros drawn at {floor:g})")
    axes[1].set_title(f"MuJoCo semi-implicit Euler vs flatctl RK4, both at {run.experiment.dt_physics * 1e3:g} ms")
    for ax in axes:
        ax.set_yscale("log")
        ax.set_xlabel("helix angular speed w [rad/s]")
        ax.grid(alpha=0.3, which="both")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    axes[0].set_ylabel("relative difference of delta")
    save_figure(fig, fig_dir / "relative_difference.png")

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5), sharex=True)
    h = np.asarray(run.order.steps)
    names = ("|r - r_ref| [m]", "||R - R_ref||_F", "|omega - omega_ref| [rad/s]")
    colors = {BUILTIN: "tab:red", MUJOCO: "tab:blue", MUJOCO_EULER: "tab:green"}
    for j, ax in enumerate(axes):
        for k, err in run.order.errors.items():
            ax.loglog(h, np.maximum(err[:, j], 1e-17), marker="o", color=colors.get(k, "k"), label=run.order.labels[k])
        for q, key, ls in ((4, BUILTIN, "--"), (1, MUJOCO_EULER, ":")):
            if key in run.order.errors:
                ax.loglog(
                    h, run.order.errors[key][0, j] * (h / h[0]) ** q, color="grey", ls=ls, lw=0.8, label=f"slope {q}"
                )
        ax.set_xlabel("step h [s]")
        ax.set_title(names[j])
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=7)
    save_figure(fig, fig_dir / "integrator_order.png")


def render_readme(run: ValidationRun, rows: list[ComparisonRow], head: Headline, seconds: float, command: str) -> str:
    """The report text."""
    e = run.experiment
    cfgs = run.configurations
    ms = e.dt_physics * 1e3
    ms_f = e.dt_fine * 1e3
    has_euler = MUJOCO_EULER in run.sweeps
    step = _omega_step(e.omegas)
    rate = {k: run.seconds[k] / max(run.vehicle_steps[k], 1) * 1e6 for k in run.sweeps}
    w_at = head.max_rel_diff_at
    lines = [
        "# Validation of flatctl's plant in an independent physics engine (MuJoCo)",
        "",
        f"Generated by `{command}` — do not edit; rerun the command.  Numbers: `results.json`, `results.csv`.  "
        f"This run took {seconds:.0f} s on {_machine()}.",
        "",
        "The paper validated its controllers in Gazebo through ROS, an engine its authors did not write.  flatctl's "
        "results come from its own plant (`flatctl.simulation.RK4Plant`).  Here the paper's experiment (every "
        "configuration of `flatctl reproduce`, the helix sweep, the same runner `run_sweep`) is flown on flatctl's "
        "plant and on `flatctl.plants.MuJoCoPlant`: the quadcopter of Table I as a free body in an MJCF model generated "
        'from `QuadParams`, the rotor thrusts and drag torques applied by four actuators at the rotor sites of the "+" '
        "layout (MuJoCo forms the roll and pitch torques from the geometry), the state read back from MuJoCo every "
        "10 ms.  Both plants get the same realized wrench from the same controllers and the same allocator.",
        "",
        "## Figures for the closing note",
        "",
        f"- **Largest relative difference in delta between the plants below the breaking points: "
        f"{_e(head.max_rel_diff)}** ({w_at[0]}, w = {w_at[1]:g} rad/s), over {head.n_compared} runs that both plants "
        f"track.  No difference exceeds {_e(head.max_tolerance_ratio, '.2f')} times the estimated {ms:g} ms "
        f"integration error of delta (the sum of both plants'), and {head.n_outside_tolerance} runs lie outside the "
        "integration tolerance.",
        f"- **Breaking points agree to within one w step ({step:g} rad/s): "
        f"{'yes' if head.breaking_points_agree else 'no'}**"
        + (" — they are equal for every configuration" if head.breaking_points_equal else "")
        + (
            "; the times of breaking are identical."
            if head.max_t_break_diff == 0
            else f"; the times of breaking differ by at most {head.max_t_break_diff:.2f} s."
        ),
    ]
    if has_euler:
        lines.append(
            f"- With MuJoCo's default integrator (semi-implicit Euler, first order) at the same {ms:g} ms step, the "
            f"relative difference of delta from flatctl's RK4 reaches {_e(head.max_rel_diff_euler, '.3g')}, while the "
            f"breaking points {'still agree' if head.euler_breaking_points_agree else 'do not all agree'} to within one "
            "step (see the last section)."
        )
    lines += [
        "",
        "## Set-up",
        "",
        "| plant | what | wall time of the sweep | per vehicle and 10 ms period |",
        "|---|---|---|---|",
    ]
    role = {
        BUILTIN: "flatctl's plant (under test)",
        MUJOCO: "the independent check",
        BUILTIN_FINE: f"flatctl's plant at {ms_f:g} ms (its integration error)",
        MUJOCO_FINE: f"MuJoCo at {ms_f:g} ms (its integration error)",
        MUJOCO_EULER: "MuJoCo's default integrator (sensitivity to the integrator)",
    }
    for k in run.sweeps:
        lines.append(f"| `{k}`: {role[k]} | {run.descriptions[k]} | {run.seconds[k]:.1f} s | {rate[k]:.0f} µs |")
    lines += [
        "",
        f"Wall times are measured in this run, for the whole simulation (controllers, allocator, plant); the sweep "
        f"is {run.vehicle_steps[BUILTIN]} vehicle periods of 10 ms on flatctl's plant (fewer than vehicles x periods "
        "where runs break).  Flatctl's plant advances each configuration's sweep as one "
        "numba-compiled batch, the MuJoCo plant steps each vehicle through MuJoCo from Python (one `mj_step(m, d, n)` "
        "call per vehicle and period; the cost is MuJoCo's RK4, four forward passes per step).  Wall times "
        "depend on the machine and its load; the numbers of the comparison do not.",
        "",
        "The MuJoCo model (`flatctl.plants.quad_mjcf(params)`): one body on a free joint with `<inertial>` mass m and "
        "diagonal inertia (J_x, J_y, J_z) at its origin (geoms are visual only, no mass, no contacts); gravity -g k; no "
        'damping, no air; rotor i an actuator `<motor site="rotor{i}" gear="0 0 k_F 0 0 ∓k_M"/>` at +L i_B, -L j_B, '
        "-L i_B, +L j_B (eq. rotors), its control the signed squared speed u_i recovered from the realized wrench by "
        "the inverse of eq. (rotors); no control range in MuJoCo (the rotor limits are the allocator's, the same for "
        "both plants).  State exchange: r = qpos[0:3], r_dot = qvel[0:3] (world), R from the quaternion qpos[3:7] with "
        "MuJoCo's `mju_mat2Quat`/`mju_quat2Mat`, omega_B = qvel[3:6] (MuJoCo's free-joint angular velocity is in the "
        "body frame; `tests/test_mujoco_plant.py` checks it on a constant-torque spin-up from a tilted attitude).  "
        "Frozen vehicles are not stepped; a non-finite state or control, a control beyond MuJoCo's 1e10, or a step "
        "MuJoCo flags as unstable (its automatic reset is disabled) gives a NaN state, which the simulator records as "
        "a non-finite break, as for flatctl's plant.",
        "",
        "## Integration-error budget",
        "",
        "### Order of the integrators",
        "",
        "A tumbling, thrusting, torqued Table I vehicle (r_dot(0) = (1, 0.5, 0) m/s, omega(0) = (3, -2, 5) rad/s, "
        "thrust 1.2 m g, body torque (2, -3, 1) mN m, 1 s) integrated by each plant against DOP853 (scipy, "
        "rtol 1e-13) on Newton-Euler equations written independently in numpy (`flatctl.experiments.validation."
        "order_study`):",
        "",
    ]
    h = run.order.steps
    lines += [
        "| plant | quantity | " + " | ".join(f"h = {x * 1e3:g} ms" for x in h) + " | observed orders |",
        "|---|---|" + "---|" * len(h) + "---|",
    ]
    for k, err in run.order.errors.items():
        orders = run.order.orders(k)
        for j, q in enumerate(("r [m]", "R (Frobenius)", "omega [rad/s]")):
            oo = ", ".join("-" if not np.isfinite(o) else f"{o:.2f}" for o in orders[:, j])
            lines.append(f"| {run.order.labels[k]} | {q} | " + " | ".join(f"{v:.2e}" for v in err[:, j]) + f" | {oo} |")
    lines += [
        "",
        "![integrator_order](figures/integrator_order.png)",
        "",
        f"### The {ms:g} ms error of delta",
        "",
        f"Each plant also flies the whole sweep at {ms_f:g} ms.  For a 4th-order method the {ms:g} ms error of delta is "
        f"(delta({ms:g} ms) - delta({ms_f:g} ms)) / (1 - {e.refine}^-4) (Richardson); the difference between the plants "
        f"is judged against 2 (e_builtin + e_MuJoCo) (relative) plus a rounding floor of {ROUNDING_FLOOR:g} m (the factor 2 "
        "covers the estimates; delta is a difference of positions of about 1 m, whose last bit is 2.2e-16 m).  If the plants integrate the same equations, "
        f"their difference must also shrink at {ms_f:g} ms.",
        "",
        f"| configuration | runs compared | max e_builtin | max e_MuJoCo | max difference ({ms:g} ms) | at w | "
        f"max difference ({ms_f:g} ms) | outside tolerance |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in cfgs:
        rs = [r for r in rows if r.config == c.key and r.both_ok]
        if not rs:
            lines.append(f"| {c.key} | 0 | - | - | - | - | - | - |")
            continue
        worst = max(rs, key=lambda r: r.rel_diff)
        lines.append(
            f"| {c.key} | {len(rs)} | {max(r.err_builtin for r in rs):.2e} | {max(r.err_mujoco for r in rs):.2e} | "
            f"{worst.rel_diff:.2e} | {worst.omega:g} | {max(r.rel_diff_fine for r in rs):.2e} | "
            f"{sum(not r.within for r in rs)} |"
        )
    lines += [
        "",
        "![relative_difference](figures/relative_difference.png)",
        "",
        "## Breaking points [rad/s]",
        "",
        "| configuration | " + " | ".join(f"`{k}`" for k in run.sweeps) + " | builtin and MuJoCo within one step |",
        "|---|" + "---|" * len(run.sweeps) + "---|",
    ]
    for c in cfgs:
        bps = {k: run.sweeps[k][c.key].breaking_point for k in run.sweeps}
        lines.append(
            f"| {c.key} | "
            + " | ".join(_bp(bps[k]) for k in run.sweeps)
            + f" | {'yes' if _bp_agree(bps[BUILTIN], bps[MUJOCO], step) else 'no'} |"
        )
    lines += [
        "",
        f"## delta [m] for every w: flatctl's plant / MuJoCo ({ms:g} ms), relative difference",
        "",
        "✗ t: the run broke at time t.",
        "",
        "| w [rad/s] | " + " | ".join(c.key for c in cfgs) + " |",
        "|---|" + "---|" * len(cfgs),
    ]
    by = {(r.config, r.omega): r for r in rows}
    for om in e.omegas:
        cells = []
        for c in cfgs:
            r = by[(c.key, float(om))]
            diff = f" ({_e(r.rel_diff, '.1e')})" if r.both_ok else ""
            cells.append(f"{_cell(r, BUILTIN)} / {_cell(r, MUJOCO)}{diff}")
        lines.append(f"| {om:g} | " + " | ".join(cells) + " |")
    lines += ["", "![delta_both_plants](figures/delta_both_plants.png)", "", "## What the differences come from", ""]
    lines += _explanations(run, rows, head)
    return "\n".join(lines).rstrip() + "\n"


def observed_order(study: OrderStudy, key: str, floor: float = 1e-11) -> tuple[float, float]:
    """Smallest and largest observed order of ``key`` over r, R, omega and the step pairs above ``floor``."""
    e = study.errors[key]
    o = study.orders(key)
    keep = (e[1:] > floor) & (e[:-1] > floor) & np.isfinite(o)
    return (float(o[keep].min()), float(o[keep].max())) if keep.any() else (float("nan"), float("nan"))


def _explanations(run: ValidationRun, rows: list[ComparisonRow], head: Headline) -> list[str]:
    """Findings computed from the data: every number and every verdict below comes from ``rows``."""
    e = run.experiment
    ms, ms_f = e.dt_physics * 1e3, e.dt_fine * 1e3
    cmp = [r for r in rows if r.both_ok]
    out = []
    lo_b, hi_b = observed_order(run.order, BUILTIN)
    lo_m, hi_m = observed_order(run.order, MUJOCO)
    if cmp:
        fine = max(r.rel_diff_fine for r in cmp)
        above = [r for r in cmp if r.rel_diff * r.delta[BUILTIN] > 10 * ROUNDING_FLOOR]
        shrink = sum(r.rel_diff_fine <= r.rel_diff for r in above)
        text = (
            f"- **Integration error.**  Below the breaking points the plants differ by at most {head.max_rel_diff:.2e} "
            f"(relative) at {ms:g} ms and by at most {fine:.2e} at {ms_f:g} ms; of the {len(above)} runs whose "
            f"{ms:g} ms difference exceeds 10x the rounding floor ({10 * ROUNDING_FLOOR:g} m), {shrink} differ less "
            f"at {ms_f:g} ms; the other {len(cmp) - len(above)} differ by less than {10 * ROUNDING_FLOOR:g} m, at the "
            "level of rounding.  "
            f"{head.n_outside_tolerance} of {len(cmp)} runs lie outside the integration tolerance."
        )
        if head.n_outside_tolerance == 0 and shrink == len(above):
            text += (
                "  The differences are the integration error of two 4th-order integrators (flatctl's RK4 on the "
                "rotation matrix with a Newton-Schulz re-projection, MuJoCo's RK4 on the quaternion), and they "
                "vanish with the step: the two plants integrate the same equations (mass, inertia, gravity, "
                "rotor geometry and mixer, frames)."
            )
        out.append(text)
        outside = [r for r in cmp if not r.within]
        for r in outside:
            sw = run.sweeps[BUILTIN][r.config]
            bp = sw.breaking_point
            gap = f"{bp - r.omega:.2g} rad/s below its breaking point" if not math.isnan(bp) else "no breaking point"
            out.append(
                f"  - outside: {r.config} at w = {r.omega:g} ({gap}): difference {r.rel_diff:.2e} against a tolerance "
                f"{r.tolerance:.2e}; at {ms_f:g} ms {r.rel_diff_fine:.2e} "
                + (
                    "(it shrinks with the step: integration error underestimated by the Richardson estimate)"
                    if r.rel_diff_fine < r.rel_diff
                    else "(it does not shrink with the step)"
                )
                + "."
            )
        ratios = np.array(
            [r.rel_diff / (r.err_builtin + r.err_mujoco) for r in cmp if r.err_builtin + r.err_mujoco > 0]
        )
        out.append(
            f"- **Accuracy of each plant.**  The estimated {ms:g} ms error of delta reaches "
            f"{max(r.err_builtin for r in cmp):.2e} for flatctl's plant and {max(r.err_mujoco for r in cmp):.2e} for "
            "MuJoCo; the difference between the plants is "
            + (
                f"{np.median(ratios):.2f} times the sum of the two (median over the runs; at most {ratios.max():.2f})"
                if ratios.size
                else "zero where both errors are zero"
            )
            + ".  Agreement between the plants validates the model and its implementation; the accuracy of each "
            f"integrator is checked separately, by the {ms_f:g} ms reruns and by the order study (observed orders "
            f"{lo_b:.2f}..{hi_b:.2f} for flatctl's RK4 and {lo_m:.2f}..{hi_m:.2f} for MuJoCo's, in r, R and omega "
            "against DOP853)."
        )
    broken = [r for r in rows if r.status[BUILTIN] != "ok" or r.status[MUJOCO] != "ok"]
    same = [
        r
        for r in broken
        if r.status[BUILTIN] == r.status[MUJOCO]
        and (
            (math.isnan(r.t_break[BUILTIN]) and math.isnan(r.t_break[MUJOCO]))
            or abs(r.t_break[BUILTIN] - r.t_break[MUJOCO]) < 1e-9
        )
    ]
    text = (
        f"- **Breaking.**  {len(broken)} runs break on at least one plant; {len(same)} of them break on both, the "
        "same way and at the same control instant; the largest difference in the time of breaking is "
        f"{head.max_t_break_diff:.2f} s."
    )
    if len(same) == len(broken):
        text += (
            "  The breaking is decided by the rotor bounds and the controller (see `reports/paper/README.md`); "
            "perturbations at the level of the integration error do not move it by one control period, so both "
            "engines find the same breaking points."
        )
    else:
        for r in (r for r in broken if r not in same):
            text += (
                f"  {r.config} at w = {r.omega:g}: builtin {r.status[BUILTIN]} "
                f"(t = {_e(r.t_break[BUILTIN], '.2f')} s), MuJoCo {r.status[MUJOCO]} "
                f"(t = {_e(r.t_break[MUJOCO], '.2f')} s)."
            )
    out.append(text)
    if MUJOCO_EULER in run.sweeps:
        eu = [r for r in cmp if not math.isnan(r.rel_diff_euler)]
        if eu:
            lo_e, hi_e = observed_order(run.order, MUJOCO_EULER)
            big = [r for r in eu if r.rel_diff_euler > 0.1]
            small = [r for r in eu if r.rel_diff_euler <= 0.1]
            text = (
                f"- **A first-order integrator changes delta.**  With MuJoCo's semi-implicit Euler at {ms:g} ms "
                f"(observed order {lo_e:.2f}..{hi_e:.2f}), delta differs from flatctl's RK4 by "
                f"{min(r.rel_diff_euler for r in eu):.2g} to {max(r.rel_diff_euler for r in eu):.3g} (relative) over "
                f"the {len(eu)} tracked runs, by more than 10 % in {len(big)} of them"
            )
            if big:
                text += f" (delta from {min(r.delta[BUILTIN] for r in big):.1e} to {max(r.delta[BUILTIN] for r in big):.1e} m)"
            if small:
                text += (
                    f"; the runs within 10 % have delta from {min(r.delta[BUILTIN] for r in small):.1e} to "
                    f"{max(r.delta[BUILTIN] for r in small):.1e} m"
                )
            text += (
                f".  The breaking points {'agree' if head.euler_breaking_points_agree else 'do not all agree'} "
                "to within one step.  The small tracking errors of the sweep are of the order of a first-order "
                f"integrator's error at {ms:g} ms, so a simulator with such an integrator (the paper does not "
                "state Gazebo's integrator or step) reports deltas that depend on its integrator; the breaking "
                "points do not."
            )
            out.append(text)
    return out


def validate(
    out_dir: Path,
    experiment: ValidationExperiment = ValidationExperiment(),
    command: str = "flatctl validate",
    progress: Callable[[str], None] | None = None,
) -> ValidationSummary:
    """Run the validation and write the report folder ``out_dir`` (replaced whole)."""
    out_dir = Path(out_dir)
    start = time.perf_counter()
    run = run_validation(experiment, progress=progress)
    rows = compare(run)
    head = headline(run, rows)
    with atomic_dir(out_dir) as tmp:
        _figures(run, rows, tmp / "figures")
        if progress:
            progress("figures")
        seconds = time.perf_counter() - start
        (tmp / "results.json").write_text(
            json.dumps(_results_json(run, rows, head, seconds, command), indent=1, allow_nan=False) + "\n"
        )
        (tmp / "results.csv").write_text(_results_csv(run, rows))
        (tmp / "README.md").write_text(render_readme(run, rows, head, seconds, command))
    return ValidationSummary(out_dir, run, head, seconds)
