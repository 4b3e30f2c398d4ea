"""Production yield: a lot of drives from the population model, evaluated in parallel on Dask.

A factory ships one servo controller for every drive of a production line. This module draws a
**production lot** of ``N`` drives from the population model of :mod:`hddlib.hardware.population`
(the IEEJ benchmark's modal models with unit-to-unit spread, :data:`~hddlib.hardware.DEFAULT_SPREAD`)
and checks, for each drive and one given controller,

* closed-loop stability (the largest closed-loop eigenvalue modulus, from the state-space loop);
* the gain and phase margins of the dual-stage open loop ``L = 1/S - 1`` on a dense log grid from
  1 Hz to Nyquist (as :func:`~hddlib.hardware.baseline.loop_margins`) and the peak of ``|S|``;
* the PES 3σ under the full disturbance set of the drive (:func:`hddlib.hardware.levels.drive_disturbances`:
  fan-induced vibration and RRO at the head, rotational vibration at the VCM input, sensor noise),
  predicted in the frequency domain, ``3 (∫ Σ_i |H_i|^2 Φ_i df)^{1/2}`` (the expected 3σ of a long
  record; see the hardware chapter's definition of the PES 3σ);

and reports the fraction of drives that meet a stated :class:`YieldSpec` (stable, GM ≥ 4 dB,
PM ≥ 30°, PES 3σ ≤ 20 % of the 52.7 nm track pitch).

The lot is not the design data: drive ``i`` is drawn from its own generator
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i,)))`` — child ``i`` of one
``SeedSequence(seed)`` — so the lot is the same whatever the chunking or the number of workers
(tested bit for bit), and no design chapter's drive (``dual_stage_sets(seed=...)``) is in it.

Parallel evaluation: the lot is cut into chunks of drives; each chunk is one task that evaluates
its drives **vectorised** with numpy (modal ZOH responses in closed form, batched eigenvalues).
Tasks run on ``dask.distributed``: a ``distributed.LocalCluster`` of worker processes on this
machine by default, or an existing cluster given by its scheduler address, so a lot of 10^5-10^6
drives runs on as many machines as the user has; ``workers=0`` runs the chunks in this process.

Controllers: any object with discrete-time ``Kv``, ``Km`` (python-control, ``dt = Ts``) in the
sensitivity-decoupling structure (Bagherieh & Horowitz Fig. 3): ``u_m = K_m e``,
``u_v = K_v (e + Ĝ_m u_m)``, with optional ``pzt_model`` (``Ĝ_m``, default ``z^-1``) and the
multirate filters ``fm_vcm``, ``fm_pzt`` at ``Ts/multirate`` of
:class:`~hddlib.hardware.baseline.BaselineController` (``None``: single-rate ZOH); or any object
with a ready composite ``kbar`` (``e -> [u_v, u_m]``, one input, two outputs), such as
:class:`hddlib.capstone.ShippedController`. The default is the hardware chapter's baseline.

Example (the capstone chapter), as a script: the local Dask workers are processes started by
re-importing the script, so the work must be under the ``__main__`` guard (without it, each worker
would start the lot again; :func:`run_yield` then stops with :class:`BootstrapError`)::

    from hddlib import production

    if __name__ == "__main__":
        lot = production.run_yield(2000, workers=2)          # baseline controller
        print(lot.summary()["pass_fraction"])
        fig = lot.fig_histogram()

Command line: ``python -m hddlib yield --drives N [--workers W | --scheduler ADDRESS] --out DIR``
writes ``yield_hist.png`` and ``yield_summary.json`` (strict JSON: non-finite numbers such as
the margins of an unstable drive are the strings ``"nan"``, ``"inf"``, ``"-inf"``, as in the
book's ``metrics.json``; ``hddlib.reproduce.decode_number`` reads them). Its arguments and
``--out`` are checked before any drive is evaluated; both files are written into a temporary
directory and moved into place together. With ``--scheduler``, ``--connect-timeout`` (default
10 s) bounds the wait for the scheduler; ``--workers`` cannot be given with it.

Limits: a lot has at most :data:`MAX_DRIVES` drives and a run at most :data:`MAX_TASKS` Dask
tasks (``ceil(N / chunk)``), because every task is submitted at once and every drive's results
are gathered into this process (about 100 bytes per drive and controller, once more while they
are joined); at about 30 ms per drive and core, :data:`MAX_DRIVES` drives are already some 80
core-hours. Larger studies: several lots (seeds), or :func:`evaluate_chunk` over ranges of drives.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "YieldSpec",
    "DEFAULT_SPEC",
    "YieldResult",
    "LotTally",
    "CRITERIA",
    "wilson_interval",
    "paired_comparison",
    "ControllerData",
    "prepare_controller",
    "draw_lot",
    "evaluate_chunk",
    "evaluate_plants",
    "evaluate_drive",
    "run_yield",
    "run_lot",
    "add_cli",
    "cli_main",
    "MAX_DRIVES",
    "MAX_TASKS",
    "ClusterError",
    "BootstrapError",
]

#: Largest lot :func:`run_lot` accepts (module docstring, "Limits").
MAX_DRIVES = 10_000_000
#: Largest number of Dask tasks (chunks) of one run.
MAX_TASKS = 100_000
#: Seconds :func:`run_yield` waits for the Dask scheduler given by address (``connect_timeout``).
CONNECT_TIMEOUT = 10.0


class ClusterError(RuntimeError):
    """The Dask cluster could not be started or reached, or lost its workers during the run."""


class BootstrapError(SystemExit):
    """:func:`run_yield` was called while a spawned process was importing the main script (a script
    without the ``if __name__ == "__main__":`` guard, re-imported by every local Dask worker). A
    ``SystemExit``: the worker process stops with this one-line message instead of starting the lot
    again (and printing a traceback); the parent then fails with a :class:`ClusterError`."""


@dataclass(frozen=True)
class YieldSpec:
    """The shipping specification of one drive.

    Parameters
    ----------
    gm_db, pm_deg : float
        Smallest gain (dB) and phase (deg) margins of the dual-stage open loop ``L = 1/S - 1``.
    pes_fraction : float
        Largest PES 3σ as a fraction of the track pitch (20 % of 52.7 nm = 10.5 nm; the IEEJ
        benchmark's example controllers reach 13 %).
    max_s_db : float
        Largest peak of the dual-stage sensitivity ``|S|`` (dB), default 6 dB: the common HDD and
        servo robustness rule ``||S||_inf <= 2`` (modulus margin ``min |1 + L| >= 0.5``). It
        keeps the Nyquist curve of the loop out of the disc of radius 0.5 about ``-1``, which
        bounds the distance to ``-1`` in every direction at once (GM and PM do it only along two
        rays): it implies GM >= 20 log10(2) = 6.02 dB and PM >= 2 asin(1/4) = 28.96 deg, and it
        caps the amplification of disturbances between crossover and the resonances (the
        waterbed), which the GM/PM pair does not.

    Stability is always required.

    Raises
    ------
    TypeError
        A field that is not a finite number.
    ValueError
        ``pes_fraction`` outside ``(0, 1]`` or ``max_s_db <= 0`` (``|S| <= 1`` everywhere is
        impossible for a loop with a roll-off: Bode's integral).
    """

    gm_db: float = 4.0
    pm_deg: float = 30.0
    pes_fraction: float = 0.20
    max_s_db: float = 6.0

    def __post_init__(self) -> None:
        for name in ("gm_db", "pm_deg", "pes_fraction", "max_s_db"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not np.isfinite(v):
                raise TypeError(f"YieldSpec.{name} must be a finite number, got {v!r}")
        if not 0 < self.pes_fraction <= 1:
            raise ValueError(f"YieldSpec.pes_fraction must be in (0, 1], got {self.pes_fraction!r}")
        if not self.max_s_db > 0:
            raise ValueError(f"YieldSpec.max_s_db must be > 0 dB (Bode's integral: a loop with a roll-off has "
                             f"|S| > 1 somewhere), got {self.max_s_db!r}; the usual rule is 6 dB")

    @property
    def max_pes_nm(self) -> float:
        """The PES 3σ limit in nm (``pes_fraction`` of the track pitch)."""
        from .hardware.levels import TRACK_PITCH_NM

        return self.pes_fraction * TRACK_PITCH_NM


DEFAULT_SPEC = YieldSpec()


# ---------------------------------------------------------------------------------------------
# the controller, reduced to arrays a worker needs
# ---------------------------------------------------------------------------------------------
@dataclass
class ControllerData:
    """Everything a worker needs about the controller and the grids, as plain arrays (picklable).

    ``kbar``: ``(A, B, C, D)`` of the composite controller ``e -> [u_v, u_m]``; ``fm``: per actuator
    ``(A, B, C, D)`` of the multirate filter or ``None``; ``resp``: responses on the grid ``f`` of
    ``Kv (1 + Ĝ_m Km)`` and ``Km`` and, per actuator and multirate branch, of the filter times the
    hold; ``psd``: disturbance spectra on the PES part of the grid (``fan``, ``rv``, ``noise``; an
    optional ``audio`` entry makes :func:`evaluate_chunk` also return ``pes_audio_3sigma_nm``, the
    PES 3σ with that spectrum added at the head).
    """

    Ts: float
    multirate: int
    kbar: tuple
    fm: dict
    f: np.ndarray
    n_margin: int
    n_pes: int
    resp: dict
    psd: dict
    rro_powers: np.ndarray
    rro_f: np.ndarray
    meta: dict = field(default_factory=dict)


def _grids(Ts: float, n_margin: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    from .hardware.disturbances import IEEJ_FAN_MODES

    fn = 0.5 / Ts
    fm = np.geomspace(1.0, 0.99995 * fn, int(n_margin))
    lin = np.arange(1.0, 0.99995 * fn, 8.0)
    dense = [np.linspace(f0 * (1 - 12 * z), f0 * (1 + 12 * z), 121) for _, f0, z in IEEJ_FAN_MODES]
    fp = np.unique(np.concatenate([lin] + dense))
    return fm, fp


def _ss_mats(sys) -> tuple:
    return tuple(np.atleast_2d(np.asarray(m, dtype=float)) for m in (sys.A, sys.B, sys.C, sys.D))


def _ss_response(mats: tuple, z: np.ndarray) -> np.ndarray:
    """Response of a discrete (A, B, C, D) with one input at complex points z -> (p, z.size)."""
    A, B, C, D = mats
    n = A.shape[0]
    if n == 0:
        return np.repeat(D[:, :1], z.size, axis=1).astype(complex)
    M = z[:, None, None] * np.eye(n)[None] - A[None]
    x = np.linalg.solve(M, np.broadcast_to(B[:, :1].astype(complex), (z.size, n, 1)))[..., 0]
    return (x @ C.T).T + D[:, :1]


def _composite(kv: tuple, km: tuple, gm: tuple) -> tuple:
    """Minimal composite controller ``e -> [u_v, u_m]`` of the decoupling structure (one copy of
    each block): ``u_m = K_m e``, ``g = Ĝ_m u_m``, ``u_v = K_v (e + g)``; states ``(x_m, x_g, x_v)``."""
    (Av, Bv, Cv, Dv), (Am, Bm, Cm, Dm), (Ag, Bg, Cg, Dg) = kv, km, gm
    nm, ng, nv = Am.shape[0], Ag.shape[0], Av.shape[0]
    Bm, Bg, Bv = Bm.reshape(nm, 1), Bg.reshape(ng, 1), Bv.reshape(nv, 1)
    Cm, Cg, Cv = Cm.reshape(1, nm), Cg.reshape(1, ng), Cv.reshape(1, nv)
    dm, dg, dv = float(Dm.ravel()[0]), float(Dg.ravel()[0]), float(Dv.ravel()[0])
    n = nm + ng + nv
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    A[:nm, :nm], B[:nm] = Am, Bm
    A[nm:nm + ng, :nm], A[nm:nm + ng, nm:nm + ng], B[nm:nm + ng] = Bg @ Cm, Ag, Bg * dm
    # e_v = e + g = (1 + dg dm) e + dg Cm x_m + Cg x_g
    Cev = np.hstack([dg * Cm, Cg, np.zeros((1, nv))])
    dev = 1.0 + dg * dm
    A[nm + ng:, :] += Bv @ Cev
    A[nm + ng:, nm + ng:] += Av
    B[nm + ng:] = Bv * dev
    C = np.vstack([Cev * dv + np.hstack([np.zeros((1, nm + ng)), Cv]), np.hstack([Cm, np.zeros((1, ng + nv))])])
    D = np.array([[dv * dev], [dm]])
    return A, B, C, D


def prepare_controller(controller: Any = None, n_margin: int = 4000) -> ControllerData:
    """Reduce ``controller`` (module docstring; default the hardware baseline) to :class:`ControllerData`.

    Raises ``TypeError`` if ``controller`` lacks discrete ``Kv``/``Km`` at a common ``Ts``.
    """
    import control

    from .hardware import disturbances as dist
    from .hardware import levels as lv

    if controller is None:
        from .hardware.baseline import baseline_controller

        controller = baseline_controller()
    Kb = getattr(controller, "kbar", None)
    if Kb is not None:
        # a ready composite e -> [u_v, u_m] (one realisation, no block repeated)
        if not (isinstance(Kb, control.LTI) and control.isdtime(Kb, strict=True)
                and Kb.ninputs == 1 and Kb.noutputs == 2):
            raise TypeError("controller.kbar must be a discrete python-control system e -> [u_v, u_m] "
                            f"(1 input, 2 outputs); got {Kb!r:.80}")
        Ts = float(Kb.dt)
        kbar = _ss_mats(control.ss(Kb))
    else:
        Kv, Km = getattr(controller, "Kv", None), getattr(controller, "Km", None)
        if not all(isinstance(k, control.LTI) and control.isdtime(k, strict=True) for k in (Kv, Km)):
            raise TypeError("controller must have discrete python-control Kv and Km (sensitivity decoupling) "
                            f"or a composite kbar; got {type(controller).__name__}")
        Ts = float(Kv.dt)
        if abs(float(Km.dt) - Ts) > 1e-9 * Ts:
            raise TypeError(f"controller.Kv and .Km must share one sampling time, got {Kv.dt} and {Km.dt}")
        Gm = getattr(controller, "pzt_model", None)
        Gm = control.tf([1.0], [1.0, 0.0], Ts) if Gm is None else Gm
        kbar = _composite(*(_ss_mats(control.ss(k)) for k in (Kv, Km, Gm)))
    fm_v, fm_p = getattr(controller, "fm_vcm", None), getattr(controller, "fm_pzt", None)
    m = int(getattr(controller, "multirate", 2)) if (fm_v is not None or fm_p is not None) else 1
    fmar, fpes = _grids(Ts, n_margin)
    fh = dist.ieej_rro().harmonics_hz
    fh = fh[fh < 0.99995 * 0.5 / Ts]
    f = np.concatenate([fmar, fpes, fh])
    z = np.exp(2j * np.pi * f * Ts)
    K = _ss_response(kbar, z)
    resp = {"kvbar": K[0], "km": K[1]}
    fm = {"vcm": None if fm_v is None else _ss_mats(fm_v), "pzt": None if fm_p is None else _ss_mats(fm_p)}
    Tf = Ts / m
    for act in ("vcm", "pzt"):
        for b in range(m):
            zf = np.exp(2j * np.pi * (f - b / Ts) * Tf)
            hold = sum(zf ** (-i) for i in range(m))
            filt = 1.0 if (m == 1 or fm[act] is None) else _ss_response(fm[act], zf)[0]
            resp[f"{act}_branch{b}"] = filt * hold / m
            resp[f"z_{b}"] = zf
    d = lv.drive_disturbances()
    psd = {"fan": d["runout"][0].psd(fpes), "rv": d["vcm_input"].psd(fpes), "noise": d["noise"].psd(fpes)}
    rro = d["runout"][1]
    return ControllerData(Ts, m, kbar, fm, f, fmar.size, fpes.size, resp, psd,
                          rro.line_powers()[: fh.size], fh,
                          {"controller": type(controller).__name__,
                           "design": {k: str(v) for k, v in getattr(controller, "design", {}).items()}})


# ---------------------------------------------------------------------------------------------
# the lot
# ---------------------------------------------------------------------------------------------
def draw_lot(start: int, stop: int, seed: int = 2027, spread: Any = None) -> dict:
    """Modal parameters of drives ``start .. stop-1`` of the lot drawn with ``seed``.

    Drive ``i`` uses ``default_rng(SeedSequence(seed, spawn_key=(i,)))`` and
    :func:`~hddlib.hardware.population.draw_factors` (VCM first, then PZT), as
    :func:`~hddlib.hardware.population.dual_stage_sets` does for its units. Returns arrays
    ``{"vcm": {"f", "zeta", "r"}, "pzt": {...}}`` of shape ``(stop - start, n_modes)``.
    """
    from .hardware.models import ieej_modal
    from .hardware.population import draw_factors, perturb_modal

    v0, p0 = ieej_modal("nominal")
    out = {"vcm": {"f": [], "zeta": [], "r": []}, "pzt": {"f": [], "zeta": [], "r": []}}
    for i in range(int(start), int(stop)):
        rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(i,)))
        for key, base in (("vcm", v0), ("pzt", p0)):
            mm = perturb_modal(base, draw_factors(base.n_modes, rng, spread))
            out[key]["f"].append(mm.freq_hz)
            out[key]["zeta"].append(mm.zeta)
            out[key]["r"].append(mm.residue)
    return {k: {q: np.array(v) for q, v in d.items()} for k, d in out.items()}


def _poles(f: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    w = 2 * np.pi * f
    return -zeta * w + 1j * w * np.sqrt(np.maximum(1 - zeta**2, 0.0))


def _zoh_response(mod: dict, z: np.ndarray, T: float) -> np.ndarray:
    """ZOH (sample time T) response of each drive's modal sum at points z: (n, z.size).

    One mode at a time on ``(n, z.size)`` arrays (a ``(n, modes, z.size)`` temporary of a 100-drive
    chunk on the 9000-point grid is 200 MB and slower)."""
    f, zeta, r = mod["f"], mod["zeta"], mod["r"]
    out = np.zeros((f.shape[0], z.size), dtype=complex)
    zr = z[None, :]
    for k in np.flatnonzero(f[0] == 0.0):
        out += (r[:, k:k + 1] * T**2 / 2) * ((zr + 1) / (zr - 1) ** 2)
    kf = np.flatnonzero(f[0] > 0.0)
    p = _poles(f[:, kf], zeta[:, kf])
    # the conjugate pair c a/(z - e) + conj: a = (e - 1)/p, c = r/(p - conj p), as one real-
    # coefficient second-order fraction (b1 z + b0)/(z^2 + a1 z + a0): one division per mode
    e = np.exp(p * T)
    a = (r[:, kf] / (p - np.conj(p))) * (e - 1) / p
    b1, b0 = 2 * a.real, -2 * (a * np.conj(e)).real
    a1, a0 = -2 * e.real, np.abs(e) ** 2
    z2 = zr * zr
    for q in range(kf.size):
        out += (b1[:, q:q + 1] * zr + b0[:, q:q + 1]) / (z2 + a1[:, q:q + 1] * zr + a0[:, q:q + 1])
    return out


def _effective_response(mod: dict, cd: ControllerData, act: str) -> np.ndarray:
    m = cd.multirate
    Tf = cd.Ts / m
    return sum(_zoh_response(mod, cd.resp[f"z_{b}"], Tf) * cd.resp[f"{act}_branch{b}"] for b in range(m))


def _zoh_ss(mod: dict, T: float) -> tuple:
    """Batched ZOH state space of each drive in real modal coordinates: A (n,s,s), B (n,s,1), C (n,1,s).

    A rigid-body mode is the exact double integrator ``[[1, T], [0, 1]]``; a flexible mode with
    continuous poles ``p, conj(p)`` and residue form ``c/(s - p) + conj(c)/(s - conj(p))`` is the
    2x2 block ``[[Re e, -Im e], [Im e, Re e]]`` (``e = exp(pT)``) acting on ``(Re x, Im x)`` of the
    complex modal state, ``b = (e - 1)/p``, output ``2 Re(c x)``. Real arithmetic makes the batched
    eigenvalues of the closed loop about four times cheaper than the complex diagonal form."""
    f, zeta, r = mod["f"], mod["zeta"], mod["r"]
    n = f.shape[0]
    kr = np.flatnonzero(f[0] == 0.0)
    kf = np.flatnonzero(f[0] > 0.0)
    s = 2 * kr.size + 2 * kf.size
    A = np.zeros((n, s, s))
    B = np.zeros((n, s, 1))
    C = np.zeros((n, 1, s))
    j = 0
    for k in kr:
        A[:, j, j] = A[:, j + 1, j + 1] = 1.0
        A[:, j, j + 1] = T
        B[:, j, 0], B[:, j + 1, 0] = T**2 / 2, T
        C[:, 0, j] = r[:, k]
        j += 2
    p = _poles(f[:, kf], zeta[:, kf])
    c = r[:, kf] / (p - np.conj(p))
    e = np.exp(p * T)
    b = (e - 1) / p
    for q in range(kf.size):
        a0, a1 = j + 2 * q, j + 2 * q + 1
        A[:, a0, a0] = A[:, a1, a1] = e[:, q].real
        A[:, a0, a1], A[:, a1, a0] = -e[:, q].imag, e[:, q].imag
        B[:, a0, 0], B[:, a1, 0] = b[:, q].real, b[:, q].imag
        C[:, 0, a0], C[:, 0, a1] = 2 * c[:, q].real, -2 * c[:, q].imag
    return A, B, C


def _effective_ss(mod: dict, cd: ControllerData, act: str) -> tuple:
    """Batched lifted state space at Ts of filter + hold + actuator (+ sampler)."""
    m = cd.multirate
    A, B, C = _zoh_ss(mod, cd.Ts / m)
    fm = cd.fm[act]
    n = A.shape[0]
    if m > 1 and fm is not None:
        Af, Bf, Cf, Df = fm
        nf, s = Af.shape[0], A.shape[1]
        A2 = np.zeros((n, nf + s, nf + s))
        A2[:, :nf, :nf] = Af
        A2[:, nf:, :nf] = B @ Cf[None]
        A2[:, nf:, nf:] = A
        B2 = np.concatenate([np.broadcast_to(Bf[None, :, :1], (n, nf, 1)), B * Df[0, 0]], axis=1)
        C2 = np.concatenate([np.zeros((n, 1, nf)), C], axis=2)
        A, B, C = A2, B2, C2
    Am = np.broadcast_to(np.eye(A.shape[1]), A.shape).copy()
    Bm = np.zeros_like(B)
    for _ in range(m):
        Bm = Bm + Am @ B
        Am = A @ Am
    return Am, Bm, C


def _margins(L: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`~hddlib.hardware.baseline.loop_margins`: (GM dB, PM deg) per row of L."""
    lm = np.log(np.abs(L))
    cross = np.sign(lm[:, :-1]) != np.sign(lm[:, 1:])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = lm[:, :-1] / (lm[:, :-1] - lm[:, 1:])
    ph = np.unwrap(np.angle(L), axis=1)
    p = ph[:, :-1] + t * (ph[:, 1:] - ph[:, :-1])
    pm = (np.degrees(p) + 360.0) % 360.0 - 180.0
    pm = np.where(cross, pm, np.inf)
    pick = np.argmin(np.abs(pm), axis=1)
    pm_out = pm[np.arange(L.shape[0]), pick]
    pm_out = np.where(np.isfinite(pm_out), pm_out, np.nan)
    im = np.imag(L)
    pc = (np.sign(im[:, :-1]) != np.sign(im[:, 1:])) & (np.real(L[:, :-1]) < 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t2 = im[:, :-1] / (im[:, :-1] - im[:, 1:])
    with np.errstate(over="ignore", invalid="ignore"):
        mag = np.exp(lm[:, :-1] + t2 * (lm[:, 1:] - lm[:, :-1]))
    gm = np.where(pc & (mag < 1), -20 * np.log10(np.where(mag > 0, mag, 1e-300)), np.inf)
    return np.min(gm, axis=1), pm_out


def evaluate_chunk(start: int, stop: int, seed: int, cd: Any, spread: Any = None) -> dict:
    """Evaluate drives ``start .. stop-1`` of the lot, vectorised; returns arrays per drive:
    ``index``, ``pole_radius``, ``stable``, ``gm_db``, ``pm_deg``, ``s_peak_db``, ``pes_3sigma_nm``.

    ``cd``: one :class:`ControllerData`, or a dict name -> :class:`ControllerData` (then a dict
    name -> arrays): the drives are drawn once, and their responses and state-space models are
    shared by every controller with the same sampling and multirate filters.

    Runs with one BLAS thread (``threadpoolctl``): the parallelism is across chunks, and one
    thread keeps every drive's arithmetic the same in this process and in a Dask worker (whose
    BLAS is single-threaded too), so results agree bit for bit; many small products are also
    faster on one thread than on contending ones."""
    from threadpoolctl import threadpool_limits

    many = isinstance(cd, dict)
    cds = cd if many else {"_": cd}
    for k, c in cds.items():
        if not isinstance(c, ControllerData):
            raise TypeError(f"cd[{k!r}] must be a ControllerData (prepare_controller), got {type(c).__name__}")
    with threadpool_limits(1):
        lot = draw_lot(start, stop, seed, spread)
        cache: dict = {}
        out = {k: _evaluate_chunk(start, stop, lot, c, cache) for k, c in cds.items()}
    return out if many else out["_"]


def _plant_key(cd: ControllerData) -> tuple:
    fm = tuple(None if cd.fm[a] is None else tuple(m.tobytes() for m in cd.fm[a]) for a in ("vcm", "pzt"))
    return (cd.Ts, cd.multirate, fm, cd.f.size, cd.f.tobytes())


def _plant_part(lot: dict, cd: ControllerData, cache: dict) -> tuple:
    """Responses on the grid and lifted state space of every drive's VCM and PZT (shared)."""
    key = _plant_key(cd)
    if key not in cache:
        cache[key] = (_effective_response(lot["vcm"], cd, "vcm"), _effective_response(lot["pzt"], cd, "pzt"),
                      _effective_ss(lot["vcm"], cd, "vcm"), _effective_ss(lot["pzt"], cd, "pzt"))
    return cache[key]


def _evaluate_chunk(start: int, stop: int, lot: dict, cd: ControllerData, cache: dict) -> dict:
    Pv, Pm, (Av, Bv, Cv), (Ap, Bp, Cp) = _plant_part(lot, cd, cache)
    L = Pv * cd.resp["kvbar"] + Pm * cd.resp["km"]
    S = 1.0 / (1.0 + L)
    a, b = cd.n_margin, cd.n_margin + cd.n_pes
    fmar, fpes = cd.f[:a], cd.f[a:b]
    gm, pm = _margins(L[:, :a], fmar)
    s_peak = 20 * np.log10(np.max(np.abs(S[:, :a]), axis=1))
    Sp, Pvp = S[:, a:b], Pv[:, a:b]
    S2 = Sp.real**2 + Sp.imag**2
    PS = Pvp * Sp
    T1 = 1.0 - Sp
    var = np.trapezoid(S2 * cd.psd["fan"] + (PS.real**2 + PS.imag**2) * cd.psd["rv"]
                       + (T1.real**2 + T1.imag**2) * cd.psd["noise"], fpes, axis=1)
    Sh = S[:, b:]
    # A row-wise sum, not a matrix-vector product: BLAS gemv kernels (OpenBLAS SkylakeX) sum a row
    # differently by its position in a block of rows, so a drive's PES depended on the chunk size.
    # numpy's pairwise sum along a row is the same for a row whatever the other rows are.
    var = var + np.sum((Sh.real**2 + Sh.imag**2) * cd.rro_powers[None, :], axis=1)
    extra = {}
    if "audio" in cd.psd:  # an extra condition: the operating set plus the audio vibration at the head
        extra["pes_audio_3sigma_nm"] = 3.0 * np.sqrt(var + np.trapezoid(S2 * cd.psd["audio"], fpes, axis=1))
    # closed-loop eigenvalues (stability), real arithmetic
    Ak, Bk, Ck, Dk = cd.kbar
    n, nv, npz, nk = Av.shape[0], Av.shape[1], Ap.shape[1], Ak.shape[0]
    Cy = np.concatenate([Cv, Cp], axis=2)  # y = Cy x
    Bx = np.zeros((n, nv + npz, 2))
    Bx[:, :nv, 0:1], Bx[:, nv:, 1:2] = Bv, Bp
    Acl = np.zeros((n, nv + npz + nk, nv + npz + nk))
    Acl[:, :nv, :nv], Acl[:, nv:nv + npz, nv:nv + npz] = Av, Ap
    Acl[:, : nv + npz, : nv + npz] -= Bx @ (Dk[None] @ Cy)
    Acl[:, : nv + npz, nv + npz:] = Bx @ Ck[None]
    Acl[:, nv + npz:, : nv + npz] = -Bk[None] @ Cy
    Acl[:, nv + npz:, nv + npz:] = Ak
    radius = np.max(np.abs(np.linalg.eigvals(Acl)), axis=1)
    stable = radius < 1.0
    pes = np.where(stable, 3.0 * np.sqrt(var), np.nan)
    out = {"index": np.arange(int(start), int(stop)), "pole_radius": radius, "stable": stable,
           "gm_db": np.where(stable, gm, np.nan), "pm_deg": np.where(stable, pm, np.nan),
           "s_peak_db": np.where(stable, s_peak, np.nan), "pes_3sigma_nm": pes}
    out.update({k: np.where(stable, v, np.nan) for k, v in extra.items()})
    return out


def evaluate_plants(plants: Any, cd: ControllerData) -> dict:
    """The vectorised evaluation of :func:`evaluate_chunk` on given drives instead of a drawn lot:
    ``plants``, a list of :class:`~hddlib.hardware.models.DualStagePlant` built from modal models
    (``vcm_modal``, ``pzt_modal``; e.g. the nominal drive or a design lot's true models). Returns
    the same arrays (``index`` is the position in ``plants``). Raises ``TypeError`` for a plant
    without modal models or a ``cd`` that is not a :class:`ControllerData`."""
    from threadpoolctl import threadpool_limits

    if not isinstance(cd, ControllerData):
        raise TypeError(f"cd must be a ControllerData (prepare_controller), got {type(cd).__name__}")
    plants = list(plants)
    if not plants or any(getattr(p, "vcm_modal", None) is None or getattr(p, "pzt_modal", None) is None
                         for p in plants):
        raise TypeError("plants must be a non-empty list of DualStagePlant with vcm_modal and pzt_modal")
    lot = {k: {"f": np.array([getattr(p, f"{k}_modal").freq_hz for p in plants]),
               "zeta": np.array([getattr(p, f"{k}_modal").zeta for p in plants]),
               "r": np.array([getattr(p, f"{k}_modal").residue for p in plants])} for k in ("vcm", "pzt")}
    with threadpool_limits(1):
        return _evaluate_chunk(0, len(plants), lot, cd, {})


def evaluate_drive(i: int, seed: int = 2027, controller: Any = None, spread: Any = None) -> dict:
    """Drive ``i`` of the lot evaluated one by one with the general tools (a
    :class:`~hddlib.hardware.models.DualStagePlant`, ``controller.margins``, ``controller.loop`` and
    :func:`hddlib.hardware.levels.pes_sigma`): the reference for the vectorised chunk."""
    from .hardware import levels as lv
    from .hardware.baseline import baseline_controller
    from .hardware.models import DualStagePlant, ModalModel

    c = baseline_controller() if controller is None else controller
    lot = draw_lot(i, i + 1, seed, spread)
    mods = [ModalModel(lot[k]["f"][0], lot[k]["zeta"][0], lot[k]["r"][0]) for k in ("vcm", "pzt")]
    p = DualStagePlant.from_modal(*mods, Ts=c.Ts)
    f = np.geomspace(1.0, 0.99995 * 0.5 / c.Ts, 4000)
    from .hardware.servo import UnstableLoopError

    try:
        loop = c.loop(p)
    except UnstableLoopError as err:
        return {"index": i, "stable": False, "pole_radius": err.max_pole_modulus}
    m = c.margins(p, f)["dual"]
    pes = 3 * lv.pes_sigma(loop, lv.drive_disturbances())["total"]
    return {"index": i, "stable": True, "pole_radius": loop.max_pole_modulus, "gm_db": m.gain_margin_db,
            "pm_deg": m.phase_margin_deg, "s_peak_db": m.peak_sensitivity_db, "pes_3sigma_nm": pes}


# ---------------------------------------------------------------------------------------------
# the run
# ---------------------------------------------------------------------------------------------
# ---------------------------------------------------------------------------------------------
# statistics of a lot
# ---------------------------------------------------------------------------------------------
def wilson_interval(k: int, n: int, conf: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n``.

    Parameters
    ----------
    k : int
        Successes (e.g. drives that pass), ``0 <= k <= n``.
    n : int
        Trials (drives), ``n >= 1``.
    conf : float, default 0.95
        Confidence level in ``(0, 1)``.

    Returns
    -------
    (float, float)
        ``(lo, hi)``, the set of proportions ``p`` not rejected by the two-sided score test at
        level ``1 - conf``: ``(p_hat - p)^2 <= z^2 p (1 - p) / n`` with ``z`` the standard normal
        quantile of ``1 - (1 - conf)/2``. Closed form: centre ``(k + z^2/2)/(n + z^2)``,
        half-width ``z/(n + z^2) sqrt(k (n - k)/n + z^2/4)``. Unlike the Wald interval it stays
        inside ``[0, 1]`` and has a width at ``k = 0`` or ``k = n`` (a lot with no failure still
        has an upper bound of its failure rate, about ``3.8/n`` at 95 %).

    Raises
    ------
    ValueError
        ``n < 1``, ``k`` outside ``[0, n]`` or not an integer, ``conf`` outside ``(0, 1)``.

    Examples
    --------
    >>> lo, hi = wilson_interval(81, 263)
    >>> round(lo, 4), round(hi, 4)
    (0.2553, 0.3662)
    """
    from scipy.stats import norm

    n = _check_count(n, "n", 1)
    k = _check_count(k, "k", 0)
    if k > n:
        raise ValueError(f"k must be at most n (successes out of n trials), got k={k}, n={n}")
    if isinstance(conf, bool) or not isinstance(conf, (int, float, np.floating)) or not 0 < conf < 1:
        raise ValueError(f"conf must be a confidence level in (0, 1) such as 0.95, got {conf!r}")
    z = float(norm.ppf(0.5 + 0.5 * float(conf)))
    z2 = z * z
    centre = (k + z2 / 2) / (n + z2)
    half = z / (n + z2) * math.sqrt(k * (n - k) / n + z2 / 4)
    return max(0.0, centre - half), min(1.0, centre + half)


def paired_comparison(res_a: YieldResult, res_b: YieldResult, audio: bool = False) -> dict:
    """McNemar's exact test of two yields on the **same** drives (two controllers, or two specs).

    Parameters
    ----------
    res_a, res_b : YieldResult
        Results with per-drive data (not streamed) of the same lot: same ``seed`` and the same
        ``index`` array (drive by drive), e.g. two entries of one :func:`run_lot` run.
    audio : bool, default False
        Compare the pass/fail verdicts with the audio vibration (:meth:`YieldResult.passed_audio`)
        instead of the operating set's.

    Returns
    -------
    dict
        ``n_drives``; ``a_only`` (drives that pass with ``a`` and fail with ``b``), ``b_only``,
        ``both``, ``neither``; ``p_value``: McNemar's exact two-sided p, the binomial test of
        ``a_only`` among the ``a_only + b_only`` discordant drives against 1/2
        (``scipy.stats.binomtest``; 1.0 without a discordant drive); ``yield_a_pct``,
        ``yield_b_pct`` and ``difference_pct`` (``a - b``). Only the discordant drives carry
        information about which controller is better on this population: two yields with
        overlapping intervals can differ significantly, and vice versa.

    Raises
    ------
    TypeError
        An argument that is not a :class:`YieldResult`.
    ValueError
        Different drives (seed or index array), a streamed result without per-drive data, or
        ``audio=True`` for a result without the audio condition.
    """
    from scipy.stats import binomtest

    for name, r in (("res_a", res_a), ("res_b", res_b)):
        if not isinstance(r, YieldResult):
            raise TypeError(f"{name} must be a YieldResult, got {type(r).__name__}")
        if r.data is None:
            raise ValueError(f"{name} was streamed (no per-drive data); run the lot with run_lot/run_yield "
                             "to pair it drive by drive")
    if res_a.seed != res_b.seed or not np.array_equal(res_a.data["index"], res_b.data["index"]):
        raise ValueError(f"res_a and res_b are not the same drives (seeds {res_a.seed} and {res_b.seed}, "
                         f"{res_a.n} and {res_b.n} drives): a paired comparison needs both controllers "
                         "evaluated on one lot (same seed and drive indices), e.g. one run_lot call")
    if audio:
        pa, pb = res_a.passed_audio(), res_b.passed_audio()
        if pa is None or pb is None:
            raise ValueError("audio=True needs results evaluated with the audio condition "
                             "(ControllerData.psd['audio'], e.g. hddlib.capstone.lot_yield(audio=True))")
    else:
        pa, pb = res_a.passed(), res_b.passed()
    a_only, b_only = int(np.sum(pa & ~pb)), int(np.sum(~pa & pb))
    m = a_only + b_only
    p = 1.0 if m == 0 else float(binomtest(a_only, m, 0.5, alternative="two-sided").pvalue)
    n = int(pa.size)
    return {"n_drives": n, "a_only": a_only, "b_only": b_only, "both": int(np.sum(pa & pb)),
            "neither": int(np.sum(~pa & ~pb)), "p_value": p,
            "yield_a_pct": 100.0 * float(np.mean(pa)), "yield_b_pct": 100.0 * float(np.mean(pb)),
            "difference_pct": 100.0 * (a_only - b_only) / n}


#: The criteria of :class:`YieldSpec`, in the order a drive's failures are listed.
CRITERIA = ("unstable", "gm", "pm", "s_max", "pes")


def _failing(d: dict, s: YieldSpec) -> dict:
    """Per criterion, the drives that fail it (boolean arrays; the margin, |S| and PES criteria
    only for stable drives, so an unstable drive fails ``unstable`` alone)."""
    st = np.asarray(d["stable"], bool)
    with np.errstate(invalid="ignore"):
        return {"unstable": ~st,
                "gm": st & ~(d["gm_db"] >= s.gm_db),
                "pm": st & ~(d["pm_deg"] >= s.pm_deg),
                "s_max": st & ~(d["s_peak_db"] <= s.max_s_db),
                "pes": st & ~(d["pes_3sigma_nm"] <= s.max_pes_nm)}


def _pct(ci: tuple) -> list:
    return [100.0 * ci[0], 100.0 * ci[1]]


#: Bins of the streamed histograms (PES 3σ nm, gain margin dB) of :class:`LotTally`.
PES_BINS = np.linspace(0.0, 60.0, 601)
GM_BINS = np.linspace(-10.0, 30.0, 401)


class LotTally:
    """What a lot's summary needs, accumulated chunk by chunk in memory independent of its size.

    Counts (drives, passes, passes with audio, failures per criterion, knife edges), extremes
    (smallest GM and PM, largest pole radius), the ``n_worst`` drives of largest PES 3σ, and
    fixed-bin histograms of the PES 3σ (:data:`PES_BINS`, 0.1 nm) and of the gain margin
    (:data:`GM_BINS`, 0.1 dB), from which the streamed summary's PES median and 99th percentile
    are read (to the bin width) and :meth:`YieldResult.fig_histogram` draws.

    Parameters
    ----------
    spec : YieldSpec
        The spec the verdicts are taken against.
    n_worst : int, default 5
        Drives of largest PES 3σ to keep.
    """

    def __init__(self, spec: YieldSpec, n_worst: int = 5) -> None:
        self.spec, self.n_worst = spec, int(n_worst)
        self.n = 0
        self.n_pass = 0
        self.n_pass_audio: int | None = None
        self.fails = dict.fromkeys(CRITERIA, 0)
        self.edge = dict.fromkeys(("radius", "gm", "pm", "s_max", "pes"), 0)
        self.gm_min = self.pm_min = math.inf
        self.max_radius = -math.inf
        self.pes_hist = np.zeros(PES_BINS.size + 1, np.int64)  # last bin: beyond the range
        self.gm_hist = np.zeros(GM_BINS.size + 1, np.int64)
        self.n_gm_inf = 0
        self.worst: list[dict] = []

    def add(self, d: dict) -> None:
        """Add one chunk's per-drive arrays (as :func:`evaluate_chunk` returns them)."""
        s = self.spec
        n = int(d["index"].size)
        if n == 0:
            return
        fl = _failing(d, s)
        ok = ~np.any(np.stack([fl[k] for k in CRITERIA]), axis=0)
        self.n += n
        self.n_pass += int(np.sum(ok))
        if "pes_audio_3sigma_nm" in d:
            with np.errstate(invalid="ignore"):
                pa = ok & (d["pes_audio_3sigma_nm"] <= s.max_pes_nm)
            self.n_pass_audio = (self.n_pass_audio or 0) + int(np.sum(pa))
        for k in CRITERIA:
            self.fails[k] += int(np.sum(fl[k]))
        for k, v in _knife(d, s, KNIFE_EDGE).items():
            self.edge[k] += int(v.size)
        st = np.asarray(d["stable"], bool)
        self.max_radius = max(self.max_radius, float(np.max(d["pole_radius"])))
        if st.any():
            self.gm_min = min(self.gm_min, float(np.nanmin(d["gm_db"][st])))
            self.pm_min = min(self.pm_min, float(np.nanmin(d["pm_deg"][st])))
            pes = d["pes_3sigma_nm"][st]
            self.pes_hist += np.bincount(np.searchsorted(PES_BINS, pes, side="right"),
                                         minlength=PES_BINS.size + 1)[: PES_BINS.size + 1]
            gm = d["gm_db"][st]
            self.n_gm_inf += int(np.sum(np.isinf(gm)))
            gm = gm[np.isfinite(gm)]
            self.gm_hist += np.bincount(np.searchsorted(GM_BINS, gm, side="right"),
                                        minlength=GM_BINS.size + 1)[: GM_BINS.size + 1]
        pes_all = np.where(np.isfinite(d["pes_3sigma_nm"]), d["pes_3sigma_nm"], np.inf)
        for j in np.argsort(-pes_all, kind="stable")[: self.n_worst]:
            self.worst.append(_row(d, int(j)))
        self.worst.sort(key=lambda r: (-_inf_if_nan(r["pes_3sigma_nm"]), r["index"]))
        del self.worst[self.n_worst:]

    def percentile_pes(self, q: float) -> float | None:
        """The ``q``-th percentile of the stable drives' PES 3σ, to the bin width (upper bin edge)."""
        tot = int(self.pes_hist.sum())
        if tot == 0:
            return None
        c = np.cumsum(self.pes_hist)
        j = int(np.searchsorted(c, q / 100.0 * tot))
        return float(PES_BINS[min(j, PES_BINS.size - 1)]) if j < PES_BINS.size else math.inf


def _inf_if_nan(x: float) -> float:
    return math.inf if not math.isfinite(x) else x


def _row(d: dict, j: int) -> dict:
    return {k: (bool(d[k][j]) if k == "stable" else (int(d[k][j]) if k == "index" else float(d[k][j])))
            for k in d}


def _knife(d: dict, s: YieldSpec, tol: float) -> dict:
    with np.errstate(invalid="ignore"):
        near = {"radius": np.abs(d["pole_radius"] - 1.0) <= tol,
                "gm": np.abs(d["gm_db"] - s.gm_db) <= tol * max(1.0, abs(s.gm_db)),
                "pm": np.abs(d["pm_deg"] - s.pm_deg) <= tol * max(1.0, abs(s.pm_deg)),
                "s_max": np.abs(d["s_peak_db"] - s.max_s_db) <= tol * max(1.0, abs(s.max_s_db)),
                "pes": np.abs(d["pes_3sigma_nm"] - s.max_pes_nm) <= tol * s.max_pes_nm}
    return {k: np.flatnonzero(v) for k, v in near.items()}


def _yield_block(n: int, n_pass: int, fails: dict, n_pass_audio: int | None) -> dict:
    """The statistics part of a summary: yields with their Wilson 95 % intervals."""
    ci = wilson_interval(n_pass, n)
    out = {"n_drives": n, "yield_pct": 100.0 * n_pass / n, "ci95_pct": _pct(ci),
           "pass_fraction": n_pass / n, "pass_fraction_ci95": list(ci),
           "failures": dict(fails),
           "failure_pct": {k: 100.0 * v / n for k, v in fails.items()},
           "failure_ci95_pct": {k: _pct(wilson_interval(v, n)) for k, v in fails.items()}}
    if n_pass_audio is not None:
        out["audio_yield_pct"] = 100.0 * n_pass_audio / n
        out["audio_ci95_pct"] = _pct(wilson_interval(n_pass_audio, n))
    return out


@dataclass
class YieldResult:
    """Per-drive results of a lot (arrays in drive order), the spec, and run facts.

    ``data`` is ``None`` for a streamed run (``python -m hddlib yield``, :func:`run_yield` with
    ``sink``): then ``tally`` (a :class:`LotTally`) carries the counts, and :meth:`summary` and
    :meth:`fig_histogram` are computed from it (PES percentiles to 0.1 nm).
    """

    data: dict | None
    spec: YieldSpec
    seed: int
    seconds: float
    workers: Any
    chunk: int
    meta: dict = field(default_factory=dict)
    tally: LotTally | None = None

    @property
    def n(self) -> int:
        """Drives in the lot."""
        return int(self.data["index"].size) if self.data is not None else self.tally.n

    def _need_data(self, what: str) -> dict:
        if self.data is None:
            raise ValueError(f"YieldResult.{what}() needs per-drive data, and this result was streamed "
                             "(python -m hddlib yield, run_yield(sink=...)); its per-drive table is drives.csv")
        return self.data

    def failing(self) -> dict:
        """Criterion (:data:`CRITERIA`) -> boolean array of the drives that fail it."""
        return _failing(self._need_data("failing"), self.spec)

    def passed(self) -> np.ndarray:
        """Drives that meet the spec: stable, GM, PM, ``|S|`` peak and PES 3σ within their limits."""
        fl = self.failing()
        return ~np.any(np.stack([fl[k] for k in CRITERIA]), axis=0)

    def passed_audio(self) -> np.ndarray | None:
        """Drives that pass the spec with the audio vibration added (``None`` if not evaluated)."""
        d, s = self._need_data("passed_audio"), self.spec
        if "pes_audio_3sigma_nm" not in d:
            return None
        with np.errstate(invalid="ignore"):
            return self.passed() & (d["pes_audio_3sigma_nm"] <= s.max_pes_nm)

    def ci95(self) -> dict:
        """Wilson 95 % intervals (fractions): ``pass_fraction``, ``audio_pass_fraction`` (if the
        audio condition was evaluated) and, per criterion, the failure rate."""
        t = self._as_tally()
        out = {"pass_fraction": wilson_interval(t.n_pass, t.n)}
        if t.n_pass_audio is not None:
            out["audio_pass_fraction"] = wilson_interval(t.n_pass_audio, t.n)
        out["failures"] = {k: wilson_interval(v, t.n) for k, v in t.fails.items()}
        return out

    def audio_summary(self) -> dict | None:
        """Pass fraction (with its Wilson 95 % interval) and PES 3σ median / 99th percentile under
        the audio condition, or ``None`` if it was not evaluated (or the result was streamed)."""
        if self.data is None:
            return None
        p = self.passed_audio()
        if p is None:
            return None
        d = self.data
        v = d["pes_audio_3sigma_nm"][d["stable"]]
        k = int(np.sum(p))
        return {"pass_fraction": float(np.mean(p)), "yield_pct": 100.0 * k / p.size,
                "ci95_pct": _pct(wilson_interval(k, p.size)),
                "pes_3sigma_nm": {"median": float(np.median(v)) if v.size else None,
                                  "p99": float(np.percentile(v, 99)) if v.size else None}}

    def knife_edge(self, tol: float = None) -> dict:
        """Drives whose verdict a rounding error could flip: criterion -> indices of the drives
        within ``tol`` (default :data:`KNIFE_EDGE`, relative) of its limit: closed-loop pole radius
        within ``tol`` of 1, GM, PM, ``|S|`` peak or PES 3σ within ``tol`` of the spec. Their
        counts go with every yield printed, so that a count that differs on another machine is
        named."""
        tol = KNIFE_EDGE if tol is None else float(tol)
        return _knife(self._need_data("knife_edge"), self.spec, tol)

    def _as_tally(self) -> LotTally:
        if self.data is None:
            return self.tally
        t = LotTally(self.spec)
        t.add(self.data)
        return t

    def summary(self, n_worst: int = 5) -> dict:
        """JSON-ready summary (``json.dumps(hddlib.reproduce.encode_tree(s), allow_nan=False)``).

        Keys: ``n_drives`` (also ``drives``), ``yield_pct`` and ``ci95_pct`` (Wilson 95 %, in %),
        ``pass_fraction`` and ``pass_fraction_ci95``, ``failures`` (count per criterion of
        :data:`CRITERIA`; a stable drive can fail several), ``failure_pct`` and
        ``failure_ci95_pct``, ``audio_yield_pct`` / ``audio_ci95_pct`` when the audio condition
        was evaluated, ``knife_edge`` counts, PES 3σ median and 99th percentile, smallest GM and
        PM, largest pole radius, the ``n_worst`` drives of largest PES, ``seconds``,
        ``drives_per_second``, ``workers``, ``chunk``, ``spec`` and ``meta``."""
        d, s = self.data, self.spec
        if d is None:
            t = self.tally
            pes = {"median": t.percentile_pes(50), "p99": t.percentile_pes(99), "resolution_nm": 0.1}
        else:
            t = LotTally(s, n_worst)
            t.add(d)
            ok = d["stable"]
            pes = {"median": float(np.median(d["pes_3sigma_nm"][ok])) if ok.any() else None,
                   "p99": float(np.percentile(d["pes_3sigma_nm"][ok], 99)) if ok.any() else None}
        some = t.n - t.fails["unstable"] > 0
        out = {"drives": t.n, **_yield_block(t.n, t.n_pass, t.fails, t.n_pass_audio),
               "seed": self.seed, "spec": asdict(s) | {"max_pes_nm": s.max_pes_nm},
               "knife_edge": dict(t.edge), "pes_3sigma_nm": pes,
               "gm_db_min": t.gm_min if some else None, "pm_deg_min": t.pm_min if some else None,
               "max_pole_radius": t.max_radius, "worst_drives": t.worst[:n_worst],
               "audio_condition": self.audio_summary(),
               "seconds": self.seconds, "drives_per_second": t.n / self.seconds if self.seconds else None,
               "workers": self.workers, "chunk": self.chunk, "meta": self.meta}
        return out

    def fig_histogram(self):
        """Histograms of the PES 3σ and the gain margin over the lot, with the spec limits."""
        import matplotlib.pyplot as plt

        from .plotting import COLORS, use_style

        use_style()
        s = self.spec
        t = self._as_tally()
        fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.4))
        w = np.diff(PES_BINS)
        axes[0].bar(PES_BINS[:-1], t.pes_hist[1:PES_BINS.size], width=w, align="edge", color=COLORS["blue"])
        axes[0].axvline(s.max_pes_nm, color=COLORS["red"], ls="--", label=f"spec {s.max_pes_nm:.3g} nm")
        axes[0].set_xlabel("PES 3σ [nm]")
        nz = np.flatnonzero(t.pes_hist[1:PES_BINS.size])
        if nz.size:
            axes[0].set_xlim(PES_BINS[max(nz[0] - 5, 0)], max(PES_BINS[min(nz[-1] + 6, PES_BINS.size - 1)],
                                                               1.05 * s.max_pes_nm))
        g = t.gm_hist[1:GM_BINS.size]
        axes[1].bar(GM_BINS[:-1], g, width=np.diff(GM_BINS), align="edge", color=COLORS["green"])
        nz = np.flatnonzero(g)
        if nz.size:
            axes[1].set_xlim(min(GM_BINS[max(nz[0] - 5, 0)], s.gm_db - 1), GM_BINS[min(nz[-1] + 6, GM_BINS.size - 1)])
        axes[1].axvline(s.gm_db, color=COLORS["red"], ls="--", label=f"spec {s.gm_db:.3g} dB")
        axes[1].set_xlabel("gain margin [dB]" + (f" ({t.n_gm_inf} drives with GM = inf not shown)"
                                                  if t.n_gm_inf else ""))
        for ax in axes:
            ax.set_ylabel("drives")
            ax.legend(loc="upper right", fontsize=8)
        lo, hi = wilson_interval(t.n_pass, t.n)
        fig.suptitle(f"{t.n} drives, yield {100 * t.n_pass / t.n:.3g} % (95 % CI {100 * lo:.3g}–{100 * hi:.3g})",
                     fontsize=10)
        fig.tight_layout()
        return fig


def _check_count(x: Any, name: str, minimum: int) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {x!r}")
    return int(x)


def _check_not_bootstrapping(who: str = "run_yield") -> None:
    """:class:`BootstrapError` when called while this process, a spawned child, is still importing
    its parent's main script (``multiprocessing``'s bootstrapping phase, when the script's top-level
    code runs again as ``__mp_main__``). Not in a child that has started (e.g. a part of
    ``python -m hddlib reproduce --workers 2``, which may start a local cluster itself)."""
    import multiprocessing

    if getattr(multiprocessing.current_process(), "_inheriting", False):
        raise BootstrapError(
            f"hddlib.production.{who}() was called while a new worker process was importing the main "
            "script: local Dask workers are started by re-importing that script, so the script must "
            'run its work under the guard `if __name__ == "__main__":` (see help(hddlib.production)); '
            "or use workers=0 or a running scheduler (scheduler=...)")


def _check_timeout(t: Any) -> float:
    if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)) or not (
            math.isfinite(t) and t > 0):
        raise ValueError(f"connect_timeout must be a positive finite number of seconds, got {t!r}")
    return float(t)


def _check_scheduler(scheduler: Any) -> str | None:
    if scheduler is None:
        return None
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise ValueError(f"scheduler must be an address such as tcp://HOST:8786, got {scheduler!r}")
    return scheduler.strip()


_HOW_TO_START = ("start one with `dask scheduler` (it prints its address, tcp://HOST:8786) and its workers "
                 "with `dask worker tcp://HOST:8786`, or run without a scheduler address for a local cluster")


@contextmanager
def _cluster(workers: int, scheduler: str | None, timeout: float) -> Iterator[Any]:
    """A Dask client on a new local cluster of ``workers`` processes or on the scheduler at
    ``scheduler``; ``None`` for ``workers == 0`` without a scheduler (run in this process).
    :class:`ClusterError` in one line if the cluster cannot be started or reached."""
    if scheduler is None and workers == 0:
        yield None
        return
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler is None:
        try:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
        except BootstrapError:
            raise
        except Exception as exc:
            raise ClusterError(
                f"could not start a local Dask cluster of {workers} worker process(es) ({_short(exc)}); "
                'if this runs from a script, is the work under `if __name__ == "__main__":`? '
                "(the workers re-import the script); workers=0 runs without Dask") from None
        try:
            client = Client(cluster, timeout=timeout)
        except BaseException:
            cluster.close()
            raise
    else:
        try:
            client = Client(scheduler, timeout=timeout)
        except ValueError as exc:
            raise ValueError(f"scheduler address {scheduler!r} is not valid ({_short(exc)}); "
                             "give it as tcp://HOST:PORT") from None
        except OSError as exc:  # also TimeoutError
            raise ClusterError(f"no Dask scheduler answered at {scheduler} within {timeout:g} s "
                               f"({_short(exc)}); {_HOW_TO_START}") from None
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _short(exc: BaseException, limit: int = 300) -> str:
    text = " ".join(f"{type(exc).__name__}: {exc}".split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _run_chunks(cds: dict, n: int, ch: int, seed: int, spread: Any, client: Any, show: bool) -> tuple[dict, float]:
    """Every chunk of the lot as one task evaluating every controller of ``cds`` on ``client``
    (``None``: in this process); returns name -> concatenated arrays, and the wall-clock seconds."""
    bounds = [(a, min(a + ch, n)) for a in range(0, n, ch)]
    t0 = time.perf_counter()
    if client is None:
        parts = [evaluate_chunk(a, b, seed, cds, spread) for a, b in bounds]
    else:
        from concurrent.futures import CancelledError

        from dask.distributed import KilledWorker
        from dask.distributed import progress as dask_progress

        try:
            cdf = client.scatter(cds, broadcast=True)
            futs = [client.submit(evaluate_chunk, a, b, seed, cdf, spread, pure=False) for a, b in bounds]
            if show:
                dask_progress(futs)
            parts = client.gather(futs)
        except (CancelledError, KilledWorker, OSError) as exc:  # OSError: the scheduler went away
            raise ClusterError(
                f"the Dask workers were lost before the lot of {n} drives was done ({_short(exc)}): the "
                "workers died or were stopped; on a local cluster this is usually memory (try a smaller "
                "chunk or fewer workers), with a scheduler check that its `dask worker` processes run") from None
    seconds = time.perf_counter() - t0
    out = {k: {q: np.concatenate([p[k][q] for p in parts]) for q in parts[0][k]} for k in cds}
    return out, seconds


#: Relative distance to a limit below which a drive's verdict is a knife edge (closed-loop radius
#: 1 ± 1e-6, a margin at its spec ± 1e-6): rounding on another machine or BLAS kernel could flip it.
KNIFE_EDGE = 1e-6


def _check_run_args(n_drives, chunk, workers, seed, spec, dask: bool = True) -> tuple:
    n = _check_count(n_drives, "n_drives", 1)
    ch = _check_count(chunk, "chunk", 1)
    w = _check_count(workers, "workers", 0)
    if not isinstance(spec, YieldSpec):
        raise TypeError(f"spec must be a YieldSpec, got {type(spec).__name__}")
    if n > MAX_DRIVES:
        raise ValueError(f"n_drives must be at most {MAX_DRIVES:_} (got {n:_}): every drive's results are "
                         "gathered into this process and every task submitted at once (see 'Limits' in "
                         "help(hddlib.production)); evaluate a larger study as several lots")
    tasks = -(-n // ch)
    if dask and tasks > MAX_TASKS:
        raise ValueError(f"chunk={ch} makes {tasks:_} Dask tasks for {n:_} drives, more than the {MAX_TASKS:_} "
                         f"submitted at once; use chunk >= {-(-n // MAX_TASKS)}")
    return n, ch, w, _check_count(seed, "seed", 0)


def run_yield(n_drives: int, controller: Any = None, seed: int = 2027, chunk: int = 100, workers: int = 2,
              scheduler: str | None = None, spec: YieldSpec = DEFAULT_SPEC, spread: Any = None,
              progress: bool | None = None, connect_timeout: float = CONNECT_TIMEOUT) -> YieldResult:
    """Evaluate a lot of ``n_drives`` drives (module docstring) and return a :class:`YieldResult`.

    ``workers``: worker processes of a local Dask cluster (0: run in this process);
    ``scheduler``: address of an existing Dask scheduler (then ``workers`` is ignored);
    ``connect_timeout``: seconds to wait for that scheduler; ``chunk``: drives per task;
    ``progress``: show Dask's progress bar (default: for lots over 5000 drives).
    The results do not depend on ``chunk``, ``workers`` or ``scheduler``.

    From a script, with local workers, keep the call under the ``__main__`` guard (the workers
    re-import the script)::

        if __name__ == "__main__":
            lot = run_yield(2000, workers=2)

    Raises ``ValueError`` for a non-positive ``n_drives`` or ``chunk``, a negative ``workers``, a
    lot over :data:`MAX_DRIVES` drives or :data:`MAX_TASKS` tasks, or a bad ``spec``,
    ``scheduler`` or ``connect_timeout``; :class:`ClusterError` when the cluster cannot be started
    or reached, or loses its workers; :class:`BootstrapError` when called while a local worker
    process imports an unguarded script.
    """
    return run_lot({"_": controller}, n_drives, seed, chunk, workers, scheduler, spec, spread, progress,
                   connect_timeout=connect_timeout)["_"]


def run_lot(controllers: dict, n_drives: int, seed: int = 2027, chunk: int = 100, workers: int = 2,
            scheduler: str | None = None, spec: YieldSpec = DEFAULT_SPEC, spread: Any = None,
            progress: bool | None = None, prepared: dict | None = None,
            connect_timeout: float = CONNECT_TIMEOUT) -> dict:
    """Several controllers on the same lot in one run: name -> :class:`YieldResult`.

    ``controllers``: name -> controller (``None``: the hardware baseline), or pass ``prepared``
    (name -> :class:`ControllerData`, e.g. with a disturbance added to ``psd``) instead. Each task
    draws its chunk of drives once and evaluates every controller on it (:func:`evaluate_chunk`),
    so the lot is drawn once per run, not once per controller. Each result's ``seconds`` is the
    run's wall-clock time divided by the number of controllers. Other arguments as
    :func:`run_yield`; the results do not depend on ``chunk``, ``workers`` or ``scheduler``."""
    scheduler = _check_scheduler(scheduler)
    timeout = _check_timeout(connect_timeout)
    n, ch, w, seed = _check_run_args(n_drives, chunk, workers, seed, spec,
                                     dask=scheduler is not None or workers != 0)
    if prepared is None:
        if not isinstance(controllers, dict) or not controllers:
            raise ValueError("controllers must be a non-empty dict name -> controller")
    elif not isinstance(prepared, dict) or not prepared:
        raise ValueError("prepared must be a non-empty dict name -> ControllerData")
    if scheduler is None and w > 0:
        _check_not_bootstrapping()
    with _cluster(0 if scheduler is not None else w, scheduler, timeout) as client:  # before the slow part
        if prepared is None:
            prepared = {k: prepare_controller(c) for k, c in controllers.items()}
        show = (n * len(prepared) > 5000) if progress is None else bool(progress)
        data, seconds = _run_chunks(prepared, n, ch, seed, spread, client, show)
    wk = scheduler if scheduler is not None else w
    return {k: YieldResult(data[k], spec, seed, seconds / len(prepared), wk, ch, prepared[k].meta)
            for k in prepared}


# ---------------------------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------------------------
def add_cli(subparsers: Any) -> None:
    """Add the ``yield`` subcommand to an argparse subparsers object (used by ``python -m hddlib``)."""
    y = subparsers.add_parser("yield", help="production-lot yield of the baseline controller on Dask")
    y.add_argument("--drives", type=int, required=True,
                   help=f"number of drives in the lot (1 to {MAX_DRIVES:_}: the results are held in memory)")
    g = y.add_mutually_exclusive_group()
    # default None, not 2: an explicit --workers (even 2) with --scheduler is refused by the group
    g.add_argument("--workers", type=int, default=None, help="local Dask worker processes (default 2; 0: no Dask)")
    g.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler (tcp://HOST:PORT)")
    y.add_argument("--connect-timeout", type=float, default=CONNECT_TIMEOUT,
                   help=f"seconds to wait for --scheduler (default {CONNECT_TIMEOUT:g})")
    y.add_argument("--chunk", type=int, default=100, help="drives per task (default 100)")
    y.add_argument("--seed", type=int, default=2027, help="seed of the lot (default 2027)")
    y.add_argument("--out", default="yield-out", help="output directory (default: yield-out)")


#: The files ``python -m hddlib yield`` writes into ``--out``.
YIELD_FILES = ("yield_hist.png", "yield_summary.json")


def cli_main(args: Any) -> int:
    """Run the ``yield`` subcommand; returns the exit code: 2 for bad arguments (checked, with
    ``--out``, before any work), 1 when the cluster cannot be reached or fails or the outputs
    cannot be written, 130 on Ctrl-C; one line on stderr for each."""
    import sys

    from . import _atomic
    from .reproduce import encode_tree

    def fail(msg: Any, code: int = 2) -> int:
        print(f"python -m hddlib yield: error: {msg}", file=sys.stderr)
        return code

    workers, scheduler = getattr(args, "workers", None), getattr(args, "scheduler", None)
    if workers is not None and scheduler is not None:
        return fail("--workers and --scheduler exclude each other: the workers are the scheduler's")
    try:
        scheduler = _check_scheduler(scheduler)
        timeout = _check_timeout(getattr(args, "connect_timeout", CONNECT_TIMEOUT))
        w = 0 if scheduler is not None else (2 if workers is None else workers)
        n, ch, w, seed = _check_run_args(args.drives, args.chunk, w, args.seed, DEFAULT_SPEC,
                                         dask=scheduler is not None or w != 0)
        if not args.out:
            raise ValueError("--out must name a directory, got an empty string")
        out = _atomic.check_out_dir(Path(args.out), YIELD_FILES)
    except (ValueError, TypeError) as err:
        return fail(err)
    try:
        res = run_yield(n, seed=seed, chunk=ch, workers=w, scheduler=scheduler, progress=True,
                        connect_timeout=timeout)
    except (ValueError, TypeError) as err:
        return fail(err)
    except ClusterError as err:
        return fail(err, 1)
    except KeyboardInterrupt:
        print(f"python -m hddlib yield: interrupted; nothing written to {out}", file=sys.stderr)
        return 130
    import matplotlib

    matplotlib.use("Agg")
    summ = res.summary()
    text = json.dumps(encode_tree(summ), indent=1, allow_nan=False)
    fig = res.fig_histogram()
    try:
        _atomic.write_together(out, {"yield_hist.png": lambda p: fig.savefig(p, dpi=110, format="png"),
                                     "yield_summary.json": lambda p: p.write_text(text)})
    except OSError as err:
        return fail(f"could not write {' and '.join(YIELD_FILES)} to {out} ({err}); the previous files, "
                    "if any, are unchanged", 1)
    finally:
        from matplotlib.figure import Figure

        if isinstance(fig, Figure):
            import matplotlib.pyplot as plt

            plt.close(fig)
    print(f"{summ['drives']} drives, pass fraction {summ['pass_fraction']:.4g}, "
          f"{summ['drives_per_second']:.3g} drives/s; written to {out}")
    return 0
