"""Reading and writing a population of measured FRFs: CSV, MATLAB ``.mat``, python-control FRD.

Every reader returns :class:`hddlib.frequency.FRFData` (``response`` of shape ``(n_units, F)``,
``meta["units"]`` the response unit, ``meta["unit_names"]`` one label per unit) and validates
what it reads: frequencies sorted and unique, finite, below the Nyquist frequency ``1/(2 Ts)``,
finite responses, and a stated sampling time ``Ts`` (in the file or as an argument; if both are
given they must agree). Problems raise ``ValueError`` naming the file, the row or column and the fix.

CSV layout (the only one read or written)
-----------------------------------------
::

    # hddlib FRF v1
    # Ts = 2.27272727273e-05 s
    # units = nm/V
    # format = reim
    frequency_hz,drive0_re,drive0_im,drive1_re,drive1_im
    10.0,-1.2e3,3.4e-1,-1.1e3,2.9e-1
    ...

* comment lines start with ``#``; ``Ts`` (seconds) and ``units`` (the response unit, e.g.
  ``nm/V``) are stated there, ``format`` is ``reim`` or ``magphase``;
* the first column is the frequency in **Hz**; then two columns per unit: ``<name>_re``,
  ``<name>_im`` (real and imaginary parts) or ``<name>_mag_db``, ``<name>_phase_deg``
  (``20 log10 |G|`` and the phase in degrees);
* unit names must not contain commas.
"""

from __future__ import annotations

import csv
import io as _io
import os
from pathlib import Path
from typing import Any

import control
import numpy as np

from .frequency import FRFData, check_Ts

__all__ = ["write_csv", "read_csv", "write_mat", "read_mat", "to_frd", "from_frd", "validate_frf"]

_MAGIC = "hddlib FRF v1"


def _names(frf: FRFData, unit_names) -> list[str]:
    n = frf.n_units
    names = unit_names if unit_names is not None else frf.meta.get("unit_names")
    if names is None:
        names = [f"unit{i}" for i in range(n)]
    names = [str(s) for s in names]
    if len(names) != n:
        raise ValueError(f"unit_names must give one name per unit ({n}), got {len(names)}")
    for s in names:
        if not s or "," in s or "\n" in s:
            raise ValueError(f"unit name {s!r} is empty or contains a comma/newline; rename the unit")
    if len(set(names)) != n:
        raise ValueError("unit_names must be unique")
    return names


def _check_frf(frf: Any, name: str = "frf") -> FRFData:
    if not isinstance(frf, FRFData):
        raise TypeError(f"{name} must be hddlib.frequency.FRFData, got {type(frf).__name__}; "
                        "build one with FRFData(freq_hz, response, Ts)")
    if frf.Ts is None:
        raise ValueError(f"{name}.Ts is None: state the sampling time (s) of the measurement")
    return frf


def validate_frf(freq_hz, response, Ts, source: str = "data", unit_names=None, units: str = "",
                 meta: dict | None = None) -> FRFData:
    """Check measured lines and return them as :class:`FRFData` (``(n_units, F)``).

    Checks, each raising ``ValueError`` with ``source`` and the fix: a stated, positive ``Ts``;
    finite frequencies; no repeated frequency; frequencies in increasing order (the offending row
    is named: sort the file); every line ``>= 0`` and below Nyquist ``1/(2 Ts)``; finite responses
    of shape ``(n_units, F)``.
    """
    if Ts is None:
        raise ValueError(f"{source}: no sampling time stated; give Ts (s) in the file header or as Ts=")
    Ts = check_Ts(Ts)
    f = np.asarray(freq_hz, float).ravel()
    if f.size == 0:
        raise ValueError(f"{source}: no frequency lines")
    if not np.all(np.isfinite(f)):
        bad = np.flatnonzero(~np.isfinite(f))
        raise ValueError(f"{source}: non-finite frequency at line(s) {bad[:5].tolist()}; remove those lines")
    u, cnt = np.unique(f, return_counts=True)
    if np.any(cnt > 1):
        raise ValueError(f"{source}: repeated frequencies {u[cnt > 1][:5].tolist()} Hz; keep one line each "
                         "(average repeated measurements first)")
    dec = np.flatnonzero(np.diff(f) <= 0)
    if dec.size:
        i = int(dec[0]) + 1
        raise ValueError(f"{source}: frequencies not increasing at line {i} ({f[i - 1]:.6g} Hz then "
                         f"{f[i]:.6g} Hz); sort the lines by frequency")
    if f[0] < 0:
        raise ValueError(f"{source}: negative frequency {f[0]:.6g} Hz; frequencies are in Hz, >= 0")
    nyq = 0.5 / Ts
    if f[-1] >= nyq:
        raise ValueError(f"{source}: lines up to {f[-1]:.6g} Hz reach the Nyquist frequency {nyq:.6g} Hz of "
                         f"Ts={Ts:.6g} s; check Ts (seconds, not Hz) or drop the lines >= Nyquist")
    r = np.asarray(response, complex)
    if r.ndim == 1:
        r = r[None]
    if r.ndim != 2 or r.shape[1] != f.size:
        raise ValueError(f"{source}: response must be (n_units, {f.size}), got {np.shape(response)}")
    if not np.all(np.isfinite(r)):
        ui, fi = np.argwhere(~np.isfinite(r))[0]
        raise ValueError(f"{source}: non-finite response (unit {ui}, {f[fi]:.6g} Hz); re-measure or drop that line")
    md = dict(meta or {})
    md.update(units=str(units), source=str(source))
    if unit_names is not None:
        md["unit_names"] = [str(s) for s in unit_names]
        if len(md["unit_names"]) != r.shape[0]:
            raise ValueError(f"{source}: {len(md['unit_names'])} unit names for {r.shape[0]} units")
    return FRFData(f, r, Ts=Ts, meta=md)


# ---------------------------------------------------------------------------------------------
# CSV
# ---------------------------------------------------------------------------------------------
def write_csv(path, frf: FRFData, fmt: str = "reim", units: str | None = None, unit_names=None,
              comment: str = "") -> Path:
    """Write ``frf`` in the CSV layout of this module (``fmt="reim"`` or ``"magphase"``).

    ``units`` (default ``frf.meta["units"]``) is the response unit written in the header; values are
    written with 17 significant digits (a lossless round trip for ``reim``; ``magphase`` loses
    nothing beyond rounding of the log and the angle). Raises ``ValueError`` for an unknown
    ``fmt``, a missing ``Ts``, or bad unit names.
    """
    frf = _check_frf(frf)
    if fmt not in ("reim", "magphase"):
        raise ValueError(f"fmt must be 'reim' or 'magphase', got {fmt!r}")
    units = str(frf.meta.get("units", "") if units is None else units)
    if "\n" in units or "\n" in comment:
        raise ValueError("units and comment must be single lines")
    names = _names(frf, unit_names)
    R = np.atleast_2d(frf.response)
    cols = ["frequency_hz"]
    data = [frf.freq_hz]
    for nm, r in zip(names, R):
        if fmt == "reim":
            cols += [f"{nm}_re", f"{nm}_im"]
            data += [r.real, r.imag]
        else:
            if np.any(r == 0):
                raise ValueError(f"unit {nm!r} has a zero response: no magnitude in dB; use fmt='reim'")
            cols += [f"{nm}_mag_db", f"{nm}_phase_deg"]
            data += [20 * np.log10(np.abs(r)), np.degrees(np.angle(r))]
    path = Path(path)
    with open(path, "w", newline="") as fh:
        fh.write(f"# {_MAGIC}\n# Ts = {frf.Ts:.17g} s\n# units = {units}\n# format = {fmt}\n")
        if comment:
            fh.write(f"# {comment}\n")
        w = csv.writer(fh)
        w.writerow(cols)
        for row in np.column_stack(data):
            w.writerow([f"{v:.17g}" for v in row])
    return path


def _header(lines: list[str], source: str) -> dict:
    out = {}
    for ln in lines:
        body = ln.lstrip("#").strip()
        if "=" in body:
            k, v = body.split("=", 1)
            out[k.strip().lower()] = v.strip()
    if "ts" in out:
        v = out["ts"].split()
        try:
            out["ts"] = float(v[0])
        except (ValueError, IndexError):
            raise ValueError(f"{source}: cannot read the header 'Ts = {out['ts']}'; write e.g. 'Ts = 2.5e-05 s'") from None
        if len(v) > 1 and v[1] not in ("s", "sec", "seconds"):
            raise ValueError(f"{source}: Ts must be stated in seconds, got unit {v[1]!r}")
    return out


def read_csv(path, Ts: float | None = None) -> FRFData:
    """Read a CSV file in the layout of this module and validate it (see :func:`validate_frf`).

    ``Ts`` (s) is needed when the header does not state it; when both are given they must agree
    to 1e-9 relative. Raises ``ValueError`` naming the file for a missing ``Ts``, disagreeing
    ``Ts``, a first column that is not ``frequency_hz``, columns that do not pair up as
    ``<name>_re/<name>_im`` or ``<name>_mag_db/<name>_phase_deg``, unreadable numbers, and
    every check of :func:`validate_frf`.
    """
    path = Path(path)
    src = os.fspath(path)
    text = path.read_text()
    lines = text.splitlines()
    head = [ln for ln in lines if ln.lstrip().startswith("#")]
    body = [ln for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    hd = _header(head, src)
    Ts_file = hd.get("ts")
    if Ts is not None and Ts_file is not None:
        if not np.isclose(check_Ts(Ts), Ts_file, rtol=1e-9, atol=0):
            raise ValueError(f"{src}: Ts={Ts!r} s given, but the file states Ts = {Ts_file!r} s; pass the right one")
    Ts_use = Ts if Ts is not None else Ts_file
    if not body:
        raise ValueError(f"{src}: no column header and no data")
    rows = list(csv.reader(_io.StringIO("\n".join(body))))
    cols = [c.strip() for c in rows[0]]
    if cols[0].lower() != "frequency_hz":
        raise ValueError(f"{src}: the first column must be 'frequency_hz' (Hz), got {cols[0]!r}")
    rest = cols[1:]
    if len(rest) == 0 or len(rest) % 2:
        raise ValueError(f"{src}: after frequency_hz expect two columns per unit, got {len(rest)}")
    names, kinds = [], []
    for a, b in zip(rest[0::2], rest[1::2]):
        if a.endswith("_re") and b == a[:-3] + "_im":
            names.append(a[:-3])
            kinds.append("reim")
        elif a.endswith("_mag_db") and b == a[:-7] + "_phase_deg":
            names.append(a[:-7])
            kinds.append("magphase")
        else:
            raise ValueError(f"{src}: columns {a!r}, {b!r} do not pair as <name>_re,<name>_im or "
                             "<name>_mag_db,<name>_phase_deg")
    fmt = hd.get("format")
    if fmt is not None and fmt not in ("reim", "magphase"):
        raise ValueError(f"{src}: header format must be reim or magphase, got {fmt!r}")
    if fmt is not None and any(k != fmt for k in kinds):
        raise ValueError(f"{src}: header says format = {fmt} but the columns are {sorted(set(kinds))}")
    try:
        D = np.array([[float(v) for v in r] for r in rows[1:]], float)
    except ValueError as e:
        raise ValueError(f"{src}: unreadable number ({e}); every cell must be a number") from None
    if D.ndim != 2 or D.shape[1] != len(cols):
        bad = next(i for i, r in enumerate(rows[1:], 1) if len(r) != len(cols))
        raise ValueError(f"{src}: data row {bad} has {len(rows[bad])} cells, the header {len(cols)}")
    f = D[:, 0]
    R = np.empty((len(names), f.size), complex)
    for i, kind in enumerate(kinds):
        a, b = D[:, 1 + 2 * i], D[:, 2 + 2 * i]
        R[i] = a + 1j * b if kind == "reim" else 10 ** (a / 20) * np.exp(1j * np.radians(b))
    return validate_frf(f, R, Ts_use, src, names, hd.get("units", ""))


# ---------------------------------------------------------------------------------------------
# MATLAB
# ---------------------------------------------------------------------------------------------
def write_mat(path, frf: FRFData, units: str | None = None, unit_names=None) -> Path:
    """Write ``frf`` to a MATLAB ``.mat`` file (``scipy.io.savemat``).

    Variables: ``freq_hz`` (1 x F, Hz), ``response`` (n_units x F, complex), ``Ts`` (s),
    ``units`` (string), ``unit_names`` (cell array of strings).
    """
    import scipy.io

    frf = _check_frf(frf)
    names = _names(frf, unit_names)
    units = str(frf.meta.get("units", "") if units is None else units)
    scipy.io.savemat(path, {"freq_hz": frf.freq_hz[None, :], "response": np.atleast_2d(frf.response),
                            "Ts": float(frf.Ts), "units": units,
                            "unit_names": np.array(names, dtype=object)}, do_compression=True)
    return Path(path)


def read_mat(path, Ts: float | None = None, freq_key: str = "freq_hz", response_key: str = "response",
             Ts_key: str = "Ts") -> FRFData:
    """Read FRFs from a ``.mat`` file (``scipy.io.loadmat``; MATLAB v7.3/HDF5 files are not read).

    ``freq_key`` names the frequency vector (Hz), ``response_key`` the complex responses, as
    ``(n_units, F)`` or ``(F, n_units)`` (the axis of length F is taken as frequency; a square
    array is read as ``(n_units, F)``), ``Ts_key`` the sampling time (s), used unless ``Ts`` is
    given (they must agree if both are there). Optional ``units`` and ``unit_names`` variables
    are read. Raises ``ValueError`` for missing variables and every check of :func:`validate_frf`.
    """
    import scipy.io

    src = os.fspath(path)
    try:
        m = scipy.io.loadmat(path, squeeze_me=True)
    except NotImplementedError:
        raise ValueError(f"{src}: MATLAB v7.3 (HDF5) file; save it with save(..., '-v7') and read again") from None
    for k in (freq_key, response_key):
        if k not in m:
            keys = sorted(k_ for k_ in m if not k_.startswith("__"))
            raise ValueError(f"{src}: no variable {k!r}; variables are {keys}; pass freq_key=/response_key=")
    f = np.atleast_1d(np.asarray(m[freq_key], float)).ravel()
    r = np.atleast_1d(np.asarray(m[response_key]))
    if r.ndim == 1:
        r = r[None]
    if r.ndim != 2:
        raise ValueError(f"{src}: {response_key!r} must be 2-D (n_units x F), got shape {r.shape}")
    if r.shape[1] != f.size and r.shape[0] == f.size:
        r = r.T
    Ts_file = float(m[Ts_key]) if Ts_key in m else None
    if Ts is not None and Ts_file is not None and not np.isclose(check_Ts(Ts), Ts_file, rtol=1e-9, atol=0):
        raise ValueError(f"{src}: Ts={Ts!r} s given, but the file states {Ts_key} = {Ts_file!r} s")
    names = m.get("unit_names")
    if names is not None:
        names = [str(s) for s in np.atleast_1d(names)]
    units = str(m["units"]) if "units" in m and np.size(m["units"]) else ""
    return validate_frf(f, r, Ts if Ts is not None else Ts_file, src, names, units)


# ---------------------------------------------------------------------------------------------
# python-control
# ---------------------------------------------------------------------------------------------
def to_frd(frf: FRFData) -> list[control.FrequencyResponseData]:
    """One SISO ``control.FrequencyResponseData`` per unit (``omega`` in rad/s, ``dt = Ts``)."""
    frf = _check_frf(frf)
    w = 2 * np.pi * frf.freq_hz
    names = _names(frf, None)
    return [control.FrequencyResponseData(r, w, dt=frf.Ts, name=nm)
            for r, nm in zip(np.atleast_2d(frf.response), names)]


def from_frd(frd, Ts: float | None = None, units: str = "") -> FRFData:
    """A population from ``control.FrequencyResponseData``: one SISO FRD per unit (a list) or one
    FRD with ``n_units`` outputs and one input. All units must share one frequency grid.

    ``Ts`` defaults to the FRD's ``dt`` (which must then be a positive number: an FRD with
    ``dt = 0`` or ``None`` carries no sampling time). Raises ``TypeError`` for other objects and
    ``ValueError`` for differing grids or sampling times, a MIMO FRD, and every check of
    :func:`validate_frf`.
    """
    items = list(frd) if isinstance(frd, (list, tuple)) else [frd]
    if not items:
        raise ValueError("frd is empty")
    R, names, w0, dts = [], [], None, set()
    for j, d in enumerate(items):
        if not isinstance(d, control.FrequencyResponseData):
            raise TypeError(f"frd[{j}] must be control.FrequencyResponseData, got {type(d).__name__}")
        H = np.asarray(d.frdata)
        H = H.reshape(1, 1, -1) if H.ndim == 1 else H
        if H.shape[1] != 1:
            raise ValueError(f"frd[{j}] has {H.shape[1]} inputs; pass SISO FRDs or one column of outputs")
        w = np.asarray(d.omega, float)
        if w0 is None:
            w0 = w
        elif w.shape != w0.shape or not np.allclose(w, w0, rtol=1e-12, atol=0):
            raise ValueError(f"frd[{j}] has another frequency grid than frd[0]; measure every unit on one grid")
        for o in range(H.shape[0]):
            R.append(H[o, 0])
            names.append(d.name if H.shape[0] == 1 else f"{d.name}_{o}")
        if d.dt not in (None, 0, True, False):
            dts.add(float(d.dt))
    if len(dts) > 1:
        raise ValueError(f"the FRDs have different sampling times {sorted(dts)}")
    Ts_frd = dts.pop() if dts else None
    if Ts is not None and Ts_frd is not None and not np.isclose(check_Ts(Ts), Ts_frd, rtol=1e-9, atol=0):
        raise ValueError(f"Ts={Ts!r} s given, but the FRD has dt={Ts_frd!r} s")
    if len(set(names)) != len(names):
        names = [f"unit{i}" for i in range(len(names))]
    return validate_frf(w0 / (2 * np.pi), np.array(R), Ts if Ts is not None else Ts_frd, "frd", names, units)
