"""Trigonometric polynomials, the positivity LMI of Theorem 1 and spectral factorisation.

Kinney, de Callafon & de Oliveira (2007), Section VI-A. A *trigonometric polynomial* (a spectrum)
of degree ``n`` is stored here as its coefficient vector ``c = [c_0, c_1, ..., c_n]`` (real), and
means

    phi(w) = c_0 + 2 * sum_{k=1..n} c_k cos(k w),     w in [-pi, pi] rad/sample   (Eq. 12, 15)

i.e. ``phi(e^{jw}) = sum_{k=-n..n} c_|k| e^{jkw}`` (Eq. 11, 14). When ``c`` is the autocorrelation
``c_k = sum_i y_i y_{i+k}`` of a real polynomial ``y``, ``phi = |y(e^{jw})|^2``.

Polynomials that come out of a spectral factorisation are **in z^-1**:
``y(z^-1) = y_0 + y_1 z^-1 + ... + y_n z^-n``, minimum phase (all roots of
``y_0 z^n + ... + y_n`` strictly inside the unit circle). The paper writes its weight in positive
powers of z; on the unit circle the two differ only by conjugation, which the spectrum does not see.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "SpectralFactorError",
    "nonpositive_ranges",
    "trig_matrix",
    "trig_eval",
    "autocorrelation",
    "theorem1_lmi",
    "trig_min_sdp",
    "theorem1_feasible",
    "spectral_factor",
    "spectral_factor_roots",
    "spectral_factor_cepstral",
    "solve_with_fallback",
]


class SpectralFactorError(ValueError):
    """The spectrum is not strictly positive on the unit circle, so no minimum-phase factor exists.

    ``w_ranges``: the intervals ``(w_start, w_stop)`` of ``[0, pi]`` (rad/sample) where the
    spectrum is <= 0 (a touching zero gives a single-point interval). Multiply by
    ``1/(2 pi Ts)`` for Hz; :meth:`~hddlib.overbound.OverboundResult.weight` reports Hz.
    """

    def __init__(self, message: str, w_ranges=()):
        super().__init__(message)
        self.w_ranges = [(float(a), float(b)) for a, b in w_ranges]


def nonpositive_ranges(c, n_grid: int = 1 << 14, touch=()) -> list[tuple[float, float]]:
    """Intervals of ``[0, pi]`` (rad/sample) where the trigonometric polynomial ``c`` is <= 0.

    Evaluated on ``n_grid + 1`` equally spaced points; ``touch`` adds the angles of roots on the
    circle (a double root touches zero without a sign change) as single-point intervals.
    ``n_grid`` must be an integer ``>= 2 len(c)`` (fewer points cannot resolve a polynomial of
    that degree: ``n_grid = 0`` would find nothing and report a positive spectrum) and at most
    ``2**26``.
    """
    from ..validation import check_int

    c = _coeffs(c)
    n_grid = check_int(n_grid, "n_grid", min_value=max(2, 2 * c.size), max_value=1 << 26)
    w = np.linspace(0.0, np.pi, int(n_grid) + 1)
    neg = trig_eval(c, w) <= 0
    out = []
    idx = np.flatnonzero(neg)
    if idx.size:
        cuts = np.flatnonzero(np.diff(idx) > 1)
        for a, b in zip(np.r_[idx[0], idx[cuts + 1]], np.r_[idx[cuts], idx[-1]]):
            out.append((float(w[a]), float(w[b])))
    for t in touch:
        t = abs(float(t))
        if not any(a - np.pi / n_grid <= t <= b + np.pi / n_grid for a, b in out):
            out.append((t, t))
    return sorted(out)


def _fmt_w(ranges) -> str:
    return ", ".join(f"{a:.4g}" if a == b else f"{a:.4g}-{b:.4g}" for a, b in ranges) + " rad/sample"


def _coeffs(c, name: str = "c") -> np.ndarray:
    c = np.asarray(c, dtype=float)
    if c.ndim != 1 or c.size < 1:
        raise ValueError(f"{name} must be a 1-D coefficient vector [c_0, ..., c_n], got shape {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError(f"{name} contains non-finite coefficients")
    return c


def trig_matrix(w, n: int) -> np.ndarray:
    """Rows ``[1, 2cos(w), ..., 2cos(n w)]`` for each normalised frequency ``w`` (rad/sample).

    ``trig_matrix(w, n) @ c`` evaluates the trigonometric polynomial ``c`` (Eq. 12) at ``w``.
    """
    from ..validation import check_int, check_real_array

    n = check_int(n, "n", min_value=0)
    w = check_real_array(w, "w", nonempty=False).ravel()
    k = np.arange(n + 1)
    M = 2.0 * np.cos(np.outer(w, k))
    M[:, 0] = 1.0
    return M


def trig_eval(c, w) -> np.ndarray:
    """Value of the trigonometric polynomial ``c`` (Eq. 12) at normalised frequencies ``w`` (rad/sample)."""
    c = _coeffs(c)
    return trig_matrix(w, c.size - 1) @ c


def autocorrelation(y) -> np.ndarray:
    """``x_k = sum_i y_i y_{i+k}``, k = 0..n (Theorem 1): the spectrum ``|y(e^{jw})|^2`` as coefficients."""
    y = _coeffs(y, "y")
    full = np.correlate(y, y, mode="full")
    return full[y.size - 1:].copy()


def theorem1_lmi(c, P):
    """The matrix of Eq. (13), ``[[P, x~], [x~^T, c_0]] - [[0, 0], [0, P]]``, ``x~ = [c_n ... c_1]^T``.

    Works for numpy arrays and for cvxpy expressions (``c`` and ``P`` may be cvxpy objects). ``P`` is
    the symmetric ``n x n`` multiplier; the matrix is ``(n+1) x (n+1)``. By Theorem 1 (the KYP /
    positive-real lemma) ``phi >= 0`` on the whole circle iff some symmetric ``P`` makes it PSD.
    """
    import cvxpy as cp

    n = P.shape[0]
    if isinstance(c, cp.Expression) or isinstance(P, cp.Expression):
        xt = cp.reshape(c[n:0:-1] if n > 0 else c[:0], (n, 1), order="F")
        c0 = cp.reshape(c[0], (1, 1), order="F")
        top = cp.bmat([[P, xt], [xt.T, c0]])
        zcol = np.zeros((1, 1))
        shift = cp.bmat([[zcol, np.zeros((1, n))], [np.zeros((n, 1)), P]])
        return top - shift
    c = np.asarray(c, dtype=float)
    xt = c[n:0:-1].reshape(n, 1)
    top = np.block([[P, xt], [xt.T, np.array([[c[0]]])]])
    shift = np.zeros((n + 1, n + 1))
    shift[1:, 1:] = P
    return top - shift


def trig_min_sdp(c, solver: str = "CLARABEL") -> float:
    """Minimum of the trigonometric polynomial ``c`` over the whole circle, by the LMI of Theorem 1.

    Solves ``max t`` s.t. the Eq. (13) matrix of ``c - t e_0`` is PSD for some symmetric ``P``: the
    largest ``t`` with ``phi(w) - t >= 0`` for all ``w`` is ``min_w phi(w)``. Raises
    ``RuntimeError`` with the solver status if the solve fails.
    """
    import cvxpy as cp

    c = _coeffs(c)
    n = c.size - 1
    if n == 0:
        return float(c[0])
    t = cp.Variable()
    P = cp.Variable((n, n), symmetric=True)
    shifted = cp.hstack([cp.reshape(c[0] - t, (1,), order="F"), c[1:]])
    M = theorem1_lmi(shifted, P)
    prob = cp.Problem(cp.Maximize(t), [(M + M.T) / 2 >> 0])
    status = solve_with_fallback(prob, solver)
    if status not in ("optimal", "optimal_inaccurate") or t.value is None:
        raise RuntimeError(f"Theorem 1 SDP failed: status {status}")
    return float(t.value)


def solve_with_fallback(prob, solver: str = "CLARABEL", fallback: str = "SCS") -> str:
    """Solve a cvxpy problem without warnings on stderr; on a solver error or a Rust panic
    (``pyo3_runtime.PanicException``, a ``BaseException``) retry with ``fallback``. Returns the
    final status string ("panic"/"solver_error" if both attempts failed). ``KeyboardInterrupt``
    and ``SystemExit`` propagate."""
    import warnings

    import cvxpy as cp

    status = "unknown"
    for s in (solver, fallback):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                prob.solve(solver=s)
            status = prob.status
        except (KeyboardInterrupt, SystemExit):
            raise
        except cp.SolverError:
            status = "solver_error"
        except BaseException as exc:  # noqa: B036 - a Rust panic is a BaseException
            if type(exc).__name__ != "PanicException":
                raise
            status = "panic"
        if status in ("optimal", "optimal_inaccurate"):
            return status
    return status


def theorem1_feasible(c, eps: float = 0.0, solver: str = "CLARABEL") -> bool:
    """``True`` iff the LMI of Theorem 1 (with margin ``eps``, Eq. 19) is feasible for ``c``.

    That is, iff ``phi(w) >= eps`` on the whole unit circle (not only on a grid). Decided from the
    optimal value of :func:`trig_min_sdp` (no reliance on an infeasibility certificate).
    """
    return trig_min_sdp(c, solver=solver) >= eps - 1e-9 * max(1.0, abs(float(np.asarray(c)[0])))


def spectral_factor_roots(c, tol: float = 1e-9) -> np.ndarray:
    """Minimum-phase factor of the spectrum ``c`` by polynomial roots.

    The roots of ``z^n phi(z)`` come in pairs ``(r, 1/r*)``; keep the ``n`` inside the unit circle,
    ``y(z^-1) = g prod(1 - r_i z^-1)`` with ``g > 0`` matching ``c_0``. Returns ``y`` (in z^-1,
    ``y[0] > 0``). Raises :class:`SpectralFactorError` if a root lies on the unit circle (within
    ``tol``), i.e. the spectrum is not strictly positive, or if ``c_0 <= 0``.
    """
    c = _coeffs(c)
    n = c.size - 1
    if c[0] <= 0:
        rng = nonpositive_ranges(c)
        raise SpectralFactorError(f"c_0 = {c[0]:.3g} <= 0: not a positive spectrum; <= 0 on "
                                  f"{_fmt_w(rng)}", rng)
    if n == 0:
        return np.array([np.sqrt(c[0])])
    # z^n phi(z) = c_n + ... + c_1 z^{n-1} + c_0 z^n + c_1 z^{n+1} + ... + c_n z^{2n} (palindromic)
    pal = np.concatenate([c[::-1], c[1:]])
    # strip negligible leading/trailing coefficients (degree drop) symmetrically
    scale = np.max(np.abs(pal))
    k = 0
    while k < n and abs(pal[k]) <= 1e-14 * scale:
        k += 1
    core = pal[k: pal.size - k]
    r = np.roots(core)
    mags = np.abs(r)
    m = n - k
    order = np.argsort(mags)
    inside = r[order[:m]]
    if m and (np.abs(mags[order[m - 1]] - 1) < tol or mags[order[m - 1]] >= 1.0):
        on = r[np.abs(mags - 1) < max(tol, 1e-6)]
        rng = nonpositive_ranges(c, touch=np.angle(on))
        raise SpectralFactorError(
            f"spectrum has a root on (or too near) the unit circle, |r| = {mags[order[m - 1]]:.12g}: "
            f"it is not strictly positive and has no minimum-phase factor; <= 0 on {_fmt_w(rng)}",
            rng)
    q = np.real(np.poly(inside)) if m else np.array([1.0])
    q = np.concatenate([q, np.zeros(k)])
    g2 = c[0] / np.sum(q**2)
    return np.sqrt(g2) * q


def spectral_factor_cepstral(c, n_fft: int = 1 << 15) -> np.ndarray:
    """Minimum-phase factor of the spectrum ``c`` by the Kolmogorov (cepstral) method.

    ``log phi`` on ``n_fft`` points, its real cepstrum folded onto non-negative quefrencies, then
    ``exp`` and an inverse FFT give the minimum-phase ``y`` (in z^-1), truncated to ``n+1`` terms.
    Independent of :func:`spectral_factor_roots`; accurate to about ``rho^(n_fft/2)``, with ``rho``
    the largest root radius. Raises :class:`SpectralFactorError` if ``phi <= 0`` somewhere on the
    FFT grid.
    """
    c = _coeffs(c)
    n = c.size - 1
    if n_fft < 4 * (n + 1):
        raise ValueError(f"n_fft must be at least 4 (n+1) = {4 * (n + 1)}, got {n_fft}")
    w = 2 * np.pi * np.arange(n_fft) / n_fft
    phi = trig_eval(c, w)
    if np.min(phi) <= 0:
        rng = nonpositive_ranges(c)
        raise SpectralFactorError(
            f"spectrum reaches {np.min(phi):.3g} <= 0 on the circle: no minimum-phase factor; "
            f"<= 0 on {_fmt_w(rng)}", rng)
    cep = np.fft.ifft(np.log(phi)).real
    h = np.zeros(n_fft)
    h[0] = cep[0] / 2
    h[1: n_fft // 2] = cep[1: n_fft // 2]
    h[n_fft // 2] = cep[n_fft // 2] / 2
    y = np.fft.ifft(np.exp(np.fft.fft(h))).real
    return y[: n + 1].copy()


def spectral_factor(c, method: str = "roots") -> np.ndarray:
    """Minimum-phase spectral factor ``y`` (in z^-1) with ``autocorrelation(y) == c``.

    ``method`` is ``"roots"`` (exact, default) or ``"cepstral"`` (Kolmogorov). Raises
    :class:`SpectralFactorError` when the spectrum is not strictly positive on the circle.
    """
    if method == "roots":
        return spectral_factor_roots(c)
    if method == "cepstral":
        return spectral_factor_cepstral(c)
    raise ValueError(f"method must be 'roots' or 'cepstral', got {method!r}")
