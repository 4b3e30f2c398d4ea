"""Closed loops from factorisations and the convex H-infinity / H2 / stability conditions.

Notation (Bagherieh & Horowitz, Eq. 23): for plant ``i`` with stable factors ``N_i`` (``1 x n_in``)
and ``M_i`` and controller factors ``X`` (``n_in x 1``), ``Y`` (scalar), every closed loop has
the scalar denominator ``P_i = N_i X + M_i Y`` (Eq. 37) and a numerator linear in ``(X, Y)``:

=============  ===========================  ==========================
name           transfer function            numerator
=============  ===========================  ==========================
``S``          E_{r->e}                     ``M Y``
``T``          E_{n->e}, Y_{r->y}           ``N X``
``E_w_e``      E_{w->e} (1 x n_in)          ``N Y``;  ``E_w{d}_e``: ``N_d Y``
``U_r_u``      U_{r->u} (n_in x 1)          ``M X``;  ``U_r_u{c}``: ``M X_c``
``U_w_u``      U_{w->u} (n_in x n_in)       ``X N``;  ``U_w{d}_u{c}``: ``X_c N_d``
``Y_r_y{c}``   r -> output of actuator c    ``N_c X_c``
=============  ===========================  ==========================

(``U_{n->u}`` equals ``U_{r->u}`` and ``Y_{w->y}`` equals ``E_{w->e}`` up to sign.) Signs do not
matter for norms and are dropped.

Inside a design the controller factors are *lifted*: at each design frequency ``w_k`` the complex
values ``Z_v(w_k)`` of ``V`` factor channels are variables tied to the coefficients by equalities,
and a loop's factors are linear maps of them: ``X_c = sum_v AX[c, v] Z_v``, ``Y = sum_v AY[v] Z_v``
(e.g. the single-stage loop of the SIMO design has ``Y^s = Y + z^-1 X_2``). Each cone row then
touches only the ``2V`` real numbers of one frequency: sparse rows, fast solves.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from .factorizations import PlantFactors

__all__ = [
    "Loop",
    "numerator_coefs",
    "denominator_coefs",
    "closed_loop",
    "condition_I_lhs_rhs",
    "condition_I_holds",
    "condition_II_holds",
    "hinf_bound_holds",
    "h2_upper_bound",
    "h2_true",
    "stability_IV3_holds",
]


@dataclass
class Loop:
    """One feedback loop of a design: plant factors and how its controller factors depend on Z.

    Attributes
    ----------
    name : str
        The loop's name, its key in ``MixedProblem.loops`` (e.g. ``"single"``, ``"dual"``).
    fac : PlantFactors
        The plant factors (:class:`~hddlib.datadriven.factorizations.PlantFactors`: ``l`` plants,
        ``n_in`` inputs, ``F`` frequencies).
    AX : ndarray
        How the controller factor ``X`` depends on the channel values: ``X_c = sum_v AX[c, v] Z_v``
        at each line, complex, shape ``(n_in, V, F)`` (made complex by the constructor).
    AY : ndarray
        The same for ``Y = sum_v AY[v] Z_v``, complex, shape ``(V, F)``.
    """

    name: str
    fac: PlantFactors
    AX: np.ndarray
    AY: np.ndarray

    def __post_init__(self) -> None:
        l, n_in, F = self.fac.N.shape
        self.AX = np.asarray(self.AX, complex)
        self.AY = np.asarray(self.AY, complex)
        if self.AX.ndim != 3 or self.AX.shape[0] != n_in or self.AX.shape[2] != F:
            raise ValueError(f"AX must be (n_in={n_in}, V, F={F}), got {self.AX.shape}")
        if self.AY.shape != self.AX.shape[1:]:
            raise ValueError(f"AY must be (V, F)={self.AX.shape[1:]}, got {self.AY.shape}")

    @property
    def V(self) -> int:
        return self.AY.shape[0]

    def factors(self, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Loop controller factors ``(X (n_in, F), Y (F,))`` from channel values ``Z (V, F)``."""
        return np.einsum("cvf,vf->cf", self.AX, Z), np.einsum("vf,vf->f", self.AY, Z)


_TF = re.compile(r"^(S|T|E_w_e|E_w(\d)_e|U_r_u|U_r_u(\d)|U_w_u|U_w(\d)_u(\d)|Y_r_y(\d))$")


def _parse(tf: str):
    m = _TF.match(tf)
    if not m:
        raise ValueError(
            f"unknown closed loop {tf!r}; use S, T, E_w_e, E_w<d>_e, U_r_u, U_r_u<c>, U_w_u, "
            "U_w<d>_u<c> or Y_r_y<c>"
        )
    return m


def numerator_coefs(loop: Loop, tf: str, W=None) -> np.ndarray:
    """Coefficients ``C (l, F, q, V)`` with ``sigma_max(W H_i) = ||C_i Z|| / |P_i|`` exactly.

    ``W`` is ``None`` (1), a scalar or an ``(F,)`` magnitude array (any loop), or a constant matrix:
    left factor ``(r, n_in)`` for ``U_r_u`` / ``U_w_u``, a column ``(n_in, 1)`` for ``E_w_e``
    (then ``sigma_max(W H) = ||W|| ||H||``).
    """
    m = _parse(tf)
    N, M = loop.fac.N, loop.fac.M
    AX, AY = loop.AX, loop.AY
    l, n_in, F = N.shape
    Wm = None
    wmag = np.ones(F)
    if W is not None:
        Wa = np.asarray(W, dtype=complex)
        if Wa.ndim == 2:
            Wm = Wa
        else:
            wmag = np.broadcast_to(np.abs(Wa), (F,)).astype(float)

    def idx(g, name):
        k = int(g)
        if k >= n_in:
            raise ValueError(f"{tf}: {name} index {k} out of range for a loop with {n_in} inputs")
        return k

    if tf == "S":
        C = (M[:, :, None] * AY.T[None])[:, :, None, :]
    elif tf == "T":
        C = np.einsum("lif,ivf->lfv", N, AX)[:, :, None, :]
    elif tf == "E_w_e":
        C = np.einsum("ldf,vf->lfdv", N, AY)
        if Wm is not None:
            C = C * np.linalg.norm(Wm)
            Wm = None
    elif m.group(2) is not None:
        d = idx(m.group(2), "input")
        C = (N[:, d, :, None] * AY.T[None])[:, :, None, :]
    elif tf == "U_r_u":
        AXw = AX if Wm is None else np.einsum("rc,cvf->rvf", Wm, AX)
        Wm = None
        C = np.einsum("lf,rvf->lfrv", M, AXw)
    elif m.group(3) is not None:
        c = idx(m.group(3), "output")
        C = (M[:, :, None] * AX[c].T[None])[:, :, None, :]
    elif tf == "U_w_u":
        AXw = AX if Wm is None else np.einsum("rc,cvf->rvf", Wm, AX)
        Wm = None
        nN = np.linalg.norm(N, axis=1)  # (l, F): sigma_max(x n) = ||x|| ||n|| for rank one
        C = nN[:, :, None, None] * AXw.transpose(2, 0, 1)[None]
    elif m.group(4) is not None:
        d, c = idx(m.group(4), "input"), idx(m.group(5), "output")
        C = (N[:, d, :, None] * AX[c].T[None])[:, :, None, :]
    else:
        c = idx(m.group(6), "output")
        C = (N[:, c, :, None] * AX[c].T[None])[:, :, None, :]
    if Wm is not None:
        raise ValueError(f"a matrix weight is only meaningful for U_r_u, U_w_u and E_w_e, not {tf}")
    return C * wmag[None, :, None, None]


def denominator_coefs(loop: Loop) -> np.ndarray:
    """Coefficients ``CP (l, F, V)`` of ``P_i = N_i X + M_i Y`` (Eq. 37)."""
    return np.einsum("lif,ivf->lfv", loop.fac.N, loop.AX) + loop.fac.M[:, :, None] * loop.AY.T[None]


def closed_loop(loop: Loop, tf: str, Z: np.ndarray, W=None) -> np.ndarray:
    """``sigma_max(W H_i(e^{jw_k}))`` for every plant, ``(l, F)``, from channel values ``Z (V, F)`` (Eq. 23)."""
    C = numerator_coefs(loop, tf, W)
    a = np.einsum("lfqv,vf->lfq", C, Z)
    P = np.einsum("lfv,vf->lf", denominator_coefs(loop), Z)
    return np.linalg.norm(a, axis=2) / np.abs(P)


# ---------------------------------------------------------------------------------------------
# point-wise conditions (used by tests and for checking a design after the fact)
# ---------------------------------------------------------------------------------------------
def condition_I_lhs_rhs(a: np.ndarray, P: np.ndarray, gamma: float = 1.0):
    """Both sides of Eq. 31: ``gamma^-1 ||a||`` and ``Re(P)``; ``a`` has its vector axis last."""
    a = np.asarray(a, complex)
    return np.linalg.norm(np.atleast_1d(a)[..., None] if a.ndim == 0 else a, axis=-1) / gamma, np.real(P)


def condition_I_holds(a, P, gamma: float = 1.0) -> bool:
    """Theorem IV.1, statement II, at the given points: ``gamma^-1 ||a|| < Re(P)`` everywhere."""
    lhs, rhs = condition_I_lhs_rhs(a, P, gamma)
    return bool(np.all(lhs < rhs))


def hinf_bound_holds(a, P, gamma: float = 1.0) -> bool:
    """The H-infinity bound itself on the grid: ``||a|| / |P| < gamma`` everywhere (Eq. 30)."""
    lhs, _ = condition_I_lhs_rhs(a, P, gamma)
    return bool(np.all(lhs < np.abs(P)))


def condition_II_holds(a, P, P_prev, gamma: float = 1.0) -> bool:
    """The linearised sufficient condition of Karimi & Kammer (ref. [19] of the paper).

    ``gamma^-2 ||a||^2 < P* P_prev + P_prev* P - P_prev* P_prev``: the right side is the affine
    minorant of ``|P|^2`` at ``P_prev`` (``|P|^2 - |P - P_prev|^2``), so it implies the H-infinity
    bound; it is tight only at ``P = P_prev``.
    """
    lhs, _ = condition_I_lhs_rhs(a, P, gamma)
    rhs = 2 * np.real(np.conj(P_prev) * P) - np.abs(P_prev) ** 2
    return bool(np.all(lhs**2 < rhs))


def h2_upper_bound(a, P, P_prev, w) -> float:
    """Theorem IV.2 / Eqs. 33-36 with the optimal Gamma: ``sum_k w_k ||a_k||^2 / b_k``.

    ``b_k = P_k* P_prev,k + P_prev,k* P_k - |P_prev,k|^2`` must be positive (else ``inf``).
    Never below :func:`h2_true`, and equal to it when ``P = P_prev``.
    """
    a = np.asarray(a, complex)
    n2 = np.sum(np.abs(a) ** 2, axis=-1) if a.ndim > np.ndim(P) else np.abs(a) ** 2
    b = 2 * np.real(np.conj(P_prev) * P) - np.abs(P_prev) ** 2
    if np.any(b <= 0):
        return float("inf")
    return float(np.sum(np.asarray(w) * n2 / b))


def h2_true(a, P, w) -> float:
    """``sum_k w_k ||a_k||^2 / |P_k|^2``: the quadrature of the squared H2 norm (Eq. 2)."""
    a = np.asarray(a, complex)
    n2 = np.sum(np.abs(a) ** 2, axis=-1) if a.ndim > np.ndim(P) else np.abs(a) ** 2
    return float(np.sum(np.asarray(w) * n2 / np.abs(P) ** 2))


def stability_IV3_holds(P, P_prev, Y, Y_prev) -> bool:
    """Theorem IV.3 on the grid: Eq. 38 ``Re(P* P_prev) > 0`` and Eq. 39 for ``Y``."""
    c38 = np.real(np.conj(P) * P_prev) > 0
    c39 = 2 * np.real(np.conj(Y) * Y_prev) - np.abs(Y_prev) ** 2 > 0
    return bool(np.all(c38) and np.all(c39))
