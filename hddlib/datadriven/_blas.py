"""One BLAS thread for the data-driven designs.

Every step of the designs works on dense matrices of about a hundred rows (the reduced systems of
:mod:`~hddlib.datadriven.lifted_ipm`, the per-line products). At that size OpenBLAS's threads cost
far more than they save: the SIMO1 design of the Bagherieh chapter took 15 s with two threads
against 5 s with one, measured on a two-core machine. With one thread the iterates also do not
depend on the machine's thread setting.
"""

from __future__ import annotations

import functools
import threading

_state = threading.local()


def one_blas_thread(fn):
    """Run ``fn`` with BLAS limited to one thread (``threadpoolctl``); nested calls limit once."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        if getattr(_state, "depth", 0):
            return fn(*args, **kwargs)
        from threadpoolctl import threadpool_limits

        _state.depth = 1
        try:
            with threadpool_limits(1):
                return fn(*args, **kwargs)
        finally:
            _state.depth = 0

    return wrapper
