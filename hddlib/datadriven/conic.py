"""Sparse conic programs built directly for Clarabel (with an SCS fall-back).

The data-driven conditions of Bagherieh & Horowitz are, frequency by frequency, scalar-block LMIs;
each one is a (rotated) second-order cone. This module assembles ``min c'x  s.t.  b - A x in K``
(``K`` = zero cone x non-negative orthant x second-order cones) from vectorised blocks of rows and
hands it to Clarabel without any modelling layer, which is where most of the speed comes from.

A block of ``L`` cones of dimension ``D`` is given as arrays ``cols (L, D, J)``, ``vals (L, D, J)``
and ``const (L, D)``: row ``d`` of cone ``l`` is ``s = const[l, d] + sum_j vals[l, d, j] x[cols[l, d, j]]``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .._solvers import is_solver_panic  # the one implementation, re-exported here

__all__ = ["DesignError", "ConicProgram", "SolveInfo", "is_solver_panic", "feasibility_violation",
           "kkt_residuals", "KKTResiduals", "check_answer"]

logger = logging.getLogger(__name__)


class DesignError(RuntimeError):
    """A synthesis step failed: infeasible, unbounded or numerically failed.

    ``status`` carries the solver's status string (``"PrimalInfeasible"``, ``"MaxIterations"``, ...,
    or a description such as ``"Solved, margin -0.2 <= 0"``); ``stage`` and ``iteration`` say where.
    ``margin``: for a stage 1 that found no positive margin, the best margin it reached (a value
    within a few times the solver tolerance of 0 means "zero to the solver's tolerance": its sign
    and digits are rounding, see :data:`~hddlib.datadriven.iterations.DESIGN_TOL`), else ``None``.
    """

    def __init__(self, message: str, status: str, iteration: int | None = None, stage: int | None = None,
                 margin: float | None = None):
        super().__init__(f"{message} (solver status: {status})")
        self.status = status
        self.iteration = iteration
        self.stage = stage
        self.margin = margin
        self._message = message

    def __reduce__(self):  # picklable (designs come back from worker processes)
        return (type(self), (self._message, self.status, self.iteration, self.stage, self.margin))


@dataclass
class SolveInfo:
    """How one :meth:`ConicProgram.solve` went: the solver that answered, its timings and the size
    of the assembled program ``min c'x  s.t.  b - A x in K``.

    Attributes
    ----------
    status : str
        The accepted answer's solver status: ``"Solved"`` (lifted method, Clarabel),
        ``"AlmostSolved"`` (Clarabel, re-checked at :data:`ALMOST_TOL`), ``"solved"`` or
        ``"solved_inaccurate"`` (SCS). A failed solve raises :class:`DesignError` instead.
    solver : str
        Who answered: ``"lifted-ipm"``, ``"clarabel"`` (also for an injected solve function,
        which replaces Clarabel's call) or ``"scs"`` (after a Clarabel panic).
    seconds : float
        Solve time, s, setup included: the answering solver's, plus the lifted method's when it
        handed the program back (not when it raised or found no lifted structure).
    build_seconds : float
        Time to assemble ``(q, A, b)`` from the blocks (:meth:`ConicProgram.assemble`), s.
    iterations : int
        Iterations of the answering solver (interior-point iterations; ADMM iterations for SCS);
        a lifted attempt's iterations are not counted (the ``note`` names them).
    n_vars : int
        Variables of the program (:attr:`ConicProgram.n`).
    n_rows : int
        Rows of ``A``: zero-cone, orthant and every second-order cone row.
    n_cones : int
        Cones: each second-order cone, plus one for the zero cone and one for the orthant when
        the program has them.
    nnz : int
        Non-zeros of the assembled, column-scaled ``A``.
    objective : float
        The objective ``c'x`` at the answer, as the solver reports it (the column scaling leaves
        it unchanged).
    note : str
        What happened besides the plain solve (a lifted attempt handed back or failed, a Clarabel
        panic solved with SCS; :func:`~hddlib.datadriven.iterations.run_mixed` appends the active
        set and the solves of the iteration); ``""`` when nothing did.
    setup_seconds : float
        The answering solver's setup, s, included in ``seconds``: Clarabel's presolve,
        equilibration, symbolic and first numeric factorisation, or the lifted method's reduction
        of the program. ``0.0`` when unknown (SCS, an injected solve function).
    fallbacks : int
        1 when the lifted interior-point method was tried and Clarabel answered (it handed the
        program back, its answer failed :func:`check_answer`, it failed numerically or the program
        had no lifted structure), else 0; the designs sum it over their solves.
    residuals : KKTResiduals or None
        The relative residuals of the accepted answer (:func:`kkt_residuals`; its dual figures
        ``None`` without a dual, e.g. from an injected solve function); ``None`` when unknown.
    """

    status: str
    solver: str
    seconds: float
    build_seconds: float
    iterations: int
    n_vars: int
    n_rows: int
    n_cones: int
    nnz: int
    objective: float
    note: str = ""
    setup_seconds: float = 0.0
    fallbacks: int = 0
    residuals: KKTResiduals | None = None


@dataclass
class ConicProgram:
    """Accumulates cone blocks; variables are allocated with :meth:`add_vars`.

    Attributes
    ----------
    n : int
        Variables allocated so far (the length of ``x``).
    c : dict
        Variable index -> its objective coefficient in ``min c'x``, summed over the
        :meth:`add_objective` calls (variables not listed have 0).
    lifting : Lifting or None
        Optional :class:`~hddlib.datadriven.lifted_ipm.Lifting`: lets :meth:`solve` use the lifted
        interior-point method of :mod:`~hddlib.datadriven.lifted_ipm`; ``None``: Clarabel only.
    """

    n: int = 0
    _zero: list = field(default_factory=list)
    _nonneg: list = field(default_factory=list)
    _soc: list = field(default_factory=list)  # (dim, cols, vals, const)
    c: dict = field(default_factory=dict)
    lifting: object = None

    def add_vars(self, k: int) -> int:
        """Allocate ``k`` variables; return the index of the first."""
        off = self.n
        self.n += int(k)
        return off

    @staticmethod
    def _norm(cols, vals, const):
        cols = np.asarray(cols, np.int64)
        vals = np.asarray(vals, float)
        const = np.asarray(const, float)
        if cols.shape != vals.shape or cols.shape[:-1] != const.shape:
            raise ValueError("cols/vals/const shapes do not match")
        return cols, vals, const

    def add_zero(self, cols, vals, const) -> None:
        """Rows ``const + vals . x[cols] = 0``; arrays ``(R, J)``, ``(R, J)``, ``(R,)``."""
        self._zero.append(self._norm(cols, vals, const))

    def add_nonneg(self, cols, vals, const) -> None:
        """Rows ``const + vals . x[cols] >= 0``."""
        self._nonneg.append(self._norm(cols, vals, const))

    def add_soc(self, cols, vals, const) -> None:
        """``L`` cones ``||s[1:]|| <= s[0]`` with rows given as ``(L, D, J)``, ``(L, D, J)``, ``(L, D)``."""
        cols, vals, const = self._norm(cols, vals, const)
        if cols.ndim != 3 or cols.shape[1] < 2:
            raise ValueError("second-order cone blocks must be (L, D>=2, J)")
        self._soc.append((cols.shape[1], cols, vals, const))

    def add_objective(self, cols, vals) -> None:
        """Add ``vals`` to the linear objective coefficients of the variables ``cols``."""
        for j, v in zip(np.ravel(cols), np.ravel(vals)):
            self.c[int(j)] = self.c.get(int(j), 0.0) + float(v)

    # --------------------------------------------------------------------------------------
    def assemble(self, col_scale: np.ndarray | None = None):
        """Return ``(q, A, b, cone_spec, scale)`` with ``A`` CSC (``s = b - A x``)."""
        rows_r, rows_c, rows_v, bs = [], [], [], []
        r0 = 0
        spec = []

        def emit(cols, vals, const):
            nonlocal r0
            R = int(np.prod(const.shape))
            J = cols.shape[-1]
            cc = cols.reshape(R, J)
            vv = vals.reshape(R, J)
            rr = np.repeat(np.arange(r0, r0 + R), J)
            m = vv.ravel() != 0
            rows_r.append(rr[m])
            rows_c.append(cc.ravel()[m])
            rows_v.append(-vv.ravel()[m])
            bs.append(const.reshape(R))
            r0 += R
            return R

        nz = sum(emit(*blk) for blk in self._zero)
        if nz:
            spec.append(("z", nz))
        nn = sum(emit(*blk) for blk in self._nonneg)
        if nn:
            spec.append(("l", nn))
        for dim, cols, vals, const in self._soc:
            emit(cols, vals, const)
            spec.append(("q", dim, cols.shape[0]))
        A = sp.csc_matrix(
            (np.concatenate(rows_v), (np.concatenate(rows_r), np.concatenate(rows_c))), shape=(r0, self.n)
        )
        b = np.concatenate(bs)
        q = np.zeros(self.n)
        for j, v in self.c.items():
            q[j] += v
        scale = np.ones(self.n) if col_scale is None else np.asarray(col_scale, float)
        if scale.shape != (self.n,):
            raise ValueError("col_scale must have one entry per variable")
        A = (A @ sp.diags(scale)).tocsc()
        return q * scale, A, b, spec, scale

    def solve(self, col_scale: np.ndarray | None = None, tol: float = 1e-7, max_iter: int = 200,
              fallback: str | None = "scs", _solve_fn=None, solver: str = "auto") -> tuple[np.ndarray, SolveInfo]:
        """Solve the program; raise :class:`DesignError` carrying the status when it fails.

        ``solver="auto"``: a program with a declared :attr:`lifting` is solved by the lifted
        interior-point method (:func:`~hddlib.datadriven.lifted_ipm.solve_lifted`). When that method
        hands the program back (it has no infeasibility detection), fails numerically
        (``LinAlgError``, ``FloatingPointError``, :class:`~hddlib.datadriven.lifted_ipm.LiftedIPMFailure`),
        finds no lifted structure (:class:`~hddlib.datadriven.lifted_ipm.StructureError`) or its
        answer fails :func:`check_answer`, Clarabel solves it: counted in ``info.fallbacks`` and
        logged at INFO. Any other exception of the lifted method (a programming error) propagates.
        ``solver="lifted"``: the lifted method only; each of those cases raises :class:`DesignError`
        with its status. ``solver="clarabel"``: Clarabel only. On a Clarabel panic the program is
        solved again with SCS (``fallback="scs"``). ``_solve_fn`` replaces the Clarabel call (tests
        inject a panic).

        Every answer accepted -- the lifted method's, Clarabel's, SCS's -- has passed
        :func:`check_answer` on the assembled program (primal rows, dual residual and dual cone, duality
        gap, each within :data:`LIFTED_RECHECK` times the solve tolerance); a Clarabel or SCS
        answer that fails it raises :class:`DesignError` naming the status and the residual.
        """
        if solver not in ("auto", "clarabel", "lifted"):
            raise ValueError(f"solver must be 'auto', 'clarabel' or 'lifted', got {solver!r}")
        t0 = time.perf_counter()
        q, A, b, spec, scale = self.assemble(col_scale)
        tb = time.perf_counter() - t0
        n_cones = sum(s[2] if s[0] == "q" else 1 for s in spec)
        note = ""
        t_lifted = 0.0
        n_fb = 0
        if solver == "lifted" and self.lifting is None:
            raise DesignError("solver='lifted' on a program without a declared lifting", "NoLiftedStructure")
        if solver in ("auto", "lifted") and self.lifting is not None and _solve_fn is None:
            from .lifted_ipm import LiftedIPMFailure, StructureError, solve_lifted

            strict = solver == "lifted"
            why = None
            try:
                res = solve_lifted(q, A, b, spec, self.lifting, scale, tol=tol, return_dual=True)
                x, status, iters, obj, t_solve, t_setup = res[:6]
                z = res[6] if len(res) > 6 else None   # (a replaced solve_lifted may give no dual)
            except StructureError as e:
                if strict:
                    raise DesignError(f"the program has no lifted structure ({e})", "StructureError") from None
                note = f"lifted IPM not applicable ({e}); "
                why = "no lifted structure"
            except (np.linalg.LinAlgError, FloatingPointError, LiftedIPMFailure) as e:
                st = getattr(e, "status", None) or f"NumericalError ({type(e).__name__}: {str(e)[:80]})"
                if strict:
                    raise DesignError("the lifted IPM failed", st) from None
                note = f"lifted IPM failed ({st}); solved with Clarabel. "
                why = st
            else:
                if status == "Solved":
                    bad, res = check_answer(A, b, spec, q, x, z, tol)
                else:
                    bad, res = status, None
                if bad is None:
                    info = SolveInfo(status, "lifted-ipm", t_solve, tb, iters, self.n, A.shape[0], n_cones,
                                     A.nnz, obj, "", t_setup, 0, res)
                    return x * scale, info
                if strict:
                    raise DesignError(f"the lifted IPM's answer was not accepted ({iters} iterations)",
                                      status if status != "Solved" else f"Solved, re-check: {bad}")
                t_lifted = t_solve
                why = status if status != "Solved" else f"re-check: {bad}"
                note = f"lifted IPM handed back ({why}, {iters} iterations, {t_solve:.2f} s); solved with Clarabel. "
            n_fb = 1
            logger.info("lifted IPM fell back to Clarabel (%s): %d variables, %d rows", why, self.n, A.shape[0])
        z = None
        try:
            if _solve_fn is None:
                res = _clarabel_solve(q, A, b, spec, tol, max_iter, return_dual=True)
            else:  # an injected solve function: no dual, only the primal rows are re-checked
                res = _solve_fn(q, A, b, spec, tol, max_iter)
            x, status, iters, obj, t_solve = res[:5]
            t_setup = float(res[5]) if len(res) > 5 else 0.0
            z = res[6] if len(res) > 6 else None
            used = "clarabel"
        except BaseException as exc:  # noqa: BLE001 - only a Rust panic is handled, the rest re-raised
            if not is_solver_panic(exc):
                raise
            if fallback != "scs":
                raise DesignError("Clarabel panicked and no fall-back solver was allowed", "ClarabelPanic") from None
            note += f"Clarabel panicked ({str(exc)[:60]}); solved again with SCS"
            x, status, iters, obj, t_solve, z = _scs_solve(q, A, b, spec, tol, return_dual=True)
            t_setup = 0.0
            used = "scs"
        ok = status in ("Solved", "AlmostSolved", "solved", "solved_inaccurate")
        if not ok or x is None or not np.all(np.isfinite(x)):
            raise DesignError(f"{used} did not solve the design problem", status)
        # the tolerance the solver was asked for, or the reduced one its "almost" status stands for
        ctol = {"AlmostSolved": max(tol, ALMOST_TOL), "solved_inaccurate": max(tol, ALMOST_TOL),
                "solved": max(tol, 1e-6)}.get(status, tol)
        bad, resid = check_answer(A, b, spec, q, x, z, ctol)
        if bad is not None:
            raise DesignError(f"{used}'s answer fails the re-check on the assembled program", f"{status}, {bad}")
        info = SolveInfo(status, used, t_solve + t_lifted, tb, iters, self.n, A.shape[0], n_cones, A.nnz, obj, note,
                         t_setup, n_fb, resid)
        return x * scale, info


#: An answer is accepted when each residual of :func:`kkt_residuals` is at most this many times
#: the solve tolerance (the primal rows relative to each row's size, see
#: :func:`feasibility_violation`).
LIFTED_RECHECK: float = 10.0
#: The tolerance an ``AlmostSolved`` (Clarabel) / ``solved_inaccurate`` (SCS) answer is re-checked
#: at: Clarabel's reduced feasibility tolerance (``reduced_tol_feas``, 1e-4).
ALMOST_TOL: float = 1e-4


@dataclass(frozen=True)
class KKTResiduals:
    """The relative residuals of a primal-dual answer of ``min q'x s.t. b - A x in K``
    (:func:`kkt_residuals`): dimensionless, each relative to the size of the data and the answer.

    The three dual figures are ``None`` when no dual ``z`` was given (an injected solve function
    that returns none) or ``x`` is missing or not finite; ``inf`` when ``z`` has the wrong shape or
    is not finite.

    Attributes
    ----------
    primal : float
        :func:`feasibility_violation` of ``x``: the largest violation of ``b - A x in K`` over the
        rows, each relative to its size (``inf`` for a missing or non-finite ``x``).
    dual : float or None
        ``||q + A'z||_inf / max(1, ||q||_inf + ||x||_inf + ||z||_inf, max_j (|A|'|z|)_j)``: the dual
        residual relative to the size of the data and of the iterates, as in the stopping rules of
        Clarabel and of the lifted IPM.
    dual_cone : float or None
        The largest violation of ``z in K*`` (orthant ``-z``, cones ``||z[1:]|| - z[0]``)
        relative to ``max(1, ||z||_inf)``.
    gap : float or None
        The duality gap ``|q'x + b'z| / max(1, min(|q'x|, |b'z|))``.
    """

    primal: float
    dual: float | None = None
    dual_cone: float | None = None
    gap: float | None = None


def kkt_residuals(q, A, b, spec, x, z=None) -> KKTResiduals:
    """The relative residuals of a primal-dual answer of ``min q'x s.t. b - A x in K``.

    ``primal``: :func:`feasibility_violation` (each row relative to its size); ``dual``: the dual
    residual ``q + A'z`` relative to the size of the data and of the iterates; ``dual_cone``: the
    largest violation of ``z in K*``; ``gap``: the relative duality gap (the formulas are those of
    :class:`KKTResiduals`). Without ``z`` (or with a missing or non-finite ``x``) only ``primal``
    is computed and the other three are ``None``.

    Returns
    -------
    KKTResiduals
        The four relative residuals, the dual ones ``None`` when ``z`` is not given.
    """
    primal = feasibility_violation(A, b, spec, x)
    if z is None or x is None or not np.all(np.isfinite(x)):
        return KKTResiduals(primal)
    z = np.asarray(z, float)
    if z.shape != (A.shape[0],) or not np.all(np.isfinite(z)):
        return KKTResiduals(primal, np.inf, np.inf, np.inf)
    q = np.asarray(q, float)
    rd = q + A.T @ z
    amax = float(np.max(np.abs(abs(A).T @ np.abs(z)), initial=0.0))
    nz = float(np.max(np.abs(z), initial=0.0))
    dual = float(np.max(np.abs(rd), initial=0.0)) / max(
        1.0, float(np.max(np.abs(q), initial=0.0)) + float(np.max(np.abs(x), initial=0.0)) + nz, amax)
    worst = 0.0
    off = 0
    for s_ in spec:
        if s_[0] == "z":
            off += s_[1]
        elif s_[0] == "l":
            worst = max(worst, float(np.max(-z[off:off + s_[1]], initial=0.0)))
            off += s_[1]
        else:
            D, L = s_[1], s_[2]
            if L:
                v = z[off:off + D * L].reshape(L, D)
                worst = max(worst, float(np.max(np.linalg.norm(v[:, 1:], axis=1) - v[:, 0])))
            off += D * L
    dual_cone = max(worst, 0.0) / max(1.0, nz)
    pobj, dobj = float(q @ x), float(-np.asarray(b, float) @ z)
    gap = abs(pobj - dobj) / max(1.0, min(abs(pobj), abs(dobj)))
    return KKTResiduals(primal, dual, dual_cone, gap)


def check_answer(A, b, spec, q, x, z, tol: float) -> tuple[str | None, KKTResiduals]:
    """``(None, residuals)`` when every residual of :func:`kkt_residuals` is within
    :data:`LIFTED_RECHECK` ``* max(tol, 1e-9)``, else ``(description of the worst one, residuals)``.
    Without a dual ``z`` (an injected solve function) only the primal rows are checked (the dual
    residuals are ``None``)."""
    res = kkt_residuals(q, A, b, spec, x, z)
    lim = LIFTED_RECHECK * max(tol, 1e-9)
    names = {"primal": "primal residual (a row violated by", "dual": "dual residual (",
             "dual_cone": "dual cone violated (by", "gap": "duality gap ("}
    for k, what in names.items():
        v = getattr(res, k)
        if v is not None and not v <= lim:
            return f"{what} {v:.1e} relative > {lim:.1e})", res
    return None, res


def feasibility_violation(A, b, spec, x) -> float:
    """Largest violation of ``b - A x in K`` over the rows, each relative to ``max(1, |b_i| +
    |A_i| |x|)`` (zero rows: ``|s|``; orthant: ``-s``; cones: ``||s[1:]|| - s[0]``); ``inf`` for a
    non-finite ``x``."""
    if x is None or not np.all(np.isfinite(x)):
        return np.inf
    s = b - A @ x
    size = 1.0 + np.abs(b) + abs(A) @ np.abs(x)
    worst = 0.0
    off = 0
    for s_ in spec:
        if s_[0] == "z":
            seg = slice(off, off + s_[1])
            worst = max(worst, float(np.max(np.abs(s[seg]) / size[seg], initial=0.0)))
            off += s_[1]
        elif s_[0] == "l":
            seg = slice(off, off + s_[1])
            worst = max(worst, float(np.max(-s[seg] / size[seg], initial=0.0)))
            off += s_[1]
        else:
            D, L = s_[1], s_[2]
            if L:
                v = s[off:off + D * L].reshape(L, D)
                sz = size[off:off + D * L].reshape(L, D).max(axis=1)
                worst = max(worst, float(np.max((np.linalg.norm(v[:, 1:], axis=1) - v[:, 0]) / sz)))
            off += D * L
    return worst


#: Clarabel settings of every solve besides the tolerances (``_clarabel_solve``'s ``settings``
#: override them). Iterative refinement: Clarabel's default asks a relative error of 1e-13 in up to
#: 10 steps per linear solve; 1e-10 in up to 3 took the SIMO1 design (10 iterations, 337 IPM
#: iterations) from 17.5-18.9 s to 15.6-15.8 s, the IPM iteration count unchanged (338 -> 337) and
#: the final error variance moved by 3e-6 relative (the solver's gap tolerance is 1e-5).
CLARABEL_SETTINGS: dict = {"iterative_refinement_reltol": 1e-10, "iterative_refinement_max_iter": 3}


def _clarabel_solve(q, A, b, spec, tol, max_iter, settings: dict | None = None, return_dual: bool = False):
    """Clarabel on the assembled program with :data:`CLARABEL_SETTINGS`; ``settings`` overrides
    ``DefaultSettings`` fields (the benchmark's setting variants). ``(x, status, iterations,
    objective, seconds, setup_seconds)``, with the dual ``z`` appended when ``return_dual``."""
    import clarabel

    cones = []
    for s in spec:
        if s[0] == "z":
            cones.append(clarabel.ZeroConeT(s[1]))
        elif s[0] == "l":
            cones.append(clarabel.NonnegativeConeT(s[1]))
        else:
            cones.extend([clarabel.SecondOrderConeT(s[1])] * s[2])
    st = clarabel.DefaultSettings()
    st.verbose = False
    st.tol_gap_abs = tol
    st.tol_gap_rel = tol
    st.tol_feas = tol
    st.max_iter = max_iter
    st.max_threads = 1
    for k, v in {**CLARABEL_SETTINGS, **(settings or {})}.items():
        setattr(st, k, v)
    P = sp.csc_matrix((A.shape[1], A.shape[1]))
    t0 = time.perf_counter()
    solver = clarabel.DefaultSolver(P, q, A, b, cones, st)
    t_setup = time.perf_counter() - t0
    sol = solver.solve()
    dt = time.perf_counter() - t0
    status = str(sol.status).split(".")[-1]
    x = np.asarray(sol.x, float) if sol.x is not None else None
    if not return_dual:
        return x, status, int(sol.iterations), float(sol.obj_val), dt, t_setup
    z = np.asarray(sol.z, float) if sol.z is not None else None
    return x, status, int(sol.iterations), float(sol.obj_val), dt, t_setup, z


def _scs_solve(q, A, b, spec, tol, return_dual: bool = False):
    import scs

    dims = {"z": 0, "l": 0, "q": []}
    for s in spec:
        if s[0] == "z":
            dims["z"] += s[1]
        elif s[0] == "l":
            dims["l"] += s[1]
        else:
            dims["q"].extend([s[1]] * s[2])
    t0 = time.perf_counter()
    solver = scs.SCS({"A": A, "b": b, "c": q}, dims, eps_abs=max(tol, 1e-6), eps_rel=max(tol, 1e-6),
                     max_iters=20000, verbose=False)
    sol = solver.solve()
    dt = time.perf_counter() - t0
    status = sol["info"]["status"]
    out = (np.asarray(sol["x"]), status, int(sol["info"]["iter"]), float(sol["info"]["pobj"]), dt)
    if not return_dual:
        return out
    y = np.asarray(sol["y"], float) if sol.get("y") is not None else None   # SCS: c + A'y = 0, y in K*
    return (*out, y)
