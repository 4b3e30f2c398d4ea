"""Capstone pipeline (hddlib.experiments.capstone): lot measurement, Kinney weights, controller hand-over to the
yield engine, the one-client yield run."""

import control
import numpy as np
import pytest

from hddlib import production as pr
from hddlib.datadriven import VCM_UNIT
from hddlib.datadriven.strategies import DecouplingController
from hddlib.experiments import capstone as cp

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
    """Two controllers on one Dask client (2 workers, chunks of 5) and in this process (chunks of 7).
    The chunk sizes differ, so the values may differ by the rounding of the longest sum (the PES
    integral over ~6,500 lines, a pairwise sum: below log2(6500) eps ~ 13 eps relative; 64 eps
    allowed, as in test_production); the verdicts and every non-float field agree exactly."""
    c = {"baseline": None, "fake": cp.shipped(_fake_design())}
    r0 = cp.lot_yield(c, 24, workers=0, chunk=7)
    r2 = cp.lot_yield(c, 24, workers=2, chunk=5)
    eps = np.finfo(float).eps
    for k in c:
        for q in r0[k].data:
            a, b = np.asarray(r0[k].data[q]), np.asarray(r2[k].data[q])
            if a.dtype.kind == "f":
                np.testing.assert_allclose(b, a, rtol=64 * eps, atol=0, err_msg=f"{k}.{q}")
            else:
                np.testing.assert_array_equal(b, a, err_msg=f"{k}.{q}")
        np.testing.assert_array_equal(r2[k].passed(), r0[k].passed())
    # the operating set is the plain run's; the audio condition raises the PES of every stable drive
    plain = pr.run_yield(24, workers=0, chunk=24)
    ok = plain.data["stable"]
    np.testing.assert_array_equal(r0["baseline"].data["pes_3sigma_nm"], plain.data["pes_3sigma_nm"])
    assert np.all(r0["baseline"].data["pes_audio_3sigma_nm"][ok] > plain.data["pes_3sigma_nm"][ok])
    a = r0["baseline"].audio_summary()
    assert 0 <= a["pass_fraction"] <= np.mean(r0["baseline"].passed())


def _small_lot():
    c = {"baseline": None, "fake": cp.shipped(_fake_design())}
    return cp.lot_yield(c, 12, workers=0, chunk=12)


def test_spec_curve_recomputes_the_verdicts():
    """At the run's own spec the curve gives the run's yield; loosening a limit never lowers it;
    the audio level 1 is the stored audio condition, 0 the operating set."""
    res = _small_lot()
    r = res["baseline"]
    s = r.spec
    y0 = 100 * np.mean(r.passed())
    for p, v in (("gm_db", s.gm_db), ("pm_deg", s.pm_deg), ("max_s_db", s.max_s_db),
                 ("pes_fraction", s.pes_fraction)):
        assert cp.spec_curve(r, p, [v])[0] == pytest.approx(y0)
    assert np.all(np.diff(cp.spec_curve(r, "gm_db", [8.0, 4.0, 0.0])) >= 0)
    assert np.all(np.diff(cp.spec_curve(r, "max_s_db", [3.0, 6.0, 20.0])) >= 0)
    np.testing.assert_allclose(cp.audio_pes(r, 1.0), r.data["pes_audio_3sigma_nm"], rtol=1e-12)
    np.testing.assert_allclose(cp.audio_pes(r, 0.0), r.data["pes_3sigma_nm"], rtol=1e-12)
    assert cp.spec_curve(r, "audio", [1.0])[0] == pytest.approx(100 * np.mean(r.passed_audio()))
    assert cp.spec_curve(r, "audio", [0.0])[0] == pytest.approx(y0)
    with pytest.raises(ValueError, match="param"):
        cp.spec_curve(r, "rpm", [1.0])
    rows = cp.yield_rows(res)
    lo, hi = rows[0].ci95_pct
    assert lo - 1e-9 <= rows[0].yield_pct <= hi + 1e-9  # Wilson at k = 0: lo ~ 1e-15
    pr_ = cp.paired_rows(res, [("baseline", "fake")])[0]
    assert pr_.a_only + pr_.both == int(np.sum(r.passed()))
    assert 0 <= pr_.p_value <= 1


def test_pzt_notch_depth_width_and_dc():
    N = cp.pzt_notch(8000.0, 2000.0, 20.0, TS)
    from hddlib.frequency import evaluate

    g = np.abs(np.asarray(evaluate(N, np.array([1e-3, 8000.0]))).ravel())
    assert g[0] == pytest.approx(1.0, rel=1e-9)
    assert 20 * np.log10(g[1]) == pytest.approx(-20.0, abs=0.05)
    assert np.max(np.abs(control.poles(N))) < 1
    c = cp.with_pzt_filter(cp.shipped(_fake_design()), N)
    cd = pr.prepare_controller(c, n_margin=200)
    cd0 = pr.prepare_controller(cp.shipped(_fake_design()), n_margin=200)
    np.testing.assert_allclose(cd.resp["kvbar"], cd0.resp["kvbar"], rtol=1e-9)
    with pytest.raises(ValueError, match="f_hz"):
        cp.pzt_notch(30000.0, 100.0, 10.0, TS)


def test_design_weights_bound_sets_the_dual_sensitivity_level():
    """``s_bound_db`` moves only the dual-stage |S| constraint, to 10^(-s/20) on every line;
    the default is S_BOUND_DB; a bound that is not a positive number of dB is refused by name."""
    f = np.array([10.0, 1e3, 1e4])
    for s in (None, 2.5, 4.0):
        W = cp.design_weights(s_bound_db=s)
        dual = [w for w in W if (w.loop, w.tf) == ("dual", "S")]
        assert len(dual) == 1
        want = 10 ** (-(cp.S_BOUND_DB if s is None else s) / 20)
        assert np.array_equal(dual[0].weight(f), np.full(3, want))
        others = [w.label for w in W if (w.loop, w.tf) != ("dual", "S")]
        assert others == [w.label for w in cp.design_weights() if (w.loop, w.tf) != ("dual", "S")]
    for bad in (0.0, -1.0, float("nan"), float("inf"), "3", True):
        with pytest.raises(ValueError, match="s_bound_db"):
            cp.design_weights(s_bound_db=bad)


def test_shipping_rule_and_choice_of_bound():
    """The rule needs both the yield and the interval's lower end; the choice takes the most
    drives passing and, of equal counts, the loosest bound."""
    assert cp.ships(99.2, (98.5, 99.6)) and not cp.ships(98.9, (98.5, 99.3))
    assert not cp.ships(99.5, (97.9, 99.9))  # a small lot: the interval decides

    class _R:
        def __init__(self, n_pass):
            self.n_pass = n_pass

        def passed(self):
            return np.arange(10) < self.n_pass

    def sweep(counts):
        bounds = tuple(float(b) for b in counts)
        names = {b: f"{b:g}" for b in bounds}
        return cp.TightSweep(bounds, names, {names[b]: _R(c) for b, c in zip(bounds, counts.values())}, (), 0.0)

    assert cp.ship_choice(sweep({4: 6, 3: 9, 2.5: 8})) == 3.0
    assert cp.ship_choice(sweep({4: 9, 3: 9, 2: 7})) == 4.0
