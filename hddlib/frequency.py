"""Frequency grids, FRF containers and frequency-response evaluation.

Conventions used across ``hddlib`` (see the book's introduction):

* frequencies at the public surface are in **Hz**; angular frequency only inside functions;
* a discrete-time object always carries its sampling time ``Ts`` in seconds;
* FRF arrays are complex ``numpy`` arrays whose **last axis is frequency**.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import control
import numpy as np
from numpy.typing import ArrayLike

from . import lti as _lti
from .config import with_blas_threads
from .validation import check_complex_array, check_frf, check_grid, check_int, check_real, check_Ts, describe

if TYPE_CHECKING:
    from typing import TypeAlias

    #: FRF data as one object (:func:`as_frf_data`): an :class:`FRFData`, a SISO python-control FRD or a
    #: list of FRDs on one grid (a population).
    FRFObject: TypeAlias = "FRFData | control.FrequencyResponseData | Sequence[control.FrequencyResponseData]"

__all__ = [
    "FRFData",
    "as_frf_data",
    "linear_grid",
    "log_grid",
    "evaluate",
    "check_grid",
    "check_Ts",
    "check_population",
    "db",
    "hinf_norm_grid",
    "h2_norm_grid",
]


def db(x: ArrayLike) -> np.ndarray:
    """Magnitude in decibels, ``20 log10 |x|`` (zeros map to ``-inf`` without a warning)."""
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(np.abs(np.asarray(x)))


def _grid_ends(f_min: float, f_max: float, positive: bool) -> tuple[float, float]:
    lo = check_real(f_min, "f_min", lo=0.0, lo_open=positive, unit="Hz")
    hi = check_real(f_max, "f_max", lo=0.0, lo_open=True, unit="Hz")
    if not lo < hi:
        raise ValueError(f"need f_min < f_max, got f_min={f_min!r}, f_max={f_max!r} (Hz)")
    return lo, hi


#: The most lines a grid function builds (``n`` above it is refused before any memory is taken): ten
#: million lines is far beyond any measurement and 160 MB per complex response.
MAX_GRID_LINES = 10_000_000


def linear_grid(f_min: float, f_max: float, n: int) -> np.ndarray:
    """``n`` linearly spaced frequencies from ``f_min`` to ``f_max`` Hz (inclusive).

    Raises ``TypeError``/``ValueError`` unless ``0 <= f_min < f_max`` are finite and ``n`` is an
    integer ``>= 1``.

    Examples
    --------
    >>> linear_grid(0.0, 100.0, 3).tolist()
    [0.0, 50.0, 100.0]
    """
    lo, hi = _grid_ends(f_min, f_max, positive=False)
    return np.linspace(lo, hi, check_int(n, "n", min_value=1, max_value=MAX_GRID_LINES))


def log_grid(f_min: float, f_max: float, n: int) -> np.ndarray:
    """``n`` logarithmically spaced frequencies from ``f_min`` to ``f_max`` Hz (inclusive).

    Raises ``TypeError``/``ValueError`` unless ``0 < f_min < f_max`` are finite and ``n`` is an
    integer ``>= 1``.

    Examples
    --------
    >>> log_grid(10.0, 1000.0, 3).tolist()
    [10.0, 100.0, 1000.0]
    """
    lo, hi = _grid_ends(f_min, f_max, positive=True)
    return np.geomspace(lo, hi, check_int(n, "n", min_value=1, max_value=MAX_GRID_LINES))


#: The pole test of :func:`evaluate`, the one of :func:`hddlib.lti.freqresp` (see
#: :data:`hddlib.lti.POLE_RTOL`): a grid point ``p`` is a pole of ``A`` when ``|p - lambda| <=
#: POLE_RTOL max(|p|, |lambda|) + 16 eps ||A||`` (balanced ``A``) for a computed eigenvalue or the
#: mean of a cluster of them (a rigid-body double pole at ``z = 1``).
POLE_RTOL: float = _lti.POLE_RTOL


@with_blas_threads
def _ss_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                 pts: np.ndarray, chunk: int = 4096, pole_hits: bool = False):
    """``C (p I - A)^-1 B + D`` at every point ``p`` (shape ``(n_out, n_in, n_points)``): the
    evaluator of :func:`hddlib.lti.freqresp` on bare matrices, for callers that hold ``A, B, C, D``
    and their own points (``hddlib.datadriven.single_stage``). Kept as a thin wrapper; new code
    calls :func:`hddlib.lti.freqresp` or :func:`evaluate`.

    With ``pole_hits=True`` returns ``(response, hit)``: ``hit`` (bool, one per point) marks the
    points that are poles to working accuracy (:data:`POLE_RTOL`) or where the response is not
    finite. The response itself is the same either way.
    """
    A, B, C, D = (np.asarray(m, dtype=float) for m in (A, B, C, D))
    ev = _lti._SSEval(_lti._Sys(A, B, C, D, 0.0), refine=2)
    pts = np.asarray(pts, dtype=complex)
    out = ev(pts, max(1, int(chunk)))
    if not pole_hits:
        return out
    hit = ev.pole_mask(pts) | ~np.all(np.isfinite(out), axis=(0, 1))
    return out, hit


@with_blas_threads  # as lti.freqresp: the same bits whatever the machine's BLAS thread setting
def evaluate(sys: control.LTI, freq_hz: ArrayLike) -> np.ndarray:
    """Frequency response of a python-control LTI system on a grid in Hz.

    :func:`hddlib.lti.freqresp` on a checked grid (the evaluation is the same, to the bit): the
    grid must be strictly increasing and, for a discrete system, below Nyquist, as every FRF
    container of the package requires; an improper transfer function is evaluated (as
    python-control does), where ``freqresp`` refuses it.

    Parameters
    ----------
    sys : control.LTI
        ``StateSpace`` or ``TransferFunction``; a discrete system must carry a numeric sampling
        time (``dt = None``, python-control's "any timebase", is evaluated as continuous).
    freq_hz : array_like
        Strictly increasing frequencies in Hz, ``>= 0``, below the Nyquist frequency
        ``1/(2 Ts)`` for a discrete system.

    Returns
    -------
    numpy.ndarray
        Complex, ``(n_freq,)`` for a SISO system and ``(n_out, n_in, n_freq)`` otherwise.
        Continuous systems are evaluated at ``s = j 2 pi f``, discrete ones at
        ``z = exp(j 2 pi f Ts)``.

    Raises
    ------
    TypeError
        ``sys`` is not a python-control ``StateSpace`` or ``TransferFunction`` (frequency-response
        data is not a model).
    ValueError
        A bad grid, a frequency at or above Nyquist, ``dt=True``, non-finite system
        matrices or coefficients, or a grid frequency that is a pole of ``sys``
        (to working accuracy for a state-space model, see :data:`POLE_RTOL`; where the
        denominator vanishes to rounding for a transfer function): the message names the
        frequency.

    Notes
    -----
    State-space models: ``[[A, B], [C, 0]]`` is balanced (a diagonal similarity by powers of
    two, exact), ``A`` is put in complex **Schur** form once, and every frequency costs one
    triangular solve (vectorised over the grid) and two steps of iterative refinement, so badly
    scaled models (cond(A) ~ 1e22, e.g. a VCM in tracks/A with a Pade delay) are evaluated to
    near machine accuracy instead of only warning. Transfer functions: Horner's rule on their
    own coefficients, as python-control evaluates them. See :func:`hddlib.lti.freqresp`.

    Examples
    --------
    >>> import control
    >>> G = control.ss(-1.0, 1.0, 1.0, 0.0)           # 1/(s + 1)
    >>> H = evaluate(G, [0.0])
    >>> float(abs(H[0]))
    1.0
    """
    if not isinstance(sys, control.LTI):
        raise TypeError(f"sys must be a python-control LTI system, got {type(sys).__name__}")
    Ts = sys.dt if control.isdtime(sys, strict=True) else None
    if Ts is True:
        raise ValueError("sys has an unspecified sampling time (dt=True); give it a numeric Ts")
    f = check_grid(freq_hz, Ts=Ts)
    out = _lti._response(_lti._parse(sys, None, timebase_none=0.0, evaluate_only=True), f)
    return out[0, 0] if out.shape[:2] == (1, 1) else out


def check_population(freq_hz: ArrayLike | FRFObject, frf: ArrayLike | None = None, Ts: float | None = None,
                     name: str = "frf", *,
                     miso: bool = False, nonzero: bool = True,
                     sorted_grid: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """A population of measured FRFs on one grid: the one population check of ``hddlib``.

    The canonical layout is ``(n_units, n_freq)``: one row per unit (drive, plant), frequency on
    the last axis, as ``FRFData.response`` and the readers of :mod:`hddlib.io` hold it. With
    ``miso=True`` the population has an input axis, ``(n_units, n_in, n_freq)`` (the MISO plants
    of the data-driven designs). The check itself is :func:`hddlib.validation.check_frf`.
    ``hddlib.overbound.check_population`` is this function (a re-export);
    :func:`hddlib.datadriven.factorizations.check_population` calls it with ``miso=True``.

    Parameters
    ----------
    freq_hz : array_like, FRFData or control.FrequencyResponseData
        The grid in Hz (:func:`hddlib.validation.check_grid`; below Nyquist when ``Ts`` is given).
        An :class:`FRFData`, a SISO ``control.FrequencyResponseData`` or a list of them (one per
        unit, :func:`as_frf_data`) is accepted here instead, with ``frf`` and ``Ts`` left out.
    frf : array_like
        Complex values, last axis ``len(freq_hz)``: ``(n_freq,)`` is one unit; ``(n_units,
        n_freq)``; with ``miso`` also ``(n_units, n_in, n_freq)``.
    Ts : float, optional
        Sampling time in s.
    name : str
        Name of ``frf`` in error messages.
    miso : bool
        Return ``(n_units, n_in, n_freq)`` (``(n_freq,)`` and ``(n_units, n_freq)`` get one input)
        instead of ``(n_units, n_freq)``.
    nonzero : bool
        Reject exact zeros (the relative errors of :mod:`hddlib.overbound` are undefined there).
    sorted_grid : bool
        ``False`` accepts an unsorted grid of unique frequencies (a design grid may append
        stability-only lines after the band).

    Returns
    -------
    freq_hz : ndarray
        The grid, float ``(n_freq,)``.
    frf : ndarray
        The complex population in the layout above.

    Raises
    ------
    TypeError
        Non-numeric or real (magnitude-only) data: pass the complex FRF.
    ValueError
        A bad grid, a last axis that is not ``len(freq_hz)`` (measure every unit on the same
        grid), non-finite values (named by position and frequency), or, with ``nonzero``, zeros.

    Examples
    --------
    >>> f, F = check_population([10.0, 20.0], [1 + 1j, 2 - 1j])
    >>> F.shape
    (1, 2)
    >>> check_population([10.0, 20.0], [[1j, 2j]], miso=True)[1].shape
    (1, 1, 2)
    """
    freq_hz, frf, Ts = _frf_args(freq_hz, frf, Ts, name="freq_hz", response_name=name)
    return check_frf(freq_hz, frf, Ts, name, layout="miso" if miso else "population", nonzero=nonzero,
                     sorted_grid=sorted_grid)


@dataclass(frozen=True)
class FRFData:
    """Frequency-response data with its provenance.

    Attributes
    ----------
    freq_hz : (n_freq,) array, strictly increasing, Hz.
    response : complex array, ``(n_freq,)`` for one unit or ``(n_units, n_freq)`` for a population.
    Ts : sampling time of the experiment in seconds (``None`` for analytic, continuous data).
    coherence : real array shaped like ``response`` (0..1) or ``None``.
    meta : free-form metadata: excitation, averages, seed, units, ...
    """

    freq_hz: np.ndarray
    response: np.ndarray
    Ts: float | None = None
    coherence: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        Ts = None if self.Ts is None else check_Ts(self.Ts)
        f = check_grid(self.freq_hz, Ts=Ts)
        r = check_complex_array(self.response, "response", finite=False)
        if r.ndim not in (1, 2) or r.shape[-1] != f.size:
            raise ValueError(
                f"response must have shape (n_freq,) or (n_units, n_freq) with n_freq={f.size}, "
                f"got {r.shape}"
            )
        if not np.all(np.isfinite(r)):
            at = np.argwhere(~np.isfinite(r))[0]
            where = (f"unit {at[0]}, index {at[1]}" if r.ndim == 2 else f"index {at[0]}") + f" ({f[at[-1]]:.6g} Hz)"
            raise ValueError(f"response contains non-finite values (NaN/inf), the first at {where}; drop or "
                             "re-measure those points")
        if self.coherence is not None:
            from .validation import check_coherence

            object.__setattr__(self, "coherence", check_coherence(self.coherence, r.shape))
        if not isinstance(self.meta, dict):
            raise TypeError(f"meta must be a dict, got {type(self.meta).__name__}")
        object.__setattr__(self, "Ts", Ts)
        object.__setattr__(self, "freq_hz", f)
        object.__setattr__(self, "response", r)

    @property
    def n_units(self) -> int:
        return 1 if self.response.ndim == 1 else self.response.shape[0]

    def unit(self, i: int) -> FRFData:
        """The ``i``-th unit of a population as single-unit ``FRFData``.

        ``i`` is an integer in ``0 .. n_units - 1`` (``TypeError`` for another type, ``IndexError``
        out of range: a negative index would silently name another unit in ``meta["unit"]``)."""
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
            raise TypeError(f"i must be an integer unit index, got {i!r} ({type(i).__name__})")
        if not 0 <= int(i) < self.n_units:
            raise IndexError(f"unit index i={int(i)} out of range: this FRFData holds {self.n_units} unit(s), "
                             f"0 .. {self.n_units - 1}")
        i = int(i)
        if self.response.ndim == 1:
            return self
        coh = None if self.coherence is None else self.coherence[i]
        return FRFData(self.freq_hz, self.response[i], self.Ts, coh, dict(self.meta, unit=i))

    def to_frd(self, i: int = 0, name: str | None = None) -> control.FrequencyResponseData:
        """``control.FrequencyResponseData`` of unit ``i`` (angular frequency in rad/s).

        The one conversion to python-control: :func:`hddlib.io.to_frd` calls it for every unit.
        ``dt`` is ``Ts`` (continuous time, python-control's ``dt = 0``, when ``Ts`` is ``None``);
        ``name`` names the FRD (python-control's generic ``sys[k]`` when ``None``). ``i`` as in
        :meth:`unit`."""
        r = self.unit(i).response
        kw = {"dt": self.Ts} if self.Ts else {}
        if name is not None:
            kw["name"] = name
        return control.FrequencyResponseData(r, 2 * np.pi * self.freq_hz, **kw)


def _is_sampled(dt: float | bool | None) -> bool:
    """``True`` for a python-control ``dt`` that states a sampling time (a number ``> 0``)."""
    return not isinstance(dt, (bool, np.bool_)) and dt is not None and float(dt) > 0


def _is_frf_input(x: ArrayLike | FRFObject) -> bool:
    """``True`` for what :func:`as_frf_data` takes in place of a grid: an :class:`FRFData`, a
    ``control.FrequencyResponseData`` or a non-empty list or tuple of them (and nothing else)."""
    if isinstance(x, (FRFData, control.FrequencyResponseData)):
        return True
    return (isinstance(x, (list, tuple)) and len(x) > 0
            and all(isinstance(d, control.FrequencyResponseData) for d in x))


def _from_frds(data: control.FrequencyResponseData | Sequence[control.FrequencyResponseData], Ts: float | None,
               name: str) -> FRFData:
    """:class:`FRFData` of one SISO FRD (response ``(n_freq,)``) or a list of them on one grid
    (``(n_units, n_freq)``): the inverse of :meth:`FRFData.to_frd`, with the arithmetic of
    :func:`hddlib.io.from_frd` (``freq_hz = omega / (2 pi)``, lines sorted by frequency)."""
    many = isinstance(data, (list, tuple))
    items = list(data) if many else [data]
    label = (lambda j: f"{name}[{j}]") if many else (lambda j: name)
    R, names, w0, dts, unsampled = [], [], None, [], []
    for j, d in enumerate(items):
        if not isinstance(d, control.FrequencyResponseData):
            raise TypeError(f"{label(j)} must be control.FrequencyResponseData, got {describe(d)}")
        if d.ninputs != 1 or d.noutputs != 1:
            raise ValueError(f"{label(j)} is a {d.noutputs}x{d.ninputs} FRD; pass SISO FRDs, one per unit "
                             "(a list of them on one grid for a population)")
        w = np.asarray(d.omega, float)
        if w0 is None:
            w0 = w
        elif w.shape != w0.shape or not np.allclose(w, w0, rtol=1e-12, atol=0):
            raise ValueError(f"{label(j)} has another frequency grid than {label(0)}; measure every unit on one grid")
        R.append(np.asarray(d.frdata).reshape(-1))
        names.append(str(d.name))
        (dts if _is_sampled(d.dt) else unsampled).append((j, d.dt))
    if dts and unsampled:
        raise ValueError(f"{label(dts[0][0])} is sampled (dt={dts[0][1]!r} s) but {label(unsampled[0][0])} has "
                         f"dt={unsampled[0][1]!r}: give every FRD of one population the same sampling time")
    if dts:
        T0 = float(dts[0][1])
        for j, dt in dts[1:]:
            if not np.isclose(float(dt), T0, rtol=1e-9, atol=0):
                raise ValueError(f"{label(0)} has dt={T0!r} s but {label(j)} dt={dt!r} s: the units of one "
                                 "population share one sampling time")
        if Ts is not None and not np.isclose(check_Ts(Ts), T0, rtol=1e-9, atol=0):
            raise ValueError(f"Ts={Ts!r} s given, but {name} has dt={T0!r} s: leave Ts out (the FRD states it)")
        Ts = T0
    r = np.array(R) if many else R[0]
    o = np.argsort(w0, kind="stable")  # an FRD may hold its lines in any order: keep each with its value
    f = check_grid(w0[o] / (2 * np.pi), Ts=Ts, name=f"the lines of {name} (omega / 2 pi, Hz)")
    meta = {"unit_names": names} if many else {"name": names[0]}
    try:
        return FRFData(f, np.ascontiguousarray(r[..., o]), Ts, meta=meta)  # C order: BLAS rounds by layout
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"{name}: {exc}") from None


def as_frf_data(data: FRFObject | ArrayLike, response: ArrayLike | None = None, Ts: float | None = None, *,
                name: str = "freq_hz",
                response_name: str = "response", Ts_name: str = "Ts", single: bool = False,
                require_Ts: bool = False) -> FRFData:
    """FRF data given in any of the package's three forms, as :class:`FRFData`.

    The one coercion of FRF data at the public boundaries of ``hddlib``: a function that takes
    FRF data as ``(freq_hz, response, Ts)`` accepts an :class:`FRFData` or a python-control
    ``FrequencyResponseData`` in the grid's position through this function.

    Parameters
    ----------
    data : FRFData, control.FrequencyResponseData, list of them, or array_like
        An :class:`FRFData` (returned as is); a SISO ``control.FrequencyResponseData``
        (``omega`` in rad/s; response ``(n_freq,)``) or a list of them on one grid (a population,
        ``(n_units, n_freq)``); or the grid in Hz of the raw form ``(freq_hz, response, Ts)``.
    response : array_like, optional
        Raw form only: the complex values, ``(n_freq,)`` or ``(n_units, n_freq)``. Must be
        ``None`` when ``data`` is an FRFData or an FRD (they carry their response).
    Ts : float, optional
        Sampling time in s. Must be ``None`` with an FRFData (it carries its own). With an FRD it
        is the FRD's ``dt`` when that is a number ``> 0`` (a ``Ts`` given must then agree),
        else (``dt = 0``, python-control's default, or an unspecified ``dt``) this argument:
        ``None`` makes continuous-time data.
    name, response_name, Ts_name : str
        The caller's names of the three arguments, for error messages.
    single : bool
        One unit wanted: a population of one unit becomes ``(n_freq,)``, more units are refused.
    require_Ts : bool
        Refuse data without a sampling time.

    Returns
    -------
    FRFData
        The data; for an FRD the lines are ``omega / (2 pi)`` sorted by frequency (a round trip
        through :meth:`FRFData.to_frd` may move a line by one rounding of that arithmetic) and
        ``meta`` holds the FRD's ``name`` (``meta["unit_names"]`` for a list).

    Raises
    ------
    TypeError
        ``response`` or ``Ts`` given beside an FRFData, ``response`` beside an FRD, a missing
        ``response`` in the raw form, a list holding something other than FRDs, non-numeric
        data: the message names the argument and the fix.
    ValueError
        A MIMO FRD, FRDs on different grids or at different sampling times, a ``Ts`` that
        contradicts an FRD's ``dt``, a bad grid or response (every check of :class:`FRFData`),
        several units with ``single``, no sampling time with ``require_Ts``.

    Examples
    --------
    >>> import control, numpy as np
    >>> frf = as_frf_data([10.0, 20.0], [1 + 1j, 2 - 1j], 1e-3)          # the raw triple
    >>> as_frf_data(frf) is frf
    True
    >>> back = as_frf_data(frf.to_frd())                                  # a python-control FRD
    >>> back.Ts, np.allclose(back.freq_hz, frf.freq_hz), back.response.tolist()
    (0.001, True, [(1+1j), (2-1j)])
    >>> as_frf_data(frf, Ts=1e-3)
    Traceback (most recent call last):
    ...
    TypeError: freq_hz is an FRFData, which carries its sampling time (Ts=0.001 s): leave Ts out
    """
    if isinstance(data, FRFData):
        if response is not None:
            raise TypeError(f"{name} is an FRFData, which carries its grid and response: leave {response_name} out "
                            f"(got {describe(response)})")
        if Ts is not None:
            fix = (f"its sampling time (Ts={data.Ts!r} s)" if data.Ts is not None
                   else "Ts=None; state the sampling time in the FRFData: FRFData(freq_hz, response, Ts)")
            raise TypeError(f"{name} is an FRFData, which carries {fix}: leave {Ts_name} out")
        frf = data
    elif _is_frf_input(data):
        if response is not None:
            raise TypeError(f"{name} is a control.FrequencyResponseData, which carries its grid and response: leave "
                            f"{response_name} out (got {describe(response)})")
        frf = _from_frds(data, None if Ts is None else check_Ts(Ts, Ts_name), name)
    else:
        if isinstance(data, (list, tuple)) and any(isinstance(d, (FRFData, control.FrequencyResponseData))
                                                   for d in data):
            raise TypeError(f"{name} mixes FRF objects and other values; pass one FRFData, one "
                            "control.FrequencyResponseData or a list of FRDs only")
        if response is None:
            raise TypeError(f"{response_name} is missing: pass {name} (the grid, Hz) with {response_name} (the "
                            f"complex values), or an FRFData or a control.FrequencyResponseData as {name}")
        T = None if Ts is None else check_Ts(Ts, Ts_name)
        f = check_grid(data, Ts=T, name=name)
        r = check_complex_array(response, response_name, ndim=(1, 2))
        if r.shape[-1] != f.size:
            raise ValueError(f"{response_name} must have shape (n_freq,) or (n_units, n_freq) with n_freq="
                             f"{f.size} (the length of {name}), got {r.shape}")
        frf = FRFData(f, r, T)
    if single and frf.n_units > 1:
        raise ValueError(f"{name} holds {frf.n_units} units but one is wanted here: pass one unit "
                         "(FRFData.unit(i), or one FRD)")
    if single and frf.response.ndim == 2:
        frf = frf.unit(0)
    if require_Ts and frf.Ts is None:
        raise ValueError(f"{name} states no sampling time (Ts is None); give it one: FRFData(freq_hz, response, "
                         f"Ts), control.FrequencyResponseData(response, omega, dt=Ts), or {Ts_name}=")
    return frf


def _refuse_complex_grid(freq_hz: ArrayLike, usage: str) -> None:
    """A grid holding complex values is FRF values passed in the grid's place (the order of the
    arguments swapped): ``TypeError`` naming the order ``usage``, never a silently wrong answer."""
    if np.iscomplexobj(freq_hz) and np.any(np.imag(freq_hz) != 0):
        raise TypeError(f"freq_hz must be the real frequency grid in Hz, got complex values: the order is {usage}, "
                        "the grid first; swap the arguments")


def _frf_args(data: FRFObject | ArrayLike, response: ArrayLike | None, Ts: float | None, *, name: str,
              response_name: str, Ts_name: str = "Ts", single: bool = False,
              require_Ts: bool = False) -> tuple[ArrayLike, ArrayLike | None, float | None]:
    """``(freq_hz, response, Ts)`` of the FRF data at a public boundary: an FRFData or
    control.FRD(s) in the grid's position is unpacked through :func:`as_frf_data`; anything else
    comes back unchanged, for the caller's own (raw-form) checks and messages."""
    if not _is_frf_input(data):
        return data, response, Ts
    frf = as_frf_data(data, response, Ts, name=name, response_name=response_name, Ts_name=Ts_name,
                      single=single, require_Ts=require_Ts)
    return frf.freq_hz, frf.response, frf.Ts


def hinf_norm_grid(H: ArrayLike) -> float:
    """Peak magnitude of a SISO response sampled on a grid (a lower bound of the H-infinity norm).

    Raises ``ValueError`` for an empty or non-finite ``H`` (a NaN would otherwise be silently
    skipped or returned).

    Examples
    --------
    >>> hinf_norm_grid([1.0, -3.0j, 2.0])
    3.0
    """
    h = check_complex_array(H, "H")
    return float(np.max(np.abs(h)))


def h2_norm_grid(H: ArrayLike | FRFObject, freq_hz: ArrayLike | None = None, Ts: float | None = None) -> float:
    """H2 norm of a discrete-time SISO response from samples on ``[0, Nyquist)``.

    Trapezoidal rule for ``sqrt( (1/pi) \\int_0^pi |H(e^{jw})|^2 dw )``; accurate only when the grid
    resolves the response and spans the band where it matters.

    Parameters
    ----------
    H : (n_freq,) array_like, FRFData or control.FrequencyResponseData
        Complex (or magnitude) response on ``freq_hz``; or one unit of FRF data with its grid and
        sampling time, an :class:`FRFData` or a SISO ``control.FrequencyResponseData``
        (:func:`as_frf_data`), with ``freq_hz`` and ``Ts`` left out.
    freq_hz : (n_freq,) array_like
        Strictly increasing grid in Hz below ``1/(2 Ts)``, at least 2 points.
    Ts : float
        Sampling time, s.

    Raises
    ------
    ValueError
        Non-finite ``H``, a length different from ``freq_hz``, a bad grid or ``Ts``, FRF data of
        several units or without a sampling time.
    TypeError
        ``freq_hz`` or ``Ts`` given beside FRF data in ``H``.
    """
    if _is_frf_input(H):
        frf = as_frf_data(H, freq_hz, Ts, name="H", response_name="freq_hz", single=True, require_Ts=True)
        H, freq_hz, Ts = frf.response, frf.freq_hz, frf.Ts
    Ts = check_Ts(Ts)
    f = check_grid(freq_hz, Ts=Ts, min_size=2)
    h = check_complex_array(H, "H", shape=f.shape)
    w = 2 * np.pi * f * Ts
    return float(np.sqrt(np.trapezoid(np.abs(h) ** 2, w) / np.pi))
