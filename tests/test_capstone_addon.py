"""Capstone add-on band filter (per-band widths) and the vectorised evaluation of given drives."""

import control
import numpy as np
import pytest

from hddlib import production as pr
from hddlib import youla as yk
from hddlib.experiments import capstone as cp
from hddlib.frequency import evaluate
from hddlib.hardware.models import DualStagePlant, ModalModel

TS = 1 / 50400.0


def test_one_band_equals_eq20():
    Q, al = cp.band_q_widths([1000.0], [160.0], TS)
    assert al[0] == pytest.approx(1 - np.pi * 160.0 * TS)
    f = np.array([100.0, 950.0, 1000.0, 1080.0, 9000.0])
    ref = yk.band_q([1000.0], float(al[0]), TS)
    np.testing.assert_allclose(np.asarray(evaluate(Q, f)).ravel(), np.asarray(evaluate(ref, f)).ravel(),
                               rtol=1e-9, atol=1e-12)


def test_bands_are_stable_with_exact_notches():
    """Five bands with poles within 1e-3 of z = 1: the cascade keeps them inside the circle and
    1 - z^-1 Q vanishes at every centre; a notch is about its width wide at -3 dB."""
    c, w = cp.addon_bands()
    Q, al = cp.band_q_widths(c, w, TS)
    assert np.max(np.abs(control.poles(Q))) < 1
    np.testing.assert_allclose(np.abs(np.max(al) - np.abs(control.poles(Q)).max()), 0, atol=1e-9)
    zc = np.exp(2j * np.pi * np.array(c) * TS)
    assert np.max(np.abs(1 - np.asarray(evaluate(Q, np.array(c))).ravel() / zc)) < 1e-8
    f0, w0 = 2300.0, 368.0
    Q1, _ = cp.band_q_widths([f0], [w0], TS)
    ff = np.array([f0 - w0 / 2, f0 + w0 / 2])
    g = np.abs(1 - np.asarray(evaluate(Q1, ff)).ravel() / np.exp(2j * np.pi * ff * TS))
    np.testing.assert_allclose(20 * np.log10(g), -3.0, atol=0.3)


def test_band_widths_bad_input():
    with pytest.raises(ValueError, match="same length"):
        cp.band_q_widths([1000.0, 2000.0], [100.0], TS)
    with pytest.raises(ValueError, match="centre"):
        cp.band_q_widths([30000.0], [100.0], TS)
    with pytest.raises(ValueError, match="widths_hz"):
        cp.band_q_widths([1000.0], [-5.0], TS)


def test_evaluate_plants_equals_the_lot_chunk():
    cd = pr.prepare_controller(n_margin=400)
    lot = pr.draw_lot(3, 6, 2027)
    plants = [DualStagePlant.from_modal(*(ModalModel(lot[k]["f"][i], lot[k]["zeta"][i], lot[k]["r"][i])
                                          for k in ("vcm", "pzt")), Ts=TS) for i in range(3)]
    a, b = pr.evaluate_plants(plants, cd), pr.evaluate_chunk(3, 6, 2027, cd)
    for q in ("pole_radius", "gm_db", "pm_deg", "pes_3sigma_nm"):
        np.testing.assert_allclose(a[q], b[q], rtol=1e-12)
    with pytest.raises(TypeError, match="modal"):
        pr.evaluate_plants([object()], cd)
    with pytest.raises(TypeError, match="ControllerData"):
        pr.evaluate_plants(plants, None)


def test_bad_composite_is_refused():
    class C:
        kbar = control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], TS)  # one output: not e -> [u_v, u_m]
    with pytest.raises(TypeError, match="kbar"):
        pr.prepare_controller(C())
