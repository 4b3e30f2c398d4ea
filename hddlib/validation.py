"""Argument checks shared by every public entry point of ``hddlib``.

One small place for the checks that every module needs, so that bad input fails the same way
everywhere: at the entry point, with a ``TypeError`` (wrong kind of object) or ``ValueError``
(right kind, wrong value) that names the argument, says what was received and how to fix it.

Each ``check_*`` function returns the validated value in canonical form (a ``float``, an
``int``, a ``numpy`` array of the right dtype, a ``numpy.random.Generator``), so a caller writes
``Ts = check_Ts(Ts)`` and uses the result.

Examples
--------
>>> from hddlib.validation import check_Ts, check_int, check_grid
>>> check_Ts(1e-4)
0.0001
>>> check_Ts(True)
Traceback (most recent call last):
...
TypeError: Ts must be a positive sampling time in seconds (a real number), got True (bool)
>>> check_int(3.0, "order", min_value=1)
3
>>> check_grid([10.0, 20.0, 30.0], Ts=1e-3).tolist()
[10.0, 20.0, 30.0]
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from typing import TypeAlias

    #: What :func:`as_generator` accepts as a seed: an integer ``>= 0``, a ``numpy.random.SeedSequence`` or a
    #: ``numpy.random.Generator`` (``None`` where a function allows it).
    SeedLike: TypeAlias = int | np.integer | np.random.SeedSequence | np.random.Generator

_T = TypeVar("_T")

__all__ = [
    "describe",
    "check_Ts",
    "check_real",
    "check_positive",
    "check_int",
    "check_choice",
    "check_grid",
    "check_real_array",
    "check_complex_array",
    "check_frf",
    "check_coherence",
    "check_weights",
    "as_generator",
    "as_seed_sequence",
    "is_level",
    "is_time_series",
]


def describe(x: Any) -> str:
    """Short description of a received value for error messages: its repr (clipped) and type."""
    if isinstance(x, np.ndarray):
        return f"array of shape {x.shape} and dtype {x.dtype}"
    if isinstance(x, (list, tuple)) and len(x) > 6:
        return f"{type(x).__name__} of length {len(x)}"
    r = repr(x)
    if len(r) > 60:
        r = r[:57] + "..."
    return f"{r} ({type(x).__name__})"


def _is_real_scalar(x: Any) -> bool:
    if isinstance(x, (bool, np.bool_)):
        return False
    if isinstance(x, np.ndarray):
        return x.ndim == 0 and x.dtype.kind in "iuf"
    return isinstance(x, numbers.Real)


# ---------------------------------------------------------------------------------------------
# scalars
# ---------------------------------------------------------------------------------------------
def check_real(x: float | None, name: str, *, lo: float | None = None, hi: float | None = None,
               lo_open: bool = False, hi_open: bool = False, finite: bool = True,
               unit: str = "", none_ok: bool = False) -> float | None:
    """A real number (``bool`` and complex rejected) within ``[lo, hi]`` (ends open on request).

    Returns it as a ``float`` (``None`` passes through when ``none_ok``). ``TypeError`` for a
    non-number, ``ValueError`` for NaN, an infinity (unless ``finite=False``) or out of range.
    """
    if x is None and none_ok:
        return None
    u = f" {unit}" if unit else ""
    if not _is_real_scalar(x):
        raise TypeError(f"{name} must be a real number{u}, got {describe(x)}")
    v = float(x)
    if np.isnan(v) or (finite and not np.isfinite(v)):
        raise ValueError(f"{name} must be a finite number{u}, got {x!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        op = ">" if lo_open else ">="
        raise ValueError(f"{name} must be {op} {lo:g}{u}, got {x!r}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        op = "<" if hi_open else "<="
        raise ValueError(f"{name} must be {op} {hi:g}{u}, got {x!r}")
    return v


def check_positive(x: float | None, name: str, unit: str = "", *, none_ok: bool = False) -> float | None:
    """A finite real number ``> 0`` (see :func:`check_real`)."""
    return check_real(x, name, lo=0.0, lo_open=True, unit=unit, none_ok=none_ok)


def check_Ts(Ts: float, name: str = "Ts") -> float:
    """A sampling time in seconds: a finite real number ``> 0`` (``True`` is not 1 s).

    Raises
    ------
    TypeError
        For a non-number (``None``, a string, ``True``/``False``, a complex number).
    ValueError
        For NaN, an infinity, zero or a negative value.
    """
    if not _is_real_scalar(Ts):
        raise TypeError(f"{name} must be a positive sampling time in seconds (a real number), "
                        f"got {describe(Ts)}")
    T = float(Ts)
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"{name} must be a positive, finite sampling time in seconds, got {Ts!r}")
    return T


def check_int(n: int | float | None, name: str, *, min_value: int | None = None, max_value: int | None = None,
              none_ok: bool = False) -> int | None:
    """An integer (an integral float such as ``3.0`` is accepted; ``bool``, NaN, ``2.5`` are not).

    Returns an ``int`` within ``[min_value, max_value]``; ``TypeError`` for a non-number or
    ``None`` (unless ``none_ok``), ``ValueError`` for a non-integral value or out of range.
    """
    if n is None and none_ok:
        return None
    if not _is_real_scalar(n):
        raise TypeError(f"{name} must be an integer, got {describe(n)}")
    v = float(n)
    if not np.isfinite(v) or v != np.floor(v):
        raise ValueError(f"{name} must be an integer, got {n!r}")
    i = int(n)
    if min_value is not None and i < min_value:
        raise ValueError(f"{name} must be an integer >= {min_value}, got {n!r}")
    if max_value is not None and i > max_value:
        raise ValueError(f"{name} must be an integer <= {max_value}, got {n!r}")
    return i


def check_choice(x: _T, name: str, choices: Sequence[_T]) -> _T:
    """``x`` must be one of ``choices`` (compared with ``==``; strings are case-sensitive)."""
    try:
        ok = any(isinstance(x, type(c)) and not isinstance(x, (bool, np.bool_)) and x == c for c in choices)
    except Exception:  # noqa: BLE001 - an array compared with a string, etc.
        ok = False
    if not ok:
        raise ValueError(f"{name} must be one of {', '.join(repr(c) for c in choices)}, got {describe(x)}")
    return x


# ---------------------------------------------------------------------------------------------
# arrays
# ---------------------------------------------------------------------------------------------
def _as_array(x: ArrayLike, name: str, kind: str) -> np.ndarray:
    if x is None:
        raise TypeError(f"{name} must be an array of {kind} numbers, got None")
    if isinstance(x, (str, bytes, dict, set)):
        raise TypeError(f"{name} must be an array of {kind} numbers, got {describe(x)}")
    try:
        a = np.asarray(x)
    except Exception as exc:  # noqa: BLE001 - ragged lists etc.
        raise TypeError(f"{name} must be an array of {kind} numbers, got {describe(x)} ({exc})") from None
    if a.dtype.kind not in "biufc":
        raise TypeError(f"{name} must be an array of {kind} numbers, got dtype {a.dtype}")
    return a


def _first_bad(a: np.ndarray) -> str:
    """``"index i"`` (1-D) or ``"index (i, j, ...)"`` of the first non-finite entry of ``a``."""
    at = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
    return f"index {at[0]}" if len(at) == 1 else f"index {at}" if at else "the scalar"


def _check_shape(a: np.ndarray, name: str, ndim=None, shape=None) -> None:
    if ndim is not None:
        nds = (ndim,) if isinstance(ndim, int) else tuple(ndim)
        if a.ndim not in nds:
            raise ValueError(f"{name} must have {' or '.join(map(str, nds))} dimension(s), got shape {a.shape}")
    if shape is not None:
        if len(shape) != a.ndim or any(s is not None and s != t for s, t in zip(shape, a.shape)):
            want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
            raise ValueError(f"{name} must have shape {want}, got {a.shape}")


def check_real_array(x: ArrayLike, name: str, *, ndim=None, shape=None, finite: bool = True,
                     positive: bool = False, nonneg: bool = False, nonempty: bool = True,
                     unit: str = "") -> np.ndarray:
    """A real float array: ``TypeError`` for complex or non-numeric data, ``ValueError`` for a
    wrong ``ndim``/``shape`` (``None`` entries in ``shape`` are free), an empty array, NaN/inf
    (``finite``), values ``<= 0`` (``positive``) or ``< 0`` (``nonneg``)."""
    a = _as_array(x, name, "real")
    if a.dtype.kind == "c":
        if np.any(a.imag != 0):
            raise TypeError(f"{name} must be real, got complex values; pass abs(x) or x.real explicitly")
        a = a.real
    if a.dtype.kind == "b":
        raise TypeError(f"{name} must be an array of real numbers, got booleans")
    a = a.astype(float)
    _check_shape(a, name, ndim, shape)
    if nonempty and a.size == 0:
        raise ValueError(f"{name} must not be empty")
    u = f" ({unit})" if unit else ""
    if finite and not np.all(np.isfinite(a)):
        bad = int(np.sum(~np.isfinite(a)))
        raise ValueError(f"{name}{u} contains {bad} non-finite value(s) (NaN/inf), the first at "
                         f"{_first_bad(a)}; clean or drop them")
    if positive and np.any(a <= 0):
        raise ValueError(f"{name}{u} must be strictly positive, got min {np.nanmin(a):.3g}")
    if nonneg and np.any(a < 0):
        raise ValueError(f"{name}{u} must be non-negative, got min {np.nanmin(a):.3g}")
    return a


def check_complex_array(x: ArrayLike, name: str, *, ndim=None, shape=None, finite: bool = True,
                        require_complex: bool = False, nonzero: bool = False,
                        nonempty: bool = True) -> np.ndarray:
    """A complex array (frequency-response values).

    ``require_complex``: real input is rejected with a ``TypeError`` -- magnitudes passed where
    complex FRF data are needed lose the phase, and every result computed from them is wrong.
    ``nonzero``: exact zeros rejected (relative errors undefined there).
    """
    a = _as_array(x, name, "complex")
    if a.dtype.kind == "b":
        raise TypeError(f"{name} must be an array of complex numbers, got booleans")
    if require_complex and a.dtype.kind != "c":
        raise TypeError(
            f"{name} must be complex frequency-response data (magnitude and phase), got real dtype "
            f"{a.dtype}; pass the complex FRF, not its magnitude"
        )
    a = a.astype(complex)
    _check_shape(a, name, ndim, shape)
    if nonempty and a.size == 0:
        raise ValueError(f"{name} must not be empty")
    if finite and not np.all(np.isfinite(a)):
        bad = int(np.sum(~np.isfinite(a)))
        raise ValueError(f"{name} contains {bad} non-finite value(s) (NaN/inf), the first at {_first_bad(a)}; "
                         "drop or re-measure those points")
    if nonzero and np.any(a == 0):
        raise ValueError(f"{name} contains exact zeros; the relative error is undefined there")
    return a


def check_grid(freq_hz: ArrayLike, Ts: float | None = None, name: str = "freq_hz", *,
               positive: bool = False, sorted_grid: bool = True, min_size: int = 1) -> np.ndarray:
    """A frequency grid in Hz: 1-D, finite, ``>= 0`` (``> 0`` with ``positive``), strictly
    increasing (or only unique with ``sorted_grid=False``), at least ``min_size`` points, and for
    ``Ts`` given strictly below the Nyquist frequency ``1/(2 Ts)``. Returns a float array.
    """
    f = check_real_array(freq_hz, name, nonempty=False)
    if f.ndim != 1 or f.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array of frequencies in Hz, got shape {f.shape}")
    if f.size < min_size:
        raise ValueError(f"{name} must have at least {min_size} frequencies, got {f.size}")
    if positive and np.any(f <= 0):
        raise ValueError(f"{name} contains frequencies <= 0 Hz; pass frequencies > 0 Hz")
    if np.any(f < 0):
        raise ValueError(f"{name} contains negative frequencies; pass frequencies >= 0 Hz")
    if sorted_grid:
        if f.size > 1 and np.any(np.diff(f) <= 0):
            raise ValueError(f"{name} must be strictly increasing; sort it and drop duplicates")
    elif np.unique(f).size != f.size:
        raise ValueError(f"{name} has repeated frequencies; drop the duplicates")
    if Ts is not None:
        Ts = check_Ts(Ts)
        nyq = 0.5 / Ts
        if np.max(f) >= nyq:
            raise ValueError(
                f"{name} reaches {np.max(f):.6g} Hz, at or above the Nyquist frequency {nyq:.6g} Hz "
                f"of Ts={Ts:.6g} s; keep every frequency below 1/(2 Ts)"
            )
    return f


def check_frf(freq_hz: ArrayLike, G: ArrayLike, Ts: float | None = None, name: str = "frf", *,
              layout: str = "population", nonzero: bool = False, require_complex: bool = True,
              sorted_grid: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Frequency-response data on a grid: the one FRF check of ``hddlib``.

    Parameters
    ----------
    freq_hz : array_like
        Grid in Hz, checked by :func:`check_grid` (below Nyquist when ``Ts`` is given).
    G : array_like
        Complex FRF values, last axis frequency (``len(freq_hz)`` points).
    Ts : float, optional
        Sampling time in s.
    name : str
        Name of ``G`` in error messages.
    layout : {"single", "population", "miso"}
        Shape of the result: ``"single"`` ``(F,)``; ``"population"`` ``(l, F)`` (a ``(F,)`` input
        becomes one unit); ``"miso"`` ``(l, n_in, F)`` (``(F,)`` and ``(l, F)`` are promoted).
    nonzero : bool
        Reject exact zeros (needed by relative errors).
    require_complex : bool
        Reject real input (magnitudes instead of complex data) with a ``TypeError``.
    sorted_grid : bool
        ``False`` accepts an unsorted grid of unique frequencies.

    Returns
    -------
    freq_hz : ndarray
        The grid as a float array ``(F,)``.
    G : ndarray
        The complex values in the requested ``layout``.

    Raises
    ------
    TypeError
        Non-numeric or (with ``require_complex``) real data.
    ValueError
        A bad grid, a last axis that is not ``len(freq_hz)``, non-finite values, zeros.
    """
    check_choice(layout, "layout", ("single", "population", "miso"))
    f = check_grid(freq_hz, Ts=Ts, sorted_grid=sorted_grid)
    A = check_complex_array(G, name, require_complex=require_complex, finite=False, nonempty=False)
    shapes = {"single": "(n_freq,)", "population": "(n_freq,) or (n_units, n_freq)",
              "miso": "(n_freq,), (l, n_freq) or (l, n_in, n_freq)"}[layout]
    max_nd = {"single": 1, "population": 2, "miso": 3}[layout]
    if A.ndim == 0 or A.ndim > max_nd or A.shape[-1] != f.size:
        raise ValueError(
            f"{name} must have shape {shapes} with n_freq = len(freq_hz) = {f.size}, got {A.shape}; "
            "measure every unit on the same grid"
        )
    if A.size == 0:
        raise ValueError(f"{name} is empty")
    if layout == "population":
        A = np.atleast_2d(A)
    elif layout == "miso":
        A = A[None, None, :] if A.ndim == 1 else (A[:, None, :] if A.ndim == 2 else A)
    if not np.all(np.isfinite(A)):
        bad = int(np.sum(~np.isfinite(A)))
        k = int(np.argwhere(~np.isfinite(A))[0][-1])
        raise ValueError(f"{name} contains {bad} non-finite value(s) (NaN/inf), the first at "
                         f"{_first_bad(A)} ({f[k]:.6g} Hz); drop those frequencies or re-measure")
    if nonzero and np.any(A == 0):
        raise ValueError(f"{name} contains exact zeros; the relative error is undefined there")
    return f, A


def check_coherence(c: ArrayLike, shape, name: str = "coherence") -> np.ndarray:
    """Magnitude-squared coherence: real, of the given shape, every value in ``[0, 1]``."""
    a = check_real_array(c, name, shape=shape, nonempty=False)
    if np.any((a < 0) | (a > 1)):
        raise ValueError(f"{name} must lie in [0, 1] (magnitude-squared coherence), got values in "
                         f"[{a.min():.3g}, {a.max():.3g}]")
    return a


def check_weights(w: ArrayLike, name: str, n: int) -> np.ndarray:
    """``n`` finite, non-negative real weights (quadrature or fit weights) with a positive sum."""
    a = check_real_array(w, name, shape=(n,), nonneg=True)
    if not np.sum(a) > 0:
        raise ValueError(f"{name} must not be all zero")
    return a


# ---------------------------------------------------------------------------------------------
# randomness
# ---------------------------------------------------------------------------------------------
_SEED_HELP = ("pass an integer >= 0, a numpy.random.SeedSequence or a numpy.random.Generator "
              "(numpy.random.default_rng(seed))")


def as_seed_sequence(seed: int | np.integer | np.random.SeedSequence | None, name: str = "seed", *,
                     allow_none: bool = False) -> np.random.SeedSequence:
    """A ``numpy.random.SeedSequence`` from an int ``>= 0`` or a ``SeedSequence``.

    ``None`` (fresh OS entropy, not reproducible) only with ``allow_none``.
    """
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if seed is None:
        if allow_none:
            return np.random.SeedSequence()
        raise TypeError(f"{name}=None would draw fresh entropy and not be reproducible; {_SEED_HELP}")
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (numbers.Integral,)):
        raise TypeError(f"{name} must be an integer seed, got {describe(seed)}; {_SEED_HELP}")
    if int(seed) < 0:
        raise ValueError(f"{name} must be >= 0, got {seed!r}; {_SEED_HELP}")
    return np.random.SeedSequence(int(seed))


def as_generator(seed: SeedLike | None, name: str = "seed", *,
                 allow_none: bool = False) -> np.random.Generator:
    """A ``numpy.random.Generator`` from an int ``>= 0``, a ``SeedSequence`` or a ``Generator``
    (returned as is, so the caller's stream advances).

    ``None`` is accepted only with ``allow_none`` (where a function documents that it is not
    reproducible). ``TypeError`` for a float, a string, a ``bool``; ``ValueError`` for a
    negative integer.

    Examples
    --------
    >>> from hddlib.validation import as_generator
    >>> float(as_generator(0).standard_normal()) == float(as_generator(0).standard_normal())
    True
    >>> as_generator(1.5)
    Traceback (most recent call last):
    ...
    TypeError: seed must be an integer seed, got 1.5 (float); pass an integer >= 0, a numpy.random.SeedSequence or a numpy.random.Generator (numpy.random.default_rng(seed))
    """
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(as_seed_sequence(seed, name, allow_none=allow_none))


# ---------------------------------------------------------------------------------------------
# signals: a level or a time series?
# ---------------------------------------------------------------------------------------------
def is_level(x: Any) -> bool:
    """``True`` for a single real number (a noise level / standard deviation)."""
    return _is_real_scalar(x)


def is_time_series(x: Any) -> bool:
    """``True`` for an ndarray with ``ndim >= 1`` or a list/tuple whose elements are all real
    numbers: such a sequence is a time series, never a list of noise levels."""
    if isinstance(x, np.ndarray):
        return x.ndim >= 1
    if isinstance(x, (list, tuple)) and len(x) > 0:
        return all(_is_real_scalar(v) for v in x)
    return False
