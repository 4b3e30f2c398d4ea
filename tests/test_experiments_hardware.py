"""The experiments layer of the chapter "The simulated drive" (issue 28): computations in
hddlib.experiments.hardware as frozen, documented results, cached by normalised argument set and
never caching an exception; hddlib.figures.hardware draws them and imports no solver, model or
design module.

Fast: the tests replace the rig and the simulator by stand-ins where they count calls; the
chapter's numbers are tests/test_hardware_figures.py's.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from hddlib.experiments import hardware as HX
from hddlib.frequency import FRFData
from hddlib.hardware.servo import ServoResult

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "hddlib" / "figures" / "hardware.py"


# ------------------------------------------------------------------------------------ layering


def test_figures_module_computes_nothing():
    """Every public function of the figures module draws (``fig_*``) or is ``reproduce``."""
    tree = ast.parse(FIGURES.read_text())
    names = [n.name for n in tree.body if isinstance(n, ast.FunctionDef) and not n.name.startswith("_")]
    assert names and all(n.startswith("fig_") or n == "reproduce" for n in names), names


# ------------------------------------------------------------------------------------ results


def test_results_say_what_kind_of_verdict_they_hold():
    assert "on the excited lines" in HX.FRFErrors.__doc__
    assert "on a grid" in HX.Baseline.__doc__ and "on the grid" in HX.BaselineCases.__doc__
    assert "exact" in HX.CaseCheck.__doc__ and "finite records" in HX.PESSpectra.__doc__
    assert "never cached" in HX.SimSpeed.__doc__


# ------------------------------------------------------------------------------------ arguments
@pytest.mark.parametrize("call, exc, name", [
    (lambda: HX.measured_frfs(n_avg=0), ValueError, "n_avg"),
    (lambda: HX.measured_frfs(n_avg=2.5), ValueError, "n_avg"),
    (lambda: HX.measured_frfs(n_avg="16"), TypeError, "n_avg"),
    (lambda: HX.measured_frfs(sensor_sigma_nm=-1.0), ValueError, "sensor_sigma_nm"),
    (lambda: HX.measured_frfs(sensor_sigma_nm="0.79"), TypeError, "sensor_sigma_nm"),
    (lambda: HX.measured_frfs(seed=-1), ValueError, "seed"),
    (lambda: HX.measured_frfs(excitation="chirp"), ValueError, "excitation"),
    (lambda: HX.rig_noise(float("nan")), ValueError, "sensor_sigma_nm"),
    (lambda: HX.frf_errors("vcm", None), TypeError, "vcm_frf"),
    (lambda: HX.frf_comparison(n_avgs=()), ValueError, "n_avgs"),
    (lambda: HX.frf_comparison(n_avgs=(1, 0)), ValueError, "n_avgs"),
    (lambda: HX.frf_comparison(n_avgs=16), TypeError, "n_avgs"),
    (lambda: HX.frf_comparison(sensor_sigma_nm=-0.1), ValueError, "sensor_sigma_nm"),
    (lambda: HX.population(spread_scale=-1.0), ValueError, "spread_scale"),
    (lambda: HX.population(seed=1.5), ValueError, "seed"),
    (lambda: HX.population(with_suspensions="yes"), TypeError, "with_suspensions"),
    (lambda: HX.disturbances(n=1000), ValueError, "n"),
    (lambda: HX.disturbances(seed=-3), ValueError, "seed"),
    (lambda: HX.baseline_cases(n_grid=2), ValueError, "n_grid"),
    (lambda: HX.baseline_pes(n=0), ValueError, "n"),
    (lambda: HX.baseline_pes(sensor_sigma_nm=float("inf")), ValueError, "sensor_sigma_nm"),
    (lambda: HX.baseline_pes(structure="parallel"), ValueError, "structure"),
    (lambda: HX.pes_spectra(n=4096), ValueError, "n"),
    (lambda: HX.pes_spectra(seed=None), TypeError, "seed"),
    (lambda: HX.sim_speed(n=0), ValueError, "n"),
])
def test_bad_arguments_named_before_any_computation(call, exc, name, monkeypatch):
    def no_computation(*a, **k):
        raise AssertionError("computed before checking the arguments")

    for fn in ("measure_frf", "ieej_dual_stage", "dual_stage_sets", "baseline_controller", "pes_spectrum",
               "loop_margins"):
        monkeypatch.setattr(HX, fn, no_computation)
    with pytest.raises(exc, match=name):
        call()


# ------------------------------------------------------------------------------------ caching
@pytest.fixture
def empty_caches():
    """Run with the module's caches empty, and empty them again afterwards (a test that caches
    stand-in results must not leave them to the chapter's tests)."""
    HX.clear_caches()
    yield
    HX.clear_caches()


def _fake_frf(plant, freq_hz, Ts, **kw):
    return FRFData(np.asarray(freq_hz, float), np.ones(len(freq_hz), complex), Ts, meta=dict(kw))


def test_an_exception_is_never_cached(monkeypatch, empty_caches):
    calls = []

    def failing_rig(plant, freq_hz, Ts, **kw):
        calls.append(kw["seed"])
        raise RuntimeError("rig disconnected")

    monkeypatch.setattr(HX, "measure_frf", failing_rig)
    for _ in range(2):
        with pytest.raises(RuntimeError, match="rig disconnected"):
            HX.measured_frfs(4, seed=7)
        with pytest.raises(RuntimeError, match="rig disconnected"):
            HX.frf_comparison((4,), seed=7)
    assert calls == [7, 7, 7, 7]  # every call ran again: nothing was cached
    assert HX._measured_frfs.cache_info().currsize == 0 and HX._frf_comparison.cache_info().currsize == 0
    # once the rig works, the same call computes and is cached
    monkeypatch.setattr(HX, "measure_frf", _fake_frf)
    m = HX.measured_frfs(4, seed=7)
    assert HX.measured_frfs(4, seed=7) is m and HX._measured_frfs.cache_info().currsize == 1


def test_one_cache_entry_for_the_default_and_the_explicit_call(monkeypatch, empty_caches):
    """measured_frfs(), measured_frfs(16, None, 3, "multisine") and measured_frfs(16.0) are one
    computation and one object; another argument set is another."""
    calls = []

    def counting_rig(plant, freq_hz, Ts, **kw):
        calls.append((kw["n_avg"], kw["seed"]))
        return _fake_frf(plant, freq_hz, Ts, **kw)

    monkeypatch.setattr(HX, "measure_frf", counting_rig)
    a = HX.measured_frfs()
    assert HX.measured_frfs(16, None, 3, "multisine") is a and HX.measured_frfs(16.0, seed=3) is a
    assert calls == [(16, 3), (16, 3)]  # the VCM and the PZT, once
    assert HX.measured_frfs(16, 0.79) is not a and len(calls) == 4
    assert HX._measured_frfs.cache_info().currsize == 2
    # the comparison reuses those measurements and is itself one entry for equal arguments
    c = HX.frf_comparison()
    assert HX.frf_comparison([1, 16], None, 3) is c and HX.frf_comparison((1.0, 16)) is c
    assert c.measurements[16] is a and len(calls) == 6  # only the 1-average experiment is new


def test_pes_none_is_the_nss_level_and_one_entry(monkeypatch, empty_caches):
    """``sensor_sigma_nm=None`` is normalised to the NSS level: one record for both spellings."""
    n = 40
    z = np.zeros(n + 2)
    rec = ServoResult(HX.TS_IEEJ, z, z, z, None, z, None, z, z, meta={})
    calls = []

    def fake_parts(n_, seed, structure):
        calls.append((n_, seed, structure))
        return rec, rec, 2

    monkeypatch.setattr(HX, "_pes_parts", fake_parts)
    a = HX.baseline_pes(n)
    sigma = HX._nss_sigma_nm()
    assert 0.78 < sigma < 0.80 and a.sensor_sigma_nm == sigma
    assert HX.baseline_pes(n, HX.SEED, sigma, "decoupled") is a and HX.baseline_pes(n, seed=3.0) is a
    assert calls == [(n, 3, "decoupled")]
    assert HX.baseline_pes(n, sensor_sigma_nm=0) is not a and HX._baseline_pes.cache_info().currsize == 2


def test_clear_caches_empties_every_cache():
    for fn in HX._CACHED:
        assert hasattr(fn, "cache_clear")
    HX.clear_caches()
    assert all(fn.cache_info().currsize == 0 for fn in HX._CACHED)
