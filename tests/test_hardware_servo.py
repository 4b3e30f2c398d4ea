"""Track-following simulator: fast recursion vs direct, closed-loop algebra, PES spectra, seeds."""

import control
import numpy as np
import pytest

from hddlib.frequency import evaluate
from hddlib.hardware.models import modal_ss
from hddlib.hardware.servo import (
    ServoLoop,
    UnstableLoopError,
    as_discrete,
    pes_spectrum,
    simulate_ss,
    simulate_ss_direct,
    three_sigma,
)
from hddlib.youla import youla_addon

TS = 1.0 / (120 * 420)
S = control.tf("s")
W1 = 2 * np.pi * 6000.0
WP = 2 * np.pi * 30000.0
# VCM-like: rigid body + one resonance at 6 kHz, in well-scaled modal state space (nm per unit)
VCM = modal_ss([0.0, 6000.0], [0.0, 0.02], [3.8e16, -0.5 * 3.8e16])
PZT = control.ss(WP**2 / (S**2 + 2 * 0.05 * WP * S + WP**2))
F = np.geomspace(10.0, 20000.0, 60)


def _lead(wc_hz):
    wc = 2 * np.pi * wc_hz
    C = (1 + S / (wc / 3)) / (1 + S / (3 * wc))
    Cd = control.sample_system(C, TS, method="tustin")
    g = evaluate(as_discrete(VCM, TS), [wc_hz])[0] * evaluate(Cd, [wc_hz])[0]
    return Cd / abs(g)


KV = _lead(800.0)
KM = control.tf([0.3], [1, -0.5], TS)


def _random_stable(n, m, p, seed):
    rng = np.random.default_rng(seed)
    A = np.zeros((n, n))
    for i in range(0, n, 2):
        r, th = rng.uniform(0.3, 0.995), rng.uniform(0.01, 3.0)
        A[i:i + 2, i:i + 2] = r * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    T = np.linalg.qr(rng.standard_normal((n, n)))[0]
    return T @ A @ T.T, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))


@pytest.mark.parametrize("N", [1, 37, 64, 1000, 2049])
def test_fast_simulation_matches_direct_recursion(N):
    A, B, C, D = _random_stable(30, 3, 5, seed=N)
    w = np.random.default_rng(1).standard_normal((N, 3))
    x0 = np.random.default_rng(2).standard_normal(30)
    y_fast, x_end = simulate_ss((A, B, C, D), w, x0=x0, return_state=True)
    y_ref = simulate_ss_direct((A, B, C, D), w, x0=x0)
    assert np.max(np.abs(y_fast - y_ref)) < 1e-10 * np.max(np.abs(y_ref))
    x_ref = x0.copy()
    for k in range(N):
        x_ref = A @ x_ref + B @ w[k]
    assert np.allclose(x_end, x_ref, rtol=1e-10, atol=1e-10)


def test_closed_loop_simulation_matches_direct_recursion():
    loop = ServoLoop(VCM, KV, PZT, KM, Ts=TS)
    res = loop.simulate(3000, runout=1.0, noise=0.3, vcm_input=1e-9, pzt_input=0.01, seed=1)
    g = np.random.default_rng(1).spawn(4)
    w = np.column_stack([1.0 * g[0].standard_normal(3000), 0.3 * g[1].standard_normal(3000),
                         1e-9 * g[2].standard_normal(3000), 0.01 * g[3].standard_normal(3000)])
    ref = simulate_ss_direct(loop.closed_loop, w)
    for i, sig in enumerate([res.pes, res.pes_measured, res.u_vcm, res.u_pzt, res.y_vcm, res.y_pzt, res.y]):
        assert np.max(np.abs(sig - ref[:, i])) <= 1e-9 * np.max(np.abs(ref[:, i]))
    # runout enters as e = r - y, sensor noise as e_m = e + n
    assert np.allclose(res.pes, w[:, 0] - res.y)
    assert np.allclose(res.pes_measured, res.pes + w[:, 1])


def test_siso_parallel_decoupled_sido_sensitivities():
    Pv, Pm = evaluate(as_discrete(VCM, TS), F), evaluate(as_discrete(PZT, TS), F)
    Kv, Km = evaluate(KV, F), evaluate(KM, F)
    siso = ServoLoop(VCM, KV, Ts=TS)
    assert np.allclose(siso.sensitivity(F), 1 / (1 + Pv * Kv), rtol=1e-8)
    par = ServoLoop(VCM, KV, PZT, KM, structure="parallel", Ts=TS)
    assert np.allclose(par.sensitivity(F), 1 / (1 + Pv * Kv + Pm * Km), rtol=1e-8)
    dec = ServoLoop(VCM, KV, PZT, KM, structure="decoupled", Ts=TS)  # Gm_hat = Pm: S = Sv Sm
    assert np.allclose(dec.sensitivity(F), 1 / (1 + Pv * Kv) / (1 + Pm * Km), rtol=1e-6)
    gm_hat = control.tf([1.0], [1.0, 0.0], TS)  # Bagherieh & Horowitz Eq. (60): z^-1
    dec2 = ServoLoop(VCM, KV, PZT, KM, structure="decoupled", pzt_model=gm_hat, Ts=TS)
    Kbar = control.append(KV * (1 + KM * gm_hat), KM)
    Kbar = control.ss(Kbar) * control.ss([], [], [], [[1.0], [1.0]], dt=TS)  # Eq. (42)
    sido = ServoLoop(VCM, Kbar, PZT, structure="sido", Ts=TS)
    assert np.allclose(sido.sensitivity(F), dec2.sensitivity(F), rtol=1e-6)
    # input disturbance to PES: -Pv Sv for the VCM loop
    assert np.allclose(siso.response("pes", "vcm_input", F), -Pv / (1 + Pv * Kv), rtol=1e-8)


def test_youla_addon_gives_the_parameterised_sensitivity():
    Nz = control.tf([1.0], [1.0, 0.0], TS)
    Lm = control.tf([1.0, -0.5], [1.0, -0.7], TS)
    D = 1 / Lm
    a, al = -2 * np.cos(2 * np.pi * 1000 * TS), 0.95
    Q = 0.2 * control.tf([(al - 1) * a, al**2 - 1], [1, a * al, al**2], TS)  # Chen & Tomizuka Eq. (20)
    loop = ServoLoop(VCM, KV, addon=youla_addon(Q, Nz, D, TS), Ts=TS)
    L = evaluate(as_discrete(VCM, TS), F) * evaluate(KV, F)
    Nf, Df, Qf = evaluate(Nz, F), evaluate(D, F), evaluate(Q, F)
    Ctilde = (1 + Df * Qf) / (1 - Nf * Qf)  # Eq. (8)
    assert np.allclose(loop.sensitivity(F), 1 / (1 + L * Ctilde), rtol=1e-7)
    with pytest.raises(ValueError, match="strictly proper"):
        youla_addon(Q, 1.0, D, TS)


def test_pes_spectrum_matches_sensitivity_times_disturbance_psd():
    class Colored:  # first-order low-pass white noise, PSD known exactly
        a = 0.9

        def psd(self, f):
            z = np.exp(2j * np.pi * np.asarray(f) * TS)
            return 2 * TS * np.abs(1 / (1 - self.a / z)) ** 2

        def sample(self, n, Ts, rng):
            from scipy.signal import lfilter

            return lfilter([1.0], [1.0, -self.a], rng.standard_normal(n))

    loop = ServoLoop(VCM, KV, PZT, KM, Ts=TS)
    res = loop.simulate(2**19, runout=Colored(), seed=3)
    f, p = pes_spectrum(res.pes, TS, nperseg=2048)
    band = (f > 50) & (f < 20000)
    pred = np.abs(loop.sensitivity(f[band])) ** 2 * Colored().psd(f[band])
    ratio = p[band] / pred
    # Welch with 512 averages: each bin within ~+-25 %, the band average within 3 %
    assert np.median(np.abs(ratio - 1)) < 0.1
    assert abs(np.mean(ratio) - 1) < 0.03
    var_from_psd = np.trapezoid(p, f)
    assert var_from_psd == pytest.approx(np.var(res.pes), rel=0.03)


def test_seeds_and_superposition():
    loop = ServoLoop(VCM, KV, PZT, KM, Ts=TS)
    a = loop.simulate(5000, runout=1.0, noise=0.5, seed=11)
    b = loop.simulate(5000, runout=1.0, noise=0.5, seed=11)
    assert np.array_equal(a.pes, b.pes)
    r_only = loop.simulate(5000, runout=1.0, seed=11)
    n_only = loop.simulate(5000, noise=0.5, seed=11)
    assert np.allclose(a.pes, r_only.pes + n_only.pes, atol=1e-12)
    assert not np.array_equal(a.pes, loop.simulate(5000, runout=1.0, noise=0.5, seed=12).pes)


def test_three_sigma_and_spectrum_helpers():
    x = np.random.default_rng(0).standard_normal(200_000) * 2.0 + 5.0
    assert three_sigma(x) == pytest.approx(6.0, rel=0.01)
    f, p = pes_spectrum(x, TS)
    assert np.median(p[1:-1]) == pytest.approx(2 * 4.0 * TS, rel=0.05)  # one-sided white PSD 2 sigma^2 Ts
    with pytest.raises(ValueError, match="non-finite"):
        three_sigma([1.0, np.nan])
    with pytest.raises(ValueError, match="nperseg"):
        pes_spectrum(x, TS, nperseg=3)


def test_bad_input():
    with pytest.raises(UnstableLoopError) as err:
        ServoLoop(VCM, -KV, Ts=TS)
    assert err.value.max_pole_modulus >= 1
    with pytest.raises(ValueError, match="dt"):
        ServoLoop(VCM, control.tf([1.0], [1.0, -0.5], 1e-4), Ts=TS)
    with pytest.raises(ValueError, match="structure"):
        ServoLoop(VCM, KV, PZT, KM, structure="cascade", Ts=TS)
    with pytest.raises(ValueError, match="Km"):
        ServoLoop(VCM, KV, PZT, structure="parallel", Ts=TS)
    with pytest.raises(ValueError, match="Ts"):
        ServoLoop(VCM, KV)
    loop = ServoLoop(VCM, KV, Ts=TS)
    with pytest.raises(ValueError, match="n must"):
        loop.simulate(0)
    with pytest.raises(ValueError, match="runout"):
        loop.simulate(100, runout=np.ones(99))
    with pytest.raises(ValueError, match="noise"):
        loop.simulate(100, noise=np.full(100, np.inf))
    with pytest.raises(TypeError, match="vcm_input"):
        loop.simulate(100, vcm_input="loud")
    with pytest.raises(ValueError, match="pzt_input"):
        loop.simulate(100, pzt_input=1.0)
    with pytest.raises(ValueError, match="Nyquist"):
        loop.sensitivity([30000.0])


def test_baseline_controller_on_the_ieej_model():
    from hddlib.hardware.baseline import baseline_controller, loop_margins, simulate_baseline
    from hddlib.hardware.models import ieej_dual_stage

    p = ieej_dual_stage()
    c = baseline_controller(p)
    m = c.margins(p)
    assert m["vcm"].crossover_hz == pytest.approx(c.design["vcm_crossover_hz"], rel=0.01)
    assert m["dual"].phase_margin_deg > 30 and m["dual"].gain_margin_db > 4.5 and m["dual"].peak_sensitivity_db < 9
    # the fast closed loop of the 62nd-order dual-stage loop against the direct recursion
    loop = c.loop(p)
    w = np.random.default_rng(0).standard_normal((400, 4)) * [1.0, 0.5, 1e-9, 0.1]
    assert np.allclose(simulate_ss(loop.closed_loop, w), simulate_ss_direct(loop.closed_loop, w), rtol=1e-9,
                       atol=1e-9)
    res = simulate_baseline(p, n=2**15, seed=0)
    single = simulate_baseline(p, n=2**15, seed=0, controller=c, structure="siso")
    assert 5.25 < res.pes_3sigma < 9.5  # IEEJ example controllers: ~7 nm; here with sensor noise
    assert single.pes_3sigma > 1.5 * res.pes_3sigma
    with pytest.raises(ValueError, match="crossover"):
        baseline_controller(p, vcm_crossover_hz=3000, pzt_crossover_hz=2500)
    with pytest.raises(ValueError, match="gain crossover"):
        loop_margins(np.arange(1.0, 11.0), np.full(10, 0.1 + 0j))


def test_the_simulator_does_not_depend_on_the_youla_module():
    """The hardware layer imports no algorithm module: the Youla add-on block is built by
    hddlib.youla.youla_addon and handed to ServoLoop as ``addon``. (Only the transitional
    module ``__getattr__`` that keeps the old name importable refers to it.)"""
    import ast
    import inspect

    from hddlib.hardware import servo

    mods = set()
    for stmt in ast.parse(inspect.getsource(servo)).body:
        if isinstance(stmt, ast.FunctionDef) and stmt.name == "__getattr__":
            continue
        for node in ast.walk(stmt):
            if isinstance(node, ast.ImportFrom):
                mods.add("." * node.level + (node.module or ""))
            elif isinstance(node, ast.Import):
                mods.update(a.name for a in node.names)
    assert not {m for m in mods if "youla" in m}, mods
    assert "youla_addon" not in servo.__all__ and "youla_addon" not in vars(servo)
