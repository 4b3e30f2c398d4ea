"""A simple robustly stabilising controller designed from an uncertainty weight (Fig. 4).

Kinney et al. (Section VI-D) need a complementary sensitivity ``T`` for the control-relevant bound
and generate it from "a robustly stabilizing controller for the uncertainty weighting filter" of
the relative-error bound; they do not say which. Here: a gain and a few real low-pass poles,

    K(z) = k prod_i (1 - rho_i) z / (z - rho_i),   rho_i = exp(-2 pi f_i Ts)      (in z)

(DC gain ``k``; :func:`lowpass_controller`), on the nominal model ``P_o``, with the **largest**
gain ``k`` such that

1. the nominal closed loop ``T = P_o K / (1 + P_o K)`` is stable (closed-loop poles inside the
   unit circle),
2. ``|W(e^{jw}) T(e^{jw})| <= target`` (default 0.8) on the grid where ``W`` is backed by data —
   the small-gain robust-stability test for the multiplicative set ``(1 + W Delta) P_o``,
   ``||Delta|| < 1`` (Eq. 3, condition (1) with ``W_2 = 0``), and optionally
3. ``max |S| <= s_max_db`` and ``max |T| <= t_max_db`` on a performance grid (typically 1 Hz to
   Nyquist): the peaks a servo engineer accepts (6 dB and 3 dB are usual).

A first pole at a few Hz makes ``K`` act as an integrator across the band, which suits a plant
with no DC gain (``P ~ s^2`` below the PD loop of the Kinney rig): the loop phase is then near
+90 deg where the loop gain rises through 1 at low frequency, instead of near 180 deg. A second
pole near the crossover adds roll-off at the resonances. Among the candidate pole sets the design
with the widest band where ``|T| >= 1/sqrt(2)`` is kept; ``k`` is found by a logarithmic scan
followed by bisection between the last admissible and the first inadmissible gain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..frequency import _is_frf_input, as_frf_data, check_grid, evaluate

__all__ = ["RobustDesign", "lag_controller", "lowpass_controller", "complementary_sensitivity",
           "closed_loop_stable", "design_robust_lag"]


def _check_corners(corners_hz, Ts):
    c = np.atleast_1d(np.asarray(corners_hz, dtype=float))
    if c.ndim != 1 or c.size < 1:
        raise ValueError(f"corners_hz must be one or more frequencies in Hz, got {corners_hz!r}")
    if not np.all(np.isfinite(c) & (c > 0) & (c < 0.5 / Ts)):
        raise ValueError(f"corner_hz must be in (0, Nyquist = {0.5 / Ts:g} Hz), got {corners_hz!r}")
    return c


def lowpass_controller(k: float, corners_hz, Ts: float):
    """``K(z) = k prod_i (1 - rho_i) z/(z - rho_i)``, ``rho_i = exp(-2 pi f_i Ts)``: DC gain ``k``
    and one real pole per corner ``f_i`` in ``corners_hz`` (Hz). ``control.TransferFunction``,
    ``dt = Ts``, polynomials in z. Raises ``ValueError`` for ``k <= 0`` or a corner outside
    ``(0, Nyquist)``."""
    import control

    if not (np.isfinite(k) and k > 0):
        raise ValueError(f"k must be a positive gain, got {k!r}")
    c = _check_corners(corners_hz, Ts)
    K = control.TransferFunction([k], [1.0], Ts)
    for fc in c:
        rho = float(np.exp(-2 * np.pi * fc * Ts))
        K = K * control.TransferFunction([1 - rho, 0.0], [1.0, -rho], Ts)
    return K


def lag_controller(k: float, corner_hz: float, Ts: float, n_poles: int = 2):
    """``K(z) = k [(1 - rho) z/(z - rho)]^m``, ``rho = exp(-2 pi corner_hz Ts)``, ``m = n_poles``:
    :func:`lowpass_controller` with ``m`` poles at the same corner."""
    if int(n_poles) != n_poles or n_poles < 1:
        raise ValueError(f"n_poles must be an integer >= 1, got {n_poles!r}")
    if not (np.isfinite(corner_hz) and 0 < corner_hz < 0.5 / Ts):
        raise ValueError(f"corner_hz must be in (0, Nyquist), got {corner_hz!r}")
    return lowpass_controller(k, [corner_hz] * int(n_poles), Ts)


def _lowpass_response(corners, freq_hz, Ts):
    z = np.exp(2j * np.pi * np.asarray(freq_hz) * Ts)
    out = np.ones(z.shape, dtype=complex)
    for fc in corners:
        rho = np.exp(-2 * np.pi * fc * Ts)
        out *= (1 - rho) * z / (z - rho)
    return out


def _same_dt(P, K) -> None:
    """``P`` and ``K`` python-control systems with one sampling time."""
    import control

    for nm, X in (("P", P), ("K", K)):
        if not isinstance(X, (control.StateSpace, control.TransferFunction)):
            raise TypeError(f"{nm} must be a python-control StateSpace or TransferFunction, got {type(X).__name__}")
    if P.dt != K.dt:
        raise ValueError(f"P has dt={P.dt!r} but K dt={K.dt!r}: plant and controller must share one sampling time "
                         "(resample one of them)")


def complementary_sensitivity(P, K, freq_hz) -> np.ndarray:
    """``T = PK/(1+PK)`` on ``freq_hz`` (Hz) from python-control systems ``P`` and ``K``.

    ``P`` and ``K`` must share one sampling time (``ValueError`` naming both otherwise)."""
    _same_dt(P, K)
    L = evaluate(P, freq_hz) * evaluate(K, freq_hz)
    return L / (1.0 + L)


def closed_loop_stable(P, K) -> tuple[bool, float]:
    """Nominal stability of the unity feedback loop of ``P`` and ``K`` (discrete): returns
    ``(stable, largest closed-loop pole radius)``. ``ValueError`` unless both are discrete
    at one sampling time."""
    import control

    _same_dt(P, K)
    if not (isinstance(P.dt, (int, float)) and not isinstance(P.dt, bool) and P.dt > 0):
        raise ValueError(f"P and K must be discrete (dt > 0) for the pole-radius test, got dt={P.dt!r}")
    cl = control.feedback(control.ss(P) * control.ss(K), 1)
    r = float(np.max(np.abs(np.linalg.eigvals(np.asarray(cl.A))))) if cl.nstates else 0.0
    return r < 1.0, r


@dataclass
class RobustDesign:
    """Result of :func:`design_robust_lag`. ``bandwidth_hz``, ``crossover_hz`` and the peaks are
    verdicts on the grids; ``pole_radius`` is exact.

    Attributes
    ----------
    K : TransferFunction
        The controller ``lowpass_controller(k, corners_hz, Ts)`` (:func:`lowpass_controller`), a
        discrete ``control.TransferFunction`` with the plant's ``dt``.
    k : float
        Its DC gain: the largest admissible gain found in ``[k_min, k_max]`` (logarithmic scan,
        then bisection).
    corner_hz : float
        The first of ``corners_hz``, Hz.
    bandwidth_hz : float
        The highest frequency of the check and performance grids where the nominal ``|T| >=
        1/sqrt(2)``, Hz; 0 if none.
    peak_WT : float
        The largest ``|W T|`` of the nominal loop on the check grid (dimensionless, at most
        ``target``).
    pole_radius : float
        The largest nominal closed-loop pole radius (exact; ``< 1``).
    crossover_hz : float
        The highest frequency of the check and performance grids where the nominal ``|L| >= 1``,
        Hz; ``nan`` if none.
    target : float
        The ``|W T|`` limit.
    corners_hz : tuple
        The controller's pole corners ``f_i``, Hz (poles at ``exp(-2 pi f_i Ts)``).
    peak_S_db, peak_T_db : float
        The largest ``|S|``, ``|T|`` on the performance grid, dB: of the nominal model and, with
        ``frf_perf``, of every measured unit on its lines (the worst of both).
    """

    K: object
    k: float
    corner_hz: float
    bandwidth_hz: float
    peak_WT: float
    pole_radius: float
    crossover_hz: float
    target: float
    corners_hz: tuple = ()
    peak_S_db: float = float("nan")
    peak_T_db: float = float("nan")


class _Loop:
    """Responses of ``P`` and ``W`` cached on the two grids, for fast admissibility tests."""

    def __init__(self, P, W, f_check, f_perf, Ts, target, s_max, t_max, frf_perf=None):
        self.P, self.Ts, self.target = P, Ts, target
        self.fc, self.fp = f_check, f_perf
        self.Pc, self.Wc = evaluate(P, f_check), np.abs(evaluate(W, f_check))
        self.Pp = evaluate(P, f_perf)
        self.s_max, self.t_max = s_max, t_max
        self.frf = frf_perf

    def peaks(self, k, corners):
        Lc = self.Pc * k * _lowpass_response(corners, self.fc, self.Ts)
        Lp = self.Pp * k * _lowpass_response(corners, self.fp, self.Ts)
        if self.frf is not None:  # every measured unit on its lines, beside the nominal model
            fm, Fm = self.frf
            Lm = Fm * (k * _lowpass_response(corners, fm, self.Ts))[None, :]
            Lp = np.concatenate([Lp, Lm.ravel()])
        wt = float(np.max(self.Wc * np.abs(Lc / (1 + Lc))))
        s = float(20 * np.log10(np.max(np.abs(1 / (1 + Lp)))))
        t = float(20 * np.log10(np.max(np.abs(Lp / (1 + Lp)))))
        return wt, s, t

    def admissible(self, k, corners):
        wt, s, t = self.peaks(k, corners)
        ok = wt <= self.target
        if self.s_max is not None:
            ok &= s <= self.s_max
        if self.t_max is not None:
            ok &= t <= self.t_max
        if not ok:
            return False
        return closed_loop_stable(self.P, lowpass_controller(k, corners, self.Ts))[0]


def _design_one(loop, corners, k_min, k_max, n_scan, n_bisect):
    gains = np.geomspace(k_min, k_max, n_scan)
    good = bad = None
    for k in gains:
        if loop.admissible(k, corners):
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
            if loop.admissible(mid, corners):
                lo = mid
            else:
                hi = mid
            if hi / lo < 1 + 1e-3:
                break
        good = lo
    K = lowpass_controller(good, corners, loop.Ts)
    _, rad = closed_loop_stable(loop.P, K)
    wt, s, t = loop.peaks(good, corners)
    f = np.union1d(loop.fc, loop.fp)
    L = evaluate(loop.P, f) * evaluate(K, f)
    T = np.abs(L / (1 + L))
    above = np.flatnonzero(np.abs(L) >= 1.0)
    fx = float(f[above[-1]]) if above.size else float("nan")
    band = np.flatnonzero(T >= 1 / np.sqrt(2))
    bw = float(f[band[-1]]) if band.size else 0.0
    return RobustDesign(K=K, k=float(good), corner_hz=float(corners[0]), bandwidth_hz=bw,
                        peak_WT=wt, pole_radius=rad, crossover_hz=fx, target=loop.target,
                        corners_hz=tuple(float(c) for c in corners), peak_S_db=s, peak_T_db=t)


def design_robust_lag(P_o, W, freq_check, corners_hz=(100.0, 300.0, 1000.0, 3000.0),
                      target: float = 0.8, k_min: float = 1e-4, k_max: float = 1e4,
                      n_scan: int = 41, n_bisect: int = 30, freq_perf=None,
                      s_max_db: float | None = None,
                      t_max_db: float | None = None, frf_perf=None) -> RobustDesign:
    """Largest gain ``k`` of :func:`lowpass_controller` with a stable nominal loop,
    ``max |W T| <= target`` on ``freq_check`` and, if given, ``max |S| <= s_max_db`` and
    ``max |T| <= t_max_db`` on ``freq_perf``; one design per entry of ``corners_hz``, the one with
    the widest ``|T| >= 1/sqrt(2)`` band returned (``bandwidth_hz``; ties: larger ``k``).

    Parameters
    ----------
    P_o, W : discrete python-control systems
        The nominal model and the uncertainty weight, with the same ``dt``.
    freq_check : array_like
        Grid (Hz) where ``W`` is backed by data; the robust-stability test ``|W T| <= target``.
    corners_hz : sequence
        Candidate pole sets: a number ``c`` means two poles at ``c`` (the lag of
        :func:`lag_controller`), a tuple the poles of :func:`lowpass_controller`.
    target : float
        Limit on ``|W T|``, in (0, 1].
    freq_perf : array_like, optional
        Grid (Hz) for the ``|S|``, ``|T|`` peaks, e.g. 1 Hz to Nyquist (default ``freq_check``).
    s_max_db, t_max_db : float, optional
        Limits on the peaks (dB).
    frf_perf : tuple, FRFData or control.FrequencyResponseData, optional
        ``(freq_hz, frf)`` of measured units, ``frf`` ``(p, M)``: the ``|S|``, ``|T|`` limits then
        hold for every measured unit on its lines as well as for ``P_o`` (``peak_S_db`` and
        ``peak_T_db`` report the worst of both). An :class:`~hddlib.frequency.FRFData`, a SISO
        ``control.FrequencyResponseData`` or a list of them (one per unit,
        :func:`hddlib.frequency.as_frf_data`) is accepted too; a sampling time it states must be
        ``P_o``'s.

    Raises
    ------
    ValueError
        Bad arguments, or no gain in ``[k_min, k_max]`` admissible for any candidate.
    """
    if not (0 < target <= 1):
        raise ValueError(f"target must be in (0, 1], got {target!r}")
    Ts = float(P_o.dt)
    fc = check_grid(freq_check, Ts=Ts, name="freq_check")
    fp = fc if freq_perf is None else check_grid(freq_perf, Ts=Ts, name="freq_perf")
    for name, v in (("s_max_db", s_max_db), ("t_max_db", t_max_db)):
        if v is not None and not np.isfinite(v):
            raise ValueError(f"{name} must be a finite number of dB or None, got {v!r}")
    cands = [tuple(_check_corners(c if np.ndim(c) else [c, c], Ts)) for c in corners_hz]
    if not cands:
        raise ValueError("corners_hz must hold at least one candidate")
    if _is_frf_input(frf_perf):
        d = as_frf_data(frf_perf, name="frf_perf")
        if d.Ts is not None and not np.isclose(d.Ts, Ts, rtol=1e-9, atol=0):
            raise ValueError(f"frf_perf has Ts={d.Ts!r} s but P_o dt={Ts!r} s: measure the units at the sampling "
                             "time of the nominal model")
        frf_perf = (d.freq_hz, d.response)
    if frf_perf is not None:
        if not (isinstance(frf_perf, tuple) and len(frf_perf) == 2):
            raise TypeError("frf_perf must be a tuple (freq_hz, frf), an FRFData, a control.FrequencyResponseData "
                            "(or a list of them, one per unit) or None")
        fm = check_grid(frf_perf[0], Ts=Ts, name="frf_perf[0]")
        Fm = np.atleast_2d(np.asarray(frf_perf[1], dtype=complex))
        if Fm.ndim != 2 or Fm.shape[1] != fm.size or not np.all(np.isfinite(Fm)):
            raise ValueError(f"frf_perf[1] must be finite with shape (n_units, {fm.size}), "
                             f"got {Fm.shape}")
        frf_perf = (fm, Fm)
    loop = _Loop(P_o, W, fc, fp, Ts, target, s_max_db, t_max_db, frf_perf)
    designs = [d for c in cands
               if (d := _design_one(loop, c, k_min, k_max, n_scan, n_bisect)) is not None]
    if not designs:
        raise ValueError(f"no gain in [{k_min:g}, {k_max:g}] satisfies |W T| <= {target} "
                         f"(and the |S|, |T| limits) with a stable loop")
    return max(designs, key=lambda d: (d.bandwidth_hz, d.k))
