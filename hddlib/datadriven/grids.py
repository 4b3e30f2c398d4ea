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

from ..frequency import check_grid, check_Ts
from ..validation import check_complex_array, check_real

__all__ = ["DataSupportWarning", "DataSupportError", "DataSupport", "check_data_support", "nyquist_lines",
           "dense_lines", "append_stability_lines"]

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


class DataSupportError(ValueError):
    """Raised by :func:`check_data_support` with ``action="raise"``; ``.support`` holds the report."""

    def __init__(self, message: str, support: DataSupport):
        super().__init__(message)
        self.support = support


@dataclass
class DataSupport:
    """Result of :func:`check_data_support`.

    ``ranges``: list of ``(f_lo, f_hi, reason, plants)`` (Hz, Hz, text, plant indices) to measure
    more densely; ``nyquist_gap``: ``(f_last, f_needed)`` Hz or ``None``; ``suggested_freq_hz``:
    lines to add (sorted, not on the grid); ``ok``: no range and no gap.
    """

    freq_hz: np.ndarray
    Ts: float
    ranges: list = field(default_factory=list)
    nyquist_gap: tuple | None = None
    suggested_freq_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def ok(self) -> bool:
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
    ``(0, 1)`` or ``f_last`` at or above it.
    """
    Ts = check_Ts(Ts)
    nyq = 0.5 / Ts
    if not 0 < top < 1:
        raise ValueError(f"top must be a fraction of Nyquist in (0, 1), got {top!r}")
    f_top = top * nyq
    if not f_last < f_top:
        raise ValueError(f"f_last={f_last!r} Hz is already at or above {f_top:.6g} Hz")
    if n is None:
        n = max(3, int(np.ceil((f_top - f_last) / (0.01 * nyq))))
    return np.linspace(f_last, f_top, int(n) + 1)[1:]


def dense_lines(ranges, step_hz: float | None = None, n: int = 8) -> np.ndarray:
    """Lines inside each ``(f_lo, f_hi, ...)`` range (endpoints excluded): ``n`` per range, or a
    spacing of ``step_hz``. Returns the sorted union."""
    out = []
    for r in ranges:
        lo, hi = float(r[0]), float(r[1])
        if not hi > lo:
            continue
        k = int(n) if step_hz is None else max(1, int(np.ceil((hi - lo) / float(step_hz))) - 1)
        out.append(np.linspace(lo, hi, k + 2)[1:-1])
    return np.unique(np.concatenate(out)) if out else np.zeros(0)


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


def check_data_support(freq_hz, G, Ts: float, nyquist_fraction: float = NYQUIST_FRACTION,
                       max_phase_step_deg: float = MAX_PHASE_STEP_DEG,
                       max_peak_ratio_db: float = MAX_PEAK_RATIO_DB, action: str = "warn") -> DataSupport:
    """Can these FRF lines support a claim of closed-loop stability between them?

    Parameters
    ----------
    freq_hz : (F,) increasing lines, Hz, below Nyquist.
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
    DataSupport with the ranges to measure more densely and suggested lines (per flagged range
    enough lines to bring the phase step below the limit, and :func:`nyquist_lines` for a gap).

    Raises ``ValueError`` for a bad grid, shape or ``action``, non-finite ``G``, and a
    ``nyquist_fraction`` outside ``(0, 1)``, a ``max_phase_step_deg`` outside ``(0, 180]`` or a
    ``max_peak_ratio_db <= 0`` (NaN and infinities included); ``TypeError`` for a tolerance
    that is not a real number.
    """
    if action not in ("warn", "raise", "report"):
        raise ValueError(f"action must be 'warn', 'raise' or 'report', got {action!r}")
    Ts = check_Ts(Ts)
    f = check_grid(freq_hz, Ts=Ts, name="freq_hz")
    nyquist_fraction = check_real(nyquist_fraction, "nyquist_fraction (of the Nyquist frequency)", lo=0.0,
                                  hi=1.0, lo_open=True, hi_open=True)
    max_phase_step_deg = check_real(max_phase_step_deg, "max_phase_step_deg", lo=0.0, lo_open=True, hi=180.0,
                                    unit="deg")
    max_peak_ratio_db = check_real(max_peak_ratio_db, "max_peak_ratio_db", lo=0.0, lo_open=True, unit="dB")
    H = check_complex_array(G, "G", nonempty=False)
    if H.ndim == 0 or H.shape[-1] != f.size:
        raise ValueError(f"G must have frequency as its last axis of length {f.size}, got shape {H.shape}")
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
