"""The experiments layer of the capstone (issues 27.5 and 28): computations in
hddlib.experiments.capstone as frozen, documented results, cached by argument and never caching an
exception; hddlib.figures.capstone and hddlib.figures.production draw them and import no solver,
model or design module; hddlib.production keeps no drawing.

Fast: no test here runs a design or a lot; the tables and figures are checked on a lot made up
in the test (the chapter's numbers are tests/test_capstone.py's and the notebook's).
"""

from __future__ import annotations

import dataclasses
import types
from pathlib import Path

import numpy as np
import pytest

from hddlib import production as pr
from hddlib import yield_cli as ycli
from hddlib.datadriven import DesignError
from hddlib.experiments import capstone as cp
from hddlib.hardware.levels import TRACK_PITCH_NM

ROOT = Path(__file__).resolve().parents[1]
FIGURES = {name: ROOT / "hddlib" / "figures" / f"{name}.py" for name in ("capstone", "production")}

#: The only parts of hddlib a drawing module of these two chapters imports.
ALLOWED_HDDLIB = ("hddlib.experiments", "hddlib.plotting", "hddlib.reproduce", "hddlib.figures")


def _under(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


# ------------------------------------------------------------------------------------- layers


def test_the_engine_computes_the_histogram_and_does_not_draw_it():
    """The yield engine's histogram is data (``LotHistogram``); hddlib.figures.production draws it
    (the imports themselves are checked by tests/test_layering.py)."""
    assert not hasattr(pr.YieldResult, "fig_histogram") and hasattr(pr.YieldResult, "histogram")


def test_the_chapter_lives_in_experiments_and_its_code_keys_the_controller_cache():
    assert not (ROOT / "hddlib" / "capstone.py").exists()
    assert "hddlib.experiments.capstone" in ycli._DESIGN_MODULES
    assert not any(x.startswith("experiments") for x in ycli._NOT_DESIGN_SOURCES)
    assert "figures/" in ycli._NOT_DESIGN_SOURCES


# ------------------------------------------------------------------------------------ results


def test_results_say_what_kind_of_verdict_they_hold():
    for cls in (cp.Uncertainty, cp.Theorem3Lines):
        assert "on the measured lines" in cls.__doc__, cls.__name__
    for cls in (cp.LotYields, cp.NominalCheck, cp.AddOn, cp.YieldRow):
        assert "exact" in cls.__doc__.lower(), cls.__name__
    assert "Wilson 95 %" in cp.YieldRow.__doc__ and "exact" in cp.theorem3_exact.__doc__


def test_lot_yields_is_a_read_only_mapping_in_the_order_given():
    lot = cp.LotYields({"b": 2, "a": 1}, 3.5)
    assert list(lot) == ["b", "a"] and lot["a"] == 1 and "b" in lot and "_seconds" not in lot
    assert len(lot) == 2 and dict(lot.items()) == {"b": 2, "a": 1} and lot.seconds == 3.5
    with pytest.raises(TypeError):
        lot["c"] = 3
    with pytest.raises(KeyError):
        lot["c"]


def test_yield_row_and_paired_row_carry_every_criterion_and_test_field():
    rows = {f.name for f in dataclasses.fields(cp.YieldRow)}
    assert set(pr.CRITERIA) <= rows
    paired = {f.name for f in dataclasses.fields(cp.PairedRow)}
    assert {f.name for f in dataclasses.fields(pr.PairedComparison)} <= paired


# ------------------------------------------------------------------------------ bad arguments
@pytest.mark.parametrize("call, exc, name", [
    (lambda: cp.design_lot(1), ValueError, "n_drives"),
    (lambda: cp.design_lot("24"), TypeError, "n_drives"),
    (lambda: cp.design_lot(seed=-1), ValueError, "seed"),
    (lambda: cp.design_lot(n_avg=0), ValueError, "n_avg"),
    (lambda: cp.uncertainty("arm", 4), ValueError, "actuator"),
    (lambda: cp.uncertainty("vcm", 0), ValueError, "order"),
    (lambda: cp.uncertainty("vcm", 2.5), ValueError, "order"),
    (lambda: cp.weight_sweep("vcm", orders=()), ValueError, "orders"),
    (lambda: cp.weight_sweep("vcm", tol_db=-1.0), ValueError, "tol_db"),
    (lambda: cp.data_driven_design(n_iter=0), ValueError, "n_iter"),
    (lambda: cp.data_driven_design(s_bound_db=-1.0), ValueError, "s_bound_db"),
    (lambda: cp.data_driven_design(s_bound_db="3"), ValueError, "s_bound_db"),
    (lambda: cp.nominal_w_design(order=2.5), ValueError, "order"),
    (lambda: cp.design_weights(s_bound_db=True), ValueError, "s_bound_db"),
    (lambda: cp.addon("nominal"), ValueError, "which"),
    (lambda: cp.addon(widths=(1.0,)), ValueError, "widths"),
    (lambda: cp.addon(widths=(10.0, 10.0, 10.0, 160.0, -1.0)), ValueError, "widths"),
    (lambda: cp.addon_widths("x"), ValueError, "which"),
    (lambda: cp.theorem3(with_addon="yes"), TypeError, "with_addon"),
    (lambda: cp.theorem3(order=0), ValueError, "order"),
    (lambda: cp.theorem3_exact(tol=0.0), ValueError, "tol"),
    (lambda: cp.theorem3_delta_m("x"), ValueError, "which"),
    (lambda: cp.chapter_yields(n_drives=0), ValueError, "n_drives"),
    (lambda: cp.fresh_lot_yields(workers=-1), ValueError, "workers"),
    (lambda: cp.tight_sweep(bounds=()), ValueError, "bounds"),
    (lambda: cp.tight_sweep(bounds=(2.5, "3")), ValueError, "s_bound_db"),
    (lambda: cp.ship_check(seed=-1), ValueError, "seed"),
    (lambda: cp.ship_check(s_bound_db=0.0), ValueError, "s_bound_db"),
    (lambda: cp.tight_notched(0.0), ValueError, "s_bound_db"),
    (lambda: cp.notched("nominal"), ValueError, "which"),
    (lambda: cp.lot_yield({}), ValueError, "controllers"),
    (lambda: cp.shipped(object()), TypeError, "design"),
    (lambda: cp.audio_pes(types.SimpleNamespace(data=None), 1.0), ValueError, "audio"),
])
def test_bad_arguments_named_before_any_computation(call, exc, name):
    with pytest.raises(exc, match=name):
        call()


# -------------------------------------------------------------------------------------- caches
@pytest.fixture
def empty_caches():
    """Run with the module's caches empty, and empty them again afterwards (a test that caches
    stand-in results must not leave them to the chapter's tests)."""
    cp.clear_caches()
    yield
    cp.clear_caches()


def test_an_exception_is_never_cached(monkeypatch, empty_caches):
    calls = []

    def failing_population(n, seed):
        calls.append((n, seed))
        raise RuntimeError("rig disconnected")

    monkeypatch.setattr(cp, "dual_stage_sets", failing_population)
    for _ in range(2):
        with pytest.raises(RuntimeError, match="rig disconnected"):
            cp.design_lot(3, seed=1)
    assert calls == [(3, 1), (3, 1)]  # the second call ran again: nothing was cached
    assert cp._design_lot.cache_info().currsize == 0


def _fake_lot(monkeypatch):
    data = types.SimpleNamespace(freq_hz=np.array([10.0, 20.0]), Ts=1e-4, R=np.ones(2), N=np.ones(2),
                                 stab_freq_hz=np.array([30.0]))
    monkeypatch.setattr(cp, "_design_lot", lambda n_drives, seed, n_avg: types.SimpleNamespace(data=data))


def test_an_infeasible_design_is_a_cached_result_not_an_exception(monkeypatch, empty_caches):
    _fake_lot(monkeypatch)
    u = types.SimpleNamespace(F_nom=np.ones(3, complex), W=None)
    monkeypatch.setattr(cp, "_uncertainty", lambda actuator, order, n, seed: u)
    monkeypatch.setattr(cp, "DualStageData", lambda *a: "nominal data")
    calls = []

    def infeasible(data, **kw):
        calls.append(data)
        raise DesignError("no feasible controller at the first iteration", "PrimalInfeasible")

    monkeypatch.setattr(cp, "_strategies", types.SimpleNamespace(design_simo=infeasible, STOP_RTOL=1e-3))
    d = cp.nominal_w_design(8, 4)
    assert isinstance(d, cp.DesignFailure) and not isinstance(d, BaseException)
    assert not hasattr(d, "controller") and d.kind == "DesignError" and "no feasible" in str(d)
    assert cp.nominal_w_design(8.0, 4) is d and calls == ["nominal data"]


def test_one_cache_entry_per_argument_set(monkeypatch, empty_caches):
    """data_driven_design(), data_driven_design(8, 5.0) and data_driven_design(n_iter=8.0,
    s_bound_db=5) are one design and one object; another bound is another."""
    _fake_lot(monkeypatch)
    calls = []

    def fake_design(data, weights, n_iter, **kw):
        calls.append((n_iter, kw["eta_ym"]))
        return object()

    monkeypatch.setattr(cp, "_strategies", types.SimpleNamespace(design_simo=fake_design, STOP_RTOL=1e-3))
    a = cp.data_driven_design()
    assert cp.data_driven_design(8, 5.0) is a and cp.data_driven_design(n_iter=8.0, s_bound_db=5) is a
    assert calls == [(8, cp.design_limits().eta_ym)]
    assert cp.data_driven_design(s_bound_db=4) is not a and len(calls) == 2


# ------------------------------------------------------------ tables and figures on a made-up lot
def _made_up_lot(n: int = 60, seed: int = 0, shift: float = 0.0, unstable=(3, 17)) -> pr.YieldResult:
    """Per-drive results of ``n`` drives as the engine returns them (no drive is evaluated)."""
    rng = np.random.default_rng(seed)
    stable = np.ones(n, bool)
    stable[list(unstable)] = False
    gm = rng.normal(6.0 + shift, 1.5, n)
    gm[5] = np.inf  # no phase crossover
    d = {"index": np.arange(n), "stable": stable,
         "pole_radius": np.where(stable, rng.uniform(0.99, 0.9999, n), 1.001 + 0.01 * np.arange(n) / n),
         "gm_db": np.where(stable, gm, np.nan), "pm_deg": np.where(stable, rng.normal(40.0, 8.0, n), np.nan),
         "s_peak_db": np.where(stable, rng.normal(5.0 - shift, 0.7, n), np.nan),
         "pes_3sigma_nm": np.where(stable, rng.normal(9.0, 0.8, n), np.nan)}
    d["pes_audio_3sigma_nm"] = np.sqrt(d["pes_3sigma_nm"] ** 2 + 8.0 ** 2)
    return pr.YieldResult(d, pr.DEFAULT_SPEC, 2027, 1.0, 0, n)


@pytest.fixture
def lot():
    return cp.LotYields({"baseline": _made_up_lot(), "design": _made_up_lot(seed=1, shift=1.0, unstable=(3,))},
                        2.0)


def test_yield_rows_read_the_summary_and_the_failing_drives(lot):
    rows = cp.yield_rows(lot)
    assert [r.name for r in rows] == ["baseline", "design"] and isinstance(rows, tuple)
    for r in rows:
        res = lot[r.name]
        s, fl = res.summary(), res.failing()
        assert r.yield_pct == s["yield_pct"] and r.ci95_pct == tuple(s["ci95_pct"])
        assert all(getattr(r, k) == int(fl[k].sum()) for k in pr.CRITERIA)
        assert r.audio_yield_pct == res.audio_summary()["yield_pct"]
        assert r.worst[0] == int(np.argmax(res.data["pole_radius"]))  # an unstable drive is the worst
    plain = cp.yield_rows({"_seconds": 1.0, **lot.results})  # a plain dict, private keys skipped
    assert [(r.name, r.yield_pct, r.worst[:2]) for r in plain] == [(r.name, r.yield_pct, r.worst[:2]) for r in rows]


def test_paired_rows_are_the_production_tests_with_the_audio_condition(lot):
    (row,) = cp.paired_rows(lot, [("design", "baseline")])
    c = pr.paired_comparison(lot["design"], lot["baseline"])
    ca = pr.paired_comparison(lot["design"], lot["baseline"], audio=True)
    assert {k: getattr(row, k) for k in dataclasses.asdict(c)} == dataclasses.asdict(c)
    assert (row.a, row.b) == ("design", "baseline")
    assert (row.p_value_audio, row.a_only_audio, row.b_only_audio) == (ca.p_value, ca.a_only, ca.b_only)


def test_spec_sensitivity_is_the_spec_curves_with_the_pes_limit_in_nm(lot):
    sens = cp.spec_sensitivity(lot)
    assert sens.names == ("baseline", "design") and list(sens.x) == list(cp.SPEC_RANGES)
    for p, (vals, lab, _sc) in cp.SPEC_RANGES.items():
        assert sens.labels[p] == lab
        np.testing.assert_array_equal(sens.yields[p]["design"], cp.spec_curve(lot["design"], p, vals))
    np.testing.assert_allclose(sens.x["pes_fraction"], cp.SPEC_RANGES["pes_fraction"][0] * TRACK_PITCH_NM)
    spec = lot["baseline"].spec
    assert sens.current == {"gm_db": spec.gm_db, "pm_deg": spec.pm_deg, "max_s_db": spec.max_s_db,
                            "pes_fraction": spec.max_pes_nm, "audio": 1.0}
    assert cp.spec_sensitivity(lot, ["design"]).names == ("design",)
    with pytest.raises(KeyError, match="names"):
        cp.spec_sensitivity(lot, ["nosuch"])


def test_the_figures_draw_the_results(lot):
    import matplotlib.pyplot as plt

    from hddlib.figures import capstone as fc

    sweep = cp.TightSweep((5.0, 2.5), {5.0: "baseline", 2.5: "design"}, dict(lot.results),
                          cp.yield_rows(lot), 1.0)
    freq = np.geomspace(10.0, 2e4, 30)
    lines = cp.Theorem3Lines(1.2, 100.0, freq, np.linspace(0.5, 1.2, 30))
    u = types.SimpleNamespace(f=freq, delta_m=np.full(30, 0.5), W_f=np.full(30, 0.7), order=4)
    figs = [fc.fig_yield(lot), fc.fig_spec_sensitivity(cp.spec_sensitivity(lot)), fc.plot_tight_sweep(sweep),
            fc.fig_theorem3({("data-driven", True): lines}), fc.fig_weights(u, u)]
    try:
        assert [len(fig.axes) for fig in figs] == [4, 6, 2, 1, 2]
        tight = figs[2].axes[1]
        assert [ln.get_label() for ln in tight.get_lines()] == ["Unstable", "GM", "PM", "|S|", "PES"]
        assert list(tight.get_lines()[0].get_ydata()) == [2, 1]  # unstable drives per bound
        assert "order 4" in figs[4].axes[0].get_legend_handles_labels()[1][1]
    finally:
        for fig in figs:
            plt.close(fig)


def test_histogram_of_a_streamed_lot_equals_the_lot_in_memory(tmp_path):
    import matplotlib.pyplot as plt

    from hddlib.figures.production import plot_histogram, save_histogram

    r = _made_up_lot()
    t = pr.LotTally(r.spec)
    t.add(r.data)
    streamed = pr.YieldResult(None, r.spec, r.seed, r.seconds, r.workers, r.chunk, tally=t)
    a, b = r.histogram(), streamed.histogram()
    for k in ("pes_counts", "gm_counts"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    assert (a.n_gm_inf, a.n_drives, a.n_pass) == (b.n_gm_inf, b.n_drives, b.n_pass) == (1, 60, int(r.passed().sum()))
    assert a.pes_counts.sum() == 58  # the stable drives
    fig = plot_histogram(streamed)
    try:
        assert "GM = inf" in fig.axes[1].get_xlabel() and fig.get_suptitle().startswith("60 drives, yield")
    finally:
        plt.close(fig)
    n_open = len(plt.get_fignums())
    assert save_histogram(r, tmp_path / "h.png").stat().st_size > 1000
    assert len(plt.get_fignums()) == n_open  # closed after writing
