"""The claims follow the data by the stated criteria: tampering with a run flips each verdict the way
the criterion says (the one-side-breaks rule, the tie tolerance, the minimum of decided speeds, realized
versus requested poles, the matched-bandwidth comparison, damping, saturation)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from flatctl.controllers.gains import GainConvention
from flatctl.controllers.snap import SnapLaw
from flatctl.simulation import SimConfig, VehicleStatus
from flatctl.studies.cascade import HypothesisResult, PairOutcome
from flatctl.studies.claims import (
    Criteria,
    Outcome,
    Reading,
    Verdict,
    breaking_causes,
    check_claims,
    compare_speeds,
    readings,
)
from flatctl.studies.paper import HoverLoop, PaperExperiment, paper_configurations, run_paper
from flatctl.studies.sweep import HelixSweep, run_sweep

CR = Criteria()
CORRECTED = SnapLaw.CORRECTED
MIDPOINT = SnapLaw(midpoint_hold=True)
PLANT, MONIC = GainConvention.PLANT, GainConvention.MONIC
OMEGAS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4)


@pytest.fixture(scope="module")
def run():
    """The experiment on 8 helix speeds (enough for >= 5 decided speeds) with a small matched set."""
    from flatctl.studies.cascade import matched_pairs

    return run_paper(PaperExperiment(omegas=OMEGAS, matched_pairs=matched_pairs((10.0, 20.0), (0.3,))))


def tamper(run, key, *, delta=None, ok=None, first_saturation=None, unbounded_ok=None):
    """A copy of ``run`` with configuration ``key``'s data replaced (per speed arrays or callables)."""
    sw = run.bounded[key]
    res = sw.result
    fields = {}
    if delta is not None:
        fields["delta"] = np.asarray(delta(sw.delta.copy()) if callable(delta) else delta, dtype=float)
    if ok is not None:
        ok = np.asarray(ok(sw.ok.copy()) if callable(ok) else ok, dtype=bool)
        status = np.where(ok, VehicleStatus.OK, np.where(sw.ok, VehicleStatus.POSITION_ERROR, res.status))
        fields["status"] = status.astype(res.status.dtype)
        fields["t_break"] = np.where(ok, np.nan, np.where(np.isnan(res.t_break), 5.0, res.t_break))
    if first_saturation is not None:
        fields["first_saturation"] = np.asarray(first_saturation, dtype=float)
    bounded = dict(run.bounded)
    bounded[key] = dataclasses.replace(sw, result=dataclasses.replace(res, **fields))
    unbounded = dict(run.unbounded)
    if unbounded_ok is not None:
        fr = run.unbounded[key]
        st = np.where(np.asarray(unbounded_ok), VehicleStatus.OK, VehicleStatus.POSITION_ERROR)
        unbounded[key] = dataclasses.replace(
            fr, result=dataclasses.replace(fr.result, status=st.astype(fr.result.status.dtype))
        )
    return dataclasses.replace(run, bounded=bounded, unbounded=unbounded)


def verdict(run, number, law, conv, criteria=CR) -> Verdict:
    return check_claims(run, criteria)[number].verdict(Reading(law, conv))


def test_readings_are_every_plausible_law_times_every_convention(run):
    rs = readings(run)
    laws = {r.snap_law for r in rs}
    assert laws == {CORRECTED, MIDPOINT, SnapLaw.PAPER_FIXED_SIGN}  # the printed law is not a reading
    assert {r.convention for r in rs} == {PLANT, MONIC} and len(rs) == 6
    for c in check_claims(run):
        assert [rv.reading for rv in c.readings] == list(rs)
        assert all(isinstance(rv.verdict, Verdict) for rv in c.readings)


def test_criteria_closed_forms():
    # the damping ratio whose step overshoot is the visible threshold
    z = CR.oscillatory_damping
    assert math.exp(-math.pi * z / math.sqrt(1 - z * z)) == pytest.approx(CR.visible_overshoot, rel=1e-12)
    # one side winning all of min_speeds speeds by chance is below 5 %, one fewer is not
    assert 0.5**CR.min_speeds < 0.05 <= 0.5 ** (CR.min_speeds - 1)
    assert CR.tie_tolerance(1e-5, 2e-5) == pytest.approx(3e-5)


def test_hold_floor_is_the_zero_order_hold():
    """The tie tolerance rests on delta(w = 0) being the error of the 10 ms hold: it vanishes with
    the period, first order for the end hold (corrected Snap, Mellinger), second for the midpoint hold."""
    cfg = {c.key: c.spec for c in paper_configurations()}
    e = PaperExperiment()
    orders = {"snap-corrected": 1, "mellinger-complex-monic": 1, "snap-corrected-midpoint": 2}
    for key, order in orders.items():
        d = [
            float(
                run_sweep(cfg[key], HelixSweep((0.0,)), e.params, SimConfig(dt_control=dt, dt_physics=0.0005)).delta[0]
            )
            for dt in (0.01, 0.005)
        ]
        assert math.log2(d[0] / d[1]) == pytest.approx(order, abs=0.15), (key, d)


# ----------------------------------------------------------------------------- claim 1
def test_a_run_that_breaks_where_the_other_flies_loses(run):
    # under plant gains the complex Mellinger breaks from the first w > 0 on, where Snap flies
    mel = run.bounded["mellinger-complex-plant"]
    snap = run.bounded["snap-corrected"]
    broke_where_snap_flies = snap.ok & ~mel.ok
    assert broke_where_snap_flies.sum() >= CR.min_speeds
    # even with a delta (up to its break) far below Snap's, the broken run loses
    tampered = tamper(run, "mellinger-complex-plant", delta=lambda d: np.where(mel.ok, d, 1e-12))
    cmp = compare_speeds(tampered, "snap-corrected", "mellinger-complex-plant")
    assert set(cmp.at(Outcome.A)) >= set(snap.omegas[broke_where_snap_flies])
    assert verdict(tampered, 1, CORRECTED, PLANT) is Verdict.REPRODUCED
    # the same speeds with Snap broken and Mellinger flying are Mellinger wins: the claim flips
    swapped = tamper(
        tamper(run, "snap-corrected", ok=lambda ok: ok & ~broke_where_snap_flies),
        "mellinger-complex-plant",
        ok=lambda ok: ok | broke_where_snap_flies,
        delta=lambda d: np.where(broke_where_snap_flies, 1.0, d),
    )
    cmp = compare_speeds(swapped, "snap-corrected", "mellinger-complex-plant")
    assert set(cmp.at(Outcome.B)) == set(snap.omegas[broke_where_snap_flies])
    assert verdict(swapped, 1, CORRECTED, PLANT) is Verdict.REFUTED
    # both broken: no speed decided, so the verdict cannot rest on any
    both = tamper(run, "snap-corrected", ok=lambda ok: ok & ~broke_where_snap_flies)
    assert compare_speeds(both, "snap-corrected", "mellinger-complex-plant").decided == 0
    assert verdict(both, 1, CORRECTED, PLANT) is Verdict.INCONCLUSIVE


def test_differences_below_the_tie_tolerance_are_ties(run):
    a, b = "snap-corrected", "mellinger-complex-monic"
    cmp = compare_speeds(run, a, b)
    sa, sb = run.bounded[a], run.bounded[b]
    assert cmp.floor_a == sa.delta[0] and cmp.floor_b == sb.delta[0]  # delta at w = 0
    assert cmp.tie_tolerance == pytest.approx(sa.delta[0] + sb.delta[0])
    k = 3  # w = 0.6: both fly
    assert sa.ok[k] and sb.ok[k]
    for factor, expected in ((0.9, Outcome.TIE), (1.1, Outcome.A)):
        d = sb.delta.copy()
        d[k] = sa.delta[k] + factor * cmp.tie_tolerance  # Mellinger worse by factor x the tolerance
        assert compare_speeds(tamper(run, b, delta=d), a, b).outcomes[k] is expected
    for factor, expected in ((0.9, Outcome.TIE), (1.1, Outcome.B)):
        d = sa.delta.copy()
        d[k] = sb.delta[k] + factor * cmp.tie_tolerance  # Snap worse
        assert compare_speeds(tamper(run, a, delta=d), a, b).outcomes[k] is expected
    # a larger hold floor widens the tolerance by as much
    d = sa.delta.copy()
    d[0] *= 3
    assert compare_speeds(tamper(run, a, delta=d), a, b).tie_tolerance == pytest.approx(3 * sa.delta[0] + sb.delta[0])


def test_ties_do_not_count_and_too_few_decided_speeds_are_inconclusive(run):
    a, b = "snap-corrected", "mellinger-complex-monic"
    cmp = compare_speeds(run, a, b)
    assert verdict(run, 1, CORRECTED, MONIC) is cmp.a_better(CR)
    both = run.bounded[a].ok & run.bounded[b].ok
    idx = np.flatnonzero(both)
    # Mellinger equal to Snap (a tie) at all but min_speeds - 1 of the speeds both fly
    keep = set(idx[-(CR.min_speeds - 1) :])
    d = np.array([run.bounded[b].delta[i] if i in keep else run.bounded[a].delta[i] for i in range(len(OMEGAS))])
    t = tamper(run, b, delta=d)
    assert compare_speeds(t, a, b).decided == CR.min_speeds - 1
    assert verdict(t, 1, CORRECTED, MONIC) is Verdict.INCONCLUSIVE
    # Snap 10x worse at every speed both fly: refuted
    worse = tamper(run, a, delta=lambda d: np.where(both, 10 * run.bounded[b].delta + 1e-3, d))
    assert verdict(worse, 1, CORRECTED, MONIC) is Verdict.REFUTED


def test_win_fraction_boundary(run):
    a, b = "snap-corrected", "mellinger-complex-plant"
    cmp = compare_speeds(run, a, b)
    n = cmp.decided
    assert cmp.wins_a == n and n >= CR.min_speeds
    strict = Criteria(win_fraction=(n - 1) / n + 1e-9)  # one loss allowed: no
    lenient = Criteria(win_fraction=(n - 1) / n)  # one loss allowed: yes
    k = int(np.flatnonzero(~run.bounded[b].ok & run.bounded[a].ok)[0])
    t = tamper(run, a, ok=lambda ok: np.where(np.arange(ok.size) == k, False, ok))
    t = tamper(
        t,
        b,
        ok=lambda ok: np.where(np.arange(ok.size) == k, True, ok),
        delta=lambda d: np.where(np.arange(d.size) == k, 1e-3, d),
    )
    assert compare_speeds(t, a, b).wins_b == 1
    assert verdict(t, 1, CORRECTED, PLANT, strict) is Verdict.REFUTED
    assert verdict(t, 1, CORRECTED, PLANT, lenient) is Verdict.REPRODUCED


# ----------------------------------------------------------------------------- claim 2
def _matched(run, complex_breaks_later: bool):
    """The run's matched pairs with breaking points set: complex later (True) or the real partner later."""
    h = run.matched
    outs = tuple(
        dataclasses.replace(o, complex_breaking=1.2, real_breaking=0.4)
        if complex_breaks_later
        else dataclasses.replace(o, complex_breaking=0.4, real_breaking=1.2)
        for o in h.outcomes
    )
    assert all(isinstance(o, PairOutcome) for o in outs)
    return dataclasses.replace(run, matched=HypothesisResult(h.base, h.sweep, outs))


def test_complex_attitude_claim_rests_on_realized_poles_and_matched_bandwidth(run):
    ev = {rv.reading.convention: rv.evidence for rv in check_claims(run)[2].readings}
    assert ev[PLANT].complex_realizes_complex and not ev[MONIC].complex_realizes_complex  # -38.9, -12.1 under monic
    # under monic the run shows the paper's observation (complex set far better), from a real-pole set
    assert ev[MONIC].observed
    # matched bandwidth where complex pairs never break later: refuted under every reading
    against = _matched(run, complex_breaks_later=False)
    assert all(rv.verdict is Verdict.REFUTED for rv in check_claims(against)[2].readings)
    # complex pairs beating their partners do not make the monic observation a complex-pole effect
    favour = _matched(run, complex_breaks_later=True)
    assert verdict(favour, 2, CORRECTED, MONIC) is Verdict.INCONCLUSIVE
    # ... while a complex set that realizes complex poles (plant) and flies where the real set breaks does
    mel = run.bounded["mellinger-complex-plant"]
    flying = tamper(favour, "mellinger-complex-plant", ok=np.ones_like(mel.ok), delta=np.full(mel.delta.shape, 1e-4))
    assert verdict(flying, 2, CORRECTED, PLANT) is Verdict.REPRODUCED
    assert verdict(dataclasses.replace(flying, matched=against.matched), 2, CORRECTED, PLANT) is Verdict.REFUTED
    # without a matched comparison, the plant run alone (nothing flies at w > 0) cannot tell
    assert verdict(dataclasses.replace(run, matched=None), 2, CORRECTED, PLANT) is Verdict.INCONCLUSIVE


# ----------------------------------------------------------------------------- claim 3
def test_complex_poles_do_not_affect_follows_the_same_test(run):
    parts = {rv.reading: rv.evidence.parts for rv in check_claims(run)[3].readings}
    snap_half, mel_half = parts[Reading(CORRECTED, MONIC)]
    assert snap_half.realizes_complex and snap_half.verdict is Verdict.REPRODUCED
    # the monic Mellinger position loop passes the same test, but its 'complex' set realizes real poles
    assert mel_half.same and not mel_half.realizes_complex and mel_half.verdict is Verdict.INCONCLUSIVE
    # under plant gains both break from the first w > 0: inconclusive; if both flew alike, reproduced
    assert verdict(run, 3, CORRECTED, PLANT) is Verdict.INCONCLUSIVE
    base = run.bounded["mellinger-complex-plant"]
    t = run
    for key in ("mellinger-complex-plant", "mellinger-complex-position-plant"):
        t = tamper(t, key, ok=np.ones_like(base.ok), delta=np.linspace(1e-4, 1e-3, base.ok.size))
    assert verdict(t, 3, CORRECTED, PLANT) is Verdict.REPRODUCED
    # complex Snap poles tripling delta at one speed: affected, refuted
    d = run.bounded["snap-corrected-complex"].delta.copy()
    d[3] = 3 * run.bounded["snap-corrected"].delta[3] + 1e-3
    assert verdict(tamper(run, "snap-corrected-complex", delta=d), 3, CORRECTED, MONIC) is Verdict.REFUTED
    # the midpoint law flew no complex Snap poles: its Snap half is not flown
    assert parts[Reading(MIDPOINT, MONIC)][0].complex is None


# ----------------------------------------------------------------------------- claim 4
def test_oscillation_claim_is_tested_only_by_configurations_that_can_oscillate(run):
    k = int(np.argmin(np.abs(np.asarray(OMEGAS) - CR.figure_omega)))
    radius = run.experiment.sweep.radius
    assert verdict(run, 4, CORRECTED, PLANT) is Verdict.REFUTED  # damping 0.164 realized: the runs break
    assert verdict(run, 4, CORRECTED, MONIC) is Verdict.INCONCLUSIVE  # damping >= 0.958 only
    t = run
    for key in ("mellinger-complex-plant", "mellinger-complex-position-plant"):
        sw = run.bounded[key]
        ok, d = sw.ok.copy(), sw.delta.copy()
        ok[k], d[k] = True, 0.5 * CR.negligible_fraction * radius
        t = tamper(t, key, ok=ok, delta=d)
    assert verdict(t, 4, CORRECTED, PLANT) is Verdict.REPRODUCED
    d = t.bounded["mellinger-complex-plant"].delta.copy()
    d[k] = 2 * CR.negligible_fraction * radius
    assert verdict(tamper(t, "mellinger-complex-plant", delta=d), 4, CORRECTED, PLANT) is Verdict.REFUTED
    # a large error of a configuration that cannot oscillate (monic: real poles) tests nothing
    d = run.bounded["mellinger-complex-monic"].delta.copy()
    d[k] = 0.5
    assert verdict(tamper(run, "mellinger-complex-monic", delta=d), 4, CORRECTED, MONIC) is Verdict.INCONCLUSIVE


# ----------------------------------------------------------------------------- claim 5, breaking points
def test_rotor_bound_claim_and_finite_horizon_artefacts(run):
    causes = breaking_causes(run)
    real_monic = causes["mellinger-real-monic"]
    # the real monic Mellinger breaks without saturating, its hover loop unstable: a finite-horizon artefact
    assert real_monic.broke and not real_monic.saturated_before_break and real_monic.unstable
    assert real_monic.horizon_artefact and not real_monic.caused_by_bounds
    assert verdict(run, 5, CORRECTED, MONIC) is Verdict.REFUTED
    # saturated before the break and flying without bounds: caused by the bounds, and the claim holds
    sw = run.bounded["mellinger-real-monic"]
    i = sw.index(real_monic.omega_star)
    fs = sw.first_saturation.copy()
    fs[i] = real_monic.t_break - 1.0
    free_ok = run.unbounded["mellinger-real-monic"].ok.copy()
    free_ok[i] = True
    t = tamper(run, "mellinger-real-monic", first_saturation=fs, unbounded_ok=free_ok)
    fixed = breaking_causes(t)["mellinger-real-monic"]
    assert fixed.caused_by_bounds and not fixed.horizon_artefact
    others = [
        c
        for k, c in breaking_causes(t).items()
        if k.endswith("monic") or k in ("snap-corrected", "snap-corrected-complex")
    ]
    assert verdict(t, 5, CORRECTED, MONIC) is (
        Verdict.REPRODUCED if all(c.caused_by_bounds for c in others) else Verdict.REFUTED
    )
    # a stable hover loop is not an artefact
    stable = dataclasses.replace(run, hover={**run.hover, "mellinger-real-monic": HoverLoop(-1.0, 0.99)})
    assert not breaking_causes(stable)["mellinger-real-monic"].horizon_artefact
    # the hover linearization agrees with the sign of the continuous and the sampled loop
    for h in run.hover.values():
        assert (h.max_real < 0) == (h.spectral_radius < 1)
