"""Sensitivity-decoupling dual-stage design: SIMO and sequential SISO (Bagherieh & Horowitz, Sec. V).

Structure (Fig. 3): ``u_m = K_m e``, ``u_v = K_v (e + G_m_hat u_m)`` with ``G_m_hat = z^-1``
(Eq. 60), head position ``y = G_v u_v + G_m u_m``. Seen from the error the controller is
``K_bar = [K_v (1 + K_m G_m_hat); K_m]`` (Eq. 42). When the milli-actuator fails (``u_m = 0``,
``y_m_hat = 0``) the single-stage loop is ``u_v = K_v e``.

* :func:`design_simo` (Eq. 59): ``K_bar = X/Y`` with the integrator structure of Eqs. 21-22
  (``m = 2``), so ``K_v = X_1/(Y + z^-1 X_2)`` (Eq. 43) and ``K_m = X_2/Y`` (Eq. 44). Both loops
  stay convex in the same coefficients: the single-stage loop has the factors
  ``(X_1, Y + z^-1 X_2)``.
* :func:`design_sequential` (Eqs. 57-58): first ``K_v = X_v/Y_v`` (integrator structure,
  ``m = 1``) for the single-stage loop, then with ``K_v`` fixed ``K_m = X_m/Y_m`` (FIR, Eqs.
  13-14) for the dual-stage loop, whose factors ``X_bar = [X_v (Y_m + z^-1 X_m); Y_v X_m]`` and
  ``Y_bar = Y_v Y_m`` are linear in ``(X_m, Y_m)``.

Units: positions in nm, MA input in nm of static stroke, VCM input in "V" = ``VCM_UNIT`` benchmark
drive units (see :data:`VCM_UNIT`). Spectra are one-sided PSDs in nm^2/Hz.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import control
import numpy as np

from ..validation import check_frf, check_int, check_positive, check_real, check_real_array, check_Ts
from ._blas import one_blas_thread
from .conditions import Loop
from .conic import DesignError
from .factorizations import check_population, factorize_with_controller, same_grid
from .grids import DataSupportError, DataSupportWarning, check_data_support
from .iterations import DESIGN_TOL, H2Term, HinfSpec, MixedProblem, MixedResult, quad_weights, run_mixed
from .parameterizations import ControllerParam, poly_freq, simo_polys_to_ss

__all__ = [
    "VCM_UNIT",
    "DualStageData",
    "DecouplingController",
    "default_weights",
    "km_pointwise_floor",
    "initial_vcm_controller",
    "simo_problem",
    "design_simo",
    "design_sequential",
    "data_support",
    "stopping_rule",
    "STOP_RTOL",
    "DecouplingDesign",
    "verify_design",
    "DesignVerification",
    "margins_from_frf",
    "FRFMargins",
    "WorstMargins",
    "KmPointwiseFloor",
    "TF_LABELS",
    "controller_at",
    "closed_loops_frf",
    "hinf_on_grid",
]

#: The design's VCM input unit ("V") in benchmark drive units. The IEEJ plant gives its VCM input no
#: unit and the paper's amplifier gain is unknown. With 1e-8, ``|G_v|`` is about 10 nm/V at 1 kHz
#: and the paper's limit eta_uv = 2^2 V^2 (Eq. 54) is active: it holds the single-stage VCM loop to
#: a few hundred Hz under the 100 nm run-out of :mod:`hddlib.hardware.disturbances`.
VCM_UNIT: float = 1e-8

#: Readable names of the closed loops used in the weights, per loop ("s" single, "d" dual).
TF_LABELS = {
    "S": "E r→e",
    "T": "E n→e",
    "U_r_u0": "U r→uv",
    "U_r_u1": "U r→um",
    "E_w0_e": "E wv→e",
    "E_w1_e": "E wm→e",
    "E_w_e": "E w→e (σ̄)",
    "U_r_u": "U r→u (σ̄)",
    "U_w_u": "U w→u (σ̄)",
    "U_w0_u0": "U wv→uv",
    "U_w0_u1": "U wv→um",
    "U_w1_u0": "U wm→uv",
    "U_w1_u1": "U wm→um",
    "Y_r_y0": "Y r→yv",
    "Y_r_y1": "Y r→ym",
}


@dataclass
class DualStageData:
    """FRF data of ``l`` VCM/MA pairs on one grid and the noise spectra (Figs. 4-5).

    Raises ``ValueError`` on a bad grid, mismatched shapes, non-finite data or negative spectra.

    Attributes
    ----------
    freq_hz : ndarray
        The design lines, Hz, shape ``(F,)``.
    Ts : float
        Sampling time, s.
    Gv : ndarray
        VCM FRFs, complex, shape ``(l, F)``, nm per :data:`VCM_UNIT` ("V").
    Gm : ndarray
        MA FRFs, complex, shape ``(l, F)``, nm per nm of static stroke.
    R : ndarray
        One-sided PSD of the run-out on the lines, nm^2/Hz, shape ``(F,)``.
    N : ndarray
        One-sided PSD of the measurement noise on the lines, nm^2/Hz, shape ``(F,)``.
    stab_freq_hz : ndarray or None
        Stability-only lines, Hz, shape ``(n_stab,)``: they carry the H-infinity and stability
        conditions but no H2 quadrature (zero PSDs there; :meth:`design_grid`). ``None``: none.
    stab_Gv, stab_Gm : ndarray or None
        The VCM and MA FRFs of the same ``l`` pairs on ``stab_freq_hz``, complex, shape
        ``(l, n_stab)``, units as ``Gv``, ``Gm``; ``None`` without stability-only lines.
    """

    freq_hz: np.ndarray
    Ts: float
    Gv: np.ndarray
    Gm: np.ndarray
    R: np.ndarray
    N: np.ndarray
    stab_freq_hz: np.ndarray | None = None
    stab_Gv: np.ndarray | None = None
    stab_Gm: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.Ts = check_Ts(self.Ts)
        if self.stab_freq_hz is not None:
            fs, sv = check_population(self.stab_freq_hz, self.stab_Gv, self.Ts, name="stab_Gv")
            _, sm = check_population(fs, self.stab_Gm, self.Ts, name="stab_Gm")
            if sv.shape != sm.shape or sv.shape[0] != np.shape(self.Gv)[0]:
                raise ValueError("stab_Gv and stab_Gm must be (l, n_stab) with the l of Gv")
            self.stab_freq_hz, self.stab_Gv, self.stab_Gm = fs, sv[:, 0], sm[:, 0]
        f, Gv = check_population(self.freq_hz, self.Gv, self.Ts, name="Gv")
        _, Gm = check_population(f, self.Gm, self.Ts, name="Gm")
        if Gv.shape[1] != 1 or Gm.shape[1] != 1 or Gv.shape != Gm.shape:
            raise ValueError(f"Gv and Gm must both be (l, n_freq) with the same l, got {np.shape(self.Gv)}, {np.shape(self.Gm)}")
        for nm in ("R", "N"):
            s = check_real_array(getattr(self, nm), nm, unit="nm^2/Hz")
            if s.shape != f.shape or np.any(s < 0):
                raise ValueError(f"{nm} must be a finite non-negative PSD (nm^2/Hz) on the grid, shape {f.shape}")
            setattr(self, nm, s)
        self.freq_hz, self.Gv, self.Gm = f, Gv[:, 0], Gm[:, 0]

    @classmethod
    def from_frf(cls, vcm, ma, R, N, Ts: float) -> DualStageData:
        """From two :class:`hddlib.frequency.FRFData` populations (VCM in benchmark units)."""
        f = same_grid(vcm.freq_hz, ma.freq_hz, names=["VCM FRFs", "MA FRFs"])
        return cls(f, Ts, np.atleast_2d(vcm.response) * VCM_UNIT, np.atleast_2d(ma.response), R, N)

    @property
    def n_plants(self) -> int:
        return self.Gv.shape[0]

    def design_grid(self):
        """``(f_all, Gv_all, Gm_all, R_all, N_all, mask)``: design points then stability-only points."""
        from .grids import append_stability_lines  # the shared helper (single-stage designs use it too)

        f, (Gv, Gm, R, N), mask = append_stability_lines(
            self.freq_hz, [self.Gv, self.Gm, self.R, self.N], self.stab_freq_hz,
            [self.stab_Gv, self.stab_Gm, None, None])
        return f, Gv, Gm, R, N, mask


@dataclass
class DecouplingController:
    """``K_v = kv_num/kv_den``, ``K_m = km_num/km_den`` (polynomials in z^-1, lowest power first),
    in the structure of Fig. 3 (``K_bar`` of Eq. 42: :meth:`kbar`, :meth:`kbar_ss`).

    Attributes
    ----------
    kv_num, kv_den : ndarray
        Numerator and denominator coefficients of the VCM compensator ``K_v`` (:data:`VCM_UNIT`
        per nm), real, in ``z^-1``; ``kv_den`` carries the integrator factor ``1 - z^-1``.
    km_num, km_den : ndarray
        Numerator and denominator coefficients of the MA compensator ``K_m`` (nm of stroke per
        nm), real, in ``z^-1``.
    Ts : float
        Sampling time, s.
    """

    kv_num: np.ndarray
    kv_den: np.ndarray
    km_num: np.ndarray
    km_den: np.ndarray
    Ts: float

    def kv(self, f):
        return poly_freq(self.kv_num, f, self.Ts) / poly_freq(self.kv_den, f, self.Ts)

    def km(self, f):
        return poly_freq(self.km_num, f, self.Ts) / poly_freq(self.km_den, f, self.Ts)

    def kbar(self, f):
        """``K_bar = [K_v (1 + z^-1 K_m); K_m]`` (Eq. 42) as ``(2, F)``."""
        zi = np.exp(-2j * np.pi * np.asarray(f, float) * self.Ts)
        km = self.km(f)
        return np.stack([self.kv(f) * (1 + zi * km), km])

    def kv_ss(self) -> control.StateSpace:
        return simo_polys_to_ss(self.kv_num, self.kv_den, self.Ts)

    def km_ss(self) -> control.StateSpace:
        return simo_polys_to_ss(self.km_num, self.km_den, self.Ts)

    def kbar_ss(self) -> control.StateSpace:
        """The implementation of Fig. 3 as one state space e -> [u_v, u_m] (blocks K_v, K_m, z^-1)."""
        Kv, Km = self.kv_ss(), self.km_ss()
        Av, Bv, Cv, Dv = (np.asarray(m, float) for m in (Kv.A, Kv.B, Kv.C, Kv.D))
        Am, Bm, Cm, Dm = (np.asarray(m, float) for m in (Km.A, Km.B, Km.C, Km.D))
        nv, nm = Av.shape[0], Am.shape[0]
        # states [xv, xm, xd]; u_m = Cm xm + Dm e; yhat = xd; xd+ = u_m; u_v = Cv xv + Dv (e + xd)
        A = np.zeros((nv + nm + 1, nv + nm + 1))
        B = np.zeros((nv + nm + 1, 1))
        A[:nv, :nv] = Av
        A[:nv, -1:] = Bv
        B[:nv] = Bv
        A[nv:nv + nm, nv:nv + nm] = Am
        B[nv:nv + nm] = Bm
        A[-1:, nv:nv + nm] = Cm
        B[-1:] = Dm
        C = np.zeros((2, nv + nm + 1))
        D = np.zeros((2, 1))
        C[0, :nv] = Cv[0]
        C[0, -1] = Dv[0, 0]
        D[0] = Dv[0, 0]
        C[1, nv:nv + nm] = Cm[0]
        D[1] = Dm[0, 0]
        return control.ss(A, B, C, D, self.Ts)


def _weight_const(db_level: float):
    w = 10 ** (-db_level / 20)
    return lambda f: np.full(np.shape(f), w)


def default_weights() -> list[HinfSpec]:
    """The H-infinity constraints of Eqs. 45, 46, 48, 49 with this book's weights.

    Constant weights like the paper's Eqs. 83-85 (their values, like ours, depend on the units);
    levels are given as bounds ``1/|W|`` in dB in our units (nm, VCM_UNIT, nm of MA stroke).
    """
    c = _weight_const
    W = [
        # single-stage loop, Eq. 45
        HinfSpec("single", "S", c(10.0), "s: E r→e"),
        HinfSpec("single", "U_r_u0", c(0.0), "s: U r→uv"),
        HinfSpec("single", "E_w0_e", c(40.0), "s: E wv→e"),
        HinfSpec("single", "U_w0_u0", c(10.0), "s: U wv→uv"),
        # dual-stage loop, Eq. 46 (MIMO, sigma_max; the matrix structure of Eqs. 83-85) ...
        HinfSpec("dual", "S", c(10.0), "d: E r→e"),
        HinfSpec("dual", "E_w_e", np.array([[1.0], [1.0]]) / np.sqrt(2) * 10 ** (-42.0 / 20), "d: E w→e (σ̄)"),
        HinfSpec("dual", "U_r_u", np.eye(2) * 10 ** (-26.0 / 20), "d: U r→u (σ̄)"),
        HinfSpec("dual", "U_w_u", np.array([[1.0, 1.0], [0.4, 1.0]]) * 10 ** (-40.0 / 20), "d: U w→u (σ̄)"),
        # ... Eq. 48 (individual errors) ...
        HinfSpec("dual", "E_w0_e", c(40.0), "d: E wv→e"),
        HinfSpec("dual", "E_w1_e", c(20.0), "d: E wm→e"),
        # ... and Eq. 49 (individual control inputs)
        HinfSpec("dual", "U_r_u0", c(0.0), "d: U r→uv"),
        HinfSpec("dual", "U_r_u1", c(20.0), "d: U r→um"),
        HinfSpec("dual", "U_w0_u0", c(12.0), "d: U wv→uv"),
        HinfSpec("dual", "U_w0_u1", c(46.0), "d: U wv→um"),
        HinfSpec("dual", "U_w1_u0", c(6.0), "d: U wm→uv"),
        HinfSpec("dual", "U_w1_u1", c(12.0), "d: U wm→um"),
    ]
    return W


def initial_vcm_controller(freq_hz, Gv, Ts: float, fc_hz: float = 800.0) -> control.TransferFunction:
    """A lead + integrator + low-pass VCM controller, its gain set from the FRF data.

    It plays the part of the existing controller with which a drive is first servoed; it is used
    only for the stable factorisation of Eqs. 7-8 (the VCM has two poles at ``z = 1``). Sections
    (Tustin, written out): lead ``(s/(wc/3)+1)/(s/(3wc)+1)``, integrator ``(s + wc/8)/s``,
    low-pass ``wl^2/(s^2 + 1.4 wl s + wl^2)`` with ``wl = 2 pi 4 fc``; gain such that
    ``|G_v K| = 1`` at ``fc_hz`` for the median plant magnitude. A crossover of several hundred Hz
    keeps the normalised factors smooth on the paper's 95 Hz grid.
    """
    c = 2.0 / Ts
    wc = 2 * np.pi * fc_hz

    def first(a, b):  # (s/a + 1)/(s/b + 1)
        return np.array([c / a + 1, 1 - c / a]), np.array([c / b + 1, 1 - c / b])

    n1, d1 = first(wc / 3, 3 * wc)
    wi = wc / 8
    n2, d2 = np.array([c + wi, wi - c]), np.array([c, -c])
    wl = 2 * np.pi * 4 * fc_hz
    p1, m1 = np.array([1.0, 1.0]), np.array([1.0, -1.0])
    n3 = wl**2 * np.convolve(p1, p1)
    d3 = c**2 * np.convolve(m1, m1) + 1.4 * wl * c * np.convolve(m1, p1) + wl**2 * np.convolve(p1, p1)
    num = np.convolve(np.convolve(n1, n2), n3)
    den = np.convolve(np.convolve(d1, d2), d3)
    f = np.asarray(freq_hz, float)
    g = np.median(np.abs(np.asarray(Gv)), axis=0)
    gc = np.interp(fc_hz, f, g)
    kc = abs(poly_freq(num, [fc_hz], Ts)[0] / poly_freq(den, [fc_hz], Ts)[0])
    return control.tf(num / (gc * kc), den, Ts)


def _initial_channels(k0: np.ndarray, kind: str) -> np.ndarray:
    """Channel values of the initial controller (VCM values ``k0``, ``K_m = 0``) for the active set
    at k = 1: SIMO ``(X_1, X_2, Y) = (K0, 0, 1)``, the ``K_v`` step ``(X, Y) = (K0, 1)``, the ``K_m``
    step ``(X_m, Y_m) = (0, 1)``."""
    one, zero = np.ones(k0.size, complex), np.zeros(k0.size, complex)
    return {"simo": np.stack([k0, zero, one]), "kv": np.stack([k0, one]), "km": np.stack([zero, one])}[kind]


def _initial_controller(K0, data: DualStageData, f):
    """``(K0, K0(e^{j 2 pi f Ts}))``: the given stabilising VCM controller or, if ``None``,
    :func:`initial_vcm_controller` of the data."""
    if K0 is None:
        K0 = initial_vcm_controller(data.freq_hz, data.Gv, data.Ts)
    return K0, _k_on(K0, f, data.Ts)


def _factors(f, G, Ts, k0):
    """Plant factors of the dual-stage plant ``G (l, 2, F)`` and of the VCM alone.

    Eqs. 7-8 with a stabilising VCM controller ``K0`` (its values ``k0`` on ``f``; default
    :func:`initial_vcm_controller`), the MA input left open: ``N = G/(1 + G_v K0)``,
    ``M = 1/(1 + G_v K0)``. (The VCM's two poles at ``z = 1`` make Eqs. 5-6 inapplicable; with the
    Eqs. 9-11 factors alone the first, H-infinity-only, step found no feasible controller.)
    """
    zero = np.zeros(f.size)
    return (factorize_with_controller(f, G, Ts, np.stack([k0, zero]), check_grid=False),
            factorize_with_controller(f, G[:, :1], Ts, k0[None], check_grid=False))


def den_poles(den) -> np.ndarray:
    """Poles (z-plane) of a transfer function with denominator ``den`` in ``z^-1`` (lowest power
    first): the eigenvalues of its companion matrix (``numpy.roots``). A vanishing leading
    coefficient (an improper controller, a pole at infinity) is returned as ``inf``."""
    c = np.asarray(den, float).ravel()
    top = float(np.max(np.abs(c))) if c.size else 0.0
    if top == 0 or abs(c[0]) <= 1e-14 * top:
        return np.array([np.inf])
    return np.roots(c).astype(complex)


def _response_fn(K, Ts: float):
    """``f_hz -> K(e^{j 2 pi f Ts})`` of a python-control controller (exact, any frequency)."""
    return lambda f_: _k_on(K, f_, Ts)


def _lti_poles(K) -> np.ndarray:
    """Poles of a python-control controller: eigenvalues of its state-space realisation."""
    return np.asarray(control.ss(K).poles(), complex)


def _k_on(K, f, Ts):
    zz = np.exp(2j * np.pi * np.asarray(f, float) * Ts)
    return np.asarray(K(zz), complex).ravel()


def _h2_terms(R, N):
    RN = R + N
    e_d = H2Term("e_dual", "dual", [("S", R), ("T", N)])
    uv_d = ("uv_dual", "dual", [("U_r_u0", RN)])
    ym = ("ym", "dual", [("Y_r_y1", RN)])
    uv_s = ("uv_single", "single", [("U_r_u0", RN)])
    e_s = H2Term("e_single", "single", [("S", R), ("T", N)])
    return e_d, uv_d, ym, uv_s, e_s


def _check_design_args(data, orders: dict, etas: dict, weights, n_iter, alpha=None, tol=None):
    """Entry-point checks shared by :func:`simo_problem` and :func:`design_sequential`."""
    if not isinstance(data, DualStageData):
        raise TypeError(f"data must be a DualStageData, got {type(data).__name__}")
    n_f = int(data.freq_hz.size)
    for nm, n in orders.items():
        n = check_int(n, nm, min_value=1)
        if n + 1 > n_f:
            raise ValueError(f"{nm}={n} needs at least {n + 1} design frequencies, the data have {n_f}: "
                             "the fixed-order design would be degenerate; lower the order or measure more lines")
    for nm, v in etas.items():
        check_positive(v, nm, "(variance bound)")
    check_int(n_iter, "n_iter", min_value=1)
    if alpha is not None:
        check_real(alpha, "alpha", lo=0.0, hi=1.0, hi_open=True)
    if tol is not None:
        check_positive(tol, "tol")
    if weights is not None:
        if isinstance(weights, (str, bytes)) or not hasattr(weights, "__iter__"):
            raise TypeError(f"weights must be a list of HinfSpec, got {type(weights).__name__}")
        f_all = data.design_grid()[0]
        for i, w in enumerate(weights):
            if not isinstance(w, HinfSpec):
                raise TypeError(f"weights[{i}] must be a HinfSpec, got {type(w).__name__}")
            vals = np.asarray(w.weight_on(f_all))
            if vals.dtype.kind not in "biufc" or not np.all(np.isfinite(vals)):
                raise ValueError(f"weights[{i}] ({w.label or w.tf}) is not finite on the design grid "
                                 "(NaN/inf weight values); fix the weight function")


def simo_problem(data: DualStageData, n: int = 25, alpha: float = 0.5, eta_uv: float = 2.0**2,
                 eta_uv_s: float = 2.0**2, eta_ym: float = 44.0**2, weights=None, condition: str = "I",
                 n_iter: int = 10, K0=None, tol: float = DESIGN_TOL,
                 solver: str = "auto") -> tuple[MixedProblem, ControllerParam]:
    """The SIMO problem of Eq. 59 (minimise the dual-stage error variance, Eq. 50, subject to
    Eqs. 45, 46, 48, 49 and 52, 53, 55). Returns the problem and the parameterisation.

    ``tol``: the solver's gap and feasibility tolerance (default
    :data:`~hddlib.datadriven.iterations.DESIGN_TOL`, 1e-8: the design's digits are then the same on
    every BLAS kernel; 1e-5 left the fourth digit to the kernel's rounding). ``solver``: ``"auto"`` (the lifted interior-point method of
    :mod:`hddlib.datadriven.lifted_ipm`, Clarabel for a program it hands back), ``"clarabel"``, or
    ``"lifted"`` (the lifted method only, no fallback). ``K0`` (default
    :func:`initial_vcm_controller`) must stabilise every plant: it is checked by the Nyquist
    criterion on the lines before any solve (``ValueError``), and every iterate is certified the
    same way (the poles of ``K_bar`` and ``K_v`` from the coefficients).

    Raises ``TypeError``/``ValueError`` for bad arguments (an order needing more design
    frequencies than the data have, non-positive variance bounds, a NaN weight, ...)."""
    _check_design_args(data, {"n": n}, {"eta_uv": eta_uv, "eta_uv_s": eta_uv_s, "eta_ym": eta_ym},
                       weights, n_iter, alpha, tol)
    Ts = data.Ts
    f, Gv, Gm, R, N, mask = data.design_grid()
    par = ControllerParam(n=n, m=2, kind="integrator", alpha=alpha)
    BX, BY = par.basis(f, Ts)
    BZ = np.stack([BX[0], BX[1], BY])
    chan = np.repeat(np.arange(3), par.n_num)
    F = f.size
    zi = np.exp(-2j * np.pi * f * Ts)
    one, zero = np.ones(F), np.zeros(F)
    G = np.stack([Gv, Gm], axis=1)
    K0, k0 = _initial_controller(K0, data, f)
    fd, fs_ = _factors(f, G, Ts, k0)
    dual = Loop("dual", fd, np.array([[one, zero, zero], [zero, one, zero]]), np.array([zero, zero, one]))
    single = Loop("single", fs_, np.array([[one, zero, zero]]), np.array([zero, zi, one]))
    e_d, uv_d, ym, uv_s, e_s = _h2_terms(R, N)
    cons = [H2Term(*uv_d, eta=eta_uv), H2Term(*ym, eta=eta_ym), H2Term(*uv_s, eta=eta_uv_s)]
    prob = MixedProblem(f, Ts, BZ, chan, {"dual": dual, "single": single},
                        list(weights if weights is not None else default_weights()), e_d, cons,
                        init={}, condition=condition, n_iter=n_iter, design_mask=mask, tol=tol, solver=solver)
    prob.monitors = [e_s]
    prob.Z0 = _initial_channels(k0, "simo")

    def ctrl_poles(rho, par=par):  # K_bar = X/Y (Eq. 42) and K_v = X_1/(Y + z^-1 X_2) (Eq. 43)
        qx, qy = par.split(rho)
        ys = np.concatenate([qy, [0.0]]) + np.concatenate([[0.0], qx[1]])
        return {"dual": den_poles(np.convolve([1.0, -1.0], qy)), "single": den_poles(np.convolve([1.0, -1.0], ys))}

    prob.ctrl_poles = ctrl_poles
    prob.init_poles = {"dual": _lti_poles(K0), "single": _lti_poles(K0)}
    prob.init_response = {"dual": _response_fn(K0, Ts), "single": _response_fn(K0, Ts)}
    # K_v must be stable (the Fig. 3 implementation cancels its poles inside K_bar_1) and keep real
    # integral action: conditions on the controller alone, on the whole circle.
    _set_controller_conditions(prob, par, Ts, {2: 1.0, 1: "zinv"}, ki0=_integral_gain(K0))
    return prob, par


#: Controller-only condition: the poles of K_v (and of the sequential K_m) stay inside this radius.
#: With 0.99, condition II parked a K_v pole pair on that circle at 10.8 kHz and the dual-stage loop
#: of two true drives was unstable (radius 1.007), with nothing visible on the 95 Hz data grid; with
#: 0.97 every design is stable with the true models and the condition-I designs do not change.
KV_POLE_RADIUS: float = 0.97

#: Radius of the dense check of the same condition (and of its certificate: no root of the
#: compensator's denominator outside this circle). Between the program's points on
#: KV_POLE_RADIUS an active pole pair can drift a few 1e-4 past it (seen: 0.9702 in the sequential
#: K_v step); the dense check on a slightly larger circle certifies what the design needs, poles
#: well inside the unit circle, and adds its violated points to the program.
KV_POLE_RADIUS_CHECK: float = 0.975

#: K_v keeps at least this fraction of the integral gain of the initial controller K0 (whose
#: integrator corner is at fc/8 = 100 Hz). Without a floor the designs let the integral gain decay
#: by about 20x per iteration, to 1e-10 of K0's: a closed-loop pole at 1 - 4e-9, an integrator in
#: name only (the paper asks for an integrator in the VCM path).
KI_MIN_FRACTION: float = 0.1

#: Points on the half circle where every solve's controller-only conditions are checked (the
#: program itself carries 1001; violated points are added to it, see MixedProblem.ctrl_stab_dense).
DENSE_STAB_POINTS: int = 20001


def _integral_gain(K) -> float:
    """``lim_{z->1} (1 - z^-1) K(z)`` of a discrete python-control transfer function with one pole at 1."""
    num = np.asarray(K.num[0][0], float)
    den = np.asarray(K.den[0][0], float)
    d1, _ = np.polydiv(den, [1.0, -1.0])  # den(z) = (z - 1) d1(z) + r, r ~ rounding
    return float(np.polyval(num, 1.0) / np.polyval(d1, 1.0))


def _ki_floor(par: ControllerParam, den_blocks: dict, x1_block: int, ki0: float, fraction: float):
    """``(name, a, b, r_min)`` for :attr:`MixedProblem.ctrl_ratio_min`: ``K_v``'s integral gain
    ``q_x1(1)/q_v(1)`` (the fixed denominator cancels) at least ``fraction * ki0``."""
    a = np.zeros(par.n_coef)
    b = np.zeros(par.n_coef)
    a[x1_block * par.n_num:(x1_block + 1) * par.n_num] = 1.0
    for blk in den_blocks:
        b[blk * par.n_num:(blk + 1) * par.n_num] += 1.0
    return ("K_v integral gain floor", a, b, fraction * ki0)


def _set_controller_conditions(prob: MixedProblem, par: ControllerParam, Ts: float, den_blocks: dict,
                               ki0: float | None) -> None:
    """Set ``prob``'s controller-only conditions for the compensator in block 0 over ``den_blocks``:
    poles inside :data:`KV_POLE_RADIUS` (program rows; the :data:`DENSE_STAB_POINTS` check on
    :data:`KV_POLE_RADIUS_CHECK`) and,
    when ``ki0`` is given (a compensator with an integrator), the sign of the integral gain and its
    floor of :data:`KI_MIN_FRACTION` times ``ki0``."""
    rows = _kv_conditions(par, Ts, den_blocks, x1_block=0)
    dense = _kv_conditions(par, Ts, den_blocks, x1_block=0, n_pts=DENSE_STAB_POINTS,
                           radius=KV_POLE_RADIUS_CHECK)
    keep = len(rows) if ki0 is not None else 1
    prob.ctrl_stab, prob.ctrl_stab_dense = rows[:keep], dense[:keep]
    prob.ctrl_ratio_min = [] if ki0 is None else [_ki_floor(par, den_blocks, 0, ki0, KI_MIN_FRACTION)]


def _kv_conditions(par: ControllerParam, Ts: float, den_blocks: dict, x1_block: int, n_pts: int = 1001,
                   radius: float | None = None):
    """Rows for the controller-only conditions (Theorem IV.3, Eq. 39 form).

    ``q_v(z^-1) = sum_b c_b q_b / d`` is the denominator of ``K_v`` without its integrator
    (``den_blocks``: block -> 1.0 or ``"zinv"`` for a factor ``z^-1``); ``Re(q_v,prev* q_v) > 0`` on
    ``n_pts`` points of the circle ``|z| = radius`` (0 to pi inclusive) keeps the poles of ``K_v``
    inside that circle once they are; at ``z = 1`` the numerator block ``x1_block`` keeps the sign of
    the integral gain (a row on the inner circle let the gain at ``z = 1`` change sign).
    """
    radius = KV_POLE_RADIUS if radius is None else radius
    fs = np.linspace(0.0, 0.5 / Ts, n_pts)
    zinv = np.exp(-2j * np.pi * fs * Ts) / radius
    d = np.polynomial.polynomial.polyval(zinv, par.denominator())
    mon = zinv[:, None] ** np.arange(par.n_num)[None, :] / d[:, None]
    Bq = np.zeros((fs.size, par.n_coef), complex)
    for b, w in den_blocks.items():
        Bq[:, b * par.n_num:(b + 1) * par.n_num] += (zinv[:, None] if w == "zinv" else w) * mon
    # the integral gain is X_1 at z = 1 itself (0 Hz on the unit circle, not on the inner circle)
    mon1 = np.ones(par.n_num) / np.polynomial.polynomial.polyval(1.0, par.denominator())
    Bx = np.zeros((1, par.n_coef), complex)
    Bx[0, x1_block * par.n_num:(x1_block + 1) * par.n_num] = mon1
    return [("K_v poles", Bq), ("K_v integral gain sign", Bx)]


@dataclass
class DecouplingDesign:
    """A finished design: controller, iteration history per step, timings, and the data-support
    check of each actuator's lines. :meth:`summary` says when that check failed (a design made with
    ``require_data_support=False``) and when the design stopped early.

    Attributes
    ----------
    strategy : str
        ``"SIMO"`` (:func:`design_simo`) or ``"sequential SISO"`` (:func:`design_sequential`).
    controller : DecouplingController
        The final controller.
    results : list
        One :class:`~hddlib.datadriven.iterations.MixedResult` per step (SIMO: one; sequential:
        the ``K_v`` step, then the ``K_m`` step).
    history : dict
        Quantity (H2 term name, e.g. ``"e_dual"``, ``"uv_dual"``, ``"ym"``, ``"e_single"``) ->
        list over the iterations of its true averaged variance on the design lines (nm^2, or
        ``VCM_UNIT^2`` for the VCM inputs); sequential: each step's quantities over that step's
        iterations.
    bounds : dict
        The same quantities -> list over the iterations of the solver's Theorem IV.2 bound,
        ``nan`` where the quantity was not in that iteration's program.
    seconds : float
        Wall time of the design, s.
    params : dict
        The design's settings and outcome: the orders (``"n"``; sequential ``"n_v"``, ``"n_m"``),
        ``"eta_ym"``, ``"condition"``, the parameterisations (``"par"``; sequential ``"pv"``,
        ``"pm"``), ``"stop_rtol"``, ``"n_iter_max"``, ``"converged"`` (the stopping rule ended
        every step), ``"stopped"`` (why a step ended early, else ``None``) and
        ``"require_data_support"``.
    support : dict
        ``{"VCM": DataSupport, "MA": DataSupport}``: :func:`data_support` on every line the
        design sees.
    """

    strategy: str
    controller: DecouplingController
    results: list            # MixedResult per step (SIMO: one; sequential: K_v step, K_m step)
    history: dict            # quantity -> list over iterations (true values on the design grid)
    bounds: dict             # quantity -> list over iterations (Theorem IV.2 bounds, nan if absent)
    seconds: float
    params: dict = field(default_factory=dict)
    support: dict = field(default_factory=dict)

    def summary(self) -> str:
        """One paragraph: strategy, iterations, wall time, the objective on the lines, the
        data-support verdict and the stop reason."""
        n_it = [len(r.records) for r in self.results]
        obj = self.results[-1].problem.objective.name if self.results else None
        J = self.history.get(obj, [np.nan])[-1] if obj else np.nan
        out = (f"{self.strategy}, {'+'.join(map(str, n_it))} iterations, {self.seconds:.3g} s wall; "
               f"{obj} {np.sqrt(J):.4g} (RMS on the design lines)")
        bad = {a: s for a, s in self.support.items() if not s.ok}
        if bad:
            out += ("; DATA SUPPORT CHECK FAILED (designed with require_data_support=False): "
                    + _support_text(bad))
        if self.params.get("stopped"):
            out += f"; stopped early, last certified iterate kept: {self.params['stopped']}"
        return out


def data_support(data: DualStageData) -> dict:
    """:func:`~hddlib.datadriven.grids.check_data_support` on every line a dual-stage design sees
    (design and stability-only lines), per actuator: ``{"VCM": DataSupport, "MA": DataSupport}``."""
    if not isinstance(data, DualStageData):
        raise TypeError(f"data must be a DualStageData, got {type(data).__name__}")
    f, Gv, Gm, *_ = data.design_grid()
    return {a: check_data_support(f, G, data.Ts, action="report") for a, G in (("VCM", Gv), ("MA", Gm))}


def _support_text(bad: dict) -> str:
    return "; ".join(f"{a} data: {len(s.ranges)} range(s), {s.message()}" for a, s in bad.items())


def _require_support(sup: dict, require: bool, who: str) -> None:
    """Refuse (``DataSupportError``) or warn (``DataSupportWarning``) for a failed check."""
    bad = {a: s for a, s in sup.items() if not s.ok}
    if not bad:
        return
    if require:
        err = DataSupportError(
            f"{who} refuses: check_data_support failed on the lines: {_support_text(bad)}. Measure "
            "more lines there (DataSupport.suggested_freq_hz of design.support / data_support(data)) "
            "and design again, or pass require_data_support=False to design anyway (the design's "
            "summary() then says the check failed)", next(iter(bad.values())))
        err.supports = sup  # both actuators' checks
        raise err
    warnings.warn(f"{who}: designing with require_data_support=False although {_support_text(bad)}",
                  DataSupportWarning, stacklevel=4)


def _check_require(require_data_support) -> None:
    if not isinstance(require_data_support, bool | np.bool_):
        raise TypeError(f"require_data_support must be True or False, got {require_data_support!r}")


def _history(results_monitored):
    hist, bnd = {}, {}
    for prob, res, Zs in results_monitored:
        for rec, Z in zip(res.records, Zs):
            from .iterations import _h2_value

            w = quad_weights(prob)
            vals = dict(rec.h2)
            for m in getattr(prob, "monitors", []):
                vals[m.name] = _h2_value(prob.loops[m.loop], m, Z, w)
            for name, v in vals.items():
                hist.setdefault(name, []).append(v)
                bnd.setdefault(name, []).append(rec.h2_bound.get(name, np.nan))
    return hist, bnd


#: Default relative tolerance of the stopping rule (see :func:`stopping_rule`).
STOP_RTOL: float = 1e-3


def stopping_rule(objective: list, slacks: list, rtol: float = STOP_RTOL) -> bool:
    """The stopping rule of the Fig. 2 iteration: converged after iteration ``k`` when the H2
    objective changed by less than ``rtol`` (relative) over each of the last two iterations and
    every H2 constraint is met (all exact-penalty slacks zero).

    ``objective``: the objective's value after each iteration so far (the true averaged variance
    of Eq. 50 or 51); ``slacks``: the slack dict of each iteration (empty before stage 3). The
    rule needs stage 3 for at least two iterations (``k >= 4``)."""
    if not rtol > 0:
        raise ValueError(f"rtol must be positive, got {rtol!r}")
    J = np.asarray(objective, float)
    if J.size < 4 or not slacks or not slacks[-1]:
        return False
    if max(slacks[-1].values()) > 1e-6:
        return False
    rel = np.abs(np.diff(J[-3:])) / np.abs(J[-3:-1])
    return bool(np.all(rel < rtol))


def _stop_callback(prob: MixedProblem, stop_rtol, callback):
    """Wrap ``callback`` so that the iteration ends (``prob.n_iter`` lowered to the current
    iteration) once :func:`stopping_rule` holds; ``prob.n_iter`` is then the maximum."""
    if stop_rtol is None:
        return callback
    J, sl = [], []

    def cb(rec):
        if callback is not None:
            callback(rec)
        J.append(rec.h2[prob.objective.name])
        sl.append(dict(rec.slacks))
        if stopping_rule(J, sl, stop_rtol):
            prob.n_iter = rec.k
    return cb


def _is_stopping_rule(stop_rtol):
    """The documented early end of :func:`_run`: with ``stop_rtol`` set, a stage-3 iterate whose
    controller-only certificate fails after at least three certified iterations."""
    def quiet(e, n_certified):
        return stop_rtol is not None and e.stage == 3 and n_certified >= 3 and "ctrl:" in str(e.status)
    return quiet


def _run(prob: MixedProblem, stop_rtol, callback):
    """:func:`run_mixed` with the stopping rule. With ``stop_rtol`` set, an iterate whose
    certificate fails on a controller-only condition (a compensator pole leaving its stated
    circle) after at least three certified iterations also ends the iteration: the certified
    iterates are kept and the reason is returned. Any other failure at an iteration ``k > 1``
    also keeps the certified iterates (``prob.on_failure = "stop"``), with a
    :class:`~hddlib.datadriven.iterations.DesignStoppedWarning`. Returns
    ``(MixedResult, reason or None)``."""
    recs = []
    inner = _stop_callback(prob, stop_rtol, callback)

    def cb(rec):
        recs.append(rec)
        if inner is not None:
            inner(rec)

    prob.on_failure = "stop"
    prob.quiet_stop = _is_stopping_rule(stop_rtol)
    t0 = time.perf_counter()
    try:
        res = run_mixed(prob, callback=cb)
        return res, getattr(res, "stop_reason", None)
    except DesignError as e:
        if stop_rtol is None or e.stage != 3 or len(recs) < 3 or "ctrl:" not in str(e.status):
            raise
        return MixedResult(prob, recs, time.perf_counter() - t0), str(e)


@one_blas_thread
def design_simo(data: DualStageData, eta_ym: float = 44.0**2, n: int = 25, condition: str = "I",
                weights=None, n_iter: int = 10, callback=None, stop_rtol: float | None = None,
                require_data_support: bool = True, **kw) -> DecouplingDesign:
    """Run the SIMO strategy (Eq. 59) and return the design with its iteration history.

    ``n_iter`` iterations (the paper's 10), or, with ``stop_rtol``, until :func:`stopping_rule`
    holds with that tolerance, at most ``n_iter`` iterations (``params["converged"]`` says which),
    or until the next iterate would put a pole of ``K_v`` outside its stated circle
    (``params["stopped"]`` then gives the reason; the certified iterates are kept). Any other
    failure at an iteration ``k > 1`` (a solver failure, a failed re-check, the Nyquist test on
    the lines) also keeps the certified iterates, with a
    :class:`~hddlib.datadriven.iterations.DesignStoppedWarning` and the reason in
    ``params["stopped"]``; a failure at stage 1 raises :class:`DesignError`.

    ``require_data_support`` (default ``True``): after every argument (and ``K0``) is checked,
    :func:`data_support` runs :func:`~hddlib.datadriven.grids.check_data_support` on the VCM and
    the MA lines; when either fails the design refuses with a
    :class:`~hddlib.datadriven.grids.DataSupportError` naming the failing ranges and the two fixes
    (measure more lines there, or pass ``require_data_support=False``). ``False`` designs anyway
    with a :class:`~hddlib.datadriven.grids.DataSupportWarning`; ``design.summary()`` then says
    the check failed (``design.support`` holds both checks).
    """
    t0 = time.perf_counter()
    _check_require(require_data_support)
    prob, par = simo_problem(data, n=n, eta_ym=eta_ym, condition=condition, weights=weights,
                             n_iter=n_iter, **kw)
    sup = data_support(data)
    _require_support(sup, bool(require_data_support), "design_simo")
    res, why = _run(prob, stop_rtol, callback)
    conv = why is None and (len(res.records) < n_iter or _converged(res, prob, stop_rtol))
    ctrl = _simo_ctrl(par, res.rho, data.Ts)
    Zs = [prob.BZ @ r.rho for r in res.records]
    hist, bnd = _history([(prob, res, Zs)])
    return DecouplingDesign("SIMO", ctrl, [res], hist, bnd, time.perf_counter() - t0,
                            {"n": n, "eta_ym": eta_ym, "condition": condition, "par": par,
                             "stop_rtol": stop_rtol, "n_iter_max": n_iter, "converged": conv,
                             "stopped": why, "require_data_support": bool(require_data_support)}, sup)


def _converged(res, prob, stop_rtol) -> bool:
    if stop_rtol is None:
        return False
    J = [r.h2[prob.objective.name] for r in res.records]
    return stopping_rule(J, [dict(r.slacks) for r in res.records], stop_rtol)


@one_blas_thread
def design_sequential(data: DualStageData, eta_ym: float = 44.0**2, n_v: int = 16, n_m: int = 20,
                      eta_uv: float = 2.0**2, eta_uv_s: float = 2.0**2, alpha: float = 0.5, weights=None,
                      condition: str = "I", n_iter: int = 10, K0=None, callback=None,
                      tol: float = DESIGN_TOL, stop_rtol: float | None = None, solver: str = "auto",
                      require_data_support: bool = True) -> DecouplingDesign:
    """The sequential SISO strategy: Eq. 57 for ``K_v`` (order ``n_v``), then Eq. 58 for ``K_m``.

    ``stop_rtol``: as in :func:`design_simo`, applied to each step on its own objective; ``solver``
    as in :func:`simo_problem`; ``require_data_support``: as in :func:`design_simo` (the check
    runs after every argument and ``K0`` are checked, before any solve).
    Raises ``TypeError``/``ValueError`` for bad arguments, as :func:`simo_problem`, and
    :class:`~hddlib.datadriven.grids.DataSupportError` when the data-support check fails and
    ``require_data_support`` is ``True``."""
    _check_design_args(data, {"n_v": n_v, "n_m": n_m},
                       {"eta_ym": eta_ym, "eta_uv": eta_uv, "eta_uv_s": eta_uv_s}, weights, n_iter, alpha, tol)
    _check_require(require_data_support)
    t0 = time.perf_counter()
    Ts = data.Ts
    f, Gv, Gm, R, N, mask = data.design_grid()
    F = f.size
    one, zero = np.ones(F), np.zeros(F)
    zi = np.exp(-2j * np.pi * f * Ts)
    W = list(weights if weights is not None else default_weights())
    e_d, uv_d, ym, uv_s, e_s = _h2_terms(R, N)
    G = np.stack([Gv, Gm], axis=1)
    K0, k0 = _initial_controller(K0, data, f)
    sup = data_support(data)
    _require_support(sup, bool(require_data_support), "design_sequential")
    fac_d, fac_s = _factors(f, G, Ts, k0)
    # step 1: K_v on the single-stage loop (Eq. 57)
    pv = ControllerParam(n=n_v, m=1, kind="integrator", alpha=alpha)
    BX, BY = pv.basis(f, Ts)
    single = Loop("single", fac_s, np.array([[one, zero]]), np.array([zero, one]))
    p1 = MixedProblem(f, Ts, np.stack([BX[0], BY]), np.repeat(np.arange(2), pv.n_num), {"single": single},
                      [s for s in W if s.loop == "single"], e_s, [H2Term(*uv_s, eta=eta_uv_s)],
                      init={}, condition=condition, n_iter=n_iter, design_mask=mask, tol=tol, solver=solver)
    _set_controller_conditions(p1, pv, Ts, {1: 1.0}, ki0=_integral_gain(K0))
    p1.Z0 = _initial_channels(k0, "kv")
    p1.ctrl_poles = lambda rho: {"single": den_poles(np.convolve([1.0, -1.0], pv.split(rho)[1]))}
    p1.init_poles = {"single": _lti_poles(K0)}
    p1.init_response = {"single": _response_fn(K0, Ts)}
    r1, why1 = _run(p1, stop_rtol, callback)
    Xv, Yv = pv.factor_response(r1.rho, f, Ts)
    Xv = Xv[0]
    # step 2: K_m on the dual-stage loop with K_v fixed (Eq. 58)
    pm = ControllerParam(n=n_m, m=1, kind="fir")
    BXm, BYm = pm.basis(f, Ts)
    dual = Loop("dual", fac_d,
                np.array([[Xv * zi, Xv], [Yv, zero]]), np.array([zero, Yv]))
    p2 = MixedProblem(f, Ts, np.stack([BXm[0], BYm]), np.repeat(np.arange(2), pm.n_num), {"dual": dual},
                      [s for s in W if s.loop == "dual"], e_d, [H2Term(*uv_d, eta=eta_uv), H2Term(*ym, eta=eta_ym)],
                      init={"dual": (np.stack([Xv, zero]), Yv)}, condition=condition, n_iter=n_iter,
                      design_mask=mask, tol=tol, solver=solver)
    _set_controller_conditions(p2, pm, Ts, {1: 1.0}, ki0=None)  # K_m stable as well (no integrator)
    p2.Z0 = _initial_channels(k0, "km")
    kv_poles = den_poles(np.convolve([1.0, -1.0], pv.split(r1.rho)[1]))
    # K_bar = X_bar/Y_bar with Y_bar = Y_v Y_m: the poles of K_v and of K_m
    p2.ctrl_poles = lambda rho: {"dual": np.concatenate([kv_poles, den_poles(pm.split(rho)[1])])}
    p2.init_poles = {"dual": kv_poles}
    kv_num, kv_den = pv.split(r1.rho)[0][0], np.convolve([1.0, -1.0], pv.split(r1.rho)[1])
    p2.init_response = {"dual": lambda f_: poly_freq(kv_num, f_, Ts) / poly_freq(kv_den, f_, Ts)}
    r2, why2 = _run(p2, stop_rtol, callback)
    qxv, qyv = pv.split(r1.rho)
    xm_n, ym_n = pm.numerators(r2.rho)
    ctrl = DecouplingController(qxv[0], np.convolve([1.0, -1.0], qyv), xm_n[0], ym_n, Ts)
    h1, b1 = _history([(p1, r1, [p1.BZ @ r.rho for r in r1.records])])
    h2, b2 = _history([(p2, r2, [p2.BZ @ r.rho for r in r2.records])])
    hist = {**h1, **h2}
    bnd = {**b1, **b2}
    return DecouplingDesign("sequential SISO", ctrl, [r1, r2], hist, bnd, time.perf_counter() - t0,
                            {"n_v": n_v, "n_m": n_m, "eta_ym": eta_ym, "condition": condition, "pv": pv, "pm": pm,
                             "stop_rtol": stop_rtol, "n_iter_max": n_iter,
                             "converged": why1 is None and why2 is None and all(
                                 len(r.records) < n_iter or _converged(r, p, stop_rtol) for r, p in ((r1, p1), (r2, p2))),
                             "stopped": why1 or why2, "require_data_support": bool(require_data_support)}, sup)


def _simo_ctrl(par, rho, Ts):
    qx, qy = par.split(rho)  # K_v = q1/((1-z^-1)(qy + z^-1 q2)), K_m = q2/qy
    ys = np.concatenate([qy, [0.0]]) + np.concatenate([[0.0], qx[1]])
    return DecouplingController(qx[0], np.convolve([1.0, -1.0], ys), qx[1], qy, Ts)


def controller_at(design: DecouplingDesign, k: int) -> DecouplingController:
    """The controller after iteration ``k`` (1-based). Sequential SISO: ``K_v`` of step 1 at
    iteration ``k`` and ``K_m`` of step 2 at iteration ``k`` (designed with the final ``K_v``);
    a step that stopped earlier contributes its last iterate."""
    Ts = design.controller.Ts
    n_it = max(len(r.records) for r in design.results)
    if not 1 <= k <= n_it:
        raise ValueError(f"iteration k must be in 1..{n_it}, got {k}")
    if design.strategy == "SIMO":
        return _simo_ctrl(design.params["par"], design.results[0].records[k - 1].rho, Ts)
    pv, pm = design.params["pv"], design.params["pm"]
    r1, r2 = design.results
    qxv, qyv = pv.split(r1.records[min(k, len(r1.records)) - 1].rho)
    xm, ym_ = pm.numerators(r2.records[min(k, len(r2.records)) - 1].rho)
    return DecouplingController(qxv[0], np.convolve([1.0, -1.0], qyv), xm[0], ym_, Ts)


# ---------------------------------------------------------------------------------------------
# verification with the true models and margins from FRF data
# ---------------------------------------------------------------------------------------------
def _closed_loop_poles(P: control.StateSpace, K: control.StateSpace) -> np.ndarray:
    """Poles of the loop ``u = K(-y)``, ``y = P u`` (no cancellations: every internal mode)."""
    Ap, Bp, Cp, Dp = (np.asarray(m, float) for m in (P.A, P.B, P.C, P.D))
    Ak, Bk, Ck, Dk = (np.asarray(m, float) for m in (K.A, K.B, K.C, K.D))
    # u = Ck xk - Dk y, y = Cp xp + Dp u  =>  (I + Dk Dp) u = Ck xk - Dk Cp xp
    Minv = np.linalg.inv(np.eye(Dk.shape[0]) + Dk @ Dp)
    Uxp, Uxk = -Minv @ Dk @ Cp, Minv @ Ck
    Yxp, Yxk = Cp + Dp @ Uxp, Dp @ Uxk
    A = np.block([[Ap + Bp @ Uxp, Bp @ Uxk], [-Bk @ Yxp, Ak - Bk @ Yxk]])
    return np.linalg.eigvals(A)


def _true_maps(P: control.StateSpace, K: control.StateSpace, loop: str) -> dict:
    """Every closed loop of :func:`closed_loops_frf` as a state space (``u = K e``, ``e = r - y``,
    ``y = P (u + w)``; signs dropped as there): ``P`` is ``G_v`` (single) or ``[G_v G_m]`` (dual),
    ``K`` is ``K_v`` or ``K_bar``. ``Y_r_y<c>`` needs the actuator blocks: built as
    ``G_c U_r_u<c>`` from the columns of ``P``."""
    m = P.ninputs
    one = control.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1)), P.dt)
    eye = control.ss(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((m, 0)), np.eye(m), P.dt)
    S = control.feedback(one, P * K)
    Ew = control.feedback(P, K)        # S P (1 x m)
    Ur = control.feedback(K, P)        # K S (m x 1)
    Uw = control.feedback(K * P, eye)  # K S P (m x m)
    out = {"S": S, "T": control.feedback(P * K, one), "E_w_e": Ew, "U_r_u": Ur, "U_w_u": Uw}
    for c in range(m):
        out[f"E_w{c}_e"] = Ew[0, c]
        out[f"U_r_u{c}"] = Ur[c, 0]
        out[f"Y_r_y{c}"] = P[0, c] * Ur[c, 0]
        for d in range(m):
            out[f"U_w{d}_u{c}"] = Uw[c, d]
    return out


def _constant_weight(spec: HinfSpec, f: np.ndarray):
    """The weight of ``spec`` as a constant (scalar or matrix), or ``None`` if it varies over ``f``."""
    if not callable(spec.weight):
        wa = np.asarray(spec.weight)
        return wa if wa.ndim == 2 else abs(float(wa))
    wa = np.broadcast_to(np.abs(np.asarray(spec.weight_on(f))), f.shape)
    return float(wa[0]) if np.all(wa == wa[0]) else None


@dataclass(frozen=True)
class DesignVerification:
    """A dual-stage design checked with the true models (:func:`verify_design`).

    Attributes
    ----------
    max_pole_radius : dict
        ``"single"`` / ``"dual"`` -> the largest closed-loop pole modulus over the plants, float
        (dimensionless; eigenvalues of the closed-loop ``A`` of the Fig. 3 implementation, every
        internal mode): exact, ``< 1`` is stable.
    pole_radii : dict
        ``"single"`` / ``"dual"`` -> the same per plant, a list of floats in the order of
        ``plants`` (exact).
    hinf_worst : dict
        Constraint label -> worst ``sigma_max(W H)`` over the plants and the whole unit circle,
        float (dimensionless; below 1 is met): exact for a constant weight
        (:func:`hddlib.lti.peak_gain`), on the dense lines to Nyquist for a frequency-dependent
        one (:attr:`hinf_method`).
    hinf_freq_hz : dict
        Constraint label -> where that worst value is attained, Hz.
    hinf_method : dict
        Constraint label -> ``"exact"`` or ``"dense lines to Nyquist"``.
    worst_hinf : float
        The largest value of :attr:`hinf_worst` (dimensionless).
    worst_label : str
        The constraint label it belongs to.
    dense_freq_hz : ndarray
        The dense linear grid of the frequency-dependent weights, Hz, shape ``(F_dense,)``: from
        the first design line to just below Nyquist, ``density`` times denser than ``freq_hz``.
    """

    max_pole_radius: dict
    pole_radii: dict = field(repr=False)
    hinf_worst: dict = field(repr=False)
    hinf_freq_hz: dict = field(repr=False)
    hinf_method: dict = field(repr=False)
    worst_hinf: float
    worst_label: str
    dense_freq_hz: np.ndarray = field(repr=False)


@one_blas_thread
def verify_design(design: DecouplingDesign, plants, freq_hz, weights=None, density: int = 10) -> DesignVerification:
    """Check a design with the true models (never used in the design), up to Nyquist.

    For every plant (``DualStagePlant`` with ``vcm_d``, ``pzt_d``) and both loops: the largest
    closed-loop pole radius of the Fig. 3 implementation (eigenvalues of the closed-loop ``A``,
    every internal mode), and every H-infinity constraint over the **whole** unit circle: for a
    constant weight (the weights of Eqs. 45-49, :func:`default_weights`) the exact peak of
    ``sigma(W H)`` by :func:`hddlib.lti.peak_gain` (level sets, cannot step over a resonance); for
    a frequency-dependent weight on a linear grid ``density`` times denser than ``freq_hz``,
    extended from the first line to Nyquist.

    Returns
    -------
    DesignVerification
        The pole radii per loop and the worst ``sigma(W H)`` of every constraint, each exact or on
        the dense lines as its attributes say.
    """
    from .. import lti

    ctrl = design.controller
    Ts = ctrl.Ts
    f = np.asarray(freq_hz, float)
    step = (f[-1] - f[0]) / max(density * (f.size - 1), 1)
    f_top = 0.5 / Ts * (1 - 1e-9)
    fd = np.arange(f[0], f_top, step) if step > 0 else f.copy()
    fd = np.unique(np.concatenate([fd, [f_top]]))
    W = list(weights if weights is not None else default_weights())
    radii = {"single": [], "dual": []}
    Kv, Kb = ctrl.kv_ss(), ctrl.kbar_ss()
    hw = {s_.label or f"{s_.loop}:{s_.tf}": (0.0, float("nan")) for s_ in W}
    how = {}
    for p in plants:
        vd = control.ss(p.vcm_d.A, p.vcm_d.B * VCM_UNIT, p.vcm_d.C, p.vcm_d.D * VCM_UNIT, Ts)
        dual_p = control.ss(np.block([[vd.A, np.zeros((vd.nstates, p.pzt_d.nstates))],
                                      [np.zeros((p.pzt_d.nstates, vd.nstates)), p.pzt_d.A]]),
                            np.block([[vd.B, np.zeros((vd.nstates, 1))], [np.zeros((p.pzt_d.nstates, 1)), p.pzt_d.B]]),
                            np.hstack([vd.C, p.pzt_d.C]), np.hstack([vd.D, p.pzt_d.D]), Ts)
        radii["single"].append(float(np.max(np.abs(_closed_loop_poles(vd, Kv)))))
        radii["dual"].append(float(np.max(np.abs(_closed_loop_poles(dual_p, Kb)))))
        maps = {"single": _true_maps(vd, Kv, "single"), "dual": _true_maps(dual_p, Kb, "dual")}
        for spec in W:
            label = spec.label or f"{spec.loop}:{spec.tf}"
            H = maps[spec.loop][spec.tf]
            wc = _constant_weight(spec, fd)
            if wc is not None and np.ndim(wc) == 2 and spec.tf in ("U_r_u", "U_w_u"):
                pk = lti.peak_gain(control.ss(np.zeros((0, 0)), np.zeros((0, wc.shape[1])),
                                              np.zeros((wc.shape[0], 0)), wc, Ts) * H, stable_only=False)
                val, fr, how[label] = pk.value, pk.freq_hz, "exact"
            elif wc is not None:
                scale = float(np.linalg.norm(wc)) if np.ndim(wc) == 2 else abs(float(wc))
                pk = lti.peak_gain(H, stable_only=False)
                val, fr, how[label] = pk.value * scale, pk.freq_hz, "exact"
            else:
                r = _sigma_weighted(lti.freqresp(H, fd)[None], spec, fd)[0]
                j = int(np.argmax(r))
                val, fr, how[label] = float(r[j]), float(fd[j]), "dense lines to Nyquist"
            if val > hw[label][0] or not np.isfinite(hw[label][1]):
                hw[label] = (float(val), float(fr))
    hinf = {k: v[0] for k, v in hw.items()}
    worst_label = max(hinf, key=hinf.get)
    return DesignVerification(max_pole_radius={k: max(v) for k, v in radii.items()}, pole_radii=radii,
                              hinf_worst=hinf, hinf_freq_hz={k: v[1] for k, v in hw.items()}, hinf_method=how,
                              worst_hinf=hinf[worst_label], worst_label=worst_label, dense_freq_hz=fd)


def closed_loops_frf(ctrl: DecouplingController, freq_hz, Gv, Gm) -> dict:
    """Every closed loop of both loops on the grid ``freq_hz`` (Hz) from plant FRFs ``Gv, Gm (l, F)``
    (Eq. 23).

    Keys ``"single"`` / ``"dual"`` -> dict of tf name -> complex array (``(l, F)`` for SISO,
    ``(l, a, b, F)`` for the MIMO ones ``E_w_e`` (1x2), ``U_r_u`` (2x1), ``U_w_u`` (2x2)).
    """
    kv = ctrl.kv(freq_hz)
    kb = ctrl.kbar(freq_hz)
    out = {}
    Ls = Gv * kv[None]
    Ss = 1 / (1 + Ls)
    out["single"] = {"S": Ss, "T": Ls * Ss, "U_r_u0": kv[None] * Ss, "E_w0_e": Gv * Ss, "U_w0_u0": Ls * Ss}
    L = Gv * kb[0][None] + Gm * kb[1][None]
    S = 1 / (1 + L)
    G = np.stack([Gv, Gm], axis=1)  # (l, 2, F)
    Ew = G * S[:, None, :]
    Ur = kb[None] * S[:, None, :]
    Uw = kb[None, :, None, :] * G[:, None, :, :] * S[:, None, None, :]
    d = {"S": S, "T": L * S, "E_w_e": Ew[:, None], "U_r_u": Ur[:, :, None], "U_w_u": Uw,
         "E_w0_e": Ew[:, 0], "E_w1_e": Ew[:, 1], "U_r_u0": Ur[:, 0], "U_r_u1": Ur[:, 1],
         "Y_r_y1": Gm * Ur[:, 1], "Y_r_y0": Gv * Ur[:, 0]}
    for a in range(2):
        for b in range(2):
            d[f"U_w{b}_u{a}"] = Uw[:, a, b]
    out["dual"] = d
    return out


def _sigma_weighted(H, W, f):
    """sigma_max(W H) per plant and frequency for the weight conventions of HinfSpec."""
    w = W.weight_on(f)
    H = np.asarray(H)
    if H.ndim == 2:
        return np.abs(H) * np.abs(w)[None]
    Wm = np.asarray(w)
    if Wm.ndim < 2:
        Hs = H
        scale = np.abs(w)
    else:
        Hs = np.einsum("rc,lcbf->lrbf", Wm, H) if W.tf != "E_w_e" else H * np.linalg.norm(Wm)
        scale = 1.0
    s = np.linalg.svd(np.moveaxis(Hs, -1, 1), compute_uv=False)[..., 0]  # (l, F)
    return s * (scale if np.ndim(scale) == 0 else scale[None])


def hinf_on_grid(ctrl: DecouplingController, freq_hz, Gv, Gm, weights) -> dict:
    """Worst ``sigma_max(W H_i)`` over plants and the grid ``freq_hz`` (Hz) for every constraint
    (label -> value)."""
    cl = closed_loops_frf(ctrl, freq_hz, Gv, Gm)
    return {W.label or f"{W.loop}:{W.tf}": float(np.max(_sigma_weighted(cl[W.loop][W.tf], W, freq_hz)))
            for W in weights}


#: Label of every margin figure computed from FRF lines (:func:`margins_from_frf`).
ON_THE_LINES: str = "on the measured lines"


@dataclass(frozen=True)
class WorstMargins:
    """The worst margins over the plants (Eqs. 61-65), :attr:`FRFMargins.worst`.

    Each value is that of one plant, with the frequency of that same plant's crossover; how they
    were found (on the measured lines, or exactly from models) is :attr:`label`.

    Attributes
    ----------
    peak_db : float
        The largest peak of ``|S| = |1/(1+L)|`` over the plants, dB (``nan`` without plants).
    gm_db : float
        The smallest gain margin over the plants, dB (python-control's sign: negative when the
        deciding phase crossover has ``|L| > 1``; ``inf`` when no plant has a phase crossover).
    pm_deg : float
        The smallest phase margin over the plants with a gain crossover, degrees (negative when
        ``L`` passes above -1); ``nan`` when no plant has one.
    f_gm, f_pm : float
        The frequencies of the crossovers that decide :attr:`gm_db` and :attr:`pm_deg`, Hz
        (``nan`` when there is none).
    plant_gm, plant_pm, plant_peak : int or None
        Index of the plant of :attr:`gm_db`, :attr:`pm_deg` and :attr:`peak_db` (``None`` when
        every value is ``nan``).
    label : str
        How the figures were found: :data:`ON_THE_LINES` for :func:`margins_from_frf`.
    """

    peak_db: float
    gm_db: float
    pm_deg: float
    f_gm: float
    f_pm: float
    plant_gm: int | None
    plant_pm: int | None
    plant_peak: int | None
    label: str


@dataclass(frozen=True)
class FRFMargins:
    """Sensitivity peak, gain and phase margins and every crossover of ``l`` loops
    (:func:`margins_from_frf`), python-control's conventions.

    :attr:`label` says how they were found: :data:`ON_THE_LINES` for :func:`margins_from_frf`
    (crossovers located between adjacent lines; nothing between the lines is seen), ``"exact
    (models)"`` for :func:`~hddlib.datadriven.single_stage.verify_single_stage` on models.

    Attributes
    ----------
    peak_db : ndarray
        Per plant, the peak of ``|1/(1+L)|``, dB, shape ``(l,)``.
    gm_db : ndarray
        Per plant, the gain margin ``-20 log10 |L|`` at the phase crossover whose ``|L|`` is
        closest to 1 in the log sense, dB, shape ``(l,)``; negative when that crossover has
        ``|L| > 1``, ``inf`` without a phase crossover.
    pm_deg : ndarray
        Per plant, the phase margin ``mod(angle L, 360) - 180`` at the gain crossover with the
        smallest ``|PM|``, degrees, shape ``(l,)``; negative when ``L`` passes above -1, ``nan``
        when the plant has no gain crossover (not measured).
    f_gm, f_pm : ndarray
        Per plant, the frequencies of those two deciding crossovers, Hz, shape ``(l,)`` (``nan``
        when there is none).
    gain_crossovers_hz : list of tuple
        Per plant, every frequency where ``|L| = 1``, Hz, increasing.
    gain_crossovers_pm_deg : list of tuple
        Per plant, the phase margin at each of them, degrees.
    phase_crossovers_hz : list of tuple
        Per plant, every frequency where ``L`` crosses the negative real axis, Hz, increasing.
    phase_crossovers_gm_db : list of tuple
        Per plant, the gain margin ``-20 log10 |L|`` at each of them, dB.
    label : str
        How the figures were found (see above).
    worst : WorstMargins
        The largest peak and the smallest GM and PM over the plants, with their frequencies and
        plants.
    """

    peak_db: np.ndarray
    gm_db: np.ndarray
    pm_deg: np.ndarray
    f_gm: np.ndarray
    f_pm: np.ndarray
    gain_crossovers_hz: list = field(repr=False)
    gain_crossovers_pm_deg: list = field(repr=False)
    phase_crossovers_hz: list = field(repr=False)
    phase_crossovers_gm_db: list = field(repr=False)
    label: str
    worst: WorstMargins


def _worst_margins(peak_db, gm_db, pm_deg, f_gm, f_pm, label: str) -> WorstMargins:
    """The largest peak and the smallest GM and PM over the plants (``nan`` entries skipped), each
    with its plant and the frequency of that plant's crossover."""

    def pick(x, fx, fn):
        x = np.asarray(x, float)
        ok = ~np.isnan(x)
        if not ok.any():
            return float("nan"), float("nan"), None
        i = int(np.flatnonzero(ok)[fn(x[ok])])
        return float(x[i]), float(fx[i]) if fx is not None else float("nan"), i

    gm, fgm, igm = pick(gm_db, f_gm, np.argmin)
    pm, fpm, ipm = pick(pm_deg, f_pm, np.argmin)
    pk, _, ipk = pick(peak_db, None, np.argmax)
    return WorstMargins(peak_db=pk, gm_db=gm, pm_deg=pm, f_gm=fgm, f_pm=fpm, plant_gm=igm, plant_pm=ipm,
                        plant_peak=ipk, label=label)


def margins_from_frf(freq_hz, L) -> FRFMargins:
    """Sensitivity peak, gain and phase margins and every crossover, **on the measured lines**.

    ``L``: ``(l, F)`` open-loop FRF values of ``l`` plants on the lines ``freq_hz`` (Hz). Per plant, the
    figures of :func:`hddlib.lti.frf_margins` with python-control's conventions
    (``control.stability_margins``): the phase margin ``mod(angle L, 360) - 180`` (deg) at the
    gain crossover with the smallest ``|PM|``, negative when ``L`` passes above ``-1`` (an unstable
    loop); the gain margin ``-20 log10 |L|`` (dB) at the phase crossover whose ``|L|`` is closest
    to 1 in the log sense, negative when that crossover has ``|L| > 1``; ``inf`` without a phase
    crossover. Crossovers are found between adjacent lines by linear interpolation (of ``log|L|``
    and of the unwrapped phase): nothing between the lines is seen, hence the label.

    Returns
    -------
    FRFMargins
        The per-plant peaks, margins and crossovers on the lines, labelled :data:`ON_THE_LINES`,
        and their worst case over the plants (Eqs. 61-65) as a :class:`WorstMargins`.

    Raises
    ------
    TypeError
        A real (magnitude-only) ``L``.
    ValueError
        A bad grid (at least 2 increasing frequencies), an ``L`` whose last axis is not
        ``len(freq_hz)``, or non-finite values (a NaN would drop crossings silently).
    """
    from .. import lti

    f, L = check_frf(freq_hz, L, None, "L", layout="population")
    if f.size < 2:
        raise ValueError("freq_hz must hold at least 2 frequencies to locate crossovers")
    L = L[:, 0] if L.ndim == 3 else L
    keys = ("peak_db", "gm_db", "pm_deg", "f_gm", "f_pm", "gain_crossovers_hz", "gain_crossovers_pm_deg",
            "phase_crossovers_hz", "phase_crossovers_gm_db")
    out = {k: [] for k in keys}
    for Li in L:
        out["peak_db"].append(float(np.max(20 * np.log10(np.abs(1 / (1 + Li))))))
        nz = Li != 0  # frf_margins needs nonzero values; a zero line has no crossover through it
        m = lti.frf_margins(f[nz], Li[nz]) if np.count_nonzero(nz) >= 2 else None
        if m is None:
            out["gm_db"].append(np.inf)
            out["pm_deg"].append(np.nan)
            out["f_gm"].append(np.nan)
            out["f_pm"].append(np.nan)
            for k in keys[5:]:
                out[k].append(())
            continue
        out["gm_db"].append(float(m.gm_db))
        out["f_gm"].append(float(m.gm_freq_hz))
        out["pm_deg"].append(float(m.pm_deg) if np.isfinite(m.pm_deg) else np.nan)
        out["f_pm"].append(float(m.pm_freq_hz) if np.isfinite(m.pm_deg) else np.nan)
        out["gain_crossovers_hz"].append(tuple(m.gain_crossovers_hz))
        out["gain_crossovers_pm_deg"].append(tuple(m.gain_crossovers_pm_deg))
        out["phase_crossovers_hz"].append(tuple(m.phase_crossovers_hz))
        with np.errstate(divide="ignore"):
            out["phase_crossovers_gm_db"].append(tuple(float(20 * np.log10(g)) for g in m.phase_crossovers_gm))
    res = {k: (np.array(out[k]) if k in keys[:5] else out[k]) for k in keys}
    return FRFMargins(**res, label=ON_THE_LINES,
                      worst=_worst_margins(res["peak_db"], res["gm_db"], res["pm_deg"], res["f_gm"], res["f_pm"],
                                           ON_THE_LINES))


# ---------------------------------------------------------------------------------------------
# a controller-independent check of the sequential step (Fig. 13)
# ---------------------------------------------------------------------------------------------
class _PointController:
    """Duck-typed controller whose frequency values are given (one per "frequency" entry)."""

    def __init__(self, kv, kbar):
        self._kv, self._kbar = kv, kbar

    def kv(self, f):
        return self._kv

    def kbar(self, f):
        return self._kbar


@dataclass(frozen=True)
class KmPointwiseFloor:
    """What any ``K_m`` can do with ``K_v`` fixed, per line (:func:`km_pointwise_floor`), **on the
    given lines** and up to the search grid of ``k = K_m(e^{jw})``.

    Attributes
    ----------
    freq_hz : ndarray
        The lines, Hz, shape ``(F,)``.
    mu : ndarray
        Per line, ``min_k max`` over every dual-stage constraint and plant of ``sigma(W H)``
        (dimensionless), shape ``(F,)``: ``mu > 1`` means no ``K_m`` of any order or structure
        meets the dual-stage constraints at that line (up to the grid of ``k``).
    floor_db : ndarray
        Per line, the smallest ``max_i |H_target|`` over the ``k`` that meet the other
        constraints, dB, shape ``(F,)`` (``+inf`` if none does, ``-inf`` if one makes it 0), to
        compare with the target's bound ``1/|W|``.
    k_best : ndarray
        Per line, the ``k`` that attains :attr:`mu`, complex, shape ``(F,)``.
    """

    freq_hz: np.ndarray = field(repr=False)
    mu: np.ndarray = field(repr=False)
    floor_db: np.ndarray = field(repr=False)
    k_best: np.ndarray = field(repr=False)


def km_pointwise_floor(kv, freq_hz, Gv, Gm, Ts: float, weights, target: str = "d: U wv→um",
                       n_r: int = 121, n_th: int = 120, r_range=(1e-4, 1e4), extra=None) -> KmPointwiseFloor:
    """With ``K_v`` fixed, what any ``K_m`` can do at each frequency (the sequential step, Eq. 58).

    At one frequency every dual-stage closed loop depends on ``K_v`` and on the single complex
    number ``k = K_m(e^{jw})``, shared by all plants. Over a log-polar grid of ``k`` (``n_r`` radii
    in ``r_range``, ``n_th`` angles, plus ``k = 0`` and the values ``extra (F,)`` if given, e.g. a
    design's own ``K_m``) this finds, per frequency of ``freq_hz``, ``mu``: ``min_k max`` over
    every dual-stage constraint of ``sigma(W H)`` (``mu > 1``: no ``K_m`` of any order or
    structure meets the dual-stage constraints there, up to the grid), and ``floor_db``: the
    smallest ``max_i |H_target|`` (dB) over the ``k`` that meet the others.

    ``kv (F,)`` complex values of ``K_v``; ``Gv, Gm (l, F)`` plant FRFs; ``weights``: the
    :class:`HinfSpec` list (only ``loop == "dual"`` entries are used; ``target`` must be one).

    Returns
    -------
    KmPointwiseFloor
        ``mu``, ``floor_db`` and the best ``k`` per line of ``freq_hz``.
    """
    f = np.asarray(freq_hz, float)
    kv = np.asarray(kv, complex)
    Gv, Gm = np.atleast_2d(Gv), np.atleast_2d(Gm)
    if kv.shape != f.shape or Gv.shape != Gm.shape or Gv.shape[1] != f.size:
        raise ValueError("kv must be (F,) and Gv, Gm (l, F) on the grid freq_hz")
    dual = [w for w in weights if w.loop == "dual"]
    if target not in [w.label for w in dual]:
        raise ValueError(f"target {target!r} is not a dual-stage constraint; choose from {[w.label for w in dual]}")
    if next(w for w in dual if w.label == target).tf in ("E_w_e", "U_r_u", "U_w_u"):
        raise ValueError(f"target {target!r} must be a SISO closed loop (its floor is a magnitude)")
    r = np.logspace(np.log10(r_range[0]), np.log10(r_range[1]), int(n_r))
    th = np.linspace(-np.pi, np.pi, int(n_th), endpoint=False)
    grid = np.concatenate([[0.0], (r[:, None] * np.exp(1j * th)[None]).ravel()])
    mu = np.empty(f.size)
    floor = np.empty(f.size)
    k_best = np.empty(f.size, complex)
    for j, fj in enumerate(f):
        k = grid if extra is None else np.concatenate([grid, [np.asarray(extra, complex)[j]]])
        K = k.size
        zi = np.exp(-2j * np.pi * fj * Ts)
        fr = np.full(K, fj)
        pc = _PointController(np.full(K, kv[j]), np.stack([kv[j] * (1 + zi * k), k]))
        cl = closed_loops_frf(pc, fr, np.repeat(Gv[:, j:j + 1], K, 1), np.repeat(Gm[:, j:j + 1], K, 1))["dual"]
        worst = np.zeros(K)
        others = np.zeros(K)
        for w in dual:
            ratio = np.max(_sigma_weighted(cl[w.tf], w, fr), axis=0)
            worst = np.maximum(worst, ratio)
            if w.label == target:
                tgt = np.max(np.abs(cl[w.tf]), axis=0)
            else:
                others = np.maximum(others, ratio)
        i = int(np.argmin(worst))
        mu[j], k_best[j] = worst[i], k[i]
        ok = others < 1
        floor[j] = float(20 * np.log10(np.min(tgt[ok]))) if ok.any() and np.min(tgt[ok]) > 0 else (
            -np.inf if ok.any() else np.inf)
    return KmPointwiseFloor(freq_hz=f, mu=mu, floor_db=floor, k_best=k_best)
