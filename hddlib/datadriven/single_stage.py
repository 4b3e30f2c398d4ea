"""A single-stage fixed-order data-driven design from the FRFs of any number of plants.

The method is the one of Bagherieh & Horowitz (Sec. IV, Fig. 2) applied to one actuator, exactly
as step 1 of their sequential strategy (Eq. 57) designs the VCM compensator:

* plant factors ``N = G/(1 + G K0)``, ``M = 1/(1 + G K0)`` (Eqs. 7-8) from an initial stabilising
  controller ``K0`` (:func:`initial_controller`);
* the controller ``K = X/Y`` with the integrator structure of Eqs. 21-22 (``m = 1``):
  ``K(z) = q_x(z^-1) / ((1 - z^-1) q_y(z^-1))``, both ``q`` of degree ``order - 1`` in ``z^-1``, so
  ``K`` has order ``order`` and an integrator;
* H-infinity bounds on ``S`` (r -> e), ``T`` (n -> e), ``KS`` (r -> u) and ``GS`` (input
  disturbance -> e) as condition I (Theorem IV.1, Eq. 31) or II on every line and plant; the
  averaged error variance ``(1/l) sum_i ||S_i sqrt(R)||^2 + ||T_i sqrt(N)||^2`` (Eq. 51) as the H2
  objective through Theorem IV.2, and optionally the control-input variance (Eq. 54) as an H2
  constraint; the three stages of Fig. 2 (:func:`hddlib.datadriven.run_mixed`);
* the controller-only conditions of the dual-stage designs: the poles of ``K`` other than the
  integrator inside ``KV_POLE_RADIUS`` (Theorem IV.3, Eq. 39 form, on the whole circle) and a floor
  on the integral gain.

Before designing, :func:`hddlib.datadriven.grids.check_data_support` judges whether the lines can
support a stability claim (close enough to Nyquist, every sharp resonance resolved); the design
refuses when they cannot (``require_data_support=False`` designs anyway, with a warning and the
failed check in the report's summary), names an unbounded or infeasible objective before any
solve, and keeps only iterates certified by the Nyquist criterion on the lines.
:func:`verify_single_stage` checks a controller with true models (closed-loop poles from
eigenvalues, exact margins and peaks over the whole circle, :mod:`hddlib.lti`) or, with data
only, margins, peaks and the Nyquist test on every line, with a warning where the data cannot
show stability; it returns a :class:`SingleStageVerification` that says, per verdict, whether
it is exact or holds on the lines only.

Units: frequencies in Hz, ``Ts`` in s, the plant in the user's units (e.g. nm/V); spectra are
one-sided PSDs in output units^2/Hz (nm^2/Hz). Polynomials are in ``z^-1``, lowest power first.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import control
import numpy as np

from ..frequency import (
    FRFData,
    _frf_args,
    _is_frf_input,
    _refuse_complex_grid,
    as_frf_data,
    check_Ts,
    db,
    log_grid,
)
from ..io import _check_frf
from ..validation import check_int, check_positive, check_real, describe
from ._blas import one_blas_thread
from .conditions import Loop
from .factorizations import factorize_with_controller
from .grids import (
    DataSupport,
    DataSupportError,
    DataSupportWarning,
    NyquistWarning,
    append_stability_lines,
    check_data_support,
    nyquist_on_lines,
)
from .iterations import DESIGN_TOL, H2Term, HinfSpec, MixedProblem, MixedResult
from .parameterizations import ControllerParam
from .strategies import (
    ON_THE_LINES,
    FRFMargins,
    WorstMargins,
    _closed_loop_poles,
    _integral_gain,
    _lti_poles,
    _run,
    _set_controller_conditions,
    _worst_margins,
    den_poles,
    initial_vcm_controller,
    margins_from_frf,
    stopping_rule,
)

if TYPE_CHECKING:
    from ..frequency import FRFObject

__all__ = ["SINGLE_LOOPS", "DEFAULT_BOUNDS_DB", "SingleStageReport", "SingleStageDesign", "initial_controller",
           "single_stage_problem", "design_single_stage", "verify_single_stage", "SingleStageVerification",
           "controller_tf",
           "closed_loops", "ClosedLoops"]

#: Names accepted in ``bounds_db`` -> closed loop of :mod:`hddlib.datadriven.conditions`.
SINGLE_LOOPS = {"S": "S", "T": "T", "KS": "U_r_u0", "GS": "E_w0_e"}
#: Default H-infinity bounds (dB): ``|S| <= 6 dB`` (gain margin >= 6 dB, phase margin >= 29 deg on the
#: lines) and ``|T| <= 6 dB``.
DEFAULT_BOUNDS_DB = {"S": 6.0, "T": 6.0}


def _frf_lines(frf: FRFObject, name: str) -> FRFData:
    """``frf`` checked as design or verification lines: a ``control.FrequencyResponseData`` (or a
    list of them, one per plant) made :class:`~hddlib.frequency.FRFData` by
    :func:`~hddlib.frequency.as_frf_data`; then ``hddlib.io._check_frf`` (an FRFData with a
    stated ``Ts``), then its response, which may have been changed in place since
    :class:`~hddlib.frequency.FRFData` checked it: one SISO response per plant on every line,
    finite, no plant zero on every line."""
    if not _is_frf_input(frf):
        raise TypeError(f"{name} must be hddlib.frequency.FRFData or control.FrequencyResponseData (a list of them, "
                        f"one per plant), got {describe(frf)}; build one with FRFData(freq_hz, response, Ts)")
    if not isinstance(frf, FRFData):
        frf = as_frf_data(frf, name=name, require_Ts=True)
    frf = _check_frf(frf, name)
    r, f = np.asarray(frf.response), np.asarray(frf.freq_hz, float)
    if r.ndim not in (1, 2) or r.shape[-1] != f.size:
        raise ValueError(f"{name}.response must have shape (n_freq,) or (n_plants, n_freq) with n_freq={f.size} "
                         f"(one SISO response per plant), got {r.shape}")
    r2 = np.atleast_2d(r)
    bad = ~np.isfinite(r2)
    if np.any(bad):
        i, j = np.argwhere(bad)[0]
        raise ValueError(f"{name}.response has a non-finite value (NaN/inf) at plant {i}, line {j} ({f[j]:.6g} Hz)"
                         f"{'' if bad.sum() == 1 else f' and {int(bad.sum()) - 1} more'}: drop or re-measure "
                         "those lines")
    zero = np.flatnonzero(np.all(r2 == 0, axis=1))
    if zero.size:
        raise ValueError(f"{name}.response: plant {zero[0]} is zero on every line"
                         f"{'' if zero.size == 1 else f' (plants {zero.tolist()})'}: no controller acts on it; "
                         "check the measurement (input connected, units) or drop that plant")
    return frf


#: The most iterations a design runs (Fig. 2 converges in tens; a larger ``n_iter`` is a typo that
#: would run for hours, each iteration a cone program).
MAX_N_ITER = 1000
#: The most lines :func:`verify_single_stage` evaluates each plant on.
MAX_N_DENSE = 1_000_000


def _check_design_args(n_iter, alpha, tol, u_var_max, callback=None, stop_rtol=None) -> None:
    """The scalar arguments of :func:`design_single_stage`, checked before anything else (before
    the data-support verdict, which would otherwise hide a typo)."""
    check_int(n_iter, "n_iter", min_value=1, max_value=MAX_N_ITER)
    check_real(alpha, "alpha (the factor pole of Eqs. 21-22)", lo=-1.0, hi=1.0, lo_open=True, hi_open=True)
    check_real(tol, "tol (the solver tolerance)", lo=0.0, hi=1.0, lo_open=True, hi_open=True)
    check_positive(u_var_max, "u_var_max", none_ok=True)
    check_positive(stop_rtol, "stop_rtol", none_ok=True)
    if callback is not None and not callable(callback):
        raise TypeError(f"callback must be callable (it is called with each IterationRecord) or None, got "
                        f"{describe(callback)}")


def _check_stab_frf(frf: FRFData, stab_frf: FRFData) -> None:
    """``stab_frf``: the sampling time of ``frf`` and lines of its own (none of ``frf``'s)."""
    if not np.isclose(stab_frf.Ts, frf.Ts, rtol=1e-9, atol=0):
        raise ValueError(f"stab_frf.Ts = {stab_frf.Ts!r} differs from frf.Ts = {frf.Ts!r}: measure the stability "
                         "lines at the sampling time of the design lines")
    common = np.intersect1d(frf.freq_hz, stab_frf.freq_hz)
    if common.size:
        raise ValueError(f"stab_frf repeats {common.size} line(s) of frf (the first at {common[0]:.6g} Hz): give the "
                         "stability lines only once, in one of the two")


def _check_order(order, n_lines: int, n_plants: int) -> int:
    """``order`` an integer >= 2 whose ``2 order`` coefficients the ``2 n_lines n_plants`` real
    equations of the lines can determine (the largest admissible order is ``n_lines n_plants``)."""
    if isinstance(order, bool) or not isinstance(order, int | np.integer | float) or int(order) != order or order < 2:
        raise ValueError(f"order must be an integer >= 2 (K has an integrator and order-1 more poles), got {order!r}")
    order = int(order)
    top = int(n_lines) * int(n_plants)
    if order > top:
        raise ValueError(f"order={order} has {2 * order} controller coefficients but the {n_lines} lines of "
                         f"{n_plants} plant(s) give only {2 * top} real equations: the largest admissible order is "
                         f"{top}; lower order or measure more lines")
    return order


def _check_K0_poles(K0) -> None:
    """``K0`` stable: every pole inside the unit circle, poles at ``z = 1`` (integrators, as in
    :func:`initial_controller`) allowed."""
    p = np.asarray(control.ss(K0).poles(), complex)
    p = p[np.abs(p - 1) > 1e-6]  # integrators (a repeated root at z = 1 splits by ~sqrt(eps))
    if p.size and np.max(np.abs(p)) >= 1 - 1e-9:
        r = float(np.max(np.abs(p)))
        raise ValueError(f"K0 has a pole of radius {r:.6g} (at z = {p[np.argmax(np.abs(p))]:.6g}) on or outside the "
                         "unit circle: the factorisation (Eqs. 7-8) needs a stable initial controller (poles "
                         "|p| < 1; integrators at z = 1 are allowed); pass a stable K0 or K0=None")


def _nyquist_winding(f, G, K0, Ts) -> int:
    """Winding number about the origin of ``1 + G K0`` over the unit circle, from the lines ``f``.

    The loop ``u = -K0 y`` is closed-loop stable iff this is 0, under the assumption the data
    cannot check: no open-loop pole outside the unit circle (``K0`` is checked for that, the plant
    is assumed to have none; poles at ``z = 1`` of both are integrators). The contour goes round
    ``z = 1`` outside the circle, which adds ``-k pi`` for ``k`` poles at ``z = 1`` (``k`` from
    ``K0`` and from the slope of ``|G|`` on the two lowest lines); below the lowest line the phase
    of ``1 + G K0`` is assumed to start at that of ``c / (z - 1)^k`` (``c`` real, the sign nearest
    the data) and above the highest line to end at the nearest multiple of pi (real at Nyquist).
    """
    f = np.asarray(f, float)
    G = np.asarray(G, complex).ravel()
    o = np.argsort(f)
    f, G = f[o], G[o]
    pk = np.asarray(control.ss(K0).poles(), complex)
    k = int(np.sum(np.abs(pk - 1) <= 1e-6))
    if f.size >= 2 and f[1] > f[0] and abs(G[0]) > 0 and abs(G[1]) > 0:
        slope = np.log(abs(G[1]) / abs(G[0])) / np.log(f[1] / f[0])
        k += int(np.clip(np.round(-slope), 0, 2))
    ph = np.unwrap(np.angle(1 + G * _k_values(K0, f, Ts)))
    cands = np.array([-k * np.pi / 2, np.pi - k * np.pi / 2])
    d = np.angle(np.exp(1j * (ph[0] - cands)))  # phase change below the lowest line, each sign of c
    phi0 = ph[0] - d[np.argmin(np.abs(d))]
    phi_end = np.pi * np.round(ph[-1] / np.pi)
    return int(np.round((2 * (phi_end - phi0) - k * np.pi) / (2 * np.pi)))


def _check_objective(W: list, N_d: np.ndarray, u_var_max, n_iter: int, f: np.ndarray, mask: np.ndarray) -> None:
    """Name an objective that is unbounded, or bounds that no stable loop meets, before solving.

    * **Unbounded**: with no measurement noise (``noise_psd`` zero on every design line), no
      ``"KS"`` bound, no ``u_var_max`` and no ``"T"`` bound below 0 dB, the objective of Eq. 51
      (run-out through ``S`` only) falls without bound as the controller gain grows (``S -> 0``,
      ``T -> 1`` on every line): the iteration heads for infinite gain (``Y`` vanishing), where the
      lines cannot show stability. Raised for ``n_iter >= 3`` (the iterations of stage 3 chase
      it; stages 1-2 take one bounded step, Theorem IV.2).
    * **Infeasible**: an ``"S"`` bound at or below 0 dB on every line. For a stable loop with a
      strictly proper ``L`` Bode's sensitivity integral gives ``int_0^pi log|S| dw >= 0``: the
      area below 0 dB must be paid back above it, so no stable loop meets the bound everywhere; a
      design could meet it only on the lines, with ``|S| > 1`` between or beyond them, where the
      data cannot show stability.
    """
    by = {spec.label: spec for spec in W}
    if "S" in by:
        ws = np.broadcast_to(np.asarray(by["S"].weight(f), float), f.shape)
        if np.all(ws >= 1.0):
            raise ValueError(f"bounds_db['S'] is at or below 0 dB on every line (at most {-20 * np.log10(ws.min()):.3g} "
                             "dB): infeasible for a stable loop by Bode's sensitivity integral (int log|S| dw >= 0 "
                             "for a stable, strictly proper loop: |S| < 1 everywhere is impossible); allow |S| above "
                             "0 dB somewhere, e.g. the 6 dB of DEFAULT_BOUNDS_DB")
    t_below_0db = "T" in by and np.any(np.asarray(by["T"].weight(f), float) > 1.0)
    if (n_iter >= 3 and not np.any(N_d[mask] > 0) and "KS" not in by and u_var_max is None
            and not t_below_0db):
        raise ValueError("the H2 objective is unbounded: with no noise_psd (measurement noise through T), no "
                         "bounds_db['KS'] and no u_var_max, the run-out variance through S falls without bound as "
                         "the controller gain grows (S -> 0 on every line), and the iteration heads for infinite "
                         "gain where the lines cannot show stability; give noise_psd, a 'KS' bound or u_var_max "
                         "(or a 'T' bound below 0 dB somewhere)")


def _weight_fn(name: str, b) -> Callable:
    """``|W(f)|`` (so that ``|W H| < 1`` is the bound) from a dB number, a callable of f -> bound in
    dB, or an LTI weight ``W`` (its magnitude is used)."""
    if isinstance(b, control.LTI):
        if not isinstance(b, (control.StateSpace, control.TransferFunction)) or b.dt is True \
                or (b.dt is None and b.nstates > 0):
            raise TypeError(f"bounds_db[{name!r}] as an LTI weight must be a StateSpace or TransferFunction with a "
                            f"numeric dt (0 for continuous time), got {type(b).__name__} with dt={b.dt!r}")
        if b.ninputs != 1 or b.noutputs != 1:
            raise ValueError(f"bounds_db[{name!r}] must be a SISO weight, got {b.noutputs}x{b.ninputs}")

        def fn(f, W=b):
            Ts = W.dt if control.isdtime(W, strict=True) else None
            pts = np.exp(2j * np.pi * np.asarray(f, float) * Ts) if Ts else 2j * np.pi * np.asarray(f, float)
            return np.abs(np.asarray(W(pts), complex).ravel())
        return fn
    if callable(b):
        return lambda f, b=b: 10 ** (-np.asarray(b(np.asarray(f, float)), float) / 20)
    if isinstance(b, (bool, np.bool_, str, bytes)):
        raise TypeError(f"bounds_db[{name!r}] must be a number (dB), a callable f_hz -> dB, or an LTI weight; "
                        f"got {describe(b)}")
    try:
        v = float(b)
    except (TypeError, ValueError):
        raise TypeError(f"bounds_db[{name!r}] must be a number (dB), a callable f_hz -> dB, or an LTI weight; "
                        f"got {type(b).__name__}") from None
    if not np.isfinite(v):
        raise ValueError(f"bounds_db[{name!r}] must be finite, got {b!r}")
    return lambda f, v=v: np.full(np.shape(f), 10 ** (-v / 20))


def _psd(name: str, p, f) -> np.ndarray:
    if p is None:
        return np.zeros(f.size)
    v = np.asarray(p(f) if callable(p) else p)
    if v.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be a real PSD (units^2/Hz): a number, an array on the {f.size} lines or a "
                        f"callable f_hz -> PSD; got {describe(p if not callable(p) else v)}")
    if v.shape not in ((), (1,), f.shape):
        raise ValueError(f"{name} must be a number or hold one value per line ({f.size}), got shape {v.shape}")
    v = np.broadcast_to(v.astype(float), f.shape).astype(float)
    if not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ValueError(f"{name} must be a finite, non-negative PSD (units^2/Hz) on the lines")
    return v


def _k_values(K, f, Ts) -> np.ndarray:
    zz = np.exp(2j * np.pi * np.asarray(f, float) * Ts)
    return np.asarray(K(zz), complex).ravel()


def _check_controller(K, Ts, name="controller"):
    if not isinstance(K, control.LTI) or not control.isdtime(K, strict=True):
        raise TypeError(f"{name} must be a discrete python-control system with dt = Ts; got {type(K).__name__}"
                        + ("" if not isinstance(K, control.LTI) else f" with dt={K.dt!r}"))
    if not np.isclose(float(K.dt), Ts, rtol=1e-9, atol=0):
        raise ValueError(f"{name}.dt = {K.dt!r} s but the data have Ts = {Ts!r} s")
    if K.ninputs != 1 or K.noutputs != 1:
        raise ValueError(f"{name} must be SISO, got {K.noutputs}x{K.ninputs}")
    from .. import lti as _lti

    try:  # non-finite or improper coefficients (slycot hangs realising a NaN transfer function)
        _lti._parse(K, None, name)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} is not a usable controller: {exc}") from None


def initial_controller(frf: FRFData, fc_hz=None, min_pm_deg: float = 15.0, min_gm_db: float = 3.0):
    """An initial stabilising controller for the factorisation of Eqs. 7-8, chosen from the data.

    A lead + integrator + low-pass controller (:func:`hddlib.datadriven.strategies.initial_vcm_controller`)
    whose gain sets ``|G K| = 1`` at ``fc_hz`` for the median plant magnitude. ``fc_hz`` is a
    crossover in Hz or a sequence of candidates; default ``(800, 600, 400, 300, 200, 150, 100)``.
    The first candidate whose worst margins on every line of every plant are at least
    ``min_pm_deg`` and ``min_gm_db`` (:func:`margins_from_frf`) is returned as a discrete
    ``TransferFunction`` (``dt = Ts``). The data cannot prove stability (see
    :func:`verify_single_stage`); the margins are the check a user has. ``frf`` is an
    :class:`~hddlib.frequency.FRFData` with its ``Ts``, or a SISO
    ``control.FrequencyResponseData`` (a list of them, one per plant) with a stated sampling time
    (:func:`hddlib.frequency.as_frf_data`).

    Raises ``ValueError`` when no candidate meets the margins (name a lower ``fc_hz`` or pass your
    own stabilising ``K0`` to :func:`design_single_stage`).
    """
    frf = _frf_lines(frf, "frf")
    Ts = frf.Ts
    G = np.atleast_2d(frf.response)
    f = frf.freq_hz
    cands = (800.0, 600.0, 400.0, 300.0, 200.0, 150.0, 100.0) if fc_hz is None else np.atleast_1d(fc_hz)
    tried = []
    for fc in cands:
        fc = float(fc)
        if not f[0] < fc < f[-1]:
            raise ValueError(f"fc_hz={fc!r} must lie inside the measured band {f[0]:.4g}-{f[-1]:.4g} Hz")
        K0 = initial_vcm_controller(f, G, Ts, fc_hz=fc)
        m = margins_from_frf(f, G * _k_values(K0, f, Ts)[None]).worst
        tried.append(f"{fc:g} Hz: PM {m.pm_deg:.3g} deg, GM {m.gm_db:.3g} dB")
        if m.pm_deg >= min_pm_deg and m.gm_db >= min_gm_db:
            return K0
    raise ValueError("no initial controller met the margins on the data (" + "; ".join(tried)
                     + "); pass a lower fc_hz or your own stabilising K0")


def controller_tf(par: ControllerParam, rho, Ts: float) -> control.TransferFunction:
    """``K = q_x / ((1 - z^-1) q_y)`` (Eqs. 21-22, ``m = 1``) as a discrete ``TransferFunction``."""
    qx, qy = par.split(rho)
    num = np.asarray(qx[0], float)
    den = np.convolve([1.0, -1.0], qy)
    L = max(num.size, den.size)
    num = np.concatenate([num, np.zeros(L - num.size)])
    den = np.concatenate([den, np.zeros(L - den.size)])
    # sum_j c_j z^-j = z^-(L-1) sum_j c_j z^(L-1-j): the same coefficient lists in descending powers of z
    s = den[0]
    return control.tf(num / s, den / s, Ts)


@dataclass
class SingleStageReport:
    """What :func:`design_single_stage` did and what its controller achieves on the lines.

    :meth:`summary` says when the data-support check failed (a design made with
    ``require_data_support=False``) and when the design stopped early. Every margin and peak is
    on the measured lines: the design lines and any ``stab_frf`` lines.

    Attributes
    ----------
    iterations : list
        One dict per certified iteration: ``k``, ``stage``, ``status`` (solver status),
        ``seconds`` (its solves, s), ``h2`` (true averaged variances, name -> output units^2),
        ``hinf_worst`` (worst ``|W H|`` per bound on the lines), ``margin`` (stage 1's condition
        margin, else ``None``) and ``note`` (the solver's note).
    status : str
        The solver status of the last iteration.
    margins : WorstMargins
        The :class:`~hddlib.datadriven.strategies.WorstMargins` of :func:`margins_from_frf`:
        worst ``gm_db``, ``pm_deg``, ``peak_db`` of ``|S|`` and their frequencies over every plant
        and line.
    peaks_db : dict
        ``"S"``, ``"T"``, ``"KS"``, ``"GS"`` -> the largest ``|H|`` over the plants and lines, dB
        (``KS`` and ``GS`` in the controller's and the plant's units).
    hinf_worst : dict
        Bound name (a key of ``bounds_db``) -> the largest ``|W H|`` over the plants and lines
        (dimensionless; below 1 is met).
    controller_pole_radius : float
        The largest modulus of the poles of ``K`` other than its integrator (the roots of
        ``q_y``); 0 when ``K`` has none.
    support : DataSupport
        The data-support check (:func:`check_data_support`) on every line of the design.
    seconds : float
        Wall time of :func:`design_single_stage`, s (checks, iterations and the evaluation on the
        lines).
    n_plants : int
        Plants ``l`` of the data.
    n_lines : int
        Lines of the design: the design lines plus any ``stab_frf`` lines.
    order : int
        The controller order ``n``.
    converged : bool
        With ``stop_rtol``: the stopping rule ended the design (no failure); ``False`` without
        ``stop_rtol`` or when it ran ``n_iter`` iterations without the rule holding.
    stopped : str or None
        The same text as ``stop_reason``, kept for the stopping rule's callers.
    stop_reason : str or None
        Why the design ended before ``n_iter`` iterations (the failed iteration and its check);
        ``None`` when it ran to the end or converged.
    """

    iterations: list
    status: str
    margins: WorstMargins
    peaks_db: dict
    hinf_worst: dict
    controller_pole_radius: float
    support: DataSupport
    seconds: float
    n_plants: int
    n_lines: int
    order: int
    converged: bool = False
    stopped: str | None = None
    stop_reason: str | None = None

    def summary(self) -> str:
        """One line: order, plants and lines, iterations, the worst margins and ``|S|`` peak on the
        lines, the controller's pole radius, and whether the data-support check failed or the
        design stopped early."""
        m = self.margins
        out = (f"order {self.order}, {self.n_plants} plants x {self.n_lines} lines, "
               f"{len(self.iterations)} iterations ({self.status}), {self.seconds:.3g} s wall; "
               f"worst on the lines: GM {m.gm_db:.3g} dB, PM {m.pm_deg:.3g} deg, "
               f"|S| peak {m.peak_db:.3g} dB; K pole radius {self.controller_pole_radius:.3g}")
        if self.support is not None and not self.support.ok:
            out += ("; DATA SUPPORT CHECK FAILED (designed with require_data_support=False): "
                    + self.support.message())
        if self.stop_reason:
            out += f"; stopped early, last certified iterate kept: {self.stop_reason}"
        return out


@dataclass
class SingleStageDesign:
    """A single-stage design (:func:`design_single_stage`); unpacks as ``K, report = design``.

    Attributes
    ----------
    controller : TransferFunction
        ``K = q_x / ((1 - z^-1) q_y)``, a discrete ``control.TransferFunction`` with ``dt = Ts``
        (``u = -K y``).
    report : SingleStageReport
        What the design did and what ``K`` achieves on the lines.
    result : MixedResult
        The raw iteration (:func:`~hddlib.datadriven.iterations.run_mixed`): every certified
        iterate; its ``rho`` is ``K``'s coefficients.
    param : ControllerParam
        The parameterisation (``m = 1``, integrator kind, order ``n``) that maps ``rho`` to ``K``.
    problem : MixedProblem or None
        The convex iteration that was run (:func:`single_stage_problem`); ``None`` only for a
        design built by hand.
    """

    controller: control.TransferFunction
    report: SingleStageReport
    result: MixedResult
    param: ControllerParam
    problem: MixedProblem = field(repr=False, default=None)

    def __iter__(self):
        yield self.controller
        yield self.report


@dataclass(frozen=True)
class ClosedLoops:
    """The four closed loops of ``u = -K y`` on the lines (:func:`closed_loops`), **on the given
    lines** only: complex arrays of shape ``(l, F)``, one row per plant.

    Attributes
    ----------
    S : ndarray
        The sensitivity ``1/(1 + G K)`` (dimensionless).
    T : ndarray
        The complementary sensitivity ``G K/(1 + G K)`` (dimensionless).
    KS : ndarray
        ``K/(1 + G K)``, from the reference (or noise) to the plant input, in the controller's
        units (plant input per plant output).
    GS : ndarray
        ``G/(1 + G K)``, from an input disturbance to the output, in the plant's units.
    """

    S: np.ndarray = field(repr=False)
    T: np.ndarray = field(repr=False)
    KS: np.ndarray = field(repr=False)
    GS: np.ndarray = field(repr=False)


def closed_loops(K, freq_hz, G=None, Ts=None) -> ClosedLoops:
    """``S, T, KS, GS`` of the loop ``u = -K y`` on the lines ``freq_hz`` (Hz) for plant FRFs
    ``G`` ``(l, F)`` or ``(F,)`` sampled at ``Ts`` (s); each ``(l, F)``.

    ``freq_hz`` may instead be the plants' FRF data, with ``G`` and ``Ts`` left out: an
    :class:`~hddlib.frequency.FRFData` with its ``Ts``, a SISO ``control.FrequencyResponseData``
    or a list of them (:func:`hddlib.frequency.as_frf_data`). A complex ``freq_hz`` (values in
    the grid's place) raises ``TypeError``.

    Returns
    -------
    ClosedLoops
        ``S``, ``T``, ``KS`` and ``GS`` on the lines, each ``(l, F)``.
    """
    f, G, Ts = _frf_args(freq_hz, G, Ts, name="freq_hz", response_name="G", require_Ts=True)
    _refuse_complex_grid(f, "closed_loops(K, freq_hz, G, Ts)")
    k = _k_values(K, f, Ts)[None]
    G = np.atleast_2d(G)
    S = 1 / (1 + G * k)
    return ClosedLoops(S=S, T=G * k * S, KS=k * S, GS=G * S)


def single_stage_problem(frf: FRFData, order: int, bounds_db=None, runout_psd=None, noise_psd=None,
                         u_var_max: float | None = None, K0=None, stab_frf: FRFData | None = None,
                         n_iter: int = 8, alpha: float = 0.5, condition: str = "I",
                         tol: float = DESIGN_TOL, solver: str = "auto") -> tuple[MixedProblem, ControllerParam, control.LTI]:
    """The convex iteration of :func:`design_single_stage`, not yet run: ``(problem, param, K0)``.

    Exposed so that the problem can be inspected or run with :func:`run_mixed` directly; see
    :func:`design_single_stage` for the arguments (``frf`` and ``stab_frf`` an
    :class:`~hddlib.frequency.FRFData` or a ``control.FrequencyResponseData``, as there).
    """
    frf = _frf_lines(frf, "frf")
    Ts = check_Ts(frf.Ts)
    _check_design_args(n_iter, alpha, tol, u_var_max)
    if bounds_db is not None and not isinstance(bounds_db, dict):
        raise TypeError(f"bounds_db must be a dict such as {{'S': 6.0, 'T': 6.0}} (dB), got {describe(bounds_db)}")
    f_d = frf.freq_hz
    G_d = np.atleast_2d(frf.response)
    if stab_frf is not None:
        stab_frf = _frf_lines(stab_frf, "stab_frf")
        if not np.isclose(stab_frf.Ts, Ts, rtol=1e-9, atol=0):
            raise ValueError(f"stab_frf.Ts = {stab_frf.Ts!r} differs from frf.Ts = {Ts!r}")
        Gs = np.atleast_2d(stab_frf.response)
        if Gs.shape[0] != G_d.shape[0]:
            raise ValueError(f"stab_frf has {Gs.shape[0]} units, frf {G_d.shape[0]}: measure the same plants")
    order = _check_order(order, f_d.size + (0 if stab_frf is None else stab_frf.freq_hz.size), G_d.shape[0])
    R_d, N_d = _psd("runout_psd", 1.0 if runout_psd is None else runout_psd, f_d), _psd("noise_psd", noise_psd, f_d)
    f, (G, R, N), mask = append_stability_lines(
        f_d, [G_d, R_d, N_d], None if stab_frf is None else stab_frf.freq_hz,
        None if stab_frf is None else [Gs, None, None])
    bounds = dict(DEFAULT_BOUNDS_DB if bounds_db is None else bounds_db)
    for key in bounds:
        if key not in SINGLE_LOOPS:
            raise ValueError(f"unknown bound {key!r} in bounds_db; use {sorted(SINGLE_LOOPS)}")
    if not bounds:
        raise ValueError("bounds_db is empty: give at least one H-infinity bound, e.g. {'S': 6.0}")
    user_K0 = K0 is not None
    if K0 is None:
        K0 = initial_controller(frf)
    _check_controller(K0, Ts, "K0")
    if user_K0:
        _check_K0_poles(K0)
    k0 = _k_values(K0, f, Ts)
    if not np.all(np.isfinite(k0)):
        raise ValueError("K0 has a pole on a measured line (non-finite response)")
    if user_K0:
        for i in range(G.shape[0]):
            w = _nyquist_winding(f, G[i], K0, Ts)
            if w != 0:
                raise ValueError(f"K0 does not stabilise plant {i} on the measured lines (Nyquist: winding number "
                                 f"{w}, needed 0): 1 + G K0 must not encircle the origin (u = -K0 y, a plant "
                                 "without poles outside the unit circle assumed); lower the gain of K0, check its "
                                 "sign, or pass K0=None for the initial controller of the data")
    fac = factorize_with_controller(f, G, Ts, k0[None], check_grid=False)
    par = ControllerParam(n=order, m=1, kind="integrator", alpha=alpha)
    BX, BY = par.basis(f, Ts)
    F = f.size
    one, zero = np.ones(F), np.zeros(F)
    loop = Loop("single", fac, np.array([[one, zero]]), np.array([zero, one]))
    W = [HinfSpec("single", SINGLE_LOOPS[k], _weight_fn(k, b), k) for k, b in bounds.items()]
    for spec in W:  # a NaN, infinite or non-positive weight would surface only as a solver failure
        wv = np.asarray(spec.weight(f), float)
        if wv.shape not in ((F,), ()) or not np.all(np.isfinite(wv)) or np.any(wv <= 0):
            raise ValueError(f"bounds_db[{spec.label!r}] gives a weight that is not finite and positive on every "
                             "line (a callable must return finite dB values of the frequency array)")
    obj = H2Term("e", "single", [("S", R), ("T", N)])
    cons = [] if u_var_max is None else [H2Term("u", "single", [("U_r_u0", R + N)], eta=float(u_var_max))]
    # Active set from stage 3 on: cones below 0.6 of their bound at the previous iterate are left out
    # (violated ones come back, see run_mixed). Most cost here is in the H2 cones of every plant and
    # line, not the H-infinity ones, but 30 plants x 600 lines kept 21,000 of 36,000 H-infinity
    # cones at the dual-stage designs' 0.3 and 5,000 at 0.6, still one solve per iteration:
    # benchmarks/bench_single_stage.py 45.8 s -> 32.6 s, the same controller to the printed digits.
    prob = MixedProblem(f, Ts, np.stack([BX[0], BY]), np.repeat(np.arange(2), par.n_num), {"single": loop},
                        W, obj, cons, init={}, condition=condition, n_iter=n_iter, design_mask=mask, tol=tol,
                        prune_below=0.6, solver=solver)
    try:
        ki0 = _integral_gain(K0) if abs(np.polyval(np.asarray(K0.den[0][0], float), 1.0)) < 1e-9 * np.max(
            np.abs(K0.den[0][0])) else None
    except AttributeError:  # a StateSpace K0
        ki0 = None
    _set_controller_conditions(prob, par, Ts, {1: 1.0}, ki0=ki0)
    prob.Z0 = np.stack([k0, one.astype(complex)])
    # Nyquist certificate of K0 and of every iterate: K = q_x/((1 - z^-1) q_y), poles from q_y
    prob.ctrl_poles = lambda rho: {"single": den_poles(np.convolve([1.0, -1.0], par.split(rho)[1]))}
    prob.init_poles = {"single": _lti_poles(K0)}
    prob.init_response = {"single": lambda f_, K0=K0: _k_values(K0, f_, Ts)}
    return prob, par, K0


@one_blas_thread
def design_single_stage(frf: FRFData, order: int, bounds_db=None, runout_psd=None, noise_psd=None,
                        u_var_max: float | None = None, K0=None, stab_frf: FRFData | None = None,
                        n_iter: int = 8, alpha: float = 0.5, condition: str = "I", tol: float = DESIGN_TOL,
                        support: str = "warn", callback=None, stop_rtol: float | None = None,
                        solver: str = "auto", require_data_support: bool = True) -> SingleStageDesign:
    """Fixed-order discrete controller for every plant of ``frf`` (Bagherieh & Horowitz, Eq. 57 form).

    Parameters
    ----------
    frf : FRFData or control.FrequencyResponseData
        FRFs of ``l >= 1`` plants on one grid (``response (l, F)``, output per input unit, e.g.
        nm/V), with ``Ts``. Every line carries the H-infinity bounds and the H2 quadrature. A
        SISO ``control.FrequencyResponseData`` (or a list of them, one per plant) with a stated
        sampling time is accepted too (:func:`hddlib.frequency.as_frf_data`).
    order : int
        Controller order ``n`` (>= 2): ``K = q_x/((1 - z^-1) q_y)`` with ``deg q = n - 1`` (Eqs. 21-22).
        Its ``2 n`` coefficients must not exceed the ``2 F l`` real equations of ``F`` lines
        (including ``stab_frf``) and ``l`` plants: ``n <= F l``, else ``ValueError`` up front.
    bounds_db : dict
        H-infinity bounds ``|H| <= bound`` on every plant and line, keys ``"S"`` (r -> e), ``"T"``
        (n -> e), ``"KS"`` (r -> u), ``"GS"`` (input disturbance -> e); values a number (dB), a
        callable ``f_hz -> dB``, or an LTI weight ``W`` meaning ``|W H| < 1`` (e.g. an uncertainty
        weight from :mod:`hddlib.overbound` on ``T``). Default :data:`DEFAULT_BOUNDS_DB`.
    runout_psd, noise_psd : array on the lines, callable ``f_hz -> PSD`` or number
        One-sided PSDs (output units^2/Hz) of the output disturbance (through ``S``) and the
        measurement noise (through ``T``); the H2 objective is the averaged error variance
        (Eq. 51). Defaults: a flat 1 and none.
    u_var_max : float, optional
        Bound on the averaged control-input variance ``(1/l) sum ||KS sqrt(R+N)||^2`` (Eq. 54 form),
        input units^2.
    K0 : discrete LTI, optional
        Stabilising initial controller for the factorisation (Eqs. 7-8); default
        :func:`initial_controller` of the data. Must stabilise every plant. A given ``K0`` is
        checked before any solve: its poles inside the unit circle (integrators at ``z = 1``
        allowed), and on the lines the Nyquist winding number of ``1 + G_i K0`` about the origin
        must be 0 for every plant (``_nyquist_winding``; it assumes the plant has no pole
        outside the unit circle, which FRF data cannot show, and counts poles at ``z = 1`` as
        integrators).
    stab_frf : FRFData or control.FrequencyResponseData, optional
        Extra lines of the same plants that carry only the H-infinity and stability conditions
        (e.g. lines close to Nyquist), :func:`hddlib.datadriven.grids.append_stability_lines`.
    n_iter, alpha, condition, tol
        Iterations of Fig. 2 (stage 1, 2, then 3), the factor pole of Eqs. 21-22, ``"I"``
        (Theorem IV.1) or ``"II"`` (Karimi & Kammer), the solver's tolerance.
    support : ``"warn"`` or ``"raise"``
        What :func:`check_data_support` does when the lines cannot support a stability claim and
        ``require_data_support=False`` (``"raise"`` refuses as the default does).
    require_data_support : bool, default True
        Refuse (:class:`~hddlib.datadriven.grids.DataSupportError`, naming the failed check and
        this keyword) when :func:`check_data_support` fails on the lines. ``False``: design anyway
        with a :class:`DataSupportWarning`; ``report.summary()`` then says the check failed.
    callback : called with each :class:`hddlib.datadriven.iterations.IterationRecord`.
    stop_rtol : float, optional
        The stopping rule of the dual-stage designs (:func:`hddlib.datadriven.strategies.stopping_rule`):
        stop once the H2 objective changes by less than ``stop_rtol`` over two iterations with every
        H2 constraint met (at most ``n_iter`` iterations; ``report.converged``), or keep the
        certified iterates when the next one would put a pole of ``K`` outside its circle
        (``report.stopped`` gives the reason). ``None``: at most ``n_iter`` iterations.
    solver : ``"auto"``, ``"clarabel"`` or ``"lifted"``
        ``"auto"``: the lifted interior-point method (:mod:`hddlib.datadriven.lifted_ipm`), Clarabel
        for a program it hands back; ``"clarabel"``: Clarabel only (to cross-check a design);
        ``"lifted"``: the lifted method only, no fallback (a program it hands back is a
        :class:`DesignError`).

    Returns
    -------
    SingleStageDesign
        ``controller`` (``TransferFunction``, ``dt = Ts``) and ``report``
        (:class:`SingleStageReport`); unpack as ``K, report = design_single_stage(...)``.

    Raises
    ------
    TypeError, ValueError
        Bad input, naming the argument.
    DataSupportError
        (a ValueError) With ``support="raise"``, when the lines cannot support a stability claim.
    DesignError
        With the solver status when stage 1 is infeasible or fails (e.g. bounds no controller of
        this order meets on the data), or when no stage-1 solution passes the Nyquist test.
    ValueError
        Also for an objective that is unbounded (no noise PSD, no ``"KS"`` bound, no
        ``u_var_max``: towards infinite gain) or bounds no stable loop meets (``"S"`` at or below
        0 dB on every line: Bode's sensitivity integral), named before any solve.

    Notes
    -----
    Every iterate is certified before it is kept (:func:`hddlib.datadriven.iterations.run_mixed`):
    its own conditions and the Nyquist criterion on the lines, the poles of ``K`` counted from
    ``q_y`` (:func:`hddlib.datadriven.grids.nyquist_on_lines`). An iteration ``k > 1`` that fails
    (solver failure, failed re-check, Nyquist) ends the design: it returns the last certified
    iterate with a :class:`~hddlib.datadriven.iterations.DesignStoppedWarning`, and
    ``report.stop_reason`` says which iteration failed and why.
    """
    if support not in ("warn", "raise"):
        raise ValueError(f"support must be 'warn' or 'raise' (the check is never skipped), got {support!r}")
    t0 = time.perf_counter()
    frf = _frf_lines(frf, "frf")
    Ts = frf.Ts
    _check_design_args(n_iter, alpha, tol, u_var_max, callback, stop_rtol)
    if bounds_db is not None and not isinstance(bounds_db, dict):
        raise TypeError(f"bounds_db must be a dict such as {{'S': 6.0, 'T': 6.0}} (dB), got {describe(bounds_db)}")
    if stab_frf is not None:
        stab_frf = _frf_lines(stab_frf, "stab_frf")
        _check_stab_frf(frf, stab_frf)
    _check_order(order, frf.freq_hz.size + (0 if stab_frf is None else stab_frf.freq_hz.size),
                 np.atleast_2d(frf.response).shape[0])
    # the check sees every line the design sees
    f_all, G_all = frf.freq_hz, np.atleast_2d(frf.response)
    if stab_frf is not None:
        _frf_lines(stab_frf, "stab_frf")
        if np.atleast_2d(stab_frf.response).shape[0] != G_all.shape[0]:
            raise ValueError(f"stab_frf has {np.atleast_2d(stab_frf.response).shape[0]} units, frf "
                             f"{G_all.shape[0]}: measure the same plants on both sets of lines")
        f_all = np.concatenate([f_all, stab_frf.freq_hz])
        G_all = np.concatenate([G_all, np.atleast_2d(stab_frf.response)], axis=1)
        o = np.argsort(f_all)
        f_all, G_all = f_all[o], G_all[:, o]
    if not isinstance(require_data_support, bool | np.bool_):
        raise TypeError(f"require_data_support must be True or False, got {require_data_support!r}")
    sup = check_data_support(f_all, G_all, Ts, action="report")
    # every argument is checked (and K0 by its poles and Nyquist) before the data-support verdict
    prob, par, K0 = single_stage_problem(frf, order, bounds_db, runout_psd, noise_psd, u_var_max, K0, stab_frf,
                                         n_iter, alpha, condition, tol, solver)
    if not sup.ok:
        if require_data_support or support == "raise":
            raise DataSupportError("design_single_stage refuses: check_data_support failed on the lines: "
                                   f"{sup.message()}. Measure the suggested lines (DataSupport.suggested_freq_hz) "
                                   "and design again, or pass require_data_support=False to design anyway (the "
                                   "report's summary then says the check failed)", sup)
        warnings.warn(sup.message(), DataSupportWarning, stacklevel=2)
    N_all = prob.objective.components[1][1]  # ("T", noise PSD on every line)
    _check_objective(prob.hinf, N_all, u_var_max, int(n_iter), prob.freq_hz,
                     np.ones(prob.freq_hz.size, bool) if prob.design_mask is None else prob.design_mask)
    res, why = _run(prob, stop_rtol, callback)
    if stop_rtol is None:
        conv = False
    else:
        J = [r.h2[prob.objective.name] for r in res.records]
        conv = why is None and (len(res.records) < n_iter or stopping_rule(J, [dict(r.slacks) for r in res.records],
                                                                            stop_rtol))
    K = controller_tf(par, res.rho, Ts)
    its = [{"k": r.k, "stage": r.stage, "status": r.info.status, "seconds": float(r.info.seconds),
            "h2": dict(r.h2), "hinf_worst": dict(r.hinf_worst), "margin": r.margin, "note": r.info.note}
           for r in res.records]
    cl = closed_loops(K, f_all, G_all, Ts)
    marg = margins_from_frf(f_all, G_all * _k_values(K, f_all, Ts)[None]).worst
    peaks = {k: float(np.max(db(getattr(cl, k)))) for k in SINGLE_LOOPS}
    hw = {}
    for spec in prob.hinf:
        key = next(k for k, v in SINGLE_LOOPS.items() if v == spec.tf)
        hw[spec.label] = float(np.max(np.abs(getattr(cl, key)) * spec.weight_on(f_all)[None]))
    qx, qy = par.split(res.rho)
    # poles of K besides z = 1: q_y(z^-1) = 0, i.e. the roots of sum_j qy_j z^(n-1-j)
    rq = np.roots(qy)
    prad = float(np.max(np.abs(rq))) if rq.size else 0.0
    rep = SingleStageReport(its, res.records[-1].info.status, marg, peaks, hw, prad, sup,
                            time.perf_counter() - t0, G_all.shape[0], f_all.size, int(order), conv, why, why)
    return SingleStageDesign(K, rep, res, par, prob)


def _fast_response(sys: control.StateSpace, f: np.ndarray) -> np.ndarray:
    """``C (zI - A)^-1 B + D`` on the unit circle at ``f`` (Hz) for a SISO discrete system: the
    package's one state-space evaluator (:func:`hddlib.frequency.evaluate`: balanced complex Schur
    form, exact for a defective ``A`` such as a rigid-body double pole at ``z = 1``, triangular
    solves vectorised over all lines)."""
    from ..frequency import _ss_response

    A, B, C, D = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
    z = np.exp(2j * np.pi * np.asarray(f, float) * float(sys.dt))
    if A.shape[0] == 0:
        return np.full(z.size, D[0, 0], complex)
    return _ss_response(A, B, C, D, z)[0, 0]


def _ctrl_den_poles(K, f, Ts):
    """``(poles, Y)``: the controller's poles (eigenvalues of its state-space ``A``) and its
    denominator ``Y = det(zI - A) / z^n`` on the lines (a polynomial in ``z^-1`` whose zeros are
    those poles, ``Y(inf) = 1``), for :func:`~hddlib.datadriven.grids.nyquist_on_lines`."""
    A = np.asarray(control.ss(K).A, float)
    poles = np.linalg.eigvals(A) if A.size else np.zeros(0, complex)
    den = np.real(np.poly(A)) if A.size else np.ones(1)
    zinv = np.exp(-2j * np.pi * np.asarray(f, float) * Ts)
    return poles, np.polynomial.polynomial.polyval(zinv, den)


def _margins_record(ms: list, peaks_db: list, label: str) -> FRFMargins:
    """The :class:`~hddlib.datadriven.strategies.FRFMargins` of
    :func:`~hddlib.datadriven.strategies.margins_from_frf` from exact :class:`hddlib.lti.Margins`
    per plant (``pm_deg`` ``nan`` without a gain crossover)."""
    out = {"peak_db": np.array(peaks_db, float), "gm_db": np.array([m.gm_db for m in ms], float),
           "pm_deg": np.array([m.pm_deg if np.isfinite(m.pm_deg) else np.nan for m in ms], float),
           "f_gm": np.array([m.gm_freq_hz for m in ms], float),
           "f_pm": np.array([m.pm_freq_hz if np.isfinite(m.pm_deg) else np.nan for m in ms], float),
           "gain_crossovers_hz": [tuple(m.gain_crossovers_hz) for m in ms],
           "gain_crossovers_pm_deg": [tuple(m.gain_crossovers_pm_deg) for m in ms],
           "phase_crossovers_hz": [tuple(m.phase_crossovers_hz) for m in ms],
           "phase_crossovers_gm_db": [tuple(float(20 * np.log10(g)) if g > 0 else np.inf for g in m.phase_crossovers_gm)
                                      for m in ms]}
    return FRFMargins(**out, label=label,
                      worst=_worst_margins(out["peak_db"], out["gm_db"], out["pm_deg"], out["f_gm"], out["f_pm"],
                                           label))


@dataclass(frozen=True)
class SingleStageVerification:
    """What :func:`verify_single_stage` found for one controller on true models or on data.

    Two kinds of verdict appear below. **Exact** (certified): computed from the state-space
    models without a frequency grid — closed-loop poles from eigenvalues, margins from every
    crossover found by root finding, peaks over the whole unit circle by
    :func:`hddlib.lti.peak_gain` (to its stated relative tolerance). **On the measured lines**:
    computed from the frequency responses at the lines only (the measured lines of an
    :class:`~hddlib.frequency.FRFData`, or ``n_dense`` log-spaced lines of the models); what
    happens between and beyond the lines is not seen, so a verdict on the lines is not a proof.
    Which kind each field is depends on :attr:`source`.

    Attributes
    ----------
    source : str
        ``"models"`` (true plant models were given: the checks are exact where stated) or
        ``"data"`` (measured lines only: every verdict holds on the measured lines).
    stable : bool or None
        Models: every closed loop ``u = -K y`` has all its poles inside the unit circle
        (eigenvalues of the closed-loop realisation; exact). Data: ``None``, because lines
        cannot show stability; read :attr:`nyquist_ok` and :attr:`support` instead.
    max_pole_radius : ndarray or None
        Models: the largest closed-loop pole modulus per plant, shape ``(n_plants,)``
        (dimensionless; ``< 1`` is stable; exact). Data: ``None``.
    margins : FRFMargins
        The :class:`~hddlib.datadriven.strategies.FRFMargins` of
        :func:`~hddlib.datadriven.strategies.margins_from_frf`: per plant ``peak_db`` (of
        ``|S|``, dB), ``gm_db`` (dB), ``pm_deg`` (degrees), ``f_gm``, ``f_pm`` (Hz), every
        crossover, and ``worst`` over the plants, with python-control's signs; its ``label``
        says how they were found. Models: from :func:`hddlib.lti.margins`, every crossover up
        to Nyquist (exact); data: on the measured lines.
    peaks_db : dict
        The worst ``|S|``, ``|T|``, ``|KS|``, ``|GS|`` over the plants (keys ``"S"``, ``"T"``,
        ``"KS"``, ``"GS"``), dB. Models: exact peaks over the whole unit circle; data: the
        largest value on the measured lines.
    hinf_worst : dict
        Per key of ``bounds_db``, the worst ``|W H|`` over the plants (dimensionless; 1 is the
        bound met with equality, below 1 met): exact for a dB number or a discrete LTI weight
        on models, on the lines otherwise (:attr:`hinf_method`). Empty without ``bounds_db``.
    hinf_method : dict
        Per key of ``bounds_db``, how :attr:`hinf_worst` was computed: ``"exact"`` (whole
        circle, models), ``"dense lines"`` (models, a weight given as a callable of frequency
        or a continuous LTI weight) or ``"on the measured lines"`` (data).
    nyquist : tuple of NyquistOnLines
        Per plant, the :class:`~hddlib.datadriven.grids.NyquistOnLines` of the Nyquist
        criterion evaluated on the lines (the measured lines, or the ``n_dense`` model lines),
        the controller's poles counted from its eigenvalues: a test on the lines, not a
        certificate.
    nyquist_ok : bool
        Every plant passes that test on the lines.
    freq_hz : ndarray
        The lines, Hz, shape ``(F,)``: the measured lines (data) or ``n_dense`` log-spaced
        lines from ``f_min_hz`` to 0.99999 Nyquist (models).
    plant_response : ndarray
        The plant responses on :attr:`freq_hz`, shape ``(n_plants, F)``, complex, in the
        plant's units (e.g. nm/A).
    support : DataSupport or None
        Data only: the :class:`~hddlib.datadriven.grids.DataSupport` verdict of the lines (can
        they support a stability claim); models: ``None``.
    """

    source: str
    stable: bool | None
    max_pole_radius: np.ndarray | None
    margins: FRFMargins
    peaks_db: dict
    hinf_worst: dict
    hinf_method: dict
    nyquist: tuple
    nyquist_ok: bool
    freq_hz: np.ndarray = field(repr=False)
    plant_response: np.ndarray = field(repr=False)
    support: DataSupport | None = None

    @property
    def on_measured_lines(self) -> bool:
        """``True`` when every verdict holds on the measured lines only (``source == "data"``)."""
        return self.source == "data"


def verify_single_stage(controller, plants_or_frf, bounds_db=None, n_dense: int = 20000,
                        f_min_hz: float | None = None) -> SingleStageVerification:
    """Check a single-stage controller on true models or on FRF data.

    Parameters
    ----------
    controller : discrete python-control SISO system
        The controller ``K`` (``dt = Ts``), in the loop ``u = -K y``.
    plants_or_frf : sequence of discrete SISO models, FRFData, or control.FrequencyResponseData
        True plant models (``dt = Ts``): the checks are exact; or measured lines
        (:class:`~hddlib.frequency.FRFData`, or a SISO ``control.FrequencyResponseData`` or a
        list of them, one per plant, with a stated sampling time,
        :func:`hddlib.frequency.as_frf_data`): the checks hold on the lines only.
    bounds_db : dict, optional
        The bounds of :func:`design_single_stage` to re-check (keys ``"S"``, ``"T"``, ``"KS"``,
        ``"GS"``); default none.
    n_dense : int
        Models only: the number of log-spaced lines from ``f_min_hz`` to 0.99999 Nyquist used for
        ``plant_response``, for a bound given as a callable of frequency, and for the Nyquist test.
    f_min_hz : float, optional
        Models only: the first of those lines, Hz (default 1 Hz).

    Returns
    -------
    SingleStageVerification
        The verdicts, each exact (models: eigenvalues, exact margins, whole-circle peaks) or on
        the lines, as its attributes say.

    Warns
    -----
    DataSupportWarning
        With data only: the frequency ranges where the lines cannot show stability, and a plant
        without a gain crossover on the lines (its phase margin is not measured).
    NyquistWarning
        The loop looks fine by its margins (positive GM and PM with python-control's signs) but
        fails the Nyquist test on the lines (data), or is unstable by its eigenvalues (models).

    Raises
    ------
    TypeError, ValueError
        A controller or models that are not discrete at one ``Ts``, a non-SISO plant, an
        unknown key of ``bounds_db`` (or a ``bounds_db`` that is not a dict), an ``n_dense`` that is
        not an integer in ``[2, MAX_N_DENSE]``.
    """
    from .. import lti

    n_dense = check_int(n_dense, "n_dense", min_value=2, max_value=MAX_N_DENSE)
    if bounds_db is not None and not isinstance(bounds_db, dict):
        raise TypeError(f"bounds_db must be a dict such as {{'S': 6.0}} (dB), got {describe(bounds_db)}")
    out: dict = {}
    if _is_frf_input(plants_or_frf):
        frf = _frf_lines(plants_or_frf, "plants_or_frf")
        Ts = frf.Ts
        _check_controller(controller, Ts)
        f, G = frf.freq_hz, np.atleast_2d(frf.response)
        sup = check_data_support(f, G, Ts, action="report")
        out.update(source="data", stable=None, support=sup, max_pole_radius=None)
        if not sup.ok:
            warnings.warn("stability cannot be shown from these lines: " + sup.message(), DataSupportWarning,
                          stacklevel=2)
        plants = None
    else:
        plants = list(plants_or_frf) if not isinstance(plants_or_frf, control.LTI) else [plants_or_frf]
        if not plants:
            raise ValueError("plants_or_frf is empty")
        Ts = None
        for j, p in enumerate(plants):
            if (not isinstance(p, control.LTI) or isinstance(p, control.FrequencyResponseData)
                    or not control.isdtime(p, strict=True)):
                raise TypeError(f"plants_or_frf[{j}] must be a discrete python-control model (discretise it, "
                                "e.g. hddlib.hardware.models.c2d_zoh) or pass FRFData (or FRDs only)")
            Ts = float(p.dt) if Ts is None else Ts
            if not np.isclose(float(p.dt), Ts, rtol=1e-9, atol=0):
                raise ValueError(f"plants_or_frf[{j}].dt = {p.dt!r} differs from the first plant's {Ts!r}")
            if p.ninputs != 1 or p.noutputs != 1:
                raise ValueError(f"plants_or_frf[{j}] must be SISO (one input, one output), got "
                                 f"{p.noutputs}x{p.ninputs}: pass each input-output pair as its own plant")
        _check_controller(controller, Ts)
        Kss = control.ss(controller)
        f = log_grid(1.0 if f_min_hz is None else f_min_hz, 0.99999 * 0.5 / Ts, int(n_dense))
        radii, G = [], []
        for p in plants:
            pss = control.ss(p)
            radii.append(float(np.max(np.abs(_closed_loop_poles(pss, Kss)))) if pss.nstates + Kss.nstates else 0.0)
            G.append(_fast_response(pss, f))
        G = np.array(G)
        radii = np.array(radii)
        out.update(source="models", stable=bool(np.all(radii < 1)), max_pole_radius=radii)
    kf = _k_values(controller, f, Ts)
    L = G * kf[None]
    cl = closed_loops(controller, f, G, Ts)
    if plants is None:
        m = margins_from_frf(f, L)
        out["peaks_db"] = {k: float(np.max(db(getattr(cl, k)))) for k in SINGLE_LOOPS}
    else:  # exact, from the models: crossovers by root finding, peaks over the whole circle
        ms, peaks, maps = [], {k: [] for k in ("S", "T", "KS", "GS")}, []
        for p in plants:
            pss = control.ss(p)
            ms.append(lti.margins(pss * Kss))
            mp = {"S": control.feedback(_unit(Ts), pss * Kss), "T": control.feedback(pss * Kss, _unit(Ts)),
                  "KS": control.feedback(Kss, pss), "GS": control.feedback(pss, Kss)}
            maps.append(mp)
            for k, H in mp.items():
                peaks[k].append(lti.peak_gain(H, stable_only=False).value)
        m = _margins_record(ms, [float(db(np.array(v))) for v in peaks["S"]], "exact (models)")
        out["peaks_db"] = {k: float(db(np.array(max(v)))) for k, v in peaks.items()}
    if out["source"] == "data" and np.any(~np.isfinite(m.pm_deg)):
        warnings.warn(f"{int(np.sum(~np.isfinite(m.pm_deg)))} plant(s) have no gain crossover on the lines: "
                      "their phase margin is not measured", DataSupportWarning, stacklevel=2)
    out["margins"] = m
    # the Nyquist criterion on the lines (measured, or the dense model lines), K's poles exact
    kp, kden = _ctrl_den_poles(controller, f, Ts)
    nyq = [nyquist_on_lines(f, L[i], kp, den=kden) for i in range(L.shape[0])]
    out["nyquist"] = tuple(nyq)
    out["nyquist_ok"] = bool(all(r.ok for r in nyq))
    looks_fine = bool(np.all(m.gm_db > 0) and np.all(np.nan_to_num(m.pm_deg, nan=-1.0) > 0))
    if looks_fine:
        if out["source"] == "data" and not out["nyquist_ok"]:
            i = next(j for j, r in enumerate(nyq) if not r.ok)
            warnings.warn(f"the loop looks fine {ON_THE_LINES} (worst GM {m.worst.gm_db:.3g} dB, PM "
                          f"{m.worst.pm_deg:.3g} deg) but fails the Nyquist criterion on them for "
                          f"{sum(not r.ok for r in nyq)} plant(s) (plant {i}: {nyq[i].describe()})",
                          NyquistWarning, stacklevel=2)
        elif out["source"] == "models" and not out["stable"]:
            i = int(np.argmax(out["max_pole_radius"]))
            warnings.warn(f"the margins look fine (worst GM {m.worst.gm_db:.3g} dB, PM "
                          f"{m.worst.pm_deg:.3g} deg) but the closed loop is unstable: plant {i} has a "
                          f"closed-loop pole of radius {out['max_pole_radius'][i]:.6g} (eigenvalues)",
                          NyquistWarning, stacklevel=2)
    hw, how = {}, {}
    for k, b in (bounds_db or {}).items():
        if k not in SINGLE_LOOPS:
            raise ValueError(f"unknown bound {k!r}; use {sorted(SINGLE_LOOPS)}")
        lti_w = isinstance(b, control.LTI) and control.isdtime(b, strict=True) and np.isclose(float(b.dt), Ts)
        if plants is not None and (lti_w or not (callable(b) or isinstance(b, control.LTI))):
            vals = []
            for mp in maps:  # exact peaks of W H over the whole circle
                if lti_w:
                    vals.append(lti.peak_gain(control.ss(b) * mp[k], stable_only=False).value)
                else:
                    vals.append(peaks[k][len(vals)] * float(_weight_fn(k, b)(np.ones(1))[0]))
            hw[k], how[k] = float(max(vals)), "exact"
        else:
            hw[k] = float(np.max(np.abs(getattr(cl, k)) * _weight_fn(k, b)(f)[None]))
            how[k] = ON_THE_LINES if plants is None else "dense lines"
    out["hinf_worst"] = hw
    out["hinf_method"] = how
    out["freq_hz"] = f
    out["plant_response"] = G
    return SingleStageVerification(**out)


def _unit(Ts: float) -> control.StateSpace:
    """The static gain 1 as a discrete state space (``dt = Ts``)."""
    return control.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1)), Ts)
