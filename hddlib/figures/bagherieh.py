"""Figures and tables of Bagherieh & Horowitz, *Mixed H2/H-infinity data-driven control design for
hard disk drives*, reproduced on the simulated drive.

Data (what a designer would have): five VCM and five milli-actuator (PZT) FRFs measured by the
simulated rig (:func:`hddlib.hardware.rig.measure_population`) on the paper's linear grid of 200
points from 10 Hz to 19 kHz, plus 63 lines from 19.1 kHz to just below Nyquist (25.2 kHz) where only
the H-infinity constraints are imposed (see the chapter: without them the designs were unstable),
and the run-out / noise spectra R and N of :mod:`hddlib.hardware.disturbances`. The true models
are used only to verify. Every design is computed by :mod:`hddlib.datadriven` at run time and
cached in the process (``functools.lru_cache``).

Units: positions in nm (the paper plots in units of 10 nm), the VCM input in "V" =
:data:`hddlib.datadriven.VCM_UNIT` benchmark drive units, the MA input in nm of static stroke.
"""

from __future__ import annotations

import functools
import os
import pickle
import time
import warnings
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..datadriven import VCM_UNIT, DataSupportWarning, DesignError, DualStageData, default_weights
from ..datadriven.iterations import DESIGN_TOL
from ..datadriven.strategies import (
    STOP_RTOL,
    TF_LABELS,
    closed_loops_frf,
    controller_at,
    design_sequential,
    design_simo,
    fig13_weights,
    hinf_on_grid,
    km_pointwise_floor,
    margins_from_frf,
    verify_design,
)
from ..frequency import db, evaluate, linear_grid
from ..plotting import COLORS, ROLE, finish_freq_axis, mag_axes, plot_mag, use_style
from ..reproduce import Metric, PartResult, one_blas_thread_env, save_figure, save_table

__all__ = [
    "SEED", "SCENARIOS", "chapter_data", "design", "verification", "fig04", "fig05", "fig06", "fig07", "fig08",
    "fig09", "fig10", "fig11", "fig12", "fig13", "fig14", "fig_weights", "table1", "table2", "table3",
    "closed_loop_view", "reproduce", "use_design", "iterations", "design_kwargs", "margins",
    "reduced_check", "reduced_controller", "certify_controller", "h2_values", "true_frf", "N_ITER_MAX", "subsampled_data",
    "REPRODUCE_DESIGNS", "DESIGN_SECONDS", "precompute_designs", "shadow_designs", "stop_decision", "stop_knife_edge",
    "SHADOW_TOL", "KNIFE_EDGE_SPREADS",
]

SEED = 2018
#: Table I of the paper: name -> (strategy, sqrt(eta_ym) in nm, marker)
SCENARIOS = {
    "SIMO1": ("SIMO", 44.0, "+"),
    "SIMO2": ("SIMO", 42.0, "x"),
    "SIMO3": ("SIMO", 40.0, "<"),
    "SIMO4": ("SIMO", 38.0, ">"),
    "SISO1": ("sequential SISO", 44.0, "o"),
}
SC_COLORS = {"SIMO1": COLORS["blue"], "SIMO2": COLORS["green"], "SIMO3": COLORS["orange"],
             "SIMO4": COLORS["purple"], "SISO1": COLORS["red"]}
#: Tables II and III of the paper (worst case over the five data sets):
#: peak of E r->e (dB), GM (dB), PM (deg), w_GM (Hz), w_PM (Hz)
PAPER_TABLE2 = {"SIMO1": (9.97, 3.45, 25.83, 2206, 1242), "SIMO2": (10.01, 3.30, 28.55, 2319, 1230),
                "SIMO3": (10.17, 3.22, 31.17, 2427, 1244), "SIMO4": (10.03, 3.28, 32.46, 2548, 1276),
                "SISO1": (10.10, 3.28, 31.45, 2493, 1344)}
PAPER_TABLE3 = {"SIMO1": (9.63, 8.85, 19.13, 12392, 4924), "SIMO2": (9.62, 8.85, 19.14, 12393, 4922),
                "SIMO3": (9.55, 8.86, 19.36, 12390, 4914), "SIMO4": (9.43, 8.87, 19.74, 12401, 4884),
                "SISO1": (9.58, 8.90, 19.23, 12377, 4857)}
N_DESIGN = 200
F_MIN, F_MAX = 10.0, 19000.0
#: Every design iterates until :func:`~hddlib.datadriven.strategies.stopping_rule` holds with
#: ``STOP_RTOL`` (relative objective change below 1e-3 over two iterations, H2 constraints met),
#: at most this many iterations (the paper stops at 10 for every scenario).
N_ITER_MAX = 30
#: Designs computed elsewhere (the chapter's explicit calls), keyed like :func:`design`.
_GIVEN: dict = {}


def _grid_request(Ts: float) -> np.ndarray:
    """The requested lines: the paper's 200-point grid, then 63 stability/robustness lines to Nyquist."""
    return np.concatenate([linear_grid(F_MIN, F_MAX, N_DESIGN), np.linspace(19100.0, 25100.0, 61),
                           [25150.0, 25190.0]])


def chapter_data(seed: int = SEED, n_avg: int = 32):
    """Plants, rig-measured FRFs and spectra: ``dict`` with ``plants``, ``data`` (:class:`DualStageData`),
    ``vcm_frf``, ``ma_frf`` (FRFData on every measured line), ``f`` (design lines, Hz). Cached per
    process (one entry per ``(seed, n_avg)``, however the arguments are spelled)."""
    return _chapter_data(int(seed), int(n_avg))


@functools.lru_cache(maxsize=4)
def _chapter_data(seed: int, n_avg: int):
    from ..hardware import rig
    from ..hardware.disturbances import (
        bagherieh_noise,
        bagherieh_runout,
        ieej_fan_vibration,
        ieej_sensor_noise,
    )
    from ..hardware.population import dual_stage_sets

    plants = dual_stage_sets(5, seed=seed)
    Ts = plants[0].Ts
    fr = _grid_request(Ts)
    noise = [ieej_fan_vibration(), ieej_sensor_noise()]
    kw = dict(noise=noise, n_avg=n_avg, target_rms_nm=50.0)
    vcm = rig.measure_population([p.vcm for p in plants], fr, Ts, seed=seed + 1,
                                 line_weights=rig.double_integrator_weights(fr), **kw)
    ma = rig.measure_population([p.pzt for p in plants], fr, Ts, seed=seed + 2, **kw)
    f_all = vcm.freq_hz
    f = f_all[:N_DESIGN]
    runout, meas = bagherieh_runout(Ts=Ts), bagherieh_noise(Ts=Ts)
    R, N = runout.psd(f), meas.psd(f)
    data = DualStageData(f, Ts, vcm.response[:, :N_DESIGN] * VCM_UNIT, ma.response[:, :N_DESIGN], R, N,
                         f_all[N_DESIGN:], vcm.response[:, N_DESIGN:] * VCM_UNIT, ma.response[:, N_DESIGN:])
    return {"plants": plants, "data": data, "vcm_frf": vcm, "ma_frf": ma, "f": f, "Ts": Ts,
            "runout": runout, "noise": meas}


def subsampled_data(step: int = 4, stab_step: int = 3, n_plants: int = 5) -> DualStageData:
    """The chapter's data on every ``step``-th design line and every ``stab_step``-th extra line
    (the first ``n_plants`` drives): a smaller problem for quick experiments (the exercises)."""
    d = chapter_data()["data"]
    if int(step) < 1 or int(stab_step) < 1 or not 1 <= int(n_plants) <= d.n_plants:
        raise ValueError(f"step, stab_step >= 1 and 1 <= n_plants <= {d.n_plants}; got "
                         f"{step!r}, {stab_step!r}, {n_plants!r}")
    i = slice(None, None, int(step))
    j = slice(None, None, int(stab_step))
    p = slice(0, int(n_plants))
    return DualStageData(d.freq_hz[i], d.Ts, d.Gv[p, i], d.Gm[p, i], d.R[i], d.N[i],
                         d.stab_freq_hz[j], d.stab_Gv[p, j], d.stab_Gm[p, j])


def design(name: str, condition: str = "I", weight_set: str = "default", seed: int = SEED):
    """The design of scenario ``name`` (Table I), or the :class:`DesignError` it raised.

    ``weight_set``: ``"default"`` (:func:`~hddlib.datadriven.default_weights`) or ``"fig13"`` (the
    stringent set of the Fig. 13 experiment, :func:`~hddlib.datadriven.strategies.fig13_weights`).
    Cached per process: every spelling of the same arguments hits the same entry.
    """
    key = (name, condition, weight_set, int(seed))
    if key in _GIVEN:
        return _GIVEN[key]
    return _design(*key)


def design_kwargs(name: str, condition: str = "I") -> dict:
    """The keyword arguments :func:`design` passes to ``design_simo`` / ``design_sequential``
    for scenario ``name`` (besides the data and the weights).

    ``require_data_support=False``: the paper's linear grid (one line below 100 Hz, 95 Hz apart)
    fails :func:`~hddlib.datadriven.grids.check_data_support` (:func:`~hddlib.datadriven.strategies.data_support`); the
    chapter designs on it anyway, as the paper does, and certifies every design on the true
    models with :mod:`hddlib.lti`."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
    return {"eta_ym": SCENARIOS[name][1] ** 2, "condition": condition, "n_iter": N_ITER_MAX,
            "stop_rtol": STOP_RTOL, "require_data_support": False}


def use_design(name: str, d, condition: str = "I", weight_set: str = "default", seed: int = SEED):
    """Let :func:`design` (and every figure) reuse a design computed by an explicit call.

    Raises ``ValueError`` unless ``d`` was made with the arguments :func:`design` would use
    (strategy, eta_ym, condition, maximum iterations and stopping tolerance)."""
    want = design_kwargs(name, condition)
    strat = SCENARIOS[name][0]
    got = {"eta_ym": d.params.get("eta_ym"), "condition": d.params.get("condition"),
           "n_iter": d.params.get("n_iter_max"), "stop_rtol": d.params.get("stop_rtol"),
           "require_data_support": d.params.get("require_data_support")}
    if d.strategy != strat or got != want:
        raise ValueError(f"design for {name!r} must be {strat} with {want}, got {d.strategy} with {got}")
    _GIVEN[(name, condition, weight_set, int(seed))] = d


def iterations(name: str, condition: str = "I") -> int:
    """Iterations the design of ``name`` ran (the longest step for the sequential strategy)."""
    d = _ok(name, condition)
    return max(len(r.records) for r in d.results)


@functools.lru_cache(maxsize=32)
def _design(name: str, condition: str, weight_set: str, seed: int):
    W = _weights(weight_set)
    strat = SCENARIOS[name][0] if name in SCENARIOS else None
    kw = design_kwargs(name, condition)
    data = chapter_data(seed)["data"]
    try:
        with warnings.catch_warnings():  # the failed check is stated once, in design.summary()
            warnings.simplefilter("ignore", DataSupportWarning)
            if strat == "SIMO":
                return design_simo(data, weights=W, **kw)
            return design_sequential(data, weights=W, **kw)
    except DesignError as e:
        return e


#: Every design :func:`reproduce` draws from, as :func:`design` keys ``(name, condition,
#: weight_set)``, the longest first (condition II needs 20-21 iterations, condition I 13-14).
REPRODUCE_DESIGNS = (("SIMO1", "II", "default"), ("SIMO2", "II", "default"), ("SIMO3", "II", "default"),
                     ("SIMO4", "II", "default"), ("SIMO1", "I", "default"), ("SIMO2", "I", "default"),
                     ("SIMO3", "I", "default"), ("SIMO4", "I", "default"), ("SIMO1", "I", "fig13"),
                     ("SISO1", "I", "default"), ("SISO1", "I", "fig13"))
#: Seconds each design took where :func:`precompute_designs` computed it, keyed like :func:`design`.
DESIGN_SECONDS: dict = {}


def _timed_design(key: tuple, serialise: bool = False):
    t0 = time.perf_counter()
    d = _design(*key)
    sec = time.perf_counter() - t0
    if serialise:  # the design's weights and problem hold closures: cloudpickle (a dask dependency)
        import cloudpickle

        d = cloudpickle.dumps(d)
    return key, d, sec


def precompute_designs(keys=REPRODUCE_DESIGNS, workers: int | None = None, seed: int = SEED) -> dict:
    """Compute the designs ``keys`` (``(name, condition, weight_set)``) in ``workers`` processes
    and let :func:`design` return them; return ``{key: seconds}``.

    The designs are independent, so on a machine with two cores two run at a time (the order of
    ``keys`` is the order they start: longest first keeps both cores busy to the end). ``workers``
    defaults to the number of cores (at most the number of designs); 1 computes them here, one
    after the other. Worker processes use one BLAS thread, as the book's notebooks and tests do,
    so a design is the same to the last digit wherever it was computed. Keys already known to
    :func:`design` are skipped.
    """
    keys = [(str(n), str(c), str(w)) for n, c, w in keys]
    for n, c, w in keys:
        if n not in SCENARIOS:
            raise ValueError(f"unknown scenario {n!r} in keys; choose from {', '.join(SCENARIOS)}")
        if c not in ("I", "II"):
            raise ValueError(f"condition must be 'I' or 'II' in keys, got {c!r}")
        _weights(w)
    todo = [k for k in dict.fromkeys(keys) if (*k, int(seed)) not in _GIVEN]
    if workers is None:
        workers = os.cpu_count() or 1
    if int(workers) < 1:
        raise ValueError(f"workers must be >= 1, got {workers!r}")
    workers = min(int(workers), len(todo))
    out = {}
    if workers <= 1:
        for k in todo:
            _, d, sec = _timed_design((*k, int(seed)))
            _GIVEN[(*k, int(seed))] = d
            out[k] = DESIGN_SECONDS[k] = sec
        return out
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with one_blas_thread_env(), ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as ex:
        for key, d, sec in ex.map(_timed_design, [(*k, int(seed)) for k in todo], [True] * len(todo)):
            _GIVEN[key] = pickle.loads(d)
            out[key[:3]] = DESIGN_SECONDS[key[:3]] = sec
    return out


#: Solver tolerance of the shadow designs of :func:`stop_decision`: 100 times tighter than the
#: design's :data:`~hddlib.datadriven.iterations.DESIGN_TOL`, a perturbation of each iterate of
#: the size that rounding on another machine makes.
SHADOW_TOL = DESIGN_TOL / 100
#: A stopping decision is a knife edge when a deciding change lies within this many times the
#: measured spread (design against shadow) of the stopping threshold.
KNIFE_EDGE_SPREADS = 3.0


def _shadow_design(key: tuple):
    name, condition, seed = key
    kw = design_kwargs(name, condition)
    data = chapter_data(seed)["data"]
    try:
        with warnings.catch_warnings():  # as in _design
            warnings.simplefilter("ignore", DataSupportWarning)
            d = design_simo(data, weights=_weights("default"), tol=SHADOW_TOL, **kw)
    except DesignError as e:
        return key, e
    return key, {"objective": _objective(d), "converged": bool(d.params.get("converged"))}


_SHADOWS: dict = {}


def shadow_designs(names=("SIMO1", "SIMO2", "SIMO3", "SIMO4"), conditions=("I", "II"),
                   workers: int | None = None, seed: int = SEED) -> dict:
    """The SIMO designs of ``names`` x ``conditions`` solved again with the tighter solver
    tolerance :data:`SHADOW_TOL` (in ``workers`` processes, default the number of cores):
    ``{(name, condition): {"objective": the objective after each iteration, "converged": bool}}``
    or the :class:`DesignError` the shadow raised. Cached per process."""
    keys = [(str(n), str(c), int(seed)) for n in names for c in conditions]
    for n, c, _ in keys:
        if SCENARIOS.get(n, ("",))[0] != "SIMO":
            raise ValueError(f"names must be SIMO scenarios ({', '.join(k for k, v in SCENARIOS.items() if v[0] == 'SIMO')}), got {n!r}")
        if c not in ("I", "II"):
            raise ValueError(f"condition must be 'I' or 'II', got {c!r}")
    todo = [k for k in keys if k not in _SHADOWS]
    workers = min(int(workers or os.cpu_count() or 1), max(len(todo), 1))
    if todo and workers <= 1:
        for k in todo:
            _SHADOWS[k] = _shadow_design(k)[1]
    elif todo:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with one_blas_thread_env(), ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as ex:
            for k, d in ex.map(_shadow_design, todo):
                _SHADOWS[k] = d
    return {k[:2]: _SHADOWS[k] for k in keys}


def _objective(d) -> np.ndarray:
    r = d.results[0]
    return np.array([rec.h2[r.problem.objective.name] for rec in r.records], float)


def stop_decision(name: str, condition: str = "I", seed: int = SEED) -> dict:
    """How firmly the arithmetic fixes the iteration at which a SIMO design stops.

    The design stops at iteration ``k`` when the objective's last two relative changes are below
    :data:`~hddlib.datadriven.strategies.STOP_RTOL` (:func:`~hddlib.datadriven.strategies.stopping_rule`);
    the changes that decide it are the last three (the one that failed at ``k - 1`` and the two
    that pass). Rounding moves them: the *spread* is the largest difference, relative to the
    threshold, between the design's last four changes and those of its shadow
    (:func:`shadow_designs`, the same design with a 100 times tighter solver tolerance). The count
    is a **knife edge** when the shadow stops at another iteration, or when a deciding change lies
    within :data:`KNIFE_EDGE_SPREADS` spreads of the threshold; it is then printed as ``"≈"`` and
    the count rounded to the nearest 5 (it is determined only to about one iteration).

    Returns ``dict`` with ``iterations``, ``shadow_iterations``, ``spread``, ``margin`` (smallest
    ``|change / STOP_RTOL - 1|`` of the deciding changes), ``knife_edge`` and ``label``.
    """
    d = _ok(name, condition)
    sh = shadow_designs((name,), (condition,), seed=seed)[(name, condition)]
    if d is None or isinstance(sh, DesignError):
        raise ValueError(f"{name} condition {condition}: the design or its shadow failed; nothing to compare")
    return stop_knife_edge(_objective(d), sh["objective"], converged=bool(d.params.get("converged")))


def stop_knife_edge(objective, shadow_objective, converged: bool = True, rtol: float = STOP_RTOL) -> dict:
    """The arithmetic of :func:`stop_decision` on two objective histories (the design's and its
    shadow's, one value per iteration); see there. ``converged=False`` (the run ended at its cap or
    on another condition, not by the stopping rule) always counts as a knife edge."""
    ja, jb = (np.asarray(j, float) for j in (objective, shadow_objective))
    if ja.ndim != 1 or jb.ndim != 1 or ja.size < 2 or jb.size < 2:
        raise ValueError("objective and shadow_objective must be 1-D histories of at least two iterations")
    ra, rb = (np.abs(np.diff(j)) / np.abs(j[:-1]) / rtol for j in (ja, jb))
    m = min(ra.size, rb.size)
    spread = float(np.max(np.abs(ra[max(m - 4, 0):m] - rb[max(m - 4, 0):m])))
    margin = float(np.min(np.abs(ra[-3:] - 1.0)))
    k, ks = int(ja.size), int(jb.size)
    edge = bool(k != ks or not converged or margin <= KNIFE_EDGE_SPREADS * spread)
    label = f"≈{5 * round(k / 5)}" if edge else f"{k}"
    return {"iterations": k, "shadow_iterations": ks, "spread": spread, "margin": margin,
            "knife_edge": edge, "label": label}


def _weights(weight_set: str) -> list:
    if weight_set not in ("default", "fig13"):
        raise ValueError(f"weight_set must be 'default' or 'fig13', got {weight_set!r}")
    return default_weights() if weight_set == "default" else fig13_weights(stringent=True)


def verification(name: str, condition: str = "I", seed: int = SEED, weight_set: str = "default") -> dict:
    """:func:`~hddlib.datadriven.strategies.verify_design` with the true models (10x denser grid),
    against the weights the design was made with."""
    d = design(name, condition, weight_set=weight_set, seed=seed)
    if isinstance(d, DesignError):
        raise d
    ch = chapter_data(seed)
    return verify_design(d, ch["plants"], ch["f"], weights=_weights(weight_set))


def _ok(name, condition="I"):
    d = design(name, condition)
    return None if isinstance(d, DesignError) else d


def _all_lines():
    """Every measured line (design lines, then the extra lines to Nyquist): ``(f, Gv, Gm)``."""
    f, Gv, Gm, *_ = chapter_data()["data"].design_grid()
    return f, Gv, Gm


def _loops(name, k=None, condition="I"):
    """Closed loops of a design on every measured line (10 Hz to 25.19 kHz)."""
    d = _ok(name, condition)
    ctrl = d.controller if k is None else controller_at(d, k)
    f, Gv, Gm = _all_lines()
    return closed_loops_frf(ctrl, f, Gv, Gm), ctrl


def _nyquist():
    return 0.5 / chapter_data()["Ts"]


def _mark_band(ax, label=True):
    """Dotted lines where the H2 band ends (19 kHz; above: extra lines, H-infinity only) and at
    Nyquist; the x axis from 1 Hz to Nyquist (the data start at the first line, 9.8 Hz)."""
    fn = _nyquist()
    for x in (F_MAX, fn):
        ax.axvline(x, color=COLORS["grey"], lw=0.8, ls=":")
    if label:
        ax.text(F_MAX, 0.02, " H∞ only ", transform=ax.get_xaxis_transform(), fontsize=7,
                color=COLORS["grey"], ha="left")
    finish_freq_axis(ax, 1.0, fn * 1.02)


@functools.lru_cache(maxsize=2)
def _true_frf_cached(n_lin: int):
    ch = chapter_data()
    Ts = ch["Ts"]
    fn = 0.5 / Ts
    fd = np.unique(np.concatenate([np.geomspace(1.0, 100.0, 200), np.linspace(100.0, fn * (1 - 1e-6), n_lin)]))
    import control

    Gv, Gm = [], []
    for p in ch["plants"]:
        vd = control.ss(p.vcm_d.A, p.vcm_d.B * VCM_UNIT, p.vcm_d.C, p.vcm_d.D * VCM_UNIT, Ts)
        Gv.append(evaluate(vd, fd))
        Gm.append(evaluate(p.pzt_d, fd))
    return fd, np.array(Gv), np.array(Gm)


def true_frf(n_lin: int = 20001):
    """The five true drives on a dense grid from 1 Hz to Nyquist (200 log-spaced points below
    100 Hz, ``n_lin`` linear points above, about 1.3 Hz apart): ``(f, Gv, Gm)`` (verification only)."""
    return _true_frf_cached(int(n_lin))


def _legend_sc(ax, names):
    for n in names:
        ax.plot([], [], color=SC_COLORS[n], marker=SCENARIOS[n][2], ls="-", label=n)
    ax.legend(fontsize=8, ncol=2)


def _marked(n, f):
    """Line style of scenario ``n`` with its Table I marker at 12 log-spaced points of the grid
    ``f`` (as in the legend)."""
    f = np.asarray(f, float)
    idx = np.unique(np.searchsorted(f, np.geomspace(f[0], f[-1], 12)).clip(0, f.size - 1))
    return {"color": SC_COLORS[n], "marker": SCENARIOS[n][2], "markevery": idx.tolist(), "ms": 5}


# ---------------------------------------------------------------------------------------------
def fig04():
    """Fig. 4: the 5 VCM and 5 MA FRFs measured by the rig (design lines and the extra lines)."""
    ch = chapter_data()
    fv, v, m = ch["vcm_frf"].freq_hz, ch["vcm_frf"].response * VCM_UNIT, ch["ma_frf"].response
    use_style()
    fig, axs = plt.subplots(2, 2, figsize=(7.5, 5.8), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    for col, (H, name, unit) in enumerate([(v, "VCM  $G_v$", "nm/V"), (m, "MA  $G_m$", "nm/nm")]):
        plot_mag(axs[0, col], fv, H, role="population")
        axs[0, col].axvline(F_MAX, color=COLORS["grey"], lw=0.8, ls=":")
        axs[0, col].set_title(f"{name} [{unit}]")
        ref = None
        for h in H:
            ph = np.degrees(np.unwrap(np.angle(h)))
            if ref is None:  # the first drive starts in (-270, 90], the others on its branch
                ref = ph[0] - 360.0 * np.ceil((ph[0] - 90.0) / 360.0)
            ph -= 360.0 * np.round((ph[0] - ref) / 360.0)
            axs[1, col].plot(fv, ph, **ROLE["population"])
        axs[0, col].set_ylabel("Magnitude [dB]")
        axs[1, col].set_ylabel("Phase [deg]")
        finish_freq_axis(axs[1, col], fv[0], fv[-1])
    fig.tight_layout()
    return fig, {"f": fv, "vcm": v, "ma": m}


def fig05():
    """Fig. 5: magnitudes |R| and |N| of the noise models (units of 10 nm, as in the paper)."""
    from ..hardware.disturbances import bagherieh_spectra

    ch = chapter_data()
    f = ch["f"]
    R, N = bagherieh_spectra(f, ch["Ts"])
    fig, ax = mag_axes("Noise models R (run-out) and N (measurement noise), units of 10 nm")
    plot_mag(ax, f, R, role="design", label="R")
    plot_mag(ax, f, N, role="baseline", label="N")
    ax.legend()
    return fig, {"f": f, "R": R, "N": N, "sigma_r_nm": float(np.sqrt(ch["runout"].variance(ch["Ts"]))),
                 "sigma_n_nm": float(np.sqrt(ch["noise"].variance(ch["Ts"])))}


def _hist(name, q):
    d = _ok(name)
    return np.sqrt(np.array(d.history[q])), np.sqrt(np.array(d.bounds[q]))


def _iter_plot(ax, q, names, title, bound=None, show_bound=True):
    for n in names:
        if _ok(n) is None or q not in _ok(n).history:
            continue
        v, b = _hist(n, q)
        it = np.arange(1, v.size + 1)
        ax.plot(it, v, color=SC_COLORS[n], marker=SCENARIOS[n][2], label=n)
        if show_bound:
            ax.plot(it, b, color=SC_COLORS[n], marker="s", mfc="none", ls="none", ms=6)
    if bound is not None:
        ax.axhline(bound, **ROLE["bound"], label="constraint")
    ax.set_xlabel("Iteration")
    ax.set_title(title, fontsize=9)
    ax.set_yscale("log")
    ax.legend(fontsize=8, ncol=2)


def fig06(names=tuple(SCENARIOS)):
    """Fig. 6: single-stage loop over the iterations: (a) error RMS (nm), (b) VCM input RMS (V).
    Squares: the Theorem IV.2 upper bound, where the quantity is in the program."""
    use_style()
    fig, axs = plt.subplots(2, 1, figsize=(6.8, 6.0), sharex=True)
    _iter_plot(axs[0], "e_single", names, "(a) single stage: RMS of e [nm]")
    axs[0].set_xlabel("")
    _iter_plot(axs[1], "uv_single", names, "(b) single stage: RMS of $u_v$ [V]", bound=2.0)
    fig.tight_layout()
    return fig, {n: {q: _hist(n, q)[0] for q in ("e_single", "uv_single")} for n in names if _ok(n)}


def fig08(names=tuple(SCENARIOS)):
    """Fig. 8: dual-stage loop over the iterations: (a) VCM input RMS (V), (b) MA output RMS (nm)."""
    use_style()
    fig, axs = plt.subplots(2, 1, figsize=(6.8, 6.0), sharex=True)
    _iter_plot(axs[0], "uv_dual", names, "(a) dual stage: RMS of $u_v$ [V]", bound=2.0)
    axs[0].set_xlabel("")
    _iter_plot(axs[1], "ym", names, "(b) dual stage: RMS of $y_m$ [nm]")
    for n in names:
        axs[1].axhline(SCENARIOS[n][1], color=SC_COLORS[n], lw=0.8, ls=":")
    fig.tight_layout()
    return fig, {n: {q: _hist(n, q)[0] for q in ("uv_dual", "ym")} for n in names if _ok(n)}


def fig09(names=tuple(SCENARIOS)):
    """Fig. 9: dual-stage error RMS over the iterations (nm)."""
    use_style()
    fig, ax = plt.subplots(figsize=(6, 3.6))
    _iter_plot(ax, "e_dual", names, "dual stage: RMS of e [nm]")
    fig.tight_layout()
    return fig, {n: _hist(n, "e_dual")[0] for n in names if _ok(n)}


def _true_loops(name, condition="I"):
    d = _ok(name, condition)
    fd, Gv, Gm = true_frf()
    return fd, closed_loops_frf(d.controller, fd, Gv, Gm)


def fig07(names=tuple(SCENARIOS)):
    """Fig. 7: single-stage sensitivity |E^s r->e| for every scenario and data set, on every
    measured line; grey: the true models on a dense grid from 1 Hz to Nyquist."""
    fig, ax = mag_axes("Single-stage sensitivity $E^s_{r\\to e}$ (5 data sets per scenario)")
    out = {}
    f = _all_lines()[0]
    for n in names:
        if _ok(n) is None:
            continue
        fd, clt = _true_loops(n)
        plot_mag(ax, fd, clt["single"]["S"], color=COLORS["grey"], lw=0.5, alpha=0.5,
                 label="true models (dense)" if not out else None)
        cl, _ = _loops(n)
        plot_mag(ax, f, cl["single"]["S"], lw=0.8, label=n, **_marked(n, f))
        out[n] = cl["single"]["S"]
    _mark_band(ax)
    ax.set_ylim(-90, 15)
    ax.legend(fontsize=8, loc="lower right")
    return fig, out


def fig10(names=tuple(SCENARIOS)):
    """Fig. 10: dual-stage closed loops: (a) |E r->e|, (b) |Y r->y_v| and |Y r->y_m|."""
    use_style()
    fig, axs = plt.subplots(2, 1, figsize=(7.5, 6.4), sharex=True)  # the text column's width
    f = _all_lines()[0]
    out = {}
    for n in names:
        if _ok(n) is None:
            continue
        fd, clt = _true_loops(n)
        plot_mag(axs[0], fd, clt["dual"]["S"], color=COLORS["grey"], lw=0.5, alpha=0.5,
                 label="true models (dense)" if not out else None)
        cl, _ = _loops(n)
        d = cl["dual"]
        plot_mag(axs[0], f, d["S"], lw=0.8, label=n, **_marked(n, f))
        plot_mag(axs[1], f, d["Y_r_y0"], color=SC_COLORS[n], lw=1.4, label=f"{n} $y_v$")
        plot_mag(axs[1], f, d["Y_r_y1"], color=SC_COLORS[n], lw=0.7, ls="--", label=f"{n} $y_m$")
        out[n] = {k: d[k] for k in ("S", "Y_r_y0", "Y_r_y1")}
    axs[0].set_title("(a) $E_{r\\to e}$", fontsize=9)
    axs[1].set_title("(b) $Y_{r\\to y_v}$ (solid), $Y_{r\\to y_m}$ (dashed)", fontsize=9)
    for ax in axs:
        _mark_band(ax, label=ax is axs[0])
        ax.set_ylabel("Magnitude [dB]")
    axs[0].set_ylim(-90, 15)
    axs[0].legend(fontsize=8, loc="lower right", ncol=2)
    axs[0].set_xlabel("")
    fig.tight_layout()
    return fig, out


def fig11(names=tuple(SCENARIOS)):
    """Fig. 11: compensators K_v (thick, V/nm) and K_m (thin, nm/nm), magnitude and phase."""
    use_style()
    fig, axs = plt.subplots(2, 1, figsize=(7, 5.4), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    f = np.geomspace(10, 25000, 600)
    out = {}
    for n in names:
        d = _ok(n)
        if d is None:
            continue
        kv, km = d.controller.kv(f), d.controller.km(f)
        for K, lw in ((kv, 1.8), (km, 0.8)):
            axs[0].plot(f, db(K), lw=lw, **_marked(n, f))
            axs[1].plot(f, np.degrees(np.angle(K)), lw=lw, **_marked(n, f))
        out[n] = {"kv": kv, "km": km}
    _legend_sc(axs[0], [n for n in names if _ok(n)])
    axs[0].set_ylabel("Magnitude [dB]")
    axs[1].set_ylabel("Phase [deg]")
    axs[0].set_title("Compensators: $K_v$ thick, $K_m$ thin")
    finish_freq_axis(axs[1], 10, 25000)
    fig.tight_layout()
    return fig, {"f": f, **out}


def _stable_parts(d):
    """``K_v`` without its integrator (q1/q_v) and ``K_m`` as discrete state space."""
    from ..datadriven.parameterizations import simo_polys_to_ss

    c = d.controller
    kv_den_noint = np.polydiv(c.kv_den[::-1], np.array([1.0, -1.0])[::-1])[0][::-1]
    return simo_polys_to_ss(c.kv_num, kv_den_noint, c.Ts), simo_polys_to_ss(c.km_num, c.km_den, c.Ts)


def _reduce(d, order_kv: int = 16, order_km: int = 20) -> dict:
    """The Fig. 12 reduction of a design's compensators, by one stated rule:

    1. ``K_v`` without its integrator: DC-matched discrete balanced truncation to ``order_kv``
       states (:func:`hddlib.reduction.balanced_truncation`, ``method="matchdc"``, so that the
       integral gain survives); ``K_m``: balanced truncation to ``order_km`` states;
    2. every pole-zero pair of a reduced compensator that changes its response by at most
       :data:`hddlib.reduction.PAIR_REL_CHANGE` (1 %) anywhere on the unit circle is cancelled
       (:func:`hddlib.reduction.cancel_pole_zero_pairs`): such a pair is no state of the
       controller, and its pole stays a closed-loop pole wherever it sits.

    Returns ``kv``, ``km`` (reduced StateSpace), ``kv_full``, ``km_full``, ``pairs_kv``,
    ``pairs_km`` (cancelled ``(pole, zero, change)``), ``states_kv``, ``states_km`` (without the
    integrator) and ``kv_pole_radius`` (largest pole modulus of the reduced ``K_v``)."""
    from ..reduction import balanced_truncation, cancel_pole_zero_pairs

    kvs, kms = _stable_parts(d)
    kvr, _ = balanced_truncation(kvs, order_kv, method="matchdc")  # keeps the low-frequency gain
    kmr, _ = balanced_truncation(kms, order_km)
    kvr, pv = cancel_pole_zero_pairs(kvr)
    kmr, pm = cancel_pole_zero_pairs(kmr)
    return {"kv": kvr, "km": kmr, "kv_full": kvs, "km_full": kms, "pairs_kv": pv, "pairs_km": pm,
            "states_kv": kvr.nstates, "states_km": kmr.nstates,
            "kv_pole_radius": float(np.max(np.abs(np.linalg.eigvals(kvr.A))))}


def fig12(names=("SIMO1", "SIMO2", "SIMO3", "SIMO4"), order_kv: int = 16, order_km: int = 20):
    """Fig. 12: Hankel singular values of K_v (integrator removed) and K_m, and the full against
    the reduced responses (for the first scenario) of the reduction of :func:`_reduce`: discrete
    balanced truncation (``hddlib.reduction``) to ``order_kv`` (+ the integrator; DC-matched, so
    that the low-frequency gain survives) and ``order_km`` states, near-cancelling pole-zero pairs
    removed."""
    from ..reduction import hankel_singular_values

    use_style()
    fig, axs = plt.subplots(2, 2, figsize=(7.5, 5.6))
    out = {}
    f = np.geomspace(10, 25000, 500)
    for n in names:
        d = _ok(n)
        if d is None:
            continue
        kvs, kms = _stable_parts(d)
        hv, hm = hankel_singular_values(kvs), hankel_singular_values(kms)
        axs[0, 0].semilogy(np.arange(1, hv.size + 1), hv, color=SC_COLORS[n], marker=SCENARIOS[n][2], label=n)
        axs[0, 1].semilogy(np.arange(1, hm.size + 1), hm, color=SC_COLORS[n], marker=SCENARIOS[n][2], label=n)
        out[n] = {"hsv_kv": hv, "hsv_km": hm}
    for ax, o, nm in ((axs[0, 0], order_kv, "$K_v$ (without integrator)"), (axs[0, 1], order_km, "$K_m$")):
        ax.axvspan(o + 0.5, ax.get_xlim()[1], color=COLORS["grey"], alpha=0.2, label="eliminated")
        ax.set_xlabel("Index")
        ax.set_ylabel("Hankel singular value")
        ax.set_title(nm, fontsize=9)
        ax.legend(fontsize=8)
    d = _ok(names[0])
    r = _reduce(d, order_kv, order_km)
    kvs, kms, kvr, kmr = r["kv_full"], r["km_full"], r["kv"], r["km"]
    zi = np.exp(-2j * np.pi * f * d.controller.Ts)
    integ = 1 / (1 - zi)
    full_v, red_v = evaluate(kvs, f) * integ, evaluate(kvr, f) * integ
    full_m, red_m = evaluate(kms, f), evaluate(kmr, f)
    for ax, a, b, nm in ((axs[1, 0], full_v, red_v, f"$K_v$: {kvs.nstates + 1} vs {kvr.nstates + 1} states"),
                         (axs[1, 1], full_m, red_m, f"$K_m$: {kms.nstates} vs {kmr.nstates} states")):
        plot_mag(ax, f, a, role="design", label="full")
        plot_mag(ax, f, b, role="bound", label="reduced")
        finish_freq_axis(ax, 10, 25000)
        ax.set_ylabel("Magnitude [dB]")
        ax.set_title(f"{names[0]}, {nm}", fontsize=9)
        ax.legend(fontsize=8)
    fig.tight_layout()
    err_v = float(np.max(np.abs(red_v - full_v) / np.abs(full_v)))
    err_m = float(np.max(np.abs(red_m - full_m) / np.abs(full_m)))
    return fig, {**out, "max_rel_err_kv": err_v, "max_rel_err_km": err_m}


def _ss_to_polys(sys):
    """Numerator and denominator of a discrete SISO state space as polynomials in z^-1 (lowest
    power first; the form of :class:`DecouplingController`)."""
    import control

    tf = control.ss2tf(sys)
    num = np.atleast_1d(np.squeeze(tf.num[0][0])).astype(float)
    den = np.atleast_1d(np.squeeze(tf.den[0][0])).astype(float)
    num = np.concatenate([np.zeros(den.size - num.size), num])  # proper: pad to the degree of den
    return num / den[0], den / den[0]


def reduced_controller(name: str, order_kv: int = 16, order_km: int = 20, condition: str = "I"):
    """The Fig. 12 reduced compensators of a design as a :class:`DecouplingController`:
    ``K_v`` = integrator times the DC-matched balanced truncation of its stable part to
    ``order_kv`` states, ``K_m`` balanced-truncated to ``order_km`` states, each with its
    near-cancelling pole-zero pairs removed (:func:`_reduce` states the rule)."""
    from ..datadriven.strategies import DecouplingController

    d = _ok(name, condition)
    r = _reduce(d, order_kv, order_km)
    vn, vd = _ss_to_polys(r["kv"])
    mn, md = _ss_to_polys(r["km"])
    return DecouplingController(vn, np.convolve(vd, [1.0, -1.0]), mn, md, d.controller.Ts)


def _true_plants(p, Ts):
    """Drive ``p``'s true single-stage (``G_v``) and dual-stage (``[G_v G_m]``) plants, VCM in
    the design unit."""
    import control

    vd = control.ss(p.vcm_d.A, p.vcm_d.B * VCM_UNIT, p.vcm_d.C, p.vcm_d.D * VCM_UNIT, Ts)
    pz = p.pzt_d
    nv, nm = vd.nstates, pz.nstates
    dual = control.ss(np.block([[vd.A, np.zeros((nv, nm))], [np.zeros((nm, nv)), pz.A]]),
                      np.block([[vd.B, np.zeros((nv, 1))], [np.zeros((nm, 1)), pz.B]]),
                      np.hstack([vd.C, pz.C]), np.hstack([vd.D, pz.D]), Ts)
    return vd, dual


def certify_controller(ctrl, plants=None) -> dict:
    """Certify a :class:`DecouplingController` on the true models with :mod:`hddlib.lti`.

    For every drive and both loops (single stage ``u_v = K_v e``; dual stage, Fig. 3 blocks,
    nothing cancelled): the closed-loop pole radius from the eigenvalues of the closed-loop
    ``A`` (the frequency of the outermost pole), and the peak of ``|S|`` over the whole unit
    circle (:func:`hddlib.lti.peak_gain`, level sets: it cannot step over a resonance) with its
    frequency. Returns ``radius``, ``radius_f_hz``, ``s_peak_single_db``, ``s_peak_dual_db``,
    ``s_peak_single_f_hz``, ``s_peak_dual_f_hz`` (worst over the drives) and ``stable``."""
    from .. import lti
    from ..datadriven.strategies import _closed_loop_poles, _true_maps

    ch = chapter_data()
    plants = ch["plants"] if plants is None else plants
    Ts = ctrl.Ts
    Kv, Kb = ctrl.kv_ss(), ctrl.kbar_ss()
    out = {"radius": 0.0, "radius_f_hz": float("nan")}
    for loop in ("single", "dual"):
        out[f"s_peak_{loop}_db"], out[f"s_peak_{loop}_f_hz"] = -np.inf, float("nan")
    for p in plants:
        vd, dual = _true_plants(p, Ts)
        for loop, P, K in (("single", vd, Kv), ("dual", dual, Kb)):
            ev = _closed_loop_poles(P, K)
            j = int(np.argmax(np.abs(ev)))
            if abs(ev[j]) > out["radius"]:
                out["radius"] = float(abs(ev[j]))
                out["radius_f_hz"] = float(abs(np.angle(ev[j])) / (2 * np.pi * Ts))
            pk = lti.peak_gain(_true_maps(P, K, loop)["S"], stable_only=False)
            v = float(20 * np.log10(pk.value))
            if v > out[f"s_peak_{loop}_db"]:
                out[f"s_peak_{loop}_db"], out[f"s_peak_{loop}_f_hz"] = v, float(pk.freq_hz)
    out["stable"] = out["radius"] < 1.0
    return out


def h2_values(ctrl, data=None) -> dict:
    """Averaged RMS values (Eqs. 50-55) of a controller on the design lines of the FRF data:
    ``e_dual``, ``e_single`` (nm), ``uv_dual``, ``uv_single`` (V), ``ym`` (nm); the same
    quadrature as the design (trapezoid over the 200 design lines, one-sided PSDs R, N)."""
    from ..datadriven import trapezoid_weights

    data = chapter_data()["data"] if data is None else data
    f = data.freq_hz
    cl = closed_loops_frf(ctrl, f, data.Gv, data.Gm)
    w = trapezoid_weights(f)
    R, N = data.R, data.N

    def var(H, psd):
        return float(np.mean(np.sum(w * psd * np.abs(H) ** 2, axis=-1)))

    s, d = cl["single"], cl["dual"]
    v = {"e_dual": var(d["S"], R) + var(d["T"], N), "e_single": var(s["S"], R) + var(s["T"], N),
         "uv_dual": var(d["U_r_u0"], R + N), "uv_single": var(s["U_r_u0"], R + N),
         "ym": var(d["Y_r_y1"], R + N)}
    return {k: float(np.sqrt(x)) for k, x in v.items()}


def reduced_check(names=("SIMO1", "SIMO2", "SIMO3", "SIMO4"), order_kv: int = 16, order_km: int = 20) -> dict:
    """The Fig. 12 reduced controllers closed around the true models, beside the full order,
    certified with :mod:`hddlib.lti` (:func:`certify_controller`).

    Per scenario and for ``"full"`` and ``"reduced"``: ``max_pole_radius`` (closed-loop, both
    loops, from the eigenvalues) and ``radius_f_hz`` (the frequency of that pole), the peaks of
    the single- and dual-stage ``|S|`` over the whole unit circle (``s_peak_*_db``, dB, and
    ``s_peak_*_f_hz``), ``worst_hinf`` / ``worst_label`` of :func:`verify_design` (exact peaks of
    ``sigma(W H)``), the RMS values of :func:`h2_values` on the FRF data, ``states_kv`` /
    ``states_km`` (``K_v`` without its integrator), ``kv_pole_radius`` (largest pole modulus of
    ``K_v`` without its integrator; the designs keep it inside
    :data:`~hddlib.datadriven.strategies.KV_POLE_RADIUS_CHECK`) and, for ``"reduced"``,
    ``pairs_kv`` / ``pairs_km``: the near-cancelling pole-zero pairs :func:`_reduce` removed."""
    from types import SimpleNamespace

    ch = chapter_data()
    out = {}
    for n in names:
        d = _ok(n)
        if d is None:
            continue
        r = _reduce(d, order_kv, order_km)
        vn, vd = _ss_to_polys(r["kv"])
        mn, md = _ss_to_polys(r["km"])
        from ..datadriven.strategies import DecouplingController

        red = DecouplingController(vn, np.convolve(vd, [1.0, -1.0]), mn, md, d.controller.Ts)
        kvs = r["kv_full"]
        info = {"full": {"states_kv": kvs.nstates, "states_km": r["km_full"].nstates,
                         "kv_pole_radius": float(np.max(np.abs(np.linalg.eigvals(kvs.A))))},
                "reduced": {"states_kv": r["states_kv"], "states_km": r["states_km"],
                            "kv_pole_radius": r["kv_pole_radius"], "pairs_kv": r["pairs_kv"],
                            "pairs_km": r["pairs_km"]}}
        row = {}
        for kind, c in (("full", d.controller), ("reduced", red)):
            v = verify_design(SimpleNamespace(controller=c), ch["plants"], ch["f"])
            cert = certify_controller(c, ch["plants"])
            row[kind] = {"max_pole_radius": cert["radius"], **cert, "worst_hinf": v["worst_hinf"],
                         "worst_label": v["worst_label"], **h2_values(c), **info[kind]}
        out[n] = row
    return out


FIG13_F_MAX = 2000.0  # the pointwise check runs up to here (the stringent bound ends at 1 kHz)


def fig13():
    """Fig. 13 experiment: SIMO1 and SISO1 with the weights of
    :func:`~hddlib.datadriven.strategies.fig13_weights`.

    (a) ``U_{wv->um}`` of SIMO1 designed with the stringent bound, the two bounds, and the smallest
    ``max_i |U_{wv->um}|`` that *any* ``K_m`` can reach with SISO1's fixed ``K_v`` while meeting
    the other dual-stage bounds; (b) ``mu(f)`` of :func:`km_pointwise_floor` for the two ``K_v``:
    above 1, no ``K_m`` value meets every dual-stage bound at that frequency.

    Returns ``(fig, out)``: feasibility and status of both designs, ``mu`` and floors, and the
    worst ratios of the Table I designs against the less stringent set.
    """
    ch = chapter_data()
    data = ch["data"]
    f = data.freq_hz
    loose_set, tight_set = fig13_weights(stringent=False), fig13_weights(stringent=True)
    loose = next(w for w in loose_set if w.label == "d: U wv→um")
    tight = next(w for w in tight_set if w.label == "d: U wv→um")
    d_simo = design("SIMO1", weight_set="fig13")
    d_seq = design("SISO1", weight_set="fig13")
    base_seq, base_simo = _ok("SISO1"), _ok("SIMO1")
    out = {"simo_ok": not isinstance(d_simo, DesignError), "seq_ok": not isinstance(d_seq, DesignError),
           "seq_status": d_seq.status if isinstance(d_seq, DesignError) else "feasible",
           "simo_status": d_simo.status if isinstance(d_simo, DesignError) else "feasible"}
    # the Table I designs meet the less stringent Fig. 13 set: both strategies are feasible there
    out["tableI_vs_loose"] = {n: max(hinf_on_grid(d.controller, f, data.Gv, data.Gm, loose_set).values())
                              for n, d in (("SIMO1", base_simo), ("SISO1", base_seq))}
    sel = f <= FIG13_F_MAX
    fs = f[sel]
    pw = {}
    for n, d in (("SISO1", base_seq), ("SIMO1 (stringent)", d_simo if out["simo_ok"] else None)):
        if d is None:
            continue
        c = d.controller
        pw[n] = km_pointwise_floor(c.kv(fs), fs, data.Gv[:, sel], data.Gm[:, sel], data.Ts, tight_set,
                                   extra=c.km(fs))
        # what K_v sets: the single-stage E_{wv->e} = G_v S_v (max over the drives, dB)
        pw[n]["ewv_single_db"] = db(np.max(np.abs(closed_loops_frf(c, fs, data.Gv[:, sel], data.Gm[:, sel])
                                                  ["single"]["E_w0_e"]), axis=0))
    out["pointwise"] = pw
    use_style()
    fig, axs = plt.subplots(2, 1, figsize=(6.8, 7.6))
    ax = axs[0]
    if out["simo_ok"]:
        cl = closed_loops_frf(d_simo.controller, f, data.Gv, data.Gm)
        for i in range(data.n_plants):
            ax.semilogx(f, db(cl["dual"]["U_w0_u1"][i]), color=SC_COLORS["SIMO1"], lw=0.9,
                        label="SIMO1, stringent set (5 drives)" if i == 0 else None)
        out["simo_curve"] = cl["dual"]["U_w0_u1"]
        out["simo_e_rms"] = float(np.sqrt(d_simo.history["e_dual"][-1]))
        v = verification("SIMO1", weight_set="fig13")  # true models, 10x grid
        out["simo_verify"] = {"max_pole_radius": max(v["max_pole_radius"].values()),
                              "worst_hinf_dense": v["worst_hinf"], "worst_label": v["worst_label"]}
    fl = pw["SISO1"]["floor_db"]
    ax.semilogx(fs, np.where(np.isfinite(fl), fl, np.nan), color=SC_COLORS["SISO1"], lw=1.2, ls="--",
                marker="o", ms=4, label="lowest any $K_m$ reaches with SISO1's $K_v$ (data lines)")
    ax.semilogx(f, -db(loose.weight_on(f)), color=COLORS["cyan"], ls=":", lw=1.8, label="less stringent $1/|W|$")
    ax.semilogx(f, -db(tight.weight_on(f)), color=COLORS["red"], ls=":", lw=1.8, label="more stringent $1/|W|$")
    finish_freq_axis(ax, 10, 25000)
    ax.set_ylabel("Magnitude [dB]")
    ax.set_title("(a) $U_{w_v\\to u_m}$", fontsize=9)
    ax.legend(fontsize=8, loc="lower left")
    ax = axs[1]
    for n, r in pw.items():
        ax.semilogx(fs, r["mu"], color=SC_COLORS["SISO1" if n == "SISO1" else "SIMO1"], marker="o", ms=3,
                    label=f"$K_v$ of {n}")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlim(fs[0], fs[-1])
    ax.set_xlabel("Frequency [Hz]")
    ax.set_ylabel("$\\mu$ = min over $K_m$ of the worst $\\bar\\sigma(WH)$")
    ax.set_title("(b) dual-stage bounds reachable by some $K_m$ value? ($\\mu \\leq 1$)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig, out


def fig14(names=("SIMO1", "SIMO2", "SIMO3", "SIMO4")):
    """Fig. 14: dual-stage error RMS over the iterations, condition I (large markers) against
    condition II (small markers)."""
    use_style()
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    out = {}
    for n in names:
        for cond, ms, ls in (("I", 8, "-"), ("II", 4, "--")):
            d = design(n, cond)
            if isinstance(d, DesignError):
                out[(n, cond)] = None
                continue
            v = np.sqrt(np.array(d.history["e_dual"]))
            ax.plot(np.arange(1, v.size + 1), v, color=SC_COLORS[n], marker=SCENARIOS[n][2], ms=ms, ls=ls,
                    label=f"{n} cond. {cond}")
            if d.params.get("converged"):
                ax.plot([v.size], [v[-1]], color=SC_COLORS[n], marker="*", ms=10, ls="none")
            out[(n, cond)] = v
    ax.axvline(10, color=COLORS["grey"], lw=0.8, ls=":")
    ax.text(10, 0.97, " paper stops at 10", transform=ax.get_xaxis_transform(), fontsize=7, va="top",
            color=COLORS["grey"])
    ax.set_yscale("log")
    ax.set_xlabel("Iteration")
    ax.set_ylabel("RMS of e [nm]")
    ax.set_title("Condition I (solid, large) vs condition II (dashed, small); ★ stopping rule met", fontsize=9)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    return fig, out


_FIG_GROUPS = {
    "fig16": ("single", ["S", "U_r_u0", "E_w0_e", "U_w0_u0"], "Single-stage loop, Eq. 45"),
    "fig17": ("dual", ["S", "T", "Y_r_y0", "Y_r_y1"], "Dual-stage loop: closed loops"),
    "fig18": ("dual", ["S", "E_w_e", "U_r_u", "U_w_u"], "Dual-stage loop, Eq. 46 (σ̄ for MIMO)"),
    "fig19": ("dual", ["E_w0_e", "E_w1_e"], "Dual-stage loop, Eq. 48"),
    "fig20": ("dual", ["U_r_u0", "U_r_u1"], "Dual-stage loop, Eq. 49 (from r)"),
    "fig21": ("dual", ["U_w0_u0", "U_w0_u1", "U_w1_u0", "U_w1_u1"], "Dual-stage loop, Eq. 49 (from w)"),
}


def _bound_db(spec, f, which="min"):
    """``1/|W|`` (SISO) or, for matrix weights, ``1/sigma_min(W)`` (``which="min"``, the paper's
    dotted line: a necessary bound on ``sigma_max(H)``) or ``1/sigma_max(W)`` (``"max"``:
    sufficient) in dB. ``sigma_max(W H) <= 1`` binds between the two, depending on the direction
    of ``H``."""
    w = spec.weight_on(f)
    Wm = np.asarray(w)
    if Wm.ndim == 2:
        sv = np.linalg.svd(Wm, compute_uv=False)
        s = np.linalg.norm(Wm) if spec.tf == "E_w_e" else (sv[-1] if which == "min" else sv[0])
        return np.full(f.shape, -20 * np.log10(s))
    return -db(w)


def fig_weights(fig_id: str, names=tuple(SCENARIOS)):
    """Figs. 16-21: closed loops (sigma_max for the MIMO ones) of every scenario and data set
    against the inverse of their H-infinity weights (dotted)."""
    loop, tfs, title = _FIG_GROUPS[fig_id]
    f = _all_lines()[0]
    specs = {(w.loop, w.tf): w for w in default_weights()}
    use_style()
    ncol = 2
    nrow = (len(tfs) + 1) // 2
    fig, axs = plt.subplots(nrow, ncol, figsize=(7.5, 2.9 * nrow + 0.4), squeeze=False)  # column width
    out = {}
    for ax, tf in zip(axs.ravel(), tfs):
        for n in names:
            if _ok(n) is None:
                continue
            cl, _ = _loops(n)
            H = cl[loop][tf]
            if H.ndim > 2:
                H = np.linalg.svd(np.moveaxis(H, -1, 1), compute_uv=False)[..., 0]
            plot_mag(ax, f, H, color=SC_COLORS[n], lw=0.8, label=n)
            out[(n, tf)] = H
        if (loop, tf) in specs:
            sp = specs[(loop, tf)]
            mimo = np.ndim(sp.weight_on(f[:1])) == 2 and tf != "E_w_e"
            ax.plot(f, _bound_db(sp, f), color=COLORS["cyan"], ls=":", lw=1.8,
                    label="$1/\\underline{\\sigma}(W)$" if mimo else "$1/|W|$")
            if mimo:
                ax.plot(f, _bound_db(sp, f, "max"), color=COLORS["cyan"], ls="-.", lw=1.2,
                        label="$1/\\bar\\sigma(W)$")
                ax.legend(fontsize=8, loc="lower right")
        _mark_band(ax, label=False)
        ax.set_ylabel("Magnitude [dB]")
        ax.set_title(f"{'single' if loop == 'single' else 'dual'}: {TF_LABELS.get(tf, tf)}", fontsize=9)
    axs.ravel()[0].legend(fontsize=8, ncol=2)
    for ax in axs.ravel()[len(tfs):]:
        ax.axis("off")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig, out


# ---------------------------------------------------------------------------------------------
def _margins_on(ctrl, f, Gv, Gm):
    Ls = Gv * ctrl.kv(f)[None]
    kb = ctrl.kbar(f)
    Ld = Gv * kb[0][None] + Gm * kb[1][None]
    return margins_from_frf(f, Ls), margins_from_frf(f, Ld)


def _margins(name, condition="I"):
    """Single- and dual-stage margins on every measured line (263 lines, 9.8 Hz to 25.19 kHz)."""
    return _margins_on(_ok(name, condition).controller, *_all_lines())


@functools.lru_cache(maxsize=16)
def margins(name: str, condition: str = "I") -> dict:
    """Worst-case margins (Eqs. 61-65) of a design: ``"data"`` on every measured line and
    ``"true"`` with the true models on the dense grid of :func:`true_frf` (1 Hz to Nyquist);
    each a pair (single stage, dual stage) of :func:`margins_from_frf` results."""
    return {"data": _margins(name, condition), "true": _margins_on(_ok(name, condition).controller, *true_frf())}


def table1():
    header = ["index", "scenario", "strategy", "eta_ym (nm^2)", "marker"]
    rows = [[i + 1, n, s, f"{e:.0f}^2", mk] for i, (n, (s, e, mk)) in enumerate(SCENARIOS.items())]
    return header, rows


def _margin_table(which):
    """Rows per scenario: the paper, ours on every measured line, ours with the true models."""
    paper = PAPER_TABLE2 if which == 0 else PAPER_TABLE3
    header = ["scenario", "source", "peak dB", "GM dB", "PM deg", "f_GM Hz", "f_PM Hz"]
    fmts = ("{:.2f}", "{:.2f}", "{:.1f}", "{:.0f}", "{:.0f}")
    rows = []
    for n in SCENARIOS:
        if _ok(n) is None:
            continue
        m = margins(n)
        rows.append([n, "paper"] + [fm.format(p) for p, fm in zip(paper[n], fmts)])
        for src, key in (("data", "data"), ("true", "true")):
            w = m[key][which]["worst"]
            ours = (w["peak_db"], w["gm_db"], w["pm_deg"], w["f_gm"], w["f_pm"])
            rows.append(["", src] + [fm.format(o) for o, fm in zip(ours, fmts)])
    return header, rows


def table2():
    """Table II: worst-case single-stage margins (Eqs. 61-65): the paper; ours from the FRF data on
    every measured line (9.8 Hz to 25.19 kHz); ours with the true models (1 Hz to Nyquist)."""
    return _margin_table(0)


def table3():
    """Table III: worst-case dual-stage margins (open loop r -> y), as :func:`table2`."""
    return _margin_table(1)


def closed_loop_view(name: str, k: int, loop: str, tf: str):
    """Widget view: one closed loop of scenario ``name`` after iteration ``k`` (cached designs)."""
    d = _ok(name)
    if d is None:
        fig, ax = mag_axes(f"{name}: no design")
        return fig
    f, Gv, Gm = _all_lines()
    k = min(int(k), iterations(name))
    ctrl = controller_at(d, k)
    cl = closed_loops_frf(ctrl, f, Gv, Gm)[loop]
    H = cl[tf]
    if H.ndim > 2:
        H = np.linalg.svd(np.moveaxis(H, -1, 1), compute_uv=False)[..., 0]
    fig, ax = mag_axes(f"{name}, iteration {k}: {loop} loop, {TF_LABELS.get(tf, tf)}", figsize=(6.4, 3.6))
    plot_mag(ax, f, H, color=SC_COLORS[name], lw=0.9)
    specs = {(w.loop, w.tf): w for w in default_weights()}
    if (loop, tf) in specs:
        ax.plot(f, _bound_db(specs[(loop, tf)], f), color=COLORS["cyan"], ls=":", lw=1.8,
                label="$1/|W|$")
        ax.legend(fontsize=8)
    _mark_band(ax)
    ax.set_ylim(-60, 20) if tf == "S" else None
    return fig


def scenario_metrics(name: str) -> dict:
    """RMS values (design grid, FRF data), true-model pole radius and worst margins of one scenario."""
    d = _ok(name)
    v = verification(name)
    ms, md = _margins(name)
    mt = margins(name)["true"]
    h = {k: float(np.sqrt(x[-1])) for k, x in d.history.items()}
    return {"dual_e_rms": h["e_dual"], "single_e_rms": h["e_single"], "dual_uv_rms": h["uv_dual"],
            "single_uv_rms": h["uv_single"], "ym_rms": h["ym"],
            "max_cl_pole_radius": max(v["max_pole_radius"].values()),
            "worst_gm_db": min(ms["worst"]["gm_db"], md["worst"]["gm_db"]),
            "worst_pm_deg": min(ms["worst"]["pm_deg"], md["worst"]["pm_deg"]),
            "s_peak_db": max(ms["worst"]["peak_db"], md["worst"]["peak_db"]),
            "true_worst_gm_db": min(mt[0]["worst"]["gm_db"], mt[1]["worst"]["gm_db"]),
            "true_worst_pm_deg": min(mt[0]["worst"]["pm_deg"], mt[1]["worst"]["pm_deg"]),
            "true_s_peak_db": max(mt[0]["worst"]["peak_db"], mt[1]["worst"]["peak_db"]),
            "iterations": iterations(name), "converged": bool(d.params.get("converged")),
            "worst_hinf_dense": v["worst_hinf"], "worst_hinf_label": v["worst_label"], "seconds": d.seconds}


def reproduce(out_dir: Path) -> PartResult:
    """Draw and save every figure and table of the part; return the metrics."""
    out_dir = Path(out_dir)
    figs = []
    t0 = time.perf_counter()
    chapter_data()
    from . import diagrams

    for fn, fid in ((diagrams.bagherieh_fig01, "fig01"), (diagrams.bagherieh_fig02, "fig02"),
                    (diagrams.bagherieh_fig03, "fig03"), (diagrams.bagherieh_fig15, "fig15"),
                    (fig04, "fig04"), (fig05, "fig05")):
        figs.append(save_figure(fn()[0], out_dir, fid))
    t_designs = time.perf_counter()
    precompute_designs()
    designs_seconds = time.perf_counter() - t_designs
    simo_seconds = DESIGN_SECONDS.get(("SIMO1", "I", "default"))
    for fn, fid in ((fig06, "fig06"), (fig07, "fig07"), (fig08, "fig08"), (fig09, "fig09"), (fig10, "fig10"),
                    (fig11, "fig11"), (fig12, "fig12"), (fig14, "fig14")):
        figs.append(save_figure(fn()[0], out_dir, fid))
    fig, d13 = fig13()
    figs.append(save_figure(fig, out_dir, "fig13"))
    for fid in _FIG_GROUPS:
        figs.append(save_figure(fig_weights(fid)[0], out_dir, fid))
    for tab, tid, title in ((table1, "table1", "Table I: design scenarios"),
                            (table2, "table2", "Table II: single-stage worst-case margins (paper | ours)"),
                            (table3, "table3", "Table III: dual-stage worst-case margins (paper | ours)")):
        h, r = tab()
        figs.append(save_table(h, r, out_dir, tid, title=title))
    metrics = {}
    for n in SCENARIOS:
        if _ok(n) is None:
            continue
        m = scenario_metrics(n)
        p2, p3 = PAPER_TABLE2[n], PAPER_TABLE3[n]
        metrics[f"{n}.dual_e_rms"] = Metric(m["dual_e_rms"], None, "nm", "design grid, FRF data")
        metrics[f"{n}.single_e_rms"] = Metric(m["single_e_rms"], None, "nm", "design grid, FRF data")
        metrics[f"{n}.dual_uv_rms"] = Metric(m["dual_uv_rms"], 2.0, "V", "paper: the bound eta_uv = 2^2")
        metrics[f"{n}.single_uv_rms"] = Metric(m["single_uv_rms"], 2.0, "V", "paper: the bound")
        metrics[f"{n}.ym_rms"] = Metric(m["ym_rms"], SCENARIOS[n][1], "nm", "paper: the bound sqrt(eta_ym)")
        metrics[f"{n}.max_cl_pole_radius"] = Metric(m["max_cl_pole_radius"], None, "", "true models, both loops")
        metrics[f"{n}.worst_gm_db"] = Metric(m["worst_gm_db"], min(p2[1], p3[1]), "dB",
                                             "min over both loops, all 263 measured lines to 25.19 kHz")
        metrics[f"{n}.worst_pm_deg"] = Metric(m["worst_pm_deg"], min(p2[2], p3[2]), "deg",
                                              "min over both loops, all 263 measured lines")
        metrics[f"{n}.s_peak_db"] = Metric(m["s_peak_db"], max(p2[0], p3[0]), "dB",
                                           "max |S| over both loops, all 263 measured lines")
        metrics[f"{n}.true_s_peak_db"] = Metric(m["true_s_peak_db"], None, "dB",
                                                "true models, dense grid 1 Hz to Nyquist")
        metrics[f"{n}.true_worst_gm_db"] = Metric(m["true_worst_gm_db"], None, "dB",
                                                  "true models, dense grid 1 Hz to Nyquist")
        metrics[f"{n}.iterations"] = Metric(float(m["iterations"]), 10.0, "",
                                            f"stopping rule (rtol {STOP_RTOL:g}, max {N_ITER_MAX}); "
                                            f"converged: {m['converged']}; paper: fixed 10")
        metrics[f"{n}.worst_hinf_dense"] = Metric(m["worst_hinf_dense"], None, "", "max sigma(W H), 10x grid, true")
    ratios = []
    for n in ("SIMO1", "SIMO2", "SIMO3", "SIMO4"):
        d1, d2 = design(n, "I"), design(n, "II")
        if isinstance(d1, DesignError) or isinstance(d2, DesignError):
            continue
        r = d2.history["e_dual"][-1] / d1.history["e_dual"][-1]
        ratios.append(r)
        metrics[f"{n}.condII_over_condI_cost"] = Metric(r, None, "",
                                                        "final dual error variance, condition II / I (paper: > 1)")
        metrics[f"{n}.condII_iterations"] = Metric(float(iterations(n, "II")), 10.0, "", "condition II, stopping rule")
    if ratios:
        metrics["condII_over_condI_cost"] = Metric(float(np.mean(ratios)), None, "",
                                                   "mean over SIMO1-4 of the converged dual error variance, "
                                                   "condition II / I (paper: > 1)")
    for n, r in reduced_check().items():
        metrics[f"{n}.reduced_max_cl_pole_radius"] = Metric(r["reduced"]["max_pole_radius"], None, "",
                                                            f"Fig. 12 reduced K_v ({r['reduced']['states_kv'] + 1}), "
                                                            f"K_m ({r['reduced']['states_km']}), true models")
        metrics[f"{n}.reduced_s_peak_dual_db"] = Metric(r["reduced"]["s_peak_dual_db"], None, "dB",
                                                        "Fig. 12 reduced, dual-stage |S| peak over the circle")
    metrics["fig13.simo_feasible"] = Metric(float(d13["simo_ok"]), 1.0, "", "SIMO1 with the stringent Fig. 13 set")
    metrics["fig13.sequential_feasible"] = Metric(float(d13["seq_ok"]), 0.0, "", f"SISO1, same set: {d13['seq_status']}")
    metrics["fig13.sequential_max_mu"] = Metric(float(d13["pointwise"]["SISO1"]["mu"].max()), None, "",
                                                "pointwise check with SISO1's K_v; > 1: no K_m meets the bounds")
    metrics["simo_design_seconds"] = Metric(simo_seconds, None, "s",
                                            f"SIMO1 to its stopping rule ({iterations('SIMO1')} iterations), "
                                            "this machine, beside another design on the second core")
    metrics["designs_seconds"] = Metric(designs_seconds, None, "s",
                                        f"the {len(REPRODUCE_DESIGNS)} designs of the part, wall time, "
                                        f"{min(os.cpu_count() or 1, len(REPRODUCE_DESIGNS))} processes")
    from ..datadriven.benchmark import speedup_vs_lmi

    sp = speedup_vs_lmi(chapter_data()["data"])
    metrics["speedup_vs_lmi"] = Metric(sp["speedup"], None, "x", sp["note"])
    metrics["total_seconds"] = Metric(time.perf_counter() - t0, None, "s", "")
    return PartResult(figures=figs, metrics=metrics)
