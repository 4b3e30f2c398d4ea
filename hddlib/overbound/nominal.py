"""Nominal FRF, nominal model and multiplicative uncertainty (Kinney et al. 2007, Section V).

* :func:`nominal_frf` — Eq. (9): at each frequency the complex ``F_nom`` with the smallest
  worst-case relative error over the population. With ``G = 1/F_nom`` the error
  ``|F_l G - 1|`` is affine in ``G`` inside a norm, so ``min_G max_l |F_l G - 1|`` is a small
  second-order-cone program per frequency; all frequencies are solved as ONE cvxpy problem
  (separable, so the sum of the per-frequency epigraph variables is minimised).
* :func:`fit_nominal_model` — a discrete-time ``P_o(z) = b(z^-1)/a(z^-1)`` fitted to ``F_nom`` by
  frequency-domain least squares (Sanathanan-Koerner iterations on the relative error), forced
  stable.
* :func:`multiplicative_uncertainty` — Eq. (10): ``delta_m = max_l |F_l/P_o - 1|``.
"""

from __future__ import annotations

import numpy as np

# hddlib.overbound.check_population is the one population check, re-exported (canonical layout (n_units, n_freq))
from ..frequency import _frf_args, _is_frf_input, as_frf_data, check_population
from ..validation import check_complex_array, check_frf, check_int, check_real, check_Ts, check_weights
from .spectral import solve_with_fallback

__all__ = [
    "OverboundError",
    "check_population",
    "nominal_frf",
    "worst_relative_error",
    "fit_nominal_model",
    "model_response",
    "multiplicative_uncertainty",
    "select_nominal_order",
    "UninformativeLinesWarning",
]


class UninformativeLinesWarning(UserWarning):
    """Some lines carry no multiplicative information: no nominal has relative error below 1."""


def _ranges_hz(freq_hz, mask) -> str:
    """``"a-b Hz, c Hz, ..."`` for the runs of ``True`` in ``mask`` (at most 6 listed)."""
    f = np.asarray(freq_hz)
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return "none"
    cuts = np.flatnonzero(np.diff(idx) > 1)
    starts, stops = np.r_[idx[0], idx[cuts + 1]], np.r_[idx[cuts], idx[-1]]
    parts = [f"{f[a]:.6g} Hz" if a == b else f"{f[a]:.6g}-{f[b]:.6g} Hz"
             for a, b in zip(starts, stops)]
    more = f" and {len(parts) - 6} more" if len(parts) > 6 else ""
    return ", ".join(parts[:6]) + more


class OverboundError(RuntimeError):
    """A solve failed or was infeasible. ``status`` holds the solver status (a string)."""

    def __init__(self, message: str, status: str = "unknown"):
        super().__init__(f"{message} (solver status: {status})")
        self.status = status


def nominal_frf(freq_hz, frf=None, solver: str = "CLARABEL", return_mask: bool = False,
                tol: float = 1e-3):
    """Eq. (9): nominal FRF minimising the worst-case relative error at every frequency.

    Parameters
    ----------
    freq_hz : ndarray, shape (N,)
        The frequency grid, Hz. Or the population itself, with ``frf`` left out: an
        :class:`~hddlib.frequency.FRFData`, a SISO ``control.FrequencyResponseData`` or a list
        of them, one per unit (:func:`hddlib.frequency.as_frf_data`).
    frf : ndarray, shape (p, N)
        The complex population ``F_l(w_k)``: one row per unit.
    solver : str
        The cvxpy solver tried first (default ``"CLARABEL"``; SCS is the fallback).
    return_mask : bool
        Also return the mask of uninformative lines (see Notes).
    tol : float
        A line is uninformative when the optimal ``delta_f`` is above ``1 - tol``.

    Returns
    -------
    F_nom : ndarray, shape (N,)
        The nominal FRF (complex).
    delta_f : ndarray, shape (N,)
        Its worst-case relative error ``delta_f(w_k) = max_l |F_l/F_nom - 1|``.
    uninformative : ndarray of bool, shape (N,)
        Only with ``return_mask=True``: the uninformative lines.

    Raises
    ------
    OverboundError
        With the solver status, when both Clarabel and SCS fail.

    Warns
    -----
    UninformativeLinesWarning
        Names the frequency ranges of the uninformative lines, if any.

    Notes
    -----
    Uninformative lines: where the units' responses surround the origin (e.g. a mode whose
    frequency spreads widely), the best ``G = 1/F_nom`` is 0 and the optimum is
    ``delta_f = 1``: no nominal describes the units multiplicatively there, and ``1/G`` would
    be an absurd magnitude. At those lines ``F_nom`` is the average of the units instead (a
    finite, representative value; its ``delta_f`` is reported, and is >= 1), and an
    :class:`UninformativeLinesWarning` names their frequency ranges: drop them from the design
    band, or describe the units there with an additive rather than a multiplicative set.

    Convex reformulation: ``G_k = 1/F_nom(w_k)`` and ``min sum_k t_k`` s.t.
    ``|F_l(w_k) G_k - 1| <= t_k`` for all ``l, k`` — ``p N`` three-dimensional second-order cones,
    one cvxpy problem. ``G_k`` is scaled by the median ``|F_l(w_k)|`` so all variables are O(1).
    A Clarabel failure or panic is retried with SCS (:func:`~.spectral.solve_with_fallback`).
    """
    import cvxpy as cp

    freq_hz, frf, _ = _frf_args(freq_hz, frf, None, name="freq_hz", response_name="frf")
    _, F = check_population(freq_hz, frf)
    p, N = F.shape
    m = np.median(np.abs(F), axis=0)
    Fs = F / m  # O(1); the variable H = m G is O(1) too
    gr, gi = cp.Variable(N), cp.Variable(N)
    t = cp.Variable(N)
    fr, fi = Fs.real.ravel(), Fs.imag.ravel()
    idx = np.tile(np.arange(N), p)
    re = cp.multiply(fr, gr[idx]) - cp.multiply(fi, gi[idx]) - 1.0
    im = cp.multiply(fr, gi[idx]) + cp.multiply(fi, gr[idx])
    cons = [cp.SOC(t[idx], cp.vstack([re, im]), axis=0)]
    prob = cp.Problem(cp.Minimize(cp.sum(t)), cons)
    status = solve_with_fallback(prob, solver)
    if status not in ("optimal", "optimal_inaccurate") or gr.value is None:
        raise OverboundError("nominal FRF SOCP (Eq. 9) failed", status)
    H = gr.value + 1j * gi.value
    t_opt = np.max(np.abs(Fs * H[None, :] - 1.0), axis=0)
    bad = (t_opt > 1.0 - tol) | (np.abs(H) < 1e-6)
    F_nom = np.where(bad, F.mean(axis=0), m / np.where(bad, 1.0, H))
    if np.any(bad):
        import warnings

        warnings.warn(
            f"nominal_frf: at {int(bad.sum())} of {N} lines no nominal has a worst-case relative "
            f"error below 1 (the units surround the origin): {_ranges_hz(freq_hz, bad)}; the "
            "average of the units is returned there. Leave these lines out of the design band.",
            UninformativeLinesWarning, stacklevel=2)
    df = worst_relative_error(F, F_nom)
    return (F_nom, df, bad) if return_mask else (F_nom, df)


def _same_grid_values(frf, reference, name: str):
    """The values of ``frf`` and ``reference`` (:func:`worst_relative_error`), FRF data among them
    unpacked by :func:`~hddlib.frequency.as_frf_data`; raw arrays come back unchanged."""
    grids = []
    if _is_frf_input(frf):
        d = as_frf_data(frf, name="frf")
        frf = d.response
        grids.append(("frf", d.freq_hz))
    if _is_frf_input(reference):
        d = as_frf_data(reference, name=name, single=True)
        reference = d.response
        grids.append((name, d.freq_hz))
    if len(grids) == 2:
        (_, f0), (_, f1) = grids
        if f0.shape != f1.shape or not np.allclose(f0, f1, rtol=1e-12, atol=0):
            raise ValueError(f"{name} is on another frequency grid than frf ({f1.size} and {f0.size} lines): "
                             "evaluate both on one grid")
    return frf, reference


def worst_relative_error(frf, reference, name: str = "reference") -> np.ndarray:
    """``max_l |F_l / reference - 1|`` per frequency (Eqs. 9 and 10).

    ``frf``: complex ``(n_freq,)`` or ``(n_units, n_freq)``; ``reference``: complex ``(n_freq,)``,
    non-zero. Either may be FRF data with its grid instead, an :class:`~hddlib.frequency.FRFData`
    or a SISO ``control.FrequencyResponseData`` (a list of them for the units of ``frf``,
    :func:`hddlib.frequency.as_frf_data`); when both carry a grid, it must be the same. Raises
    ``TypeError`` for real (magnitude-only) data and ``ValueError`` for non-finite values, a zero
    reference or mismatched grids.
    """
    frf, reference = _same_grid_values(frf, reference, name)
    F = np.atleast_2d(check_complex_array(frf, "frf", ndim=(1, 2), require_complex=True))
    P = check_complex_array(reference, name, require_complex=True, nonzero=True)
    if P.shape != F.shape[-1:]:
        raise ValueError(f"{name} must have shape {F.shape[-1:]} (the FRF grid), got {P.shape}")
    return np.max(np.abs(F / P[None, :] - 1.0), axis=0)


def _zinv_matrix(freq_hz, Ts, n):
    w = 2 * np.pi * np.asarray(freq_hz) * Ts
    return np.exp(-1j * np.outer(w, np.arange(n + 1)))  # columns z^-k on the circle


def model_response(num, den, freq_hz, Ts) -> np.ndarray:
    """``b(z^-1)/a(z^-1)`` at ``z = e^{j 2 pi f Ts}``; ``num``/``den`` are coefficients in z^-1.

    A thin wrapper of :func:`hddlib.lti.polyval_zinv` (Horner's rule, the package's one
    polynomial evaluator); no pole test (:func:`hddlib.youla.zinv_response` has one, and
    :func:`hddlib.frequency.evaluate` evaluates the fitted ``control.TransferFunction``)."""
    from ..lti import polyval_zinv

    num, den = np.atleast_1d(num), np.atleast_1d(den)
    if den.size == 0 or den[0] == 0:
        raise ValueError("den must start with a nonzero constant term (coefficients in z^-1, den[0] the z^0 one): a "
                         "zero den[0] makes the model non-causal")
    return polyval_zinv(num, freq_hz, Ts) / polyval_zinv(den, freq_hz, Ts)


def _stabilise(den, max_radius):
    r = np.roots(den)
    mag = np.abs(r)
    bad = mag >= 1.0
    r[bad] = 1.0 / np.conj(r[bad])
    mag = np.abs(r)
    slow = mag > max_radius
    r[slow] = r[slow] / mag[slow] * max_radius
    return np.real(np.poly(r)) * den[0], int(np.sum(bad | slow))


#: A Sanathanan-Koerner fit counts as converged when the last iteration changed the denominator's
#: response on the grid by at most this (relative). Measured on the Kinney chapter's population:
#: orders 4-14 settle at 1e-10 to 2e-8 (the rounding floor of the least-squares solves, different
#: on each BLAS kernel), orders 16-20 cycle with changes of 1e-3 to 1 and never settle.
SK_CONVERGED = 1e-6


def fit_nominal_model(freq_hz, F_nom=None, Ts: float | None = None, order: int | None = None, n_iter: int = 30,
                      relative_degree: int = 0, weight=None, max_pole_radius: float = 0.999,
                      dc_zeros: int = 0, return_info: bool = False):
    """Frequency-domain least-squares fit of a stable discrete-time nominal model ``P_o``.

    ``P_o(z) = (b_d z^-d + ... + b_n z^-n) / (1 + a_1 z^-1 + ... + a_n z^-n)`` (polynomials in
    z^-1, ``d = relative_degree``), fitted to ``F_nom`` on ``freq_hz`` (Hz) with sampling time
    ``Ts`` (s) by Sanathanan-Koerner iterations that minimise the *relative* error
    ``sum_k w_k |P_o(w_k)/F_nom(w_k) - 1|^2`` (default ``w_k = 1``). Unstable poles of the
    result are reflected into the unit disc, poles of radius above ``max_pole_radius`` are pulled
    in radially to it (a resonance at the edge of the band is otherwise fitted by an undamped pole
    on the unit circle), and the numerator is re-fitted. Returns a
    ``control.TransferFunction`` with ``dt=Ts`` (coefficients in z, same degree, hence equal to the
    z^-1 form). Raises ``ValueError`` for ``order < 1``, ``relative_degree`` outside
    ``[0, order]`` (a negative one would wrap the coefficient index), or bad data; ``TypeError``
    for real (magnitude-only) ``F_nom``.

    ``dc_zeros = m`` prescribes ``m`` zeros at ``z = 1``: the numerator is
    ``(1 - z^-1)^m b~(z^-1)`` with ``b~`` of degree ``order - m``. Use it for a plant known to
    have no DC gain, such as the PZT path measured with the VCM held by a PD loop (``m = 2``):
    the data then say nothing below the first line, the physics does. Requires
    ``relative_degree + dc_zeros <= order``.

    With ``return_info=True`` returns ``(P_o, info)``, ``info`` a dict with ``iterations`` and
    ``converged``: whether the iteration reached its fixed point, i.e. the coefficients stopped
    changing (relative 1e-10), or the denominator's response on the grid changed by at most
    :data:`SK_CONVERGED` (relative) in the last of the ``n_iter`` Sanathanan-Koerner iterations. A fit that did not converge is the last iterate of a cycle, not
    a solution the data determine: its coefficients (and every figure drawn from it) depend on the
    rounding of the least-squares solves, so they differ between machines and BLAS kernels.

    ``freq_hz`` may be the nominal FRF itself, with ``F_nom`` and ``Ts`` left out: an
    :class:`~hddlib.frequency.FRFData` of one unit with its ``Ts`` or a SISO
    ``control.FrequencyResponseData`` with a stated sampling time
    (:func:`hddlib.frequency.as_frf_data`); give ``order`` by keyword then,
    ``fit_nominal_model(nominal, order=10)``.
    """
    import control

    freq_hz, F_nom, Ts = _frf_args(freq_hz, F_nom, Ts, name="freq_hz", response_name="F_nom", single=True,
                                   require_Ts=True)
    order = check_int(order, "order", min_value=1)
    relative_degree = check_int(relative_degree, "relative_degree", min_value=0, max_value=order)
    n_iter = check_int(n_iter, "n_iter", min_value=1)
    max_pole_radius = check_real(max_pole_radius, "max_pole_radius", lo=0.0, hi=1.0, lo_open=True,
                                 hi_open=True)
    dc_zeros = check_int(dc_zeros, "dc_zeros", min_value=0)
    Ts = check_Ts(Ts)
    if int(dc_zeros) != dc_zeros or dc_zeros < 0 or relative_degree + dc_zeros > order:
        raise ValueError(f"dc_zeros must be an integer in [0, order - relative_degree] = "
                         f"[0, {order - relative_degree}], got {dc_zeros!r}")
    dc_zeros = int(dc_zeros)
    f, F = check_frf(freq_hz, F_nom, Ts, "F_nom", layout="single", nonzero=True)
    if 2 * order + 1 - relative_degree > 2 * f.size:
        raise ValueError(f"order {order} needs more than {f.size} frequencies; use a lower order")
    wts = np.ones(f.size) if weight is None else check_weights(weight, "weight", f.size)
    Z = _zinv_matrix(f, Ts, order)
    nb = np.arange(relative_degree, order + 1 - dc_zeros)
    fac = np.atleast_1d(np.poly(np.ones(dc_zeros)))  # (1 - z^-1)^m, in z^-1
    Zb = (Z[:, : fac.size] @ fac)[:, None] * Z[:, nb]
    den = np.concatenate([[1.0], np.zeros(order)])
    converged, it = False, 0
    for it in range(1, n_iter + 1):  # noqa: B007 - the count is reported
        aprev = Z @ den
        s = np.sqrt(wts) / np.abs(aprev) / np.abs(F)
        # residual b(z) - F a(z) with a_0 = 1:  [Z_b, -F Z_a1] x = F
        M = np.hstack([Zb, -F[:, None] * Z[:, 1:]]) * s[:, None]
        rhs = F * s
        Mr = np.vstack([M.real, M.imag])
        rr = np.concatenate([rhs.real, rhs.imag])
        cn = np.linalg.norm(Mr, axis=0)
        cn[cn == 0] = 1.0
        x, *_ = np.linalg.lstsq(Mr / cn, rr, rcond=None)
        x = x / cn
        new_den = np.concatenate([[1.0], x[nb.size:]])
        a_new = Z @ new_den
        change = float(np.max(np.abs(a_new - aprev) / np.abs(a_new)))
        if np.allclose(new_den, den, rtol=1e-10, atol=1e-12):
            den, converged = new_den, True
            break
        converged = change <= SK_CONVERGED
        den = new_den
    den, _ = _stabilise(den, max_pole_radius)
    # numerator for the (stable) denominator: linear least squares on the relative error
    a = Z @ den
    s = np.sqrt(wts) / np.abs(F)
    M = (Zb / a[:, None]) * s[:, None]
    rhs = F * s
    Mr = np.vstack([M.real, M.imag])
    rr = np.concatenate([rhs.real, rhs.imag])
    xb, *_ = np.linalg.lstsq(Mr, rr, rcond=None)
    bt = np.zeros(order + 1 - dc_zeros)
    bt[nb] = xb
    num = np.convolve(fac, bt)
    P = control.TransferFunction(num, den, Ts)
    return (P, {"iterations": it, "converged": converged}) if return_info else P


def multiplicative_uncertainty(frf, P_o_response) -> np.ndarray:
    """Eq. (10): the multiplicative uncertainty ``delta_m(w_k) = max_l |(F_l - P_o)/P_o|``.

    Parameters
    ----------
    frf : ndarray, shape (p, N) or (N,)
        The complex population ``F_l(w_k)`` (one row per unit); or an
        :class:`~hddlib.frequency.FRFData`, a SISO ``control.FrequencyResponseData`` or a list of
        them (one per unit, :func:`hddlib.frequency.as_frf_data`).
    P_o_response : ndarray, shape (N,)
        The complex response of the nominal on the same grid: the fitted model evaluated there,
        ``hddlib.frequency.evaluate(P_o, freq_hz)`` (the paper's Eq. 10), or the nominal FRF
        ``F_nom`` of :func:`nominal_frf` itself (then ``delta_m`` is its ``delta_f``, before
        any model is fitted). Non-zero. One unit of FRF data (FRFData or FRD) is accepted too;
        when ``frf`` is FRF data as well, the two grids must be the same.

    Returns
    -------
    ndarray, shape (N,)
        ``delta_m`` at every line; a weight ``W`` with ``|W| >= delta_m`` covers the units.

    Raises
    ------
    TypeError
        Real (magnitude-only) data.
    ValueError
        Non-finite values, a zero response, or mismatched grids.

    Examples
    --------
    >>> import numpy as np
    >>> frf = np.array([[1.0 + 0j, 2.0], [1.2, 2.2]])
    >>> np.round(multiplicative_uncertainty(frf, np.array([1.1 + 0j, 2.1])), 4)
    array([0.0909, 0.0476])
    """
    return worst_relative_error(frf, P_o_response, "P_o_response")


def select_nominal_order(freq_hz, F_nom=None, Ts: float | None = None, freq_check=None, frf_check=None,
                         orders=range(4, 21, 2),
                         tol_median: float = 0.05, **fit_kw):
    """Choose the order of the nominal model ``P_o`` from the relative error of the units.

    For each order in ``orders`` fit ``P_o`` to ``F_nom`` on ``freq_hz`` with
    :func:`fit_nominal_model` (keywords ``fit_kw``, e.g. ``dc_zeros=2``), and compute
    ``delta_m`` (Eq. 10) of the population ``frf_check`` ``(p, M)`` on ``freq_check`` (Hz; every
    measured line, not only the fitting grid). The maximum of ``delta_m`` is set by the
    unit-to-unit spread at the resonances and hardly depends on the order, so the rule uses the
    median: the **smallest** order whose median ``delta_m`` is within ``tol_median`` (relative) of
    the best median over ``orders``.

    Only orders whose Sanathanan-Koerner iteration converged compete (``fit_nominal_model(...,
    return_info=True)``): a fit that cycles is not determined by the data, and its figures change
    with the rounding of the machine. When no order converged, every order competes.

    Returns ``(order, P_o, rows)`` with one row per order: ``(order, max |P_o/F_nom - 1|,
    median delta_m, max delta_m, max pole radius of P_o, converged)``. Raises ``ValueError`` for
    an empty ``orders``, a negative ``tol_median`` or mismatched shapes.

    FRF data may be given as objects instead (:func:`hddlib.frequency.as_frf_data`): the nominal
    FRF as an :class:`~hddlib.frequency.FRFData` (one unit, with its ``Ts``) or a SISO
    ``control.FrequencyResponseData`` in ``freq_hz`` (``F_nom`` and ``Ts`` left out), and the
    population as an FRFData, an FRD or a list of FRDs in ``freq_check`` (``frf_check`` left
    out; a sampling time it states must be the nominal's): e.g.
    ``select_nominal_order(nominal, freq_check=population, orders=(4, 6, 8))``.
    """
    from ..frequency import evaluate

    freq_hz, F_nom, Ts = _frf_args(freq_hz, F_nom, Ts, name="freq_hz", response_name="F_nom", single=True,
                                   require_Ts=True)
    if _is_frf_input(freq_check):
        chk = as_frf_data(freq_check, frf_check, name="freq_check", response_name="frf_check")
        if chk.Ts is not None and Ts is not None and not np.isclose(chk.Ts, check_Ts(Ts), rtol=1e-9, atol=0):
            raise ValueError(f"freq_check has Ts={chk.Ts!r} s but the nominal FRF Ts={Ts!r} s: check the "
                             "population at the sampling time of the nominal")
        freq_check, frf_check = chk.freq_hz, chk.response

    orders = [int(n) for n in orders]
    if not orders:
        raise ValueError("orders must hold at least one model order")
    if not (np.isfinite(tol_median) and tol_median >= 0):
        raise ValueError(f"tol_median must be a non-negative number, got {tol_median!r}")
    fck, Fck = check_population(freq_check, frf_check, Ts=Ts, name="frf_check")
    Fn = np.asarray(F_nom, dtype=complex)
    rows, models = [], {}
    for n in orders:
        P, info = fit_nominal_model(freq_hz, Fn, Ts, n, return_info=True, **fit_kw)
        dm = multiplicative_uncertainty(Fck, evaluate(P, fck))
        rows.append((n, float(np.max(np.abs(evaluate(P, freq_hz) / Fn - 1))),
                     float(np.median(dm)), float(np.max(dm)),
                     float(np.max(np.abs(P.poles()))), bool(info["converged"])))
        models[n] = P
    pool = [r for r in rows if r[5]] or rows
    best = min(r[2] for r in pool)
    n_sel = next(r[0] for r in pool if r[2] <= best * (1 + tol_median))
    return n_sel, models[n_sel], rows
