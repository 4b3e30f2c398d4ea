"""hddlib.frequency: grids, evaluation, FRF container."""

from __future__ import annotations

import control
import numpy as np
import pytest

from hddlib.frequency import FRFData, check_grid, db, evaluate, h2_norm_grid, linear_grid, log_grid


def test_evaluate_continuous_matches_analytic():
    wn, z = 2 * np.pi * 1000.0, 0.05
    G = control.ss(control.tf([wn**2], [1, 2 * z * wn, wn**2]))
    f = log_grid(10, 1e4, 50)
    s = 2j * np.pi * f
    np.testing.assert_allclose(evaluate(G, f), wn**2 / (s**2 + 2 * z * wn * s + wn**2), rtol=1e-10)


def test_evaluate_discrete_matches_python_control():
    Ts = 1e-4
    G = control.c2d(control.ss(control.tf([1], [1, 100, 1e6])), Ts)
    f = linear_grid(1, 4000, 40)
    ref = np.squeeze(G(np.exp(2j * np.pi * f * Ts)))
    np.testing.assert_allclose(evaluate(G, f), ref, rtol=1e-9)
    np.testing.assert_allclose(evaluate(control.tf(G), f), ref, rtol=1e-7)


def test_evaluate_mimo_shape():
    G = control.rss(4, 2, 3, strictly_proper=True)
    assert evaluate(G, [1.0, 2.0]).shape == (2, 3, 2)


def test_nyquist_rejected():
    G = control.c2d(control.ss(control.tf([1], [1, 1])), 1e-3)
    with pytest.raises(ValueError, match="Nyquist"):
        evaluate(G, [100.0, 500.0])


@pytest.mark.parametrize(
    "grid, msg",
    [([], "non-empty"), ([1.0, np.nan], "non-finite"), ([-1.0, 2.0], "negative"), ([2.0, 1.0], "increasing")],
)
def test_bad_grids(grid, msg):
    with pytest.raises(ValueError, match=msg):
        check_grid(grid)


def test_frfdata_validation_and_units():
    f = np.array([1.0, 2.0, 3.0])
    d = FRFData(f, np.ones((2, 3)), Ts=1e-3, coherence=np.ones((2, 3)))
    assert d.n_units == 2 and d.unit(1).response.shape == (3,)
    frd = d.to_frd(0)
    np.testing.assert_allclose(frd.omega, 2 * np.pi * f)
    with pytest.raises(ValueError, match="shape"):
        FRFData(f, np.ones(4))
    with pytest.raises(ValueError, match="non-finite"):
        FRFData(f, np.array([1, np.inf, 1]))
    with pytest.raises(ValueError, match="coherence"):
        FRFData(f, np.ones(3), coherence=np.ones(2))
    with pytest.raises(ValueError, match="Nyquist"):
        FRFData(f, np.ones(3), Ts=0.2)


def test_db_and_h2_norm():
    assert db(10.0) == pytest.approx(20.0)
    # H(z) = 1 (a unit impulse) has H2 norm 1
    Ts = 1e-3
    f = linear_grid(0, 499.9, 5000)
    assert h2_norm_grid(np.ones_like(f), f, Ts) == pytest.approx(1.0, rel=1e-3)
