"""Stable factorisations of FRF data, ``G = M^-1 N`` (Bagherieh & Horowitz, Eqs. 3, 5-11, 41).

All functions work point-wise on frequency-response data: arrays whose last axis is frequency.
A plant population with ``n_in`` inputs and one output is stored as ``G`` of shape
``(l, n_in, n_freq)`` (``l`` plants). The factors are returned as ``N`` with the same shape and
``M`` of shape ``(l, n_freq)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..frequency import check_population as _check_population
from ..validation import check_int, check_Ts

__all__ = [
    "PlantFactors",
    "check_population",
    "factorize_stable",
    "factorize_with_controller",
    "factorize_marginal",
    "normalize_factors",
]


def check_population(freq_hz, G, Ts: float, name: str = "G", sorted_grid: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """:func:`hddlib.frequency.check_population` in the MISO layout: ``(freq_hz, G)``, ``G`` as ``(l, n_in, F)``.

    An adapter of the one population check (no check of its own): ``Ts`` is required (checked
    first), ``miso=True`` and zeros are allowed. Accepts ``(F,)`` (one SISO plant), ``(l, F)``
    (``l`` SISO plants) or ``(l, n_in, F)``. ``sorted_grid=False`` accepts an unsorted grid of
    unique frequencies (a design grid may append stability-only points after the band). Raises
    ``TypeError`` for real (magnitude-only) data or a ``Ts`` that is no number, and ``ValueError``
    for a bad grid or ``Ts``, a length mismatch, or non-finite data.
    """
    return _check_population(freq_hz, G, check_Ts(Ts), name, miso=True, nonzero=False, sorted_grid=sorted_grid)


def same_grid(*grids, names=None) -> np.ndarray:
    """Check that every grid is identical (plants must share one frequency grid); return it."""
    g0 = np.asarray(grids[0], float)
    for k, g in enumerate(grids[1:], 1):
        g = np.asarray(g, float)
        if g.shape != g0.shape or not np.allclose(g, g0, rtol=1e-12, atol=1e-9):
            nm = names[k] if names else f"grid {k}"
            raise ValueError(
                f"frequency grids differ between plants ({nm} vs the first); measure or interpolate "
                "every plant on one common grid"
            )
    return g0


@dataclass
class PlantFactors:
    """Stable factors of ``l`` MISO plants on one grid: ``G_i = N_i / M_i`` (Eq. 3).

    Attributes
    ----------
    freq_hz : ndarray
        The lines, Hz, shape ``(F,)`` (a design grid may be unsorted: design lines, then
        stability-only lines).
    N : ndarray
        Complex numerator factors on the lines, shape ``(l, n_in, F)`` (plants x inputs x lines),
        in the plant's units.
    M : ndarray
        Complex denominator factors on the lines, shape ``(l, F)`` (dimensionless).
    Ts : float
        Sampling time, s.
    """

    freq_hz: np.ndarray
    N: np.ndarray
    M: np.ndarray
    Ts: float

    @property
    def n_plants(self) -> int:
        return self.N.shape[0]

    @property
    def n_in(self) -> int:
        return self.N.shape[1]

    def plant(self) -> np.ndarray:
        """The plant data ``G = N/M`` as ``(l, n_in, F)``."""
        return self.N / self.M[:, None, :]


def factorize_stable(freq_hz, G, Ts: float) -> PlantFactors:
    """Eqs. 5-6 for a stable plant: ``N = G``, ``M = 1``."""
    f, G = check_population(freq_hz, G, Ts)
    return PlantFactors(f, G.copy(), np.ones((G.shape[0], f.size), complex), Ts)


def factorize_with_controller(freq_hz, G, Ts: float, K0, check_grid: bool = True) -> PlantFactors:
    """Eqs. 7-8 for an unstable (or marginally stable) plant and a stabilising controller ``K0``.

    ``K0`` is the controller's frequency response on the same grid, ``(n_in, F)`` (or ``(F,)``
    for one input); then ``N = G/(1 + G K0)`` and ``M = 1/(1 + G K0)``. These factors are stable
    exactly when ``K0`` stabilises every plant: that is the caller's responsibility (check it with
    the plant models or a Nyquist plot). Raises ``ValueError`` on shape mismatch or when
    ``1 + G K0`` vanishes on the grid. ``check_grid=False`` accepts an unsorted grid.
    """
    f, G = check_population(freq_hz, G, Ts, sorted_grid=check_grid)
    K0 = np.asarray(K0, complex)
    if K0.ndim == 1:
        K0 = K0[None, :]
    if K0.shape != (G.shape[1], f.size):
        raise ValueError(f"K0 must have shape (n_in, n_freq)=({G.shape[1]}, {f.size}), got {K0.shape}")
    if not np.all(np.isfinite(K0)):
        raise ValueError("K0 contains non-finite values on the grid")
    D = 1.0 + np.einsum("lif,if->lf", G, K0)
    if np.any(np.abs(D) < 1e-12):
        raise ValueError("1 + G K0 vanishes on the grid: K0 puts a closed-loop pole on the unit circle")
    return PlantFactors(f, G / D[:, None, :], 1.0 / D, Ts)


def factorize_marginal(freq_hz, G, Ts: float, n_int: int = 2) -> PlantFactors:
    """Eqs. 9-11 for a plant with ``n_int`` known poles at ``z = 1`` times a stable part.

    ``M = ((z-1)/z)^n_int = (1 - z^-1)^n_int`` and ``N = G M`` (the stable part ``G^0``).
    A double-integrator VCM uses ``n_int = 2``. Raises ``ValueError`` when the grid contains 0 Hz
    (``G`` is infinite there) or ``n_int < 0``.
    """
    f, G = check_population(freq_hz, G, Ts)
    n_int = check_int(n_int, "n_int", min_value=0)
    if n_int and f[0] == 0:
        raise ValueError("freq_hz contains 0 Hz, where a plant with poles at z=1 is infinite; start the grid above 0")
    M = (1 - np.exp(-2j * np.pi * f * Ts)) ** n_int
    return PlantFactors(f, G * M[None, None, :], np.broadcast_to(M, (G.shape[0], f.size)).copy(), Ts)


def normalize_factors(fac: PlantFactors, X: np.ndarray, Y: np.ndarray) -> tuple[PlantFactors, np.ndarray]:
    """Eq. 41: divide the factors by ``P = N X + M Y`` of the current controller factors.

    ``X``: ``(n_in, F)`` controller factor values, ``Y``: ``(F,)``. Returns the normalised factors
    (for which the same ``X, Y`` give ``P = 1``) and the ``P`` used, ``(l, F)``. Raises
    ``ValueError`` when ``P`` vanishes (the controller does not stabilise a plant).
    """
    P = np.einsum("lif,if->lf", fac.N, X) + fac.M * Y[None, :]
    if np.any(np.abs(P) < 1e-14) or not np.all(np.isfinite(P)):
        raise ValueError("N X + M Y vanishes or is not finite on the grid; the controller is not stabilising")
    return PlantFactors(fac.freq_hz, fac.N / P[:, None, :], fac.M / P, fac.Ts), P
