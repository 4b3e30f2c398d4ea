"""Issue 11: every bad input found by the review, as a test (the CLI cases are in
``test_validation_cli.py``, random bad values in ``test_validation_properties.py``).

Each case asserts a clear error at the entry point (the argument is named) or, where the input
is legitimate, the right answer; never a silently wrong value.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import control
import numpy as np
import pytest

from hddlib import validation as V
from hddlib import youla as y
from hddlib.datadriven import DualStageData, HinfSpec, design_simo, margins_from_frf, simo_problem
from hddlib.frequency import FRFData, check_Ts, evaluate, h2_norm_grid, hinf_norm_grid, log_grid
from hddlib.hardware import (
    ServoLoop,
    UnstableLoopError,
    dual_stage_sets,
    measure_frf,
    simulate_ss,
)
from hddlib.hardware.disturbances import WhiteNoise, ieej_rro
from hddlib.hardware.models import c2d_zoh, ieej_modal, modal_ss
from hddlib.overbound import (
    OverboundError,
    check_dense,
    fit_nominal_model,
    multiplicative_uncertainty,
    nominal_frf,
    overbound,
    relative_error_bounds,
)
from hddlib.overbound import bounds as bounds_mod
from hddlib.reduction import balanced_truncation
from hddlib.youla import youla_addon

TS = 1e-5
TS_LOOP = 1.0 / (120 * 420)


# ------------------------------------------------------------------------------ small fixtures
def _population(f, n=6, seed=0):
    rng = np.random.default_rng(seed)
    s = 2j * np.pi * f
    out = []
    for _ in range(n):
        w = 2 * np.pi * 20e3 * (1 + 0.02 * rng.standard_normal())
        out.append((1 + 0.05 * rng.standard_normal()) * w**2 / (s**2 + 2 * 0.03 * w * s + w**2) * np.exp(-s * 5e-6))
    return np.array(out)


@pytest.fixture(scope="module")
def ob():
    f = np.geomspace(100, 40e3, 40)
    F = _population(f)
    Fn, _ = nominal_frf(f, F)
    P = fit_nominal_model(f, Fn, TS, 4)
    dm = multiplicative_uncertainty(F, evaluate(P, f))
    return SimpleNamespace(f=f, F=F, Fn=Fn, P=P, dm=dm)


VCM = modal_ss([0.0, 6000.0], [0.0, 0.02], [3.8e16, -0.5 * 3.8e16])


def _lead(wc_hz):
    S = control.tf("s")
    wc = 2 * np.pi * wc_hz
    Cd = control.sample_system((1 + S / (wc / 3)) / (1 + S / (3 * wc)), TS_LOOP, method="tustin")
    from hddlib.hardware.servo import as_discrete

    g = evaluate(as_discrete(VCM, TS_LOOP), [wc_hz])[0] * evaluate(Cd, [wc_hz])[0]
    return Cd / abs(g)


@pytest.fixture(scope="module")
def loop():
    return ServoLoop(VCM, _lead(800.0), Ts=TS_LOOP)


def _dd_data(n_f=40):
    s = control.tf("s")
    wr = 2 * np.pi * 6000
    vcm = control.ss(3.8e8 / s**2 * (1 + 0.3 * wr**2 / (s**2 + 2 * 0.02 * wr * s + wr**2)) / 1.3)
    wp = 2 * np.pi * 15000
    pzt = control.ss(wp**2 / (s**2 + 2 * 0.03 * wp * s + wp**2))
    vd, pd = control.c2d(vcm, TS_LOOP, "zoh"), control.c2d(pzt, TS_LOOP, "zoh")
    f = np.linspace(10, 19000, n_f)
    R = 1e2 / (1 + (f / 100) ** 2)
    N = np.full(f.size, 4.0 / (0.5 / TS_LOOP))
    return DualStageData(f, TS_LOOP, evaluate(vd, f)[None], evaluate(pd, f)[None], R, N)


# ------------------------------------------------------------------------------ found item 2
def test_item2_overbound_eps_that_no_weight_can_meet_is_rejected(ob):
    with pytest.raises(ValueError, match="eps"):
        overbound(ob.f, TS, *relative_error_bounds(ob.dm), 4, method="sdp", eps=10.0)


def test_item2_inaccurate_fallback_answer_with_a0_not_1_is_never_used(ob, monkeypatch):
    """Clarabel fails; SCS returns 'optimal_inaccurate' garbage (A0 != 1, t below -1, alpha < 0)."""
    def fake(self, solver):
        if solver == "CLARABEL":
            return "infeasible", None
        n = self.order
        self.Av.value = np.r_[3.0, -2.0 * np.ones(n)]
        self.Bv.value = np.r_[1.0, np.zeros(n)]
        self.t.value = -5.0
        return "optimal_inaccurate", None

    monkeypatch.setattr(bounds_mod._Problem, "_cvx_solve", fake)
    with pytest.raises(OverboundError) as ei:
        overbound(ob.f, TS, *relative_error_bounds(ob.dm), 4, method="sdp")
    assert "certificate failed" in ei.value.status and "A_0" in ei.value.status


def test_item2_certificate_names_each_violated_check(ob):
    L, U0, U1 = relative_error_bounds(ob.dm)
    s = float(np.median(L**2))
    w = 2 * np.pi * ob.f * TS
    p = bounds_mod._Problem(w, L**2 / s, U0 / s, U1 / s, 4, "sdp", 1e-4, 1e-6, 1.0)
    good_A = np.r_[1.0, np.zeros(4)]
    big_B = np.r_[10 * np.max(L**2 / s), np.zeros(4)]
    assert p.certify(1e3, 0.0, good_A, big_B) is None
    assert "A_0" in p.certify(1.0, 0.0, np.r_[1.1, np.zeros(4)], big_B)
    assert "auxiliary" in p.certify(1.0, -2.0, good_A, big_B)
    assert "lower bound" in p.certify(1.0, 0.0, good_A, np.r_[1e-3, np.zeros(4)])
    assert "alpha not positive" in p.certify(1e3, 0.0, np.r_[1.0, 0.6, 0, 0, 0], big_B)
    # a dip of beta between the last design point (w = 2.51) and Nyquist (w = pi)
    dip_B = 100 * big_B[0] * np.r_[1.0, 0.6, 0, 0, 0]
    assert "beta not positive" in p.certify(1e3, 0.0, good_A, dip_B)
    assert p.certify(1.0, 0.0, None, None) == "no finite solution"


# ------------------------------------------------------------------------------ found item 4
@pytest.mark.parametrize("method", ["lp", "sdp"])
def test_item4_easy_bound_returns_after_one_solve(ob, method):
    L, U0, U1 = relative_error_bounds(ob.dm)
    U0_easy = np.full_like(L, 100.0 * np.max(L**2))  # gamma <= 0 already feasible
    r = overbound(ob.f, TS, L, U0_easy, U1, 4, method=method)
    assert r.n_solves == 1 and r.g == 0.0 and r.gamma == 0.0
    assert np.all(r.magnitude(ob.f) >= L * (1 - 1e-6))
    assert any("easy bound" in e for e in r.events)


# ------------------------------------------------------------------------------ found item 3
def test_item3_list_time_series_is_read_as_a_time_series(loop):
    x = np.random.default_rng(1).standard_normal(200)
    a = loop.simulate(200, runout=x)
    for as_seq in (list, tuple):
        b = loop.simulate(200, runout=as_seq(x))
        np.testing.assert_array_equal(a.pes, b.pes)
    with pytest.raises(ValueError, match="199 samples"):
        loop.simulate(200, runout=list(x[:199]))
    # a list of components (objects, levels) is still summed
    c = loop.simulate(200, runout=[x, WhiteNoise(1e-6)])
    assert np.max(np.abs(c.pes - a.pes)) > 0


def test_item3_measure_frf_noise_list_equals_the_array():
    P = control.ss(control.tf([1.0], [1.0, 2 * 0.1 * 2e3 * np.pi, (2e3 * np.pi) ** 2]) * (2e3 * np.pi) ** 2)
    f = np.geomspace(200, 4000, 6)
    m0 = measure_frf(P, f, 1e-4, n_avg=2, seed=3)
    n = m0.meta["samples"]
    x = 0.01 * np.random.default_rng(0).standard_normal(n)
    a = measure_frf(P, f, 1e-4, n_avg=2, seed=3, noise=x)
    b = measure_frf(P, f, 1e-4, n_avg=2, seed=3, noise=list(x))
    np.testing.assert_array_equal(a.response, b.response)


def test_item3_array_of_wrong_kind_rejected(loop):
    with pytest.raises(ValueError, match="one time series"):
        loop.simulate(200, runout=np.zeros((2, 200)))
    with pytest.raises(TypeError, match="real time series"):
        loop.simulate(200, runout=np.zeros(200, complex))


# ------------------------------------------------------------------------------ found item 6
def test_item6_inverse_factorization_rejects_a_zero_at_1_minus_2e_16():
    r = 1.0 - 2e-16
    assert r < 1.0
    Lhat = control.tf([1.0, -r], [1.0, -0.5, 0.0], 1e-4)  # zero at |z| = 1 - 2e-16
    with pytest.raises(ValueError, match="not minimum phase"):
        y.inverse_factorization(Lhat=Lhat)
    with pytest.raises(ValueError, match="stable"):
        y.check_stable(control.tf([1.0], [1.0, -r], 1e-4), "D")


def test_item6_fit_nominal_model_rejects_negative_relative_degree(ob):
    with pytest.raises(ValueError, match="relative_degree"):
        fit_nominal_model(ob.f, ob.Fn, TS, 4, relative_degree=-1)
    with pytest.raises(ValueError, match="relative_degree"):
        fit_nominal_model(ob.f, ob.Fn, TS, 4, relative_degree=5)
    with pytest.raises(TypeError, match="relative_degree"):
        fit_nominal_model(ob.f, ob.Fn, TS, 4, relative_degree=None)


def _phase_variable_vcm_with_pade():
    """VCM in tracks/A in phase-variable (physical) coordinates with a Pade delay: cond(A) ~ 1e24."""
    import scipy.linalg as sla

    vcm, _ = ieej_modal()
    m = vcm.scaled(residue=1 / 52.7 / 3.7976e7 / 1e9 * 1e10)
    blocks, Bs, Cs = [], [], []
    for fi, zi, ri in zip(m.freq_hz, m.zeta, m.residue):
        w = 2 * np.pi * fi
        blocks.append(np.array([[0.0, 1.0], [-w * w, -2 * zi * w]]))
        Bs.append([[0.0], [ri]])
        Cs.append([1.0, 0.0])
    G = control.ss(sla.block_diag(*blocks), np.vstack(Bs), np.hstack(Cs)[None, :], 0)
    num, den = control.pade(20e-6, 4)
    Dl = control.ss(control.tf(num, den))
    return m, Dl, num, den, control.series(G, Dl)


def test_item6_evaluate_badly_scaled_continuous_model_against_exact():
    m, _, num, den, sys = _phase_variable_vcm_with_pade()
    assert np.linalg.cond(np.asarray(sys.A)) > 1e20
    f = np.geomspace(10, 25e3, 300)
    s = 2j * np.pi * f
    exact = m.response(f) * np.polyval(num, s) / np.polyval(den, s)  # mode by mode
    np.testing.assert_allclose(evaluate(sys, f), exact, rtol=1e-9)
    # an arbitrary badly scaled similarity transform changes nothing
    T = np.diag(10.0 ** np.linspace(-10, 10, sys.nstates))
    Ti = np.diag(1 / np.diag(T))
    sysT = control.ss(T @ sys.A @ Ti, T @ sys.B, sys.C @ Ti, sys.D)
    np.testing.assert_allclose(evaluate(sysT, f), exact, rtol=1e-9)


def test_item6_evaluate_badly_scaled_discrete_model():
    """The discretised phase-variable model (old evaluate: errors 0.57x-1.47x) against the same
    plant discretised in well-scaled modal form."""
    m, Dl, _, _, sys = _phase_variable_vcm_with_pade()
    Ts = 1 / 50400
    f = np.geomspace(10, 24e3, 300)
    bad = c2d_zoh(sys, Ts)
    good = c2d_zoh(control.series(m.ss(), Dl), Ts)
    np.testing.assert_allclose(evaluate(bad, f), evaluate(good, f), rtol=1e-6)
    from hddlib.hardware.servo import frequency_response

    np.testing.assert_allclose(frequency_response(bad, f), evaluate(good, f), rtol=1e-6)


def test_item6_evaluate_rejects_non_finite_models():
    with pytest.raises(ValueError, match="non-finite"):
        evaluate(control.ss([[np.nan]], [[1.0]], [[1.0]], [[0.0]], 1e-3), [1.0])


# ------------------------------------------------------------------------------ found item 7
def test_item7_nan_is_rejected_everywhere(ob, loop):
    Fbad = ob.F.copy()
    Fbad[1, 3] = np.nan
    P = evaluate(ob.P, ob.f)
    with pytest.raises(ValueError, match="non-finite"):
        multiplicative_uncertainty(Fbad, P)
    with pytest.raises(ValueError, match="non-finite"):
        multiplicative_uncertainty(ob.F, np.where(np.arange(P.size) == 2, np.nan, P))
    Lf = ob.F * 10
    with pytest.raises(ValueError, match="non-finite"):
        margins_from_frf(ob.f, np.where(np.arange(ob.f.size) == 5, np.nan, Lf[0]))
    with pytest.raises(ValueError, match="non-finite"):
        h2_norm_grid(np.r_[np.nan, P[1:]], ob.f, TS)
    with pytest.raises(ValueError, match="non-finite"):
        hinf_norm_grid(np.r_[np.nan, P[1:]])
    res = overbound(ob.f, TS, *relative_error_bounds(ob.dm), 2, method="lp")
    with pytest.raises(ValueError, match="non-finite"):
        check_dense(res, ob.f, np.r_[np.nan, ob.dm[1:]])
    one = np.ones(ob.f.size, complex)
    with pytest.raises(ValueError, match="non-finite"):
        y.theorem3_index(P, P, one, one, np.r_[np.nan, ob.dm[1:]], ob.dm)
    with pytest.raises(ValueError, match="non-finite"):
        simulate_ss((np.array([[np.nan]]), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1))), np.ones(5))
    with pytest.raises(ValueError, match="non-finite"):
        simulate_ss(loop.closed_loop[0, 0], np.r_[1.0, np.nan])
    with pytest.raises(ValueError, match="non-finite"):
        simulate_ss(loop.closed_loop[0, 0], np.ones(3), x0=np.full(loop.order, np.nan))


def test_item7_check_Ts_true_is_not_one_second():
    for bad in (True, False, None, "1e-4", 1e-4 + 0j):
        with pytest.raises(TypeError, match="Ts"):
            check_Ts(bad)
    for bad in (0.0, -1e-4, math.nan, math.inf):
        with pytest.raises(ValueError, match="Ts"):
            check_Ts(bad)
    assert check_Ts(np.float32(1e-4)) == pytest.approx(1e-4)


@pytest.mark.parametrize("c", [2.0, -1.0, np.nan])
def test_item7_coherence_outside_0_1_rejected(c):
    f = np.array([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="coherence"):
        FRFData(f, np.ones(3, complex), coherence=np.array([0.5, c, 0.5]))
    assert FRFData(f, np.ones(3, complex), coherence=np.array([0.0, 1.0, 0.5])).coherence[1] == 1.0


def test_item7_seed_none_is_rejected_where_not_documented(loop):
    with pytest.raises(TypeError, match="reproducible"):
        loop.simulate(100, runout=1.0, seed=None)
    with pytest.raises(TypeError, match="reproducible"):
        dual_stage_sets(2, seed=None)
    with pytest.raises(TypeError, match="reproducible"):
        ieej_rro(seed=None)
    # the accepted kinds give the documented streams
    a = loop.simulate(100, runout=1.0, seed=5).pes
    np.testing.assert_array_equal(a, loop.simulate(100, runout=1.0, seed=np.random.SeedSequence(5)).pes)
    np.testing.assert_array_equal(a, loop.simulate(100, runout=1.0, seed=np.random.default_rng(5)).pes)


def test_item7_overbound_negative_eps_rejected(ob):
    with pytest.raises(ValueError, match="eps"):
        overbound(ob.f, TS, *relative_error_bounds(ob.dm), 4, eps=-1)


def test_item7_magnitudes_where_complex_frf_needed(ob):
    with pytest.raises(TypeError, match="complex"):
        nominal_frf(ob.f, np.abs(ob.F))
    with pytest.raises(TypeError, match="complex"):
        fit_nominal_model(ob.f, np.abs(ob.Fn), TS, 4)
    with pytest.raises(TypeError, match="complex"):
        multiplicative_uncertainty(np.abs(ob.F), evaluate(ob.P, ob.f))
    with pytest.raises(TypeError, match="complex"):
        margins_from_frf(ob.f, np.abs(ob.F))
    P = evaluate(ob.P, ob.f)
    with pytest.raises(TypeError, match="complex"):
        y.theorem3_index(np.abs(P), P, P, P, ob.dm, ob.dm)
    with pytest.raises(TypeError, match="complex"):
        y.sensitivity_eq9(np.abs(P), P, P)
    d = _dd_data()
    with pytest.raises(TypeError, match="complex"):
        DualStageData(d.freq_hz, d.Ts, np.abs(d.Gv), d.Gm, d.R, d.N)


def test_item7_frequency_vector_one_short_of_L(ob):
    with pytest.raises(ValueError, match="n_freq"):
        margins_from_frf(ob.f[:-1], ob.F)


def test_item7_controller_order_40_on_6_frequencies_rejected():
    d = _dd_data(n_f=6)
    with pytest.raises(ValueError, match="n=40 needs at least 41 design frequencies"):
        simo_problem(d, n=40)
    with pytest.raises(ValueError, match="n_v"):
        from hddlib.datadriven import design_sequential

        design_sequential(d, n_v=40, n_m=2)


# ------------------------------------------------------------------------------ found item 8
def test_item8_frfdata_ts_true_rejected():
    with pytest.raises(TypeError, match="Ts"):
        FRFData(np.array([0.1, 0.2]), np.ones(2, complex), Ts=True)


def test_item8_nan_in_hinf_weight_named_at_the_entry_point():
    d = _dd_data()
    w = [HinfSpec("dual", "S", lambda f: np.where(f > 1000, np.nan, 0.3), "d: S")]
    with pytest.raises(ValueError, match="not finite on the design grid"):
        design_simo(d, n=4, n_iter=1, weights=w)


def test_item8_unstable_q_is_named_not_the_controller_signs(loop):
    Nz = control.tf([1.0], [1.0, 0.0], TS_LOOP)
    D = control.tf([1.0, -0.7], [1.0, -0.5], TS_LOOP)
    Q_bad = control.tf([0.1], [1.0, -1.05], TS_LOOP)
    with pytest.raises(ValueError, match="Q must be stable"):
        youla_addon(Q_bad, Nz, D, TS_LOOP)
    # an add-on block built by hand around the same unstable Q
    blk = control.series(control.append(control.ss(D), control.ss(Nz)),
                         control.ss([], [], [], [[1.0, 1.0]], dt=TS_LOOP), control.ss(Q_bad))
    with pytest.raises(UnstableLoopError, match="add-on block") as ei:
        ServoLoop(VCM, _lead(800.0), addon=blk, Ts=TS_LOOP)
    assert "controller signs" not in str(ei.value)


@pytest.mark.parametrize("seed,exc", [(1.5, TypeError), ("abc", TypeError), (-1, ValueError),
                                      (True, TypeError), ([1, 2], TypeError)])
def test_item8_wrong_seed_types_get_our_message(seed, exc, loop):
    for call in (lambda: loop.simulate(50, runout=1.0, seed=seed), lambda: dual_stage_sets(2, seed=seed),
                 lambda: ieej_rro(seed=seed), lambda: V.as_generator(seed)):
        with pytest.raises(exc, match="seed"):
            call()
    P = control.ss(control.tf([1.0], [1.0, 1e3]))
    with pytest.raises(exc, match="seed"):
        measure_frf(P, [100.0, 200.0], 1e-4, seed=seed)


def test_item8_order_none_and_nan_lengths(ob, loop):
    with pytest.raises(TypeError, match="order"):
        overbound(ob.f, TS, *relative_error_bounds(ob.dm), None)
    with pytest.raises(TypeError, match="order"):
        fit_nominal_model(ob.f, ob.Fn, TS, None)
    with pytest.raises(TypeError, match="order"):
        balanced_truncation(c2d_zoh(control.ss(control.tf([1.0], [1.0, 1.0, 1.0])), 0.1), None)
    with pytest.raises(ValueError, match="n"):
        loop.simulate(math.nan)
    with pytest.raises(ValueError, match="n"):
        log_grid(1.0, 10.0, math.nan)
    with pytest.raises(TypeError, match="order"):
        y.inverse_factorization(L=loop.closed_loop[0, 0], order=None)


# ------------------------------------------------------------------------------ the shared helpers
def test_check_frf_layouts_and_errors():
    f = np.array([1.0, 2.0, 3.0])
    G = np.ones(3, complex)
    assert V.check_frf(f, G, layout="single")[1].shape == (3,)
    assert V.check_frf(f, G, layout="population")[1].shape == (1, 3)
    assert V.check_frf(f, np.ones((2, 3), complex), layout="miso")[1].shape == (2, 1, 3)
    with pytest.raises(ValueError, match="n_freq"):
        V.check_frf(f, np.ones((2, 4), complex))
    with pytest.raises(ValueError, match="shape"):
        V.check_frf(f, np.ones((2, 3), complex), layout="single")
    with pytest.raises(ValueError, match="zeros"):
        V.check_frf(f, np.zeros(3, complex), nonzero=True)
    with pytest.raises(ValueError, match="Nyquist"):
        V.check_frf(f, G, Ts=0.2)
    with pytest.raises(ValueError, match="layout"):
        V.check_frf(f, G, layout="cube")
    assert V.check_frf(f[::-1], G, sorted_grid=False)[0][0] == 3.0
    with pytest.raises(ValueError, match="repeated"):
        V.check_frf([1.0, 1.0, 2.0], G, sorted_grid=False)


def test_check_int_real_choice_and_arrays():
    assert V.check_int(np.int64(4), "k") == 4
    for bad, exc in ((2.5, ValueError), (math.nan, ValueError), (True, TypeError), ("3", TypeError), (None, TypeError)):
        with pytest.raises(exc, match="k"):
            V.check_int(bad, "k")
    assert V.check_int(None, "k", none_ok=True) is None
    with pytest.raises(ValueError, match=">= 2"):
        V.check_int(1, "k", min_value=2)
    assert V.check_real(0.5, "a", lo=0, hi=1) == 0.5
    with pytest.raises(ValueError, match="< 1"):
        V.check_real(1.0, "a", hi=1, hi_open=True)
    with pytest.raises(ValueError, match="> 0"):
        V.check_positive(0.0, "a")
    with pytest.raises(ValueError, match="must be one of"):
        V.check_choice("SDP", "method", ("sdp", "lp"))
    with pytest.raises(TypeError, match="real"):
        V.check_real_array([1 + 1j], "x")
    with pytest.raises(TypeError, match="numbers"):
        V.check_real_array(["a"], "x")
    with pytest.raises(TypeError, match="numbers"):
        V.check_real_array([[1, 2], [3]], "x")
    with pytest.raises(ValueError, match="negative|non-negative"):
        V.check_real_array([1.0, -1.0], "x", nonneg=True)
    with pytest.raises(ValueError, match="all zero"):
        V.check_weights(np.zeros(3), "w", 3)
    assert V.is_time_series([1, 2.0]) and not V.is_time_series([1.0, WhiteNoise(1.0)])
    assert V.is_level(2.0) and not V.is_level(True)


def test_seed_helpers_match_numpy_streams():
    for s in (0, 7, 2**40):
        assert V.as_generator(s).random() == np.random.default_rng(s).random()
    g = np.random.default_rng(3)
    assert V.as_generator(g) is g
    assert isinstance(V.as_generator(None, allow_none=True), np.random.Generator)


def test_trapezoid_weights_rejects_a_decreasing_or_short_grid():
    from hddlib.datadriven import trapezoid_weights

    w = trapezoid_weights(np.array([1.0, 2.0, 4.0]))
    assert np.all(w > 0) and w.sum() == pytest.approx(3.0)
    with pytest.raises(ValueError, match="freq_hz"):
        trapezoid_weights(np.array([4.0, 2.0, 1.0]))  # was: negative weights, silently
    with pytest.raises(ValueError, match="freq_hz"):
        trapezoid_weights(np.array([1.0]))
    with pytest.raises((ValueError, TypeError), match="freq_hz"):
        trapezoid_weights(np.array([1.0, np.nan]))
