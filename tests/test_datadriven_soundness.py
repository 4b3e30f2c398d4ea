"""Soundness of the mixed iteration (issue 11 point 1, issue 14 point 3): scale invariance, a
degenerate (unbounded-gain) iterate rejected, every iterate re-checked against its own conditions,
and the controller-only pole-radius condition held by every returned controller."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hddlib.datadriven import DesignError, HinfSpec, Loop, run_mixed
from hddlib.datadriven.factorizations import factorize_stable
from hddlib.datadriven.iterations import certify_iterate, certify_result


def _weights(u_scale=1.0, u_level=10 ** (-20 / 20)):
    return [HinfSpec("l", "S", lambda x: np.full(np.shape(x), 10 ** (-8 / 20)), "S"),
            HinfSpec("l", "U_r_u0", lambda x: np.full(np.shape(x), u_level * u_scale), "U")]


def _scaled(siso_toy, prob, s):
    """The same physical problem with the plant in units ``s`` times smaller: G x s, K0 / s."""
    f = prob.freq_hz
    G = np.array([siso_toy.plant_frf(f, seed=k) for k in range(3)])
    lp = prob.loops["l"]
    X0, Y0 = prob.init["l"]
    return dataclasses.replace(prob, loops={"l": Loop("l", factorize_stable(f, G * s, siso_toy.TS), lp.AX, lp.AY)},
                               init={"l": (X0 / s, Y0)})


@pytest.mark.parametrize("s", [1e12, 1e-9])
def test_badly_scaled_data_give_the_same_design_mapped_back(s, siso_toy):
    """Issue 11.1: FRFs x s with K0 / s (and the control-signal weight x s, the same physical
    bound) is the same design problem; the result must be the same controller, X scaled by 1/s.
    Before the lifting rows were scaled, x1e12 gave another design that broke its U bound (1.19)."""
    f = siso_toy.grid()
    p0, par = siso_toy.problem(f, _weights(), n_iter=3)
    p1, _ = siso_toy.problem(f, _weights(u_scale=s), n_iter=3)
    r0, r1 = run_mixed(p0), run_mixed(_scaled(siso_toy, p1, s))
    for a, b in zip(r0.records, r1.records):
        assert b.h2["e"] == pytest.approx(a.h2["e"], rel=1e-3)
        for lab in a.hinf_worst:
            assert b.hinf_worst[lab] == pytest.approx(a.hinf_worst[lab], rel=1e-3, abs=1e-4)
            assert b.hinf_worst[lab] <= 1.0
    qx0, qy0 = par.split(r0.rho)
    qx1, qy1 = par.split(r1.rho)
    np.testing.assert_allclose(qx1 * s, qx0, rtol=2e-3, atol=2e-3 * np.max(np.abs(qx0)))
    np.testing.assert_allclose(qy1, qy0, rtol=2e-3, atol=2e-3 * np.max(np.abs(qy0)))


def test_issue11_case_returns_a_stable_design_or_raises(siso_toy):
    """The reported case: plant x1e12, K0 / 1e12, the control weight left as it was (so that bound
    is vacuous). Previously 'Solved' with h2 ~ 1e-100 and true closed-loop poles at radius 1e51.
    Now every returned iterate has a stable true closed loop; the iteration that would let Y vanish
    raises DesignError naming the failed check."""
    f = siso_toy.grid()
    prob, par = siso_toy.problem(f, _weights(), n_iter=8)
    seen = []
    with pytest.raises(DesignError) as ei:
        run_mixed(_scaled(siso_toy, prob, 1e12), callback=seen.append)
    assert "degenerate" in ei.value.status and "Solved" in ei.value.status
    assert ei.value.iteration is not None and len(seen) >= 3
    for rec in seen:  # true closed loops of the returned iterates: char. poly (1 - p w) qy + g w qx
        qx, qy = par.split(rec.rho)
        for k in range(3):
            rng = np.random.default_rng(k)
            g = 0.1 * (1 + 0.1 * rng.standard_normal()) * 1e12
            p = min(0.95, 0.9 * (1 + 0.02 * rng.standard_normal()))
            c = np.polynomial.polynomial.polyadd(np.polynomial.polynomial.polymul([1.0, -p], qy),
                                                 np.polynomial.polynomial.polymul([0.0, g], qx[0]))
            w = np.polynomial.polynomial.polyroots(c)
            assert np.all(np.abs(w) > 1.0), f"iteration {rec.k}: closed-loop pole outside the unit circle"


def _stab_problem(siso_toy, radius, n_iter=4):
    """The SISO problem with the controller-only condition 'poles of K = X/Y inside ``radius``'."""
    from hddlib.datadriven.strategies import _kv_conditions

    f = siso_toy.grid()
    prob, par = siso_toy.problem(f, _weights(), n_iter=n_iter)
    rows = _kv_conditions(par, siso_toy.TS, {1: 1.0}, x1_block=0, radius=radius)[:1]
    dense = _kv_conditions(par, siso_toy.TS, {1: 1.0}, x1_block=0, n_pts=20001, radius=radius)[:1]
    return dataclasses.replace(prob, ctrl_stab=rows, ctrl_stab_dense=dense), par


def test_stated_pole_radius_holds_for_every_returned_controller(siso_toy):
    """Issue 14.3: the controller-only condition (roots of q_y inside the stated radius) holds for
    every iterate, re-checked after each solve, and certify_result accepts the result."""
    radius = 0.5
    prob, par = _stab_problem(siso_toy, radius)
    res = run_mixed(prob)
    for rec in res.records:
        _, qy = par.split(rec.rho)
        assert np.max(np.abs(np.roots(qy))) < radius + 1e-9
    certify_result(res)


def test_certify_rejects_a_controller_past_its_radius_and_broken_bounds(siso_toy):
    """A tampered iterate (roots of q_y outside the stated circle; an H-infinity ratio above 1;
    a Y that vanished) fails re-evaluation with the check named."""
    prob, par = _stab_problem(siso_toy, 0.5, n_iter=2)
    res = run_mixed(prob)
    rec = res.records[-1]
    assert certify_iterate(prob, rec) == []
    qx, qy = par.split(rec.rho)
    # q_y(z^-1) = sum_j c_j z^-j has the z-roots of np.roots(c): put one at 0.9, outside 0.5
    bad_qy = qy[0] * np.poly([0.9, 0.2, 0.1, 0.0][: qy.size - 1])
    bad = dataclasses.replace(rec, rho=np.concatenate([qx[0], bad_qy]))
    names = [n for n, _ in certify_iterate(prob, bad)]
    assert "ctrl:K_v poles" in names
    hot = dataclasses.replace(rec, hinf_worst={k: 1.01 for k in rec.hinf_worst})
    assert "hinf" in [n for n, _ in certify_iterate(prob, hot)]
    flat = dataclasses.replace(rec, rho=np.concatenate([qx[0], 1e-9 * qy]))
    assert "degenerate" in [n for n, _ in certify_iterate(prob, flat)]
    tampered = dataclasses.replace(res, records=[*res.records[:-1], bad])
    with pytest.raises(DesignError) as ei:
        certify_result(tampered)
    assert "ctrl:K_v poles" in ei.value.status and ei.value.iteration == rec.k


def test_certify_finds_a_root_just_outside_between_dense_points(siso_toy):
    """Issue 14.3, the leak: a root pair 1e-5 outside the stated circle at an angle between two of
    the 20001 dense points keeps Re(q_prev* q) > 0 at every point; the root check still finds it."""
    prob, par = _stab_problem(siso_toy, 0.5, n_iter=1)
    res = run_mixed(prob)
    rec = res.records[-1]
    qx, qy = par.split(rec.rho)
    th = (7000.5) * np.pi / 20000  # half-way between dense points 7000 and 7001
    zr = 0.5 * (1 + 1e-5) * np.exp(1j * th)
    c = np.real(np.poly([zr, np.conj(zr), 0.1, 0.0][: qy.size - 1]))
    bad = dataclasses.replace(rec, rho=np.concatenate([qx[0], c]))
    Bd = prob.ctrl_stab_dense[0][1]
    q = Bd @ bad.rho
    assert np.all(np.abs(q) > 0)  # no sample is at the root
    failed = dict(certify_iterate(prob, bad))
    assert "ctrl:K_v poles" in failed and "outside the stated circle" in failed["ctrl:K_v poles"]
