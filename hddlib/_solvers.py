"""Solver incidents shared by the conic code of :mod:`hddlib.datadriven` and :mod:`hddlib.overbound`.

A module of its own, importing nothing from ``hddlib``, so that both packages use the one
implementation without importing each other.
"""

from __future__ import annotations

__all__ = ["is_solver_panic"]


def is_solver_panic(exc: BaseException) -> bool:
    """True for a Rust panic surfacing from Clarabel (``pyo3_runtime.PanicException``).

    That exception derives from ``BaseException``, so ``except Exception`` does not catch it; we
    recognise it by its class name and never swallow ``KeyboardInterrupt``/``SystemExit``.
    Re-exported as ``hddlib.datadriven.is_solver_panic`` and ``hddlib.overbound.is_solver_panic``
    (the same function).

    Parameters
    ----------
    exc : BaseException
        The exception a solve raised.

    Returns
    -------
    bool
        Whether ``exc`` is a panic of a pyo3 extension (Clarabel through its own interface or
        through cvxpy).

    Examples
    --------
    >>> class PanicException(BaseException):
    ...     pass
    >>> is_solver_panic(PanicException("index out of bounds")), is_solver_panic(ValueError())
    (True, False)
    """
    return type(exc).__name__ == "PanicException"
