"""The simulated FRF rig: estimates against the true response, 1/sqrt(n_avg), seeds, bad input.

Small hand-made plants (a VCM-like double integrator with one resonance, a PZT-like resonant
second-order system) keep the file fast; one test uses the IEEJ benchmark models.
"""

import control
import numpy as np
import pytest

from hddlib.frequency import FRFData, evaluate, log_grid
from hddlib.hardware.models import modal_ss
from hddlib.hardware.rig import excited_lines, measure_frf, measure_population, rig_controller
from hddlib.hardware.servo import as_discrete

TS = 1.0 / (120 * 420)
S = control.tf("s")
W1 = 2 * np.pi * 6000.0
WP = 2 * np.pi * 30000.0
# VCM-like: rigid body + one resonance at 6 kHz, in well-scaled modal state space (nm per unit)
VCM = modal_ss([0.0, 6000.0], [0.0, 0.02], [3.8e16, -0.5 * 3.8e16])
PZT = control.ss(20.0 * WP**2 / (S**2 + 2 * 0.05 * WP * S + WP**2))
F = log_grid(100.0, 19000.0, 120)


def rel_err(frf, plant):
    G = evaluate(as_discrete(plant, TS), frf.freq_hz)
    return np.abs(frf.response - G) / np.abs(G)


@pytest.mark.parametrize("excitation", ["multisine", "sweep"])
@pytest.mark.parametrize("plant,loop", [(PZT, "open"), (VCM, "closed")])
def test_noise_free_estimate_is_exact(plant, loop, excitation):
    frf = measure_frf(plant, F, TS, excitation=excitation, n_avg=2, seed=0)
    assert isinstance(frf, FRFData)
    assert frf.meta["loop"] == loop
    assert np.max(rel_err(frf, plant)) < 1e-6
    assert np.allclose(frf.coherence, 1.0, atol=1e-9)


def test_error_shrinks_like_one_over_sqrt_averages():
    # seed 0: median relative error over 120 lines for 1 and 16 averages (ratio ~ sqrt(16) = 4)
    e1 = np.median(rel_err(measure_frf(PZT, F, TS, n_avg=1, noise=0.5, seed=0), PZT))
    e16 = np.median(rel_err(measure_frf(PZT, F, TS, n_avg=16, noise=0.5, seed=0), PZT))
    assert 0.002 < e1 < 0.2
    assert 3.2 < e1 / e16 < 5.0


def test_error_shrinks_in_closed_loop_too():
    kw = dict(noise=1.0, line_weights=(F / F[0]) ** 2)
    e1 = np.median(rel_err(measure_frf(VCM, F, TS, n_avg=1, seed=2, **kw), VCM))
    e16 = np.median(rel_err(measure_frf(VCM, F, TS, n_avg=16, seed=2, **kw), VCM))
    assert 3.0 < e1 / e16 < 5.3


def test_error_grows_with_noise_and_coherence_drops():
    lo = measure_frf(PZT, F, TS, n_avg=8, noise=0.2, seed=1)
    hi = measure_frf(PZT, F, TS, n_avg=8, noise=2.0, seed=1)
    assert np.median(rel_err(hi, PZT)) > 5 * np.median(rel_err(lo, PZT))
    assert np.median(hi.coherence) < np.median(lo.coherence) <= 1.0
    one = measure_frf(PZT, F, TS, n_avg=1, noise=2.0, seed=1)
    assert np.allclose(one.coherence, 1.0)  # a single period cannot tell noise from signal


def test_identical_seeds_identical_results():
    a = measure_frf(VCM, F, TS, n_avg=3, noise=1.0, seed=7)
    b = measure_frf(VCM, F, TS, n_avg=3, noise=1.0, seed=7)
    c = measure_frf(VCM, F, TS, n_avg=3, noise=1.0, seed=8)
    assert np.array_equal(a.response, b.response) and np.array_equal(a.coherence, b.coherence)
    assert not np.array_equal(a.response, c.response)


def test_disturbance_object_is_accepted():
    class Tone:
        def sample(self, n, Ts, rng):
            t = np.arange(n) * Ts
            return 3.0 * np.sin(2 * np.pi * 333.3 * t + rng.uniform(0, 2 * np.pi)) + 0.1 * rng.standard_normal(n)

    frf = measure_frf(PZT, F, TS, n_avg=4, noise=[Tone(), 0.1], seed=3)
    assert frf.meta["noise"][0] == "Tone"
    assert np.median(rel_err(frf, PZT)) < 0.05


def test_grid_mapping_and_metadata():
    lines, k, N = excited_lines(F, TS)
    assert np.all(np.diff(k) > 0) and N % 2 == 0
    df = 1.0 / (N * TS)
    assert df <= np.min(np.diff(F)) + 1e-9
    assert np.max(np.abs(lines - F)) <= df / 2 + 1e-9
    on_grid = np.arange(5, 60, 5) * (1.0 / (4800 * TS))
    frf = measure_frf(PZT, on_grid, TS, n_avg=1, period=4800, seed=0)
    assert np.allclose(frf.freq_hz, on_grid) and frf.meta["max_line_offset_hz"] < 1e-6
    m = measure_frf(PZT, F, TS, n_avg=2, seed=5, amplitude=0.3).meta
    for key in ("Ts", "requested_freq_hz", "period_samples", "excitation", "n_avg", "seed", "amplitude_rms"):
        assert key in m
    assert m["n_avg"] == 2 and m["seed"] == 5 and m["amplitude_rms"] == 0.3 and m["Ts"] == TS


def test_population_shape_and_reproducibility():
    plants = [PZT * g for g in (0.9, 1.0, 1.1)]
    pop = measure_population(plants, F, TS, n_avg=2, noise=0.2, seed=4)
    assert pop.response.shape == (3, F.size) and pop.coherence.shape == (3, F.size)
    again = measure_population(plants, F, TS, n_avg=2, noise=0.2, seed=4)
    assert np.array_equal(pop.response, again.response)
    ratio = np.abs(pop.response[2] / pop.response[0])
    assert np.median(ratio) == pytest.approx(1.1 / 0.9, rel=0.02)
    vcms = measure_population([VCM, VCM * 1.05], F, TS, n_avg=1, seed=4)
    assert vcms.meta["loop"] == "closed" and vcms.n_units == 2


def test_rig_controller_stabilises_double_integrator():
    C = rig_controller(VCM, TS, bandwidth_hz=150.0)
    L = evaluate(as_discrete(VCM, TS), [150.0])[0] * evaluate(C, [150.0])[0]
    assert abs(L) == pytest.approx(1.0, rel=1e-6)


def test_ieej_models_measure_well():
    models = pytest.importorskip("hddlib.hardware.models")
    p = models.ieej_dual_stage()
    f = log_grid(200.0, 19000.0, 80)
    v = measure_frf(p.vcm, f, p.Ts, n_avg=4, noise=0.3, seed=0, line_weights=(f / f[0]) ** 2)
    z = measure_frf(p.pzt, f, p.Ts, n_avg=4, noise=0.3, seed=0)
    assert v.meta["loop"] == "closed" and z.meta["loop"] == "open"
    assert np.median(np.abs(v.response / evaluate(p.vcm_d, v.freq_hz) - 1)) < 0.02
    assert np.median(np.abs(z.response / evaluate(p.pzt_d, z.freq_hz) - 1)) < 0.02


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(freq_hz=[100.0, 30000.0]), "Nyquist"),
        (dict(freq_hz=[0.0, 100.0]), "freq_hz"),
        (dict(freq_hz=[100.0, np.nan]), "freq_hz"),
        (dict(freq_hz=[200.0, 100.0]), "freq_hz"),
        (dict(n_avg=0), "n_avg"),
        (dict(n_avg=-3), "n_avg"),
        (dict(n_avg=2.5), "n_avg"),
        (dict(amplitude=-1.0), "amplitude"),
        (dict(amplitude=np.inf), "amplitude"),
        (dict(excitation="chirp"), "excitation"),
        (dict(estimator="h2"), "estimator"),
        (dict(noise=np.ones(10)), "noise"),
        (dict(noise=-1.0), "noise"),
        (dict(noise=np.full(2 * 19200, np.nan)), "noise"),
        (dict(line_weights=np.ones(3)), "line_weights"),
        (dict(period=64), "period"),
        (dict(Ts=-1.0), "Ts"),
    ],
)
def test_bad_input_names_the_argument(kwargs, match):
    args = dict(freq_hz=F, n_avg=1, Ts=TS)
    args.update(kwargs)
    with pytest.raises((ValueError, TypeError), match=match):
        measure_frf(PZT, args.pop("freq_hz"), args.pop("Ts"), **args)


def test_bad_plants():
    with pytest.raises(ValueError, match="open loop"):
        measure_frf(VCM, F, TS, controller="open")
    with pytest.raises(ValueError, match="SISO"):
        measure_frf(control.append(PZT, PZT), F, TS)
    with pytest.raises(TypeError, match="plant"):
        measure_frf("not a model", F, TS)
    with pytest.raises(ValueError, match="plants"):
        measure_population([], F, TS)
