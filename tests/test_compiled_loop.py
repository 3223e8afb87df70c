"""The simulator's compiled loop gives the bytes of its Python loop (flatctl.simulation.compiled).

Every built-in controller and allocator, a batch and single vehicles, with and without recording,
with vehicles that break in each way (position error, flip, non-finite state, controller singular
point): statuses, times of breaking, summaries, final states and time series are equal
(``np.array_equal``).  The reference evaluated in chunks equals the one evaluated at once, and what
cannot be compiled (a user's controller or allocator, plant effects, another plant) goes through
the Python loop.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flatctl import so3
from flatctl.controllers import Command, Controller, LeeController, MellingerController, SnapController, SnapLaw
from flatctl.controllers.snap import SnapAntiWindup
from flatctl.simulation import SimConfig, VehicleStatus, compiled, initial_state_on, simulate
from flatctl.simulation import simulator as simulator_module
from flatctl.trajectories import Helix, Waypoints
from flatctl.trajectories.flat_output import stack
from flatctl.trajectories.minsnap import minimum_snap
from flatctl.vehicle import QuadParams
from flatctl.vehicle.allocation import BoundedLeastSquares, TorquePriority
from flatctl.vehicle.effects import Effects
from flatctl.vehicle.rotors import Clamp
from flatctl.vehicle.sensing import Sensing
from flatctl.vehicle.state import VehicleState

P = QuadParams()
#: Helix rates [rad/s] from easy to beyond every controller's reach (they break in different ways).
OMEGAS = np.array([0.0, 0.5, 1.0, 1.5, 1.9, 2.2, 2.6, 3.0, 0.3, 0.7])
UPSIDE_DOWN = 8  # this vehicle starts upside down: flipped at t = 0
SPINNING = 9  # this one with body rates of 1e160 rad/s: the RK4 state overflows (non-finite)

CONTROLLERS = {
    "snap": SnapController(),
    "snap-paper": SnapController(law=SnapLaw.PAPER),
    "snap-midpoint-thrust-aw": SnapController(
        law=SnapLaw(midpoint_hold=True), anti_windup=SnapAntiWindup.THRUST, params=P.replace(s_max=900.0)
    ),
    "snap-rate-aw": SnapController(anti_windup=SnapAntiWindup.THRUST_AND_RATE),
    "mellinger": MellingerController(),
    "lee": LeeController(),
}
ALLOCATORS = [Clamp(), TorquePriority(), TorquePriority(yaw_over_thrust=False), BoundedLeastSquares((1, 2, 3, 4))]


def same(a, b) -> list[str]:
    """The fields where two results differ (empty: equal bit for bit)."""
    bad = [
        f
        for f in (*simulator_module.SimResult._SUMMARY, "saturation_fraction", "t")
        if not np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True)
    ]
    bad += [
        f"final_state.{f}"
        for f in ("r", "r_dot", "R", "omega")
        if not np.array_equal(getattr(a.final_state, f), getattr(b.final_state, f))
    ]
    assert (a.recording is None) == (b.recording is None)
    if a.recording is not None:
        for f in a.recording.__dataclass_fields__:
            x, y = getattr(a.recording, f), getattr(b.recording, f)
            if (x is None) != (y is None) or (x is not None and not np.array_equal(x, y, equal_nan=True)):
                bad.append(f"recording.{f}")
    return bad


def breaking_batch(duration: float = 3.0) -> tuple[Helix, VehicleState]:
    ref = Helix(OMEGAS, duration=duration)
    s0 = initial_state_on(ref.flat_output(0.0))
    r, v, R, w = (np.array(a) for a in (s0.r, s0.r_dot, s0.R, s0.omega))
    R[UPSIDE_DOWN] = so3.rotation_about([1, 0, 0], np.pi)
    w[SPINNING] = [1e160, 0.0, 1e160]
    return ref, VehicleState(r, v, R, w)


def both(controller, reference, initial_state=None, params=P, **config):
    a = simulate(controller, reference, params, initial_state, SimConfig(**config))
    b = simulate(controller, reference, params, initial_state, SimConfig(compiled=False, **config))
    return a, b


@pytest.fixture
def small_blocks(monkeypatch):
    """Blocks of 8 vehicles: a batch of 10 is a block of 8 (structure-of-arrays RK4) and one of 2 (scalar RK4)."""
    monkeypatch.setattr(compiled, "BLOCK", compiled.SOA_MIN)


@pytest.mark.parametrize("name", list(CONTROLLERS))
@pytest.mark.parametrize("record", [True, False])
def test_every_controller_compiled_equals_python(name, record, small_blocks):
    ref, s0 = breaking_batch()
    a, b = both(CONTROLLERS[name], ref, s0, record=record)
    assert same(a, b) == []
    # the batch breaks in several ways, so the checks are exercised
    assert {VehicleStatus.FLIPPED, VehicleStatus.NON_FINITE} <= set(a.status.tolist())
    assert a.status[0] == VehicleStatus.OK
    assert np.isnan(a.t_break[a.status == 0]).all() and np.isfinite(a.t_break[a.status != 0]).all()


def test_the_batch_breaks_in_every_way(small_blocks):
    ref, s0 = breaking_batch()
    seen = set()
    for ctrl in CONTROLLERS.values():
        a, b = both(ctrl, ref, s0, record=False)
        assert same(a, b) == []
        seen |= set(a.status.tolist())
    assert seen == set(VehicleStatus)


@pytest.mark.parametrize("allocator", ALLOCATORS, ids=lambda a: a.name)
@pytest.mark.parametrize("record", [True, False])
def test_every_allocator_compiled_equals_python(allocator, record, small_blocks):
    # rotors bounded at 900 rad/s: the fast helices saturate them
    ref, s0 = breaking_batch(duration=2.0)
    plant = P.replace(s_max=900.0)
    for ctrl in (CONTROLLERS["snap"], CONTROLLERS["lee"]):
        a, b = both(ctrl, ref, s0, params=plant, record=record, allocator=allocator)
        assert same(a, b) == []
        assert (a.saturation_fraction > 0).any()


@pytest.mark.parametrize("name", ["snap", "snap-paper", "mellinger", "lee"])
def test_single_vehicles_compiled_equal_python(name):
    ref, s0 = breaking_batch(duration=2.0)
    for i in (0, 4, 7, UPSIDE_DOWN, SPINNING):
        single = Helix(float(OMEGAS[i]), duration=2.0)
        a, b = both(CONTROLLERS[name], single, s0.vehicle(i), record=True)
        assert a.n == 1 and same(a, b) == []
        c = simulate(CONTROLLERS[name], single, P, s0.vehicle(i), SimConfig(record=False))
        assert np.array_equal(c.status, a.status) and np.array_equal(c.t_break, a.t_break, equal_nan=True)


def test_a_batch_equals_its_vehicles_flown_alone():
    ref, s0 = breaking_batch(duration=2.0)
    batch = simulate(CONTROLLERS["snap-paper"], ref, P, s0, SimConfig(record=False))
    for i in range(len(OMEGAS)):
        alone = simulate(
            CONTROLLERS["snap-paper"], Helix(float(OMEGAS[i]), duration=2.0), P, s0.vehicle(i), SimConfig(record=False)
        )
        assert batch.status[i] == alone.status[0]
        assert np.array_equal(batch.final_state.r[i], alone.final_state.r[0])
        assert np.array_equal(batch.delta[i : i + 1], alone.delta)


@pytest.mark.parametrize("record", [True, False])
def test_every_vehicle_breaking_stops_the_recording_like_the_python_loop(record, small_blocks):
    # only the fast helices, the flipped and the spinning vehicle: all break, at different times
    ref, s0 = breaking_batch(duration=3.0)
    keep = [3, 4, 5, 6, 7, UPSIDE_DOWN, SPINNING]
    sub = Helix(OMEGAS[keep], duration=3.0)
    st = VehicleState(s0.r[keep], s0.r_dot[keep], s0.R[keep], s0.omega[keep])
    a, b = both(CONTROLLERS["snap"], sub, st, record=record)
    assert (a.status != 0).all()
    assert same(a, b) == []
    if record:
        stop = int(round(np.nanmax(a.t_break) / 0.01))
        assert stop < a.recording.p.shape[0]
        assert (a.recording.p[stop:] == 0).all() and (a.recording.p[stop - 1] != 0).any()


def test_reference_in_chunks_equals_reference_at_once(monkeypatch):
    t = np.arange(1001) * 0.01
    refs = [Helix(np.linspace(0.1, 2.0, 37)), stack([Helix(0.4), Helix(1.2, radius=0.5), Helix(0.9, climb_rate=0.3)])]
    waypoints = np.array([[0.0, 0.0, 1.0], [1.0, 0.5, 1.5], [0.0, 1.0, 1.0], [-1.0, 0.0, 2.0]])
    times = np.array([0.0, 2.0, 5.0, 10.0])
    refs.append(stack([minimum_snap(Waypoints(waypoints * s, times=times)).trajectory for s in (1.0, 0.5)]))
    monkeypatch.setattr(compiled, "CHUNK_BYTES", 7 * 18 * 8 * 37)  # 7 instants of 37 vehicles
    for ref in refs:
        stream = compiled.ReferenceStream.of(ref, t)
        assert 1 <= stream.chunk < t.size
        whole = ref.flat_output(t)
        parts = [stream.evaluate(i0, i1) for i0, i1 in stream.bounds()]
        for f in dataclasses.fields(whole):
            joined = np.concatenate([getattr(p, f.name) for p in parts])
            assert np.array_equal(joined, getattr(whole, f.name)), f.name


@pytest.mark.parametrize("record", [True, False])
def test_simulation_with_the_reference_in_chunks_equals_python(monkeypatch, record, small_blocks):
    monkeypatch.setattr(compiled, "CHUNK_BYTES", 13 * 18 * 8 * len(OMEGAS))  # chunks of 13 instants
    ref, s0 = breaking_batch(duration=2.0)
    assert compiled.ReferenceStream.of(ref, np.arange(201) * 0.01).chunk == 13
    for ctrl in (CONTROLLERS["snap"], CONTROLLERS["mellinger"]):
        a, b = both(ctrl, ref, s0, record=record)
        assert same(a, b) == []


class PD(Controller):
    """A user's controller: hover thrust plus a PD law on position via the tilt (numpy)."""

    def __init__(self):
        self.dt = 0.01
        from flatctl.controllers import model_arrays

        self.params = model_arrays(P)

    def initial_memory(self, n):
        return None

    def step_into(self, state, reference, memory, out: Command):
        e = reference.r - state.r
        out.p[:] = P.m * (P.g + 4.0 * e[:, 2] - 3.0 * state.r_dot[:, 2])
        out.tau[:] = -0.01 * state.omega
        out.status[:] = 0
        return None


class OwnSnap(SnapController):
    """A subclass that overrides the step: its own code must run, not the built-in kernel."""

    def step_into(self, state, reference, memory, out):
        return super().step_into(state, reference, memory, out)


def test_what_cannot_be_compiled_goes_through_the_python_loop(monkeypatch):
    calls = []

    def spy(*args, **kwargs):
        calls.append(1)
        return compiled.run_compiled(*args, **kwargs)

    monkeypatch.setattr(simulator_module, "run_compiled", spy)
    ref = Helix(0.5, duration=0.5)
    simulate(SnapController(), ref, P, config=SimConfig(record=False))
    assert calls == [1]  # the built-in flight is compiled
    simulate(PD(), ref, P, config=SimConfig(record=False))
    simulate(OwnSnap(), ref, P, config=SimConfig(record=False))
    simulate(
        SnapController(),
        ref,
        P,
        config=SimConfig(record=False),
        effects=Effects(sensing=Sensing(position_std=0.01), seed=1),
    )
    simulate(SnapController(), ref, P, config=SimConfig(record=False, compiled=False))

    class MyClamp(Clamp):
        def allocate_into(self, *args):
            return super().allocate_into(*args)

    simulate(SnapController(), ref, P, config=SimConfig(record=False, allocator=MyClamp()))
    assert calls == [1]


@pytest.mark.parametrize("record", [True, False])
def test_a_batch_over_threads_equals_python(record):
    # 260 vehicles (>= dynamics.PARALLEL_THRESHOLD): blocks of compiled.BLOCK spread over threads
    ref, s0 = breaking_batch(duration=1.0)
    reps = 26
    big = Helix(np.tile(OMEGAS, reps), duration=1.0)
    st = VehicleState(*(np.concatenate([a] * reps) for a in (s0.r, s0.r_dot, s0.R, s0.omega)))
    a, b = both(CONTROLLERS["snap-paper"], big, st, record=record)
    assert a.n == 260 and same(a, b) == []
    assert np.array_equal(a.status[:10], a.status[250:])


def test_structure_of_arrays_rk4_equals_the_scalar_rk4():
    """dynamics.advance_soa (vehicles in columns, vectorized) gives advance_serial's bytes, inactive rows kept."""
    from flatctl.vehicle import dynamics, stack_params
    from tests.helpers import random_rotations

    rng = np.random.default_rng(7)
    n = 37
    x = np.concatenate(
        [rng.standard_normal((n, 6)), random_rotations(rng, n).reshape(n, 9), 2.0 * rng.standard_normal((n, 3))], axis=1
    )
    p = 2.0 + 8.0 * rng.random(n)
    tau = 0.05 * rng.standard_normal((n, 3))
    params = [P.replace(m=P.m * (0.5 + 0.5 * rng.random()), J_x=P.J_x * (1 + rng.random())) for _ in range(n)]
    pa = stack_params(params, n)
    active = rng.random(n) > 0.3
    ref = x.copy()
    dynamics.advance_serial(ref, p, tau, pa.m, pa.g, pa.J_x, pa.J_y, pa.J_z, 1e-3, 50, active)
    X = np.ascontiguousarray(x.T)
    work = [np.empty_like(X) for _ in range(6)]
    t = [np.ascontiguousarray(tau[:, i]) for i in range(3)]
    dynamics.advance_soa(X, p, *t, pa.m, pa.g, pa.J_x, pa.J_y, pa.J_z, 1e-3, 50, active, *work)
    assert np.array_equal(X.T, ref)
    assert np.array_equal(ref[~active], x[~active]) and not np.array_equal(ref[active], x[active])


class LateNaN(Helix):
    """A batched helix whose position is not finite after 0.5 s (a reference that is bad input)."""

    def flat_output(self, t):
        fo = super().flat_output(t)
        bad = np.asarray(t) > 0.5
        r = fo.r.copy()
        r[bad] = np.nan
        return dataclasses.replace(fo, r=r)


def test_a_reference_not_finite_in_a_later_chunk_is_the_same_error(monkeypatch):
    monkeypatch.setattr(compiled, "CHUNK_BYTES", 5 * 18 * 8 * 4)  # chunks of 5 instants
    ref = LateNaN(np.array([0.1, 0.2, 0.3, 0.4]), duration=1.0)
    for cfg in (SimConfig(record=False), SimConfig(record=True), SimConfig(compiled=False)):
        with pytest.raises(ValueError, match=r"^reference\.r is not finite; every entry must be a finite float$"):
            simulate(SnapController(), ref, P, config=cfg)


def test_vehicles_is_the_inverse_of_concatenate():
    from flatctl.simulation import SimResult

    res = simulate(SnapController(), Helix(np.linspace(0.0, 1.9, 7)), config=SimConfig(duration=0.3))
    parts = [res.vehicles(0, 2), res.vehicles(2, 3), res.vehicles(3, 7)]
    assert [p.n for p in parts] == [2, 1, 4] and res.vehicles(0, 7) is res
    back = SimResult.concatenate(parts)
    for f in ("status", "t_break", "delta", "yaw_error_max", "saturation_fraction", "first_saturation"):
        np.testing.assert_array_equal(getattr(back, f), getattr(res, f))
    np.testing.assert_array_equal(back.recording.r, res.recording.r)
    np.testing.assert_array_equal(back.final_state.R, res.final_state.R)
    with pytest.raises(ValueError, match="start < stop"):
        res.vehicles(3, 3)


# ----------------------------------------------------------------------------- compiling ahead


def test_the_driver_compiles_once_for_the_declared_argument_types(small_blocks):
    """Every flight above (every controller and allocator, recorded or not, one vehicle or many, in
    threads) called the driver with DRIVER_ARGS: compiled ahead, it is the only specialization."""
    for record in (False, True):
        for n in (1, 70):
            simulate(SnapController(), Helix(0.5, duration=0.2), [P] * n, config=SimConfig(record=record))
    assert compiled._run_blocks.signatures == [compiled.DRIVER_ARGS]


def test_shares_balance_the_compile_time():
    """Longest first, each to the lightest share: no share exceeds the mean by more than the
    longest unit (the greedy bound), and every unit lands in exactly one share."""
    from flatctl import _jit

    units = compiled._units(compiled.CompiledLaw.SNAP, compiled.AllocationKind.CLAMP)
    units += [(compiled._run_blocks, compiled.DRIVER_ARGS)]
    for n in (1, 2, 3):
        shares = _jit._shares(units, n)
        assert sorted(id(u) for s in shares for u in s) == sorted(id(u) for u in units)
        loads = [sum(_jit._weight(d) for d, _ in s) for s in shares]
        mean = sum(loads) / n
        assert max(loads) <= mean + max(_jit._weight(d) for d, _ in units)


FIRST_RUN = """
import sys, numpy as np
from numba.core import caching
from flatctl import QuadParams, _jit
from flatctl.controllers import MellingerSpec, SnapSpec
from flatctl.simulation import SimConfig, compiled, prepare_compiled, simulate
from flatctl.trajectories import Helix
calls, codes = [], []
run = _jit._compile_shares
def spy(shares):
    calls.append(shares)
    codes.extend(run(shares))
    return codes
_jit._compile_shares = spy
save = caching.IndexDataCacheFile.save
P = QuadParams()
ctrls = [SnapSpec().build(P), MellingerSpec().build(P)]
units = [u for law in (compiled.CompiledLaw.SNAP, compiled.CompiledLaw.MELLINGER)
         for u in compiled._units(law, compiled.AllocationKind.CLAMP)]
before = [_jit._in_cache(*u) for u in units]
prepare_compiled(ctrls, SimConfig())
# what the other process compiled, this one loaded from the cache (a hit, no miss), unless it had
# compiled it already as a callee of its own share (no hit, no miss: _keep_memory under _snap_memory)
children = [u for share in calls[0][1:] for u in share]
loaded = [(d.stats.cache_hits[s], d.stats.cache_misses[s], _jit._weight(d)) for d, s in children]
out = [simulate(c, Helix(1.1, duration=2.0), [P] * 9, config=SimConfig(record=True)) for c in ctrls]
np.savez(sys.argv[1], shares=[len(x) for x in calls[0]], codes=codes, before=before, loaded=loaded,
         restored=caching.IndexDataCacheFile.save is save,
         **{f"r{i}": o.recording.r for i, o in enumerate(out)}, **{f"s{i}": o.recording.s for i, o in enumerate(out)})
"""


@pytest.mark.skipif(
    not hasattr(__import__("os"), "sched_getaffinity") or len(__import__("os").sched_getaffinity(0)) < 2,
    reason="compiling in parallel needs two cores",
)
def test_a_first_run_compiled_in_parallel_flies_the_same_bytes(tmp_path):
    """A fresh process on an empty numba cache compiles the loops of two laws in two processes
    (prepare_compiled): the other process exits 0, this one loads its share from the cache, and
    the flights have the bytes this process flies with its own (warm) compiled code."""
    import os
    import subprocess
    import sys

    out = tmp_path / "first.npz"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"))
    subprocess.run([sys.executable, "-c", FIRST_RUN, str(out)], check=True, env=env, timeout=600)
    got = np.load(out)
    assert not got["before"].any()  # an empty cache
    assert len(got["shares"]) == 2 and got["codes"].tolist() == [0]  # two shares; the other process compiled its own
    hits, misses, weight = got["loaded"].T
    assert not misses.any() and (hits[weight > 0.5] == 1).all()  # and this one loaded them from the cache
    assert got["restored"]  # numba's cache save is numba's again
    from flatctl.controllers import MellingerSpec, SnapSpec

    for i, ctrl in enumerate((SnapSpec().build(P), MellingerSpec().build(P))):
        ref = simulate(ctrl, Helix(1.1, duration=2.0), [P] * 9, config=SimConfig(record=True))
        assert np.array_equal(got[f"r{i}"], ref.recording.r) and np.array_equal(got[f"s{i}"], ref.recording.s)


def test_compile_ahead_falls_back_to_compiling_here(monkeypatch):
    """A function numba does not cache never goes to another process, and when the parallel part
    fails (no fork, no semaphore) every unit is still compiled here."""
    import numba
    from numba import types

    from flatctl import _jit

    def make():
        return numba.njit(cache=False)(lambda x: x + 1.0)

    sig = types.float64(types.float64)

    def refuse(shares):
        raise AssertionError("not cachable: must not be sent to another process")

    monkeypatch.setattr(_jit, "_compile_shares", refuse)
    f, g = make(), make()
    _jit.compile_ahead([(f, sig), (g, sig)])
    assert f(1.0) == 2.0 and g(1.0) == 2.0 and len(f.overloads) == 1

    def broken(shares):
        raise OSError("fork failed")

    monkeypatch.setattr(_jit, "_compile_shares", broken)
    monkeypatch.setattr(_jit, "_cachable", lambda d: True)
    monkeypatch.setattr(_jit, "_in_cache", lambda d, s: False)
    monkeypatch.setattr(_jit.os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    f, g = make(), make()
    _jit.compile_ahead([(f, sig), (g, sig)])
    assert tuple(sig.args) in f.overloads and tuple(sig.args) in g.overloads
