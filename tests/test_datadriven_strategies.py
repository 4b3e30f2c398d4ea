"""Sensitivity-decoupling strategies on a small synthetic dual-stage drive (fast)."""

from __future__ import annotations

import warnings
from types import SimpleNamespace

import control
import numpy as np
import pytest

from hddlib.datadriven import DualStageData, HinfSpec, design_sequential, design_simo, margins_from_frf
from hddlib.datadriven.strategies import (
    VCM_UNIT,
    DesignVerification,
    FRFMargins,
    KmPointwiseFloor,
    WorstMargins,
    closed_loops_frf,
    controller_at,
    verify_design,
)
from hddlib.frequency import evaluate

TS = 1.0 / 50400


def _drive(k=1.0, fr=6000.0, seed=0):
    """A double-integrator VCM with one resonance and a unit-DC-gain PZT with one resonance."""
    rng = np.random.default_rng(seed)
    fr = fr * (1 + 0.03 * rng.standard_normal())
    wr = 2 * np.pi * fr
    s = control.tf("s")
    kp = 3.8e8 * k * (1 + 0.05 * rng.standard_normal())  # nm/s^2 per V (the design unit)
    vcm = control.ss(kp / s**2 * (1 + 0.3 * wr**2 / (s**2 + 2 * 0.02 * wr * s + wr**2)) / 1.3)
    wp = 2 * np.pi * 15000 * (1 + 0.03 * rng.standard_normal())
    pzt = control.ss(wp**2 / (s**2 + 2 * 0.03 * wp * s + wp**2))
    # vcm_d in benchmark drive units (as hardware.DualStagePlant), the design divides by VCM_UNIT
    return SimpleNamespace(vcm_d=control.c2d(vcm, TS, "zoh") * (1.0 / VCM_UNIT), pzt_d=control.c2d(pzt, TS, "zoh"))


def _data(n_plants=3, n_f=100, n_s=30):
    plants = [_drive(seed=i) for i in range(n_plants)]
    f = np.linspace(10, 19000, n_f)
    fs = np.linspace(19200, 25150, n_s)
    ev = lambda sys, g: np.array([evaluate(getattr(p, sys), g) for p in plants])  # noqa: E731
    R = 1e2 / (1 + (f / 100) ** 2)
    N = np.full(f.size, 4.0 / (0.5 / TS))
    d = DualStageData(f, TS, ev("vcm_d", f) * VCM_UNIT, ev("pzt_d", f), R, N, fs, ev("vcm_d", fs) * VCM_UNIT,
                      ev("pzt_d", fs))
    return d, plants, f


def _weights():
    c = lambda db: (lambda x: np.full(np.shape(x), 10 ** (-db / 20)))  # noqa: E731
    return [HinfSpec("single", "S", c(10.0), "s: S"), HinfSpec("single", "U_w0_u0", c(10.0), "s: T"),
            HinfSpec("dual", "S", c(10.0), "d: S"), HinfSpec("dual", "U_w1_u1", c(12.0), "d: Tm"),
            HinfSpec("dual", "U_r_u", np.eye(2) * 10 ** (-30 / 20), "d: U r->u")]


def _supported_data(n_plants=3):
    """The drives of :func:`_data` on lines densified where ``check_data_support`` asks, as a
    user would measure them (the stability-only lines reach 0.9995 of Nyquist)."""
    from hddlib.datadriven.strategies import data_support

    plants = [_drive(seed=i) for i in range(n_plants)]
    ev = lambda sys, g: np.array([evaluate(getattr(p, sys), g) for p in plants])  # noqa: E731
    f, fs = np.linspace(10, 19000, 100), np.linspace(19200, 25190, 30)
    for _ in range(4):
        R = 1e2 / (1 + (f / 100) ** 2)
        N = np.full(f.size, 4.0 / (0.5 / TS))
        d = DualStageData(f, TS, ev("vcm_d", f) * VCM_UNIT, ev("pzt_d", f), R, N, fs,
                          ev("vcm_d", fs) * VCM_UNIT, ev("pzt_d", fs))
        sup = data_support(d)
        if all(s.ok for s in sup.values()):
            return d, plants
        add = np.concatenate([s.suggested_freq_hz for s in sup.values()])
        f = np.unique(np.concatenate([f, add[add <= f[-1]]]))
        fs = np.unique(np.concatenate([fs, add[add > f[-1]]]))
    raise AssertionError("the densified lines still fail check_data_support")


@pytest.fixture(scope="module")
def simo():
    """The synthetic data stop at 25150 Hz (below 0.999 of Nyquist) and do not resolve the VCM
    resonance: the design opts out of the data-support check, with the warning."""
    from hddlib.datadriven import DataSupportWarning

    data, plants, f = _data()
    with pytest.warns(DataSupportWarning, match="require_data_support=False") as rec:
        d = design_simo(data, n=6, n_iter=4, weights=_weights(), eta_ym=1e6, eta_uv=1e6,
                        require_data_support=False)
    d.params["_warnings"] = [(w.category, w.filename) for w in rec]
    return d, data, plants, f


def test_dual_stage_designs_refuse_data_that_fail_the_support_check():
    """``design_simo`` and ``design_sequential`` refuse by default when the lines fail
    ``check_data_support`` (Nyquist gap and an unresolved resonance here), naming the failing
    ranges of each actuator and the two fixes, before any solve."""
    from hddlib.datadriven import DataSupportError
    from hddlib.datadriven.strategies import data_support

    data, _, _ = _data()
    sup = data_support(data)
    assert not sup["VCM"].ok and not sup["MA"].ok
    n_v, n_m = len(sup["VCM"].ranges), len(sup["MA"].ranges)
    calls = (("design_simo", lambda **k: design_simo(data, n=6, n_iter=1, weights=_weights(), **k)),
             ("design_sequential", lambda **k: design_sequential(data, n_v=6, n_m=6, n_iter=1,
                                                                  weights=_weights(), **k)))
    for who, run in calls:
        with pytest.raises(DataSupportError) as ei:
            run()
        msg = str(ei.value)
        assert msg.startswith(f"{who} refuses")
        assert f"VCM data: {n_v} range(s)" in msg and f"MA data: {n_m} range(s)" in msg
        lo, hi = sup["VCM"].ranges[0][:2]
        assert f"{lo:.6g}-{hi:.6g} Hz" in msg  # the failing range itself
        assert "Measure more lines there" in msg and "require_data_support=False" in msg
        assert set(ei.value.supports) == {"VCM", "MA"}
        with pytest.raises(TypeError, match="require_data_support"):
            run(require_data_support="no")


def test_opting_out_warns_and_the_summary_says_the_check_failed(simo):
    d = simo[0]
    from hddlib.datadriven import DataSupportWarning

    assert d.params["require_data_support"] is False
    assert not d.support["VCM"].ok
    s = d.summary()
    assert "DATA SUPPORT CHECK FAILED (designed with require_data_support=False)" in s
    assert f"VCM data: {len(d.support['VCM'].ranges)} range(s)" in s
    # the warning points at the caller (this file), not at the library
    assert (DataSupportWarning, __file__) in d.params["_warnings"]


def test_supported_data_design_without_a_warning():
    """Lines densified where the check asks: no warning, the summary reports no failed check."""
    from hddlib.datadriven import DataSupportWarning

    data, _ = _supported_data()
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataSupportWarning)
        d = design_simo(data, n=6, n_iter=1, weights=_weights(), eta_ym=1e6, eta_uv=1e6)
    assert all(s.ok for s in d.support.values())
    assert d.params["require_data_support"] is True
    assert "FAILED" not in d.summary() and d.summary().startswith("SIMO, 1 iterations")


def test_simo_design_stages_stability_and_bounds(simo):
    d, data, plants, f = simo
    recs = d.results[0].records
    assert [r.stage for r in recs] == [1, 2, 3, 3]
    assert recs[0].margin > 0
    for r in recs:
        assert max(r.hinf_worst.values()) <= 1 + 1e-5  # every H-inf constraint on the data grid
    # K_v stable (the Fig. 3 implementation needs it) and both loops stable with the true models
    assert np.max(np.abs(np.roots(np.polydiv(d.controller.kv_den[::-1], [1.0, -1.0][::-1])[0][::-1]))) < 1
    v = verify_design(d, plants, f, weights=_weights())
    assert isinstance(v, DesignVerification)
    assert max(v.max_pole_radius.values()) < 1
    assert v.max_pole_radius == {k: max(r) for k, r in v.pole_radii.items()}
    assert v.worst_hinf == max(v.hinf_worst.values()) and v.hinf_worst[v.worst_label] == v.worst_hinf
    # the H2 bound of the objective dominates its true value once in the problem
    assert d.bounds["e_dual"][-1] >= d.history["e_dual"][-1] * (1 - 1e-5)
    # controller_at(k = last) is the final controller
    np.testing.assert_allclose(controller_at(d, len(recs)).kbar(f), d.controller.kbar(f), rtol=1e-10)
    # Eq. 42: K_bar_1 = K_v (1 + K_m z^-1)
    cl = closed_loops_frf(d.controller, f, data.Gv, data.Gm)
    L = data.Gv * d.controller.kbar(f)[0] + data.Gm * d.controller.kbar(f)[1]
    np.testing.assert_allclose(cl["dual"]["S"], 1 / (1 + L), rtol=1e-10)


def test_sequential_design_refuses_a_km_step_that_fails_nyquist():
    """Sequential SISO (Eqs. 57-58) on a small synthetic drive whose K_m step has no certified start:
    its stage-1 solution makes the dual-stage loop fail the Nyquist test on the lines. The old code
    renormalised by that solution and returned a controller whose dual loop had closed-loop pole
    radius 5.44 on the true plants (the test checked the single loop only); the design now refuses
    with the reason, and the K_v step that came before it was certified."""
    from hddlib.datadriven import DataSupportWarning, DesignError

    data, plants, f = _data(3, 200, 60)
    with pytest.raises(DesignError, match="nyquist") as err, pytest.warns(DataSupportWarning):
        design_sequential(data, n_v=8, n_m=8, n_iter=3, weights=_weights(), eta_ym=1e6, eta_uv=1e6, eta_uv_s=1e6,
                          require_data_support=False)
    assert err.value.stage == 1


def test_margins_from_frf_match_a_known_loop():
    f = np.linspace(1, 20000, 20001)
    s = 2j * np.pi * f
    L = (2 * np.pi * 500) ** 2 / (s * (s + 2 * np.pi * 300)) * np.exp(-s * 1e-4)
    m = margins_from_frf(f, L)
    assert isinstance(m, FRFMargins) and isinstance(m.worst, WorstMargins)
    sys = control.tf([(2 * np.pi * 500) ** 2], [1, 2 * np.pi * 300, 0]) * control.tf(*control.pade(1e-4, 8))
    gm, pm, wpc, wgc = control.margin(sys)
    assert m.worst.pm_deg == pytest.approx(pm, abs=0.5)
    assert m.worst.f_pm == pytest.approx(wgc / (2 * np.pi), rel=0.01)
    assert m.worst.gm_db == pytest.approx(20 * np.log10(gm), abs=0.2)
    # the sensitivity peak on the lines, computed independently
    assert m.peak_db[0] == m.worst.peak_db == pytest.approx(float(np.max(20 * np.log10(np.abs(1 / (1 + L))))))
    assert m.worst.plant_peak == m.worst.plant_pm == 0 and type(m.worst.gm_db) is float


def test_km_pointwise_floor_agrees_with_the_design_and_with_k_zero(simo):
    """mu(f) <= the design's own worst dual-stage ratio at f (its K_m value is a candidate); where
    K_m = 0 meets every other bound the floor of the target is -inf; bad input raises."""
    from hddlib.datadriven.strategies import hinf_on_grid, km_pointwise_floor

    d, data, plants, f = simo
    c = d.controller
    W = _weights()
    r = km_pointwise_floor(c.kv(f), f, data.Gv, data.Gm, TS, W, target="d: Tm", n_r=31, n_th=24, extra=c.km(f))
    assert isinstance(r, KmPointwiseFloor) and r.freq_hz.shape == r.mu.shape == r.floor_db.shape == r.k_best.shape
    own = np.array([max(hinf_on_grid(c, f[j:j + 1], data.Gv[:, j:j + 1], data.Gm[:, j:j + 1],
                                     [w for w in W if w.loop == "dual"]).values()) for j in range(f.size)])
    assert np.all(r.mu <= own * (1 + 1e-9))
    assert np.all(r.mu > 0)
    # K_m = 0: the dual loop is the single loop with the design's K_v, whose |S| meets 10 dB here
    s_ok = np.max(np.abs(closed_loops_frf(c, f, data.Gv, data.Gm)["single"]["S"]), axis=0) < 10 ** 0.5
    rr = km_pointwise_floor(c.kv(f), f, data.Gv, data.Gm, TS, [w for w in W if w.label in ("d: S", "d: Tm")],
                            target="d: Tm", n_r=5, n_th=4)
    assert np.all(np.isneginf(rr.floor_db[s_ok]))
    with pytest.raises(ValueError, match="target"):
        km_pointwise_floor(c.kv(f), f, data.Gv, data.Gm, TS, W, target="s: S")
    with pytest.raises(ValueError, match="kv must be"):
        km_pointwise_floor(c.kv(f)[:-1], f, data.Gv, data.Gm, TS, W, target="d: Tm")


def test_chapter_caches_ignore_how_arguments_are_spelled(monkeypatch):
    """design()/chapter_data() of the chapter are cached per process; a positional and a keyword
    spelling of the same arguments must not run the (expensive) computation twice."""
    import hddlib.experiments.bagherieh as BE

    calls = []
    monkeypatch.setattr(BE, "design_simo", lambda data, **kw: calls.append(kw) or ("design", kw["eta_ym"]))
    monkeypatch.setattr(BE, "chapter_data", lambda seed=BE.SEED: SimpleNamespace(data=("data", seed)))
    BE._design_outcome.cache_clear()
    try:
        a = BE.design("SIMO2")
        b = BE.design("SIMO2", "I", seed=BE.SEED)
        c = BE.design("SIMO2", condition="I", weight_set="default")
        assert a is b is c and len(calls) == 1
        assert BE.design("SIMO2", "II") is not a and len(calls) == 2
        with pytest.raises(ValueError, match="weight_set"):
            BE.design("SIMO2", weight_set="tight")
    finally:
        BE._design_outcome.cache_clear()


def test_kv_keeps_a_real_integrator_and_stable_poles(simo):
    """The integral gain of K_v stays >= KI_MIN_FRACTION of K0's (it decayed to ~1e-10 without the
    floor) and the poles of K_v stay inside the certified radius KV_POLE_RADIUS_CHECK (checked on
    the roots, not the grid; the program's rows sit on KV_POLE_RADIUS and an active pole pair may
    drift a few 1e-4 past them between points, which the certificate allows up to the check radius)."""
    from hddlib.datadriven.strategies import (
        KI_MIN_FRACTION,
        KV_POLE_RADIUS,
        KV_POLE_RADIUS_CHECK,
        _integral_gain,
        initial_vcm_controller,
    )

    assert _integral_gain(control.tf([2.0, 0.0], [1.0, -1.0], TS)) == pytest.approx(2.0)
    d, data, plants, f = simo
    c = d.controller
    ki = np.sum(c.kv_num) / np.sum(np.polydiv(c.kv_den, [1.0, -1.0])[0])
    ki0 = _integral_gain(initial_vcm_controller(data.freq_hz, data.Gv, TS))
    assert ki >= KI_MIN_FRACTION * ki0 * (1 - 1e-3)  # met to the solver tolerance (the bug was 1e-9)
    poles = np.roots(np.polydiv(c.kv_den, [1.0, -1.0])[0])
    assert np.all(np.abs(poles) < KV_POLE_RADIUS_CHECK)
    assert KV_POLE_RADIUS < KV_POLE_RADIUS_CHECK < 0.98


def test_stopping_rule_needs_two_small_steps_and_met_constraints():
    from hddlib.datadriven.strategies import stopping_rule

    met, viol = {"ym": 0.0}, {"ym": 0.2}
    J = [5.0, 2.0, 1.5, 1.0004, 1.0]
    assert not stopping_rule(J, [{}, {}, met, met, met])  # 1.5 -> 1.0004 is a large step
    J = [5.0, 2.0, 1.0008, 1.0004, 1.0]
    assert stopping_rule(J, [{}, {}, met, met, met])
    assert not stopping_rule(J, [{}, {}, met, met, viol])  # an H2 constraint still violated
    assert not stopping_rule(J[:3], [{}, {}, met])  # needs stage 3 twice
    with pytest.raises(ValueError, match="rtol"):
        stopping_rule(J, [{}] * 5, rtol=0.0)


def test_design_stops_when_the_rule_holds_and_reports_it():
    """A loose tolerance stops the iteration early (the loop really ends, fewer records than the
    maximum), and the last iterations satisfy the rule; without stop_rtol it runs n_iter."""
    from hddlib.datadriven import DataSupportWarning
    from hddlib.datadriven.strategies import stopping_rule

    data, plants, f = _data()
    kw = dict(n=6, weights=_weights(), eta_ym=1e6, eta_uv=1e6, eta_uv_s=1e6, require_data_support=False)
    with pytest.warns(DataSupportWarning):
        d = design_simo(data, n_iter=12, stop_rtol=0.05, **kw)
    recs = d.results[0].records
    assert 4 <= len(recs) < 12 and d.params["converged"]
    J = [r.h2["e_dual"] for r in recs]
    assert stopping_rule(J, [r.slacks for r in recs], 0.05)
    assert len(recs) == 4  # the first iteration at which the rule can hold here


def test_run_keeps_certified_iterates_when_a_pole_condition_fails(monkeypatch):
    """With the stopping rule, a certificate failure of a controller-only condition after three
    certified iterations ends the iteration with those iterates (and says why); other failures,
    or the same failure without the stopping rule, still raise."""
    from hddlib.datadriven import DesignError
    from hddlib.datadriven import strategies as st

    prob = SimpleNamespace(objective=SimpleNamespace(name="e"), n_iter=10)

    def fake(status, n_ok):
        def run(problem, callback=None):
            for k in range(1, n_ok + 1):
                callback(SimpleNamespace(k=k, h2={"e": 10.0 / k}, slacks={}))
            raise DesignError("certificate", status, n_ok + 1, 3)
        return run

    monkeypatch.setattr(st, "run_mixed", fake("Solved; failed check: ctrl:K_v poles", 4))
    res, why = st._run(prob, 1e-3, None)
    assert len(res.records) == 4 and "ctrl:K_v poles" in why
    with pytest.raises(DesignError):
        st._run(prob, None, None)
    monkeypatch.setattr(st, "run_mixed", fake("Solved; failed check: hinf", 4))
    with pytest.raises(DesignError):
        st._run(prob, 1e-3, None)
    monkeypatch.setattr(st, "run_mixed", fake("Solved; failed check: ctrl:K_v poles", 2))
    with pytest.raises(DesignError):
        st._run(prob, 1e-3, None)


def test_speedup_subsample_supports_the_design_order():
    """reproduce()'s LMI comparison subsamples the chapter's 200 design lines; the subsample must pass
    the order-25 design's entry check (every 8th line, 25 of them, did not: reproduce all failed)."""
    import inspect

    from hddlib.datadriven.benchmark import speedup_vs_lmi, subsample
    from hddlib.datadriven.strategies import simo_problem

    data, _, _ = _data(n_plants=2, n_f=200, n_s=63)
    sig = inspect.signature(speedup_vs_lmi).parameters
    small = subsample(data, sig["n_plants"].default, sig["step"].default)
    assert small.freq_hz.size >= 26
    simo_problem(small, n=25)
    with pytest.raises(ValueError, match="needs at least 26 design frequencies"):
        simo_problem(subsample(data, 2, 8), n=25)


def test_speedup_vs_lmi_returns_typed_records(monkeypatch):
    """compare_stage2 / speedup_vs_lmi give a Stage2Comparison of typed solves; the LMI solve (a
    minute with cvxpy) is replaced by a fixed record, so the speed-up is checked by hand."""
    from hddlib.datadriven import benchmark as B

    data, _, _ = _data(n_plants=2, n_f=200, n_s=63)
    fake = B.LMISolve("optimal", 0.5, 1.0, 0.5, 2.0, 10, 7)
    monkeypatch.setattr(B, "_lmi_solve", lambda *a: fake)
    r = B.speedup_vs_lmi(data)
    assert isinstance(r, B.Stage2Comparison) and r.lmi is fake
    assert isinstance(r.ours, B.Stage2Solve) and isinstance(r.ours_all_cones, B.Stage2Solve)
    assert r.ours.status == "Solved" and r.ours.seconds > 0 and r.ours.n_cones <= r.ours_all_cones.n_cones
    assert r.lmi_total == 3.0 and r.speedup == 3.0 / r.ours.seconds
    assert r.note.startswith("stage-2 SIMO solve, 2 plants x 50+") and "LMI (cvxpy+Clarabel) 3 s" in r.note


def test_design_error_survives_pickling():
    """Designs (or the DesignError a scenario ends with) come back from worker processes."""
    import pickle

    from hddlib.datadriven import DesignError

    e = DesignError("iteration 3 (stage 3) failed", "NumericalError", 3, 3)
    f = pickle.loads(pickle.dumps(e))
    assert (type(f), str(f), f.status, f.iteration, f.stage) == (DesignError, str(e), "NumericalError", 3, 3)


def test_precompute_designs_checks_keys_and_fills_the_cache(monkeypatch):
    import hddlib.experiments.bagherieh as BE

    with pytest.raises(ValueError, match="unknown scenario"):
        BE.precompute_designs([("SIMO9", "I", "default")])
    with pytest.raises(ValueError, match="condition"):
        BE.precompute_designs([("SIMO1", "III", "default")])
    with pytest.raises(ValueError, match="weight_set"):
        BE.precompute_designs([("SIMO1", "I", "tight")])
    with pytest.raises(ValueError, match="workers"):
        BE.precompute_designs([("SIMO1", "I", "default")], workers=0)

    def fake(*key):
        return BE.DesignOutcome(*key, True, ("design", key), "feasible", None, None, None, None)

    monkeypatch.setattr(BE, "_design_outcome", fake)
    monkeypatch.setattr(BE, "_GIVEN", {})
    out = BE.precompute_designs([("SIMO2", "II", "default"), ("SIMO2", "II", "default")], workers=1)
    assert list(out) == [("SIMO2", "II", "default")]
    assert BE.design("SIMO2", "II") == ("design", ("SIMO2", "II", "default", BE.SEED))
    assert BE.precompute_designs([("SIMO2", "II", "default")], workers=2) == {}  # already known: skipped


@pytest.mark.slow
def test_speedup_subsample_of_the_chapter_passes_the_nyquist_test_on_its_lines():
    """reproduce bagherieh's LMI comparison runs the design's first iteration on its subsample of the
    chapter's data: the initial controller must pass the Nyquist test on the subsample's lines. With
    every 7th line (the old default) it did not: the winding number is not determined between 10
    and 680 Hz, and `reproduce bagherieh` failed at its last metric."""
    import inspect

    from hddlib.datadriven.benchmark import speedup_vs_lmi, subsample
    from hddlib.datadriven.iterations import _check_initial
    from hddlib.datadriven.strategies import simo_problem
    from hddlib.experiments.bagherieh import chapter_data

    data = chapter_data().data
    sig = inspect.signature(speedup_vs_lmi).parameters
    prob, _ = simo_problem(subsample(data, sig["n_plants"].default, sig["step"].default), n=25, n_iter=2)
    _check_initial(prob)
    old, _ = simo_problem(subsample(data, 2, 7), n=25, n_iter=2)
    with pytest.raises(ValueError, match="winding number not determined"):
        _check_initial(old)
