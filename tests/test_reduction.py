"""Discrete-time balanced truncation against an independent computation.

The bilinear map z = (1 + s)/(1 - s) turns a stable discrete system into a stable continuous one
with the same Hankel singular values and the same H-infinity norm of every difference, so
python-control's continuous ``hsvd``/``balred`` (slycot) give an independent reference.
"""

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.linalg as sla

from hddlib.frequency import evaluate
from hddlib.hardware.chen_benchmark import chen_benchmark
from hddlib.reduction import balanced_truncation, hankel_singular_values, ssbal


def _random_stable_discrete(n, seed, Ts=1e-3):
    rng = np.random.default_rng(seed)
    # modal form: lightly to well damped pairs and real poles, radii in (0.3, 0.98)
    blocks = []
    k = 0
    while k < n:
        if n - k >= 2 and rng.random() < 0.7:
            r, th = rng.uniform(0.3, 0.98), rng.uniform(0.05, 3.0)
            blocks.append(r * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]]))
            k += 2
        else:
            blocks.append(np.array([[rng.uniform(-0.9, 0.98)]]))
            k += 1
    A = sla.block_diag(*blocks)
    M, _ = np.linalg.qr(rng.normal(size=(n, n)))
    A = M.T @ A @ M  # hide the modal structure (orthogonal similarity keeps it well conditioned)
    B = rng.normal(size=(n, 1))
    C = rng.normal(size=(1, n))
    D = rng.normal(size=(1, 1))
    return control.ss(A, B, C, D, Ts)


def _bilinear_to_continuous(sysd):
    """Continuous equivalent under z = (1 + s)/(1 - s) (s = (z - 1)/(z + 1)); preserves HSVs."""
    A, B, C, D = (np.asarray(m) for m in (sysd.A, sysd.B, sysd.C, sysd.D))
    n = A.shape[0]
    Ei = np.linalg.inv(A + np.eye(n))
    Ac = Ei @ (A - np.eye(n))
    Bc = np.sqrt(2) * Ei @ B
    Cc = np.sqrt(2) * C @ Ei
    Dc = D - C @ Ei @ B
    return control.ss(Ac, Bc, Cc, Dc)


def _hinf_dense(sys, n=4000):
    Ts = sys.dt
    f = np.linspace(0, 0.5 / Ts, n, endpoint=False)
    return np.max(np.abs(evaluate(sys, f)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hsv_match_continuous_bilinear_equivalent(seed):
    sysd = _random_stable_discrete(10, seed)
    ours = hankel_singular_values(sysd)
    # reference: the continuous Gramians of the bilinear equivalent (scipy's Lyapunov solver).
    # python-control's hankel_singular_values takes sqrt of eig(PQ) unclipped, so round-off makes
    # its smallest value NaN on some machines (seen for seed 1).
    sc = _bilinear_to_continuous(sysd)
    Ac, Bc, Cc = (np.asarray(m) for m in (sc.A, sc.B, sc.C))
    P = scipy.linalg.solve_continuous_lyapunov(Ac, -Bc @ Bc.T)
    Q = scipy.linalg.solve_continuous_lyapunov(Ac.T, -Cc.T @ Cc)
    ref = np.sqrt(np.clip(np.sort(np.linalg.eigvals(P @ Q).real)[::-1], 0.0, None))
    np.testing.assert_allclose(ours, ref, rtol=1e-5, atol=1e-8 * ref[0])


def test_hsv_match_hankel_matrix_of_markov_parameters():
    # fully independent: singular values of the (truncated) Hankel matrix of the impulse response
    sysd = _random_stable_discrete(8, 11)
    A, B, C = (np.asarray(m) for m in (sysd.A, sysd.B, sysd.C))
    K = 400
    h = np.empty(2 * K)
    x = B[:, 0].copy()
    for k in range(2 * K):
        h[k] = (C @ x)[0]
        x = A @ x
    H = np.array([h[i:i + K] for i in range(K)])
    ref = np.linalg.svd(H, compute_uv=False)[:8]
    np.testing.assert_allclose(hankel_singular_values(sysd), ref, rtol=1e-6, atol=1e-9 * ref[0])


@pytest.mark.parametrize("seed,order", [(3, 3), (4, 5), (5, 2)])
def test_truncation_error_bounds_and_matches_continuous_route(seed, order):
    sysd = _random_stable_discrete(10, seed)
    red, hsv = balanced_truncation(sysd, order)
    assert red.dt == sysd.dt and red.nstates == order
    assert np.max(np.abs(red.poles())) < 1
    err = _hinf_dense(control.parallel(sysd, -red))
    tail = hsv[order:]
    assert tail[0] * (1 - 1e-3) <= err <= 2 * tail.sum() * (1 + 1e-6)
    # the square-root transformation balances the full model (both Gramians = diag(hsv)); the
    # truncation keeps its leading block (in discrete time the truncated model itself is not
    # exactly balanced, unlike in continuous time)
    full, _ = balanced_truncation(sysd, sysd.nstates)
    A, B, C = (np.asarray(m) for m in (full.A, full.B, full.C))
    P = sla.solve_discrete_lyapunov(A, B @ B.T)
    Q = sla.solve_discrete_lyapunov(A.T, C.T @ C)
    np.testing.assert_allclose(P, np.diag(hsv), atol=1e-7 * hsv[0])
    np.testing.assert_allclose(Q, np.diag(hsv), atol=1e-7 * hsv[0])
    np.testing.assert_allclose(np.asarray(full.A)[:order, :order], np.asarray(red.A), atol=1e-8)
    # the continuous route (python-control balred on the bilinear equivalent) obeys the same bound;
    # our discrete error and the continuous one are of the same size (both within [sigma_r+1, 2 tail])
    sysc = _bilinear_to_continuous(sysd)
    redc = control.balred(sysc, order, method="truncate")
    w = np.tan(np.linspace(0, np.pi / 2, 4000, endpoint=False))  # s = j tan(theta/2) covers the circle
    errc = np.max(np.abs(control.parallel(sysc, -redc)(1j * w)))
    assert tail[0] * (1 - 1e-3) <= errc <= 2 * tail.sum() * (1 + 1e-6)


def test_full_order_reproduces_system():
    sysd = _random_stable_discrete(6, 7)
    red, _ = balanced_truncation(sysd, 6)
    f = np.linspace(1, 499, 50)
    np.testing.assert_allclose(evaluate(red, f), evaluate(sysd, f), rtol=1e-7)


def test_matchdc_keeps_dc_gain_and_bound():
    sysd = _random_stable_discrete(10, 12)
    red, hsv = balanced_truncation(sysd, 4, method="matchdc")
    dc = lambda s: float(np.real(control.evalfr(s, 1.0)))  # noqa: E731
    assert dc(red) == pytest.approx(dc(sysd), rel=1e-8)
    assert _hinf_dense(control.parallel(sysd, -red)) <= 2 * hsv[4:].sum() * (1 + 1e-6)


def test_ssbal_same_response():
    b = chen_benchmark("printed")
    f = np.array([10.0, 1000.0, 6000.0])
    np.testing.assert_allclose(evaluate(ssbal(b.Pv), f), evaluate(b.Pv, f), rtol=1e-9)


def test_chen_loop_hsv_badly_scaled_model():
    # L contains the printed VCM gain 2.04e21 (times 2.8e-9): without rescaling the observability
    # Gramian comes out indefinite and the HSVs wrong; the error bound must hold on a dense grid
    b = chen_benchmark("matched")
    red, hsv = balanced_truncation(b.L, 4)
    assert red.dt == b.Ts and red.nstates == 4
    assert np.all(np.diff(hsv) <= 1e-12 * hsv[0])
    assert abs(float(red.D[0, 0])) < 1e-12  # L is strictly proper, so is Lhat
    assert hsv[0] == pytest.approx(133.0, rel=0.01)
    err = _hinf_dense(control.parallel(b.L, -red), n=20000)
    assert hsv[4] <= err <= 2 * hsv[4:].sum()


def test_bad_inputs():
    sysd = _random_stable_discrete(4, 8)
    with pytest.raises(ValueError, match="order"):
        balanced_truncation(sysd, 0)
    with pytest.raises(ValueError, match="order"):
        balanced_truncation(sysd, 5)
    with pytest.raises(ValueError, match="stable"):
        hankel_singular_values(control.ss([[1.2]], [[1]], [[1]], [[0]], 1e-3))
    with pytest.raises(ValueError, match="stable"):
        balanced_truncation(control.ss([[0.5]], [[1]], [[1]], [[0]]), 1)  # continuous, unstable
    with pytest.raises(TypeError):
        hankel_singular_values(np.eye(2))
