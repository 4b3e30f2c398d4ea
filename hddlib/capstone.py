"""Capstone: from a production lot's FRFs to a shipped dual-stage controller, with its yield.

One drive family (the IEEJ benchmark's dual-stage drive with unit-to-unit spread, the hardware
chapter's levels) goes through the three papers on the public API, and the result is checked the
way a factory would, on a fresh lot of drives (:mod:`hddlib.production`):

1. :func:`design_lot` — a few design drives measured by the simulated rig
   (:func:`hddlib.hardware.rig.measure_population`), VCM and milli-actuator (PZT) FRFs;
2. :func:`uncertainty` — Kinney et al.: the nominal FRF (Eq. 9), ``delta_m`` (Eq. 10) and a refined
   low-order over-bound ``W`` per actuator (:func:`hddlib.overbound.refine_overbound`), the order
   picked by a sweep (:func:`weight_sweep`);
3. :func:`data_driven_design` — Bagherieh & Horowitz's SIMO design on every measured drive, and
   :func:`nominal_w_design` — the same design on the nominal FRF alone with ``|W T| < 1`` as an extra
   H-infinity constraint (``W`` the larger of the two actuators' weights);
4. :func:`addon` — Chen & Tomizuka's Youla add-on (band ``Q`` at the audio peaks and the first RRO
   harmonics) on a design, with the index of their Theorem 3 computed with Kinney's weights;
5. :func:`lot_yield` — a lot of drives drawn from the population model (not the design drives) and
   several controllers evaluated on one Dask client.

Every heavy step is cached with :func:`functools.lru_cache`, keyed on its arguments, so the chapter
and :mod:`hddlib.figures.capstone` share the results.

Units: positions in nm; the design's VCM input in :data:`hddlib.datadriven.VCM_UNIT` benchmark
units (the controllers handed to the yield engine are rescaled to benchmark units).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np

__all__ = [
    "DESIGN_SEED", "N_LOT", "N_DRIVES", "N_LINES", "N_ITER", "LOT_SEED", "W_ORDERS", "RRO_HARMONICS",
    "AUDIO_PEAKS_HZ", "Q_ALPHA", "ShippedController", "design_lot", "uncertainty", "weight_sweep",
    "data_driven_design", "nominal_w_design", "shipped", "addon", "theorem3", "lot_yield",
]

#: Seed of the design drives (``dual_stage_sets``); the yield lot uses :data:`LOT_SEED`.
DESIGN_SEED = 2031
#: Design drives, measured lines in the H2 band (10 Hz - 19 kHz) and SIMO iterations (at most).
N_DRIVES, N_LINES, N_ITER = 6, 80, 8
#: Extra lines from 19.1 kHz to just below Nyquist (H-infinity only, as in the Bagherieh chapter).
N_EXTRA = 16
#: Drives of the chapter's production lot.
N_LOT = 400
#: Seed of the production lot (:func:`hddlib.production.run_yield`'s default).
LOT_SEED = 2027
#: Candidate orders of the over-bound ``W``.
W_ORDERS = (2, 4, 6)
#: Accept the lowest order whose over-bound is within this many dB of the highest order's.
W_ORDER_TOL_DB = 1.0
#: Add-on bands: the audio peaks (Chen & Tomizuka Sec. V) and the first RRO harmonics (120 Hz spin).
AUDIO_PEAKS_HZ = (1000.0, 2300.0)
RRO_HARMONICS = (120.0, 240.0, 360.0)
Q_ALPHA = 0.9
#: Pole contraction of the loop before its balanced truncation (see :func:`addon`).
LEAK = 0.9995


def _ts() -> float:
    from .hardware.models import TS_IEEJ

    return float(TS_IEEJ)


def _lines(Ts: float) -> np.ndarray:
    from .frequency import linear_grid

    fn = 0.5 / Ts
    return np.concatenate([linear_grid(10.0, 19000.0, N_LINES),
                           np.linspace(19100.0, fn - 100.0, N_EXTRA), [fn - 10.0]])


# ---------------------------------------------------------------------------------------------
# 1. the design lot
# ---------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=4)
def design_lot(n_drives: int = N_DRIVES, seed: int = DESIGN_SEED, n_avg: int = 8) -> dict:
    """Measure ``n_drives`` drives of :func:`hddlib.hardware.population.dual_stage_sets` with the rig.

    The rig excites each actuator with a multisine on the lines of :func:`_lines` (``N_LINES`` in
    10 Hz - 19 kHz, ``N_EXTRA`` + 1 to just below Nyquist) under the drive's fan vibration and
    sensor noise (IEEJ levels), ``n_avg`` periods. Returns ``plants`` (true, for verification
    only), ``vcm``, ``pzt`` (:class:`~hddlib.io.FRFData`), ``data``
    (:class:`~hddlib.datadriven.DualStageData`, VCM in ``VCM_UNIT``, the run-out and noise spectra R, N
    of the Bagherieh chapter, :func:`~hddlib.hardware.disturbances.bagherieh_runout` / ``_noise``), ``Ts`` and ``seconds``. Raises
    ``ValueError`` for fewer than 2 drives.
    """
    from .datadriven import VCM_UNIT, DualStageData
    from .hardware import rig
    from .hardware.disturbances import (
        bagherieh_noise,
        bagherieh_runout,
        ieej_fan_vibration,
        ieej_sensor_noise,
    )
    from .hardware.population import dual_stage_sets

    if isinstance(n_drives, bool) or int(n_drives) != n_drives or n_drives < 2:
        raise ValueError(f"n_drives must be an integer >= 2 (a lot), got {n_drives!r}")
    t0 = time.perf_counter()
    plants = dual_stage_sets(int(n_drives), seed=int(seed))
    Ts = plants[0].Ts
    fr = _lines(Ts)
    kw = dict(noise=[ieej_fan_vibration(), ieej_sensor_noise()], n_avg=int(n_avg), target_rms_nm=50.0)
    vcm = rig.measure_population([p.vcm for p in plants], fr, Ts, seed=int(seed) + 1,
                                 line_weights=rig.double_integrator_weights(fr), **kw)
    pzt = rig.measure_population([p.pzt for p in plants], fr, Ts, seed=int(seed) + 2, **kw)
    f = vcm.freq_hz
    n = int(np.sum(f <= 19000.0 + 1e-9))
    runout, meas = bagherieh_runout(Ts=Ts), bagherieh_noise(Ts=Ts)
    data = DualStageData(f[:n], Ts, vcm.response[:, :n] * VCM_UNIT, pzt.response[:, :n],
                         runout.psd(f[:n]), meas.psd(f[:n]),
                         f[n:], vcm.response[:, n:] * VCM_UNIT, pzt.response[:, n:])
    return {"plants": plants, "vcm": vcm, "pzt": pzt, "data": data, "Ts": Ts,
            "seconds": time.perf_counter() - t0}


# ---------------------------------------------------------------------------------------------
# 2. Kinney: delta_m and a refined low-order W
# ---------------------------------------------------------------------------------------------
@dataclass
class Uncertainty:
    """One actuator's lot description: lines ``f``, nominal FRF ``F_nom`` (Eq. 9), ``delta_m``
    (Eq. 10, relative to ``F_nom``), the refined over-bound ``refinement`` of order ``order`` and
    its weight ``W`` (stable, minimum phase, ``dt = Ts``); ``W_f = |W|`` on ``f``; ``covered``:
    ``|W| >= delta_m`` on every line."""

    actuator: str
    f: np.ndarray
    F_nom: np.ndarray
    delta_m: np.ndarray
    order: int
    refinement: Any
    W: Any
    W_f: np.ndarray
    covered: bool
    meta: dict = field(default_factory=dict)


@functools.lru_cache(maxsize=16)
def uncertainty(actuator: str, order: int, n_drives: int = N_DRIVES, seed: int = DESIGN_SEED) -> Uncertainty:
    """Kinney et al.'s relative-error over-bound of ``delta_m`` for ``actuator`` (``"vcm"`` or
    ``"pzt"``) of order ``order``: designed on every second measured line, refined on all of them
    (:func:`hddlib.overbound.refine_overbound`). Raises ``ValueError`` for an unknown actuator."""
    from .overbound import multiplicative_uncertainty, nominal_frf, refine_overbound, relative_error_bounds

    if actuator not in ("vcm", "pzt"):
        raise ValueError(f"actuator must be 'vcm' or 'pzt', got {actuator!r}")
    lot = design_lot(n_drives, seed)
    frf = lot[actuator]
    f, G = frf.freq_hz, frf.response
    F_nom, _ = nominal_frf(f, G)
    dm = multiplicative_uncertainty(G, F_nom)
    idx = np.arange(0, f.size, 2)
    ref = refine_overbound(f, lot["Ts"], *relative_error_bounds(dm), idx, int(order), method="sdp",
                           kind="relative", max_rounds=8)
    W = ref.result.weight()
    from .frequency import evaluate

    Wf = np.abs(np.asarray(evaluate(W, f))).ravel()
    return Uncertainty(actuator, f, F_nom, dm, int(order), ref, W, Wf, bool(np.all(Wf >= dm * (1 - 1e-6))),
                       {"gamma": float(ref.result.gamma), "design_points": len(ref.design_idx)})


def weight_sweep(actuator: str, orders=W_ORDERS, tol_db: float = W_ORDER_TOL_DB) -> dict:
    """Over-bounds of every order in ``orders``; ``excess_db``: mean of ``20 log10(|W|/delta_m)``
    over the lines (how loose the bound is); ``order``: the lowest order within ``tol_db`` of the
    tightest."""
    rows = []
    for k in orders:
        u = uncertainty(actuator, int(k))
        rows.append({"order": int(k), "excess_db": float(np.mean(20 * np.log10(u.W_f / u.delta_m))),
                     "covered": u.covered})
    best = min(r["excess_db"] for r in rows)
    pick = next(r["order"] for r in rows if r["excess_db"] <= best + tol_db)
    return {"rows": rows, "order": pick}


def weight_order() -> int:
    """The order used for both actuators: the larger of the two sweep picks."""
    return max(weight_sweep("vcm")["order"], weight_sweep("pzt")["order"])


# ---------------------------------------------------------------------------------------------
# 3. two designs
# ---------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=4)
def data_driven_design(n_iter: int = N_ITER):
    """Bagherieh & Horowitz's SIMO design (Eq. 59) on every measured drive, default weights,
    ``sqrt(eta_ym) = 44``, at most ``n_iter`` iterations with the chapter's stopping rule."""
    from .datadriven import default_weights
    from .datadriven.strategies import STOP_RTOL, design_simo

    return design_simo(design_lot()["data"], weights=default_weights(), eta_ym=44.0**2,
                       n_iter=int(n_iter), stop_rtol=STOP_RTOL)


def _wt_weight(order: int):
    uv, up = uncertainty("vcm", order), uncertainty("pzt", order)
    from .frequency import evaluate

    def w(f):
        f = np.asarray(f, float)
        return np.maximum(np.abs(np.asarray(evaluate(uv.W, f))).ravel(),
                          np.abs(np.asarray(evaluate(up.W, f))).ravel())
    return w


@functools.lru_cache(maxsize=4)
def nominal_w_design(n_iter: int = N_ITER, order: int | None = None):
    """The same SIMO design on the nominal FRFs alone (one "drive"), with ``|W T| < 1`` added to the
    default H-infinity constraints, ``W = max(|W_vcm|, |W_pzt|)`` (a sufficient robustness test only
    for a common multiplicative error of both actuators). Returns the design or the
    :class:`~hddlib.datadriven.DesignError` it raised (an infeasible problem is a result here)."""
    from .datadriven import DesignError, DualStageData, HinfSpec, default_weights
    from .datadriven.strategies import STOP_RTOL, design_simo

    order = weight_order() if order is None else int(order)
    d = design_lot()["data"]
    uv, up = uncertainty("vcm", order), uncertainty("pzt", order)
    from .datadriven import VCM_UNIT

    n = d.freq_hz.size
    nom = DualStageData(d.freq_hz, d.Ts, uv.F_nom[None, :n] * VCM_UNIT, up.F_nom[None, :n], d.R, d.N,
                        d.stab_freq_hz, uv.F_nom[None, n:] * VCM_UNIT, up.F_nom[None, n:])
    W = default_weights() + [HinfSpec("dual", "T", _wt_weight(order), "d: W T")]
    try:
        return design_simo(nom, weights=W, eta_ym=44.0**2, n_iter=int(n_iter), stop_rtol=STOP_RTOL)
    except DesignError as e:
        return e


# ---------------------------------------------------------------------------------------------
# 4. controllers for the yield engine, the add-on, Theorem 3
# ---------------------------------------------------------------------------------------------
@dataclass
class ShippedController:
    """A controller in the form :mod:`hddlib.production` reads: ``u_v = Kv e``, ``u_m = Km e``
    (``pzt_model = 0``: the sensitivity-decoupling path is inside ``Kv``), benchmark input units,
    single-rate ZOH."""

    Kv: Any
    Km: Any
    pzt_model: Any
    design: dict = field(default_factory=dict)


def _composite(ctrl) -> tuple:
    """``C1 = Kv (1 + z^-1 Km)`` (design units) and ``C2 = Km`` as state space."""
    Ts = ctrl.Ts
    zi = control.ss(control.tf([1.0], [1.0, 0.0], Ts))
    kv, km = ctrl.kv_ss(), ctrl.km_ss()
    C1 = control.series(control.parallel(control.ss([], [], [], [[1.0]], dt=Ts), control.series(km, zi)), kv)
    return C1, km


def shipped(design, addon_block: Any = None, name: str = "") -> ShippedController:
    """The controller of ``design`` (a ``DecouplingDesign``) for the yield engine, optionally
    preceded by the add-on ``C~`` (``addon_block``, :func:`hddlib.youla.youla_controller`)."""
    from .datadriven import VCM_UNIT

    if not hasattr(design, "controller"):
        raise TypeError(f"design must be a finished DecouplingDesign, got {type(design).__name__}")
    C1, C2 = _composite(design.controller)
    Ts = design.controller.Ts
    if addon_block is not None:
        C1, C2 = control.series(addon_block, C1), control.series(addon_block, C2)
    zero = control.ss([], [], [], [[0.0]], dt=Ts)
    return ShippedController(VCM_UNIT * C1, C2, zero, {"name": name})


def _nominal_plant():
    from .hardware.models import ieej_dual_stage

    return ieej_dual_stage("nominal")


@functools.lru_cache(maxsize=4)
def addon(which: str = "data-driven", alpha: float = Q_ALPHA) -> dict:
    """Chen & Tomizuka's add-on on design ``which`` (``"data-driven"`` or ``"nominal-W"``).

    ``L = P1 C1 + P2 C2`` (Eq. 6) with the benchmark's nominal models, ``L̂`` its order-4 balanced
    truncation and the inverse-based factorisation (Eqs. 12-13); ``Q``: the band filter of Eq. 21 at
    :data:`AUDIO_PEAKS_HZ` and :data:`RRO_HARMONICS`, pole radius ``alpha``. Returns ``fac``, ``Q``,
    ``Ctilde`` (:func:`hddlib.youla.youla_controller`) and ``controller`` (for the yield engine)."""
    from . import youla as yk
    from .datadriven import VCM_UNIT

    d = data_driven_design() if which == "data-driven" else nominal_w_design()
    if not hasattr(d, "controller"):
        raise ValueError(f"design {which!r} failed ({d}); no add-on")
    p = _nominal_plant()
    C1, C2 = _composite(d.controller)
    L = yk.loop_transfer(VCM_UNIT * control.ss(p.vcm_d), control.ss(p.pzt_d), C1, C2)
    # L has poles at z = 1 (the VCM's rigid body, the integrator of K_v); balanced truncation needs
    # a stable system, so reduce L_r(z) = C (z - r A)^-1 B + D, every pole pulled in by r = LEAK
    # (a change below about (1 - r)/(2 pi Ts) = 4 Hz only, far below the bands of Q)
    Lr = control.ss(LEAK * np.asarray(L.A), L.B, L.C, L.D, L.dt)
    fac = yk.inverse_factorization(Lr, 4)
    Q = yk.band_q(sorted(RRO_HARMONICS + AUDIO_PEAKS_HZ), float(alpha), d.controller.Ts)
    Ct = yk.youla_controller(fac.N, fac.D, Q)
    return {"fac": fac, "Q": Q, "Ctilde": Ct, "controller": shipped(d, Ct, f"{which} + add-on")}


def theorem3(which: str = "data-driven", with_addon: bool = True, order: int | None = None) -> dict:
    """Index of Chen & Tomizuka's Theorem 3 (Eq. 18) on the measured lines with the measured
    nominal FRFs as ``P1, P2`` and Kinney's over-bounds as ``W1, W2``: ``index`` (the largest
    value; < 1 with nominal stability means robust stability for every drive in the weight's set),
    ``f_index`` (where), and the arrays ``f`` and ``value``."""
    from . import youla as yk
    from .datadriven import VCM_UNIT
    from .frequency import evaluate

    order = weight_order() if order is None else int(order)
    uv, up = uncertainty("vcm", order), uncertainty("pzt", order)
    d = data_driven_design() if which == "data-driven" else nominal_w_design()
    if not hasattr(d, "controller"):
        raise ValueError(f"design {which!r} failed ({d})")
    f = uv.f
    C1, C2 = _composite(d.controller)
    c1, c2 = (np.asarray(evaluate(c, f)).ravel() for c in (C1, C2))
    ct = np.asarray(evaluate(addon(which)["Ctilde"], f)).ravel() if with_addon else np.ones(f.size)
    v = yk.theorem3_index(uv.F_nom * VCM_UNIT, up.F_nom, ct * c1, ct * c2, uv.W_f, up.W_f)
    k = int(np.argmax(v))
    return {"index": float(v[k]), "f_index": float(f[k]), "f": f, "value": v}


# ---------------------------------------------------------------------------------------------
# 5. yield of several controllers on one Dask client
# ---------------------------------------------------------------------------------------------
def _audio_psd(cd) -> np.ndarray:
    from .hardware import levels as lv
    from .hardware.disturbances import audio_vibration

    a, b = cd.n_margin, cd.n_margin + cd.n_pes
    return audio_vibration(lv.AUDIO_PEAKS_HZ, lv.AUDIO_SIGMAS_NM).psd(cd.f[a:b])


def lot_yield(controllers: dict, n_drives: int = 2000, seed: int = LOT_SEED, workers: int = 2,
              chunk: int = 100, audio: bool = True, spec: Any = None) -> dict:
    """Evaluate every controller of ``controllers`` (name -> controller, ``None`` for the hardware
    baseline) on the same lot with :func:`hddlib.production.evaluate_chunk`, on one local Dask
    cluster of ``workers`` processes (``0``: in this process). ``audio``: add the audio vibration
    of :data:`hddlib.hardware.levels.AUDIO_SIGMAS_NM` to the disturbance set. Returns name ->
    :class:`~hddlib.production.YieldResult` (``seconds``: that controller's share of the run) and
    ``"_seconds"``: the whole run. Results do not depend on ``workers`` or ``chunk``."""
    from . import production as pr

    if not isinstance(controllers, dict) or not controllers:
        raise ValueError("controllers must be a non-empty dict name -> controller")
    n = pr._check_count(n_drives, "n_drives", 1)
    ch = pr._check_count(chunk, "chunk", 1)
    w = pr._check_count(workers, "workers", 0)
    spec = pr.DEFAULT_SPEC if spec is None else spec
    cds = {}
    for k, c in controllers.items():
        cd = pr.prepare_controller(c)
        if audio:
            cd.psd["fan"] = cd.psd["fan"] + _audio_psd(cd)
            cd.meta["audio"] = True
        cds[k] = cd
    bounds = [(a, min(a + ch, n)) for a in range(0, n, ch)]
    t0 = time.perf_counter()
    if w == 0:
        parts = {k: [pr.evaluate_chunk(a, b, seed, cd) for a, b in bounds] for k, cd in cds.items()}
    else:
        from dask.distributed import Client, LocalCluster

        with LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
                Client(cl) as client:
            futs = {}
            for k, cd in cds.items():
                cdf = client.scatter(cd, broadcast=True)
                futs[k] = [client.submit(pr.evaluate_chunk, a, b, seed, cdf, None, pure=False)
                           for a, b in bounds]
            parts = {k: client.gather(v) for k, v in futs.items()}
    sec = time.perf_counter() - t0
    out = {}
    for k, ps in parts.items():
        data = {q: np.concatenate([p[q] for p in ps]) for q in ps[0]}
        out[k] = pr.YieldResult(data, spec, int(seed), sec / len(cds), w, ch, cds[k].meta)
    out["_seconds"] = sec
    return out
