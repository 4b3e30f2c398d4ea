"""Disturbances of the simulated drive: spectra (for H2 design) and seeded time series (for simulation).

Every disturbance object has

* ``psd(freq_hz, Ts=None)`` — its **one-sided** power spectral density in units²/Hz (nm²/Hz for
  position disturbances) on a grid in Hz; with ``Ts`` given the grid is checked against the Nyquist
  frequency ``1/(2 Ts)`` (``ValueError`` at or above it), since that is the band a series sampled at
  ``Ts`` carries;
* ``sample(n, Ts, rng)`` — ``n`` samples at ``Ts`` seconds, seeded by a ``numpy.random.Generator``
  (or an int seed), whose PSD is ``psd`` on ``[0, 1/(2 Ts))``;
* ``variance(Ts)`` / ``three_sigma(Ts)`` — ``\\int_0^{1/(2Ts)} psd df`` and three times its root;
* ``enters`` — where it acts in the loop: ``"output"`` (head position, nm), ``"vcm_input"``
  (added to the VCM drive signal, benchmark input units) or ``"sensor"`` (PES measurement, nm).

How the random series are generated (spectral method)
-----------------------------------------------------
Gaussian noise with a prescribed PSD is synthesised in the frequency domain: on a grid of
``L >= n`` FFT bins ``f_k = k/(L Ts)`` the Fourier coefficients are independent complex Gaussians
with ``E|X_k|^2 = (psd(f_k)/2) L / Ts`` (zero mean, zero DC), ``x = irfft(X)``, and the first ``n``
samples are returned. ``L`` is a power of two large enough that the bin spacing resolves the
narrowest resonance (a quarter of its half-power bandwidth), so truncation gives a stationary
segment rather than a periodic one. The series is band-limited to the Nyquist frequency (an ideal
anti-aliased signal): its PSD is ``psd`` on ``[0, 1/(2Ts))`` with no folding of higher frequencies.

Levels (1 sigma, open loop, at the IEEJ rate ``Ts = 1/50400`` s; ``three_sigma`` gives 3x)
------------------------------------------------------------------------------------------
=====================================  ===========  ==========================================
disturbance                            1 sigma      origin
=====================================  ===========  ==========================================
``ieej_fan_vibration()``               2.84 nm      IEEJ benchmark filters (facts: ≈2.8 nm)
``ieej_rro()``                         0.50 nm      IEEJ benchmark RRO level (own phases)
``ieej_sensor_noise()``                0.79 nm      NSS rule, 1.5 % of the 52.7 nm track pitch
``audio_vibration()``                  5.0 nm       peaks after Chen & Tomizuka; level assumed
``bagherieh_runout()``                 100 nm       shape after Bagherieh Fig. 5; level assumed
``bagherieh_noise()``                  2.0 nm       NSS rule for a ~130 nm track; assumed
``ieej_rotational_vibration()``        1.8e-9       VCM-input units (benchmark filters)
=====================================  ===========  ==========================================

Fan NRRO + RRO + sensor noise give about 9 nm 3 sigma open loop; the benchmark's controllers bring
the head position to about 7 nm 3 sigma (facts.md), the right order for a modern drive.

Sources (see each factory): IEEJ benchmark ``function_simulation.py`` (Atsumi 2022;
macs-lab/HDDBenchmarkProblem) for fan-induced vibration, rotational vibration and the RRO level;
the NSS benchmark (Hirata & Hara 2007) for the sensor-noise rule; Chen & Tomizuka (Sec. V, Fig. 10)
for the audio-vibration peaks; Bagherieh & Horowitz (Fig. 5) for the shapes of R and N.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from hddlib.frequency import check_grid
from hddlib.frequency import check_Ts as _check_Ts

from ..validation import as_generator, check_positive
from .models import IEEJ_TRACK_PITCH_NM, TS_IEEJ

if TYPE_CHECKING:
    from ..validation import SeedLike

__all__ = [
    "Disturbance",
    "ShapedNoise",
    "WhiteNoise",
    "RunoutSpectrum",
    "SumDisturbance",
    "RepeatableRunout",
    "ieej_fan_vibration",
    "ieej_rotational_vibration",
    "ieej_rro",
    "ieej_sensor_noise",
    "chen_rro",
    "audio_vibration",
    "bagherieh_runout",
    "bagherieh_noise",
    "bagherieh_spectra",
    "spectral_sample",
    "IEEJ_FAN_MODES",
    "IEEJ_SIM_TS",
]

#: Integration step of the IEEJ benchmark's simulation, ``Ts/20`` s: its disturbance filters are
#: driven by uniform noise in [-0.5, 0.5] held over this step (two-sided PSD ``IEEJ_SIM_TS/12``).
IEEJ_SIM_TS: float = TS_IEEJ / 20.0
_IEEJ_Q = IEEJ_SIM_TS / 12.0
_NM_PER_M = 1e9

#: The 13 fan-induced vibration modes of the IEEJ benchmark: (gain, frequency Hz, damping ratio) of
#: ``gain / (s^2 + 2 zeta w s + w^2)`` (output in m), ``function_simulation.py``.
IEEJ_FAN_MODES: tuple[tuple[float, float, float], ...] = (
    (0.6, 2200, 0.008), (0.3, 2937, 0.005), (1.0, 3300, 0.005), (0.5, 3545, 0.005),
    (0.3, 3980, 0.002), (1.0, 4220, 0.01), (1.0, 4380, 0.008), (0.5, 5072, 0.002),
    (2.0, 5370, 0.003), (15.0, 5850, 0.04), (10.0, 6660, 0.008), (1.5, 7670, 0.003),
    (2.5, 9200, 0.07),
)


# ---------------------------------------------------------------------------------------------
# validation helpers
# ---------------------------------------------------------------------------------------------


def _check_n(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise TypeError(f"n must be a positive integer number of samples, got {n!r}")
    if n <= 0:
        raise ValueError(f"n must be a positive number of samples, got {n}")
    return int(n)


def _rng(rng: SeedLike) -> np.random.Generator:
    return as_generator(rng, "rng")


def _freq(freq_hz: ArrayLike, Ts: float | None) -> np.ndarray:
    """Frequencies for psd(): any shape without Ts (finite, >= 0); a checked grid with Ts."""
    if Ts is not None:
        return check_grid(freq_hz, Ts=_check_Ts(Ts), name="freq_hz")
    f = np.asarray(freq_hz, dtype=float)
    if not np.all(np.isfinite(f)):
        raise ValueError("freq_hz contains non-finite values; pass finite frequencies in Hz")
    if np.any(f < 0):
        raise ValueError("freq_hz contains negative frequencies; a one-sided PSD needs f >= 0 Hz")
    return f


def _positive(x: float, name: str, allow_zero: bool = False) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {x!r}") from None
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ValueError(f"{name} must be a {'non-negative' if allow_zero else 'positive'} finite number, got {x!r}")
    return v


def spectral_sample(psd, n: int, Ts: float, rng: SeedLike, min_df_hz: float | None = None) -> np.ndarray:
    """Gaussian series of ``n`` samples at ``Ts`` whose one-sided PSD is ``psd(f)`` on ``[0, 1/(2Ts))``.

    ``psd`` is a callable mapping frequencies (Hz, array) to a one-sided PSD (units²/Hz). The
    synthesis grid has ``L`` = the next power of two >= ``max(n, 1/(min_df_hz Ts))`` bins (so that
    its spacing is at most ``min_df_hz``); see the module docstring. Zero mean (no DC component).
    Raises ``ValueError``/``TypeError`` for bad ``n``, ``Ts`` or ``rng``, a ``psd`` that is not
    callable, a ``min_df_hz`` that is not ``None`` or a positive, finite number of Hz (NaN would
    silently drop the resolution requirement), and ``ValueError`` if ``psd`` returns negative or
    non-finite values.
    """
    if not callable(psd):
        raise TypeError(f"psd must be a callable mapping frequencies (Hz) to a one-sided PSD, got "
                        f"{type(psd).__name__}")
    n = _check_n(n)
    T = _check_Ts(Ts)
    g = _rng(rng)
    min_df_hz = check_positive(min_df_hz, "min_df_hz (largest synthesis-grid spacing)", unit="Hz", none_ok=True)
    L = 16
    if min_df_hz is not None and min_df_hz > 0:
        L = min(max(L, int(np.ceil(1.0 / (min_df_hz * T)))), 2**24)  # resolution, capped
    L = max(L, n)
    L = int(2 ** np.ceil(np.log2(L)))
    f = np.arange(L // 2 + 1) / (L * T)
    S = np.asarray(psd(f), dtype=float)
    if S.shape != f.shape or not np.all(np.isfinite(S)) or np.any(S < 0):
        raise ValueError("psd must return finite, non-negative values of the shape of its input")
    amp = np.sqrt(S / 2 * L / T)
    X = amp * (g.standard_normal(f.size) + 1j * g.standard_normal(f.size)) / np.sqrt(2)
    X[0] = 0.0
    X[-1] = amp[-1] * g.standard_normal()  # Nyquist bin is real (L even)
    x = np.fft.irfft(X, L)
    return x[:n]


# ---------------------------------------------------------------------------------------------
# base class
# ---------------------------------------------------------------------------------------------
class Disturbance:
    """Base class: a stationary disturbance with a one-sided PSD and a seeded sampler."""

    name: str = ""
    units: str = "nm"
    enters: str = "output"

    def _psd(self, f: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def psd(self, freq_hz: ArrayLike, Ts: float | None = None) -> np.ndarray:
        """One-sided PSD on ``freq_hz``, in (``units``)²/Hz (checked below Nyquist when ``Ts`` is given)."""
        f = _freq(freq_hz, Ts)
        return np.asarray(self._psd(f), dtype=float)

    def _min_df(self) -> float | None:
        return None

    def sample(self, n: int, Ts: float, rng: SeedLike) -> np.ndarray:
        """``n`` samples at ``Ts`` (s), seeded by ``rng``; PSD = ``psd`` on [0, 1/(2Ts)) (spectral method)."""
        return spectral_sample(self._psd, n, Ts, rng, self._min_df())

    def variance(self, Ts: float, n_grid: int = 200_001) -> float:
        """``\\int_0^{1/(2Ts)} psd df`` (units²), by the trapezoidal rule on a fine linear grid."""
        T = _check_Ts(Ts)
        f = np.linspace(0.0, 0.5 / T, n_grid)
        return float(np.trapezoid(self._psd(f), f))

    def three_sigma(self, Ts: float) -> float:
        """``3 sqrt(variance(Ts))`` in ``units``."""
        return 3.0 * float(np.sqrt(self.variance(Ts)))

    def __add__(self, other: Disturbance) -> SumDisturbance:
        return SumDisturbance([self, other])


@dataclass
class SumDisturbance(Disturbance):
    """Sum of independent disturbances entering at the same point (PSDs add; samples add).

    Its ``enters`` is that of the parts and its ``units`` those of the first part (set on
    construction; parts entering at different points are refused with a ``ValueError``).

    Attributes
    ----------
    parts : list of Disturbance
        The summed disturbances, at least one, all with the same ``enters``.
    name : str
        Label, ``"sum"`` by default.
    """

    parts: list = field(default_factory=list)
    name: str = "sum"

    def __post_init__(self) -> None:
        if not self.parts:
            raise ValueError("parts must hold at least one Disturbance")
        enters = {p.enters for p in self.parts}
        if len(enters) != 1:
            raise ValueError(f"parts enter at different points {sorted(enters)}; sum only like with like")
        self.enters = enters.pop()
        self.units = self.parts[0].units

    def _psd(self, f):
        return sum(p._psd(f) for p in self.parts)

    def psd(self, freq_hz, Ts=None):
        f = _freq(freq_hz, Ts)
        return sum(p.psd(f) for p in self.parts)

    def sample(self, n, Ts, rng):
        g = _rng(rng)
        return sum(p.sample(n, Ts, g) for p in self.parts)

    def variance(self, Ts, n_grid=200_001):
        return float(sum(p.variance(Ts, n_grid) for p in self.parts))


# ---------------------------------------------------------------------------------------------
# coloured noise through continuous shaping filters
# ---------------------------------------------------------------------------------------------
@dataclass
class ShapedNoise(Disturbance):
    """Sum of independent continuous white noises through rational shaping filters.

    Section ``k`` is driven by its own white noise of two-sided PSD ``intensity``. One-sided
    output PSD: ``psd(f) = 2 * intensity * scale^2 * sum_k |num_k(j2pif)/den_k(j2pif)|^2``.

    Attributes
    ----------
    sections : list of tuple
        ``(num, den)`` polynomial coefficients in ``s`` (highest power first, stored as float
        arrays), one pair per section; each proper and stable (every root of ``den`` with
        ``Re < 0``), else ``ValueError``.
    intensity : float
        Two-sided PSD of each section's driving white noise, units_in² s (> 0).
    scale : float
        Converts the filter output to ``units`` (e.g. 1e9 for metres -> nm); 1 by default.
    name : str
        Label.
    units : str
        Units of the output (``"nm"``; ``"VCM input"`` for the rotational vibration).
    enters : str
        Where it acts in the loop: ``"output"`` (default), ``"vcm_input"`` or ``"sensor"``
        (module docstring).
    source : str
        Where the model and its numbers come from.
    """

    sections: list
    intensity: float
    scale: float = 1.0
    name: str = ""
    units: str = "nm"
    enters: str = "output"
    source: str = ""

    def __post_init__(self) -> None:
        if not self.sections:
            raise ValueError("sections must hold at least one (num, den) pair")
        secs = []
        for k, sec in enumerate(self.sections):
            num, den = (np.atleast_1d(np.asarray(x, dtype=float)) for x in sec)
            if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))) or den[0] == 0:
                raise ValueError(f"sections[{k}] must have finite coefficients and a non-zero leading den")
            if num.size > den.size:
                raise ValueError(f"sections[{k}] is improper (num degree > den degree)")
            if np.any(np.real(np.roots(den)) >= 0):
                raise ValueError(f"sections[{k}] is not stable (den has roots with Re >= 0)")
            secs.append((num, den))
        self.sections = secs
        self.intensity = _positive(self.intensity, "intensity")
        self.scale = _positive(self.scale, "scale")

    def response(self, freq_hz: ArrayLike) -> np.ndarray:
        """Complex responses of the sections, shape ``(n_sections, *freq.shape)``."""
        s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
        return np.array([np.polyval(num, s) / np.polyval(den, s) for num, den in self.sections])

    def _psd(self, f):
        H = self.response(f)
        return 2.0 * self.intensity * self.scale**2 * np.sum(np.abs(H) ** 2, axis=0)

    def _min_df(self):
        bws = []
        for _, den in self.sections:
            if den.size == 3:  # s^2 + 2 zeta w s + w^2: half-power bandwidth 2 zeta f = den[1]/(2 pi)
                bws.append(den[1] / den[0] / (2 * np.pi))
        return min(bws) / 4 if bws else None

    def peaks_hz(self) -> np.ndarray:
        """Natural frequencies (Hz) of the second-order sections."""
        return np.array([np.sqrt(d[2] / d[0]) / (2 * np.pi) for _, d in self.sections if d.size == 3])


@dataclass
class WhiteNoise(Disturbance):
    """Band-limited white noise: one-sided PSD ``level`` (units²/Hz) on [0, Nyquist).

    Sampled at ``Ts`` its standard deviation is ``sqrt(level / (2 Ts))``; :meth:`from_sigma` sets
    the level from a per-sample sigma at a reference ``Ts``.

    Attributes
    ----------
    level : float
        One-sided PSD, units²/Hz (>= 0), flat on ``[0, 1/(2 Ts))``.
    name : str
        Label, ``"white noise"`` by default.
    units : str
        Units of the signal, ``"nm"`` by default.
    enters : str
        Where it acts in the loop: ``"sensor"`` (default), ``"output"`` or ``"vcm_input"``
        (module docstring).
    source : str
        Where the level comes from.
    """

    level: float
    name: str = "white noise"
    units: str = "nm"
    enters: str = "sensor"
    source: str = ""

    def __post_init__(self) -> None:
        self.level = _positive(self.level, "level", allow_zero=True)

    @classmethod
    def from_sigma(cls, sigma: float, Ts: float, **kw) -> WhiteNoise:
        """White noise whose samples at ``Ts`` have standard deviation ``sigma``."""
        s = _positive(sigma, "sigma", allow_zero=True)
        return cls(2.0 * s**2 * _check_Ts(Ts), **kw)

    def _psd(self, f):
        return np.full(np.shape(f), self.level)

    def sample(self, n, Ts, rng):
        n, T, g = _check_n(n), _check_Ts(Ts), _rng(rng)
        return np.sqrt(self.level / (2 * T)) * g.standard_normal(n)

    def variance(self, Ts, n_grid=0):
        return self.level / (2 * _check_Ts(Ts))


@dataclass
class RunoutSpectrum(Disturbance):
    """Broadband runout with magnitude inversely related to frequency (Bagherieh & Horowitz, Fig. 5).

    ``psd(f) = level / (1 + (f/corner_hz)^2) + floor``: flat below ``corner_hz``, amplitude ~ 1/f
    above it (PSD ~ 1/f^2), with an optional white floor. :meth:`from_sigma` sets ``level`` from a
    standard deviation at ``Ts``.

    Attributes
    ----------
    level : float
        One-sided PSD below the corner, units²/Hz (> 0).
    corner_hz : float
        Corner frequency, Hz (> 0).
    floor : float
        White floor added to the PSD, units²/Hz (>= 0; 0 by default).
    name : str
        Label, ``"runout"`` by default.
    units : str
        Units of the signal, ``"nm"`` by default.
    enters : str
        Where it acts in the loop: ``"output"`` (default), ``"vcm_input"`` or ``"sensor"``
        (module docstring).
    source : str
        Where the shape and level come from.
    """

    level: float
    corner_hz: float
    floor: float = 0.0
    name: str = "runout"
    units: str = "nm"
    enters: str = "output"
    source: str = ""

    def __post_init__(self) -> None:
        self.level = _positive(self.level, "level")
        self.corner_hz = _positive(self.corner_hz, "corner_hz")
        self.floor = _positive(self.floor, "floor", allow_zero=True)

    @classmethod
    def from_sigma(cls, sigma: float, corner_hz: float, Ts: float, floor: float = 0.0, **kw) -> RunoutSpectrum:
        """Level chosen so that the series sampled at ``Ts`` has standard deviation ``sigma``."""
        s, fc, T = _positive(sigma, "sigma"), _positive(corner_hz, "corner_hz"), _check_Ts(Ts)
        fn = 0.5 / T
        lvl = (s**2 - floor * fn) / (fc * np.arctan(fn / fc))
        if lvl <= 0:
            raise ValueError("floor alone exceeds sigma^2; lower floor or raise sigma")
        return cls(lvl, fc, floor, **kw)

    def _psd(self, f):
        return self.level / (1.0 + (np.asarray(f) / self.corner_hz) ** 2) + self.floor

    def variance(self, Ts, n_grid=0):
        fn = 0.5 / _check_Ts(Ts)
        return float(self.level * self.corner_hz * np.arctan(fn / self.corner_hz) + self.floor * fn)


# ---------------------------------------------------------------------------------------------
# repeatable runout: a line spectrum
# ---------------------------------------------------------------------------------------------
@dataclass
class RepeatableRunout(Disturbance):
    """Repeatable runout: harmonics of the spindle frequency, ``sum_k A_k sin(2 pi k f0 t + phi_k)``.

    The power of harmonic ``k`` is ``A_k^2 / 2``.

    Line spectrum on a grid: :meth:`psd` spreads each harmonic's power over the grid cell that
    contains it (``A_k^2 / 2`` divided by the local grid spacing, at the grid point nearest
    ``k f0``), so that ``trapz``-like sums of the returned PSD over the grid give the harmonic powers
    and the total variance. Harmonics outside the grid are dropped. :meth:`sample` is deterministic
    (the phases belong to the drive); ``rng`` is accepted for a uniform interface and ignored.

    Attributes
    ----------
    fundamental_hz : float
        ``f0``, Hz (120 Hz for 7200 rpm; ``1/(N Ts)`` for an ``N``-sector repetitive loop).
    amplitudes_nm : ndarray
        Shape ``(K,)``: ``amplitudes_nm[k-1]`` is the peak amplitude ``A_k`` of harmonic ``k``,
        nm (finite, >= 0).
    phases_rad : ndarray
        Shape ``(K,)``: ``phases_rad[k-1]`` is the phase ``phi_k`` of harmonic ``k``, rad; zeros
        when ``None`` is given.
    name : str
        Label, ``"RRO"`` by default.
    units : str
        Units of the signal, ``"nm"``.
    enters : str
        Where it acts in the loop, ``"output"`` (the head position) by default.
    source : str
        Where the level and shape come from.
    """

    fundamental_hz: float
    amplitudes_nm: np.ndarray
    phases_rad: np.ndarray | None = None
    name: str = "RRO"
    units: str = "nm"
    enters: str = "output"
    source: str = ""

    def __post_init__(self) -> None:
        self.fundamental_hz = _positive(self.fundamental_hz, "fundamental_hz")
        a = np.atleast_1d(np.asarray(self.amplitudes_nm, dtype=float))
        if a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)) or np.any(a < 0):
            raise ValueError("amplitudes_nm must be a non-empty 1-D array of finite, non-negative amplitudes")
        p = np.zeros_like(a) if self.phases_rad is None else np.atleast_1d(np.asarray(self.phases_rad, float))
        if p.shape != a.shape:
            raise ValueError(f"phases_rad must have the shape of amplitudes_nm {a.shape}, got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError("phases_rad contains non-finite values")
        self.amplitudes_nm, self.phases_rad = a, p

    @property
    def harmonics_hz(self) -> np.ndarray:
        """Frequencies ``k f0`` of the harmonics, Hz."""
        return self.fundamental_hz * np.arange(1, self.amplitudes_nm.size + 1)

    def line_powers(self) -> np.ndarray:
        """Power of each harmonic, ``A_k^2 / 2`` (nm²)."""
        return self.amplitudes_nm**2 / 2

    def psd(self, freq_hz: ArrayLike, Ts: float | None = None) -> np.ndarray:
        """Line spectrum expressed on the grid ``freq_hz`` (strictly increasing, >= 2 points), nm²/Hz."""
        f = check_grid(freq_hz, Ts=None if Ts is None else _check_Ts(Ts), name="freq_hz")
        if f.size < 2:
            raise ValueError("freq_hz needs at least 2 points to express a line spectrum on a grid")
        edges = np.concatenate([[f[0] - (f[1] - f[0]) / 2], (f[1:] + f[:-1]) / 2, [f[-1] + (f[-1] - f[-2]) / 2]])
        width = np.diff(edges)
        out = np.zeros_like(f)
        fk = self.harmonics_hz
        inside = (fk >= edges[0]) & (fk < edges[-1])
        idx = np.searchsorted(edges, fk[inside], side="right") - 1
        np.add.at(out, idx, self.line_powers()[inside] / width[idx])
        return out

    def _psd(self, f):  # used only by the base-class variance; not meaningful pointwise
        raise NotImplementedError("RRO is a line spectrum: use psd(grid) or line_powers()")

    def variance(self, Ts, n_grid=0):
        """Total power of the harmonics below the Nyquist frequency of ``Ts`` (nm²)."""
        fn = 0.5 / _check_Ts(Ts)
        return float(np.sum(self.line_powers()[self.harmonics_hz < fn]))

    def sample(self, n, Ts, rng=None):
        """``n`` samples at ``Ts`` starting at t = 0. Raises ``ValueError`` if a harmonic reaches Nyquist."""
        n, T = _check_n(n), _check_Ts(Ts)
        if self.harmonics_hz[-1] >= 0.5 / T:
            raise ValueError(
                f"the highest RRO harmonic ({self.harmonics_hz[-1]:.6g} Hz) is at or above the Nyquist "
                f"frequency of Ts={T:.6g} s; use fewer harmonics or a smaller Ts"
            )
        # When one revolution is a whole number N of samples (e.g. 420 sectors at Ts = 1/(120*420))
        # the record is periodic: evaluate one period and tile it (same samples, n/N times less work).
        N = 1.0 / (self.fundamental_hz * T)
        m = int(round(N)) if abs(N - round(N)) <= 1e-9 * N and round(N) < n else n
        t = np.arange(m) * T
        one = np.sin(2 * np.pi * np.outer(t, self.harmonics_hz) + self.phases_rad) @ self.amplitudes_nm
        return one if m == n else np.tile(one, -(-n // m))[:n]


# ---------------------------------------------------------------------------------------------
# factories: IEEJ benchmark disturbances
# ---------------------------------------------------------------------------------------------
def _resonance(gain: float, f_hz: float, zeta: float) -> tuple[list, list]:
    w = 2 * np.pi * f_hz
    return [gain], [1.0, 2 * zeta * w, w**2]


def ieej_fan_vibration() -> ShapedNoise:
    """Fan-induced vibration of the IEEJ benchmark (non-repeatable runout at the head, nm).

    13 lightly damped resonances from 2.2 to 9.2 kHz (:data:`IEEJ_FAN_MODES`), each
    ``g / (s^2 + 2 zeta w s + w^2)`` (output in m, scaled to nm) driven by its own white noise; the
    benchmark drives them with uniform noise in [-0.5, 0.5] held over its simulation step
    ``Ts/20``, i.e. two-sided PSD ``(Ts/20)/12``, reproduced here as the intensity. Enters at the
    head position (``enters="output"``). Open-loop standard deviation ≈ 2.8 nm (test). Source:
    ``function_simulation.py`` of macs-lab/HDDBenchmarkProblem (Atsumi 2022).
    """
    return ShapedNoise([_resonance(*m) for m in IEEJ_FAN_MODES], _IEEJ_Q, _NM_PER_M,
                       name="fan-induced vibration (IEEJ)", enters="output",
                       source="IEEJ benchmark function_simulation.py (Atsumi 2022)")


def ieej_rotational_vibration() -> ShapedNoise:
    """Rotational vibration of the IEEJ benchmark, added to the **VCM input** (benchmark input units).

    ``3e-10 (s + 2pi 50)/(s + 2pi 3) * (s^2 + 2*20*w1 s + w1^2)/(s^2 + 2*0.1*w2 s + w2^2)`` with
    ``w1 = 2pi 2000``, ``w2 = 2pi 250`` rad/s, driven by white noise of two-sided PSD ``(Ts/20)/12``
    (see :func:`ieej_fan_vibration`). Enters as ``enters="vcm_input"``: multiply by the VCM
    response to get its position effect. The filter is biproper, so its spectrum is flat at high
    frequency; the sampled series is band-limited at Nyquist. Source: ``function_simulation.py``.
    """
    w1, w2 = 2 * np.pi * 2000, 2 * np.pi * 250
    num = 3e-10 * np.polymul([1, 2 * np.pi * 50], [1, 2 * 20 * w1, w1**2])
    den = np.polymul([1, 2 * np.pi * 3], [1, 2 * 0.1 * w2, w2**2])
    return ShapedNoise([(num, den)], _IEEJ_Q, 1.0, name="rotational vibration (IEEJ)", units="VCM input",
                       enters="vcm_input", source="IEEJ benchmark function_simulation.py (Atsumi 2022)")


def ieej_rro(seed: int = 0, rms_nm: float = 0.5, fundamental_hz: float = 120.0,
             n_harmonics: int = 209) -> RepeatableRunout:
    """Repeatable runout like the IEEJ benchmark's: flat over the spindle harmonics, ``rms_nm`` RMS.

    The benchmark reads a 420-sample-per-revolution record (``Data_RRO.txt`` x 0.5e-10 m, about
    0.5 nm RMS, spectrally flat over the harmonics of 120 Hz). That record is not copied here:
    this is a statistically similar drive of our own, equal amplitudes
    ``A = rms_nm sqrt(2/n_harmonics)`` and phases uniform in [0, 2pi) drawn from ``seed``;
    harmonics 1..209 of 120 Hz stay below the 25.2 kHz Nyquist frequency of ``Ts = 1/(120*420)``.
    """
    if isinstance(n_harmonics, bool) or not isinstance(n_harmonics, (int, np.integer)) or n_harmonics < 1:
        raise ValueError(f"n_harmonics must be a positive integer, got {n_harmonics!r}")
    r = _positive(rms_nm, "rms_nm")
    ph = as_generator(seed).uniform(0, 2 * np.pi, int(n_harmonics))
    amp = np.full(int(n_harmonics), r * np.sqrt(2.0 / n_harmonics))
    return RepeatableRunout(fundamental_hz, amp, ph, name="RRO (IEEJ-like)",
                            source="level and shape after the IEEJ benchmark RRO record (Atsumi 2022)")


def ieej_sensor_noise(track_pitch_nm: float = IEEJ_TRACK_PITCH_NM, fraction: float = 0.015,
                      Ts: float = TS_IEEJ) -> WhiteNoise:
    """Position-sensor (PES demodulation) noise: white, 1 sigma = ``fraction`` x track pitch at ``Ts``.

    The IEEJ benchmark has no sensor noise; this follows the NSS benchmark's rule (Hirata & Hara
    2007: 1.5 % of the track pitch, 1 sigma) applied to the IEEJ track pitch 52.7 nm: 0.79 nm at
    50.4 kHz. ``enters="sensor"``.
    """
    tp, fr = _positive(track_pitch_nm, "track_pitch_nm"), _positive(fraction, "fraction")
    return WhiteNoise.from_sigma(fr * tp, Ts, name="sensor noise (NSS rule)", enters="sensor",
                                 source="NSS benchmark v3.1 rule (Hirata & Hara 2007), IEEJ track pitch")


def chen_rro(N: int = 310, Ts: float = 40e-6, n_harmonics: int = 30, a1_nm: float = 8.0,
             decay: float = 1.0, seed: int = 0) -> RepeatableRunout:
    """RRO for the Chen–Tomizuka repetitive example: harmonics of ``1/(N Ts)`` (80.6 Hz for 310 x 40 us).

    ASSUMPTION on the levels: Chen & Tomizuka (Sec. V-B, Figs. 12-13) show measured RRO on a drive
    with ~100 nm track width, rejected below 1 kHz and partly up to 3 kHz; the record is not
    public. Amplitudes ``a1_nm / k^decay`` (k = 1..n_harmonics, 30 harmonics reach 2.4 kHz), random
    phases from ``seed``. The series is periodic with ``N`` samples at ``Ts``.
    """
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 2:
        raise ValueError(f"N must be an integer number of samples per revolution >= 2, got {N!r}")
    T = _check_Ts(Ts)
    if isinstance(n_harmonics, bool) or not isinstance(n_harmonics, (int, np.integer)) or n_harmonics < 1:
        raise ValueError(f"n_harmonics must be a positive integer, got {n_harmonics!r}")
    if n_harmonics >= N / 2:
        raise ValueError(f"n_harmonics must be below N/2 = {N / 2} (Nyquist)")
    k = np.arange(1, int(n_harmonics) + 1)
    amp = _positive(a1_nm, "a1_nm") / k ** float(decay)
    ph = as_generator(seed).uniform(0, 2 * np.pi, k.size)
    return RepeatableRunout(1.0 / (N * T), amp, ph, name="RRO (Chen-Tomizuka repetitive example)",
                            source="assumed levels; fundamental 1/(N Ts) of Chen & Tomizuka Sec. V-B")


def audio_vibration(peaks_hz=(1000.0, 2300.0), sigmas_nm=(4.0, 3.0), zetas=(0.08, 0.08)) -> ShapedNoise:
    """Audio-induced vibration: wide spectral peaks near 1 kHz and 2.3 kHz at the head (nm).

    Chen & Tomizuka (Sec. V, Fig. 10) report the error spectrum of a drive next to loudspeakers with
    strong, wide components around 1000 and 2300 Hz; the records are not public. Each peak is a
    band-pass resonance ``2 zeta w s / (s^2 + 2 zeta w s + w^2)`` (unit gain at ``w``, half-power
    width ``2 zeta f``, 160 Hz at 1 kHz for zeta = 0.08) times ``b / (2 zeta w)``, driven by unit
    white noise; ``b = sigma sqrt(4 zeta w)`` makes the peak's own standard deviation ``sigma``
    (the band-pass ``b s/(s^2 + 2 zeta w s + w^2)`` has squared H2 norm ``b^2 / (4 zeta w)``).
    ASSUMPTION: the levels 4 and 3 nm (1 sigma) make the audio vibration the dominant PES
    component, as in the paper's Fig. 10. ``enters="output"``.
    """
    p, s, z = (np.atleast_1d(np.asarray(x, dtype=float)) for x in (peaks_hz, sigmas_nm, zetas))
    if not (p.shape == s.shape == z.shape) or p.ndim != 1:
        raise ValueError("peaks_hz, sigmas_nm and zetas must be 1-D and of the same length")
    if np.any(p <= 0) or np.any(s < 0) or np.any(z <= 0) or not np.all(np.isfinite(np.r_[p, s, z])):
        raise ValueError("peaks_hz and zetas must be positive and sigmas_nm non-negative (finite)")
    secs = []
    for fk, sk, zk in zip(p, s, z):
        w = 2 * np.pi * fk
        b = sk * np.sqrt(4 * zk * w)  # \int_{-inf}^{inf} |H(j 2 pi f)|^2 df = b^2 / (4 zeta w)
        secs.append(([b, 0.0], [1.0, 2 * zk * w, w**2]))
    return ShapedNoise(secs, 1.0, 1.0, name="audio vibration", enters="output",
                       source="peaks after Chen & Tomizuka Fig. 10; levels assumed")


# ---------------------------------------------------------------------------------------------
# Bagherieh & Horowitz noise spectra (Fig. 5)
# ---------------------------------------------------------------------------------------------
def bagherieh_runout(sigma_nm: float = 100.0, corner_hz: float = 100.0, Ts: float = TS_IEEJ) -> RunoutSpectrum:
    """Run-out ``r`` of Bagherieh & Horowitz (Fig. 5): dominant, magnitude inversely related to frequency.

    ``psd = level / (1 + (f/corner_hz)^2)``, level such that the series at ``Ts`` has 1 sigma
    ``sigma_nm``. ASSUMPTION on the numbers (the paper prints only the plot, in units of 10 nm):
    100 nm and a 100 Hz corner leave roughly 40 nm (1 sigma) after a ~1 kHz single-stage VCM loop,
    the order of the milli-actuator stroke limits of the paper's Eq. (56) (38-44 nm), which is what
    makes those limits matter. This lumps RRO, NRRO and input noises, as the paper says Fig. 5
    does (W_v = W_m = 0).
    """
    return RunoutSpectrum.from_sigma(sigma_nm, corner_hz, Ts, name="run-out R (Bagherieh Fig. 5 shape)",
                                     source="shape: Bagherieh & Horowitz Fig. 5; levels assumed")


def bagherieh_noise(sigma_nm: float = 2.0, Ts: float = TS_IEEJ) -> WhiteNoise:
    """Measurement noise ``n`` of Bagherieh & Horowitz (Fig. 5): white, 1 sigma ``sigma_nm`` at ``Ts``.

    ASSUMPTION: 2 nm is the NSS rule (1.5 % of the track pitch, Hirata & Hara 2007) for a ~130 nm
    track, well below R as the paper's Fig. 5 shows. ``enters="sensor"``.
    """
    return WhiteNoise.from_sigma(sigma_nm, Ts, name="measurement noise N (Bagherieh Fig. 5 shape)",
                                 enters="sensor", source="NSS rule; level assumed")


def bagherieh_spectra(freq_hz: ArrayLike, Ts: float = TS_IEEJ, runout: RunoutSpectrum | None = None,
                      noise: WhiteNoise | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Magnitudes ``|R(e^{jw})|``, ``|N(e^{jw})|`` on ``freq_hz``, **in units of 10 nm** (the paper's units).

    Bagherieh & Horowitz (Sec. V-B2) model each disturbance as unit-variance discrete white noise
    through a filter, so ``var = (1/pi) \\int_0^pi |R|^2 dw``; with ``w = 2 pi f Ts`` this equals
    ``\\int_0^{1/(2Ts)} psd df`` when ``|R(f)| = sqrt(psd(f) / (2 Ts)) / 10`` (psd in nm²/Hz).
    ``hddlib.frequency.h2_norm_grid(R, freq_hz, Ts)`` then returns the 1 sigma in 10 nm.
    Raises ``ValueError`` for a grid at or above Nyquist.
    """
    T = _check_Ts(Ts)
    f = check_grid(freq_hz, Ts=T, name="freq_hz")
    r = bagherieh_runout(Ts=T) if runout is None else runout
    n = bagherieh_noise(Ts=T) if noise is None else noise
    R = np.sqrt(r.psd(f) / (2 * T)) / 10.0
    N = np.sqrt(n.psd(f) / (2 * T)) / 10.0
    return R, N
