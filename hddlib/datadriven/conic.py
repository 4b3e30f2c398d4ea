"""Sparse conic programs built directly for Clarabel (with an SCS fall-back).

The data-driven conditions of Bagherieh & Horowitz are, frequency by frequency, scalar-block LMIs;
each one is a (rotated) second-order cone. This module assembles ``min c'x  s.t.  b - A x in K``
(``K`` = zero cone x non-negative orthant x second-order cones) from vectorised blocks of rows and
hands it to Clarabel without any modelling layer, which is where most of the speed comes from.

A block of ``L`` cones of dimension ``D`` is given as arrays ``cols (L, D, J)``, ``vals (L, D, J)``
and ``const (L, D)``: row ``d`` of cone ``l`` is ``s = const[l, d] + sum_j vals[l, d, j] x[cols[l, d, j]]``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

__all__ = ["DesignError", "ConicProgram", "SolveInfo", "is_solver_panic", "feasibility_violation"]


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


def is_solver_panic(exc: BaseException) -> bool:
    """True for a Rust panic surfacing from Clarabel (``pyo3_runtime.PanicException``).

    That exception derives from ``BaseException``, so ``except Exception`` does not catch it; we
    recognise it by its class name and never swallow ``KeyboardInterrupt``/``SystemExit``.
    """
    return type(exc).__name__ == "PanicException"


@dataclass
class SolveInfo:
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
    #: Clarabel's setup (presolve, equilibration, symbolic and first numeric factorisation), s;
    #: included in ``seconds``. 0 when unknown (SCS, an injected solve function).
    setup_seconds: float = 0.0


@dataclass
class ConicProgram:
    """Accumulates cone blocks; variables are allocated with :meth:`add_vars`."""

    n: int = 0
    _zero: list = field(default_factory=list)
    _nonneg: list = field(default_factory=list)
    _soc: list = field(default_factory=list)  # (dim, cols, vals, const)
    c: dict = field(default_factory=dict)
    #: optional :class:`~hddlib.datadriven.lifted_ipm.Lifting`: lets :meth:`solve` use the lifted
    #: interior-point method of :mod:`~hddlib.datadriven.lifted_ipm`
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
        interior-point method (:func:`~hddlib.datadriven.lifted_ipm.solve_lifted`); its answer is
        re-checked against every row of the assembled program (:func:`feasibility_violation`).
        When that method hands the program back (it has no infeasibility detection) or its answer
        fails the re-check, and for a program without lifting, Clarabel solves it.
        ``solver="clarabel"``: Clarabel only. On a Clarabel panic the program is solved again with
        SCS (``fallback="scs"``). ``_solve_fn`` replaces the Clarabel call (tests inject a panic).
        """
        if solver not in ("auto", "clarabel"):
            raise ValueError(f"solver must be 'auto' or 'clarabel', got {solver!r}")
        t0 = time.perf_counter()
        q, A, b, spec, scale = self.assemble(col_scale)
        tb = time.perf_counter() - t0
        n_cones = sum(s[2] if s[0] == "q" else 1 for s in spec)
        note = ""
        t_lifted = 0.0
        if solver == "auto" and self.lifting is not None and _solve_fn is None:
            from .lifted_ipm import StructureError, solve_lifted

            try:
                x, status, iters, obj, t_solve, t_setup = solve_lifted(q, A, b, spec, self.lifting, scale, tol=tol)
            except StructureError as e:
                note = f"lifted IPM not applicable ({e}); "
            except Exception as e:  # noqa: BLE001 - an unforeseen failure there: Clarabel still answers
                note = f"lifted IPM failed ({type(e).__name__}: {str(e)[:80]}); solved with Clarabel. "
            else:
                viol = feasibility_violation(A, b, spec, x) if status == "Solved" else np.inf
                if viol <= LIFTED_RECHECK * max(tol, 1e-9):
                    info = SolveInfo(status, "lifted-ipm", t_solve, tb, iters, self.n, A.shape[0], n_cones,
                                     A.nnz, obj, "", t_setup)
                    return x * scale, info
                t_lifted = t_solve
                why = status if status != "Solved" else f"re-check: a row violated by {viol:.1e}"
                note = f"lifted IPM handed back ({why}, {iters} iterations, {t_solve:.2f} s); solved with Clarabel. "
        try:
            res = (_solve_fn or _clarabel_solve)(q, A, b, spec, tol, max_iter)
            x, status, iters, obj, t_solve = res[:5]
            t_setup = float(res[5]) if len(res) > 5 else 0.0
            used = "clarabel"
        except BaseException as exc:  # noqa: BLE001 - only a Rust panic is handled, the rest re-raised
            if not is_solver_panic(exc):
                raise
            if fallback != "scs":
                raise DesignError("Clarabel panicked and no fall-back solver was allowed", "ClarabelPanic") from None
            note += f"Clarabel panicked ({str(exc)[:60]}); solved again with SCS"
            x, status, iters, obj, t_solve = _scs_solve(q, A, b, spec, tol)
            t_setup = 0.0
            used = "scs"
        info = SolveInfo(status, used, t_solve + t_lifted, tb, iters, self.n, A.shape[0], n_cones, A.nnz, obj, note,
                         t_setup)
        ok = status in ("Solved", "AlmostSolved", "solved", "solved_inaccurate")
        if not ok or x is None or not np.all(np.isfinite(x)):
            raise DesignError(f"{used} did not solve the design problem", status)
        return x * scale, info


#: The lifted IPM's answer is accepted when no row of the assembled program is violated by more
#: than this many times the solver tolerance, relative to the row's size (see
#: :func:`feasibility_violation`).
LIFTED_RECHECK: float = 10.0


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


def _clarabel_solve(q, A, b, spec, tol, max_iter, settings: dict | None = None):
    """Clarabel on the assembled program with :data:`CLARABEL_SETTINGS`; ``settings`` overrides
    ``DefaultSettings`` fields (the benchmark's setting variants)."""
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
    return x, status, int(sol.iterations), float(sol.obj_val), dt, t_setup


def _scs_solve(q, A, b, spec, tol):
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
    return np.asarray(sol["x"]), status, int(sol["info"]["iter"]), float(sol["info"]["pobj"]), dt
