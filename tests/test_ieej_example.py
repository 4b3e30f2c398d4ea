"""The IEEJ benchmark's example controllers (hddlib.hardware.ieej_example) in this library's loop.

Checks: the loop is stable on all nine benchmark plant cases (eigenvalues of the assembled closed
loop, hddlib.lti); the parallel structure and the open loop agree with an independent evaluation
from the block responses; the predicted PES (levels.pes_sigma, frequency domain) agrees with time
simulations of ServoLoop; the per-channel parts add up in variance and, in the time domain, by
superposition.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

import hddlib.hardware as hw
from hddlib import lti
from hddlib.hardware import levels as lv
from hddlib.hardware.baseline import BaselineController
from hddlib.hardware.ieej_example import (
    IEEJ_FM_PZT,
    IEEJ_FM_VCM,
    CaseCertificate,
    CaseCertificates,
    IEEJExampleController,
    case_certificates,
    dual_stage_open_loop,
    ieej_example_controller,
)

#: PES 3σ (nm) of the benchmark's controllers in this loop, benchmark setting (no sensor noise),
#: as found by an independent reviewer (issue 24): 7.73 nm.
REVIEWER_PES_NM = 7.73


@pytest.fixture(scope="module")
def ctrl():
    return ieej_example_controller()


@pytest.fixture(scope="module")
def nominal():
    return hw.ieej_dual_stage()


def test_type_and_fields(ctrl):
    assert isinstance(ctrl, BaselineController) and isinstance(ctrl, IEEJExampleController)
    assert ctrl.Ts == hw.TS_IEEJ and ctrl.multirate == 2
    assert (ctrl.Kv.nstates, ctrl.Km.nstates, ctrl.fm_vcm.nstates, ctrl.fm_pzt.nstates) == (9, 5, 24, 10)
    assert ctrl.fm_vcm.dt == pytest.approx(hw.TS_IEEJ / 2, rel=1e-15)
    # Ĝ_m = 0: the parallel structure
    assert not np.any(np.asarray(ctrl.pzt_model.num[0][0]))
    with pytest.raises(ValueError, match="1/50400"):
        ieej_example_controller(Ts=2e-5)


def test_interpolation_filters_pass_the_low_band():
    """Each F_m is a unit-gain interpolation filter below 1 kHz (the benchmark's Fig. 11)."""
    f = np.array([10.0, 100.0, 1000.0])
    for A, B, C, D in (IEEJ_FM_VCM, IEEJ_FM_PZT):
        F = lti.freqresp((A, B, C, D), f, Ts=hw.TS_IEEJ / 2)
        assert np.all(np.abs(20 * np.log10(np.abs(F))) < 0.01)
        assert lti.is_stable((A, B, C, D), Ts=hw.TS_IEEJ / 2)


@pytest.mark.parametrize("case", list(hw.IEEJ_CASES))
def test_stable_on_every_benchmark_case(ctrl, case):
    """Exact: the eigenvalues of the whole closed loop (96 states) lie inside the unit circle,
    clear of the boundary by more than their error bound."""
    loop = ctrl.loop(hw.ieej_dual_stage(case))
    cert = lti.is_stable(loop.closed_loop)
    assert cert.stable and not cert.knife_edge
    assert cert.radius < 0.995
    assert cert.margin_to_boundary > 100 * cert.radius_error_bound
    assert cert.radius == pytest.approx(loop.max_pole_modulus, abs=1e-9)


def test_loop_is_the_benchmarks_parallel_loop(ctrl, nominal):
    """E_{r->e} and E_{w_v->e} of the assembled ServoLoop equal 1/(1+L) and -P_v/(1+L) with
    L = P_v K_v + P_m K_m from the block responses, and dual_stage_open_loop gives that L."""
    f = np.geomspace(5.0, 0.999 * 0.5 / ctrl.Ts, 400)
    vcm, pzt = ctrl.effective_plant(nominal)
    Pv, Pm = (lti.freqresp(s, f) for s in (vcm, pzt))
    Kv, Km = (lti.freqresp(s, f) for s in (ctrl.Kv, ctrl.Km))
    L = Pv * Kv + Pm * Km
    loop = ctrl.loop(nominal)
    np.testing.assert_allclose(loop.sensitivity(f), 1 / (1 + L), rtol=1e-8)
    np.testing.assert_allclose(loop.response("pes", "vcm_input", f), -Pv / (1 + L), rtol=1e-8)
    np.testing.assert_allclose(lti.freqresp(dual_stage_open_loop(ctrl, nominal), f), L, rtol=1e-8)
    np.testing.assert_allclose(ctrl.responses(nominal, f)["S"], 1 / (1 + L), rtol=1e-8)
    # the decoupled structure with Ĝ_m = 0 is the same loop
    dec = hw.ServoLoop(vcm, ctrl.Kv, pzt, ctrl.Km, structure="decoupled", pzt_model=ctrl.pzt_model, Ts=ctrl.Ts)
    np.testing.assert_allclose(dec.sensitivity(f), loop.sensitivity(f), rtol=1e-8)


def test_open_loop_of_the_baseline_matches_its_responses(nominal):
    """dual_stage_open_loop on the baseline (Ĝ_m = z^-1) reproduces BaselineController.responses."""
    b = hw.baseline_controller(nominal)
    f = np.geomspace(5.0, 0.999 * 0.5 / b.Ts, 300)
    L = lti.freqresp(dual_stage_open_loop(b, nominal), f)
    np.testing.assert_allclose(L, b.responses(nominal, f)["L"], rtol=1e-7)
    with pytest.raises(TypeError):
        dual_stage_open_loop(object(), nominal)


def test_pes_prediction_matches_time_simulation(ctrl, nominal):
    """Frequency-domain PES 3σ (benchmark setting: fan vibration + RRO at the head, RV at the VCM
    input, no sensor noise) against four 2.6 s records of ServoLoop.simulate: the mean variance of
    the records estimates the PES variance to about 1 %, so 2.5 % on the 3σ is 5 standard errors."""
    pred = 3 * lv.pes_sigma(ctrl.loop(nominal), lv.drive_disturbances(sensor_noise=False)).total
    assert pred == pytest.approx(REVIEWER_PES_NM, abs=0.006)
    var = [np.var(hw.simulate_baseline(nominal, seed=s, sensor_noise=False, controller=ctrl).pes)
           for s in range(4)]
    sim = 3 * np.sqrt(np.mean(var))
    assert sim == pytest.approx(pred, rel=0.025)


def test_channels_add_up(ctrl, nominal):
    """The parts add in variance (frequency domain) and the records add exactly (superposition:
    each channel draws from its own child generator of the seed)."""
    loop = ctrl.loop(nominal)
    d = lv.drive_disturbances(sensor_noise=False)
    s = lv.pes_sigma(loop, d)
    assert isinstance(s, lv.PESSigma)
    assert s.noise == 0.0 and s.pzt_input == 0.0
    assert s.total ** 2 == pytest.approx(s.runout ** 2 + s.vcm_input ** 2, rel=1e-12)
    fan, rro = d["runout"]
    parts = [lv.pes_sigma(loop, {"runout": x}).total for x in (fan, rro)]
    assert s.runout ** 2 == pytest.approx(parts[0] ** 2 + parts[1] ** 2, rel=1e-12)
    # one channel alone: the RV part, independently, as the integral of |E_{u_v->e}|^2 psd on
    # the same (here coarser) linear grid
    f = np.linspace(0.5, 0.49999 / loop.Ts, 2001)
    rv = d["vcm_input"]
    ref = np.sqrt(np.trapezoid(np.abs(loop.response("pes", "vcm_input", f)) ** 2 * rv.psd(f), f))
    assert lv.pes_sigma(loop, {"vcm_input": rv}, n_grid=2001).vcm_input == pytest.approx(ref, rel=1e-12)
    with pytest.raises(ValueError, match="unknown channel"):
        lv.pes_sigma(loop, {"head": fan})
    # the benchmark controller's advantage is in the RV channel
    b = hw.baseline_controller(nominal)
    sb = lv.pes_sigma(b.loop(nominal), d)
    assert sb.vcm_input > 1.5 * s.vcm_input
    assert abs(sb.runout - s.runout) < 0.01 * s.runout
    # time domain: the whole record is the sum of the one-channel records
    n = 2**14
    whole = loop.simulate(n, seed=5, runout=d["runout"], vcm_input=d["vcm_input"]).pes
    one = loop.simulate(n, seed=5, runout=d["runout"]).pes
    two = loop.simulate(n, seed=5, vcm_input=d["vcm_input"]).pes
    np.testing.assert_allclose(whole, one + two, rtol=0, atol=1e-9 * np.max(np.abs(whole)))


def test_case_certificates_nominal(ctrl, nominal):
    """Exact margins on the nominal case agree with the dense-grid margins of the baseline's
    routine to the grid's resolution, and the peak |S| is not below any grid value."""
    r = case_certificates(ctrl, cases=[2])
    assert isinstance(r, CaseCertificates) and list(r.cases) == [2]
    row = r.cases[2]
    assert isinstance(row, CaseCertificate) and row.label == hw.IEEJ_CASES[2][0]
    assert r.all_stable and row.stable
    assert r.max_pole_radius == row.pole_radius == lti.is_stable(ctrl.loop(nominal).closed_loop).radius
    g = ctrl.margins(nominal)["dual"]
    assert row.gm_db == pytest.approx(g.gain_margin_db, abs=0.05)
    assert row.pm_deg == pytest.approx(g.phase_margin_deg, abs=0.2)
    assert row.s_peak_db >= g.peak_sensitivity_db - 1e-9
    assert row.s_peak_db == pytest.approx(g.peak_sensitivity_db, abs=0.05)
    assert r.worst_gm_case == r.worst_pm_case == r.worst_s_case == 2
    assert (r.worst_gm_db, r.worst_pm_deg, r.worst_s_peak_db) == (row.gm_db, row.pm_deg, row.s_peak_db)
    assert isinstance(control.ss(ctrl.Kv), control.StateSpace)
