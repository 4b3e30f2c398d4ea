"""Integration tests of the Kinney chapter pipeline on the rig-measured 36-unit population.

Slow-ish (the rig measurement takes several seconds; cached for the whole file). The results come
from hddlib.experiments.kinney (frozen dataclasses); the figures of hddlib.figures.kinney are drawn
from them.
"""

from __future__ import annotations

import numpy as np
import pytest

from hddlib.frequency import evaluate
from hddlib.overbound import check_dense, lag_controller

K = pytest.importorskip("hddlib.experiments.kinney")


@pytest.fixture(scope="module")
def cd():
    return K.chapter_data()


def test_population_and_grids(cd):
    assert cd.frf_dense.shape[0] == 36
    assert cd.freq_dense.size >= 20 * cd.idx.size  # dense grid at least 20x the design grid
    assert np.all(np.isin(cd.freq, cd.freq_dense))
    assert np.max(np.abs(cd.P_o.poles())) < 1
    # every unit inside the uncertainty set on every dense line (Eq. 10)
    assert np.all(np.abs(cd.frf_dense / cd.P_dense - 1) <= cd.dm_dense + 1e-12)
    assert cd.all_inside and cd.n_design == K.N_DESIGN
    assert K.chapter_data() is cd and K.chapter_data(50.0) is cd  # one cache entry per argument set


def test_figures_draw_the_results_into_given_axes(cd):
    """The drawing functions take results; with axes given they draw there and return that figure."""
    import matplotlib.pyplot as plt

    from hddlib.figures import kinney as KF

    fig, (a1, a2, a3) = plt.subplots(3, 1)
    assert KF.fig2(cd, axes=(a1, a2)) is fig and KF.fig_po_order(cd, ax=a3) is fig
    assert a2.get_title().startswith("Fig. 2 (bottom)") and a3.get_xlabel() == "Order of $P_o$"
    assert len(a1.lines) == cd.frf_dense.shape[0] + 1
    plt.close(fig)
    own = KF.fig2(cd)
    assert own is not fig and len(own.axes) == 2
    plt.close(own)


def test_lp_breaks_sdp_does_not_and_gamma_order(cd):
    lp, sdp = K.solve(method="lp"), K.solve(method="sdp")
    c_lp = check_dense(lp, cd.freq_dense, cd.dm_dense)
    c_sdp = check_dense(sdp, cd.freq_dense, cd.dm_dense)
    assert c_lp.min_spectrum < 0 < c_sdp.min_spectrum
    assert sdp.g >= lp.g_lo
    assert np.all(sdp.magnitude(cd.freq) >= cd.dm * (1 - 1e-7))


@pytest.mark.slow
def test_refined_weight_and_robust_controller(cd):
    ref = K.refined()
    assert ref.converged and ref.rounds[0][1].worst_violation_db > 0
    W = ref.result.weight()
    assert np.max(np.abs(W.poles())) < 1 and np.max(np.abs(W.zeros())) < 1
    assert np.all(np.abs(evaluate(W, cd.freq_dense)) >= cd.dm_dense * (1 - 1e-6))
    rc = K.robust_controller()
    assert np.max(np.abs(rc.WT_fine)) <= 0.8 + 1e-9
    assert np.all(rc.true_pole_radii < 1)


def test_design_indices_and_controller_inputs():
    f = np.arange(100.0, 40001.0, 20.0)
    idx = K.design_indices(f, 50)
    assert idx.size <= 50 and np.all(np.diff(idx) > 0)
    with pytest.raises(ValueError, match="n_points"):
        K.design_indices(f, 1)
    with pytest.raises(ValueError, match="corner_hz"):
        lag_controller(1.0, 6e4, 1e-5)
    with pytest.raises(ValueError, match="k must"):
        lag_controller(-1.0, 100.0, 1e-5)


@pytest.mark.slow
def test_fig4_controller_meets_servo_limits_on_the_whole_band(cd):
    """Issue 10: max |S| <= 6 dB and max |T| <= 3 dB from 1 Hz to Nyquist, |W T| < 1 where W is
    backed by data, the true relative error times |T| < 1 outside the measured band, and all 36
    true loops stable."""
    rc = K.robust_controller()
    f = rc.freq_fine
    assert f[0] <= 1.0 and f[-1] >= 0.499 / cd.Ts
    assert 20 * np.log10(np.max(np.abs(rc.S_fine))) <= K.S_MAX_DB + 1e-9
    assert 20 * np.log10(np.max(np.abs(rc.T_fine))) <= K.T_MAX_DB + 1e-9
    assert np.max(np.abs(rc.WT_fine[rc.band_mask])) < 1
    assert rc.true_outside_peak < 1
    assert np.all(rc.true_pole_radii < 1)
    # the prescribed zeros at z = 1 make P_o follow the true units below the first line
    from hddlib.frequency import evaluate as ev
    from hddlib.hardware.models import c2d_zoh

    f_low = np.array([1.0, 10.0, 50.0])
    Pt = np.array([ev(c2d_zoh(p, cd.Ts), f_low) for p in cd.plants[:4]])
    assert np.max(np.abs(Pt / ev(cd.P_o, f_low)[None, :] - 1)) < 1


# ------------------------------------------------------------------ issue 24 C: exact chapter numbers
def _grid_peak(sys, f_max, n=25_001, top=5):
    """Independent reference for a whole-circle peak: python-control's own evaluation of the
    state-space model on a uniform 2 Hz grid 0 .. f_max, then a bounded scalar search between the
    neighbours of each of the ``top`` largest local maxima."""
    from scipy.optimize import minimize_scalar

    Ts = float(sys.dt)
    f = np.linspace(0.0, f_max, n)

    def mag(fr):
        return np.abs(np.ravel(sys(np.exp(2j * np.pi * np.atleast_1d(fr) * Ts))))

    h = mag(f)
    best_v, best_f = float(h.max()), float(f[int(np.argmax(h))])
    loc = np.flatnonzero((h[1:-1] >= h[:-2]) & (h[1:-1] >= h[2:])) + 1
    for k in loc[np.argsort(-h[loc])][:top]:
        r = minimize_scalar(lambda x: -float(mag(x)[0]), bounds=(f[k - 1], f[k + 1]),
                            method="bounded", options={"xatol": 1e-6})
        if -r.fun > best_v:
            best_v, best_f = float(-r.fun), float(r.x)
    return best_v, best_f


@pytest.fixture(scope="module")
def ex(cd):
    return K.exact_checks()


@pytest.mark.slow
def test_exact_peaks_match_a_dense_grid_with_local_refinement(cd, ex):
    """The chapter's exact peaks (hddlib.lti.peak_gain over the whole circle) against a 1 Hz
    grid up to Nyquist with local refinement, evaluated by python-control: the grid can only
    find less, and with refinement it finds the same peak."""
    import control

    from hddlib.hardware.models import c2d_zoh

    nyq = 0.5 / cd.Ts
    j = int(np.argmax(ex.unit_S))
    W_cr = control.ss(K.refined(kind="control").result.weight())
    W_lo = control.ss(K.loosest_member().weight())
    L27 = control.ss(c2d_zoh(cd.plants[j], cd.Ts)) * control.ss(K.robust_controller().design.K)
    from hddlib import lti

    cases = [(ex.S_sys, ex.S), (ex.T_sys, ex.T),
             (W_cr * ex.T_sys, ex.WT_cr), (W_lo * ex.T_sys, ex.WT_loose),
             (lti.closed_loop(L27), lti.peak_gain(lti.closed_loop(L27)))]
    for sys, pk in cases:
        v, f = _grid_peak(sys, nyq)
        assert v <= pk.value * (1 + 2 * pk.tol) + 1e-12  # nothing above the certified peak
        assert v >= pk.value * (1 - 1e-7)                 # and the grid, refined, finds it
        assert abs(f - pk.freq_hz) <= 1e-3 * max(pk.freq_hz, 1.0)
    assert ex.unit_S[j] == pytest.approx(cases[-1][1].value, rel=1e-12)


@pytest.mark.slow
def test_true_units_exact_limits_and_stability(cd, ex):
    """Issue 24 C: every true loop stable by eigenvalues (none on a knife edge); the nominal
    loop meets |S| <= 6 dB and |T| <= 3 dB on the whole circle; among the true units exactly one
    exceeds the |S| limit between the lines (the chapter names it), none the |T| limit; the true
    relative error times |T| stays below 1 on the whole circle."""
    assert np.all(ex.unit_radius < 1) and not np.any(ex.unit_knife_edge)
    assert ex.nominal_stable.stable
    assert 20 * np.log10(ex.S.value) <= K.S_MAX_DB
    assert 20 * np.log10(ex.T.value) <= K.T_MAX_DB
    uS = 20 * np.log10(ex.unit_S)
    over = np.flatnonzero(uS > K.S_MAX_DB)
    assert over.tolist() == [27]
    assert uS[27] == pytest.approx(6.0067, abs=5e-4)
    # between two lines: no measured line of that unit reaches the exact peak's frequency
    f27 = ex.unit_S_hz[27]
    assert np.min(np.abs(cd.freq_dense - f27)) > 1.0
    assert np.all(20 * np.log10(ex.unit_T) <= K.T_MAX_DB)
    assert np.max(ex.unit_dev_T) < 1


@pytest.mark.slow
def test_control_relevant_family_two_ends(cd, ex):
    """Fig. 5: gamma is the trivial bound max delta_m |T| rounded up to three digits; the
    tightest (drawn) and the loosest members share it, both meet the bounds on every dense
    line, and only the loosest has |W T| > 1 on the circle, above the last measured line."""
    rc = K.robust_controller()
    Tm = np.abs(rc.T_dense)
    triv = float(np.max(cd.dm_dense * Tm))
    cr, lo = K.refined(kind="control").result, K.loosest_member()
    assert np.ceil(triv * 1000 * (1 - 1e-12)) / 1000 == pytest.approx(cr.gamma, abs=1e-9)
    assert np.sqrt(cr.g_bisect) == pytest.approx(triv, rel=1e-3)
    assert lo.gamma == cr.gamma
    for w in (cr, lo):
        m = w.magnitude(cd.freq_dense)
        assert np.all(m >= cd.dm_dense * (1 - 1e-6))
    # the loosest meets the upper bound exactly on every line; the drawn one to the 0.1 dB
    # tolerance of the refinement
    assert np.max(lo.magnitude(cd.freq_dense) * Tm) <= cr.gamma * (1 + 1e-6)
    assert np.max(cr.magnitude(cd.freq_dense) * Tm) <= cr.gamma * 10 ** (0.1 / 20) + 1e-9
    b = (cd.freq_dense >= 100) & (cd.freq_dense <= 1000)
    r_cr = np.median(cr.magnitude(cd.freq_dense[b]) / cd.dm_dense[b])
    r_lo = np.median(lo.magnitude(cd.freq_dense[b]) / cd.dm_dense[b])
    assert r_lo > 1.5 * r_cr
    assert ex.WT_cr.value < 1 < ex.WT_loose.value
    assert ex.WT_loose.freq_hz > cd.freq_dense[-1]
    W = lo.weight()
    assert np.max(np.abs(W.poles())) < 1 and np.max(np.abs(W.zeros())) < 1


def test_theorem1_for_any_real_coefficients():
    """Theorem 1 as the chapter states it: for arbitrary real x (not an autocorrelation given
    beforehand), the LMI (13) is feasible iff x_0 + 2 sum x_k cos(k w) >= 0 on the circle."""
    from hddlib.overbound import autocorrelation, theorem1_feasible, trig_eval

    rng = np.random.default_rng(24)
    w = np.linspace(0.0, np.pi, 20_001)
    seen = set()
    for _ in range(12):
        x = rng.normal(size=4)
        x[0] = abs(x[0]) + rng.uniform(0.0, 4.0)
        m = float(np.min(trig_eval(x, w)))
        if abs(m) < 1e-2 * abs(x[0]):  # too close to the boundary for a solver's tolerance
            continue
        assert theorem1_feasible(x) == (m > 0)
        seen.add(m > 0)
    assert seen == {True, False}
    assert theorem1_feasible(autocorrelation(rng.normal(size=4)))
