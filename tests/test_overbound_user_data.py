"""Over-bounding on user data (issue 14, point 4) and the Fig. 4 controller limits (issue 10).

* ``nominal_frf`` flags lines where no nominal has a relative error below 1, and returns finite,
  representative magnitudes there;
* ``select_nominal_order`` is public and picks the smallest order near the best median delta_m;
* ``fit_nominal_model(dc_zeros=m)`` puts exactly ``m`` zeros at z = 1;
* ``SpectralFactorError`` names where the spectrum is negative (rad/sample, and Hz from a weight);
* ``design_robust_lag`` with |S|/|T| limits meets them on the performance grid.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from hddlib.frequency import evaluate
from hddlib.overbound import (
    SpectralFactorError,
    UninformativeLinesWarning,
    check_dense,
    design_robust_lag,
    fit_nominal_model,
    lowpass_controller,
    multiplicative_uncertainty,
    nominal_frf,
    overbound,
    relative_error_bounds,
    select_nominal_order,
    spectral_factor,
    trig_eval,
)
from hddlib.overbound.spectral import nonpositive_ranges

TS = 1e-5


def _population(freq_hz, n=12, seed=0):
    """Two-mode units with a 200 Hz high-pass (no DC gain) and a half-sample delay."""
    rng = np.random.default_rng(seed)
    s = 2j * np.pi * np.asarray(freq_hz)
    w0 = 2 * np.pi * 200
    hp = s**2 / (s**2 + 2 * 0.7 * w0 * s + w0**2)
    out = []
    for _ in range(n):
        wi = 2 * np.pi * np.array([14.8e3, 21.5e3]) * (1 + 0.02 * rng.standard_normal(2))
        H = 0.5 + sum(r * w**2 / (s**2 + 2 * 0.02 * w * s + w**2)
                      for r, w in zip((0.6, -0.1), wi))
        out.append(20 * (1 + 0.03 * rng.standard_normal()) * H * hp * np.exp(-s * 5e-6))
    return np.array(out)


def test_nominal_frf_flags_uninformative_lines_and_stays_finite():
    f = np.geomspace(100, 40e3, 60)
    F = _population(f)
    bad_k = [10, 11, 40]
    rng = np.random.default_rng(1)
    for k in bad_k:  # units spread around the origin: phases all over the circle
        F[:, k] = np.abs(F[:, k]).mean() * np.exp(2j * np.pi * np.arange(F.shape[0]) / F.shape[0])
        F[:, k] *= 1 + 0.01 * rng.standard_normal(F.shape[0])
    with pytest.warns(UninformativeLinesWarning, match="Hz"):
        Fn, df, bad = nominal_frf(f, F, return_mask=True)
    assert set(np.flatnonzero(bad)) >= set(bad_k)
    assert np.all(df[bad] >= 1 - 1e-3)
    med = np.median(np.abs(F), axis=0)
    # no absurd magnitudes at the flagged lines (the old 1/G gave up to 1e9 x the median)
    assert np.all(np.abs(Fn[bad]) <= 10 * med[bad])
    good = ~bad
    assert np.all(df[good] < 1)
    # informative data: no warning, and the same two-value return as before
    with warnings.catch_warnings():
        warnings.simplefilter("error", UninformativeLinesWarning)
        Fn2, df2 = nominal_frf(f[good], F[:, good])
    assert np.allclose(df2, df[good], rtol=1e-3, atol=1e-4)


def test_fit_nominal_model_dc_zeros_and_select_nominal_order():
    f = np.geomspace(100, 40e3, 80)
    F = _population(f)
    Fn, _ = nominal_frf(f, F)
    P = fit_nominal_model(f, Fn, TS, 8, dc_zeros=2)
    z = np.asarray(P.zeros())
    assert np.sum(np.abs(z - 1) < 1e-4) == 2
    assert np.max(np.abs(P.poles())) < 1
    # the prescribed zeros make the model right below the first line: |P| ~ f^2 there
    f_low = np.array([1.0, 10.0])
    r = np.abs(evaluate(P, f_low))
    assert 35 < 20 * np.log10(r[1] / r[0]) < 45  # ~ +40 dB per decade, as s^2
    with pytest.raises(ValueError, match="dc_zeros"):
        fit_nominal_model(f, Fn, TS, 4, dc_zeros=5)
    n, P2, rows = select_nominal_order(f, Fn, TS, f, F, orders=(2, 4, 6, 8), dc_zeros=2)
    meds = {r[0]: r[2] for r in rows}
    best = min(meds.values())
    assert meds[n] <= best * 1.05
    assert all(meds[m] > best * 1.05 for m in meds if m < n)
    dm = multiplicative_uncertainty(F, evaluate(P2, f))
    assert np.isclose(np.median(dm), meds[n])
    with pytest.raises(ValueError, match="orders"):
        select_nominal_order(f, Fn, TS, f, F, orders=())


def test_spectral_factor_error_names_the_negative_range():
    # phi(w) = 1.2 - 2 cos(w): negative for cos(w) > 0.6, i.e. w < 0.927 rad/sample
    c = np.array([1.2, -1.0])
    with pytest.raises(SpectralFactorError) as exc:
        spectral_factor(c)
    (a, b), = exc.value.w_ranges
    w0 = np.arccos(0.6)
    assert a == 0 and abs(b - w0) < 1e-3
    assert "rad/sample" in str(exc.value)
    rng = nonpositive_ranges(np.array([2.0, 1.0]))  # 2 + 2 cos w touches 0 at pi
    assert rng and abs(rng[-1][1] - np.pi) < 1e-9
    assert np.all(trig_eval(np.array([2.0, 1.0]), np.linspace(0, 3, 50)) > 0)


def test_lp_weight_error_gives_the_band_in_hz():
    fd = np.geomspace(30, 45e3, 1000)
    Fd = _population(fd, n=36, seed=3)
    idx = np.arange(0, fd.size, 25)
    Fn, _ = nominal_frf(fd[idx], Fd[:, idx])
    P = fit_nominal_model(fd[idx], Fn, TS, 10)
    dm = multiplicative_uncertainty(Fd[:, idx], evaluate(P, fd[idx]))
    dmd = multiplicative_uncertainty(Fd, evaluate(P, fd))
    lp = overbound(fd[idx], TS, *relative_error_bounds(dm), 8, method="lp")
    ch = check_dense(lp, fd, dmd)
    # the premise (as in test_overbound's LP test on this population): the LP, positive only on its
    # every-25th-line grid, goes negative between the lines; a failure here means the setup lost it
    assert ch.min_spectrum < 0 and ch.n_negative > 0, "the LP solution is positive on the dense grid"
    with pytest.raises(SpectralFactorError, match="Hz") as exc:
        lp.weight()
    # the reported ranges contain the dense lines where the LP spectrum is negative
    hz = [(a / (2 * np.pi * TS), b / (2 * np.pi * TS)) for a, b in exc.value.w_ranges]
    for fneg in fd[ch.negative]:
        assert any(a - 50 <= fneg <= b + 50 for a, b in hz)
    # by construction: beta(w) = 1.2 - 2 cos(w) (alpha = 1) is negative exactly below
    # w0 = arccos(0.6) rad/sample, i.e. below w0 / (2 pi Ts) Hz, and the error says so in Hz
    n = lp.order
    bad = dataclasses.replace(lp, A=np.r_[1.0, np.zeros(n)], B=np.r_[1.2, -1.0, np.zeros(n - 1)])
    f0 = np.arccos(0.6) / (2 * np.pi * TS)
    assert np.all(bad.spectrum(fd[fd < 0.99 * f0]) < 0) and np.all(bad.spectrum(fd[fd > 1.01 * f0]) > 0)
    with pytest.raises(SpectralFactorError, match="numerator spectrum beta is <= 0 on 0-14758 Hz") as exc:
        bad.weight()
    (a, b), = exc.value.w_ranges
    assert a == 0 and b / (2 * np.pi * TS) == pytest.approx(f0, rel=1e-3)


def test_robust_design_meets_sensitivity_limits_on_the_whole_band():
    f = np.geomspace(100, 40e3, 200)
    F = _population(f)
    Fn, _ = nominal_frf(f, F)
    P = fit_nominal_model(f, Fn, TS, 8, dc_zeros=2)
    dm = multiplicative_uncertainty(F, evaluate(P, f))
    W = overbound(f, TS, *relative_error_bounds(dm), 4).weight()
    full = np.geomspace(1, 0.4999 / TS, 4000)
    band = (full >= f[0]) & (full <= f[-1])
    d = design_robust_lag(P, W, full[band], corners_hz=((1.0, 3000.0), (1.0, 8000.0)), freq_perf=full,
                          s_max_db=6.0, t_max_db=3.0, frf_perf=(f, F))
    L = evaluate(P, full) * evaluate(d.K, full)
    assert 20 * np.log10(np.max(np.abs(1 / (1 + L)))) <= 6.0 + 1e-9
    assert 20 * np.log10(np.max(np.abs(L / (1 + L)))) <= 3.0 + 1e-9
    Lm = F * evaluate(d.K, f)[None, :]
    assert 20 * np.log10(np.max(np.abs(1 / (1 + Lm)))) <= 6.0 + 1e-9
    T = L / (1 + L)
    assert np.max(np.abs(evaluate(W, full[band]) * T[band])) <= 0.8 + 1e-9
    assert d.pole_radius < 1 and d.peak_S_db <= 6.0 and d.peak_T_db <= 3.0
    # without the limits the widest-band design is allowed larger peaks
    d0 = design_robust_lag(P, W, full[band], corners_hz=((1.0, 3000.0), (1.0, 8000.0)),
                           freq_perf=full)
    assert d0.k >= d.k * (1 - 1e-6)
    with pytest.raises(ValueError, match="corner_hz"):
        lowpass_controller(1.0, [1.0, 6e4], TS)
    with pytest.raises(TypeError, match="frf_perf"):
        design_robust_lag(P, W, f, frf_perf=[f, F])
