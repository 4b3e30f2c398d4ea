"""Strict JSON for numbers that may be infinite or NaN (JSON has neither).

A finite float is written as is; ``inf``, ``-inf`` and ``NaN`` as the strings ``"inf"``,
``"-inf"`` and ``"nan"``. The metrics of ``python -m hddlib reproduce`` (``metrics.json``) and the
summary and per-drive files of ``python -m hddlib yield`` are written this way; a reader gets the
numbers back with :func:`decode_number`. Re-exported by ``hddlib.reproduce``.
"""

from __future__ import annotations

import math
from typing import Any, SupportsFloat

__all__ = ["encode_number", "decode_number", "encode_tree"]

#: How non-finite numbers are written in ``metrics.json`` (JSON has no inf/NaN): explicit strings.
_NONFINITE = {"inf": float("inf"), "-inf": float("-inf"), "nan": float("nan")}


def encode_number(v: SupportsFloat | None) -> float | str | None:
    """A metric value for JSON: a finite float as is, ``inf``/``-inf``/``NaN`` as the strings
    ``"inf"``, ``"-inf"``, ``"nan"``, ``None`` as ``null``.

    >>> [encode_number(x) for x in (1.5, float("inf"), -float("inf"), float("nan"), None)]
    [1.5, 'inf', '-inf', 'nan', None]
    """
    if v is None:
        return None
    v = float(v)
    if math.isfinite(v):
        return v
    return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")


def decode_number(v: Any, where: str = "value") -> float | None:
    """Inverse of :func:`encode_number`; ``ValueError`` for anything else (a malformed file).

    >>> decode_number("-inf"), decode_number(2), decode_number(None)
    (-inf, 2.0, None)
    """
    if v is None:
        return None
    if isinstance(v, str) and v in _NONFINITE:
        return _NONFINITE[v]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{where} must be a number, null, 'inf', '-inf' or 'nan', got {v!r}")
    return float(v)


def encode_tree(obj: Any) -> Any:
    """``obj`` (nested dicts, lists, tuples, numbers, strings, numpy scalars) with every float
    through :func:`encode_number`, ready for ``json.dumps(..., allow_nan=False)``: strict JSON with
    the non-finite numbers as ``"inf"``, ``"-inf"``, ``"nan"``, as in ``metrics.json``.

    >>> encode_tree({"a": [1.0, float("nan")], "b": (True, 2, None, float("-inf"))})
    {'a': [1.0, 'nan'], 'b': [True, 2, None, '-inf']}
    """
    import numpy as np

    if isinstance(obj, dict):
        return {k: encode_tree(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [encode_tree(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return encode_number(obj)
    if isinstance(obj, np.ndarray):
        return encode_tree(obj.tolist())
    return obj
