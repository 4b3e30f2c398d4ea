"""Discrete-time track-following simulation of the simulated drive.

The closed loop runs at the drive's sampling rate ``Ts``. Every block (actuators discretised by
zero-order hold, controllers, add-on filters) is a discrete state-space system; the loop is
assembled ONCE into a single discrete state-space system and then simulated with a fast, exact
block-lifted recursion (:func:`simulate_ss`), several million samples per second for a
30th-order loop on this machine (``benchmarks/bench_hardware.py``).

Signals (Bagherieh & Horowitz, Fig. 3; Chen & Tomizuka, Figs. 1-3), all positions in nm::

    y_v = P_v (u_v + w_v)        VCM output; w_v = input disturbance (e.g. rotational vibration)
    y_m = P_m (u_m + w_m)        PZT / milli-actuator output; w_m = PZT input disturbance
    y   = y_v + y_m              head position
    e   = r - y                  position error (true PES); r = runout / track motion, everything
                                 that moves the head off the track at the output (RRO, NRRO,
                                 fan-induced vibration, audio vibration as seen at the head)
    e_m = e + n                  measured PES; n = sensor (measurement) noise
    e_c = e_m + A [e_m, e_c]     controller input; A = optional add-on block (Youla Q, Fig. 3 of
                                 Chen & Tomizuka); without add-on e_c = e_m

and one of the controller structures

* ``"siso"``: single-stage VCM loop, ``u_v = K_v e_c`` (no PZT);
* ``"parallel"``: SIDO dual-stage loop with parallel controllers, ``u_v = K_v e_c``,
  ``u_m = K_m e_c``;
* ``"decoupled"``: sensitivity decoupling (Bagherieh & Horowitz Fig. 3 and Eq. 42; Chen &
  Tomizuka Sec. VI with ``C_1 = C_v (1 + C_2 P̂_2)``): ``u_m = K_m e_c``,
  ``ŷ_m = Ĝ_m u_m``, ``u_v = K_v (e_c + ŷ_m)``. Then ``E_{r→e} = S_v S_m`` with
  ``S_v = 1/(1 + P_v K_v)`` and ``S_m = 1/(1 + P_m K_m)`` when ``Ĝ_m = P_m``;
* ``"sido"``: a general single-input dual-output controller ``[u_v; u_m] = K e_c`` (for example
  ``K̄`` of Bagherieh & Horowitz Eq. 42 or ``[C_1; C_2]`` of Chen & Tomizuka Fig. 1).

Polynomials and transfer functions are python-control objects; the papers' filters printed in
powers of ``z^-1`` must be entered as python-control discrete transfer functions (``dt = Ts``)
whose numerator/denominator are in powers of ``z`` (multiply through by ``z^n``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import control
import numpy as np
import scipy.linalg as sla
import scipy.signal
from numpy.typing import ArrayLike

from ..frequency import check_Ts
from ..validation import as_generator, check_int, check_real_array, is_time_series

if TYPE_CHECKING:
    from collections.abc import Sequence
    from typing import Protocol, TypeAlias

    from ..validation import SeedLike

    class Sampler(Protocol):
        """A disturbance that draws its own samples (e.g. those of :mod:`hddlib.hardware.disturbances`)."""

        def sample(self, n: int, Ts: float, rng: np.random.Generator) -> ArrayLike: ...

    #: A disturbance as :func:`resolve_signal` takes it: ``None``, a noise level, a time series, a
    #: :class:`Sampler` or a list/tuple of these (summed).
    SignalSpec: TypeAlias = "float | ArrayLike | Sampler | Sequence[SignalSpec] | None"
    #: A discrete state-space model as :func:`simulate_ss` takes it.
    StateSpaceLike: TypeAlias = control.StateSpace | tuple[ArrayLike, ...] | list[ArrayLike]

__all__ = [
    "UnstableLoopError",
    "as_discrete",
    "simulate_ss",
    "simulate_ss_direct",
    "frequency_response",
    "resolve_signal",
    "ServoLoop",
    "ServoResult",
    "three_sigma",
    "pes_spectrum",
]

#: Closed-loop inputs of :class:`ServoLoop`, in order.
LOOP_INPUTS = ("runout", "noise", "vcm_input", "pzt_input")
#: Closed-loop outputs of :class:`ServoLoop`, in order.
LOOP_OUTPUTS = ("pes", "pes_measured", "u_vcm", "u_pzt", "y_vcm", "y_pzt", "y", "controller_input")


class UnstableLoopError(ValueError):
    """The assembled closed loop is not asymptotically stable.

    ``max_pole_modulus`` carries the largest closed-loop pole modulus (>= 1)."""

    def __init__(self, message: str, max_pole_modulus: float):
        super().__init__(message)
        self.max_pole_modulus = float(max_pole_modulus)


# --------------------------------------------------------------------------------------------
# discrete state-space helpers
# --------------------------------------------------------------------------------------------
def as_discrete(sys: control.LTI | float, Ts: float, name: str = "sys") -> control.StateSpace:
    """Return ``sys`` as a discrete ``control.StateSpace`` with sampling time ``Ts`` (seconds).

    * a continuous LTI system is discretised by zero-order hold (``control.sample_system``, in
      state space, so high-order modal models stay well conditioned);
    * a discrete system must have ``dt == Ts`` (relative tolerance 1e-9);
    * a real number is a static gain.

    Raises ``TypeError`` for other objects and ``ValueError`` (naming ``name``) for a mismatched
    or unspecified sampling time or a non-finite model.
    """
    Ts = check_Ts(Ts)
    if isinstance(sys, (int, float, np.integer, np.floating)) and not isinstance(sys, bool):
        if not np.isfinite(sys):
            raise ValueError(f"{name} is a non-finite static gain")
        return control.ss([], [], [], [[float(sys)]], dt=Ts)
    if not isinstance(sys, control.LTI):
        raise TypeError(f"{name} must be a python-control LTI system or a number, got {type(sys).__name__}")
    if control.isctime(sys, strict=True):
        ss = control.ss(sys)
        out = control.sample_system(ss, Ts, method="zoh")
    else:
        dt = sys.dt
        if dt is True or dt is None:
            raise ValueError(f"{name} has an unspecified sampling time; create it with dt={Ts!r}")
        if abs(dt - Ts) > 1e-9 * Ts:
            raise ValueError(f"{name} has dt={dt!r} s but the loop runs at Ts={Ts!r} s; resample it")
        out = control.ss(sys)
    mats = [np.asarray(m, dtype=float) for m in (out.A, out.B, out.C, out.D)]
    if not all(np.all(np.isfinite(m)) for m in mats):
        raise ValueError(f"{name} has non-finite state-space matrices")
    return out


def _mats(sys: control.StateSpace) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (sys.A, sys.B, sys.C, sys.D))
    n = sys.nstates
    A = A.reshape(n, n)
    B = B.reshape(n, sys.ninputs)
    C = C.reshape(sys.noutputs, n)
    D = D.reshape(sys.noutputs, sys.ninputs)
    return A, B, C, D


class _Lifted:
    """Precomputed block-lifted matrices of ``x[k+1] = A x[k] + B w[k], y[k] = C x[k] + D w[k]``.

    With block length ``L`` and ``W_b = [w[bL]; ...; w[bL+L-1]]``::

        x[(b+1)L] = A^L x[bL] + Γ W_b,        Y_b = O x[bL] + T W_b

    (``O`` the extended observability matrix, ``T`` the block-Toeplitz matrix of Markov
    parameters). The products over all blocks are single BLAS matrix products; only the
    recursion over block starts (``N/L`` steps of an ``n × n`` mat-vec) is sequential.
    """

    def __init__(self, A, B, C, D, L: int):
        n, m, p = A.shape[0], B.shape[1], C.shape[0]
        self.n, self.m, self.p, self.L = n, m, p, L
        self._A, self._B = A, B
        powers = [np.eye(n)]
        for _ in range(L):
            powers.append(A @ powers[-1])
        self.AL_T = powers[L].T.copy()
        self.Gam_T = np.hstack([powers[L - 1 - j] @ B for j in range(L)]).T.copy() if n else None
        self.O_T = np.vstack([C @ powers[i] for i in range(L)]).T.copy() if n else None
        markov = [D] + [C @ powers[i] @ B for i in range(L - 1)]
        T = np.zeros((L * p, L * m))
        for i in range(L):
            for j in range(i + 1):
                T[i * p:(i + 1) * p, j * m:(j + 1) * m] = markov[i - j]
        self.T_T = T.T.copy()

    def run(self, w: np.ndarray, x0: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        N = w.shape[0]
        L, n, m, p = self.L, self.n, self.m, self.p
        nb = -(-N // L)
        if nb * L != N:
            wp = np.zeros((nb * L, m))
            wp[:N] = w
        else:
            wp = w
        Wb = wp.reshape(nb, L * m)
        Y = Wb @ self.T_T
        x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).copy()
        if n:
            G = Wb @ self.Gam_T
            X = np.empty((nb, n))
            AL_T = self.AL_T
            for b in range(nb):
                X[b] = x
                x = x @ AL_T + G[b]
            Y += X @ self.O_T
            if nb * L != N:  # state at sample N, not at the padded end
                k = N - (nb - 1) * L
                x = X[-1]
                # replay the short last block with a direct recursion (k < L steps)
                x = _direct_state(self._A, self._B, x, wp[(nb - 1) * L:(nb - 1) * L + k])
        return Y.reshape(nb * L, p)[:N], x


def _direct_state(A, B, x, w):
    for k in range(w.shape[0]):
        x = A @ x + B @ w[k]
    return x


_LIFT_CACHE: dict[tuple, _Lifted] = {}


def _block_length(n: int, m: int, p: int) -> int:
    # cost per sample ~ L m p (Toeplitz) + n (m + p) ; sequential part ~ n^2 / L
    return 64 if m * p <= 12 else 32


def simulate_ss(sys: StateSpaceLike, w: ArrayLike, x0: ArrayLike | None = None, return_state: bool = False):
    """Simulate a discrete state-space system, fast and exactly.

    ``x[k+1] = A x[k] + B w[k]``, ``y[k] = C x[k] + D w[k]``, ``k = 0..N-1``, from ``x0``
    (zeros by default). ``sys`` is a discrete ``control.StateSpace`` or a tuple ``(A, B, C, D)``;
    ``w`` is ``(N,)`` for one input or ``(N, m)``. Returns ``y`` of shape ``(N, p)`` (and the
    final state ``x[N]`` when ``return_state``).

    The recursion is evaluated block-wise (block-lifted form, see :class:`_Lifted`): it is the
    same linear recursion, rearranged into BLAS matrix products, and agrees with the direct
    recursion :func:`simulate_ss_direct` to rounding error (tested). It does not diagonalise
    ``A``, so it is as robust as the direct recursion for repeated or clustered poles.

    Raises ``ValueError`` for non-finite data or mismatched shapes, ``TypeError`` for a ``sys``
    that is neither (a ``TransferFunction``: realise it first).
    """
    if isinstance(sys, control.StateSpace):
        if not control.isdtime(sys, strict=True):
            raise ValueError("sys must be a discrete-time system; discretise it first (as_discrete)")
        A, B, C, D = _mats(sys)
    else:
        if not (isinstance(sys, (tuple, list)) and len(sys) == 4):
            raise TypeError(f"sys must be a discrete control.StateSpace or a tuple (A, B, C, D), got "
                            f"{type(sys).__name__}" + ("; realise a transfer function first (control.ss(sys))"
                                                       if isinstance(sys, control.LTI) else ""))
        A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in sys)
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n or D.shape != (p, m):
        raise ValueError(f"inconsistent state-space shapes A{A.shape} B{B.shape} C{C.shape} D{D.shape}")
    for nm, M in zip("ABCD", (A, B, C, D)):
        if not np.all(np.isfinite(M)):
            raise ValueError(f"sys.{nm} contains non-finite values; the model is not usable")
    w = check_real_array(w, "w", ndim=(1, 2), nonempty=False)
    if w.ndim == 1:
        w = w[:, None]
    if w.ndim != 2 or w.shape[1] != m:
        raise ValueError(f"w must have shape (N, {m}) for a system with {m} input(s), got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError("w contains non-finite values")
    if x0 is not None:
        x0 = check_real_array(x0, "x0", nonempty=False).reshape(-1)
        if x0.size != n:
            raise ValueError(f"x0 must have {n} entries, got {x0.size}")
    if w.shape[0] == 0:
        y, x = np.zeros((0, p)), (np.zeros(n) if x0 is None else x0)
        return (y, x) if return_state else y
    L = _block_length(n, m, p)
    key = (A.tobytes(), B.tobytes(), C.tobytes(), D.tobytes(), L)
    lift = _LIFT_CACHE.get(key)
    if lift is None:
        lift = _Lifted(A, B, C, D, L)
        if len(_LIFT_CACHE) > 64:
            _LIFT_CACHE.clear()
        _LIFT_CACHE[key] = lift
    y, x = lift.run(np.ascontiguousarray(w), x0)
    return (y, x) if return_state else y


def simulate_ss_direct(sys: StateSpaceLike, w: ArrayLike, x0: ArrayLike | None = None) -> np.ndarray:
    """Reference implementation: the plain state-space recursion, one sample at a time.

    Same interface as :func:`simulate_ss` (without ``return_state``); slow (pure Python), for
    checking the fast simulator on short records.
    """
    if isinstance(sys, control.StateSpace):
        A, B, C, D = _mats(sys)
    else:
        A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in sys)
    w = np.asarray(w, dtype=float)
    if w.ndim == 1:
        w = w[:, None]
    x = np.zeros(A.shape[0]) if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
    y = np.empty((w.shape[0], C.shape[0]))
    for k in range(w.shape[0]):
        y[k] = C @ x + D @ w[k]
        x = A @ x + B @ w[k]
    return y


def frequency_response(sys: control.StateSpace, freq_hz: ArrayLike, chunk: int = 1024) -> np.ndarray:
    """SISO frequency response of a discrete ``control.StateSpace`` on many frequencies, fast.

    A thin wrapper of :func:`hddlib.frequency.evaluate` (the evaluator of
    :func:`hddlib.lti.freqresp`: balanced complex Schur form, triangular solves vectorised over
    ``chunk`` frequencies at a time, two refinement steps, ``z = exp(j 2 pi f Ts)``), for dense
    grids (thousands of points) on models of a few tens of states; 1024 frequencies a chunk keep
    the working set in cache (the last bits depend on how the grid is cut: keep the default for
    the book's digits). Raises ``ValueError`` for
    a non-SISO or continuous system, a frequency at or above Nyquist, non-finite matrices, or a
    frequency that is a pole of ``sys`` to working accuracy (e.g. 0 Hz for a rigid-body pole at
    ``z = 1``; the message names it).
    """
    from .. import lti
    from ..frequency import check_grid

    if not (isinstance(sys, control.StateSpace) and control.isdtime(sys, strict=True)):
        raise ValueError("sys must be a discrete control.StateSpace")
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise ValueError("sys must be SISO")
    f = check_grid(freq_hz, Ts=sys.dt)
    A, B, C, D = _mats(sys)
    if A.shape[0] == 0:
        return np.full(f.size, D[0, 0], dtype=complex)
    if not all(np.all(np.isfinite(M)) for M in (A, B, C, D)):
        raise ValueError("sys has non-finite state-space matrices")
    return lti._response(lti._Sys(A, B, C, D, float(sys.dt)), f, chunk=max(1, int(chunk)))[0, 0]


# --------------------------------------------------------------------------------------------
# interconnection of discrete blocks into one closed-loop state-space system
# --------------------------------------------------------------------------------------------
class _Net:
    """Linear interconnection of discrete state-space blocks.

    Signals are linear combinations (dicts) of block outputs ``("y", block, i)`` and external
    inputs ``("w", j)``. Algebraic loops (direct feedthroughs around a loop) are solved exactly;
    an ill-posed loop raises ``ValueError``.
    """

    def __init__(self, n_ext: int):
        self.n_ext = n_ext
        self.blocks: list[tuple[np.ndarray, ...]] = []
        self.inputs: list[list[dict] | None] = []

    @staticmethod
    def ext(j: int) -> dict:
        return {("w", j): 1.0}

    def add(self, sys: control.StateSpace) -> list[dict]:
        self.blocks.append(_mats(sys))
        self.inputs.append(None)
        b = len(self.blocks) - 1
        return [{("y", b, i): 1.0} for i in range(sys.noutputs)]

    def connect(self, outputs_of_block: list[dict], inputs: list[dict]) -> None:
        b = next(iter(outputs_of_block[0]))[1]
        m = self.blocks[b][1].shape[1]
        if len(inputs) != m:
            raise ValueError(f"block {b} has {m} inputs, {len(inputs)} connected")
        self.inputs[b] = inputs

    def build(self, outputs: list[dict], Ts: float) -> control.StateSpace:
        ns = [blk[0].shape[0] for blk in self.blocks]
        ms = [blk[1].shape[1] for blk in self.blocks]
        ps = [blk[2].shape[0] for blk in self.blocks]
        xo, uo, yo = np.cumsum([0] + ns), np.cumsum([0] + ms), np.cumsum([0] + ps)
        nx, nu, ny = xo[-1], uo[-1], yo[-1]
        A = np.zeros((nx, nx))
        B = np.zeros((nx, nu))
        C = np.zeros((ny, nx))
        D = np.zeros((ny, nu))
        for b, (Ab, Bb, Cb, Db) in enumerate(self.blocks):
            A[xo[b]:xo[b + 1], xo[b]:xo[b + 1]] = Ab
            B[xo[b]:xo[b + 1], uo[b]:uo[b + 1]] = Bb
            C[yo[b]:yo[b + 1], xo[b]:xo[b + 1]] = Cb
            D[yo[b]:yo[b + 1], uo[b]:uo[b + 1]] = Db

        def row(expr: dict) -> tuple[np.ndarray, np.ndarray]:
            ry, rw = np.zeros(ny), np.zeros(self.n_ext)
            for key, g in expr.items():
                if key[0] == "y":
                    ry[yo[key[1]] + key[2]] += g
                else:
                    rw[key[1]] += g
            return ry, rw

        My = np.zeros((nu, ny))
        Mw = np.zeros((nu, self.n_ext))
        for b, ins in enumerate(self.inputs):
            if ins is None:
                raise ValueError(f"block {b} has unconnected inputs")
            for i, expr in enumerate(ins):
                My[uo[b] + i], Mw[uo[b] + i] = row(expr)
        M = np.eye(ny) - D @ My
        if np.linalg.cond(M) > 1e12:
            raise ValueError("the loop has an ill-posed algebraic loop (I - D M singular); add a delay")
        F = np.linalg.solve(M, np.hstack([C, D @ Mw]))
        FC, FDw = F[:, :nx], F[:, nx:]
        Acl = A + B @ My @ FC
        Bcl = B @ (My @ FDw + Mw)
        Zy = np.zeros((len(outputs), ny))
        Zw = np.zeros((len(outputs), self.n_ext))
        for i, expr in enumerate(outputs):
            Zy[i], Zw[i] = row(expr)
        Ccl = Zy @ FC
        Dcl = Zy @ FDw + Zw
        if nx:
            # diagonal (power-of-two) state scaling: plant states in nm and controller states in
            # actuator units differ by many decades; balancing keeps frequency evaluation and the
            # lifted powers of A well conditioned without changing the input-output behaviour.
            _, (sc, _perm) = sla.matrix_balance(Acl, permute=False, separate=True)
            Acl = Acl * (1.0 / sc)[:, None] * sc[None, :]
            Bcl = Bcl / sc[:, None]
            Ccl = Ccl * sc[None, :]
        return control.ss(Acl, Bcl, Ccl, Dcl, dt=Ts)


def _lc(*terms: tuple[float, dict]) -> dict:
    """Linear combination ``sum g_i * s_i`` of signal dicts."""
    out: dict = {}
    for g, s in terms:
        for k, v in s.items():
            out[k] = out.get(k, 0.0) + g * v
    return out


# --------------------------------------------------------------------------------------------
# signals
# --------------------------------------------------------------------------------------------
def resolve_signal(spec: SignalSpec, n: int, Ts: float, rng: np.random.Generator,
                   name: str) -> np.ndarray | None:
    """Turn a disturbance specification into a time series of ``n`` samples (or ``None``).

    ``spec`` may be ``None`` (absent), a number (white Gaussian noise with that standard deviation,
    in the signal's units, e.g. nm), an array of ``n`` samples, an object with
    ``.sample(n, Ts, rng)`` (e.g. the disturbance objects of :mod:`hddlib.hardware.disturbances`),
    or a list/tuple of these (summed; each element gets its own child generator of ``rng``).

    Raises ``ValueError``/``TypeError`` naming ``name`` for negative or non-finite levels, arrays
    of the wrong length, non-finite samples, or unsupported objects.
    """
    if spec is None:
        return None
    if is_time_series(spec) and not isinstance(spec, np.ndarray):
        # a list/tuple of plain numbers is a time series, never a list of noise levels
        spec = np.asarray(spec, dtype=float)
    if isinstance(spec, (list, tuple)):
        if len(spec) == 0:
            return None
        children = rng.spawn(len(spec))
        parts = [resolve_signal(s, n, Ts, g, f"{name}[{i}]") for i, (s, g) in enumerate(zip(spec, children))]
        parts = [p for p in parts if p is not None]
        return np.sum(parts, axis=0) if parts else None
    if isinstance(spec, (int, float, np.integer, np.floating)) and not isinstance(spec, bool):
        level = float(spec)
        if not np.isfinite(level) or level < 0:
            raise ValueError(f"{name} must be a finite standard deviation >= 0, got {spec!r}")
        return None if level == 0 else level * rng.standard_normal(n)
    if hasattr(spec, "sample"):
        x = np.asarray(spec.sample(n, Ts, rng), dtype=float).reshape(-1)
        if x.size != n:
            raise ValueError(f"{name}.sample(n, Ts, rng) returned {x.size} samples, expected {n}")
    elif isinstance(spec, np.ndarray):
        if spec.dtype.kind not in "iuf":
            raise TypeError(f"{name} must be a real time series, got an array of dtype {spec.dtype}")
        if spec.ndim > 1 and sum(d > 1 for d in spec.shape) > 1:
            raise ValueError(f"{name} must be one time series of n={n} samples, got shape {spec.shape}")
        x = np.asarray(spec, dtype=float).reshape(-1)
        if x.size != n:
            raise ValueError(f"{name} has {x.size} samples but the simulation has n={n}")
    else:
        raise TypeError(
            f"{name} must be None, a noise level, an array of n samples, or an object with "
            f".sample(n, Ts, rng); got {type(spec).__name__}"
        )
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} contains non-finite samples")
    return x


def _describe(spec: SignalSpec) -> str | list | None:
    if spec is None:
        return None
    if isinstance(spec, (list, tuple)):
        return [_describe(s) for s in spec]
    if isinstance(spec, (int, float, np.integer, np.floating)):
        return f"white, sigma {float(spec):.4g}"
    if isinstance(spec, np.ndarray):
        return f"array of {spec.size} samples"
    return type(spec).__name__


def three_sigma(x: ArrayLike) -> float:
    """Three standard deviations of a record (mean removed), in the record's units.

    The HDD industry's measure of track-following accuracy (Bagherieh & Horowitz Sec. V-B; the
    IEEJ benchmark's 3σ of the head position). Raises ``ValueError`` for an empty or non-finite
    record.

    >>> three_sigma([1.0, -1.0, 1.0, -1.0])
    3.0
    """
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.size < 2:
        raise ValueError("x must have at least 2 samples")
    if not np.all(np.isfinite(a)):
        raise ValueError("x contains non-finite values")
    return float(3.0 * np.std(a))


def pes_spectrum(x: ArrayLike, Ts: float, nperseg: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One-sided power spectral density of a PES record by Welch's method.

    Hann window, 50 % overlap, mean removed; ``nperseg`` defaults to ``min(N, 4096)`` samples
    (resolution ``1/(nperseg Ts)`` Hz). Returns ``(freq_hz, psd)`` with ``psd`` in units² / Hz
    (nm²/Hz for a PES in nm), one-sided so that ``∫ psd df`` over ``[0, 1/(2Ts)]`` is the
    variance. Raises ``ValueError`` for bad ``Ts``/``nperseg`` or a non-finite record."""
    a = np.asarray(x, dtype=float).reshape(-1)
    Ts = check_Ts(Ts)
    if a.size < 8:
        raise ValueError("x must have at least 8 samples")
    if not np.all(np.isfinite(a)):
        raise ValueError("x contains non-finite values")
    if nperseg is None:
        nperseg = min(a.size, 4096)
    if int(nperseg) != nperseg or not 8 <= nperseg <= a.size:
        raise ValueError(f"nperseg must be an integer between 8 and len(x)={a.size}, got {nperseg!r}")
    f, p = scipy.signal.welch(a, fs=1.0 / Ts, window="hann", nperseg=int(nperseg), detrend="constant",
                              return_onesided=True, scaling="density")
    return f, p


# --------------------------------------------------------------------------------------------
# the track-following loop
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ServoResult:
    """Time records of one track-following simulation (``n`` samples at ``Ts``).

    Returned by :meth:`ServoLoop.simulate`; signals as in the module docstring, every record of
    shape ``(n,)``.

    Attributes
    ----------
    Ts : float
        Sampling time, s.
    pes : ndarray
        ``e = r - y``, the true position error, nm.
    pes_measured : ndarray
        ``e_m = e + n``, the measured PES (what the controller sees), nm.
    u_vcm : ndarray
        ``u_v``, the VCM command of the controller (actuator input units; the input disturbance
        ``w_v`` not included).
    u_pzt : ndarray or None
        ``u_m``, the PZT command (actuator input units); ``None`` in a single-stage loop.
    y_vcm : ndarray
        ``y_v = P_v (u_v + w_v)``, the VCM's contribution to the head position, nm.
    y_pzt : ndarray or None
        ``y_m = P_m (u_m + w_m)``, the PZT's contribution, nm; ``None`` in a single-stage loop.
    y : ndarray
        ``y = y_v + y_m``, the head position, nm.
    controller_input : ndarray
        ``e_c = e_m + A [e_m, e_c]``, the controller input with the add-on ``A``, nm (equal to
        ``pes_measured`` without add-on).
    meta : dict
        ``structure``, ``Ts``, ``n``, ``seed``, ``order`` (states of the closed loop) and
        ``disturbances`` (a description of each loop input);
        :func:`~hddlib.hardware.baseline.simulate_baseline` adds ``dropped_transient`` (samples
        cut from the start).
    """

    Ts: float
    pes: np.ndarray
    pes_measured: np.ndarray
    u_vcm: np.ndarray
    u_pzt: np.ndarray | None
    y_vcm: np.ndarray
    y_pzt: np.ndarray | None
    y: np.ndarray
    controller_input: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def time(self) -> np.ndarray:
        """Sample times in seconds."""
        return np.arange(self.pes.size) * self.Ts

    @property
    def pes_3sigma(self) -> float:
        """3σ of the true PES, nm."""
        return three_sigma(self.pes)


class ServoLoop:
    """A discrete-time track-following loop, assembled once, simulated fast.

    Parameters
    ----------
    vcm : LTI
        VCM model (continuous: discretised by ZOH at ``Ts``; or discrete with ``dt = Ts``),
        input in actuator units, output in nm.
    Kv : LTI or number
        VCM compensator (discrete, ``dt = Ts``). For ``structure="sido"`` pass the SIDO
        controller ``K`` (one input, two outputs ``[u_v, u_m]``) as ``Kv`` and leave ``Km`` None.
    pzt, Km : LTI, optional
        PZT / milli-actuator model (nm per input unit) and its compensator.
    structure : "siso" | "parallel" | "decoupled" | "sido"
        Controller structure (module docstring). Default: "siso" without ``pzt``, "decoupled"
        with it.
    pzt_model : LTI, optional
        ``Ĝ_m`` of the sensitivity-decoupling structure (Bagherieh & Horowitz Eq. 60 uses
        ``z^-1``; Chen & Tomizuka ``P̂_2 = 0.3674868 z^-1``). Default: the discretised ``pzt``.
    addon : LTI, optional
        Two-input, one-output discrete block ``A`` with ``e_c = e_m + A [e_m, e_c]`` (for the
        Youla add-on use :func:`hddlib.youla.youla_addon`).
    Ts : float
        Sampling time, seconds. Default: ``vcm.dt`` for a discrete ``vcm``.

    Raises
    ------
    ValueError, TypeError
        Inconsistent inputs, naming the argument.
    UnstableLoopError
        The closed loop is unstable.
    """

    def __init__(self, vcm: control.LTI | float, Kv: control.LTI | float,
                 pzt: control.LTI | float | None = None, Km: control.LTI | float | None = None, *,
                 structure: str | None = None, pzt_model: control.LTI | float | None = None,
                 addon: control.LTI | None = None, Ts: float | None = None):
        if Ts is None:
            if isinstance(vcm, control.LTI) and control.isdtime(vcm, strict=True) and vcm.dt is not True:
                Ts = float(vcm.dt)
            else:
                raise ValueError("Ts is required when vcm is continuous; pass Ts in seconds")
        self.Ts = float(Ts)
        if structure is None:
            structure = "siso" if pzt is None else "decoupled"
        if structure not in ("siso", "parallel", "decoupled", "sido"):
            raise ValueError(f"structure must be 'siso', 'parallel', 'decoupled' or 'sido', got {structure!r}")
        self.structure = structure
        Pv = as_discrete(vcm, self.Ts, "vcm")
        if Pv.ninputs != 1 or Pv.noutputs != 1:
            raise ValueError("vcm must be SISO (input -> head position in nm)")
        Kd = as_discrete(Kv, self.Ts, "Kv")
        if structure == "sido":
            if Kd.ninputs != 1 or Kd.noutputs != 2:
                raise ValueError("for structure='sido', Kv must be the SIDO controller (1 input, 2 outputs)")
            if Km is not None:
                raise ValueError("for structure='sido', pass the whole controller as Kv and leave Km=None")
        elif Kd.ninputs != 1 or Kd.noutputs != 1:
            raise ValueError("Kv must be SISO")
        dual = structure != "siso"
        if dual and pzt is None:
            raise ValueError(f"structure={structure!r} needs the pzt model")
        if not dual and (pzt is not None or Km is not None):
            raise ValueError("structure='siso' takes no pzt/Km; choose 'parallel', 'decoupled' or 'sido'")
        if structure in ("parallel", "decoupled") and Km is None:
            raise ValueError(f"structure={structure!r} needs the PZT compensator Km")
        if pzt_model is not None and structure != "decoupled":
            raise ValueError("pzt_model is used only by structure='decoupled'")

        net = _Net(len(LOOP_INPUTS))
        r, nse, wv, wm = (net.ext(j) for j in range(4))
        yv = net.add(Pv)[0]
        zero: dict = {}
        ym = zero
        if dual:
            Pm = as_discrete(pzt, self.Ts, "pzt")
            if Pm.ninputs != 1 or Pm.noutputs != 1:
                raise ValueError("pzt must be SISO (input -> PZT displacement in nm)")
            ym_out = net.add(Pm)
            ym = ym_out[0]
        y = _lc((1.0, yv), (1.0, ym))
        e = _lc((1.0, r), (-1.0, y))
        em = _lc((1.0, e), (1.0, nse))
        if addon is not None:
            Ad = as_discrete(addon, self.Ts, "addon")
            if Ad.ninputs != 2 or Ad.noutputs != 1:
                raise ValueError("addon must have two inputs [e_m, e_c] and one output (see hddlib.youla.youla_addon)")
            a_out = net.add(Ad)
            ec = _lc((1.0, em), (1.0, a_out[0]))
            net.connect(a_out, [em, ec])
        else:
            ec = em
        if structure == "sido":
            k_out = net.add(Kd)
            net.connect(k_out, [ec])
            uv, um = k_out
        elif structure == "siso":
            k_out = net.add(Kd)
            net.connect(k_out, [ec])
            uv, um = k_out[0], zero
        else:
            Kmd = as_discrete(Km, self.Ts, "Km")
            if Kmd.ninputs != 1 or Kmd.noutputs != 1:
                raise ValueError("Km must be SISO")
            km_out = net.add(Kmd)
            net.connect(km_out, [ec])
            um = km_out[0]
            kv_out = net.add(Kd)
            uv = kv_out[0]
            if structure == "parallel":
                net.connect(kv_out, [ec])
            else:
                Gm = Pm if pzt_model is None else as_discrete(pzt_model, self.Ts, "pzt_model")
                if Gm.ninputs != 1 or Gm.noutputs != 1:
                    raise ValueError("pzt_model must be SISO")
                gm_out = net.add(Gm)
                net.connect(gm_out, [um])
                net.connect(kv_out, [_lc((1.0, ec), (1.0, gm_out[0]))])
        net.connect([yv], [_lc((1.0, uv), (1.0, wv))])
        if dual:
            net.connect(ym_out, [_lc((1.0, um), (1.0, wm))])
        outs = [e, em, uv, um, yv, ym, y, ec]
        self.closed_loop: control.StateSpace = net.build(outs, self.Ts)
        """Closed loop as one discrete ``control.StateSpace``: inputs ``LOOP_INPUTS``
        (runout, noise, vcm_input, pzt_input), outputs ``LOOP_OUTPUTS``."""
        self.dual = dual
        self.order = self.closed_loop.nstates
        poles = np.linalg.eigvals(np.asarray(self.closed_loop.A)) if self.order else np.zeros(0)
        self.max_pole_modulus = float(np.max(np.abs(poles))) if poles.size else 0.0
        if self.max_pole_modulus >= 1.0:
            if addon is not None:
                Aa = np.asarray(Ad.A, dtype=float)
                ra = float(np.max(np.abs(np.linalg.eigvals(Aa)))) if Aa.size else 0.0
                if ra >= 1.0:
                    raise UnstableLoopError(
                        f"the closed loop is unstable because the add-on block is: its largest pole "
                        f"modulus is {ra:.6g} >= 1 (an unstable Q, N or D stays a closed-loop pole, "
                        "Theorem 2 of Chen & Tomizuka); use a stable Q", ra)
            raise UnstableLoopError(
                f"the closed loop is unstable: largest pole modulus {self.max_pole_modulus:.6g} >= 1; "
                "check the controller signs, gains and the structure",
                self.max_pole_modulus,
            )

    # ---- frequency domain ---------------------------------------------------------------
    def response(self, output: str, input: str, freq_hz: ArrayLike) -> np.ndarray:
        """Closed-loop frequency response from ``input`` (one of ``LOOP_INPUTS``) to ``output``
        (one of ``LOOP_OUTPUTS``) on ``freq_hz`` (Hz, below Nyquist)."""
        if output not in LOOP_OUTPUTS:
            raise ValueError(f"output must be one of {LOOP_OUTPUTS}, got {output!r}")
        if input not in LOOP_INPUTS:
            raise ValueError(f"input must be one of {LOOP_INPUTS}, got {input!r}")
        i, j = LOOP_OUTPUTS.index(output), LOOP_INPUTS.index(input)
        cl = self.closed_loop
        sub = control.ss(cl.A, np.asarray(cl.B)[:, [j]], np.asarray(cl.C)[[i], :],
                         np.asarray(cl.D)[i, j], dt=self.Ts)
        return frequency_response(sub, freq_hz)

    def sensitivity(self, freq_hz: ArrayLike) -> np.ndarray:
        """``E_{r→e}``: the sensitivity function of the whole loop (add-on included)."""
        return self.response("pes", "runout", freq_hz)

    # ---- time domain --------------------------------------------------------------------
    def simulate(self, n: int, runout: SignalSpec = None, noise: SignalSpec = None,
                 vcm_input: SignalSpec = None, pzt_input: SignalSpec = None, seed: SeedLike = 0) -> ServoResult:
        """Simulate ``n`` samples from rest.

        Parameters
        ----------
        n : int
            Number of samples (``>= 2``) at the loop's ``Ts``.
        runout, noise, vcm_input, pzt_input : optional
            Each ``None``, a white-noise level (one real number, the standard deviation), a time
            series of ``n`` samples (an ndarray, or a list/tuple of plain numbers: never read as
            several levels), an object with ``.sample(n, Ts, rng)``, or a list of such levels,
            series and objects (summed; see :func:`resolve_signal`). ``runout`` in nm at the
            output (``e = r - y``), ``noise`` in nm on the measured PES, ``vcm_input`` and
            ``pzt_input`` in actuator input units at the actuator inputs.
        seed : int, SeedSequence or Generator
            Random parts draw from ``numpy.random.default_rng(seed)``: one child generator per
            channel in the order runout, noise, vcm_input, pzt_input, so a channel's samples do
            not depend on which other channels are active. ``None`` is rejected (it would not be
            reproducible).

        Returns
        -------
        ServoResult

        Raises
        ------
        TypeError, ValueError
            A bad ``n``, seed or disturbance (wrong length, non-finite, negative level), or
            ``pzt_input`` on a single-stage loop.
        """
        n = check_int(n, "n", min_value=2)
        if not self.dual and pzt_input is not None:
            raise ValueError("pzt_input given but the loop is single-stage")
        rngs = as_generator(seed, "seed").spawn(4)
        specs = (runout, noise, vcm_input, pzt_input)
        sig = [resolve_signal(s, n, self.Ts, g, nm) for s, g, nm in zip(specs, rngs, LOOP_INPUTS)]
        active = [j for j, s in enumerate(sig) if s is not None]
        cl = self.closed_loop
        p = len(LOOP_OUTPUTS)
        if active:
            w = np.column_stack([sig[j] for j in active])
            A = np.asarray(cl.A, dtype=float)
            B = np.asarray(cl.B, dtype=float)[:, active]
            C = np.asarray(cl.C, dtype=float)
            D = np.asarray(cl.D, dtype=float)[:, active]
            Y = simulate_ss((A, B, C, D), w)
        else:
            Y = np.zeros((n, p))
        col = {name: Y[:, i] for i, name in enumerate(LOOP_OUTPUTS)}
        meta = {
            "structure": self.structure,
            "Ts": self.Ts,
            "n": n,
            "seed": seed,
            "order": self.order,
            "disturbances": {nm: _describe(s) for nm, s in zip(LOOP_INPUTS, specs)},
        }
        return ServoResult(
            Ts=self.Ts,
            pes=col["pes"],
            pes_measured=col["pes_measured"],
            u_vcm=col["u_vcm"],
            u_pzt=col["u_pzt"] if self.dual else None,
            y_vcm=col["y_vcm"],
            y_pzt=col["y_pzt"] if self.dual else None,
            y=col["y"],
            controller_input=col["controller_input"],
            meta=meta,
        )

