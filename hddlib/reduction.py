"""Balanced truncation and Hankel singular values, correct for discrete time.

python-control 0.10.2's ``balred``/``balanced_reduction`` treats every system as continuous (a
discrete model comes back with ``dt=0``) and its ``hankel_singular_values`` refuses discrete
systems (see ``shared/notes/facts.md``). This module does it from the Gramians:

* discrete time (``dt > 0``): ``A P A' - P + B B' = 0`` and ``A' Q A - Q + C' C = 0``
  (``scipy.linalg.solve_discrete_lyapunov``);
* continuous time: ``A P + P A' + B B' = 0`` and ``A' Q + Q A + C' C = 0``.

The Hankel singular values are ``sigma_i = sqrt(lambda_i(P Q))``. Balanced truncation uses the
square-root method (Laub et al.; the method MATLAB's ``balred`` uses, named in Chen & Tomizuka,
Section VI): with factors ``P = R R'`` and ``Q = S S'`` and the SVD ``S' R = U Sigma V'``,
``T = R V_r Sigma_r^{-1/2}``, ``T^+ = Sigma_r^{-1/2} U_r' S'``, the reduced model is
``(T^+ A T, T^+ B, C T, D)``. For a stable system the truncation error obeys
``sigma_{r+1} <= ||G - G_r||_inf <= 2 (sigma_{r+1} + ... + sigma_n)`` in both time domains.
"""

from __future__ import annotations

import control
import numpy as np
import scipy.linalg as sla

from .validation import check_choice, check_int

__all__ = ["ssbal", "gramians", "hankel_singular_values", "balanced_truncation", "cancel_pole_zero_pairs",
           "PAIR_REL_CHANGE"]

#: Default of :func:`cancel_pole_zero_pairs`: a pole-zero pair is cancelled when removing it changes
#: the response by at most this fraction anywhere on the unit circle (1 %, 0.086 dB).
PAIR_REL_CHANGE: float = 0.01


def ssbal(sys) -> control.StateSpace:
    """The same system in a diagonally scaled state basis with balanced ``[[A, B], [C, 0]]``.

    A similarity transform (input-output behaviour unchanged) like MATLAB's ``ssbal``, computed
    with ``scipy.linalg.matrix_balance`` (powers of two, so no rounding). Models printed with huge
    gains (the Chen-Tomizuka VCM gain is 2.04e21) otherwise give Gramians that are numerically
    indefinite. Keeps ``dt``. Raises ``TypeError`` for a non-LTI object.
    """
    if not isinstance(sys, control.LTI):
        raise TypeError(f"sys must be a python-control StateSpace or TransferFunction, got {type(sys).__name__}")
    ss = control.ss(sys)
    A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    for nm, m in zip("ABCD", (A, B, C, D)):
        if not np.all(np.isfinite(m)):
            raise ValueError(f"sys.{nm} contains non-finite values; the model is not usable")
    n = A.shape[0]
    if n == 0:
        return ss
    M = np.block([[A, B], [C, np.zeros((C.shape[0], B.shape[1]))]])
    _, (scale, _) = sla.matrix_balance(M, permute=False, separate=True)
    t = scale[:n]
    args = (A * t[None, :] / t[:, None], B / t[:, None], C * t[None, :], D)
    return control.ss(*args, ss.dt) if ss.dt else control.ss(*args)


def _abcd(sys):
    if not isinstance(sys, control.LTI):
        raise TypeError(f"sys must be a python-control StateSpace or TransferFunction, got {type(sys).__name__}")
    ss = control.ss(sys)
    dt = ss.dt
    if dt is True:
        raise ValueError("sys has an unspecified sampling time (dt=True); give it a numeric Ts")
    discrete = bool(dt) and dt > 0
    if ss.nstates == 0:
        raise ValueError("sys has no states; there is nothing to reduce")
    ss = ssbal(ss)
    A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    eig = np.linalg.eigvals(A)
    if discrete:
        rho = float(np.max(np.abs(eig)))
        if rho >= 1.0:
            raise ValueError(
                f"sys must be asymptotically stable (spectral radius {rho:.6g} >= 1); balanced "
                "truncation here is for stable systems: split off the unstable part first"
            )
    else:
        a = float(np.max(eig.real))
        if a >= 0.0:
            raise ValueError(
                f"sys must be asymptotically stable (max Re(pole) = {a:.6g} >= 0); balanced "
                "truncation here is for stable systems: split off the unstable part first"
            )
    return A, B, C, D, (float(dt) if discrete else 0.0)


def _psd_factor(X: np.ndarray) -> np.ndarray:
    """A factor ``R`` with ``X = R R'`` for a symmetric positive semidefinite ``X`` (via eigh)."""
    X = 0.5 * (X + X.T)
    w, V = np.linalg.eigh(X)
    w = np.clip(w, 0.0, None)
    return V * np.sqrt(w)


def gramians(sys) -> tuple[np.ndarray, np.ndarray]:
    """Controllability and observability Gramians ``(P, Q)`` of a stable LTI system.

    The Gramians are those of the realisation ``ssbal(sys)`` (a diagonal rescaling of the states
    of ``sys``); the Hankel singular values do not depend on the realisation.

    Discrete time when ``sys.dt > 0`` (Stein equations), continuous otherwise (Lyapunov
    equations). Raises ``ValueError`` for an unstable system, ``TypeError`` for a non-LTI object.
    """
    A, B, C, _, dt = _abcd(sys)
    if dt:
        P = sla.solve_discrete_lyapunov(A, B @ B.T)
        Q = sla.solve_discrete_lyapunov(A.T, C.T @ C)
    else:
        P = sla.solve_continuous_lyapunov(A, -B @ B.T)
        Q = sla.solve_continuous_lyapunov(A.T, -C.T @ C)
    return 0.5 * (P + P.T), 0.5 * (Q + Q.T)


def hankel_singular_values(sys) -> np.ndarray:
    """Hankel singular values of a stable system, in decreasing order (discrete or continuous).

    Computed as the singular values of ``S' R`` with ``P = R R'``, ``Q = S S'`` (equal to
    ``sqrt(eig(P Q))`` but better conditioned). Raises ``ValueError`` for an unstable system.
    """
    P, Q = gramians(sys)
    R, S = _psd_factor(P), _psd_factor(Q)
    return np.linalg.svd(S.T @ R, compute_uv=False)


def balanced_truncation(sys, order: int, method: str = "truncate") -> tuple[control.StateSpace, np.ndarray]:
    """Square-root balanced truncation of a stable system to ``order`` states.

    Works for discrete time (``dt > 0``, keeps ``dt``) and continuous time. Returns
    ``(reduced StateSpace, hsv)`` where ``hsv`` are all Hankel singular values of ``sys``
    (decreasing). The reduced model is stable and ``||sys - reduced||_inf <= 2 * sum(hsv[order:])``.

    ``method="truncate"`` (default) keeps the ``order`` leading states of the balanced realisation
    (same ``D``: a strictly proper model stays strictly proper). ``method="matchdc"`` is the
    singular-perturbation variant (MATLAB ``balred``'s default ``'MatchDC'``): the discarded states
    are set to their steady state, so the DC gain is exact but ``D`` changes; in discrete time
    ``A_r = A11 + A12 (I - A22)^-1 A21`` etc.

    Raises ``ValueError`` when ``order`` is not an integer in ``1 .. n``, when it exceeds the
    number of numerically nonzero Hankel singular values (the model is not minimal: choose a
    lower order), when truncation would split a repeated value ``hsv[order-1] == hsv[order]``,
    for an unknown ``method`` and for an unstable ``sys``.
    """
    check_choice(method, "method", ("truncate", "matchdc"))
    A, B, C, D, dt = _abcd(sys)
    n = A.shape[0]
    order = check_int(order, "order", min_value=1)
    if order > n:
        raise ValueError(f"order must be an integer between 1 and {n} (the number of states), got {order!r}")
    P, Q = gramians(sys)
    R, S = _psd_factor(P), _psd_factor(Q)
    U, sig, Vt = np.linalg.svd(S.T @ R)
    k = int(np.sum(sig > 1e-11 * sig[0]))  # numerically minimal order
    if order > k:
        raise ValueError(
            f"order {order} exceeds the number of numerically nonzero Hankel singular values ({k}); "
            "the extra states are not minimal, choose a lower order"
        )
    if order < n and abs(sig[order - 1] - sig[order]) <= 1e-10 * sig[0]:
        raise ValueError(
            f"hsv[{order - 1}] and hsv[{order}] are equal ({sig[order - 1]:.6g}); truncating between "
            "them is not unique, choose order-1 or order+1"
        )
    keep = order if method == "truncate" else k
    s_r = sig[:keep] ** -0.5
    T = R @ Vt[:keep].T * s_r
    Ti = (s_r[:, None]) * (U[:, :keep].T @ S.T)
    Ab, Bb, Cb, Db = Ti @ A @ T, Ti @ B, C @ T, D.copy()
    if method == "matchdc" and keep > order:
        r = order
        A11, A12, A21, A22 = Ab[:r, :r], Ab[:r, r:], Ab[r:, :r], Ab[r:, r:]
        M = (np.eye(keep - r) - A22) if dt else -A22
        X = np.linalg.solve(M, np.hstack([A21, Bb[r:]]))
        XA, XB = X[:, :r], X[:, r:]
        Ab, Bb, Cb, Db = A11 + A12 @ XA, Bb[:r] + A12 @ XB, Cb[:, :r] + Cb[:, r:] @ XA, Db + Cb[:, r:] @ XB
    red = control.ss(Ab, Bb, Cb, Db, dt) if dt else control.ss(Ab, Bb, Cb, Db)
    return red, sig


def cancel_pole_zero_pairs(sys, rel_change: float = PAIR_REL_CHANGE) -> tuple[control.StateSpace, list]:
    """Remove the near-cancelling pole-zero pairs of a stable discrete SISO system, by a stated rule.

    A truncated model can keep a pole and a zero so close that together they do nothing to the
    response but still count as a state, and a pole of that pair may sit where the rest of the
    model has none (seen: a pair at ``z = -0.99995`` in a reduced compensator whose other poles are
    inside ``|z| < 0.96``). Such a pole is almost uncontrollable or unobservable: closed around a
    plant it stays a closed-loop pole at the same place.

    **The rule.** The factor of a pole ``p`` and a zero ``q`` is ``(z - q)/(z - p)``; on the unit
    circle it differs from 1 by ``|p - q|/|z - p|``, largest at the point of the circle nearest
    to ``p``: ``max_{|z|=1} |(z - q)/(z - p) - 1| = |p - q|/(1 - |p|)``. A pair is cancelled when
    that number is at most ``rel_change`` (default :data:`PAIR_REL_CHANGE`, 1 %): removing it
    changes the response by at most that fraction at every frequency. Pairs are taken greedily,
    the closest (in this measure) first, each zero used once; complex pairs go with their
    conjugates. The gain is then rescaled so that the DC gain ``H(1)`` is unchanged; with one
    pair of change ``c`` cancelled, the result differs from the input by at most ``2 c/(1 - c)``
    (relative) at any frequency (the pair's factor and the DC rescaling).

    Returns ``(reduced StateSpace, pairs)``: ``pairs`` is a list of ``(pole, zero, change)``
    (complex, complex, float) that were cancelled; with none, the input system itself (as a
    StateSpace, unchanged) and ``[]``.

    Raises ``TypeError`` for a non-LTI object, ``ValueError`` for a continuous-time, MIMO or
    unstable system, or a ``rel_change`` outside ``(0, 1)``.
    """
    if not isinstance(sys, control.LTI):
        raise TypeError(f"sys must be a python-control StateSpace or TransferFunction, got {type(sys).__name__}")
    ss = control.ss(sys)
    if not (ss.dt and ss.dt is not True and ss.dt > 0):
        raise ValueError("sys must be discrete time with a numeric sampling time (dt > 0)")
    if ss.ninputs != 1 or ss.noutputs != 1:
        raise ValueError(f"sys must be SISO, got {ss.noutputs} outputs x {ss.ninputs} inputs")
    try:
        rel_change = float(rel_change)
    except (TypeError, ValueError):
        raise TypeError(f"rel_change must be a number in (0, 1), got {rel_change!r}") from None
    if not 0.0 < rel_change < 1.0:
        raise ValueError(f"rel_change must be in (0, 1) (a fraction of the response), got {rel_change!r}")
    A, B, C, D, dt = _abcd(ss)  # checks stability (spectral radius < 1); a balanced realisation
    n = A.shape[0]
    poles = np.linalg.eigvals(A)
    zeros = np.asarray(control.ss(A, B, C, D, dt).zeros(), complex)
    zeros = zeros[np.isfinite(zeros)]
    if zeros.size == 0:
        return ss, []
    crit = np.abs(poles[:, None] - zeros[None, :]) / (1.0 - np.abs(poles))[:, None]
    used_p, used_z, pairs = set(), set(), []
    for k in np.argsort(crit, axis=None):
        i, j = np.unravel_index(k, crit.shape)
        if crit[i, j] > rel_change:
            break
        if i in used_p or j in used_z:
            continue
        used_p.add(int(i))
        used_z.add(int(j))
        pairs.append((complex(poles[i]), complex(zeros[j]), float(crit[i, j])))
    if not pairs:
        return ss, []
    p_keep = np.delete(poles, sorted(used_p))
    z_keep = np.delete(zeros, sorted(used_z))
    den = np.real(np.poly(p_keep)) if p_keep.size else np.ones(1)
    num = np.real(np.poly(z_keep)) if z_keep.size else np.ones(1)
    # H = k0 prod(z - q_i)/prod(z - p_i): k0 is the first nonzero Markov parameter (relative
    # degree r = n - number of finite zeros); dividing by a pair's factor f = (z - q)/(z - p)
    # changes H(1) by 1/f(1), so the DC gain is restored by prod f(1) (never 0: |q - 1| >= 1 - |p|
    # would give a change of at least 1)
    r = n - zeros.size
    k0 = D.item() if r == 0 else (C @ np.linalg.matrix_power(A, r - 1) @ B).item()
    k = k0 * np.real(np.prod([(1.0 - q) / (1.0 - p_) for p_, q, _ in pairs]))
    red = control.ss(control.tf(k * num, den, dt))
    return red, pairs
