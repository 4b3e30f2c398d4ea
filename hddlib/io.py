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
    # meta = {"excitation": "stepped sine", "averages": 8}
    # a free comment
    frequency_hz,drive0_re,drive0_im,drive1_re,drive1_im
    10.0,-1.2e3,3.4e-1,-1.1e3,2.9e-1
    ...

* lines starting with ``#`` above the column header form the **header**. A header line of the
  form ``# <key> = <value>`` with ``<key>`` one of ``Ts``, ``units``, ``format``, ``meta``
  (any case) states that key: ``Ts`` the sampling time in seconds, ``units`` the response unit
  (e.g. ``nm/V``), ``format`` ``reim`` or ``magphase``, ``meta`` a JSON object of further
  metadata. Each key is stated at most once (a repeated key is an error: which line is right
  cannot be told), and only above the column header (a key line among the data is an error).
  Every other ``#`` line is a free comment and never sets a key; :func:`write_csv` writes a
  comment that would read as a key line as ``# note: <comment>``;
* the first column is the frequency in **Hz**; then two columns per unit: ``<name>_re``,
  ``<name>_im`` (real and imaginary parts) or ``<name>_mag_db``, ``<name>_phase_deg``
  (``20 log10 |G|`` and the phase in degrees), each pair optionally followed by
  ``<name>_coh``, the magnitude-squared coherence (for every unit or for none);
* unit names must not contain commas; the file is UTF-8 text (a leading byte-order mark, as
  spreadsheet programs write, is accepted).
"""

from __future__ import annotations

import csv
import json
import os
import re
import warnings
from pathlib import Path
from typing import Any

import control
import numpy as np
from numpy.typing import ArrayLike

from .frequency import FRFData, check_Ts
from .validation import check_coherence, check_grid, describe

__all__ = ["write_csv", "read_csv", "write_mat", "read_mat", "to_frd", "from_frd", "validate_frf"]

_MAGIC = "hddlib FRF v1"
#: Header keys of the CSV layout (lower case) and how messages spell them.
_KEYS = {"ts": "Ts", "units": "units", "format": "format", "meta": "meta"}
_KEY_RE = re.compile(r"^\s*#+\s*(ts|units|format|meta)\s*=(.*)$", re.IGNORECASE | re.DOTALL)
_NEAR_KEY_RE = re.compile(r"^\s*#+\s*(ts|units|format|meta)\s*:", re.IGNORECASE)
#: meta entries that the file layout carries itself (not written to the ``meta`` line).
_OWN_META = ("units", "unit_names", "source")


def _path(path: str | os.PathLike[str], name: str = "path") -> Path:
    """``path`` as a :class:`~pathlib.Path`; ``TypeError`` naming the argument for anything else."""
    if isinstance(path, (bool, np.bool_)) or not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"{name} must be a file path (str or os.PathLike), got {describe(path)}")
    if not os.fspath(path):
        raise ValueError(f"{name} is an empty string; give a file name")
    return Path(path)


def _atomic_write(path: Path, write) -> None:
    """``write(tmp_path)`` into a temporary file beside ``path``, then :func:`os.replace` it onto
    ``path``: a reader (or a later run) sees the previous file or the new one, never part of one.
    The temporary file is removed if ``write`` fails (or is interrupted)."""
    import tempfile

    if path.is_dir():
        raise IsADirectoryError(f"{path} is a directory; give a file name for the output")
    fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", prefix=f".{path.name}.partial-")
    os.close(fd)
    try:
        write(Path(tmp))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # as open() would create it (mkstemp makes it 0600)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _key_line(line: str) -> tuple[str, str] | None:
    """``(key, value)`` if ``line`` is a header key line of the CSV layout, else ``None``."""
    m = _KEY_RE.match(line)
    return (m.group(1).lower(), m.group(2).strip()) if m else None


def _one_line(s: str) -> bool:
    """``True`` unless ``s`` holds a line break (any that ``str.splitlines`` splits on)."""
    return not s or s.splitlines() == [s]


def _names(frf: FRFData, unit_names) -> list[str]:
    n = frf.n_units
    names = unit_names if unit_names is not None else frf.meta.get("unit_names")
    if isinstance(names, (str, bytes)):
        raise TypeError(f"unit_names must be a list of names (one per unit), got the string {names!r}; for one "
                        f"unit pass [{names!r}]")
    if names is None:
        names = [f"unit{i}" for i in range(n)]
    names = [str(s) for s in names]
    if len(names) != n:
        raise ValueError(f"unit_names must give one name per unit ({n}), got {len(names)}")
    for s in names:
        if not s or "," in s or not _one_line(s):
            raise ValueError(f"unit name {s!r} is empty or contains a comma/newline; rename the unit")
        if s != s.strip():
            raise ValueError(f"unit name {s!r} starts or ends with a space (the reader strips it); rename the unit")
    if len(set(names)) != n:
        raise ValueError("unit_names must be unique")
    return names


def _check_frf(frf: FRFData, name: str = "frf") -> FRFData:
    if not isinstance(frf, FRFData):
        raise TypeError(f"{name} must be hddlib.frequency.FRFData, got {type(frf).__name__}; "
                        "build one with FRFData(freq_hz, response, Ts)")
    if frf.Ts is None:
        raise ValueError(f"{name}.Ts is None: state the sampling time (s) of the measurement")
    return frf


def _json_default(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(f"{type(v).__name__} is not JSON serialisable")


def _extra_meta(meta: dict, stacklevel: int = 3) -> dict:
    """The metadata a file keeps beside units and unit names, as JSON values.

    Values JSON can hold are kept (numpy arrays and scalars as lists and numbers); any other
    value (and a non-string key) is left out with a ``UserWarning`` naming it.
    """
    keep, dropped = {}, []
    for k, v in meta.items():
        if k in _OWN_META:
            continue
        if not isinstance(k, str):
            dropped.append(k)
            continue
        try:  # strict JSON: NaN and infinities are no JSON numbers (json.dumps would write bare NaN)
            keep[k] = json.loads(json.dumps(v, default=_json_default, allow_nan=False))
        except (TypeError, ValueError):
            dropped.append(k)
    if dropped:
        warnings.warn(f"meta entries {dropped!r} are not written to the file: a file keeps only values JSON can "
                      "hold (finite numbers, strings, booleans, None, lists, dicts with string keys, numpy "
                      "arrays; no NaN or infinity); convert them (e.g. str(value)) to keep them", UserWarning, stacklevel=stacklevel)
    return keep


def _freq_vector(freq_hz: ArrayLike, source: str, name: str = "frequencies") -> np.ndarray:
    """The frequencies as a 1-D float array; a matrix (more than one axis longer than 1) is an error."""
    f = np.asarray(freq_hz)
    try:
        if f.dtype.kind in "bcmM":
            raise TypeError
        f = f.astype(float)
    except (TypeError, ValueError):
        raise ValueError(f"{source}: {name} must be real numbers (Hz), got dtype {f.dtype}") from None
    if sum(d > 1 for d in f.shape) > 1:
        raise ValueError(f"{source}: {name} must be a 1-D vector (one frequency per line), got an array of "
                         f"shape {f.shape}; pass the frequency vector")
    return f.ravel()


def _bad_line(f: np.ndarray, Ts: float) -> str | None:
    """The line of a file that breaks the grid rule :func:`~hddlib.validation.check_grid` refused,
    named with its value and the fix for a file (``None`` if there is no line to name: the
    message of ``check_grid`` is used then). Called only after ``check_grid`` failed: it decides
    nothing, it points at the line."""
    bad = np.flatnonzero(~np.isfinite(f))
    if bad.size:
        return f"non-finite frequency at line(s) {bad[:5].tolist()}; remove those lines"
    u, cnt = np.unique(f, return_counts=True)
    if np.any(cnt > 1):
        return f"repeated frequencies {u[cnt > 1][:5].tolist()} Hz; keep one line each (average repeated measurements first)"
    dec = np.flatnonzero(np.diff(f) <= 0)
    if dec.size:
        i = int(dec[0]) + 1
        return f"frequencies not increasing at line {i} ({f[i - 1]:.6g} Hz then {f[i]:.6g} Hz); sort the lines by frequency"
    if f[0] < 0:
        return f"negative frequency {f[0]:.6g} Hz; frequencies are in Hz, >= 0"
    nyq = 0.5 / Ts
    if f[-1] >= nyq:
        return (f"lines up to {f[-1]:.6g} Hz reach the Nyquist frequency {nyq:.6g} Hz of Ts={Ts:.6g} s; check Ts "
                "(seconds, not Hz) or drop the lines >= Nyquist")
    return None


def validate_frf(freq_hz, response, Ts, source: str = "data", unit_names=None, units: str = "",
                 meta: dict | None = None, coherence=None) -> FRFData:
    """Check measured lines and return them as :class:`FRFData` (``(n_units, F)``).

    Checks, each raising ``ValueError`` with ``source`` and the fix: a stated, positive ``Ts``;
    a 1-D vector of finite frequencies; no repeated frequency; frequencies in increasing order
    (the offending row is named: sort the file); every line ``>= 0`` and below Nyquist
    ``1/(2 Ts)``; finite responses of shape ``(n_units, F)`` (the first non-finite value is
    named by unit, line and frequency); ``coherence`` (optional) of the same shape, in
    ``[0, 1]``.
    """
    if Ts is None:
        raise ValueError(f"{source}: no sampling time stated; give Ts (s) in the file header or as Ts=")
    Ts = check_Ts(Ts)
    f = _freq_vector(freq_hz, source)
    if f.size == 0:
        raise ValueError(f"{source}: no frequency lines")
    try:
        f = check_grid(f, Ts=Ts, name="frequencies")  # the one grid check of hddlib
    except ValueError as exc:
        raise ValueError(f"{source}: {_bad_line(f, Ts) or exc}") from None
    r = np.asarray(response, complex)
    if r.ndim == 1:
        r = r[None]
    if r.ndim != 2 or r.shape[1] != f.size:
        raise ValueError(f"{source}: response must be (n_units, {f.size}), got {np.shape(response)}")
    if not np.all(np.isfinite(r)):
        ui, fi = np.argwhere(~np.isfinite(r))[0]
        raise ValueError(f"{source}: non-finite response {r[ui, fi]} in response[{ui}] (unit {ui}) at line {fi} "
                         f"({f[fi]:.6g} Hz); re-measure or drop that line")
    coh = None
    if coherence is not None:
        c = np.asarray(coherence, float)
        c = c[None] if c.ndim == 1 else c
        try:
            coh = check_coherence(c, r.shape)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{source}: {e}") from None
    md = dict(meta or {})
    md.update(units=str(units), source=str(source))
    if unit_names is not None:
        md["unit_names"] = [str(s) for s in unit_names]
        if len(md["unit_names"]) != r.shape[0]:
            raise ValueError(f"{source}: {len(md['unit_names'])} unit names for {r.shape[0]} units")
    return FRFData(f, r, Ts=Ts, coherence=coh, meta=md)


# ---------------------------------------------------------------------------------------------
# CSV
# ---------------------------------------------------------------------------------------------
def write_csv(path, frf: FRFData, fmt: str = "reim", units: str | None = None, unit_names=None,
              comment: str = "") -> Path:
    """Write ``frf`` in the CSV layout of this module (``fmt="reim"`` or ``"magphase"``).

    ``units`` (default ``frf.meta["units"]``) is the response unit written in the header; values are
    written with 17 significant digits (a lossless round trip for ``reim``; ``magphase`` loses
    nothing beyond rounding of the log and the angle). ``frf.coherence`` is written as a
    ``<name>_coh`` column per unit, the other entries of ``frf.meta`` (not ``units``,
    ``unit_names``, ``source``) as the JSON ``meta`` line (a value JSON cannot hold is left out
    with a ``UserWarning``). ``comment`` is one line of free text, written as ``# <comment>``,
    or as ``# note: <comment>`` if it would otherwise read as a header key line (e.g.
    ``"Ts = 2e-05 s on the old rig"``). The file is written to a temporary file beside ``path``
    and moved into place when complete (a failed or interrupted write leaves the previous file).
    Raises ``ValueError`` for an unknown ``fmt``, a missing ``Ts``, a comment or units of more
    than one line, or bad unit names; ``TypeError`` for a ``path`` that is no file path or
    ``unit_names`` given as one string.
    """
    frf = _check_frf(frf)
    if fmt not in ("reim", "magphase"):
        raise ValueError(f"fmt must be 'reim' or 'magphase', got {fmt!r}")
    units = str(frf.meta.get("units", "") if units is None else units)
    if not isinstance(comment, str):
        raise TypeError(f"comment must be a str (one line of text), got {describe(comment)}")
    if not (_one_line(units) and _one_line(comment)):
        raise ValueError("units and comment must be single lines (no line breaks)")
    names = _names(frf, unit_names)
    extra = _extra_meta(frf.meta)
    R = np.atleast_2d(frf.response)
    C = None if frf.coherence is None else np.atleast_2d(frf.coherence)
    cols = ["frequency_hz"]
    data = [frf.freq_hz]
    for i, (nm, r) in enumerate(zip(names, R)):
        if fmt == "reim":
            cols += [f"{nm}_re", f"{nm}_im"]
            data += [r.real, r.imag]
        else:
            if np.any(r == 0):
                raise ValueError(f"unit {nm!r} has a zero response: no magnitude in dB; use fmt='reim'")
            cols += [f"{nm}_mag_db", f"{nm}_phase_deg"]
            data += [20 * np.log10(np.abs(r)), np.degrees(np.angle(r))]
        if C is not None:
            cols.append(f"{nm}_coh")
            data.append(C[i])
    path = _path(path)

    def write(tmp: Path) -> None:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            fh.write(f"# {_MAGIC}\n# Ts = {frf.Ts:.17g} s\n# units = {units}\n# format = {fmt}\n")
            if extra:
                fh.write(f"# meta = {json.dumps(extra, allow_nan=False)}\n")
            if comment:
                line = f"# {comment}"
                fh.write((f"# note: {comment}" if _key_line(line) else line) + "\n")
            w = csv.writer(fh)
            w.writerow(cols)
            for row in np.column_stack(data):
                w.writerow([f"{v:.17g}" for v in row])

    _atomic_write(path, write)  # an interrupted or failed write leaves the previous file, never half a file
    return path


def _header_Ts(value: str, line_no: int, source: str) -> float:
    v = value.split()
    try:
        T = float(v[0])
    except (ValueError, IndexError):
        raise ValueError(f"{source}: cannot read the header line {line_no} 'Ts = {value}'; write e.g. "
                         "'Ts = 2.5e-05 s'") from None
    if len(v) > 1 and v[1] not in ("s", "sec", "seconds"):
        raise ValueError(f"{source}: Ts must be stated in seconds, got unit {v[1]!r}")
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"{source}: the header line {line_no} states Ts = {value!r}: the sampling time must be "
                         "a positive, finite number of seconds")
    return T


def _csv_cells(line: str, line_no: int, source: str) -> list[str]:
    try:
        return next(csv.reader([line]))
    except (csv.Error, StopIteration) as e:
        raise ValueError(f"{source}: line {line_no} is not a CSV row ({e}); check its quotes") from None


def _columns(cols: list[str], source: str) -> tuple[list[str], list[str], list[int], list[int | None]]:
    """Unit names, kinds, first-column index and coherence-column index (or None) per unit."""
    if len(cols) == 1:
        for sep, what in (("\t", "tab"), (";", "semicolon")):
            if sep in cols[0] and cols[0].split(sep)[0].strip().lower() == "frequency_hz":
                raise ValueError(f"{source}: the column header is {what}-separated ({cols[0]!r}); the layout is "
                                 "comma-separated: save the file as CSV with commas (or re-write it with write_csv)")
    if cols[0].lower() != "frequency_hz":
        raise ValueError(f"{source}: the first column must be 'frequency_hz' (Hz), got {cols[0]!r}")
    empty = [j for j, c in enumerate(cols) if not c]
    if empty:
        raise ValueError(f"{source}: column {empty[0] + 1} of the column header has no name"
                         f"{' (a trailing comma?)' if empty == [len(cols) - 1] else ''}; every column needs a name "
                         "(frequency_hz, then <name>_re,<name>_im or <name>_mag_db,<name>_phase_deg per unit)")
    rest = cols[1:]
    if len(rest) < 2:
        raise ValueError(f"{source}: after frequency_hz expect two columns per unit, got {len(rest)}")
    names, kinds, first, coh = [], [], [], []
    i = 0
    while i < len(rest):
        a = rest[i]
        b = rest[i + 1] if i + 1 < len(rest) else None
        al, bl = a.lower(), (b or "").lower()  # the suffixes in any case, as frequency_hz (FREQUENCY_HZ, A_RE)
        if al.endswith("_re") and b is not None and b[:-3] == a[:-3] and bl.endswith("_im") and len(b) == len(a):
            nm, kind = a[:-3], "reim"
        elif (al.endswith("_mag_db") and b is not None and b[:-10] == a[:-7] and bl.endswith("_phase_deg")
              and len(b) == len(a) + 3):
            nm, kind = a[:-7], "magphase"
        else:
            raise ValueError(f"{source}: columns {a!r}, {b!r} do not pair as <name>_re,<name>_im or "
                             "<name>_mag_db,<name>_phase_deg (each pair optionally followed by <name>_coh)")
        if not nm:
            raise ValueError(f"{source}: column {a!r} has no unit name before the suffix; name the unit")
        names.append(nm)
        kinds.append(kind)
        first.append(1 + i)
        i += 2
        if i < len(rest) and rest[i][:-4] == nm and rest[i][-4:].lower() == "_coh":
            coh.append(1 + i)
            i += 1
        else:
            coh.append(None)
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"{source}: unit names {dup} appear in more than one column pair; name each unit once")
    has = [c is not None for c in coh]
    if any(has) and not all(has):
        raise ValueError(f"{source}: coherence columns (<name>_coh) for units "
                         f"{[n for n, h in zip(names, has) if h]} only; give one for every unit or none")
    return names, kinds, first, coh


def read_csv(path, Ts: float | None = None) -> FRFData:
    """Read a CSV file in the layout of this module and validate it (see :func:`validate_frf`).

    ``Ts`` (s) is needed when the header does not state it; when both are given they must agree
    to 1e-9 relative. The header keys (``Ts``, ``units``, ``format``, ``meta``) are read from
    the ``# <key> = <value>`` lines above the column header only, each once; other comment
    lines are free text. Raises ``ValueError`` naming the file (and the line) for text that is
    not UTF-8, a key stated twice or below the column header, a missing or disagreeing ``Ts``,
    a first column that is not ``frequency_hz``, columns that do not pair up as
    ``<name>_re/<name>_im`` or ``<name>_mag_db/<name>_phase_deg`` (each optionally followed by
    ``<name>_coh``), no data rows, a row with the wrong number of cells, unreadable or
    non-finite numbers, and every check of :func:`validate_frf`.
    """
    path = _path(path)
    src = os.fspath(path)
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8-sig")  # a leading byte-order mark is dropped
    except UnicodeDecodeError as e:
        raise ValueError(f"{src}: not UTF-8 text (undecodable byte at offset {e.start}); save the file as "
                         "UTF-8 (e.g. 'CSV UTF-8' in a spreadsheet program)") from None
    keys: dict[str, tuple[str, int]] = {}
    col_no, cols, rows = None, None, []
    near: list[tuple[int, str]] = []  # comment lines like a key line, with a colon for the equals sign
    for no, ln in enumerate(text.splitlines(), 1):
        s = ln.strip()
        if not s:
            continue
        if s.startswith("#"):
            kv = _key_line(ln)
            if kv is None:
                m = _NEAR_KEY_RE.match(ln)
                if m and col_no is None:
                    near.append((no, m.group(1)))
                continue  # a free comment
            k, v = kv
            if col_no is not None:
                raise ValueError(f"{src}: line {no} states the header key {_KEYS[k]} after the column header "
                                 f"(line {col_no}); header keys belong above the column header: move the line "
                                 "up, or start a remark with '# note:'")
            if k in keys:
                raise ValueError(f"{src}: the header states {_KEYS[k]} twice (lines {keys[k][1]} and {no}); which "
                                 f"one is right cannot be told: keep one line (a remark such as a comment written "
                                 "by an older write_csv starts with '# note:')")
            keys[k] = (v, no)
            continue
        cells = _csv_cells(ln, no, src)
        if col_no is None:
            col_no, cols = no, [c.strip() for c in cells]
        else:
            rows.append((no, cells))
    Ts_file = _header_Ts(*keys["ts"], src) if "ts" in keys else None
    if Ts_file is None and Ts is None and cols is not None:
        hint = next((f" (line {no} '{k}: ...' is read as a free comment: a key line is '# Ts = <seconds> s')"
                     for no, k in near if k.lower() == "ts"), "")
        raise ValueError(f"{src}: no sampling time stated{hint}; give Ts (s) in the file header ('# Ts = 2.5e-05 s') "
                         "or as Ts=")
    if Ts is not None and Ts_file is not None:
        if not np.isclose(check_Ts(Ts), Ts_file, rtol=1e-9, atol=0):
            raise ValueError(f"{src}: Ts={Ts!r} s given, but the file states Ts = {Ts_file!r} s; pass the right one")
    Ts_use = Ts if Ts is not None else Ts_file
    if cols is None:
        raise ValueError(f"{src}: no column header and no data")
    names, kinds, first, coh_cols = _columns(cols, src)
    fmt = keys["format"][0] if "format" in keys else None
    if fmt is not None and fmt not in ("reim", "magphase"):
        raise ValueError(f"{src}: header format must be reim or magphase, got {fmt!r}")
    if fmt is not None and any(k != fmt for k in kinds):
        raise ValueError(f"{src}: header says format = {fmt} but the columns are {sorted(set(kinds))}")
    meta = {}
    if "meta" in keys:
        v, no = keys["meta"]
        try:
            meta = json.loads(v)
        except ValueError as e:
            raise ValueError(f"{src}: the header line {no} 'meta = ...' is not valid JSON ({e})") from None
        if not isinstance(meta, dict):
            raise ValueError(f"{src}: the header line {no} 'meta = ...' must be a JSON object {{...}}, got "
                             f"{type(meta).__name__}")
        _check_own_meta(meta, f"{src}: the header line {no} 'meta = ...'")
    if not rows:
        raise ValueError(f"{src}: no data rows after the column header (line {col_no}); add one line per "
                         "frequency")
    n_col = len(cols)
    vals = []
    for no, cells in rows:
        if len(cells) != n_col:
            raise ValueError(f"{src}: line {no} has {len(cells)} cells, the column header (line {col_no}) "
                             f"{n_col}; every data line needs one number per column")
        try:
            vals.append([_number(c) for c in cells])
        except ValueError:
            j = next(j for j, c in enumerate(cells) if not _is_float(c))
            raise ValueError(f"{src}: line {no}, column {cols[j]!r}: cannot read {cells[j]!r} as a number; every "
                             "cell must be a number") from None
    D = np.array(vals, float)
    bad = np.argwhere(~np.isfinite(D))
    if bad.size:
        i, j = bad[0]
        no = rows[i][0]
        if j == 0:
            raise ValueError(f"{src}: line {no}: non-finite frequency {rows[i][1][0].strip()!r}; remove that line")
        raise ValueError(f"{src}: non-finite response at line {no}, column {cols[j]!r} ({D[i, 0]:.6g} Hz): "
                         f"{rows[i][1][j].strip()!r}; re-measure or drop that line")
    f = D[:, 0]
    R = np.empty((len(names), f.size), complex)
    for i, (kind, j) in enumerate(zip(kinds, first)):
        a, b = D[:, j], D[:, j + 1]
        if kind == "reim":
            R[i] = a + 1j * b
        else:
            with np.errstate(over="ignore", invalid="ignore"):
                R[i] = 10 ** (a / 20) * np.exp(1j * np.radians(b))
            if not np.all(np.isfinite(R[i])):
                k = int(np.flatnonzero(~np.isfinite(R[i]))[0])
                raise ValueError(f"{src}: line {rows[k][0]}, unit {names[i]!r}: {a[k]:.6g} dB, {b[k]:.6g} deg is no "
                                 "finite response; check the numbers")
    coh = None if coh_cols[0] is None else D[:, coh_cols].T
    return validate_frf(f, R, Ts_use, src, names, keys["units"][0] if "units" in keys else "", meta=meta,
                        coherence=coh)


def _number(s: str) -> float:
    """A CSV cell as a float: Python's float syntax without digit-group underscores (``1_0`` is not
    10 in a CSV file: a spreadsheet never writes it)."""
    if "_" in s:
        raise ValueError(s)
    return float(s)


def _is_float(s: str) -> bool:
    try:
        _number(s)
    except ValueError:
        return False
    return True


def _check_own_meta(meta: dict, where: str) -> None:
    """The keys a file layout carries itself must not come again in its JSON metadata: which
    of two ``units`` is right cannot be told (the reader would drop one silently)."""
    own = [k for k in _OWN_META if k in meta]
    if own:
        raise ValueError(f"{where} holds {own}, which the file carries itself (the units and unit-name "
                         "entries, the file name as source); remove them from the metadata")


# ---------------------------------------------------------------------------------------------
# MATLAB
# ---------------------------------------------------------------------------------------------
def write_mat(path, frf: FRFData, units: str | None = None, unit_names=None) -> Path:
    """Write ``frf`` to a MATLAB ``.mat`` file (``scipy.io.savemat``).

    Variables: ``freq_hz`` (1 x F, Hz), ``response`` (n_units x F, complex), ``Ts`` (s),
    ``units`` (string), ``unit_names`` (cell array of strings), and when present ``coherence``
    (n_units x F) and ``meta_json`` (the other entries of ``frf.meta`` as a JSON string; a
    value JSON cannot hold is left out with a ``UserWarning``). ``.mat`` is appended to a
    ``path`` without it (as ``scipy.io.savemat`` does) and the path written is returned; the file
    is written beside it first and moved into place when complete.
    """
    import scipy.io

    frf = _check_frf(frf)
    names = _names(frf, unit_names)
    units = str(frf.meta.get("units", "") if units is None else units)
    extra = _extra_meta(frf.meta)
    var = {"freq_hz": frf.freq_hz[None, :], "response": np.atleast_2d(frf.response),
           "Ts": float(frf.Ts), "units": units, "unit_names": np.array(names, dtype=object)}
    if frf.coherence is not None:
        var["coherence"] = np.atleast_2d(frf.coherence)
    if extra:
        var["meta_json"] = json.dumps(extra, allow_nan=False)
    path = _path(path)
    if path.suffix.lower() != ".mat":  # as scipy.io.savemat(appendmat=True) names the file
        path = path.with_name(path.name + ".mat")
    _atomic_write(path, lambda tmp: scipy.io.savemat(tmp, var, do_compression=True, appendmat=False))
    return path


def read_mat(path, Ts: float | None = None, freq_key: str = "freq_hz", response_key: str = "response",
             Ts_key: str = "Ts", real_ok: bool = False) -> FRFData:
    """Read FRFs from a ``.mat`` file (``scipy.io.loadmat``; MATLAB v7.3/HDF5 files are not read).

    ``freq_key`` names the frequency vector (Hz), ``response_key`` the complex responses, as
    ``(n_units, F)`` or ``(F, n_units)`` (the axis of length F is taken as frequency; a square
    array is read as ``(n_units, F)``), ``Ts_key`` the sampling time (s, a scalar or a
    one-element array), used unless ``Ts`` is given (they must agree if both are there).
    Optional ``units``, ``unit_names``, ``coherence`` and ``meta_json`` variables are read.

    A real ``response`` (no imaginary part) is refused: read as complex, every phase would be
    zero. Pass ``real_ok=True`` only if the response really is real.

    Raises ``ValueError`` for a file that is not a ``.mat`` file, missing variables, a ``Ts``
    of several values, not a number (text) or not positive and finite, ``units`` that is not
    one string, ``meta_json`` holding ``units``/``unit_names``/``source`` (the file's own
    variables), a real response without ``real_ok``, a frequency matrix, and every check of
    :func:`validate_frf`; ``TypeError`` for a ``real_ok`` that is not a bool or a key that is
    not a str.
    """
    import scipy.io

    src = os.fspath(_path(path))
    if not isinstance(real_ok, (bool, np.bool_)):
        raise TypeError(f"real_ok must be True or False, got {describe(real_ok)}")
    for kn, kv in (("freq_key", freq_key), ("response_key", response_key), ("Ts_key", Ts_key)):
        if not isinstance(kv, str):
            raise TypeError(f"{kn} must be the name of a variable in the file (a str), got {describe(kv)}")
    try:
        m = scipy.io.loadmat(path, squeeze_me=True)
    except NotImplementedError:
        raise ValueError(f"{src}: MATLAB v7.3 (HDF5) file; save it with save(..., '-v7') and read again") from None
    except OSError:
        raise
    except Exception as e:  # noqa: BLE001 - scipy raises several kinds for a file that is not .mat
        raise ValueError(f"{src}: not a MATLAB .mat file ({type(e).__name__}: {e}); save the data with MATLAB "
                         "save(..., '-v7') or scipy.io.savemat (for a CSV file use read_csv)") from None
    for k in (freq_key, response_key):
        if k not in m:
            keys = sorted(k_ for k_ in m if not k_.startswith("__"))
            raise ValueError(f"{src}: no variable {k!r}; variables are {keys}; pass freq_key=/response_key=")
    f = np.atleast_1d(_freq_vector(m[freq_key], src, repr(freq_key)))
    r = np.atleast_1d(np.asarray(m[response_key]))
    if r.dtype.kind not in "iufc":
        raise ValueError(f"{src}: {response_key!r} must be numeric (complex FRF values), got dtype {r.dtype}")
    if r.dtype.kind != "c" and not real_ok:
        raise ValueError(f"{src}: {response_key!r} is real (no imaginary part): an FRF has magnitude and phase, "
                         "and read as complex every phase would be 0. Store the complex response (MATLAB: "
                         "complex(re, im)); if the response really is real, pass real_ok=True")
    if r.ndim == 1:
        r = r[None]
    if r.ndim != 2:
        raise ValueError(f"{src}: {response_key!r} must be 2-D (n_units x F), got shape {r.shape}")
    if r.shape[1] != f.size and r.shape[0] == f.size:
        r = r.T
    Ts_file = None
    if Ts_key in m:
        v = np.asarray(m[Ts_key])
        if v.size != 1:
            raise ValueError(f"{src}: {Ts_key!r} has {v.size} values (shape {v.shape}); store one sampling time "
                             "in seconds")
        if v.dtype.kind not in "iuf":
            raise ValueError(f"{src}: {Ts_key!r} is not a number ({describe(v.reshape(()).item())}); store "
                             "the sampling time in seconds as a number")
        Ts_file = float(v.reshape(()))
        if not (np.isfinite(Ts_file) and Ts_file > 0):
            raise ValueError(f"{src}: {Ts_key!r} = {Ts_file!r}: the sampling time must be a positive, finite "
                             "number of seconds")
    if Ts is not None and Ts_file is not None and not np.isclose(check_Ts(Ts), Ts_file, rtol=1e-9, atol=0):
        raise ValueError(f"{src}: Ts={Ts!r} s given, but the file states {Ts_key} = {Ts_file!r} s")
    names = m.get("unit_names")
    if names is not None:
        names = [str(s) for s in np.atleast_1d(names)]
    units = ""
    if "units" in m and np.size(m["units"]):
        u = np.asarray(m["units"])
        if u.dtype.kind not in "US" or u.size != 1:
            raise ValueError(f"{src}: 'units' must be one string (e.g. 'nm/V'), got {describe(m['units'])}")
        units = str(u.reshape(()))
    coh = None
    if "coherence" in m:
        coh = np.atleast_1d(np.asarray(m["coherence"]))
        if coh.dtype.kind not in "iuf":
            raise ValueError(f"{src}: 'coherence' must be real numbers in [0, 1], got dtype {coh.dtype}")
        coh = coh.astype(float)
        coh = coh[None] if coh.ndim == 1 else coh
        if coh.shape != r.shape and coh.T.shape == r.shape:
            coh = coh.T
    meta = {}
    if "meta_json" in m:
        try:
            meta = json.loads(str(m["meta_json"]))
        except ValueError as e:
            raise ValueError(f"{src}: 'meta_json' is not valid JSON ({e})") from None
        if not isinstance(meta, dict):
            raise ValueError(f"{src}: 'meta_json' must hold a JSON object {{...}}, got {type(meta).__name__}")
        _check_own_meta(meta, f"{src}: 'meta_json'")
    return validate_frf(f, r, Ts if Ts is not None else Ts_file, src, names, units, meta=meta, coherence=coh)


# ---------------------------------------------------------------------------------------------
# python-control
# ---------------------------------------------------------------------------------------------
def to_frd(frf: FRFData) -> list[control.FrequencyResponseData]:
    """One SISO ``control.FrequencyResponseData`` per unit (``omega`` in rad/s, ``dt = Ts``), named
    by ``meta["unit_names"]`` (else ``unit0``, ``unit1``, ...): :meth:`FRFData.to_frd
    <hddlib.frequency.FRFData.to_frd>` of each unit. ``frf`` must state its ``Ts``."""
    frf = _check_frf(frf)
    return [frf.to_frd(i, name=nm) for i, nm in enumerate(_names(frf, None))]


def from_frd(frd, Ts: float | None = None, units: str = "") -> FRFData:
    """A population from ``control.FrequencyResponseData``: one SISO FRD per unit (a list) or one
    FRD with ``n_units`` outputs and one input. All units must share one frequency grid.

    ``Ts`` defaults to the FRD's ``dt`` (which must then be a positive number). An FRD with
    ``dt = None`` or ``dt = True`` states no sampling time: pass ``Ts``. An FRD with ``dt = 0``
    (continuous time, python-control's default when no ``dt`` is given) is refused, alone, with
    ``Ts`` or beside sampled FRDs: build the FRD of a measurement with its sampling time,
    ``control.FrequencyResponseData(response, omega, dt=Ts)``. Raises ``TypeError`` for other
    objects (and a ``units`` that is not a str) and ``ValueError`` for differing grids or sampling times, no
    sampling time at all, a continuous FRD, a MIMO
    FRD, and every check of :func:`validate_frf`.
    """
    items = list(frd) if isinstance(frd, (list, tuple)) else [frd]
    if not items:
        raise ValueError("frd is empty")
    R, names, w0, dts, cont, unstated = [], [], None, {}, [], []
    label = (lambda j: f"frd[{j}]") if isinstance(frd, (list, tuple)) else (lambda j: "frd")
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
        if d.dt is None or d.dt is True:
            unstated.append(j)
            continue  # no sampling time stated
        if d.dt is False or d.dt == 0:
            cont.append(j)
        else:
            dts.setdefault(float(d.dt), j)
    fix = "build the FRD of a measurement with its sampling time: control.FrequencyResponseData(response, omega, dt=Ts)"
    if cont and dts:
        T, j = next(iter(dts.items()))
        raise ValueError(f"{label(cont[0])} is continuous-time (dt=0) but {label(j)} is sampled (dt={T!r} s): "
                         f"continuous and sampled FRDs do not mix; {fix}")
    if cont:
        given = f"; Ts={Ts!r} s does not make a continuous FRD sampled" if Ts is not None else ""
        raise ValueError(f"{label(cont[0])} is continuous-time (dt=0, python-control's default when no dt is "
                         f"given), not a sampled measurement{given}; {fix}")
    if len(dts) > 1:
        (T0, j0), (T1, j1) = list(dts.items())[:2]
        raise ValueError(f"{label(j0)} has dt={T0!r} s but {label(j1)} dt={T1!r} s: the units of one population "
                         "share one sampling time; resample or measure them at one Ts")
    Ts_frd = next(iter(dts)) if dts else None
    if Ts_frd is None and Ts is None:
        raise ValueError(f"{label(unstated[0])} states no sampling time (dt={items[unstated[0]].dt!r}); pass "
                         f"Ts= (s), or {fix}")
    if Ts is not None and Ts_frd is not None and not np.isclose(check_Ts(Ts), Ts_frd, rtol=1e-9, atol=0):
        raise ValueError(f"Ts={Ts!r} s given, but the FRD has dt={Ts_frd!r} s")
    if len(set(names)) != len(names):
        names = [f"unit{i}" for i in range(len(names))]
    if not isinstance(units, str):
        raise TypeError(f"units must be a str (e.g. 'nm/V'), got {describe(units)}")
    R = np.array(R)
    if w0.ndim == 1 and w0.size > 1 and np.all(np.isfinite(w0)) and np.unique(w0).size == w0.size:
        o = np.argsort(w0, kind="stable")  # an FRD may hold its lines in any order: keep each with its value
        w0, R = w0[o], R[:, o]
    return validate_frf(w0 / (2 * np.pi), R, Ts if Ts is not None else Ts_frd, "frd", names, units)
