"""hddlib.lti: exact frequency response, peak gain, margins and stability certificates.

Every reference here is computed independently of ``hddlib.lti``: batched dense solves
(``numpy.linalg.solve``) or closed-form 2x2 inverses for state space, Horner in extended
precision for polynomials, dense grids refined by a golden-section search written in this file,
and python-control 0.10.2 ``stability_margins`` (method ``'poly'``) for low-order loops. The
tolerances are computed from the problem (the ``tol`` argument, ``eps`` times a condition number
evaluated here), not read off one machine's last digits.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

from hddlib import lti

EPS = np.finfo(float).eps
TS = 1 / 50400  # 50.4 kHz, the IEEJ benchmark's sampling rate


# ---------------------------------------------------------------------------------------------
# independent references
# ---------------------------------------------------------------------------------------------
def dense_ss(A, B, C, D, pts):
    """``C (p I - A)^-1 B + D`` by one dense LU per point, shape (F, p, m)."""
    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, C, D))
    n = A.shape[0]
    M = pts[:, None, None] * np.eye(n)[None] - A[None]
    X = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (pts.size, *B.shape)))
    return C @ X + D


def ss_error_bound(A, B, C, D, pts, c=10.0):
    """First-order bound of the error of a backward-stable evaluation of ``C (pI - A)^-1 B + D``:
    ``c n eps ||C|| ||(pI-A)^-1|| ||pI - A|| ||x|| + eps |D|`` (absolute, per point); doubled by
    the callers because the reference has an error of the same kind."""
    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, C, D))
    n = A.shape[0]
    out = np.empty(pts.size)
    for k, p in enumerate(pts):
        M = p * np.eye(n) - A
        sv = np.linalg.svd(M, compute_uv=False)
        x = np.linalg.solve(M, B)
        out[k] = c * n * EPS * np.linalg.norm(C, 2) * (sv[0] / sv[-1]) * np.linalg.norm(x) \
            + EPS * np.abs(D).max()
    return out


def horner_ld(c, w):
    """``sum c_k w^k`` (ascending) in extended precision (x87 long double on this platform)."""
    w = np.asarray(w, dtype=np.clongdouble)
    acc = np.zeros(w.shape, dtype=np.clongdouble)
    for ck in np.asarray(c, dtype=np.longdouble)[::-1]:
        acc = acc * w + ck
    return acc


def golden_max(fun, a, b, rtol=1e-10):
    """Golden-section maximum of a scalar function on ``[a, b]`` until the bracket is below
    ``rtol`` relative (the brute-force refinement of the tests; its own code)."""
    g = (math.sqrt(5) - 1) / 2
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = fun(c), fun(d)
    while b - a > rtol * max(abs(a), abs(b), 1e-300):
        if fc >= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = fun(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = fun(d)
    return (c, fc) if fc >= fd else (d, fd)


def brute_peak(vfun, x, top=3, rtol=1e-10):
    """Dense grid ``x`` (increasing) + golden section around its ``top`` best local maxima."""
    v = vfun(x)
    interior = np.flatnonzero((v[1:-1] >= v[:-2]) & (v[1:-1] >= v[2:])) + 1
    cand = np.concatenate([interior, [0, x.size - 1]])
    cand = cand[np.argsort(-v[cand])][:top]
    best = (v[cand[0]], x[cand[0]])
    for i in cand:
        a, b = x[max(i - 1, 0)], x[min(i + 1, x.size - 1)]
        xm, vm = golden_max(lambda t: float(vfun(np.array([t]))[0]), a, b, rtol)
        best = max(best, (vm, xm))
    return best[1], best[0]


def smax_dense(A, B, C, D, theta):
    H = dense_ss(A, B, C, D, np.exp(1j * theta))
    return np.linalg.svd(H, compute_uv=False)[:, 0] if H.shape[1:] != (1, 1) else np.abs(H[:, 0, 0])


def modal_ct(modes, D=0.0):
    """Continuous modal sum ``sum k w^2 / (s^2 + 2 zeta w s + w^2)``: (A, B, C, D)."""
    n = 2 * len(modes)
    A, B, C = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
    for i, (f, k, z) in enumerate(modes):
        w = 2 * np.pi * f
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[0.0, 1.0], [-w * w, -2 * z * w]]
        B[2 * i + 1, 0] = k * w * w
        C[0, 2 * i] = 1.0
    return A, B, C, np.array([[D]])


def three_mode(zeta=1e-4):
    """The case of the notes: three modes (5, 12.5, 19.5 kHz, damping 1e-4), ZOH at 50.4 kHz."""
    A, B, C, D = modal_ct([(5e3, 1.0, zeta), (12.5e3, 1.0, zeta), (19.5e3, 1.0, zeta)])
    return control.c2d(control.ss(A, B, C, D), TS, "zoh")


def mats(G):
    return tuple(np.asarray(m, dtype=float) for m in (G.A, G.B, G.C, G.D))


def peak_halfwidth(A):
    """Distance of the closest pole to the unit circle: the half-width of the sharpest peak."""
    return float(np.min(1 - np.abs(np.linalg.eigvals(A))))


# ---------------------------------------------------------------------------------------------
# freqresp
# ---------------------------------------------------------------------------------------------
def test_freqresp_zinv_pair_matches_extended_precision_horner():
    num, den = [0.2, -0.1, 0.05], [1.0, -1.2, 0.5, -0.1]
    f = np.linspace(0.0, 0.5 / TS, 257)
    w = np.exp(-2j * np.pi * f * TS)
    ref = horner_ld(num, w) / horner_ld(den, w)
    H = lti.freqresp((num, den), f, Ts=TS)
    assert H.shape == f.shape
    # Horner's rounding: deg eps sum|c_k| / |poly| for each polynomial, relative
    bound = 8 * 4 * EPS * (np.sum(np.abs(num)) / np.abs(horner_ld(num, w)).astype(float)
                           + np.sum(np.abs(den)) / np.abs(horner_ld(den, w)).astype(float))
    assert np.all(np.abs(H - ref.astype(complex)) <= bound * np.abs(ref.astype(complex)))


def test_freqresp_low_order_matches_python_control():
    Gc = control.ss(control.tf([1e6, 3e3], [1, 60.0, 1e6]))
    Gd = control.c2d(Gc, 1e-4)
    f = np.linspace(0.0, 5000.0, 101)
    for G in (Gd, control.tf(Gd), Gc, control.tf(Gc)):
        pts = np.exp(2j * np.pi * f * G.dt) if G.dt else 2j * np.pi * f
        ref = np.asarray(G(pts, warn_infinite=False), dtype=complex).reshape(-1)  # python-control's own
        below = f < 0.5 / 1e-4  # frequency_response warns at Nyquist itself
        fr = control.frequency_response(G, 2 * np.pi * f[below]).complex.reshape(-1)
        np.testing.assert_array_equal(fr, ref[below])
        H = lti.freqresp(G, f)
        Gs = control.ss(G)
        tol = 2 * ss_error_bound(*mats(Gs), pts) + 64 * EPS * np.abs(ref)
        if isinstance(G, control.TransferFunction):  # polynomial evaluation on both sides
            num, den = G.num[0][0], G.den[0][0]
            tol = tol + 16 * EPS * np.abs(ref) * (np.polyval(np.abs(num), np.abs(pts)) / np.abs(np.polyval(num, pts))
                                                  + np.polyval(np.abs(den), np.abs(pts)) / np.abs(np.polyval(den, pts)))
        assert np.all(np.abs(H - ref) <= tol)
    # a tuple (A, B, C, D) with Ts, and Ts=0 for continuous time
    np.testing.assert_array_equal(lti.freqresp(mats(Gd), f, Ts=1e-4), lti.freqresp(Gd, f))
    np.testing.assert_array_equal(lti.freqresp(mats(Gc), f, Ts=0), lti.freqresp(Gc, f))


def test_freqresp_mimo_shape_matches_frequency_evaluate():
    from hddlib.frequency import evaluate

    rng = np.random.default_rng(3)
    A = np.diag([0.5, -0.3, 0.8, 0.1])
    B, C, D = rng.standard_normal((4, 3)), rng.standard_normal((2, 4)), rng.standard_normal((2, 3))
    G = control.ss(A, B, C, D, 1e-3)
    f = np.array([0.0, 100.0, 250.0, 499.0])
    H = lti.freqresp(G, f)
    assert H.shape == (2, 3, 4)  # (n_out, n_in, n_freq), frequency last, as evaluate()
    ref = np.moveaxis(dense_ss(A, B, C, D, np.exp(2j * np.pi * f * 1e-3)), 0, -1)
    tol = 2 * ss_error_bound(A, B, C, D, np.exp(2j * np.pi * f * 1e-3))
    assert np.all(np.abs(H - ref) <= tol)
    assert np.all(np.abs(H - evaluate(G, f)) <= tol)


def test_freqresp_high_order_modal_model():
    """A 12-mode drive-like model (24 states, damping down to 5e-4), discretised mode by mode and
    hidden behind a dense orthogonal similarity: against the sum of 2x2 closed forms."""
    modes = [(f, k, z) for f, k, z in zip(
        [900, 2500, 4100, 5300, 6100, 8050, 9600, 14800, 17400, 21000, 23500, 24900],
        [1.0, -0.3, 0.2, -0.05, 0.1, -0.04, 0.3, -0.2, 0.1, 0.5, -0.2, 0.05],
        [0.05, 0.01, 0.002, 5e-4, 0.003, 0.01, 0.008, 0.004, 0.01, 0.015, 0.002, 0.001])]
    blocks = [control.c2d(control.ss(*modal_ct([m])), TS, "zoh") for m in modes]
    n = 2 * len(blocks)
    A, B, C = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
    for i, b in enumerate(blocks):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2], B[2 * i:2 * i + 2], C[:, 2 * i:2 * i + 2] = b.A, b.B, b.C
    Q, _ = np.linalg.qr(np.random.default_rng(7).standard_normal((n, n)))
    Ad, Bd, Cd = Q.T @ A @ Q, Q.T @ B, C @ Q
    f = np.concatenate([np.linspace(0, 0.5 / TS, 3001), [m[0] for m in modes]])
    z = np.exp(2j * np.pi * f * TS)
    ref = np.zeros(f.size, dtype=complex)
    for b in blocks:  # (zI - A_i)^-1 B_i by the 2x2 inverse
        a = np.asarray(b.A)
        bb = np.asarray(b.B)[:, 0]
        c = np.asarray(b.C)[0]
        det = (z - a[0, 0]) * (z - a[1, 1]) - a[0, 1] * a[1, 0]
        x0 = ((z - a[1, 1]) * bb[0] + a[0, 1] * bb[1]) / det
        x1 = (a[1, 0] * bb[0] + (z - a[0, 0]) * bb[1]) / det
        ref += c[0] * x0 + c[1] * x1
    H = lti.freqresp((Ad, Bd, Cd, 0.0), f, Ts=TS)
    sub = np.arange(0, f.size, 25)
    bound = 2 * ss_error_bound(Ad, Bd, Cd, [[0.0]], z[sub])
    assert np.all(np.abs(H[sub] - ref[sub]) <= bound)
    # and everywhere to the largest of those bounds relative to |H| (the bound scales with |H|)
    assert np.max(np.abs(H - ref) / np.abs(ref)) <= np.max(bound / np.abs(ref[sub]))


def test_freqresp_transfer_function_high_order():
    """A 12th-order transfer function (six biquads multiplied out): polynomial evaluation against
    extended-precision Horner of the same coefficients."""
    num, den = np.array([1.0]), np.array([1.0])
    for k, (r, th) in enumerate([(0.999, 0.3), (0.995, 0.8), (0.9995, 1.3), (0.99, 1.9),
                                  (0.998, 2.4), (0.9, 2.9)]):
        den = np.polymul(den, [1.0, -2 * r * np.cos(th), r * r])
        num = np.polymul(num, [1.0, -2 * 0.97 * np.cos(th + 0.05 * (-1) ** k), 0.97 ** 2])
    G = control.tf(num, den, TS)
    f = np.linspace(0.0, 0.5 / TS, 4001)
    z = np.exp(2j * np.pi * f * TS)
    ref = (horner_ld(num[::-1], z) / horner_ld(den[::-1], z)).astype(complex)  # descending -> ascending
    H = lti.freqresp(G, f)
    rel = 8 * 13 * EPS * (np.polyval(np.abs(num), 1.0) / np.abs(np.polyval(num, z))
                          + np.polyval(np.abs(den), 1.0) / np.abs(np.polyval(den, z)))
    assert np.all(np.abs(H - ref) <= rel * np.abs(ref))


def test_freqresp_at_a_pole_raises():
    rot = control.ss([[0.0, -1.0], [1.0, 0.0]], [[1.0], [0.0]], [[0.0, 1.0]], 0.0, 1e-3)  # z = +-j
    with pytest.raises(ValueError, match=r"freq_hz\[1\] = 250 Hz is at a pole"):
        lti.freqresp(rot, [100.0, 250.0])
    with pytest.raises(ValueError, match="at a pole"):
        lti.freqresp(control.tf([1.0], [1.0, 0.0, 1.0], 1e-3), [250.0])
    with pytest.raises(ValueError, match=r"freq_hz\[0\] = 0 Hz is at a pole"):
        lti.freqresp(([1.0], [1.0, -1.0]), [0.0, 10.0], Ts=1e-3)  # integrator at DC
    with pytest.raises(ValueError, match="at a pole"):
        lti.freqresp(control.tf([1.0], [1.0, 0.0]), [0.0])        # continuous integrator
    with pytest.raises(ValueError, match="at a pole"):
        lti.freqresp(control.ss([[-1.0]], [[1.0]], [[1.0]], 0.0, 1e-3), [500.0])  # z = -1
    # next to (not at) a pole: finite
    H = lti.freqresp(rot, [250.0 * (1 + 1e-9)])
    assert np.all(np.isfinite(H)) and abs(H[0]) > 1e6


def test_freqresp_bad_input():
    G = control.c2d(control.ss(control.tf([1.0], [1.0, 1.0])), 1e-3)
    with pytest.raises(ValueError, match="Nyquist"):
        lti.freqresp(G, [100.0, 501.0])
    lti.freqresp(G, [500.0])  # Nyquist itself is allowed
    with pytest.raises(ValueError, match="negative"):
        lti.freqresp(G, [-1.0])
    with pytest.raises(ValueError, match="non-finite"):
        lti.freqresp(G, [np.nan])
    with pytest.raises(TypeError, match="freq_hz"):
        lti.freqresp(G, "100")
    with pytest.raises(ValueError, match="disagrees"):
        lti.freqresp(G, [1.0], Ts=2e-3)
    with pytest.raises(TypeError, match="needs Ts"):
        lti.freqresp(([1.0], [1.0, 0.5]), [1.0])
    with pytest.raises(TypeError, match="Ts=0"):
        lti.freqresp(mats(G), [1.0])
    with pytest.raises(ValueError, match="den\\[0\\] must be nonzero"):
        lti.freqresp(([1.0], [0.0, 1.0]), [1.0], Ts=1e-3)
    with pytest.raises(ValueError, match="improper"):
        lti.freqresp(control.tf([1.0, 0.0, 0.0], [1.0, 1.0]), [1.0])
    with pytest.raises(ValueError, match="inconsistent shapes"):
        lti.freqresp((np.eye(2), np.ones((3, 1)), np.ones((1, 2)), 0.0), [1.0], Ts=1e-3)
    with pytest.raises(ValueError, match="non-finite"):
        lti.freqresp(([1.0], [1.0, np.inf]), [1.0], Ts=1e-3)
    with pytest.raises(TypeError, match="StateSpace"):
        lti.freqresp("G", [1.0])
    with pytest.raises(ValueError, match="unspecified sampling time"):
        lti.freqresp(control.ss([[0.5]], [[1.0]], [[1.0]], 0.0, True), [1.0])


# ---------------------------------------------------------------------------------------------
# peak_gain
# ---------------------------------------------------------------------------------------------
def _check_peak(pk, x_ref, v_ref, A, dt, rtol_ref=1e-10):
    """Value within the level-set certificate (2 tol) of the brute force; frequency within what
    the brute force itself can resolve: its golden tolerance plus the width over which the
    values are equal to rounding (half-width w of the peak times sqrt(2 delta), delta = the
    evaluation error n eps cond, cond ~ 1/w)."""
    assert abs(pk.value - v_ref) <= 2 * pk.tol * v_ref
    assert abs(pk.value - v_ref) <= 1e-6 * v_ref
    x_pk = pk.freq_hz * 2 * np.pi * dt if dt else pk.freq_hz * 2 * np.pi
    w = peak_halfwidth(A) if dt else float(np.min(-np.linalg.eigvals(A).real))
    n = A.shape[0]
    delta = 100 * n * EPS / w
    assert abs(x_pk - x_ref) <= 2 * rtol_ref * abs(x_ref) + w * math.sqrt(2 * delta)


def test_peak_gain_three_mode_damping_1e4_matches_brute_force():
    G = three_mode()
    A, B, C, D = mats(G)
    pk = lti.peak_gain(G)
    th = np.linspace(0.0, np.pi, 200001)
    x_ref, v_ref = brute_peak(lambda t: smax_dense(A, B, C, D, t), th)
    _check_peak(pk, x_ref, v_ref, A, TS)
    assert lti.peak_gain(G) == pk  # deterministic: the same call, the identical result


def test_peak_gain_mode_between_grid_points():
    """A mode with damping 1e-5 half-way between two points of the 65-point grid: the grid sees
    about 1 % of the peak; the level set finds it even from a lower bound taken at DC only."""
    th0 = np.pi * (40.5 / 64) + 1e-3
    r = math.exp(-1e-5 * th0)
    den = [1.0, -2 * r * math.cos(th0), r * r]
    num = [1 - r, 0.0, 0.0]
    Ts = 1e-4
    coarse = lti.freqresp((num, den), np.linspace(0, 0.5 / Ts, 65), Ts=Ts)
    pk = lti.peak_gain((num, den), Ts=Ts)

    def mag(t):  # numpy's Horner in z^-1
        w = np.exp(-1j * t)
        return np.abs(np.polyval(num[::-1], w) / np.polyval(den[::-1], w))

    x_ref, v_ref = brute_peak(mag, np.linspace(th0 - 2e-3, th0 + 2e-3, 40001))
    assert np.max(np.abs(coarse)) < 0.02 * v_ref
    _check_peak(pk, x_ref, v_ref, np.diag(np.roots(den)), Ts)
    # from a lower bound at DC only (no pole angles, no grid): the iteration climbs by itself
    eng = lti._Engine(lti._parse((num, den), Ts))
    g, x, it = lti._peak_core(eng, 1e-8, init=np.array([0.0]))
    assert it >= 2 and abs(g - v_ref) <= 2e-8 * v_ref


def test_peak_gain_mimo_2x2():
    rng = np.random.default_rng(11)
    modes = [(3000.0, 1.0, 2e-4), (7000.0, 1.0, 5e-4), (15000.0, 1.0, 1e-3)]
    Ac, _, _, _ = modal_ct(modes)
    Bc = rng.standard_normal((6, 2)) * 1e4
    Cc = rng.standard_normal((2, 6))
    Dc = 0.01 * rng.standard_normal((2, 2))
    G = control.c2d(control.ss(Ac, Bc, Cc, Dc), TS, "zoh")
    A, B, C, D = mats(G)
    pk = lti.peak_gain(G)
    th = np.linspace(0.0, np.pi, 100001)
    x_ref, v_ref = brute_peak(lambda t: smax_dense(A, B, C, D, t), th)
    _check_peak(pk, x_ref, v_ref, A, TS)


def test_peak_gain_continuous():
    A, B, C, D = modal_ct([(1000.0, 1.0, 1e-3), (3000.0, 0.8, 5e-4)], D=0.1)
    G = control.ss(A, B, C, D)
    pk = lti.peak_gain(G)
    w = np.linspace(0.0, 2 * np.pi * 1e4, 400001)

    def smax_c(x):
        return np.abs(dense_ss(A, B, C, D, 1j * x)[:, 0, 0])

    x_ref, v_ref = brute_peak(smax_c, w)
    _check_peak(pk, x_ref, v_ref, A, 0.0)
    # supremum at infinite frequency: 10 (s + 1)/(s + 10) rises to 10
    hp = lti.peak_gain(control.tf([10.0, 10.0], [1.0, 10.0]))
    assert hp.freq_hz == np.inf and abs(hp.value - 10.0) <= 4 * EPS * 10


def test_peak_gain_at_dc_and_at_nyquist():
    Ts = 1e-3
    lo = lti.peak_gain(([1.0], [1.0, -0.9]), Ts=Ts)   # 1/(1 - 0.9 z^-1): 10 at DC
    hi = lti.peak_gain(([1.0], [1.0, 0.9]), Ts=Ts)    # 1/(1 + 0.9 z^-1): 10 at Nyquist
    for pk in (lo, hi):
        assert abs(pk.value - 10.0) <= 2 * pk.tol * 10
    assert lo.freq_hz == 0.0 and hi.freq_hz == 0.5 / Ts
    # a static gain (no states), MIMO
    D = np.array([[1.0, 2.0, 0.0], [0.0, 1.0, 3.0]])
    st_ = lti.peak_gain((np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((2, 0)), D), Ts=Ts)
    assert st_.value == pytest.approx(np.linalg.svd(D, compute_uv=False)[0], rel=16 * EPS)


def test_peak_gain_unstable():
    Ts = 1e-3
    sysu = ([1.0], [1.0, -1.1])  # pole at 1.1
    with pytest.raises(ValueError, match=r"infinite/undefined.*stable_only=False"):
        lti.peak_gain(sysu, Ts=Ts)
    pk = lti.peak_gain(sysu, Ts=Ts, stable_only=False)  # |1 - 1.1 z^-1| smallest at DC: 10
    assert pk.freq_hz == 0.0 and abs(pk.value - 10.0) <= 2 * pk.tol * 10
    # unstable pair plus a stable mode: the peak on the circle by brute force
    s = lti._parse(([1.0, 0.3], np.polymul([1.0, -2 * 1.05 * np.cos(1.0), 1.05 ** 2], [1.0, -0.5])), Ts)
    pk = lti.peak_gain((s.A, s.B, s.C, s.D), Ts=Ts, stable_only=False)
    x_ref, v_ref = brute_peak(lambda t: smax_dense(s.A, s.B, s.C, s.D, t), np.linspace(0, np.pi, 100001))
    assert abs(pk.value - v_ref) <= 2 * pk.tol * v_ref
    # a pole on the circle: infinite peak, at the pole's frequency
    inf = lti.peak_gain(([1.0], [1.0, 0.0, 1.0]), Ts=Ts, stable_only=False)  # z = +-j
    assert inf.value == np.inf and inf.freq_hz == pytest.approx(250.0, rel=1e-12)


def test_zinv_pair_with_unnormalised_den():
    """den[0] != 1: the pair is normalised consistently in every function."""
    Ts = 1e-3
    pair = ([2.0, 0.4], [2.0, 1.8])  # (1 + 0.2 z^-1)/(1 + 0.9 z^-1): 8 at Nyquist
    assert lti.freqresp(pair, 0.5 / Ts, Ts=Ts)[0] == pytest.approx(0.8 / 0.1, rel=16 * EPS)
    pk = lti.peak_gain(pair, Ts=Ts)
    assert pk.freq_hz == 0.5 / Ts and abs(pk.value - 8.0) <= 2 * pk.tol * 8.0
    assert lti.pole_radius(pair, Ts=Ts) == pytest.approx(0.9, rel=16 * EPS)
    s = lti._parse(pair, Ts)
    f = np.linspace(0, 0.5 / Ts, 11)
    np.testing.assert_allclose(lti.freqresp((s.A, s.B, s.C, s.D), f, Ts=Ts), lti.freqresp(pair, f, Ts=Ts),
                               rtol=64 * EPS * 10)  # cond(zI - A) <= 1/(1 - 0.9) = 10
    m = lti.margins(([0.0, 1.0], [2.0, -2.0]), Ts=Ts)   # 0.5 z^-1 / (1 - z^-1) again
    assert m.gm == pytest.approx(4.0, rel=8 * EPS)


def test_peak_gain_bad_input():
    with pytest.raises(ValueError, match="tol"):
        lti.peak_gain(([1.0], [1.0, 0.5]), tol=0.0, Ts=1e-3)
    with pytest.raises(TypeError, match="tol"):
        lti.peak_gain(([1.0], [1.0, 0.5]), tol="1e-8", Ts=1e-3)
    with pytest.raises(TypeError, match="stable_only"):
        lti.peak_gain(([1.0], [1.0, 0.5]), Ts=1e-3, stable_only="no")


@settings(max_examples=30, deadline=None, derandomize=True, database=None)
@given(r=st.floats(0.05, 0.99), th=st.floats(0.0, math.pi), b=st.lists(st.floats(-2, 2), min_size=3, max_size=3),
       real_pair=st.booleans(), r2=st.floats(-0.95, 0.95))
def test_peak_gain_property_second_order_sections(r, th, b, real_pair, r2):
    """Random stable second-order sections: the peak is >= the maximum on any grid (to the
    certificate) and <= the grid maximum refined near its best points (to 1e-6)."""
    if real_pair:
        den = np.array([1.0, -(r + r2), r * r2])
    else:
        den = np.array([1.0, -2 * r * math.cos(th), r * r])
    b = np.array(b) if max(abs(v) for v in b) >= 1e-3 else np.array([1.0, 0.0, 0.0])
    Ts = 1e-3
    pk = lti.peak_gain((b, den), Ts=Ts)
    grid = np.linspace(0.0, 0.5 / Ts, 4001)
    mag = np.abs(lti.freqresp((b, den), grid, Ts=Ts))
    assert np.max(mag) <= pk.value * (1 + 2 * pk.tol)

    def mag_ref(t):  # Horner in z^-1, numpy's own polyval (independent of hddlib)
        w = np.exp(-1j * t)
        return np.abs(np.polyval(b[::-1], w) / np.polyval(den[::-1], w))

    x_ref, v_ref = brute_peak(mag_ref, grid * 2 * np.pi * Ts, rtol=1e-12)
    assert pk.value <= v_ref * (1 + 1e-6)
    assert pk.value >= v_ref * (1 - 2 * pk.tol)


# ---------------------------------------------------------------------------------------------
# margins
# ---------------------------------------------------------------------------------------------
def _pc_polys(L):
    """The polynomials whose roots python-control 0.10.2 takes as crossovers (control/margins.py):
    (phase-crossover polynomial, gain-crossover polynomial), in z (discrete) or omega."""
    num, den = np.asarray(L.num[0][0], float), np.asarray(L.den[0][0], float)
    if L.dt:
        p_q = len(num) - len(den)
        xz = [1.0] + [0.0] * (-p_q)
        pr = np.polysub(np.polymul(num, den[::-1]), np.polymul(np.polymul(num[::-1], den), xz))
        pm = np.polysub(np.polymul(np.polymul(num, num[::-1]), xz), np.polymul(den, den[::-1]))
        return pr, pm
    niw = (1j) ** np.arange(len(num) - 1, -1, -1) * num
    diw = (1j) ** np.arange(len(den) - 1, -1, -1) * den
    pr = np.polysub(np.polymul(niw.imag, diw.real), np.polymul(niw.real, diw.imag))
    pm = np.polysub(np.real(np.polymul(niw, niw.conj())), np.real(np.polymul(diw, diw.conj())))
    return pr, pm


def _root_tol(P, x, dt):
    """Error of a simple root of the polynomial ``P`` from rounding of its evaluation (the root's
    condition): ``64 eps sum |P_k| |r|^k / |P'(r)|``; ``r = e^{jx}`` (discrete, |dr/dx| = 1) or
    ``r = x`` (continuous)."""
    r = np.exp(1j * x) if dt else x
    return 64 * EPS * np.polyval(np.abs(P), abs(r)) / abs(np.polyval(np.polyder(P), r))


def _my_tol(fun, x, cond):
    """Error of a root of the O(1) real function ``fun`` evaluated to ``64 eps cond``."""
    h = 1e-6 * max(abs(x), 1e-3)
    lo = max(x - h, 0.0)
    d = abs(fun(x + h) - fun(lo)) / (x + h - lo)
    if d == 0:  # an end of the band, where the function is even: one-sided second order
        d = abs(fun(x + 2 * h) - fun(x + h)) / h
    return 64 * EPS * cond / d + 8 * EPS * abs(x)


PC_LOOPS = {
    # name: (L, what it exercises)
    "stable_D": control.tf([0.05, 0.04], [1, -1.6, 0.64], 1e-3) * control.tf([1], [1, 0], 1e-3),
    "unstable_negative_pm_gm_below_1": control.tf([1.0, 1.0], [1, -1.8, 0.81], 1e-3),
    "unstable_delay_pm_-149": 3 * control.tf([1, 0.5], [1, -1.5, 0.7], 1e-3) * control.tf([1], [1, 0], 1e-3),
    "open_loop_unstable_gm_at_dc": control.tf([0.8, -0.3], [1, -1.2], 1e-3),
    "nyquist_crossover_too": control.tf([0.3, -0.1], [1, -1.3, 0.4], 1e-3) * control.tf([1], [1, 0, 0], 1e-3),
    "continuous_stable": control.tf([2.0], [1, 3, 3, 1]),
    "continuous_unstable_negative_pm": control.tf([20.0], [1, 3, 3, 1]),
    "continuous_integrator": control.tf([1.0, 2.0], [1, 1, 0]),
}


@pytest.mark.parametrize("name", list(PC_LOOPS))
def test_margins_match_python_control(name):
    L = PC_LOOPS[name]
    dt = L.dt
    m = lti.margins(L)
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(L, method="poly")
    GMs, PMs, _, W180, WC, _ = control.stability_margins(L, method="poly", returnall=True)
    to_x = (lambda f: 2 * np.pi * np.asarray(f) * dt) if dt else (lambda f: 2 * np.pi * np.asarray(f))
    pc_x180 = W180 * dt if dt else W180
    pc_xc = WC * dt if dt else WC
    pr, pmag = _pc_polys(L)
    cond = np.linalg.cond((np.exp(1j) if dt else 1j) * np.eye(control.ss(L).nstates) - control.ss(L).A)

    def logmag(x):
        return float(np.log(abs(lti.freqresp(L, x / (2 * np.pi * dt) if dt else x / (2 * np.pi))[0])))

    def negarg(x):
        return float(np.angle(-lti.freqresp(L, x / (2 * np.pi * dt) if dt else x / (2 * np.pi))[0]))

    # the same crossovers (python-control never reports one at Nyquist: angles in [0, pi))
    mine_pc = to_x(m.phase_crossovers_hz)
    if dt:
        mine_pc = mine_pc[np.asarray(m.phase_crossovers_hz) < 0.5 / dt]
    assert mine_pc.size == pc_x180.size
    for a, b in zip(mine_pc, np.sort(pc_x180)):
        assert abs(a - b) <= _root_tol(pr, b, dt) + _my_tol(negarg, a, cond)
    mine_gc = to_x(m.gain_crossovers_hz)
    assert mine_gc.size == pc_xc.size
    for a, b in zip(mine_gc, np.sort(pc_xc)):
        assert abs(a - b) <= _root_tol(pmag, b, dt) + _my_tol(logmag, a, cond)
    # the same choice and signs where the sets agree
    nyq_gm = [g for f, g in zip(m.phase_crossovers_hz, m.phase_crossovers_gm) if dt and f == 0.5 / dt]
    chosen_at_nyquist = bool(nyq_gm) and m.gm_freq_hz == 0.5 / dt
    if not chosen_at_nyquist:
        if np.isinf(gm):
            assert np.isinf(m.gm)
        else:
            x = to_x(m.gm_freq_hz)
            tx = _root_tol(pr, wpc * dt if dt else wpc, dt) + _my_tol(negarg, x, cond)
            dg = abs(1 / abs(lti.freqresp(L, (x + tx) / (2 * np.pi * (dt or 1)))[0]) - m.gm)
            assert abs(m.gm - gm) <= dg + 64 * EPS * gm
            assert abs(m.gm_freq_hz - wpc / (2 * np.pi)) <= tx / (2 * np.pi * (dt or 1))
    if np.isinf(pm):
        assert np.isinf(m.pm_deg) and np.isnan(m.pm_freq_hz)
    else:
        x = to_x(m.pm_freq_hz)
        tx = _root_tol(pmag, wgc * dt if dt else wgc, dt) + _my_tol(logmag, x, cond)
        dp = abs(np.degrees(negarg(x + tx) - negarg(x)))
        assert abs(m.pm_deg - pm) <= dp + 64 * EPS * 180
    assert np.sign(m.pm_deg) == np.sign(pm)
    assert (m.gm_db < 0) == (gm < 1) or chosen_at_nyquist
    # stability margin: ours is the global minimum to 2 tol (peak_gain of S, tol 1e-8), above
    # the true one; python-control's is a local minimum (L-BFGS-B from the best of 100 points, at
    # its default gradient tolerance: a few digits in frequency, about twice as many in value)
    assert m.sm <= sm * (1 + 2e-8)
    assert abs(m.sm - sm) <= 1e-6 * sm
    assert not m.on_measured_lines


def test_margins_selection_rule_and_nyquist_crossover():
    """0.5 z^-1 / (1 - z^-1): an integrator (pole on the circle, no crossover at DC) and a phase
    crossover exactly at Nyquist, L(-1) = -1/4 (python-control does not look there)."""
    m = lti.margins(([0.0, 0.5], [1.0, -1.0]), Ts=1e-3)
    assert m.phase_crossovers_hz == (500.0,)
    assert m.gm == pytest.approx(4.0, rel=8 * EPS) and m.gm_freq_hz == 500.0
    # the gain crossover: |z - 1| = 1/2, theta = 2 asin(1/4); pm = mod(angle L, 360) - 180
    th = 2 * math.asin(0.25)
    assert m.gain_crossovers_hz[0] == pytest.approx(th / (2 * np.pi * 1e-3), rel=1e-13)
    assert m.pm_deg == pytest.approx(90 - math.degrees(th) / 2, rel=1e-12)
    # the choice among several phase crossovers: |log gm| smallest
    assert lti._select([1.0], [10.0], [1.0, 2.0, 3.0], [0.1, 3.0, 0.5])[0] == 0.5
    assert lti._select([1.0, 2.0], [-20.0, 20.0], [], [])[2] == -20.0  # tie: first in frequency


def _hdd_loop():
    """Rigid body + 8 modes (ZOH at 50.4 kHz), PI-lead controller with roll-off (Tustin),
    crossover 900 Hz: 21 states, a triple pole at z = 1, nine phase crossovers."""
    Kp = 37.976
    modes = [(5300.0, -0.02, 0.02), (6100.0, 0.03, 0.015), (8050.0, -0.015, 0.01), (9600.0, 0.04, 0.012),
             (14800.0, -0.08, 0.01), (17400.0, 0.05, 0.008), (21000.0, 0.6, 0.015), (26000.0, -0.2, 0.01)]
    blocks = [control.c2d(control.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [Kp]], [[1.0, 0.0]], 0.0), TS, "zoh")]
    blocks += [control.c2d(control.ss([[0.0, 1.0], [-(2 * np.pi * f) ** 2, -4 * np.pi * z * f]],
                                      [[0.0], [k * Kp]], [[1.0, 0.0]], 0.0), TS, "zoh") for f, k, z in modes]
    n = 2 * len(blocks)
    A, B, C = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
    for i, b in enumerate(blocks):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2], B[2 * i:2 * i + 2], C[:, 2 * i:2 * i + 2] = b.A, b.B, b.C
    s = control.tf("s")
    wc = 2 * np.pi * 900
    Cs = (1 + wc / 5 / s) * (s / (wc / 3) + 1) / (s / (wc * 3) + 1) / (s / (2 * np.pi * 8000) + 1)
    Cd = control.sample_system(Cs, TS, method="tustin")
    num, den = np.asarray(Cd.num[0][0]), np.asarray(Cd.den[0][0])

    def Lref(th):  # plant by 2x2 closed forms, controller by polyval
        z = np.exp(1j * np.atleast_1d(th))
        P = 0
        for b in blocks:
            a, bb, c = np.asarray(b.A), np.asarray(b.B)[:, 0], np.asarray(b.C)[0]
            det = (z - a[0, 0]) * (z - a[1, 1]) - a[0, 1] * a[1, 0]
            P = P + (c[0] * ((z - a[1, 1]) * bb[0] + a[0, 1] * bb[1])
                     + c[1] * (a[1, 0] * bb[0] + (z - a[0, 0]) * bb[1])) / det
        return np.polyval(num, z) / np.polyval(den, z) * P

    kc = 1 / abs(Lref(2 * np.pi * 900 * TS)[0])
    L = control.series(control.ss(Cd) * kc, control.ss(A, B, C, 0.0, TS))
    return L, (lambda th: kc * Lref(th))


def test_margins_high_order_loop_vs_dense_grid():
    import scipy.optimize as so

    L, Lref = _hdd_loop()
    m = lti.margins(L)
    th = np.unique(np.concatenate([np.geomspace(1e-6, np.pi, 50001), np.linspace(0, np.pi, 150001)[1:]]))
    Lv = Lref(th)
    g, h = np.log(np.abs(Lv)), Lv.imag
    gi = np.flatnonzero(np.sign(g[:-1]) != np.sign(g[1:]))
    gc = np.array([so.brentq(lambda t: np.log(abs(Lref(t)[0])), th[i], th[i + 1], xtol=1e-15) for i in gi])
    pi_ = np.flatnonzero(np.sign(h[:-1]) != np.sign(h[1:]))
    pc = np.array([so.brentq(lambda t: Lref(t)[0].imag, th[i], th[i + 1], xtol=1e-15) for i in pi_])
    pc = pc[Lref(pc).real < 0]
    mine_gc = np.asarray(m.gain_crossovers_hz) * 2 * np.pi * TS
    mine_pc = np.asarray(m.phase_crossovers_hz) * 2 * np.pi * TS
    assert mine_gc.size == gc.size == 1 and mine_pc.size == pc.size == 9
    cond = np.linalg.cond(np.exp(1j) * np.eye(L.nstates) - L.A)  # evaluation error ~ eps cond
    for mine, ref, fun in ((mine_gc, gc, lambda t: np.log(abs(Lref(t)[0]))),
                           (mine_pc, pc, lambda t: np.angle(-Lref(t)[0]))):
        for a, b in zip(mine, ref):
            assert abs(a - b) <= 2 * _my_tol(fun, b, cond)
    # margins of the loop: PM at 900 Hz (kc made |L| = 1 there), GM from the 3067 Hz crossover
    th900 = 2 * np.pi * 900.0 * TS
    assert abs(m.pm_freq_hz * 2 * np.pi * TS - th900) <= 2 * _my_tol(lambda t: np.log(abs(Lref(t)[0])), th900, cond)
    gms = 1 / np.abs(Lref(pc))
    assert m.gm == pytest.approx(gms[np.argmin(np.abs(np.log(gms)))], rel=64 * EPS * cond)
    # sm = min |1 + L| over the circle, by brute force; exact to 2 tol (peak_gain's default 1e-8)
    x_ref, v_ref = brute_peak(lambda t: 1 / np.abs(1 + Lref(t)), np.linspace(1e-4, np.pi, 100001))
    assert abs(1 / m.sm - v_ref) <= 2e-8 * v_ref


# ---------------------------------------------------------------------------------------------
# frf_margins
# ---------------------------------------------------------------------------------------------
def _interp_err(f, y, fc):
    """Bound of the linear-interpolation error of ``y`` between the lines around ``fc``:
    ``(h^2/8) max|y''|``, ``h^2 y''`` estimated by the second differences of the lines (x2)."""
    i = int(np.searchsorted(f, fc))
    return 2 * np.max(np.abs(np.diff(y[max(i - 3, 0):i + 3], 2))) / 8


def _slope(f, y, fc, pick=np.max):
    i = int(np.searchsorted(f, fc))
    return pick(np.abs(np.diff(y[max(i - 3, 0):i + 3]))) / (f[1] - f[0])


def _check_frf_vs_model(f, Lv, fm, m):
    """``frf_margins`` on lines against the exact ``margins``, to the interpolation error."""
    lm, ph = np.log(np.abs(Lv)), np.unwrap(np.angle(Lv))

    def where_err(g, fc):  # crossing of the interpolated g: its error / |g'|
        return _interp_err(f, g, fc) / _slope(f, g, fc, np.min)

    assert len(fm.gain_crossovers_hz) == len(m.gain_crossovers_hz)
    for a, b in zip(fm.gain_crossovers_hz, m.gain_crossovers_hz):
        assert abs(a - b) <= where_err(lm, b)
    in_band = [x for x in m.phase_crossovers_hz if f[0] < x < f[-1]]
    assert len(fm.phase_crossovers_hz) == len(in_band)
    for a, b in zip(fm.phase_crossovers_hz, in_band):
        assert abs(a - b) <= where_err(ph, b)
    fc = m.pm_freq_hz  # PM: the interpolated phase at the interpolated gain crossover
    deg = np.degrees(ph)
    assert abs(fm.pm_deg - m.pm_deg) <= _interp_err(f, deg, fc) + _slope(f, deg, fc) * where_err(lm, fc)
    fc = m.gm_freq_hz  # GM: the interpolated log|L| at the interpolated phase crossover
    assert abs(math.log(fm.gm) - math.log(m.gm)) <= _interp_err(f, lm, fc) + _slope(f, lm, fc) * where_err(ph, fc)
    # sm: the smallest |1 + L| on the lines is above the true minimum, by at most (h/2)^2/2 |y''|
    d = np.abs(1 + Lv)
    assert fm.sm >= m.sm / (1 + 2e-8)  # m.sm is exact to 2 tol (peak_gain's default tol 1e-8)
    assert fm.sm - m.sm <= _interp_err(f, d, fm.sm_freq_hz)


def test_frf_margins_dense_lines_agree_with_margins():
    L, Lref = _hdd_loop()
    m = lti.margins(L)
    f = np.linspace(10.0, 0.5 / TS * 0.9999, 60001)
    Lv = lti.freqresp(L, f)
    fm = lti.frf_margins(f, Lv)
    assert fm.on_measured_lines and not m.on_measured_lines and fm.Ts is None
    assert "on the measured lines" in lti.frf_margins.__doc__
    _check_frf_vs_model(f, Lv, fm, m)


def test_frf_margins_signs_on_an_unstable_loop():
    """python-control's signs on lines: negative PM (L above -1) and negative-dB GM when the only
    phase crossover has |L| > 1 (margins_from_frf reported +PM and GM = inf there)."""
    L = control.tf([1.0, 1.0], [1, -1.8, 0.81], 1e-3)
    gm, pm, *_ = control.stability_margins(L, method="poly")
    f = np.linspace(0.5, 499.5, 20000)
    Lv = lti.freqresp(L, f)
    fm = lti.frf_margins(f, Lv)
    m = lti.margins(L)
    assert pm < 0 and fm.pm_deg < 0 and gm < 1 and fm.gm_db < 0
    assert len(fm.phase_crossovers_hz) == 1 and fm.phase_crossovers_gm[0] < 1
    _check_frf_vs_model(f, Lv, fm, m)


def test_frf_margins_bad_input():
    f = np.linspace(1.0, 100.0, 10)
    with pytest.raises(TypeError):
        lti.frf_margins(f, np.abs(np.exp(1j * f)))  # magnitudes only
    with pytest.raises(ValueError):
        lti.frf_margins(f, np.ones(9, complex))
    with pytest.raises(ValueError):
        lti.frf_margins(f[::-1], np.ones(10, complex))
    with pytest.raises(ValueError, match="2 lines"):
        lti.frf_margins([1.0], [1.0 + 1j])


# ---------------------------------------------------------------------------------------------
# stability
# ---------------------------------------------------------------------------------------------
def test_is_stable_known_radius_and_error_bound():
    # a non-normal A with eigenvalues 0.95 e^{+-0.7j}, 0.5, -0.2 behind an ill-conditioned S
    lam = np.array([0.95 * np.exp(0.7j), 0.95 * np.exp(-0.7j)])
    R = np.array([[lam[0].real, lam[0].imag], [-lam[0].imag, lam[0].real]])
    S = np.triu(np.full((4, 4), 30.0)) - 29.0 * np.eye(4)  # cond(S) ~ 1e5: kappa ~ 1e5
    A = S @ sla.block_diag(R, [[0.5]], [[-0.2]]) @ np.linalg.inv(S)
    cert = lti.is_stable((A, np.ones((4, 1)), np.ones((1, 4)), 0.0), Ts=1e-3)
    assert cert and cert.stable and not cert.knife_edge
    assert abs(cert.radius - 0.95) <= cert.radius_error_bound
    assert 1e3 * EPS < cert.radius_error_bound < 1e-6  # it sees the condition, and is useful
    assert abs(cert.margin_to_boundary - 0.05) <= cert.radius_error_bound
    assert lti.pole_radius((A, np.ones((4, 1)), np.ones((1, 4)), 0.0), Ts=1e-3) == cert.radius
    # the threshold tol: radius 0.95 is not < 1 - 0.1
    assert not lti.is_stable((A, np.ones((4, 1)), np.ones((1, 4)), 0.0), tol=0.1, Ts=1e-3)


def test_is_stable_knife_edge_and_continuous():
    for r, stable in ((1 - 1e-7, True), (1 + 1e-7, False)):
        cert = lti.is_stable(([1.0], [1.0, -r]), Ts=1e-3)
        assert cert.stable is stable and cert.knife_edge
    assert not lti.is_stable(([1.0], [1.0, -0.99]), Ts=1e-3).knife_edge
    c = lti.is_stable(control.tf([1.0], [1.0, 2.0, 5.0]))  # poles -1 +- 2j
    assert c.stable and c.radius == pytest.approx(-1.0, abs=c.radius_error_bound + 4 * EPS) and c.Ts == 0.0
    ce = lti.is_stable(control.tf([1.0], [1.0, 0.0]))     # integrator: marginal
    assert not ce.stable and ce.knife_edge
    assert lti.pole_radius(control.ss([], [], [], [[2.0]])) == -np.inf
    assert lti.pole_radius(control.ss([], [], [], [[2.0]], 1e-3)) == 0.0


def test_is_stable_counts_cancelled_unstable_poles():
    """(z - 1.5)(z - 0.5) / ((z - 1.5)(z - 0.2)): the transfer function is stable after
    cancellation, the system (internal stability) is not."""
    num = np.polymul([1, -1.5], [1, -0.5])
    den = np.polymul([1, -1.5], [1, -0.2])
    cert = lti.is_stable(control.tf(num, den, 1e-3))
    assert not cert.stable and cert.radius == pytest.approx(1.5, abs=cert.radius_error_bound + 4 * EPS)
    with pytest.raises(ValueError, match="stable_only=False"):
        lti.peak_gain(control.tf(num, den, 1e-3))


def test_closed_loop_sensitivity():
    L = PC_LOOPS["stable_D"]
    S = lti.closed_loop(L)
    f = np.linspace(0.0, 500.0, 51)
    HL = lti.freqresp(L, f[1:])  # L has an integrator: DC is a pole of L
    assert isinstance(S, control.StateSpace) and S.dt == L.dt
    np.testing.assert_allclose(lti.freqresp(S, f[1:]), 1 / (1 + HL), rtol=1e-12)
    assert lti.is_stable(S)
    assert not lti.is_stable(lti.closed_loop(PC_LOOPS["unstable_negative_pm_gm_below_1"]))
    with pytest.raises(ValueError, match="SISO"):
        lti.closed_loop(control.ss(np.eye(2) * 0.5, np.eye(2), np.eye(2), np.zeros((2, 2)), 1e-3))
    with pytest.raises(ValueError, match="not well posed"):
        lti.closed_loop(([-1.0], [1.0]), Ts=1e-3)
