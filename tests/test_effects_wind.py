"""Wind: the Dryden samples have the MIL-F-8785C spectra and variances; the low-altitude relations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, signal

from flatctl.wind import FT, TURBULENCE_W20, Dryden, Wind, WindField


def samples(wind: Wind, seeds, K: int, h: float) -> np.ndarray:
    field = WindField([wind] * len(seeds), seeds, h)
    return np.stack([field.next() for _ in range(K)], axis=1)  # (M, K, 3)


def test_psd_forms_integrate_to_the_variances():
    d = Dryden((1.2, 0.8, 0.5), (30.0, 30.0, 5.0))
    V = 3.0
    for i, s in enumerate(d.sigma):
        var, _ = integrate.quad(lambda w, i=i: d.psd(w, V)[i], 0, np.inf, limit=200)
        assert var == pytest.approx(s**2, rel=1e-8)


def test_dryden_samples_have_the_dryden_spectrum():
    """Welch estimate (scipy.signal.welch, Hann, 2048-sample segments, 32 seeds x 16384 samples at
    100 Hz) against the one-sided Dryden PSD, averaged over six log-spaced bands from 0.25 to 5 Hz.

    Tolerance 10 % per band: each band averages >= 3 frequency bins of ~430 segment periodograms,
    a relative standard error under 3 %; the aliasing of the sampled process adds < 1 % below 5 Hz
    (a tenth of the Nyquist frequency) for T = L / V >= 1 s."""
    h, K, M = 0.01, 16384, 32
    turb = Dryden((1.0, 0.7, 0.4), (4.0, 3.0, 2.0))
    wind = Wind((2.0, 0.0, 0.0), turb)  # along x: the turbulence axes are the world axes
    y = samples(wind, range(M), K, h) - np.array(wind.mean)
    f, Pxx = signal.welch(y, fs=1 / h, nperseg=2048, axis=1)
    Pxx = Pxx.mean(axis=0)  # (F, 3)
    expected = turb.psd_hz(f, wind.airspeed).T
    edges = np.geomspace(0.25, 5.0, 7)
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        band = (f >= lo) & (f < hi)
        assert band.sum() >= 3
        ratio = Pxx[band].mean(axis=0) / expected[band].mean(axis=0)
        assert np.all(np.abs(ratio - 1) < 0.10), (lo, hi, ratio)


def test_dryden_starts_stationary_with_the_stated_intensities():
    """First samples over 4000 seeds: variance sigma^2 within 10 % (standard error sqrt(2/4000) = 2.2 %)."""
    turb = Dryden((1.5, 1.0, 0.5), (20.0, 20.0, 3.0))
    y = samples(Wind((0.0, 3.0, 0.0), turb), range(4000), 2, 0.01)
    # mean wind along +y: u is world y, v = k x u is world -x, w is world z
    first = y[:, 0]
    var = np.array([first[:, 1].var(), first[:, 0].var(), first[:, 2].var()])
    np.testing.assert_allclose(var, np.square(turb.sigma), rtol=0.10)


def test_same_seed_same_gusts_other_seed_other_gusts():
    wind = Wind((2.0, 0.0, 0.0), Dryden.low_altitude(TURBULENCE_W20["light"]))
    a = samples(wind, [5, 5, 6], 50, 0.01)
    np.testing.assert_array_equal(a[0], a[1])
    assert not np.array_equal(a[0], a[2])
    alone = samples(wind, [6], 50, 0.01)
    np.testing.assert_array_equal(alone[0], a[2])


def test_low_altitude_relations_of_mil_f_8785c():
    """At 1000 ft the low-altitude model meets the medium-altitude one: L_u = L_v = L_w = 1000 ft and
    sigma_u = sigma_v = sigma_w (0.177 + 0.000823 h = 1); sigma_w = 0.1 W_20 at every height."""
    d = Dryden.low_altitude(20.0, altitude=1000 * FT)
    np.testing.assert_allclose(d.length, [1000 * FT] * 3, rtol=1e-12)
    np.testing.assert_allclose(d.sigma, [2.0] * 3, rtol=1e-12)
    low = Dryden.low_altitude(20.0)
    assert low.sigma[2] == pytest.approx(2.0) and low.length[2] == pytest.approx(10 * FT)
    c = 0.177 + 0.000823 * 10
    assert low.length[0] == pytest.approx(10 * FT / c**1.2) and low.sigma[0] == pytest.approx(2.0 / c**0.4)
    assert TURBULENCE_W20["moderate"] == pytest.approx(30 * 1852 / 3600)
    with pytest.raises(ValueError, match="altitude must lie"):
        Dryden.low_altitude(5.0, altitude=1.0)


def test_wind_validation():
    with pytest.raises(ValueError, match="needs a mean airspeed"):
        Wind((0.0, 0.0, 0.0), Dryden((1.0, 1.0, 1.0), (5.0, 5.0, 5.0)))
    assert Wind((0.0, 0.0, 0.0), Dryden((1.0, 1.0, 1.0), (5.0, 5.0, 5.0), airspeed=2.0)).airspeed == 2.0
    with pytest.raises(ValueError, match="sigma must be >= 0"):
        Dryden((-1.0, 1.0, 1.0), (5.0, 5.0, 5.0))
    assert not Wind().active
    axes = Wind((3.0, 4.0, 1.0)).axes()
    np.testing.assert_allclose(axes.T @ axes, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(axes[:, 0], [0.6, 0.8, 0.0])
    assert math.isclose(np.linalg.det(axes), 1.0)
