"""The experiments layer of the Kinney chapter (issues 27.5 and 28.1): computations in
hddlib.experiments.kinney as frozen, documented results, cached by argument and never caching an
exception; hddlib.figures.kinney draws them and imports no solver, model or design module.

Fast: no test here runs a design (the chapter's numbers are tests/test_overbound_chapter.py's).
"""

from __future__ import annotations

import types
from pathlib import Path

import numpy as np
import pytest

from hddlib.datadriven import SingleStageVerification
from hddlib.experiments import kinney as KE

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "hddlib" / "figures" / "kinney.py"


def test_results_list_their_verdict_kind():
    """Each verdict field of the verification says whether it is exact or on the measured lines."""
    doc = SingleStageVerification.__doc__
    for word in ("exact", "on the measured lines", "Models:", "Data:"):
        assert word in doc
    assert "exact" in KE.ExactChecks.__doc__ and "not a certificate" in KE.RobustController.__doc__


@pytest.mark.parametrize("call, exc, name", [
    (lambda: KE.solve(method="socp"), ValueError, "method"),
    (lambda: KE.solve(kind="absolute"), ValueError, "kind"),
    (lambda: KE.solve(order=0), ValueError, "order"),
    (lambda: KE.refined(order=2.5), ValueError, "order"),
    (lambda: KE.lp_vs_sdp(n_design=1), ValueError, "n_design"),
    (lambda: KE.chapter_data(n_design="50"), TypeError, "n_design"),
    (lambda: KE.chapter_data(seed=-1), ValueError, "seed"),
    (lambda: KE.measured_population(seed=1.5), ValueError, "seed"),
    (lambda: KE.control_relevant(refine="yes"), TypeError, "refine"),
    (lambda: KE.loosest_member(eps=0.0), ValueError, "eps"),
    (lambda: KE.loosest_member(n_circle=4), ValueError, "n_circle"),
    (lambda: KE.check_grid_fine(0.0), ValueError, "Ts"),
    (lambda: KE.band_peak(None, 100.0, 10.0), ValueError, "f_hi"),
    (lambda: KE.band_peak(None, 10.0, 100.0, n_grid=2), ValueError, "n_grid"),
])
def test_bad_arguments_named_before_any_computation(call, exc, name):
    with pytest.raises(exc, match=name):
        call()


@pytest.fixture
def empty_caches():
    """Run with the module's caches empty, and empty them again afterwards (a test that caches
    stand-in results must not leave them to the chapter's tests)."""
    KE.clear_caches()
    yield
    KE.clear_caches()


def test_an_exception_is_never_cached(monkeypatch, empty_caches):
    calls = []

    def failing_measurement(seed):
        calls.append(seed)
        raise RuntimeError("rig disconnected")

    monkeypatch.setattr(KE, "_measured_population", failing_measurement)
    for _ in range(2):
        with pytest.raises(RuntimeError, match="rig disconnected"):
            KE.chapter_data(37, seed=1)
    assert calls == [1, 1]  # the second call ran again: nothing was cached
    assert KE._chapter_data.cache_info().currsize == 0


def test_one_cache_entry_per_argument_set(monkeypatch, empty_caches):
    """solve(), solve(8, 50, "sdp", "relative") and solve(order=8.0) are one computation and one
    object; another argument set is another."""
    fake = types.SimpleNamespace(freq=np.array([1e3, 2e3]), Ts=1e-5, dm_dense=np.array([0.1, 0.2]),
                                 idx=np.array([0, 1]))
    monkeypatch.setattr(KE, "_chapter_data", lambda n_design, seed: fake)
    calls = []

    def fake_overbound(freq, Ts, wl, u0, u1, order, method, kind):
        calls.append((order, method, kind))
        return object()

    monkeypatch.setattr(KE, "overbound", fake_overbound)
    a = KE.solve()
    assert KE.solve(8, 50, "sdp", "relative") is a and KE.solve(order=8.0) is a
    assert calls == [(8, "sdp", "relative")]
    assert KE.solve(8, 50, "lp") is not a and len(calls) == 2
