"""The lifted interior-point method (hddlib.datadriven.lifted_ipm) against Clarabel, its hand-back
paths and the re-check of its answers on the assembled program."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_datadriven_core import _grid, _siso_problem

from hddlib.datadriven import HinfSpec, run_mixed
from hddlib.datadriven import lifted_ipm as L
from hddlib.datadriven.conic import ConicProgram, feasibility_violation
from hddlib.datadriven.lifted_ipm import Lifting, StructureError, solve_lifted


def _weights():
    return [HinfSpec("l", "S", lambda x: np.full(np.shape(x), 10 ** (-8 / 20)), "S"),
            HinfSpec("l", "U_r_u0", lambda x: np.full(np.shape(x), 10 ** (-20 / 20)), "U")]


def _programs(prob):
    """Every program of a design, assembled, with the Clarabel answer."""
    out = []
    orig = ConicProgram.solve

    def keep(self, col_scale=None, tol=1e-7, max_iter=200, fallback="scs", _solve_fn=None, solver="auto"):
        x, info = orig(self, col_scale=col_scale, tol=tol, max_iter=max_iter, solver="clarabel")
        out.append((*self.assemble(col_scale), self.lifting, tol, info.objective))
        return x, info

    ConicProgram.solve = keep
    try:
        run_mixed(prob)
    finally:
        ConicProgram.solve = orig
    return out


@pytest.fixture(scope="module")
def programs():
    prob, _ = _siso_problem(_grid(), _weights(), eta=0.5, n_iter=4)
    return _programs(prob)


def test_every_program_solved_feasible_and_as_good_as_clarabel(programs):
    # stage 1 (margin), stage 2 (H2 objective), stage 3 (objective + soft H2 bound)
    assert len(programs) >= 4
    for q, A, b, spec, scale, lift, tol, obj_c in programs:
        x, status, it, obj, sec, setup = solve_lifted(q, A, b, spec, lift, scale, tol=tol)
        assert status == "Solved" and 5 <= it <= 60
        assert feasibility_violation(A, b, spec, x) < 1e-9  # strictly inside every cone
        assert obj == pytest.approx(float(q @ x))
        # Both stop at residuals relative to the size of their iterates (Clarabel's rule): on the
        # stage-3 programs, whose penalised slack is ~1e4, the two optima differ by 1e-5 relative
        assert obj <= obj_c + 1e-4 * max(1.0, abs(obj_c))
        assert obj == pytest.approx(obj_c, rel=1e-4, abs=1e-6)


def test_design_uses_the_lifted_method_and_matches_clarabel():
    prob, _ = _siso_problem(_grid(), _weights(), eta=0.5, n_iter=4)
    ours = run_mixed(prob)
    ref = run_mixed(dataclasses.replace(prob, solver="clarabel"))
    assert {r.info.solver for r in ours.records} == {"lifted-ipm"}
    assert {r.info.solver for r in ref.records} == {"clarabel"}
    for a, b in zip(ours.records, ref.records):
        assert a.h2["e"] == pytest.approx(b.h2["e"], rel=2e-3)
        assert max(a.hinf_worst.values()) <= 1 + 1e-6


def test_bad_solver_name_is_refused():
    prob, _ = _siso_problem(_grid(), _weights(), n_iter=1)
    with pytest.raises(ValueError, match="solver must be 'auto' or 'clarabel'"):
        dataclasses.replace(prob, solver="mosek")
    with pytest.raises(ValueError, match="solver must be"):
        ConicProgram().solve(solver="ecos")


def test_handed_back_and_rejected_answers_go_to_clarabel(programs, monkeypatch):
    q, A, b, spec, scale, lift, tol, obj_c = programs[1]

    def rebuild():
        prog = ConicProgram()
        prog.n = A.shape[1]
        prog.lifting = lift
        prog.assemble = lambda col_scale=None: (q, A, b, spec, scale)
        return prog

    # 1. the method stops without converging: Clarabel answers and the note says why
    monkeypatch.setattr(L, "solve_lifted", lambda *a, **k: (None, "MaxIterations", 80, np.nan, 0.5, 0.01))
    x, info = rebuild().solve(tol=tol)
    assert info.solver == "clarabel" and "MaxIterations" in info.note
    assert info.objective == pytest.approx(obj_c, rel=1e-6)

    # 2. it claims success for a point outside a cone: the re-check rejects it
    real = solve_lifted
    monkeypatch.setattr(L, "solve_lifted", lambda *a, **k: (lambda r: (r[0] + 10.0, *r[1:]))(real(*a, **k)))
    x, info = rebuild().solve(tol=tol)
    assert info.solver == "clarabel" and "re-check" in info.note


def test_structure_errors_name_the_problem(programs):
    q, A, b, spec, scale, lift, tol, _ = programs[0]
    # a cone row that reads a coefficient directly
    A2 = A.tolil()
    first_soc = sum(s[1] for s in spec if s[0] in ("z", "l"))
    A2[first_soc, int(lift.rcols[0])] = 1.0
    with pytest.raises(StructureError, match="coefficients directly"):
        solve_lifted(q, A2.tocsc(), b, spec, lift, scale, tol=tol)
    # a program without the lifting is solved by Clarabel, with a note
    prog = ConicProgram()
    x0 = prog.add_vars(2)
    prog.add_soc(np.array([[[x0, x0], [x0, x0], [x0 + 1, x0 + 1]]]),
                 np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]]), np.array([[1.0, -1.0, -1.0]]))
    prog.add_objective([0, 1], [1.0, 1.0])
    prog.lifting = Lifting(zcols=np.array([[0]]), rcols=np.array([1]), B=np.ones((1, 1, 1)),
                           zero_rows=np.zeros(0, int))
    x, info = prog.solve()
    assert info.solver == "clarabel" and "not applicable" in info.note
    np.testing.assert_allclose(x, 1 - np.sqrt(0.5), atol=1e-6)


def test_feasibility_violation_measures_each_cone_kind():
    import scipy.sparse as sp

    A = sp.csc_matrix(np.eye(4))
    spec = [("z", 1), ("l", 1), ("q", 2, 1)]
    b = np.zeros(4)
    assert feasibility_violation(A, b, spec, np.array([0.0, -1.0, -1.0, 0.5])) == 0.0  # s = (0, 1, 1, -.5)
    assert feasibility_violation(A, b, spec, np.array([0.1, -1.0, -1.0, 0.0])) == pytest.approx(0.1 / 1.1)
    assert feasibility_violation(A, b, spec, np.array([0.0, 0.2, -1.0, 0.0])) == pytest.approx(0.2 / 1.2)
    assert feasibility_violation(A, b, spec, np.array([0.0, 0.0, -1.0, -3.0])) == pytest.approx(2 / 4)  # ||3|| - 1
    assert feasibility_violation(A, b, spec, np.array([np.nan, 0, 0, 0])) == np.inf


def test_nesterov_todd_scaling_identities():
    rng = np.random.default_rng(0)
    D, n = 5, 40

    def interior():
        v = rng.standard_normal((D, n))
        v[0] = np.linalg.norm(v[1:], axis=0) + rng.random(n) + 0.1
        return v

    s, z = interior(), interior()
    beta, w, lam = L._soc_nt(s, z)
    np.testing.assert_allclose(L._soc_apply(beta, w, z), lam, atol=1e-12)           # W z = lam
    np.testing.assert_allclose(L._soc_apply(beta, w, s, inverse=True), lam, atol=1e-12)  # W^-1 s = lam
    v = rng.standard_normal((D, n))
    for inv in (False, True):
        twice = L._soc_apply(beta, w, L._soc_apply(beta, w, v, inverse=inv), inverse=inv)
        np.testing.assert_allclose(L._soc_apply2(beta, w, v, inverse=inv), twice, rtol=1e-12, atol=1e-12)
    x = L._soc_div(lam, v)
    np.testing.assert_allclose(L._soc_prod(lam, x), v, atol=1e-12)
    a = L._soc_max_step(s, v)
    edge = s + a * v
    assert np.min(edge[0] - np.linalg.norm(edge[1:], axis=0)) == pytest.approx(0.0, abs=1e-9)
