"""Tests of hddlib.overbound (Kinney, de Callafon & de Oliveira 2007) on a synthetic population.

The synthetic population (built here, not in hddlib.hardware) is a few lightly damped modes with
arm- and unit-level random frequency shifts, a 200 Hz high-pass (the VCM PD loop of the rig) and a
half-sample delay, sampled like the rig at Ts = 10 us.
"""

from __future__ import annotations

import numpy as np
import pytest

from hddlib.frequency import evaluate
from hddlib.overbound import (
    OverboundError,
    SpectralFactorError,
    autocorrelation,
    check_dense,
    complementary_sensitivity,
    control_relevant_bounds,
    design_robust_lag,
    fit_nominal_model,
    multiplicative_uncertainty,
    nominal_frf,
    overbound,
    refine_overbound,
    relative_error_bounds,
    spectral_factor_cepstral,
    spectral_factor_roots,
    theorem1_feasible,
    trig_eval,
    trig_min_sdp,
)
from hddlib.overbound import bounds as bounds_mod
from hddlib.overbound.bounds import TIE_BREAK_DIGITS, _round_up_gamma

TS = 1e-5


def synth_population(freq_hz, n_arms=4, n_per_arm=9, seed=0):
    rng = np.random.default_rng(seed)
    fm = np.array([14.8e3, 21.5e3, 28e3, 40.2e3])
    zeta = np.array([0.02, 0.015, 0.02, 0.02])
    res = np.array([0.6, -0.25, 0.3, 0.2])
    s = 2j * np.pi * np.asarray(freq_hz)
    w0 = 2 * np.pi * 200
    hp = s**2 / (s**2 + 2 * 0.7 * w0 * s + w0**2)
    out = []
    for _ in range(n_arms):
        fa = 1 + 0.03 * rng.standard_normal(fm.size)
        for _ in range(n_per_arm):
            wi = 2 * np.pi * fm * fa * (1 + 0.01 * rng.standard_normal(fm.size))
            g = 20 * (1 + 0.03 * rng.standard_normal())
            H = (1 - res.sum()) + sum(r * w**2 / (s**2 + 2 * z * w * s + w**2) for r, w, z in zip(res, wi, zeta))
            out.append(g * H * hp * np.exp(-s * 5e-6))
    return np.array(out)


@pytest.fixture(scope="module")
def data():
    fd = np.geomspace(30, 45e3, 1600)
    Fd = synth_population(fd)
    idx = np.arange(0, fd.size, 20)
    f, F = fd[idx], Fd[:, idx]
    Fn, df = nominal_frf(f, F)
    P = fit_nominal_model(f, Fn, TS, 10)
    dm = multiplicative_uncertainty(F, evaluate(P, f))
    dmd = multiplicative_uncertainty(Fd, evaluate(P, fd))
    return dict(fd=fd, Fd=Fd, idx=idx, f=f, F=F, Fn=Fn, df=df, P=P, dm=dm, dmd=dmd)


# ---------------------------------------------------------------- Theorem 1 and spectral factors
def test_theorem1_feasible_for_nonnegative_and_infeasible_for_dip_between_grid_points():
    # (cos w - cos w*)^2 - delta: >= 0 except in a narrow band around +-w*, where it dips to -delta
    ws = 1.0
    c = np.array([0.5 + np.cos(ws) ** 2, -np.cos(ws), 0.25])
    grid = np.linspace(0, np.pi, 40)
    grid = grid[np.abs(grid - ws) > 0.03]
    delta = 1e-4
    dipping = c - np.array([delta, 0, 0])
    assert np.all(trig_eval(dipping, grid) > 0)  # positive at every grid point ...
    assert not theorem1_feasible(dipping)  # ... but not on the circle
    assert theorem1_feasible(c + np.array([delta, 0, 0]))
    assert theorem1_feasible(c)  # nonnegative with a double zero: feasible with eps = 0
    # the SDP's optimal value is the minimum of the polynomial on the circle
    w = np.linspace(0, np.pi, 200001)
    assert trig_min_sdp(dipping) == pytest.approx(trig_eval(dipping, w).min(), abs=1e-6)


def _random_minphase(rng, n, rmax=0.95):
    r = rmax * np.sqrt(rng.uniform(0.05, 1, n // 2)) * np.exp(1j * rng.uniform(0.1, 3.0, n // 2))
    roots = np.concatenate([r, r.conj(), rng.uniform(-0.8, 0.8, n % 2)])
    return 1.7 * np.real(np.poly(roots))


@pytest.mark.parametrize("n", [1, 2, 5, 8, 10])
def test_spectral_factors_reproduce_spectrum_and_agree(n):
    rng = np.random.default_rng(n)
    y = _random_minphase(rng, n)
    c = autocorrelation(y)
    y1 = spectral_factor_roots(c)
    y2 = spectral_factor_cepstral(c)
    assert np.allclose(autocorrelation(y1), c, rtol=1e-9, atol=1e-12)
    assert np.allclose(y1, y2, atol=1e-8 * np.max(np.abs(y1)))  # two independent methods
    assert np.allclose(y1, y, atol=1e-9)  # the minimum-phase factor is unique (y_0 > 0)
    assert np.all(np.abs(np.roots(y1)) < 1)


def test_spectral_factor_rejects_non_positive_spectrum():
    c = np.array([1.0, 0.6])  # 1 + 1.2 cos w < 0 near pi
    with pytest.raises(SpectralFactorError):
        spectral_factor_roots(c)
    with pytest.raises(SpectralFactorError):
        spectral_factor_cepstral(c)


# ---------------------------------------------------------------- nominal model, delta_m
def test_nominal_frf_minimises_worst_relative_error(data):
    F, Fn, df = data["F"], data["Fn"], data["df"]
    assert np.allclose(df, np.max(np.abs(F / Fn - 1), axis=0))
    # no other candidate beats the nominal: the unit FRFs and their mean
    for cand in [F.mean(axis=0), *F[:5]]:
        assert np.all(np.max(np.abs(F / cand - 1), axis=0) >= df - 1e-6)


def test_nominal_model_stable_and_delta_m_covers_population(data):
    P = data["P"]
    assert np.max(np.abs(P.poles())) < 1
    Pr = evaluate(P, data["f"])
    # every unit lies in the set (1 + delta_m Delta) P_o, |Delta| <= 1 (Eq. 10 and the set below it)
    assert np.all(np.abs(data["F"] / Pr - 1) <= data["dm"][None, :] + 1e-12)


# ---------------------------------------------------------------- LP vs SDP
@pytest.fixture(scope="module")
def solved(data):
    b = relative_error_bounds(data["dm"])
    lp = overbound(data["f"], TS, *b, 8, method="lp")
    sdp = overbound(data["f"], TS, *b, 8, method="sdp")
    return lp, sdp


def test_overbound_holds_at_every_design_frequency(data, solved):
    dm = data["dm"]
    for res in solved:
        mag = res.magnitude(data["f"])
        assert np.all(mag >= dm * (1 - 1e-7)), res.method
        assert np.all(mag <= dm * np.sqrt(1 + res.g) * (1 + 1e-6)), res.method
    W = solved[1].weight()
    assert np.all(np.abs(evaluate(W, data["f"])) >= dm * (1 - 1e-7))


def test_sdp_gamma_not_below_lp_gamma_and_bisection_tolerance(solved):
    lp, sdp = solved
    assert sdp.g >= lp.g_lo  # LP is a relaxation: its infeasible g is infeasible for the SDP
    assert sdp.g >= lp.g * (1 - 2e-4)
    for r in solved:
        assert r.g_bisect - r.g_lo <= 1e-4 * r.g_bisect
        # the returned weight is the tie-break at gamma rounded up to TIE_BREAK_DIGITS digits
        g_up = _round_up_gamma(r.g_bisect, r.kind, TIE_BREAK_DIGITS)
        assert g_up <= r.g_bisect * (1 + 10.0 ** (1 - TIE_BREAK_DIGITS))
        assert r.g <= g_up * (1 + 1e-6)  # the polish absorbs the rounding of the sums (eval_error)
        assert r.g_lo < r.g


def test_sdp_weight_stable_minimum_phase_and_spectrum_positive_on_dense_grid(data, solved):
    sdp = solved[1]
    W = sdp.weight()
    assert np.max(np.abs(W.poles())) < 1 and np.max(np.abs(W.zeros())) < 1
    chk = check_dense(sdp, data["fd"], data["dmd"])
    assert chk.min_spectrum > 0 and chk.n_negative == 0
    assert theorem1_feasible(sdp.A, eps=0.5e-6) and theorem1_feasible(sdp.B / sdp.B[0], eps=0)
    # weight from the two factorisation methods agrees
    W2 = sdp.weight(method="cepstral")
    assert np.allclose(evaluate(W, data["fd"]), evaluate(W2, data["fd"]), rtol=1e-6)


def test_lp_spectrum_can_go_negative_between_grid_points():
    # a coarse grid where the LP exploits positivity only at the grid points
    fd = np.geomspace(30, 45e3, 1000)
    Fd = synth_population(fd, seed=3)
    idx = np.arange(0, fd.size, 25)
    Fn, _ = nominal_frf(fd[idx], Fd[:, idx])
    P = fit_nominal_model(fd[idx], Fn, TS, 10)
    dm = multiplicative_uncertainty(Fd[:, idx], evaluate(P, fd[idx]))
    dmd = multiplicative_uncertainty(Fd, evaluate(P, fd))
    b = relative_error_bounds(dm)
    lp = overbound(fd[idx], TS, *b, 8, method="lp")
    sdp = overbound(fd[idx], TS, *b, 8, method="sdp")
    c_lp, c_sdp = check_dense(lp, fd, dmd), check_dense(sdp, fd, dmd)
    assert c_lp.min_spectrum < 0 and c_lp.n_negative > 0
    assert c_sdp.min_spectrum > 0
    with pytest.raises(SpectralFactorError):
        lp.weight()


def test_refinement_makes_lower_bound_hold_on_dense_grid(data):
    b = relative_error_bounds(data["dmd"])
    ref = refine_overbound(data["fd"], TS, *b, data["idx"], 6, max_rounds=12)
    first, last = ref.rounds[0][1], ref.check
    assert ref.converged and last.worst_violation_db <= 0
    assert first.worst_violation_db > 0  # the design grid alone was not enough
    assert len(ref.design_idx) > data["idx"].size
    gam = [r.g for r, _ in ref.rounds]
    assert all(g2 >= g1 * (1 - 2e-4) for g1, g2 in zip(gam, gam[1:]))


def test_control_relevant_bound_and_robust_design(data, solved):
    W = solved[1].weight()
    d = design_robust_lag(data["P"], W, data["fd"])
    T = complementary_sensitivity(data["P"], d.K, data["fd"])
    assert np.max(np.abs(evaluate(W, data["fd"]) * T)) <= 0.8 + 1e-9
    assert d.pole_radius < 1
    Tg = T[data["idx"]]
    cr = overbound(data["f"], TS, *control_relevant_bounds(data["dm"], Tg), 8, kind="control")
    mag = cr.magnitude(data["f"])
    assert np.all(mag >= data["dm"] * (1 - 1e-7))
    assert np.all(mag * np.abs(Tg) <= cr.gamma * (1 + 1e-5))
    assert cr.gamma >= np.max(data["dm"] * np.abs(Tg))
    cr_lp = overbound(data["f"], TS, *control_relevant_bounds(data["dm"], Tg), 8, kind="control",
                      method="lp")
    assert cr.g >= cr_lp.g_lo


# ---------------------------------------------------------------- solver panics
class PanicException(BaseException):
    """Same name as pyo3_runtime.PanicException, which is what the policy keys on."""


def test_clarabel_panic_falls_back_to_scs_and_is_recorded(data, monkeypatch):
    import cvxpy as cp

    real_solve = cp.Problem.solve
    calls = {"clarabel": 0}

    def fake_solve(self, *a, **kw):
        if kw.get("solver") == "CLARABEL":
            calls["clarabel"] += 1
            if calls["clarabel"] in (2, 3):
                raise PanicException("Eigval error (simulated)")
        return real_solve(self, *a, **kw)

    monkeypatch.setattr(cp.Problem, "solve", fake_solve)
    b = relative_error_bounds(data["dm"])
    res = overbound(data["f"], TS, *b, 4, method="sdp")
    assert sum("panicked" in e for e in res.events) >= 2
    # the fallback answers were re-checked: every other event is a certificate note
    assert all("panicked" in e or "certificate" in e or "understates" in e for e in res.events)
    assert any("SCS" in e for e in res.events)
    assert np.all(res.magnitude(data["f"]) >= data["dm"] * (1 - 1e-5))


def test_panic_with_failing_fallback_is_treated_as_infeasible(data, monkeypatch):
    monkeypatch.setattr(bounds_mod._Problem, "_cvx_solve",
                        lambda self, solver: ("panic", f"{solver} panicked: simulated"))
    b = relative_error_bounds(data["dm"])
    with pytest.raises(OverboundError) as ei:
        overbound(data["f"], TS, *b, 4, method="sdp")
    assert ei.value.status == "failed"


def test_other_base_exceptions_are_not_swallowed(data, monkeypatch):
    import cvxpy as cp

    def interrupt(self, *a, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(cp.Problem, "solve", interrupt)
    with pytest.raises(KeyboardInterrupt):
        overbound(data["f"], TS, *relative_error_bounds(data["dm"]), 4, method="sdp")


# ---------------------------------------------------------------- bad input
def test_bad_input_raises_clear_errors(data):
    f, F, dm = data["f"], data["F"], data["dm"]
    with pytest.raises(ValueError, match="n_freq"):
        nominal_frf(f, F[:, :-1])  # unequal grids
    bad = F.copy()
    bad[3, 5] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        nominal_frf(f, bad)
    with pytest.raises(ValueError, match="order"):
        overbound(f, TS, *relative_error_bounds(dm), 0)
    with pytest.raises(ValueError, match="order"):
        fit_nominal_model(f, data["Fn"], TS, 0)
    with pytest.raises(ValueError, match="design grid"):
        overbound(f, TS, dm[:-1], dm[:-1] ** 2, dm[:-1] ** 2, 4)
    with pytest.raises(ValueError, match="non-finite"):
        relative_error_bounds(np.where(np.arange(dm.size) == 3, np.inf, dm))
    with pytest.raises(ValueError, match="method"):
        overbound(f, TS, *relative_error_bounds(dm), 4, method="qp")
    with pytest.raises(ValueError, match="Nyquist"):
        overbound(f * 2, TS, *relative_error_bounds(dm), 4)
    with pytest.raises(ValueError, match="shape"):
        multiplicative_uncertainty(F, evaluate(data["P"], f)[:-1])


def test_nominal_and_theorem1_fall_back_to_scs_on_panic(data, monkeypatch):
    import cvxpy as cp

    real_solve = cp.Problem.solve
    seen = []

    def panicking(self, *a, **kw):
        seen.append(kw.get("solver"))
        if kw.get("solver") == "CLARABEL":
            raise PanicException("simulated")
        return real_solve(self, *a, **kw)

    monkeypatch.setattr(cp.Problem, "solve", panicking)
    Fn, df = nominal_frf(data["f"][:10], data["F"][:, :10])
    assert seen[:2] == ["CLARABEL", "SCS"]
    assert np.allclose(df, data["df"][:10], rtol=1e-3, atol=1e-4)
    c = np.array([1.0, 0.3])
    assert trig_min_sdp(c) == pytest.approx(1 - 0.6, abs=1e-4)


def test_nominal_raises_with_status_when_all_solvers_fail(data, monkeypatch):
    import cvxpy as cp

    def failing(self, *a, **kw):
        raise cp.SolverError("simulated")

    monkeypatch.setattr(cp.Problem, "solve", failing)
    with pytest.raises(OverboundError) as ei:
        nominal_frf(data["f"][:5], data["F"][:, :5])
    assert ei.value.status == "solver_error"


def test_spectral_factor_property_random_spectra():
    from hypothesis import given, settings
    from hypothesis import strategies as st

    @settings(max_examples=30, deadline=None)
    @given(st.integers(1, 9), st.integers(0, 10_000))
    def check(n, seed):
        rng = np.random.default_rng(seed)
        y = _random_minphase(rng, n, rmax=0.9)
        c = autocorrelation(y)
        for yf in (spectral_factor_roots(c), spectral_factor_cepstral(c)):
            w = np.linspace(0, np.pi, 257)
            Y = np.polyval(yf[::-1], np.exp(-1j * w))  # y(z^-1) on the circle
            assert np.allclose(np.abs(Y) ** 2, trig_eval(c, w), rtol=1e-8, atol=1e-10)
            assert np.all(np.abs(np.roots(yf)) < 1) if n else True

    check()


def test_polished_certificate_allows_only_the_evaluation_rounding():
    """The polished lower bound is checked to 1e-6 plus the rounding bound of evaluating the
    trigonometric sums: a badly scaled spectrum (cancellation in C @ B) may miss by its own
    evaluation error, a well-scaled one by the same amount may not."""
    from hddlib.overbound.bounds import _Problem

    w = np.array([0.0, 0.5, 1.0])
    ones = np.ones(3)
    A = np.array([1.0, 0.0, 0.0])
    for B, ok in ((np.array([1e12 + 14.0, -5e11, 0.0]), True), (np.array([20.0, -3.0, 0.0]), False)):
        p0 = _Problem(w, ones, ones, ones, 2, "lp", 1e-6, 0.0, 1.0)
        b = p0.C @ B
        L = b * (1.0 + 3e-6)          # the computed ratio misses 1 by 3e-6 at every point
        L[1:] = b[1:] / 2.0            # (only at w = 0)
        p = _Problem(w, L, ones, ones, 2, "lp", 1e-6, 0.0, 1.0)
        bad = p.certify(1.0, None, A, B, polished=True)
        assert (bad is None) == ok, (B, bad, p.eval_error(A, B))
