"""Capstone: from a production lot's FRFs to a shipped dual-stage controller, with its yield.

One drive family (the IEEJ benchmark's dual-stage drive with unit-to-unit spread, the hardware
chapter's levels) goes through the three papers on the public API, and the result is checked the
way a factory would, on a fresh lot of drives (:mod:`hddlib.production`):

1. :func:`design_lot` — :data:`N_DRIVES` design drives measured by the simulated rig
   (:func:`hddlib.hardware.rig.measure_population`), VCM and milli-actuator (PZT) FRFs on lines
   dense at every resonance and up to Nyquist, with the H2 spectra of :func:`design_spectra` at the
   drive's levels (:mod:`hddlib.hardware.levels`);
2. :func:`uncertainty` — Kinney et al.: the nominal FRF (Eq. 9), ``delta_m`` (Eq. 10) and a refined
   low-order over-bound ``W`` per actuator (:func:`hddlib.overbound.refine_overbound`), the order
   picked by a sweep (:func:`weight_sweep`);
3. :func:`data_driven_design` — Bagherieh & Horowitz's SIMO design on every measured drive, and
   :func:`nominal_w_design` — the same design on the nominal FRF alone with ``|W T| < 1`` as an extra
   H-infinity constraint (``W`` the larger of the two actuators' weights);
4. :func:`addon` — Chen & Tomizuka's Youla add-on (band ``Q`` at the audio peaks and the first RRO
   harmonics, one width per band, :func:`band_q_widths`, :func:`addon_widths`) on a design, with
   the index of their Theorem 3 computed with Kinney's weights (:func:`theorem3`);
5. :func:`lot_yield` — a lot of drives drawn from the population model (not the design drives),
   several controllers evaluated on the same drives in one Dask run
   (:func:`hddlib.production.run_lot`); :func:`chapter_yields` is the chapter's run.

Every heavy step is cached with ``functools.lru_cache``, keyed on its arguments, so the chapter
and ``hddlib.figures.capstone`` share the results.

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
    "AUDIO_PEAKS_HZ", "AUDIO_WIDTHS_HZ", "RRO_WIDTH_HZ", "S_BOUND_DB", "ShippedController", "design_lot", "uncertainty", "weight_sweep",
    "data_driven_design", "nominal_w_design", "shipped", "addon", "theorem3", "lot_yield",
    "design_spectra", "design_limits", "design_weights", "band_q_widths", "addon_bands", "weight_order",
    "CONTROLLERS", "chapter_yields", "yield_rows", "addon_widths", "nominal_check", "WIDTH_SCALES",
    "N_LOW", "LOW_TOP_HZ", "paired_rows", "audio_pes", "SPEC_PARAMS", "spec_curve", "pes_decides",
    "design_status", "theorem3_exact", "theorem3_delta_m", "pzt_notch", "with_pzt_filter", "PZT_NOTCH",
    "notched", "fresh_lot_yields", "TIGHT_S_BOUNDS_DB", "SHIP_YIELD_PCT", "SHIP_LO_PCT", "SHIP_S_BOUND_DB",
    "N_CHECK", "CHECK_SEED", "tight_notched", "audio_loss_level", "ships", "TightSweep", "tight_sweep", "ship_choice", "ship_check",
]

#: Seed of the design drives (``dual_stage_sets``); the yield lot uses :data:`LOT_SEED`.
DESIGN_SEED = 2031
#: Design drives, linear lines in the H2 band (10 Hz - 19 kHz) and SIMO iterations (at most).
N_DRIVES, N_LINES, N_ITER = 24, 60, 8
#: Lines per resonance band (each nominal mode frequency +-10 %, the population's 3 sigma spread).
N_MODE_LINES = 8
#: Lines per folded band of a mode above Nyquist (up to ALIAS_TOP of the sampling rate; the PZT's
#: 100 kHz quasi-static mode is not resonant in the band).
N_ALIAS_LINES = 12
ALIAS_TOP = 0.95
#: Stability-only lines from 19 kHz to :data:`NYQUIST_TOP` of the Nyquist frequency.
N_EXTRA = 30
#: Log-spaced lines from 10 Hz to :data:`LOW_TOP_HZ`: below a few hundred Hz the phase of
#: ``1 + L`` turns fast (integrator and rigid body), and the Nyquist certificate of the design's
#: iterates (:func:`hddlib.datadriven.nyquist_on_lines`) needs it resolved between the lines.
N_LOW, LOW_TOP_HZ = 16, 400.0
NYQUIST_TOP = 0.9995
#: Drives of the chapter's production lot.
N_LOT = 2000
#: Seed of the production lot (:func:`hddlib.production.run_yield`'s default).
LOT_SEED = 2027
#: Candidate orders of the over-bound ``W``.
W_ORDERS = (2, 4, 6)
#: Accept the lowest order whose over-bound is within this many dB of the highest order's.
W_ORDER_TOL_DB = 1.0
#: Add-on bands: the audio peaks (Chen & Tomizuka Sec. V) and the first RRO harmonics (120 Hz spin).
AUDIO_PEAKS_HZ = (1000.0, 2300.0)
RRO_HARMONICS = (120.0, 240.0, 360.0)
#: Notch width (Hz, -3 dB) of ``1 - z^-1 Q`` per band: the audio peaks' half-power widths
#: ``2 zeta f`` (zeta = 0.08 in :func:`~hddlib.hardware.disturbances.audio_vibration`), and a
#: narrow 10 Hz at the run-out harmonics (lines). The pole radius is ``alpha = 1 - pi w Ts``.
AUDIO_WIDTHS_HZ = (160.0, 368.0)
RRO_WIDTH_HZ = 10.0
#: Dual-stage sensitivity bound of the design, dB: ``|S| <= 5 dB`` gives PM >= 2 asin(10^(-5/20)/2)
#: = 32.6 deg and GM >= 7.2 dB on every design line, the shipping spec (30 deg, 4 dB) with room.
S_BOUND_DB = 5.0
#: Pole contraction of the loop before its balanced truncation (see :func:`addon`).
LEAK = 0.9995


def _ts() -> float:
    from .hardware.models import TS_IEEJ

    return float(TS_IEEJ)


def _lines(Ts: float) -> np.ndarray:
    """The rig's lines: :data:`N_LINES` linear lines 10 Hz - 19 kHz; five lines across each fan-
    vibration peak (the H2 spectrum is sharp there); :data:`N_MODE_LINES` across +-10 % of every
    nominal VCM and PZT mode below Nyquist (each drive's resonance lies in that band, and a pole pair
    between lines is invisible to the design); :data:`N_ALIAS_LINES` across the folded band of
    every mode between Nyquist and :data:`ALIAS_TOP` of the sampling rate (with them, the lot's
    unstable drives of the data-driven design went from 67 to 39 of 2000); :data:`N_EXTRA` lines from 19 kHz to
    :data:`NYQUIST_TOP` of Nyquist (a real pole near ``z = -1`` shows only there); :data:`N_LOW`
    log-spaced lines from 10 Hz to :data:`LOW_TOP_HZ` (the Nyquist certificate on the lines)."""
    from .datadriven import dense_lines, nyquist_lines
    from .frequency import linear_grid
    from .hardware.disturbances import IEEJ_FAN_MODES
    from .hardware.models import IEEJ_PZT_FREQ_HZ, IEEJ_VCM_FREQ_HZ

    fn = 0.5 / Ts
    fan = np.concatenate([f0 * (1 + np.arange(-2, 3) * max(z, 0.004)) for _, f0, z in IEEJ_FAN_MODES])
    modes = np.r_[IEEJ_VCM_FREQ_HZ[1:], IEEJ_PZT_FREQ_HZ]
    bands = [(0.9 * f, min(1.1 * f, 0.999 * fn)) for f in modes if f < 0.97 * fn]
    res = dense_lines(bands, n=N_MODE_LINES)
    # a mode between Nyquist and the sampling rate shows, sampled, as a resonance at fs - f: its
    # +-10 % band folds onto (fs - 1.1 f, fs - 0.9 f), as wide in Hz as the mode's own spread
    fs = 1.0 / Ts
    alias = [(max(fs - 1.1 * f, 10.0), min(fs - 0.9 * f, 0.999 * fn)) for f in modes if fn < f < ALIAS_TOP * fs]
    res = np.concatenate([res, dense_lines(alias, n=N_ALIAS_LINES)])
    ny = nyquist_lines(19000.0, Ts, top=NYQUIST_TOP, n=N_EXTRA)
    low = np.geomspace(10.0, LOW_TOP_HZ, N_LOW)
    fr = np.unique(np.round(np.concatenate([linear_grid(10.0, 19000.0, N_LINES), low, fan, res, ny]), 1))
    return fr[np.r_[True, np.diff(fr) > 2.0]]


def design_spectra(f, Gv_nm_per_unit) -> tuple[np.ndarray, np.ndarray]:
    """The H2 spectra of the design on the lines ``f``, at the drive's levels
    (:func:`hddlib.hardware.levels.drive_disturbances`, the hardware chapter's set).

    ``R`` (at the head, nm^2/Hz): fan-induced vibration + RRO (its lines spread over the grid,
    :meth:`~hddlib.hardware.disturbances.RepeatableRunout.psd`) + the rotational vibration seen at the
    head through the lot's mean ``|G_v|^2`` (``Gv_nm_per_unit``: ``(l, F)`` VCM FRFs in nm per
    benchmark unit; the design's run-out channel is at the output, Bagherieh & Horowitz's
    ``W_v = 0``); ``N``: the sensor noise. The audio vibration is left to the add-on."""
    from .hardware import levels as lv

    d = lv.drive_disturbances()
    fan, rro = d["runout"]
    gv2 = np.mean(np.abs(np.atleast_2d(Gv_nm_per_unit)) ** 2, axis=0)
    R = fan.psd(f) + rro.psd(f) + gv2 * d["vcm_input"].psd(f)
    return R, d["noise"].psd(f)


def design_limits() -> dict:
    """The H2 limits of the design (Bagherieh & Horowitz Eqs. 53-55) at this drive's levels:
    ``eta_ym``: PZT stroke 1σ at most a third of the IEEJ stroke limit
    (:data:`~hddlib.hardware.levels.PZT_STROKE_NM`, so 3σ within it); ``eta_uv``, ``eta_uv_s``:
    the paper's 2 V (1σ) of VCM drive in the design's VCM unit
    (:data:`~hddlib.hardware.levels.VCM_VOLT` benchmark units per volt)."""
    from .datadriven import VCM_UNIT
    from .hardware import levels as lv

    uv = (lv.BAGHERIEH_ETA_UV_V * lv.VCM_VOLT / VCM_UNIT) ** 2
    return {"eta_ym": (lv.PZT_STROKE_NM / 3.0) ** 2, "eta_uv": uv, "eta_uv_s": uv}


def design_weights(extra=(), s_bound_db: float | None = None) -> list:
    """:func:`hddlib.datadriven.default_weights` with the dual-stage ``|S|`` bound at
    ``s_bound_db`` dB (default :data:`S_BOUND_DB`, from the shipping spec), plus ``extra``
    constraints. Raises ``ValueError`` for a bound that is not a positive finite number of dB."""
    from .datadriven import HinfSpec, default_weights

    s_db = S_BOUND_DB if s_bound_db is None else s_bound_db
    if isinstance(s_db, bool) or not isinstance(s_db, (int, float)) or not (0 < s_db < np.inf):
        raise ValueError(f"s_bound_db must be a positive number of dB (|S| <= 10^(s/20)), got {s_bound_db!r}")
    s_db = float(s_db)
    lvl = 10 ** (-s_db / 20)
    W = [HinfSpec(w.loop, w.tf, (lambda f, v=lvl: np.full(np.shape(f), v)), f"d: E r→e ({s_db:g} dB)")
         if (w.loop, w.tf) == ("dual", "S") else w for w in default_weights()]
    return W + list(extra)


# ---------------------------------------------------------------------------------------------
# 1. the design lot
# ---------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=4)
def design_lot(n_drives: int = N_DRIVES, seed: int = DESIGN_SEED, n_avg: int = 8) -> dict:
    """Measure ``n_drives`` drives of :func:`hddlib.hardware.population.dual_stage_sets` with the rig.

    The rig excites each actuator with a multisine on the lines of ``_lines`` (below) under the drive's
    fan vibration and sensor noise (IEEJ levels), ``n_avg`` periods. Returns ``plants`` (true, for
    verification only), ``vcm``, ``pzt`` (:class:`~hddlib.frequency.FRFData`), ``data``
    (:class:`~hddlib.datadriven.DualStageData`, VCM in ``VCM_UNIT``, the H2 spectra of
    :func:`design_spectra` at the drive's levels), ``Ts`` and ``seconds``. Raises ``ValueError``
    for fewer than 2 drives.
    """
    from .datadriven import VCM_UNIT, DualStageData
    from .hardware import rig
    from .hardware.disturbances import ieej_fan_vibration, ieej_sensor_noise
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
    R, N = design_spectra(f[:n], vcm.response[:, :n])
    data = DualStageData(f[:n], Ts, vcm.response[:, :n] * VCM_UNIT, pzt.response[:, :n], R, N,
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
    # The capstone keeps the bisection's own weight (tie_break=False): its designs and spec were set
    # up with it. The tie-break weight of hddlib.overbound (the tightest in mean excess) makes the
    # nominal |W T| < 1 design iterate 8 times and end unstable on every drive of the lot.
    ref = refine_overbound(f, lot["Ts"], *relative_error_bounds(dm), idx, int(order), method="sdp",
                           kind="relative", max_rounds=8, tie_break=False)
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
def data_driven_design(n_iter: int = N_ITER, s_bound_db: float | None = None):
    """Bagherieh & Horowitz's SIMO design (Eq. 59) on every measured drive of :func:`design_lot`,
    weights :func:`design_weights` (dual-stage ``|S|`` bound ``s_bound_db``, default
    :data:`S_BOUND_DB`), limits :func:`design_limits`, at most ``n_iter`` iterations with the
    Bagherieh chapter's stopping rule. Cached per ``(n_iter, bound)``: the default and an explicit
    :data:`S_BOUND_DB` are one design."""
    return _data_driven_design(int(n_iter), float(S_BOUND_DB if s_bound_db is None else s_bound_db))


@functools.lru_cache(maxsize=8)
def _data_driven_design(n_iter: int, s_bound_db: float):
    from .datadriven.strategies import STOP_RTOL, design_simo

    return design_simo(design_lot()["data"], weights=design_weights(s_bound_db=s_bound_db), n_iter=n_iter,
                       stop_rtol=STOP_RTOL, require_data_support=False, **design_limits())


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
    H-infinity constraints of :func:`design_weights`, ``W = max(|W_vcm|, |W_pzt|)`` (a sufficient robustness test only
    for a common multiplicative error of both actuators). Returns the design or the
    :class:`~hddlib.datadriven.DesignError` it raised (an infeasible problem is a result here)."""
    from .datadriven import DesignError, DualStageData, HinfSpec
    from .datadriven.strategies import STOP_RTOL, design_simo

    order = weight_order() if order is None else int(order)
    d = design_lot()["data"]
    uv, up = uncertainty("vcm", order), uncertainty("pzt", order)
    from .datadriven import VCM_UNIT

    n = d.freq_hz.size
    nom = DualStageData(d.freq_hz, d.Ts, uv.F_nom[None, :n] * VCM_UNIT, up.F_nom[None, :n], d.R, d.N,
                        d.stab_freq_hz, uv.F_nom[None, n:] * VCM_UNIT, up.F_nom[None, n:])
    W = design_weights([HinfSpec("dual", "T", _wt_weight(order), "d: W T")])
    try:
        return design_simo(nom, weights=W, n_iter=int(n_iter), stop_rtol=STOP_RTOL, require_data_support=False,
                           **design_limits())
    except DesignError as e:
        return e


# ---------------------------------------------------------------------------------------------
# 4. controllers for the yield engine, the add-on, Theorem 3
# ---------------------------------------------------------------------------------------------
@dataclass
class ShippedController:
    """A controller in the form :mod:`hddlib.production` reads: ``u_v = Kv e``, ``u_m = Km e``
    (``pzt_model = 0``: the sensitivity-decoupling path is inside ``Kv``), benchmark input units,
    single-rate ZOH; ``kbar``: the same controller as one realisation ``e -> [u_v, u_m]`` (the
    implementation of Bagherieh & Horowitz Fig. 3, preceded by the add-on if there is one), which
    the yield engine uses when it is given."""

    Kv: Any
    Km: Any
    pzt_model: Any
    design: dict = field(default_factory=dict)
    kbar: Any = None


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
    Kb = design.controller.kbar_ss()
    scale = np.diag([VCM_UNIT, 1.0])
    Kb = control.ss(Kb.A, Kb.B, scale @ np.asarray(Kb.C), scale @ np.asarray(Kb.D), Ts)
    if addon_block is not None:
        C1, C2 = control.series(addon_block, C1), control.series(addon_block, C2)
        Kb = control.series(control.ss(addon_block), Kb)
    zero = control.ss([], [], [], [[0.0]], dt=Ts)
    return ShippedController(VCM_UNIT * C1, C2, zero, {"name": name}, Kb)


def _nominal_plant():
    from .hardware.models import ieej_dual_stage

    return ieej_dual_stage("nominal")


def band_q_widths(centres_hz, widths_hz, Ts: float):
    """The band filter ``Q`` of Chen & Tomizuka Eq. 21 with one pole radius per band.

    ``1 - z^-1 Q = prod_i A_i(z^-1) / prod_i A_i(alpha_i z^-1)``, ``A_i = 1 - 2 cos(2 pi Omega_i Ts)
    z^-1 + z^-2``: zeros of the sensitivity on the unit circle at every centre, as in Eq. 21, and
    poles at ``alpha_i = 1 - pi w_i Ts`` so that the notch of band ``i`` is about ``w_i`` Hz wide
    at -3 dB (Eq. 21 uses one ``alpha`` for every band; here a wide audio peak and a run-out line
    each get their own width). ``Q`` is :func:`hddlib.youla.band_q_sections` (a cascade of
    second-order sections). Returns ``(Q, alphas)``, ``Q`` a StateSpace; raises
    ``ValueError`` for a centre outside ``(0, Nyquist)`` or a width that is not positive or
    gives ``alpha <= 0``."""
    from . import youla as yk

    c = np.atleast_1d(np.asarray(centres_hz, float))
    w = np.atleast_1d(np.asarray(widths_hz, float))
    if c.shape != w.shape or c.ndim != 1 or c.size == 0:
        raise ValueError("centres_hz and widths_hz must be non-empty 1-D lists of the same length")
    al = 1.0 - np.pi * w * Ts
    if np.any(~np.isfinite(w)) or np.any(w <= 0) or np.any(al <= 0):
        raise ValueError(f"widths_hz must be positive and below 1/(pi Ts) = {1 / (np.pi * Ts):.6g} Hz, got {w.tolist()}")
    return yk.band_q_sections(c, al, Ts), al  # checks the centres


#: Factors tried on the audio bands' widths by :func:`addon_widths`, widest first.
WIDTH_SCALES = (1.0, 0.5, 0.25, 0.125, 0.0625)


def nominal_check(controller) -> dict:
    """``controller`` on the benchmark's nominal drive (the model the add-on is designed on), with
    the yield engine's grids: ``stable``, ``gm_db``, ``pm_deg``, ``s_peak_db``, ``pes_3sigma_nm``
    (operating set) and ``pes_audio_3sigma_nm`` (with the audio vibration)."""
    from . import production as pr

    cd = pr.prepare_controller(controller)
    cd.psd["audio"] = _audio_psd(cd)
    r = pr.evaluate_plants([_nominal_plant()], cd)
    return {k: (bool(v[0]) if k == "stable" else float(v[0])) for k, v in r.items() if k != "index"}


@functools.lru_cache(maxsize=4)
def addon_widths(which: str = "data-driven") -> tuple:
    """The add-on's band widths: the audio bands as wide as the audio peaks' half-power widths,
    narrowed by the first factor of :data:`WIDTH_SCALES` with which the nominal loop with the add-on
    is stable and keeps ``|S| <= S_BOUND_DB`` (the design's bound, which carries the shipping
    margins), or the design's own nominal peak if that is higher; the run-out notches stay
    :data:`RRO_WIDTH_HZ` wide. If no factor qualifies, the narrowest is returned."""
    c, w = addon_bands()
    n = len(RRO_HARMONICS)
    d = data_driven_design() if which == "data-driven" else nominal_w_design()
    limit = max(S_BOUND_DB, nominal_check(shipped(d))["s_peak_db"])
    for k in WIDTH_SCALES:
        wk = tuple(w[:n]) + tuple(float(x) * k for x in w[n:])
        r = nominal_check(addon(which, wk)["controller"])
        if r["stable"] and r["s_peak_db"] <= limit:
            return wk
    return wk


def addon_bands() -> tuple[tuple, tuple]:
    """Centres and widths (Hz) of the add-on's bands: run-out harmonics, then the audio peaks."""
    return (RRO_HARMONICS + AUDIO_PEAKS_HZ,
            (RRO_WIDTH_HZ,) * len(RRO_HARMONICS) + AUDIO_WIDTHS_HZ)


#: Orders tried for the reduced loop ``L̂`` of the factorisation (Chen & Tomizuka use 4).
LHAT_ORDERS = (4, 5, 6, 7, 8)


def _factorization(L, Lr, centres, widths) -> tuple:
    """The inverse-based factorisation whose reduction fits ``L`` best where ``Q`` acts.

    With a mismatch between ``L`` and ``L̂ = N/D`` the add-on loop's sensitivity is
    ``S0 (1 - N Q) / (1 - Q (N - L D) S0)`` and, in a band, ``z^-1 Q`` is close to 1: the loop
    factor ``|S0 (1 - L/L̂)|`` there must stay well below 1. Of the orders :data:`LHAT_ORDERS`
    whose ``L̂`` is stable and minimum phase, the one with the smallest largest factor over each
    band (centre +- width) is taken. Returns ``(fac, order, factor)``."""
    from . import youla as yk
    from .frequency import evaluate

    fb = np.unique(np.concatenate([np.linspace(max(c - w, 1.0), c + w, 9) for c, w in zip(centres, widths)]))
    Lf = np.asarray(evaluate(L, fb)).ravel()
    best = None
    for k in LHAT_ORDERS:
        try:
            fac = yk.inverse_factorization(Lr, k)
        except ValueError:
            continue  # L̂ not minimum phase at this order
        Lh = np.asarray(evaluate(fac.Lhat, fb)).ravel()
        v = float(np.max(np.abs((1 - Lf / Lh) / (1 + Lf))))
        if best is None or v < best[2]:
            best = (fac, k, v)
    if best is None:
        raise ValueError(f"no order in {LHAT_ORDERS} gives a stable, minimum-phase reduced loop")
    return best


@functools.lru_cache(maxsize=8)
def addon(which: str = "data-driven", widths: tuple | None = None) -> dict:
    """Chen & Tomizuka's add-on on design ``which`` (``"data-driven"`` or ``"nominal-W"``).

    ``L = P1 C1 + P2 C2`` (Eq. 6) with the benchmark's nominal models, ``L̂`` a balanced
    truncation of it (order chosen by ``_factorization``) and the inverse-based factorisation
    (Eqs. 12-13); ``Q``: :func:`band_q_widths` at the bands of :func:`addon_bands` (``widths``
    replaces the widths of :func:`addon_widths`). Returns ``fac``, ``order``, ``band_loop_factor`` (see
    ``_factorization``), ``Q``, ``alphas``, ``Ctilde`` (:func:`hddlib.youla.youla_controller`),
    ``controller`` (for the yield engine) and ``theorem2_radius``: the largest pole modulus of the
    nominal closed loop of Fig. 3 (Theorem 2)."""
    from . import youla as yk
    from .datadriven import VCM_UNIT

    d = data_driven_design() if which == "data-driven" else nominal_w_design()
    if not hasattr(d, "controller"):
        raise ValueError(f"design {which!r} failed ({d}); no add-on")
    centres, w0 = addon_bands()
    widths = addon_widths(which) if widths is None else tuple(float(x) for x in widths)
    p = _nominal_plant()
    C1, C2 = _composite(d.controller)
    L = yk.loop_transfer(VCM_UNIT * control.ss(p.vcm_d), control.ss(p.pzt_d), C1, C2)
    # L has poles at z = 1 (the VCM's rigid body, the integrator of K_v); balanced truncation needs
    # a stable system, so reduce L_r(z) = C (z - r A)^-1 B + D, every pole pulled in by r = LEAK
    # (a change below about (1 - r)/(2 pi Ts) = 4 Hz only, far below the bands of Q)
    Lr = control.ss(LEAK * np.asarray(L.A), L.B, L.C, L.D, L.dt)
    Q, al = band_q_widths(centres, widths, d.controller.Ts)
    fac, order, loop_factor = _factorization(L, Lr, centres, widths)
    Ct = yk.youla_controller(fac.N, fac.D, Q)
    cl = yk.addon_closed_loop(L, fac.N, fac.D, Q)
    rad = float(np.max(np.abs(control.poles(cl))))
    return {"fac": fac, "order": order, "band_loop_factor": loop_factor, "Q": Q, "alphas": al,
            "Ctilde": Ct, "theorem2_radius": rad,
            "controller": shipped(d, Ct, f"{which} + add-on")}


def theorem3(which: str = "data-driven", with_addon: bool = True, order: int | None = None,
             widths: tuple | None = None) -> dict:
    """Index of Chen & Tomizuka's Theorem 3 (Eq. 18) on the measured lines with the measured
    nominal FRFs as ``P1, P2`` and Kinney's over-bounds as ``W1, W2``: ``index`` (the largest
    value; < 1 with nominal stability means robust stability for every drive in the weight's set),
    ``f_index`` (where), and the arrays ``f`` and ``value``; ``widths``: the add-on's band widths
    (:func:`addon`)."""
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
    ct = (np.asarray(evaluate(addon(which, widths)["Ctilde"], f)).ravel() if with_addon
          else np.ones(f.size))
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


def lot_yield(controllers: dict, n_drives: int = N_LOT, seed: int = LOT_SEED, workers: int = 2,
              chunk: int = 100, audio: bool = True, spec: Any = None, scheduler: str | None = None,
              progress: bool = False) -> dict:
    """Evaluate every controller of ``controllers`` (name -> controller, ``None`` for the hardware
    baseline) on the same lot with :func:`hddlib.production.run_lot`: each Dask task draws a chunk
    of drives once and evaluates every controller on it, on a local cluster of ``workers``
    processes (``0``: in this process) or the cluster at ``scheduler``. ``audio``: also evaluate
    the audio condition, the operating set plus the audio vibration of
    :data:`hddlib.hardware.levels.AUDIO_SIGMAS_NM` (``pes_audio_3sigma_nm`` per drive). Returns
    name -> :class:`~hddlib.production.YieldResult` and ``"_seconds"``: the whole run. Results do
    not depend on ``workers``, ``chunk`` or ``scheduler``; ``progress``: Dask's progress bar."""
    from . import production as pr

    if not isinstance(controllers, dict) or not controllers:
        raise ValueError("controllers must be a non-empty dict name -> controller")
    spec = pr.DEFAULT_SPEC if spec is None else spec
    cds = {}
    for k, c in controllers.items():
        cd = pr.prepare_controller(c)
        if audio:
            cd.psd["audio"] = _audio_psd(cd)
            cd.meta["audio"] = True
        cds[k] = cd
    out = pr.run_lot(controllers, n_drives, seed, chunk, workers, scheduler, spec, progress=progress,
                     prepared=cds)
    out["_seconds"] = sum(r.seconds for r in out.values())
    return out


#: The PZT-path notch of :func:`notched` (centre Hz, width Hz, depth dB): the milli-actuator's
#: 40.2 kHz mode lies between Nyquist and the sampling rate and shows, sampled, at
#: ``fs - f`` (10.2 kHz nominal); the lot's unstable drives of the data-driven design are those
#: whose mode sits high and lightly damped, whose image falls towards crossover (the
#: ``cap-ex-unstable`` exercise). The notch covers the images of the upper part of the mode's
#: spread (40.2 kHz x 1.05-1.1 shows at 8.2-6.2 kHz). Chosen as the best yield of seven candidates
#: on the chapter's lot (centres 7.5, 9 and 10.2 kHz, widths 2.5 and 5 kHz, 20 dB; and 9 kHz,
#: 5 kHz, 10 dB), so it is checked on a second lot (:func:`fresh_lot_yields`).
PZT_NOTCH = (7500.0, 5000.0, 20.0)


def notched(which: str = "data-driven") -> ShippedController:
    """The shipped controller of ``which`` (``"data-driven"`` or ``"data-driven + add-on"``) with
    the notch :data:`PZT_NOTCH` (:func:`pzt_notch`) on the milli-actuator command
    (:func:`with_pzt_filter`)."""
    base = shipped(data_driven_design(), name="data-driven") if which == "data-driven" else addon()["controller"]
    return with_pzt_filter(base, pzt_notch(*PZT_NOTCH), f"{which} + PZT notch")


#: Dual-stage ``|S|`` bounds (dB) of the tightened designs of Section 7 (:func:`tight_sweep`), from
#: the chapter's :data:`S_BOUND_DB`: the chapter's lot fails the notched design mostly on ``|S|``
#: a little above the spec on drives the design never saw, so the design keeps room on its own
#: drives' lines.
TIGHT_S_BOUNDS_DB = (5.0, 4.0, 3.0, 2.5, 2.0)
#: The shipping rule: yield at least this (%) with the lower end of its Wilson 95 % interval above
#: :data:`SHIP_LO_PCT`, on drives the controller was neither designed nor chosen on.
SHIP_YIELD_PCT, SHIP_LO_PCT = 99.0, 98.0
#: The bound :func:`ship_choice` takes from :func:`tight_sweep` on the chapter's lot (the chapter
#: checks that it still does), for the command line's ``data-driven-tight+notch`` without the sweep.
SHIP_S_BOUND_DB = 2.5
#: Drives and seed of the lot that checks the chosen controller (never used to choose it).
N_CHECK, CHECK_SEED = 20000, LOT_SEED + 2


def tight_notched(s_bound_db: float) -> ShippedController:
    """The shipped :func:`data_driven_design` at ``s_bound_db`` with the PZT notch :data:`PZT_NOTCH`
    (:func:`with_pzt_filter`), named ``"|S| <= s dB + notch"``. Raises ``RuntimeError`` with the
    design's status if the design did not finish."""
    d = data_driven_design(s_bound_db=s_bound_db)
    if not hasattr(d, "controller"):
        raise RuntimeError(f"the design with |S| <= {s_bound_db:g} dB did not finish: {d}")
    name = f"|S| <= {s_bound_db:g} dB + notch"
    return with_pzt_filter(shipped(d, name=name), pzt_notch(*PZT_NOTCH), name)


def ships(yield_pct: float, ci95_pct) -> bool:
    """The shipping rule (:data:`SHIP_YIELD_PCT`, :data:`SHIP_LO_PCT`) on a yield and its interval."""
    return bool(yield_pct >= SHIP_YIELD_PCT and ci95_pct[0] > SHIP_LO_PCT)


@dataclass(frozen=True)
class TightSweep:
    """The tightened designs of Section 7 on one lot (:func:`tight_sweep`).

    Attributes
    ----------
    bounds : tuple of float
        The designs' dual-stage ``|S|`` bounds, dB.
    names : dict
        Bound -> the controller's name (``"|S| <= s dB + notch"``).
    results : dict
        Name -> :class:`~hddlib.production.YieldResult` (per-drive data, audio included).
    seconds : float
        Wall-clock time of the designs and the lot.
    """

    bounds: tuple
    names: dict
    results: dict
    seconds: float

    def result(self, bound: float):
        """The :class:`~hddlib.production.YieldResult` of the design at ``bound`` dB."""
        return self.results[self.names[float(bound)]]


@functools.lru_cache(maxsize=2)
def tight_sweep(bounds: tuple = TIGHT_S_BOUNDS_DB, n_drives: int = N_LOT, workers: int = 2) -> TightSweep:
    """:func:`tight_notched` at each of ``bounds`` on the chapter's lot (:func:`lot_yield`, seed
    :data:`LOT_SEED`, audio included), as a :class:`TightSweep`. Cached."""
    t0 = time.perf_counter()
    names = {float(b): f"|S| <= {float(b):g} dB + notch" for b in bounds}
    ctrls = {names[float(b)]: tight_notched(float(b)) for b in bounds}
    res = lot_yield(ctrls, int(n_drives), workers=int(workers))
    return TightSweep(tuple(float(b) for b in bounds), names, {k: res[k] for k in ctrls}, time.perf_counter() - t0)


def ship_choice(sweep: TightSweep) -> float:
    """The bound of :func:`tight_sweep` whose controller passes the most drives of the lot; of
    equal counts, the loosest (the least sensitivity given up for it)."""
    best = max(sweep.bounds, key=lambda b: (int(np.sum(sweep.result(b).passed())), b))
    return float(best)


@functools.lru_cache(maxsize=2)
def ship_check(s_bound_db: float = SHIP_S_BOUND_DB, n_drives: int = N_CHECK, seed: int = CHECK_SEED,
               workers: int = 2) -> dict:
    """The chosen tightened controller and the chapter's notched design on a lot never used to
    design or choose either (``n_drives`` drives, seed ``seed``, audio included; streamed results
    are not used: the per-drive data feed the paired test). Cached."""
    ctrls = {f"|S| <= {float(s_bound_db):g} dB + notch": tight_notched(float(s_bound_db)),
             "data-driven + PZT notch": notched()}
    return lot_yield(ctrls, int(n_drives), seed=int(seed), workers=int(workers))


#: The chapter's controllers, in the order of its table.
CONTROLLERS = ("baseline", "data-driven", "data-driven + add-on", "nominal + |WT|<1", "full-width add-on",
               "data-driven + PZT notch")


@functools.lru_cache(maxsize=2)
def chapter_yields(n_drives: int = N_LOT, workers: int = 2) -> dict:
    """The chapter's yield run: the hardware baseline, the data-driven design, the design with the
    add-on, the nominal design with ``|W T| < 1`` (if it exists), the add-on with its audio bands
    at their full half-power widths and the data-driven design with the PZT notch
    (:func:`notched`) on one lot of ``n_drives`` (:data:`LOT_SEED`, audio vibration included),
    :func:`lot_yield` on ``workers`` local Dask workers. Cached: the chapter and
    ``hddlib.figures.capstone.reproduce`` read one run."""
    dd, nw = data_driven_design(), nominal_w_design()
    ctrls = {"baseline": None, "data-driven": shipped(dd, name="data-driven"),
             "data-driven + add-on": addon()["controller"]}
    if hasattr(nw, "controller"):
        ctrls["nominal + |WT|<1"] = shipped(nw, name="nominal + |WT|<1")
    ctrls["full-width add-on"] = addon("data-driven", addon_bands()[1])["controller"]
    ctrls["data-driven + PZT notch"] = notched()
    return lot_yield(ctrls, int(n_drives), workers=int(workers))


@functools.lru_cache(maxsize=2)
def fresh_lot_yields(n_drives: int = N_LOT, workers: int = 2) -> dict:
    """The data-driven design with and without the PZT notch on a second lot (seed
    ``LOT_SEED + 1``), never used to choose the notch: the check that the notch's gain is not a
    property of the lot it was chosen on."""
    ctrls = {"data-driven": shipped(data_driven_design(), name="data-driven"),
             "data-driven + PZT notch": notched()}
    return lot_yield(ctrls, int(n_drives), seed=LOT_SEED + 1, workers=int(workers))


def yield_rows(res: dict) -> list[dict]:
    """One row per controller of a :func:`lot_yield` result: ``name``, ``yield_pct`` and
    ``ci95_pct`` (Wilson 95 %, :func:`hddlib.production.wilson_interval`), the same with the audio
    condition (``audio_yield_pct``, ``audio_ci95_pct``), failure counts per criterion
    (``unstable``, ``gm``, ``pm``, ``s_max``, ``pes``; a stable drive can fail several),
    ``knife_edge`` (criterion -> drives within :data:`~hddlib.production.KNIFE_EDGE` of its limit,
    :meth:`~hddlib.production.YieldResult.knife_edge`), ``gm_min``, ``pm_min`` (dB, deg; over
    the stable drives), ``pes_median``, ``pes_p99`` (nm), ``audio_median`` (nm) and ``worst``: the
    drive of the lot farthest from the spec (largest pole radius if any drive is unstable, else
    the largest PES 3σ) as ``(index, pole_radius, pes_3sigma_nm)``."""
    rows = []
    nan = float("nan")
    for k, r in res.items():
        if k.startswith("_"):
            continue
        s, d = r.summary(), r.data
        if np.any(~d["stable"]):
            j = int(np.argmax(d["pole_radius"]))
        else:
            j = int(np.nanargmax(d["pes_3sigma_nm"]))
        a = r.audio_summary()
        rows.append({"name": k, "yield_pct": s["yield_pct"], "ci95_pct": tuple(s["ci95_pct"]),
                     "audio_yield_pct": nan if a is None else a["yield_pct"],
                     "audio_ci95_pct": (nan, nan) if a is None else tuple(a["ci95_pct"]),
                     **s["failures"],
                     "knife_edge": {c: v.tolist() for c, v in r.knife_edge().items() if v.size},
                     "gm_min": nan if s["gm_db_min"] is None else s["gm_db_min"],
                     "pm_min": nan if s["pm_deg_min"] is None else s["pm_deg_min"],
                     "pes_median": nan if s["pes_3sigma_nm"]["median"] is None else s["pes_3sigma_nm"]["median"],
                     "pes_p99": nan if s["pes_3sigma_nm"]["p99"] is None else s["pes_3sigma_nm"]["p99"],
                     "audio_median": nan if a is None or a["pes_3sigma_nm"]["median"] is None
                     else a["pes_3sigma_nm"]["median"],
                     "worst": (int(d["index"][j]), float(d["pole_radius"][j]), float(d["pes_3sigma_nm"][j]))})
    return rows


# ---------------------------------------------------------------------------------------------
# 6. the lot as statistics: intervals, paired tests, spec sensitivity
# ---------------------------------------------------------------------------------------------
def paired_rows(res: dict, pairs) -> list[dict]:
    """McNemar's exact test (:func:`hddlib.production.paired_comparison`) for every ``(a, b)`` of
    ``pairs`` (names of ``res``, a :func:`lot_yield` result: the same drives): ``a``, ``b``,
    ``a_only``, ``b_only`` (discordant drives), ``p_value``, ``p_value_audio`` (the audio
    condition, ``None`` if it was not evaluated) and the discordant counts under audio."""
    from . import production as pr

    rows = []
    for a, b in pairs:
        c = pr.paired_comparison(res[a], res[b])
        row = {"a": a, "b": b, **c}
        if res[a].passed_audio() is not None and res[b].passed_audio() is not None:
            ca = pr.paired_comparison(res[a], res[b], audio=True)
            row.update(p_value_audio=ca["p_value"], a_only_audio=ca["a_only"], b_only_audio=ca["b_only"])
        else:
            row.update(p_value_audio=None, a_only_audio=None, b_only_audio=None)
        rows.append(row)
    return rows


def audio_pes(r, scale: float) -> np.ndarray:
    """PES 3σ (nm) of every drive of ``r`` (a :class:`~hddlib.production.YieldResult` evaluated
    with the audio condition) with the audio vibration's level multiplied by ``scale``.

    Exact from the stored per-drive parts: the engine's variances add,
    ``pes_audio^2 = pes^2 + 9 var_audio`` (``var_audio`` the audio vibration through ``|S|^2``),
    and ``var_audio`` scales with the square of the level, so
    ``pes_audio(scale)^2 = pes^2 + scale^2 (pes_audio^2 - pes^2)``. ``nan`` for unstable drives."""
    d = r.data
    if d is None or "pes_audio_3sigma_nm" not in d:
        raise ValueError("audio_pes needs per-drive results with the audio condition (lot_yield(audio=True))")
    p0, p1 = d["pes_3sigma_nm"], d["pes_audio_3sigma_nm"]
    return np.sqrt(p0 ** 2 + float(scale) ** 2 * np.maximum(p1 ** 2 - p0 ** 2, 0.0))


#: The spec parameters :func:`spec_curve` varies: the field of
#: :class:`~hddlib.production.YieldSpec`, or ``"audio"`` (the audio level, a factor on
#: :data:`hddlib.hardware.levels.AUDIO_SIGMAS_NM`, the PES limit that of the spec).
SPEC_PARAMS = ("gm_db", "pm_deg", "max_s_db", "pes_fraction", "audio")


def audio_loss_level(r, loss_pct: float = 1.0) -> float:
    """The largest audio level (x the chapter's, on a grid of 0.001 up to 1) at which the audio
    condition's yield of ``r`` is within ``loss_pct`` points of its yield without audio vibration
    (:func:`spec_curve`, ``"audio"``)."""
    lev = np.linspace(0.0, 1.0, 1001)
    y = spec_curve(r, "audio", lev)
    return float(lev[np.flatnonzero(y >= y[0] - loss_pct)[-1]])


def spec_curve(r, param: str, values) -> np.ndarray:
    """Yield (%) of ``r`` (a :class:`~hddlib.production.YieldResult` with per-drive data) for each
    value of one spec parameter (:data:`SPEC_PARAMS`), the others at ``r.spec``: the pass/fail of
    every drive recomputed from its stored GM, PM, ``|S|`` peak and PES (:func:`audio_pes` for
    the audio level). Raises ``ValueError`` for an unknown parameter."""
    import dataclasses

    from . import production as pr

    if param not in SPEC_PARAMS:
        raise ValueError(f"param must be one of {SPEC_PARAMS}, got {param!r}")
    out = []
    for v in np.atleast_1d(np.asarray(values, float)):
        if param == "audio":
            ok = r.passed() & (audio_pes(r, v) <= r.spec.max_pes_nm)
        else:
            s = dataclasses.replace(r.spec, **{param: float(v)})
            ok = pr.YieldResult(r.data, s, r.seed, r.seconds, r.workers, r.chunk).passed()
        out.append(100.0 * float(np.mean(ok)))
    return np.array(out)


def pes_decides(r) -> int:
    """Drives of ``r`` that fail the PES limit and nothing else (operating set)."""
    fl = r.failing()
    other = np.any(np.stack([fl[k] for k in fl if k != "pes"]), axis=0)
    return int(np.sum(fl["pes"] & ~other))


def design_status(design) -> dict:
    """How the iteration of a design ended: ``iterations``, ``cap`` (``n_iter`` asked),
    ``converged`` (the stopping rule held) and ``stopped`` (the reason of an early stop, or
    ``None``)."""
    p = getattr(design, "params", {}) or {}
    return {"iterations": len(design.results[0].records), "cap": p.get("n_iter_max"),
            "converged": bool(p.get("converged")), "stopped": p.get("stopped")}


# ---------------------------------------------------------------------------------------------
# 7. Theorem 3 over the whole circle, and the bound of every covering weight
# ---------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=8)
def theorem3_exact(which: str = "data-driven", with_addon: bool = True, tol: float = 1e-3):
    """Theorem 3 (Eq. 18) over the whole unit circle (:func:`hddlib.youla.theorem3_index_exact`):
    ``P1, P2`` the benchmark's nominal models (the models the add-on is designed on; the measured
    nominal FRF of Section 2 exists only on the lines), ``W1, W2`` Kinney's refined weights of
    order :func:`weight_order`, ``C~`` the add-on of :func:`addon` (or ``1``). Returns the
    :class:`~hddlib.youla.Theorem3Index` (``value`` attained, ``upper`` certified)."""
    from . import youla as yk
    from .datadriven import VCM_UNIT

    order = weight_order()
    uv, up = uncertainty("vcm", order), uncertainty("pzt", order)
    d = data_driven_design() if which == "data-driven" else nominal_w_design()
    if not hasattr(d, "controller"):
        raise ValueError(f"design {which!r} failed ({d})")
    p = _nominal_plant()
    C1, C2 = _composite(d.controller)
    Ct = addon(which)["Ctilde"] if with_addon else None
    return yk.theorem3_index_exact(VCM_UNIT * control.ss(p.vcm_d), control.ss(p.pzt_d), C1, C2,
                                   uv.W, up.W, Ct, tol=float(tol))


def theorem3_delta_m(which: str = "data-driven", with_addon: bool = True) -> dict:
    """Eq. 18 on the measured lines with ``W_i = delta_m`` itself (Eq. 10), the smallest weight
    that covers the lot there. The index grows with ``|W_i|``, so every weight that covers the
    lot (``|W_i| >= delta_m`` on the lines) has an index at least this large: above 1, no
    multiplicative-disk weight of any order certifies the lot with Theorem 3. Same keys as
    :func:`theorem3`."""
    from . import youla as yk
    from .datadriven import VCM_UNIT
    from .frequency import evaluate

    order = weight_order()
    uv, up = uncertainty("vcm", order), uncertainty("pzt", order)
    d = data_driven_design() if which == "data-driven" else nominal_w_design()
    f = uv.f
    C1, C2 = _composite(d.controller)
    c1, c2 = (np.asarray(evaluate(c, f)).ravel() for c in (C1, C2))
    ct = np.asarray(evaluate(addon(which)["Ctilde"], f)).ravel() if with_addon else np.ones(f.size)
    v = yk.theorem3_index(uv.F_nom * VCM_UNIT, up.F_nom, ct * c1, ct * c2, uv.delta_m, up.delta_m)
    k = int(np.argmax(v))
    return {"index": float(v[k]), "f_index": float(f[k]), "f": f, "value": v}


# ---------------------------------------------------------------------------------------------
# 8. acting on the lot's finding: a notch in the PZT path
# ---------------------------------------------------------------------------------------------
def pzt_notch(f_hz: float, width_hz: float, depth_db: float, Ts: float | None = None):
    """A second-order notch ``A(r_z z^-1) / A(r_p z^-1)``, ``A(x) = 1 - 2 cos(2 pi f Ts) x + x^2``,
    at ``f_hz`` (below Nyquist), about ``width_hz`` wide (``r_p = 1 - pi w Ts``), ``depth_db``
    deep at its centre (``r_z`` chosen for it), unit gain at DC. Raises ``ValueError`` for a
    centre outside ``(0, Nyquist)``, a width or depth that is not positive."""
    Ts = _ts() if Ts is None else float(Ts)
    if not 0 < f_hz < 0.5 / Ts or not width_hz > 0 or not depth_db > 0:
        raise ValueError(f"need 0 < f_hz < Nyquist, width_hz > 0, depth_db > 0; got {f_hz}, {width_hz}, {depth_db}")
    c = np.cos(2 * np.pi * f_hz * Ts)
    rp = 1.0 - np.pi * width_hz * Ts
    z0 = np.exp(2j * np.pi * f_hz * Ts)

    def A(r):
        return np.array([1.0, -2 * c * r, r * r])

    def gain(r):  # at the centre, with the unit DC gain
        return (abs(np.polyval(A(r)[::-1], 1 / z0)) / abs(np.polyval(A(rp)[::-1], 1 / z0))
                * np.sum(A(rp)) / np.sum(A(r)))

    lo, hi = rp, 1.0  # |N| at the centre falls from 1 (r_z = r_p) to 0 (r_z = 1): bisect
    target = 10 ** (-depth_db / 20)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gain(mid) > target else (lo, mid)
    rz = 0.5 * (lo + hi)
    num, den = A(rz), A(rp)
    num = num * (np.sum(den) / np.sum(num))
    return control.ss(control.tf(num, den, Ts))


def with_pzt_filter(ctrl: ShippedController, F, name: str = "") -> ShippedController:
    """``ctrl`` with the filter ``F`` on the milli-actuator command: ``u_m = F K_m e`` (the VCM
    path, with its sensitivity-decoupling model, unchanged)."""
    Ts = float(ctrl.kbar.dt)
    one = control.ss([], [], [], [[1.0]], dt=Ts)
    M = control.append(one, control.ss(F))
    Kb = control.series(control.ss(ctrl.kbar), M)
    return ShippedController(ctrl.Kv, control.series(ctrl.Km, control.ss(F)), ctrl.pzt_model,
                             {**ctrl.design, "name": name or ctrl.design.get("name", "")}, Kb)
