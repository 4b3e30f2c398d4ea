"""Our conic formulation against the direct LMI transcription of the same design step.

The *direct LMI transcription* is what one writes in a modelling layer straight from the paper
(YALMIP in the paper; cvxpy here): every per-frequency condition as a Hermitian LMI in the
controller coefficients, ``[[Re(P) I, a], [a*, Re(P)]] >= 0`` for condition I (Eq. 31) and
``[[Gamma, a], [a*, 2 Re(P) - 1]] >= 0`` with a Hermitian ``Gamma`` for the H2 bound (Eqs. 35-36),
the minimised quantity ``sum w Tr(Gamma)``. Ours (:func:`run_mixed`) writes the same conditions as
(rotated) second-order cones over lifted factor values, leaves out the cones that are far from
active (re-adding any that the solution violates), and solves the program with the lifted
interior-point method of :mod:`hddlib.datadriven.lifted_ipm` (Clarabel where it hands back).

:func:`compare_stage2` builds both for the stage-2 problem of a design (H-infinity constraints +
H2 objective, normalised by the stage-1 controller) on the same data; the LMI transcription is
solved by Clarabel through cvxpy.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, replace

import numpy as np

from .conditions import Loop, denominator_coefs, numerator_coefs
from .conic import DesignError
from .factorizations import normalize_factors
from .iterations import quad_weights, run_mixed

__all__ = ["subsample", "compare_stage2", "speedup_vs_lmi", "Stage2Solve", "LMISolve", "Stage2Comparison"]


@dataclass(frozen=True)
class Stage2Solve:
    """Our stage-2 solve as the designs run it (:func:`compare_stage2`). When the solve failed,
    only :attr:`status` is set and every other field is ``None``.

    Attributes
    ----------
    status : str
        The solver's status of the stage-2 solve, or the status of the
        :class:`~hddlib.datadriven.DesignError` the run ended with.
    objective : float or None
        The stage-2 H2 bound of the objective, normalised by the stage-1 value (dimensionless).
    seconds : float or None
        Program assembly plus solver time of the stage-2 step, s (the timed figure).
    iterations : int or None
        Interior-point iterations of that solve.
    n_cones : int or None
        Second-order cones of its (last) program.
    nnz : int or None
        Nonzeros of its constraint matrix.
    note : str or None
        The solve's note (fall-backs, re-solves of the active set).
    wall_two_iterations : float or None
        Wall time of the whole two-iteration run (stage 1 and stage 2), s.
    """

    status: str
    objective: float | None = None
    seconds: float | None = None
    iterations: int | None = None
    n_cones: int | None = None
    nnz: int | None = None
    note: str | None = None
    wall_two_iterations: float | None = None


@dataclass(frozen=True)
class LMISolve:
    """The direct LMI transcription of the stage-2 problem solved by Clarabel through cvxpy
    (:func:`compare_stage2`).

    Attributes
    ----------
    status : str
        cvxpy's status of the problem.
    objective : float
        Its optimal value: the H2 objective normalised by the stage-1 value, as
        :attr:`Stage2Solve.objective` (dimensionless).
    build_seconds : float
        Time to write the LMIs in cvxpy, s.
    solve_seconds : float
        Clarabel's own solve time as cvxpy reports it, s (``nan`` when not reported).
    compile_plus_solve_seconds : float
        cvxpy's compilation plus the solve, s.
    n_lmis : int
        Constraints of the transcription (the LMIs and the controller rows).
    iterations : int or None
        Clarabel's iterations as cvxpy reports them.
    """

    status: str
    objective: float
    build_seconds: float
    solve_seconds: float
    compile_plus_solve_seconds: float
    n_lmis: int
    iterations: int | None


@dataclass(frozen=True)
class Stage2Comparison:
    """Our conic stage-2 solve against the direct LMI transcription (:func:`compare_stage2`,
    :func:`speedup_vs_lmi`): wall times on this machine.

    Attributes
    ----------
    ours : Stage2Solve
        Ours as in the designs (active set: cones far from active left out, violated ones put
        back, so the optimum is that of the full problem).
    ours_all_cones : Stage2Solve
        Ours with every cone kept, for reference (the solver may stop with a numerical error on
        that larger program; only the status is then set).
    lmi : LMISolve
        The LMI transcription.
    speedup : float
        ``lmi_total / ours.seconds`` (dimensionless).
    lmi_total : float
        Modelling plus compilation plus solver time of the LMI transcription, s.
    note : str or None
        :func:`speedup_vs_lmi`: one line saying what was compared (plants, lines, times,
        objectives); ``None`` from :func:`compare_stage2`.
    """

    ours: Stage2Solve
    ours_all_cones: Stage2Solve
    lmi: LMISolve
    speedup: float
    lmi_total: float
    note: str | None = None


def subsample(data, n_plants: int | None = None, step: int = 1):
    """A smaller :class:`DualStageData`: the first ``n_plants`` plants, every ``step``-th design line
    and every ``step``-th extra line (for a benchmark that the LMI transcription can finish)."""
    from .strategies import DualStageData

    lp = slice(0, n_plants)
    s = slice(0, None, step)
    kw = {}
    if data.stab_freq_hz is not None:
        kw = dict(stab_freq_hz=data.stab_freq_hz[s], stab_Gv=data.stab_Gv[lp, s], stab_Gm=data.stab_Gm[lp, s])
    return DualStageData(data.freq_hz[s], data.Ts, data.Gv[lp, s], data.Gm[lp, s], data.R[s], data.N[s], **kw)


def _stage2_inputs(problem):
    """Run stage 1, then return the normalised loops and the H2 objective data of stage 2."""
    p1 = replace(problem, n_iter=1)
    r1 = run_mixed(p1)
    Z1 = problem.BZ @ r1.rho
    loops = {}
    for name, lp in problem.loops.items():
        X, Y = lp.factors(Z1)
        fac, _ = normalize_factors(lp.fac, X, Y)
        loops[name] = Loop(name, fac, lp.AX, lp.AY)
    from .iterations import evaluate_terms

    J1, _ = evaluate_terms(problem, Z1)
    return r1, loops, J1[problem.objective.name]


def _lmi_solve(problem, loops, J1, rho1):
    import cvxpy as cp

    f = problem.freq_hz
    w = quad_weights(problem)
    dm = w > 0
    F = f.size
    n_coef = problem.BZ.shape[2]
    rho = cp.Variable(n_coef)
    cons = []
    t0 = time.perf_counter()
    BZ = problem.BZ  # (V, F, n)
    for spec in problem.hinf:
        lp = loops[spec.loop]
        C = numerator_coefs(lp, spec.tf, spec.weight_on(f)) * (1 + problem.backoff)  # (l, F, q, V)
        CP = denominator_coefs(lp)  # (l, F, V)
        A = np.einsum("lfqv,vfn->lfqn", C, BZ)  # a = A rho (dense in the coefficients)
        p = np.einsum("lfv,vfn->lfn", CP, BZ)
        for i in range(A.shape[0]):
            for k in range(F):
                q = A.shape[2]
                a = A[i, k] @ rho
                rp = cp.real(p[i, k] @ rho)
                M = cp.bmat([[rp * np.eye(q), cp.reshape(a, (q, 1), order="F")],
                             [cp.reshape(cp.conj(a), (1, q), order="F"), cp.reshape(rp, (1, 1), order="F")]])
                cons.append(M >> 0)
    term = problem.objective
    lp = loops[term.loop]
    blocks = [numerator_coefs(lp, tf)[:, dm] * np.sqrt(w[dm] * np.asarray(psd)[dm])[None, :, None, None]
              for tf, psd in term.components]
    C = np.concatenate(blocks, axis=2)
    CP = denominator_coefs(lp)[:, dm]
    A = np.einsum("lfqv,vfn->lfqn", C, BZ[:, dm])
    p = np.einsum("lfv,vfn->lfn", CP, BZ[:, dm])
    obj = 0
    l_, Fd, q = A.shape[:3]
    for i in range(l_):
        for k in range(Fd):
            G = cp.Variable((q, q), hermitian=True)
            a = A[i, k] @ rho
            b = 2 * cp.real(p[i, k] @ rho) - 1
            M = cp.bmat([[G, cp.reshape(a, (q, 1), order="F")],
                         [cp.reshape(cp.conj(a), (1, q), order="F"), cp.reshape(b, (1, 1), order="F")]])
            cons.append(M >> 0)
            obj = obj + cp.real(cp.trace(G))
    for _name, Bq in problem.ctrl_stab:  # the controller-only rows, as in ours
        qp = Bq @ rho1
        aq = np.abs(qp)
        cq = (np.conj(qp) / aq)[:, None] * Bq
        cons.append(cq.real @ rho >= problem.stab_delta * aq)
    prob = cp.Problem(cp.Minimize(obj / (l_ * J1)), cons)
    t_build = time.perf_counter() - t0
    t1 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prob.solve(solver="CLARABEL")
    t_total = time.perf_counter() - t1
    st = prob.solver_stats
    return LMISolve(status=prob.status, objective=float(prob.value), build_seconds=t_build,
                    solve_seconds=float(st.solve_time) if st.solve_time is not None else np.nan,
                    compile_plus_solve_seconds=t_total, n_lmis=len(cons), iterations=st.num_iters)


def compare_stage2(data, n: int = 25) -> Stage2Comparison:
    """Solve the stage-2 SIMO problem on ``data`` both ways; times (s) and objectives.

    Modelling + solver time for the LMI version; program assembly + solver time of the stage-2 step
    for ours as the designs run it (active set, re-solved until no left-out cone is violated, so the
    optimum is that of the full problem), and with every cone kept for reference (the solver may
    stop with a numerical error on that larger program; its status is reported).

    Returns
    -------
    Stage2Comparison
        Both of our solves, the LMI solve, and the speed-up ``lmi_total / ours.seconds``.
    """
    from .strategies import simo_problem

    prob, _ = simo_problem(data, n=n, n_iter=2)
    r1, loops, J1 = _stage2_inputs(prob)
    # ours, as used in the designs (active set: far-from-active cones left out, violated ones put
    # back; the optimum is that of the full problem) and, for reference, with every cone kept
    out = {}
    for key, pb in (("active_set", prob.prune_below), ("all_cones", 0.0)):
        t0 = time.perf_counter()
        try:
            r2 = run_mixed(replace(prob, prune_below=pb, prune_below_early=pb if pb <= 0 else prob.prune_below_early))
        except DesignError as e:
            out[key] = Stage2Solve(status=e.status)
            continue
        rec = r2.records[1]
        out[key] = Stage2Solve(objective=rec.h2_bound[prob.objective.name] / J1, seconds=rec.info.seconds,
                               iterations=rec.info.iterations, n_cones=rec.info.n_cones, nnz=rec.info.nnz,
                               note=rec.info.note, status=rec.info.status,
                               wall_two_iterations=time.perf_counter() - t0)
    ours = out["active_set"]
    if ours.seconds is None:  # nothing to time: say why instead of failing on a missing value
        raise DesignError("compare_stage2: the stage-2 solve of the designs failed on these data, so there is "
                          "no time to compare; use more lines (a smaller step of subsample)", ours.status, 2, 2)
    lmi = _lmi_solve(prob, loops, J1, r1.rho)
    lmi_total = lmi.build_seconds + lmi.compile_plus_solve_seconds
    return Stage2Comparison(ours=ours, ours_all_cones=out["all_cones"], lmi=lmi, speedup=lmi_total / ours.seconds,
                            lmi_total=lmi_total)


def speedup_vs_lmi(data, n_plants: int = 2, step: int = 4) -> Stage2Comparison:
    """:func:`compare_stage2` on a subsample small enough for the LMI transcription (reproduce()).

    ``step = 4`` keeps 50 of the chapter's 200 design lines (about 39 Hz apart): the initial
    controller and the stage-1 loop must pass the Nyquist test on the lines of the subsample (with
    every 7th line, 10 Hz and 680 Hz are the first two and the winding number is not determined
    between them), and an order-25 design needs at least 26 lines.

    Returns
    -------
    Stage2Comparison
        As :func:`compare_stage2`, with its ``note`` saying what was compared.
    """
    small = subsample(data, n_plants, step)
    r = compare_stage2(small)
    note = (f"stage-2 SIMO solve, {n_plants} plants x {small.freq_hz.size}+{small.stab_freq_hz.size} lines, "
            f"LMI (cvxpy+Clarabel) {r.lmi_total:.3g} s vs ours {r.ours.seconds:.3g} s (active set); "
            f"objectives {r.lmi.objective:.4g} vs {r.ours.objective:.4g}")
    return replace(r, note=note)
