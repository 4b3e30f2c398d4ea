"""Tests of hddlib.hardware.models: IEEJ benchmark numbers, ZOH discretisation (with and without an
input delay), the Kinney rig; and the 44 kHz VCM family of hddlib.hardware.vcm44k."""

import control
import numpy as np
import pytest

from hddlib.frequency import evaluate
from hddlib.hardware.models import (
    IEEJ_CASES,
    IEEJ_KP_VCM,
    IEEJ_PZT_FREQ_HZ,
    IEEJ_PZT_ZETA,
    IEEJ_VCM_FREQ_HZ,
    IEEJ_VCM_ZETA,
    SUSPENSION_PZT_GAIN_NM_PER_V,
    SUSPENSION_RIG_TS,
    TS_IEEJ,
    DualStagePlant,
    ModalModel,
    c2d_zoh,
    c2d_zoh_delay,
    ieej_dual_stage,
    ieej_modal,
    modal_ss,
    pd_controller,
    pzt_suspension,
)
from hddlib.hardware.vcm44k import DELAY_S, NOMINAL, TS, vcm_family


def _mode_freqs_damping(sys):
    lam = np.linalg.eigvals(np.asarray(sys.A))
    lam = lam[np.imag(lam) >= 0]
    wn = np.abs(lam)
    order = np.argsort(wn)
    wn, lam = wn[order], lam[order]
    zeta = np.where(wn > 0, -np.real(lam) / np.where(wn > 0, wn, 1), 0.0)
    return wn / (2 * np.pi), zeta


def _step_modal(m: ModalModel, t):
    """Closed-form continuous step response of a modal sum (independent of any discretiser)."""
    y = np.zeros_like(t)
    for f, z, r in zip(m.freq_hz, m.zeta, m.residue):
        w = 2 * np.pi * f
        if w == 0:
            y += r * t**2 / 2
        else:
            wd = w * np.sqrt(1 - z**2)
            y += r / w**2 * (1 - np.exp(-z * w * t) * (np.cos(wd * t) + z * w / wd * np.sin(wd * t)))
    return y


def _step_discrete(sysd, n):
    A, B, C = (np.asarray(x) for x in (sysd.A, sysd.B, sysd.C))
    x = np.zeros(A.shape[0])
    y = np.empty(n)
    for k in range(n):
        y[k] = C[0] @ x
        x = A @ x + B[:, 0]
    return y


def test_published_constants():
    assert TS_IEEJ == pytest.approx(19.84127e-6, rel=1e-6)
    assert 0.5 / TS_IEEJ == pytest.approx(25200.0)
    assert IEEJ_KP_VCM == 3.7976e7
    assert IEEJ_VCM_FREQ_HZ.size == 16 and IEEJ_PZT_FREQ_HZ.size == 8
    assert len(IEEJ_CASES) == 9


@pytest.mark.parametrize("case, cv, cp, cz", [(2, 1.0, 1.0, 1.0), (1, 1.04, 1.06, 0.8), (9, 0.96, 0.94, 1.2)])
def test_mode_frequencies_and_damping(case, cv, cp, cz):
    p = ieej_dual_stage(case)
    f, z = _mode_freqs_damping(p.vcm)
    # rigid body: two poles at 0 (one kept by imag >= 0 filter, possibly both)
    flex = f > 0
    np.testing.assert_allclose(f[flex], IEEJ_VCM_FREQ_HZ[1:] * cv, rtol=1e-9)
    np.testing.assert_allclose(z[flex], IEEJ_VCM_ZETA[1:] * cz, rtol=1e-9)
    f, z = _mode_freqs_damping(p.pzt)
    np.testing.assert_allclose(f, IEEJ_PZT_FREQ_HZ * cp, rtol=1e-9)
    np.testing.assert_allclose(z, IEEJ_PZT_ZETA * cz, rtol=1e-9)


@pytest.mark.parametrize("case", range(1, 10))
def test_pzt_dc_gain_per_case(case):
    p = ieej_dual_stage(case)
    assert float(control.dcgain(p.pzt)) == pytest.approx(IEEJ_CASES[case][5], rel=1e-12)
    assert p.case == case and p.Ts == TS_IEEJ
    assert p.vcm.nstates == 32 and p.pzt.nstates == 16


def test_vcm_rigid_body_gain_in_nm():
    p = ieej_dual_stage()
    f = np.array([5.0, 10.0, 20.0])
    H = evaluate(p.vcm, f)
    np.testing.assert_allclose(np.abs(H), IEEJ_KP_VCM * 1e9 / (2 * np.pi * f) ** 2, rtol=2e-3)
    assert np.all(np.real(H) < 0)  # -Kp/w^2: 180 deg


def test_cases_share_vcm_and_scale_pzt():
    a, b = ieej_dual_stage(1), ieej_dual_stage(4)
    f = np.geomspace(100, 24000, 50)
    np.testing.assert_allclose(evaluate(a.vcm, f), evaluate(b.vcm, f), rtol=1e-12)
    np.testing.assert_allclose(evaluate(b.pzt, f), 1.05 * evaluate(a.pzt, f), rtol=1e-9)


def test_zoh_matches_control_c2d():
    p = ieej_dual_stage(3)
    for c, d in ((p.vcm, p.vcm_d), (p.pzt, p.pzt_d)):
        ref = control.c2d(c, TS_IEEJ, "zoh")
        np.testing.assert_allclose(d.A, ref.A, atol=1e-12)
        np.testing.assert_allclose(d.B, ref.B, rtol=1e-9, atol=1e-9 * np.max(np.abs(ref.B)))
        assert d.dt == TS_IEEJ


def test_zoh_is_step_invariant_against_closed_form():
    """ZOH discretisation reproduces the continuous step response exactly at the samples."""
    vcm, pzt = ieej_modal("nominal")
    p = ieej_dual_stage("nominal")
    n = 300
    t = np.arange(n) * TS_IEEJ
    for m, d in ((vcm, p.vcm_d), (pzt, p.pzt_d)):
        yc = _step_modal(m, t)
        yd = _step_discrete(d, n)
        np.testing.assert_allclose(yd, yc, atol=1e-9 * np.max(np.abs(yc)))


def test_rigid_body_zoh_formula():
    r, T = 3.0e16, TS_IEEJ
    sysd = c2d_zoh(modal_ss([0.0], [0.0], [r]), T)
    z = np.exp(2j * np.pi * np.array([50.0, 500.0, 5000.0]) * T)
    expected = r * T**2 * (z + 1) / (2 * (z - 1) ** 2)
    np.testing.assert_allclose(evaluate(sysd, [50.0, 500.0, 5000.0]), expected, rtol=1e-9)


def test_discrete_matches_continuous_at_low_frequency():
    """Below ~1 kHz the ZOH model is the continuous one with a half-sample delay (VCM).

    The PZT's static gain comes mostly from its 100 kHz mode, far above Nyquist, so its ZOH phase
    at low frequency is not a pure half-sample delay (aliasing of that mode): check the magnitude.
    """
    p = ieej_dual_stage()
    f = np.geomspace(20, 1000, 15)
    half = np.exp(-1j * np.pi * f * TS_IEEJ)
    np.testing.assert_allclose(evaluate(p.vcm_d, f), evaluate(p.vcm, f) * half, rtol=1e-3)
    np.testing.assert_allclose(np.abs(evaluate(p.pzt_d, f)), np.abs(evaluate(p.pzt, f)), rtol=1e-2)


def test_modal_response_matches_state_space():
    vcm, pzt = ieej_modal(5)
    f = np.geomspace(10, 60000, 300)
    np.testing.assert_allclose(evaluate(vcm.ss(), f), vcm.response(f), rtol=1e-8)
    np.testing.assert_allclose(evaluate(pzt.ss(), f), pzt.response(f), rtol=1e-8)


def test_resonance_location():
    """The strongest VCM resonance below Nyquist sits at 21 kHz (kappa = 3), the PZT peak at 40.2 kHz."""
    p = ieej_dual_stage()
    f = np.linspace(4000, 25000, 8000)
    H = evaluate(p.vcm, f) * (2 * np.pi * f) ** 2  # remove the rigid-body slope
    assert f[np.argmax(np.abs(H))] == pytest.approx(21000, rel=2e-3)
    f = np.linspace(30000, 60000, 6000)
    assert f[np.argmax(np.abs(evaluate(p.pzt, f)))] == pytest.approx(40200, rel=2e-3)


def test_dual_input_and_with_Ts():
    p = ieej_dual_stage()
    G = p.dual_input()
    assert (G.ninputs, G.noutputs, G.nstates, G.dt) == (2, 1, 48, TS_IEEJ)
    f = np.array([300.0, 3000.0])
    H = evaluate(G, f)
    np.testing.assert_allclose(H[0, 0], evaluate(p.vcm_d, f), rtol=1e-9)
    np.testing.assert_allclose(H[0, 1], evaluate(p.pzt_d, f), rtol=1e-9)
    q = p.with_Ts(TS_IEEJ / 2)
    assert q.Ts == TS_IEEJ / 2 and q.pzt_d.dt == TS_IEEJ / 2
    assert isinstance(q, DualStagePlant)


def test_evaluate_rejects_nyquist():
    p = ieej_dual_stage()
    with pytest.raises(ValueError, match="Nyquist"):
        evaluate(p.vcm_d, [1000.0, 0.5 / TS_IEEJ])


@pytest.mark.parametrize("case", ["nominal", 2, "case2", "RT", "rt"])
def test_case_aliases(case):
    assert ieej_dual_stage(case).case == 2


@pytest.mark.parametrize("case, exc", [(0, ValueError), (10, ValueError), ("warm", ValueError),
                                       ("case12", ValueError), (2.5, TypeError), (True, TypeError)])
def test_bad_case(case, exc):
    with pytest.raises(exc, match="case"):
        ieej_dual_stage(case)


@pytest.mark.parametrize("Ts, exc", [(0.0, ValueError), (-1e-5, ValueError), (np.nan, ValueError),
                                     ("fast", TypeError)])
def test_bad_Ts(Ts, exc):
    with pytest.raises(exc, match="Ts"):
        ieej_dual_stage(Ts=Ts)


def test_modal_model_validation():
    with pytest.raises(ValueError, match="zeta"):
        ModalModel([1000.0, 2000.0], [0.01, 0.02, 0.03], [1.0, 1.0])
    with pytest.raises(ValueError, match="freq_hz"):
        ModalModel([np.inf], [0.01], [1.0])
    with pytest.raises(ValueError, match="freq_hz"):
        modal_ss([-5.0], [0.01], [1.0])
    with pytest.raises(TypeError, match="continuous"):
        c2d_zoh(ieej_dual_stage().vcm_d, 1e-5)


def test_pzt_suspension_rig():
    s = pzt_suspension()
    assert not control.isdtime(s, strict=True)
    assert np.max(np.real(np.linalg.eigvals(np.asarray(s.A)))) < 0
    assert 0.5 / SUSPENSION_RIG_TS > 46500  # Nyquist above the suspension modes
    vcm, pzt = ieej_modal("nominal")
    # above the PD bandwidth the LDV sees the PZT path itself
    f = np.geomspace(3000, 20000, 30)
    H = evaluate(s, f)
    # (within 10 %: the VCM resonances at 5.3-9.6 kHz leak into it through the PD loop)
    np.testing.assert_allclose(np.abs(H), SUSPENSION_PZT_GAIN_NM_PER_V * np.abs(pzt.response(f)), rtol=0.1)
    # exact closed-loop formula P_p / (1 + K P_v)
    K = pd_controller(vcm)
    f = np.geomspace(10, 40000, 200)
    s_ = 2j * np.pi * f
    Kj = K.k * (s_ + K.wz) / (1 + s_ / K.wp)
    ref = SUSPENSION_PZT_GAIN_NM_PER_V * pzt.response(f) / (1 + Kj * vcm.response(f))
    np.testing.assert_allclose(evaluate(s, f), ref, rtol=1e-6)
    # the PD loop pushes back the low-frequency PZT motion (|S| << 1 well below 200 Hz)
    assert np.abs(evaluate(s, [10.0]))[0] < 0.03 * SUSPENSION_PZT_GAIN_NM_PER_V


def test_pzt_suspension_bad_input():
    with pytest.raises(ValueError, match="pzt_gain_nm_per_v"):
        pzt_suspension(pzt_gain_nm_per_v=0.0)
    with pytest.raises(ValueError, match="bandwidth_hz"):
        pzt_suspension(pd_bandwidth_hz=-10.0)
    with pytest.raises(RuntimeError, match="stabilise"):
        pzt_suspension(pd_bandwidth_hz=3000.0)
    with pytest.raises(TypeError, match="ModalModel"):
        pzt_suspension(pzt=ieej_dual_stage().pzt)
    with pytest.raises(TypeError, match="pd must"):
        pzt_suspension(pd=1.0)


def test_pzt_suspension_fixed_rig_controller():
    """The rig's PD loop is designed once on the nominal VCM: a stiffer VCM unit sees the same K."""
    vcm, pzt = ieej_modal("nominal")
    strong = vcm.scaled(gain=1.1)
    a = pzt_suspension(pzt, strong)
    b = pzt_suspension(pzt, strong, pd=pd_controller(vcm))
    f = np.array([50.0, 200.0, 1000.0])
    np.testing.assert_allclose(evaluate(a, f), evaluate(b, f), rtol=1e-12)
    c = pzt_suspension(pzt, strong, pd=pd_controller(strong))
    assert not np.allclose(evaluate(a, f), evaluate(c, f))


# --------------------------------------------------------------------------- ZOH with an input delay
def _mimo_with_feedthrough() -> control.StateSpace:
    """A stable continuous system with 3 states, 2 inputs, 2 outputs and D != 0."""
    A = np.array([[-50.0, 2000.0, 0.0], [-2000.0, -50.0, 0.0], [0.0, 0.0, -300.0]])
    B = np.array([[0.0, 1.0], [1000.0, 0.0], [500.0, 200.0]])
    C = np.array([[1.0, 0.0, 1.0], [0.0, 2.0, -1.0]])
    D = np.array([[0.3, 0.0], [0.0, -0.1]])
    return control.ss(A, B, C, D)


def _response(sysd, f):
    """C (zI - A)^-1 B + D at z = exp(j 2 pi f Ts), by dense solves (independent of hddlib)."""
    A, B, C, D = (np.asarray(x) for x in (sysd.A, sysd.B, sysd.C, sysd.D))
    z = np.exp(2j * np.pi * np.asarray(f) * sysd.dt)
    return np.array([C @ np.linalg.solve(zk * np.eye(A.shape[0]) - A, B) + D for zk in z])


F_CHECK = np.geomspace(10.0, 0.49 / TS, 60)


@pytest.mark.parametrize("sys", [NOMINAL.ss(), _mimo_with_feedthrough()], ids=["vcm44k", "mimo_D"])
def test_zoh_delay_of_zero_is_the_plain_zoh(sys):
    d0 = c2d_zoh_delay(sys, TS, 0.0)
    m = sys.ninputs
    assert d0.nstates == sys.nstates + m and d0.dt == TS
    np.testing.assert_allclose(_response(d0, F_CHECK), _response(c2d_zoh(sys, TS), F_CHECK), rtol=1e-9, atol=0)


@pytest.mark.parametrize("sys", [NOMINAL.ss(), _mimo_with_feedthrough()], ids=["vcm44k", "mimo_D"])
def test_zoh_delay_of_one_sample_is_the_plain_zoh_times_z_inverse(sys):
    d1 = c2d_zoh_delay(sys, TS, TS)
    zinv = np.exp(-2j * np.pi * F_CHECK * TS)[:, None, None]
    np.testing.assert_allclose(_response(d1, F_CHECK), zinv * _response(c2d_zoh(sys, TS), F_CHECK),
                               rtol=1e-9, atol=0)


@pytest.mark.parametrize("tau", [0.25 * TS, DELAY_S, 0.9 * TS])
def test_zoh_delay_is_step_invariant_against_the_delayed_closed_form(tau):
    """A unit step issued at t = 0 acts from t = tau: the samples are y_c(k Ts - tau)."""
    n = 200
    t = np.maximum(np.arange(n) * TS - tau, 0.0)
    yc = _step_modal(NOMINAL, t)
    yd = _step_discrete(c2d_zoh_delay(NOMINAL.ss(), TS, tau), n)
    np.testing.assert_allclose(yd, yc, atol=1e-9 * np.max(np.abs(yc)))


def test_zoh_delay_adds_its_phase_lag_at_low_frequency():
    P0 = c2d_zoh_delay(NOMINAL.ss(), TS, 0.0)
    P1 = c2d_zoh_delay(NOMINAL.ss(), TS, 10e-6)
    f = np.array([200.0, 2000.0])
    # at low frequency the ZOH adds half a sample; the delay adds 10 us more of phase lag
    lag = np.angle(evaluate(P1, f) / evaluate(P0, f))
    np.testing.assert_allclose(lag, -2 * np.pi * f * 10e-6, rtol=2e-3)


@pytest.mark.parametrize("args, exc, name", [
    ((1.0, TS, 0.0), TypeError, "sys"),
    ((control.ss(-1.0, 1.0, 1.0, 0.0, TS), TS, 0.0), TypeError, "sys"),
    ((None, TS, 0.0), TypeError, "sys"),
    (("P", 0.0, 0.0), TypeError, "sys"),
    (("P", 0.0, 1e-6), TypeError, "sys"),
])
def test_zoh_delay_rejects_a_bad_system(args, exc, name):
    with pytest.raises(exc, match=name):
        c2d_zoh_delay(*args)


@pytest.mark.parametrize("Ts, delay_s, exc, name", [
    (0.0, 0.0, ValueError, "Ts"),
    (-TS, 0.0, ValueError, "Ts"),
    (True, 0.0, TypeError, "Ts"),
    (TS, -1e-6, ValueError, "delay_s"),
    (TS, 1.5 * TS, ValueError, "delay_s"),
    (TS, float("nan"), ValueError, "delay_s"),
    (TS, "1e-5", TypeError, "delay_s"),
    (TS, None, TypeError, "delay_s"),
])
def test_zoh_delay_names_a_bad_sampling_time_or_delay(Ts, delay_s, exc, name):
    with pytest.raises(exc, match=name):
        c2d_zoh_delay(NOMINAL.ss(), Ts, delay_s)


# --------------------------------------------------------------------------- the 44 kHz VCM family
def test_vcm_family_is_seeded_and_exactly_discretised():
    plants, modal = vcm_family(3, seed=14)
    again, _ = vcm_family(3, seed=14)
    other, _ = vcm_family(3, seed=15)
    assert len(plants) == len(modal) == 3
    for p, q, m in zip(plants, again, modal):
        assert p.dt == TS and p.nstates == 2 * NOMINAL.n_modes + 1
        np.testing.assert_array_equal(p.A, q.A)
        np.testing.assert_array_equal(p.B, q.B)
        ref = c2d_zoh_delay(m.ss(), TS, DELAY_S)
        np.testing.assert_array_equal(p.A, ref.A)
    assert not np.array_equal(plants[0].A, other[0].A)
    # units vary around the nominal model: every mode within 15 % of nominal (5 sigma of 3 %)
    for m in modal:
        flex = NOMINAL.freq_hz > 0
        assert np.all(np.abs(m.freq_hz[flex] / NOMINAL.freq_hz[flex] - 1) < 0.15)


@pytest.mark.parametrize("kw, exc, name", [
    ({"n": 0}, ValueError, "n"),
    ({"n": 2.5}, ValueError, "n"),
    ({"seed": -1}, ValueError, "seed"),
    ({"seed": 1.5}, TypeError, "seed"),
    ({"Ts": 0.0}, ValueError, "Ts"),
    ({"delay_s": 2 * TS}, ValueError, "delay_s"),
])
def test_vcm_family_names_a_bad_argument(kw, exc, name):
    with pytest.raises(exc, match=name):
        vcm_family(**kw)
