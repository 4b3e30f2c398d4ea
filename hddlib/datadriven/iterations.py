"""The mixed H2/H-infinity iteration of Bagherieh & Horowitz (Sec. IV-C, Fig. 2, Eqs. 24-41).

Each iteration ``k``:

1. normalises every loop's plant factors by ``P = N X_{k-1} + M Y_{k-1}`` of the previous
   controller (Eq. 41; at ``k = 1`` by the initial controller), so that ``P_{k-1} = 1``;
2. builds one convex program over the controller coefficients ``rho`` (Eqs. 15-16), with the
   factor values lifted as variables:

   * every H-infinity constraint ``||W H_i||_inf < 1`` as condition I (Theorem IV.1, Eq. 31):
     ``||W num_i|| <= Re(P_i)``, a second-order cone per plant and frequency; or as condition II
     (Karimi & Kammer): ``||W num_i||^2 <= 2 Re(P_i) - 1``, a rotated cone;
   * every averaged H2 quantity (Eq. 26) through the upper bound of Theorem IV.2 (Eqs. 33-37):
     ``||a_ik||^2 <= t_ik (2 Re(P_ik) - 1)`` (Eqs. 35-36 with the optimal Gamma: a rotated cone),
     ``(1/l) sum_i sum_k t_ik`` being the bound;
3. stage 1 (``k = 1``): H-infinity constraints only, maximising the smallest condition margin
   (scale fixed by ``mean Re P = 1``); stage 2 (``k = 2``): minimise the H2 objective; stage 3
   (``k >= 3``): the H2 objective plus the H2 constraints (Fig. 2 flowchart).

The H2 quadrature uses one-sided power spectral densities ``S(f)`` (units^2/Hz) and trapezoidal
weights over the design grid (Hz): ``var = sum_k w_k S(f_k) |H(f_k)|^2``.

No uncertified loop is handed back: every iterate is re-checked against its own program
(:func:`certify_iterate`) and, when the problem states its controllers' poles
(``MixedProblem.ctrl_poles``), by the Nyquist criterion on the measured lines
(:func:`certify_nyquist`); the initial controller is checked the same way before the first
solve, a stage-1 solve the test shows destabilising never renormalises a retry (Eq. 41), and
with ``on_failure="stop"`` (the designs) an iteration ``k > 1`` that fails ends the design with
its last certified iterate (:class:`DesignStoppedWarning`, ``MixedResult.stop_reason``).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ._blas import one_blas_thread
from .conditions import Loop, denominator_coefs, numerator_coefs
from .conic import ConicProgram, DesignError, SolveInfo
from .factorizations import normalize_factors
from .grids import _nyquist_core
from .lifted_ipm import Lifting

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = ["HinfSpec", "H2Term", "MixedProblem", "IterationRecord", "MixedResult", "run_mixed",
           "trapezoid_weights", "certify_iterate", "certify_result", "certify_nyquist", "DesignStoppedWarning"]


class DesignStoppedWarning(UserWarning):
    """A design ended before its last iteration: an iteration ``k > 1`` failed (a solver failure,
    a failed re-check of :func:`certify_iterate`, or the Nyquist test of :func:`certify_nyquist`)
    and the design returns its last certified iterate. The message and the result's
    ``stop_reason`` say which iteration failed and why."""


def trapezoid_weights(freq_hz: np.ndarray) -> np.ndarray:
    """Trapezoidal quadrature weights (Hz) on a grid: ``sum(w * g) ~ integral g df``.

    ``freq_hz`` must be 1-D, finite and strictly increasing with at least two lines (a decreasing
    grid would give negative weights); raises ``ValueError``/``TypeError`` naming it otherwise.
    """
    from ..validation import check_grid

    f = check_grid(freq_hz, name="freq_hz", min_size=2)
    w = np.zeros_like(f)
    d = np.diff(f)
    w[:-1] += d / 2
    w[1:] += d / 2
    return w



#: Gap and feasibility tolerance of every convex solve of the designs. The iterates carry each
#: solve's error to the next, so it sets how many digits of a design are the same on every machine:
#: with 1e-5, SIMO1's final RMS errors differed by 1e-6 to 3e-4 (relative) between OpenBLAS's
#: Haswell and Sandybridge kernels, the fourth printed digit; with 1e-8 by 1e-8, in the same number
#: of iterations and about the same time (the interior-point method converges fast at the end).
DESIGN_TOL: float = 1e-8


@dataclass
class HinfSpec:
    """``||W H_i||_inf < 1`` for every plant of ``loop``, imposed at every line of the problem.

    Attributes
    ----------
    loop : str
        The loop it constrains, a key of :attr:`MixedProblem.loops` (e.g. ``"single"``,
        ``"dual"``).
    tf : str
        The closed loop ``H``, a name of :mod:`~hddlib.datadriven.conditions` (``"S"``, ``"T"``,
        ``"U_r_u0"``, ``"E_w_e"``, ...).
    weight : object
        ``W``: a callable ``f_hz -> |W|`` (an array on the lines, or a number), a number, or a
        constant matrix (a left factor ``(r, n_in)`` for ``U_r_u`` / ``U_w_u``, a column
        ``(n_in, 1)`` for ``E_w_e``; see :func:`~hddlib.datadriven.conditions.numerator_coefs`).
        The bound is ``sigma_max(W H_i) < 1`` (for a scalar weight ``|H| < 1/|W|``).
    label : str
        The name of the constraint in :attr:`IterationRecord.hinf_worst` and the reports; ``""``:
        ``"<loop>:<tf>"`` is used.
    """

    loop: str
    tf: str
    weight: Callable[[np.ndarray], ArrayLike] | ArrayLike
    label: str = ""

    def weight_on(self, f: np.ndarray):
        w = self.weight
        if callable(w):
            return np.asarray(w(np.asarray(f, float)), float)
        return w


@dataclass
class H2Term:
    """An averaged variance ``(1/l) sum_i sum_c ||H_{c,i} sqrt(S_c)||_2^2`` (Eqs. 50-55), by the
    trapezoidal quadrature over the design lines (:attr:`MixedProblem.design_mask`).

    Attributes
    ----------
    name : str
        Its key in :attr:`IterationRecord.h2`, ``h2_bound``, ``etas`` and ``slacks``.
    loop : str
        The loop of the closed loops, a key of :attr:`MixedProblem.loops`.
    components : list
        ``(tf, psd)`` pairs: a closed-loop name of :mod:`~hddlib.datadriven.conditions` and the
        one-sided PSD of its input (input units^2/Hz), an array on every line of the problem,
        shape ``(F,)``, or a number (the stability-only lines have zero quadrature weight).
    eta : float or None
        The bound of Eq. 26 (output units^2, positive), imposed from stage 3; ``None`` for the
        objective of Eq. 27.
    """

    name: str
    loop: str
    components: list
    eta: float | None = None


@dataclass
class MixedProblem:
    """Everything one mixed design needs; see :func:`run_mixed`.

    Attributes
    ----------
    freq_hz : ndarray
        Every line of the design, Hz, shape ``(F,)``: the design lines, then any stability-only
        lines (``design_mask``).
    Ts : float
        Sampling time, s.
    BZ : ndarray
        Factor channel values from coefficients, complex, shape ``(V, F, n_coef)``:
        ``Z_v(f_k) = BZ[v, k] @ rho``.
    coef_channel : ndarray
        The channel each coefficient feeds, shape ``(n_coef,)`` (used for the column scaling).
    loops : dict
        Loop name -> :class:`~hddlib.datadriven.conditions.Loop` with the *unnormalised* plant
        factors.
    hinf : list
        The :class:`HinfSpec` constraints, imposed at every stage.
    objective : H2Term
        The H2 objective (``eta=None``), minimised from stage 2.
    constraints : list
        The :class:`H2Term` constraints (each with its ``eta``), imposed from stage 3.
    init : dict
        Loop name -> ``(X0 (n_in, F), Y0 (F,))`` factor values of the initial controller used to
        normalise at iteration 1; a loop not listed (or ``None``) is not normalised there.
    condition : str
        ``"I"`` (Theorem IV.1, Eq. 31) or ``"II"`` (Karimi & Kammer) for the H-infinity
        constraints.
    n_iter : int
        Iterations of Fig. 2 (stage 1, 2, then 3), ``>= 1``; the stopping rule of the designs
        lowers it in place to the iteration where it ended.
    backoff : float
        Relative back-off of the H-infinity constraints: the program imposes
        ``(1 + backoff) sigma(W H) < 1``, so an answer met to the solver's tolerance still meets
        the bound.
    tol : float
        Gap and feasibility tolerance of every convex solve (default :data:`DESIGN_TOL`).
    ctrl_stab : list
        Controller-only conditions (Theorem IV.3, Eq. 39 form) as ``(name, rows)``, ``rows``
        complex ``(P, n_coef)``, ``q = rows @ rho`` at ``P`` points: ``Re q >= 0`` at the first
        solve, then ``Re(q_prev* q) >= stab_delta |q_prev|^2`` with ``q_prev`` of the previous
        solution.
    ctrl_stab_dense : list
        The same conditions, ``(name, rows)``, on many more points (same order as ``ctrl_stab``).
        Every solve is checked on them and violated points join the program (on the program's
        points alone a ``K_v`` pole crossed the circle between two points, seen with condition
        II); :func:`certify_iterate` checks the roots of ``q`` they determine.
    ctrl_ratio_min : list
        ``(name, a, b, r_min)``: the ratio ``(a . rho)/(b . rho)`` of two real linear functions of
        the coefficients stays ``>= r_min`` (e.g. ``K_v``'s integral gain), written linearly with
        the sign of ``b . rho`` at the previous controller.
    design_mask : ndarray or None
        ``True`` on the design lines, which carry the H2 quadrature; ``False`` on stability-only
        lines (H-infinity and stability conditions only), shape ``(F,)``. ``None``: every line
        is a design line.
    stage1_retries : int
        Stage 1 is solved again, normalised by its own solution (Eq. 41), while the margin is not
        positive, at most this many times.
    soft_h2 : bool
        The H2 constraints with an exact penalty, ``J <= eta (1 + s)``, ``s >= 0`` penalised
        (:attr:`IterationRecord.slacks`); ``False``: as hard constraints.
    penalty : float
        The objective's weight of each slack ``s`` of ``soft_h2``.
    prune_below : float
        Active set from stage 3 on: an H-infinity cone is left out when its ratio ``||W H||`` at
        the previous iterate is below this (violated cones are added back and the step solved
        again); ``<= 0`` keeps every cone.
    prune_below_early : float
        The same threshold at iterations 1 and 2, whose reference (the initial controller, then
        the stage-1 point) is far from the solution.
    Z0 : ndarray or None
        Channel values of the initial controller, complex, shape ``(V, F)``: the reference of the
        active set at iteration 1 (they need not lie in the parameterisation; only the closed
        loops they give are used), and of the Nyquist test of ``K0`` for a loop without ``init``.
    stab_delta : float
        The ``delta`` of the controller-only conditions after the first solve, dimensionless
        (relative to ``|q_prev|^2``).
    monitors : list
        :class:`H2Term` quantities evaluated on every iterate but not in the program (the SIMO
        design reports the single-stage error variance this way).
    solver : str
        ``"auto"``: each program by the lifted interior-point method
        (:mod:`~hddlib.datadriven.lifted_ipm`), Clarabel for a program it hands back or whose
        answer fails the re-check; ``"clarabel"``: Clarabel only; ``"lifted"``: the lifted method
        only, no fallback (a program it hands back is a :class:`DesignError`).
    ctrl_poles : callable or None
        ``rho -> {loop name: poles (z-plane) of that loop's controller K = X/Y}``, exact (roots of
        the controller's denominator polynomial). With it every iterate is certified by the
        Nyquist criterion on the lines (:func:`certify_nyquist`); the designs of
        :mod:`hddlib.datadriven` set it. ``None``: no Nyquist certificate.
    init_poles : dict or None
        Loop name -> poles of the initial controller ``K0`` of that loop: with ``ctrl_poles`` set,
        ``K0`` (its factors ``init[loop]``, or the channel values ``Z0``) is checked by the same
        test before iterating. ``None``: not checked.
    init_response : dict or None
        Loop name -> callable ``f_hz ->`` the initial controller's exact (scalar) response: the
        ``K0`` test then needs the lines to resolve only the plant
        (:func:`~hddlib.datadriven.grids.nyquist_on_lines`, ``ctrl``).
    on_failure : str
        ``"raise"``: an iteration that fails raises :class:`DesignError`; ``"stop"``: an iteration
        ``k > 1`` that fails ends the design with the certified iterates before it
        (:attr:`MixedResult.stop_reason`, and a :class:`DesignStoppedWarning` unless
        ``quiet_stop`` says the stop is a stopping rule).
    quiet_stop : callable or None
        ``(error, n_certified) -> bool``: ``True`` when a stop of ``on_failure="stop"`` is the
        design's stopping rule (no warning); ``None``: every stop warns.
    """

    freq_hz: np.ndarray
    Ts: float
    BZ: np.ndarray
    coef_channel: np.ndarray
    loops: dict
    hinf: list
    objective: H2Term
    constraints: list = field(default_factory=list)
    init: dict = field(default_factory=dict)
    condition: str = "I"
    n_iter: int = 10
    backoff: float = 1e-3
    tol: float = 1e-8  # DESIGN_TOL
    ctrl_stab: list = field(default_factory=list)
    # The same controller-only conditions, (name, rows), on many more points (same order as ctrl_stab). Every
    # solve is checked on them and violated points join the program: on the program's points alone
    # a K_v pole crossed the circle between two points (seen with condition II).
    ctrl_stab_dense: list = field(default_factory=list)
    # (name, a, b, r_min): the ratio (a . rho)/(b . rho) of two real linear functions of the
    # coefficients stays >= r_min (e.g. K_v's integral gain), written linearly with the sign of
    # b . rho at the previous controller.
    ctrl_ratio_min: list = field(default_factory=list)
    design_mask: np.ndarray | None = None
    # Stage 1 is solved again, normalised by its own solution, while the margin is not positive,
    # at most stage1_retries times. The margin of that fixed-point iteration is not monotone and
    # can creep up slowly (seen, on a small synthetic drive: -1.6, -2.0, -1.5, -0.33, -0.19, -0.12,
    # then positive at the seventh solve).
    stage1_retries: int = 8
    soft_h2: bool = True
    penalty: float = 100.0
    # Active set: a cone is left out when its ratio ||W H|| at the reference controller is below
    # prune_below (violated cones are added back and the step solved again). Measured on SIMO1:
    # 0.5 -> 22 solves, 20-22 s; 0.3 -> 16 solves, 13-14 s; 0.1 -> larger programs, 18 s.
    prune_below: float = 0.3
    # The same threshold at stages 1 and 2 (k = 1, 2), where the reference (the initial controller, then
    # the stage-1 point) is far from the solution: with 0.3 the active set moved and stage 1 took
    # 4-6 solves, stage 2 two; with 0.1 one each (SIMO1, 10 iterations: 20.0-21.7 s -> 16.3-18.8 s).
    prune_below_early: float = 0.1
    # Channel values (V, F) of the initial controller: the reference for the active set at k = 1
    # (they need not lie in the parameterisation; only the closed loops they give are used).
    Z0: np.ndarray | None = None
    stab_delta: float = 0.05
    monitors: list = field(default_factory=list)
    # "auto": each program by the lifted interior-point method (lifted_ipm), Clarabel for a
    # program it hands back or whose answer fails the re-check; "clarabel": Clarabel only;
    # "lifted": the lifted method only, no fallback (a program it hands back is a DesignError)
    solver: str = "auto"
    # rho -> {loop name: poles (z-plane) of that loop's controller K = X/Y}, exact (roots of the
    # controller's denominator polynomial, i.e. eigenvalues of its companion matrix). With it
    # every iterate is certified by the Nyquist criterion on the lines (certify_nyquist); the
    # designs of hddlib.datadriven set it. None: no Nyquist certificate.
    ctrl_poles: Callable | None = None
    # {loop name: poles of the initial controller K0 of that loop}: with ctrl_poles set, K0 (its
    # factors init[loop], or the channel values Z0) is checked by the same test before iterating.
    init_poles: dict | None = None
    # {loop name: callable f_hz -> the initial controller's exact (scalar) response}: the K0 test
    # then needs the lines to resolve only the plant (grids.nyquist_on_lines, ctrl)
    init_response: dict | None = None
    # "raise": an iteration that fails raises DesignError; "stop": an iteration k > 1 that fails
    # ends the design with the certified iterates before it (MixedResult.stop_reason, and a
    # DesignStoppedWarning unless quiet_stop(error, n_certified) says the stop is a stopping rule)
    on_failure: str = "raise"
    quiet_stop: Callable | None = None

    def __post_init__(self) -> None:
        if self.solver not in ("auto", "clarabel", "lifted"):
            raise ValueError(f"solver must be 'auto' or 'clarabel' (or 'lifted': the lifted interior-point method "
                             f"only, no fallback), got {self.solver!r}")
        if self.on_failure not in ("raise", "stop"):
            raise ValueError(f"on_failure must be 'raise' or 'stop', got {self.on_failure!r}")
        if self.condition not in ("I", "II"):
            raise ValueError(f"condition must be 'I' (Theorem IV.1) or 'II' (Karimi & Kammer), got {self.condition!r}")
        if int(self.n_iter) != self.n_iter or self.n_iter < 1:
            raise ValueError(f"n_iter must be an integer >= 1, got {self.n_iter!r}")
        for s in self.hinf:
            if s.loop not in self.loops:
                raise ValueError(f"H-infinity constraint on unknown loop {s.loop!r}")
        for t in [self.objective, *self.constraints]:
            if t.loop not in self.loops:
                raise ValueError(f"H2 term {t.name!r} on unknown loop {t.loop!r}")
            if t.eta is not None and not t.eta > 0:
                raise ValueError(f"H2 bound eta of {t.name!r} must be positive, got {t.eta!r}")


@dataclass
class IterationRecord:
    """One certified iterate of :func:`run_mixed` (what its callback receives).

    Attributes
    ----------
    k : int
        The iteration, 1-based (the stage-1 retries do not count).
    stage : int
        1 (H-infinity only, maximal margin), 2 (H2 objective) or 3 (objective and H2
        constraints).
    rho : ndarray
        The controller coefficients of the iterate, real, shape ``(n_coef,)``.
    h2 : dict
        H2 term name -> its true averaged variance for this controller on the design lines
        (objective and every constraint, at every stage; units of the term's output squared).
    h2_bound : dict
        H2 term name -> the solver's upper bound of it (Theorem IV.2), for the terms in this
        iteration's program only (none at stage 1).
    hinf_worst : dict
        Constraint label -> ``max_i max_k sigma(W H_i)`` over the plants and every line of the
        problem (stability-only lines included, no back-off): below 1 is met, on the lines.
    info : SolveInfo
        The last solve of the iteration, with ``seconds`` replaced by the solve and build time of
        all its solves (the active-set rounds), ``fallbacks`` summed over them, and ``note``
        naming the cones kept and the solves.
    margin : float or None
        Stage 1's condition margin ``tau`` (positive for a kept iterate); ``None`` at stages 2-3.
    solves : int
        Stage 1: the stage-1 solves it took (retries included, each normalised by the one
        before); else 1. The active-set rounds are in ``info.note``.
    etas : dict
        H2 constraint name -> the bound ``eta`` imposed at this iteration (empty before stage 3).
    slacks : dict
        H2 constraint name -> the relative violation ``s`` the exact penalty allowed (``J <= eta
        (1 + s)``; 0 = met); empty before stage 3 or without ``soft_h2``.
    nyquist : dict
        Loop name -> list of :class:`~hddlib.datadriven.grids.NyquistOnLines`, one per plant
        (:func:`certify_nyquist`); empty without ``problem.ctrl_poles``.
    """

    k: int
    stage: int
    rho: np.ndarray
    h2: dict            # name -> average variance on the grid (true value for the new controller)
    h2_bound: dict      # name -> the solver's upper bound (Theorem IV.2), for the terms in the program
    hinf_worst: dict    # label -> max_i max_k sigma(W H_i) on the design grid
    info: SolveInfo
    margin: float | None = None
    solves: int = 1
    etas: dict = field(default_factory=dict)  # H2 bounds imposed at this iteration
    slacks: dict = field(default_factory=dict)  # relative violation allowed by the exact penalty (0 = met)
    # loop name -> list of NyquistOnLines per plant (certify_nyquist; empty without problem.ctrl_poles)
    nyquist: dict = field(default_factory=dict)


@dataclass
class MixedResult:
    """Every certified iterate of :func:`run_mixed`; :attr:`rho` is the last one's coefficients.

    Attributes
    ----------
    problem : MixedProblem
        The problem that was run.
    records : list
        The certified iterates, one :class:`IterationRecord` per iteration, in order.
    seconds : float
        Wall time of the run, s (the initial controller's Nyquist test included).
    stop_reason : str or None
        Why the iteration ended before ``problem.n_iter``: the failed iteration's
        :class:`DesignError` text (also when ``problem.quiet_stop`` took the stop for the
        stopping rule and no warning was issued); ``None`` when it ran to the end, ``n_iter``
        lowered by the stopping rule included.
    stop_error : DesignError or None
        That error; ``None`` with ``stop_reason``.
    """

    problem: MixedProblem
    records: list
    seconds: float
    stop_reason: str | None = None
    stop_error: DesignError | None = None

    @property
    def rho(self) -> np.ndarray:
        """The last certified iterate's controller coefficients."""
        return self.records[-1].rho

    @property
    def fallbacks(self) -> int:
        """Solves of the design that the lifted interior-point method handed to Clarabel
        (:attr:`~hddlib.datadriven.conic.SolveInfo.fallbacks`, summed over the iterations)."""
        return sum(r.info.fallbacks for r in self.records)


# ---------------------------------------------------------------------------------------------
def _complex_rows(C: np.ndarray, zc: np.ndarray):
    """Real/imag rows of ``sum_v C[..., v] Z_v(k)``: ``C (l, F, q, V)`` -> vals ``(l, F, q, 2V)``."""
    re = np.stack([C.real, -C.imag], axis=-1).reshape(*C.shape[:-1], -1)
    im = np.stack([C.imag, C.real], axis=-1).reshape(*C.shape[:-1], -1)
    cols = np.broadcast_to(zc[None, :, None, :], re.shape)
    return cols, re, im


def quad_weights(problem: MixedProblem) -> np.ndarray:
    """Trapezoidal weights on the design points (zero on stability-only points)."""
    f = problem.freq_hz
    m = np.ones(f.size, bool) if problem.design_mask is None else np.asarray(problem.design_mask, bool)
    w = np.zeros(f.size)
    w[m] = trapezoid_weights(f[m])
    return w


def _h2_value(loop: Loop, term: H2Term, Z: np.ndarray, w: np.ndarray) -> float:
    P = np.einsum("lfv,vf->lf", denominator_coefs(loop), Z)
    tot = 0.0
    for tf, psd in term.components:
        a = np.einsum("lfqv,vf->lfq", numerator_coefs(loop, tf), Z)
        tot += np.sum(w * psd * np.sum(np.abs(a) ** 2, axis=2) / np.abs(P) ** 2)
    return float(tot / P.shape[0])


def evaluate_terms(problem: MixedProblem, Z: np.ndarray) -> tuple[dict, dict]:
    """True averaged H2 values and worst H-infinity ratios on the design grid for channel values Z."""
    w = quad_weights(problem)
    h2 = {t.name: _h2_value(problem.loops[t.loop], t, Z, w) for t in [problem.objective, *problem.constraints]}
    from .conditions import closed_loop

    hw = {}
    for s in problem.hinf:
        r = closed_loop(problem.loops[s.loop], s.tf, Z, s.weight_on(problem.freq_hz))
        hw[s.label or f"{s.loop}:{s.tf}"] = float(np.max(r))
    return h2, hw


def _near_zero_stab(problem: MixedProblem, rho_prev, rel: float = 0.1) -> list:
    """Dense points where the previous controller's ``|q|`` is below ``rel`` times its median: a pole
    close to the circle, where the condition changes fastest. They join the program from the first
    solve of the iteration (otherwise they are typically found violated and the step solved again)."""
    out = [None] * len(problem.ctrl_stab)
    if rho_prev is None:
        return out
    for j, (_name, Bd) in enumerate(problem.ctrl_stab_dense):
        if Bd.shape[0] < 3:
            continue
        qa = np.abs(Bd @ rho_prev)
        idx = np.flatnonzero(qa < rel * np.median(qa))
        if idx.size:
            out[j] = Bd[idx]
    return out


def _add_violated_stab(problem: MixedProblem, rho: np.ndarray, rho_prev, extra_stab: list) -> int:
    """Check the controller-only conditions on ``problem.ctrl_stab_dense``; add violated points
    (and two neighbours each side) to ``extra_stab`` in place; return how many were added."""
    added = 0
    for j, (_name, Bd) in enumerate(problem.ctrl_stab_dense):
        q = Bd @ rho
        qp = np.ones(Bd.shape[0]) if rho_prev is None else Bd @ rho_prev
        aq = np.maximum(np.abs(qp), 1e-300)
        delta = 0.0 if rho_prev is None else problem.stab_delta
        # The program asks Re(qp* q)/|qp|^2 >= delta; between its points an active row dips a little
        # (seen: 1 % of delta). What the winding argument needs is Re(qp* q) > 0: a point counts as
        # violated when it keeps less than half of delta (or, at k = 1, when Re q < 0).
        # dimensionless: relative to |qp|^2 (k > 1) or to the largest |q| (k = 1, qp = 1), so the
        # test does not depend on the units of the coefficients
        ref = aq * aq if rho_prev is not None else np.full(aq.shape, max(float(np.max(np.abs(q))), 1e-300))
        m = (np.real(np.conj(qp) * q) - 0.5 * delta * aq * aq) / ref
        bad = np.flatnonzero(m < -1e-9)
        rows = []
        if bad.size:
            idx = np.unique(np.clip((bad[:, None] + np.arange(-2, 3)[None, :]).ravel(), 0, Bd.shape[0] - 1))
            rows.append(Bd[idx])
        # (A root can still cross the circle between two dense points when the previous controller
        # had one just inside it: both phases turn by ~pi there and Re(qp* q) stays > 0 at the
        # points. The certificate, certify_iterate, checks the roots themselves. Adding rows at the
        # angles of such roots was tried: with the dense circle on the program's radius it ended in
        # a NumericalError of the solver, so it is not done.)
        if rows:
            new = np.vstack(rows)
            extra_stab[j] = new if extra_stab[j] is None else np.vstack([extra_stab[j], new])
            added += new.shape[0]
    return added


def _stab_series(problem: MixedProblem, j: int):
    """Power-series coefficients ``(K, n_coef)`` of the dense controller-condition rows ``j``:
    ``Bd(theta) = sum_k C[k] e^{-j k theta}`` on the stated circle, from the samples on
    ``theta = linspace(0, pi, n)`` (real coefficients: the lower half circle is the conjugate).
    ``None`` when the rows are not of that form (too few points, or negative powers present).
    Cached on the problem."""
    cache = problem.__dict__.setdefault("_stab_series_cache", {})
    Bd = problem.ctrl_stab_dense[j][1]
    key = (j, id(Bd), Bd.shape)
    if key in cache:
        return cache[key]
    out = None
    n = Bd.shape[0]
    if n >= 64:
        full = np.concatenate([Bd, np.conj(Bd[-2:0:-1])], axis=0)  # theta_k = 2 pi k / N, N = 2n - 2
        C = np.fft.ifft(full, axis=0)  # C[k]: coefficient of e^{-j k theta}
        mags = np.max(np.abs(C), axis=1)
        top = float(mags.max())
        N = full.shape[0]
        if top > 0 and float(mags[N // 2:].max()) <= 1e-9 * top:  # analytic: no negative powers
            sig = np.flatnonzero(mags[:N // 2] > 1e-15 * top)
            K = int(sig[-1]) + 1 if sig.size else 1
            if K < min(N // 4, 1000):
                out = C[:K]
    cache[key] = out
    return out


def _outside_root_angles(ser: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Angles in [0, pi] of the roots of ``q`` outside the stated circle (``|u| < 1`` for the
    series variable ``u = r/z``), from its series coefficients."""
    c = ser @ rho
    c = np.real_if_close(c, tol=1e6)
    nz = np.flatnonzero(np.abs(c) > 1e-13 * np.max(np.abs(c)))
    if nz.size < 2:
        return np.zeros(0)
    c = c[: nz[-1] + 1]
    u = np.roots(c[::-1])
    u = u[np.abs(u) < 1.0 - 1e-12]
    th = np.mod(-np.angle(u), 2 * np.pi)
    th = np.where(th > np.pi, 2 * np.pi - th, th)
    return np.unique(np.round(th, 12))


@one_blas_thread
def run_mixed(problem: MixedProblem, callback: Callable | None = None, _solve_fn=None) -> MixedResult:
    """Run the iteration of Fig. 2 for ``problem.n_iter`` iterations; return every iterate.

    Every iterate is certified before it is kept: :func:`certify_iterate` (its own conditions,
    Eqs. 30, 38-39) and, when ``problem.ctrl_poles`` is set, the Nyquist criterion on the lines
    (:func:`certify_nyquist`). The initial controller is checked by the same Nyquist test first
    (``problem.init_poles``; a failure is a ``ValueError`` naming K0). A stage-1 solve whose
    margin is not positive is used to renormalise the retry (Eq. 41) only if it passes the Nyquist
    test: a destabilising controller would make the normalised factors unstable and every later
    certificate relative to it void.

    Raises :class:`DesignError` (with the solver status, the iteration and the stage) when a step is
    infeasible or fails, including stage 1 ending with a non-positive condition margin. With
    ``problem.on_failure == "stop"`` a failure at an iteration ``k > 1`` instead ends the design:
    the result holds the certified iterates before it, ``stop_reason`` says why, and a
    :class:`DesignStoppedWarning` is issued (unless ``problem.quiet_stop`` says the stop is the
    design's stopping rule).

    Runs with one BLAS thread (``hddlib.datadriven._blas``: faster at this size, and the same
    iterates whatever the thread setting).
    """
    return _run_mixed(problem, callback, _solve_fn)


def _loop_L(loop: Loop, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """``L_i = G_i K = (N_i X) / (M_i Y)`` on the lines, ``(l, F)`` (``G_i = N_i / M_i``, ``K = X/Y``;
    for several plant inputs the scalar ``G_i K = det(I + K G_i) - 1``)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.einsum("lif,if->lf", loop.fac.N, np.asarray(X, complex)) / (loop.fac.M * np.asarray(Y, complex)[None])


def certify_nyquist(problem: MixedProblem, rho: np.ndarray | None = None, factors: dict | None = None,
                    poles: dict | None = None, ref: dict | None = None) -> tuple[dict, list]:
    """The Nyquist criterion on the lines for every loop of ``problem`` (plants: the loops'
    unnormalised factors, ``G_i = N_i / M_i``).

    Either ``rho`` (an iterate: factors ``lp.factors(BZ rho)``, poles ``problem.ctrl_poles(rho)``)
    or ``factors`` (loop -> ``(X, Y)`` on the lines) with ``poles`` (loop -> controller poles).
    Each loop listed in the poles passes when, for every plant, the winding number of ``1 + G_i K``
    about the origin equals the number of controller poles outside the unit circle
    (:func:`hddlib.datadriven.grids.nyquist_on_lines`, which also says when the lines do not
    determine it). ``ref``: loop -> ``(L, windings)`` of a controller already certified on the same
    lines (the iteration passes the previous iterate): where the lines do not resolve ``1 + L``
    itself the winding is counted relative to it. Returns ``(results, failures)``: ``results``
    loop -> list of :class:`~hddlib.datadriven.grids.NyquistOnLines` per plant, ``failures`` a
    list of ``("nyquist", description)`` (empty: certified on the lines).
    """
    results, failures, _ = _nyquist(problem, rho, factors, poles, ref)
    return results, failures


def _nyquist(problem, rho=None, factors=None, poles=None, ref=None, use_den=True, ctrl=None):
    """:func:`certify_nyquist` and the ``ref`` for the next call (loop -> ``(values, windings)``).

    With ``use_den`` the controller factor ``Y`` (whose zeros are the controller's poles) is
    passed as the denominator: the lines then resolve ``(1 + L) Y = P / M`` and the poles count
    exactly (see :func:`~hddlib.datadriven.grids.nyquist_on_lines`)."""
    if rho is not None:
        if problem.ctrl_poles is None:
            return {}, [], ref
        rho = np.asarray(rho, float)
        poles = problem.ctrl_poles(rho)
        Z = problem.BZ @ rho
        factors = {name: lp.factors(Z) for name, lp in problem.loops.items()}
    results, failures, new_ref = {}, [], {}
    for name, pl in (poles or {}).items():
        lp = problem.loops[name]
        X, Y = factors[name]
        L = _loop_L(lp, X, Y)
        rv, rw = (ref or {}).get(name, (None, None))
        out = [_nyquist_core(problem.freq_hz, L[i], pl, den=Y if use_den else None,
                             ref=None if rv is None or rv[i] is None else (rv[i], rw[i]),
                             ctrl=(ctrl or {}).get(name)) for i in range(L.shape[0])]
        res = [o[0] for o in out]
        results[name] = res
        # a plant whose winding the lines do not determine keeps its previous reference
        new_ref[name] = ([o[1] if o[2] is not None or rv is None else rv[i] for i, o in enumerate(out)],
                         [o[2] if o[2] is not None or rw is None else rw[i] for i, o in enumerate(out)])
        bad = [i for i, r in enumerate(res) if not r.ok]
        if bad:
            failures.append(("nyquist", f"loop {name!r}: the controller fails the Nyquist test on the lines for "
                             f"{len(bad)} of {len(res)} plant(s) (plant {bad[0]}: {res[bad[0]].describe()})"))
    return results, failures, new_ref


def _check_initial(problem: MixedProblem) -> dict | None:
    """Nyquist test of the initial controller (``problem.init`` factors, else the channel values
    ``problem.Z0``) before any solve; ``ValueError`` naming K0 when it fails. Returns the
    reference for the first iterate's test (``None`` when not checked)."""
    if problem.init_poles is None or problem.ctrl_poles is None:
        return None
    factors = {}
    for name, lp in problem.loops.items():
        if name in problem.init and problem.init[name] is not None:
            factors[name] = tuple(np.asarray(a, complex) for a in problem.init[name])
        elif problem.Z0 is not None:
            factors[name] = lp.factors(np.asarray(problem.Z0, complex))
    poles = {n: p for n, p in problem.init_poles.items() if n in factors}
    # K0's factors here are (K0, 1): Y = 1 does not carry K0's poles, so 1 + L itself is resolved
    _, failed, ref = _nyquist(problem, factors=factors, poles=poles, use_den=False, ctrl=problem.init_response)
    if failed:
        raise ValueError("the initial controller K0 does not stabilise the plants on the measured lines (Nyquist "
                         f"criterion): {failed[0][1]}; the factorisation (Eqs. 7-8) needs a stabilising K0: lower "
                         "its gain, check its sign, or pass K0=None for the initial controller of the data")
    return ref


def _run_mixed(problem: MixedProblem, callback: Callable | None, _solve_fn) -> MixedResult:
    t_start = time.perf_counter()
    ref = _check_initial(problem)
    records: list[IterationRecord] = []
    try:
        _iterate(problem, callback, _solve_fn, records, ref)
    except DesignError as e:
        if problem.on_failure != "stop" or not records or (e.iteration is not None and e.iteration <= 1):
            raise
        res = MixedResult(problem, records, time.perf_counter() - t_start, str(e), e)
        if problem.quiet_stop is None or not problem.quiet_stop(e, len(records)):
            warnings.warn(f"the design stopped at {e}; it returns the last certified iterate (iteration "
                          f"{records[-1].k} of {problem.n_iter})", DesignStoppedWarning, stacklevel=3)
        return res
    return MixedResult(problem, records, time.perf_counter() - t_start)


def _iterate(problem: MixedProblem, callback: Callable | None, _solve_fn, records: list, nyq_ref) -> None:
    f = problem.freq_hz
    V = problem.BZ.shape[0]
    n_coef = problem.BZ.shape[2]
    w = quad_weights(problem)
    dm = w > 0
    Fd = int(dm.sum())
    Z_prev = None
    rho_prev = None
    k = 0
    stage1_tries = 0
    stage1_last = None  # (best margin, its solver status) of the stage-1 solves retried so far
    while k < problem.n_iter:
        k += 1
        stage = 1 if k == 1 else (2 if k == 2 else 3)
        # --- Eq. 41 normalisation ---------------------------------------------------------
        loops = {}
        for name, lp in problem.loops.items():
            if Z_prev is None:
                if name not in problem.init or problem.init[name] is None:  # no normalisation at k = 1
                    loops[name] = lp
                    continue
                X0, Y0 = problem.init[name]
            else:
                X0, Y0 = lp.factors(Z_prev)
            try:
                fac_n, _ = normalize_factors(lp.fac, np.asarray(X0, complex), np.asarray(Y0, complex))
            except ValueError as e:
                raise DesignError(f"normalisation failed at iteration {k}: {e}", "NotStabilising", k, stage) from None
            loops[name] = Loop(name, fac_n, lp.AX, lp.AY)
        def _solve_round(keeps, extra_stab, loops=loops, stage=stage, Z_prev=Z_prev, rho_prev=rho_prev, k=k):
            F = f.size
            # --- variables --------------------------------------------------------------------
            prog = ConicProgram()
            o_rho = prog.add_vars(n_coef)
            o_z = prog.add_vars(2 * V * F)
            zr = o_z + 2 * (np.arange(V)[:, None] * F + np.arange(F)[None, :])  # (V, F)
            zc = np.stack([zr, zr + 1], axis=-1).transpose(1, 0, 2).reshape(F, 2 * V)  # (F, 2V)
            o_tau = prog.add_vars(1) if stage == 1 else None
            # channel scaling from the size of each channel's contribution to P
            s_v = np.zeros(V)
            for lp in loops.values():
                CP = denominator_coefs(lp)
                s_v = np.maximum(s_v, np.sqrt(np.mean(np.abs(CP) ** 2, axis=1)).max(axis=0))
            s_v = np.where(s_v > 0, 1.0 / np.where(s_v > 0, s_v, 1.0), 1.0)
            s_rho = s_v[problem.coef_channel]
            # --- lifting equalities Z_v(k) = BZ[v, k] rho ----------------------------------------
            B = problem.BZ  # (V, F, n_coef)
            rows_c = np.concatenate([zr.reshape(-1, 1), np.broadcast_to(o_rho + np.arange(n_coef), (V * F, n_coef))], 1)
            vals_re = np.concatenate([np.ones((V * F, 1)), -B.real.reshape(V * F, n_coef)], 1)
            vals_im = np.concatenate([np.ones((V * F, 1)), -B.imag.reshape(V * F, n_coef)], 1)
            rows_ci = rows_c.copy()
            rows_ci[:, 0] += 1
            # With the column scaling below, channel v's rows have size s_v. A channel of size 1e12
            # (s_v = 1e-12) left them below what Clarabel's equilibration (factors 1e-4..1e4) can
            # restore, the lifting held only to 1e-5 / 1e-12, and a x1e12 copy of a problem gave
            # another design. Rows are brought into [1e-3, 1e3]; inside that range they are left
            # as they are (all rows O(1) measured 30 % more IPM iterations on the SIMO design).
            r_s = np.repeat(np.clip(s_v, 1e-3, 1e3) / s_v, F)[:, None]
            prog.add_zero(np.concatenate([rows_c, rows_ci]), np.concatenate([vals_re * r_s, vals_im * r_s]),
                          np.zeros(2 * V * F))
            if problem.solver in ("auto", "lifted"):  # the structure the lifted interior-point method exploits
                Bre = np.stack([B.real, B.imag], axis=2).transpose(1, 0, 2, 3).reshape(F, 2 * V, n_coef)
                prog.lifting = Lifting(zcols=zc, rcols=o_rho + np.arange(n_coef), B=Bre,
                                       zero_rows=np.arange(2 * V * F))
            # --- H-infinity constraints ----------------------------------------------------------
            cond = problem.condition
            bo = 1.0 + problem.backoff
            for ispec, spec in enumerate(problem.hinf):
                lp = loops[spec.loop]
                C = numerator_coefs(lp, spec.tf, spec.weight_on(f)) * bo  # (l, F, q, V): every point
                CP = denominator_coefs(lp)[:, :, None, :]
                l_, _, q, _ = C.shape
                cols_a, are, aim = _complex_rows(C, zc)
                cols_p, pre, _ = _complex_rows(CP, zc)
                extra_c = np.full((l_, F, 1, 1), o_tau if o_tau is not None else 0)
                tau_v = -1.0 if o_tau is not None else 0.0
                a_cols = np.concatenate([cols_a, cols_a], axis=2)
                a_vals = np.concatenate([are, aim], axis=2)
                a_cols = np.concatenate([a_cols, np.broadcast_to(extra_c, (*a_cols.shape[:3], 1)) * 0], axis=3)
                a_vals = np.concatenate([a_vals, np.zeros((*a_vals.shape[:3], 1))], axis=3)
                if cond == "I":
                    r0_c = np.concatenate([cols_p, extra_c], axis=3)
                    r0_v = np.concatenate([pre, np.full((l_, F, 1, 1), tau_v)], axis=3)
                    cols = np.concatenate([r0_c, a_cols], axis=2)
                    vals = np.concatenate([r0_v, a_vals], axis=2)
                    const = np.zeros(cols.shape[:3])
                else:  # ||a||^2 <= b - tau, b = 2 Re P - 1:  [(1+b-tau)/2, (1-b+tau)/2, a]
                    rb_c = np.concatenate([cols_p, extra_c], axis=3)
                    rp_v = np.concatenate([pre, np.full((l_, F, 1, 1), tau_v / 2)], axis=3)
                    cols = np.concatenate([rb_c, rb_c, a_cols], axis=2)
                    vals = np.concatenate([rp_v, -rp_v, a_vals], axis=2)
                    const = np.zeros(cols.shape[:3])
                    const[:, :, 0] = 0.0   # (1 + 2ReP - 1)/2 = ReP
                    const[:, :, 1] = 1.0   # (1 - 2ReP + 1)/2 = 1 - ReP
                kp = keeps[ispec].reshape(-1)
                prog.add_soc(cols.reshape(l_ * F, *cols.shape[2:])[kp], vals.reshape(l_ * F, *vals.shape[2:])[kp],
                             const.reshape(l_ * F, -1)[kp])
            F = f.size
            # --- H2 terms (Theorem IV.2) ---------------------------------------------------------
            terms = []
            if stage >= 2:
                terms.append(problem.objective)
            if stage >= 3:
                terms.extend(problem.constraints)
            h2_cols = {}
            slack_cols = {}
            etas = {}
            col_scale_t = []
            J_prev_all, _ = evaluate_terms(problem, Z_prev) if Z_prev is not None else ({}, {})
            for term in terms:
                lp = loops[term.loop]
                l_ = lp.fac.n_plants
                J_ref = max(J_prev_all[term.name], 1e-300) if term.eta is None else term.eta
                etas[term.name] = J_ref
                F = Fd
                sig = J_ref / F
                blocks = []
                for tf, psd in term.components:
                    psd = np.broadcast_to(np.asarray(psd, float), (f.size,))
                    if np.any(psd < 0) or not np.all(np.isfinite(psd)):
                        raise ValueError(f"PSD of {term.name}/{tf} must be finite and non-negative")
                    blocks.append(numerator_coefs(lp, tf)[:, dm] * np.sqrt(w[dm] * psd[dm] / sig)[None, :, None, None])
                C = np.concatenate(blocks, axis=2)
                q = C.shape[2]
                o_t = prog.add_vars(l_ * F)
                tcol = (o_t + np.arange(l_ * F)).reshape(l_, F, 1, 1)
                h2_cols[term.name] = (o_t, l_ * F, J_ref)
                col_scale_t.append((o_t, l_ * F))
                cols_a, are, aim = _complex_rows(C, zc[dm])
                CP = denominator_coefs(lp)[:, dm, None, :]
                cols_p, pre, _ = _complex_rows(CP, zc[dm])
                # rows: (t + b)/2, (t - b)/2 with b = 2 Re P - 1, then a
                r_c = np.concatenate([cols_p, tcol], axis=3)
                r1_v = np.concatenate([pre, np.full((l_, F, 1, 1), 0.5)], axis=3)
                r2_v = np.concatenate([-pre, np.full((l_, F, 1, 1), 0.5)], axis=3)
                a_cols = np.concatenate([np.concatenate([cols_a, cols_a], axis=2),
                                         np.broadcast_to(tcol, (l_, F, 2 * q, 1)) * 0], axis=3)
                a_vals = np.concatenate([np.concatenate([are, aim], axis=2), np.zeros((l_, F, 2 * q, 1))], axis=3)
                cols = np.concatenate([r_c, r_c, a_cols], axis=2)
                vals = np.concatenate([r1_v, r2_v, a_vals], axis=2)
                const = np.zeros(cols.shape[:3])
                const[:, :, 0] = -0.5
                const[:, :, 1] = 0.5
                prog.add_soc(cols.reshape(l_ * F, *cols.shape[2:]), vals.reshape(l_ * F, *vals.shape[2:]),
                             const.reshape(l_ * F, -1))
                tc = o_t + np.arange(l_ * F)
                if term.eta is None:  # objective: (1/l) sum t ~ J / J_prev
                    prog.add_objective(tc, np.full(l_ * F, 1.0 / (l_ * F)))
                elif problem.soft_h2:  # (1/l) sum sig t <= eta (1 + s), s >= 0 penalised (exact penalty)
                    o_s = prog.add_vars(1)
                    slack_cols[term.name] = o_s
                    prog.add_nonneg(np.concatenate([tc, [o_s]])[None, :],
                                    np.concatenate([-np.full(l_ * F, 1.0 / (l_ * F)), [1.0]])[None, :], np.ones(1))
                    prog.add_nonneg(np.array([[o_s]]), np.ones((1, 1)), np.zeros(1))
                    prog.add_objective([o_s], [problem.penalty])
                else:  # (1/l) sum sig t <= eta  <=>  1 - sum t/(l F) >= 0
                    prog.add_nonneg(tc[None, :], -np.full((1, l_ * F), 1.0 / (l_ * F)), np.ones(1))
                F = f.size
            # --- controller stability (Theorem IV.3, Eq. 39 form) on a dense grid of the circle ---
            for j_s, (_name, Bq) in enumerate(problem.ctrl_stab):
                if extra_stab[j_s] is not None:
                    Bq = np.vstack([Bq, extra_stab[j_s]])
                qp = np.ones(Bq.shape[0]) if Z_prev is None else Bq @ rho_prev
                aq = np.maximum(np.abs(qp), 1e-300)
                cq = (np.conj(qp) / aq)[:, None] * Bq  # Re(conj(qp) q)/|qp| = Re(cq rho)
                delta = 0.0 if Z_prev is None else problem.stab_delta
                nzc = np.flatnonzero(np.any(Bq != 0, axis=0))
                prog.add_nonneg(np.broadcast_to(o_rho + nzc, (cq.shape[0], nzc.size)), cq.real[:, nzc], -delta * aq)
            for _name, a_r, b_r, r_min in problem.ctrl_ratio_min:
                sgn = 1.0 if rho_prev is None else float(np.sign(b_r @ rho_prev) or 1.0)
                row = sgn * (np.asarray(a_r, float) - r_min * np.asarray(b_r, float))
                nzr = np.flatnonzero(row)
                prog.add_nonneg((o_rho + nzr)[None, :], row[nzr][None, :] / np.max(np.abs(row)), np.zeros(1))
            if stage == 1:
                prog.add_objective([o_tau], [-1.0])
                prog.add_nonneg(np.array([[o_tau]]), -np.ones((1, 1)), np.ones(1))  # tau <= 1 (bounded)
                if cond == "I":  # fix the scale of the homogeneous condition: mean Re P = 1
                    rows_c, rows_v = [], []
                    cnt = 0
                    used = {sp_.loop for sp_ in problem.hinf}
                    for lp in loops.values():
                        if lp.name not in used:
                            continue
                        CP = denominator_coefs(lp)[:, :, None, :]
                        cols_p, pre, _ = _complex_rows(CP, zc)
                        rows_c.append(cols_p.reshape(-1))
                        rows_v.append(pre.reshape(-1))
                        cnt += CP.shape[0] * F
                    prog.add_zero(np.concatenate(rows_c)[None, :], np.concatenate(rows_v)[None, :] / cnt, -np.ones(1))
            # --- scaling and solve ----------------------------------------------------------------
            scale = np.ones(prog.n)
            scale[o_rho:o_rho + n_coef] = s_rho
            scale[o_z:o_z + 2 * V * F] = np.repeat(s_v, 2 * F)
            try:
                x, info = prog.solve(col_scale=scale, tol=problem.tol, _solve_fn=_solve_fn, solver=problem.solver)
            except DesignError as e:
                raise DesignError(f"iteration {k} (stage {stage}) failed", e.status, k, stage) from None
            return x, info, o_rho, o_tau, terms, h2_cols, slack_cols, etas

        # --- active set: leave out H-infinity cones far from active at the previous iterate ------
        hinf_data = []
        for spec in problem.hinf:
            lp = loops[spec.loop]
            C = numerator_coefs(lp, spec.tf, spec.weight_on(f)) * (1.0 + problem.backoff)
            hinf_data.append((C, denominator_coefs(lp)))
        Z_ref = Z_prev if Z_prev is not None else problem.Z0
        prune = problem.prune_below_early if k <= 2 else problem.prune_below
        if Z_ref is None or prune <= 0:
            keeps = [np.ones(C.shape[:2], bool) for C, _ in hinf_data]
        else:  # after Eq. 41, P = 1 at Z_prev (and at Z0, the initial controller), so ||a|| is the ratio
            keeps = []
            for C, CP in hinf_data:
                an = np.linalg.norm(np.einsum("lfqv,vf->lfq", C, Z_ref), axis=2)
                pn = np.abs(np.einsum("lfv,vf->lf", CP, Z_ref))
                keeps.append(an >= prune * pn)
        n_cones_total = sum(kp.size for kp in keeps)
        solves_here = 0
        info_total = 0.0
        n_fallbacks = 0  # solves of this iteration the lifted IPM handed to Clarabel
        fallback_note = ""
        extra_stab = _near_zero_stab(problem, rho_prev if Z_prev is not None else None)
        n_stab_added = 0
        while True:
            try:
                try:
                    x, info, o_rho, o_tau, terms, h2_cols, slack_cols, etas = _solve_round(keeps, extra_stab)
                except DesignError as e:
                    # A pruned program can be numerically harder than the whole one (seen: Clarabel
                    # NumericalError where the program with every cone solves). Retry once with every cone.
                    if e.status in ("PrimalInfeasible", "DualInfeasible") or all(kp.all() for kp in keeps):
                        raise
                    keeps = [np.ones_like(kp) for kp in keeps]
                    fallback_note = f"a pruned solve failed ({e.status}); solved with every cone. "
                    x, info, o_rho, o_tau, terms, h2_cols, slack_cols, etas = _solve_round(keeps, extra_stab)
            except DesignError as e:
                if stage != 1 or stage1_last is None:
                    raise
                # a renormalised stage-1 solve failed numerically: the conclusion of the solves
                # before it stands (no positive margin found), with the best margin they reached
                m_best, st_best = stage1_last
                raise DesignError(
                    "the H-infinity constraints cannot be met by this controller parameterisation "
                    f"(best condition-{problem.condition} margin {m_best:.3g} <= 0; the next renormalised "
                    f"stage-1 solve failed: {e.status})", f"{st_best}, margin {m_best:.3g} <= 0", k, stage,
                    margin=m_best) from None
            solves_here += 1
            info_total += info.seconds + info.build_seconds
            n_fallbacks += info.fallbacks
            Zs = problem.BZ @ x[o_rho:o_rho + n_coef]
            added = 0
            for j, (C, CP) in enumerate(hinf_data):
                an = np.linalg.norm(np.einsum("lfqv,vf->lfq", C, Zs), axis=2)
                rp = np.real(np.einsum("lfv,vf->lf", CP, Zs))
                tau = float(x[o_tau]) if o_tau is not None else 0.0
                viol = (an > rp - tau + 1e-6) if problem.condition == "I" else (an**2 > 2 * rp - 1 - tau + 1e-6)
                new_ = viol & ~keeps[j]
                added += int(new_.sum())
                if new_.any():  # re-centre the active set on the new point as well
                    near = an >= prune * np.abs(np.einsum("lfv,vf->lf", CP, Zs))
                    keeps[j] = keeps[j] | new_ | near
            added += _add_violated_stab(problem, x[o_rho:o_rho + n_coef], rho_prev if Z_prev is not None else None,
                                        extra_stab)
            n_stab_added = sum(0 if es is None else es.shape[0] for es in extra_stab)
            if added == 0:
                break
            if solves_here >= 8:  # never return a solution that violates a left-out constraint
                raise DesignError(f"the active set did not settle in {solves_here} solves at iteration {k}",
                                  "ActiveSetNotConverged", k, stage)
            if solves_here >= 5:  # still moving: keep every cone from now on
                keeps = [np.ones_like(kp) for kp in keeps]
        info.note = (info.note + " " if info.note else "") + fallback_note + (
            f"{sum(int(kp.sum()) for kp in keeps)} of {n_cones_total} H-infinity cones in the program, "
            f"{solves_here} solve(s), {info_total:.2f} s"
            + (f", {n_stab_added} controller-condition points added" if n_stab_added else ""))
        info.seconds = info_total
        info.fallbacks = n_fallbacks
        rho = x[o_rho:o_rho + n_coef]
        Z = problem.BZ @ rho
        margin = float(x[o_tau]) if o_tau is not None else None
        if stage == 1 and not margin > 0:
            if stage1_last is None or margin > stage1_last[0]:
                stage1_last = (margin, info.status)
            if stage1_tries < problem.stage1_retries:
                # Stage 1 again, normalised by this solution (Eq. 41): the rotation F of Lemma
                # VI.0.1 is refined, which usually turns a slightly negative margin positive.
                # Never by a solution the Nyquist test shows destabilising: it makes the factors
                # unstable, and a positive margin relative to it certifies nothing (seen: an
                # order-2 design unstable on every true plant, radius 1.45). A solution whose
                # winding the lines do not determine may serve (the SIMO condition-II designs
                # of the book need it: 1 + L turns by 120 deg between two 95 Hz lines near
                # crossover at the first solve); the iterate that is kept must pass the test
                # itself, with its winding determined.
                nq_res, _, nq_new = _nyquist(problem, x[o_rho:o_rho + n_coef], ref=nyq_ref)
                nq_fail = [(nm, i, r) for nm, rs in nq_res.items() for i, r in enumerate(rs)
                           if r.determined and not r.ok]
                if nq_fail:
                    nm, i, r = nq_fail[0]
                    nq_fail = [("nyquist", f"loop {nm!r}, plant {i}: {r.describe()}")]
                    raise DesignError(
                        "the H-infinity constraints cannot be met by this controller parameterisation with a "
                        f"certified controller: stage-1 solve {stage1_tries + 1} has condition-{problem.condition} "
                        f"margin {margin:.3g} <= 0 and fails the Nyquist test on the lines ({nq_fail[0][1]}), so "
                        "it cannot serve as the normalisation of a retry (Eq. 41); relax the bounds, raise the "
                        "order or start from another K0", f"{info.status}, margin {margin:.3g} <= 0; failed check: "
                        "nyquist", k, stage, margin=stage1_last[0])
                stage1_tries += 1
                nyq_ref = nq_new if problem.ctrl_poles is not None else nyq_ref
                rho_prev = x[o_rho:o_rho + n_coef]
                Z_prev = problem.BZ @ rho_prev
                k -= 1
                continue
            m_best, st_best = stage1_last
            raise DesignError(
                "the H-infinity constraints cannot be met by this controller parameterisation "
                f"(best condition-{problem.condition} margin {m_best:.3g} <= 0 in {stage1_tries + 1} stage-1 solves)",
                f"{st_best}, margin {m_best:.3g} <= 0", k, stage, margin=m_best)
        h2, hw = evaluate_terms(problem, Z)
        h2b = {name: float(J_ref / Fd * np.sum(x[o:o + cnt]) / problem.loops[t.loop].fac.n_plants)
               for t in terms for name, (o, cnt, J_ref) in [(t.name, h2_cols[t.name])]}
        rec = IterationRecord(k, stage, rho, h2, h2b, hw, info, margin, stage1_tries + 1 if stage == 1 else 1,
                              {n_: v for n_, v in etas.items() if any(t.name == n_ for t in problem.constraints)},
                              {n_: float(x[o_]) for n_, o_ in slack_cols.items()})
        failed = certify_iterate(problem, rec, loops, rho_prev if Z_prev is not None else None)
        if not failed:
            rec.nyquist, failed, nq_new = _nyquist(problem, rho, ref=nyq_ref)
        if failed:
            name, what = failed[0]
            raise DesignError(f"iteration {k} (stage {stage}): the solver's answer fails its own conditions on "
                              f"re-evaluation: {what}", f"{info.status}; failed check: {name}", k, stage)
        records.append(rec)
        if problem.ctrl_poles is not None:
            nyq_ref = nq_new
        if callback is not None:
            callback(rec)
        Z_prev = Z
        rho_prev = rho


#: Re-evaluation tolerances of :func:`certify_iterate` (relative). The solver stops at a gap and
#: feasibility of ``problem.tol`` (1e-5 in the designs) and the weights carry a back-off of 1e-3, so
#: a sound answer meets each condition with room to spare.
CERTIFY_RTOL: float = 1e-6
#: The loop sensitivity ``|M Y| / |P|`` below this at every line means the controller's factor ``Y``
#: is vanishing: ``K = X / Y`` heads for unbounded gain. With a strictly proper plant, Bode's
#: sensitivity integral (``int_0^pi log|S| dw >= 0`` for a stable loop) then needs ``|S|`` far above 1
#: somewhere between the lines or beyond the last one: the data cannot certify such a loop. (Seen:
#: a problem whose only bound on the control signal was vacuous drove ``max |S|`` over its lines
#: 0.58 -> 1.8e-5 in one iteration, the true closed loop then having a pole at radius 5.8e4.)
DEGENERATE_S: float = 1e-3


def _winding_half(q: np.ndarray) -> float:
    """Phase change (rad) of ``q`` along points from 0 to pi on a circle (real coefficients)."""
    ph = np.unwrap(np.angle(q))
    return float(ph[-1] - ph[0])


def certify_iterate(problem: MixedProblem, rec: IterationRecord, loops: dict | None = None,
                    rho_prev: np.ndarray | None = None) -> list:
    """Re-check one iterate against the conditions of its own program; return the failures.

    The checks (each a ``(name, description)`` in the returned list; empty = certified):

    * ``"finite"``: coefficients, H2 values and H-infinity ratios are finite;
    * ``"hinf"``: every ``||W H_i|| < 1`` at every line (``rec.hinf_worst``, Eq. 30);
    * ``"eq38"``: ``Re(P_k / P_{k-1}) > 0`` at every line of every constrained loop (Theorem IV.3,
      Eq. 38; ``loops`` are the loops normalised by the previous controller, as in the program);
    * ``"degenerate"``: the sensitivity ``|M Y|/|P|`` of some loop is below :data:`DEGENERATE_S` at
      every line (the factor ``Y`` vanished: unbounded controller gain);
    * ``"h2_bound"``: the solver's H2 bound (Theorem IV.2) is not below the true value;
    * ``"ctrl:<name>"``: each controller-only condition on its dense points
      (``problem.ctrl_stab_dense``): a condition on many points has no root of ``q`` outside the
      stated circle (the invariant that ``Re q >= 0`` at iteration 1 and ``Re(q_prev* q) > 0``
      after it maintain; the roots are computed from the power series of ``q`` that the dense
      samples determine exactly, so a root between two points is not missed; rows not of that
      form fall back to the winding number of the samples), a one- or two-point condition keeps
      ``Re q > 0``; and the ratio floors of ``problem.ctrl_ratio_min``.
    """
    out = []
    rho = np.asarray(rec.rho, float)
    vals = [*rec.h2.values(), *rec.hinf_worst.values()]
    if not (np.all(np.isfinite(rho)) and np.all(np.isfinite(vals))):
        return [("finite", "non-finite coefficients, H2 values or H-infinity ratios")]
    tol = CERTIFY_RTOL
    for label, v in rec.hinf_worst.items():
        if v > 1.0 + tol:
            out.append(("hinf", f"||W H|| = {v:.6g} > 1 at a line for {label!r}"))
    Z = problem.BZ @ rho
    dm = quad_weights(problem) > 0
    constrained = {s.loop for s in problem.hinf}
    h2_loops = {t.loop for t in [problem.objective, *problem.constraints]}
    for name, lp in (loops or problem.loops).items():
        P = np.einsum("lfv,vf->lf", denominator_coefs(lp), Z)
        sens = np.abs(np.einsum("lf,vf,vf->lf", lp.fac.M, lp.AY, Z)) / np.maximum(np.abs(P), 1e-300)
        if np.max(sens) < DEGENERATE_S:
            out.append(("degenerate", f"loop {name!r}: |S| < {DEGENERATE_S:g} at every line (largest "
                        f"{np.max(sens):.3g}): the controller factor Y is vanishing (K = X/Y heading for unbounded gain)"))
        if loops is not None and (name in constrained or name in h2_loops):
            pts = slice(None) if name in constrained else dm
            rp = np.real(P[:, pts])
            if np.min(rp) <= 0:
                out.append(("eq38", f"loop {name!r}: Re(P_k/P_(k-1)) = {np.min(rp):.3g} <= 0 at a line"))
    for name, v in rec.h2.items():
        b = rec.h2_bound.get(name)
        if b is not None and b < v * (1 - 1e3 * tol) - 1e-300:
            out.append(("h2_bound", f"{name}: solver bound {b:.6g} below the true value {v:.6g}"))
    tol = max(tol, 10 * problem.tol)  # controller-only rows: met to the solver's feasibility tolerance
    for name, Bd in problem.ctrl_stab_dense:
        q = Bd @ rho
        j_s = [i for i, (n_, _b) in enumerate(problem.ctrl_stab_dense) if n_ == name and _b is Bd][0]
        ser = _stab_series(problem, j_s) if Bd.shape[0] >= 3 else None
        if ser is not None:
            ang = _outside_root_angles(ser, rho)
            if ang.size:
                out.append((f"ctrl:{name}", f"{name}: {ang.size} root(s) of q outside the stated circle "
                            f"(at {', '.join(f'{a / np.pi:.4f}' for a in ang[:3])} pi rad)"))
        elif Bd.shape[0] >= 3:
            wnd = _winding_half(q)
            if abs(wnd) > np.pi / 2:
                out.append((f"ctrl:{name}", f"{name}: q winds by {wnd / np.pi:+.2f} pi on the stated circle "
                            "(roots outside it)"))
        elif np.min(np.real(q)) <= -tol * max(float(np.max(np.abs(q))), 1e-300):
            out.append((f"ctrl:{name}", f"{name}: Re q = {np.min(np.real(q)):.3g} <= 0"))
    for name, a_r, b_r, r_min in problem.ctrl_ratio_min:
        den = float(np.asarray(b_r, float) @ rho)
        ratio = float(np.asarray(a_r, float) @ rho) / den if den != 0 else np.inf
        # the program writes the floor as one linear row of unit size whose value, a . rho ~ r_min
        # b . rho, can be close to the solver's absolute feasibility tolerance: it is met to about
        # 0.1 % (seen on SIMO1: 1.4e-3 short); the check allows 1 %
        if not ratio >= r_min - max(1e-2, tol) * abs(r_min):
            out.append((f"ctrl:{name}", f"{name}: ratio {ratio:.6g} below its floor {r_min:.6g}"))
    return out


def certify_result(result: MixedResult) -> None:
    """Re-check every iterate of a finished :func:`run_mixed` result (:func:`certify_iterate`, the
    controller-only conditions and H-infinity/H2 checks; Eq. 38 needs the normalised loops and is
    checked while iterating). Raises :class:`DesignError` naming the iteration and the failed check."""
    for rec in result.records:
        failed = certify_iterate(result.problem, rec)
        if failed:
            name, what = failed[0]
            raise DesignError(f"iteration {rec.k}: {what}", f"{rec.info.status}; failed check: {name}", rec.k,
                              rec.stage)
