"""A dual-stage controller saved to a file, as the yield engine reads it, and read back.

A line engineer ships one controller to every drive; designing the capstone's controllers takes
minutes, so :func:`save_controller` writes the controller once, in the form
:mod:`hddlib.production` evaluates, and :func:`load_controller` reads it back, validated, in
milliseconds (``python -m hddlib yield --controller FILE``).

File format (JSON, ``"format": "hddlib-controller"``, ``"version": 1``):

* ``Ts``: sampling time of the controller (s);
* ``kbar``: the composite controller ``e -> [u_v, u_m]`` (one input, two outputs) as real
  state-space matrices ``A`` (n x n), ``B`` (n x 1), ``C`` (2 x n), ``D`` (2 x 1), in benchmark
  input units; a controller given as ``Kv``, ``Km`` (sensitivity decoupling, optional
  ``pzt_model``) is stored as its composite (:func:`hddlib.production.prepare_controller`'s
  reduction), so both forms give the same yield bit for bit;
* ``multirate`` and ``fm_vcm``, ``fm_pzt``: the multirate output filters at ``Ts/multirate``
  (``A, B, C, D`` of one input and one output) or ``null``;
* ``name`` and ``design``: free text (the design's facts, e.g. its name and its weights);
* ``hddlib_version``: the version that wrote the file (a record for the reader; loading does not
  check it, ``version`` above is the format's).

Numbers are written with Python's shortest round-trip representation, so loading gives the same
matrices bit for bit. A file of another format, a newer version, a matrix of the wrong shape or a
non-finite entry is refused on load with a ``ValueError`` naming the file and the field.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import control

    from .production import ControllerLike

__all__ = ["save_controller", "load_controller", "StoredController", "FORMAT", "VERSION"]

#: The ``"format"`` entry of a controller file.
FORMAT = "hddlib-controller"
#: The newest file version this module writes and reads.
VERSION = 1


@dataclass
class StoredController:
    """A controller read by :func:`load_controller`, in the form :mod:`hddlib.production` reads.

    Attributes
    ----------
    kbar : control.StateSpace
        The composite controller ``e -> [u_v, u_m]`` (one input, two outputs), discrete at
        ``Ts`` (the file's ``"Ts"``), in benchmark input units.
    fm_vcm, fm_pzt : control.StateSpace or None
        The multirate output filters of the VCM and PZT commands (one input, one output) at
        ``Ts/multirate``, or ``None``.
    multirate : int
        Multirate factor (>= 1; 1 when the file has none); above 1 at least one filter is given.
    name : str
        The name stored in the file (``""`` if it has none).
    design : dict
        The design's facts, free text: ``str`` keys and values.
    path : str
        The file it was read from, as given to ``load_controller``.
    """

    kbar: control.StateSpace
    fm_vcm: control.StateSpace | None
    fm_pzt: control.StateSpace | None
    multirate: int
    name: str = ""
    design: dict = field(default_factory=dict)
    path: str = ""

    @property
    def Ts(self) -> float:
        """Sampling time of the controller, s."""
        return float(self.kbar.dt)


def _mats_json(mats: tuple) -> dict:
    return {k: np.asarray(m, float).tolist() for k, m in zip("ABCD", mats)}


def save_controller(controller: ControllerLike | None, path: str | Path, name: str | None = None) -> Path:
    """Write ``controller`` to ``path`` (JSON, module docstring), atomically.

    Parameters
    ----------
    controller : object
        Anything :func:`hddlib.production.prepare_controller` accepts: ``kbar`` (e.g.
        :class:`hddlib.experiments.capstone.ShippedController`), or ``Kv``/``Km`` with optional
        ``pzt_model``, ``fm_vcm``, ``fm_pzt``, ``multirate`` (e.g. the hardware baseline);
        ``None`` for the hardware baseline.
    path : str or pathlib.Path
        File to write (its directory must exist); replaced as a whole (temporary file + rename).
    name : str, optional
        Name stored in the file (default: ``controller.design["name"]`` or the class name).

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    TypeError
        A controller the yield engine cannot read (the message of ``prepare_controller``).
    ValueError
        ``path`` in a directory that does not exist or is not writable.
    """
    from . import __version__
    from ._atomic import atomic_write_text
    from .production import controller_parts

    parts = controller_parts(controller)
    design = {k: str(v) for k, v in (getattr(controller, "design", None) or {}).items()}
    if name is None:
        name = design.get("name") or ("baseline" if controller is None else type(controller).__name__)
    doc = {"format": FORMAT, "version": VERSION, "name": str(name), "hddlib_version": __version__,
           "Ts": parts.Ts, "kbar": _mats_json(parts.kbar), "multirate": parts.multirate,
           "fm_vcm": None if parts.fm_vcm is None else _mats_json(parts.fm_vcm),
           "fm_pzt": None if parts.fm_pzt is None else _mats_json(parts.fm_pzt),
           "design": design}
    p = Path(path)
    if not p.parent.is_dir():
        raise ValueError(f"path {p}: directory {p.parent} does not exist; create it or choose another path")
    try:
        atomic_write_text(p, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    except OSError as exc:
        raise ValueError(f"path {p} could not be written ({exc.strerror or exc}); choose a writable path") from None
    return p


def _matrix(doc: dict, key: str, shape: tuple, where: str) -> np.ndarray:
    if key not in doc:
        raise ValueError(f"{where}: missing matrix {key!r}")
    try:
        m = np.array(doc[key], dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where}.{key} must be a list of lists of numbers") from None
    if m.size == 0:
        m = m.reshape(tuple(0 if s is None else s for s in shape))
    if m.ndim != 2 or any(s is not None and s != d for s, d in zip(shape, m.shape)):
        want = " x ".join("n" if s is None else str(s) for s in shape)
        raise ValueError(f"{where}.{key} must be {want}, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError(f"{where}.{key} has non-finite entries")
    return m


def _system(doc: Any, outputs: int, where: str) -> tuple:
    if not isinstance(doc, dict):
        raise ValueError(f"{where} must be an object with A, B, C, D")
    A = _matrix(doc, "A", (None, None), where)
    n = A.shape[0]
    if A.shape[1] != n:
        raise ValueError(f"{where}.A must be square, got shape {A.shape}")
    return (A, _matrix(doc, "B", (n, 1), where), _matrix(doc, "C", (outputs, n), where),
            _matrix(doc, "D", (outputs, 1), where))


def load_controller(path: str | Path) -> StoredController:
    """Read a controller file written by :func:`save_controller`, checking every field.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    StoredController
        Ready for :func:`hddlib.production.run_yield` (``controller=...``).

    Raises
    ------
    ValueError
        The file is missing or unreadable, not JSON, not a controller file (``"format"``), of a
        newer version, or has a missing, mis-shaped or non-finite field; the message names the
        file and the field.
    """
    import control

    p = Path(path)
    where = f"controller file {p}"
    try:
        text = p.read_text()
    except OSError as exc:
        raise ValueError(f"{where} cannot be read ({exc.strerror or exc}); write one with "
                         "hddlib.controller_store.save_controller(controller, path)") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{where} is not JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ValueError(f"{where} is not an hddlib controller file (no \"format\": \"{FORMAT}\"); "
                         "write one with hddlib.controller_store.save_controller")
    v = doc.get("version")
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise ValueError(f"{where}: \"version\" must be a positive integer, got {v!r}")
    if v > VERSION:
        raise ValueError(f"{where} is version {v}, newer than this hddlib reads ({VERSION}); upgrade hddlib")
    Ts = doc.get("Ts")
    if isinstance(Ts, bool) or not isinstance(Ts, (int, float)) or not (math.isfinite(Ts) and Ts > 0):
        raise ValueError(f"{where}: \"Ts\" must be a positive sampling time in s, got {Ts!r}")
    m = doc.get("multirate", 1)
    if isinstance(m, bool) or not isinstance(m, int) or m < 1:
        raise ValueError(f"{where}: \"multirate\" must be an integer >= 1, got {m!r}")
    kbar = _system(doc.get("kbar"), 2, f"{where}: kbar")
    fms = {}
    for key in ("fm_vcm", "fm_pzt"):
        d = doc.get(key)
        fms[key] = None if d is None else control.ss(*_system(d, 1, f"{where}: {key}"), float(Ts) / m)
    if m > 1 and fms["fm_vcm"] is None and fms["fm_pzt"] is None:
        raise ValueError(f"{where}: \"multirate\" is {m} but neither fm_vcm nor fm_pzt is given")
    design = doc.get("design") or {}
    if not isinstance(design, dict):
        raise ValueError(f"{where}: \"design\" must be an object")
    K = control.ss(*kbar, float(Ts))
    return StoredController(K, fms["fm_vcm"], fms["fm_pzt"], int(m), str(doc.get("name", "")),
                            {str(k): str(x) for k, x in design.items()}, str(p))
