"""The lifted interior-point method (hddlib.datadriven.lifted_ipm) against Clarabel, its hand-back
paths and the re-check of its answers on the assembled program."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hddlib.datadriven import _cone_kernels as ck
from hddlib.datadriven import lifted_ipm as L
from hddlib.datadriven import run_mixed
from hddlib.datadriven.conic import ConicProgram, feasibility_violation
from hddlib.datadriven.lifted_ipm import Lifting, StructureError, solve_lifted


@pytest.fixture(scope="module")
def programs(siso_toy):
    prob, _ = siso_toy.problem(siso_toy.grid(), siso_toy.weights(), eta=0.5, n_iter=4)
    return siso_toy.programs(prob)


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


def test_design_uses_the_lifted_method_and_matches_clarabel(siso_toy):
    prob, _ = siso_toy.problem(siso_toy.grid(), siso_toy.weights(), eta=0.5, n_iter=4)
    ours = run_mixed(prob)
    ref = run_mixed(dataclasses.replace(prob, solver="clarabel"))
    assert {r.info.solver for r in ours.records} == {"lifted-ipm"}
    assert {r.info.solver for r in ref.records} == {"clarabel"}
    for a, b in zip(ours.records, ref.records):
        assert a.h2["e"] == pytest.approx(b.h2["e"], rel=2e-3)
        assert max(a.hinf_worst.values()) <= 1 + 1e-6


def test_bad_solver_name_is_refused(siso_toy):
    prob, _ = siso_toy.problem(siso_toy.grid(), siso_toy.weights(), n_iter=1)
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


def _padded_cones(rng, D=6, n=40, interior=True):
    """Cones of dimensions 2..D stored padded to D (zeros past each cone's dimension)."""
    dim = rng.integers(2, D + 1, n)
    v = rng.standard_normal((D, n))
    v[np.arange(D)[:, None] >= dim[None, :]] = 0.0
    if interior:
        v[0] = np.linalg.norm(v[1:], axis=0) + rng.random(n) + 0.1
    return dim, v


def _w_dense(beta, w, c, n):
    """The scaling matrix of cone c as a dense n x n matrix (CVXOPT's representation)."""
    w0, w1 = w[0, c], w[1:n, c]
    W = np.empty((n, n))
    W[0, 0], W[0, 1:], W[1:, 0] = w0, w1, w1
    W[1:, 1:] = np.eye(n - 1) + np.outer(w1, w1) / (1 + w0)
    return beta[c] * W


def test_nesterov_todd_scaling_identities_on_padded_cones():
    rng = np.random.default_rng(0)
    dim, s = _padded_cones(rng)
    _, z = _padded_cones(rng)
    dim_z = dim.copy()
    z[np.arange(6)[:, None] >= dim_z[None, :]] = 0.0
    z[0] = np.linalg.norm(z[1:], axis=0) + 0.5
    beta, w, lam, inside = ck.nt_scaling(s, z, dim)
    assert inside
    v = rng.standard_normal(s.shape)
    v[np.arange(6)[:, None] >= dim[None, :]] = 0.0
    for c in range(dim.size):  # against dense matrices, cone by cone
        n = dim[c]
        W = _w_dense(beta, w, c, n)
        J = np.diag([1.0] + [-1.0] * (n - 1))
        assert w[:n, c] @ J @ w[:n, c] == pytest.approx(1.0)
        np.testing.assert_allclose(W @ z[:n, c], lam[:n, c], atol=1e-12)
        np.testing.assert_allclose(np.linalg.solve(W, s[:n, c]), lam[:n, c], atol=1e-12)
        for inv, M in ((False, W), (True, np.linalg.inv(W))):
            np.testing.assert_allclose(ck.apply_w(beta, w, v, dim, inv)[:n, c], M @ v[:n, c], atol=1e-11)
            np.testing.assert_allclose(ck.apply_w2(beta, w, v, dim, inv)[:n, c], M @ M @ v[:n, c], atol=1e-10)
    for out in (w, lam, ck.apply_w(beta, w, v, dim, True), ck.apply_w2(beta, w, v, dim, False),
                ck.jordan_prod(lam, v, dim), ck.jordan_div(lam, v, dim)):
        assert not np.any(out[np.arange(6)[:, None] >= dim[None, :]])   # padding stays zero
    x = ck.jordan_div(lam, v, dim)
    np.testing.assert_allclose(ck.jordan_prod(lam, x, dim), v, atol=1e-12)
    a = ck.max_step(s, v, dim)
    edge = s + a * v
    assert np.min(edge[0] - np.linalg.norm(edge[1:], axis=0)) == pytest.approx(0.0, abs=1e-9)
    assert ck.interior(s + 0.999 * a * v, dim) and not ck.interior(s + 1.001 * a * v, dim)
    assert ck.lambda_min(s, dim) == pytest.approx(np.min(s[0] - np.linalg.norm(s[1:], axis=0)))
    s_out = s.copy()
    s_out[0, 3] = -1.0
    assert not ck.nt_scaling(s_out, z, dim)[3]


def test_cone_row_kernels_against_dense_rows():
    rng = np.random.default_rng(1)
    D, n_c, ny, F, nt = 5, 30, 4, 6, 7
    dim, _ = _padded_cones(rng, D, n_c)
    f = rng.integers(0, F, n_c)
    tidx = np.full(n_c, -1)
    tidx[rng.choice(n_c, nt, replace=False)] = np.arange(nt)
    GE = rng.standard_normal((n_c, D, ny + 1))
    GE[np.arange(D)[None, :] >= dim[:, None]] = 0.0
    GE[tidx < 0, :, ny] = 0.0
    y, t = rng.standard_normal((F, ny)), rng.standard_normal(nt)
    _, s = _padded_cones(rng, D, n_c)
    _, z = _padded_cones(rng, D, n_c)
    for arr in (s, z):
        arr[np.arange(D)[:, None] >= dim[None, :]] = 0.0
        arr[0] = np.linalg.norm(arr[1:], axis=0) + 0.3
    beta, w, _, _ = ck.nt_scaling(s, z, dim)
    has_t = tidx >= 0
    skip = rng.random(n_c) < 0.2
    out = ck.cone_rows_apply(GE, dim, f, y, tidx, t)
    zs = rng.standard_normal((D, n_c))
    zs[np.arange(D)[:, None] >= dim[None, :]] = 0.0
    gy, gt = ck.cone_rows_transpose(GE, dim, f, zs, tidx, F, nt)
    S, qtt, qyt = ck.line_gram(beta, w, GE, dim, has_t, f, skip, F)
    wc = ck.cone_weights(beta, w, GE, dim, has_t)
    S_ref, gy_ref, gt_ref = np.zeros((F, ny, ny)), np.zeros((F, ny)), np.zeros(nt)
    for c in range(n_c):
        n = dim[c]
        Gc, ec = GE[c, :n, :ny], GE[c, :n, ny]
        tv = t[tidx[c]] if has_t[c] else 0.0
        np.testing.assert_allclose(out[:n, c], Gc @ y[f[c]] + ec * tv, atol=1e-12)
        gy_ref[f[c]] += Gc.T @ zs[:n, c]
        if has_t[c]:
            gt_ref[tidx[c]] += ec @ zs[:n, c]
        Wi = np.linalg.inv(_w_dense(beta, w, c, n))
        M, me = Wi @ Gc, Wi @ ec
        if has_t[c]:
            assert qtt[c] == pytest.approx(me @ me) and wc[c] == 0
            np.testing.assert_allclose(qyt[:, c], M.T @ me, atol=1e-10)
            M = M - np.outer(me, M.T @ me) / (me @ me)       # projected orthogonally to the t column
        else:
            assert wc[c] == pytest.approx(np.sum(M * M))
        if not skip[c]:
            S_ref[f[c]] += M.T @ M
    np.testing.assert_allclose(gy, gy_ref, atol=1e-12)
    np.testing.assert_allclose(gt, gt_ref, atol=1e-12)
    np.testing.assert_allclose(S, S_ref, atol=1e-9)
    qx = rng.standard_normal(nt)
    cones_t = np.flatnonzero(has_t)[np.argsort(tidx[has_t])]
    ref = np.zeros((F, ny))
    np.add.at(ref, f[cones_t], (qyt[:, cones_t] * qx).T)
    np.testing.assert_allclose(ck.private_to_lines(np.ascontiguousarray(qyt[:, cones_t]), qx, f[cones_t], F),
                               ref, atol=1e-12)


def test_designs_run_with_one_blas_thread_and_restore_it():
    from threadpoolctl import threadpool_info, threadpool_limits

    from hddlib.datadriven._blas import one_blas_thread

    def blas_threads():  # per loaded BLAS library (some builds are single-threaded whatever is asked)
        return {d["filepath"]: d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"}

    @one_blas_thread
    def inner():
        return set(blas_threads().values())

    @one_blas_thread
    def outer():
        return set(blas_threads().values()), inner()

    with threadpool_limits(2, user_api="blas"):
        before = blas_threads()
        assert 2 in before.values()  # else the test would not see the limit
        assert outer() == ({1}, {1})
        assert blas_threads() == before
        with pytest.raises(ZeroDivisionError):  # the limit is lifted when the design raises
            one_blas_thread(lambda: 1 / 0)()
        assert blas_threads() == before
        assert outer() == ({1}, {1})
