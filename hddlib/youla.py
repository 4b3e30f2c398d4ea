"""Reduced-complexity Youla (Youla-Kucera) parameterisation for dual-input single-output loops.

Implements Chen & Tomizuka (``chen2016youla``), Sections III-VI:

* :func:`loop_transfer` — the fictitious SISO plant ``L = P1 C1 + P2 C2`` (Eq. 6);
* :func:`inverse_factorization` — the inverse-based coprime factorisation ``N = z^-m``,
  ``D = z^-m Lhat^-1`` (Eqs. 12-13), ``Lhat`` from discrete-time balanced truncation;
* :func:`youla_controller` — the add-on controller ``C~ = (1 + D Q)/(1 - N Q)`` (Eq. 8);
* :func:`addon_closed_loop`, :func:`theorem2_poles` — the closed loop of Fig. 3 with a single
  copy of ``Q`` and the pole bookkeeping of Theorem 2;
* :func:`youla_addon` — the add-on of Fig. 3 as the two-input block ``Q [D, N]`` that a loop
  simulator (:class:`hddlib.hardware.servo.ServoLoop`) inserts before the baseline controller;
* :func:`sensitivity_eq9` (``S = S0 (1 - N Q)``, exact when ``L = N/D``) and
  :func:`sensitivity_exact` (any mismatch between ``L`` and ``Lhat``);
* :func:`band_q` — the band-pass ``Q`` of Eq. 20 (one band) and Eq. 21 (``n`` bands) with the
  band-centre relation of footnote 4; :func:`band_q_sections` — the same filter as a cascade of
  second-order sections (one pole radius per band allowed), for bands crowded near ``z = 1``;
* :func:`repetitive_q` — the repetitive ``Q`` of Section VI;
* :func:`peak_filter`, :func:`design_peak_filters` — resonant (peak) filters in the VCM path
  for the comparison of Fig. 11;
* :func:`theorem3_index`, :func:`multiplicative_weight` — robust stability (Theorem 3, Eq. 18).

Conventions: frequencies in Hz, ``Ts`` in seconds. Filter coefficients are polynomials in
``z^-1`` in ascending powers (``[b0, b1, ...]`` means ``b0 + b1 z^-1 + ...``) unless a docstring
says otherwise; python-control objects carry ``dt = Ts``.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from .frequency import check_grid, evaluate
from .frequency import check_Ts as _check_Ts
from .reduction import balanced_truncation, ssbal
from .validation import check_choice, check_complex_array, check_int, check_real, check_real_array

#: Poles or zeros with ``|z| >= 1 - UNIT_CIRCLE_TOL`` count as on (or outside) the unit circle: a
#: pole at ``|z| = 1 - 2e-16`` is numerically on it, and a filter built on it is not stable.
UNIT_CIRCLE_TOL = 1e-9

__all__ = [
    "tf_zinv",
    "ss_zinv",
    "zinv_response",
    "check_stable",
    "loop_transfer",
    "InverseFactorization",
    "inverse_factorization",
    "relative_degree",
    "youla_controller",
    "addon_closed_loop",
    "Theorem2Poles",
    "theorem2_poles",
    "youla_addon",
    "sensitivity_eq9",
    "sensitivity_exact",
    "band_q_coefficients",
    "band_q",
    "band_q_sections",
    "repetitive_q_coefficients",
    "repetitive_q",
    "peak_filter",
    "design_peak_filters",
    "multiplicative_weight",
    "theorem3_index",
    "Theorem3Index",
    "theorem3_index_exact",
]


#: The largest order :func:`ss_zinv` realises (dense ``A``: 800 MB at 10 000 states; the book's
#: repetitive ``Q`` has ``N = 310``).
MAX_SS_ORDER = 10_000


# --------------------------------------------------------------------------- helpers
def tf_zinv(num_zinv, den_zinv, Ts: float) -> control.TransferFunction:
    """``TransferFunction`` from polynomials in ``z^-1`` (ascending powers), ``dt = Ts``.

    ``Ts`` must be a positive sampling time (s): ``Ts = 0`` would make a continuous-time
    transfer function of the same coefficients, another system."""
    Ts = _check_Ts(Ts)
    b = np.atleast_1d(check_real_array(num_zinv, "num_zinv", ndim=(0, 1)))
    a = np.atleast_1d(check_real_array(den_zinv, "den_zinv", ndim=(0, 1)))
    if a.size == 0 or a[0] == 0:
        raise ValueError("den_zinv must start with a nonzero constant term (a causal filter in z^-1)")
    n = max(b.size, a.size)
    b = np.concatenate([b, np.zeros(n - b.size)])
    a = np.concatenate([a, np.zeros(n - a.size)])
    return control.tf(b, a, Ts)


def ss_zinv(num_zinv, den_zinv, Ts: float) -> control.StateSpace:
    """Controllable canonical state-space realisation of ``B(z^-1)/A(z^-1)`` (ascending powers of
    ``z^-1``), built without any root finding: safe for long filters such as the repetitive ``Q``
    (order ``N = 310``), whose ``TransferFunction`` poles python-control computes inaccurately.

    Raises ``ValueError`` for a ``Ts`` that is not a positive sampling time, ``den_zinv[0] = 0``,
    or an order above :data:`MAX_SS_ORDER` (the dense ``A`` would not fit in memory)."""
    Ts = _check_Ts(Ts)
    b = np.atleast_1d(check_real_array(num_zinv, "num_zinv", ndim=(0, 1)))
    a = np.atleast_1d(check_real_array(den_zinv, "den_zinv", ndim=(0, 1)))
    if a.size == 0 or a[0] == 0:
        raise ValueError("den_zinv must start with a nonzero constant term (a causal filter in z^-1)")
    b, a = b / a[0], a / a[0]
    n = max(b.size, a.size) - 1
    if n > MAX_SS_ORDER:
        raise ValueError(f"the filter has order {n}, above MAX_SS_ORDER = {MAX_SS_ORDER}: its dense state-space "
                         f"realisation would need {8 * n * n / 1e9:.3g} GB; use a shorter filter (for a repetitive "
                         "Q, a shorter period N)")
    b = np.concatenate([b, np.zeros(n + 1 - b.size)])
    a = np.concatenate([a, np.zeros(n + 1 - a.size)])
    if n == 0:
        return control.ss([], [], [], [[b[0]]], Ts)
    A = np.zeros((n, n))
    A[0, :] = -a[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = (b[1:] - a[1:] * b[0])[None, :]
    return control.ss(A, B, C, [[b[0]]], Ts)


def zinv_response(num_zinv, den_zinv, freq_hz, Ts: float) -> np.ndarray:
    """Frequency response of ``B(z^-1)/A(z^-1)`` at ``z = exp(j 2 pi f Ts)`` (fast, no objects).

    A thin wrapper of :func:`hddlib.lti.polyval_zinv` (Horner's rule in ``z^-1``, the package's
    one polynomial evaluator) on a checked grid (strictly increasing, below Nyquist). Rejects
    frequencies at or above Nyquist, and a frequency where ``A(z^-1)`` vanishes to rounding
    (``|A| <= 8 (deg + 1) eps sum|a_k|``: a pole of the filter on the unit circle, e.g. a
    harmonic of ``1/(1 - z^-N)``), naming it (``ValueError``)."""
    from .lti import polyval_zinv

    f = check_grid(freq_hz, Ts=Ts)
    b = np.atleast_1d(check_real_array(num_zinv, "num_zinv", ndim=(0, 1)))
    a = np.atleast_1d(check_real_array(den_zinv, "den_zinv", ndim=(0, 1)))
    if a[0] == 0:
        raise ValueError("den_zinv must start with a nonzero constant term (a causal filter in z^-1)")
    den = polyval_zinv(a, f, Ts)
    tol = 8.0 * a.size * np.finfo(float).eps * float(np.sum(np.abs(a)))
    on_pole = np.abs(den) <= tol
    if np.any(on_pole):
        k = int(np.flatnonzero(on_pole)[0])
        raise ValueError(
            f"den_zinv has a pole on the grid: A(z^-1) vanishes at freq_hz[{k}] = {f[k]:.6g} Hz "
            f"(|A| = {abs(den[k]):.2g}, a pole on the unit circle), where the response is infinite; drop that "
            "frequency from freq_hz or move the grid off the pole"
        )
    return polyval_zinv(b, f, Ts) / den


def check_stable(sys, name: str = "sys", margin: float = 0.0) -> None:
    """Raise ``ValueError`` naming ``name`` unless the discrete system has all poles with
    ``|p| < 1 - max(margin, UNIT_CIRCLE_TOL)`` (a pole at ``|z| = 1 - 2e-16`` is numerically on
    the unit circle); ``TypeError`` if it is not a discrete python-control LTI object."""
    if not isinstance(sys, control.LTI):
        raise TypeError(f"{name} must be a python-control LTI system, got {type(sys).__name__}")
    if not control.isdtime(sys, strict=True):
        raise TypeError(f"{name} must be discrete time (dt = Ts > 0)")
    margin = check_real(margin, "margin", lo=0.0, hi=1.0, hi_open=True)
    p = np.atleast_1d(control.poles(sys))
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} has non-finite poles; its model is not usable")
    rho = float(np.max(np.abs(p))) if p.size else 0.0
    if rho >= 1.0 - max(margin, UNIT_CIRCLE_TOL):
        raise ValueError(
            f"{name} must be stable (all poles inside the unit circle); its spectral radius is "
            f"{rho:.6g} (1 - {1.0 - rho:.2g}). Choose a stable {name} (e.g. alpha in (0, 1) for the "
            "band filters)"
        )


def _same_dt(name_a, a, name_b, b):
    if a.dt != b.dt:
        raise ValueError(f"{name_a} (dt={a.dt}) and {name_b} (dt={b.dt}) must have the same sampling time")


# --------------------------------------------------------------------------- Eq. 6
def loop_transfer(P1, P2, C1, C2) -> control.StateSpace:
    """The fictitious SISO plant of Fig. 2, ``L = P1 C1 + P2 C2`` (Eq. 6), in state space.

    All four must be discrete SISO systems with the same ``dt``."""
    for nm, s in (("P1", P1), ("P2", P2), ("C1", C1), ("C2", C2)):
        if not isinstance(s, control.LTI) or not control.isdtime(s, strict=True):
            raise TypeError(f"{nm} must be a discrete-time python-control LTI system")
    _same_dt("P1", P1, "P2", P2)
    _same_dt("P1", P1, "C1", C1)
    _same_dt("P1", P1, "C2", C2)
    L = control.parallel(control.series(control.ss(C1), control.ss(P1)),
                         control.series(control.ss(C2), control.ss(P2)))
    return ssbal(L)


# --------------------------------------------------------------------------- Eqs. 12-13
def relative_degree(sys, tol: float = 1e-10, max_degree: int = 50) -> int:
    """Number of leading zero Markov parameters of a discrete SISO system (its delay in samples).

    ``D = 0, CB = 0, ..., CA^{r-2}B = 0, CA^{r-1}B != 0`` gives ``r``; a parameter counts as zero
    below ``tol`` times the largest of the first ``max_degree`` parameters.

    Raises ``TypeError`` for a ``max_degree`` that is not an integer or a non-numeric ``tol``,
    ``ValueError`` for ``max_degree < 1``, a ``tol`` outside ``[0, 1)``, a system that is not
    SISO, and one that is identically zero."""
    max_degree = check_int(max_degree, "max_degree", min_value=1, max_value=100_000)
    tol = check_real(tol, "tol", lo=0.0, hi=1.0, hi_open=True)
    if not isinstance(sys, control.LTI) or isinstance(sys, control.FrequencyResponseData):
        raise TypeError(f"sys must be a python-control StateSpace or TransferFunction, got {type(sys).__name__}")
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise ValueError(f"sys must be SISO, got {sys.noutputs}x{sys.ninputs}")
    ss = control.ss(sys)
    A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    h = [float(D[0, 0])]
    x = B[:, 0].copy()
    for _ in range(max_degree):
        h.append(float((C @ x)[0]))
        x = A @ x
    h = np.abs(np.array(h))
    if h.max() == 0:
        raise ValueError("sys is identically zero; it has no relative degree")
    nz = np.nonzero(h > tol * h.max())[0]
    return int(nz[0])


def _shift_left(ss: control.StateSpace) -> control.StateSpace:
    """``z G(z)`` for a strictly proper ``G = (A, B, C, 0)``: ``(A, B, C A, C B)``."""
    A, B, C = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C))
    return control.ss(A, B, C @ A, C @ B, ss.dt)


def _inverse(ss: control.StateSpace) -> control.StateSpace:
    A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    d = float(D[0, 0])
    return control.ss(A - B @ C / d, B / d, -C / d, np.array([[1.0 / d]]), ss.dt)


def _delay(m: int, Ts: float) -> control.StateSpace:
    if m == 0:
        return control.ss([], [], [], [[1.0]], Ts)
    A = np.eye(m, k=-1)
    B = np.zeros((m, 1))
    B[0, 0] = 1.0
    C = np.zeros((1, m))
    C[0, -1] = 1.0
    return control.ss(A, B, C, [[0.0]], Ts)


@dataclass(frozen=True)
class InverseFactorization:
    """The inverse-based factorisation ``L ~ N/D`` of Eqs. 12-13.

    Made by :func:`inverse_factorization`; every system is a discrete ``control.StateSpace`` at
    the sampling time of ``Lhat``.

    Attributes
    ----------
    N : control.StateSpace
        ``N = z^-m``, ``m`` pure delays.
    D : control.StateSpace
        ``D = z^-m Lhat^-1`` (proper and stable, since ``m >= r`` and ``Lhat`` is minimum phase).
    Lm : control.StateSpace
        ``Lm = z^r Lhat``: biproper, stable and minimum phase; ``Lm = D^-1`` when ``m = r`` (the
        paper's case ``m = r = 1``).
    Lhat : control.StateSpace
        The low-order nominal loop: the one given, or the balanced truncation of ``L``.
    m : int
        Delays of ``N`` (the relative degree ``r`` by default, at least ``r``).
    r : int
        Relative degree of ``Lhat``.
    hsv : ndarray or None
        All Hankel singular values of ``L``, decreasing, when ``Lhat`` came from balanced
        truncation (:func:`hddlib.reduction.balanced_truncation`); ``None`` when ``Lhat`` was given.
    """

    N: control.StateSpace
    D: control.StateSpace
    Lm: control.StateSpace
    Lhat: control.StateSpace
    m: int
    r: int
    hsv: np.ndarray | None


def inverse_factorization(L=None, order: int = 4, m: int | None = None, Lhat=None) -> InverseFactorization:
    """Inverse-based coprime factorisation of the loop (Eqs. 12-13 of Chen & Tomizuka).

    ``Lhat`` is either given (e.g. the printed one) or obtained from ``L`` by discrete-time
    balanced truncation to ``order`` states (:func:`hddlib.reduction.balanced_truncation`; the
    paper uses the square-root method and ``order = 4``). ``m`` defaults to the relative degree
    of ``Lhat``; a larger ``m`` adds delays (``D = z^-m Lhat^-1`` stays proper).

    Raises ``ValueError`` when neither ``L`` nor ``Lhat`` is given, when ``m`` is smaller than the
    relative degree of ``Lhat`` (``D`` would be improper), or when ``Lhat`` is not minimum phase
    or not stable (``D`` or ``N/D`` would not be in the set of stable proper transfer functions).
    """
    hsv = None
    if Lhat is None:
        if L is None:
            raise ValueError("give L (to reduce by balanced truncation) or Lhat (a nominal loop)")
        order = check_int(order, "order", min_value=1)
        _as_ss(L, "L")  # type and sampling checks only: balanced_truncation realises L itself
        Lhat, hsv = balanced_truncation(L, order)
    elif not isinstance(Lhat, control.LTI):
        raise TypeError(f"Lhat must be a discrete python-control LTI system, got {type(Lhat).__name__}")
    Lhat = control.ss(Lhat)
    if not control.isdtime(Lhat, strict=True):
        raise TypeError("Lhat must be discrete time")
    if Lhat.ninputs != 1 or Lhat.noutputs != 1:
        raise ValueError(f"Lhat must be SISO, got {Lhat.noutputs} outputs x {Lhat.ninputs} inputs")
    m = check_int(m, "m", min_value=0, none_ok=True)
    check_stable(Lhat, "Lhat")
    r = relative_degree(Lhat)
    if m is None:
        m = r
    if isinstance(m, bool) or int(m) != m or m < r:
        raise ValueError(f"m must be an integer >= the relative degree {r} of Lhat (else D is improper), got {m!r}")
    m = int(m)
    Lr = Lhat
    for _ in range(r):
        Lr = _shift_left(Lr)  # z^r Lhat: biproper
    Dr = _inverse(Lr)  # z^-r Lhat^-1
    zeros = np.atleast_1d(control.poles(Dr))
    if not np.all(np.isfinite(zeros)):
        raise ValueError("Lhat's zeros are not finite; D = z^-m Lhat^-1 cannot be formed")
    if zeros.size and np.max(np.abs(zeros)) >= 1.0 - UNIT_CIRCLE_TOL:
        rz = float(np.max(np.abs(zeros)))
        raise ValueError(
            f"Lhat is not minimum phase (a zero at |z| = {rz:.16g}, 1 - {1.0 - rz:.2g}: on or outside "
            "the unit circle to machine precision); D = z^-m Lhat^-1 would have a pole there and "
            "not be stable. Use another nominal model (other order) for the inverse factorisation"
        )
    Ts = Lhat.dt
    D = control.series(Dr, _delay(m - r, Ts)) if m > r else Dr
    return InverseFactorization(N=_delay(m, Ts), D=ssbal(D), Lm=Lr, Lhat=Lhat, m=m, r=r, hsv=hsv)


# --------------------------------------------------------------------------- Eq. 8, Fig. 3, Thm 2
def _as_ss(x, name):
    if not isinstance(x, control.LTI):
        raise TypeError(f"{name} must be a python-control LTI system, got {type(x).__name__}")
    if not control.isdtime(x, strict=True):
        raise TypeError(f"{name} must be discrete time (dt = Ts > 0)")
    return control.ss(x)


def youla_controller(N, D, Q) -> control.StateSpace:
    """The add-on controller ``C~ = (1 + D Q)/(1 - N Q)`` of Eq. 8 (input: PES-side error ``e``,
    output: the signal ``u`` that drives ``[C1; C2]``), realised as in Fig. 3 with a single copy of
    ``Q``: ``u = e + Q (D e + N u)``.

    Raises ``ValueError`` if ``Q`` (or ``N``, ``D``) is unstable, ``TypeError`` for non-discrete
    input."""
    N, D, Q = _as_ss(N, "N"), _as_ss(D, "D"), _as_ss(Q, "Q")
    check_stable(Q, "Q")
    check_stable(N, "N")
    check_stable(D, "D")
    _same_dt("N", N, "D", D)
    _same_dt("N", N, "Q", Q)
    Nn = control.ss(N.A, N.B, N.C, N.D, N.dt, inputs="u", outputs="nu", name="N")
    Dd = control.ss(D.A, D.B, D.C, D.D, D.dt, inputs="e", outputs="de", name="D")
    Qq = control.ss(Q.A, Q.B, Q.C, Q.D, Q.dt, inputs="r", outputs="v", name="Q")
    sr = control.summing_junction(inputs=["de", "nu"], output="r", dt=N.dt, name="sr")
    su = control.summing_junction(inputs=["e", "v"], output="u", dt=N.dt, name="su")
    return control.interconnect([Nn, Dd, Qq, sr, su], inputs="e", outputs="u", check_unused=False)


def addon_closed_loop(L, N, D, Q, addon: bool = True) -> control.StateSpace:
    """Closed loop of Fig. 3: output disturbance ``d`` to PES ``y`` (the sensitivity ``S``).

    ``y = L u + d``, ``e = -y``, ``u = e + Q (D e + N u)`` (``u = e`` when ``addon=False``).
    States: those of ``L``, ``N``, ``D`` and ``Q`` (Theorem 2's full order, footnote 2). Works for
    any ``L`` (not only ``L = N/D``): this is the direct computation against which Eq. 9 is
    checked. Raises ``ValueError`` for an unstable ``Q``."""
    L = _as_ss(L, "L")
    if not addon:
        return control.feedback(_delay(0, L.dt), L, sign=-1)
    C = youla_controller(N, D, Q)
    _same_dt("L", L, "Q", control.ss(Q))
    return control.feedback(_delay(0, L.dt), control.series(C, L), sign=-1)


def _as_discrete_block(x, Ts: float, name: str) -> control.StateSpace:
    """``x`` as a discrete state-space system with ``dt = Ts``: a real number is a static gain,
    a discrete system must have ``dt == Ts`` (relative tolerance 1e-9) and finite matrices."""
    if isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_)):
        if not np.isfinite(x):
            raise ValueError(f"{name} is a non-finite static gain")
        return control.ss([], [], [], [[float(x)]], dt=Ts)
    sys = _as_ss(x, name)
    if sys.dt is True:
        raise ValueError(f"{name} has an unspecified sampling time; create it with dt={Ts!r}")
    if abs(sys.dt - Ts) > 1e-9 * Ts:
        raise ValueError(f"{name} has dt={sys.dt!r} s but the loop runs at Ts={Ts!r} s; resample it")
    if not all(np.all(np.isfinite(np.asarray(m, dtype=float))) for m in (sys.A, sys.B, sys.C, sys.D)):
        raise ValueError(f"{name} has non-finite state-space matrices")
    return sys


def youla_addon(Q, N, D, Ts: float) -> control.StateSpace:
    """The add-on block of Fig. 3 as a two-input block for a loop simulator.

    The reduced-complexity Youla controller (Eq. 8) ``C~ = (1 + D Q) / (1 - N Q)`` between the
    measured error ``e_m`` and the baseline controller input ``e_c`` is realised as
    ``e_c = e_m + Q (D e_m + N e_c)``; this returns the block ``Q [D, N]`` with inputs
    ``[e_m, e_c]`` and one output, the ``addon`` of :class:`hddlib.hardware.servo.ServoLoop`.
    With ``L = N / D`` the sensitivity becomes ``S = S_o (1 - N Q)`` (Eq. 9). For the
    inverse-based factorisation (Eq. 13) ``N = z^-m`` and ``D = z^-m Lhat^-1 = 1/L_m``.

    Parameters
    ----------
    Q, N, D : LTI or float
        Discrete SISO python-control systems with ``dt = Ts``, or real numbers (static gains).
        ``N`` must be strictly proper (``N = z^-m``, ``m >= 1``), so that the add-on introduces
        no algebraic loop.
    Ts : float
        Sampling time, s.

    Returns
    -------
    StateSpace
        The block ``Q [D, N]``: inputs ``[e_m, e_c]``, one output.

    Raises
    ------
    TypeError
        A block that is neither a number nor a discrete python-control system.
    ValueError
        A block that is not SISO, has another sampling time or is unstable (Theorem 2: the
        add-on loop keeps the poles of ``Q``, ``N`` and ``D``), or an ``N`` that is not
        strictly proper.
    """
    Ts = _check_Ts(Ts)
    Qd, Nd, Dd = (_as_discrete_block(s, Ts, nm) for s, nm in ((Q, "Q"), (N, "N"), (D, "D")))
    for s, nm in ((Qd, "Q"), (Nd, "N"), (Dd, "D")):
        if s.ninputs != 1 or s.noutputs != 1:
            raise ValueError(f"{nm} must be SISO")
    for s, nm in ((Qd, "Q"), (Nd, "N"), (Dd, "D")):
        # Theorem 2: the add-on loop keeps the poles of Q, N and D, so an unstable one makes the
        # loop unstable whatever the controllers are
        check_stable(s, nm)
    if abs(float(np.asarray(Nd.D).ravel()[0])) > 0:
        raise ValueError("N must be strictly proper (N = z^-m with m >= 1) to avoid an algebraic loop")
    DN = control.append(Dd, Nd)  # 2 in, 2 out
    summ = control.ss([], [], [], [[1.0, 1.0]], dt=Ts)
    return control.series(control.series(DN, summ), Qd)


@dataclass(frozen=True)
class Theorem2Poles:
    """Pole bookkeeping of Theorem 2 (:func:`theorem2_poles`): the poles of the add-on loop of
    Fig. 3 next to those the theorem predicts. Each field is a 1-D complex ndarray of the poles
    (eigenvalues of the state-space realisation, ``control.poles``: numerical, to the rounding
    of the eigenvalue solver), discrete ``z``-plane.

    Attributes
    ----------
    closed_loop : ndarray
        Poles of :func:`addon_closed_loop` (the whole loop with one copy of ``Q``).
    baseline : ndarray
        Poles of the baseline loop ``1/(1 + L)``.
    Q : ndarray
        Poles of ``Q``.
    N : ndarray
        Poles of ``N``.
    D : ndarray
        Poles of ``D``.

    Notes
    -----
    For ``L = N/D`` exactly, ``closed_loop`` equals the union of the other four (footnote 2).
    """

    closed_loop: np.ndarray
    baseline: np.ndarray
    Q: np.ndarray
    N: np.ndarray
    D: np.ndarray


def theorem2_poles(L, N, D, Q) -> Theorem2Poles:
    """Pole bookkeeping of Theorem 2: the poles of :func:`addon_closed_loop`, of the baseline
    loop ``1/(1+L)`` and of ``Q``, ``N`` and ``D``. For ``L = N/D`` exactly, the closed loop's
    equal the union of the other four (footnote 2).

    Returns
    -------
    Theorem2Poles
        The five arrays of complex poles.
    """
    return Theorem2Poles(
        closed_loop=np.atleast_1d(control.poles(addon_closed_loop(L, N, D, Q))),
        baseline=np.atleast_1d(control.poles(control.feedback(_delay(0, L.dt), _as_ss(L, "L")))),
        Q=np.atleast_1d(control.poles(Q)),
        N=np.atleast_1d(control.poles(N)),
        D=np.atleast_1d(control.poles(D)),
    )


def _responses(names, values, complex_names=()):
    """Complex responses on one grid: finite, same shape; those in ``complex_names`` must be
    complex (magnitudes lose the phase every one of these formulas needs)."""
    out = [check_complex_array(v, nm, require_complex=nm in complex_names) for nm, v in zip(names, values)]
    shp = next((o.shape for o in out if o.ndim), ())
    for nm, o in zip(names, out):
        if o.ndim and o.shape != shp:
            raise ValueError(f"{nm} has shape {o.shape}, {names[0]} {shp}: give every response on the same grid")
    return out


def sensitivity_eq9(S0_f, N_f, Q_f) -> np.ndarray:
    """Eq. 9 on a grid: ``S = S0 (1 - N Q)`` (exact when ``L = N/D``; Eq. 14 approximation else).

    Parameters
    ----------
    S0_f, N_f, Q_f : array_like
        Complex frequency responses on the same grid (baseline sensitivity, ``N``, ``Q``).

    Raises
    ------
    TypeError
        Real (magnitude-only) ``S0_f`` or ``Q_f``.
    ValueError
        Non-finite values or responses on different grids.
    """
    S0_f, N_f, Q_f = _responses(("S0_f", "N_f", "Q_f"), (S0_f, N_f, Q_f), ("S0_f", "Q_f"))
    return S0_f * (1 - N_f * Q_f)


def sensitivity_exact(L_f, N_f, D_f, Q_f) -> np.ndarray:
    """Sensitivity of the Fig. 3 loop on a grid for any ``L`` (``L`` need not equal ``N/D``):

    ``S = (1 - N Q) / (1 + L + Q (L D - N))`` = ``S0 (1 - N Q) / (1 + S0 Q N (L/Lhat - 1))``.
    Reduces to Eq. 9 when ``L D = N``. Complex arrays on the same grid; raises ``TypeError`` for
    real (magnitude-only) ``L_f``, ``D_f`` or ``Q_f`` and ``ValueError`` for non-finite values or
    different grids."""
    L_f, N_f, D_f, Q_f = _responses(("L_f", "N_f", "D_f", "Q_f"), (L_f, N_f, D_f, Q_f),
                                    ("L_f", "D_f", "Q_f"))
    return (1 - N_f * Q_f) / (1 + L_f + Q_f * (L_f * D_f - N_f))


# --------------------------------------------------------------------------- Eqs. 20-21
def _check_alpha(alpha, closed: bool = False):
    a = check_real(alpha, "alpha", finite=False)
    ok = (0.0 <= a <= 1.0) if closed else (0.0 < a < 1.0)
    if not np.isfinite(a) or not ok:
        rng = "[0, 1]" if closed else "(0, 1)"
        raise ValueError(f"alpha must lie in {rng} (it sets the band width; 1 would put Q's poles on the unit circle), got {alpha!r}")
    return a




def _check_centres(centres_hz, Ts: float) -> np.ndarray:
    """Band centres as a non-empty 1-D array strictly inside ``(0, Nyquist)``; ``ValueError`` otherwise."""
    c = np.atleast_1d(np.asarray(centres_hz, dtype=float))
    if c.ndim != 1 or c.size == 0:
        raise ValueError("centres_hz must be a non-empty list of band centres in Hz")
    nyq = 0.5 / Ts
    if np.any(~np.isfinite(c)) or np.any(c <= 0) or np.any(c >= nyq):
        raise ValueError(
            f"every band centre must lie strictly between 0 and the Nyquist frequency {nyq:.6g} Hz, "
            f"got {c.tolist()}"
        )
    return c


def band_q_coefficients(centres_hz, alpha: float, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients ``(B_Q, A_Q)`` (ascending powers of ``z^-1``) of the band filter of Eq. 21.

    With ``A(z^-1) = prod_i (1 - 2 cos(2 pi Omega_i Ts) z^-1 + z^-2) = sum_k a_k z^-k`` (footnote 4;
    ``a_k = a_{2n-k}``, ``a_0 = a_{2n} = 1``): ``A_Q(z^-1) = A(alpha z^-1) = sum_k a_k alpha^k z^-k``
    and ``B_Q(z^-1) = sum_{k=1}^{2n} (alpha^k - 1) a_k z^-(k-1)``, so that
    ``1 - z^-1 Q = A(z^-1)/A(alpha z^-1)``: zeros on the unit circle at every ``Omega_i``, poles at
    radius ``alpha``. ``n = 1`` is Eq. 20 with ``a = -2 cos(2 pi Omega Ts)``. Designed for
    ``N = z^-1`` (``m = 1``).

    Raises ``ValueError`` for an empty list of centres, a centre ``<= 0`` or ``>=`` Nyquist
    ``1/(2 Ts)``, ``alpha`` outside ``(0, 1)``, or a filter whose poles the multiplied-out
    polynomial does not keep near radius ``alpha`` (many bands clustered near ``z = 1``;
    :func:`band_q_sections` realises those).

    Examples
    --------
    One band at a quarter of the sampling rate, where ``cos(2 pi Omega Ts) = 0``:

    >>> BQ, AQ = band_q_coefficients([2500.0], 0.9, 1e-4)
    >>> [round(float(x), 6) for x in AQ], [round(float(x), 6) for x in BQ]
    ([1.0, 0.0, 0.81], [0.0, -0.19])
    """
    Ts = _check_Ts(Ts)
    a = _check_alpha(alpha)
    c = _check_centres(centres_hz, Ts)
    A = np.array([1.0])
    for fc in c:
        A = np.convolve(A, [1.0, -2.0 * np.cos(2 * np.pi * fc * Ts), 1.0])
    k = np.arange(A.size)
    AQ = A * a**k
    BQ = ((a ** k[1:]) - 1.0) * A[1:]
    # Every pole of Q lies at radius alpha in exact arithmetic; multiplied out into one polynomial
    # of degree 2n, bands close together near z = 1 move them (roots of clustered polynomials are
    # ill-conditioned). Seen: five audio/RRO bands with poles within 1e-3 of z = 1 realised at
    # radius 1.0055, an unstable Q. Such a Q is refused rather than returned.
    r = float(np.max(np.abs(np.roots(AQ)))) if AQ.size > 1 else 0.0
    if not r < a + 0.5 * (1.0 - a):
        raise ValueError(
            f"the band filter of {c.size} bands with alpha={a:.6g} is not realisable as one polynomial in floating "
            f"point: its largest pole radius comes out at {r:.6g} (exact: {a:.6g}); realise it as a cascade of "
            "second-order sections with band_q_sections (the same filter), or use fewer bands or a smaller alpha"
        )
    return BQ, AQ


def band_q(centres_hz, alpha: float, Ts: float) -> control.TransferFunction:
    """The band filter ``Q(z^-1) = B_Q/A_Q`` of Eqs. 20-21 as a ``TransferFunction`` (``dt = Ts``).

    See :func:`band_q_coefficients` for the formulas and the errors raised."""
    BQ, AQ = band_q_coefficients(centres_hz, alpha, Ts)
    return tf_zinv(BQ, AQ, Ts)


# --------------------------------------------------------------------------- Section VI (RC)
def band_q_sections(centres_hz, alpha, Ts: float) -> control.StateSpace:
    """The band filter of Eq. 21 realised as a cascade of second-order sections, one per band.

    ``1 - z^-1 Q = prod_i A_i(z^-1) / A_i(alpha_i z^-1)`` with ``A_i = 1 - 2 cos(2 pi Omega_i Ts)
    z^-1 + z^-2``: the filter of :func:`band_q_coefficients` when every ``alpha_i`` is the same,
    but never multiplied out into one polynomial, so its poles stay at radius ``alpha_i`` however
    many bands crowd near ``z = 1`` (there the expanded polynomial loses them to rounding).
    ``alpha`` is one radius for every band or one per band (a narrow run-out line beside a wide
    audio peak). Returns ``Q`` as a ``StateSpace`` (``dt = Ts``), for ``N = z^-1`` (``m = 1``).

    Raises ``ValueError`` for an empty list of centres, a centre outside ``(0, Nyquist)``, an
    ``alpha`` outside ``(0, 1)`` or a list of them of another length than the centres.

    Examples
    --------
    Seven bands within 200 Hz of DC at alpha = 0.9994 (:func:`band_q_coefficients` refuses them):

    >>> import numpy as np
    >>> Q = band_q_sections([20, 40, 60, 80, 100, 150, 200], 0.9994, 1e-4)
    >>> round(float(np.max(np.abs(np.linalg.eigvals(Q.A)))), 6)
    0.9994
    """
    Ts = _check_Ts(Ts)
    c = _check_centres(centres_hz, Ts)
    al = np.atleast_1d(np.asarray(alpha, dtype=float))
    if al.ndim != 1 or al.size not in (1, c.size):
        raise ValueError(f"alpha must be one radius or one per band ({c.size}), got {np.shape(alpha)}")
    al = np.array([_check_alpha(a) for a in np.broadcast_to(al, c.shape)])
    # z^-1 Q = 1 - prod_i H_i, H_i = A_i(z^-1)/A_i(alpha_i z^-1) (notch sections in cascade)
    H = control.ss([], [], [], [[1.0]], dt=Ts)
    for fc, a in zip(c, al):
        cth = np.cos(2 * np.pi * fc * Ts)
        sec = control.ss(ss_zinv([1.0, -2.0 * cth, 1.0], [1.0, -2.0 * a * cth, a * a], Ts))
        H = control.series(H, sec)
    G = control.ss(H.A, -np.asarray(H.B), np.asarray(H.C), 1.0 - np.asarray(H.D), Ts)  # 1 - prod H_i
    if abs(float(np.asarray(G.D).ravel()[0])) > 1e-12:  # each H_i has H_i(inf) = 1
        raise ValueError("internal: 1 - prod H_i must be strictly proper")
    A, B, C = (np.asarray(m, float) for m in (G.A, G.B, G.C))
    return control.ss(A, B, C @ A, C @ B, Ts)  # Q = z (1 - prod H_i)


def repetitive_q_coefficients(N: int, m: int, alpha_N: float, q=(0.25, 0.5, 0.25)) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients (ascending powers of ``z^-1``) of the repetitive ``Q`` of Section VI:

    ``Q = z^-nq q(z, z^-1) (1 - alpha^N) z^-(N - m - nq) / (1 - alpha^N z^-N)``,

    ``q`` the symmetric (zero-phase) FIR coefficients ``[q_-nq, ..., q_0, ..., q_nq]`` (default
    ``(z + 2 + z^-1)/4``, ``nq = 1``; the paper does not print its ``q``). Then
    ``1 - z^-m Q = (1 - alpha^N z^-N - (1 - alpha^N) z^-N q(z, z^-1)) / (1 - alpha^N z^-N)``: zeros
    near every harmonic ``k/(N Ts)`` where ``q ~ 1``.

    Raises ``ValueError`` for ``N`` not a positive integer, ``m < 0``, ``N - m - nq < 0``,
    ``alpha_N`` outside ``[0, 1)``, or a ``q`` of even length / not symmetric.
    """
    N = check_int(N, "N (period in samples)", min_value=1)
    m = check_int(m, "m (delay in samples)", min_value=0)
    aN = check_real(alpha_N, "alpha_N (= alpha^N)", lo=0.0, hi=1.0, hi_open=True)
    q = check_real_array(q, "q")
    if q.ndim != 1 or q.size % 2 == 0 or not np.allclose(q, q[::-1]):
        raise ValueError("q must be symmetric FIR coefficients [q_-nq .. q_0 .. q_nq] of odd length (zero phase)")
    nq = (q.size - 1) // 2
    N, m = int(N), int(m)
    lag = N - m - nq
    if lag < 0:
        raise ValueError(f"N - m - nq must be >= 0 (got N={N}, m={m}, nq={nq}); use a longer period or smaller m")
    num = np.zeros(nq + lag + q.size)  # z^-nq q(z,z^-1) is causal: q[0] + q[1] z^-1 + ...
    num[lag:lag + q.size] = (1.0 - aN) * q
    den = np.zeros(N + 1)
    den[0], den[N] = 1.0, -aN
    return np.trim_zeros(num, "b"), den


def repetitive_q(N: int, m: int, alpha_N: float, Ts: float, q=(0.25, 0.5, 0.25)) -> control.StateSpace:
    """The repetitive ``Q`` of Section VI as a ``StateSpace`` (order ``N``, ``dt = Ts``; state space
    because a degree-``N`` polynomial's roots are not computed reliably); see
    :func:`repetitive_q_coefficients`."""
    N = check_int(N, "N (period in samples)", min_value=1)
    if N > MAX_SS_ORDER:
        raise ValueError(f"N={N}: the repetitive Q has order {N}, above MAX_SS_ORDER = {MAX_SS_ORDER} (its dense "
                         "state-space realisation would not fit in memory); use a shorter period")
    num, den = repetitive_q_coefficients(N, m, alpha_N, q)
    return ss_zinv(num, den, _check_Ts(Ts))


# --------------------------------------------------------------------------- peak filters
def peak_filter(centre_hz: float, gain: float, zeta: float, phase_deg: float, Ts: float,
                form: str = "zero_dc") -> control.TransferFunction:
    """Resonant (peak) filter for the VCM path, discretised by Tustin with prewarping at the
    centre (so the value at the centre is exact):

    ``form="atsumi"``: ``F(s) = gain * 2 zeta w (s cos(theta) + w sin(theta)) / (s^2 + 2 zeta w s + w^2)``
    (the phase-stabilised resonant filter of Atsumi et al., ref. [27] of the paper; DC gain
    ``2 gain zeta sin(theta)``);
    ``form="zero_dc"`` (default): ``F(s) = gain * 2 zeta s (w cos(theta) - s sin(theta)) / (s^2 + 2 zeta w s + w^2)``
    (same value at the centre, zero DC gain, so it leaves the low-frequency loop alone when it
    multiplies a controller; high-frequency gain ``-2 gain zeta sin(theta)``).
    Both: ``w = 2 pi centre_hz``, ``theta = phase_deg``, ``F(j w) = gain * exp(-j theta)``.

    Raises ``ValueError`` for a centre outside ``(0, Nyquist)``, ``gain < 0``, ``zeta <= 0`` or an
    unknown ``form``."""
    Ts = _check_Ts(Ts)
    centre_hz = check_real(centre_hz, "centre_hz", lo=0.0, hi=0.5 / Ts, lo_open=True, hi_open=True, unit="Hz")
    gain = check_real(gain, "gain", lo=0.0)
    zeta = check_real(zeta, "zeta (it sets the filter width)", lo=0.0, lo_open=True)
    phase_deg = check_real(phase_deg, "phase_deg", unit="deg")
    check_choice(form, "form", ("zero_dc", "atsumi"))
    w = 2 * np.pi * centre_hz
    th = np.deg2rad(phase_deg)
    if form == "atsumi":
        num = [gain * 2 * zeta * w * np.cos(th), gain * 2 * zeta * w * w * np.sin(th)]
    elif form == "zero_dc":
        num = [-gain * 2 * zeta * np.sin(th), gain * 2 * zeta * w * np.cos(th), 0.0]
    else:
        raise ValueError(f"form must be 'zero_dc' or 'atsumi', got {form!r}")
    Fc = control.tf(num, [1.0, 2 * zeta * w, w * w])
    return control.sample_system(Fc, Ts, method="tustin", prewarp_frequency=w)


def design_peak_filters(S0_f, P1C1_f, freq_hz, centres_hz, depth_db: float, widths_hz, Ts: float,
                        form: str = "zero_dc"):
    """Peak filters ``F = sum_i F_i`` in the VCM path: loop ``L' = P1 C1 (1 + F) + P2 C2``.

    Designed one after another on the grid ``freq_hz``: with the current sensitivity ``S_{i-1}``
    (``S_0`` = baseline ``S0_f``) and ``T_i = S_{i-1} P1 C1``, the new sensitivity is
    ``S_i = S_{i-1} / (1 + T_i F_i)``. Filter ``i`` gets the phase ``theta_i = angle T_i(c_i)`` (so
    ``T_i F_i`` is real positive at its centre ``c_i``: the phase-stabilised resonant filter), the gain
    ``(10^(-depth_db/20) - 1)/|T_i(c_i)|`` (``|S_i/S_{i-1}| = 10^(depth_db/20)`` at ``c_i``) and
    ``zeta_i = width_i / (2 c_i)`` (half-power width ``~ width_i``); ``form`` as in
    :func:`peak_filter`. The closed loop must still be
    checked for stability with the true models (the design uses only frequency responses).

    Returns ``(list of TransferFunction F_i, S_f)`` with ``S_f`` the designed sensitivity on the grid.
    Raises ``ValueError`` for ``depth_db >= 0`` or a centre outside the grid.
    """
    f = check_grid(freq_hz, Ts=Ts)
    c = np.atleast_1d(check_real_array(centres_hz, "centres_hz", ndim=(0, 1), positive=True))
    wd = check_real_array(widths_hz, "widths_hz", ndim=(0, 1), positive=True)
    if wd.ndim and wd.shape != c.shape:
        raise ValueError(f"widths_hz must be one width or one per centre ({c.size}), got {wd.size}")
    w = np.broadcast_to(wd, c.shape)
    depth_db = check_real(depth_db, "depth_db", unit="dB")
    if not depth_db < 0:
        raise ValueError(f"depth_db must be negative (an attenuation), got {depth_db!r}")
    S0_f, P1C1_f = _responses(("S0_f", "P1C1_f"), (S0_f, P1C1_f), ("S0_f", "P1C1_f"))
    if S0_f.shape != f.shape:
        raise ValueError(f"S0_f and P1C1_f must be on freq_hz (shape {f.shape}), got {S0_f.shape}")
    if np.any(c < f[0]) or np.any(c > f[-1]):
        raise ValueError("every centre must lie inside the frequency grid freq_hz")
    S = np.asarray(S0_f, dtype=complex).copy()
    PC = np.asarray(P1C1_f, dtype=complex)
    zi = np.exp(-2j * np.pi * f * Ts)
    filters = []
    for ci, wi in zip(c, w):
        T = S * PC
        Ti = np.interp(ci, f, np.real(T)) + 1j * np.interp(ci, f, np.imag(T))
        k = (10 ** (-depth_db / 20) - 1) / abs(Ti)
        F = peak_filter(ci, k, wi / (2 * ci), np.rad2deg(np.angle(Ti)), Ts, form=form)
        num, den = (np.asarray(x).ravel() for x in (F.num[0][0], F.den[0][0]))
        Ff = np.polyval(num, 1 / zi) / np.polyval(den, 1 / zi)
        S = S / (1 + T * Ff)
        filters.append(F)
    return filters, S


# --------------------------------------------------------------------------- Theorem 3
def multiplicative_weight(low: float, high: float, corner_hz: float, Ts: float) -> control.TransferFunction:
    """First-order multiplicative-uncertainty weight ``W(z)`` (Tustin of
    ``W(s) = (high s / wc + low)/(s / wc + 1)``, ``wc = 2 pi corner_hz``): ``|W| = low`` at DC, rising
    through ``~ sqrt(low^2 + high^2)/sqrt(2)`` at ``corner_hz`` towards ``high``.

    Raises ``ValueError`` unless ``0 <= low <= high`` and ``0 < corner_hz < Nyquist``."""
    Ts = _check_Ts(Ts)
    low, high = check_real(low, "low", lo=0.0), check_real(high, "high", lo=0.0)
    corner_hz = check_real(corner_hz, "corner_hz", unit="Hz")
    if not (0 <= low <= high):
        raise ValueError(f"need 0 <= low <= high, got low={low!r}, high={high!r}")
    if not (0 < corner_hz < 0.5 / Ts):
        raise ValueError(f"corner_hz must lie strictly between 0 and Nyquist, got {corner_hz!r}")
    wc = 2 * np.pi * corner_hz
    return control.sample_system(control.tf([high / wc, low], [1 / wc, 1.0]), Ts, method="tustin")


def theorem3_index(P1_f, P2_f, C1bar_f, C2bar_f, W1_f, W2_f) -> np.ndarray:
    """Left side of Eq. 18 on a grid:
    ``(|P1 W1 C1bar| + |P2 W2 C2bar|) / |1 + P1 C1bar + P2 C2bar|``.

    Theorem 3: the loop is robustly stable for all ``|Delta_i| <= 1`` iff it is nominally stable
    and this index is ``< 1`` at every frequency. ``C_ibar = C~ C_i`` (Eq. 16); for the baseline
    take ``C~ = 1``.

    Parameters
    ----------
    P1_f, P2_f, C1bar_f, C2bar_f : array_like
        Complex frequency responses on one grid (the phase matters in the denominator).
    W1_f, W2_f : array_like
        Uncertainty weights on the same grid (complex or magnitudes).

    Raises
    ------
    TypeError
        Real (magnitude-only) plant or controller responses.
    ValueError
        Non-finite values (a NaN would make the index NaN, read as "not < 1" nowhere) or
        responses on different grids.
    """
    P1_f, P2_f, C1bar_f, C2bar_f, W1_f, W2_f = _responses(
        ("P1_f", "P2_f", "C1bar_f", "C2bar_f", "W1_f", "W2_f"),
        (P1_f, P2_f, C1bar_f, C2bar_f, W1_f, W2_f), ("P1_f", "P2_f", "C1bar_f", "C2bar_f"))
    return (np.abs(P1_f * W1_f * C1bar_f) + np.abs(P2_f * W2_f * C2bar_f)) / np.abs(1 + P1_f * C1bar_f + P2_f * C2bar_f)


def frequency_response(sys, freq_hz) -> np.ndarray:
    """Shortcut for :func:`hddlib.frequency.evaluate` (SISO complex response on ``freq_hz``)."""
    return evaluate(sys, freq_hz)


# --------------------------------------------------------------------------- Theorem 3, exact
@dataclass(frozen=True)
class Theorem3Index:
    """The Eq. 18 index over the whole unit circle (see :func:`theorem3_index_exact`).

    Attributes
    ----------
    value : float
        ``max_w index(w)`` as attained: the index *evaluated* at ``freq_hz`` (a lower bound of the
        peak; ``nan`` when the nominal loop is unstable).
    upper : float
        Certified upper bound of the peak over the whole circle (a scaled peak gain).
    freq_hz : float
        Where ``value`` is attained, Hz.
    robust : bool or None
        Theorem 3's verdict: ``True`` iff nominally stable and ``upper < 1``; ``False`` if the
        nominal loop is unstable or ``value >= 1``; ``None`` if ``value < 1 <= upper`` (not
        decided within ``tol``).
    certified : bool
        ``upper <= value (1 + tol)``: the peak is known to the relative tolerance ``tol``.
    nominal : hddlib.lti.StabilityCertificate
        Internal stability of the nominal loop (every state of plants, controllers, add-on and
        weights), from the eigenvalues.
    scaling : float
        The constant ``d`` of the certificate (see :func:`theorem3_index_exact`).
    tol : float
        Relative tolerance asked for.
    system : control.StateSpace
        The two-output closed loop ``d -> (W1 P1 C1bar S d, W2 P2 C2bar S d)`` whose outputs'
        magnitudes sum to the index (``lti.freqresp`` of it draws the curve exactly).
    method : str
        How the numbers were found.
    """

    value: float
    upper: float
    freq_hz: float
    robust: bool | None
    certified: bool
    nominal: object
    scaling: float
    tol: float
    system: control.StateSpace
    method: str


def _theorem3_system(P1, P2, C1, C2, W1, W2, Ct):
    """``d -> [W1 P1 C1 u; W2 P2 C2 u]`` with ``u = Ct e``, ``e = -(P1 C1 u + P2 C2 u + d)``: one
    copy of every block, so the ``A`` matrix holds all the loop's states once."""
    blocks = (("P1", P1), ("P2", P2), ("C1", C1), ("C2", C2), ("W1", W1), ("W2", W2))
    if Ct is not None:
        blocks += (("Ct", Ct),)
    ss = {}
    for nm, s in blocks:
        s = _as_ss(s, nm)
        if s.ninputs != 1 or s.noutputs != 1:
            raise ValueError(f"{nm} must be SISO, got {s.noutputs} outputs x {s.ninputs} inputs")
        _same_dt("P1", ss.get("P1", s), nm, s)
        ss[nm] = s
    for nm in ("W1", "W2"):
        check_stable(ss[nm], nm)
    Ts = ss["P1"].dt

    def named(s, i, o, nm):
        return control.ss(s.A, s.B, s.C, s.D, Ts, inputs=i, outputs=o, name=nm)

    G1 = control.ss(control.series(ss["C1"], ss["P1"]))
    G2 = control.ss(control.series(ss["C2"], ss["P2"]))
    parts = [named(G1, "u", "g1", "G1"), named(G2, "u", "g2", "G2"),
             named(ss["W1"], "g1", "z1", "W1"), named(ss["W2"], "g2", "z2", "W2"),
             control.summing_junction(inputs=["-g1", "-g2", "-d"], output="e", dt=Ts, name="sum")]
    if Ct is None:
        parts.append(control.summing_junction(inputs=["e"], output="u", dt=Ts, name="Ct"))
    else:
        parts.append(named(ss["Ct"], "e", "u", "Ct"))
    T = control.interconnect(parts, inputs="d", outputs=["z1", "z2"], check_unused=False)
    return control.ss(T.A, T.B, T.C, T.D, Ts)


def theorem3_index_exact(P1, P2, C1, C2, W1, W2, Ct=None, *, tol: float = 1e-4,
                         max_iter: int = 8) -> Theorem3Index:
    """Theorem 3 (Eq. 18) from the models, over the **whole** unit circle, not on a grid.

    The index is ``f(w) = |a(w)| + |b(w)|`` with ``a = W1 P1 C1bar S``, ``b = W2 P2 C2bar S``,
    ``C_ibar = C~ C_i`` and ``S = 1/(1 + P1 C1bar + P2 C2bar)`` (the form of
    :func:`theorem3_index`). A sum of magnitudes is not a singular value, so it is bracketed:

    * **upper bound** (certified): for every constant ``d > 0`` and every ``w``,
      ``(|a| + |b|)^2 <= (1 + d)|a|^2 + (1 + 1/d)|b|^2`` (equality iff ``|b| = d |a|``), so
      ``max f <= || [sqrt(1 + d) a; sqrt(1 + 1/d) b] ||_inf``, the peak gain of a stable
      two-output state-space system over the whole circle (:func:`hddlib.lti.peak_gain`, a
      level-set method that cannot step over a resonance; its own bound ``value (1 + 2 tol)``
      is used). This is the constant-D-scaled small-gain bound of the two-block structure.
    * **lower bound** (attained): ``f`` *evaluated* (:func:`hddlib.lti.freqresp`) where the
      scaled peak is attained, then refined next to it by zooming grids (65 points, each 32x narrower).

    ``d`` starts at ``|b|/|a|`` at the largest ``f`` on 0, Nyquist, the closed-loop pole angles
    and 1024 linear lines, and is reset to ``|b|/|a|`` at the scaled peak until the bracket closes
    to ``tol`` (relative) or ``max_iter`` peak gains were computed. At a sharp peak shared by
    ``a`` and ``b`` (both carry ``S``; their ratio ``W2 P2 C2/(W1 P1 C1)`` does not involve the
    add-on) the bound is tight to first order, so one or two peak gains usually suffice.

    Parameters
    ----------
    P1, P2, C1, C2 : control.LTI
        Discrete SISO plants and baseline controllers (the true models), same ``dt``.
    W1, W2 : control.LTI
        Stable discrete SISO multiplicative weights (:func:`multiplicative_weight`).
    Ct : control.LTI, optional
        The add-on controller ``C~`` (e.g. ``youla_controller(N, D, Q)``, a single copy of ``Q``);
        ``None`` is the baseline, ``C~ = 1``.
    tol : float, default 1e-4
        Relative width of the bracket ``[value, upper]`` asked for (in ``[1e-8, 0.1]``).
    max_iter : int, default 8
        Largest number of scaled peak gains.

    Returns
    -------
    Theorem3Index
        ``value`` (attained), ``upper`` (certified), ``freq_hz``, ``robust``, ``certified``,
        the nominal stability certificate and the two-output system.

    Raises
    ------
    TypeError
        Non-discrete or non-LTI arguments.
    ValueError
        Non-SISO blocks, different sampling times, an unstable weight, ``tol`` out of range.
    """
    from . import lti

    tol = check_real(tol, "tol", lo=1e-8)
    if tol > 0.1:
        raise ValueError(f"tol must lie in [1e-8, 0.1], got {tol!r}")
    max_iter = check_int(max_iter, "max_iter", min_value=1)
    T = _theorem3_system(P1, P2, C1, C2, W1, W2, Ct)
    Ts = float(T.dt)
    nominal = lti.is_stable(T)
    if not nominal.stable:
        return Theorem3Index(float("nan"), float("nan"), float("nan"), False, False, nominal, float("nan"),
                             tol, T, "nominal loop unstable (Theorem 3 needs nominal stability)")
    nyq = 0.5 / Ts
    A, B, C, Dm = (np.asarray(x, dtype=float) for x in (T.A, T.B, T.C, T.D))

    def parts(fr):
        H = np.asarray(lti.freqresp(T, np.atleast_1d(np.asarray(fr, dtype=float))))
        return np.abs(H[0, 0]), np.abs(H[1, 0])

    def f_at(fr):
        a, b = parts(fr)
        return a + b

    def ratio(fr):
        a, b = parts(fr)
        a, b = float(a[0]), float(b[0])
        if a == 0 and b == 0:
            return 1.0
        return float(np.clip(b / max(a, 1e-300), 1e-12, 1e12))

    lam = np.linalg.eigvals(A) if A.size else np.zeros(0)
    f0 = np.unique(np.concatenate([[0.0, nyq], np.linspace(0.0, nyq, 1024),
                                   np.abs(np.angle(lam)) / (2 * np.pi * Ts)]))
    f0 = f0[(f0 >= 0) & (f0 <= nyq)]
    v0 = f_at(f0)
    k = int(np.argmax(v0))
    best_v, best_f = float(v0[k]), float(f0[k])
    def zoom(centres, half, rounds=6, n=65):
        """Largest f near each centre: ``rounds`` rounds of ``n`` points, each round
        ``(n - 1)/2`` times narrower (one evaluation call per round for all centres)."""
        c = np.asarray(centres, dtype=float)
        h = np.full(c.shape, float(half))
        u = np.linspace(-1.0, 1.0, n)
        bv, bf = np.full(c.shape, -np.inf), c.copy()
        for _ in range(rounds):
            x = np.clip(c[:, None] + h[:, None] * u[None, :], 0.0, nyq)
            v = f_at(x.ravel()).reshape(x.shape)
            j = np.argmax(v, axis=1)
            vj, xj = v[np.arange(c.size), j], x[np.arange(c.size), j]
            up = vj > bv
            bv[up], bf[up] = vj[up], xj[up]
            c, h = bf.copy(), h / ((n - 1) / 2)
        return bv, bf

    # the largest candidates refined locally (a sharp peak sits next to a pole angle), coarsely
    # for 48 of them, fully for the best 4: a first scaling taken where the peak really is saves
    # whole peak-gain computations
    bv, bf = zoom(f0[np.argsort(v0)[::-1][:48]], nyq / 1023, rounds=3, n=33)
    bv, bf = zoom(bf[np.argsort(bv)[::-1][:4]], nyq / 1023 / 16 ** 2)
    k = int(np.argmax(bv))
    if bv[k] > best_v:
        best_v, best_f = float(bv[k]), float(bf[k])
    d = ratio(best_f)
    best_u, best_d = np.inf, d
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is reported
        s = np.diag([np.sqrt(1.0 + d), np.sqrt(1.0 + 1.0 / d)])
        pk = lti.peak_gain(control.ss(A, B, s @ C, s @ Dm, Ts), tol=min(tol / 3, 1e-3))
        ub = pk.value * (1.0 + 2.0 * pk.tol)
        if ub < best_u:
            best_u, best_d = ub, d
        fp = float(np.clip(pk.freq_hz, 0.0, nyq))
        vp = float(f_at(fp)[0])
        if vp > best_v:
            best_v, best_f = vp, fp
        bv, bf = zoom([fp], 1e-4 * nyq)
        if bv[0] > best_v:
            best_v, best_f = float(bv[0]), float(bf[0])
        if best_u <= best_v * (1.0 + tol):
            break
        d_new = ratio(fp)
        if abs(np.log(d_new / d)) < 1e-12:
            d_new = ratio(best_f)
            if abs(np.log(d_new / d)) < 1e-12:
                break
        d = d_new
    certified = bool(best_u <= best_v * (1.0 + tol))
    robust = True if best_u < 1.0 else (False if best_v >= 1.0 else None)
    method = (f"peak of |a|+|b| bracketed: lower bound evaluated (lti.freqresp, local zoom), "
              f"upper bound lti.peak_gain of [sqrt(1+d) a; sqrt(1+1/d) b], d = {best_d:.6g}, "
              f"{it} peak gain(s)")
    return Theorem3Index(best_v, float(best_u), best_f, robust, certified, nominal, float(best_d), tol, T,
                         method)
