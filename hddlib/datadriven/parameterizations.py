"""Fixed-order controller parameterisations in stable factors (Bagherieh & Horowitz, Eqs. 12-22).

A controller ``K = X Y^{-1}`` (Eq. 4) is described by stable factors ``X`` (``m`` outputs) and
``Y`` (scalar), each a polynomial in **z^-1** divided by a common, fixed denominator
``d(z^-1) = prod_j (1 - p_j z^-1)`` whose roots ``p_j`` (the *factor poles*) lie strictly inside
the unit circle. The unknowns are the numerator coefficients, so every factor value
``X(e^{jw}), Y(e^{jw})`` is linear in the coefficient vector ``rho`` (Eqs. 15-16). The factor
poles cancel in ``K = X/Y``: they shape only the factorisation (the filter ``F`` of the paper's
Lemma VI.0.1), not the controller's poles.

* ``kind="fir"`` (Eqs. 13-14, 19-20): ``X_c = sum_{j=0}^{n} x_{c,j} z^-j / d``,
  ``Y = sum_{j=0}^{n} y_j z^-j / d``; with every factor pole at the origin, ``d = 1`` (FIR).
* ``kind="integrator"`` (Eqs. 21-22): the first output carries an integrator ``z/(z-1)``:
  ``X_1 = q_1 / d``, ``X_c = (1 - z^-1) q_c / d`` for ``c >= 2``, ``Y = (1 - z^-1) q_y / d``,
  with every ``q`` of degree ``n-1`` in ``z^-1``. The paper's choice is ``d = 1 - alpha z^-1``
  (one pole at ``alpha``, the other ``n-1`` at the origin), the default here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np

from ..lti import polyval_zinv, zinv_powers

__all__ = ["ControllerParam", "simo_polys_to_ss", "poly_freq"]


def poly_freq(coef: np.ndarray, freq_hz: np.ndarray, Ts: float) -> np.ndarray:
    """Value of ``sum_j coef[..., j] z^-j`` at ``z = exp(j 2 pi f Ts)``; last axis of ``coef`` is j.

    A thin wrapper of :func:`hddlib.lti.polyval_zinv` with ``method="powers"`` (the monomial
    matrix by integer powers of ``z^-1`` times the coefficients), the arithmetic every design of
    this package was computed with."""
    return polyval_zinv(coef, freq_hz, Ts, method="powers")


@dataclass(frozen=True)
class ControllerParam:
    """Linear parameterisation of a SIMO controller ``K = X/Y`` with ``m`` outputs.

    The constructor takes the attributes below as its arguments.

    Attributes
    ----------
    n : int
        Order parameter of Eqs. 12-22, ``n >= 1``.
    m : int
        Number of controller outputs (plant inputs), ``m >= 1``.
    kind : str
        ``"fir"`` (Eqs. 13-14) or ``"integrator"`` (Eqs. 21-22, integrator in output 1).
    poles : tuple
        The factor poles (z-plane), ``n`` of them (complex ones in conjugate pairs), all
        ``|p| < 1``. Not given: filled in by the constructor, all at the origin (FIR) or
        ``(alpha, 0, ..., 0)`` (integrator).
    alpha : float
        The pole of Eqs. 21-22 used when ``poles`` is not given (integrator kind).

    Raises
    ------
    ValueError
        ``n < 1``, ``m < 1``, an unknown kind, or a factor pole on or outside the unit circle.
    """

    n: int
    m: int = 1
    kind: str = "fir"
    poles: tuple = field(default=())
    alpha: float = 0.5

    def __post_init__(self) -> None:
        if int(self.n) != self.n or self.n < 1:
            raise ValueError(f"order n must be an integer >= 1, got {self.n!r}")
        if int(self.m) != self.m or self.m < 1:
            raise ValueError(f"number of outputs m must be an integer >= 1, got {self.m!r}")
        if self.kind not in ("fir", "integrator"):
            raise ValueError(f"kind must be 'fir' or 'integrator', got {self.kind!r}")
        poles = tuple(self.poles)
        if not poles:
            poles = (0.0,) * self.n if self.kind == "fir" else (float(self.alpha),) + (0.0,) * (self.n - 1)
        if len(poles) != self.n:
            raise ValueError(f"poles must list n={self.n} factor poles, got {len(poles)}")
        if np.any(np.abs(np.asarray(poles, complex)) >= 1):
            raise ValueError("factor poles must lie strictly inside the unit circle (|p| < 1)")
        object.__setattr__(self, "poles", poles)

    # --- sizes -----------------------------------------------------------------------------
    @property
    def n_num(self) -> int:
        """Coefficients per numerator (``n+1`` FIR, ``n`` integrator structure)."""
        return self.n + 1 if self.kind == "fir" else self.n

    @property
    def n_coef(self) -> int:
        """Length of ``rho``: ``m`` numerators of X, then Y's numerator."""
        return (self.m + 1) * self.n_num

    def denominator(self) -> np.ndarray:
        """Coefficients of ``d(z^-1)`` (real), lowest power first."""
        d = np.real(np.poly(np.asarray(self.poles, complex)))
        return d

    # --- polynomials ---------------------------------------------------------------------
    def split(self, rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``rho`` -> (``(m, n_num)`` free numerator coefficients of X, ``(n_num,)`` of Y)."""
        rho = np.asarray(rho, float)
        if rho.shape != (self.n_coef,):
            raise ValueError(f"rho must have shape ({self.n_coef},), got {rho.shape}")
        c = rho.reshape(self.m + 1, self.n_num)
        return c[: self.m], c[self.m]

    def numerators(self, rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Full numerators in z^-1 of X (``(m, deg+1)``) and Y, the fixed factors included."""
        qx, qy = self.split(rho)
        if self.kind == "fir":
            return qx.copy(), qy.copy()
        one_m = np.array([1.0, -1.0])
        deg = self.n + 1
        X = np.zeros((self.m, deg))
        X[0, : self.n] = qx[0]
        for c in range(1, self.m):
            X[c] = np.convolve(one_m, qx[c])
        return X, np.convolve(one_m, qy)

    # --- frequency responses -------------------------------------------------------------
    def basis(self, freq_hz: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
        """Frequency responses of the basis functions (Eqs. 19-20, 21-22).

        Returns ``(BX, BY)``: ``BX`` of shape ``(m, n_freq, n_coef)`` and ``BY`` ``(n_freq, n_coef)``
        such that ``X_c(e^{jw_k}) = BX[c, k] @ rho`` and ``Y(e^{jw_k}) = BY[k] @ rho``.
        """
        f = np.asarray(freq_hz, float)
        zinv = np.exp(-2j * np.pi * f * Ts)
        d = poly_freq(self.denominator(), f, Ts)
        mon = zinv_powers(f, Ts, self.n_num) / d[:, None]  # (F, n_num)
        integ = (1 - zinv)[:, None]
        BX = np.zeros((self.m, f.size, self.n_coef), complex)
        BY = np.zeros((f.size, self.n_coef), complex)
        for c in range(self.m):
            blk = mon if (self.kind == "fir" or c == 0) else integ * mon
            BX[c, :, c * self.n_num:(c + 1) * self.n_num] = blk
        BY[:, self.m * self.n_num:] = mon if self.kind == "fir" else integ * mon
        return BX, BY

    def factor_response(self, rho: np.ndarray, freq_hz: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
        """``X(e^{jw})`` as ``(m, n_freq)`` and ``Y(e^{jw})`` as ``(n_freq,)``."""
        BX, BY = self.basis(freq_hz, Ts)
        rho = np.asarray(rho, float)
        return BX @ rho, BY @ rho

    def controller_response(self, rho: np.ndarray, freq_hz: np.ndarray, Ts: float) -> np.ndarray:
        """``K(e^{jw}) = X/Y`` as ``(m, n_freq)``."""
        X, Y = self.factor_response(rho, freq_hz, Ts)
        return X / Y


def simo_polys_to_ss(nums: np.ndarray, den: np.ndarray, Ts: float) -> control.StateSpace:
    """State space of ``K_c = nums[c](z^-1) / den(z^-1)`` (common denominator, one input).

    Controllable canonical form; coefficients lowest power of ``z^-1`` first. ``den[0]`` must be
    non-zero (a causal controller). Returns a discrete ``control.StateSpace`` with ``dt=Ts``.
    """
    nums = np.atleast_2d(np.asarray(nums, float))
    den = np.asarray(den, float)
    if den[0] == 0:
        raise ValueError("den[0] must be non-zero: the controller would not be causal")
    L = max(nums.shape[1], den.size)
    num = np.zeros((nums.shape[0], L))
    num[:, : nums.shape[1]] = nums
    dd = np.zeros(L)
    dd[: den.size] = den
    # trim trailing zeros common to all
    while L > 1 and dd[L - 1] == 0 and np.all(num[:, L - 1] == 0):
        L -= 1
    num, dd = num[:, :L] / dd[0], dd[:L] / dd[0]
    nst = L - 1
    b0 = num[:, 0]
    if nst == 0:
        return control.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((num.shape[0], 0)), b0[:, None], Ts)
    A = np.zeros((nst, nst))
    A[0, :] = -dd[1:]
    A[1:, :-1] = np.eye(nst - 1)
    B = np.zeros((nst, 1))
    B[0, 0] = 1.0
    C = num[:, 1:] - b0[:, None] * dd[None, 1:]
    return control.ss(A, B, C, b0[:, None], Ts)
