"""Integration tests of the Kinney chapter pipeline on the rig-measured 36-unit population.

Slow-ish (the rig measurement takes several seconds; cached for the whole file).
"""

from __future__ import annotations

import numpy as np
import pytest

from hddlib.frequency import evaluate
from hddlib.overbound import check_dense, lag_controller

K = pytest.importorskip("hddlib.figures.kinney")


@pytest.fixture(scope="module")
def cd():
    return K.chapter_data()


def test_population_and_grids(cd):
    assert cd.frf_dense.shape[0] == 36
    assert cd.freq_dense.size >= 20 * cd.idx.size  # dense grid at least 20x the design grid
    assert np.all(np.isin(cd.freq, cd.freq_dense))
    assert np.max(np.abs(cd.P_o.poles())) < 1
    # every unit inside the uncertainty set on every dense line (Eq. 10)
    assert np.all(np.abs(cd.frf_dense / cd.P_dense - 1) <= cd.dm_dense + 1e-12)


def test_lp_breaks_sdp_does_not_and_gamma_order(cd):
    lp, sdp = K.solve(method="lp"), K.solve(method="sdp")
    c_lp = check_dense(lp, cd.freq_dense, cd.dm_dense)
    c_sdp = check_dense(sdp, cd.freq_dense, cd.dm_dense)
    assert c_lp.min_spectrum < 0 < c_sdp.min_spectrum
    assert sdp.g >= lp.g_lo
    assert np.all(sdp.magnitude(cd.freq) >= cd.dm * (1 - 1e-7))


@pytest.mark.slow
def test_refined_weight_and_robust_controller(cd):
    ref = K.refined()
    assert ref.converged and ref.rounds[0][1].worst_violation_db > 0
    W = ref.result.weight()
    assert np.max(np.abs(W.poles())) < 1 and np.max(np.abs(W.zeros())) < 1
    assert np.all(np.abs(evaluate(W, cd.freq_dense)) >= cd.dm_dense * (1 - 1e-6))
    rc = K.robust_controller()
    assert np.max(np.abs(rc["WT_fine"])) <= 0.8 + 1e-9
    assert np.all(rc["true_pole_radii"] < 1)


def test_design_indices_and_controller_inputs():
    f = np.arange(100.0, 40001.0, 20.0)
    idx = K.design_indices(f, 50)
    assert idx.size <= 50 and np.all(np.diff(idx) > 0)
    with pytest.raises(ValueError, match="n_points"):
        K.design_indices(f, 1)
    with pytest.raises(ValueError, match="corner_hz"):
        lag_controller(1.0, 6e4, 1e-5)
    with pytest.raises(ValueError, match="k must"):
        lag_controller(-1.0, 100.0, 1e-5)


def test_fig4_controller_meets_servo_limits_on_the_whole_band(cd):
    """Issue 10: max |S| <= 6 dB and max |T| <= 3 dB from 1 Hz to Nyquist, |W T| < 1 where W is
    backed by data, the true relative error times |T| < 1 outside the measured band, and all 36
    true loops stable."""
    rc = K.robust_controller()
    f = rc["freq_fine"]
    assert f[0] <= 1.0 and f[-1] >= 0.499 / cd.Ts
    assert 20 * np.log10(np.max(np.abs(rc["S_fine"]))) <= K.S_MAX_DB + 1e-9
    assert 20 * np.log10(np.max(np.abs(rc["T_fine"]))) <= K.T_MAX_DB + 1e-9
    assert np.max(np.abs(rc["WT_fine"][rc["band_mask"]])) < 1
    assert rc["true_outside_peak"] < 1
    assert np.all(rc["true_pole_radii"] < 1)
    # the prescribed zeros at z = 1 make P_o follow the true units below the first line
    from hddlib.frequency import evaluate as ev
    from hddlib.hardware.models import c2d_zoh

    f_low = np.array([1.0, 10.0, 50.0])
    Pt = np.array([ev(c2d_zoh(p, cd.Ts), f_low) for p in cd.plants[:4]])
    assert np.max(np.abs(Pt / ev(cd.P_o, f_low)[None, :] - 1)) < 1
