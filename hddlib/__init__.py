"""hddlib: the algorithms of three HDD servo-control papers and a simulated dual-stage drive.

* :mod:`hddlib.hardware` — the simulated drive (models, variability, disturbances, FRF rig, servo
  simulator).
* :mod:`hddlib.overbound` — spectral over-bounding of FRF data (Kinney, de Callafon, de Oliveira).
* :mod:`hddlib.datadriven` — mixed H2/H-infinity data-driven design (Bagherieh & Horowitz).
* :mod:`hddlib.youla` — reduced-complexity Youla parameterisation (Chen & Tomizuka).
* :mod:`hddlib.frequency`, :mod:`hddlib.plotting`, :mod:`hddlib.reproduce` — shared pieces.
"""

from __future__ import annotations

import importlib
import os

__version__ = "0.1.0"

# ``import hddlib`` loads nothing heavy (no SciPy, python-control, numba or cvxpy): each subpackage or
# module is imported the first time it is used, as ``hddlib.frequency`` after ``import hddlib``, or
# ``from hddlib import datadriven``.
_SUBMODULES = tuple(sorted(
    n[:-3] if n.endswith(".py") else n for n in os.listdir(__path__[0])
    if not n.startswith(("_", ".")) and (n.endswith(".py") or os.path.isfile(os.path.join(__path__[0], n, "__init__.py")))))
__all__ = ["__version__", *_SUBMODULES]


def __getattr__(name: str):
    if name in _SUBMODULES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_SUBMODULES))
