"""Frequency lines for a design from FRF data: can the data support a stability claim, and which
lines to add.

A fixed-order controller constrained only on measured lines can be unstable on the very plants it
was designed on (found on a held-out single-stage VCM family): a real closed-loop pole near
``z = -1`` when the last line is well below Nyquist, and a pole pair at a lightly damped mode
(``zeta = 0.001``) that falls between log-spaced lines. Theorem IV.1-IV.3 of Bagherieh & Horowitz
hold on the whole circle only if the conditions hold between the lines too, which the data cannot
show by themselves. This module

* :func:`check_data_support` judges from the data whether the lines reach close to Nyquist and
  resolve every sharp resonance (phase change between adjacent lines, peak-to-neighbour ratio),
  and warns (:class:`DataSupportWarning`) or raises (:class:`DataSupportError`) with the frequency
  ranges to measure more densely and suggested lines;
* :func:`nyquist_lines` and :func:`dense_lines` propose such lines;
* :func:`append_stability_lines` appends lines used only for the H-infinity and stability
  conditions (zero H2 quadrature weight) after the design lines, the layout every design of
  :mod:`hddlib.datadriven` uses (``MixedProblem.design_mask``).

A mode whose whole resonance falls between two lines and is weak at both cannot be seen by any
check on the data: the check is necessary, not sufficient. Verify with models where you have them.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from ..frequency import _frf_args, _refuse_complex_grid, check_grid, check_Ts
from ..validation import check_complex_array, check_int, check_positive, check_real

__all__ = ["DataSupportWarning", "DataSupportError", "DataSupport", "check_data_support", "nyquist_lines",
           "dense_lines", "append_stability_lines", "NyquistOnLines", "nyquist_on_lines", "controller_poles_outside",
           "NyquistWarning"]

#: Default: the last line must reach this fraction of the Nyquist frequency.
NYQUIST_FRACTION: float = 0.999
#: Default: :func:`nyquist_lines` proposes lines up to this fraction of Nyquist.
NYQUIST_TOP: float = 0.9995
#: Default: largest phase change (deg) of one plant's FRF between adjacent lines.
MAX_PHASE_STEP_DEG: float = 20.0
#: Default: largest ratio (dB) of a local magnitude peak over its larger neighbour.
MAX_PEAK_RATIO_DB: float = 3.0


class DataSupportWarning(UserWarning):
    """The FRF lines cannot support a stability claim between them (see :func:`check_data_support`)."""


class NyquistWarning(UserWarning):
    """A loop fails the Nyquist criterion (or the lines cannot determine it) although its margins
    on the lines look fine (see :func:`nyquist_on_lines`)."""


class DataSupportError(ValueError):
    """Raised by :func:`check_data_support` with ``action="raise"``; ``.support`` holds the report."""

    def __init__(self, message: str, support: DataSupport):
        super().__init__(message)
        self.support = support


@dataclass
class DataSupport:
    """Result of :func:`check_data_support`, a verdict on the measured lines; :attr:`ok`: no range
    and no gap.

    Attributes
    ----------
    freq_hz : ndarray
        The checked lines, Hz, shape ``(F,)``.
    Ts : float
        Sampling time, s.
    ranges : list
        The ranges to measure more densely, as ``(f_lo, f_hi, reason, plants)`` tuples (Hz, Hz,
        text, sorted list of plant indices along the first axis of ``G``), increasing and merged
        where they overlap; ``reason`` is ``"phase step"``, ``"one-line peak"`` or both joined by
        ``", "``. Empty when every resonance is resolved.
    nyquist_gap : tuple or None
        ``(f_last, f_needed)``, Hz: the last line and the ``nyquist_fraction`` of Nyquist it
        should reach; ``None`` when it does.
    suggested_freq_hz : ndarray
        Lines to add, Hz, sorted and none on the grid: dense lines inside each flagged range and
        :func:`nyquist_lines` for a gap (empty when nothing is flagged).
    """

    freq_hz: np.ndarray
    Ts: float
    ranges: list = field(default_factory=list)
    nyquist_gap: tuple | None = None
    suggested_freq_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def ok(self) -> bool:
        """No range without support and no gap below Nyquist: the data support a design."""
        return not self.ranges and self.nyquist_gap is None

    def message(self) -> str:
        if self.ok:
            return "the lines reach Nyquist and resolve every sharp resonance seen in the data"
        parts = []
        if self.nyquist_gap is not None:
            a, b = self.nyquist_gap
            parts.append(f"the last line is {a:.6g} Hz: measure up to at least {b:.6g} Hz "
                         f"({b * 2 * self.Ts:.4g} of Nyquist), where a closed-loop pole near z = -1 can hide")
        if self.ranges:
            txt = "; ".join(f"{lo:.6g}-{hi:.6g} Hz ({why}, {len(pl)} plant(s))" for lo, hi, why, pl in self.ranges[:8])
            more = f" and {len(self.ranges) - 8} more" if len(self.ranges) > 8 else ""
            parts.append(f"measure more densely in {txt}{more}")
        return ("the FRF lines cannot support a stability claim between them: " + "; ".join(parts)
                + f" ({self.suggested_freq_hz.size} lines suggested)")


def nyquist_lines(f_last: float, Ts: float, top: float = NYQUIST_TOP, n: int | None = None) -> np.ndarray:
    """Lines from above ``f_last`` up to ``top`` times the Nyquist frequency (Hz).

    ``n`` lines (default: the gap divided into steps of at most 1 % of Nyquist, at least 3),
    linearly spaced, the last one at ``top / (2 Ts)``. Raises ``ValueError`` for ``top`` outside
    ``(0, 1)``, a non-finite or negative ``f_last`` or one at or above ``top / (2 Ts)``, or an
    ``n`` that is not an integer ``>= 1`` (``TypeError`` for non-numbers).
    """
    Ts = check_Ts(Ts)
    nyq = 0.5 / Ts
    top = check_real(top, "top (a fraction of Nyquist)")
    if not 0 < top < 1:
        raise ValueError(f"top must be a fraction of Nyquist in (0, 1), got {top!r}")
    f_last = check_real(f_last, "f_last", lo=0.0, unit="Hz")
    n = check_int(n, "n", min_value=1, none_ok=True)
    f_top = top * nyq
    if not f_last < f_top:
        raise ValueError(f"f_last={f_last!r} Hz is already at or above {f_top:.6g} Hz")
    if n is None:
        n = max(3, int(np.ceil((f_top - f_last) / (0.01 * nyq))))
    return np.linspace(f_last, f_top, int(n) + 1)[1:]


def dense_lines(ranges, step_hz: float | None = None, n: int = 8) -> np.ndarray:
    """Lines inside each ``(f_lo, f_hi, ...)`` range (endpoints excluded): ``n`` per range, or a
    spacing of ``step_hz``. Returns the sorted union. A range with ``f_hi <= f_lo`` holds no line
    (none is added for it).

    Raises ``ValueError`` for a range whose ends are not finite numbers ``>= 0`` Hz, ``step_hz``
    not positive and finite, ``n`` not an integer ``>= 1``, or more than :data:`MAX_DENSE_LINES`
    lines in all (a step far too small for its range); ``TypeError`` for non-numbers."""
    n = check_int(n, "n", min_value=1)
    step = check_positive(step_hz, "step_hz", "Hz", none_ok=True)
    out, total = [], 0
    for i, r in enumerate(ranges):
        try:
            lo_, hi_ = r[0], r[1]
        except (TypeError, IndexError, KeyError):
            raise TypeError(f"ranges[{i}] must be a (f_lo, f_hi, ...) pair in Hz, got {r!r}") from None
        lo = check_real(lo_, f"ranges[{i}][0] (f_lo)", lo=0.0, unit="Hz")
        hi = check_real(hi_, f"ranges[{i}][1] (f_hi)", lo=0.0, unit="Hz")
        if not hi > lo:
            continue
        k = n if step is None else max(1, int(np.ceil((hi - lo) / step)) - 1)
        total += k
        if total > MAX_DENSE_LINES:
            raise ValueError(f"dense_lines would make more than {MAX_DENSE_LINES} lines (step_hz={step_hz!r} across "
                             f"{hi - lo:.6g} Hz in ranges[{i}]); use a larger step_hz")
        out.append(np.linspace(lo, hi, k + 2)[1:-1])
    return np.unique(np.concatenate(out)) if out else np.zeros(0)


#: The most lines :func:`dense_lines` makes in one call (a measurement of a million lines is no
#: realistic experiment; a tiny ``step_hz`` would otherwise exhaust the memory).
MAX_DENSE_LINES = 1_000_000


def _merge(ranges):
    """Merge overlapping ``(lo, hi, reason, plants)`` ranges."""
    ranges = sorted(ranges, key=lambda r: r[0])
    out = []
    for lo, hi, why, pl in ranges:
        if out and lo <= out[-1][1]:
            plo, phi, pwhy, ppl = out[-1]
            reasons = pwhy if why in pwhy else pwhy + ", " + why
            out[-1] = (plo, max(phi, hi), reasons, sorted(set(ppl) | set(pl)))
        else:
            out.append((lo, hi, why, sorted(set(pl))))
    return out


def check_data_support(freq_hz, G=None, Ts: float | None = None, nyquist_fraction: float = NYQUIST_FRACTION,
                       max_phase_step_deg: float = MAX_PHASE_STEP_DEG,
                       max_peak_ratio_db: float = MAX_PEAK_RATIO_DB, action: str = "warn") -> DataSupport:
    """Can these FRF lines support a claim of closed-loop stability between them?

    Parameters
    ----------
    freq_hz : (F,) increasing lines, Hz, below Nyquist.
        Or the FRF data themselves, with ``G`` and ``Ts`` left out: an
        :class:`~hddlib.frequency.FRFData` with its ``Ts``, a SISO
        ``control.FrequencyResponseData`` or a list of them, one per plant
        (:func:`hddlib.frequency.as_frf_data`).
    G : (F,), (l, F) or (l, n_in, F) complex FRFs of ``l`` plants.
    Ts : sampling time, s.
    nyquist_fraction : the last line must reach this fraction of ``1/(2 Ts)``.
    max_phase_step_deg : largest ``|angle(G[k+1]/G[k])|`` of any plant between adjacent lines; a
        larger step means a resonance (or an anti-resonance) is not resolved by the lines.
    max_peak_ratio_db : largest ratio of a local peak of ``|G|`` over its larger neighbour line; a
        peak carried by one line means its resonance is narrower than the line spacing.
    action : ``"warn"`` (a :class:`DataSupportWarning` when the data fall short), ``"raise"``
        (:class:`DataSupportError`) or ``"report"`` (only return the result; the caller decides
        and must say so).

    Returns
    -------
    DataSupport
        The ranges to measure more densely and suggested lines (per flagged range enough lines to
        bring the phase step below the limit, and :func:`nyquist_lines` for a gap).

    Raises
    ------
    ValueError
        A bad grid, shape (more than 3 axes) or ``action``, non-finite ``G``, a ``nyquist_fraction`` outside
        ``(0, 1)``, a ``max_phase_step_deg`` outside ``(0, 180]`` or a ``max_peak_ratio_db <= 0``
        (NaN and infinities included).
    TypeError
        A tolerance that is not a real number; a real ``G`` (magnitudes: the phase steps the
        check looks at would all read as zero); ``G`` or ``Ts`` given beside FRF data in
        ``freq_hz``.
    """
    if action not in ("warn", "raise", "report"):
        raise ValueError(f"action must be 'warn', 'raise' or 'report', got {action!r}")
    freq_hz, G, Ts = _frf_args(freq_hz, G, Ts, name="freq_hz", response_name="G", require_Ts=True)
    Ts = check_Ts(Ts)
    f = check_grid(freq_hz, Ts=Ts, name="freq_hz")
    nyquist_fraction = check_real(nyquist_fraction, "nyquist_fraction (of the Nyquist frequency)", lo=0.0,
                                  hi=1.0, lo_open=True, hi_open=True)
    max_phase_step_deg = check_real(max_phase_step_deg, "max_phase_step_deg", lo=0.0, lo_open=True, hi=180.0,
                                    unit="deg")
    max_peak_ratio_db = check_real(max_peak_ratio_db, "max_peak_ratio_db", lo=0.0, lo_open=True, unit="dB")
    H = check_complex_array(G, "G", nonempty=False, require_complex=True)
    if H.ndim == 0 or H.ndim > 3 or H.shape[-1] != f.size:
        raise ValueError(f"G must be (F,), (l, F) or (l, n_in, F) with frequency as its last axis of length "
                         f"{f.size}, got shape {H.shape}")
    H = H.reshape(-1, f.size) if H.ndim > 1 else H[None]
    n_plant_axis = np.asarray(G).shape[0] if np.ndim(G) > 1 else 1
    per = H.shape[0] // n_plant_axis
    nyq = 0.5 / Ts
    sup = DataSupport(f, Ts)
    if f[-1] < nyquist_fraction * nyq:
        sup.nyquist_gap = (float(f[-1]), float(nyquist_fraction * nyq))
    ranges = []
    suggested = []
    if f.size >= 2:
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.degrees(np.abs(np.angle(H[:, 1:] / H[:, :-1])))  # (rows, F-1)
        step = np.where(np.isfinite(step), step, 180.0)
        bad = step > max_phase_step_deg
        for k in np.flatnonzero(bad.any(axis=0)):
            plants = sorted({int(r // per) for r in np.flatnonzero(bad[:, k])})
            ranges.append((float(f[k]), float(f[k + 1]), "phase step", plants))
            n_add = int(np.ceil(step[:, k].max() / max_phase_step_deg)) * 2
            suggested.append(np.linspace(f[k], f[k + 1], n_add + 2)[1:-1])
    if f.size >= 3:
        a = np.abs(H)
        mid = a[:, 1:-1]
        nb = np.maximum(a[:, :-2], a[:, 2:])
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = 20 * np.log10(mid / nb)
        peak = (mid > a[:, :-2]) & (mid > a[:, 2:]) & (ratio > max_peak_ratio_db)
        for j in np.flatnonzero(peak.any(axis=0)):
            k = j + 1
            plants = sorted({int(r // per) for r in np.flatnonzero(peak[:, j])})
            ranges.append((float(f[k - 1]), float(f[k + 1]), "one-line peak", plants))
            suggested.append(np.linspace(f[k - 1], f[k + 1], 10)[1:-1])
    sup.ranges = _merge(ranges)
    if sup.nyquist_gap is not None:
        suggested.append(nyquist_lines(f[-1], Ts))
    if suggested:
        s = np.unique(np.concatenate(suggested))
        sup.suggested_freq_hz = s[~np.isin(s, f)]
    if not sup.ok:
        if action == "raise":
            raise DataSupportError(sup.message(), sup)
        if action == "warn":
            warnings.warn(sup.message(), DataSupportWarning, stacklevel=2)
    return sup


def append_stability_lines(freq_hz, arrays, stab_freq_hz=None, stab_arrays=None):
    """Design lines followed by stability-only lines, and the mask of design lines.

    ``arrays``: list of arrays with frequency as last axis on ``freq_hz``; ``stab_arrays``: the
    same quantities on ``stab_freq_hz`` (an entry ``None``, e.g. a noise spectrum that only the H2
    terms use, is filled with zeros). Returns ``(f_all, arrays_all, mask)`` where ``mask`` is
    ``True`` on the design lines; the stability-only lines carry only H-infinity and stability
    conditions (their H2 quadrature weight is zero, see ``MixedProblem.design_mask``). With
    ``stab_freq_hz=None`` the inputs come back unchanged and ``mask`` is all ``True``. Raises
    ``ValueError`` when a stability line repeats a design line or the shapes do not match.
    """
    f = np.asarray(freq_hz, float)
    arrays = [np.asarray(a) for a in arrays]
    if stab_freq_hz is None:
        return f, arrays, np.ones(f.size, bool)
    fs = np.asarray(stab_freq_hz, float)
    if np.any(np.isin(fs, f)):
        raise ValueError("stab_freq_hz repeats design lines; keep each line in one of the two sets")
    stab_arrays = list(stab_arrays) if stab_arrays is not None else [None] * len(arrays)
    if len(stab_arrays) != len(arrays):
        raise ValueError(f"stab_arrays must list {len(arrays)} entries (None for zeros), got {len(stab_arrays)}")
    out = []
    for a, s in zip(arrays, stab_arrays):
        s = np.zeros(a.shape[:-1] + (fs.size,), a.dtype) if s is None else np.asarray(s)
        if s.shape[:-1] != a.shape[:-1] or s.shape[-1] != fs.size:
            raise ValueError(f"a stability-line array has shape {s.shape}, expected {a.shape[:-1] + (fs.size,)}")
        out.append(np.concatenate([a, s], axis=-1))
    return np.concatenate([f, fs]), out, np.concatenate([np.ones(f.size, bool), np.zeros(fs.size, bool)])


#: :func:`nyquist_on_lines`: largest phase change (deg) of ``1 + L`` between adjacent lines for
#: which the winding number is taken as determined. Unwrapping needs less than 180 deg between
#: adjacent lines; 90 deg leaves room for a path that turns further between two lines than the
#: chord between them shows. (On lines where ``|S| <= 6 dB``, ``|1 + L| >= 0.5``: a 90 deg step
#: needs ``L`` to move by at least 0.7 between two lines.)
NYQUIST_MAX_STEP_DEG: float = 90.0
#: :func:`nyquist_on_lines`: the step bound applies where ``|1 + L| < NYQUIST_FAR`` at either end of
#: a step, the region where a turn the lines miss can change the count of encirclements of -1.
#: Where ``|1 + L| >= 3`` at both lines (inside the loop's bandwidth, ``|L| >= 2``) the step is taken
#: as its principal value, as the single-stage K0 check did everywhere: sparse low-frequency lines
#: (the book's data sets have one line between 9.8 and 394 Hz) turn a high-gain ``1 + L`` by more
#: than 90 deg through the controller's own integrator and lead, with the -1 point far away.
NYQUIST_FAR: float = 3.0
#: :func:`nyquist_on_lines`: the two ends of the contour the lines do not see. Below the lowest
#: line the phase is taken to start at the nearer of the two phases of its asymptote
#: ``c / (z - 1)^k`` at ``z -> 1`` (``c`` real, either sign); above the highest line to end at the
#: nearest multiple of 180 deg (the function is real at Nyquist). With the default 90 deg the
#: nearer one is always accepted (the assumption of the single-stage K0 check before it; a
#: tighter bound refused stable designs whose lowest line, 10 Hz, sits near a plant's pivot
#: resonance, 64 deg from the asymptote); a smaller value says "not determined" instead.
NYQUIST_END_DEG: float = 90.0
#: :func:`nyquist_on_lines`: a controller pole within this distance of ``z = 1`` is an integrator
#: (the contour goes round it); one within this distance of the unit circle elsewhere makes the
#: count of open-loop poles outside the circle undetermined.
NYQUIST_POLE_TOL: float = 1e-6


@dataclass
class NyquistOnLines:
    """Result of :func:`nyquist_on_lines` for one loop and plant ("on the measured lines").

    :attr:`ok`: determined and ``winding == required`` (closed loop stable by the Nyquist
    criterion, on the measured lines).

    Attributes
    ----------
    determined : bool
        The lines resolve the phase of ``1 + L`` and its ends (else ``reason`` says why and
        ``winding`` is ``None``).
    winding : int or None
        Net counter-clockwise encirclements of ``-1`` by ``L`` along the unit circle (indented
        outside ``z = 1``), on the measured lines; ``None`` when not determined.
    required : int
        Open-loop poles of the controller strictly outside the unit circle (an integrator within
        :data:`NYQUIST_POLE_TOL` of ``z = 1`` not counted; the plant is assumed to have none).
    k_one : int
        Poles of ``L`` at ``z = 1``, 0 to 4, from the slope of ``|L|`` over the two lowest lines
        (of ``|(1 + L) Y|`` when the controller's denominator factor ``den`` is given).
    max_step_deg : float
        The largest phase change, deg, between adjacent lines of the function whose winding was
        counted (``1 + L``, ``(1 + L) Y`` with ``den``, ``(1 + L)/K`` with ``ctrl``, or its ratio
        to the reference), over the steps where ``|1 + L| < NYQUIST_FAR`` at either line (0 if
        there are none); ``nan`` when not determined.
    reason : str
        Why the winding is not determined; for a winding counted relative to the reference loop
        (``ref``) ``"relative to the reference loop (...)"`` with why the function itself was
        not resolved; ``""`` otherwise.
    """

    determined: bool
    winding: int | None
    required: int
    k_one: int
    max_step_deg: float
    reason: str = ""

    @property
    def ok(self) -> bool:
        """The winding was determined on the lines and equals the required one (stable loop)."""
        return bool(self.determined and self.winding == self.required)

    def describe(self) -> str:
        if not self.determined:
            return f"winding number not determined on the lines ({self.reason})"
        return (f"winding number {self.winding} of 1 + L about 0 on the lines, {self.required} needed "
                f"({self.required} controller pole(s) outside the unit circle)")


def controller_poles_outside(poles) -> tuple[int, str]:
    """``(count, problem)``: controller poles strictly outside the unit circle, and a non-empty
    ``problem`` text when one lies on it (other than an integrator at ``z = 1``)."""
    p = np.asarray(poles, complex).ravel()
    if not np.all(np.isfinite(p)):
        return 0, "a controller pole is not finite"
    p = p[np.abs(p - 1.0) > NYQUIST_POLE_TOL]
    on = np.abs(np.abs(p) - 1.0) <= NYQUIST_POLE_TOL
    if np.any(on):
        return int(np.sum(np.abs(p) > 1.0 + NYQUIST_POLE_TOL)), (
            f"a controller pole lies on the unit circle (z = {p[np.flatnonzero(on)[0]]:.6g})")
    return int(np.sum(np.abs(p) > 1.0)), ""


def _continuous_phase(ctrl, f) -> np.ndarray:
    """Phase (rad) of the exact response ``ctrl(f)`` at the lines ``f``, unwrapped along a grid
    dense enough that it turns by less than 20 deg between its points (refined up to 4096
    points per interval)."""
    n = 16
    while True:
        t = np.linspace(0.0, 1.0, n + 1)[:-1]
        fd = np.concatenate([(f[:-1, None] + t[None, :] * np.diff(f)[:, None]).ravel(), f[-1:]])
        ph = np.angle(np.asarray(ctrl(fd), complex).ravel())
        if np.max(np.abs(np.angle(np.exp(1j * np.diff(ph))))) < np.radians(20.0) or n >= 4096:
            return np.unwrap(ph)[::n]
        n *= 4


def _winding(f, rd, k, max_step_deg, end_deg, near=None, ph_extra=None):
    """Winding number about 0 over the indented circle of a function with values ``rd`` (nonzero)
    on the sorted lines ``f`` and ``k`` poles at ``z = 1`` (asymptote ``c (z - 1)^-k``, ``c``
    real); ``(winding, "", largest step)`` or ``(None, reason, largest step)``. ``near``: steps
    (``F - 1`` booleans) the bound applies to (default all)."""
    steps = np.degrees(np.abs(np.angle(rd[1:] / rd[:-1])))
    if near is not None:
        steps = np.where(near, steps, 0.0)
    j = int(np.argmax(steps))
    if steps[j] > max_step_deg:
        return None, (f"the phase of 1 + L turns by {steps[j]:.0f} deg between the lines {f[j]:.6g} and "
                      f"{f[j + 1]:.6g} Hz (more than {max_step_deg:g} deg): measure more lines there"), steps[j]
    ph = np.unwrap(np.angle(rd)) + (0.0 if ph_extra is None else ph_extra)
    cands = np.array([-k * np.pi / 2, np.pi - k * np.pi / 2])
    d = np.angle(np.exp(1j * (ph[0] - cands)))
    i0 = int(np.argmin(np.abs(d)))
    if np.degrees(abs(d[i0])) > end_deg:
        return None, (f"the phase of 1 + L at the lowest line ({f[0]:.6g} Hz) is {np.degrees(abs(d[i0])):.0f} deg "
                      f"from its asymptote c/(z - 1)^{k}: measure lower lines"), steps[j]
    phi0 = ph[0] - d[i0]
    phi_end = np.pi * np.round(ph[-1] / np.pi)
    if np.degrees(abs(ph[-1] - phi_end)) > end_deg:
        return None, (f"the phase of 1 + L at the highest line ({f[-1]:.6g} Hz) is "
                      f"{np.degrees(abs(ph[-1] - phi_end)):.0f} deg from the real axis: measure lines up to "
                      "Nyquist"), steps[j]
    return int(np.round((2 * (phi_end - phi0) - k * np.pi) / (2 * np.pi))), "", steps[j]


def _k_at_one(f, Lv) -> int:
    """Poles of ``L`` at ``z = 1`` from the slope of ``|L|`` over the two lowest lines (0 to 4)."""
    if f[0] > 0 and f[1] > f[0] and abs(Lv[0]) > 0 and abs(Lv[1]) > 0:
        slope = np.log(abs(Lv[1]) / abs(Lv[0])) / np.log(f[1] / f[0])
        return int(np.clip(np.round(-slope), 0, 4))
    return 0


def _nyquist_core(freq_hz, L, ctrl_poles=(), max_step_deg: float = NYQUIST_MAX_STEP_DEG,
                  end_deg: float = NYQUIST_END_DEG, den=None, ref=None, ctrl=None):
    """The Nyquist criterion for a discrete SISO loop from its values on measured lines.

    The loop ``u = -K y`` around a plant without poles outside the unit circle (FRF data cannot
    show any; poles at ``z = 1``, e.g. a VCM's rigid body, are allowed) is stable iff the net
    number of counter-clockwise encirclements of ``-1`` by ``L(e^{j theta})`` as ``theta`` goes
    round the circle, indented outside ``z = 1``, equals the number of open-loop poles of ``K``
    outside the circle (Nyquist; with ``1 + L = phi_cl / phi_ol`` the argument principle gives
    winding = poles outside - closed-loop roots outside). For the SIMO structure of Bagherieh &
    Horowitz (``K_bar`` of Eq. 42, plant row ``[G_v G_m]``) ``det(I + K_bar G) = 1 + G K_bar``:
    the same test on the scalar ``L = G K_bar``.

    Parameters
    ----------
    freq_hz : (F,) lines in Hz, any order (sorted here), ``F >= 2``.
        :func:`nyquist_on_lines` also takes the loop's FRF data themselves here, with ``L``
        left out: an :class:`~hddlib.frequency.FRFData` of one unit or a SISO
        ``control.FrequencyResponseData`` (:func:`hddlib.frequency.as_frf_data`). Complex
        values here (``L`` in the grid's place) raise ``TypeError``.
    L : (F,) complex loop values on them.
    ctrl_poles : poles (z-plane) of the controller, exact (eigenvalues of its realisation or roots
        of its denominator): the count outside the circle is what the winding must equal.
    max_step_deg : largest phase change of ``1 + L`` between adjacent lines
        (:data:`NYQUIST_MAX_STEP_DEG`) where ``|1 + L| < NYQUIST_FAR`` at either line; a larger
        one leaves the winding undetermined.
    end_deg : tolerance of the two end assumptions (:data:`NYQUIST_END_DEG`).
    den : optional (F,) values on the lines of a denominator factor ``Y`` of the controller,
        ``K = X / Y`` with ``X, Y`` free of poles outside the unit circle and ``Y(inf) != 0``
        (the factors of Eqs. 12-22): the controller's poles outside the circle are then the
        zeros of ``Y`` outside it, and the argument principle gives ``winding(Y) = -n_out``
        exactly. The lines then need to resolve only ``(1 + L) Y = Y + G X``: a controller pole
        near the circle, whose phase turn the lines need not see, is counted from its exact
        value, and ``winding(1 + L) = winding(Y + G X) + n_out``.
    ref : optional ``(values, winding)`` of a reference on the same lines (e.g. the previous
        iterate of a design; ``values`` are ``(1 + L) Y`` of that loop, or ``1 + L`` without
        ``den``, and ``winding`` their winding number). When the lines do not resolve the
        function itself (typically a lightly damped resonance that turns ``G``, and so ``1 + L``,
        by more than the bound between two lines), its winding is the reference's plus that of
        the ratio of the two, with the same bounds on the ratio: between two lines the two loops
        must turn alike, not each by less than the bound. ``reason`` then says so.
    ctrl : optional callable ``f_hz -> K(e^{j 2 pi f Ts})``, the controller's exact response
        (SISO, or the scalar factor of a vector controller that carries its dynamics): the phase
        of ``1 + L`` is then that of ``(1 + L) / K``, on which the step bound applies, plus the
        phase of ``K`` followed continuously between the lines (exact). The lines then need to
        resolve only the plant.

    Returns
    -------
    NyquistOnLines
        A verdict **on the measured lines** only.

    Notes
    -----
    Between 0 and the lowest line, ``L ~ c / (z - 1)^k`` with ``c`` real (``k`` from the slope
    of ``|L|`` over the two lowest lines, 0 to 4); between the highest line and Nyquist the phase
    of ``1 + L`` goes to the nearest multiple of 180 deg. With the phase of ``1 + L`` unwrapped
    over the lines, ``phi_0`` the asymptote's phase and ``phi_N`` the end phase, the winding is
    ``(2 (phi_N - phi_0) - k pi) / (2 pi)``: the two half circles are conjugate and the
    indentation adds ``-k pi``. A line where ``1 + L = 0`` (a closed-loop pole on the circle) is
    reported as not stable (winding undetermined).
    """
    f = np.asarray(freq_hz, float).ravel()
    Lv = np.asarray(L, complex).ravel()
    if f.size != Lv.size or f.size < 2:
        raise ValueError(f"freq_hz and L must have the same length >= 2, got {f.size} and {Lv.size}")
    n_out, pole_issue = controller_poles_outside(ctrl_poles)
    o = np.argsort(f)
    inv = np.empty_like(o)
    inv[o] = np.arange(o.size)
    f, Lv = f[o], Lv[o]

    def undetermined(why, k=0):
        return NyquistOnLines(False, None, n_out, k, float("nan"), why), None, None

    if pole_issue:
        return undetermined(pole_issue)
    if not np.all(np.isfinite(Lv)):
        return undetermined("L is not finite on a line (a pole of the loop on the circle)")
    rd = 1.0 + Lv
    if np.any(rd == 0):
        return undetermined("1 + L = 0 on a line: a closed-loop pole on the unit circle")
    shift = 0
    if den is not None:
        Yv = np.asarray(den, complex).ravel()[o]
        if Yv.size != f.size or not np.all(np.isfinite(Yv)) or np.any(Yv == 0):
            return undetermined("the controller's denominator factor is zero or not finite on a line")
        rd = rd * Yv
        shift = n_out
    k = _k_at_one(f, Lv if den is None else rd)
    a1 = np.abs(1.0 + Lv)
    near = (a1[1:] < NYQUIST_FAR) | (a1[:-1] < NYQUIST_FAR)
    if ctrl is not None and den is None:
        kl = np.asarray(ctrl(f), complex).ravel()
        if kl.size == f.size and np.all(np.isfinite(kl)) and np.all(kl != 0):
            phk = _continuous_phase(ctrl, f)
            w, why, step = _winding(f, rd / kl, k, max_step_deg, end_deg, near, phk)
            if w is not None:
                return NyquistOnLines(True, w, n_out, k, float(step)), rd[inv], w
    w, why, step = _winding(f, rd, k, max_step_deg, end_deg, near)
    if w is not None:
        return NyquistOnLines(True, w + shift, n_out, k, float(step)), rd[inv], w
    if ref is not None and ref[1] is not None:
        rr = np.asarray(ref[0], complex).ravel()[o]
        if rr.size == f.size and np.all(np.isfinite(rr)) and np.all(rr != 0):
            kr = _k_at_one(f, rr)
            w2, why2, step2 = _winding(f, rd / rr, k - kr, max_step_deg, end_deg, near)
            if w2 is not None:
                return (NyquistOnLines(True, int(ref[1]) + w2 + shift, n_out, k, float(step2),
                                       f"relative to the reference loop ({why})"), rd[inv], int(ref[1]) + w2)
            why = f"{why}; relative to the reference loop: {why2}"
    return undetermined(why, k)


def nyquist_on_lines(freq_hz, L=None, ctrl_poles=(), max_step_deg: float = NYQUIST_MAX_STEP_DEG,
                     end_deg: float = NYQUIST_END_DEG, den=None, ref=None) -> NyquistOnLines:
    freq_hz, L, _ = _frf_args(freq_hz, L, None, name="freq_hz", response_name="L", single=True)
    _refuse_complex_grid(freq_hz, "nyquist_on_lines(freq_hz, L, ...)")
    return _nyquist_core(freq_hz, L, ctrl_poles, max_step_deg, end_deg, den, ref)[0]


nyquist_on_lines.__doc__ = _nyquist_core.__doc__
