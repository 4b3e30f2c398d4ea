"""Sensitivity-decoupling strategies on a small synthetic dual-stage drive (fast)."""

from __future__ import annotations

from types import SimpleNamespace

import control
import numpy as np
import pytest

from hddlib.datadriven import DualStageData, HinfSpec, design_sequential, design_simo, margins_from_frf
from hddlib.datadriven.strategies import VCM_UNIT, closed_loops_frf, controller_at, verify_design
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


@pytest.fixture(scope="module")
def simo():
    data, plants, f = _data()
    d = design_simo(data, n=6, n_iter=4, weights=_weights(), eta_ym=1e6, eta_uv=1e6)
    return d, data, plants, f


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
    assert max(v["max_pole_radius"].values()) < 1
    # the H2 bound of the objective dominates its true value once in the problem
    assert d.bounds["e_dual"][-1] >= d.history["e_dual"][-1] * (1 - 1e-5)
    # controller_at(k = last) is the final controller
    np.testing.assert_allclose(controller_at(d, len(recs)).kbar(f), d.controller.kbar(f), rtol=1e-10)
    # Eq. 42: K_bar_1 = K_v (1 + K_m z^-1)
    cl = closed_loops_frf(d.controller, f, data.Gv, data.Gm)
    L = data.Gv * d.controller.kbar(f)[0] + data.Gm * d.controller.kbar(f)[1]
    np.testing.assert_allclose(cl["dual"]["S"], 1 / (1 + L), rtol=1e-10)


def test_sequential_design_runs_meets_grid_constraints_and_kv_loop_is_stable():
    """Sequential SISO (Eqs. 57-58). On this small synthetic drive the K_v step is stable with the
    true model; the dual loop meets its constraints on the data grid (its true-model check is left
    to verify_design, which the chapter reports for every design)."""
    data, plants, f = _data(2, 200, 60)
    d = design_sequential(data, n_v=8, n_m=8, n_iter=3, weights=_weights(), eta_ym=1e6, eta_uv=1e6, eta_uv_s=1e6)
    assert len(d.results) == 2 and all(len(r.records) == 3 for r in d.results)
    assert all(max(r.hinf_worst.values()) <= 1 + 1e-5 for res in d.results for r in res.records)
    v = verify_design(d, plants, f, weights=_weights())
    assert v["max_pole_radius"]["single"] < 1
    assert np.max(np.abs(np.roots(d.controller.km_den))) < 1  # K_m kept stable


def test_margins_from_frf_match_a_known_loop():
    f = np.linspace(1, 20000, 20001)
    s = 2j * np.pi * f
    L = (2 * np.pi * 500) ** 2 / (s * (s + 2 * np.pi * 300)) * np.exp(-s * 1e-4)
    m = margins_from_frf(f, L)
    sys = control.tf([(2 * np.pi * 500) ** 2], [1, 2 * np.pi * 300, 0]) * control.tf(*control.pade(1e-4, 8))
    gm, pm, wpc, wgc = control.margin(sys)
    assert m["worst"]["pm_deg"] == pytest.approx(pm, abs=0.5)
    assert m["worst"]["f_pm"] == pytest.approx(wgc / (2 * np.pi), rel=0.01)
    assert m["worst"]["gm_db"] == pytest.approx(20 * np.log10(gm), abs=0.2)
