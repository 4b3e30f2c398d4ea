"""Product variability: seeded populations of actuators drawn around the published models.

A unit of a population is the nominal modal model (:mod:`hddlib.hardware.models`) with each mode's
natural frequency, damping ratio and residue, and the actuator's overall gain, perturbed by random
factors. These are the **true** models of the simulated drive: the design chapters see only FRFs
measured on them by the rig, and use the true models to verify their designs afterwards.

Two generators:

* :func:`dual_stage_sets` — ``n`` independent VCM + PZT pairs (default 5, the size of the data set
  of Bagherieh & Horowitz, Fig. 4), as :class:`~hddlib.hardware.models.DualStagePlant` at the IEEJ
  rate (Nyquist 25.2 kHz, above the paper's 10 Hz - 19 kHz design grid).
* :func:`suspension_population` — the Kinney et al. experiment (Sec. II): 4 E-block arms x 9
  PZT-actuated suspensions = 36 units, hierarchical: a random effect per arm shared by the 9
  suspensions mounted on it, plus a suspension effect; each unit is a PZT-suspension-on-the-rig
  model (:func:`~hddlib.hardware.models.pzt_suspension`).

The spread (:class:`Spread`) is explicit; its defaults come from the literature collected in the
project's facts (NSS benchmark, Hirata & Hara 2007: mode frequencies ±5-15 %, damping -50/+100 %,
loop gain ±10 %; IEEJ benchmark, Atsumi 2022: PZT gain ±5 %, frequencies ±4-6 % with temperature).
Randomness only through ``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import numbers
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import control
import numpy as np

from ..validation import as_generator
from .models import TS_IEEJ, DualStagePlant, ModalModel, ieej_modal, pzt_suspension

if TYPE_CHECKING:
    from ..validation import SeedLike

__all__ = [
    "Spread",
    "DEFAULT_SPREAD",
    "UnitFactors",
    "draw_factors",
    "perturb_modal",
    "dual_stage_sets",
    "suspension_population_modal",
    "suspension_population",
]


@dataclass(frozen=True)
class Spread:
    """Standard deviations of the unit-to-unit variations (all draws truncated at ``±clip`` sigma).

    Attributes
    ----------
    freq_rel : 0.03 — 1 sigma of ``ln`` (frequency factor), per mode: ±9 % at 3 sigma, inside the
        NSS benchmark's ±5-15 % range of mode-frequency spread (Hirata & Hara 2007).
    damping_log : 0.231 — 1 sigma of ``ln`` (damping factor) = ln(2)/3: ×0.5 ... ×2 at 3 sigma,
        the NSS benchmark's -50/+100 % damping range.
    residue_rel : 0.10 — 1 sigma of the relative change of each flexible mode's residue
        (ASSUMPTION: modal gains vary more than frequencies; no benchmark gives a number).
    gain_rel : 0.033 — 1 sigma of the relative change of the actuator's overall gain: ±10 % at
        3 sigma, the NSS loop-gain range (the IEEJ benchmark uses ±5 % for the PZT).
    arm_share : 0.6 — hierarchical populations only: the fraction of each log-factor's variance
        that is an E-block-arm effect shared by the suspensions on that arm (ASSUMPTION: Kinney et
        al. attribute the spread to suspension manufacturing and E-block mounting; the split is
        not published). The total spread of one unit is the same either way.
    clip : 3.0 — truncation of the standard normal draws, keeping factors positive.
    """

    freq_rel: float = 0.03
    damping_log: float = 0.231
    residue_rel: float = 0.10
    gain_rel: float = 0.033
    arm_share: float = 0.6
    clip: float = 3.0

    def __post_init__(self) -> None:
        for name in ("freq_rel", "damping_log", "residue_rel", "gain_rel"):
            v = getattr(self, name)
            if not (isinstance(v, numbers.Real) and not isinstance(v, bool) and np.isfinite(v) and v >= 0):
                raise ValueError(f"Spread.{name} must be a finite number >= 0, got {v!r}")
        if not (np.isfinite(self.arm_share) and 0 <= self.arm_share <= 1):
            raise ValueError(f"Spread.arm_share must be in [0, 1], got {self.arm_share!r}")
        if not (np.isfinite(self.clip) and self.clip > 0):
            raise ValueError(f"Spread.clip must be > 0, got {self.clip!r}")
        if self.clip * max(self.residue_rel, self.gain_rel) >= 1:
            raise ValueError("clip * residue_rel and clip * gain_rel must stay below 1 (no sign flips)")

    def scaled(self, factor: float) -> Spread:
        """All four spreads multiplied by ``factor`` (0 gives identical units); shares kept."""
        f = float(factor)
        if not (np.isfinite(f) and f >= 0):
            raise ValueError(f"factor must be a finite number >= 0, got {factor!r}")
        return Spread(self.freq_rel * f, self.damping_log * f, self.residue_rel * f, self.gain_rel * f,
                      self.arm_share, self.clip)


DEFAULT_SPREAD = Spread()


def _spread(spread: Spread | float | None) -> Spread:
    if spread is None:
        return DEFAULT_SPREAD
    if isinstance(spread, Spread):
        return spread
    if isinstance(spread, numbers.Real) and not isinstance(spread, bool):
        return DEFAULT_SPREAD.scaled(spread)
    raise TypeError(f"spread must be a Spread, a scale factor on the defaults, or None; got {type(spread).__name__}")


#: The most units one call draws (each is a full state-space model): a production lot of more drives
#: goes through :func:`hddlib.production.draw_lot`, which streams modal parameters.
MAX_UNITS = 100_000


def _count(n: int, name: str) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise TypeError(f"{name} must be a positive integer, got {n!r}")
    if n <= 0:
        raise ValueError(f"{name} must be a positive integer, got {n}")
    if n > MAX_UNITS:
        raise ValueError(f"{name}={n} units exceeds {MAX_UNITS}: each is a state-space model; for a "
                         "production lot use hddlib.production.draw_lot / run_yield, which stream the drives")
    return int(n)


def _seed_rng(seed: SeedLike) -> np.random.Generator:
    return as_generator(seed, "seed")


def _tn(rng: np.random.Generator, shape, clip: float) -> np.ndarray:
    """Standard normal draws truncated at ±clip (by redrawing)."""
    z = rng.standard_normal(shape)
    bad = np.abs(z) > clip
    while np.any(bad):
        z[bad] = rng.standard_normal(int(bad.sum()))
        bad = np.abs(z) > clip
    return z


@dataclass(frozen=True)
class UnitFactors:
    """Random factors of one unit (:func:`draw_factors`), applied by :func:`perturb_modal`.
    Exact functions of the deviates ``z`` (no approximation).

    Attributes
    ----------
    freq : ndarray
        ``exp(freq_rel z_f)``, shape ``(n_modes,)``: factor of each mode's natural frequency.
    damping : ndarray
        ``exp(damping_log z_d)``, shape ``(n_modes,)``: factor of each mode's damping ratio.
    residue : ndarray
        ``1 + residue_rel z_r``, shape ``(n_modes,)``: factor of each mode's residue
        (:func:`perturb_modal` leaves the rigid-body modes' at 1).
    gain : float
        ``1 + gain_rel z_g``: factor of the actuator's overall gain.
    z : dict
        The truncated standard normal deviates: ``"f"``, ``"d"``, ``"r"`` (arrays of
        ``n_modes``) and ``"g"`` (a float), as drawn or as given to :func:`draw_factors`.
    """

    freq: np.ndarray
    damping: np.ndarray
    residue: np.ndarray
    gain: float
    z: dict


def _factors_meta(f: UnitFactors) -> dict:
    """The four factors of ``f`` (without the deviates), as a unit's ``meta`` records them."""
    return {"freq": f.freq, "damping": f.damping, "residue": f.residue, "gain": f.gain}


def draw_factors(n_modes: int, rng: np.random.Generator, spread: Spread | None = None,
                 z: dict | None = None) -> UnitFactors:
    """Random factors for one unit.

    ``freq = exp(freq_rel z_f)``, ``damping = exp(damping_log z_d)``,
    ``residue = 1 + residue_rel z_r``, ``gain = 1 + gain_rel z_g`` with truncated standard normals
    ``z``; pass ``z`` (a dict with keys ``f, d, r, g``) to impose the normal deviates, as the
    hierarchical generator does.

    Returns
    -------
    UnitFactors
        The four factors and the deviates ``z``.
    """
    sp = _spread(spread)
    n = _count(n_modes, "n_modes")
    if z is None and not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator (numpy.random.default_rng(seed)), got "
                        f"{type(rng).__name__}: a seed here would restart the stream for every unit")
    if z is None:
        z = {"f": _tn(rng, n, sp.clip), "d": _tn(rng, n, sp.clip), "r": _tn(rng, n, sp.clip),
             "g": float(_tn(rng, 1, sp.clip)[0])}
    return UnitFactors(
        freq=np.exp(sp.freq_rel * np.asarray(z["f"])),
        damping=np.exp(sp.damping_log * np.asarray(z["d"])),
        residue=1.0 + sp.residue_rel * np.asarray(z["r"]),
        gain=1.0 + sp.gain_rel * float(z["g"]),
        z=z,
    )


def perturb_modal(model: ModalModel, factors: UnitFactors, name: str | None = None) -> ModalModel:
    """Apply :func:`draw_factors` output (a :class:`UnitFactors`) to a :class:`ModalModel`
    (rigid-body modes: gain only)."""
    if not isinstance(model, ModalModel):
        raise TypeError("model must be a ModalModel")
    if not isinstance(factors, UnitFactors):
        raise TypeError(f"factors must be a UnitFactors (draw_factors(...)), got {type(factors).__name__}")
    n = model.n_modes
    for key in ("freq", "damping", "residue"):
        if np.shape(getattr(factors, key)) != (n,):
            raise ValueError(f"factors.{key} must have one entry per mode ({n}), "
                             f"got {np.shape(getattr(factors, key))}")
    rigid = model.freq_hz == 0
    res = np.where(rigid, 1.0, factors.residue)
    return model.scaled(freq=factors.freq, damping=factors.damping, residue=res, gain=factors.gain, name=name)


def dual_stage_sets(n: int = 5, seed: SeedLike = 0, spread: Spread | float | None = None, Ts: float = TS_IEEJ,
                    case: int | str = "nominal") -> list[DualStagePlant]:
    """``n`` dual-stage plants (VCM + milli-actuator pairs) drawn around the IEEJ benchmark case.

    For the data-driven chapter (Bagherieh & Horowitz use five VCM and five MA responses, Fig. 4,
    on a 10 Hz - 19 kHz grid): each unit's VCM and PZT are perturbed independently with
    :class:`Spread` (non-hierarchical), discretised by ZOH at ``Ts`` (default the IEEJ rate,
    Nyquist 25.2 kHz). Unit 0 is a random unit too (not the nominal plant). ``meta`` holds the
    seed, the unit index and the factors. Outputs in nm (Bagherieh plots in units of 10 nm).

    Raises ``ValueError``/``TypeError`` for a non-positive ``n``, a bad seed, spread, ``Ts`` or case.
    """
    n = _count(n, "n")
    sp = _spread(spread)
    rng = _seed_rng(seed)
    vcm0, pzt0 = ieej_modal(case)
    out = []
    for i in range(n):
        fv = draw_factors(vcm0.n_modes, rng, sp)
        fp = draw_factors(pzt0.n_modes, rng, sp)
        vcm = perturb_modal(vcm0, fv, f"VCM unit {i}")
        pzt = perturb_modal(pzt0, fp, f"PZT unit {i}")
        meta = {"source": "IEEJ benchmark modal models (Atsumi 2022) with hddlib.hardware.population spread",
                "seed": seed if not isinstance(seed, np.random.Generator) else "generator",
                "unit": i, "base_case": case, "spread": asdict(sp),
                "vcm_factors": _factors_meta(fv), "pzt_factors": _factors_meta(fp)}
        out.append(DualStagePlant.from_modal(vcm, pzt, Ts, f"dual-stage unit {i}", None, meta))
    return out


def suspension_population_modal(n_arms: int = 4, n_per_arm: int = 9, seed: SeedLike = 0,
                                spread: Spread | float | None = None) -> list[dict]:
    """Modal parameters of the hierarchical PZT-suspension population (Kinney et al., Sec. II).

    For each arm ``a`` and each of its suspensions ``j``, every normal deviate is
    ``z = sqrt(arm_share) z_arm[a] + sqrt(1 - arm_share) z_susp[a, j]`` (per parameter and mode), so
    suspensions on the same arm share part of their deviation. The PZT model of a unit uses ``z``;
    the VCM / E-block of arm ``a`` is perturbed by that arm's effect alone (scaled to the full
    spread), and is shared by the suspensions on the arm. Returns one dict per unit, arm-major:
    ``{"arm", "index", "pzt": ModalModel, "vcm": ModalModel, "pzt_factors", "vcm_factors"}``.
    """
    na, nj = _count(n_arms, "n_arms"), _count(n_per_arm, "n_per_arm")
    _count(na * nj, "n_arms * n_per_arm")
    sp = _spread(spread)
    rng = _seed_rng(seed)
    vcm0, pzt0 = ieej_modal("nominal")
    a_w, s_w = np.sqrt(sp.arm_share), np.sqrt(1.0 - sp.arm_share)
    units = []
    for a in range(na):
        z_arm_p = {k: _tn(rng, pzt0.n_modes, sp.clip) for k in "fdr"}
        z_arm_p["g"] = float(_tn(rng, 1, sp.clip)[0])
        fv = draw_factors(vcm0.n_modes, rng, sp)
        vcm = perturb_modal(vcm0, fv, f"VCM/E-block arm {a}")
        for j in range(nj):
            zs = {k: _tn(rng, pzt0.n_modes, sp.clip) for k in "fdr"}
            zs["g"] = float(_tn(rng, 1, sp.clip)[0])
            z = {k: a_w * np.asarray(z_arm_p[k]) + s_w * np.asarray(zs[k]) for k in "fdr"}
            z["g"] = a_w * z_arm_p["g"] + s_w * zs["g"]
            fp = draw_factors(pzt0.n_modes, rng, sp, z=z)
            pzt = perturb_modal(pzt0, fp, f"PZT suspension arm {a} #{j}")
            units.append({"arm": a, "index": j, "pzt": pzt, "vcm": vcm,
                          "pzt_factors": _factors_meta(fp), "vcm_factors": _factors_meta(fv)})
    return units


def suspension_population(n_arms: int = 4, n_per_arm: int = 9, seed: SeedLike = 0,
                          spread: Spread | float | None = None, pd_bandwidth_hz: float = 200.0) -> list[control.StateSpace]:
    """The Kinney et al. population: ``n_arms x n_per_arm`` PZT suspensions on the LDV rig (continuous).

    Unit ``a * n_per_arm + j`` is suspension ``j`` on arm ``a`` (arm-major order), built by
    :func:`~hddlib.hardware.models.pzt_suspension` from the perturbed models of
    :func:`suspension_population_modal` (PZT voltage -> slider position in nm, VCM held by the
    PD loop of ``pd_bandwidth_hz``). Sample these on the rig at
    :data:`~hddlib.hardware.models.SUSPENSION_RIG_TS`. Raises ``ValueError``/``TypeError`` for
    non-positive counts or a bad seed/spread.
    """
    units = suspension_population_modal(n_arms, n_per_arm, seed, spread)
    return [pzt_suspension(u["pzt"], u["vcm"], pd_bandwidth_hz) for u in units]
