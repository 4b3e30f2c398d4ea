"""Core of the data-driven design (Bagherieh & Horowitz): conditions, bounds, solver errors, inputs."""

from __future__ import annotations

import numpy as np
import pytest

from hddlib.datadriven import (
    ControllerParam,
    DesignError,
    HinfSpec,
    Loop,
    condition_I_holds,
    condition_II_holds,
    factorize_marginal,
    factorize_stable,
    factorize_with_controller,
    h2_true,
    h2_upper_bound,
    hinf_bound_holds,
    normalize_factors,
    run_mixed,
)
from hddlib.datadriven.conditions import closed_loop, denominator_coefs, numerator_coefs
from hddlib.datadriven.conic import ConicProgram
from hddlib.datadriven.factorizations import check_population, same_grid
from hddlib.datadriven.parameterizations import simo_polys_to_ss

TS = 1e-4  # the sample time of conftest's siso_toy


def _random_factors(rng, l=3, n_in=2, F=40):
    N = rng.standard_normal((l, n_in, F)) + 1j * rng.standard_normal((l, n_in, F))
    M = rng.standard_normal((l, F)) + 1j * rng.standard_normal((l, F))
    from hddlib.datadriven.factorizations import PlantFactors

    return PlantFactors(np.linspace(1.0, 1000.0, F), N, M, TS)


def _simo_loop(fac, V=3):
    F = fac.N.shape[2]
    one, zero = np.ones(F), np.zeros(F)
    return Loop("l", fac, np.array([[one, zero, zero], [zero, one, zero]]), np.array([zero, zero, one]))


# ---------------------------------------------------------------------------------------------
def test_condition_I_is_exact_after_normalisation_random_data():
    """Theorem IV.1 on random data: with the factors rotated by Eq. 41 (F = 1/P of the same
    controller) condition I holds exactly when the H-infinity bound holds; without the rotation
    condition I still implies the bound (never the converse failing)."""
    rng = np.random.default_rng(0)
    agree = implied = 0
    for _trial in range(200):
        fac = _random_factors(rng)
        loop = _simo_loop(fac)
        Z = rng.standard_normal((3, 40)) + 1j * rng.standard_normal((3, 40))
        gamma = float(rng.uniform(0.2, 3.0))
        C = numerator_coefs(loop, "U_w_u", np.array([[1.0, 1.0], [0.4, 1.0]]))
        a = np.einsum("lfqv,vf->lfq", C, Z)
        P = np.einsum("lfv,vf->lf", denominator_coefs(loop), Z)
        bound = hinf_bound_holds(a, P, gamma)
        if condition_I_holds(a, P, gamma):
            assert bound
            implied += 1
        X, Y = loop.factors(Z)
        fac_n, _ = normalize_factors(fac, X, Y)
        ln = _simo_loop(fac_n)
        an = np.einsum("lfqv,vf->lfq", numerator_coefs(ln, "U_w_u", np.array([[1.0, 1.0], [0.4, 1.0]])), Z)
        Pn = np.einsum("lfv,vf->lf", denominator_coefs(ln), Z)
        np.testing.assert_allclose(Pn, 1.0, atol=1e-9)
        agree += condition_I_holds(an, Pn, gamma) == bound
    assert agree == 200


def test_closed_loop_matches_eq23_directly(siso_toy):
    """sigma_max(W U_{w->u}) from the factorisation equals the textbook K G (1 + G K)^-1."""
    rng = np.random.default_rng(1)
    f = siso_toy.grid(30)
    G = np.stack([siso_toy.plant_frf(f), 0.5 * siso_toy.plant_frf(f, pole=0.5)])[None]  # (1, 2, F)
    fac = factorize_stable(f, G, TS)
    loop = _simo_loop(fac)
    Z = rng.standard_normal((3, 30)) + 1j * rng.standard_normal((3, 30)) + np.array([[0], [0], [3]])
    W = np.array([[1.0, 1.0], [0.4, 1.0]])
    got = closed_loop(loop, "U_w_u", Z, W)[0]
    K = Z[:2] / Z[2]
    L = np.einsum("if,if->f", G[0], K)
    want = [np.linalg.norm(W @ np.outer(K[:, k], G[0, :, k]) / (1 + L[k]), 2) for k in range(30)]
    np.testing.assert_allclose(got, want, rtol=1e-10)
    S = closed_loop(loop, "S", Z)[0]
    np.testing.assert_allclose(S, np.abs(1 / (1 + L)), rtol=1e-10)


def test_h2_bound_never_below_true_and_tight_at_previous_point():
    rng = np.random.default_rng(2)
    for _ in range(300):
        F = 25
        a = rng.standard_normal((F, 2)) + 1j * rng.standard_normal((F, 2))
        Pp = rng.standard_normal(F) + 1j * rng.standard_normal(F)
        P = Pp + 0.5 * (rng.standard_normal(F) + 1j * rng.standard_normal(F))
        w = rng.uniform(0.1, 1.0, F)
        ub, tr = h2_upper_bound(a, P, Pp, w), h2_true(a, P, w)
        assert ub >= tr * (1 - 1e-12)
        assert h2_upper_bound(a, Pp, Pp, w) == pytest.approx(h2_true(a, Pp, w), rel=1e-12)
    # condition II implies the bound and is tighter than condition I
    a = np.array([0.5 + 0j])
    assert condition_II_holds(a, np.array([1.0 + 0j]), np.array([1.0 + 0j]))
    assert not condition_II_holds(a, np.array([2.0 + 0j]), np.array([0.2 + 0j])) or hinf_bound_holds(a, np.array([2.0]))


# ---------------------------------------------------------------------------------------------
def test_small_design_meets_constraints_and_bound_dominates(siso_toy):
    f = siso_toy.grid()
    W = [HinfSpec("l", "S", lambda x: np.full(np.shape(x), 10 ** (-8 / 20)), "S"),
         HinfSpec("l", "U_r_u0", lambda x: np.full(np.shape(x), 10 ** (-20 / 20)), "U")]
    prob, par = siso_toy.problem(f, W, eta=None, n_iter=4)
    res = run_mixed(prob)
    for rec in res.records:
        assert max(rec.hinf_worst.values()) <= 1.0 + 1e-6
        if "e" in rec.h2_bound:
            assert rec.h2_bound["e"] >= rec.h2["e"] * (1 - 1e-5)
    # the H2 objective decreases once it is in the problem (iterations 2..4)
    e = [r.h2["e"] for r in res.records[1:]]
    assert all(b <= a * (1 + 1e-4) for a, b in zip(e, e[1:]))
    assert res.records[0].margin > 0


def test_infeasible_hinf_raises_with_status(siso_toy):
    f = siso_toy.grid()
    W = [HinfSpec("l", "S", lambda x: np.full(np.shape(x), 100.0), "S"),
         HinfSpec("l", "T", lambda x: np.full(np.shape(x), 100.0), "T")]  # |S|, |T| <= 0.01: impossible
    prob, _ = siso_toy.problem(f, W, n_iter=1)
    with pytest.raises(DesignError) as ei:
        run_mixed(prob)
    assert "margin" in ei.value.status and ei.value.stage == 1


def test_failed_stage1_retry_keeps_the_margin_conclusion(siso_toy):
    """A renormalised stage-1 retry that fails numerically does not hide what the solves before
    it showed: the error still reports their best (non-positive) margin."""
    from hddlib.datadriven import conic

    f = siso_toy.grid()
    W = [HinfSpec("l", "S", lambda x: np.full(np.shape(x), 100.0), "S"),
         HinfSpec("l", "T", lambda x: np.full(np.shape(x), 100.0), "T")]
    prob, _ = siso_toy.problem(f, W, n_iter=1)
    calls = []

    def second_fails(q, A, b, spec, tol, max_iter):
        calls.append(1)
        if len(calls) >= 3:  # stage 1 and one renormalised retry solve; the next one fails
            return None, "InsufficientProgress", 0, float("nan"), 0.0
        return conic._clarabel_solve(q, A, b, spec, tol, max_iter)

    with pytest.raises(DesignError) as ei:
        run_mixed(prob, _solve_fn=second_fails)
    assert "margin" in ei.value.status and "InsufficientProgress" in str(ei.value) and ei.value.stage == 1


def test_infeasible_hard_h2_constraint_raises_solver_status(siso_toy):
    f = siso_toy.grid()
    W = [HinfSpec("l", "S", lambda x: np.full(np.shape(x), 10 ** (-8 / 20)), "S")]
    prob, _ = siso_toy.problem(f, W, eta=1e-9, n_iter=3, soft=False)
    with pytest.raises(DesignError) as ei:
        run_mixed(prob)
    assert "Infeasible" in ei.value.status and ei.value.iteration == 3


class PanicException(BaseException):
    """Stands in for pyo3_runtime.PanicException (same name, a BaseException)."""


def test_clarabel_panic_falls_back_to_scs_and_other_baseexceptions_propagate():
    prog = ConicProgram()
    x0 = prog.add_vars(2)
    # minimise x0 + x1 subject to ||(x0 - 1, x1 - 1)|| <= 1 written as a cone [1, x0-1, x1-1]
    prog.add_soc(np.array([[[x0, x0], [x0, x0], [x0 + 1, x0 + 1]]]),
                 np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]]), np.array([[1.0, -1.0, -1.0]]))
    prog.add_objective([0, 1], [1.0, 1.0])

    def panics(*a):
        raise PanicException("Eigval error")

    x, info = prog.solve(_solve_fn=panics)
    assert info.solver == "scs" and "panicked" in info.note
    np.testing.assert_allclose(x, 1 - np.sqrt(0.5), atol=1e-3)
    with pytest.raises(DesignError) as ei:
        prog.solve(_solve_fn=panics, fallback=None)
    assert ei.value.status == "ClarabelPanic"

    def interrupted(*a):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        prog.solve(_solve_fn=interrupted)
    x, info = prog.solve()
    assert info.solver == "clarabel" and info.status == "Solved"
    np.testing.assert_allclose(x, 1 - np.sqrt(0.5), atol=1e-6)


# ---------------------------------------------------------------------------------------------
def test_bad_inputs_raise_clear_errors(siso_toy):
    f = siso_toy.grid(20)
    G = siso_toy.plant_frf(f)
    with pytest.raises(ValueError, match="non-finite"):
        factorize_stable(f, np.where(np.arange(20) == 3, np.nan, G), TS)
    with pytest.raises(ValueError, match="differ"):
        same_grid(f, f * 1.01, names=["VCM FRFs", "MA FRFs"])
    with pytest.raises(ValueError, match="shape"):
        check_population(f, G[:10], TS)
    with pytest.raises(ValueError, match="order n"):
        ControllerParam(n=0)
    with pytest.raises(ValueError, match="inside the unit circle"):
        ControllerParam(n=2, poles=(0.5, 1.2))
    with pytest.raises(ValueError, match="0 Hz"):
        factorize_marginal(np.linspace(0, 100, 5), np.ones(5, complex), TS)
    with pytest.raises(ValueError, match="K0"):
        factorize_with_controller(f, G, TS, np.ones(5))
    from hddlib.datadriven.strategies import DualStageData

    with pytest.raises(ValueError, match="PSD"):
        DualStageData(f, TS, G[None], G[None], -np.ones(20), np.ones(20))

    class FRF:
        def __init__(self, f, r):
            self.freq_hz, self.response = f, r

    with pytest.raises(ValueError, match="differ"):
        DualStageData.from_frf(FRF(f, G[None]), FRF(f + 1.0, G[None]), np.ones(20), np.ones(20), TS)


def test_parameterisations_and_state_space(siso_toy):
    f = siso_toy.grid(50)
    rng = np.random.default_rng(3)
    par = ControllerParam(n=5, m=2, kind="integrator", alpha=0.3)
    rho = rng.standard_normal(par.n_coef)
    K = par.controller_response(rho, f, TS)
    # integrator in output 1 only: |K1| grows like 1/f at low frequency, K2 stays bounded
    fl = np.array([0.01, 0.1])
    Kl = par.controller_response(rho, fl, TS)
    assert abs(Kl[0, 0]) / abs(Kl[0, 1]) == pytest.approx(10, rel=0.01)
    assert abs(Kl[1, 0]) / abs(Kl[1, 1]) == pytest.approx(1, rel=0.01)
    # numerators (z^-1) and the state-space realisation reproduce the basis responses
    Xn, Yn = par.numerators(rho)
    ss = simo_polys_to_ss(Xn, Yn, TS)
    from hddlib.frequency import evaluate

    np.testing.assert_allclose(evaluate(ss, f)[:, 0, :], K, rtol=1e-8)
    fir = ControllerParam(n=3, m=1, kind="fir", poles=(0.2, -0.3, 0.0))
    BX, BY = fir.basis(f, TS)
    z = np.exp(2j * np.pi * f * TS)
    d = (1 - 0.2 / z) * (1 + 0.3 / z)
    np.testing.assert_allclose(BY[:, fir.n_num + 2], z**-2 / d, rtol=1e-12)


def test_pruned_solve_failure_is_retried_with_every_cone(siso_toy):
    """A numerical failure of a pruned (active-set) solve falls back to the program with every cone."""
    from hddlib.datadriven import conic

    f = siso_toy.grid()
    W = [HinfSpec("l", "S", lambda x: np.full(np.shape(x), 10 ** (-8 / 20)), "S"),
         HinfSpec("l", "U_r_u0", lambda x: np.full(np.shape(x), 10 ** (-20 / 20)), "U")]
    prob, _ = siso_toy.problem(f, W, eta=None, n_iter=2)
    seen = []

    def flaky(q, A, b, spec, tol, max_iter):
        n_hinf = sum(s[2] for s in spec if s[0] == "q" and s[1] == 3)  # the H-inf cones (SISO: dim 3)
        seen.append(n_hinf)
        if n_hinf < seen[0]:  # the first solve (stage 1, no reference controller) has every cone
            return None, "NumericalError", 0, float("nan"), 0.0
        return conic._clarabel_solve(q, A, b, spec, tol, max_iter)

    res = run_mixed(prob, _solve_fn=flaky)
    assert min(seen) < seen[0]  # a pruned solve was attempted ...
    assert "solved with every cone" in res.records[1].info.note  # ... and replaced
    assert max(res.records[1].hinf_worst.values()) <= 1 + 1e-6
