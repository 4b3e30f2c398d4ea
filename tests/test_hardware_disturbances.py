"""Tests of hddlib.hardware.disturbances: published levels, PSD of generated series, seeds, errors."""

import numpy as np
import pytest
from scipy.signal import welch

from hddlib.frequency import h2_norm_grid
from hddlib.hardware.disturbances import (
    IEEJ_FAN_MODES,
    RepeatableRunout,
    RunoutSpectrum,
    ShapedNoise,
    SumDisturbance,
    WhiteNoise,
    audio_vibration,
    bagherieh_noise,
    bagherieh_runout,
    bagherieh_spectra,
    chen_rro,
    ieej_fan_vibration,
    ieej_rotational_vibration,
    ieej_rro,
    ieej_sensor_noise,
    spectral_sample,
)
from hddlib.hardware.models import IEEJ_TRACK_PITCH_NM, TS_IEEJ

TS = TS_IEEJ
N = 2**18
BANDS = [(20, 200), (200, 900), (900, 1200), (2000, 2600), (2600, 4000), (4000, 5500), (5500, 6200),
         (6200, 7200), (7200, 10000), (10000, 18000), (18000, 24000)]


def _band_ratios(dist, x, Ts, nperseg=8192):
    """Welch band powers of x over the model's band powers (band powers are leakage-robust)."""
    f, P = welch(x, fs=1 / Ts, nperseg=nperseg)
    S = dist.psd(f)
    out = []
    for lo, hi in BANDS:
        m = (f >= lo) & (f < hi)
        if m.sum() > 3 and np.trapezoid(S[m], f[m]) > 1e-6 * np.trapezoid(S, f):
            out.append(np.trapezoid(P[m], f[m]) / np.trapezoid(S[m], f[m]))
    return np.array(out)


@pytest.mark.parametrize("make", [ieej_fan_vibration, ieej_rotational_vibration, audio_vibration,
                                  bagherieh_runout, bagherieh_noise, ieej_sensor_noise])
def test_generated_psd_matches_spectrum(make):
    """Tolerance: every band power of the Welch estimate within 12 % of the model's, total within 8 %.

    (5.2 s of data; the run-out's variance sits below ~100 Hz, so its total has only a few thousand
    independent samples: a 1 sigma scatter of about 2.5 %.)
    """
    d = make()
    x = d.sample(N, TS, np.random.default_rng(7))
    r = _band_ratios(d, x, TS)
    assert r.size >= 3
    np.testing.assert_allclose(r, 1.0, atol=0.12)
    assert np.mean(x**2) == pytest.approx(d.variance(TS), rel=0.08)


def test_sample_lengths():
    for d in (ieej_fan_vibration(), bagherieh_runout(), ieej_sensor_noise(), ieej_rro()):
        for n in (1, 3, 100_001):
            assert d.sample(n, TS, np.random.default_rng(0)).shape == (n,)


def test_spectral_sample_generic_callable():
    psd = lambda f: 1e-3 * (1 + (np.asarray(f) / 3000.0) ** 2) ** -2  # noqa: E731
    x = spectral_sample(psd, N, 1e-5, np.random.default_rng(3))
    f, P = welch(x, fs=1e5, nperseg=4096)
    m = (f > 100) & (f < 8000)
    np.testing.assert_allclose(np.mean(P[m] / psd(f[m])), 1.0, atol=0.05)


def test_fan_vibration_published_level_and_peaks():
    fan = ieej_fan_vibration()
    sigma = np.sqrt(fan.variance(TS))
    assert sigma == pytest.approx(2.8, abs=0.15)  # facts.md: about 2.8 nm 1 sigma open loop
    np.testing.assert_allclose(fan.peaks_hz(), [m[1] for m in IEEJ_FAN_MODES], rtol=1e-12)
    f = np.linspace(1000, 12000, 22001)
    assert f[np.argmax(fan.psd(f))] == pytest.approx(6660, abs=5)  # the sharpest strong mode
    assert fan.enters == "output" and fan.units == "nm"


def test_rotational_vibration_enters_vcm_input():
    rv = ieej_rotational_vibration()
    assert rv.enters == "vcm_input"
    f = np.array([1.0, 250.0, 5000.0, 20000.0])
    S = rv.psd(f)
    assert S[1] > S[0] > S[2] > S[3] > 0  # resonance at 250 Hz, then roll-off


def test_seeds_reproducible_and_distinct():
    fan = ieej_fan_vibration()
    a = fan.sample(5000, TS, np.random.default_rng(11))
    b = fan.sample(5000, TS, np.random.default_rng(11))
    c = fan.sample(5000, TS, np.random.default_rng(12))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    np.testing.assert_array_equal(fan.sample(100, TS, 5), fan.sample(100, TS, np.random.default_rng(5)))
    w = ieej_sensor_noise()
    np.testing.assert_array_equal(w.sample(100, TS, 1), w.sample(100, TS, 1))


def test_sensor_noise_nss_rule():
    s = ieej_sensor_noise()
    assert np.sqrt(s.variance(TS)) == pytest.approx(0.015 * IEEJ_TRACK_PITCH_NM, rel=1e-12)
    assert s.enters == "sensor"


def test_ieej_rro_level_line_spectrum_and_period():
    rro = ieej_rro(seed=3)
    assert np.sqrt(rro.variance(TS)) == pytest.approx(0.5, rel=1e-12)
    assert rro.harmonics_hz[-1] < 0.5 / TS
    x = rro.sample(420 * 6, TS)
    np.testing.assert_allclose(x[420:840], x[:420], atol=1e-9)  # repeats every revolution
    assert np.sqrt(np.mean(x**2)) == pytest.approx(0.5, rel=1e-6)
    # the line spectrum on a grid integrates to the harmonic powers
    f = np.linspace(0, 0.5 / TS - 1, 5001)
    S = rro.psd(f)
    df = f[1] - f[0]
    assert np.sum(S) * df == pytest.approx(0.25, rel=1e-9)
    # and Welch of the series puts the same power around each harmonic (window leakage included)
    fw, P = welch(rro.sample(2**16, TS), fs=1 / TS, nperseg=2**14, window="hann")
    for k in (1, 50, 200):
        m = np.abs(fw - 120.0 * k) < 40
        assert np.trapezoid(P[m], fw[m]) == pytest.approx(rro.line_powers()[k - 1], rel=0.1)
    assert ieej_rro(seed=3).phases_rad[0] == rro.phases_rad[0]
    assert ieej_rro(seed=4).phases_rad[0] != rro.phases_rad[0]


def test_chen_rro_fundamental_and_period():
    r = chen_rro(N=310, Ts=40e-6)
    assert r.fundamental_hz == pytest.approx(1 / (310 * 40e-6))
    x = r.sample(310 * 3, 40e-6)
    np.testing.assert_allclose(x[310:620], x[:310], atol=1e-9)
    assert r.amplitudes_nm[1] == pytest.approx(r.amplitudes_nm[0] / 2)


def test_audio_vibration_peaks_and_levels():
    a = audio_vibration()
    f = np.linspace(200, 5000, 9601)
    S = a.psd(f)
    lo, hi = f < 1600, f >= 1600
    assert f[lo][np.argmax(S[lo])] == pytest.approx(1000, abs=2)
    assert f[hi][np.argmax(S[hi])] == pytest.approx(2300, abs=3)
    assert np.sqrt(a.variance(TS)) == pytest.approx(5.0, rel=0.02)  # sqrt(4^2 + 3^2)
    # "wide": half-power width of the 1 kHz peak about 2 zeta f = 160 Hz
    one = audio_vibration(peaks_hz=[1000.0], sigmas_nm=[1.0], zetas=[0.08])
    S1 = one.psd(f)
    width = np.ptp(f[S1 >= S1.max() / 2])
    assert width == pytest.approx(160, rel=0.05)


def test_bagherieh_spectra_units_and_shape():
    f = np.linspace(10, 19000, 200)
    R, N_ = bagherieh_spectra(f)
    assert np.all(np.diff(R) < 0)  # inversely related to frequency
    assert np.all(R > N_)  # run-out dominant
    np.testing.assert_allclose(N_, N_[0])
    # H2 norm on a full grid = 1 sigma in units of 10 nm (100 nm -> 10, 2 nm -> 0.2)
    g = np.linspace(0, 0.5 / TS * (1 - 1e-9), 200001)
    Rg, Ng = bagherieh_spectra(g)
    assert h2_norm_grid(Rg, g, TS) == pytest.approx(10.0, rel=1e-3)
    assert h2_norm_grid(Ng, g, TS) == pytest.approx(0.2, rel=1e-3)
    assert np.sqrt(bagherieh_runout().variance(TS)) == pytest.approx(100.0, rel=1e-9)


def test_sum_disturbance():
    s = ieej_fan_vibration() + ieej_rro()
    assert isinstance(s, SumDisturbance)
    with pytest.raises(ValueError, match="enter"):
        ieej_fan_vibration() + ieej_sensor_noise()


def test_plausible_open_loop_three_sigma():
    """Fan NRRO + RRO + sensor noise: about 9 nm 3 sigma open loop at the IEEJ rate."""
    tot = ieej_fan_vibration().variance(TS) + ieej_rro().variance(TS) + ieej_sensor_noise().variance(TS)
    assert 7.0 < 3 * np.sqrt(tot) < 11.0


@pytest.mark.parametrize("n, exc", [(0, ValueError), (-3, ValueError), (2.5, TypeError), (True, TypeError)])
def test_bad_counts(n, exc):
    with pytest.raises(exc, match="n must"):
        ieej_fan_vibration().sample(n, TS, np.random.default_rng(0))
    with pytest.raises(exc, match="n must"):
        ieej_rro().sample(n, TS)


def test_bad_inputs():
    fan = ieej_fan_vibration()
    with pytest.raises(ValueError, match="Ts"):
        fan.sample(10, 0.0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="Ts"):
        fan.sample(10, np.nan, np.random.default_rng(0))
    with pytest.raises(TypeError, match="rng"):
        fan.sample(10, TS, None)
    with pytest.raises(ValueError, match="Nyquist"):
        fan.psd([100.0, 0.5 / TS], Ts=TS)
    with pytest.raises(ValueError, match="freq_hz"):
        fan.psd([100.0, np.inf])
    with pytest.raises(ValueError, match="freq_hz"):
        fan.psd([-1.0])
    with pytest.raises(ValueError, match="Nyquist"):
        bagherieh_spectra([10.0, 30000.0])
    with pytest.raises(ValueError, match="Nyquist"):
        ieej_rro(n_harmonics=300).sample(100, TS)
    with pytest.raises(ValueError, match="same length"):
        audio_vibration(peaks_hz=[1000.0, 2300.0], sigmas_nm=[1.0])
    with pytest.raises(ValueError, match="phases_rad"):
        RepeatableRunout(120.0, [1.0, 2.0], [0.0])
    with pytest.raises(ValueError, match="amplitudes_nm"):
        RepeatableRunout(120.0, [np.nan])
    with pytest.raises(ValueError, match="stable"):
        ShapedNoise([([1.0], [1.0, -1.0])], 1.0)
    with pytest.raises(ValueError, match="level"):
        WhiteNoise(-1.0)
    with pytest.raises(ValueError, match="corner_hz"):
        RunoutSpectrum(1.0, 0.0)
    with pytest.raises(ValueError, match="n_harmonics"):
        chen_rro(N=310, n_harmonics=200)
