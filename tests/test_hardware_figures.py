"""The chapter's figure module: settings of the rig measurements and the baseline metrics."""

import matplotlib.pyplot as plt
import numpy as np

import hddlib.figures.hardware as hwfig


def test_chapter_rig_settings_give_sqrt_n_scaling():
    e1 = hwfig.frf_errors(*hwfig.measured_frfs(1))["median"]
    e16 = hwfig.frf_errors(*hwfig.measured_frfs(16))["median"]
    assert 0.02 < e1 < 0.15 and 3.0 < e1 / e16 < 5.3
    v, z = hwfig.measured_frfs(16)
    assert v.meta["loop"] == "closed" and z.meta["loop"] == "open"
    assert np.max(np.abs(v.freq_hz - hwfig.FRF_GRID)) <= 0.5 * v.meta["line_spacing_hz"] + 1e-9


def test_baseline_figure_data():
    fig, d = hwfig.fig_baseline_loop()
    plt.close(fig)
    m = d["margins"]["dual"]
    # first gain crossover near the PZT crossover (the peak filters add crossings up to ~7 kHz)
    assert 1000 < m.crossings_hz[0] < 3500 and m.phase_margin_deg > 30 and m.gain_margin_db > 4.5
    # decoupling: S is close to Sv * Sm below the crossover (G_m_hat = z^-1 vs the ZOH PZT)
    low = d["f"] < 1000
    assert np.median(np.abs(d["S"][low] / (d["Sv"][low] * d["Sm"][low]) - 1)) < 0.2
