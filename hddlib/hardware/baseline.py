"""A baseline track-following controller for the IEEJ dual-stage model, and loop margins.

Not a paper's controller: a classical design of our own with the structure of the IEEJ benchmark's
example controllers (Atsumi 2022): a **x2 multirate hold** on both control inputs and
**fan-mode peak filters** in the PZT loop. It uses the sensitivity-decoupling structure
(Bagherieh & Horowitz Fig. 3, Eq. 42) with ``Ĝ_m = z^-1`` (their Eq. 60).

Multirate hold (:func:`multirate_plant`)
----------------------------------------
The controller runs at ``Ts``; each output is passed, at ``Ts/2``, through an interpolation
filter ``F_m`` and held for ``Ts/2`` (the benchmark's ``Sys_Fm_vcm``, ``Sys_Fm_pzt`` structure).
Holding one value for two half-periods is the ordinary ZOH at ``Ts``; what the faster rate buys
is that ``F_m`` can notch actuator modes between the Nyquist frequency ``1/(2 Ts)`` = 25.2 kHz and
``1/Ts`` = 50.4 kHz, which a single-rate controller only sees folded (the PZT's 40.2 and 42.05 kHz
modes appear at 10.2 and 8.35 kHz). Seen from the controller, ``F_m`` + hold + actuator + sampler
is one linear system at ``Ts``: the lifted ``(A^2, (A + I) B, C)`` of the fast chain.

Design (continuous prototypes, each section discretised by Tustin, prewarped at its own frequency
for notches, peaks and low-passes):

* ``F_m`` (at ``Ts/2``): PZT notches at 40.2, 42.05 and 45.5 kHz; VCM notches at 21, 26.3 and
  29 kHz (the largest residues above 20 kHz). Unit DC gain.
* VCM ``K_v`` (:func:`vcm_compensator`): PI (zero at ``f_v/8``), lead (zero ``f_v/4``, pole
  ``4 f_v``), notch at 5.3 kHz (the first VCM resonance), 2nd-order low-pass at 12 kHz; gain for
  ``|P_v K_v| = 1`` at ``f_v`` on the nominal plant.
* PZT ``K_m``: leaky integrator ``1/(s + 2π f_i)``, 2nd-order low-pass at 14 kHz, times
  ``1 + Σ_i k_i H_i`` with one **phase-compensated peak filter** per fan mode,
  ``H_i(s) = 2ζ_i ω_i (s cos φ_i - ω_i sin φ_i) / (s² + 2ζ_i ω_i s + ω_i²)``: ``H_i(jω_i) = e^{jφ_i}``,
  and ``φ_i`` is minus the phase of the loop's PZT path at ``ω_i``, so each peak adds loop gain
  ``k_i`` in phase with the loop and pushes ``|S|`` down at the fan mode rather than towards -1.
  Gain for ``|P_m K_m| = 1`` at ``f_m`` before the peaks are added.

The parameters (:data:`BASELINE_DESIGN`) were chosen by a search over the nine benchmark plant
cases for the smallest nominal PES 3σ under the IEEJ disturbances (with sensor noise) with
GM ≥ 4.5 dB, PM ≥ 32° and peak |S| ≤ 9 dB on every case: one peak per IEEJ fan mode (12 of the
13; 9.2 kHz is the weakest) plus one broad peak at 6.2 kHz; :func:`loop_margins` and the book's chapter report the values.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import control
import numpy as np

from ..frequency import _frf_args, _refuse_complex_grid, db, evaluate
from ..validation import check_complex_array, check_grid
from .models import DualStagePlant, ieej_dual_stage
from .servo import ServoLoop, ServoResult, frequency_response

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import ArrayLike

    from ..frequency import FRFObject
    from .disturbances import Disturbance

__all__ = [
    "BASELINE_DESIGN",
    "multirate_plant",
    "vcm_compensator",
    "Margins",
    "loop_margins",
    "BaselineController",
    "baseline_controller",
    "ieej_disturbances",
    "simulate_baseline",
]


@dataclass(frozen=True)
class Margins:
    """Stability margins of an open loop ``L`` read from a dense frequency grid.

    Made by :func:`loop_margins`: every figure is a verdict on the sampled lines (crossovers
    located between lines by linear interpolation), in python-control's conventions.

    Attributes
    ----------
    crossover_hz : float
        The highest gain crossover ``|L| = 1``, Hz (the last of ``crossings_hz``).
    phase_margin_deg : float
        Phase margin in degrees at the gain crossover of smallest ``|PM|``, with its sign
        (negative when ``L`` passes above -1), as :func:`hddlib.lti.frf_margins` reports it.
    gain_margin_db : float
        The usual upper gain margin, dB: the smallest ``-20 log10 |L|`` over the phase crossovers
        (``∠L = -180°``: a sign change of ``Im L`` with ``Re L < 0``) with ``|L| < 1``; ``inf``
        without such a crossover. A PI loop on a double integrator is conditionally stable and
        also has a lower one, not reported.
    peak_sensitivity_db : float
        ``max |1/(1+L)|`` over the sampled lines, dB (its inverse is the modulus margin).
    crossings_hz : tuple of float
        Every gain crossover ``|L| = 1`` on the grid, Hz, increasing (``()`` by default).
    """

    crossover_hz: float
    phase_margin_deg: float
    gain_margin_db: float
    peak_sensitivity_db: float
    crossings_hz: tuple = ()

    def as_text(self) -> str:
        return (f"crossover {self.crossover_hz:.3g} Hz, PM {self.phase_margin_deg:.3g} deg, "
                f"GM {self.gain_margin_db:.3g} dB, peak |S| {self.peak_sensitivity_db:.3g} dB")


def loop_margins(freq_hz: ArrayLike | FRFObject, L: ArrayLike | None = None) -> Margins:
    """:class:`Margins` of the open-loop response ``L`` sampled on ``freq_hz`` (Hz, dense, strictly
    increasing): verdicts **on the sampled lines**.

    The grid comes first, then the values, as in
    :func:`hddlib.datadriven.strategies.margins_from_frf`; ``freq_hz`` may instead be the loop's
    FRF data, with ``L`` left out: an :class:`~hddlib.frequency.FRFData` of one unit or a SISO
    ``control.FrequencyResponseData`` (:func:`hddlib.frequency.as_frf_data`). A complex
    ``freq_hz`` (the values first, the order of earlier versions) is refused with a
    ``TypeError``.

    A wrapper of :func:`hddlib.lti.frf_margins` in this chapter's conventions (python-control's
    signs): the gain crossovers and their phase margins are ``frf_margins``'s (``log|L|`` and the
    unwrapped phase interpolated linearly between lines), ``crossover_hz`` the highest of them,
    ``phase_margin_deg`` the one of smallest magnitude. The gain margin is the *upper* one, the
    smallest ``-20 log10 |L|`` over the crossings of the negative real axis with ``|L| < 1``,
    located here by a sign change of ``Im L`` (``Re L < 0``) and linear interpolation of
    ``log|L|`` in the fraction where ``Im L`` vanishes -- the arithmetic of the book's printed
    tables; ``frf_margins`` interpolates the phase instead, which on the IEEJ cases is closer to
    the exact margin of the model (:func:`hddlib.lti.margins`; 7.4090 dB exact, 7.4099 by the
    phase, 7.4139 by ``Im L`` on 8000 lines for case 1) and would move printed digits. With a
    model of the loop, use :func:`hddlib.lti.margins`. Use a grid dense enough to resolve the
    resonances (the book uses 8000 log-spaced points up to Nyquist). Raises ``ValueError`` for
    mismatched shapes, a bad grid, non-finite data or exact zeros, or a loop without a gain
    crossover; ``TypeError`` for a complex grid or a real (magnitude-only) ``L``.
    """
    from ..lti import frf_margins

    freq_hz, L, _ = _frf_args(freq_hz, L, None, name="freq_hz", response_name="L", single=True)
    _refuse_complex_grid(freq_hz, "loop_margins(freq_hz, L) (as margins_from_frf(freq_hz, L))")
    f = check_grid(freq_hz, name="freq_hz")
    L = check_complex_array(L, "L", require_complex=True, finite=False)
    if L.shape != f.shape or f.ndim != 1 or f.size < 3:
        raise ValueError(f"L and freq_hz must be 1-D of the same length >= 3, got {L.shape} and {f.shape}")
    if not (np.all(np.isfinite(L)) and np.all(np.isfinite(f))):
        raise ValueError("L and freq_hz must be finite")
    m = frf_margins(f, L)
    if not m.gain_crossovers_hz:
        raise ValueError("L has no gain crossover on freq_hz")
    lm = np.log(np.abs(L))
    im = np.imag(L)
    jdx = np.flatnonzero((np.sign(im[:-1]) != np.sign(im[1:])) & (np.real(L[:-1]) < 0))
    t = im[jdx] / (im[jdx] - im[jdx + 1])
    mag = np.exp(lm[jdx] + t * (lm[jdx + 1] - lm[jdx]))
    gms = -20 * np.log10(mag[mag < 1])
    return Margins(
        crossover_hz=float(max(m.gain_crossovers_hz)),
        phase_margin_deg=float(m.pm_deg),
        gain_margin_db=float(np.min(gms)) if gms.size else float("inf"),
        peak_sensitivity_db=float(np.max(db(1.0 / (1.0 + L)))),
        crossings_hz=m.gain_crossovers_hz,
    )


def _tustin(sys: control.TransferFunction, Ts: float, f_warp: float | None = None) -> control.StateSpace:
    kw = {} if f_warp is None else {"prewarp_frequency": 2 * np.pi * f_warp}
    return control.ss(control.sample_system(sys, Ts, method="tustin", **kw))


def _series(*blocks: control.StateSpace) -> control.StateSpace:
    out = blocks[0]
    for b in blocks[1:]:
        out = control.series(out, b)
    return out


def _notch(f0: float, zeta_zero: float, zeta_pole: float, Ts: float) -> control.StateSpace:
    s = control.tf("s")
    w = 2 * np.pi * f0
    return _tustin((s**2 + 2 * zeta_zero * w * s + w**2) / (s**2 + 2 * zeta_pole * w * s + w**2), Ts, f0)


def _lowpass2(f0: float, zeta: float, Ts: float) -> control.StateSpace:
    s = control.tf("s")
    w = 2 * np.pi * f0
    return _tustin(w**2 / (s**2 + 2 * zeta * w * s + w**2), Ts, f0)


#: Design parameters of :func:`baseline_controller` (module docstring). ``peaks``: (fan-mode
#: frequency Hz, gain k, damping ζ) of the phase-compensated peak filters.
BASELINE_DESIGN: dict = {
    "vcm_crossover_hz": 799.0,
    "pzt_crossover_hz": 2582.0,
    "pzt_integrator_hz": 109.0,
    "peaks": ((2200.0, 1.46, 0.0073), (2937.0, 0.12, 0.0142), (3300.0, 0.85, 0.0639), (3545.0, 0.29, 0.0067),
              (4220.0, 0.76, 0.0076), (4380.0, 0.35, 0.0111), (5072.0, 0.07, 0.0064), (5370.0, 2.2, 0.0117),
              (5850.0, 2.31, 0.0088), (6200.0, 0.5, 0.1417), (6660.0, 5.36, 0.0112), (7670.0, 0.33, 0.0102)),
    "fm_vcm_notches_hz": (21000.0, 26300.0, 29000.0),
    "fm_pzt_notches_hz": (40200.0, 42050.0, 45500.0),
}


def _fast_notches(freqs: tuple, Ts_fast: float, pzt: bool) -> control.StateSpace:
    zz = 0.0 if pzt else 0.02
    blocks = [_notch(f0, zz if f0 < 45000 else 0.05, 0.3, Ts_fast) for f0 in freqs]
    return _series(*blocks)


def multirate_plant(model: control.StateSpace, Ts: float, fast_filter: control.StateSpace | None = None,
                    factor: int = 2) -> control.StateSpace:
    """The actuator as the controller sees it through a ``factor``-times multirate hold (at ``Ts``).

    The controller output ``u[k]`` (rate ``Ts``) is repeated ``factor`` times at ``Ts/factor``,
    filtered by ``fast_filter`` (discrete, ``dt = Ts/factor``; ``None`` = no filter) and held by a
    ZOH at ``Ts/factor``; the continuous ``model`` (a ``StateSpace``) is sampled at ``Ts``. The
    result is the lifted system ``(A^m, (I + A + ... + A^(m-1)) B, C, D)`` of the fast chain
    ``A, B, C, D`` (IEEJ benchmark ``dts_resampling``). Without a filter it equals the plain ZOH
    at ``Ts``. Raises ``TypeError``/``ValueError`` for a discrete ``model``, a bad ``factor`` or a
    filter at another rate.
    """
    from .models import c2d_zoh

    if isinstance(factor, bool) or not isinstance(factor, (int, np.integer)) or factor < 1:
        raise ValueError(f"factor must be a positive integer, got {factor!r}")
    Tf = float(Ts) / int(factor)
    P = c2d_zoh(model, Tf)
    if fast_filter is not None:
        if not (isinstance(fast_filter, control.StateSpace) and control.isdtime(fast_filter, strict=True)):
            raise TypeError("fast_filter must be a discrete control.StateSpace at Ts/factor")
        if abs(fast_filter.dt - Tf) > 1e-9 * Tf:
            raise ValueError(f"fast_filter has dt={fast_filter.dt!r}, expected Ts/factor = {Tf!r}")
        P = control.series(fast_filter, P)
    A, B, C, D = (np.asarray(m, dtype=float) for m in (P.A, P.B, P.C, P.D))
    Am = np.eye(A.shape[0])
    Bm = np.zeros_like(B)
    for _ in range(int(factor)):
        Bm = Bm + Am @ B
        Am = A @ Am
    return control.ss(Am, Bm, C, D, float(Ts))


def vcm_compensator(plant: DualStagePlant, crossover_hz: float,
                    vcm_model: control.LTI | None = None) -> control.StateSpace:
    """The baseline VCM compensator ``K_v`` (PI + lead + 5.3 kHz notch + 12 kHz low-pass) with
    ``|P_v K_v| = 1`` at ``crossover_hz`` on ``vcm_model`` (default the plant's ZOH VCM)."""
    fv = float(crossover_hz)
    if not 50 < fv < 6000:
        raise ValueError(f"crossover_hz must lie in (50, 6000) Hz, got {crossover_hz!r}")
    Ts = plant.Ts
    s = control.tf("s")
    Kv = _series(
        _tustin((s + 2 * np.pi * fv / 8) / s, Ts),
        _tustin((1 + s / (2 * np.pi * fv / 4)) / (1 + s / (2 * np.pi * fv * 4)), Ts),
        _notch(5300.0, 0.05, 0.3, Ts),
        _lowpass2(12000.0, 0.5, Ts),
    )
    P = plant.vcm_d if vcm_model is None else vcm_model
    return Kv * (1.0 / abs(evaluate(P, [fv])[0] * evaluate(Kv, [fv])[0]))


def _peak_filter(f0: float, zeta: float, phi: float, Ts: float) -> control.StateSpace:
    s = control.tf("s")
    w = 2 * np.pi * f0
    return _tustin(2 * zeta * w * (s * np.cos(phi) - w * np.sin(phi)) / (s**2 + 2 * zeta * w * s + w**2), Ts, f0)


_EFFECTIVE: dict = {}


@dataclass(frozen=True)
class BaselineController:
    """The baseline sensitivity-decoupling controller (discrete state space at ``Ts``).

    Made by :func:`baseline_controller` (module docstring): ``u_m = K_m e``,
    ``u_v = K_v (e + Ĝ_m u_m)``.

    Attributes
    ----------
    Kv : control.StateSpace
        VCM compensator at ``Ts``: PES in nm -> VCM input (benchmark drive units); PI, lead,
        5.3 kHz notch and 12 kHz low-pass (:func:`vcm_compensator`).
    Km : control.StateSpace
        PZT compensator at ``Ts``: PES in nm -> PZT input (nm of static stroke); leaky integrator,
        14 kHz low-pass and the phase-compensated fan-mode peak filters.
    pzt_model : control.TransferFunction
        ``Ĝ_m`` of the sensitivity-decoupling structure, discrete at ``Ts``: ``z^-1`` (Bagherieh &
        Horowitz Eq. 60).
    Ts : float
        Sampling time, s (``1/50400`` for the IEEJ plant).
    design : dict
        What the design was: for :func:`baseline_controller` the crossovers
        ``vcm_crossover_hz``, ``pzt_crossover_hz`` (Hz), ``peaks`` (frequency Hz, gain, damping
        triples) and their ``peak_phases_rad``, ``multirate``, ``designed_on`` (the plant's name),
        ``structure``, ``vcm_sections``, ``pzt_sections``; empty by default.
    fm_vcm, fm_pzt : control.StateSpace or None
        The multirate interpolation filters of the VCM and PZT commands, discrete at
        ``Ts/multirate`` (the notches of the module docstring, unit DC gain); ``None`` for a single-rate
        controller, which sees the plain ZOH models (:meth:`effective_plant`).
    multirate : int
        Factor of the multirate hold: 2, or 1 for a single-rate controller (not used when both
        filters are ``None``).
    """

    Kv: control.StateSpace
    Km: control.StateSpace
    pzt_model: control.TransferFunction
    Ts: float
    design: dict = field(default_factory=dict)
    fm_vcm: control.StateSpace | None = None
    fm_pzt: control.StateSpace | None = None
    multirate: int = 2

    def effective_plant(self, plant: DualStagePlant) -> tuple[control.StateSpace, control.StateSpace]:
        """``(vcm, pzt)`` as the controller sees them at ``Ts``, through the multirate hold and
        its filters (:func:`multirate_plant`); the plain ZOH models for a single-rate controller."""
        if not isinstance(plant, DualStagePlant):
            raise TypeError("plant must be a DualStagePlant")
        if self.fm_vcm is None and self.fm_pzt is None:
            return plant.vcm_d, plant.pzt_d
        key = (id(self), id(plant))
        hit = _EFFECTIVE.get(key)
        if hit is not None and hit[0] is plant and hit[1] is self:
            return hit[2]
        out = (multirate_plant(plant.vcm, self.Ts, self.fm_vcm, self.multirate),
               multirate_plant(plant.pzt, self.Ts, self.fm_pzt, self.multirate))
        if len(_EFFECTIVE) > 64:
            _EFFECTIVE.clear()
        _EFFECTIVE[key] = (plant, self, out)
        return out

    def loop(self, plant: DualStagePlant, structure: str = "decoupled",
             addon: control.LTI | None = None) -> ServoLoop:
        """The dual-stage loop on ``plant`` (``"decoupled"``), or the single-stage VCM loop
        (``structure="siso"``, the PZT switched off as in a milli-actuator failure). The
        ``vcm_input`` disturbance of the returned loop enters before the multirate filter (at
        the controller output); the filter's gain is 1 to within 0.1 dB below 5 kHz, where the
        rotational vibration lives."""
        vcm, pzt = self.effective_plant(plant)
        if structure == "siso":
            return ServoLoop(vcm, self.Kv, Ts=self.Ts, addon=addon)
        if structure != "decoupled":
            raise ValueError(f"structure must be 'decoupled' or 'siso', got {structure!r}")
        return ServoLoop(vcm, self.Kv, pzt, self.Km, structure="decoupled",
                         pzt_model=self.pzt_model, addon=addon, Ts=self.Ts)

    def responses(self, plant: DualStagePlant, freq_hz: ArrayLike) -> dict:
        """Frequency responses on ``freq_hz``: ``Pv``, ``Pm`` (effective), ``Kv``, ``Km``, ``S``
        (dual stage), ``L = 1/S - 1``, ``Sv``, ``Sm``, ``T = 1 - S``."""
        f = np.asarray(freq_hz, dtype=float)
        vcm, pzt = self.effective_plant(plant)
        Pv, Pm = frequency_response(vcm, f), frequency_response(pzt, f)
        Kv, Km = frequency_response(self.Kv, f), frequency_response(self.Km, f)
        Gm = np.exp(-2j * np.pi * f * self.Ts)  # z^-1
        # decoupled structure: u_m = K_m e, u_v = K_v (e + Gm u_m)  =>  S = 1/(1 + Pv Kv (1 + Gm Km) + Pm Km)
        L = Pv * Kv * (1.0 + Gm * Km) + Pm * Km
        S = 1.0 / (1.0 + L)
        return {"f": f, "Pv": Pv, "Pm": Pm, "Kv": Kv, "Km": Km, "L": L, "S": S, "T": 1.0 - S,
                "Sv": 1 / (1 + Pv * Kv), "Sm": 1 / (1 + Pm * Km)}

    def margins(self, plant: DualStagePlant, freq_hz: ArrayLike | None = None) -> dict[str, Margins]:
        """Margins of the VCM loop ``P_v K_v``, the PZT loop ``P_m K_m`` and the dual-stage open
        loop ``L = 1/S - 1`` (S the dual-stage sensitivity, Bagherieh & Horowitz Table III's "open
        loop from r to y"), on a dense log grid (default 8000 points, 1 Hz to 0.9995 Nyquist)."""
        f = np.geomspace(1.0, 0.9995 * 0.5 / self.Ts, 8000) if freq_hz is None else np.asarray(freq_hz)
        r = self.responses(plant, f)
        return {
            "vcm": loop_margins(f, r["Pv"] * r["Kv"]),
            "pzt": loop_margins(f, r["Pm"] * r["Km"]),
            "dual": loop_margins(f, r["L"]),
        }


def baseline_controller(plant: DualStagePlant | None = None, vcm_crossover_hz: float | None = None,
                        pzt_crossover_hz: float | None = None,
                        peaks: Sequence[tuple[float, float, float]] | None = None,
                        multirate: bool = True) -> BaselineController:
    """Design the baseline controller (module docstring) on ``plant`` (default: IEEJ nominal, case 2).

    Defaults from :data:`BASELINE_DESIGN`; ``peaks=()`` removes the fan-mode peak filters and
    ``multirate=False`` gives a single-rate controller on the plain ZOH models (the PZT notches
    then sit at the folded images, 8.22 and 10.18 kHz). Raises ``ValueError`` for crossovers
    outside (50 Hz, 6 kHz), a VCM crossover not below the PZT crossover or bad peak triples, and
    :class:`~hddlib.hardware.servo.UnstableLoopError` if the dual-stage loop is unstable on ``plant``.
    """
    p = ieej_dual_stage() if plant is None else plant
    if not isinstance(p, DualStagePlant):
        raise TypeError("plant must be a DualStagePlant (e.g. ieej_dual_stage())")
    D = BASELINE_DESIGN
    fv = float(D["vcm_crossover_hz"] if vcm_crossover_hz is None else vcm_crossover_hz)
    fm = float(D["pzt_crossover_hz"] if pzt_crossover_hz is None else pzt_crossover_hz)
    if not (50 < fv < 6000 and 50 < fm < 6000):
        raise ValueError("vcm_crossover_hz and pzt_crossover_hz must lie in (50, 6000) Hz")
    if fv >= fm:
        raise ValueError("vcm_crossover_hz must be below pzt_crossover_hz (the PZT takes the high band)")
    pk = tuple(D["peaks"] if peaks is None else peaks)
    for t in pk:
        if len(t) != 3 or not all(np.isfinite(v) and v > 0 for v in t) or t[0] >= 0.5 / p.Ts:
            raise ValueError(f"peaks must be (frequency Hz < Nyquist, gain > 0, damping > 0) triples, got {t!r}")
    Ts = p.Ts
    s = control.tf("s")
    if multirate:
        fmv = _fast_notches(D["fm_vcm_notches_hz"], Ts / 2, pzt=False)
        fmp = _fast_notches(D["fm_pzt_notches_hz"], Ts / 2, pzt=True)
        vcm_e, pzt_e = multirate_plant(p.vcm, Ts, fmv), multirate_plant(p.pzt, Ts, fmp)
    else:
        fmv = fmp = None
        vcm_e, pzt_e = p.vcm_d, p.pzt_d
    Kv = vcm_compensator(p, fv, vcm_e)
    sections = [_tustin(1 / (s + 2 * np.pi * float(D["pzt_integrator_hz"])), Ts)]
    if not multirate:
        sections += [_notch(10184.0, 0.02, 0.3, Ts), _notch(8220.0, 0.03, 0.2, Ts)]
    sections.append(_lowpass2(14000.0, 0.5, Ts))
    Km = _series(*sections)
    Km = Km * (1.0 / abs(evaluate(pzt_e, [fm])[0] * evaluate(Km, [fm])[0]))
    phis = []
    if pk:
        f0 = np.array([t[0] for t in pk])
        order = np.argsort(f0)
        fs = f0[order]
        path = (evaluate(pzt_e, fs) + evaluate(vcm_e, fs) * evaluate(Kv, fs) * np.exp(-2j * np.pi * fs * Ts)) \
            * evaluate(Km, fs)
        ph = np.empty_like(f0)
        ph[order] = -np.angle(path)
        phis = list(ph)
        one = control.ss([], [], [], [[1.0]], dt=Ts)
        bank = one
        for (fk, kk, zk), ph in zip(pk, phis):
            bank = control.parallel(bank, float(kk) * _peak_filter(fk, zk, ph, Ts))
        Km = control.series(Km, bank)
    gm = control.tf([1.0], [1.0, 0.0], Ts)
    design = {
        "vcm_crossover_hz": fv,
        "pzt_crossover_hz": fm,
        "designed_on": p.name,
        "structure": "sensitivity decoupling, Gm_hat = z^-1",
        "multirate": 2 if multirate else 1,
        "peaks": pk,
        "peak_phases_rad": tuple(float(x) for x in phis),
        "vcm_sections": "PI(f_v/8) lead(f_v/4, 4 f_v) notch 5.3 kHz LP 12 kHz",
        "pzt_sections": "leaky integrator, LP 14 kHz, phase-compensated fan-mode peaks",
    }
    ctrl = BaselineController(Kv, Km, gm, Ts, design, fmv, fmp, 2 if multirate else 1)
    ctrl.loop(p)  # raises UnstableLoopError if the design does not stabilise the plant
    return ctrl


def ieej_disturbances(sensor_noise: bool = True,
                      rro_seed: int = 0) -> dict[str, Disturbance | list[Disturbance] | None]:
    """The IEEJ benchmark's disturbances, keyed by where they enter :meth:`ServoLoop.simulate`.

    ``runout``: fan-induced vibration + RRO (at the head), ``vcm_input``: rotational vibration,
    ``noise``: the NSS-rule sensor noise (0.79 nm, 1σ; the IEEJ benchmark itself has none, so
    ``sensor_noise=False`` reproduces its setting). From :mod:`hddlib.hardware.disturbances`.
    """
    from . import disturbances as dist

    out: dict[str, Disturbance | list[Disturbance] | None] = {
        "runout": [dist.ieej_fan_vibration(), dist.ieej_rro(seed=rro_seed)],
        "vcm_input": dist.ieej_rotational_vibration(),
    }
    out["noise"] = dist.ieej_sensor_noise() if sensor_noise else None
    return out


def simulate_baseline(plant: DualStagePlant | None = None, n: int = 2**17, seed: int = 0,
                      sensor_noise: bool = True, controller: BaselineController | None = None,
                      structure: str = "decoupled") -> ServoResult:
    """PES simulation of the baseline loop under :func:`ieej_disturbances` (``n`` samples at Ts).

    Default ``n = 2**17`` samples = 2.6 s = 312 revolutions at 7200 rpm. The first 5 % of the
    record is simulated but dropped (start-up transient)."""
    p = ieej_dual_stage() if plant is None else plant
    c = baseline_controller(p) if controller is None else controller
    loop = c.loop(p, structure=structure)
    m = int(n) + int(n) // 20
    res = loop.simulate(m, seed=seed, **ieej_disturbances(sensor_noise))
    cut = m - int(n)
    kw = {}
    for name in ("pes", "pes_measured", "u_vcm", "u_pzt", "y_vcm", "y_pzt", "y", "controller_input"):
        v = getattr(res, name)
        kw[name] = None if v is None else v[cut:]
    meta = dict(res.meta, n=int(n), dropped_transient=cut)
    return ServoResult(Ts=res.Ts, meta=meta, **kw)



