"""A baseline track-following controller for the IEEJ dual-stage model, and loop margins.

Not a paper's controller: a reasonable classical design of our own, in the spirit of the IEEJ
benchmark's example controllers (Atsumi 2022: PZT loop crossing over near 2.5-3 kHz, the
VCM handing over to the PZT well below that), so that the book has a PES to show and the later
chapters have a reference to beat. It uses the sensitivity-decoupling structure (Bagherieh &
Horowitz Fig. 3, Eq. 42) with ``Ĝ_m = z^-1`` (their Eq. 60); the PZT's DC gain is 1, so the
one-sample delay is a fair low-frequency model of the discrete PZT.

Design (continuous prototypes, each section discretised separately by Tustin, prewarped at its
own frequency for notches and low-passes, so every section stays a well-conditioned 1st/2nd-order
state-space block):

* VCM ``K_v``: PI (zero at ``f_v/8``), lead (zero ``f_v/4``, pole ``4 f_v``), notch at 5.3 kHz (the
  first VCM resonance, "butterfly" mode of ``plant.py``), 2nd-order low-pass at 12 kHz; gain for
  ``|P_v K_v| = 1`` at ``f_v`` (default 700 Hz) on the nominal plant;
* PZT ``K_m``: leaky integrator ``1/(s + 2π 100)``, notches at the two aliased PZT resonances seen
  by the 50.4 kHz ZOH model (8.22 kHz and 10.18 kHz, images of the 42.05 and 40.2 kHz modes; the
  benchmark avoids them with its ×2 multirate hold, not modelled here), 2nd-order low-pass at
  14 kHz; gain for ``|P_m K_m| = 1`` at ``f_m`` (default 2.5 kHz).

With the defaults on the nominal plant (case 2): VCM loop 700 Hz / PM ≈ 46° / GM ≈ 12 dB; PZT loop
2.5 kHz / PM ≈ 55° / GM ≈ 8 dB; dual-stage open loop crossover ≈ 2.4 kHz, PM ≈ 43°,
GM ≈ 7 dB, peak |S| ≈ 7.6 dB (computed by :func:`loop_margins`, shown in the book).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np

from ..frequency import db, evaluate
from .models import DualStagePlant, ieej_dual_stage
from .servo import ServoLoop, ServoResult, frequency_response

__all__ = [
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

    ``crossover_hz``: highest gain crossover ``|L| = 1``; ``phase_margin_deg``: smallest phase
    margin over all gain crossovers; ``gain_margin_db``: smallest ``-20 log10 |L|`` over the
    phase crossovers (``∠L = -180°``) with ``|L| < 1`` (the usual upper gain margin; a PI loop on
    a double integrator is conditionally stable and also has a lower one, not reported);
    ``peak_sensitivity_db``: ``max |1/(1+L)|`` in dB (its inverse is the modulus margin).
    """

    crossover_hz: float
    phase_margin_deg: float
    gain_margin_db: float
    peak_sensitivity_db: float
    crossings_hz: tuple = ()

    def as_text(self) -> str:
        return (f"crossover {self.crossover_hz:.3g} Hz, PM {self.phase_margin_deg:.3g} deg, "
                f"GM {self.gain_margin_db:.3g} dB, peak |S| {self.peak_sensitivity_db:.3g} dB")


def loop_margins(L: Any, freq_hz: Any) -> Margins:
    """:class:`Margins` of the open-loop response ``L`` sampled on ``freq_hz`` (dense, increasing).

    Crossings are located between grid points by linear interpolation of ``log|L|`` and of the
    unwrapped phase; use a grid dense enough to resolve the resonances (the book uses 8000
    log-spaced points up to Nyquist). Raises ``ValueError`` for mismatched shapes, non-finite
    data, or a loop without a gain crossover.
    """
    f = np.asarray(freq_hz, dtype=float)
    L = np.asarray(L, dtype=complex)
    if L.shape != f.shape or f.ndim != 1 or f.size < 3:
        raise ValueError(f"L and freq_hz must be 1-D of the same length >= 3, got {L.shape} and {f.shape}")
    if not (np.all(np.isfinite(L)) and np.all(np.isfinite(f))):
        raise ValueError("L and freq_hz must be finite")
    lm = np.log(np.abs(L))
    idx = np.flatnonzero(np.sign(lm[:-1]) != np.sign(lm[1:]))
    if idx.size == 0:
        raise ValueError("L has no gain crossover on freq_hz")
    ph = np.unwrap(np.angle(L))
    pms, fcs = [], []
    for i in idx:
        t = lm[i] / (lm[i] - lm[i + 1])
        p = ph[i] + t * (ph[i + 1] - ph[i])
        fcs.append(f[i] + t * (f[i + 1] - f[i]))
        pms.append((np.degrees(p) + 180.0 + 180.0) % 360.0 - 180.0)
    # phase crossovers: L crosses the negative real axis
    im = np.imag(L)
    jdx = np.flatnonzero((np.sign(im[:-1]) != np.sign(im[1:])) & (np.real(L[:-1]) < 0))
    gms = []
    for j in jdx:
        t = im[j] / (im[j] - im[j + 1])
        mag = np.exp(lm[j] + t * (lm[j + 1] - lm[j]))
        if mag < 1:
            gms.append(-20 * np.log10(mag))
    S = 1.0 / (1.0 + L)
    return Margins(
        crossover_hz=float(max(fcs)),
        phase_margin_deg=float(min(pms, key=abs) if pms else np.nan),
        gain_margin_db=float(min(gms)) if gms else float("inf"),
        peak_sensitivity_db=float(np.max(db(S))),
        crossings_hz=tuple(float(x) for x in fcs),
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


@dataclass(frozen=True)
class BaselineController:
    """The baseline sensitivity-decoupling controller (discrete state space at ``Ts``).

    ``Kv`` (PES in nm -> VCM input units), ``Km`` (PES in nm -> PZT input, nm of stroke),
    ``pzt_model`` = ``Ĝ_m = z^-1``; ``design`` records the design parameters.
    """

    Kv: control.StateSpace
    Km: control.StateSpace
    pzt_model: control.TransferFunction
    Ts: float
    design: dict = field(default_factory=dict)

    def loop(self, plant: DualStagePlant, structure: str = "decoupled", addon: Any = None) -> ServoLoop:
        """The dual-stage loop on ``plant`` (``"decoupled"``), or the single-stage VCM loop
        (``structure="siso"``, the PZT switched off as in a milli-actuator failure)."""
        if structure == "siso":
            return ServoLoop(plant.vcm_d, self.Kv, Ts=self.Ts, addon=addon)
        if structure != "decoupled":
            raise ValueError("structure must be 'decoupled' or 'siso'")
        return ServoLoop(plant.vcm_d, self.Kv, plant.pzt_d, self.Km, structure="decoupled",
                         pzt_model=self.pzt_model, addon=addon, Ts=self.Ts)

    def margins(self, plant: DualStagePlant, freq_hz: Any = None) -> dict[str, Margins]:
        """Margins of the VCM loop ``P_v K_v``, the PZT loop ``P_m K_m`` and the dual-stage open
        loop ``L = 1/S - 1`` (S the dual-stage sensitivity, Bagherieh & Horowitz Table III's "open
        loop from r to y"), on a dense log grid (default 8000 points, 10 Hz to 0.999 Nyquist)."""
        f = np.geomspace(10.0, 0.999 * 0.5 / self.Ts, 8000) if freq_hz is None else np.asarray(freq_hz)
        Pv, Pm = frequency_response(plant.vcm_d, f), frequency_response(plant.pzt_d, f)
        Kv, Km = frequency_response(self.Kv, f), frequency_response(self.Km, f)
        Gm = np.exp(-2j * np.pi * f * self.Ts)  # z^-1
        # decoupled structure: u_m = K_m e, u_v = K_v (e + Gm u_m)  =>  S = 1/(1 + Pv Kv (1 + Gm Km) + Pm Km)
        S = 1.0 / (1.0 + Pv * Kv * (1.0 + Gm * Km) + Pm * Km)
        return {
            "vcm": loop_margins(Pv * Kv, f),
            "pzt": loop_margins(Pm * Km, f),
            "dual": loop_margins(1.0 / S - 1.0, f),
        }


def baseline_controller(plant: DualStagePlant | None = None, vcm_crossover_hz: float = 700.0,
                        pzt_crossover_hz: float = 2500.0) -> BaselineController:
    """Design the baseline controller (module docstring) on ``plant`` (default: IEEJ nominal, case 2).

    Raises ``ValueError`` for crossovers outside (50 Hz, 6 kHz) or a VCM crossover not below the
    PZT crossover, and :class:`~hddlib.hardware.servo.UnstableLoopError` if the resulting
    dual-stage loop is unstable on ``plant``.
    """
    p = ieej_dual_stage() if plant is None else plant
    if not isinstance(p, DualStagePlant):
        raise TypeError("plant must be a DualStagePlant (e.g. ieej_dual_stage())")
    fv, fm = float(vcm_crossover_hz), float(pzt_crossover_hz)
    if not (50 < fv < 6000 and 50 < fm < 6000):
        raise ValueError("vcm_crossover_hz and pzt_crossover_hz must lie in (50, 6000) Hz")
    if fv >= fm:
        raise ValueError("vcm_crossover_hz must be below pzt_crossover_hz (the PZT takes the high band)")
    Ts = p.Ts
    s = control.tf("s")
    Kv = _series(
        _tustin((s + 2 * np.pi * fv / 8) / s, Ts),
        _tustin((1 + s / (2 * np.pi * fv / 4)) / (1 + s / (2 * np.pi * fv * 4)), Ts),
        _notch(5300.0, 0.05, 0.3, Ts),
        _lowpass2(12000.0, 0.5, Ts),
    )
    Kv = Kv * (1.0 / abs(evaluate(p.vcm_d, [fv])[0] * evaluate(Kv, [fv])[0]))
    Km = _series(
        _tustin(1 / (s + 2 * np.pi * 100.0), Ts),
        _notch(10184.0, 0.02, 0.3, Ts),
        _notch(8220.0, 0.03, 0.2, Ts),
        _lowpass2(14000.0, 0.5, Ts),
    )
    Km = Km * (1.0 / abs(evaluate(p.pzt_d, [fm])[0] * evaluate(Km, [fm])[0]))
    gm = control.tf([1.0], [1.0, 0.0], Ts)
    design = {
        "vcm_crossover_hz": fv,
        "pzt_crossover_hz": fm,
        "designed_on": p.name,
        "structure": "sensitivity decoupling, Gm_hat = z^-1",
        "vcm_sections": "PI(f_v/8) lead(f_v/4, 4 f_v) notch 5.3 kHz LP 12 kHz",
        "pzt_sections": "leaky integrator 100 Hz, notches 10.18 and 8.22 kHz, LP 14 kHz",
    }
    ctrl = BaselineController(Kv, Km, gm, Ts, design)
    ctrl.loop(p)  # raises UnstableLoopError if the design does not stabilise the plant
    return ctrl


def ieej_disturbances(sensor_noise: bool = True, rro_seed: int = 0) -> dict[str, Any]:
    """The IEEJ benchmark's disturbances, keyed by where they enter :meth:`ServoLoop.simulate`.

    ``runout``: fan-induced vibration + RRO (at the head), ``vcm_input``: rotational vibration,
    ``noise``: the NSS-rule sensor noise (0.79 nm, 1σ; the IEEJ benchmark itself has none, so
    ``sensor_noise=False`` reproduces its setting). From :mod:`hddlib.hardware.disturbances`.
    """
    from . import disturbances as dist

    out: dict[str, Any] = {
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



