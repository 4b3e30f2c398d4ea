"""The old evaluators are thin wrappers of hddlib.lti: same numbers (to the bit where the book's
digits depend on them), same or clearer errors."""

import control
import numpy as np
import pytest

from hddlib import lti
from hddlib.frequency import _ss_response, evaluate

TS = 1e-4


def _modal(fr=(800.0, 3100.0, 7200.0), zeta=(0.01, 0.003, 0.02), dt=TS):
    s = control.tf("s")
    G = 1 / s**2
    for f, z in zip(fr, zeta):
        w = 2 * np.pi * f
        G = G + 0.2 * w**2 / (s**2 + 2 * z * w * s + w**2) / s**2 * 1e-3
    return control.c2d(control.ss(G), dt)


def test_evaluate_is_freqresp_on_a_checked_grid_to_the_bit():
    f = np.geomspace(1.0, 0.4999 / TS, 3001)
    P = _modal()
    assert np.array_equal(evaluate(P, f), lti.freqresp(P, f))
    C = control.tf([1.0, -1.6, 0.64], [1.0, -1.2, 0.35], TS)
    assert np.array_equal(evaluate(C, f), lti.freqresp(C, f))
    # transfer functions: python-control's own arithmetic (Horner on the stored coefficients)
    z = np.exp(2j * np.pi * f * TS)
    assert np.array_equal(evaluate(C, f), C(z))
    # the bare-matrix wrapper: the same evaluator
    A, B, Cm, D = (np.asarray(m, float) for m in (P.A, P.B, P.C, P.D))
    assert np.array_equal(_ss_response(A, B, Cm, D, z)[0, 0], evaluate(P, f))


def test_defective_pole_at_dc_is_caught_by_both():
    P = control.ss(control.c2d(control.tf([1.0], [1.0, 0.0, 0.0]), TS))  # double pole at z = 1
    with pytest.raises(ValueError, match=r"pole.*freq_hz\[0\] = 0 Hz is at a pole"):
        lti.freqresp(P, [0.0, 100.0])
    with pytest.raises(ValueError, match=r"pole.*0 Hz"):
        evaluate(P, [0.0, 100.0])
    A, B, C, D = (np.asarray(m, float) for m in (P.A, P.B, P.C, P.D))
    _, hit = _ss_response(A, B, C, D, np.exp(2j * np.pi * np.array([0.0, 100.0]) * TS), pole_hits=True)
    assert hit.tolist() == [True, False]


def test_polyval_zinv_horner_and_powers():
    rng = np.random.default_rng(3)
    f = np.linspace(0.0, 0.49 / TS, 257)
    zi = np.exp(-2j * np.pi * f * TS)
    c = rng.standard_normal((2, 3, 9))
    H = lti.polyval_zinv(c, f, TS)
    assert H.shape == (2, 3, f.size)
    for i in range(2):
        for j in range(3):
            assert np.array_equal(H[i, j], np.polyval(c[i, j][::-1], zi))
    P = lti.polyval_zinv(c, f, TS, method="powers")
    assert np.array_equal(P, c @ (zi[:, None] ** np.arange(9)[None, :]).T)
    assert np.max(np.abs(P - H)) < 1e-13
    with pytest.raises(ValueError, match="method"):
        lti.polyval_zinv(c, f, TS, method="vandermonde")
    with pytest.raises(ValueError, match="coefficient"):
        lti.polyval_zinv([], f, TS)


def test_zinv_response_poly_freq_and_model_response_wrap_polyval_zinv():
    from hddlib.datadriven.parameterizations import poly_freq
    from hddlib.overbound import model_response
    from hddlib.youla import zinv_response

    f = np.linspace(1.0, 0.49 / TS, 301)
    b, a = np.array([0.2, 0.1, -0.05]), np.array([1.0, -1.5, 0.7])
    assert np.array_equal(zinv_response(b, a, f, TS), lti.polyval_zinv(b, f, TS) / lti.polyval_zinv(a, f, TS))
    assert np.array_equal(model_response(b, a, f, TS), zinv_response(b, a, f, TS))
    assert np.array_equal(poly_freq(b, f, TS), lti.polyval_zinv(b, f, TS, method="powers"))


def test_loop_margins_phase_margin_is_frf_margins():
    from hddlib.hardware.baseline import loop_margins

    f = np.geomspace(1.0, 0.4999 / TS, 4000)
    z = np.exp(2j * np.pi * f * TS)
    L = 0.4 * (z - 0.9) / ((z - 1) ** 2 * (z - 0.2))  # a delay more: a phase crossover below Nyquist
    m, fm = loop_margins(f, L), lti.frf_margins(f, L)
    assert m.phase_margin_deg == fm.pm_deg
    assert m.crossings_hz == fm.gain_crossovers_hz and m.crossover_hz == max(fm.gain_crossovers_hz)
    # the upper gain margin on the lines, close to the exact one of the model
    Lm = control.tf([0.4, -0.36], [1.0, -2.2, 1.4, -0.2], TS)
    ex = lti.margins(Lm)
    upper = min(20 * np.log10(g) for g in ex.phase_crossovers_gm if g > 1)
    assert m.gain_margin_db == pytest.approx(upper, rel=1e-3)


def test_one_blas_thread_limits_and_restores():
    from threadpoolctl import threadpool_info

    seen = []

    @lti._one_blas_thread
    def probe():
        seen.append({i["num_threads"] for i in threadpool_info()})

    before = [i["num_threads"] for i in threadpool_info()]
    probe()
    probe()
    assert seen == [{1}, {1}] or not before
    assert [i["num_threads"] for i in threadpool_info()] == before
