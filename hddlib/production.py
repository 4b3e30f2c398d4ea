"""Production yield: a lot of drives from the population model, evaluated in parallel on Dask.

A factory ships one servo controller for every drive of a production line. This module draws a
**production lot** of ``N`` drives from the population model of :mod:`hddlib.hardware.population`
(the IEEJ benchmark's modal models with unit-to-unit spread, :data:`~hddlib.hardware.DEFAULT_SPREAD`)
and checks, for each drive and one given controller,

* closed-loop stability (the largest closed-loop eigenvalue modulus, from the state-space loop);
* the gain and phase margins of the dual-stage open loop ``L = 1/S - 1`` and the peak of ``|S|``,
  **exact** (to ~1e-9 dB / deg, tested against :func:`hddlib.lti.margins` and
  :func:`hddlib.lti.peak_gain`): crossovers and peaks are located on a log grid of
  :data:`N_MARGIN` points from 1 Hz to Nyquist *plus*, per drive, the angles of its closed-loop
  poles near the unit circle (a peak of ``|S|`` narrower than the grid is a lightly damped
  closed-loop pole and is sampled at its top), then refined on the closed-form response
  (Illinois root finding for ``|L| = 1`` and ``Im L = 0``, golden section for ``max |S|``; see
  :func:`evaluate_chunk`);
* the PES 3σ under the full disturbance set of the drive (:func:`hddlib.hardware.levels.drive_disturbances`:
  fan-induced vibration and RRO at the head, rotational vibration at the VCM input, sensor noise),
  predicted in the frequency domain, ``3 (∫ Σ_i |H_i|^2 Φ_i df)^{1/2}`` (the expected 3σ of a long
  record; see the hardware chapter's definition of the PES 3σ), on an 8 Hz grid dense at the fan
  modes;

and reports the fraction of drives that meet a stated :class:`YieldSpec` (stable, GM ≥ 4 dB,
PM ≥ 30°, ``|S|`` ≤ 6 dB, PES 3σ ≤ 20 % of the 52.7 nm track pitch) as statistics: every yield
and failure rate with its Wilson 95 % interval (:func:`wilson_interval`), and two controllers
compared drive by drive on the same lot by McNemar's exact test (:func:`paired_comparison`).

The lot is not the design data: drive ``i`` is drawn from its own generator
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i,)))`` — child ``i`` of one
``SeedSequence(seed)`` — so the lot is the same whatever the chunking or the number of workers
(tested bit for bit), and no design chapter's drive (``dual_stage_sets(seed=...)``) is in it.

Parallel evaluation: the lot is cut into chunks of drives; each chunk is one task that evaluates
its drives **vectorised** (modal ZOH responses in closed form by compiled loops, batched
closed-loop eigenvalues of the loop with the controller's minimal part, its hidden modes added
once per controller; the controller at any point by :class:`hddlib.lti.PointResponse`, the
package's one state-space evaluator compiled per point). Tasks run on ``dask.distributed``: a ``distributed.LocalCluster`` of
worker processes on this machine by default, or an existing cluster given by its scheduler
address, so a lot of 10^5-10^6 drives runs on as many machines as the user has; ``workers=0``
runs the chunks in this process. At most a few tasks per worker are in flight and their results
are taken in drive order, so a streamed run (``sink``) holds a few chunks whatever its size.

Controllers: any object with discrete-time ``Kv``, ``Km`` (python-control, ``dt = Ts``) in the
sensitivity-decoupling structure (Bagherieh & Horowitz Fig. 3): ``u_m = K_m e``,
``u_v = K_v (e + Ĝ_m u_m)``, with optional ``pzt_model`` (``Ĝ_m``, default ``z^-1``) and the
multirate filters ``fm_vcm``, ``fm_pzt`` at ``Ts/multirate`` of
:class:`~hddlib.hardware.baseline.BaselineController` (``None``: single-rate ZOH); or any object
with a ready composite ``kbar`` (``e -> [u_v, u_m]``, one input, two outputs), such as
:class:`hddlib.experiments.capstone.ShippedController` or a controller file read by
``hddlib.controller_store.load_controller``. The default is the hardware chapter's baseline.

Example (the capstone chapter), as a script: the local Dask workers are processes started by
re-importing the script, so the work must be under the ``__main__`` guard (without it, each worker
would start the lot again; :func:`run_yield` then stops with :class:`BootstrapError`)::

    from hddlib import production
    from hddlib.figures.production import plot_histogram

    if __name__ == "__main__":
        lot = production.run_yield(2000, workers=2)          # baseline controller
        s = lot.summary()
        print(s["yield_pct"], s["ci95_pct"])
        fig = plot_histogram(lot)

Command line: ``python -m hddlib yield --drives N [--controller NAME|FILE] [--workers W |
--scheduler ADDRESS] [--audio] --out DIR`` streams the lot and writes ``drives.csv`` (one row a
drive: index, stable, pole radius, GM, PM, ``|S|`` peak, PES 3σ, the criteria it fails),
``yield_summary.json`` (strict JSON: non-finite numbers such as the margins of an unstable drive
are the strings ``"nan"``, ``"inf"``, ``"-inf"``, as in the book's ``metrics.json``;
``hddlib.strict_json.decode_number`` reads them) and ``yield_hist.png``, with a progress bar on
stderr; see :func:`hddlib.yield_cli.cli_main` (the command is the layer above this module). Its arguments, the controller and ``--out`` are checked before any
drive is evaluated; the files are written into a temporary directory and moved into place
together. With ``--scheduler``, ``--connect-timeout`` (default 10 s) bounds the wait for the
scheduler; ``--workers`` cannot be given with it. Capstone controllers by name
(:data:`hddlib.yield_cli.CONTROLLER_NAMES`) are designed once and cached
(:func:`hddlib.yield_cli.resolve_controller`).

Limits: a lot has at most :data:`MAX_DRIVES` drives and a run at most :data:`MAX_TASKS` Dask
tasks (``ceil(N / chunk)``); a run without ``sink`` (:func:`run_lot`) gathers every drive's
results into this process (about 100 bytes per drive and controller); a streamed run
(:func:`run_yield` with ``sink``, the command line) holds a few chunks. Larger studies: several
lots (seeds), or :func:`evaluate_chunk` over ranges of drives.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable
    from typing import Protocol, TypeAlias

    import control
    from dask.distributed import Client

    from .hardware.baseline import BaselineController
    from .hardware.models import DualStagePlant
    from .hardware.population import Spread
    from .lti import PointResponse

    class DecouplingController(Protocol):
        """A controller of the sensitivity-decoupling structure (module docstring): discrete ``Kv``,
        ``Km``; ``pzt_model``, ``fm_vcm``, ``fm_pzt``, ``multirate`` optional (read by ``getattr``)."""

        @property
        def Kv(self) -> control.LTI: ...

        @property
        def Km(self) -> control.LTI: ...

    class CompositeController(Protocol):
        """A controller with a ready composite ``kbar`` (``e -> [u_v, u_m]``, one input, two outputs)."""

        @property
        def kbar(self) -> control.LTI: ...

    #: A controller as :func:`controller_parts` takes it (module docstring, "Controllers").
    ControllerLike: TypeAlias = "DecouplingController | CompositeController"
    #: A sink of a streamed run: ``sink(start, stop, arrays)`` per chunk, in drive order.
    Sink: TypeAlias = Callable[[int, int, dict], object]

__all__ = [
    "YieldSpec",
    "DEFAULT_SPEC",
    "YieldResult",
    "LotHistogram",
    "LotTally",
    "YieldIntervals",
    "CRITERIA",
    "wilson_interval",
    "PairedComparison",
    "paired_comparison",
    "ControllerData",
    "prepare_controller",
    "ControllerParts",
    "controller_parts",
    "draw_lot",
    "evaluate_chunk",
    "evaluate_plants",
    "DriveEvaluation",
    "evaluate_drive",
    "run_yield",
    "run_lot",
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

    Attributes
    ----------
    gm_db, pm_deg : float
        Smallest gain (dB, default 4) and phase (deg, default 30) margins of the dual-stage open
        loop ``L = 1/S - 1``: the upper gain margin and the phase margin of the gain crossover of
        smallest ``|PM|``, as :func:`evaluate_chunk` computes them (exact).
    pes_fraction : float
        Largest PES 3σ as a fraction of the track pitch (default 20 % of 52.7 nm = 10.5 nm,
        :attr:`max_pes_nm`; the IEEJ benchmark's example controllers reach 13 %).
    max_s_db : float
        Largest peak of the dual-stage sensitivity ``|S|`` (dB), default 6 dB: the common HDD and
        servo robustness rule ``||S||_inf <= 2`` (modulus margin ``min |1 + L| >= 0.5``). It
        keeps the Nyquist curve of the loop out of the disc of radius 0.5 about ``-1``, which
        bounds the distance to ``-1`` in every direction at once (GM and PM do it only along two
        rays): it implies GM >= 20 log10(2) = 6.02 dB and PM >= 2 asin(1/4) = 28.96 deg, and it
        caps the amplification of disturbances between crossover and the resonances (the
        waterbed), which the GM/PM pair does not.

    Notes
    -----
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

    Made by :func:`prepare_controller`.

    Attributes
    ----------
    Ts : float
        Sampling time of the controller, s.
    multirate : int
        Factor of the multirate hold (1: single-rate ZOH, no filter).
    kbar : tuple of ndarray
        ``(A, B, C, D)`` of the composite controller ``e -> [u_v, u_m]`` (one input, two
        outputs) at ``Ts``.
    fm : dict
        ``"vcm"``, ``"pzt"`` -> ``(A, B, C, D)`` of that actuator's multirate filter at
        ``Ts/multirate``, or ``None``.
    f : ndarray
        Every line the responses are evaluated on, Hz, in three consecutive parts (not one
        increasing grid): the margin grid (``n_margin`` log-spaced lines from 1 Hz to 0.99995
        Nyquist), the PES grid (``n_pes`` lines: every 8 Hz, dense at the fan modes) and the RRO
        harmonics ``rro_f``.
    n_margin : int
        Lines of the margin grid, ``f[:n_margin]``.
    n_pes : int
        Lines of the PES grid, ``f[n_margin:n_margin + n_pes]``.
    resp : dict
        Complex responses on ``f``: ``"kvbar"`` and ``"km"``, the two outputs of ``kbar``
        (``Kv (1 + Ĝ_m Km)`` and ``Km`` for a sensitivity-decoupling controller); per actuator
        ``act`` and multirate branch ``b``, ``"{act}_branch{b}"``, the filter times the hold
        divided by ``multirate`` at the image ``f - b/Ts``, and ``"z_{b}"``, the fast-rate
        ``z = exp(j 2 pi (f - b/Ts) Ts/multirate)`` they are taken at.
    psd : dict
        One-sided disturbance spectra on the PES grid (:func:`hddlib.hardware.levels.drive_disturbances`):
        ``"fan"`` (fan-induced vibration at the head, nm²/Hz), ``"rv"`` (rotational vibration at
        the VCM input, (VCM input units)²/Hz), ``"noise"`` (sensor noise, nm²/Hz); an optional
        ``"audio"`` entry (at the head, nm²/Hz) makes :func:`evaluate_chunk` also return
        ``pes_audio_3sigma_nm``, the PES 3σ with that spectrum added.
    rro_powers : ndarray
        Power ``A_k^2 / 2`` of each RRO harmonic of the drive's disturbance set below 0.99995
        Nyquist, nm².
    rro_f : ndarray
        Their frequencies, Hz (the last part of ``f``).
    meta : dict
        ``"controller"`` (the controller's class name) and ``"design"`` (its ``design`` dict,
        values as strings).
    kpoint : hddlib.lti.PointResponse
        The controller ``kbar`` as a :class:`hddlib.lti.PointResponse`, for its response at any
        points (the refinements of :func:`evaluate_chunk`).
    fpoint : dict
        ``"vcm"``, ``"pzt"`` -> that actuator's multirate filter as a
        :class:`hddlib.lti.PointResponse` at ``Ts/multirate``, or ``None`` (no filter, or
        ``multirate`` 1).
    kmin : tuple of ndarray or None
        ``(A, B, C, D)`` of the minimal part of ``kbar`` (``_minimal_part``; ``kbar`` itself
        when nothing is removed), from which the closed-loop poles are computed; ``None`` for a
        ``ControllerData`` made by hand (then ``kbar`` is used).
    hidden : ndarray or None
        Eigenvalues of the hidden modes of ``kbar`` (complex, possibly empty): closed-loop poles
        of every drive, added to those of the loop with ``kmin``.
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
    kpoint: PointResponse | None = None
    fpoint: dict = field(default_factory=dict)
    kmin: tuple[np.ndarray, ...] | None = None
    hidden: np.ndarray | None = None


def _grids(Ts: float, n_margin: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    from .hardware.disturbances import IEEJ_FAN_MODES

    fn = 0.5 / Ts
    fm = np.geomspace(1.0, 0.99995 * fn, int(n_margin))
    lin = np.arange(1.0, 0.99995 * fn, 8.0)
    dense = [np.linspace(f0 * (1 - 12 * z), f0 * (1 + 12 * z), 121) for _, f0, z in IEEJ_FAN_MODES]
    fp = np.unique(np.concatenate([lin] + dense))
    return fm, fp


def _ss_mats(sys) -> tuple:
    return tuple(np.atleast_2d(np.asarray(m, dtype=float)) for m in (sys.A, sys.B, sys.C, sys.D))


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


#: Rank decisions of ``_minimal_part``: a Krylov direction whose component orthogonal to the
#: basis is at most ``HIDDEN_RTOL`` of its norm is in the span. The reduction is made only with a
#: clear gap: every accepted component at least ``HIDDEN_ACCEPT`` (a smaller one would carry the
#: rounding of its own normalisation into the next directions) and every rejected one at most
#: ``HIDDEN_REJECT`` (the size of the coupling that is neglected); otherwise nothing is removed.
HIDDEN_RTOL, HIDDEN_ACCEPT, HIDDEN_REJECT = 1e-10, 1e-6, 1e-12


def _krylov_basis(A: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Orthonormal basis of the Krylov space of ``A`` from the columns of ``starts`` (Arnoldi with
    the Gram-Schmidt step twice); returns ``(V, smallest accepted, largest rejected)`` relative
    components (see :data:`HIDDEN_RTOL`)."""
    n = A.shape[0]
    V = np.zeros((n, 0))
    acc, rej = np.inf, 0.0
    todo = [c for c in np.asarray(starts, float).T]
    while todo:
        w = todo.pop(0)
        nw0 = float(np.linalg.norm(w))
        if nw0 == 0.0:
            continue
        for _ in range(2):
            w = w - V @ (V.T @ w)
        rel = float(np.linalg.norm(w)) / nw0
        if rel > HIDDEN_RTOL and V.shape[1] < n:
            V = np.hstack([V, (w / (rel * nw0))[:, None]])
            acc = min(acc, rel)
            todo.append(A @ V[:, -1])
        else:
            rej = max(rej, rel)
    return V, acc, rej


def _minimal_part(kbar: tuple) -> tuple[tuple, np.ndarray]:
    """The controllable and observable part of ``kbar`` and the eigenvalues of its other modes.

    A composite ``e -> [u_v, u_m]`` of two blocks with a common denominator (the data-driven
    designs: ``K = X / Y`` with one ``Y``) realises that denominator twice; one copy is not
    controllable from ``e`` (51 states, 25 of them minimal, for the capstone's design). A hidden
    mode of the controller is a closed-loop pole of every drive (feedback through ``e`` and
    ``[u_v, u_m]`` does not reach it), so the closed-loop poles are those of the loop with the
    minimal part plus these eigenvalues, computed once: the eigenvalue problem of each drive
    shrinks by the hidden states (99 -> 73 for that design; its cost goes with the cube).

    Staircase by orthogonal transformations: the controllable subspace is the Krylov space of
    ``(A, B)``, the observable subspace of the controllable part that of ``(A_c^T, C_c^T)``
    (:func:`_krylov_basis`); the neglected coupling blocks are of the size of the rejected
    components (rounding: ~1e-13 for the capstone's design, the accepted ones >= 4e-3). Without a
    clear gap (:data:`HIDDEN_ACCEPT`, :data:`HIDDEN_REJECT`) nothing is removed: ``(kbar, empty)``."""
    import scipy.linalg as sla

    A, B, C, D = kbar
    n = A.shape[0]
    none = (kbar, np.zeros(0, complex))
    if n == 0:
        return none
    V, acc1, rej1 = _krylov_basis(A, B)
    r = V.shape[1]
    Q = np.hstack([V, sla.null_space(V.T)]) if r < n else V
    At, Bt, Ct = Q.T @ A @ Q, Q.T @ B, C @ Q
    A1, B1, C1 = At[:r, :r], Bt[:r], Ct[:, :r]
    U, acc2, rej2 = _krylov_basis(A1.T, C1.T)
    o = U.shape[1]
    if o == n:
        return none
    if min(acc1, acc2) < HIDDEN_ACCEPT or max(rej1, rej2) > HIDDEN_REJECT:
        return none
    P = np.hstack([U, sla.null_space(U.T)]) if o < r else U
    A1t = P.T @ A1 @ P
    hidden = np.concatenate([np.linalg.eigvals(At[r:, r:]) if r < n else np.zeros(0, complex),
                             np.linalg.eigvals(A1t[o:, o:]) if o < r else np.zeros(0, complex)])
    return (A1t[:o, :o].copy(), (P.T @ B1)[:o].copy(), (C1 @ P)[:, :o].copy(), D.copy()), hidden.astype(complex)


@dataclass(frozen=True)
class ControllerParts:
    """A controller reduced to matrices (:func:`controller_parts`), as :func:`prepare_controller`
    and ``hddlib.controller_store.save_controller`` use them. The matrices are the controller's
    own realisations (``control.ss`` of its blocks, the composite assembled exactly): no
    approximation.

    Attributes
    ----------
    Ts : float
        Sampling time of the controller, s.
    kbar : tuple of ndarray
        ``(A, B, C, D)`` of the composite controller ``e -> [u_v, u_m]`` (one input, two outputs)
        at ``Ts``.
    multirate : int
        Multirate factor of the filters (the controller's ``multirate``, default 2); 1 without a
        filter (single-rate ZOH).
    controller : object
        The controller reduced (the hardware chapter's baseline when none was given).
    fm_vcm : tuple of ndarray or None
        ``(A, B, C, D)`` of the VCM multirate interpolation filter at ``Ts / multirate``, or
        ``None`` without one.
    fm_pzt : tuple of ndarray or None
        The same for the PZT.
    """

    Ts: float
    kbar: tuple
    multirate: int
    controller: ControllerLike
    fm_vcm: tuple | None
    fm_pzt: tuple | None


def controller_parts(controller: ControllerLike | None = None) -> ControllerParts:
    """The controller reduced to matrices: the composite ``e -> [u_v, u_m]``, the multirate
    filters and their factor, as :func:`prepare_controller` and
    ``hddlib.controller_store.save_controller`` use them.

    Returns
    -------
    ControllerParts
        ``Ts``, ``kbar``, ``multirate``, ``fm_vcm``, ``fm_pzt`` and the controller itself.

    Raises
    ------
    TypeError
        ``controller`` lacks a composite ``kbar`` or discrete ``Kv``/``Km`` at a common ``Ts``.
    """
    import control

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
    return ControllerParts(Ts=Ts, kbar=kbar, multirate=m, controller=controller,
                           fm_vcm=None if fm_v is None else _ss_mats(fm_v),
                           fm_pzt=None if fm_p is None else _ss_mats(fm_p))


#: Points of the shared log grid on which crossovers and peaks are located before their refinement.
N_MARGIN = 2000


def prepare_controller(controller: ControllerLike | None = None, n_margin: int = N_MARGIN) -> ControllerData:
    """Reduce ``controller`` (module docstring; default the hardware baseline) to :class:`ControllerData`.

    ``n_margin``: points of the log grid 1 Hz - Nyquist on which crossovers and peaks are found
    before their refinement (:func:`evaluate_chunk`). Raises ``TypeError`` if ``controller`` lacks
    discrete ``Kv``/``Km`` at a common ``Ts`` or a composite ``kbar``.
    """
    from . import lti
    from .hardware import disturbances as dist
    from .hardware import levels as lv

    parts = controller_parts(controller)
    controller, Ts, kbar, m = parts.controller, parts.Ts, parts.kbar, parts.multirate
    fmar, fpes = _grids(Ts, n_margin)
    fh = dist.ieej_rro().harmonics_hz
    fh = fh[fh < 0.99995 * 0.5 / Ts]
    f = np.concatenate([fmar, fpes, fh])
    kpoint = lti.PointResponse(kbar, Ts=Ts)
    # the controller on the grid, by the refinements' evaluator with freqresp's two refinement
    # steps; no pole test: an internal model (the add-on's poles on the circle at the run-out
    # harmonics, lines of the grid) is evaluated at its pole to a response ~1/eps of its size, so
    # S is 0 there to rounding, as it is exactly
    K = kpoint(np.exp(2j * np.pi * f * Ts))
    if not np.all(np.isfinite(K)):
        k = int(np.flatnonzero(~np.all(np.isfinite(K), axis=0))[0])
        raise ValueError(f"the controller's response is not finite at {f[k]:.9g} Hz (a pole there, exactly "
                         "in floating point); move the controller's pole or the grid line")
    resp = {"kvbar": K[0], "km": K[1]}
    fm = {"vcm": parts.fm_vcm, "pzt": parts.fm_pzt}
    Tf = Ts / m
    fpoint = {a: (lti.PointResponse(fm[a], Ts=Tf) if (m > 1 and fm[a] is not None) else None)
              for a in ("vcm", "pzt")}
    for act in ("vcm", "pzt"):
        for b in range(m):
            zf = np.exp(2j * np.pi * (f - b / Ts) * Tf)
            hold = sum(zf ** (-i) for i in range(m))
            filt = 1.0 if fpoint[act] is None else fpoint[act](zf)[0]
            resp[f"{act}_branch{b}"] = filt * hold / m
            resp[f"z_{b}"] = zf
    d = lv.drive_disturbances()
    psd = {"fan": d["runout"][0].psd(fpes), "rv": d["vcm_input"].psd(fpes), "noise": d["noise"].psd(fpes)}
    rro = d["runout"][1]
    return ControllerData(Ts, m, kbar, fm, f, fmar.size, fpes.size, resp, psd,
                          rro.line_powers()[: fh.size], fh,
                          {"controller": type(controller).__name__,
                           "design": {k: str(v) for k, v in getattr(controller, "design", {}).items()}},
                          kpoint, fpoint, *_minimal_part(kbar))


# ---------------------------------------------------------------------------------------------
# the lot
# ---------------------------------------------------------------------------------------------
def draw_lot(start: int, stop: int, seed: int = 2027, spread: Spread | float | None = None) -> dict:
    """Modal parameters of drives ``start .. stop-1`` of the lot drawn with ``seed``.

    Drive ``i`` uses ``default_rng(SeedSequence(seed, spawn_key=(i,)))`` and the draws of
    :func:`~hddlib.hardware.population.draw_factors` (VCM first, then PZT; truncated normals by
    ``hddlib.hardware.population._tn``), applied as
    :func:`~hddlib.hardware.population.perturb_modal` does, as
    :func:`~hddlib.hardware.population.dual_stage_sets` does for its units: the random draws per
    drive, the arithmetic on the stacked deviates (the same elementwise operations, so the same
    numbers bit for bit: tested). Returns arrays ``{"vcm": {"f", "zeta", "r"}, "pzt": {...}}`` of
    shape ``(stop - start, n_modes)``.
    """
    from .hardware.models import ieej_modal
    from .hardware.population import _spread, _tn

    sp = _spread(spread)
    base = dict(zip(("vcm", "pzt"), ieej_modal("nominal")))
    n = int(stop) - int(start)
    z = {k: {q: np.empty((n, b.n_modes)) for q in "fdr"} | {"g": np.empty((n, 1))} for k, b in base.items()}
    for j, i in enumerate(range(int(start), int(stop))):
        rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(i,)))
        for key, b in base.items():
            m = b.n_modes
            zk = z[key]
            zk["f"][j], zk["d"][j], zk["r"][j] = _tn(rng, m, sp.clip), _tn(rng, m, sp.clip), _tn(rng, m, sp.clip)
            zk["g"][j, 0] = float(_tn(rng, 1, sp.clip)[0])
    out = {}
    for key, b in base.items():
        zk = z[key]
        rigid = b.freq_hz == 0
        res = np.where(rigid[None, :], 1.0, 1.0 + sp.residue_rel * zk["r"])
        gain = 1.0 + sp.gain_rel * zk["g"]
        out[key] = {"f": b.freq_hz[None, :] * np.exp(sp.freq_rel * zk["f"]),
                    "zeta": b.zeta[None, :] * np.exp(sp.damping_log * zk["d"]),
                    "r": b.residue[None, :] * res * gain}
    return out


def _poles(f: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    w = 2 * np.pi * f
    return -zeta * w + 1j * w * np.sqrt(np.maximum(1 - zeta**2, 0.0))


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


# ---------------------------------------------------------------------------------------------
# compiled modal responses (numba, no fastmath: IEEE arithmetic in the written order, so a drive's
# numbers do not depend on the other drives of its chunk nor on the processor's vector width)
# ---------------------------------------------------------------------------------------------
_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


@njit(**_JIT)
def _modal_points_kernel(zr, zi, wr, wi, drv, rr, b1, b0, a1, a0, outr, outi):  # pragma: no cover
    """``out[j] = sum_b w[b, j] G_i(z[b, j])`` for drive ``i = drv[j]``: the ZOH modal sum of
    :func:`_zoh_coefficients`, ``G_i(z) = sum_r rr[i, r] (z + 1)/(z - 1)^2 + sum_q (b1 z + b0)/(z^2 +
    a1 z + a0)``, in real arithmetic."""
    nb, k = zr.shape
    nr, nq = rr.shape[1], b1.shape[1]
    for j in range(k):
        i = drv[j]
        sr = 0.0
        si = 0.0
        for b in range(nb):
            x, y = zr[b, j], zi[b, j]
            gr = 0.0
            gi = 0.0
            for r in range(nr):
                c = rr[i, r]
                u = x - 1.0
                dr, di = u * u - y * y, 2.0 * u * y
                nr_, ni_ = c * (x + 1.0), c * y
                m2 = dr * dr + di * di
                gr += (nr_ * dr + ni_ * di) / m2
                gi += (ni_ * dr - nr_ * di) / m2
            for q in range(nq):
                dr = x * x - y * y + a1[i, q] * x + a0[i, q]
                di = 2.0 * x * y + a1[i, q] * y
                nr_, ni_ = b1[i, q] * x + b0[i, q], b1[i, q] * y
                m2 = dr * dr + di * di
                gr += (nr_ * dr + ni_ * di) / m2
                gi += (ni_ * dr - nr_ * di) / m2
            sr += wr[b, j] * gr - wi[b, j] * gi
            si += wr[b, j] * gi + wi[b, j] * gr
        outr[j] = sr
        outi[j] = si


def _zoh_coefficients(mod: dict, T: float) -> dict:
    """Real coefficients of each drive's ZOH (sample time ``T``) modal sum: a rigid-body mode of
    residue ``r`` is ``r T^2/2 (z + 1)/(z - 1)^2``; a flexible mode with poles ``p, conj p``
    is the pair ``c a/(z - e) + conj`` (``e = exp(pT)``, ``a = (e - 1)/p``, ``c = r/(p - conj p)``)
    as one real second-order fraction ``(b1 z + b0)/(z^2 + a1 z + a0)``."""
    f, zeta, r = mod["f"], mod["zeta"], mod["r"]
    kr = np.flatnonzero(f[0] == 0.0)
    kf = np.flatnonzero(f[0] > 0.0)
    p = _poles(f[:, kf], zeta[:, kf])
    e = np.exp(p * T)
    a = (r[:, kf] / (p - np.conj(p))) * (e - 1) / p
    return {"rr": np.ascontiguousarray(r[:, kr] * T**2 / 2),
            "b1": np.ascontiguousarray(2 * a.real), "b0": np.ascontiguousarray(-2 * (a * np.conj(e)).real),
            "a1": np.ascontiguousarray(-2 * e.real), "a0": np.ascontiguousarray(np.abs(e) ** 2)}


def _points_response(coef: dict, drv: np.ndarray, z: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``sum_b w[b] G(z[b])`` at point ``j`` of drive ``drv[j]``; ``z, w`` of shape ``(m, P)``: ``(P,)``."""
    P = z.shape[1]
    outr, outi = np.empty(P), np.empty(P)
    _modal_points_kernel(np.ascontiguousarray(z.real), np.ascontiguousarray(z.imag),
                         np.ascontiguousarray(w.real), np.ascontiguousarray(w.imag),
                         np.ascontiguousarray(drv, dtype=np.int64),
                         coef["rr"], coef["b1"], coef["b0"], coef["a1"], coef["a0"], outr, outi)
    return outr + 1j * outi


class _ChunkLoop:
    """The loops ``L = P_v K_v̄ + P_m K_m`` of one chunk's drives with one controller at any
    frequencies of any drives (:meth:`at`; the shared grid is :func:`_grid_pes_kernel`'s)."""

    def __init__(self, lot: dict, cd: ControllerData, coef: dict | None = None) -> None:
        self.cd = cd
        m = cd.multirate
        self.coef = coef if coef is not None else {a: _zoh_coefficients(lot[a], cd.Ts / m) for a in ("vcm", "pzt")}

    def at(self, drv: np.ndarray, f: np.ndarray, exact: bool = False) -> np.ndarray:
        """``L`` of drive ``drv[j]`` at ``f[j]`` Hz (1-D arrays): ``(P,)`` complex.

        The controller and the multirate filters by :class:`hddlib.lti.PointResponse` (the Schur
        form of :func:`hddlib.lti.freqresp`, per point): without ``exact`` by back substitution
        alone (fast; relative error up to ~1e-6 where ``|K_v̄|`` is ~1e-6 of its low-frequency
        value), with ``exact`` with the two refinement steps of :func:`hddlib.lti.freqresp`
        (agreement with it to ~1e-12): the refinements locate with the first and report values
        of the second."""
        cd, m = self.cd, self.cd.multirate
        Ts, Tf = cd.Ts, cd.Ts / m
        refine = 2 if exact else 0
        z0 = np.exp(2j * np.pi * f * Ts)
        K = cd.kpoint(z0, refine=refine)
        Z = np.stack([np.exp(2j * np.pi * (f - b / Ts) * Tf) for b in range(m)])
        zi = 1.0 / Z
        hold = np.ones_like(Z)
        for _ in range(m - 1):  # sum_i Z^-i, i < m
            hold = 1.0 + zi * hold
        out = K[0] * 0
        for k, a in enumerate(("vcm", "pzt")):
            fm = cd.fpoint.get(a)
            filt = 1.0 if (m == 1 or fm is None) else fm(Z, refine=refine)[0]
            out = out + _points_response(self.coef[a], drv, Z, filt * hold / m) * K[k]
        return out


_EPS = float(np.finfo(float).eps)

#: Iteration counts of the local refinements (no data-dependent stopping: a drive's result
#: is a continuous function of its inputs, so rounding differences stay at rounding level).
N_ROOT_ITER = 30
N_GOLDEN_ITER = 30


def _illinois(fun, drv: np.ndarray, a: np.ndarray, b: np.ndarray, fa: np.ndarray, fb: np.ndarray) -> np.ndarray:
    """Vectorised Illinois (modified regula falsi) for the roots of ``fun(drv, f)`` in brackets
    ``[a, b]`` with ``fa, fb`` of opposite signs; :data:`N_ROOT_ITER` steps (superlinear, each
    keeps a bracket: the result is a root to a few ulps of ``f`` for a smooth function)."""
    a, b, fa, fb = a.copy(), b.copy(), fa.copy(), fb.copy()
    for _ in range(N_ROOT_ITER):
        # converged: the bracket is a few ulps wide, or fun is at rounding level at its best end
        live = (fb != fa) & (np.abs(b - a) > 8 * _EPS * np.abs(b)) & (np.abs(fb) > 4 * _EPS)
        if not live.any():
            break
        i = np.flatnonzero(live)
        c = (a[i] * fb[i] - b[i] * fa[i]) / (fb[i] - fa[i])
        lo, hi = np.minimum(a[i], b[i]), np.maximum(a[i], b[i])
        c = np.where((c > lo) & (c < hi), c, 0.5 * (a[i] + b[i]))
        fc = fun(drv[i], c)
        fc = np.where(np.isfinite(fc), fc, 0.0)
        flip = np.sign(fc) != np.sign(fb[i])
        a[i] = np.where(flip, b[i], a[i])
        fa[i] = np.where(flip, fb[i], 0.5 * fa[i])
        b[i], fb[i] = c, fc
    return b


def _polish(loop: _ChunkLoop, drv: np.ndarray, x: np.ndarray, g) -> tuple[np.ndarray, np.ndarray]:
    """One Newton step on ``g(L)`` (``g``: ``log|L|`` or ``Im L/|L|``) from a root ``x`` located with
    the fast evaluation: ``L`` exact at ``x`` (one LU solve per root), its derivative from the fast
    one. Returns the root and ``L`` there (``L(x) + dx L'``: the fast evaluation's error moves the
    root by ~1e-7 relative at most, so the linear term is exact to rounding)."""
    h = 1e-7 * x
    L0 = loop.at(drv, x, exact=True)
    La, Lb = loop.at(drv, x), loop.at(drv, x + h)
    with np.errstate(divide="ignore", invalid="ignore"):
        dx = -g(L0) * h / (g(Lb) - g(La))
    ok = np.isfinite(dx) & (np.abs(dx) < 1e-4 * x)
    dx = np.where(ok, dx, 0.0)
    return x + dx, L0 + dx * (Lb - La) / h


def _golden_min(fun, drv: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised golden-section search for a minimum of ``fun(drv, f)`` on ``[lo, hi]``
    (:data:`N_GOLDEN_ITER` steps: the bracket shrinks by 0.618^30 = 5e-7; the value, quadratic at the top, to ~1e-12 relative). Returns ``(f, value)``
    of the best point evaluated."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo.copy(), hi.copy()
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = fun(drv, c), fun(drv, d)
    for _ in range(N_GOLDEN_ITER):
        left = fc <= fd  # the minimum is in [a, d]
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        keep = np.where(left, c, d)
        fkeep = np.where(left, fc, fd)
        new = np.where(left, b - g * (b - a), a + g * (b - a))
        fnew = fun(drv, new)
        c, fc = np.where(left, new, keep), np.where(left, fnew, fkeep)
        d, fd = np.where(left, keep, new), np.where(left, fkeep, fnew)
    best = fc <= fd
    return np.where(best, c, d), np.where(best, fc, fd)


#: Local maxima of |S| refined per drive (the largest on the drive's points), and the relative
#: distance to the unit circle of the closed-loop poles whose angles are added as sample points.
N_PEAK_CANDIDATES = 3


#: Missed crossings: a local extremum of ``log|L|`` (of ``Im L/|L|`` with ``Re L < 0``) on the
#: drive's sample points within this distance of 0 (0.87 dB; 5.7 deg of -180 deg) is searched for
#: a pair of crossings between its neighbours, which the sampled sign changes cannot see (seen:
#: a drive whose |L| peaks 9e-6 below 0 dB on the samples and crosses it twice between them, a
#: crossover pair at PM -25.6 deg; the grid found it with one BLAS kernel and stepped over it with
#: another).
XOVER_SEARCH = 0.1

#: Points of the sub-grid on which a candidate extremum's bracket is searched for crossings
#: before the golden-section search (a bracket can hold more than one extremum).
N_XOVER_SUB = 16


def _log_abs(Lx: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.log(np.abs(Lx))


def _sine(Lx: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return Lx.imag / np.abs(Lx)


#: The functions of ``L`` whose roots or extrema are refined: ``log|L|`` (gain crossovers),
#: ``Im L / |L|`` (phase crossovers) and ``|1 + L|`` (the ``|S|`` peak), by number.
LOG_ABS, SINE, ONE_PLUS = 0, 1, 2


def _g_kind(kind: np.ndarray, Lx: np.ndarray) -> np.ndarray:
    """``log|L|``, ``Im L/|L|`` or ``|1 + L|`` of each element of ``Lx`` by its ``kind``."""
    out = np.empty(Lx.shape)
    for k, g in ((LOG_ABS, _log_abs), (SINE, _sine), (ONE_PLUS, lambda x: np.abs(1.0 + x))):
        m = kind == k
        if m.any():
            out[m] = g(Lx[m])
    return out


def _missed_candidates(f_all: np.ndarray, v: np.ndarray) -> tuple:
    """Brackets that may hold a pair of roots of ``g(L)`` the samples ``v`` (on ``f_all``, NaN where
    not eligible) cannot see: local extrema at distinct interior points within
    :data:`XOVER_SEARCH` of 0. Returns ``(drive, sign, lo, hi, v_lo, v_hi, v_mid)``, ``sign`` -1 at
    a maximum (the extremum is a minimum of ``sign * g``)."""
    if v.shape[1] < 3:
        return (np.empty(0, int),) + (np.empty(0),) * 6
    c, lft, rgt = v[:, 1:-1], v[:, :-2], v[:, 2:]
    fin = np.isfinite(c) & np.isfinite(lft) & np.isfinite(rgt)
    with np.errstate(invalid="ignore"):
        same = (np.sign(lft) == np.sign(c)) & (np.sign(rgt) == np.sign(c)) & (c != 0)
        is_max = fin & same & (c >= lft) & (c >= rgt) & ~((c == lft) & (c == rgt))
        is_min = fin & same & (c <= lft) & (c <= rgt) & ~((c == lft) & (c == rgt))
        near = np.abs(c) <= XOVER_SEARCH
    # Nyquist (L real there, handled by the caller) and points repeated by clipping are no extrema
    fc = f_all[:, 1:-1]
    interior = (fc > f_all[:, :-2]) & (fc < f_all[:, 2:]) & (fc < f_all[:, -1:])
    dd, jj = np.nonzero((is_max | is_min) & near & interior)
    return (dd, np.where(is_max[dd, jj], -1.0, 1.0), f_all[dd, jj], f_all[dd, jj + 2], lft[dd, jj],
            rgt[dd, jj], c[dd, jj])


def _refine(loop: _ChunkLoop, ok: np.ndarray, f_all: np.ndarray, roots: list, peaks: tuple,
            missed: list) -> tuple[list, list, tuple]:
    """Every refinement of a chunk at once: one evaluation of the loop per iteration for all drives
    and all problems (a point's value does not depend on the others evaluated with it, and each
    problem's iteration is its own, so the results are those of separate searches).

    ``roots``: ``(kind, (drive, a, b, g_a, g_b))`` items, sampled brackets of roots of
    ``g_kind(L)`` (:func:`_g_kind`, :func:`_illinois`). ``peaks``: ``(drive, lo, hi)`` of ``|S|``
    maxima (:func:`_golden_min` on ``|1 + L|``). ``missed``: ``(kind, v)`` items, ``v`` the samples
    of ``g_kind(L)`` on ``f_all``, whose candidate brackets (:func:`_missed_candidates`) are each
    sampled at :data:`N_XOVER_SUB` + 1 points: every sign change there is a root; a bracket without
    one gets a golden-section search for its extremum about the best sub-grid point, and a pair of
    roots if the extremum lies on the other side of 0. Drives are indices into ``ok``.

    Returns, per item of ``roots`` and of ``missed``, the roots ``(drive, L)`` polished by
    :func:`_polish` (a missed item's: its sub-grid sign changes, then the low and the high root of
    each pair), and the peaks ``(drive, |1 + L|)`` with ``|1 + L|`` exact at the best point."""
    ints = np.empty(0, int)
    # the candidates of the missed crossings, every kind at once, sampled on their sub-grids
    cand = [_missed_candidates(f_all, v) for _, v in missed]
    m_item = np.concatenate([np.full(c[0].size, q) for q, c in enumerate(cand)] + [ints])
    m_kind = np.array([kd for kd, _ in missed] + [0], int)[m_item]
    md, msg, mlo, mhi, mvl, mvr, mvc = (np.concatenate([c[q] for c in cand]) if cand else ints
                                        for q in range(7))
    K = N_XOVER_SUB
    sub = mlo[:, None] + (mhi - mlo)[:, None] * np.linspace(0.0, 1.0, K + 1)
    if md.size:
        Lsub = loop.at(ok[np.repeat(md, K + 1)], sub.ravel())
        G = _g_kind(np.repeat(m_kind, K + 1), Lsub).reshape(md.size, K + 1)
    else:
        G = np.empty((0, K + 1))
    G[:, 0], G[:, -1] = mvl, mvr
    fin = np.isfinite(G)
    sc = fin[:, :-1] & fin[:, 1:] & ((G[:, :-1] > 0) != (G[:, 1:] > 0))
    rows, cols = np.nonzero(sc)
    rest = np.flatnonzero(~sc.any(axis=1))
    k = np.argmin(np.where(fin[rest], msg[rest, None] * G[rest], np.inf), axis=1) if rest.size else ints
    k = np.clip(k, 1, K - 1)
    # one golden-section search: the |S| peaks and the extrema of the brackets without a sign change
    pd, plo, phi = peaks
    n_pk = pd.size
    e_drv = np.concatenate([pd, md[rest]])
    e_kind = np.concatenate([np.full(n_pk, ONE_PLUS), m_kind[rest]])
    e_sgn = np.concatenate([np.ones(n_pk), msg[rest]])
    best_x, best_v = np.empty(0), np.empty(0)
    if e_drv.size:
        best_x, best_v = _golden_min(lambda e, f: e_sgn[e] * _g_kind(e_kind[e], loop.at(ok[e_drv[e]], f)),
                                     np.arange(e_drv.size), np.concatenate([plo, sub[rest, k - 1]]),
                                     np.concatenate([phi, sub[rest, k + 1]]))
    xs, gx = best_x[n_pk:], msg[rest] * best_v[n_pk:]  # g at the extremum (sign * sign = 1 exactly)
    pair = np.isfinite(gx) & (np.sign(gx) != np.sign(mvc[rest])) & (gx != 0)
    i = rest[pair]
    # one Illinois over every root: sampled (per kind), then per missed kind its sub-grid sign
    # changes and the two roots of each pair (the bracket's low end to the extremum, then the high)
    groups = list(roots)
    for q, (kd, _) in enumerate(missed):
        s_r, p_r = m_item[rows] == q, m_item[i] == q
        rr, cc, ip, xp = rows[s_r], cols[s_r], i[p_r], xs[pair][p_r]
        groups.append((kd, (md[rr], sub[rr, cc], sub[rr, cc + 1], G[rr, cc], G[rr, cc + 1])))
        groups.append((kd, (md[ip], mlo[ip], xp, mvl[ip], gx[pair][p_r])))
        groups.append((kd, (md[ip], mhi[ip], xp, mvr[ip], gx[pair][p_r])))
    r_kind = np.concatenate([np.full(g[1][0].size, g[0]) for g in groups] + [ints])
    r_drv, ra, rb, rfa, rfb = (np.concatenate([g[1][q] for g in groups] + [np.empty(0)]) for q in range(5))
    r_drv = r_drv.astype(int)
    x = np.empty(0)
    Lx = np.empty(0, complex)
    if r_drv.size:
        x = _illinois(lambda e, f: _g_kind(r_kind[e], loop.at(ok[r_drv[e]], f)), np.arange(r_drv.size),
                      ra, rb, rfa, rfb)
        x, Lx = _polish(loop, ok[r_drv], x, lambda L: _g_kind(r_kind, L))
    # split back: the groups in their order
    sizes = np.cumsum([0] + [g[1][0].size for g in groups])
    part = [(r_drv[a:b], Lx[a:b]) for a, b in zip(sizes[:-1], sizes[1:])]
    sampled = part[:len(roots)]
    missed_out = []
    for q in range(len(missed)):
        three = part[len(roots) + 3 * q: len(roots) + 3 * q + 3]
        missed_out.append((np.concatenate([t[0] for t in three]), np.concatenate([t[1] for t in three])))
    peak_v = np.empty(0)
    if n_pk:
        peak_v = np.abs(1.0 + loop.at(ok[pd], best_x[:n_pk], exact=True))
    return sampled, missed_out, (pd, peak_v)


def _missed_crossings(loop: _ChunkLoop, ok: np.ndarray, f_all: np.ndarray, v: np.ndarray,
                      kind: int) -> tuple[np.ndarray, np.ndarray]:
    """Roots of ``g_kind(L)`` (:func:`_g_kind`) between sample points whose sampled values ``v``
    have the same sign (:func:`_refine`'s missed crossings alone). Returns ``(drive, L)``: drives
    as indices into ``ok``, ``L`` at each root."""
    _, out, _ = _refine(loop, ok, f_all, [], (np.empty(0, int), np.empty(0), np.empty(0)), [(kind, v)])
    return out[0]


def _exact_margins(loop: _ChunkLoop, fm: np.ndarray, Lg: np.ndarray, lam: np.ndarray,
                   stable: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """GM (dB), PM (deg) and the peak of ``|S|`` (dB) of every stable drive, from crossovers and
    peaks located on the drive's sample points and refined on the closed-form response.

    Sample points of drive ``i``: the shared log grid ``fm`` (``Lg``: ``L`` there), Nyquist, and,
    for every closed-loop pole ``lambda`` (eigenvalue of the state-space loop), its angle and the
    angle +- ``(1 - |lambda|)`` (the half-power width of the resonance it makes in ``S``): a peak
    of ``|S|`` narrower than the grid spacing comes from a pole near the circle and is sampled at
    its top. Gain crossovers are the sign changes of ``log|L|`` between consecutive points, phase
    crossovers those of ``Im L / |L|`` with ``Re L < 0``, each refined by :func:`_illinois`; the
    largest :data:`N_PEAK_CANDIDATES` local maxima of ``|S|`` by :func:`_golden_min` on
    ``|1 + L|`` between their neighbours."""
    cd = loop.cd
    n = Lg.shape[0]
    fn = 0.5 / cd.Ts
    gm = np.full(n, np.nan)
    pm = np.full(n, np.nan)
    sp = np.full(n, np.nan)
    ok = np.flatnonzero(stable)
    if ok.size == 0:
        return gm, pm, sp
    # sample points at the closed-loop poles whose resonance is narrower than 4 grid cells
    lam = lam[ok]
    r = np.abs(lam)
    th = np.abs(np.angle(lam))
    dw = np.maximum(1.0 - r, 1e-9)
    fp = th / (2 * np.pi * cd.Ts)
    cell = fp * (np.log(fm[-1] / fm[0]) / (fm.size - 1))
    sharp = (lam.imag >= 0) & (dw / (2 * np.pi * cd.Ts) < 4 * cell) & (fp > fm[0]) & (fp < fn)
    kmax = max(int(np.max(np.sum(sharp, axis=1))), 1)
    pick = np.argsort(~sharp, axis=1, kind="stable")[:, :kmax]
    has = np.take_along_axis(sharp, pick, axis=1)
    thp = np.where(has, np.take_along_axis(th, pick, axis=1), 2 * np.pi * cd.Ts * fn)
    dwp = np.where(has, np.take_along_axis(dw, pick, axis=1), 0.0)
    fe = np.concatenate([thp, thp - dwp, thp + dwp], axis=1) / (2 * np.pi * cd.Ts)
    fe = np.concatenate([np.clip(fe, fm[0], fn), np.full((ok.size, 1), fn)], axis=1)
    E = fe.shape[1]
    drv_e = np.repeat(np.arange(ok.size), E)
    Le = loop.at(ok[drv_e], fe.ravel()).reshape(ok.size, E)
    f_all = np.concatenate([np.broadcast_to(fm, (ok.size, fm.size)), fe], axis=1)
    L_all = np.concatenate([Lg[ok], Le], axis=1)
    o = np.argsort(f_all, axis=1, kind="stable")
    f_all = np.take_along_axis(f_all, o, axis=1)
    L_all = np.take_along_axis(L_all, o, axis=1)
    good = np.isfinite(L_all)
    L_all = np.where(good, L_all, np.nan)

    def at(d, f):
        return loop.at(ok[d], f)

    # |S| peak: sampled maximum, then the largest local maxima refined
    s_abs = np.abs(1.0 / (1.0 + L_all))
    s_abs = np.where(np.isfinite(s_abs), s_abs, -np.inf)
    pad = np.full((ok.size, 1), -np.inf)
    sl, sr = np.concatenate([pad, s_abs[:, :-1]], axis=1), np.concatenate([s_abs[:, 1:], pad], axis=1)
    locmax = (s_abs >= sl) & (s_abs >= sr) & np.isfinite(s_abs)
    score = np.where(locmax, s_abs, -np.inf)
    K = min(N_PEAK_CANDIDATES, score.shape[1])
    cand = np.argsort(-score, axis=1, kind="stable")[:, :K]
    cval = np.take_along_axis(score, cand, axis=1)
    # a local maximum sampled more than 1 dB below the drive's largest sample cannot hold the peak:
    # a peak narrower than the grid is sampled at its top (the pole angle), a wider one to ~0.1 dB
    use = np.isfinite(cval) & (cval >= cval[:, :1] * 10 ** (-1 / 20))
    dd, jj = np.nonzero(use)
    j = cand[dd, jj]
    last = f_all.shape[1] - 1
    lo = f_all[dd, np.maximum(j - 1, 0)]
    hi = f_all[dd, np.minimum(j + 1, last)]
    best = np.max(s_abs, axis=1)
    peaks = (dd, lo, hi)
    # gain crossovers |L| = 1: sign changes of log|L|
    with np.errstate(divide="ignore", invalid="ignore"):
        lm = np.log(np.abs(L_all))
    cr = np.isfinite(lm[:, :-1]) & np.isfinite(lm[:, 1:]) & ((lm[:, :-1] > 0) != (lm[:, 1:] > 0))
    dg, jg = np.nonzero(cr)
    # phase crossovers: Im L = 0 with Re L < 0; the smallest GM of those with |L| < 1
    with np.errstate(invalid="ignore"):
        sn = L_all.imag / np.abs(L_all)
        neg = L_all.real < 0
    pc = np.isfinite(sn[:, :-1]) & np.isfinite(sn[:, 1:]) & ((sn[:, :-1] > 0) != (sn[:, 1:] > 0)) \
        & (neg[:, :-1] | neg[:, 1:])
    # GM candidates: crossings with |L| < 1 at an end; refined only within 6 dB of the drive's
    # smallest end-point estimate (|L| changes by far less than 6 dB within one sample interval)
    with np.errstate(divide="ignore", invalid="ignore"):
        est = -20 * np.log10(np.minimum(np.abs(L_all[:, :-1]), np.abs(L_all[:, 1:])))
        est_hi = -20 * np.log10(np.maximum(np.abs(L_all[:, :-1]), np.abs(L_all[:, 1:])))
    pc &= est > 0
    crude = np.min(np.where(pc, np.maximum(est_hi, 0.0), np.inf), axis=1)
    pc &= est_hi <= crude[:, None] + 6.0
    dp, jp = np.nonzero(pc)
    with np.errstate(invalid="ignore"):
        sn_neg = np.where(neg, sn, np.nan)
    # every refinement at once (:func:`_refine`): the sampled crossings, the crossings the samples
    # stepped over (:func:`_missed_candidates`) and the |S| peaks
    roots = [(LOG_ABS, (dg, f_all[dg, jg], f_all[dg, jg + 1], lm[dg, jg], lm[dg, jg + 1])),
             (SINE, (dp, f_all[dp, jp], f_all[dp, jp + 1], sn[dp, jp], sn[dp, jp + 1]))]
    (g_s, p_s), (g_m, p_m), (pk_d, pk_v) = _refine(loop, ok, f_all, roots, peaks,
                                                   [(LOG_ABS, lm), (SINE, sn_neg)])
    with np.errstate(divide="ignore"):
        np.maximum.at(best, pk_d, np.where(np.isfinite(pk_v), 1.0 / pk_v, -np.inf))
        sp[ok] = 20 * np.log10(best)
    # PM: the crossover of smallest |PM| decides (python-control's rule); sampled ones first
    dd = np.concatenate([g_s[0], g_m[0]])
    p = _pm_of(np.concatenate([g_s[1], g_m[1]]))
    pm_ok = np.full(ok.size, np.inf)
    if dd.size:
        key = np.abs(p)
        order = np.lexsort((key, dd))
        first = order[np.r_[True, dd[order][1:] != dd[order][:-1]]]
        pm_ok[dd[first]] = p[first]
    pm[ok] = np.where(np.isfinite(pm_ok), pm_ok, np.nan)
    gm_ok = np.full(ok.size, np.inf)
    np.minimum.at(gm_ok, p_s[0], _gm_of(p_s[1]))
    np.minimum.at(gm_ok, p_m[0], _gm_of(p_m[1]))
    # Nyquist: L is real there; a phase crossover if it is negative
    Lny = L_all[:, -1]  # the largest frequency of the sorted points is Nyquist
    with np.errstate(divide="ignore", invalid="ignore"):
        gny = np.where((Lny.real < 0) & (np.abs(Lny) < 1), -20 * np.log10(np.abs(Lny)), np.inf)
    gm_ok = np.minimum(gm_ok, np.where(np.isfinite(gny), gny, np.inf))
    gm[ok] = gm_ok
    return gm, pm, sp


def _pm_of(Lx: np.ndarray) -> np.ndarray:
    """The phase margin (deg, in ``[-180, 180)``) of crossover values ``L``."""
    return (np.degrees(np.angle(Lx)) + 360.0) % 360.0 - 180.0


def _gm_of(Lx: np.ndarray) -> np.ndarray:
    """The gain margin (dB) of phase-crossover values ``L`` (``inf`` unless ``Re L < 0``, ``|L| < 1``)."""
    mag = np.abs(Lx)
    with np.errstate(divide="ignore"):
        return np.where((Lx.real < 0) & (mag < 1), -20 * np.log10(np.where(mag > 0, mag, 1e-300)), np.inf)


def evaluate_chunk(start: int, stop: int, seed: int, cd: ControllerData | dict[str, ControllerData],
                   spread: Spread | float | None = None) -> dict:
    """Evaluate drives ``start .. stop-1`` of the lot, vectorised; returns arrays per drive:
    ``index``, ``pole_radius``, ``stable``, ``gm_db``, ``pm_deg``, ``s_peak_db``, ``pes_3sigma_nm``
    (and ``pes_audio_3sigma_nm`` when ``cd.psd`` has ``"audio"``; margins, peak and PES are
    ``nan`` for an unstable drive; GM is the smallest upper gain margin, ``inf`` without a phase
    crossover below ``|L| = 1``; PM that of the gain crossover of smallest ``|PM|``).

    ``cd``: one :class:`ControllerData`, or a dict name -> :class:`ControllerData` (then a dict
    name -> arrays): the drives are drawn once, and their responses and state-space models are
    shared by every controller with the same sampling and multirate filters.

    Accuracy: GM, PM and the ``|S|`` peak are located on the drive's sample points (the shared
    log grid and its closed-loop poles' angles ``theta``, ``theta +- (1 - |lambda|)``), refined
    with a fast evaluation of the controller (Schur form) and their values taken with the exact
    one (LU solve, as on the grid) after a secant step: agreement with :func:`hddlib.lti.margins`
    and :func:`hddlib.lti.peak_gain` to 1e-6 dB / deg is tested (seen: ~1e-11).

    Determinism: every operation is per drive (compiled loops over one drive's points, batched
    LAPACK per matrix, row-wise numpy sums; no BLAS product whose rows span drives), with one BLAS
    thread (``threadpoolctl``), so the same chunk gives the same bits in this process and in any
    Dask worker. Across chunkings, ``index``, ``stable``, ``pole_radius`` and the PES are
    bit-identical by design; ``gm_db``, ``pm_deg`` and ``s_peak_db`` too except for one
    dependence on the chunk: the per-drive count of pole sample points is padded to the chunk's
    largest with copies of Nyquist, which can move a refinement bracket that ends at Nyquist by
    rounding, so they are guaranteed to agree to ~1e-12 relative (bitwise on the tests' lots)."""
    from .config import blas_threads

    many = isinstance(cd, dict)
    cds = cd if many else {"_": cd}
    for k, c in cds.items():
        if not isinstance(c, ControllerData):
            raise TypeError(f"cd[{k!r}] must be a ControllerData (prepare_controller), got {type(c).__name__}")
    with blas_threads(1):
        lot = draw_lot(start, stop, seed, spread)
        cache: dict = {}
        out = {k: _evaluate_chunk(start, stop, lot, c, cache) for k, c in cds.items()}
    return out if many else out["_"]


def _plant_key(cd: ControllerData) -> tuple:
    fm = tuple(None if cd.fm[a] is None else tuple(m.tobytes() for m in cd.fm[a]) for a in ("vcm", "pzt"))
    return (cd.Ts, cd.multirate, fm, cd.f.size, cd.f.tobytes())


@njit(**_JIT)
def _row_response(i, zr, zi, wr, wi, rr, b1, b0, a1, a0, outr, outi, gr, gi):  # pragma: no cover
    """Drive ``i``'s effective response ``sum_b w[b, j] G_i(z[b, j])`` on the shared points (the modal
    sum of :func:`_modal_points_kernel`, the points in the inner loops)."""
    nb, k = zr.shape
    nr, nq = rr.shape[1], b1.shape[1]
    for j in range(k):
        outr[j] = 0.0
        outi[j] = 0.0
    for b in range(nb):
        for j in range(k):
            gr[j] = 0.0
            gi[j] = 0.0
        for r in range(nr):
            c = rr[i, r]
            for j in range(k):
                x, y = zr[b, j] - 1.0, zi[b, j]
                dr, di = x * x - y * y, 2.0 * x * y
                nr_, ni_ = c * (zr[b, j] + 1.0), c * y
                m2 = dr * dr + di * di
                gr[j] += (nr_ * dr + ni_ * di) / m2
                gi[j] += (ni_ * dr - nr_ * di) / m2
        for q in range(nq):
            p1, p0, q1, q0 = b1[i, q], b0[i, q], a1[i, q], a0[i, q]
            for j in range(k):
                x, y = zr[b, j], zi[b, j]
                dr = x * x - y * y + q1 * x + q0
                di = 2.0 * x * y + q1 * y
                nr_, ni_ = p1 * x + p0, p1 * y
                m2 = dr * dr + di * di
                gr[j] += (nr_ * dr + ni_ * di) / m2
                gi[j] += (ni_ * dr - nr_ * di) / m2
        for j in range(k):
            outr[j] += wr[b, j] * gr[j] - wi[b, j] * gi[j]
            outi[j] += wr[b, j] * gi[j] + wi[b, j] * gr[j]


@njit(**_JIT)
def _grid_pes_kernel(zr, zi, wvr, wvi, wpr, wpi, cv, cp, kvr, kvi, kmr, kmi, a, b, wt, fan, rv, noise, aud, rro,
                     Lr, Li, var, var_a):  # pragma: no cover - compiled
    """Per drive ``i``, in one pass and without (drives x lines) arrays: the effective VCM and PZT
    responses on the controller's grid (:func:`_row_response`), ``L = P_v K_v̄ + P_m K_m`` on the
    margin grid (``j < a``, into ``Lr, Li``) and the PES variances ``var[i] = sum_j wt_j (|S|^2 fan
    + |P_v S|^2 rv + |1 - S|^2 noise)`` over the PES lines ``a <= j < b`` plus ``sum |S|^2 rro`` over
    the RRO lines ``j >= b``, and ``var_a[i] = sum_j wt_j |S|^2 aud`` (``S = 1/(1 + L)``), in line
    order."""
    n = Lr.shape[0]
    F = zr.shape[1]
    pvr, pvi, pmr, pmi = np.empty(F), np.empty(F), np.empty(F), np.empty(F)
    gr, gi = np.empty(F), np.empty(F)
    for i in range(n):
        _row_response(i, zr, zi, wvr, wvi, cv[0], cv[1], cv[2], cv[3], cv[4], pvr, pvi, gr, gi)
        _row_response(i, zr, zi, wpr, wpi, cp[0], cp[1], cp[2], cp[3], cp[4], pmr, pmi, gr, gi)
        acc = 0.0
        acc_a = 0.0
        for j in range(F):
            lr = (pvr[j] * kvr[j] - pvi[j] * kvi[j]) + (pmr[j] * kmr[j] - pmi[j] * kmi[j])
            li = (pvr[j] * kvi[j] + pvi[j] * kvr[j]) + (pmr[j] * kmi[j] + pmi[j] * kmr[j])
            if j < a:
                Lr[i, j] = lr
                Li[i, j] = li
                continue
            dr, di = 1.0 + lr, li
            m2 = dr * dr + di * di
            sr, si = dr / m2, -di / m2
            s2 = sr * sr + si * si
            if j < b:
                pr_ = pvr[j] * sr - pvi[j] * si
                pi_ = pvr[j] * si + pvi[j] * sr
                tr, ti = 1.0 - sr, -si
                w = wt[j - a]
                acc += w * (s2 * fan[j - a] + (pr_ * pr_ + pi_ * pi_) * rv[j - a] + (tr * tr + ti * ti) * noise[j - a])
                acc_a += w * s2 * aud[j - a]
            else:
                acc += s2 * rro[j - b]
        var[i] = acc
        var_a[i] = acc_a


def _closed_loop_matrix(kbar: tuple, Av, Bv, Cv, Ap, Bp, Cp) -> np.ndarray:
    """State matrices ``(n, states, states)`` of every drive's closed loop: the VCM and PZT lifted
    to ``Ts`` (batched ``(A, B, C)``, :func:`_effective_ss`), ``y = C_v x_v + C_p x_p``, the
    controller ``kbar`` (``e = -y -> [u_v, u_m]``); states ``(x_v, x_p, x_k)``."""
    Ak, Bk, Ck, Dk = kbar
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
    return Acl


def _closed_loop_eigs(cd: ControllerData, Av, Bv, Cv, Ap, Bp, Cp) -> np.ndarray:
    """Eigenvalues of every drive's closed loop: those of the loop with the controller's minimal
    part (:func:`_closed_loop_matrix` of ``cd.kmin``; real arithmetic, batched LAPACK per matrix)
    and the controller's hidden modes ``cd.hidden`` (``_minimal_part``): ``(n, states)``."""
    if cd.kmin is None:  # a ControllerData made by hand
        return _eigvals_batch(_closed_loop_matrix(cd.kbar, Av, Bv, Cv, Ap, Bp, Cp))
    lam = _eigvals_batch(_closed_loop_matrix(cd.kmin, Av, Bv, Cv, Ap, Bp, Cp))
    return np.concatenate([lam, np.broadcast_to(cd.hidden, (lam.shape[0], cd.hidden.size))], axis=1)


_LAPACK: dict = {}


def _lapack(name: str, *argtypes):
    """A LAPACK routine of scipy's ``cython_lapack`` as a ctypes function (Fortran: every argument
    by reference)."""
    if name not in _LAPACK:
        import ctypes

        from numba.core.extending import get_cython_function_address

        _LAPACK[name] = ctypes.CFUNCTYPE(None, *([ctypes.c_void_p] * len(argtypes)))(
            get_cython_function_address("scipy.linalg.cython_lapack", name))
    return _LAPACK[name]


def _eigvals_batch(A: np.ndarray) -> np.ndarray:
    """Eigenvalues of each real matrix ``A[k]``: scaling (``dgebal``), Hessenberg reduction
    (``dgehrd``) and LAPACK's small-matrix double-shift QR (``dlahqr``, no Schur vectors). For the
    ~100-state closed loops this is 1.3x faster than ``numpy.linalg.eigvals`` (``dgeev``, whose
    ``dhseqr`` takes the multishift path above 75 states) with the same accuracy (largest moduli
    within 2e-13 of ``dgeev``'s); a matrix on which ``dlahqr`` does not converge is handed to
    ``numpy.linalg.eigvals``. Per matrix: the same numbers whatever the batch."""
    import ctypes

    nb, n, _ = A.shape
    out = np.empty((nb, n), complex)
    if n == 0:
        return out
    gebal = _lapack("dgebal", *"jnalihsi")
    gehrd = _lapack("dgehrd", *"nihaltwli")
    lahqr = _lapack("dlahqr", *"tznihlhrwiizli")
    ci = ctypes.c_int
    N, lda, ilo, ihi, info = ci(n), ci(n), ci(1), ci(n), ci(0)
    lwork = ci(64 * n)
    wantt, wantz = ci(0), ci(0)
    job = ctypes.c_char(b"S")
    scale, tau, work = np.empty(n), np.empty(n), np.empty(64 * n)
    wr, wi, z = np.empty(n), np.empty(n), np.empty(1)
    ref = ctypes.byref
    for k in range(nb):
        H = np.array(A[k].T, order="C")  # the transpose in C order is A in Fortran order (same eigenvalues)
        gebal(ref(job), ref(N), H.ctypes.data, ref(lda), ref(ilo), ref(ihi), scale.ctypes.data, ref(info))
        gehrd(ref(N), ref(ilo), ref(ihi), H.ctypes.data, ref(lda), tau.ctypes.data, work.ctypes.data, ref(lwork),
              ref(info))
        if info.value == 0:
            lahqr(ref(wantt), ref(wantz), ref(N), ref(ilo), ref(ihi), H.ctypes.data, ref(lda), wr.ctypes.data,
                  wi.ctypes.data, ref(ilo), ref(ihi), z.ctypes.data, ref(ci(1)), ref(info))
        if info.value != 0:
            info.value = 0
            out[k] = np.linalg.eigvals(A[k])
        else:
            out[k] = wr + 1j * wi
    return out


def _plant_part(lot: dict, cd: ControllerData, cache: dict) -> tuple:
    """ZOH coefficients and lifted state space of every drive's VCM and PZT (shared by the
    controllers of one sampling and multirate filters)."""
    key = _plant_key(cd)
    if key not in cache:
        coef = {a: _zoh_coefficients(lot[a], cd.Ts / cd.multirate) for a in ("vcm", "pzt")}
        cache[key] = (coef, _effective_ss(lot["vcm"], cd, "vcm"), _effective_ss(lot["pzt"], cd, "pzt"))
    return cache[key]


def _evaluate_chunk(start: int, stop: int, lot: dict, cd: ControllerData, cache: dict) -> dict:
    coef, (Av, Bv, Cv), (Ap, Bp, Cp) = _plant_part(lot, cd, cache)
    a, b = cd.n_margin, cd.n_margin + cd.n_pes
    fmar, fpes = cd.f[:a], cd.f[a:b]
    # L on the margin grid and the PES variance (trapezoid rule over the PES lines plus the RRO
    # lines), per drive in one compiled pass (no (drives x lines) temporaries; a fixed order)
    dx = np.diff(fpes)
    wt = 0.5 * (np.concatenate([dx, [0.0]]) + np.concatenate([[0.0], dx]))
    n = Av.shape[0]
    var, var_a = np.empty(n), np.empty(n)
    Lr, Li = np.empty((n, a)), np.empty((n, a))
    audio = "audio" in cd.psd
    m = cd.multirate
    Z = np.stack([cd.resp[f"z_{q}"] for q in range(m)])
    Wv = np.stack([cd.resp[f"vcm_branch{q}"] for q in range(m)])
    Wp = np.stack([cd.resp[f"pzt_branch{q}"] for q in range(m)])
    c = [tuple(coef[x][k] for k in ("rr", "b1", "b0", "a1", "a0")) for x in ("vcm", "pzt")]
    kv, km = cd.resp["kvbar"], cd.resp["km"]
    C = np.ascontiguousarray
    _grid_pes_kernel(C(Z.real), C(Z.imag), C(Wv.real), C(Wv.imag), C(Wp.real), C(Wp.imag), c[0], c[1],
                     C(kv.real), C(kv.imag), C(km.real), C(km.imag), a, b, wt, C(cd.psd["fan"], float),
                     C(cd.psd["rv"], float), C(cd.psd["noise"], float),
                     C(cd.psd["audio"], float) if audio else np.zeros(b - a), C(cd.rro_powers, float), Lr, Li,
                     var, var_a)
    L = Lr + 1j * Li
    extra = {}
    if audio:  # an extra condition: the operating set plus the audio vibration at the head
        extra["pes_audio_3sigma_nm"] = 3.0 * np.sqrt(var + var_a)
    lam = _closed_loop_eigs(cd, Av, Bv, Cv, Ap, Bp, Cp)
    radius = np.max(np.abs(lam), axis=1)
    stable = radius < 1.0
    gm, pm, s_peak = _exact_margins(_ChunkLoop(lot, cd, coef), fmar, L[:, :a], lam, stable)
    pes = np.where(stable, 3.0 * np.sqrt(var), np.nan)
    out = {"index": np.arange(int(start), int(stop)), "pole_radius": radius, "stable": stable,
           "gm_db": gm, "pm_deg": pm, "s_peak_db": s_peak, "pes_3sigma_nm": pes}
    out.update({k: np.where(stable, v, np.nan) for k, v in extra.items()})
    return out


def evaluate_plants(plants: Iterable[DualStagePlant], cd: ControllerData) -> dict:
    """The vectorised evaluation of :func:`evaluate_chunk` on given drives instead of a drawn lot:
    ``plants``, a list of :class:`~hddlib.hardware.models.DualStagePlant` built from modal models
    (``vcm_modal``, ``pzt_modal``; e.g. the nominal drive or a design lot's true models). Returns
    the same arrays (``index`` is the position in ``plants``). Raises ``TypeError`` for a plant
    without modal models or a ``cd`` that is not a :class:`ControllerData`."""
    from .config import blas_threads

    if not isinstance(cd, ControllerData):
        raise TypeError(f"cd must be a ControllerData (prepare_controller), got {type(cd).__name__}")
    plants = list(plants)
    if not plants or any(getattr(p, "vcm_modal", None) is None or getattr(p, "pzt_modal", None) is None
                         for p in plants):
        raise TypeError("plants must be a non-empty list of DualStagePlant with vcm_modal and pzt_modal")
    lot = {k: {"f": np.array([getattr(p, f"{k}_modal").freq_hz for p in plants]),
               "zeta": np.array([getattr(p, f"{k}_modal").zeta for p in plants]),
               "r": np.array([getattr(p, f"{k}_modal").residue for p in plants])} for k in ("vcm", "pzt")}
    with blas_threads(1):
        return _evaluate_chunk(0, len(plants), lot, cd, {})


@dataclass(frozen=True)
class DriveEvaluation:
    """One drive of the lot evaluated with the general tools (:func:`evaluate_drive`), the
    reference for the vectorised chunk. An unstable drive has only ``index``, ``stable`` and
    ``pole_radius``: its margins, ``|S|`` peak and PES are not computed and are ``None`` (the
    chunk's arrays hold ``nan`` there).

    Attributes
    ----------
    index : int
        The drive's index in the lot.
    stable : bool
        Closed-loop stability of ``controller.loop`` on the drive (eigenvalues of the closed loop).
    pole_radius : float
        Largest closed-loop pole modulus (eigenvalues: exact to rounding).
    gm_db : float or None
        Gain margin of the dual-stage loop, dB, from ``controller.margins`` on a 4000-point log
        grid from 1 Hz to Nyquist (on the grid, not exact); ``None`` for an unstable drive.
    pm_deg : float or None
        Phase margin, degrees, on the same grid; ``None`` for an unstable drive.
    s_peak_db : float or None
        Peak of the dual-stage ``|S|``, dB, on the same grid; ``None`` for an unstable drive.
    pes_3sigma_nm : float or None
        Predicted PES 3σ under :func:`hddlib.hardware.levels.drive_disturbances`, nm (3 x
        :func:`hddlib.hardware.levels.pes_sigma`'s ``total``, a numerical integral on its grid);
        ``None`` for an unstable drive.
    """

    index: int
    stable: bool
    pole_radius: float
    gm_db: float | None = None
    pm_deg: float | None = None
    s_peak_db: float | None = None
    pes_3sigma_nm: float | None = None


def evaluate_drive(i: int, seed: int = 2027, controller: BaselineController | None = None,
                   spread: Spread | float | None = None) -> DriveEvaluation:
    """Drive ``i`` of the lot evaluated one by one with the general tools (a
    :class:`~hddlib.hardware.models.DualStagePlant`, ``controller.margins``, ``controller.loop`` and
    :func:`hddlib.hardware.levels.pes_sigma`): the reference for the vectorised chunk.

    Returns
    -------
    DriveEvaluation
        Stability, pole radius, margins, ``|S|`` peak and PES 3σ of the drive (the last four
        ``None`` for an unstable drive).
    """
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
        return DriveEvaluation(index=i, stable=False, pole_radius=err.max_pole_modulus)
    m = c.margins(p, f)["dual"]
    pes = 3 * lv.pes_sigma(loop, lv.drive_disturbances()).total
    return DriveEvaluation(index=i, stable=True, pole_radius=loop.max_pole_modulus, gm_db=m.gain_margin_db,
                           pm_deg=m.phase_margin_deg, s_peak_db=m.peak_sensitivity_db, pes_3sigma_nm=pes)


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


@dataclass(frozen=True)
class PairedComparison:
    """McNemar's exact test of two yields on the same drives (:func:`paired_comparison`). The
    counts are exact counts of the lot's verdicts; the p-value is exact (the binomial tail).

    Attributes
    ----------
    n_drives : int
        Drives of the lot.
    a_only : int
        Drives that pass with ``a`` and fail with ``b``.
    b_only : int
        Drives that pass with ``b`` and fail with ``a``.
    both : int
        Drives that pass with both.
    neither : int
        Drives that fail with both.
    p_value : float
        McNemar's exact two-sided p: the binomial test of ``a_only`` among the
        ``a_only + b_only`` discordant drives against 1/2 (``scipy.stats.binomtest``); 1.0
        without a discordant drive.
    yield_a_pct : float
        Yield of ``a``, % of the lot.
    yield_b_pct : float
        Yield of ``b``, % of the lot.
    difference_pct : float
        ``a - b``: ``(a_only - b_only) / n_drives``, % of the lot.
    """

    n_drives: int
    a_only: int
    b_only: int
    both: int
    neither: int
    p_value: float
    yield_a_pct: float
    yield_b_pct: float
    difference_pct: float


def paired_comparison(res_a: YieldResult, res_b: YieldResult, audio: bool = False) -> PairedComparison:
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
    PairedComparison
        The four counts of the pairs of verdicts, McNemar's exact p and the two yields.

    Raises
    ------
    TypeError
        An argument that is not a :class:`YieldResult`.
    ValueError
        Different drives (seed or index array), a streamed result without per-drive data, or
        ``audio=True`` for a result without the audio condition.

    Notes
    -----
    Only the discordant drives (``a_only``, ``b_only``) carry information about which
    controller is better on this population: two yields with overlapping intervals can differ
    significantly, and vice versa.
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
                             "(ControllerData.psd['audio'], e.g. hddlib.experiments.capstone.lot_yield(audio=True))")
    else:
        pa, pb = res_a.passed(), res_b.passed()
    a_only, b_only = int(np.sum(pa & ~pb)), int(np.sum(~pa & pb))
    m = a_only + b_only
    p = 1.0 if m == 0 else float(binomtest(a_only, m, 0.5, alternative="two-sided").pvalue)
    n = int(pa.size)
    return PairedComparison(n_drives=n, a_only=a_only, b_only=b_only, both=int(np.sum(pa & pb)),
                            neither=int(np.sum(~pa & ~pb)), p_value=p,
                            yield_a_pct=100.0 * float(np.mean(pa)), yield_b_pct=100.0 * float(np.mean(pb)),
                            difference_pct=100.0 * (a_only - b_only) / n)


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
    are read (to the bin width) and :meth:`YieldResult.histogram` gives.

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


@dataclass(frozen=True)
class YieldIntervals:
    """Wilson 95 % intervals of a lot's rates (:meth:`YieldResult.ci95`), as fractions in
    ``[0, 1]`` (:func:`wilson_interval` of the exact counts).

    Attributes
    ----------
    pass_fraction : tuple of float
        ``(lo, hi)`` of the fraction of drives that meet the spec.
    audio_pass_fraction : tuple of float or None
        ``(lo, hi)`` of the fraction that meets it with the audio vibration added; ``None`` if
        the audio condition was not evaluated.
    failures : dict
        Criterion (:data:`CRITERIA`) -> ``(lo, hi)`` of the fraction of drives that fail it.
    """

    pass_fraction: tuple
    audio_pass_fraction: tuple | None
    failures: dict


@dataclass
class YieldResult:
    """Per-drive results of a lot (arrays in drive order), the spec, and run facts.

    Returned by :func:`run_yield` and :func:`run_lot`. For a streamed run (``python -m hddlib
    yield``, :func:`run_yield` with ``sink``) :meth:`summary` and :meth:`histogram` are computed
    from ``tally`` (PES percentiles to 0.1 nm).

    Attributes
    ----------
    data : dict or None
        Name -> array over the drives of the lot, as :func:`evaluate_chunk` returns them:
        ``index``, ``pole_radius``, ``stable``, ``gm_db``, ``pm_deg``, ``s_peak_db``,
        ``pes_3sigma_nm`` (and ``pes_audio_3sigma_nm`` with the audio condition); ``None`` for a
        streamed run.
    spec : YieldSpec
        The spec the verdicts are taken against.
    seed : int
        Seed of the lot (drive ``i`` from child ``i`` of ``SeedSequence(seed)``).
    seconds : float
        Wall-clock time of the run, s (divided by the number of controllers of a :func:`run_lot`).
    workers : int or str
        Local worker processes (0: in this process), or the address of the Dask scheduler used.
    chunk : int
        Drives per task.
    meta : dict
        The controller's facts (:attr:`ControllerData.meta`).
    tally : LotTally or None
        The counts of a streamed run (a :class:`LotTally`); ``None`` when ``data`` is held.
    """

    data: dict | None
    spec: YieldSpec
    seed: int
    seconds: float
    workers: int | str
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

    def ci95(self) -> YieldIntervals:
        """Wilson 95 % intervals (fractions) of the pass fraction, of the audio pass fraction (if
        the audio condition was evaluated) and, per criterion, of the failure rate.

        Returns
        -------
        YieldIntervals
            The intervals as ``(lo, hi)`` pairs.
        """
        t = self._as_tally()
        audio = None if t.n_pass_audio is None else wilson_interval(t.n_pass_audio, t.n)
        return YieldIntervals(pass_fraction=wilson_interval(t.n_pass, t.n), audio_pass_fraction=audio,
                              failures={k: wilson_interval(v, t.n) for k, v in t.fails.items()})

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
        """JSON-ready summary (``json.dumps(hddlib.strict_json.encode_tree(s), allow_nan=False)``).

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

    def histogram(self) -> LotHistogram:
        """The lot's histograms of the PES 3σ and of the gain margin (the stable drives), on the
        fixed bins of :class:`LotTally`, with the counts and the spec they are drawn against
        (``hddlib.figures.production.plot_histogram`` draws them)."""
        t = self._as_tally()
        return LotHistogram(PES_BINS, t.pes_hist[1:PES_BINS.size].copy(), GM_BINS, t.gm_hist[1:GM_BINS.size].copy(),
                            t.n_gm_inf, t.n, t.n_pass, wilson_interval(t.n_pass, t.n), self.spec)


@dataclass(frozen=True)
class LotHistogram:
    """Histograms of a lot (:meth:`YieldResult.histogram`), counted in the fixed bins of
    :class:`LotTally` (exact counts of the lot's drives).

    Attributes
    ----------
    pes_edges_nm : ndarray
        Bin edges of the PES 3σ, nm (:data:`PES_BINS`, 0.1 nm).
    pes_counts : ndarray
        Stable drives per PES bin, ``len(pes_edges_nm) - 1`` counts (drives beyond the last edge
        are not counted here).
    gm_edges_db : ndarray
        Bin edges of the gain margin, dB (:data:`GM_BINS`, 0.1 dB).
    gm_counts : ndarray
        Stable drives with a finite gain margin per bin.
    n_gm_inf : int
        Stable drives without a phase crossover (GM = inf), not in ``gm_counts``.
    n_drives : int
        Drives in the lot.
    n_pass : int
        Drives that meet the spec.
    pass_ci95 : tuple of float
        Wilson 95 % interval of the pass fraction ``(lo, hi)``, fractions.
    spec : YieldSpec
        The spec of the verdicts (its PES and GM limits are drawn).
    """

    pes_edges_nm: np.ndarray = field(repr=False)
    pes_counts: np.ndarray = field(repr=False)
    gm_edges_db: np.ndarray = field(repr=False)
    gm_counts: np.ndarray = field(repr=False)
    n_gm_inf: int
    n_drives: int
    n_pass: int
    pass_ci95: tuple
    spec: YieldSpec


def _check_count(x: int, name: str, minimum: int) -> int:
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


def _check_timeout(t: float) -> float:
    if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)) or not (
            math.isfinite(t) and t > 0):
        raise ValueError(f"connect_timeout must be a positive finite number of seconds, got {t!r}")
    return float(t)


def _check_scheduler(scheduler: str | None) -> str | None:
    if scheduler is None:
        return None
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise ValueError(f"scheduler must be an address such as tcp://HOST:8786, got {scheduler!r}")
    return scheduler.strip()


_HOW_TO_START = ("start one with `dask scheduler` (it prints its address, tcp://HOST:8786) and its workers "
                 "with `dask worker tcp://HOST:8786`, or run without a scheduler address for a local cluster")


#: glibc settings of the local Dask workers (see :func:`_cluster`); for workers started by hand,
#: ``MALLOC_MMAP_THRESHOLD_=67108864 MALLOC_TRIM_THRESHOLD_=134217728 dask worker ...``.
WORKER_MALLOC_ENV = {"MALLOC_MMAP_THRESHOLD_": 1 << 26, "MALLOC_TRIM_THRESHOLD_": 1 << 27}


@contextmanager
def _cluster(workers: int, scheduler: str | None, timeout: float) -> Iterator[Client | None]:
    """A Dask client on a new local cluster of ``workers`` processes or on the scheduler at
    ``scheduler``; ``None`` for ``workers == 0`` without a scheduler (run in this process).
    :class:`ClusterError` in one line if the cluster cannot be started or reached."""
    if scheduler is None and workers == 0:
        yield None
        return
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler is None:
        import dask

        # Dask's nannies start workers with MALLOC_TRIM_THRESHOLD_=65536, which also turns off
        # glibc's dynamic mmap threshold: every array over 128 kB of a chunk was then mapped and
        # unmapped, page-faulting anew each chunk (a fifth of a 20000-drive run in system time).
        # A chunk's arrays are tens of MB, so keep them on the heap and trim above 128 MB.
        env = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}) or {})
        env.update(WORKER_MALLOC_ENV)
        try:
            with dask.config.set({"distributed.nanny.pre-spawn-environ": env}):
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


def _warm_worker() -> None:
    """Run on every worker as a lot starts, while the client prepares its controllers: the
    imports a chunk's controller data needs when it is unpickled (:mod:`hddlib.lti`, which
    imports python-control and scipy.signal: ~1.4 s of a new worker's first task otherwise)."""
    import hddlib.hardware.population  # noqa: F401
    import hddlib.lti  # noqa: F401


def _warm_workers(client: Client | None) -> list:
    """A :func:`_warm_worker` task on each worker of ``client`` (``None``: none), not waited for:
    the futures, to be held until the lot's own tasks are done."""
    if client is None:
        return []
    try:
        addrs = list(client.scheduler_info().get("workers", {}))
    except Exception:  # no scheduler information yet: the first chunks pay the imports
        return []
    return [client.submit(_warm_worker, workers=[a], allow_other_workers=False, pure=False) for a in addrs]


def _short(exc: BaseException, limit: int = 300) -> str:
    text = " ".join(f"{type(exc).__name__}: {exc}".split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


class _Progress:
    """A progress bar on stderr: ``tqdm`` if it is installed, else a plain line every 10 % (at
    most one every 2 s). Silent when ``show`` is false. Nothing is printed before the first chunk
    is done, so a run that fails at once reports its one error line alone."""

    def __init__(self, total: int, show: bool, label: str = "drives") -> None:
        self.total, self.show, self.label = int(total), bool(show), label
        self.done, self.bar, self._next, self._t = 0, None, 0.1, 0.0
        self.t0 = time.perf_counter()

    def update(self, k: int) -> None:
        if not self.show:
            return
        self.done += int(k)
        if self.bar is None and self._t == 0.0:
            try:
                from tqdm import tqdm
            except ImportError:
                self._t = -1.0
            else:
                import sys

                self.bar = tqdm(total=self.total, unit=" drives", file=sys.stderr, mininterval=0.5)
                self._t = 1.0
        if self.bar is not None:
            self.bar.update(int(k))
            return
        now = time.perf_counter()
        frac = self.done / self.total
        if frac >= self._next and (now - self._t >= 2.0 or self.done == self.total):
            import sys

            rate = self.done / max(now - self.t0, 1e-9)
            print(f"yield: {self.done}/{self.total} {self.label} ({100 * frac:.0f} %), {rate:.0f} drives/s",
                  file=sys.stderr, flush=True)
            self._t = now
            self._next = math.floor(frac * 10 + 1e-9) / 10 + 0.1

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _iter_chunks(cds: dict[str, ControllerData], bounds: list, seed: int, spread: Spread | float | None,
                 client: Client | None, window: int) -> Iterator[tuple]:
    """``(start, stop, results)`` of every chunk, **in drive order**, as they are done: in this
    process (``client`` ``None``) or on Dask with at most ``window`` tasks in flight (submitted
    ahead, gathered oldest first), so the memory held is a few chunks' whatever the lot size."""
    if client is None:
        for a, b in bounds:
            yield a, b, evaluate_chunk(a, b, seed, cds, spread)
        return
    from collections import deque
    from concurrent.futures import CancelledError

    from dask.distributed import KilledWorker

    try:
        cdf = client.scatter(cds, broadcast=True)
        pending: deque = deque()
        it = iter(bounds)
        for a, b in it:
            pending.append((a, b, client.submit(evaluate_chunk, a, b, seed, cdf, spread, pure=False)))
            if len(pending) >= window:
                break
        while pending:
            a, b, fut = pending.popleft()
            part = client.gather(fut)
            nxt = next(it, None)
            if nxt is not None:
                pending.append((*nxt, client.submit(evaluate_chunk, *nxt, seed, cdf, spread, pure=False)))
            yield a, b, part
    except (CancelledError, KilledWorker, OSError) as exc:  # OSError: the scheduler went away
        raise ClusterError(
            f"the Dask workers were lost before the lot was done ({_short(exc)}): the workers died or "
            "were stopped; on a local cluster this is usually memory (try a smaller chunk or fewer "
            "workers), with a scheduler check that its `dask worker` processes run") from None


def _run_chunks(cds: dict[str, ControllerData], n: int, ch: int, seed: int, spread: Spread | float | None,
                client: Client | None, show: bool, sink: Sink | None = None) -> tuple[dict | None, float]:
    """Every chunk of the lot as one task evaluating every controller of ``cds`` on ``client``
    (``None``: in this process). Without ``sink``: returns name -> concatenated arrays, and the
    wall-clock seconds. With ``sink``: calls ``sink(start, stop, results)`` for each chunk in drive
    order as it is done, keeps nothing, and returns ``(None, seconds)``."""
    bounds = [(a, min(a + ch, n)) for a in range(0, n, ch)]
    t0 = time.perf_counter()
    nw = 1
    if client is not None:
        try:
            nw = max(1, len(client.scheduler_info().get("workers", {})))
        except Exception:  # a client without scheduler_info (or not yet told): a modest window
            nw = 2
    parts = []
    prog = _Progress(n, show)
    try:
        for a, b, part in _iter_chunks(cds, bounds, seed, spread, client, window=max(4, 3 * nw)):
            if sink is None:
                parts.append(part)
            else:
                sink(a, b, part)
            prog.update(b - a)
    finally:
        prog.close()
    seconds = time.perf_counter() - t0
    if sink is not None:
        return None, seconds
    out = {k: {q: np.concatenate([p[k][q] for p in parts]) for q in parts[0][k]} for k in cds}
    return out, seconds


#: Relative distance to a limit below which a drive's verdict is a knife edge (closed-loop radius
#: 1 ± 1e-5, a margin at its spec ± 1e-5 relative): another machine or BLAS kernel could flip it.
#: Ten times the median spread of the per-drive values of the capstone's designed controllers
#: between two OpenBLAS kernels (1e-6; the evaluation itself agrees to ~1e-11, the designs carry
#: their solver's rounding): at 1e-6 the band's own edge was within that spread (a drive at
#: |S| = 6 dB + 1.4e-6 relative with one kernel, + 0.7e-6 with another).
KNIFE_EDGE = 1e-5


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


def run_yield(n_drives: int, controller: ControllerLike | None = None, seed: int = 2027, chunk: int = 100,
              workers: int = 2, scheduler: str | None = None, spec: YieldSpec = DEFAULT_SPEC,
              spread: Spread | float | None = None, progress: bool | None = None,
              connect_timeout: float = CONNECT_TIMEOUT, sink: Sink | None = None,
              prepared: ControllerData | None = None) -> YieldResult:
    """Evaluate a lot of ``n_drives`` drives (module docstring) and return a :class:`YieldResult`.

    ``workers``: worker processes of a local Dask cluster (0: run in this process);
    ``scheduler``: address of an existing Dask scheduler (then ``workers`` is ignored);
    ``connect_timeout``: seconds to wait for that scheduler; ``chunk``: drives per task;
    ``progress``: a progress bar on stderr (tqdm if installed, else a line every 10 %; default:
    for lots over 5000 drives); ``sink``: stream the lot instead of holding it, ``sink(start,
    stop, arrays)`` called for each chunk in drive order as it is done (the result then carries a
    :class:`LotTally`, no per-drive data: memory independent of ``n_drives``); ``prepared``: a
    :class:`ControllerData` instead of ``controller``.
    The results do not depend on ``chunk``, ``workers`` or ``scheduler`` (see
    :func:`evaluate_chunk` for which numbers are bit for bit the same).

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
    if sink is not None and not callable(sink):
        raise TypeError(f"sink must be a callable sink(start, stop, arrays), got {type(sink).__name__}")
    user = None if sink is None else (lambda a, b, parts: sink(a, b, parts["_"]))
    pre = None if prepared is None else {"_": prepared}
    return run_lot({"_": controller}, n_drives, seed, chunk, workers, scheduler, spec, spread, progress,
                   prepared=pre, connect_timeout=connect_timeout, sink=user)["_"]


def run_lot(controllers: dict, n_drives: int, seed: int = 2027, chunk: int = 100, workers: int = 2,
            scheduler: str | None = None, spec: YieldSpec = DEFAULT_SPEC, spread: Spread | float | None = None,
            progress: bool | None = None, prepared: dict | None = None,
            connect_timeout: float = CONNECT_TIMEOUT, sink: Sink | None = None) -> dict:
    """Several controllers on the same lot in one run: name -> :class:`YieldResult`.

    ``controllers``: name -> controller (``None``: the hardware baseline), or pass ``prepared``
    (name -> :class:`ControllerData`, e.g. with a disturbance added to ``psd``) instead. Each task
    draws its chunk of drives once and evaluates every controller on it (:func:`evaluate_chunk`),
    so the lot is drawn once per run, not once per controller. Each result's ``seconds`` is the
    run's wall-clock time divided by the number of controllers. ``sink``: stream the lot,
    ``sink(start, stop, {name: arrays})`` per chunk in drive order; the results then carry a
    :class:`LotTally` each instead of per-drive data. Other arguments as :func:`run_yield`; the
    results do not depend on ``chunk``, ``workers`` or ``scheduler``."""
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
        warm = _warm_workers(client)  # the workers import while this process prepares
        if prepared is None:
            prepared = {k: prepare_controller(c) for k, c in controllers.items()}
        show = (n * len(prepared) > 5000) if progress is None else bool(progress)
        tallies = None
        tee = None
        if sink is not None:
            tallies = {k: LotTally(spec) for k in prepared}

            def tee(a, b, parts):
                for k, t in tallies.items():
                    t.add(parts[k])
                sink(a, b, parts)

        data, seconds = _run_chunks(prepared, n, ch, seed, spread, client, show, tee)
        del warm
    wk = scheduler if scheduler is not None else w
    return {k: YieldResult(None if data is None else data[k], spec, seed, seconds / len(prepared), wk, ch,
                           prepared[k].meta, None if tallies is None else tallies[k])
            for k in prepared}
