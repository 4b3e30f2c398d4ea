"""Frequency grids, FRF containers and frequency-response evaluation.

Conventions used across ``hddlib`` (see the book's introduction):

* frequencies at the public surface are in **Hz**; angular frequency only inside functions;
* a discrete-time object always carries its sampling time ``Ts`` in seconds;
* FRF arrays are complex ``numpy`` arrays whose **last axis is frequency**.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np

from .validation import check_complex_array, check_grid, check_int, check_real, check_Ts

__all__ = [
    "FRFData",
    "linear_grid",
    "log_grid",
    "evaluate",
    "check_grid",
    "check_Ts",
    "db",
    "hinf_norm_grid",
    "h2_norm_grid",
]


def db(x: Any) -> np.ndarray:
    """Magnitude in decibels, ``20 log10 |x|`` (zeros map to ``-inf`` without a warning)."""
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(np.abs(np.asarray(x)))


def _grid_ends(f_min: Any, f_max: Any, positive: bool) -> tuple[float, float]:
    lo = check_real(f_min, "f_min", lo=0.0, lo_open=positive, unit="Hz")
    hi = check_real(f_max, "f_max", lo=0.0, lo_open=True, unit="Hz")
    if not lo < hi:
        raise ValueError(f"need f_min < f_max, got f_min={f_min!r}, f_max={f_max!r} (Hz)")
    return lo, hi


def linear_grid(f_min: float, f_max: float, n: int) -> np.ndarray:
    """``n`` linearly spaced frequencies from ``f_min`` to ``f_max`` Hz (inclusive).

    Raises ``TypeError``/``ValueError`` unless ``0 <= f_min < f_max`` are finite and ``n`` is an
    integer ``>= 1``.

    Examples
    --------
    >>> linear_grid(0.0, 100.0, 3).tolist()
    [0.0, 50.0, 100.0]
    """
    lo, hi = _grid_ends(f_min, f_max, positive=False)
    return np.linspace(lo, hi, check_int(n, "n", min_value=1))


def log_grid(f_min: float, f_max: float, n: int) -> np.ndarray:
    """``n`` logarithmically spaced frequencies from ``f_min`` to ``f_max`` Hz (inclusive).

    Raises ``TypeError``/``ValueError`` unless ``0 < f_min < f_max`` are finite and ``n`` is an
    integer ``>= 1``.

    Examples
    --------
    >>> log_grid(10.0, 1000.0, 3).tolist()
    [10.0, 100.0, 1000.0]
    """
    lo, hi = _grid_ends(f_min, f_max, positive=True)
    return np.geomspace(lo, hi, check_int(n, "n", min_value=1))


#: A grid point ``p`` is taken as a pole of ``A`` when ``|p - lambda| <= POLE_RTOL max(|p|, |lambda|)
#: + 16 eps ||A||`` (balanced ``A``) for a computed eigenvalue ``lambda``, or for the mean of a cluster
#: of eigenvalues within ``1e-6`` relative of each other (a defective pole such as a rigid-body double
#: pole at ``z = 1`` is computed as a pair split by ``~sqrt(eps)``; its mean is accurate). A damping
#: ratio below about 1e-12 is an undamped pole to this test; a lightly damped mode beside the grid is
#: not caught.
POLE_RTOL: float = 1e-12


def _poles_on_grid(lam: np.ndarray, pts: np.ndarray, norm_A: float, chunk: int = 4096) -> np.ndarray:
    """Boolean mask of the points that are a pole (an eigenvalue in ``lam``) to working accuracy."""
    lam = np.asarray(lam, complex).ravel()
    hit = np.zeros(pts.size, bool)
    if lam.size == 0:
        return hit
    absl = np.abs(lam)
    dl = np.abs(lam[:, None] - lam[None, :])
    near = dl <= 1e-6 * np.maximum(absl[:, None], absl[None, :]) + 1e3 * np.finfo(float).eps * norm_A
    cand = np.concatenate([lam, (near @ lam) / near.sum(axis=1)])  # eigenvalues and cluster means
    absc = np.abs(cand)
    atol = 16 * np.finfo(float).eps * norm_A
    for i0 in range(0, pts.size, chunk):
        pc = pts[i0:i0 + chunk]
        d = np.abs(pc[:, None] - cand[None, :])
        hit[i0:i0 + pc.size] = np.any(d <= POLE_RTOL * np.maximum(np.abs(pc)[:, None], absc[None, :]) + atol, axis=1)
    return hit


def _ss_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                 pts: np.ndarray, chunk: int = 4096, pole_hits: bool = False):
    """``C (p I - A)^-1 B + D`` at every point ``p``, accurate for badly scaled ``A``.

    With ``pole_hits=True`` returns ``(response, hit)``: ``hit`` (bool, one per point) marks the
    points that are poles to working accuracy (see :data:`POLE_RTOL`) or where the response is
    not finite. The response itself is the same either way.

    The system matrix ``[[A, B], [C, 0]]`` is first balanced (``scipy.linalg.matrix_balance``
    without permutation: a diagonal similarity of the state by powers of 2, exact in floating
    point, as MATLAB's ``ssbal``) so that ``A``, ``B`` and ``C`` have comparable row and column
    norms. Then one complex Schur form ``A = Q T Q^H`` (backward stable, and exact in structure
    for a defective ``A`` such as a rigid-body double pole) serves every point: ``(p I - T) x =
    Q^H B`` is a triangular solve, vectorised over the points (``O(n^2)`` per point), with two
    steps of iterative refinement against the balanced ``A``. This is the one state-space evaluator of the package; the dense-grid
    helpers of the hardware, data-driven and figure modules call it.
    """
    import scipy.linalg as sla

    n = A.shape[0]
    p_out, m_in = C.shape[0], B.shape[1]
    k = n + max(p_out, m_in)  # pad to a square system matrix [[A, B], [C, 0]]
    M0 = np.zeros((k, k))
    M0[:n, :n], M0[:n, n:n + m_in], M0[n:n + p_out, :n] = A, B, C
    _, (scale, _) = sla.matrix_balance(M0, permute=False, separate=True)
    t = scale[:n]
    # x = diag(t) xb: A -> A t / t', B -> B / t, C -> C t (powers of two: exact)
    Ab, Bb, Cb = A * t[None, :] / t[:, None], B / t[:, None], C * t[None, :]
    T, Q = sla.schur(Ab.astype(complex), output="complex")
    Bq = Q.conj().T @ Bb.astype(complex)  # (n, m)
    dT = np.diag(T)
    out = np.empty((p_out, m_in, pts.size), dtype=complex)

    bs = 16  # block size of the back substitution

    def tri_solve(rhs, pc):  # (p I - T) x = rhs, rhs (n, m, F)
        # x_i = (rhs_i + sum_{j>i} T_ij x_j) / (p - T_ii), by blocks of rows from the bottom: the
        # coupling to the rows below a block is one matrix product over every point (BLAS); only
        # the rows inside a block are solved one after the other. (Row by row, the products were
        # einsum calls over the grid: 17,500 of them, 16 s, for a 96-state loop on 20,001 lines.)
        mF = rhs.shape[1] * rhs.shape[2]
        X = np.empty((n, mF), dtype=complex)
        R = rhs.reshape(n, mF)
        den = np.broadcast_to((pc[None, :] - dT[:, None])[:, None, :], (n, rhs.shape[1], pc.size)).reshape(n, mF)
        for hi in range(n, 0, -bs):
            lo = max(0, hi - bs)
            acc = R[lo:hi] + T[lo:hi, hi:] @ X[hi:] if hi < n else R[lo:hi].copy()
            for i in range(hi - 1, lo - 1, -1):
                a = acc[i - lo]
                if i + 1 < hi:
                    a = a + T[i, i + 1:hi] @ X[i + 1:hi]
                X[i] = a / den[i]
        return X.reshape(rhs.shape)

    def mul(M, v):  # M (a, b) times v (b, m, F)
        return (M @ v.reshape(v.shape[0], -1)).reshape(M.shape[0], *v.shape[1:])

    Qh = Q.conj().T
    Abc, Cbc = Ab.astype(complex), Cb.astype(complex)
    if pole_hits:
        hit = _poles_on_grid(dT, pts, float(np.linalg.norm(Ab)), chunk)
    for i0 in range(0, pts.size, chunk):
        pc = pts[i0:i0 + chunk]
        rhs = np.broadcast_to(Bq[:, :, None], (n, m_in, pc.size))
        x = mul(Q, tri_solve(rhs, pc))  # state coordinates (balanced)
        for _ in range(2):  # refinement against the balanced A itself: r = B - (p I - A) x
            r = Bb[:, :, None] - (pc[None, None, :] * x - mul(Abc, x))
            x = x + mul(Q, tri_solve(mul(Qh, r), pc))
        out[:, :, i0:i0 + pc.size] = mul(Cbc, x) + D[:, :, None]
        if pole_hits:
            hit[i0:i0 + pc.size] |= ~np.all(np.isfinite(out[:, :, i0:i0 + pc.size]), axis=(0, 1))
    return (out, hit) if pole_hits else out


def _raise_pole_on_grid(hit: np.ndarray, freq_hz: np.ndarray, pts: np.ndarray, discrete: bool,
                        name: str = "sys") -> None:
    """``ValueError`` naming the first grid frequency flagged in ``hit`` (a pole on the grid)."""
    if not np.any(hit):
        return
    idx = np.flatnonzero(hit)
    k = int(idx[0])
    var = "z" if discrete else "s"
    more = f" (and {idx.size - 1} more frequencies)" if idx.size > 1 else ""
    raise ValueError(
        f"{name} has a pole on the grid: freq_hz[{k}] = {freq_hz[k]:.6g} Hz ({var} = {complex(pts[k]):.6g}) "
        f"is a pole of {name} to working accuracy{more}, where its response is infinite (or undefined, for a "
        "pole cancelled by a zero); drop that frequency from freq_hz or move the grid off the pole"
    )


def evaluate(sys: Any, freq_hz: Any) -> np.ndarray:
    """Frequency response of a python-control LTI system on a grid in Hz.

    Parameters
    ----------
    sys : control.LTI
        ``StateSpace``, ``TransferFunction`` or any python-control LTI object; a discrete system
        must carry a numeric sampling time.
    freq_hz : array_like
        Strictly increasing frequencies in Hz, ``>= 0``, below the Nyquist frequency
        ``1/(2 Ts)`` for a discrete system.

    Returns
    -------
    numpy.ndarray
        Complex, ``(n_freq,)`` for a SISO system and ``(n_out, n_in, n_freq)`` otherwise.
        Continuous systems are evaluated at ``s = j 2 pi f``, discrete ones at
        ``z = exp(j 2 pi f Ts)``.

    Raises
    ------
    TypeError
        ``sys`` is not a python-control LTI object.
    ValueError
        A bad grid, a frequency at or above Nyquist, ``dt=True``, non-finite system
        matrices, or a grid frequency that is a pole of ``sys`` (to working accuracy for a
        state-space model, see :data:`POLE_RTOL`; an infinite or undefined response otherwise):
        the message names the frequency.

    Notes
    -----
    State-space models are balanced (diagonal similarity) and put in Hessenberg form before the
    solves, so badly scaled models (cond(A) ~ 1e22, e.g. a VCM in tracks/A with a Pade delay)
    are evaluated to near machine accuracy instead of only warning.

    Examples
    --------
    >>> import control
    >>> G = control.ss(-1.0, 1.0, 1.0, 0.0)           # 1/(s + 1)
    >>> H = evaluate(G, [0.0])
    >>> float(abs(H[0]))
    1.0
    """
    if not isinstance(sys, control.LTI):
        raise TypeError(f"sys must be a python-control LTI system, got {type(sys).__name__}")
    Ts = sys.dt if control.isdtime(sys, strict=True) else None
    if Ts is True:
        raise ValueError("sys has an unspecified sampling time (dt=True); give it a numeric Ts")
    f = check_grid(freq_hz, Ts=Ts)
    w = 2 * np.pi * f
    pts = np.exp(1j * w * Ts) if Ts else 1j * w
    if isinstance(sys, control.StateSpace):
        A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
        for nm, m in zip("ABCD", (A, B, C, D)):
            if not np.all(np.isfinite(m)):
                raise ValueError(f"sys.{nm} contains non-finite values; the model is not usable")
        n = A.shape[0]
        if n == 0:
            out = np.empty((C.shape[0], B.shape[1], f.size), dtype=complex)
            out[:] = D[:, :, None]
        else:
            out, hit = _ss_response(A, B, C, D, pts, pole_hits=True)
            _raise_pole_on_grid(hit, f, pts, bool(Ts))
    else:
        out = np.asarray(sys(pts), dtype=complex)
        if out.ndim == 1:
            out = out[None, None, :]
        _raise_pole_on_grid(~np.all(np.isfinite(out), axis=(0, 1)), f, pts, bool(Ts))
    return out[0, 0] if out.shape[:2] == (1, 1) else out


@dataclass(frozen=True)
class FRFData:
    """Frequency-response data with its provenance.

    Attributes
    ----------
    freq_hz : (n_freq,) array, strictly increasing, Hz.
    response : complex array, ``(n_freq,)`` for one unit or ``(n_units, n_freq)`` for a population.
    Ts : sampling time of the experiment in seconds (``None`` for analytic, continuous data).
    coherence : real array shaped like ``response`` (0..1) or ``None``.
    meta : free-form metadata: excitation, averages, seed, units, ...
    """

    freq_hz: np.ndarray
    response: np.ndarray
    Ts: float | None = None
    coherence: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        Ts = None if self.Ts is None else check_Ts(self.Ts)
        f = check_grid(self.freq_hz, Ts=Ts)
        r = check_complex_array(self.response, "response", finite=False)
        if r.ndim not in (1, 2) or r.shape[-1] != f.size:
            raise ValueError(
                f"response must have shape (n_freq,) or (n_units, n_freq) with n_freq={f.size}, "
                f"got {r.shape}"
            )
        if not np.all(np.isfinite(r)):
            at = np.argwhere(~np.isfinite(r))[0]
            where = (f"unit {at[0]}, index {at[1]}" if r.ndim == 2 else f"index {at[0]}") + f" ({f[at[-1]]:.6g} Hz)"
            raise ValueError(f"response contains non-finite values (NaN/inf), the first at {where}; drop or "
                             "re-measure those points")
        if self.coherence is not None:
            from .validation import check_coherence

            object.__setattr__(self, "coherence", check_coherence(self.coherence, r.shape))
        if not isinstance(self.meta, dict):
            raise TypeError(f"meta must be a dict, got {type(self.meta).__name__}")
        object.__setattr__(self, "Ts", Ts)
        object.__setattr__(self, "freq_hz", f)
        object.__setattr__(self, "response", r)

    @property
    def n_units(self) -> int:
        return 1 if self.response.ndim == 1 else self.response.shape[0]

    def unit(self, i: int) -> FRFData:
        """The ``i``-th unit of a population as single-unit ``FRFData``."""
        if self.response.ndim == 1:
            if i != 0:
                raise IndexError("single-unit FRFData has only unit 0")
            return self
        coh = None if self.coherence is None else self.coherence[i]
        return FRFData(self.freq_hz, self.response[i], self.Ts, coh, dict(self.meta, unit=i))

    def to_frd(self, i: int = 0) -> control.FrequencyResponseData:
        """``control.FrequencyResponseData`` of unit ``i`` (angular frequency in rad/s)."""
        r = self.unit(i).response
        kw = {"dt": self.Ts} if self.Ts else {}
        return control.FrequencyResponseData(r, 2 * np.pi * self.freq_hz, **kw)


def hinf_norm_grid(H: Any) -> float:
    """Peak magnitude of a SISO response sampled on a grid (a lower bound of the H-infinity norm).

    Raises ``ValueError`` for an empty or non-finite ``H`` (a NaN would otherwise be silently
    skipped or returned).

    Examples
    --------
    >>> hinf_norm_grid([1.0, -3.0j, 2.0])
    3.0
    """
    h = check_complex_array(H, "H")
    return float(np.max(np.abs(h)))


def h2_norm_grid(H: Any, freq_hz: Any, Ts: float) -> float:
    """H2 norm of a discrete-time SISO response from samples on ``[0, Nyquist)``.

    Trapezoidal rule for ``sqrt( (1/pi) \\int_0^pi |H(e^{jw})|^2 dw )``; accurate only when the grid
    resolves the response and spans the band where it matters.

    Parameters
    ----------
    H : (n_freq,) array_like
        Complex (or magnitude) response on ``freq_hz``.
    freq_hz : (n_freq,) array_like
        Strictly increasing grid in Hz below ``1/(2 Ts)``, at least 2 points.
    Ts : float
        Sampling time, s.

    Raises
    ------
    ValueError
        Non-finite ``H``, a length different from ``freq_hz``, a bad grid or ``Ts``.
    """
    Ts = check_Ts(Ts)
    f = check_grid(freq_hz, Ts=Ts, min_size=2)
    h = check_complex_array(H, "H", shape=f.shape)
    w = 2 * np.pi * f * Ts
    return float(np.sqrt(np.trapezoid(np.abs(h) ** 2, w) / np.pi))
