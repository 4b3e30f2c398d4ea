"""Exact LTI evaluation and certificates: frequency response, peak gain, margins, stability.

One home for the questions a servo engineer asks of a linear time-invariant model and wants
answered *exactly* (to a stated tolerance), not on a grid:

* :func:`freqresp` -- ``H(e^{j 2 pi f Ts})`` (or ``H(j 2 pi f)``) of a state-space model, a
  transfer function or a pair of ``z^-1`` polynomials, with a pole on the requested frequency
  reported as an error instead of an ``inf``/``NaN``;
* :func:`polyval_zinv` -- bare polynomials in ``z^-1`` (filter and controller coefficients) by
  Horner's rule, the one polynomial evaluator;
* :func:`peak_gain` -- the peak of the largest singular value over the *whole* unit circle
  (the H-infinity norm of a stable system) by a level-set method that cannot step over a
  sharp resonance between grid points;
* :func:`margins` -- gain, phase and stability margins from every gain and phase crossover,
  found as roots of polynomial/pencil eigenvalue problems and polished, never on a grid;
  :func:`frf_margins` -- the same figures from measured FRF lines (verdicts on the lines only);
* :func:`is_stable`, :func:`pole_radius`, :func:`closed_loop` -- stability with an error bound
  of the spectral radius and a flag for knife-edge cases.

Conventions (as in :mod:`hddlib.frequency`): frequencies at the public surface are in Hz; a
discrete system carries its sampling time ``Ts`` in s (``Ts = 0`` or a python-control ``dt = 0``
means continuous time); frequency-response arrays have frequency on the **last** axis.

Accepted system descriptions (the argument is called ``sys`` or ``L``):

* a python-control ``StateSpace`` or ``TransferFunction`` (``dt > 0`` discrete, ``dt = 0``
  continuous; ``Ts``, if given, must agree with ``dt``);
* a tuple ``(A, B, C, D)`` of real matrices with ``Ts`` given (``Ts = 0`` for continuous time);
* a pair ``(num, den)`` of real coefficient arrays in **ascending powers of** ``z^-1``, as
  ``hddlib`` stores controllers: ``H = (num[0] + num[1] z^-1 + ...) / (den[0] + den[1] z^-1 +
  ...)``, with ``Ts > 0`` given and ``den[0] != 0``.

References
----------
.. [BB90] S. Boyd and V. Balakrishnan, "A regularity result for the singular values of a
   transfer matrix and a quadratically convergent algorithm for computing its L-infinity norm",
   *Systems & Control Letters* 15(1), 1-7, 1990.
.. [BS90] N. A. Bruinsma and M. Steinbuch, "A fast algorithm to compute the H-infinity norm of
   a transfer function matrix", *Systems & Control Letters* 14(4), 287-293, 1990.
.. [SVT96] J. Sreedhar, P. Van Dooren and A. L. Tits, "A fast algorithm to compute the real
   structured stability radius", in *Stability Theory*, Int. Ser. Numer. Math. 121, Birkhauser,
   1996, pp. 219-230 (the level-set idea on the unit circle: unimodular eigenvalues of a
   symplectic pencil).
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import control
import numpy as np
import scipy.linalg as sla
import scipy.optimize as sopt
from numpy.typing import ArrayLike

from .config import with_blas_threads
from .validation import check_frf, describe

if TYPE_CHECKING:
    from typing import TypeAlias

    #: A system description accepted by the functions below (see the module docstring): a python-control
    #: model, a tuple ``(A, B, C, D)`` of real matrices or a pair ``(num, den)`` in powers of ``z^-1``.
    SystemLike: TypeAlias = (control.StateSpace | control.TransferFunction | tuple[ArrayLike, ...]
                             | list[ArrayLike])

__all__ = [
    "freqresp",
    "polyval_zinv",
    "zinv_powers",
    "peak_gain",
    "PeakGain",
    "margins",
    "frf_margins",
    "Margins",
    "is_stable",
    "pole_radius",
    "StabilityCertificate",
    "closed_loop",
    "PointResponse",
]

# One BLAS thread (hddlib.config.defaults["blas_threads"]) in the routines decorated below. The
# products here are (16 x n) by (n x frequencies) or QZ on a few hundred rows: OpenBLAS's threads
# cost more than they save (a 60 001-line response of a 21-state loop: 0.25 s on one thread, 11 s
# with two on a loaded two-core machine), and with one thread the results do not depend on the
# machine's thread setting. The name is kept for hddlib.datadriven._blas and the tests: it is
# hddlib.config.with_blas_threads, the one mechanism (nested calls limit once).
_one_blas_thread = with_blas_threads


_EPS = float(np.finfo(float).eps)
#: A frequency point ``p`` is "at a pole" of a state-space model when ``|p - lambda| <= POLE_RTOL
#: max(|p|, |lambda|) + 16 eps ||A||_F`` (balanced ``A``) for a computed eigenvalue ``lambda``, or for
#: the mean of a cluster of eigenvalues within ``1e-6`` relative of each other (a defective pole
#: such as a rigid-body double pole at ``z = 1`` is computed as a pair split by ``~sqrt(eps)``; its
#: mean is accurate). A damping ratio below about 1e-12 is an undamped pole to this test; a lightly
#: damped mode beside the grid is not caught (its response is large and finite, as it should be).
POLE_RTOL = 1e-12
#: |spectral radius - 1| (or |max Re(pole)|, relative) at or below this is a knife-edge case.
KNIFE_EDGE = 1e-6
# Acceptance of a pencil eigenvalue as unimodular (discrete) or imaginary (continuous), relative.
# Generous on purpose: an accepted eigenvalue that is no crossing costs one evaluation of the
# response (it is verified, never trusted); a rejected true crossing could lose a peak.
_CIRCLE_TOL = 1e-5


# =============================================================================================
# input normalisation
# =============================================================================================
@dataclass(frozen=True)
class _Sys:
    """A system in one canonical form: real (A, B, C, D), ``dt`` (0 continuous) and, for a
    transfer function, its element polynomials (descending powers of z or s) for evaluation."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    tf: tuple | None = None  # ((num, den), ...) row-major over (output, input), descending

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def shape(self) -> tuple[int, int]:
        return self.D.shape

    @property
    def siso(self) -> bool:
        return self.D.shape == (1, 1)


def _real_matrix(x: ArrayLike, name: str) -> np.ndarray:
    if isinstance(x, (str, bytes, dict, set)) or x is None:
        raise TypeError(f"{name} must be a real matrix, got {describe(x)}")
    try:
        a = np.asarray(x)
    except Exception as exc:  # noqa: BLE001 - ragged lists etc.
        raise TypeError(f"{name} must be a real matrix, got {describe(x)} ({exc})") from None
    if a.dtype.kind == "c":
        if np.any(a.imag != 0):
            raise TypeError(f"{name} must be real (a model with real coefficients), got complex values")
        a = a.real
    if a.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be a real matrix, got dtype {a.dtype}")
    a = a.astype(float)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains non-finite values (NaN/inf); the model is not usable")
    return a


def _check_Ts_arg(Ts: float | None, zero_ok: bool) -> float | None:
    if Ts is None:
        return None
    if isinstance(Ts, np.ndarray) and Ts.ndim == 0 and Ts.dtype.kind in "iuf":
        Ts = Ts.item()  # a 0-d array, as hddlib.validation.check_Ts accepts
    if isinstance(Ts, (bool, np.bool_)) or not isinstance(Ts, numbers.Real):
        raise TypeError(f"Ts must be a sampling time in seconds (a real number), got {describe(Ts)}")
    T = float(Ts)
    if not np.isfinite(T) or T < 0 or (T == 0 and not zero_ok):
        need = ">= 0 (0 for continuous time)" if zero_ok else "> 0"
        raise ValueError(f"Ts must be a finite sampling time {need} in seconds, got {Ts!r}")
    return T


def _poly_desc(c: ArrayLike, name: str) -> np.ndarray:
    a = _real_matrix(c, name)
    a = np.atleast_1d(a)
    if a.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array of polynomial coefficients, got shape {a.shape}")
    nz = np.flatnonzero(a)
    return a[nz[0]:] if nz.size else np.zeros(1)


def _realize_siso(num: np.ndarray, den: np.ndarray):
    """Controllable canonical form of ``num/den`` (descending powers, ``len(num) <= len(den)``).

    No cancellation: the realisation has exactly ``deg den`` states, whose eigenvalues are the
    roots of ``den``."""
    num, den = num / den[0], den / den[0]
    n = den.size - 1
    b = np.concatenate([np.zeros(n + 1 - num.size), num])
    d0 = b[0]
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[d0]])
    r = b[1:] - d0 * den[1:]
    A = np.zeros((n, n))
    A[0, :] = -den[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    return A, B, r[None, :], np.array([[d0]])


def _assemble(elements, p: int, m: int, dt: float) -> _Sys:
    """Block-diagonal realisation of a transfer matrix given element by element."""
    blocks, tf = [], []
    for i in range(p):
        for j in range(m):
            num, den = elements[i][j]
            tf.append((num, den))  # as stored: evaluated by Horner's rule as python-control does
            blocks.append((i, j, *_realize_siso(num, den)))
    n = sum(b[2].shape[0] for b in blocks)
    A, B, C, D = np.zeros((n, n)), np.zeros((n, m)), np.zeros((p, n)), np.zeros((p, m))
    k = 0
    for i, j, a, b, c, d in blocks:
        q = a.shape[0]
        A[k:k + q, k:k + q], B[k:k + q, j], C[i, k:k + q] = a, b[:, 0], c[0]
        D[i, j] = d[0, 0]
        k += q
    return _Sys(A, B, C, D, dt, tuple(tf))


def _tf_elements(sys: control.TransferFunction, improper_ok: bool = False):
    p, m = sys.noutputs, sys.ninputs
    els = []
    for i in range(p):
        row = []
        for j in range(m):
            num = _poly_desc(sys.num[i][j], f"sys.num[{i}][{j}]")
            den = _poly_desc(sys.den[i][j], f"sys.den[{i}][{j}]")
            if not np.any(den):
                raise ValueError(f"sys.den[{i}][{j}] is the zero polynomial")
            if np.any(num) and num.size > den.size and not improper_ok:
                raise ValueError(
                    f"sys[{i}, {j}] is improper (numerator degree {num.size - 1} > denominator "
                    f"degree {den.size - 1}); add poles (e.g. a roll-off filter) to make it proper"
                )
            row.append((num, den))
        els.append(row)
    return els, p, m


def _parse(sys: SystemLike, Ts: float | None, name: str = "sys", timebase_none: float | None = None,
           evaluate_only: bool = False) -> _Sys:
    """Canonical :class:`_Sys` of any accepted description (see the module docstring).

    ``evaluate_only`` (for :func:`hddlib.frequency.evaluate`): a python-control transfer function
    is not realised (its ``A, B, C`` are empty, ``D`` zeros: only ``tf`` is evaluated), and an
    improper one is accepted, as python-control evaluates it.

    ``timebase_none``: the sampling time given to a python-control system with ``dt = None``
    ("any timebase") that has states (``None``: refused; :func:`hddlib.frequency.evaluate`
    passes ``0.0``, continuous, as it always did)."""
    if isinstance(sys, control.FrequencyResponseData):
        raise TypeError(f"{name} is frequency-response data (FRD), not a model; use "
                        "hddlib.lti.frf_margins for measured lines")
    if isinstance(sys, (control.StateSpace, control.TransferFunction)):
        dt = sys.dt
        T = _check_Ts_arg(Ts, zero_ok=True)
        if dt is None and (sys.nstates == 0 if isinstance(sys, control.StateSpace)
                           else all(np.asarray(d).size <= 1 for row in sys.den for d in row)):
            # a static gain, python-control's "any timebase": the caller's Ts, else continuous
            dt = 0.0 if T is None else T
        if dt is None and timebase_none is not None:
            dt = float(timebase_none)
        if dt is None or dt is True or isinstance(dt, (bool, np.bool_)):
            raise ValueError(f"{name} has an unspecified sampling time (dt={dt!r}); give it a numeric "
                             "dt (seconds) or dt=0 for continuous time")
        dt = float(dt)
        if T is not None and T != dt:
            raise ValueError(f"Ts={T!r} disagrees with {name}.dt={dt!r}; drop Ts (the system carries "
                             "its own sampling time) or resample the system")
        if isinstance(sys, control.StateSpace):
            A, B, C, D = (_real_matrix(getattr(sys, k), f"{name}.{k}") for k in "ABCD")
            n = A.shape[0]
            return _Sys(A.reshape(n, n), B.reshape(n, sys.ninputs), C.reshape(sys.noutputs, n),
                        D.reshape(sys.noutputs, sys.ninputs), dt)
        els, p, m = _tf_elements(sys, improper_ok=evaluate_only)
        if evaluate_only:
            return _Sys(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((p, 0)), np.zeros((p, m)), dt,
                        tuple(el for row in els for el in row))
        return _assemble(els, p, m, dt)
    if isinstance(sys, (tuple, list)) and len(sys) == 4:
        T = _check_Ts_arg(Ts, zero_ok=True)
        if T is None:
            raise TypeError(f"{name}=(A, B, C, D) needs Ts: pass the sampling time in s, or Ts=0 "
                            "for a continuous-time model")
        A = np.atleast_2d(_real_matrix(sys[0], f"{name}[0] (A)"))
        if sys[0] is not None and np.asarray(sys[0]).size == 0:
            A = np.zeros((0, 0))
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise ValueError(f"A must be square, got shape {A.shape}")
        n = A.shape[0]
        B = _real_matrix(sys[1], f"{name}[1] (B)")
        C = _real_matrix(sys[2], f"{name}[2] (C)")
        D = np.atleast_2d(_real_matrix(sys[3], f"{name}[3] (D)"))
        if B.ndim < 2 and n > 0 and B.size == n:
            B = B.reshape(n, 1)
        if C.ndim < 2 and n > 0 and C.size == n:
            C = C.reshape(1, n)
        if n == 0:
            p_, m_ = D.shape
            B, C = B.reshape(0, m_) if B.size == 0 else B, C.reshape(p_, 0) if C.size == 0 else C
        if B.ndim != 2 or C.ndim != 2 or B.shape[0] != n or C.shape[1] != n \
                or D.shape != (C.shape[0], B.shape[1]):
            raise ValueError(f"inconsistent shapes A {A.shape}, B {np.shape(B)}, C {np.shape(C)}, "
                             f"D {D.shape}: need A (n, n), B (n, m), C (p, n), D (p, m)")
        return _Sys(A, B, C, D, T)
    if isinstance(sys, (tuple, list)) and len(sys) == 2:
        T = _check_Ts_arg(Ts, zero_ok=False)
        if T is None:
            raise TypeError(f"{name}=(num, den) in powers of z^-1 needs Ts: pass the sampling time in s")
        num = np.atleast_1d(_real_matrix(sys[0], f"{name}[0] (num)"))
        den = np.atleast_1d(_real_matrix(sys[1], f"{name}[1] (den)"))
        if num.ndim != 1 or den.ndim != 1 or num.size == 0 or den.size == 0:
            raise ValueError(f"num and den must be non-empty 1-D coefficient arrays (ascending powers of "
                             f"z^-1), got shapes {num.shape} and {den.shape}")
        if den[0] == 0:
            raise ValueError("den[0] must be nonzero (ascending powers of z^-1: den[0] is the "
                             "coefficient of z^0); a zero leading coefficient makes the filter "
                             "non-causal. Strip the common factor z^-1 from num and den")
        K = max(num.size, den.size)
        numd = np.concatenate([num, np.zeros(K - num.size)])
        dend = np.concatenate([den, np.zeros(K - den.size)])
        return _assemble([[(numd, dend)]], 1, 1, T)
    raise TypeError(
        f"{name} must be a python-control StateSpace/TransferFunction, a tuple (A, B, C, D) with Ts, "
        f"or a pair (num, den) of z^-1 coefficient arrays with Ts; got {describe(sys)}"
    )


def _nonempty(s: _Sys, name: str) -> _Sys:
    """``s`` unless it has no input or no output (nothing to evaluate or certify)."""
    if s.D.shape[0] == 0 or s.D.shape[1] == 0:
        raise ValueError(f"{name} has {s.D.shape[0]} output(s) and {s.D.shape[1]} input(s): an empty system has no "
                         "response, peak or margin; pass a system with at least one input and one output")
    return s


def _real_freqs(freq_hz: ArrayLike, name: str = "freq_hz") -> np.ndarray:
    """``freq_hz`` as a 1-D float array of real numbers (a type error for anything else)."""
    if isinstance(freq_hz, (str, bytes, dict, set)) or freq_hz is None:
        raise TypeError(f"{name} must be an array of frequencies in Hz, got {describe(freq_hz)}")
    f = np.asarray(freq_hz)
    if f.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be real frequencies in Hz, got dtype {f.dtype}")
    return np.atleast_1d(f.astype(float))


def _freqs(freq_hz: ArrayLike, dt: float, name: str = "freq_hz") -> np.ndarray:
    f = _real_freqs(freq_hz, name)
    if f.ndim != 1 or f.size == 0:
        raise ValueError(f"{name} must be a scalar or a non-empty 1-D array in Hz, got shape {f.shape}")
    if not np.all(np.isfinite(f)):
        raise ValueError(f"{name} contains non-finite values; pass finite frequencies in Hz")
    if np.any(f < 0):
        raise ValueError(f"{name} contains negative frequencies (min {f.min():.6g} Hz); pass "
                         "frequencies >= 0 Hz (the response at -f is the conjugate)")
    if dt > 0:
        nyq = 0.5 / dt
        if np.max(f) > nyq * (1 + 4 * _EPS):
            raise ValueError(f"{name} reaches {np.max(f):.9g} Hz, above the Nyquist frequency "
                             f"{nyq:.9g} Hz of Ts={dt:.6g} s; keep every frequency <= 1/(2 Ts)")
    return f


def _points(x: np.ndarray, dt: float) -> np.ndarray:
    """Evaluation points from angles ``theta`` (discrete, rad/sample) or ``omega`` (rad/s)."""
    if dt > 0:
        x = np.clip(x, 0.0, np.pi)
        z = np.exp(1j * x)  # cos x + j sin x, to the bit
        z[x == np.pi] = -1.0  # exactly real at Nyquist (sin(pi) = 1.2e-16 otherwise)
        return z
    return 1j * x


def _hz(x, dt: float):
    """Angle (rad/sample) or omega (rad/s) to Hz (an angle of exactly pi is Nyquist, 0.5/Ts)."""
    x = np.asarray(x, dtype=float)
    if dt > 0:
        return np.where(x == np.pi, 0.5 / dt, x / (2 * np.pi * dt))
    return x / (2 * np.pi)


def _angle_of(f_hz, dt: float):
    """Hz to the angle (rad/sample, Nyquist exactly pi) or omega (rad/s)."""
    f = np.asarray(f_hz, dtype=float)
    if dt > 0:
        return np.where(f >= 0.5 / dt, np.pi, 2 * np.pi * f * dt)
    return 2 * np.pi * f


# =============================================================================================
# evaluation
# =============================================================================================
def _balance_scale(M: np.ndarray) -> np.ndarray:
    """Diagonal balancing scale of ``M`` (powers of two, no permutation); ones if balancing
    fails on extreme entries (subnormal coefficients make LAPACK's scaling overflow)."""
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            _, (scale, _) = sla.matrix_balance(M, permute=False, separate=True)
        except (ValueError, np.linalg.LinAlgError):
            scale = None
    if scale is None or not np.all(np.isfinite(scale)) or np.any(scale <= 0):
        return np.ones(M.shape[0])
    Mb = M * scale[None, :] / scale[:, None]
    return scale if np.all(np.isfinite(Mb)) else np.ones(M.shape[0])


def _balance(A: np.ndarray, B: np.ndarray, C: np.ndarray):
    """Diagonal similarity by powers of two (exact) balancing ``[[A, B], [C, 0]]``."""
    n = A.shape[0]
    p, m = C.shape[0], B.shape[1]
    k = n + max(p, m)
    M0 = np.zeros((k, k))
    M0[:n, :n], M0[:n, n:n + m], M0[n:n + p, :n] = A, B, C
    t = _balance_scale(M0)[:n]
    return A * t[None, :] / t[:, None], B / t[:, None], C * t[None, :]


def _poles_on_grid(lam: np.ndarray, pts: np.ndarray, norm_A: float, chunk: int = 1024) -> np.ndarray:
    """Boolean mask of the points that are a pole (an eigenvalue in ``lam``, or the mean of a
    cluster of them) to working accuracy: the test of :data:`POLE_RTOL`. By ``chunk`` points at a
    time: 1024 keeps the distance matrix in cache (a third of the time of 4096 on 8000 lines)."""
    lam = np.asarray(lam, complex).ravel()
    hit = np.zeros(pts.size, bool)
    if lam.size == 0:
        return hit
    absl = np.abs(lam)
    dl = np.abs(lam[:, None] - lam[None, :])
    near = dl <= 1e-6 * np.maximum(absl[:, None], absl[None, :]) + 1e3 * _EPS * norm_A
    cand = np.concatenate([lam, (near @ lam) / near.sum(axis=1)])  # eigenvalues and cluster means
    absc = np.abs(cand)
    atol = 16 * _EPS * norm_A
    for i0 in range(0, pts.size, chunk):
        pc = pts[i0:i0 + chunk]
        d = np.abs(pc[:, None] - cand[None, :])
        hit[i0:i0 + pc.size] = np.any(d <= POLE_RTOL * np.maximum(np.abs(pc)[:, None], absc[None, :]) + atol,
                                      axis=1)
    return hit


class _SSEval:
    """``C (p I - A)^-1 B + D`` at many points from one complex Schur form of the balanced ``A``.

    The package's one state-space evaluator (:func:`freqresp`, :func:`hddlib.frequency.evaluate`,
    :func:`hddlib.hardware.frequency_response` and the level-set iterations all use it).
    ``[[A, B], [C, 0]]`` is balanced by a diagonal similarity in powers of two (exact, as
    MATLAB's ``ssbal``); ``A = Q T Q^H`` once (backward stable, exact in structure for a
    defective ``A`` such as a rigid-body double pole); per point one triangular solve
    ``(p I - T) y = Q^H B`` vectorised over the points, by blocks of rows (the coupling to the
    rows below a block is one BLAS product over every point), then ``refine`` steps of iterative
    refinement against the balanced ``A``: 2 for the public evaluators, 1 inside the level-set
    iterations (there every value is re-evaluated and polished anyway)."""

    _BS = 16

    def __init__(self, s: _Sys, refine: int = 1):
        self.n, self.dt, self.refine = s.n, s.dt, int(refine)
        self.D = s.D.astype(complex)
        self.p, self.m = s.D.shape
        if self.n == 0:
            self.poles = np.zeros(0, dtype=complex)
            return
        Ab, Bb, Cb = _balance(s.A, s.B, s.C)
        self.Ab, self.Bb, self.Cb = Ab, Bb, Cb
        T, Q = sla.schur(Ab.astype(complex), output="complex")
        self.T, self.Q, self.Qh = T, Q, Q.conj().T
        self.Bq = self.Qh @ Bb.astype(complex)
        self.dT = np.diag(T).copy()
        self.poles = self.dT

    def _tri(self, rhs: np.ndarray, pc: np.ndarray) -> np.ndarray:
        # x_i = (rhs_i + sum_{j>i} T_ij x_j) / (p - T_ii), by blocks of rows from the bottom: the
        # coupling to the rows below a block is one matrix product over every point (BLAS); only
        # the rows inside a block are solved one after the other. (Row by row, the products were
        # einsum calls over the grid: 17,500 of them, 16 s, for a 96-state loop on 20,001 lines.)
        n, T, bs = self.n, self.T, self._BS
        mF = rhs.shape[1] * rhs.shape[2]
        X = np.empty((n, mF), dtype=complex)
        R = rhs.reshape(n, mF)
        den = np.broadcast_to((pc[None, :] - self.dT[:, None])[:, None, :],
                              (n, rhs.shape[1], pc.size)).reshape(n, mF)
        for hi in range(n, 0, -bs):
            lo = max(0, hi - bs)
            acc = R[lo:hi] + T[lo:hi, hi:] @ X[hi:] if hi < n else R[lo:hi].copy()
            for i in range(hi - 1, lo - 1, -1):
                a = acc[i - lo]
                if i + 1 < hi:
                    a = a + T[i, i + 1:hi] @ X[i + 1:hi]
                X[i] = a / den[i]
        return X.reshape(rhs.shape)

    @staticmethod
    def _mul(M, v):
        return (M @ v.reshape(v.shape[0], -1)).reshape(M.shape[0], *v.shape[1:])

    def pole_mask(self, pts: np.ndarray) -> np.ndarray:
        """Boolean mask of the points that are poles to working accuracy (:data:`POLE_RTOL`)."""
        pts = np.asarray(pts, dtype=complex)
        if self.n == 0:
            return np.zeros(pts.size, bool)
        return _poles_on_grid(self.dT, pts, float(np.linalg.norm(self.Ab)))

    def __call__(self, pts: np.ndarray, chunk: int = 2048) -> np.ndarray:
        pts = np.asarray(pts, dtype=complex)
        out = np.empty((self.p, self.m, pts.size), dtype=complex)
        if self.n == 0:
            out[:] = self.D[:, :, None]
            return out
        Abc, Cbc = self.Ab.astype(complex), self.Cb.astype(complex)
        with np.errstate(all="ignore"):
            for i0 in range(0, pts.size, chunk):
                pc = pts[i0:i0 + chunk]
                rhs = np.broadcast_to(self.Bq[:, :, None], (self.n, self.m, pc.size))
                x = self._mul(self.Q, self._tri(rhs, pc))
                for _ in range(self.refine):  # r = B - (p I - A) x against the balanced A itself
                    r = self.Bb[:, :, None] - (pc[None, None, :] * x - self._mul(Abc, x))
                    x = x + self._mul(self.Q, self._tri(self._mul(self.Qh, r), pc))
                out[:, :, i0:i0 + pc.size] = self._mul(Cbc, x) + self.D[:, :, None]
        return out

    def error_estimate(self, pts: np.ndarray) -> np.ndarray:
        """Running estimate of the rounding error of the SISO entry ``H_00`` at the points: the
        error of the state ``x``, ``(p I - A)^-1 w`` with ``w = eps (|B| + |A| |x| + |p| |x|)``
        (the size of the residual's rounding), seen through ``|C|``, plus the rounding of the
        output sum ``eps (|C| |x| + |D|)``. A computed ``|H|`` below a small multiple of it is
        zero to working precision."""
        pts = np.asarray(pts, dtype=complex)
        if self.n == 0:
            return np.full(pts.size, _EPS * abs(self.D[0, 0]))
        rhs = np.broadcast_to(self.Bq[:, :1, None], (self.n, 1, pts.size))
        with np.errstate(all="ignore"):
            x = self._mul(self.Q, self._tri(rhs, pts))[:, 0, :]
            ax = np.abs(x)
            w = _EPS * (np.abs(self.Bb[:, :1]) + np.abs(self.Ab) @ ax + np.abs(pts)[None, :] * ax)
            e = self._mul(self.Q, self._tri(self._mul(self.Qh, w.astype(complex)[:, None, :]), pts))
            aC = np.abs(self.Cb[:1])
            return (aC @ np.abs(e[:, 0, :]))[0] + _EPS * ((aC @ ax)[0] + abs(self.D[0, 0]))

    def derivative(self, pts: np.ndarray) -> np.ndarray:
        """``dH/dp = -C (p I - A)^-2 B`` at the points (two triangular solves each)."""
        pts = np.asarray(pts, dtype=complex)
        if self.n == 0:
            return np.zeros((self.p, self.m, pts.size), dtype=complex)
        rhs = np.broadcast_to(self.Bq[:, :, None], (self.n, self.m, pts.size))
        with np.errstate(all="ignore"):
            y2 = self._tri(self._tri(rhs, pts), pts)
            return -self._mul(self.Cb.astype(complex) @ self.Q, y2)


def _ratio(num: np.ndarray, den: np.ndarray, p: np.ndarray):
    """``num(p)/den(p)`` (descending coefficients, as stored) by Horner's rule in ``p`` -- the
    arithmetic of python-control's ``TransferFunction.__call__``, to the bit -- and, only where
    that overflows (high degree at high ``|s|``), in ``1/p``; also ``|den(p)|`` and its rounding
    scale ``sum |d_k| |p|^(deg-k)`` (same form) for the pole test."""
    nN, nD = num.size - 1, den.size - 1
    with np.errstate(all="ignore"):
        D = np.polyval(den, p)
        out = np.polyval(num, p) / D
        dv = np.abs(D)
        ds = np.polyval(np.abs(den), np.abs(p))
        big = ~(np.isfinite(out) & np.isfinite(ds)) & (np.abs(p) > 1)
        if np.any(big):
            q = 1.0 / p[big]
            Dq = np.polyval(den[::-1], q)
            out[big] = q ** (nD - nN) * np.polyval(num[::-1], q) / Dq
            dv[big] = np.abs(Dq)
            ds[big] = np.polyval(np.abs(den[::-1]), np.abs(q))
    return out, dv, ds


def _pole_error(f: np.ndarray, pts: np.ndarray, hit: np.ndarray, dt: float, what: str,
                name: str = "sys") -> ValueError:
    """The error for frequencies at a pole: names the first one, its ``z`` (``s``), and how many
    more there are."""
    idx = np.flatnonzero(hit)
    k = int(idx[0])
    more = f" (and {idx.size - 1} more frequencies)" if idx.size > 1 else ""
    return ValueError(
        f"{name} has a pole on the grid: freq_hz[{k}] = {f[k]:.12g} Hz is at a pole of {name} "
        f"({'z' if dt > 0 else 's'} = {complex(pts[k]):.6g}: {what}){more}, where its response is "
        "infinite (or undefined, for a pole cancelled by a zero); drop that frequency from freq_hz "
        "or move it off the pole"
    )


def _tf_response(s: _Sys, pts: np.ndarray, f: np.ndarray, name: str = "sys") -> np.ndarray:
    p, m = s.D.shape
    out = np.empty((p, m, pts.size), dtype=complex)
    for k, (num, den) in enumerate(s.tf):
        i, j = divmod(k, m)
        val, dv, ds = _ratio(num, den, pts)
        deg = den.size - 1
        bad = (dv <= 4 * (deg + 1) * _EPS * ds) | ~np.isfinite(val)
        # within POLE_RTOL of a root r, |den(p)| <~ deg POLE_RTOL sum |d_k| |p|^k (first order):
        # the roots are computed only when some point is that close to a vanishing denominator
        if deg > 0 and np.any(dv <= 1e3 * deg * POLE_RTOL * ds):
            r = np.roots(den)
            d = np.abs(pts[:, None] - r[None, :])
            sc = np.maximum(np.abs(pts)[:, None], np.abs(r)[None, :])
            bad |= np.any(d <= POLE_RTOL * sc, axis=1)
        if np.any(bad):
            el = f"element [{i}, {j}] of the transfer function" if (p, m) != (1, 1) else "the transfer function"
            raise _pole_error(f, pts, bad, s.dt, f"the denominator of {el} vanishes there to rounding", name)
        out[i, j] = val
    return out


def _response(s: _Sys, f: np.ndarray, pts: np.ndarray | None = None, chunk: int = 4096,
              name: str = "sys") -> np.ndarray:
    """``(n_out, n_in, n_freq)`` response of a parsed system on checked frequencies ``f`` (Hz),
    raising at a pole: the core of :func:`freqresp` and :func:`hddlib.frequency.evaluate`
    (no thread limit of its own: a caller in an inner loop pays nothing for it). ``chunk``
    frequencies are solved at a time; the last bits of the result depend on how the grid is cut
    (BLAS kernels differ for the remainder columns), so each caller keeps the chunk its numbers
    were printed with: 4096 here, 1024 in :func:`hddlib.hardware.frequency_response`."""
    if pts is None:
        pts = _points(_angle_of(f, s.dt), s.dt)
    if s.tf is not None:
        out = _tf_response(s, pts, f, name)
    else:
        ev = _SSEval(s, refine=2)
        hit = ev.pole_mask(pts)
        if np.any(hit):
            raise _pole_error(f, pts, hit, s.dt, f"an eigenvalue of A to working accuracy, POLE_RTOL = "
                              f"{POLE_RTOL:g}", name)
        out = ev(pts, chunk)
    bad = ~np.all(np.isfinite(out), axis=(0, 1))
    if np.any(bad):
        raise _pole_error(f, pts, bad, s.dt, "the response overflows next to a pole", name)
    return out


@_one_blas_thread
def freqresp(sys: SystemLike, freq_hz: ArrayLike, Ts: float | None = None) -> np.ndarray:
    """Frequency response ``H(e^{j 2 pi f Ts})`` (discrete) or ``H(j 2 pi f)`` (continuous).

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction, tuple
        The system: a python-control model (``dt > 0`` discrete, ``dt = 0`` continuous), a tuple
        ``(A, B, C, D)`` with ``Ts`` given (``Ts = 0`` for continuous), or a SISO pair
        ``(num, den)`` of coefficients in ascending powers of ``z^-1`` (``num[0] + num[1] z^-1 +
        ...``, as ``hddlib`` stores controllers) with ``Ts`` given.
    freq_hz : float or array_like
        Frequencies in Hz: finite, ``>= 0`` and, for a discrete system, ``<= 1/(2 Ts)``
        (Nyquist included). Any order; a scalar is one frequency.
    Ts : float, optional
        Sampling time in s for a tuple (required there); for a python-control system it may be
        omitted and must equal ``sys.dt`` if given.

    Returns
    -------
    numpy.ndarray
        Complex; shape ``(n_freq,)`` for a SISO system and ``(n_out, n_in, n_freq)`` otherwise
        (frequency on the last axis, the convention of :func:`hddlib.frequency.evaluate`).

    Raises
    ------
    TypeError
        ``sys`` is not one of the accepted descriptions, a tuple comes without ``Ts``, complex
        or non-numeric coefficients, non-numeric frequencies.
    ValueError
        Inconsistent shapes, a system without inputs or outputs (also in :func:`peak_gain`),
        non-finite coefficients, an improper transfer function, negative or
        non-finite frequencies, a frequency above Nyquist, ``Ts`` disagreeing with ``sys.dt``,
        or a frequency **at a pole**: an eigenvalue of ``A`` to working accuracy (state space,
        uncontrollable and unobservable modes included; the test of :data:`POLE_RTOL`, which also
        catches a defective pole such as a rigid-body double pole at ``z = 1``), or where a
        transfer function's denominator vanishes to rounding. The message names the frequency
        (and how many more there are). The result never contains ``inf`` or ``NaN``.

    Notes
    -----
    *State space*: ``[[A, B], [C, 0]]`` is balanced by a diagonal similarity in powers of two
    (exact), the complex Schur form ``A = Q T Q^H`` is computed **once**, and each frequency costs
    one triangular solve with ``p I - T`` (vectorised over the frequencies), plus two steps of
    iterative refinement against the balanced ``A``: backward stable, so the error is of order
    ``n eps cond(p I - A)``, accurate for high-order lightly damped drive models in modal or any
    other well-scaled form, and for badly scaled ones (``cond(A) ~ 1e22``, a VCM in tracks/A
    with a Pade delay). *Transfer functions* are evaluated from their own coefficients, element
    by element, by Horner's rule in ``z`` (``s``) -- python-control's arithmetic -- and in
    ``1/s`` only where that overflows: the error is of order ``deg eps sum|c_k||p|^k /
    |den(p)|``. A high-order polynomial model is itself a poor representation of a lightly
    damped drive (its coefficients do not determine the resonances to many digits); keep such
    models in state space. :func:`hddlib.frequency.evaluate` is this function on a checked
    grid (strictly increasing, below Nyquist), to the bit; :func:`polyval_zinv` evaluates bare
    polynomials in ``z^-1``.

    Examples
    --------
    >>> import numpy as np
    >>> H = freqresp(([1.0], [1.0, -0.5]), [0.0], Ts=1e-3)   # 1 / (1 - 0.5 z^-1) at DC
    >>> float(H[0].real)
    2.0
    """
    s = _nonempty(_parse(sys, Ts), "sys")
    out = _response(s, _freqs(freq_hz, s.dt))
    return out[0, 0] if out.shape[:2] == (1, 1) else out


def zinv_powers(freq_hz: ArrayLike, Ts: float, n: int) -> np.ndarray:
    """``(n_freq, n)`` matrix of ``z^-k``, ``k = 0 .. n-1``, at ``z = exp(j 2 pi f Ts)``, by integer
    powers of ``z^-1`` (the monomial basis of a linear parameterisation, and the arithmetic of
    ``polyval_zinv(..., method="powers")``). ``ValueError``/``TypeError`` for a ``Ts`` that is not
    a positive finite number, non-numeric or non-finite frequencies, or an ``n`` that is not an
    integer ``>= 1``."""
    Ts = _poly_Ts(Ts)
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (numbers.Integral, float)) or int(n) != n or n < 1:
        raise ValueError(f"n must be an integer >= 1 (the number of powers z^0 .. z^-(n-1)), got {n!r}")
    zinv = np.exp(-2j * np.pi * _poly_freqs(freq_hz) * Ts)
    return zinv[:, None] ** np.arange(int(n))[None, :]


def _poly_Ts(Ts: float) -> float:
    """The sampling time of a polynomial in ``z^-1``: a positive, finite number of seconds."""
    T = _check_Ts_arg(Ts, zero_ok=False)
    if T is None:
        raise TypeError("Ts must be a sampling time in seconds (a real number > 0), got None")
    return T


def _poly_freqs(freq_hz: ArrayLike) -> np.ndarray:
    """Frequencies (Hz) of a polynomial evaluation: numeric and finite (O(F), no sorting)."""
    f = _real_freqs(freq_hz)
    if not np.all(np.isfinite(f)):
        raise ValueError("freq_hz contains non-finite values (NaN/inf); pass finite frequencies in Hz")
    return f


def polyval_zinv(coef: ArrayLike, freq_hz: ArrayLike, Ts: float, method: str = "horner") -> np.ndarray:
    """``sum_k coef[..., k] z^-k`` at ``z = exp(j 2 pi f Ts)``: the package's one evaluator of
    bare polynomials in ``z^-1``.

    A polynomial (a filter's numerator or denominator, a controller's coefficient vector, a
    batch of them) is not a state-space problem, and :func:`freqresp` is not used for it.

    Parameters
    ----------
    coef : array_like
        Real or complex coefficients, ascending powers of ``z^-1`` along the **last** axis (any
        leading batch shape).
    freq_hz : float or array_like
        Frequencies in Hz, 1-D (not checked here beyond being numeric: this runs in inner loops).
    Ts : float
        Sampling time in s.
    method : {"horner", "powers"}
        ``"horner"`` (default): Horner's rule in ``z^-1``, the arithmetic of ``numpy.polyval``
        (bitwise equal to it for a 1-D ``coef``): ``O(deg)`` per frequency, backward stable
        (error ``<~ deg eps sum_k |coef_k|``), and fast for long sparse filters such as
        ``1 - a z^-N`` (N = 200 on 5000 lines: 2 ms, against 190 ms by powers). ``"powers"``:
        ``coef @ zinv_powers(...).T``, the monomial matrix by integer powers times the
        coefficients: the arithmetic of the data-driven designs (``hddlib.datadriven``), kept
        because their iterations carry the last bits of it to printed digits (Horner there moves
        a 4-iteration SIMO design's coefficients by 2e-4 relative); about as accurate for the
        short controller polynomials it serves (``2 deg eps sum|coef_k|`` against
        ``deg eps sum|coef_k|`` measured at degree 30).

    Returns
    -------
    numpy.ndarray
        Complex, shape ``coef.shape[:-1] + (n_freq,)``.

    Raises
    ------
    ValueError
        ``coef`` is empty or a scalar or holds NaN/inf, an unknown ``method``, a ``Ts`` that is
        not positive and finite, non-finite frequencies.
    TypeError
        Non-numeric ``coef``, ``freq_hz`` or ``Ts``.

    Notes
    -----
    A ratio of two of them is a transfer function in ``z^-1``:
    :func:`hddlib.youla.zinv_response` (with a test for a pole on the frequencies) and
    :func:`hddlib.overbound.nominal.model_response` are that ratio.

    Examples
    --------
    >>> H = polyval_zinv([1.0, -1.0], [250.0], 1e-3)      # 1 - z^-1 at z = j
    >>> complex(np.round(H[0], 12))
    (1+1j)
    """
    c = np.asarray(coef)
    if c.ndim == 0 or c.shape[-1] == 0:
        raise ValueError(f"coef must hold at least one coefficient along its last axis, got shape {c.shape}")
    if c.dtype.kind not in "iufc":
        raise TypeError(f"coef must be real or complex numbers, got dtype {c.dtype}")
    if not np.all(np.isfinite(c)):
        raise ValueError("coef contains non-finite values (NaN/inf): the polynomial is not usable")
    Ts = _poly_Ts(Ts)
    if method == "powers":
        return c @ zinv_powers(freq_hz, Ts, c.shape[-1]).T
    if method != "horner":
        raise ValueError(f"method must be 'horner' or 'powers', got {method!r}")
    zi = np.exp(-2j * np.pi * _poly_freqs(freq_hz) * Ts)
    if c.ndim == 1:
        return np.polyval(c[::-1], zi)
    y = np.zeros(c.shape[:-1] + zi.shape, dtype=complex)
    for k in range(c.shape[-1] - 1, -1, -1):  # numpy.polyval's recurrence, over the batch
        y = y * zi + c[..., k, None]
    return y


# =============================================================================================
# stability
# =============================================================================================
@dataclass(frozen=True)
class StabilityCertificate:
    """Stability verdict with the numbers behind it (see :func:`is_stable`).

    Attributes
    ----------
    stable : bool
        Discrete: ``radius < 1 - tol``; continuous: ``radius < -tol``.
    radius : float
        Spectral radius ``max |lambda_i|`` of a discrete system, ``max Re(lambda_i)`` of a
        continuous one.
    margin_to_boundary : float
        ``1 - radius`` (discrete) or ``-radius`` (continuous): positive when stable.
    knife_edge : bool
        ``|radius - 1| <= 1e-6`` (discrete) or ``|radius| <= 1e-6 max(1, |lambda*|)`` with
        ``lambda*`` the rightmost pole (continuous): a case whose verdict a tiny model change,
        a different BLAS kernel or a different machine can flip. Name it when reporting.
    radius_error_bound : float
        First-order bound of the error of ``radius`` from the eigenvalue condition numbers:
        each eigenvalue ``lambda_i`` (modulus or real part ``r_i``) is within
        ``e_i = kappa_i eps ||A||_F`` of the exact one, ``kappa_i = 1 / |y_i^H x_i|`` with unit
        left/right eigenvectors of the balanced ``A``; so the exact radius lies in
        ``[max_i (r_i - e_i), max_i (r_i + e_i)]``, and this is the larger distance from
        ``radius`` to an end of that interval. For a (nearly) defective eigenvalue
        (``kappa_i > 1/sqrt(eps)``, a Jordan block such as a rigid-body double pole) first-order
        theory does not apply and the perturbation of a double eigenvalue,
        ``sqrt(eps) ||A||_F``, is used for ``e_i`` instead.
    Ts : float
        Sampling time in s; ``0.0`` for continuous time.
    """

    stable: bool
    radius: float
    margin_to_boundary: float
    knife_edge: bool
    radius_error_bound: float
    Ts: float = 0.0

    def __bool__(self) -> bool:
        return bool(self.stable)


def _eig_analysis(A: np.ndarray):
    """Eigenvalues of the balanced ``A`` and their first-order error bounds ``kappa eps ||A||``."""
    n = A.shape[0]
    if n == 0:
        return np.zeros(0, dtype=complex), np.zeros(0)
    t = _balance_scale(A)
    Ab = A * t[None, :] / t[:, None]
    w, vl, vr = sla.eig(Ab, left=True, right=True)
    vl = vl / np.linalg.norm(vl, axis=0)
    vr = vr / np.linalg.norm(vr, axis=0)
    s = np.abs(np.sum(vl.conj() * vr, axis=0))
    with np.errstate(divide="ignore"):
        kappa = np.where(s > 0, 1.0 / s, np.inf)
    normA = max(np.linalg.norm(Ab, "fro"), _EPS)
    # kappa beyond 1/sqrt(eps): a (nearly) defective eigenvalue, where first-order perturbation
    # theory does not hold; the perturbation of a double eigenvalue, sqrt(eps) ||A||, is used.
    bound = np.where(kappa > 1 / math.sqrt(_EPS), math.sqrt(_EPS) * normA, kappa * _EPS * normA)
    return w, bound


def _certificate(s: _Sys, tol: float = 0.0) -> StabilityCertificate:
    w, e = _eig_analysis(s.A)
    disc = s.dt > 0
    if w.size == 0:
        r = 0.0 if disc else -np.inf
        return StabilityCertificate(True, r, 1.0 - r if disc else np.inf, False, 0.0, s.dt)
    x = np.abs(w) if disc else w.real
    r = float(np.max(x))
    # the radius lies in [max(x - e), max(x + e)] to first order
    err = max(float(np.max(x + e)) - r, r - float(np.max(x - e)))
    if disc:
        stable = r < 1.0 - tol
        knife = abs(r - 1.0) <= KNIFE_EDGE
        margin = 1.0 - r
    else:
        stable = r < -tol
        lam = w[int(np.argmax(x))]
        knife = abs(r) <= KNIFE_EDGE * max(1.0, abs(lam))
        margin = -r
    return StabilityCertificate(bool(stable), r, float(margin), bool(knife), float(err), s.dt)


@_one_blas_thread
def is_stable(sys: SystemLike, tol: float = 0.0, Ts: float | None = None) -> StabilityCertificate:
    """Stability of a discrete or continuous LTI model from the eigenvalues of its ``A``.

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction, tuple
        Any description accepted by :func:`freqresp`.
    tol : float, default 0
        Stability threshold: a discrete system is stable iff its spectral radius is
        ``< 1 - tol``, a continuous one iff ``max Re(poles) < -tol``. With the default ``0`` the
        verdict is the plain eigenvalue test; read ``knife_edge`` and ``radius_error_bound`` to
        know whether it can be trusted.
    Ts : float, optional
        Sampling time for a tuple (as in :func:`freqresp`).

    Returns
    -------
    StabilityCertificate
        Truthy iff stable; carries the radius, the distance to the boundary, the knife-edge flag
        and the radius's first-order error bound.

    Raises
    ------
    TypeError
        A description that is not accepted, a non-numeric ``tol``.
    ValueError
        ``tol`` negative, non-finite or (discrete) ``>= 1``; the errors of :func:`freqresp`'s
        parsing.

    Notes
    -----
    The eigenvalues are those of ``A`` after diagonal balancing (``scipy.linalg.matrix_balance``,
    an exact similarity by powers of two), from ``scipy.linalg.eig`` with left and right eigenvectors. For a state-space
    model *every* eigenvalue of ``A`` counts, controllable and observable or not. A transfer
    function is realised element by element without cancellation (controllable canonical form of
    each element), so its poles are the roots of each element's denominator as stored: an
    unstable pole cancelled by a zero **still counts as unstable** -- internal stability, the
    property that matters when the blocks are implemented separately.

    Examples
    --------
    >>> cert = is_stable(([1.0], [1.0, -0.5]), Ts=1e-3)
    >>> bool(cert), cert.radius
    (True, 0.5)
    """
    s = _parse(sys, Ts)
    if isinstance(tol, (bool, np.bool_)) or not isinstance(tol, numbers.Real):
        raise TypeError(f"tol must be a real number >= 0, got {describe(tol)}")
    tol = float(tol)
    if not np.isfinite(tol) or tol < 0 or (s.dt > 0 and tol >= 1):
        raise ValueError(f"tol must be finite, >= 0 (and < 1 for a discrete system), got {tol!r}")
    return _certificate(s, tol)


@_one_blas_thread
def pole_radius(sys: SystemLike, Ts: float | None = None) -> float:
    """Spectral radius ``max |lambda_i(A)|`` of a discrete system, ``max Re(lambda_i)`` of a
    continuous one.

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction, tuple
        Any description accepted by :func:`freqresp`.
    Ts : float, optional
        Sampling time for a tuple.

    Returns
    -------
    float
        The radius of :func:`is_stable` (the same eigenvalues: cancelled transfer-function poles
        included); ``0.0`` (discrete) or ``-inf`` (continuous) for a system without states.

    Raises
    ------
    TypeError
        A description that is not accepted.
    ValueError
        Inconsistent or non-finite model data (as :func:`freqresp`).

    Examples
    --------
    >>> round(pole_radius(([1.0], [1.0, 0.0, 0.25]), Ts=1e-3), 12)   # poles at +-0.5j
    0.5
    """
    return _certificate(_parse(sys, Ts)).radius


def _parse_loop(L: SystemLike, Ts: float | None, hint: str) -> _Sys:
    """A SISO, well-posed loop ``L`` (negative feedback) parsed; ``hint`` says what to do with a
    MIMO one."""
    s = _parse(L, Ts, "L")
    if not s.siso:
        raise ValueError(f"L must be SISO (1 input, 1 output), got {s.shape[0]} outputs x {s.shape[1]} "
                         f"inputs; {hint}")
    if 1.0 + s.D[0, 0] == 0:
        raise ValueError("1 + D = 0 for L (feedthrough -1): the feedback loop is not well posed")
    return s


@_one_blas_thread
def closed_loop(L: SystemLike, Ts: float | None = None) -> control.StateSpace:
    """Sensitivity ``S = 1 / (1 + L)`` of a SISO loop as a python-control ``StateSpace``.

    Built with ``control.feedback(1, L)`` on a state-space realisation of ``L`` (transfer
    functions realised without cancellation, as in :func:`is_stable`), so that
    ``is_stable(closed_loop(L))`` is the internal-stability test of the negative-feedback loop.

    Parameters
    ----------
    L : control.StateSpace, control.TransferFunction, tuple
        SISO loop, any description accepted by :func:`freqresp`.
    Ts : float, optional
        Sampling time for a tuple.

    Returns
    -------
    control.StateSpace
        ``S`` with the sampling time of ``L``.

    Raises
    ------
    ValueError
        ``L`` is not SISO, or ``1 + L(inf) = 0`` (``D = -1``: the loop is not well posed).
    """
    s = _parse_loop(L, Ts, "close one loop at a time")
    Lss = control.ss(s.A, s.B, s.C, s.D, s.dt)
    one = control.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[1.0]], s.dt)
    return control.feedback(one, Lss)


# =============================================================================================
# level sets: pencils whose unimodular / imaginary eigenvalues are crossing frequencies
# =============================================================================================
class _Engine:
    """Balanced real matrices, evaluator and pencil builders of one system."""

    def __init__(self, s: _Sys):
        self.s, self.dt = s, s.dt
        self.ev = _SSEval(s)
        if s.n:
            self.A, self.B, self.C = self.ev.Ab, self.ev.Bb, self.ev.Cb
        else:
            self.A, self.B, self.C = s.A, s.B, s.C
        self.D = s.D
        self.normA = float(np.linalg.norm(self.A, "fro")) if s.n else 0.0

    # -- evaluation -------------------------------------------------------------------------
    def H(self, x: np.ndarray) -> np.ndarray:
        return self.ev(_points(np.asarray(x, dtype=float), self.dt))

    def smax(self, x) -> np.ndarray:
        x = np.atleast_1d(np.asarray(x, dtype=float))
        if self.dt == 0 and np.any(np.isinf(x)):
            out = np.empty(x.size)
            fin = np.isfinite(x)
            out[~fin] = _sv_max(self.D.astype(complex)[:, :, None])[0]
            if np.any(fin):
                out[fin] = self.smax(x[fin])
            return out
        Hx = self.H(x)
        return _sv_max(Hx)

    def dsmax(self, x) -> np.ndarray:
        """Derivative of ``sigma_max`` with respect to the angle (omega), where it is simple:
        ``Re(u^H dH/dx v)`` with ``u, v`` its singular vectors (``d|H|/dx`` for SISO)."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        pts = _points(x, self.dt)
        Hx, dH = self.ev(pts), self.ev.derivative(pts)
        dH = dH * (1j * pts if self.dt > 0 else np.full(pts.shape, 1j))[None, None, :]
        if Hx.shape[:2] == (1, 1):
            h, d = Hx[0, 0], dH[0, 0]
            with np.errstate(all="ignore"):
                return np.real(np.conj(h) * d) / np.abs(h)
        out = np.empty(x.size)
        for k in range(x.size):
            u, _, vh = np.linalg.svd(Hx[:, :, k])
            out[k] = np.real(u[:, 0].conj() @ dH[:, :, k] @ vh[0].conj())
        return out

    def zeros(self) -> np.ndarray:
        """Finite transmission zeros of the SISO entry: eigenvalues of the system pencil."""
        n = self.s.n
        if n == 0:
            return np.zeros(0, dtype=complex)
        M = np.block([[self.A, self.B[:, :1]], [self.C[:1], self.D[:1, :1]]])
        N = np.zeros_like(M)
        N[:n, :n] = np.eye(n)
        a, b = sla.eigvals(M, N, homogeneous_eigvals=True, check_finite=False)
        fin = np.abs(b) > 1e-12 * np.abs(a)
        return a[fin] / b[fin]

    # -- eigenvalue filters -----------------------------------------------------------------
    def _on_boundary(self, M: np.ndarray, N: np.ndarray) -> np.ndarray:
        """Crossing candidates (angles in [0, pi] or omegas >= 0) from the pencil ``M - x N``."""
        w = sla.eigvals(M, N, homogeneous_eigvals=True, check_finite=False)
        a, b = w[0], w[1]
        big = max(np.linalg.norm(M, "fro"), np.linalg.norm(N, "fro"))
        keep = np.maximum(np.abs(a), np.abs(b)) > 100 * _EPS * big
        a, b = a[keep], b[keep]
        if self.dt > 0:
            ok = np.abs(np.abs(a) - np.abs(b)) <= _CIRCLE_TOL * np.maximum(np.abs(a), np.abs(b))
            x = np.abs(np.angle(a[ok] * np.conj(b[ok])))
        else:
            fin = np.abs(b) > 0
            lam = a[fin] / b[fin]
            floor = 1e-8 * max(self.normA, 1.0)
            ok = np.abs(lam.real) <= _CIRCLE_TOL * np.maximum(np.abs(lam), floor)
            x = np.abs(lam[ok].imag)
        x = np.sort(x[np.isfinite(x)])
        if x.size > 1:  # merge duplicates (the pairs lambda, 1/conj(lambda) on the circle)
            x = x[np.concatenate([[True], np.diff(x) > 1e-13 * np.maximum(1.0, x[1:])])]
        return x

    def level_crossings(self, gamma: float) -> np.ndarray:
        """Frequencies where some singular value of ``H`` equals ``gamma`` (candidates).

        Discrete time: the generalized eigenvalues of the symplectic-like pencil of size
        ``2n + m + p`` in the variables ``(x, p, u, v)``::

            (z I - A) x = B u,   (z^-1 I - A^T) p = C^T v,   C x + D u = g v,   B^T p + D^T v = g u

        are the ``z`` where ``H(z) u = g v`` and ``H~(z) v = g u`` (``H~(z) = H(1/z)^T``, equal
        to ``H^H`` on the circle): its unimodular eigenvalues are the frequencies where ``g`` is a
        singular value of ``H(e^{j theta})``. Continuous time: the Hamiltonian version with
        ``(-s I - A^T) p = C^T v``, imaginary eigenvalues. The extended (unreduced) pencil needs
        no inverse of ``g^2 I - D^T D``; its infinite eigenvalues are discarded."""
        n, (p, m) = self.s.n, self.D.shape
        B, Cg, Dg = self.B.copy(), self.C / gamma, self.D / gamma
        nb, nc = np.linalg.norm(B), np.linalg.norm(Cg)
        if nb > 0 and nc > 0:  # scalar state scaling (a power of two) to equalise B and C
            c = 2.0 ** round(math.log2(math.sqrt(nb / nc)))
            B, Cg = B / c, Cg * c
        k = 2 * n + m + p
        M, N = np.zeros((k, k)), np.zeros((k, k))
        X, P, U, V = slice(0, n), slice(n, 2 * n), slice(2 * n, 2 * n + m), slice(2 * n + m, k)
        R1, R2, R3, R4 = slice(0, n), slice(n, 2 * n), slice(2 * n, 2 * n + p), slice(2 * n + p, k)
        I_n = np.eye(n)
        M[R1, X], M[R1, U], N[R1, X] = self.A, B, I_n
        if self.dt > 0:
            M[R2, P], N[R2, P], N[R2, V] = I_n, self.A.T, Cg.T
        else:
            M[R2, P], M[R2, V], N[R2, P] = -self.A.T, -Cg.T, I_n
        M[R3, X], M[R3, U], M[R3, V] = Cg, Dg, -np.eye(p)
        M[R4, P], M[R4, U], M[R4, V] = B.T, -np.eye(m), Dg.T
        return self._on_boundary(M, N)

    def phase_crossings(self) -> np.ndarray:
        """Frequencies where ``Im L = 0`` (SISO), candidates.

        Zeros of ``Phi(z) = L(z) - L(1/z)`` (discrete; ``L(1/z) = conj(L(z))`` on the circle) or
        ``L(s) - L(-s)`` (continuous), as the finite eigenvalues of the system pencil of
        ``Phi`` in the variables ``(x1, x2, u)``::

            (z I - A) x1 = B u,   (I - z A) x2 = z B u,   C x1 - C x2 = 0        (discrete)
            (s I - A) x1 = B u,   (-s I - A) x2 = B u,    C x1 - C x2 = 0        (continuous)
        """
        n = self.s.n
        if n == 0:
            return np.zeros(0)
        A, B, C = self.A, self.B[:, :1], self.C[:1]
        nb, nc = np.linalg.norm(B), np.linalg.norm(C)
        if nb > 0 and nc > 0:
            c = 2.0 ** round(math.log2(math.sqrt(nb / nc)))
            B, C = B / c, C * c
        k = 2 * n + 1
        M, N = np.zeros((k, k)), np.zeros((k, k))
        X1, X2, U = slice(0, n), slice(n, 2 * n), slice(2 * n, k)
        I_n = np.eye(n)
        M[X1, X1], M[X1, U], N[X1, X1] = -A, -B, -I_n
        if self.dt > 0:
            M[X2, X2], N[X2, X2], N[X2, U] = I_n, A, B
        else:
            M[X2, X2], M[X2, U], N[X2, X2] = -A, -B, I_n
        M[U, X1], M[U, X2] = C, -C
        return self._on_boundary(M, N)


def _sv_max(H: np.ndarray) -> np.ndarray:
    """Largest singular value of ``H[:, :, k]`` for every ``k`` (NaN -> inf)."""
    if H.shape[:2] == (1, 1):
        v = np.abs(H[0, 0])
    else:
        with np.errstate(all="ignore"):
            Hf = np.moveaxis(H, -1, 0)
            fin = np.all(np.isfinite(Hf), axis=(1, 2))
            v = np.full(Hf.shape[0], np.inf)
            if np.any(fin):
                v[fin] = np.linalg.svd(Hf[fin], compute_uv=False)[:, 0]
    return np.where(np.isnan(v), np.inf, v)


# =============================================================================================
# peak gain
# =============================================================================================
@dataclass(frozen=True)
class PeakGain:
    """Peak of the largest singular value on the unit circle (or imaginary axis).

    Attributes
    ----------
    value : float
        The peak ``max sigma_max(H)``: the true peak lies in ``[value, value (1 + 2 tol)]``
        (``inf`` for a pole on the boundary).
    freq_hz : float
        Where it is attained, Hz (``inf`` for a continuous system whose supremum is its
        high-frequency gain ``sigma_max(D)``).
    tol : float
        Relative tolerance of the level-set iteration.
    method : str
        How the value was found.
    """

    value: float
    freq_hz: float
    tol: float
    method: str


def _golden_max(fun, a: float, b: float, max_iter: int = 200):
    """Golden-section search for a maximum of ``fun`` on ``[a, b]`` down to a few ulps of x."""
    r = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - r * (b - a), a + r * (b - a)
    fc, fd = fun(c), fun(d)
    best = max((fc, c), (fd, d))
    for _ in range(max_iter):
        if b - a <= 4 * _EPS * max(abs(a), abs(b), 1e-300):
            break
        if fc >= fd:
            b, d, fd = d, c, fc
            c = b - r * (b - a)
            fc = fun(c)
            best = max(best, (fc, c))
        else:
            a, c, fc = c, d, fd
            d = a + r * (b - a)
            fd = fun(d)
            best = max(best, (fd, d))
    return best[1], best[0]


def _initial_points(eng: _Engine) -> np.ndarray:
    """Test frequencies for the first lower bound: 0, Nyquist, the pole angles, a modest grid."""
    poles = eng.ev.poles
    if eng.dt > 0:
        x = [np.array([0.0, np.pi]), np.abs(np.angle(poles)), np.linspace(0.0, np.pi, 65)]
    else:
        mag = np.abs(poles)
        nz = mag[mag > 0]
        lo, hi = (nz.min() / 10, nz.max() * 10) if nz.size else (1e-3, 1e3)
        x = [np.array([0.0]), mag, np.abs(poles.imag), np.geomspace(lo, hi, 64)]
    return np.unique(np.concatenate(x))


def _peak_core(eng: _Engine, tol: float, init: np.ndarray | None = None, max_iter: int = 100):
    """Bruinsma-Steinbuch iteration from the test points ``init`` (default: _initial_points)."""
    dt = eng.dt
    pts = _initial_points(eng) if init is None else np.asarray(init, dtype=float)
    if dt == 0:
        pts = np.concatenate([pts, [np.inf]])
    vals = eng.smax(pts)
    k = int(np.argmax(vals))
    glb, xlb = float(vals[k]), float(pts[k])
    if not np.isfinite(glb):
        return glb, xlb, 0
    if glb == 0.0:  # zero on every test point: check 2n + 2 more before calling H identically zero
        extra = np.linspace(0.0, np.pi, 2 * eng.s.n + 3)[1:-1] if dt > 0 else \
            np.geomspace(1e-3, 1e3, 2 * eng.s.n + 2) * max(1.0, eng.normA)
        v2 = eng.smax(extra)
        if np.max(v2) == 0:
            return 0.0, 0.0, 0
        k = int(np.argmax(v2))
        glb, xlb = float(v2[k]), float(extra[k])
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is returned
        g = (1.0 + 2.0 * tol) * glb
        c = eng.level_crossings(g)
        if c.size == 0:
            break
        ends = np.unique(np.concatenate([[0.0], c, [np.pi] if dt > 0 else []]))
        if ends.size < 2:
            break
        mids = 0.5 * (ends[:-1] + ends[1:])
        v = eng.smax(mids)
        j = int(np.argmax(v))
        if v[j] > glb:
            glb, xlb = float(v[j]), float(mids[j])
        if not np.isfinite(glb) or v[j] <= g:
            # every interval between candidates lies below g: no crossing was genuine
            break
    return glb, xlb, it


def _refine(eng: _Engine, glb: float, xlb: float, tol: float):
    """Local refinement of the peak inside its bracket, the component of
    ``{sigma_max > glb (1 - 1e-4)}`` that holds ``xlb`` (one more level set): golden-section
    search, then Brent's method on the derivative of ``sigma_max`` next to the golden point (the
    maximiser is a simple root of the derivative: located to a few ulps, where a search on the
    values stops at ``sqrt(eps)`` of the peak width). A domain end (0, Nyquist) whose value
    ties the maximum to ``max(64 eps, tol/1000)`` (the evaluation's own rounding near a sharp
    peak) is the maximiser: ``sigma_max`` is even about both ends."""
    dt = eng.dt
    if not np.isfinite(xlb) or not np.isfinite(glb) or glb == 0:
        return glb, xlb
    gr = glb * (1.0 - max(1e-4, 4 * tol))
    c = eng.level_crossings(gr)
    if c.size:  # keep crossings of the largest singular value only (others bound no component)
        sc = eng.smax(c)
        c = c[np.abs(sc / gr - 1.0) <= 1e-4]
    hi_end = np.pi if dt > 0 else np.inf
    lo = max([x for x in c if x <= xlb], default=0.0)
    hi = min([x for x in c if x >= xlb], default=hi_end)
    if not np.isfinite(hi):
        hi = 2.0 * xlb + 1e-6 * max(1.0, eng.normA)
    if not lo <= xlb <= hi or hi - lo <= 0:
        return glb, xlb
    xg, vg = _golden_max(lambda t: float(eng.smax(t)[0]), lo, hi)
    best_v, best_x = (vg, xg) if vg >= glb else (glb, xlb)
    scale = np.pi if dt > 0 else max(abs(best_x), 1e-300)
    xd = _polish(eng.dsmax, best_x, lo, hi, scale)
    if xd is not None:
        vd = float(eng.smax(xd)[0])
        if vd >= best_v * (1 - 8 * _EPS):
            best_v, best_x = vd, float(xd)
    for e in ([0.0, np.pi] if dt > 0 else [0.0]):
        if lo <= e <= hi:
            ve = float(eng.smax(e)[0])
            if ve >= best_v * (1 - max(64 * _EPS, 1e-3 * tol)):
                best_v, best_x = ve, e
    return best_v, best_x


def _check_tol(tol: float) -> float:
    if isinstance(tol, (bool, np.bool_)) or not isinstance(tol, numbers.Real):
        raise TypeError(f"tol must be a real number, got {describe(tol)}")
    t = float(tol)
    if not (1e-15 <= t <= 0.1):
        raise ValueError(f"tol must lie in [1e-15, 0.1] (a relative tolerance), got {tol!r}")
    return t


def _boundary_pole(s: _Sys):
    """(angle or omega) of a pole on the unit circle / imaginary axis within its error bound."""
    w, e = _eig_analysis(s.A)
    if w.size == 0:
        return None
    if s.dt > 0:
        d = np.abs(np.abs(w) - 1.0)
        on = d <= np.maximum(np.where(np.isfinite(e), e, math.sqrt(_EPS)), 16 * _EPS)
        x = np.abs(np.angle(w))
    else:
        d = np.abs(w.real)
        on = d <= np.maximum(np.where(np.isfinite(e), e, math.sqrt(_EPS) * np.abs(w)),
                             16 * _EPS * np.abs(w))
        x = np.abs(w.imag)
    if not np.any(on):
        return None
    return float(np.min(x[on]))


@_one_blas_thread
def peak_gain(sys: SystemLike, tol: float = 1e-8, Ts: float | None = None, *,
              stable_only: bool = True) -> PeakGain:
    """Peak of ``sigma_max(H)`` over the whole unit circle (discrete) or ``omega >= 0``
    (continuous): the H-infinity norm of a stable system, by a level-set method.

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction, tuple
        Any description accepted by :func:`freqresp`; SISO or MIMO, ``D``-only allowed.
    tol : float, default 1e-8
        Relative tolerance in ``[1e-15, 0.1]``: the true peak lies in
        ``[value, value (1 + 2 tol)]``.
    Ts : float, optional
        Sampling time for a tuple.
    stable_only : bool, default True
        Require a stable system (poles strictly inside the unit circle / left half plane). With
        ``False`` an unstable system is accepted: its ``sigma_max`` on the circle (axis) is still
        well defined and computed the same way; a pole *on* the circle (axis) gives ``inf``.

    Returns
    -------
    PeakGain
        ``value``, ``freq_hz`` (where the peak is attained), ``tol`` and ``method``.

    Raises
    ------
    TypeError
        A description that is not accepted; non-numeric ``tol``.
    ValueError
        ``tol`` out of range; with ``stable_only=True`` an unstable system: its H-infinity norm
        is infinite/undefined, and the message says that ``peak_gain(..., stable_only=False)``
        computes the peak of ``sigma_max`` on the circle anyway.

    Notes
    -----
    The two-step iteration of Bruinsma & Steinbuch [BS90]_ (after Boyd & Balakrishnan [BB90]_),
    on the unit circle with the symplectic pencil of the level-set idea of Sreedhar, Van Dooren
    and Tits [SVT96]_:

    1. a lower bound ``g_lb = max sigma_max`` over test frequencies: 0, Nyquist (``inf`` in
       continuous time), the angles (moduli) of the poles and a modest grid;
    2. at ``g = (1 + 2 tol) g_lb`` the frequencies where some singular value equals ``g`` are the
       unimodular (imaginary) eigenvalues of a ``(2n + m + p)``-pencil (below); ``sigma_max``
       is evaluated at the midpoint of every interval between consecutive crossings and
       ``g_lb`` becomes the largest value; repeat until there is no crossing (or no midpoint
       above ``g``): then ``sigma_max < g`` everywhere. The convergence is quadratic and a peak
       between grid points cannot be stepped over -- its two crossings appear in the spectrum
       whatever its width;
    3. the peak's frequency is refined by golden-section search inside the component of
       ``{sigma_max > g_lb (1 - 1e-4)}`` that holds it (one more level set), then by Brent's
       method on the derivative of ``sigma_max``, so ``freq_hz`` is accurate to a few ulps of
       the angle for a smooth peak, not only ``value``.

    The pencil: ``g`` is a singular value of ``H(z)`` (vectors ``u``, ``v`` with
    ``H(z) u = g v`` and ``H~(z) v = g u``, where ``H~(z) = H(1/z)^T`` equals ``H(z)^H`` on the
    circle) iff for some nonzero ``(x, q, u, v)``::

        (z I - A) x = B u,    (z^-1 I - A^T) q = C^T v,    C x + D u = g v,    B^T q + D^T v = g u

    (multiply the second equation by ``z``: a pencil ``M - z N`` of size ``2n + m + p``). In
    continuous time the second equation is ``(-s I - A^T) q = C^T v`` (the Hamiltonian pencil). Unreduced, it needs no
    inverse of ``g^2 I - D^T D``; its infinite eigenvalues are discarded. The eigenvalues are
    computed by the QZ algorithm (``scipy.linalg.eigvals(M, N)``) after balancing the state
    by powers of two and scaling ``B`` and ``C / g`` to equal norms.

    Every number reported is an evaluation of the response (never an eigenvalue read as a gain),
    so ``value`` is a lower bound of the true peak, and the certificate of step 2 the upper one.
    Pencil eigenvalues within ``1e-5`` (relative) of the circle are treated as crossings: a
    false candidate costs one evaluation, a rejected true one could lose a peak.

    Examples
    --------
    >>> pk = peak_gain(([1.0], [1.0, 0.9]), Ts=1e-3)       # 1/(1 + 0.9 z^-1): 10 at Nyquist
    >>> round(pk.value, 9), pk.freq_hz
    (10.0, 500.0)
    """
    s = _nonempty(_parse(sys, Ts), "sys")
    tol = _check_tol(tol)
    if not isinstance(stable_only, (bool, np.bool_)):
        raise TypeError(f"stable_only must be True or False, got {describe(stable_only)}")
    disc = s.dt > 0
    if s.n == 0:
        v = float(_sv_max(s.D.astype(complex)[:, :, None])[0])
        return PeakGain(v, 0.0, tol, "static gain (no states): sigma_max(D)")
    cert = _certificate(s)
    if stable_only and not cert.stable:
        where = "unit circle" if disc else "left half plane"
        raise ValueError(
            f"sys is not stable ({'spectral radius' if disc else 'max Re(pole)'} = {cert.radius:.12g}, "
            f"poles not strictly inside the {where}): its H-infinity norm is infinite/undefined. "
            "peak_gain(..., stable_only=False) computes the peak of sigma_max on the "
            f"{'unit circle' if disc else 'imaginary axis'} anyway"
        )
    xb = _boundary_pole(s)
    if xb is not None:
        return PeakGain(float("inf"), float(_hz(xb, s.dt)), tol,
                        f"pole on the {'unit circle' if disc else 'imaginary axis'}: infinite peak")
    eng = _Engine(s)
    glb, xlb, it = _peak_core(eng, tol)
    if not np.isfinite(glb):
        return PeakGain(float("inf"), float(_hz(xlb, s.dt)), tol, "pole on the boundary: infinite peak")
    value, x = _refine(eng, glb, xlb, tol)
    kind = "discrete symplectic pencil" if disc else "continuous Hamiltonian pencil"
    return PeakGain(float(value), float(_hz(x, s.dt)), tol,
                    f"level set ({kind}, Bruinsma-Steinbuch, {it} iterations) + golden section")


# =============================================================================================
# margins
# =============================================================================================
@dataclass(frozen=True)
class Margins:
    """Gain, phase and stability margins of a SISO loop ``L`` (negative feedback).

    Attributes
    ----------
    gm : float
        Gain margin, absolute: ``1/|L|`` at the phase crossover that decides it (the one whose
        ``|L|`` is closest to 1 in the log sense, python-control's rule); ``inf`` without a
        phase crossover. ``gm < 1`` (negative dB) when that crossover has ``|L| > 1``.
    gm_db : float
        ``20 log10(gm)``.
    pm_deg : float
        Phase margin ``mod(angle L, 360) - 180`` in degrees at the gain crossover with the
        smallest ``|pm|`` (python-control's rule and sign: negative when ``L`` passes above -1);
        ``inf`` without a gain crossover.
    gm_freq_hz, pm_freq_hz : float
        Frequencies of those crossovers, Hz (``nan`` if none).
    gain_crossovers_hz : tuple of float
        Every frequency ``> 0`` where ``|L| = 1``, increasing (``|L(0)| = 1`` is not reported,
        as in python-control).
    gain_crossovers_pm_deg : tuple of float
        The phase margin at each of them.
    phase_crossovers_hz : tuple of float
        Every frequency where ``Im L = 0`` and ``Re L < 0`` (``L`` on the negative real axis),
        increasing; 0 and Nyquist included when ``L`` is negative there.
    phase_crossovers_gm : tuple of float
        ``1/|L|`` at each of them.
    sm : float
        Stability margin ``min |1 + L|`` over the whole circle (axis); ``0`` if the closed loop
        has a pole on it.
    sm_freq_hz : float
        Where it is attained, Hz.
    Ts : float or None
        Sampling time in s (``0.0`` continuous, ``None`` for FRF data).
    on_measured_lines : bool
        ``True`` for :func:`frf_margins`: every figure is a verdict on the measured lines only.
    """

    gm: float
    gm_db: float
    pm_deg: float
    gm_freq_hz: float
    pm_freq_hz: float
    gain_crossovers_hz: tuple
    gain_crossovers_pm_deg: tuple
    phase_crossovers_hz: tuple
    phase_crossovers_gm: tuple
    sm: float
    sm_freq_hz: float
    Ts: float | None = None
    on_measured_lines: bool = False


def _pm_deg(Lx: np.ndarray) -> np.ndarray:
    """python-control's phase margin: ``mod(angle(L) in degrees, 360) - 180``."""
    return np.remainder(np.angle(Lx, deg=True), 360.0) - 180.0


def _select(gc_f, gc_pm, pc_f, pc_gm):
    """python-control 0.10.2's choice: the PM of smallest ``|pm|``, the GM of smallest
    ``|log gm|`` (first in frequency order on ties); inf/nan without a crossover."""
    gc_pm, pc_gm = np.asarray(gc_pm, float), np.asarray(pc_gm, float)
    if gc_pm.size:
        i = int(np.flatnonzero(np.abs(gc_pm) == np.min(np.abs(gc_pm)))[0])
        pm, fpm = float(gc_pm[i]), float(gc_f[i])
    else:
        pm, fpm = float("inf"), float("nan")
    if pc_gm.size and not np.all(np.isinf(pc_gm)):
        with np.errstate(divide="ignore"):
            lg = np.abs(np.log(pc_gm))
        i = int(np.flatnonzero(lg == np.min(lg))[0])
        gm, fgm = float(pc_gm[i]), float(pc_f[i])
    else:
        gm, fgm = float("inf"), float("nan")
    with np.errstate(divide="ignore"):
        gm_db = float(20 * np.log10(gm)) if np.isfinite(gm) else float("inf")
    return gm, gm_db, pm, fpm, fgm


def _polish(fun, x0: float, lo: float, hi: float, scale: float):
    """Root of the real function ``fun`` near ``x0`` in ``[lo, hi]``: bracket by steps growing
    4x from ``1e-12 scale`` on both sides, then Brent (``scipy.optimize.brentq``, to 4 eps).
    ``None`` if no sign change is found before the neighbouring candidates (``lo``, ``hi``) and
    ``fun(x0)`` is not zero to 1e-9 (a tangency)."""
    f0 = fun(np.array([x0]))[0]
    if f0 == 0 or not np.isfinite(f0):
        return x0 if f0 == 0 else None
    steps = 1e-12 * scale * 4.0 ** np.arange(0, 24)
    steps = steps[steps <= max(hi - x0, x0 - lo)]
    right = np.clip(x0 + steps, lo, hi)
    left = np.clip(x0 - steps, lo, hi)
    fr, fl = fun(right), fun(left)
    best = None
    for xs, fs in ((right, fr), (left, fl)):
        ch = np.flatnonzero(np.isfinite(fs) & (np.sign(fs) != np.sign(f0)))
        if ch.size:
            i = int(ch[0])
            if best is None or i < best[0]:
                a = x0 if i == 0 else xs[i - 1]
                best = (i, a, xs[i])
    if best is None:
        return x0 if abs(f0) <= 1e-9 else None
    a, b = sorted((best[1], best[2]))
    fa, fb = fun(np.array([a]))[0], fun(np.array([b]))[0]
    if fa == 0 or fb == 0:
        return a if fa == 0 else b
    if not (np.isfinite(fa) and np.isfinite(fb)) or np.sign(fa) == np.sign(fb):
        # values at rounding level (a batched and a single evaluation disagree in sign)
        return a if abs(fa) <= abs(fb) else b
    return sopt.brentq(lambda t: fun(np.array([t]))[0], a, b, xtol=1e-300 + 2 * _EPS * abs(a),
                       rtol=4 * _EPS, maxiter=200)


def _unique_sorted(x, rel: float = 1e-12) -> np.ndarray:
    x = np.sort(np.asarray(x, float))
    if x.size > 1:
        x = x[np.concatenate([[True], np.diff(x) > rel * np.maximum(1.0, np.abs(x[1:]))])]
    return x


def _loop_crossings(eng: _Engine):
    """Gain and phase crossovers of a SISO loop, polished (angles / omegas)."""
    dt = eng.dt
    hi_end = np.pi if dt > 0 else np.inf
    # poles on the boundary (integrators, within their error bound: a Jordan block at z = 1
    # splits by eps^(1/k)): crossings are not sought within 1e-10 of them
    w, e = _eig_analysis(eng.s.A)
    if dt > 0:
        on = np.abs(np.abs(w) - 1.0) <= np.maximum(1e-10, e)
        bpoles = np.abs(np.angle(w[on]))
    else:
        on = np.abs(w.real) <= np.maximum(1e-10 * np.maximum(1.0, np.abs(w)), e)
        bpoles = np.abs(w[on].imag)
    scale = np.pi if dt > 0 else max(eng.normA, 1.0)

    def near_pole(x):
        return bpoles.size and np.min(np.abs(bpoles - x)) <= 1e-10 * max(scale, abs(x))

    def L_at(x):
        return eng.H(x)[0, 0]

    def logmag(x):
        with np.errstate(divide="ignore"):
            return np.log(np.abs(L_at(x)))

    def negarg(x):
        return np.angle(-L_at(x))

    def roots_of(fun, cands, extra=()):
        cands = np.concatenate([np.asarray(cands, float), np.asarray(extra, float)])
        cands = _unique_sorted(cands[(cands >= 0) & (cands <= hi_end)])
        cands = np.array([c for c in cands if not near_pole(c)])
        out = []
        for k, c in enumerate(cands):
            lo = 0.5 * (cands[k - 1] + c) if k > 0 else 0.0
            hi = 0.5 * (cands[k + 1] + c) if k + 1 < cands.size else (hi_end if dt > 0 else 4 * c + scale)
            if (dt > 0 and c in (0.0, np.pi)) or c == 0.0:
                r = c if fun is negarg or abs(fun(np.array([c]))[0]) <= 1e-9 else None
            else:
                # do not bracket across a boundary pole
                for bp in bpoles:
                    if lo < bp < c:
                        lo = 0.5 * (bp + c)
                    if c < bp < hi:
                        hi = 0.5 * (bp + c)
                r = _polish(fun, float(c), lo, hi, max(scale if dt > 0 else abs(c), 1e-300))
            if r is not None:  # a root within 1e-6 of an end where fun vanishes is the end
                for e in ([0.0, np.pi] if dt > 0 else [0.0]):
                    if abs(r - e) <= 1e-6 * (1.0 if dt > 0 else max(abs(c), 1e-300)) \
                            and abs(fun(np.array([e]))[0]) <= 1e-9:
                        r = e
            if r is not None and not near_pole(r):
                out.append(r)
        return _unique_sorted(out, 1e-13)

    gc = roots_of(logmag, eng.level_crossings(1.0))
    gc = gc[gc > 0]  # |L(0)| = 1 is not a gain crossover (python-control: frequencies > 0)
    ends = [0.0, np.pi] if dt > 0 else [0.0]
    pc_c = eng.phase_crossings()
    pc_c = np.concatenate([pc_c, ends])
    pc_c = pc_c[[not near_pole(x) for x in pc_c]] if pc_c.size else pc_c
    if pc_c.size:  # only candidates on (or next to) the negative real axis
        Lc = eng.H(pc_c)[0, 0]
        pc_c = pc_c[np.isfinite(Lc) & (Lc.real < 0)]
    pcs = roots_of(negarg, pc_c)
    if pcs.size:
        # on the negative real axis, and not a zero of L on the boundary (|L| at rounding level:
        # e.g. the z = -1 zero of a Tustin filter, where L(-1) = -3e-15 is no crossing)
        Lp = eng.H(pcs)[0, 0]
        zp = _points(pcs, dt)
        zero = np.abs(Lp) <= 64 * eng.ev.error_estimate(zp)
        zz = eng.zeros()
        if zz.size:
            sc = np.ones(pcs.size) if dt > 0 else np.maximum(np.abs(zp), 1e-8 * max(eng.normA, 1.0))
            zero |= np.min(np.abs(zp[:, None] - zz[None, :]), axis=1) <= 1e-8 * sc
        pcs = pcs[np.isfinite(Lp) & (Lp.real < 0) & ~zero]
    return gc, pcs


@_one_blas_thread
def margins(L: SystemLike, Ts: float | None = None) -> Margins:
    """Gain, phase and stability margins of a SISO loop model, every crossover found exactly.

    Parameters
    ----------
    L : control.StateSpace, control.TransferFunction, tuple
        The loop (negative feedback around ``L``): any SISO description accepted by
        :func:`freqresp`. Poles on the unit circle (integrators, ``z = 1``) are allowed.
    Ts : float, optional
        Sampling time for a tuple.

    Returns
    -------
    Margins
        ``gm`` (absolute) and ``gm_db``, ``pm_deg``, their frequencies, every gain and phase
        crossover with its margin, ``sm = min |1 + L|`` and its frequency; frequencies in Hz.

    Raises
    ------
    TypeError
        A description that is not accepted.
    ValueError
        ``L`` is not SISO, or ``1 + D = 0``; the errors of :func:`freqresp`'s parsing.

    Notes
    -----
    *Gain crossovers* (``|L| = 1``): the unimodular eigenvalues of the level-set pencil of
    :func:`peak_gain` at level 1 -- for ``L = N/D`` the same roots as
    ``N(z) N(1/z) - D(z) D(1/z)`` on the circle, without forming that polynomial. *Phase
    crossovers* (``Im L = 0``): the unimodular eigenvalues of the system pencil of
    ``L(z) - L(1/z)`` (``N(z) D(1/z) - N(1/z) D(z)`` on the circle), plus ``theta = 0`` and
    ``theta = pi`` where ``L`` is real by symmetry; kept where ``Re L < 0``. Each candidate is
    polished by Brent's method on the real function ``log|L(e^{j theta})|`` resp.
    ``arg(-L(e^{j theta}))`` inside a bracket found next to it; a candidate without a sign change
    (a pencil eigenvalue near, not on, the circle) is dropped, and so is a phase crossover at a
    zero of ``L`` (``|L|`` at rounding level, or a transmission zero within ``1e-8``: the
    ``z = -1`` zero of a Tustin filter, where a realisation gives ``L(-1) = -3e-15``, is not a
    crossing of the negative real axis). No grid is used. The stability
    margin is ``1 / peak_gain(1/(1+L), stable_only=False)``, exact to the default tolerance.

    Sign conventions and choices follow python-control 0.10.2 ``stability_margins``
    (``control/margins.py``): ``gm = 1/|L|`` at a phase crossover; ``pm = mod(angle L, 360) -
    180``; among several crossovers the reported GM is the one with the smallest
    ``|log gm|`` (``|L|`` closest to 1 in the log sense, so ``gm < 1`` is possible) and the
    reported PM the one with the smallest ``|pm|``; the first in frequency on ties.
    One deliberate difference: python-control keeps the roots with angle in ``[0, pi)`` and so
    never reports a phase crossover **at Nyquist** (``L(-1) < 0``); here it is one of the
    phase crossovers, since the Nyquist curve does cross the negative real axis there.

    Examples
    --------
    >>> m = margins(([0.0, 0.5], [1.0, -1.0]), Ts=1e-3)    # 0.5 z^-1 / (1 - z^-1)
    >>> round(m.gm, 12), round(m.gm_freq_hz, 6)              # |L| = 0.25 at Nyquist
    (4.0, 500.0)
    """
    s = _parse_loop(L, Ts, "compute margins loop by loop")
    dt = s.dt
    if s.n == 0:
        gc, pcs = np.zeros(0), np.zeros(0)
        d = s.D[0, 0]
        if d < 0:
            pcs = np.array([0.0])
        eng = _Engine(s)
    else:
        eng = _Engine(s)
        gc, pcs = _loop_crossings(eng)
    Lg = eng.H(gc)[0, 0] if gc.size else np.zeros(0, complex)
    Lp = eng.H(pcs)[0, 0] if pcs.size else np.zeros(0, complex)
    gc_pm = _pm_deg(Lg)
    with np.errstate(divide="ignore"):
        pc_gm = 1.0 / np.abs(Lp)
    gc_f, pc_f = _hz(gc, dt), _hz(pcs, dt)
    gm, gm_db, pm, fpm, fgm = _select(gc_f, gc_pm, pc_f, pc_gm)
    S = closed_loop(control.ss(s.A, s.B, s.C, s.D, dt))
    pk = peak_gain(S, stable_only=False)
    sm = 0.0 if not np.isfinite(pk.value) else (1.0 / pk.value if pk.value > 0 else float("inf"))
    return Margins(gm, gm_db, pm, fgm, fpm, tuple(float(x) for x in gc_f), tuple(float(x) for x in gc_pm),
                   tuple(float(x) for x in pc_f), tuple(float(x) for x in pc_gm), float(sm),
                   float(pk.freq_hz), float(dt), False)


@_one_blas_thread
def frf_margins(freq_hz: ArrayLike, L: ArrayLike) -> Margins:
    """Margins from FRF data of a SISO loop: verdicts **on the measured lines** only.

    Parameters
    ----------
    freq_hz : array_like
        Strictly increasing frequencies in Hz (``>= 0``), at least 2.
    L : array_like
        Complex loop response ``(n_freq,)`` on those lines, finite and nonzero.

    Returns
    -------
    Margins
        With ``on_measured_lines=True`` and ``Ts=None``. Crossovers are located between
        adjacent lines by linear interpolation of ``log|L|`` and of the unwrapped phase: a gain
        crossover where ``log|L|`` changes sign (its phase margin from the interpolated phase), a
        phase crossover where the unwrapped phase passes an odd multiple of 180 degrees (its
        ``|L|`` from the interpolated ``log|L|``). The same sign conventions and choices as
        :func:`margins` (python-control's): the PM can be negative (an unstable loop) and the GM
        below 1 (negative dB) when the crossover closest to ``|L| = 1`` has ``|L| > 1``. ``sm`` is
        the smallest ``|1 + L|`` over the lines.

    Raises
    ------
    TypeError
        Real (magnitude-only) or non-numeric ``L``.
    ValueError
        A bad grid (fewer than 2 lines, not increasing, negative), a length mismatch, non-finite
        values or exact zeros in ``L``.

    Notes
    -----
    Nothing is known between the lines: a resonance narrower than the line spacing can hide a
    crossover, and the phase is unwrapped assuming less than 180 degrees between adjacent lines.
    With a model, use :func:`margins`. These verdicts are "on the measured lines".

    Examples
    --------
    >>> import numpy as np
    >>> f = np.linspace(1.0, 400.0, 4000)
    >>> z = np.exp(2j * np.pi * f * 1e-3)
    >>> m = frf_margins(f, 0.5 / (z - 1.0))
    >>> m.on_measured_lines, round(m.pm_deg, 3)
    (True, 75.522)
    """
    f, Lv = check_frf(freq_hz, L, None, "L", layout="single", nonzero=True)
    if f.size < 2:
        raise ValueError("freq_hz must hold at least 2 lines to locate crossovers")
    lm = np.log(np.abs(Lv))
    ph = np.unwrap(np.angle(Lv))
    df = np.diff(f)
    # gain crossovers: log|L| changes sign between lines i and i + 1 (or vanishes on a line)
    a, b = lm[:-1], lm[1:]
    last = np.arange(a.size) == a.size - 1
    take = (a == 0) | ((b == 0) & last) | (a * b < 0)
    i = np.flatnonzero(take)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(a[i] == 0, 0.0, np.where((b[i] == 0) & last[i], 1.0, a[i] / (a[i] - b[i])))
    gcf = f[i] + t * df[i]
    gcp = _pm_deg(np.exp(1j * (ph[i] + t * (ph[i + 1] - ph[i]))))
    # phase crossovers: unwrapped phase through pi + 2 pi k (every k between lines i and i + 1)
    u = (ph - np.pi) / (2 * np.pi)
    lo, hi = np.minimum(u[:-1], u[1:]), np.maximum(u[:-1], u[1:])
    k0 = np.ceil(lo)
    cnt = np.maximum(np.floor(hi) - k0 + 1, 0).astype(int)
    i = np.repeat(np.arange(cnt.size), cnt)
    k = k0[i] + (np.arange(i.size) - np.repeat(np.cumsum(cnt) - cnt, cnt))
    du = u[i + 1] - u[i]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(du == 0, 0.0, (k - u[i]) / du)
    pcf = f[i] + t * df[i]
    pcg = np.exp(-(lm[i] + t * (lm[i + 1] - lm[i])))

    def dedupe(x, y):
        if not x.size:
            return np.zeros(0), np.zeros(0)
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        o = np.argsort(x, kind="stable")
        x, y = x[o], y[o]
        keep = np.concatenate([[True], np.diff(x) > 1e-12 * np.maximum(1.0, x[1:])])
        return x[keep], y[keep]

    gcf, gcp = dedupe(gcf, gcp)
    pcf, pcg = dedupe(pcf, pcg)
    gm, gm_db, pm, fpm, fgm = _select(gcf, gcp, pcf, pcg)
    d = np.abs(1.0 + Lv)
    j = int(np.argmin(d))
    return Margins(gm, gm_db, pm, fgm, fpm, tuple(float(x) for x in gcf), tuple(float(x) for x in gcp),
                   tuple(float(x) for x in pcf), tuple(float(x) for x in pcg), float(d[j]), float(f[j]),
                   None, True)


# =============================================================================================
# one model at many arbitrary points, many times (compiled: root finding over many loops)
# =============================================================================================
def _pr_tri(zr, zi, Tr, Ti, rr, ri, xr, xi):  # pragma: no cover - compiled by _point_kernel
    # x[:, j] = (z_j I - T)^-1 r[:, j], T upper triangular: back substitution, the points in the
    # inner loops (each point's operations in the same order whatever the other points)
    n, k = rr.shape
    for i in range(n - 1, -1, -1):
        for j in range(k):
            xr[i, j] = rr[i, j]
            xi[i, j] = ri[i, j]
        for m in range(i + 1, n):
            tr, ti = Tr[i, m], Ti[i, m]
            for j in range(k):
                xr[i, j] += tr * xr[m, j] - ti * xi[m, j]
                xi[i, j] += tr * xi[m, j] + ti * xr[m, j]
        for j in range(k):
            dr, di = zr[j] - Tr[i, i], zi[j] - Ti[i, i]
            m2 = dr * dr + di * di
            ar, ai = xr[i, j], xi[i, j]
            xr[i, j] = (ar * dr + ai * di) / m2
            xi[i, j] = (ai * dr - ar * di) / m2


def _pr_cmul(Mr, Mi, xr, xi, yr, yi):  # pragma: no cover - compiled by _point_kernel
    # y = M x (complex M, points in the inner loop, a fixed order per point)
    p, n = Mr.shape
    k = xr.shape[1]
    for q in range(p):
        for j in range(k):
            yr[q, j] = 0.0
            yi[q, j] = 0.0
        for m in range(n):
            a, b = Mr[q, m], Mi[q, m]
            for j in range(k):
                yr[q, j] += a * xr[m, j] - b * xi[m, j]
                yi[q, j] += a * xi[m, j] + b * xr[m, j]


def _pr_kernel(zr, zi, Tr, Ti, Qr, Qi, ur, ui, Ab, Bb, Vr, Vi, Cb, D, refine, outr, outi):  # pragma: no cover
    # PointResponse at the points z: back substitution, `refine` refinement steps, output sum
    tri, cmul = _PR_TRI, _PR_CMUL  # the compiled _pr_tri, _pr_cmul (globals, set by _point_kernel)
    n = Tr.shape[0]
    k = zr.shape[0]
    p = D.shape[0]
    rr, ri = np.empty((n, k)), np.empty((n, k))
    yr, yi = np.empty((n, k)), np.empty((n, k))
    for i in range(n):
        for j in range(k):
            rr[i, j] = ur[i]
            ri[i, j] = ui[i]
    tri(zr, zi, Tr, Ti, rr, ri, yr, yi)
    if refine == 0:  # H = D + (C Q) y
        cmul(Vr, Vi, yr, yi, outr, outi)
        for q in range(p):
            for j in range(k):
                outr[q, j] += D[q]
        return
    xr, xi = np.empty((n, k)), np.empty((n, k))
    cmul(Qr, Qi, yr, yi, xr, xi)
    Qhr, Qhi = Qr.T.copy(), -Qi.T
    sr, si = np.empty((n, k)), np.empty((n, k))
    for _ in range(refine):
        # residual of the balanced system: s = B - (z x - A x), A real
        for i in range(n):
            for j in range(k):
                sr[i, j] = Bb[i] - (zr[j] * xr[i, j] - zi[j] * xi[i, j])
                si[i, j] = -(zr[j] * xi[i, j] + zi[j] * xr[i, j])
            for m in range(n):
                a = Ab[i, m]
                for j in range(k):
                    sr[i, j] += a * xr[m, j]
                    si[i, j] += a * xi[m, j]
        cmul(Qhr, Qhi, sr, si, rr, ri)
        tri(zr, zi, Tr, Ti, rr, ri, yr, yi)
        cmul(Qr, Qi, yr, yi, sr, si)
        for i in range(n):
            for j in range(k):
                xr[i, j] += sr[i, j]
                xi[i, j] += si[i, j]
    for q in range(p):
        for j in range(k):
            outr[q, j] = D[q]
            outi[q, j] = 0.0
        for m in range(n):
            c = Cb[q, m]
            for j in range(k):
                outr[q, j] += c * xr[m, j]
                outi[q, j] += c * xi[m, j]


_PR_JIT: dict = {}
_PR_TRI = _PR_CMUL = None


def _point_kernel():
    """The compiled :func:`_pr_kernel` of :class:`PointResponse` (numba, compiled on first use and
    cached on disk: module-level functions, so every process reuses one compilation; no
    ``fastmath``: IEEE arithmetic in the written order)."""
    global _PR_TRI, _PR_CMUL
    if "kernel" not in _PR_JIT:
        from numba import njit

        opts = {"cache": True, "nogil": True, "error_model": "numpy"}
        _PR_TRI = njit(**opts)(_pr_tri)
        _PR_CMUL = njit(**opts)(_pr_cmul)
        _PR_JIT["kernel"] = njit(**opts)(_pr_kernel)
    return _PR_JIT["kernel"]




class PointResponse:
    """``H(z) = D + C (z I - A)^-1 B`` of one fixed discrete model with **one input**, at any
    complex points, many times: the evaluator of loops refined point by point (root finding and
    golden sections over many drives, :mod:`hddlib.production`).

    The arithmetic of :func:`freqresp`, compiled per point: ``[[A, B], [C, 0]]`` balanced by a
    diagonal similarity in powers of two (exact), the complex Schur form ``A = Q T Q^H`` computed
    once (at construction), then per point one back substitution with ``z I - T`` and ``refine``
    steps of iterative refinement against the balanced ``A`` (``refine=2``, the default, as
    :func:`freqresp`: backward stable, agreement with it to ~1e-13 relative on lightly damped
    drive loops; ``refine=0`` skips the refinement: about six times cheaper, relative error up to
    ``~n eps cond(z I - A)``, enough to *locate* a root that a refined value then reports).

    Unlike :func:`freqresp` (vectorised solves by BLAS blocks of points), every point's value is
    computed by the same operations in the same order whatever the other points of the call: a
    batch of points of many loops gives each loop the same numbers bit for bit whatever the batch
    (numba, no ``fastmath``). Points are not checked against the poles (a point at a pole gives
    ``inf``/``nan``, as a root finder's trial point may): use :func:`freqresp` for a response
    that must not meet a pole.

    Parameters
    ----------
    sys : control.StateSpace or tuple
        A discrete model with one input: python-control ``StateSpace`` (``dt > 0``) or
        ``(A, B, C, D)`` with ``Ts``.
    Ts : float, optional
        Sampling time in s for a tuple.

    Raises
    ------
    TypeError, ValueError
        As :func:`freqresp` for the description; ``ValueError`` for a continuous-time model, a
        transfer function (realise it in state space first) or more than one input.

    Examples
    --------
    >>> import numpy as np
    >>> H = PointResponse(([[0.5]], [[1.0]], [[1.0]], [[0.0]]), Ts=1e-3)   # 1 / (z - 0.5)
    >>> complex(H(np.array([1.0 + 0j]))[0, 0])
    (2+0j)
    """

    def __init__(self, sys: SystemLike, Ts: float | None = None) -> None:
        if isinstance(sys, control.TransferFunction):
            raise ValueError("PointResponse needs a state-space model; realise the transfer function "
                             "first (control.ss(sys)) or use freqresp")
        s = _parse(sys, Ts)
        if s.dt <= 0:
            raise ValueError(f"PointResponse needs a discrete model (Ts > 0), got dt={s.dt!r}")
        if s.D.shape[1] != 1:
            raise ValueError(f"PointResponse evaluates models with one input, got {s.D.shape[1]} inputs; "
                             "evaluate each input's column (sys[:, j]) on its own")
        self.dt, self.n, self.p = s.dt, s.n, s.D.shape[0]
        self._D = np.ascontiguousarray(s.D[:, 0], dtype=float)
        ev = _SSEval(s)
        if self.n == 0:
            return
        self.poles = ev.poles.copy()
        C = np.ascontiguousarray
        self._T = (C(ev.T.real), C(ev.T.imag))
        self._Q = (C(ev.Q.real), C(ev.Q.imag))
        self._u = (C(ev.Bq[:, 0].real), C(ev.Bq[:, 0].imag))
        V = ev.Cb.astype(complex) @ ev.Q
        self._V = (C(V.real), C(V.imag))
        self._Ab, self._Bb, self._Cb = C(ev.Ab), C(ev.Bb[:, 0]), C(ev.Cb)

    def __call__(self, z: ArrayLike, refine: int = 2) -> np.ndarray:
        """The response at the points ``z`` (complex, any shape): ``(outputs, *z.shape)``.

        ``refine``: steps of iterative refinement (``0``, ``1`` or ``2``; class docstring)."""
        if isinstance(refine, bool) or refine not in (0, 1, 2):
            raise ValueError(f"refine must be 0, 1 or 2 (steps of iterative refinement), got {refine!r}")
        zz = np.asarray(z, dtype=complex)
        zf = zz.ravel()
        if self.n == 0:
            return np.broadcast_to(self._D.astype(complex)[:, None], (self.p, zf.size)).reshape(
                (self.p,) + zz.shape).copy()
        outr, outi = np.empty((self.p, zf.size)), np.empty((self.p, zf.size))
        with np.errstate(all="ignore"):
            _point_kernel()(np.ascontiguousarray(zf.real), np.ascontiguousarray(zf.imag), *self._T, *self._Q,
                            *self._u, self._Ab, self._Bb, *self._V, self._Cb, self._D, int(refine), outr, outi)
        return (outr + 1j * outi).reshape((self.p,) + zz.shape)
