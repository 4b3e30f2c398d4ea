"""hddlib.lti.PointResponse: one model at many arbitrary points, per point (the yield engine's
evaluator), against hddlib.lti.freqresp and a direct LU solve."""

import control
import numpy as np
import pytest

from hddlib import lti

TS = 1.0 / 50_400


def _three_modes(zeta: float = 1e-4) -> control.StateSpace:
    """A sampled double integrator plus three lightly damped modes (two outputs: the drive-like
    loop of the yield engine has two, e -> [u_v, u_m])."""
    s = control.tf("s")
    G = 1e8 / s**2
    for f0, k in ((3000.0, 0.3), (9000.0, -0.2), (17_000.0, 0.1)):
        w = 2 * np.pi * f0
        G = G + k * 1e8 / (s**2 + 2 * zeta * w * s + w**2)
    Gd = control.ss(control.c2d(control.ss(G), TS, "zoh"))
    return control.ss(Gd.A, Gd.B, np.vstack([Gd.C, 0.5 * Gd.C + 1e-3]), np.vstack([Gd.D, Gd.D]), TS)


def _lu(sys, z):
    A, B, C, D = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    x = np.linalg.solve(z[:, None, None] * np.eye(n)[None] - A[None], np.broadcast_to(B.astype(complex), (z.size, n, 1)))
    return (C @ x[..., 0].T) + D[:, :1], np.linalg.cond(z[:, None, None] * np.eye(n)[None] - A[None])


def test_agrees_with_freqresp_and_lu_within_the_conditioning():
    P = _three_modes()
    rng = np.random.default_rng(11)
    f = np.sort(rng.uniform(1.0, 0.5 / TS, 400))
    f = np.concatenate([f, [3000.0, 9000.0, 17_000.0]])  # on the resonances
    z = np.exp(2j * np.pi * f * TS)
    ref = lti.freqresp(P, f)[:, 0, :]
    lu, cond = _lu(P, z)
    ev = lti.PointResponse(P)
    H = ev(z)
    n = P.nstates
    eps = np.finfo(float).eps
    # backward stable solves: relative forward error <~ n eps cond(z I - A) per point (and the
    # references carry the same order of error); a factor 10 for the output sum
    tol = 10 * n * eps * cond
    for other in (ref, lu):
        err = np.max(np.abs(H - other), axis=0) / np.max(np.abs(other), axis=0)
        assert np.all(err <= tol), float(np.max(err / tol))
    # without refinement: to locate roots only, its error is larger but still of the same form
    H0 = ev(z, refine=0)
    err0 = np.max(np.abs(H0 - ref), axis=0) / np.max(np.abs(ref), axis=0)
    assert np.all(err0 <= 100 * tol)


def test_each_point_is_independent_of_the_batch():
    ev = lti.PointResponse(_three_modes())
    rng = np.random.default_rng(5)
    z = np.exp(1j * rng.uniform(-np.pi, np.pi, 257)) * rng.uniform(0.9, 1.1, 257)
    for refine in (0, 1, 2):
        full = ev(z, refine=refine)
        for idx in (np.arange(3), rng.permutation(257)[:40], np.array([256])):
            assert np.array_equal(ev(z[idx], refine=refine), full[:, idx])
    # the shape of the points is kept: (outputs, *z.shape)
    assert ev(z[:12].reshape(3, 4)).shape == (2, 3, 4)


def test_off_the_circle_and_conjugate_points():
    P = _three_modes(zeta=0.05)
    ev = lti.PointResponse(P)
    z = np.array([0.3 + 0.2j, -0.7j, 1.5 + 0j, np.exp(-2j * np.pi * 2000 * TS)])
    lu, cond = _lu(P, z)
    tol = 10 * P.nstates * np.finfo(float).eps * cond
    assert np.all(np.max(np.abs(ev(z) - lu), axis=0) / np.max(np.abs(lu), axis=0) <= tol)
    # a real model: H(conj z) = conj H(z)
    np.testing.assert_allclose(ev(np.conj(z)), np.conj(ev(z)), rtol=float(np.max(tol)))


def test_static_gain_and_tuple_input():
    ev = lti.PointResponse((np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((2, 0)), [[2.0], [-1.0]]), Ts=TS)
    assert np.array_equal(ev(np.array([1.0, 1j])), np.array([[2.0, 2.0], [-1.0, -1.0]], complex))
    ev1 = lti.PointResponse(([[0.5]], [[1.0]], [[1.0]], [[0.0]]), Ts=1e-3)
    assert complex(ev1(np.array([1.0 + 0j]))[0, 0]) == 2.0


def test_bad_input_names_the_fix():
    with pytest.raises(ValueError, match="state-space"):
        lti.PointResponse(control.tf([1.0], [1.0, -0.5], TS))
    with pytest.raises(ValueError, match="discrete"):
        lti.PointResponse(control.ss(-1.0, 1.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="one input"):
        lti.PointResponse(control.ss(np.eye(2) * 0.5, np.eye(2), np.eye(2), np.zeros((2, 2)), TS))
    with pytest.raises(TypeError, match="Ts"):
        lti.PointResponse(([[0.5]], [[1.0]], [[1.0]], [[0.0]]))
    ev = lti.PointResponse(control.ss(0.5, 1.0, 1.0, 0.0, TS))
    with pytest.raises(ValueError, match="refine"):
        ev(np.array([1.0 + 0j]), refine=3)
