"""Spectral over-bounding on a frequency grid: the gridded LP and the SDP (Kinney et al. 2007, VI).

The weight is represented by its spectrum ``Phi(w) = beta(w)/alpha(w)`` (Eqs. 14-16) with
``alpha = A_0 + 2 sum A_k cos(k w)``, ``beta = B_0 + 2 sum B_k cos(k w)``. The squared bounds
(Eq. 20) multiplied by ``alpha`` are linear in ``(A, B)``:

    alpha(w_k) W_l(w_k)^2 <= beta(w_k) <= alpha(w_k) W_u(w_k)^2,      k = 1..N

with ``W_u^2 = U_0 + g U_1``: the relative-error case (Section VI-C) is ``U_0 = W_l^2``,
``U_1 = F`` (``F = delta_m^2``), ``g = gamma``; the control-relevant case (VI-D) is ``U_0 = 0``,
``U_1 = 1/|T|^2``, ``g = gamma^2``. For fixed ``g`` the problem is convex; the smallest ``g`` is
found by bisection (quasi-convexity).

* ``method="lp"`` — Bayard & Chiang: positivity ``alpha, beta >= eps`` at the grid points only
  (HiGHS through ``scipy.optimize.linprog``);
* ``method="sdp"`` — positivity on the whole circle by the LMIs of Theorem 1 with margin ``eps``
  (Eqs. 17-19), ``A_0 = 1`` (Eq. 21), Clarabel through cvxpy. The cvxpy problem is built once per
  grid with ``g`` a ``Parameter`` (DPP) and re-solved along the bisection.

Each fixed-``g`` test solves ``min t`` subject to the lower bound, positivity, ``A_0 = 1`` and the
*relaxed* upper bound ``(beta - alpha W_u^2)/D <= t`` (``t >= -1``; every row is scaled to O(1):
the lower-bound rows by ``1/W_l^2``, the upper-bound rows by ``1/D``, ``D`` the squared upper bound
at a reference ``g``): always feasible and
bounded, and ``g`` is feasible iff ``t* <= 0``. No decision relies on an infeasibility certificate,
which is where interior-point solvers struggle at the edge of feasibility.

**Clarabel panics.** Clarabel 0.11.1 can raise ``pyo3_runtime.PanicException`` (a
``BaseException``) near the feasibility edge. Policy here: the same problem is re-solved with SCS;
if SCS returns a solution its ``t*`` decides (feasible only if ``t* <= -1e-6``, a conservative
threshold for SCS's accuracy); otherwise the ``g`` is treated as *infeasible*. Both cases are
recorded in ``OverboundResult.events`` and logged at INFO level (never silently swallowed, never
crashing a bisection). Treating a failure as infeasible is conservative: the returned ``gamma`` is
always one at which a solve certified feasibility.
"""

from __future__ import annotations

import logging
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from .._solvers import is_solver_panic  # the one implementation, re-exported here
from ..frequency import db
from ..validation import (
    check_choice,
    check_grid,
    check_int,
    check_real,
    check_real_array,
    check_Ts,
)
from .nominal import OverboundError
from .spectral import SpectralFactorError, spectral_factor, theorem1_lmi, trig_matrix

__all__ = [
    "OverboundResult",
    "DenseCheck",
    "RefinementResult",
    "relative_error_bounds",
    "control_relevant_bounds",
    "overbound",
    "check_dense",
    "refine_overbound",
    "is_solver_panic",
]

log = logging.getLogger(__name__)

_FEAS_TOL = 1e-9  # t* <= this counts as feasible (Clarabel, HiGHS)
_STRICT_FEAS_TOL = -1e-6  # for SCS results and Clarabel "optimal_inaccurate"
_G_ATOL = 1e-12  # absolute resolution of the bisection on g (scaled problem)
_CERT_TOL = 1e-6  # certificate check of non-optimal / fallback answers (scaled problem, A_0 = 1)
_CERT_GRID = 8193  # dense grid on [0, pi] for the positivity part of the certificate


@dataclass
class OverboundResult:
    """A solved over-bound. Coefficients are in the data's units (``Phi = beta/alpha``).

    :attr:`gamma`: ``g`` (relative) or ``sqrt(g)`` (control-relevant).

    Attributes
    ----------
    method : str
        ``"sdp"`` (positivity on the whole circle, Theorem 1) or ``"lp"`` (at the grid points
        only).
    kind : str
        ``"relative"`` (Section VI-C) or ``"control"`` (VI-D): how ``gamma`` is read from ``g``.
    order : int
        Degree ``n`` of the numerator and denominator of the weight.
    freq_hz : ndarray
        The design grid, Hz, shape ``(N,)``.
    Ts : float
        Sampling time of the weight, s.
    A : ndarray
        Denominator coefficients ``[A_0 .. A_n]`` of ``alpha`` (Eq. 15), ``A_0 = 1``
        (dimensionless), shape ``(n + 1,)``.
    B : ndarray
        Numerator coefficients ``[B_0 .. B_n]`` of ``beta``, in the squared units of ``W_l``,
        shape ``(n + 1,)``.
    g : float
        The value the returned coefficients achieve on the design grid, ``max_k (Phi_k -
        U_0,k)/U_1,k`` after polishing (see :func:`overbound`; not below the smallest admissible
        ``g``): a verdict at the design points.
    g_lo : float
        A value shown infeasible by the bisection (or a valid lower bound: the given ``g_lo``, or
        the smallest ``g`` with ``W_u >= W_l`` on the grid).
    t_star : float
        The auxiliary ``t*`` of the fixed-``g`` test at ``g_bisect`` (scaled relaxed upper-bound
        rows; ``<= 0`` is feasible).
    n_solves : int
        Convex solves of the bisection (the tie-break solve not counted).
    seconds : float
        Wall time of the bisection and the tie-break solve, s.
    build_seconds : float
        Time to build the problem (the cvxpy problem for the SDP), s.
    rtol : float
        Relative tolerance of the bisection (``g_hi - g_lo <= rtol g_hi``).
    eps : float
        Positivity margin of Eq. (19) on the normalised spectra.
    events : list
        Solver incidents and decisions as text (panics, SCS fallbacks, rejected answers, a bound
        met at the smallest admissible ``g``, an unused tie-break, a polish that raised ``g``),
        also logged at INFO.
    g_bisect : float
        The bisection's feasible end (``nan`` when not set).
    """

    method: str
    kind: str
    order: int
    freq_hz: np.ndarray
    Ts: float
    A: np.ndarray
    B: np.ndarray
    g: float
    g_lo: float
    t_star: float
    n_solves: int
    seconds: float
    build_seconds: float
    rtol: float
    eps: float
    events: list = field(default_factory=list)
    g_bisect: float = float("nan")

    @property
    def gamma(self) -> float:
        return float(np.sqrt(self.g)) if self.kind == "control" else float(self.g)

    def _w(self, freq_hz):
        return 2 * np.pi * np.asarray(freq_hz, dtype=float) * self.Ts

    def alpha(self, freq_hz) -> np.ndarray:
        """Denominator spectrum ``alpha(w)`` (Eq. 15) at ``freq_hz`` (Hz)."""
        return trig_matrix(self._w(freq_hz), self.order) @ self.A

    def beta(self, freq_hz) -> np.ndarray:
        """Numerator spectrum ``beta(w)`` (Eq. 15) at ``freq_hz`` (Hz)."""
        return trig_matrix(self._w(freq_hz), self.order) @ self.B

    def spectrum(self, freq_hz) -> np.ndarray:
        """``Phi = beta/alpha`` (Eq. 16) at ``freq_hz``; may be negative for an LP solution."""
        return self.beta(freq_hz) / self.alpha(freq_hz)

    def magnitude(self, freq_hz) -> np.ndarray:
        """``sqrt(Phi)`` where both ``alpha`` and ``beta`` are positive, ``NaN`` elsewhere (a break)."""
        a, b = self.alpha(freq_hz), self.beta(freq_hz)
        out = np.full(a.shape, np.nan)
        ok = (a > 0) & (b > 0)
        out[ok] = np.sqrt(b[ok] / a[ok])
        return out

    def weight(self, method: str = "roots"):
        """Minimum-phase ``W(z) = b(z^-1)/a(z^-1)`` with ``|W|^2 = Phi`` (spectral factors of
        ``beta`` and ``alpha``), a ``control.TransferFunction`` with ``dt = Ts``. Raises
        :class:`~hddlib.overbound.spectral.SpectralFactorError` if a spectrum is not strictly
        positive on the circle (typical of LP solutions)."""
        import control

        factors, msgs, ranges, first = [], [], [], None
        for name, c in (("numerator spectrum beta", self.B), ("denominator spectrum alpha", self.A)):
            try:
                factors.append(spectral_factor(c, method=method))
            except SpectralFactorError as exc:
                first = first or exc
                hz = [(a / (2 * np.pi * self.Ts), b / (2 * np.pi * self.Ts)) for a, b in exc.w_ranges]
                where = ", ".join(f"{a:.5g} Hz" if a == b else f"{a:.5g}-{b:.5g} Hz" for a, b in hz)
                msgs.append(f"its {name} is <= 0 on "
                            f"{where or 'no grid point (a root too near the circle)'}")
                ranges += exc.w_ranges
        if msgs:
            raise SpectralFactorError(
                f"the {self.method.upper()} weight has no minimum-phase factor: " + "; ".join(msgs)
                + "; use method='sdp' (positivity on the whole circle) or a denser grid there",
                sorted(ranges)) from first
        return control.TransferFunction(factors[0], factors[1], self.Ts)


def relative_error_bounds(delta_m, F=None):
    """``(lower, U_0, U_1)`` of the relative-error problem: ``W_l = delta_m``,
    ``W_u^2 = delta_m^2 + gamma F`` with ``F = delta_m^2`` by default (Section VI-C).

    ``delta_m`` and ``F``: 1-D, finite, strictly positive (``ValueError`` otherwise, naming the
    argument).

    Examples
    --------
    >>> L, U0, U1 = relative_error_bounds([0.1, 0.2])
    >>> [round(float(x), 6) for x in U0], [round(float(x), 6) for x in U1]
    ([0.01, 0.04], [0.01, 0.04])
    """
    d = _positive(delta_m, "delta_m")
    F = d**2 if F is None else _positive(F, "F")
    if F.shape != d.shape:
        raise ValueError(f"F must have the shape of delta_m {d.shape}, got {F.shape}")
    return d, d**2, F


def control_relevant_bounds(delta_m, T):
    """``(lower, U_0, U_1)`` of the control-relevant problem: ``W_l = delta_m``,
    ``W_u = gamma/|T|`` (Section VI-D), ``T`` the complementary sensitivity on the same grid."""
    d = _positive(delta_m, "delta_m")
    Tm = np.abs(np.asarray(T))
    if Tm.shape != d.shape:
        raise ValueError(f"T must be on the grid of delta_m {d.shape}, got {Tm.shape}")
    Tm = _positive(Tm, "|T|")
    return d, np.zeros_like(d), 1.0 / Tm**2


def _positive(x, name):
    return check_real_array(x, name, ndim=1, positive=True)


class _Problem:
    """One fixed grid and order; ``solve(g)`` returns ``(t*, A, B, status, solver)`` (scaled)."""

    def __init__(self, w, L, U0, U1, order, method, eps, lower_margin, g0):
        self.method, self.order, self.eps = method, order, eps
        self.C = trig_matrix(w, order)
        self.L0 = L
        self.L = L * (1.0 + lower_margin)
        # rows scaled to O(1): lower rows by 1/L, upper rows by 1/D with D = W_u^2 at g0
        self.D = U0 + g0 * U1
        self.U0, self.U1 = U0 / self.D, U1 / self.D
        self.events: list[str] = []
        if method == "sdp":
            self._build_sdp()

    # ---- SDP (cvxpy, built once, g as a Parameter) -------------------------------------------
    def _build_sdp(self):
        import cvxpy as cp

        n = self.order
        self.g = cp.Parameter(nonneg=True, value=1.0)
        self.Av, self.Bv, self.t = cp.Variable(n + 1), cp.Variable(n + 1), cp.Variable()
        alpha, beta = self.C @ self.Av, self.C @ self.Bv
        e0 = np.zeros(n + 1)
        e0[0] = self.eps
        cons = [
            self.Av[0] == 1.0,
            cp.multiply(1.0 / self.L, beta) - alpha >= 0,
            cp.multiply(1.0 / self.D, beta) - cp.multiply(self.U0, alpha)
            - self.g * cp.multiply(self.U1, alpha) <= self.t,
            self.t >= -1.0,
        ]
        if n >= 1:
            PA = cp.Variable((n, n), symmetric=True)
            PB = cp.Variable((n, n), symmetric=True)
            MA = theorem1_lmi(self.Av - e0, PA)
            MB = theorem1_lmi(self.Bv - e0, PB)
            cons += [(MA + MA.T) / 2 >> 0, (MB + MB.T) / 2 >> 0]
        else:
            cons += [self.Av[0] >= self.eps, self.Bv[0] >= self.eps]
        self.prob = cp.Problem(cp.Minimize(self.t), cons)

    def _cvx_solve(self, solver):
        """Returns (status, error-kind or None)."""
        import cvxpy as cp

        kw = {"max_iters": 20000, "eps_abs": 1e-9, "eps_rel": 1e-9} if solver == "SCS" else {}
        try:
            with warnings.catch_warnings():
                # cvxpy warns "Solution may be inaccurate" on stderr; the status says the same and
                # is handled (recorded as an event) below.
                warnings.simplefilter("ignore")
                self.prob.solve(solver=solver, **kw)
        except (KeyboardInterrupt, SystemExit):
            raise
        except cp.SolverError as exc:
            return "solver_error", f"{solver} SolverError: {exc}"
        except BaseException as exc:  # noqa: B036 - a Rust panic is a BaseException
            if is_solver_panic(exc):
                return "panic", f"{solver} panicked: {str(exc)[:120]}"
            raise
        return self.prob.status, None

    def _solve_sdp(self, g):
        self.g.value = float(g)
        status, err = self._cvx_solve("CLARABEL")
        solver = "CLARABEL"
        if err is None and status == "optimal_inaccurate" and self.t.value is not None:
            self._event(f"g={g:.6g}: CLARABEL optimal_inaccurate; feasible only if t* <= -1e-6")
            return float(self.t.value), self.Av.value.copy(), self.Bv.value.copy(), status, "strict"
        if err is not None or status not in ("optimal", "optimal_inaccurate"):
            msg = err or f"CLARABEL status {status}"
            status2, err2 = self._cvx_solve("SCS")
            solver = "strict"
            if err2 is None and status2 in ("optimal", "optimal_inaccurate") and self.t.value is not None:
                ev = f"g={g:.6g}: {msg}; retried with SCS (status {status2})"
                self._event(ev)
                status = status2
            else:
                ev = f"g={g:.6g}: {msg}; SCS retry failed ({err2 or status2}); treated as infeasible"
                self._event(ev)
                return np.inf, None, None, "failed", solver
        return float(self.t.value), self.Av.value.copy(), self.Bv.value.copy(), status, solver

    def _event(self, ev):
        self.events.append(ev)
        log.info("overbound: %s", ev)

    # ---- LP (scipy HiGHS, rebuilt per g: it is cheap) ----------------------------------------
    def _solve_lp(self, g):
        from scipy.optimize import linprog

        C, n1 = self.C, self.order + 1
        N = C.shape[0]
        Wu2 = self.U0 + g * self.U1
        Z = np.zeros((N, 1))
        # x = [A, B, t];  rows  <= 0
        Zt = -np.ones((N, 1))
        A_ub = np.vstack([
            np.hstack([C, -C / self.L[:, None], Z]),           # alpha - beta/L <= 0
            np.hstack([-Wu2[:, None] * C, C / self.D[:, None], Zt]),  # (beta - alpha Wu2)/D <= t
            np.hstack([-C, np.zeros((N, n1)), Z]),              # -alpha <= -eps
            np.hstack([np.zeros((N, n1)), -C, Z]),              # -beta <= -eps
        ])
        b_ub = np.concatenate([np.zeros(2 * N), -self.eps * np.ones(2 * N)])
        A_eq = np.zeros((1, 2 * n1 + 1))
        A_eq[0, 0] = 1.0
        cost = np.zeros(2 * n1 + 1)
        cost[-1] = 1.0
        bounds = [(None, None)] * (2 * n1) + [(-1.0, None)]
        # tight tolerances first (alpha can be ~eps at grid points, so the row tolerance matters);
        # on numerical trouble retry with HiGHS's defaults
        tight = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
        res = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[1.0], bounds=bounds, method="highs",
                      options=tight)
        if res.status == 4:
            self._event(f"g={g:.6g}: HiGHS numerical difficulties at 1e-10 tolerances; retried with defaults")
            res = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[1.0], bounds=bounds, method="highs")
        if res.status != 0:
            self._event(f"g={g:.6g}: HiGHS status {res.status} ({res.message}); treated as infeasible")
            return np.inf, None, None, f"highs_{res.status}", "HIGHS"
        x = res.x
        return float(x[-1]), x[:n1].copy(), x[n1: 2 * n1].copy(), "optimal", "HIGHS"

    # ---- the tie-break (a unique weight among the optimal ones) --------------------------------
    def tie_break(self, g, t_cap):
        """Among the weights that meet the bounds at ``g`` with ``t <= t_cap``, the one with the
        smallest mean excess ``mean_k (beta_k / W_l^2 - alpha_k)`` over the design points: the
        tightest over-bound in that (linear) sense. The bisection's own answer is only *a*
        minimiser of ``t``, and the set of weights with the optimal ``g`` is wide (a polytope for
        the LP), so which one a solver returns is a tie-break of its pivoting or rounding: it
        changed with the BLAS kernel.

        Solved as a linear program by HiGHS, whose answer is a vertex determined by the data (an
        interior-point SDP solver returned it only to ``optimal_inaccurate`` here, different on
        each kernel). For ``method="sdp"`` positivity (``alpha, beta >= eps``) is imposed on
        :data:`_CERT_GRID` points of the circle instead of the Theorem 1 LMIs, and the answer is
        then certified on the *whole* circle: both spectra minus ``eps/2`` must have no root on the
        unit circle (:func:`~hddlib.overbound.spectral.spectral_factor_roots`). Returns
        ``(A, B, status)`` or ``(None, None, status)``."""
        from scipy.optimize import linprog

        N = self.C.shape[0]
        C, n1 = self.C, self.order + 1
        P = C if self.method == "lp" else self._dense()
        NP = P.shape[0]
        Wu2 = self.U0 + g * self.U1
        Z = np.zeros((N, 1))
        A_ub = np.vstack([
            np.hstack([C, -C / self.L[:, None], Z]),
            np.hstack([-Wu2[:, None] * C, C / self.D[:, None], -np.ones((N, 1))]),
            np.hstack([-P, np.zeros((NP, n1)), np.zeros((NP, 1))]),
            np.hstack([np.zeros((NP, n1)), -P, np.zeros((NP, 1))]),
        ])
        b_ub = np.concatenate([np.zeros(2 * N), -self.eps * np.ones(2 * NP)])
        A_eq = np.zeros((1, 2 * n1 + 1))
        A_eq[0, 0] = 1.0
        cost = np.concatenate([-C.sum(axis=0), (C / self.L0[:, None]).sum(axis=0), [0.0]]) / N
        bounds = [(None, None)] * (2 * n1) + [(-1.0, float(t_cap))]
        tight = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
        res = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[1.0], bounds=bounds, method="highs",
                      options=tight)
        if res.status != 0:
            return None, None, f"highs_{res.status}"
        A, B = res.x[:n1].copy(), res.x[n1:2 * n1].copy()
        if self.method == "sdp":
            from .spectral import SpectralFactorError, spectral_factor_roots

            e0 = np.zeros(n1)
            e0[0] = self.eps / 2
            try:
                spectral_factor_roots(A - e0)
                spectral_factor_roots(B - e0)
            except SpectralFactorError as exc:
                return None, None, f"not positive on the whole circle ({str(exc)[:60]})"
        return A, B, "optimal"

    def certify(self, g, t, A, B, polished: bool = False, eps: float | None = None):
        """Re-check an answer against the problem's own constraints; ``None`` if it passes, else
        a description of the first violated check. On the scaled problem: ``A_0 = 1``; the
        auxiliary ``t >= -1``; the lower-bound rows at the design points (the relaxed
        upper-bound rows define ``t``: :meth:`row_t` recomputes it from the answer); ``alpha, beta >= eps`` at the design points (LP) or on a dense grid of
        the circle (SDP, Theorem 1 positivity)."""
        tol = _CERT_TOL
        eps = self.eps if eps is None else eps
        if A is None or B is None or not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
            return "no finite solution"
        if abs(A[0] - 1.0) > tol:
            return f"A_0 = {A[0]:.6g}, not 1 (Eq. 21)"
        a, b = self.C @ A, self.C @ B
        bscale = max(1.0, abs(float(B[0])))
        if polished:  # the polished answer: lower bound exact, positivity at the design points
            if np.any(a <= 0) or np.any(b <= 0):
                return "spectrum not positive at the design points"
            # no more accuracy is asked than the evaluation of b / a has (eval_error)
            if np.min(b / a / self.L0 - 1.0 + tol + self.eval_error(A, B)) < 0.0:
                return "lower bound (Eq. 7) violated at a design point after polishing"
        else:
            if t is None or not np.isfinite(t):
                return "auxiliary variable t is not finite"
            if t < -1.0 - tol:
                return f"auxiliary variable t = {t:.6g} below its bound -1"
            low = np.min(b / self.L - a)
            if low < -tol * bscale:
                return f"lower bound (Eq. 7) violated at a design point by {-low:.3g}"
            if self.method == "lp" and (np.min(a) < eps - tol or np.min(b) < eps - tol * bscale):
                return (f"positivity at the design points violated (min alpha {np.min(a):.3g}, "
                        f"min beta {np.min(b):.3g}, eps {eps:.3g})")
        if self.method == "sdp":  # Theorem 1 positivity, checked on a dense grid of the circle
            Cd = self._dense()
            ad, bd = Cd @ A, Cd @ B
            if np.min(ad) <= 0 or np.min(ad) < eps - tol:
                return (f"alpha not positive on the circle (min {np.min(ad):.3g} on a dense grid, "
                        f"eps {eps:.3g})")
            if np.min(bd) <= 0 or (not polished and np.min(bd) < eps - tol * bscale):
                return (f"beta not positive on the circle (min {np.min(bd):.3g} on a dense grid, "
                        f"eps {eps:.3g})")
        return None

    def eval_error(self, A, B) -> np.ndarray:
        """Bound on the relative rounding error of ``(C @ B) / (C @ A)`` at each design point:
        ``4 (n + 1) eps`` times the condition numbers ``sum |C||x| / |C x|`` of both sums."""
        absC = np.abs(self.C)
        a, b = self.C @ A, self.C @ B
        cond = (absC @ np.abs(B)) / np.maximum(np.abs(b), 1e-300) + (absC @ np.abs(A)) / np.maximum(np.abs(a), 1e-300)
        return 4.0 * self.C.shape[1] * np.finfo(float).eps * cond

    def row_t(self, g, A, B):
        """The smallest ``t`` the answer ``(A, B)`` achieves in the relaxed upper-bound rows
        ``(beta - alpha W_u^2)/D <= t`` (not below the auxiliary bound ``-1``)."""
        a, b = self.C @ A, self.C @ B
        return max(float(np.max(b / self.D - self.U0 * a - g * self.U1 * a)), -1.0)

    def _dense(self):
        if getattr(self, "_Cd", None) is None:
            self._Cd = trig_matrix(np.linspace(0.0, np.pi, _CERT_GRID), self.order)
        return self._Cd

    def solve(self, g):
        t, A, B, status, solver = self._solve_sdp(g) if self.method == "sdp" else self._solve_lp(g)
        tol = _STRICT_FEAS_TOL if solver == "strict" else _FEAS_TOL
        if A is not None and (solver == "strict" or status != "optimal"):
            # not an "optimal" answer, or a fallback solver's: its status is not a certificate
            bad = self.certify(g, t, A, B)
            if bad is not None:
                self._event(f"g={g:.6g}: {status} answer rejected by the certificate check ({bad}); "
                            "treated as infeasible")
                return False, np.inf, None, None, f"{status}; certificate failed: {bad}"
            t_rows = self.row_t(g, A, B)
            if t_rows > t + _CERT_TOL:
                self._event(f"g={g:.6g}: {status} answer's t*={t:.3g} understates its upper-bound "
                            f"rows; decided on the rows' t={t_rows:.3g}")
                t = t_rows
        return (A is not None and t <= tol), t, A, B, status


#: The returned weight is the tie-break weight at gamma rounded up to this many significant digits.
TIE_BREAK_DIGITS = 3


def _round_up_gamma(g: float, kind: str, digits: int) -> float:
    """``g`` whose ``gamma`` (``g``, or ``sqrt(g)`` for ``kind="control"``) is rounded up to
    ``digits`` significant digits (never below ``g``)."""
    gam = float(np.sqrt(g)) if kind == "control" else float(g)
    q = 10.0 ** (np.floor(np.log10(gam)) - (digits - 1))
    up = float(np.ceil(gam / q * (1 - 1e-12)) * q)
    g_up = up * up if kind == "control" else up
    return max(g_up, float(g))


def overbound(freq_hz, Ts: float, lower, upper0, upper1, order: int, method: str = "sdp",
              kind: str = "relative", rtol: float = 1e-4, eps: float = 1e-4,
              lower_margin: float = 1e-6, g_lo: float | None = None, g_hi: float | None = None,
              max_solves: int = 200, tie_break: bool = True) -> OverboundResult:
    """Smallest ``g`` for which an order-``order`` weight satisfies Eqs. (7)-(8) on the grid.

    Parameters
    ----------
    freq_hz : (N,) array_like
        Design grid in Hz, strictly increasing, below the Nyquist frequency of ``Ts``.
    Ts : float
        Sampling time of the weight, s.
    lower, upper0, upper1 : (N,) array_like
        From :func:`relative_error_bounds` or :func:`control_relevant_bounds`: ``W_l > 0``, and
        ``W_u^2 = upper0 + g upper1`` with ``upper0 >= 0``, ``upper1 > 0`` (finite, real).
    order : int
        Degree ``n >= 1`` of the numerator and denominator of the weight (``N >= n + 1``).
    method : {"sdp", "lp"}
        Theorem 1 LMIs on the whole circle, or positivity at the grid points only.
    kind : {"relative", "control"}
        Only changes how ``gamma`` is reported (``g`` or ``sqrt(g)``).
    rtol : float
        Bisection stops when ``g_hi - g_lo <= rtol g_hi``; in ``(0, 1)``.
    eps : float
        Positivity margin of Eq. (19) on the normalised spectra (``W_l`` is scaled so that its
        median square is 1, and ``A_0 = 1``), in ``[0, 1)``: ``alpha`` has mean ``A_0 = 1`` over
        the circle, so ``alpha >= eps`` is impossible for ``eps >= 1``.
    lower_margin : float
        The lower bound is imposed as ``(1 + lower_margin) W_l^2``, in ``[0, 0.1]``, so that
        solver tolerances do not leave it violated at a design point.
    g_lo, g_hi : float, optional
        Known infeasible / feasible values (e.g. the LP's ``g`` is a valid lower bound for the
        SDP, whose feasible set is smaller).
    max_solves : int
        Largest number of convex solves of the bisection.
    tie_break : bool
        The weights that achieve the optimal ``g`` form a wide set; the bisection's last solve
        returns one of them, chosen by the solver's pivoting and rounding (it changed with the BLAS
        kernel). With ``True`` (default) one more solve, at that ``gamma`` rounded up to
        :data:`TIE_BREAK_DIGITS` significant digits (the bisection's end is only determined to
        ``rtol``; the rounded value is the same on every machine), picks the unique weight of a
        stated rule: the smallest mean excess ``mean_k(|W|^2/W_l^2 - 1) alpha_k`` over the design
        points, i.e. ``mean_k(beta_k/W_l^2 - alpha_k)``, the tightest over-bound in that sense
        (``_Problem.tie_break``); ``False`` returns the bisection's own answer.

    Returns
    -------
    OverboundResult
        When the bound is already met at the smallest admissible ``g`` (``g = 0``, or the ``g``
        at which ``W_u = W_l`` somewhere), that ``g`` is returned after one solve.

    Raises
    ------
    TypeError, ValueError
        Bad input, naming the argument.
    OverboundError
        With the solver status when no feasible ``g`` is found, or when the returned answer
        fails its certificate check. Every answer that is not ``optimal`` and every fallback
        (SCS) answer is re-checked against the problem's constraints (``A_0 = 1``, the
        auxiliary bound ``t >= -1``, the rows at the design points, and for the SDP
        ``alpha, beta >= eps`` on a dense grid of the circle) and counts as infeasible if it
        fails; the returned answer is re-checked in the same way.
    """
    order = check_int(order, "order", min_value=1)
    check_choice(method, "method", ("sdp", "lp"))
    check_choice(kind, "kind", ("relative", "control"))
    rtol = check_real(rtol, "rtol", lo=0.0, hi=1.0, lo_open=True, hi_open=True)
    # alpha has mean A_0 = 1 over the circle, so a margin eps >= 1 can never be met
    eps = check_real(eps, "eps", lo=0.0, hi=1.0, hi_open=True)
    lower_margin = check_real(lower_margin, "lower_margin", lo=0.0, hi=0.1)
    g_lo = check_real(g_lo, "g_lo", lo=0.0, none_ok=True)
    g_hi = check_real(g_hi, "g_hi", lo=0.0, lo_open=True, none_ok=True)
    if g_lo is not None and g_hi is not None and not g_lo < g_hi:
        raise ValueError(f"g_lo={g_lo!r} (known infeasible) must be below g_hi={g_hi!r} (known feasible); "
                         "swap them or drop one")
    max_solves = check_int(max_solves, "max_solves", min_value=1)
    if not isinstance(tie_break, (bool, np.bool_)):
        raise TypeError(f"tie_break must be True or False, got {tie_break!r} ({type(tie_break).__name__})")
    Ts = check_Ts(Ts)
    f = check_grid(freq_hz, Ts=Ts)
    L = _positive(lower, "lower")
    U0 = check_real_array(upper0, "upper0", ndim=1, nonneg=True)
    U1 = _positive(upper1, "upper1")
    for name, arr in (("lower", L), ("upper0", U0), ("upper1", U1)):
        if arr.shape != f.shape:
            raise ValueError(f"{name} must be on the design grid (shape {f.shape}), got {arr.shape}")
    if f.size < order + 1:
        raise ValueError(f"order {order} needs at least {order + 1} grid points, got {f.size}")

    L2 = L**2
    s = float(np.median(L2))
    Ls, U0s, U1s = L2 / s, U0 / s, U1 / s
    w = 2 * np.pi * f * Ts
    t0 = time.perf_counter()
    # a g for which a constant spectrum max(L^2) is feasible, certified without a solve
    g_easy = float(np.max((np.max(Ls) * (1 + lower_margin) - U0s) / U1s))
    g_needed = float(max(0.0, np.max((Ls - U0s) / U1s)))  # W_u >= W_l on the grid is necessary
    g0 = g_needed if g_needed > 0 else 1.0
    prob = _Problem(w, Ls, U0s, U1s, order, method, eps, lower_margin, g0)
    build = time.perf_counter() - t0
    lo = max(g_needed, 0.0 if g_lo is None else float(g_lo))
    n_solves = 0
    best = None
    t1 = time.perf_counter()

    def test(g):
        nonlocal n_solves
        n_solves += 1
        if n_solves > max_solves:
            raise OverboundError(f"bisection exceeded {max_solves} solves", "max_solves")
        return prob.solve(g)

    hi = g_easy if g_hi is None else float(g_hi)
    easy = hi <= lo  # the smallest admissible g is already feasible (certified without a solve)
    if easy:
        feas, t, A, B, status = test(lo)
        if feas:
            hi = lo
            prob._event(f"g={lo:.6g}: the bound is met at the smallest admissible g (easy bound); "
                        "no bisection needed")
        else:
            easy = False
    if not easy:
        hi = max(hi, lo * (1 + 2 * rtol), 1e-12)
        feas, t, A, B, status = test(hi)
    k = 0
    while not feas:
        k += 1
        if k > 40:
            raise OverboundError(f"no feasible g found up to {hi:.3g}", status)
        lo, hi = hi, hi * 4.0
        feas, t, A, B, status = test(hi)
    best = (hi, t, A, B)
    while hi - lo > rtol * hi and hi > _G_ATOL:
        if lo <= 0:
            mid = hi / 10.0
        elif hi / lo > 4.0:
            mid = float(np.sqrt(hi * lo))
        else:
            mid = 0.5 * (lo + hi)
        feas, t, A, B, status = test(mid)
        if feas:
            hi, best = mid, (mid, t, A, B)
        else:
            lo = mid
    g_bis, t, A, B = best
    cert_eps = eps
    if tie_break:
        # The unique weight of the stated rule (_Problem.tie_break), at gamma rounded up to
        # TIE_BREAK_DIGITS significant digits: the bisection's end g_bis is itself only determined to
        # its rtol (its verdicts near the optimum are the solver's rounding: 0.612959 and 0.612925 on
        # two BLAS kernels), while the rounded value is the same on both, and the bound is met there
        # with room (at g_bis itself t* ~ 0 and the set of weights is a sliver). Positivity is certified
        # with half the margin eps: the rule drives alpha down to its floor, which the LMI holds
        # only to the solver's tolerance.
        g_tb = _round_up_gamma(g_bis, kind, TIE_BREAK_DIGITS) if g_bis > 0 else g_bis
        At, Bt, st = prob.tie_break(g_tb, 0.0)
        bad = None if At is None else prob.certify(g_tb, prob.row_t(g_tb, At, Bt), At, Bt, eps=eps / 2)
        if At is not None and bad is None and prob.row_t(g_tb, At, Bt) <= _CERT_TOL:
            A, B, cert_eps = At, Bt, eps / 2
        else:
            prob._event(f"g={g_tb:.6g}: tie-break solve not used ({st if At is None else bad}); "
                        "the bisection's answer is returned")
    seconds = time.perf_counter() - t1
    A, B = np.asarray(A, float), np.asarray(B, float)
    # Polish: solver tolerances act on alpha-weighted rows, so where alpha is small the ratio
    # beta/alpha can miss a bound by more than the tolerance. Scale B up so that the lower bound
    # holds exactly at every design point, and report the g this achieves on the grid.
    a, b = prob.C @ A, prob.C @ B
    if np.all(a > 0) and np.all(b > 0):
        phi = b / a
        # The scaled B also absorbs the rounding of the trigonometric sums: a high-order LP
        # spectrum can span ten decades over the grid, and C @ B then carries a relative error
        # of order eps * sum|C||B| / |C B| (seen: 1.6e-6 at a design point, order 8, 30 lines).
        B = B * max(1.0, float(np.max(Ls / phi))) * (1.0 + float(np.max(prob.eval_error(A, B))))
        phi = (prob.C @ B) / a
        g_ach = float(np.max((phi - U0s) / U1s))
    else:  # cannot happen for feasible solutions (alpha, beta >= eps at the grid points)
        raise OverboundError(f"solution not positive at the design points (last solver status {status})",
                             "not_positive")
    bad = prob.certify(g_ach, None, A, B, polished=True, eps=cert_eps)
    if bad is not None:  # the returned answer is re-checked whatever the solver said
        raise OverboundError(f"the over-bound at g={g_ach:.6g} fails its certificate check: {bad}",
                             f"{status}; certificate failed")
    g_ach = max(g_ach, g_needed)  # gamma >= 0: an easy bound is reported at the smallest admissible g
    if g_ach > g_bis * (1 + 10 * rtol) + 1e-12:
        prob._event(f"polish: achieved g={g_ach:.6g} above bisection g={g_bis:.6g}")
    return OverboundResult(method=method, kind=kind, order=order, freq_hz=f, Ts=float(Ts),
                           A=A, B=B * s, g=g_ach, g_lo=float(lo), t_star=float(t),
                           n_solves=n_solves, seconds=seconds, build_seconds=build, rtol=rtol,
                           eps=eps, events=list(prob.events), g_bisect=float(g_bis))


@dataclass
class DenseCheck:
    """A bound evaluated on a dense grid (beyond the paper): every verdict holds on the dense grid
    only.

    Attributes
    ----------
    freq_hz : ndarray
        The dense grid, Hz, shape ``(M,)``.
    magnitude : ndarray
        ``|W| = sqrt(beta/alpha)`` per dense point, ``nan`` where ``alpha`` or ``beta`` is not
        positive, shape ``(M,)``.
    min_spectrum : float
        Min over the dense grid of ``alpha/mean|alpha|`` and ``beta/mean|beta|`` (the normalised
        denominator and numerator spectra; negative means the weight cannot be spectrally
        factored).
    negative : ndarray
        Boolean mask of dense points where ``alpha <= 0`` or ``beta <= 0`` (breaks of the curve),
        shape ``(M,)``.
    violation_db : ndarray
        ``20 log10(W_l/|W|)`` per dense point, dB (``+inf`` where negative), shape ``(M,)``;
        positive values violate the lower bound.
    worst_violation_db : float
        Its maximum, dB (``<= 0`` means the lower bound holds on the dense grid).
    worst_freq_hz : float
        Where it occurs, Hz.
    upper_violation_db : ndarray or None
        ``20 log10(|W|/W_u)`` per dense point at the result's ``g``, dB (``+inf`` where negative),
        shape ``(M,)``; positive values violate the upper bound. ``None`` when no upper bound was
        given.
    """

    freq_hz: np.ndarray
    magnitude: np.ndarray
    min_spectrum: float
    negative: np.ndarray
    violation_db: np.ndarray
    worst_violation_db: float
    worst_freq_hz: float
    upper_violation_db: np.ndarray | None = None

    @property
    def worst_upper_violation_db(self) -> float:
        """Largest ``20 log10(|W|/W_u)`` on the dense grid (``nan`` if no upper bound was given)."""
        if self.upper_violation_db is None:
            return float("nan")
        return float(np.max(self.upper_violation_db))

    @property
    def n_negative(self) -> int:
        return int(np.sum(self.negative))

    @property
    def violating(self) -> np.ndarray:
        return self.violation_db > 0

    def violating_bands(self) -> list[tuple[float, float, float]]:
        """Contiguous runs of violating dense points: ``(f_start, f_stop, worst dB)`` (inf = negative)."""
        v = self.violating
        out, i = [], 0
        while i < v.size:
            if v[i]:
                j = i
                while j + 1 < v.size and v[j + 1]:
                    j += 1
                out.append((float(self.freq_hz[i]), float(self.freq_hz[j]),
                            float(np.max(self.violation_db[i: j + 1]))))
                i = j + 1
            else:
                i += 1
        return out


def check_dense(result: OverboundResult, freq_dense, lower_dense, upper0_dense=None,
                upper1_dense=None) -> DenseCheck:
    """Evaluate ``result`` on a dense grid against the lower bound ``lower_dense`` (``W_l`` there)
    and, if ``upper0_dense``/``upper1_dense`` are given, the upper bound
    ``W_u^2 = upper0 + g upper1`` at the result's ``g``.

    Raises ``TypeError`` for a ``result`` that is not an :class:`OverboundResult` and
    ``ValueError`` for a bad grid, or bounds that are not finite (a NaN would make the worst
    violation NaN and hide every band), positive (``lower_dense``, ``upper1_dense``) or
    non-negative (``upper0_dense``), or not on ``freq_dense``."""
    if not isinstance(result, OverboundResult):
        raise TypeError(f"result must be an OverboundResult from overbound(), got {type(result).__name__}")
    f = check_grid(freq_dense, Ts=result.Ts, name="freq_dense")
    Wl = check_real_array(lower_dense, "lower_dense", positive=True)
    if Wl.shape != f.shape:
        raise ValueError(f"lower_dense must have the shape of freq_dense {f.shape}, got {Wl.shape}")
    if (upper0_dense is None) != (upper1_dense is None):
        raise ValueError("give both upper0_dense and upper1_dense, or neither")
    if upper0_dense is not None:
        upper0_dense = check_real_array(upper0_dense, "upper0_dense", shape=f.shape, nonneg=True)
        upper1_dense = check_real_array(upper1_dense, "upper1_dense", shape=f.shape, positive=True)
    a, b = result.alpha(f), result.beta(f)
    neg = (a <= 0) | (b <= 0)
    mag = result.magnitude(f)
    viol = np.full(f.shape, np.inf)
    ok = ~neg
    viol[ok] = db(Wl[ok] / mag[ok])
    k = int(np.argmax(viol))
    mins = float(min(np.min(a) / np.mean(np.abs(a)), np.min(b) / np.mean(np.abs(b))))
    up = None
    if upper0_dense is not None and upper1_dense is not None:
        Wu2 = np.asarray(upper0_dense, float) + result.g * np.asarray(upper1_dense, float)
        up = np.full(f.shape, np.inf)
        up[ok] = 10 * np.log10(mag[ok] ** 2 / Wu2[ok])
    return DenseCheck(f, mag, mins, neg, viol, float(viol[k]), float(f[k]), up)


@dataclass
class RefinementResult:
    """Grid refinement history (:func:`refine_overbound`); :attr:`result` / :attr:`check` are the
    last round's.

    Attributes
    ----------
    rounds : list
        One ``(OverboundResult, DenseCheck)`` pair per round, in order.
    design_idx : list
        Sorted indices into the dense grid of the design points: those of the last round, plus
        the points its check added when the rounds ran out (``max_rounds``) before the bound held.
    """

    rounds: list
    design_idx: list

    @property
    def result(self) -> OverboundResult:
        """The last round's over-bound."""
        return self.rounds[-1][0]

    @property
    def check(self) -> DenseCheck:
        """The last round's check on the dense grid."""
        return self.rounds[-1][1]

    @property
    def converged(self) -> bool:
        """The lower bound holds on the whole dense grid (the upper bound is not part of it)."""
        return self.check.worst_violation_db <= 0


def refine_overbound(freq_dense, Ts, lower, upper0, upper1, design_idx, order, method="sdp",
                     kind="relative", max_rounds: int = 10, per_band: int = 1,
                     refine_upper: bool = False, upper_tol_db: float = 0.1,
                     **kw) -> RefinementResult:
    """Solve on ``freq_dense[design_idx]``, check on the whole dense grid, add the worst dense point
    of every violating band (``per_band`` points each), and re-solve until the lower bound holds on
    the dense grid or ``max_rounds`` rounds ran (beyond the paper). With ``refine_upper`` the
    points where ``|W|`` exceeds the upper bound by more than ``upper_tol_db`` are added as well
    (the grid LP/SDP leaves the upper bound unchecked between grid points too).

    ``lower``, ``upper0``, ``upper1`` are given on the dense grid. The previous round's ``g`` is a
    valid lower bound for the next one (more constraints), which speeds the bisection up.
    """
    f = check_grid(freq_dense, Ts=Ts, name="freq_dense")
    idx = sorted({int(i) for i in design_idx})
    if not idx or idx[0] < 0 or idx[-1] >= f.size:
        raise ValueError("design_idx must index into freq_dense")
    L, U0, U1 = (np.asarray(x, dtype=float) for x in (lower, upper0, upper1))
    rounds = []
    g_lo = None
    for _ in range(max_rounds):
        ii = np.array(idx)
        res = overbound(f[ii], Ts, L[ii], U0[ii], U1[ii], order, method=method, kind=kind,
                        g_lo=g_lo, **kw)
        chk = check_dense(res, f, L, U0, U1)
        rounds.append((res, chk))
        v = chk.violation_db.copy()
        viol = v > 0
        if refine_upper:
            uv = chk.upper_violation_db - upper_tol_db
            viol |= uv > 0
            v = np.maximum(v, uv)
        if not np.any(viol):
            break
        add = []
        i = 0
        while i < f.size:
            if viol[i]:
                j = i
                while j + 1 < f.size and viol[j + 1]:
                    j += 1
                seg = np.arange(i, j + 1)
                add += list(seg[np.argsort(-v[seg])][:per_band])
                i = j + 1
            else:
                i += 1
        new = set(idx) | {int(a) for a in add}
        if len(new) == len(idx):
            break
        idx = sorted(new)
        g_lo = res.g_lo
    return RefinementResult(rounds=rounds, design_idx=idx)
