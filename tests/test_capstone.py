"""Capstone pipeline (hddlib.capstone): lot measurement, Kinney weights, controller hand-over to the
yield engine, the one-client yield run."""

import control
import numpy as np
import pytest

from hddlib import capstone as cp
from hddlib import production as pr
from hddlib.datadriven import VCM_UNIT
from hddlib.datadriven.strategies import DecouplingController

TS = 1 / 50400.0


def _fake_design():
    # a small fixed-order decoupling controller (polynomials in z^-1), lowest power first
    ctrl = DecouplingController(np.array([0.02, -0.018]), np.array([1.0, -0.9]),
                                np.array([0.3, 0.1]), np.array([1.0, -0.5]), TS)

    class D:
        controller = ctrl
    return D()


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="n_drives"):
        cp.design_lot(1)
    with pytest.raises(ValueError, match="actuator"):
        cp.uncertainty("arm", 4)
    with pytest.raises(ValueError, match="controllers"):
        cp.lot_yield({})
    with pytest.raises(TypeError, match="DecouplingDesign"):
        cp.shipped(object())


def test_shipped_equals_decoupling_structure():
    """u_v = VCM_UNIT Kv (1 + z^-1 Km) e with pzt_model 0 is the decoupling structure itself."""
    d = _fake_design()
    c = d.controller
    ref = cp.ShippedController(VCM_UNIT * c.kv_ss(), c.km_ss(), control.tf([1.0], [1.0, 0.0], TS))
    a, b = pr.prepare_controller(ref, n_margin=200), pr.prepare_controller(cp.shipped(d), n_margin=200)
    for k in ("kvbar", "km"):
        np.testing.assert_allclose(b.resp[k], a.resp[k], rtol=1e-9, atol=1e-18)
    r1, r2 = pr.evaluate_chunk(0, 3, 5, a), pr.evaluate_chunk(0, 3, 5, b)
    np.testing.assert_allclose(r2["pole_radius"], r1["pole_radius"], rtol=1e-7)


@pytest.mark.slow
def test_weight_covers_delta_m_on_every_line():
    u = cp.uncertainty("pzt", 4)
    assert u.covered
    assert np.all(u.W_f >= u.delta_m * (1 - 1e-6))
    assert np.max(np.abs(u.W.poles())) < 1 and np.max(np.abs(u.W.zeros())) < 1


@pytest.mark.slow
def test_lot_yield_same_on_one_client_and_in_process():
    """Two controllers on one Dask client (2 workers) and in this process: bit for bit."""
    c = {"baseline": None, "fake": cp.shipped(_fake_design())}
    r0 = cp.lot_yield(c, 24, workers=0, chunk=7)
    r2 = cp.lot_yield(c, 24, workers=2, chunk=5)
    for k in c:
        for q in r0[k].data:
            np.testing.assert_array_equal(r0[k].data[q], r2[k].data[q])
    # the operating set is the plain run's; the audio condition raises the PES of every stable drive
    plain = pr.run_yield(24, workers=0, chunk=24)
    ok = plain.data["stable"]
    np.testing.assert_array_equal(r0["baseline"].data["pes_3sigma_nm"], plain.data["pes_3sigma_nm"])
    assert np.all(r0["baseline"].data["pes_audio_3sigma_nm"][ok] > plain.data["pes_3sigma_nm"][ok])
    a = r0["baseline"].audio_summary()
    assert 0 <= a["pass_fraction"] <= np.mean(r0["baseline"].passed())
