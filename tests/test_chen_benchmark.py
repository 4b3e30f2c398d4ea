"""The printed Chen-Tomizuka benchmark and its cross-checks (issue 4, item 2)."""

import control
import numpy as np
import pytest

from hddlib.frequency import evaluate
from hddlib.hardware.chen_benchmark import TS, chen_benchmark, lhat_printed, lm_printed, vcm_gain_mismatch


def test_printed_coefficients_spot_checks():
    b = chen_benchmark("printed")
    assert b.Ts == TS == 4e-5
    # DC gains of the printed pieces (computed by hand from the printed coefficients)
    dc = lambda s: float(np.real(control.evalfr(s, 1.0)))  # noqa: E731
    assert dc(b.Nv) == pytest.approx((0.5255 / 0.623) * (2.1025 / 1.4299) / 1.2356, rel=1e-9)
    assert dc(b.Nm) == pytest.approx((3.1056 / 1.3462) * (2.048 / 2.279) / 2.0669, rel=1e-9)
    assert dc(b.P1hat) == pytest.approx(0.05288 / (1 - 2.272389 + 1.5540584 - 0.281376), rel=1e-9)
    assert float(np.real(control.evalfr(b.Pm, 0))) == pytest.approx(1.09e9 / 1.7e9 * 2.08e9 / 3.64e9, rel=1e-9)
    assert float(np.real(control.evalfr(b.Pv, 0))) == pytest.approx(2.04e21 * 4.3e8 / (3.14e4 * 2.58e5 * 1.7e9), rel=1e-9)
    # C1 = Cv (1 + C2 P2hat)
    f = np.array([10.0, 500.0, 3000.0])
    np.testing.assert_allclose(evaluate(b.C1, f), evaluate(b.Cv, f) * (1 + evaluate(b.C2, f) * evaluate(b.P2hat, f)))
    # Lhat = z^-1 Lm, Lm minimum phase
    z = np.exp(2j * np.pi * f * TS)
    np.testing.assert_allclose(evaluate(lhat_printed(), f), evaluate(lm_printed(), f) / z, rtol=1e-10)
    assert np.max(np.abs(control.zeros(lm_printed()))) < 1


def test_cross_checks():
    p, m = chen_benchmark("printed"), chen_benchmark("matched")
    f = np.array([10.0])
    r1 = abs(evaluate(p.P1, f)[0] / evaluate(p.P1hat, f)[0])
    assert 3.4e8 < r1 < 3.7e8  # the printed Pv is ~171 dB above P1hat
    assert abs(evaluate(m.P1, f)[0] / evaluate(m.P1hat, f)[0]) == pytest.approx(1.0, abs=2e-3)
    assert abs(evaluate(m.P2, f)[0] / evaluate(m.P2hat, f)[0]) == pytest.approx(1.0, abs=2e-3)
    assert m.vcm_gain_scale == pytest.approx(vcm_gain_mismatch())
    one = control.ss([], [], [], [[1.0]], TS)
    rho = lambda b: np.max(np.abs(control.feedback(one, b.L).poles()))  # noqa: E731
    assert rho(p) > 1  # printed: unstable
    assert rho(m) < 1  # matched: stable
    # the printed Lhat describes the matched L well below 1 kHz
    fl = np.geomspace(10, 1000, 30)
    rel = np.abs(evaluate(m.Lhat, fl) / evaluate(m.L, fl) - 1)
    assert rel.max() < 0.1


def test_bad_vcm_gain():
    with pytest.raises(ValueError, match="vcm_gain"):
        chen_benchmark("other")
    with pytest.raises(ValueError, match="vcm_gain"):
        chen_benchmark(-1.0)
