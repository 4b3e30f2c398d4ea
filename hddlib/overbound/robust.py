"""A simple robustly stabilising controller designed from an uncertainty weight (Fig. 4).

Kinney et al. (Section VI-D) need a complementary sensitivity ``T`` for the control-relevant bound
and generate it from "a robustly stabilizing controller for the uncertainty weighting filter" of
the relative-error bound; they do not say which. Here: the one-knob loop

    K(z) = k [(1 - rho) z / (z - rho)]^2,   rho = exp(-2 pi f_c Ts)     (in z)

a second-order low-pass (DC gain ``k``, roll-off above the corner ``f_c``) on the nominal model
``P_o``, with the **largest** gain ``k`` such that

1. the nominal closed loop ``T = P_o K / (1 + P_o K)`` is stable (closed-loop poles inside the
   unit circle), and
2. ``|W(e^{jw}) T(e^{jw})| <= target`` (default 0.8) on a dense grid — the small-gain
   robust-stability test for the multiplicative set ``(1 + W Delta) P_o``, ``||Delta|| < 1``
   (Eq. 3, condition (1) with ``W_2 = 0``).

Above ``f_c`` the loop gain rolls off as ``1/f^2``, so ``T`` is near ``k P/(1 + k P)`` below the
corner and small beyond; the gain is limited by the suspension resonances, where ``|W|`` is
large. The corner is chosen from a few candidates, the one giving the widest band with
``|T| >= 1/sqrt(2)``. An integrator is avoided on purpose: the PZT path measured with the VCM held by a PD
loop has (nearly) zero DC gain, and an integrator pole at ``z = 1`` next to the fitted model's
zeros near ``z = 1`` gives a closed-loop pole on the wrong side of the unit circle. ``k`` is found
by a logarithmic scan followed by bisection between the last admissible and first inadmissible
gain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..frequency import check_grid, evaluate

__all__ = ["RobustDesign", "lag_controller", "complementary_sensitivity", "closed_loop_stable",
           "design_robust_lag"]


def lag_controller(k: float, corner_hz: float, Ts: float, n_poles: int = 2):
    """``K(z) = k [(1 - rho) z/(z - rho)]^m``, ``rho = exp(-2 pi corner_hz Ts)``, ``m = n_poles``:
    DC gain ``k`` and an ``m``-th order roll-off above ``corner_hz``
    (``control.TransferFunction``, ``dt = Ts``, polynomials in z)."""
    import control

    if not (np.isfinite(k) and k > 0):
        raise ValueError(f"k must be a positive gain, got {k!r}")
    if not (np.isfinite(corner_hz) and 0 < corner_hz < 0.5 / Ts):
        raise ValueError(f"corner_hz must be in (0, Nyquist), got {corner_hz!r}")
    if int(n_poles) != n_poles or n_poles < 1:
        raise ValueError(f"n_poles must be an integer >= 1, got {n_poles!r}")
    rho = float(np.exp(-2 * np.pi * corner_hz * Ts))
    one = control.TransferFunction([1 - rho, 0.0], [1.0, -rho], Ts)
    K = control.TransferFunction([k], [1.0], Ts)
    for _ in range(int(n_poles)):
        K = K * one
    return K


def complementary_sensitivity(P, K, freq_hz) -> np.ndarray:
    """``T = PK/(1+PK)`` on ``freq_hz`` (Hz) from python-control systems ``P`` and ``K``."""
    L = evaluate(P, freq_hz) * evaluate(K, freq_hz)
    return L / (1.0 + L)


def closed_loop_stable(P, K) -> tuple[bool, float]:
    """Nominal stability of the unity feedback loop of ``P`` and ``K`` (discrete): returns
    ``(stable, largest closed-loop pole radius)``."""
    import control

    cl = control.feedback(control.ss(P) * control.ss(K), 1)
    r = float(np.max(np.abs(np.linalg.eigvals(np.asarray(cl.A))))) if cl.nstates else 0.0
    return r < 1.0, r


@dataclass
class RobustDesign:
    """Result of :func:`design_robust_lag` (``crossover_hz``: highest frequency with ``|L| >= 1``)."""

    K: object
    k: float
    corner_hz: float
    bandwidth_hz: float
    peak_WT: float
    pole_radius: float
    crossover_hz: float
    target: float


def _admissible(P, W, k, corner_hz, Ts, f, target):
    K = lag_controller(k, corner_hz, Ts)
    stable, rad = closed_loop_stable(P, K)
    if not stable:
        return False, np.inf, rad
    T = complementary_sensitivity(P, K, f)
    peak = float(np.max(np.abs(evaluate(W, f) * T)))
    return peak <= target, peak, rad


def _design_one(P_o, W, f, corner_hz, target, k_min, k_max, n_scan, n_bisect, Ts):
    gains = np.geomspace(k_min, k_max, n_scan)
    good = bad = None
    for k in gains:
        if _admissible(P_o, W, k, corner_hz, Ts, f, target)[0]:
            good = k
        elif good is not None:
            bad = k
            break
    if good is None:
        return None
    if bad is not None:
        lo, hi = good, bad
        for _ in range(n_bisect):
            mid = np.sqrt(lo * hi)
            if _admissible(P_o, W, mid, corner_hz, Ts, f, target)[0]:
                lo = mid
            else:
                hi = mid
            if hi / lo < 1 + 1e-3:
                break
        good = lo
    _, peak, rad = _admissible(P_o, W, good, corner_hz, Ts, f, target)
    K = lag_controller(good, corner_hz, Ts)
    L = evaluate(P_o, f) * evaluate(K, f)
    T = np.abs(L / (1 + L))
    above = np.flatnonzero(np.abs(L) >= 1.0)
    fc = float(f[above[-1]]) if above.size else float("nan")
    band = np.flatnonzero(T >= 1 / np.sqrt(2))
    bw = float(f[band[-1]]) if band.size else 0.0
    return RobustDesign(K=K, k=float(good), corner_hz=float(corner_hz), bandwidth_hz=bw, peak_WT=peak,
                        pole_radius=rad, crossover_hz=fc, target=target)


def design_robust_lag(P_o, W, freq_check, corners_hz=(100.0, 300.0, 1000.0, 3000.0),
                      target: float = 0.8, k_min: float = 1e-4, k_max: float = 1e4, n_scan: int = 41,
                      n_bisect: int = 30) -> RobustDesign:
    """Largest gain ``k`` of :func:`lag_controller` with a stable nominal loop and
    ``max |W T| <= target`` on ``freq_check``, for each corner in ``corners_hz``; returns the design
    with the widest ``|T| >= 1/sqrt(2)`` band (``bandwidth_hz``; ties: larger ``k``).

    ``P_o`` and ``W`` are discrete python-control systems with the same ``dt``; ``freq_check``
    (Hz) should be a fine grid over the whole band up to Nyquist. Raises ``ValueError`` when no
    gain in ``[k_min, k_max]`` is admissible for any corner.
    """
    if not (0 < target <= 1):
        raise ValueError(f"target must be in (0, 1], got {target!r}")
    Ts = float(P_o.dt)
    f = check_grid(freq_check, Ts=Ts, name="freq_check")
    designs = [d for c in corners_hz
               if (d := _design_one(P_o, W, f, c, target, k_min, k_max, n_scan, n_bisect, Ts)) is not None]
    if not designs:
        raise ValueError(f"no gain in [{k_min:g}, {k_max:g}] satisfies |W T| <= {target} with a stable loop")
    return max(designs, key=lambda d: (d.bandwidth_hz, d.k))
