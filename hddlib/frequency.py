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


def check_Ts(Ts: Any, name: str = "Ts") -> float:
    """Validate a sampling time in seconds and return it as a float.

    ``TypeError`` naming ``name`` if it is not a number, ``ValueError`` if it is not finite and
    positive. Every module of ``hddlib`` that takes a ``Ts`` checks it here.
    """
    try:
        T = float(Ts)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a positive sampling time in seconds, got {Ts!r}") from None
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"{name} must be a positive, finite sampling time in seconds, got {Ts!r}")
    return T


def check_grid(freq_hz: Any, Ts: float | None = None, name: str = "freq_hz") -> np.ndarray:
    """Validate a frequency grid and return it as a float array.

    Raises ``ValueError`` naming ``name`` when the grid is empty, not one-dimensional, non-finite,
    negative, not strictly increasing, or (for ``Ts`` given) reaches the Nyquist frequency
    ``1/(2 Ts)``.
    """
    f = np.asarray(freq_hz, dtype=float)
    if f.ndim != 1 or f.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array of frequencies in Hz, got shape {f.shape}")
    if not np.all(np.isfinite(f)):
        raise ValueError(f"{name} contains non-finite values; pass finite frequencies in Hz")
    if np.any(f < 0):
        raise ValueError(f"{name} contains negative frequencies; pass frequencies >= 0 Hz")
    if f.size > 1 and np.any(np.diff(f) <= 0):
        raise ValueError(f"{name} must be strictly increasing; sort it and drop duplicates")
    if Ts is not None:
        Ts = check_Ts(Ts)
        nyq = 0.5 / Ts
        if f[-1] >= nyq:
            raise ValueError(
                f"{name} reaches {f[-1]:.6g} Hz, at or above the Nyquist frequency {nyq:.6g} Hz "
                f"of Ts={Ts:.6g} s; keep every frequency below 1/(2 Ts)"
            )
    return f


def linear_grid(f_min: float, f_max: float, n: int) -> np.ndarray:
    """``n`` linearly spaced frequencies from ``f_min`` to ``f_max`` Hz (inclusive)."""
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer number of points, got {n!r}")
    if not (0 <= f_min < f_max):
        raise ValueError(f"need 0 <= f_min < f_max, got f_min={f_min!r}, f_max={f_max!r}")
    return np.linspace(f_min, f_max, int(n))


def log_grid(f_min: float, f_max: float, n: int) -> np.ndarray:
    """``n`` logarithmically spaced frequencies from ``f_min`` to ``f_max`` Hz (inclusive)."""
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer number of points, got {n!r}")
    if not (0 < f_min < f_max):
        raise ValueError(f"need 0 < f_min < f_max, got f_min={f_min!r}, f_max={f_max!r}")
    return np.geomspace(f_min, f_max, int(n))


def evaluate(sys: Any, freq_hz: Any) -> np.ndarray:
    """Frequency response of a python-control LTI system on a grid in Hz.

    Continuous systems are evaluated at ``s = j 2 pi f``, discrete ones at
    ``z = exp(j 2 pi f Ts)``. Returns a complex array of shape ``(n_freq,)`` for a SISO system
    and ``(n_out, n_in, n_freq)`` otherwise. A discrete system must not be evaluated at or above
    its Nyquist frequency (``ValueError``).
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
        n = A.shape[0]
        out = np.empty((C.shape[0], B.shape[1], f.size), dtype=complex)
        if n == 0:
            out[:] = D[:, :, None]
        else:
            # Hessenberg form makes each solve O(n^2); scipy's solver is robust near resonances.
            import scipy.linalg as sla

            H, Qh = sla.hessenberg(A, calc_q=True)
            Bh, Ch = Qh.T @ B, C @ Qh
            eye = np.eye(n)
            for k, p in enumerate(pts):
                out[:, :, k] = Ch @ sla.solve(p * eye - H, Bh) + D
    else:
        out = np.asarray(sys(pts), dtype=complex)
        if out.ndim == 1:
            out = out[None, None, :]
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
        f = check_grid(self.freq_hz, Ts=self.Ts)
        r = np.asarray(self.response, dtype=complex)
        if r.shape[-1] != f.size or r.ndim not in (1, 2):
            raise ValueError(
                f"response must have shape (n_freq,) or (n_units, n_freq) with n_freq={f.size}, "
                f"got {r.shape}"
            )
        if not np.all(np.isfinite(r)):
            raise ValueError("response contains non-finite values; drop or re-measure those points")
        if self.coherence is not None:
            c = np.asarray(self.coherence, dtype=float)
            if c.shape != r.shape:
                raise ValueError(f"coherence must have the shape of response {r.shape}, got {c.shape}")
            object.__setattr__(self, "coherence", c)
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
    """Peak magnitude of a SISO response sampled on a grid (a lower bound of the H-infinity norm)."""
    return float(np.max(np.abs(np.asarray(H))))


def h2_norm_grid(H: Any, freq_hz: Any, Ts: float) -> float:
    """H2 norm of a discrete-time SISO response from samples on ``[0, Nyquist)``.

    Trapezoidal rule for ``sqrt( (1/pi) \\int_0^pi |H(e^{jw})|^2 dw )``; accurate only when the grid
    resolves the response and spans the band where it matters.
    """
    f = check_grid(freq_hz, Ts=Ts)
    w = 2 * np.pi * f * Ts
    return float(np.sqrt(np.trapezoid(np.abs(np.asarray(H)) ** 2, w) / np.pi))
