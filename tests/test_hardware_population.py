"""Tests of hddlib.hardware.population: statistics, seeds, hierarchy, errors."""

import control
import numpy as np
import pytest

from hddlib.frequency import evaluate
from hddlib.hardware.models import IEEJ_PZT_FREQ_HZ, TS_IEEJ, DualStagePlant, ieej_modal
from hddlib.hardware.population import (
    DEFAULT_SPREAD,
    Spread,
    UnitFactors,
    draw_factors,
    dual_stage_sets,
    perturb_modal,
    suspension_population,
    suspension_population_modal,
)


def test_default_spread_values():
    s = DEFAULT_SPREAD
    assert (s.freq_rel, s.gain_rel, s.arm_share) == (0.03, 0.033, 0.6)
    assert np.exp(3 * s.damping_log) == pytest.approx(2.0, rel=0.01)  # x0.5 .. x2 at 3 sigma


def test_factor_statistics():
    """Over 3000 draws the log-frequency, log-damping, residue and gain spreads match Spread."""
    rng = np.random.default_rng(0)
    F = [draw_factors(8, rng) for _ in range(3000)]
    lf = np.log(np.array([f.freq for f in F]))
    ld = np.log(np.array([f.damping for f in F]))
    r = np.array([f.residue for f in F])
    g = np.array([f.gain for f in F])
    s = DEFAULT_SPREAD
    c = 0.986  # std of a standard normal truncated at 3 sigma
    assert np.std(lf) == pytest.approx(c * s.freq_rel, rel=0.03)
    assert np.std(ld) == pytest.approx(c * s.damping_log, rel=0.03)
    assert np.std(r) == pytest.approx(c * s.residue_rel, rel=0.03)
    assert np.std(g) == pytest.approx(c * s.gain_rel, rel=0.06)
    assert abs(np.mean(lf)) < 0.003 and np.max(np.abs(lf)) <= 3 * s.freq_rel + 1e-12


def test_dual_stage_sets_shape_and_seeds():
    a = dual_stage_sets(n=5, seed=1)
    b = dual_stage_sets(n=5, seed=1)
    c = dual_stage_sets(n=5, seed=2)
    assert len(a) == 5 and all(isinstance(p, DualStagePlant) for p in a)
    assert a[0].Ts == TS_IEEJ and 0.5 / a[0].Ts > 19000  # Bagherieh grid ends at 19 kHz
    f = np.linspace(10, 19000, 200)
    Ha = np.array([evaluate(p.vcm_d, f) for p in a])
    Hb = np.array([evaluate(p.vcm_d, f) for p in b])
    Hc = np.array([evaluate(p.vcm_d, f) for p in c])
    np.testing.assert_array_equal(Ha, Hb)
    assert not np.allclose(Ha, Hc)
    # units differ from one another, and each unit's VCM and PZT are stable except the rigid body
    assert not np.allclose(Ha[0], Ha[1])
    for p in a:
        assert np.max(np.real(np.linalg.eigvals(np.asarray(p.pzt.A)))) < 0
        assert p.meta["unit"] in range(5) and p.meta["seed"] == 1


def test_dual_stage_sets_spread_zero_is_nominal():
    p = dual_stage_sets(n=2, seed=0, spread=0.0)
    vcm, pzt = ieej_modal("nominal")
    f = np.geomspace(100, 20000, 40)
    for q in p:
        np.testing.assert_allclose(evaluate(q.pzt, f), pzt.response(f), rtol=1e-9)
        np.testing.assert_allclose(evaluate(q.vcm, f), vcm.response(f), rtol=1e-9)


def test_dual_stage_resonances_move_within_spread():
    units = dual_stage_sets(n=20, seed=5)
    lam = [np.sort(np.abs(np.linalg.eigvals(np.asarray(p.pzt.A))))[::2] / (2 * np.pi) for p in units]
    ratio = np.array(lam) / IEEJ_PZT_FREQ_HZ
    assert np.all(np.abs(np.log(ratio)) <= 3 * DEFAULT_SPREAD.freq_rel + 1e-9)
    assert np.std(np.log(ratio)) > 0.5 * DEFAULT_SPREAD.freq_rel


def test_suspension_population_structure_and_seeds():
    pop = suspension_population(seed=3)
    assert len(pop) == 36
    assert all(isinstance(s, control.StateSpace) and not control.isdtime(s, strict=True) for s in pop)
    assert all(np.max(np.real(np.linalg.eigvals(np.asarray(s.A)))) < 0 for s in pop)
    f = np.geomspace(500, 40000, 60)
    H1 = np.array([evaluate(s, f) for s in pop[:3]])
    H2 = np.array([evaluate(s, f) for s in suspension_population(seed=3)[:3]])
    H3 = np.array([evaluate(s, f) for s in suspension_population(seed=4)[:3]])
    np.testing.assert_array_equal(H1, H2)
    assert not np.allclose(H1, H3)


def _normalised_deviates(units, n_arms, n_per_arm):
    """Per unit, the normal deviates of all PZT parameters (freq, damping, residue), shape (arms, per, 24)."""
    s = DEFAULT_SPREAD
    z = [np.concatenate([np.log(u["pzt_factors"]["freq"]) / s.freq_rel,
                         np.log(u["pzt_factors"]["damping"]) / s.damping_log,
                         (u["pzt_factors"]["residue"] - 1) / s.residue_rel]) for u in units]
    return np.array(z).reshape(n_arms, n_per_arm, -1)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_hierarchical_arm_effect_visible(seed):
    """Kinney layout (4 x 9): within-arm spread smaller than the spread of the arm means.

    Pooled over the 24 PZT parameters (8 modes x frequency, damping, residue), normalised by their
    spreads; expected within = 1 - share = 0.4, across = share + (1 - share)/9 = 0.64.
    """
    units = suspension_population_modal(n_arms=4, n_per_arm=9, seed=seed)
    z = _normalised_deviates(units, 4, 9)
    within = np.mean(np.var(z, axis=1, ddof=1))
    across = np.mean(np.var(z.mean(axis=1), axis=0, ddof=1))
    assert within < across
    # the VCM/E-block is shared on an arm
    assert units[0]["vcm"] is units[8]["vcm"] and units[0]["vcm"] is not units[9]["vcm"]


def test_hierarchical_variance_split():
    """With many arms the within/across variances approach (1 - share) and share + (1 - share)/9."""
    units = suspension_population_modal(n_arms=60, n_per_arm=9, seed=11)
    z = _normalised_deviates(units, 60, 9)
    c2 = 0.986**2  # variance of a standard normal truncated at 3 sigma (approx.)
    within = np.mean(np.var(z, axis=1, ddof=1))
    across = np.mean(np.var(z.mean(axis=1), axis=0, ddof=1))
    assert within == pytest.approx(0.4 * c2, rel=0.06)
    assert across == pytest.approx((0.6 + 0.4 / 9) * c2, rel=0.12)
    total = np.var(z.reshape(-1, z.shape[-1]), axis=0, ddof=1).mean()
    assert total == pytest.approx(c2, rel=0.06)  # a unit's total spread is Spread's


def test_arm_share_zero_and_one():
    one = suspension_population_modal(2, 4, seed=0, spread=Spread(arm_share=1.0))
    f = np.array([u["pzt"].freq_hz for u in one]).reshape(2, 4, -1)
    np.testing.assert_allclose(f[:, 0], f[:, 3])  # all suspensions on an arm identical
    zero = suspension_population_modal(2, 4, seed=0, spread=Spread(arm_share=0.0))
    f = np.array([u["pzt"].freq_hz for u in zero]).reshape(2, 4, -1)
    assert not np.allclose(f[:, 0], f[:, 3])


def test_perturb_modal_keeps_rigid_body_residue_up_to_gain():
    vcm, _ = ieej_modal()
    fac = draw_factors(vcm.n_modes, np.random.default_rng(0))
    assert isinstance(fac, UnitFactors) and isinstance(fac.gain, float)
    assert fac.gain == 1.0 + DEFAULT_SPREAD.gain_rel * fac.z["g"]
    v = perturb_modal(vcm, fac)
    assert v.freq_hz[0] == 0
    assert v.residue[0] == pytest.approx(vcm.residue[0] * fac.gain)
    with pytest.raises(ValueError, match="factors"):
        perturb_modal(vcm, draw_factors(3, np.random.default_rng(0)))
    with pytest.raises(TypeError, match="UnitFactors"):
        perturb_modal(vcm, {"freq": fac.freq, "damping": fac.damping, "residue": fac.residue, "gain": 1.0})


@pytest.mark.parametrize("kw, exc, match", [
    ({"n": 0}, ValueError, "n must"), ({"n": -2}, ValueError, "n must"), ({"n": 2.0}, TypeError, "n must"),
    ({"seed": None}, TypeError, "seed"), ({"seed": "a"}, TypeError, "seed"),
    ({"spread": "wide"}, TypeError, "spread"), ({"case": "warm"}, ValueError, "case"),
    ({"Ts": 0.0}, ValueError, "Ts"),
])
def test_dual_stage_sets_bad_input(kw, exc, match):
    with pytest.raises(exc, match=match):
        dual_stage_sets(**kw)


def test_suspension_population_bad_input():
    with pytest.raises(ValueError, match="n_arms"):
        suspension_population(n_arms=0)
    with pytest.raises(TypeError, match="n_per_arm"):
        suspension_population(n_per_arm=True)
    with pytest.raises(ValueError, match="arm_share"):
        Spread(arm_share=1.5)
    with pytest.raises(ValueError, match="freq_rel"):
        Spread(freq_rel=-0.1)
    with pytest.raises(ValueError, match="sign flips"):
        Spread(gain_rel=0.5)
