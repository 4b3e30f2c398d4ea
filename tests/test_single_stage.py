"""Single-stage data-driven design, its verification, and the data-support check (issue 14)."""

import dataclasses
import warnings

import control
import numpy as np
import pytest

from hddlib.datadriven import (
    DataSupportError,
    DataSupportWarning,
    DualStageData,
    append_stability_lines,
    check_data_support,
    design_single_stage,
    initial_controller,
    nyquist_lines,
    verify_single_stage,
)
from hddlib.frequency import FRFData, evaluate, log_grid
from hddlib.hardware.vcm44k import TS, vcm_family


def _frf(plants, f):
    return FRFData(f, np.array([evaluate(p, f) for p in plants]), Ts=TS, meta={"units": "nm/A"})


def test_data_support_flags_the_gap_to_nyquist_and_the_sharp_mode():
    plants, _ = vcm_family(4, seed=3)
    f = log_grid(20.0, 18000.0, 200)
    G = np.array([evaluate(p, f) for p in plants])
    with pytest.warns(DataSupportWarning, match="Nyquist"):
        sup = check_data_support(f, G, TS)
    assert not sup.ok
    assert sup.nyquist_gap[0] == pytest.approx(18000.0)
    assert any(lo <= 5250.0 * 0.9 and hi >= 5250 * 0.9 or lo <= 5250 <= hi for lo, hi, *_ in sup.ranges) or any(
        4800 < lo < 5700 for lo, *_ in sup.ranges)
    assert sup.suggested_freq_hz.size > 0 and sup.suggested_freq_hz.max() <= 0.9995 * 0.5 / TS + 1e-9
    with pytest.raises(DataSupportError) as ei:
        check_data_support(f, G, TS, action="raise")
    assert ei.value.support.ranges
    # measuring the suggested lines (twice, as the ranges narrow) removes every flag
    for _ in range(4):
        sup = check_data_support(f, G, TS, action="report")
        if sup.ok:
            break
        f = np.union1d(f, sup.suggested_freq_hz)
        G = np.array([evaluate(p, f) for p in plants])
    assert sup.ok, sup.message()
    with pytest.raises(ValueError, match="action"):
        check_data_support(f, G, TS, action="ignore")


def test_nyquist_lines_and_stability_lines():
    fs = nyquist_lines(20000.0, TS)
    assert fs[0] > 20000 and fs[-1] == pytest.approx(0.9995 * 22000.0)
    f = np.array([1.0, 2.0])
    fa, (a, b), mask = append_stability_lines(f, [np.ones((2, 2)), np.ones(2)], [3.0], [np.full((2, 1), 5.0), None])
    np.testing.assert_array_equal(fa, [1, 2, 3])
    np.testing.assert_array_equal(mask, [True, True, False])
    assert a[:, 2].tolist() == [5.0, 5.0] and b.tolist() == [1, 1, 0]
    with pytest.raises(ValueError, match="repeats"):
        append_stability_lines(f, [np.ones(2)], [2.0], [None])


def test_dual_stage_data_uses_the_shared_helper():
    f = np.array([10.0, 20.0])
    c = 1 + 0.5j
    d = DualStageData(f, TS, np.full((2, 2), c), np.full((2, 2), c), np.ones(2), np.ones(2),
                      np.array([21000.0]), np.full((2, 1), 2 * c), np.full((2, 1), 3 * c))
    fa, Gv, Gm, R, N, mask = d.design_grid()
    np.testing.assert_array_equal(fa, [10, 20, 21000])
    assert Gv[:, -1].tolist() == [2 * c, 2 * c] and Gm[:, -1].tolist() == [3 * c, 3 * c]
    assert R.tolist() == [1, 1, 0] and mask.tolist() == [True, True, False]


@pytest.fixture(scope="module")
def easy_design(easy_vcm_family):
    plants = easy_vcm_family()
    f = np.union1d(log_grid(30.0, 21000.0, 140), nyquist_lines(21000.0, TS))
    for _ in range(3):  # measure where the check asks for lines, as a user would
        sup = check_data_support(f, _frf(plants, f).response, TS, action="report")
        f = np.union1d(f, sup.suggested_freq_hz)
    frf = _frf(plants, f)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataSupportWarning)
        d = design_single_stage(frf, 6, bounds_db={"S": 6.0, "T": 6.0, "KS": 60.0},
                                runout_psd=lambda f: 1e3 / np.maximum(f, 1.0) ** 2, noise_psd=1e-4, n_iter=4)
    return plants, frf, d


def test_design_single_stage_returns_a_checked_controller(easy_design):
    plants, frf, d = easy_design
    K, rep = d
    assert isinstance(K, control.TransferFunction) and K.dt == TS
    assert np.max(np.abs(K.poles() - 1.0).min()) < 1e-9  # the integrator
    assert len(K.den[0][0]) - 1 == 6
    assert len(rep.iterations) == 4 and [it["stage"] for it in rep.iterations] == [1, 2, 3, 3]
    assert rep.status == "Solved"
    assert all(v < 1 for v in rep.hinf_worst.values()), rep.hinf_worst
    assert rep.peaks_db["S"] <= 6.0 + 1e-6
    assert rep.margins.gm_db > 5.0 and rep.margins.pm_deg > 25.0
    assert rep.controller_pole_radius <= 0.97 + 1e-6
    assert rep.support.ok
    # H2 objective decreases over stages 2-3
    e = [it["h2"]["e"] for it in rep.iterations]
    assert e[-1] < e[0]


def test_verify_single_stage_with_models_and_with_data(easy_design):
    plants, frf, d = easy_design
    v = verify_single_stage(d.controller, plants, bounds_db={"S": 7.0})
    assert v.source == "models" and v.stable is True and v.support is None
    assert np.all(v.max_pole_radius < 1)
    assert v.hinf_worst["S"] < 1
    # a destabilising gain is caught by the poles
    bad = verify_single_stage(d.controller * 20, plants)
    assert bad.stable is False
    # data only: no stability claim; a coarse grid warns with the ranges
    coarse = _frf(plants, log_grid(30.0, 15000.0, 40))
    with pytest.warns(DataSupportWarning, match="stability cannot be shown"):
        vd = verify_single_stage(d.controller, coarse)
    assert vd.stable is None and vd.source == "data" and vd.max_pole_radius is None
    assert vd.support is not None and not vd.support.ok
    assert np.isfinite(vd.margins.worst.gm_db)
    # a frozen result: a verdict cannot be overwritten after the check
    with pytest.raises(dataclasses.FrozenInstanceError):
        vd.stable = True


def test_bad_input_raises_with_the_argument_named(easy_design):
    plants, frf, d = easy_design
    with pytest.raises(TypeError, match="FRFData"):
        design_single_stage(np.ones(3), 6)
    with pytest.raises(ValueError, match="order"):
        design_single_stage(frf, 1)
    with pytest.raises(ValueError, match="unknown bound"):
        design_single_stage(frf, 6, bounds_db={"U": 3.0})
    with pytest.raises(ValueError, match="support"):
        design_single_stage(frf, 6, support="ignore")
    with pytest.raises(TypeError, match="discrete"):
        verify_single_stage(d.controller, [control.tf([1], [1, 0, 0])])
    with pytest.raises(ValueError, match="dt"):
        verify_single_stage(control.tf([1], [1, -0.5], 1e-4), plants)
    coarse = _frf(plants, log_grid(30.0, 15000.0, 40))
    with pytest.raises(DataSupportError):
        design_single_stage(coarse, 6, support="raise")
    with pytest.raises(ValueError, match="no initial controller"):
        initial_controller(frf, fc_hz=[800.0], min_pm_deg=89.0)


def test_stability_only_lines_carry_the_bounds_but_no_h2_weight(easy_vcm_family):
    plants = easy_vcm_family(n=2, seed=4)
    f = log_grid(30.0, 21000.0, 140)
    for _ in range(3):
        sup = check_data_support(np.union1d(f, nyquist_lines(21000.0, TS)), _frf(plants, np.union1d(
            f, nyquist_lines(21000.0, TS))).response, TS, action="report")
        f = np.union1d(f, sup.suggested_freq_hz[sup.suggested_freq_hz < 21000.0])
    main, stab = _frf(plants, f), _frf(plants, nyquist_lines(21000.0, TS))
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataSupportWarning)  # the check sees both sets of lines
        d = design_single_stage(main, 4, bounds_db={"S": 6.0}, stab_frf=stab, n_iter=2)
    mask = d.problem.design_mask
    assert mask.sum() == f.size and (~mask).sum() == stab.freq_hz.size
    assert d.report.n_lines == f.size + stab.freq_hz.size
    assert d.report.hinf_worst["S"] < 1
    with pytest.raises(ValueError, match="units"):
        design_single_stage(main, 4, stab_frf=_frf(plants[:1], stab.freq_hz))


def test_stopping_rule_of_the_dual_stage_designs(easy_vcm_family):
    plants = easy_vcm_family(n=2, seed=5)
    f = np.union1d(log_grid(30.0, 21000.0, 140), nyquist_lines(21000.0, TS))
    for _ in range(3):
        f = np.union1d(f, check_data_support(f, _frf(plants, f).response, TS, action="report").suggested_freq_hz)
    frf = _frf(plants, f)
    # a huge tolerance: the rule holds as soon as it can (k = 4, the input-variance bound met)
    d = design_single_stage(frf, 4, bounds_db={"S": 6.0}, u_var_max=1e12, n_iter=7, stop_rtol=1e6)
    assert len(d.report.iterations) == 4 and d.report.converged and d.report.stopped is None
    d2 = design_single_stage(frf, 4, bounds_db={"S": 6.0}, n_iter=2)
    assert not d2.report.converged and len(d2.report.iterations) == 2


def test_nan_or_nonpositive_weight_rejected_at_entry(easy_vcm_family):
    """A bound callable returning NaN is named at the entry point (it used to surface as a solver
    NumericalError)."""
    import warnings

    from hddlib.datadriven.single_stage import single_stage_problem

    plants = easy_vcm_family(2)
    frf = _frf(plants, log_grid(50.0, 0.999 * 0.5 / TS, 120))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ValueError, match="bounds_db\\['S'\\]"):
            single_stage_problem(frf, 6, bounds_db={"S": lambda f: np.full(f.shape, np.nan)})


def test_solver_choice_cross_checks_the_design(easy_design):
    """``solver="clarabel"`` solves every program with Clarabel (the default uses the lifted
    interior-point method). Each program is solved to 1e-5, but stage 1 (the largest margin) has
    many optimal points and each solver returns another, so after four iterations the two error
    variances differ by a few tenths of a percent."""
    plants, frf, d = easy_design
    kw = dict(bounds_db={"S": 6.0, "T": 6.0, "KS": 60.0}, runout_psd=lambda f: 1e3 / np.maximum(f, 1.0) ** 2,
              noise_psd=1e-4, n_iter=4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataSupportWarning)
        ref = design_single_stage(frf, 6, solver="clarabel", **kw)
        with pytest.raises(ValueError, match="solver must be 'auto' or 'clarabel'"):
            design_single_stage(frf, 6, solver="mosek", **kw)
    assert {r.info.solver for r in d.result.records} == {"lifted-ipm"}
    assert {r.info.solver for r in ref.result.records} == {"clarabel"}
    e, e_ref = (rep.iterations[-1]["h2"]["e"] for rep in (d.report, ref.report))
    assert e == pytest.approx(e_ref, rel=1e-2)
