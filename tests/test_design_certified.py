"""Issue 24 part B: the designs never hand back an uncertified loop (and issue 25: strict solver).

Small synthetic VCM families (rigid body, two lightly damped modes, 10 us delay) on a few hundred
lines: every test runs in seconds.
"""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest

from hddlib import lti
from hddlib.datadriven import (
    DataSupportError,
    DataSupportWarning,
    DesignError,
    check_data_support,
    design_single_stage,
    initial_controller,
    margins_from_frf,
    nyquist_lines,
    verify_single_stage,
)
from hddlib.datadriven.grids import NyquistWarning, nyquist_on_lines
from hddlib.datadriven.iterations import DesignStoppedWarning, MixedProblem
from hddlib.datadriven.single_stage import _k_values, single_stage_problem
from hddlib.datadriven.strategies import _closed_loop_poles
from hddlib.frequency import FRFData, evaluate, log_grid
from hddlib.hardware.models import ModalModel, c2d_zoh_delay
from hddlib.hardware.vcm44k import TS


def _family(n=4, seed=1, zeta=0.01):
    """Rigid body + modes at 5.2 and 9.8 kHz (damping ``zeta``), 10 us delay, 5 % spread."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        a = 1 + 0.05 * rng.standard_normal()
        m = ModalModel([0.0, 5200.0 * a, 9800.0 * a], [0.0, zeta, zeta], 4e9 * np.array([1.0, -0.6, 0.4]) * a)
        out.append(c2d_zoh_delay(m.ss(), TS, 10e-6))
    return out


def _frf(plants, f):
    return FRFData(f, np.array([evaluate(p, f) for p in plants]), Ts=TS)


def _supported_lines(plants, n=100):
    """Log lines plus lines to Nyquist, densified where check_data_support asks (as a user would)."""
    f = np.union1d(log_grid(30.0, 21000.0, n), nyquist_lines(21000.0, TS))
    for _ in range(4):
        s = check_data_support(f, _frf(plants, f).response, TS, action="report")
        if s.ok:
            break
        f = np.union1d(f, s.suggested_freq_hz)
    return f


@pytest.fixture(scope="module")
def fam():
    plants = _family()
    frf = _frf(plants, _supported_lines(plants))
    assert check_data_support(frf.freq_hz, frf.response, TS, action="report").ok
    return plants, frf


def _radius(P, K):
    return float(np.max(np.abs(_closed_loop_poles(control.ss(P), control.ss(K)))))


# --------------------------------------------------------------------------- the Nyquist test
def test_nyquist_on_lines_agrees_with_the_eigenvalues(fam):
    """Gains of the initial controller from conditionally unstable (0.1) to unstable (3, 30) and
    a sign flip: the winding count on the lines gives the eigenvalue verdict of every loop."""
    plants, frf = fam
    K0 = initial_controller(frf)
    f = frf.freq_hz
    for g in (0.1, 1.0, 3.0, 30.0, -1.0):
        K = g * K0
        for i, P in enumerate(plants):
            r = nyquist_on_lines(f, frf.response[i] * _k_values(K, f, TS), control.ss(K).poles())
            assert r.determined, r.reason
            assert r.ok == (_radius(P, K) < 1), (g, i, r.describe())


def test_nyquist_counts_unstable_controller_poles():
    """A stable plant and an unstable controller that stabilises it: the loop must encircle -1
    once counter-clockwise (P = 1 controller pole outside); the same winding with the pole not
    counted is refused."""
    Ts = 1e-3
    P = control.tf([0.5], [1.0, -0.5], Ts)
    K = control.tf([4.0, -1.5], [1.0, -1.5], Ts)  # pole at 1.5; closed-loop poles both at 0
    assert _radius(P, K) < 1 and np.max(np.abs(control.ss(K).poles())) > 1
    f = np.linspace(0.1, 499.9, 2000)
    L = lti.freqresp(P * K, f)
    r = nyquist_on_lines(f, L, control.ss(K).poles())
    assert r.determined and r.required == 1 and r.winding == 1 and r.ok
    assert not nyquist_on_lines(f, L, []).ok


def test_nyquist_says_undetermined_when_lines_skip_the_phase():
    """A resonance carried by one line near crossover (|L| = 3 there, -1 close by): the phase of
    1 + L jumps by more than NYQUIST_MAX_STEP_DEG between two lines, and the verdict is 'not
    determined', not a guess."""
    Ts = 1e-4
    f = np.linspace(20.0, 4990.0, 200)
    L = lti.freqresp(control.tf([0.3], [1.0, -1.0], Ts), f)
    L[150] = 3.0 * np.exp(-1j * np.radians(150.0))
    r = nyquist_on_lines(f, L, [])
    assert not r.determined and not r.ok and "turns by" in r.reason


# --------------------------------------------------------------------------- iterates certified
def test_stage1_retry_never_normalises_by_a_destabilising_solution():
    """Issue 24 B: order 2, bounds |S|, |T| <= 6 dB. Stage 1 ends with a non-positive margin and
    the retry used to renormalise by that solution, which destabilises every plant; the design
    came back 'Solved' with closed-loop radius 1.32 and no warning. Now the uncertified solution
    is refused and the error names the Nyquist test."""
    plants = _family(4, seed=1, zeta=0.01)
    frf = _frf(plants, _supported_lines(plants))
    try:
        d = design_single_stage(frf, 2, noise_psd=1e-4, n_iter=3)
    except DesignError as e:
        assert e.stage == 1 and "nyquist" in e.status and "Nyquist" in str(e)
        return
    assert max(_radius(P, d.controller) for P in plants) < 1  # a returned controller is stable


def test_every_iterate_is_certified_by_nyquist(fam):
    """Each kept iterate carries its Nyquist verdicts (one per plant, winding = controller poles
    outside = 0), and its controller is stable on the true plants."""
    plants, frf = fam
    d = design_single_stage(frf, 6, bounds_db={"S": 6.0, "T": 6.0, "KS": 60.0}, noise_psd=1e-4, n_iter=4)
    for rec in d.result.records:
        res = rec.nyquist["single"]
        assert len(res) == len(plants) and all(r.ok for r in res)
    assert max(_radius(P, d.controller) for P in plants) < 1


def test_destabilising_K0_refused_before_iterating(fam):
    """The problem-level check (run_mixed): a problem built with a destabilising initial
    controller is refused before any solve, naming K0."""
    from hddlib.datadriven import run_mixed

    plants, frf = fam
    K0 = initial_controller(frf)
    prob, _, _ = single_stage_problem(frf, 4, noise_psd=1e-4, K0=K0, n_iter=1)
    prob.init_poles = {"single": control.ss(30 * K0).poles()}
    prob.Z0 = np.stack([30 * _k_values(K0, prob.freq_hz, TS), np.ones(prob.freq_hz.size, complex)])
    with pytest.raises(ValueError, match=r"initial controller K0 does not stabilise.*Nyquist"):
        run_mixed(prob)


def test_failure_after_certified_iterations_returns_the_last_certified(fam, monkeypatch):
    """Issue 24 B: a design that fails at iteration k > 1 returns the last certified iterate
    with a DesignStoppedWarning and report.stop_reason (it raised DesignError and returned
    nothing)."""
    from hddlib.datadriven import conic

    plants, frf = fam
    real = conic.ConicProgram.solve
    calls = []

    def failing(self, *a, **kw):
        calls.append(1)
        if len(calls) >= 4:
            raise DesignError("the solver failed", "NumericalError")
        return real(self, *a, **kw)

    monkeypatch.setattr(conic.ConicProgram, "solve", failing)
    with pytest.warns(DesignStoppedWarning, match="last certified iterate"):
        d = design_single_stage(frf, 6, bounds_db={"S": 6.0, "T": 6.0, "KS": 60.0}, noise_psd=1e-4, n_iter=6)
    rep = d.report
    assert 1 <= len(rep.iterations) < 6 and rep.stop_reason and "NumericalError" in rep.stop_reason
    assert "stopped early" in rep.summary()
    assert d.result.stop_reason == rep.stop_reason
    assert max(_radius(P, d.controller) for P in plants) < 1


# --------------------------------------------------------------------------- data support
def test_failed_data_support_refuses_unless_opted_out():
    plants = _family(3, seed=2)
    coarse = _frf(plants, log_grid(30.0, 18000.0, 120))
    assert not check_data_support(coarse.freq_hz, coarse.response, TS, action="report").ok
    with pytest.raises(DataSupportError, match="require_data_support=False") as ei:
        design_single_stage(coarse, 4, noise_psd=1e-4, n_iter=2)
    assert "check_data_support" in str(ei.value)
    with pytest.warns(DataSupportWarning):
        d = design_single_stage(coarse, 6, bounds_db={"S": 6.0, "T": 6.0, "KS": 60.0}, noise_psd=1e-4, n_iter=2,
                                require_data_support=False)
    assert "DATA SUPPORT CHECK FAILED" in d.report.summary()
    with pytest.raises(TypeError, match="require_data_support"):
        design_single_stage(coarse, 4, noise_psd=1e-4, require_data_support="no")


# --------------------------------------------------------------------------- objectives named
def test_unbounded_objective_named_before_solving(fam):
    plants, frf = fam
    with pytest.raises(ValueError, match=r"unbounded.*noise_psd.*'KS'.*u_var_max"):
        design_single_stage(frf, 4, bounds_db={"S": 6.0, "T": 6.0})
    for lvl in (0.0, -3.0, -10.0):  # Bode's sensitivity integral
        with pytest.raises(ValueError, match=r"bounds_db\['S'\].*infeasible.*Bode"):
            design_single_stage(frf, 4, bounds_db={"S": lvl, "T": 6.0}, noise_psd=1e-4, n_iter=1)


# --------------------------------------------------------------------------- strict solver (issue 25)
def test_strict_lifted_solver_reachable_from_the_problem(fam):
    plants, frf = fam
    d = design_single_stage(frf, 4, bounds_db={"S": 6.0, "T": 6.0, "KS": 60.0}, noise_psd=1e-4, n_iter=3,
                            solver="lifted")
    assert {r.info.solver for r in d.result.records} == {"lifted-ipm"} and d.result.fallbacks == 0
    assert d.problem.solver == "lifted"
    with pytest.raises(ValueError, match="'lifted'"):
        MixedProblem(d.problem.freq_hz, TS, d.problem.BZ, d.problem.coef_channel, d.problem.loops, d.problem.hinf,
                     d.problem.objective, solver="mosek")


# --------------------------------------------------------------------------- margins and verification
def _loops():
    Ts = 1e-3
    return [control.tf([1.0, 1.0], [1, -1.8, 0.81], Ts),           # unstable loop: PM < 0, GM < 0 dB
            control.tf([0.5], [1.0, -1.0], Ts),                     # integrator, stable
            control.tf([0.2, 0.1], [1.0, -1.2, 0.36], Ts),          # stable, two crossovers
            control.tf([2.0], [1.0, -0.5, 0.0], Ts) * 0.3]          # phase crossover below 1


def test_margins_from_frf_follow_python_control():
    """python-control's sign conventions on dense lines (it reported PM +2.24 deg on an unstable
    loop where python-control gives -2.24, and GM = inf where it is negative in dB)."""
    f = np.linspace(0.05, 499.95, 40000)
    for L in _loops():
        gm, pm, _, wpc, wgc = control.stability_margins(L)[:5]
        m = margins_from_frf(f, lti.freqresp(L, f)[None])
        w = m.worst
        assert m.label == "on the measured lines" and w.label == "on the measured lines"
        if np.isfinite(pm):
            assert w.pm_deg == pytest.approx(pm, abs=0.05)
            assert w.f_pm == pytest.approx(wgc / (2 * np.pi), rel=1e-3)
        if np.isfinite(gm) and gm > 0:
            assert w.gm_db == pytest.approx(20 * np.log10(gm), abs=0.01)
        else:
            assert w.gm_db == np.inf
        assert len(m.gain_crossovers_hz[0]) >= (1 if np.isfinite(pm) else 0)
    # the unstable one: negative PM and negative-dB GM
    w = margins_from_frf(f, lti.freqresp(_loops()[0], f)[None]).worst
    assert w.pm_deg < 0 and w.gm_db < 0
    assert "on the measured lines" in margins_from_frf.__doc__


def test_verify_single_stage_exact_peaks_and_nyquist(fam):
    """Models: exact peaks over the whole circle (never below a dense grid's), exact margins; data:
    the Nyquist verdict per plant, and a warning when a loop that looks fine on the lines fails it."""
    plants, frf = fam
    K0 = initial_controller(frf)
    v = verify_single_stage(K0, plants, bounds_db={"S": 6.0}, n_dense=4000)
    S_peak = max(lti.peak_gain(control.feedback(1, control.ss(P) * control.ss(K0))).value for P in plants)
    assert v.peaks_db["S"] == pytest.approx(20 * np.log10(S_peak), abs=1e-6)
    assert v.hinf_method["S"] == "exact" and v.stable and v.nyquist_ok
    m0 = lti.margins(control.ss(plants[0]) * control.ss(K0))
    assert v.margins.pm_deg[0] == pytest.approx(m0.pm_deg, abs=1e-9)
    assert v.margins.label == v.margins.worst.label == "exact (models)"
    vd = verify_single_stage(K0, frf)
    assert vd.nyquist_ok and vd.margins.label == "on the measured lines" and vd.on_measured_lines
    # the Nyquist test and the eigenvalues agree on the dense model lines, whatever the gain
    for g in (0.1, 1.0, 3.0):
        vg = verify_single_stage(g * K0, plants, n_dense=4000)
        assert vg.nyquist_ok == vg.stable, g


def test_verify_single_stage_warns_when_fine_margins_hide_a_failed_nyquist():
    """A loop whose every crossover on the lines has positive margins, but whose 1 + L turns by
    more than 90 deg between two lines (a resonance carried by one line, |L| = 5 there): the
    lines do not show it stable, and verify_single_stage says so (it printed the margins only)."""
    Ts = 1e-4
    f = np.linspace(20.0, 4990.0, 200)
    L = lti.freqresp(control.tf([0.3], [1.0, -1.0], Ts), f)
    j = 150
    L[j] = 5.0 * np.exp(-2j * np.pi / 3)
    K = control.tf([1.0], [1.0], Ts)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        v = verify_single_stage(K, FRFData(f, L[None], Ts))
    w = v.margins.worst
    assert w.gm_db > 0 and w.pm_deg > 0
    assert not v.nyquist_ok and not v.nyquist[0].determined
    assert any(issubclass(c.category, NyquistWarning) and "Nyquist" in str(c.message) for c in caught)
