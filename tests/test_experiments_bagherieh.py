"""The experiments layer of the Bagherieh chapter (issues 27.5 and 28): computations in
hddlib.experiments.bagherieh as frozen, documented results, cached by argument and never caching an
exception (a failed design is a result with its status, not a stored exception); hddlib.figures.bagherieh
draws them and imports no solver, model or design module.

Fast apart from the tests marked slow (one SIMO design, about a minute on one core).
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from hddlib.datadriven import DesignError, FRFMargins
from hddlib.experiments import bagherieh as BE

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "hddlib" / "figures" / "bagherieh.py"


# ------------------------------------------------------------------------- the drawing module


# --------------------------------------------------------------------------------- the results


def test_results_say_which_verdicts_are_exact_and_which_on_the_lines():
    def text(cls):  # the docstring as one line, without emphasis
        return re.sub(r"[\s*]+", " ", cls.__doc__)

    for cls in (BE.Verification, BE.Certificate, BE.ReducedLoop):
        assert "exact" in text(cls)
    for cls in (BE.IterationHistory, BE.ScenarioLoops, BE.H2Values, BE.Margins, BE.PointwiseFloor):
        assert "on the measured lines" in text(cls) or "on the design lines" in text(cls)
    assert "not a certificate" in text(BE.ScenarioLoops) and "sampled" in text(BE.Margins)


@pytest.fixture
def no_computation(monkeypatch):
    """Fail the test if the data are measured or a design runs."""
    def boom(*a, **k):
        raise AssertionError("an argument check ran after a computation started")

    for name in ("_chapter_data", "design_simo", "design_sequential", "verify_design", "_shadow_design"):
        monkeypatch.setattr(BE, name, boom)


@pytest.mark.parametrize("call, exc, name", [
    (lambda: BE.design("SIMO9"), ValueError, "scenario"),
    (lambda: BE.design("SIMO1", "III"), ValueError, "condition"),
    (lambda: BE.design("SIMO1", weight_set="tight"), ValueError, "weight_set"),
    (lambda: BE.design_outcome("SIMO1", seed=-1), ValueError, "seed"),
    (lambda: BE.design_outcome("SIMO1", seed=1.5), ValueError, "seed"),
    (lambda: BE.design_kwargs("SIMO9"), ValueError, "scenario"),
    (lambda: BE.use_design("SIMO9", None), ValueError, "scenario"),
    (lambda: BE.chapter_data(n_avg=0), ValueError, "n_avg"),
    (lambda: BE.chapter_data(seed="2018"), TypeError, "seed"),
    (lambda: BE.noise_models(seed=-3), ValueError, "seed"),
    (lambda: BE.true_frf(1), ValueError, "n_lin"),
    (lambda: BE.history("SIMO1", "2"), ValueError, "condition"),
    (lambda: BE.loops("simo1"), ValueError, "scenario"),
    (lambda: BE.compensators("SIMO1", None), ValueError, "condition"),
    (lambda: BE.verification("SIMO1", weight_set="fig12"), ValueError, "weight_set"),
    (lambda: BE.margins("SIMO1", "III"), ValueError, "condition"),
    (lambda: BE.scenario_metrics("SIMO5"), ValueError, "scenario"),
    (lambda: BE.closed_loop_at("SIMO1", 0, "dual", "S"), ValueError, "k"),
    (lambda: BE.closed_loop_at("SIMO1", 1, "triple", "S"), ValueError, "loop"),
    (lambda: BE.closed_loop_at("SIMO1", 1, "single", "U_w_u"), ValueError, "tf"),
    (lambda: BE.reduction("SIMO1", order_kv=0), ValueError, "order_kv"),
    (lambda: BE.reduction("SIMO1", order_km=2.5), ValueError, "order_km"),
    (lambda: BE.reduced_controller("SIMO9"), ValueError, "scenario"),
    (lambda: BE.reduced_check("SIMO1"), TypeError, "names"),
    (lambda: BE.reduced_check(("SIMO1", "SIMO9")), ValueError, "scenario"),
    (lambda: BE.shadow_designs(("SISO1",)), ValueError, "SIMO"),
    (lambda: BE.shadow_designs(conditions=("III",)), ValueError, "condition"),
    (lambda: BE.shadow_designs(workers=0), ValueError, "workers"),
    (lambda: BE.stop_decision("SIMO1", "III"), ValueError, "condition"),
    (lambda: BE.precompute_designs([("SIMO1", "I", "tight")]), ValueError, "weight_set"),
    (lambda: BE.fig13_weights("yes"), TypeError, "stringent"),
    (lambda: BE.stop_knife_edge([1.0], [1.0, 2.0]), ValueError, "histories"),
])
def test_bad_arguments_named_before_any_computation(call, exc, name, no_computation):
    with pytest.raises(exc, match=name):
        call()


def test_use_design_refuses_a_design_made_with_other_settings(empty_caches):
    d = SimpleNamespace(strategy="SIMO", params={"eta_ym": 40.0**2, "condition": "I", "n_iter_max": BE.N_ITER_MAX,
                                                 "stop_rtol": BE.STOP_RTOL, "require_data_support": False})
    with pytest.raises(ValueError, match="must be SIMO"):
        BE.use_design("SIMO1", d)  # SIMO1 is eta_ym = 44^2
    BE.use_design("SIMO3", d)
    assert BE.design("SIMO3") is d and BE.design("SIMO3", "I", "default", BE.SEED) is d


# ---------------------------------------------------------------------------------- caching
@pytest.fixture
def empty_caches():
    """Run with the module's caches empty, and empty them again afterwards (a test that caches
    stand-in results must not leave them to the chapter's tests)."""
    BE.clear_caches()
    yield
    BE.clear_caches()


def _fake_data(monkeypatch):
    monkeypatch.setattr(BE, "chapter_data", lambda seed=BE.SEED: SimpleNamespace(data=("data", seed)))


def test_an_exception_is_never_cached(monkeypatch, empty_caches):
    _fake_data(monkeypatch)
    calls = []

    def failing(data, **kw):
        calls.append(kw["eta_ym"])
        raise RuntimeError("solver crashed")

    monkeypatch.setattr(BE, "design_simo", failing)
    for _ in range(2):
        with pytest.raises(RuntimeError, match="solver crashed"):
            BE.design("SIMO2")
    assert calls == [42.0**2] * 2  # the second call ran again: nothing was cached
    assert BE._design_outcome.cache_info().currsize == 0
    assert not BE._GIVEN


def test_a_failed_design_is_a_result_without_an_exception_object(monkeypatch, empty_caches):
    """An infeasible design (DesignError) is the outcome of the computation: cached as its status and
    message; design() raises a new, equal DesignError at each call."""
    _fake_data(monkeypatch)
    calls = []

    def infeasible(data, **kw):
        calls.append(1)
        raise DesignError("K_m step: stage 1 found no positive margin", "Solved, margin -0.2 <= 0", 3, 1, -0.2)

    monkeypatch.setattr(BE, "design_sequential", infeasible)
    out = BE.design_outcome("SISO1", weight_set="fig13")
    assert not out.feasible and out.design is None and out.status == "Solved, margin -0.2 <= 0"
    assert (out.iteration, out.stage, out.margin) == (3, 1, -0.2)
    assert not any(isinstance(getattr(out, f.name), BaseException) for f in dataclasses.fields(out))
    errors = []
    for _ in range(2):
        with pytest.raises(DesignError) as e:
            BE.design("SISO1", "I", "fig13")
        errors.append(e.value)
    assert errors[0] is not errors[1] and str(errors[0]) == str(errors[1])
    assert errors[0].status == out.status and errors[0].margin == -0.2
    assert calls == [1]  # one computation, one cache entry
    assert BE.design_outcome("SISO1", weight_set="fig13") is out
    ok = BE.DesignOutcome("SIMO1", "I", "default", BE.SEED, True, object(), "feasible", None, None, None, None)
    with pytest.raises(ValueError, match="feasible"):
        ok.error()


def test_one_cache_entry_per_argument_set(monkeypatch, empty_caches):
    """design("SIMO2"), design("SIMO2", "I", "default", SEED) and design("SIMO2", seed=2018.0) are one
    computation and one object; another argument set is another."""
    _fake_data(monkeypatch)
    calls = []
    monkeypatch.setattr(BE, "design_simo", lambda data, **kw: calls.append(kw["condition"]) or object())
    a = BE.design("SIMO2")
    assert BE.design("SIMO2", "I", "default", BE.SEED) is a and BE.design("SIMO2", seed=2018.0) is a
    assert BE.design_outcome("SIMO2", condition="I").design is a
    assert calls == ["I"] and BE._design_outcome.cache_info().currsize == 1
    assert BE.design("SIMO2", "II") is not a and calls == ["I", "II"]
    assert BE._design_outcome.cache_info().currsize == 2


def test_chapter_data_default_and_explicit_calls_share_one_entry(empty_caches):
    a = BE.chapter_data()
    assert BE.chapter_data(BE.SEED, 32) is a and BE.chapter_data(seed=2018.0, n_avg=32.0) is a
    assert BE._chapter_data.cache_info().currsize == 1
    assert isinstance(a, BE.ChapterData) and a.f.size == BE.N_DESIGN and len(a.plants) == 5
    f, Gv, Gm = a.lines
    assert f.size == 263 and Gv.shape == Gm.shape == (5, 263)
    np.testing.assert_array_equal(Gv, a.vcm_response)
    nm = BE.noise_models()
    assert BE.noise_models(BE.SEED) is nm and round(nm.sigma_r_nm) == 100 and nm.sigma_n_nm == pytest.approx(2.0)


def test_figures_draw_from_the_results(empty_caches):
    import matplotlib.pyplot as plt

    import hddlib.figures.bagherieh as BF

    fig = BF.fig04(BE.chapter_data())
    assert len(fig.axes) == 4
    fig5 = BF.fig05(BE.noise_models())
    assert len(fig5.axes) == 1
    ax = plt.figure().add_subplot()
    assert BF.fig05(BE.noise_models(), ax=ax) is ax.figure and ax.get_title().startswith("Noise models")
    with pytest.raises(ValueError, match="fig_id"):
        BF.fig_weights("fig99", [], {})
    plt.close("all")


def test_stop_knife_edge_returns_a_stop_decision():
    J = [100.0, 50.0, 45.0, 44.99, 44.985]
    out = BE.stop_knife_edge(J, J)
    assert isinstance(out, BE.StopDecision) and out.iterations == out.shadow_iterations == 5
    assert out.spread == 0.0 and out.label == ("≈5" if out.knife_edge else "5")


# ------------------------------------------------------------------------ the Fig. 13 weights
def test_fig13_weights_change_only_the_two_stated_bounds():
    from hddlib.datadriven import default_weights

    f = np.array([10.0, 100.0, 200.0, 2000.0])
    base = {w.label: w for w in default_weights()}
    for stringent in (False, True):
        w13 = {w.label: w for w in BE.fig13_weights(stringent)}
        assert w13.keys() == base.keys()
        changed = {k for k in base if not np.allclose(np.abs(np.asarray(w13[k].weight_on(f))),
                                                      np.abs(np.asarray(base[k].weight_on(f))))}
        assert changed == ({"d: E r→e", "d: U wv→um"} if stringent else {"d: E r→e"})
    w13 = {w.label: w for w in BE.fig13_weights(True)}
    bound_db = lambda w: -20 * np.log10(np.abs(w.weight_on(f)))  # noqa: E731
    np.testing.assert_allclose(bound_db(w13["d: E r→e"]), [-65.0, -25.0, -12.96, 10.0], atol=0.01)
    np.testing.assert_allclose(bound_db(w13["d: U wv→um"]), [30.0, 30.0, 30.0, 46.0], atol=1e-9)


def test_fig13_weights_left_the_core():
    import hddlib.datadriven as dd
    from hddlib.datadriven import strategies

    assert not hasattr(strategies, "fig13_weights") and not hasattr(dd, "fig13_weights")
    assert hasattr(strategies, "default_weights")  # the library's general default stays


# ------------------------------------------------------------------------------- one design
@pytest.mark.slow
def test_simo1_results_are_typed_cached_and_drawn():
    """SIMO1 (one design, about a minute): every result of it is typed, cached per argument set, and
    the figures draw from the results."""
    import matplotlib.pyplot as plt

    import hddlib.figures.bagherieh as BF

    v = BE.verification("SIMO1")
    assert isinstance(v, BE.Verification) and BE.verification("SIMO1", "I", BE.SEED, "default") is v
    assert max(v.max_pole_radius.values()) < 1 and v.worst_label in v.hinf_worst
    h = BE.history("SIMO1")
    assert BE.history("SIMO1", "I") is h and h.iterations == BE.iterations("SIMO1") == h.rms["e_dual"].size
    lp = BE.loops("SIMO1")
    assert lp.response("dual", "U_w_u").shape == (5, lp.f.size) and np.isrealobj(lp.response("dual", "U_w_u"))
    m = BE.margins("SIMO1")
    assert m is BE.margins("SIMO1", "I") and len(m.data) == len(m.true) == 2
    assert all(isinstance(x, FRFMargins) and x.label == "on the measured lines" for x in m.data + m.true)
    assert m.data[1].worst.gm_db == float(np.min(m.data[1].gm_db))  # the worst over the drives
    hv = BE.h2_values(BE.design("SIMO1").controller)
    assert hv.e_dual == pytest.approx(np.sqrt(BE.design("SIMO1").history["e_dual"][-1]), rel=1e-9)
    view = BE.closed_loop_at("SIMO1", 99, "dual", "S")
    assert view.k == h.iterations and BE.closed_loop_at("SIMO1", 99.0, "dual", "S") is view
    for fig in (BF.fig06([h]), BF.fig07([lp]), BF.fig09([h]), BF.fig11([BE.compensators("SIMO1")]),
                BF.fig_weights("fig18", [lp], BE.weight_bounds()), BF.closed_loop_view(view)):
        assert fig.axes
    plt.close("all")
