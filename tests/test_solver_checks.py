"""Checks of every answer of ConicProgram.solve (issue 25): the primal, dual and gap re-check of the
lifted IPM's and Clarabel's answers, the strict ``solver="lifted"`` mode, the narrowed exception
handling around the lifted IPM and the counted, logged fall-backs to Clarabel."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import scipy.sparse as sp

from hddlib.datadriven import conic, run_mixed
from hddlib.datadriven import lifted_ipm as L
from hddlib.datadriven.conic import ConicProgram, DesignError, KKTResiduals, check_answer, kkt_residuals


@pytest.fixture(scope="module")
def problem(siso_toy):
    prob, _ = siso_toy.problem(siso_toy.grid(), siso_toy.weights(), eta=0.5, n_iter=2)
    return prob


@pytest.fixture(scope="module")
def programs(problem, siso_toy):
    return siso_toy.programs(problem)


def _values(res: KKTResiduals) -> list:
    """The four residuals of a :class:`KKTResiduals`, in field order."""
    return [res.primal, res.dual, res.dual_cone, res.gap]


def _rebuild(q, A, b, spec, scale, lift):
    prog = ConicProgram()
    prog.n = A.shape[1]
    prog.lifting = lift
    prog.assemble = lambda col_scale=None: (q, A, b, spec, scale)
    return prog


def _infeasible(q, A, b, spec, scale, lift):
    """The program with two contradicting orthant rows on one coefficient (``x >= 1``, ``x <= 0``),
    placed after the zero block (the lifting rows keep their indices)."""
    j = int(lift.rcols[0])
    nz = sum(s[1] for s in spec if s[0] == "z")
    nl = sum(s[1] for s in spec if s[0] == "l")
    extra = sp.csr_matrix((np.array([-1.0, 1.0]), (np.array([0, 1]), np.array([j, j]))), shape=(2, A.shape[1]))
    A = sp.csr_matrix(A)
    A2 = sp.vstack([A[:nz + nl], extra, A[nz + nl:]]).tocsc()
    b2 = np.concatenate([b[:nz + nl], [-1.0, 0.0], b[nz + nl:]])
    spec2 = [s for s in spec if s[0] == "z"] + [("l", nl + 2)] + [s for s in spec if s[0] == "q"]
    return q, A2, b2, spec2, scale, lift


def test_every_answer_passes_the_primal_dual_gap_check(programs):
    for q, A, b, spec, scale, lift, tol, _ in programs:
        x, st, it, obj, sec, setup, z = L.solve_lifted(q, A, b, spec, lift, scale, tol=tol, return_dual=True)
        res = kkt_residuals(q, A, b, spec, x, z)
        assert isinstance(res, KKTResiduals) and None not in (res.dual, res.dual_cone, res.gap)
        assert res.primal == conic.feasibility_violation(A, b, spec, x)
        assert kkt_residuals(q, A, b, spec, x) == KKTResiduals(res.primal)  # no dual: primal only
        assert check_answer(A, b, spec, q, x, z, tol)[0] is None, res
        xc, stc, *_, zc = conic._clarabel_solve(q, A, b, spec, tol, 200, return_dual=True)
        assert check_answer(A, b, spec, q, xc, zc, tol)[0] is None
        # the two duals bound the same optimum
        assert float(-b @ z) == pytest.approx(float(-b @ zc), rel=1e-5, abs=1e-6)


def test_strict_mode_solves_a_good_program(programs):
    q, A, b, spec, scale, lift, tol, obj_c = programs[1]
    x, info = _rebuild(q, A, b, spec, scale, lift).solve(tol=tol, solver="lifted")
    assert info.solver == "lifted-ipm" and info.fallbacks == 0
    assert info.objective == pytest.approx(obj_c, rel=1e-5, abs=1e-6)
    assert max(_values(info.residuals)) <= conic.LIFTED_RECHECK * tol


def test_strict_mode_raises_where_auto_falls_back(programs):
    bad = _infeasible(*programs[1][:6])
    tol = programs[1][6]
    with pytest.raises(DesignError) as ei:
        _rebuild(*bad).solve(tol=tol, solver="lifted")
    assert ei.value.status in ("MaxIterations", "InsufficientProgress") or "NumericalError" in ei.value.status
    # auto: Clarabel answers (and proves infeasibility)
    with pytest.raises(DesignError, match="PrimalInfeasible"):
        _rebuild(*bad).solve(tol=tol, solver="auto")
    # no lifting declared / no lifted structure: strict mode refuses
    p2 = _rebuild(*programs[1][:5], None)
    with pytest.raises(DesignError, match="NoLiftedStructure"):
        p2.solve(tol=tol, solver="lifted")


def test_strict_mode_raises_on_a_numerical_failure_and_a_rejected_answer(programs, monkeypatch):
    q, A, b, spec, scale, lift, tol, _ = programs[1]

    def boom(*a, **k):
        raise np.linalg.LinAlgError("singular matrix")

    monkeypatch.setattr(L, "solve_lifted", boom)
    with pytest.raises(DesignError, match="LinAlgError"):
        _rebuild(q, A, b, spec, scale, lift).solve(tol=tol, solver="lifted")
    real = L._solve_lifted
    monkeypatch.setattr(L, "solve_lifted", lambda *a, **k: (lambda r: (r[0] + 10.0, *r[1:]))(
        real(*a[:6], tol=k["tol"], max_iter=80)))
    with pytest.raises(DesignError, match="re-check: primal residual"):
        _rebuild(q, A, b, spec, scale, lift).solve(tol=tol, solver="lifted")


def test_a_corrupted_clarabel_answer_is_refused(programs, monkeypatch):
    q, A, b, spec, scale, lift, tol, _ = programs[1]
    real = conic._clarabel_solve

    def bad_x(*a, **k):
        r = real(*a, **k)
        return (r[0] + 1e-3 * np.abs(r[0]).max(), *r[1:])

    monkeypatch.setattr(conic, "_clarabel_solve", bad_x)
    with pytest.raises(DesignError) as ei:
        _rebuild(q, A, b, spec, scale, None).solve(tol=tol, solver="clarabel")
    assert ei.value.status.startswith("Solved, ") and "residual" in ei.value.status

    def bad_z(*a, **k):
        r = real(*a, **k)
        z = r[6].copy()
        z[np.argmax(np.abs(z))] *= 1.01
        return (*r[:6], z)

    monkeypatch.setattr(conic, "_clarabel_solve", bad_z)
    with pytest.raises(DesignError, match="Solved, (dual residual|duality gap)"):
        _rebuild(q, A, b, spec, scale, None).solve(tol=tol, solver="clarabel")
    # an unchanged answer passes
    monkeypatch.setattr(conic, "_clarabel_solve", real)
    x, info = _rebuild(q, A, b, spec, scale, None).solve(tol=tol, solver="clarabel")
    assert info.solver == "clarabel" and None not in _values(info.residuals)


@pytest.mark.parametrize("exc", [TypeError, IndexError, AttributeError, KeyError])
def test_a_programming_error_in_the_ipm_propagates(programs, monkeypatch, exc):
    q, A, b, spec, scale, lift, tol, _ = programs[1]

    def bug(*a, **k):
        raise exc("a bug")

    monkeypatch.setattr(L, "solve_lifted", bug)
    called = []
    monkeypatch.setattr(conic, "_clarabel_solve", lambda *a, **k: called.append(1))
    with pytest.raises(exc, match="a bug"):
        _rebuild(q, A, b, spec, scale, lift).solve(tol=tol)
    assert not called


@pytest.mark.parametrize("failure", ["status", "LinAlgError", "FloatingPointError", "LiftedIPMFailure", "structure"])
def test_a_fallback_is_counted_and_logged(programs, monkeypatch, caplog, failure):
    q, A, b, spec, scale, lift, tol, obj_c = programs[1]

    def hand_back(*a, **k):
        if failure == "status":
            return None, "MaxIterations", 80, np.nan, 0.5, 0.01, None
        raise {"LinAlgError": np.linalg.LinAlgError("singular"), "FloatingPointError": FloatingPointError("x"),
               "LiftedIPMFailure": L.LiftedIPMFailure("InsufficientProgress", 12),
               "structure": L.StructureError("a cone couples two lines")}[failure]

    monkeypatch.setattr(L, "solve_lifted", hand_back)
    with caplog.at_level(logging.INFO, logger="hddlib.datadriven.conic"):
        x, info = _rebuild(q, A, b, spec, scale, lift).solve(tol=tol)
    assert info.solver == "clarabel" and info.fallbacks == 1
    assert info.objective == pytest.approx(obj_c, rel=1e-6, abs=1e-9)
    recs = [r for r in caplog.records if r.name == "hddlib.datadriven.conic" and r.levelno == logging.INFO]
    assert len(recs) == 1 and "fell back to Clarabel" in recs[0].getMessage()
    if failure == "LiftedIPMFailure":
        assert "InsufficientProgress" in info.note


def test_fallbacks_are_summed_into_the_design(problem, monkeypatch):
    res = run_mixed(problem)
    assert res.fallbacks == 0 and all(r.info.solver == "lifted-ipm" for r in res.records)
    monkeypatch.setattr(L, "solve_lifted", lambda *a, **k: (None, "MaxIterations", 80, np.nan, 0.0, 0.0))
    res2 = run_mixed(problem)
    assert res2.fallbacks == sum(r.solves for r in res2.records) >= len(res2.records)
    assert all(r.info.fallbacks == r.solves for r in res2.records)


def test_clarabel_solved_with_violated_rows_is_refused(siso_toy):
    # issue 25: with the objective scaled up, Clarabel reports Solved for points that violate rows
    # by ~1e-4 relative (measured on the stage-3 programs of this 4-iteration design); such an
    # answer raises DesignError naming the status and the residual
    prob, _ = siso_toy.problem(siso_toy.grid(), siso_toy.weights(), eta=0.5, n_iter=4)
    seen = 0
    for q, A, b, spec, scale, lift, tol, _ in siso_toy.programs(prob):
        q3 = q * 1e3
        x, st, *_, z = conic._clarabel_solve(q3, A, b, spec, tol, 200, return_dual=True)
        why = check_answer(A, b, spec, q3, x, z, tol)[0]
        if st != "Solved" or why is None:
            continue
        seen += 1
        with pytest.raises(DesignError, match="Solved, primal residual"):
            _rebuild(q3, A, b, spec, scale, None).solve(tol=tol, solver="clarabel")
        # the lifted IPM solves the same program to the tolerance
        x, info = _rebuild(q3, A, b, spec, scale, lift).solve(tol=tol, solver="lifted")
        assert max(_values(info.residuals)) <= conic.LIFTED_RECHECK * tol
    assert seen >= 1
