"""Validation of flatctl's plant in an independent physics engine (MuJoCo), ``flatctl validate``.

The paper validated its controllers in Gazebo, an engine its authors did not write.  flatctl's
results come from its own plant (:class:`~flatctl.simulation.plant.RK4Plant`); this module flies the
paper's experiment (every configuration of :func:`~flatctl.studies.paper.paper_configurations`
over the helix sweep, with the same runner :func:`~flatctl.studies.sweep.run_sweep`) on both
plants and on refined steps of both (rendered into ``reports/validation/`` by ``analysis/validation.py``):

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

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..simulation.plant import Plant, RK4Plant
from ..simulation.simulator import SimConfig, VehicleStatus
from ..so3 import exp_map, hat
from ..vehicle.params import QuadParams, stack_params
from .executors import Executor
from .paper import PaperConfiguration, paper_configurations
from .sweep import NO_BREAK, PAPER_OMEGAS, HelixSweep, SweepResult, run_sweep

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
    "breaking_points_agree",
    "compare",
    "headline",
    "observed_order",
    "omega_step",
    "order_study",
    "run_validation",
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
    executor: Executor | None = None,
) -> ValidationRun:
    """Fly the selected configurations over the sweep on every plant of ``experiment``."""
    e = experiment
    configs = e.selected()
    plants = e.plants()
    K = int(round(e.duration / e.dt_control))
    # warm-up (numba compilation of the built-in plant, MuJoCo model compilation) outside the timings
    for plant in plants.values():
        run_sweep(
            configs[0].spec,
            HelixSweep((0.5,), duration=5 * e.dt_control),
            e.params,
            SimConfig(dt_control=e.dt_control, plant=plant, record=False),
        )
    sweeps: dict[str, dict[str, SweepResult]] = {k: {} for k in plants}
    seconds = dict.fromkeys(plants, 0.0)
    steps = dict.fromkeys(plants, 0)
    for c in configs:
        for key, plant in plants.items():
            cfg = SimConfig(dt_control=e.dt_control, plant=plant, record=False)
            t0 = time.perf_counter()
            sw = run_sweep(c.spec, HelixSweep(e.omegas, duration=e.duration), e.params, cfg, executor=executor)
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


def omega_step(omegas: Sequence[float]) -> float:
    """Smallest spacing of a helix sweep [rad/s] (0 for one speed)."""
    d = np.diff(np.sort(np.asarray(omegas, dtype=float)))
    return float(d.min()) if d.size else 0.0


def breaking_points_agree(a: float, b: float, step: float) -> bool:
    """Two breaking points [rad/s] within ``step`` of each other (NO_BREAK agrees only with NO_BREAK)."""
    if a == NO_BREAK or b == NO_BREAK:
        return a == b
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
    step = omega_step(run.experiment.omegas)
    agree = equal = euler_agree = True
    for c in run.configurations:
        bb = run.sweeps[BUILTIN][c.key].breaking_point.omega_star
        bm = run.sweeps[MUJOCO][c.key].breaking_point.omega_star
        agree &= breaking_points_agree(bb, bm, step)
        equal &= breaking_points_agree(bb, bm, 0.0)
        if MUJOCO_EULER in run.sweeps:
            euler_agree &= breaking_points_agree(bb, run.sweeps[MUJOCO_EULER][c.key].breaking_point.omega_star, step)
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


def observed_order(study: OrderStudy, key: str, floor: float = 1e-11) -> tuple[float, float]:
    """Smallest and largest observed order of ``key`` over r, R, omega and the step pairs above ``floor``."""
    e = study.errors[key]
    o = study.orders(key)
    keep = (e[1:] > floor) & (e[:-1] > floor) & np.isfinite(o)
    return (float(o[keep].min()), float(o[keep].max())) if keep.any() else (float("nan"), float("nan"))
