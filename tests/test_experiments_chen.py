"""The experiments layer of the Chen & Tomizuka chapter (issue 28): computations in
hddlib.experiments.chen as frozen, documented results, cached by normalised argument set and never
caching an exception; hddlib.figures.chen draws them and imports no solver, model or design module.

Fast: the chapter's set-up takes about a second; nothing here runs the repetitive add-on's
whole-circle Theorem 3 check (tests/test_youla_theorem3_exact.py, slow).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hddlib import youla as yk
from hddlib.experiments import chen as CE

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "hddlib" / "figures" / "chen.py"


def test_results_say_whether_a_verdict_is_exact_or_on_the_lines():
    assert "on the lines" in CE.Theorem3Curves.__doc__ and "not a certificate" in CE.Theorem3Curves.__doc__
    for cls in (CE.ModelChecks, CE.BandDesign, CE.Theorem3Check, CE.SixBandComparison, CE.DecoupledSensitivity):
        assert "exact" in cls.__doc__, cls.__name__
    assert "**exact**" in CE.__doc__ and "**on the lines**" in CE.__doc__


@pytest.fixture
def no_computation(monkeypatch):
    """Any call that reaches the chapter's set-up fails: a bad argument must be named first."""
    def computed():
        raise AssertionError("the computation started before the arguments were checked")

    monkeypatch.setattr(CE, "chapter", computed)


@pytest.mark.parametrize("call, exc, name", [
    (lambda: CE.band_curves((1000.0,), 1.5), ValueError, "alpha"),
    (lambda: CE.band_curves("1000", 0.9), TypeError, "centres"),
    (lambda: CE.band_curves((1000.0, 13000.0), 0.9), ValueError, r"centres\[1\]"),
    (lambda: CE.band_curves((), 0.9), ValueError, "centres"),
    (lambda: CE.band_curves((1000.0,), 0.9, grid="fine"), ValueError, "grid"),
    (lambda: CE.band_curves((1000.0,), 0.9, lhat="paper"), ValueError, "lhat"),
    (lambda: CE.band_curves((1000.0,), 0.9, gain="1"), TypeError, "gain"),
    (lambda: CE.narrow_bands(check_stability="yes"), TypeError, "check_stability"),
    (lambda: CE.wide_bands(alpha=1.0), ValueError, "alpha"),
    (lambda: CE.decoupled_sensitivity(-1.0), ValueError, "p2_gain_error"),
    (lambda: CE.decoupled_sensitivity(0.0, np.nan), ValueError, "p1_gain_error"),
    (lambda: CE.audio_pes_curves(addon=1), TypeError, "addon"),
    (lambda: CE.simulate_audio(n=1000), ValueError, "n"),
    (lambda: CE.simulate_audio(seed=-1), ValueError, "seed"),
    (lambda: CE.audio_pes(alpha=0.0), ValueError, "alpha"),
    (lambda: CE.peak_filter_design(depth_db=3.0), ValueError, "depth_db"),
    (lambda: CE.peak_filter_design(width_hz=0.0), ValueError, "width_hz"),
    (lambda: CE.peak_curves(width_hz=-1.0), ValueError, "width_hz"),
    (lambda: CE.six_bands(depth_db=0.0), ValueError, "depth_db"),
    (lambda: CE.rc_curves(N=0), ValueError, "N"),
    (lambda: CE.rc_curves(m=1.5), ValueError, "m"),
    (lambda: CE.rc_curves(q="abc"), TypeError, "q"),
    (lambda: CE.repetitive_factor(alpha_N=1.0), ValueError, "alpha_N"),
    (lambda: CE.rc_pes_analytic(nrro_sigma_nm=-1.0), ValueError, "nrro_sigma_nm"),
    (lambda: CE.simulate_rro(n_rev=10, n_eval=17), ValueError, "n_eval"),
    (lambda: CE.simulate_rro(n_rev=0), ValueError, "n_rev"),
    (lambda: CE.theorem3_curves("fig10"), ValueError, "Q_kind"),
    (lambda: CE.theorem3_curves("fig9", 0.0), ValueError, "scale"),
    (lambda: CE.theorem3_curves("rc", gain=0.5), ValueError, "gain"),
    (lambda: CE.theorem3_exact("none"), ValueError, "Q_kind"),
    (lambda: CE.theorem3_exact("base", gain=0.5), ValueError, "gain"),
    (lambda: CE.theorem3_exact("fig9", q=(0.0, 1.0, 0.0)), ValueError, "q"),
    (lambda: CE.theorem3_exact("fig9", tol=0.0), ValueError, "tol"),
    (lambda: CE.theorem3_check("base"), ValueError, "Q_kind"),
    (lambda: CE.matched_gain(0.0), ValueError, "depth_db"),
])
def test_bad_arguments_named_before_any_computation(no_computation, call, exc, name):
    with pytest.raises(exc, match=name):
        call()


@pytest.fixture
def empty_caches():
    """Run with the module's caches empty, and empty them again afterwards (a test that caches
    stand-in results must not leave them to the chapter's tests)."""
    CE.clear_caches()
    yield
    CE.clear_caches()


def test_an_exception_is_never_cached(monkeypatch, empty_caches):
    calls = []

    def failing_setup():
        calls.append(1)
        raise RuntimeError("benchmark unavailable")

    monkeypatch.setattr(CE, "chapter", failing_setup)
    for _ in range(2):
        with pytest.raises(RuntimeError, match="benchmark unavailable"):
            CE.wide_bands()
    assert calls == [1, 1]  # the second call ran again: nothing was cached
    assert CE._band_design.cache_info().currsize == 0 and CE._band_curves.cache_info().currsize == 0


def test_no_admissible_peak_filter_depth_is_not_cached(monkeypatch):
    """The depth search raises when no depth is admissible; the same call succeeds once the limit
    is relaxed (the failure was not cached)."""
    n0 = CE._peak_filter_design.cache_info().currsize
    monkeypatch.setattr(CE, "PEAK_SENS_LIMIT_DB", -100.0)
    for _ in range(2):
        with pytest.raises(RuntimeError, match="no admissible peak-filter depth"):
            CE.peak_filter_design(width_hz=150.0)
    assert CE._peak_filter_design.cache_info().currsize == n0
    monkeypatch.setattr(CE, "PEAK_SENS_LIMIT_DB", 3.0)
    assert CE.peak_filter_design(width_hz=150.0).depth_db < 0


def test_one_cache_entry_per_argument_set(monkeypatch, empty_caches):
    """The default call and the same arguments spelled out are one computation and one object;
    another argument set is another."""
    a = CE.wide_bands()
    assert CE.wide_bands((1000.0, 2300.0), 0.9, True) is a
    assert CE.wide_bands([1000, 2300], alpha=0.9) is a and CE.wide_bands(np.array([1000.0, 2300.0])) is a
    assert CE._band_design.cache_info().currsize == 1
    assert CE.wide_bands(alpha=0.8) is not a and CE._band_design.cache_info().currsize == 2
    assert CE.decoupled_sensitivity() is CE.decoupled_sensitivity(0, 0.0)
    assert CE.rc_curves() is CE.rc_curves(310, 2, 0.99, [0.25, 0.5, 0.25])
    assert CE.peak_filter_design() is CE.peak_filter_design(CE.FIG11_CENTRES, 0.98, None, (1 - 0.98) / (np.pi * CE.TS))
    assert CE.theorem3_curves("fig11_matched") is CE.theorem3_curves(
        "fig11_matched", 1.0, CE.matched_gain(CE.peak_filter_design().depth_db))
    # the whole-circle check: the repetitive add-on's low-pass defaults to RC_Q (stand-in solver)
    calls = []

    def fake_exact(*args, tol):
        calls.append(tol)
        return object()

    monkeypatch.setattr(yk, "theorem3_index_exact", fake_exact)
    monkeypatch.setattr(CE, "_thm3_addon", lambda kind, gain, q: None)
    r = CE.theorem3_exact("rc")
    assert CE.theorem3_exact("rc", None, CE.RC_Q, 1e-3) is r and CE.theorem3_exact("rc", q=[0.25, 0.5, 0.25]) is r
    assert calls == [1e-3]


def test_figures_draw_the_results_into_given_axes():
    """Each drawing function takes a result and draws into the caller's axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hddlib.figures import chen as C

    ch = CE.chapter()
    single = [(C.fig04, (ch, CE.model_checks())), (C.fig07, (CE.decoupled_sensitivity(),)),
              (C.fig10, (CE.audio_pes(),)), (C.fig13, (CE.repetitive_factor(),)),
              (C.fig_thm3, (CE.theorem3_check("fig9"),))]
    pair = [(C.fig05, (CE.plant_responses(),)), (C.fig06, (ch,)), (C.fig_lhat, (ch,)),
            (C.fig08, (CE.narrow_bands(),)), (C.fig09, (CE.wide_bands(),)), (C.fig11, (CE.six_bands(),)),
            (C.fig12, (CE.simulate_rro(),))]
    for fn, args in single:
        fig, ax = plt.subplots()
        assert fn(*args, ax=ax) is fig and ax.lines, fn.__name__
        plt.close(fig)
    for fn, args in pair:
        fig, axes = plt.subplots(2, 1)
        assert fn(*args, axes=axes) is fig and all(a.lines for a in axes), fn.__name__
        plt.close(fig)
