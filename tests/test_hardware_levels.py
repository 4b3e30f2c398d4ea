"""One drive, one set of units (hddlib.hardware.levels) and the multirate baseline controller."""

import numpy as np
import pytest

from hddlib.hardware import levels as lv
from hddlib.hardware.baseline import baseline_controller, multirate_plant
from hddlib.hardware.models import c2d_zoh, ieej_dual_stage
from hddlib.hardware.servo import frequency_response


@pytest.fixture(scope="module")
def nominal():
    p = ieej_dual_stage()
    c = baseline_controller(p)
    return p, c, c.loop(p)


def test_levels_are_stated_from_public_numbers():
    assert lv.TRACK_PITCH_NM == pytest.approx(52.697)
    assert lv.SENSOR_NOISE_NM == pytest.approx(0.015 * 52.697)
    assert lv.LUMPED_NOISE_NM == lv.SENSOR_NOISE_NM
    assert lv.BAGHERIEH_SCALE == pytest.approx(lv.LUMPED_RUNOUT_NM / 100.0)
    rows = {r.name: r for r in lv.levels_table()}
    assert rows["fan vibration"].value == pytest.approx(2.84, rel=0.01)
    assert rows["sensor noise"].value == pytest.approx(0.79, rel=0.01)
    assert all(len(r.as_row()) <= 80 for r in rows.values())


def test_derived_levels_match_their_computation(nominal):
    _, _, loop = nominal
    r = lv.lumped_runout_sigma(loop)
    assert r == pytest.approx(lv.LUMPED_RUNOUT_NM, rel=0.03)
    # the lumped pair then gives the detailed PES (the definition of the level)
    det = lv.pes_sigma(loop, lv.drive_disturbances()).total
    lum = lv.pes_sigma(loop, lv.lumped_disturbances(r)).total
    assert lum == pytest.approx(det, rel=1e-6)
    assert lv.vcm_volt_calibration(runout_nm=r) == pytest.approx(lv.VCM_VOLT, rel=0.05)
    # audio vibration dominates the PES under the baseline, as in Chen & Tomizuka Fig. 10
    assert lv.audio_share(loop) > 1.0


def test_multirate_plant_without_filter_is_the_plain_zoh():
    p = ieej_dual_stage()
    f = np.geomspace(10, 25000, 200)
    a = frequency_response(multirate_plant(p.pzt, p.Ts), f)
    b = frequency_response(c2d_zoh(p.pzt, p.Ts), f)
    assert np.allclose(a, b, rtol=1e-8, atol=1e-10)
    with pytest.raises(ValueError, match="factor"):
        multirate_plant(p.pzt, p.Ts, factor=0)


def test_baseline_meets_the_benchmark_on_all_cases(nominal):
    p, c, loop = nominal
    pes = 3 * lv.pes_sigma(loop, lv.drive_disturbances(sensor_noise=False)).total
    assert abs(pes / lv.IEEJ_EXAMPLE_PES_NM - 1) <= 0.25
    f = np.geomspace(1.0, 0.99995 * 0.5 / p.Ts, 6000)
    for k in range(1, 10):
        pk = ieej_dual_stage(k)
        m = c.margins(pk, f)["dual"]
        assert m.gain_margin_db >= 4.5 and m.phase_margin_deg >= 30 and m.peak_sensitivity_db <= 9.0
        assert c.loop(pk).max_pole_modulus < 1.0
    # the time-domain PES agrees with the frequency-domain prediction
    res = loop.simulate(2**16, seed=1, **lv.drive_disturbances(sensor_noise=False))
    assert 3 * np.std(res.pes[3000:]) == pytest.approx(pes, rel=0.1)
