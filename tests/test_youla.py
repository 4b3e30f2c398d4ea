"""Tests of hddlib.youla (Chen & Tomizuka, Eqs. 6-21, Theorems 2-3, Section VI)."""

import control
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hddlib import youla as y
from hddlib.frequency import evaluate
from hddlib.hardware.chen_benchmark import chen_benchmark

TS = 4e-5


@pytest.fixture(scope="module")
def bench():
    b = chen_benchmark("matched")
    fac = y.inverse_factorization(b.L, 4)
    return b, fac


def _exact_pair(b):
    """An exact coprime factorisation of the stable L: N = L, D = 1."""
    return control.ss(b.L), control.ss([], [], [], [[1.0]], b.Ts)


def test_eq9_against_direct_closed_loop_exact_factorisation(bench):
    b, _ = bench
    N, D = _exact_pair(b)
    Q = y.band_q([900.0, 2300.0], 0.97, b.Ts)
    S = y.addon_closed_loop(b.L, N, D, Q)
    f = np.geomspace(20, 12000, 200)
    S0 = 1 / (1 + evaluate(b.L, f))
    np.testing.assert_allclose(evaluate(S, f), y.sensitivity_eq9(S0, evaluate(N, f), evaluate(Q, f)),
                               rtol=1e-7, atol=1e-10)


def test_eq9_exact_inverse_factorisation_of_L(bench):
    # L is minimum phase with one delay: N = z^-1, D = z^-1 L^-1 is an exact factorisation, and
    # S = S0 (1 - z^-1 Q) must hold exactly (Eq. 14 without approximation)
    b, _ = bench
    fx = y.inverse_factorization(Lhat=b.L)
    assert fx.m == 1
    Q = y.band_q([1000.0, 2300.0], 0.9, b.Ts)
    S = y.addon_closed_loop(b.L, fx.N, fx.D, Q)
    f = np.geomspace(20, 12000, 150)
    S0 = 1 / (1 + evaluate(b.L, f))
    np.testing.assert_allclose(evaluate(S, f), S0 * (1 - np.exp(-2j * np.pi * f * b.Ts) * evaluate(Q, f)),
                               rtol=1e-6, atol=1e-9)
    assert np.max(np.abs(S.poles())) < 1


def test_exact_formula_against_direct_closed_loop_with_mismatch(bench):
    b, fac = bench
    Q = y.band_q([1000.0, 2300.0], 0.95, b.Ts)
    S = y.addon_closed_loop(b.L, fac.N, fac.D, Q)
    f = np.geomspace(20, 12000, 200)
    Sx = y.sensitivity_exact(evaluate(b.L, f), evaluate(fac.N, f), evaluate(fac.D, f), evaluate(Q, f))
    np.testing.assert_allclose(evaluate(S, f), Sx, rtol=1e-7, atol=1e-10)
    # with Lhat != L, Eq. 9 is only approximate, but S vanishes at the band centres anyway
    Sc = evaluate(S, np.array([1000.0, 2300.0]))
    assert np.all(np.abs(Sc) < 1e-6)


def test_theorem2_pole_bookkeeping(bench):
    b, _ = bench
    N, D = _exact_pair(b)
    Q = y.band_q([1500.0], 0.9, b.Ts)
    p = y.theorem2_poles(b.L, N, D, Q)
    assert isinstance(p, y.Theorem2Poles)
    np.testing.assert_array_equal(np.sort_complex(p.Q), np.sort_complex(np.atleast_1d(Q.poles())))
    predicted = np.concatenate([p.baseline, p.Q, p.N, p.D])
    assert p.closed_loop.size == predicted.size
    for z in predicted:  # every predicted pole is a closed-loop pole (up to numerical noise)
        assert np.min(np.abs(p.closed_loop - z)) < 1e-4


@settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    radii=st.lists(st.floats(0.0, 0.97), min_size=1, max_size=3),
    angles=st.lists(st.floats(0.05, 3.0), min_size=3, max_size=3),
    gain=st.floats(-3.0, 3.0),
)
def test_random_stable_q_keeps_loop_stable(bench, radii, angles, gain):
    b, _ = bench
    N, D = _exact_pair(b)
    poles = [r * np.exp(1j * a) for r, a in zip(radii, angles)]
    den = np.real(np.poly(np.concatenate([poles, np.conj(poles)])))
    num = gain * np.real(np.poly([0.5 * np.exp(1j * angles[0]), 0.5 * np.exp(-1j * angles[0])]))
    Q = control.tf(num, den, b.Ts)
    cl = y.addon_closed_loop(b.L, N, D, Q)
    assert np.max(np.abs(cl.poles())) < 1.0


def test_band_filter_footnote4_and_attenuation():
    centres = [800.0, 1000.0, 2300.0]
    BQ, AQ = y.band_q_coefficients(centres, 0.98, TS)
    # A_Q = prod (1 - 2 cos(w_i) alpha z^-1 + alpha^2 z^-2) (footnote 4)
    prod = np.array([1.0])
    for c in centres:
        prod = np.convolve(prod, [1, -2 * np.cos(2 * np.pi * c * TS) * 0.98, 0.98**2])
    np.testing.assert_allclose(AQ, prod, atol=1e-14)
    # Eq. 20 special case
    B1, A1 = y.band_q_coefficients([1000.0], 0.9, TS)
    a = -2 * np.cos(2 * np.pi * 1000 * TS)
    np.testing.assert_allclose(B1, [(0.9 - 1) * a, 0.9**2 - 1], atol=1e-14)
    np.testing.assert_allclose(A1, [1, a * 0.9, 0.81], atol=1e-14)
    # 1 - z^-1 Q vanishes at every centre and is ~1 far away
    Q = y.band_q(centres, 0.98, TS)
    zinv = lambda f: np.exp(-2j * np.pi * np.asarray(f) * TS)  # noqa: E731
    g = 1 - zinv(centres) * evaluate(Q, centres)
    assert np.all(np.abs(g) < 1e-9)
    far = 1 - zinv([50.0, 8000.0]) * evaluate(Q, [50.0, 8000.0])
    assert np.all(np.abs(np.abs(far) - 1) < 0.1)
    assert np.max(np.abs(control.poles(Q))) == pytest.approx(0.98)


def test_designed_band_attenuates_on_benchmark(bench):
    b, fac = bench
    Q = y.band_q([1234.0], 0.97, b.Ts)
    S = y.addon_closed_loop(b.L, fac.N, fac.D, Q)
    S0 = y.addon_closed_loop(b.L, fac.N, fac.D, Q, addon=False)
    f = np.array([1234.0, 1240.0])
    ratio = np.abs(evaluate(S, f) / evaluate(S0, f))
    assert ratio[0] < 1e-6 and ratio[1] < 0.1


def test_repetitive_q_attenuates_harmonics():
    N, m = 310, 2
    Q = y.repetitive_q(N, m, 0.99, TS)
    assert np.max(np.abs(control.poles(Q))) < 1
    f0 = 1 / (N * TS)
    harm = f0 * np.arange(1, 13)
    zm = np.exp(-2j * np.pi * harm * TS * m)
    g = np.abs(1 - zm * evaluate(Q, harm))
    assert np.all(g[harm < 1000] < 0.02)  # "nearly full rejection below 1 kHz"
    assert np.all(g < 0.2)
    mid = f0 * (np.arange(1, 6) + 0.5)  # between harmonics: little change
    gm = np.abs(1 - np.exp(-2j * np.pi * mid * TS * m) * evaluate(Q, mid))
    assert np.all(gm > 0.9)


@pytest.mark.parametrize("form", ["zero_dc", "atsumi"])
def test_peak_filter_centre_value(form):
    F = y.peak_filter(1500.0, 3.0, 0.05, -40.0, TS, form=form)
    v = evaluate(F, [1500.0])[0]
    assert v == pytest.approx(3.0 * np.exp(1j * np.deg2rad(40.0)), rel=1e-9)
    dc = float(np.real(control.evalfr(F, 1.0)))
    if form == "zero_dc":
        assert abs(dc) < 1e-12
    else:
        assert dc == pytest.approx(2 * 3.0 * 0.05 * np.sin(np.deg2rad(-40.0)), rel=1e-6)


def test_peak_filter_design_grid_matches_closed_loop(bench):
    b, _ = bench
    f = np.linspace(5.0, 12000.0, 3000)
    L = evaluate(b.L, f)
    S0 = 1 / (1 + L)
    PC = evaluate(b.P1, f) * evaluate(b.C1, f)
    filters, S = y.design_peak_filters(S0, PC, f, [800.0, 1500.0], -10.0, 80.0, b.Ts)
    F = filters[0] + filters[1]
    one = control.ss([], [], [], [[1.0]], b.Ts)
    Lp = control.parallel(control.series(control.parallel(control.ss(F), one), control.ss(b.C1), b.P1),
                          control.series(control.ss(b.C2), b.P2))
    cl = control.feedback(one, Lp)
    assert np.max(np.abs(cl.poles())) < 1
    np.testing.assert_allclose(evaluate(cl, f), S, rtol=1e-6, atol=1e-9)
    depth = np.abs(np.interp([800.0, 1500.0], f, np.abs(S)) / np.interp([800.0, 1500.0], f, np.abs(S0)))
    assert np.all(depth < 10 ** (-9 / 20))


def test_theorem3_index_zero_weight_and_scaling(bench):
    b, _ = bench
    f = np.geomspace(20, 12000, 50)
    P1, P2, C1, C2 = (evaluate(s, f) for s in (b.P1, b.P2, b.C1, b.C2))
    W = evaluate(y.multiplicative_weight(0.1, 2.0, 3000.0, b.Ts), f)
    idx = y.theorem3_index(P1, P2, C1, C2, W, W)
    np.testing.assert_allclose(y.theorem3_index(P1, P2, C1, C2, 2 * W, 2 * W), 2 * idx)
    assert np.all(y.theorem3_index(P1, P2, C1, C2, 0 * W, 0 * W) == 0)


def test_theorem3_worst_case_perturbation_reaches_minus_one(bench):
    # the proof's worst case: |Delta_i| = |1 + P C| / sum |P_i C_i W_i|, phases aligned, makes
    # 1 + P~1 C1 + P~2 C2 vanish at that frequency (so index > 1 <=> some |Delta| < 1 destabilises)
    b, _ = bench
    f = np.array([3000.0, 6000.0])
    P1, P2, C1, C2 = (evaluate(s, f) for s in (b.P1, b.P2, b.C1, b.C2))
    W = evaluate(y.multiplicative_weight(0.1, 1.0, 5000.0, b.Ts), f)
    idx = y.theorem3_index(P1, P2, C1, C2, W, W)
    ret = 1 + P1 * C1 + P2 * C2
    d0 = 1 / idx
    D1 = d0 * np.exp(-1j * np.angle(P1 * C1 * W / ret)) * -1
    D2 = d0 * np.exp(-1j * np.angle(P2 * C2 * W / ret)) * -1
    pert = 1 + P1 * (1 + W * D1) * C1 + P2 * (1 + W * D2) * C2
    np.testing.assert_allclose(pert, 0, atol=1e-9)


def _rounding_bound(sys, f):
    """First-order bound on the relative rounding error of a state-space response ``H(z)`` at ``f``
    (a backward-stable realisation and solve: every matrix perturbed by ``n eps`` of its norm):
    ``n eps (|C R| |A| |R B| + |C| |R B| + |C R| |B| + |D|) / |H|`` with ``R = (zI - A)^-1``. The
    factorisation tests compare products of such responses, so their tolerance is the sum of these
    bounds (it is ~1e-7 at 20 Hz, where ``D = z^-m Lhat^-1`` is large, and 1e-13 elsewhere; the
    observed differences were 0.03-0.08 of it on the OpenBLAS Haswell and Sandybridge kernels)."""
    s = control.ss(sys)
    A, B, C, D = (np.atleast_2d(np.asarray(m, float)) for m in (s.A, s.B, s.C, s.D))
    n = A.shape[0]
    H = evaluate(s, f)
    nA, nB, nC = np.linalg.norm(A, 2), np.linalg.norm(B), np.linalg.norm(C)
    out = np.empty(f.size)
    for i, z in enumerate(np.exp(2j * np.pi * f * s.dt)):
        R = np.linalg.inv(z * np.eye(n) - A)
        CR, RB = np.linalg.norm(C @ R), np.linalg.norm(R @ B)
        out[i] = max(n, 1) * np.finfo(float).eps * (CR * nA * RB + nC * RB + CR * nB + abs(D[0, 0])) / abs(H[i])
    return out


def _assert_ratio_is(N, D, L, f):
    """``N/D = L`` on ``f`` to the rounding bound of the three evaluations (:func:`_rounding_bound`)."""
    err = np.abs(evaluate(N, f) / evaluate(D, f) / evaluate(L, f) - 1.0)
    bound = _rounding_bound(N, f) + _rounding_bound(D, f) + _rounding_bound(L, f)
    assert np.all(err <= bound), (err / bound).max()


def test_inverse_factorization_properties(bench):
    b, fac = bench
    assert fac.m == 1 and fac.Lhat.nstates == 4
    f = np.geomspace(20, 12000, 100)
    # N / D = Lhat
    _assert_ratio_is(fac.N, fac.D, fac.Lhat, f)
    fp = y.inverse_factorization(Lhat=b.Lhat)  # printed Lhat = z^-1 Lm
    np.testing.assert_allclose(evaluate(fp.Lm, f), evaluate(b.Lm, f), rtol=1e-6)
    f2 = y.inverse_factorization(Lhat=b.Lhat, m=2)
    _assert_ratio_is(f2.N, f2.D, b.Lhat, f)


def test_bad_inputs(bench):
    b, fac = bench
    with pytest.raises(ValueError, match="alpha"):
        y.band_q([1000.0], 1.0, TS)
    with pytest.raises(ValueError, match="alpha"):
        y.band_q([1000.0], 0.0, TS)
    with pytest.raises(ValueError, match="Nyquist"):
        y.band_q([1000.0, 12500.0], 0.9, TS)
    with pytest.raises(ValueError, match="Nyquist"):
        y.band_q([13000.0], 0.9, TS)
    with pytest.raises(ValueError, match="centre"):
        y.band_q([], 0.9, TS)
    unstable = control.tf([1.0], [1.0, -1.05], TS)
    with pytest.raises(ValueError, match="Q must be stable"):
        y.addon_closed_loop(b.L, fac.N, fac.D, unstable)
    with pytest.raises(ValueError, match="Q must be stable"):
        y.youla_controller(fac.N, fac.D, unstable)
    with pytest.raises(ValueError, match="alpha_N"):
        y.repetitive_q(310, 2, 1.0, TS)
    with pytest.raises(ValueError, match="N - m - nq"):
        y.repetitive_q(2, 2, 0.5, TS)
    with pytest.raises(ValueError, match="m must be"):
        y.inverse_factorization(Lhat=b.Lhat, m=0)
    nmp = control.tf([1.0, -1.5], [1.0, -0.5, 0.0], TS)
    with pytest.raises(ValueError, match="minimum phase"):
        y.inverse_factorization(Lhat=nmp)
    with pytest.raises(ValueError, match="depth_db"):
        y.design_peak_filters(np.ones(3), np.ones(3), [100.0, 200.0, 300.0], [200.0], 3.0, 20.0, TS)


def test_band_q_refuses_a_polynomial_that_moves_its_poles():
    """Seven bands near z = 1 at alpha = 0.9994: multiplied out, the poles of Q leave radius alpha
    (radius 1.1 here, an unstable Q); the filter is refused with the reason, not returned."""
    import pytest

    from hddlib.youla import band_q_coefficients

    with pytest.raises(ValueError, match="cascade of second-order sections"):
        band_q_coefficients([120, 240, 360, 480, 600, 1000, 2300], 0.9994, 1 / 50400)
    BQ, AQ = band_q_coefficients([1000, 2300, 120, 240, 360], 0.999, 1 / 50400)
    assert np.max(np.abs(np.roots(AQ))) < 0.9995


def test_band_q_sections_is_the_eq21_filter_and_keeps_crowded_poles():
    """Where the multiplied-out polynomial is sound the cascade is the same filter; with seven bands
    near z = 1 the polynomial form is refused and the cascade keeps every pole at radius alpha."""
    f = np.geomspace(50.0, 11000.0, 400)
    centres = [900.0, 2300.0, 4100.0]
    ref = evaluate(y.band_q(centres, 0.97, TS), f)
    sec = evaluate(y.band_q_sections(centres, 0.97, TS), f)
    assert np.max(np.abs(sec - ref)) <= 1e-9 * np.max(np.abs(ref))
    crowded = [20.0, 40.0, 60.0, 80.0, 100.0, 150.0, 200.0]
    with pytest.raises(ValueError, match="band_q_sections"):
        y.band_q_coefficients(crowded, 0.9994, 1e-4)
    Q = y.band_q_sections(crowded, 0.9994, 1e-4)
    r = np.abs(np.linalg.eigvals(Q.A))
    assert np.allclose(r, 0.9994, rtol=0, atol=1e-9)
    # 1 - z^-1 Q vanishes at every centre (the sensitivity zeros of Eq. 21)
    z = np.exp(2j * np.pi * np.array(crowded) * 1e-4)
    assert np.max(np.abs(1 - evaluate(Q, crowded) / z)) < 1e-8
    # one radius per band
    Q2 = y.band_q_sections([1000.0, 3000.0], [0.99, 0.9], TS)
    assert np.allclose(np.sort(np.abs(np.linalg.eigvals(Q2.A))), [0.9, 0.9, 0.99, 0.99])


def test_band_q_sections_rejects_bad_input():
    with pytest.raises(ValueError, match="non-empty"):
        y.band_q_sections([], 0.9, TS)
    with pytest.raises(ValueError, match="Nyquist"):
        y.band_q_sections([13000.0], 0.9, TS)
    with pytest.raises(ValueError, match="alpha"):
        y.band_q_sections([1000.0], 1.0, TS)
    with pytest.raises(ValueError, match="one per band"):
        y.band_q_sections([1000.0, 2000.0, 3000.0], [0.9, 0.9], TS)
