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

__all__ = ["DesignError", "ConicProgram", "SolveInfo", "is_solver_panic"]


class DesignError(RuntimeError):
    """A synthesis step failed: infeasible, unbounded or numerically failed.

    ``status`` carries the solver's status string (``"PrimalInfeasible"``, ``"MaxIterations"``, ...,
    or a description such as ``"Solved, margin -0.2 <= 0"``); ``stage`` and ``iteration`` say where.
    """

    def __init__(self, message: str, status: str, iteration: int | None = None, stage: int | None = None):
        super().__init__(f"{message} (solver status: {status})")
        self.status = status
        self.iteration = iteration
        self.stage = stage
        self._message = message

    def __reduce__(self):  # picklable (designs come back from worker processes)
        return (type(self), (self._message, self.status, self.iteration, self.stage))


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
              fallback: str | None = "scs", _solve_fn=None) -> tuple[np.ndarray, SolveInfo]:
        """Solve with Clarabel; on a Clarabel panic retry once with SCS (``fallback="scs"``).

        Returns ``(x, info)``; raises :class:`DesignError` carrying the status when the problem is
        infeasible, unbounded, or no solver reaches an acceptable status. ``_solve_fn`` replaces the
        Clarabel call (tests use it to inject a panic).
        """
        t0 = time.perf_counter()
        q, A, b, spec, scale = self.assemble(col_scale)
        tb = time.perf_counter() - t0
        n_cones = sum(s[2] if s[0] == "q" else 1 for s in spec)
        note = ""
        try:
            res = (_solve_fn or _clarabel_solve)(q, A, b, spec, tol, max_iter)
            x, status, iters, obj, t_solve = res[:5]
            t_setup = float(res[5]) if len(res) > 5 else 0.0
            solver = "clarabel"
        except BaseException as exc:  # noqa: BLE001 - only a Rust panic is handled, the rest re-raised
            if not is_solver_panic(exc):
                raise
            if fallback != "scs":
                raise DesignError("Clarabel panicked and no fall-back solver was allowed", "ClarabelPanic") from None
            note = f"Clarabel panicked ({str(exc)[:60]}); solved again with SCS"
            x, status, iters, obj, t_solve = _scs_solve(q, A, b, spec, tol)
            t_setup = 0.0
            solver = "scs"
        info = SolveInfo(status, solver, t_solve, tb, iters, self.n, A.shape[0], n_cones, A.nnz, obj, note, t_setup)
        ok = status in ("Solved", "AlmostSolved", "solved", "solved_inaccurate")
        if not ok or x is None or not np.all(np.isfinite(x)):
            raise DesignError(f"{solver} did not solve the design problem", status)
        return x * scale, info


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
