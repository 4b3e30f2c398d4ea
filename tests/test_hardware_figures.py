"""The chapter's rig settings and baseline loop (hddlib.experiments.hardware), and the figures of
hddlib.figures.hardware drawn from those results."""

import matplotlib.pyplot as plt
import numpy as np

import hddlib.experiments.hardware as HX
import hddlib.figures.hardware as hwfig


def test_chapter_rig_settings_give_sqrt_n_scaling():
    e1 = HX.measured_frfs(1).errors.median
    e16 = HX.measured_frfs(16).errors.median
    assert 0.02 < e1 < 0.15 and 3.0 < e1 / e16 < 5.3
    m = HX.measured_frfs(16)
    v, z = m.vcm, m.pzt
    assert v.meta["loop"] == "closed" and z.meta["loop"] == "open"
    assert np.max(np.abs(v.freq_hz - HX.FRF_GRID)) <= 0.5 * v.meta["line_spacing_hz"] + 1e-9
    # the stored errors are those of frf_errors on the pair
    e = HX.frf_errors(v, z)
    assert e.median == m.errors.median and np.array_equal(e.vcm, m.errors.vcm)


def test_baseline_figure_data():
    d = HX.baseline_loop()
    fig = hwfig.fig_baseline_loop(d)
    assert len(fig.axes) == 2
    plt.close(fig)
    m = d.margins["dual"]
    # first gain crossover near the PZT crossover (the peak filters add crossings up to ~7 kHz)
    assert 1000 < m.crossings_hz[0] < 3500 and m.phase_margin_deg > 30 and m.gain_margin_db > 4.5
    # decoupling: S is close to Sv * Sm below the crossover (G_m_hat = z^-1 vs the ZOH PZT)
    low = d.f < 1000
    assert np.median(np.abs(d.S[low] / (d.Sv[low] * d.Sm[low]) - 1)) < 0.2
    # L is the sum of its two paths
    np.testing.assert_allclose(d.L, d.vcm_path + d.pzt_path, rtol=1e-12)


def test_every_figure_draws_from_its_result():
    """Each figure takes its experiment result; the widget variants draw the lighter layouts."""
    cases = [
        (hwfig.fig_actuators, (HX.actuators(),), 4),
        (hwfig.fig_chen_fig05, (HX.chen_fig05(),), 2),
        (hwfig.fig_population, (HX.population(),), 3),
        (hwfig.fig_population, (HX.population(0.5, with_suspensions=False),), 2),
        (hwfig.fig_disturbances, (HX.disturbances(),), 2),
        (hwfig.fig_frf_measured, (HX.frf_comparison(),), 6),
        (lambda c: hwfig.fig_frf_measured(c, coherence=False), (HX.frf_comparison((1, 4), 2.0),), 4),
        (hwfig.fig_pes, (HX.pes_spectra(n=2**15, sensor_sigma_nm=2.0),), 2),
    ]
    for fn, args, n_axes in cases:
        fig = fn(*args)
        assert len(fig.axes) == n_axes, fn
        plt.close(fig)
