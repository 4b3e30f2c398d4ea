"""Theorem 3 (Eq. 18) over the whole circle: hddlib.youla.theorem3_index_exact.

References are independent of hddlib.lti: python-control's own evaluation of each block
(``sys(z)``), the Eq. 18 formula on a dense grid, and bounded scalar refinement of its largest
values."""

import control
import numpy as np
import pytest
import scipy.optimize as sopt

from hddlib import youla as yk

TS = 4e-5
NYQ = 0.5 / TS


def _resonance(f_hz, r, peak, Ts=TS):
    """Stable two-pole resonance with |W| ~ peak at f_hz (half-power width (1 - r)/(pi Ts))."""
    th = 2 * np.pi * f_hz * Ts
    z = np.exp(1j * th)
    W = control.tf([1.0, 0.0, 0.0], [1.0, -2 * r * np.cos(th), r * r], Ts)
    return (peak / abs(complex(W(z)))) * W


#: a frequency halfway (geometrically) between two lines of the chapter's 1200-line log grid
_FG = np.geomspace(1.0, NYQ - 1.0, 1200)
_K = int(np.searchsorted(_FG, 3333.0))
F_MID = float(np.sqrt(_FG[_K] * _FG[_K + 1]))


def _toy(f_res=F_MID, r=1 - 1e-4):
    """A small dual-input loop whose index has a 0.8 Hz wide peak (from W2) between the lines of
    any modest grid; nominally stable (|L| < 1 everywhere)."""
    P1 = control.tf([0.0, 0.3], [1.0, -0.5], TS)
    P2 = control.tf([0.0, 0.2], [1.0, 0.0], TS)
    C1 = control.tf([1.0], [1.0], TS)
    C2 = control.tf([0.8, -0.2], [1.0, -0.1], TS)
    W1 = yk.multiplicative_weight(0.1, 1.0, 2000.0, TS)
    W2 = control.tf([0.1], [1.0], TS) + _resonance(f_res, r, 10.0)
    return P1, P2, C1, C2, W1, W2


def _index(blocks, f, Ct=None):
    """Eq. 18 by python-control's own evaluation of every block."""
    z = np.exp(2j * np.pi * np.atleast_1d(f) * TS)
    P1, P2, C1, C2, W1, W2 = (np.asarray(b(z)).ravel() for b in blocks)
    c = np.ones_like(z) if Ct is None else np.asarray(Ct(z)).ravel()
    return yk.theorem3_index(P1, P2, c * C1, c * C2, W1, W2)


def _brute(blocks, n=200_001, Ct=None, top=6):
    """Dense grid over [0, Nyquist] and local refinement of its `top` largest local maxima."""
    f = np.linspace(0.0, NYQ, n)
    v = _index(blocks, f, Ct)
    best = (float(v.max()), float(f[np.argmax(v)]))
    loc = np.nonzero((v[1:-1] >= v[:-2]) & (v[1:-1] >= v[2:]))[0] + 1
    h = f[1] - f[0]
    for k in loc[np.argsort(v[loc])[::-1][:top]]:
        r = sopt.minimize_scalar(lambda x: -float(_index(blocks, x, Ct)[0]), bounds=(f[k] - h, f[k] + h),
                                 method="bounded", options={"xatol": 1e-10})
        best = max(best, (float(-r.fun), float(r.x)))
    return best


def test_toy_peak_between_grid_lines_matches_dense_reference():
    blocks = _toy()
    res = yk.theorem3_index_exact(*blocks, tol=1e-6)
    ref, f_ref = _brute(blocks)
    assert res.nominal.stable
    assert res.certified
    # the exact value is attained (an evaluation) and certified from above
    assert res.value <= ref * (1 + 1e-9)
    assert res.value >= ref * (1 - 1e-7)
    assert res.upper >= ref * (1 - 1e-12)
    assert res.upper <= res.value * (1 + 1e-6)
    assert abs(res.freq_hz - f_ref) < 0.01
    # the 1200-line log grid of the chapter steps over the 0.8 Hz peak
    assert _index(blocks, _FG).max() < 0.5 * res.value


def test_value_is_the_index_evaluated_at_freq_hz():
    blocks = _toy(f_res=5100.0, r=1 - 3e-4)
    res = yk.theorem3_index_exact(*blocks, tol=1e-5)
    assert res.value == pytest.approx(float(_index(blocks, res.freq_hz)[0]), rel=1e-10)
    assert res.value <= res.upper <= res.value * (1 + 1e-5)


def test_scaling_the_weights_scales_the_index():
    P1, P2, C1, C2, W1, W2 = _toy()
    a = yk.theorem3_index_exact(P1, P2, C1, C2, W1, W2, tol=1e-6)
    b = yk.theorem3_index_exact(P1, P2, C1, C2, 3 * W1, 3 * W2, tol=1e-6)
    assert b.value == pytest.approx(3 * a.value, rel=2e-6)


def test_verdicts():
    P1, P2, C1, C2, W1, W2 = _toy()
    small = yk.theorem3_index_exact(P1, P2, C1, C2, 0.01 * W1, 0.01 * W2)
    assert small.robust is True and small.upper < 1
    big = yk.theorem3_index_exact(P1, P2, C1, C2, 10 * W1, 10 * W2)
    assert big.robust is False and big.value >= 1
    # nominally unstable: a loop gain of -3 at DC (L(1) = -1.5 ... closed loop pole outside)
    bad = yk.theorem3_index_exact(P1, P2, -6 * C1, C1, W1, W2)
    assert not bad.nominal.stable
    assert bad.robust is False and np.isnan(bad.value)


def test_addon_controller_enters_as_a_block():
    """With C~ = a static gain k the index equals the index of C_i scaled by k."""
    P1, P2, C1, C2, W1, W2 = _toy()
    k = control.tf([0.5], [1.0], TS)
    a = yk.theorem3_index_exact(P1, P2, C1, C2, W1, W2, k, tol=1e-6)
    b = yk.theorem3_index_exact(P1, P2, 0.5 * C1, 0.5 * C2, W1, W2, tol=1e-6)
    assert a.value == pytest.approx(b.value, rel=1e-6)
    ref, _ = _brute((P1, P2, C1, C2, W1, W2), Ct=k)
    assert a.value == pytest.approx(ref, rel=1e-6)


def test_rejects_bad_input():
    P1, P2, C1, C2, W1, W2 = _toy()
    with pytest.raises(ValueError):
        yk.theorem3_index_exact(P1, P2, C1, C2, W1, W2, tol=0.5)
    with pytest.raises(ValueError):
        yk.theorem3_index_exact(P1, P2, C1, C2, control.tf([1.0], [1.0, -1.5], TS), W2)
    with pytest.raises(TypeError):
        yk.theorem3_index_exact(control.tf([1.0], [1.0, 1.0]), P2, C1, C2, W1, W2)
    with pytest.raises(ValueError):
        yk.theorem3_index_exact(P1, control.tf([1.0], [1.0, 0.5], 2 * TS), C1, C2, W1, W2)


@pytest.mark.slow
def test_chen_baseline_and_bands_against_dense_grid():
    from hddlib.experiments import chen as C

    b = C.chapter().bench
    blocks = (b.P1, b.P2, b.C1, b.C2, C.weight(C.W1_SPEC), C.weight(C.W2_SPEC))
    for kind in ("base", "fig9"):
        res = C.theorem3_exact(kind)
        Ct = C._thm3_addon(kind)
        ref, _ = _brute(blocks, n=100_001, Ct=Ct)
        assert res.certified
        assert res.value >= ref * (1 - 1e-7)
        assert res.upper >= ref * (1 - 1e-12)
        c = C.theorem3_curves("fig9")
        grid = c.max_base if kind == "base" else c.max_addon
        assert grid <= res.upper


@pytest.mark.slow
def test_chen_repetitive_addon_is_not_robustly_stable():
    """Issue 24: the repetitive add-on's index is 1.0056 at 6613 Hz (0.26 Hz wide, between the
    chapter's 1200 log lines, which gave 0.856)."""
    from hddlib.experiments import chen as C

    res = C.theorem3_exact("rc")
    assert res.nominal.stable and res.certified
    assert 1.0050 < res.value < 1.0062
    assert abs(res.freq_hz - 6613.18) < 0.05
    assert res.robust is False
    # independent check at the reported frequency and on a local dense grid around it
    b = C.chapter().bench
    blocks = (b.P1, b.P2, b.C1, b.C2, C.weight(C.W1_SPEC), C.weight(C.W2_SPEC))
    fl = res.freq_hz + np.linspace(-0.5, 0.5, 2001)
    loc = _index(blocks, fl, C._thm3_addon("rc"))
    assert loc.max() <= res.upper
    assert loc.max() >= res.value * (1 - 1e-4)
    assert C.theorem3_curves("rc").max_addon < 0.9  # what the 1200 lines said
