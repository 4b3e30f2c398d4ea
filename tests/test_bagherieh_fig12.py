"""Fig. 12 of Bagherieh & Horowitz: the reduced compensators, their pole-zero pair rule and their
certificate on the true models (hddlib.lti)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from hddlib import lti
from hddlib.reduction import PAIR_REL_CHANGE, balanced_truncation, cancel_pole_zero_pairs

TS = 1.0 / 50400


def _base():
    """A stable third-order discrete system with a resonance, a real pole and two zeros."""
    return (control.tf([1.0, -0.3], [1.0, -1.2, 0.72], TS) * control.tf([0.5, 0.0], [1.0, -0.5], TS))


def _with_pair(p: float, q: float):
    return _base() * control.tf([1.0, -q], [1.0, -p], TS)


def _grid():
    return np.linspace(0.0, 0.5 / TS * (1 - 1e-9), 20001)


def test_a_near_cancelling_pair_is_removed_and_the_response_kept():
    p = -0.99995
    q = p - 1.3e-7                  # the pair of the SIMO4 reduced K_v, |p - q|/(1 - |p|) = 2.6e-3
    c = abs(p - q) / (1 - abs(p))
    sys = _with_pair(p, q)
    red, pairs = cancel_pole_zero_pairs(sys)
    assert red.nstates == 3 and len(pairs) == 1
    assert pairs[0][0] == pytest.approx(p, abs=1e-9) and pairs[0][2] == pytest.approx(c, rel=1e-3)
    f = _grid()
    H, Hr = lti.freqresp(sys, f).ravel(), lti.freqresp(red, f).ravel()
    # the stated bound: at most 2 c/(1 - c) anywhere on the circle, DC exact
    assert np.max(np.abs(Hr / H - 1)) <= 2 * c / (1 - c)
    assert Hr[0] == pytest.approx(H[0], rel=1e-12)
    # the reduced system is the system without the pair (up to the DC rescaling by f(1))
    Hb = lti.freqresp(_base(), f).ravel()
    np.testing.assert_allclose(Hr, Hb * (1 - q) / (1 - p), rtol=1e-9)
    assert lti.pole_radius(red) < 0.9


def test_the_threshold_is_the_stated_rule_on_both_sides():
    p = 0.9
    below = _with_pair(p, p + 0.99 * PAIR_REL_CHANGE * (1 - p))
    above = _with_pair(p, p + 1.01 * PAIR_REL_CHANGE * (1 - p))
    assert len(cancel_pole_zero_pairs(below)[1]) == 1
    red, pairs = cancel_pole_zero_pairs(above)
    assert pairs == [] and red.nstates == 4
    # a looser rule cancels it; without a pair the system comes back unchanged
    assert len(cancel_pole_zero_pairs(above, rel_change=0.02)[1]) == 1
    f = _grid()
    base, got = _base(), cancel_pole_zero_pairs(_base())
    assert got[1] == [] and got[0].nstates == 3
    np.testing.assert_allclose(lti.freqresp(got[0], f), lti.freqresp(base, f), rtol=1e-12)


def test_complex_pairs_go_with_their_conjugates():
    p, q = 0.95 * np.exp(0.4j), 0.95 * np.exp(0.4j) + 2e-5
    pair = control.tf(np.real(np.poly([q, np.conj(q)])), np.real(np.poly([p, np.conj(p)])), TS)
    sys = _base() * pair
    red, pairs = cancel_pole_zero_pairs(sys)
    assert len(pairs) == 2 and red.nstates == 3
    assert {round(pp.imag, 6) for pp, _, _ in pairs} == {round(p.imag, 6), round(-p.imag, 6)}
    np.testing.assert_allclose(np.sort_complex(red.poles()), np.sort_complex(_base().poles()), atol=1e-8)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="discrete"):
        cancel_pole_zero_pairs(control.tf([1.0], [1.0, 1.0]))
    with pytest.raises(ValueError, match="rel_change"):
        cancel_pole_zero_pairs(_base(), rel_change=1.5)
    with pytest.raises(TypeError, match="rel_change"):
        cancel_pole_zero_pairs(_base(), rel_change="1%")
    with pytest.raises(ValueError, match="stable"):
        cancel_pole_zero_pairs(control.tf([1.0], [1.0, -1.01], TS))
    with pytest.raises(ValueError, match="SISO"):
        cancel_pole_zero_pairs(control.ss(np.diag([0.5, 0.2]), np.eye(2), np.eye(2), np.zeros((2, 2)), TS))
    with pytest.raises(TypeError, match="StateSpace"):
        cancel_pole_zero_pairs([1.0, 2.0])


@pytest.mark.slow
def test_simo4_reduction_is_certified_on_the_true_models():
    """Issue 24 C: the 16-state DC-matched truncation of SIMO4's K_v keeps a pole-zero pair at
    z = -0.99995 (outside the K_v pole circle of the design, a closed-loop pole at radius
    0.99995); the rule removes it, and the certificate then shows the real loss: a closed-loop
    pole pair near 685 Hz just inside the circle, |S| far above the 10 dB bound, where the
    full-order controller meets it."""
    import hddlib.experiments.bagherieh as BE
    from hddlib.datadriven.strategies import KV_POLE_RADIUS_CHECK

    d = BE.design("SIMO4")
    kvs, _ = BE._stable_parts(d)
    raw, _ = balanced_truncation(kvs, 16, method="matchdc")
    assert np.max(np.abs(raw.poles())) > KV_POLE_RADIUS_CHECK  # the artefact the rule removes
    r = BE.reduction("SIMO4")
    assert r.states_kv == 15 and len(r.pairs_kv) == 1
    pole, zero, change = r.pairs_kv[0]
    assert pole.real < -0.999 and change <= PAIR_REL_CHANGE
    assert r.kv_pole_radius < KV_POLE_RADIUS_CHECK
    full = BE.certify_controller(d.controller)
    red = BE.certify_controller(BE.reduced_controller("SIMO4"))
    assert full.stable and full.s_peak_dual_db < 11.0
    assert red.stable and 600 < red.radius_f_hz < 750
    assert red.s_peak_dual_db > 30.0 and 600 < red.s_peak_dual_f_hz < 750
    # the exact peak is never below a dense evaluation of the same loop (tolerance of peak_gain)
    from hddlib.datadriven.strategies import _true_maps

    vd, dual = BE._true_plants(BE.chapter_data().plants[1], d.controller.Ts)
    S = _true_maps(dual, BE.reduced_controller("SIMO4").kbar_ss(), "dual")["S"]
    pk = lti.peak_gain(S, stable_only=False)
    f = np.linspace(600.0, 750.0, 3001)
    assert np.max(np.abs(lti.freqresp(S, f))) <= pk.value * (1 + 2 * pk.tol)
    assert 20 * np.log10(pk.value) <= red.s_peak_dual_db + 1e-9
