"""Package-wide settings of ``hddlib``: one place, as python-control's ``control.config.defaults``.

:data:`defaults` holds the settings that more than one module reads; the functions below read it
at the time of the call, so a change applies to every later computation:

``"blas_threads"`` (default ``1``)
    The number of threads of the BLAS and OpenMP libraries (OpenBLAS, MKL, libgomp) while
    ``hddlib`` computes: its products are of about a hundred rows, where threads cost more than
    they save (the SIMO1 design of the Bagherieh chapter: 15 s with two threads against 5 s with
    one, on a two-core machine), and a multi-threaded BLAS sums in an order that depends on the
    thread count, which iterative designs carry into their printed digits. One thread gives the
    numbers of the book on any machine.

Three ways to apply it:

* :func:`blas_threads` -- a context manager limiting the BLAS threads of this process
  (``threadpoolctl``), and :func:`with_blas_threads`, the same as a decorator (the designs and
  the exact LTI routines of :mod:`hddlib.lti` are decorated with it);
* :func:`blas_env` and :func:`blas_threads_env` -- the environment variables that give a process
  started later (a worker of ``hddlib reproduce``, a notebook kernel) the same count: a BLAS reads
  them once, when it loads.

The numerical tolerances and solver settings stay with the routines that use them (e.g.
``hddlib.datadriven.conic.CLARABEL_SETTINGS``, ``hddlib.datadriven.iterations.DESIGN_TOL``):
each is read by one module only.

Examples
--------
>>> from hddlib import config
>>> config.defaults["blas_threads"]
1
>>> config.blas_env()
{'OPENBLAS_NUM_THREADS': '1', 'OMP_NUM_THREADS': '1', 'MKL_NUM_THREADS': '1'}
>>> with config.blas_threads():   # BLAS on one thread inside the block, restored after it
...     pass
"""

from __future__ import annotations

import functools
import numbers
import os
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["defaults", "reset_defaults", "blas_threads", "with_blas_threads", "blas_env", "blas_threads_env",
           "BLAS_ENV_VARS"]

_DEFAULTS: dict[str, Any] = {"blas_threads": 1}

#: The settings of ``hddlib`` (see the module's text for each key); change a value in place,
#: ``defaults["blas_threads"] = 2``, and :func:`reset_defaults` to go back.
defaults: dict[str, Any] = dict(_DEFAULTS)

#: The environment variables that set the thread count of a BLAS/OpenMP library when it loads.
BLAS_ENV_VARS: tuple[str, ...] = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

_STATE = threading.local()  # .n: the limit of the innermost blas_threads block of this thread
_CONTROLLER: list = [None, -1]  # threadpoolctl.ThreadpoolController, len(sys.modules) when made


def reset_defaults() -> None:
    """Restore every entry of :data:`defaults` to its value at import (and drop unknown keys)."""
    defaults.clear()
    defaults.update(_DEFAULTS)


def _thread_count(n: int | None) -> int:
    """``n``, or ``defaults["blas_threads"]`` for ``None``, checked: an integer ``>= 1``."""
    name = "n"
    if n is None:
        if "blas_threads" not in defaults:
            raise KeyError("hddlib.config.defaults has no 'blas_threads' entry; call hddlib.config.reset_defaults()")
        n, name = defaults["blas_threads"], "hddlib.config.defaults['blas_threads']"
    if isinstance(n, bool) or not isinstance(n, numbers.Integral):
        raise TypeError(f"{name} must be a whole number of threads >= 1, got {n!r} ({type(n).__name__}); "
                        "pass e.g. 1")
    if n < 1:
        raise ValueError(f"{name} must be >= 1 (a number of threads), got {n!r}; pass e.g. 1")
    return int(n)


def _threadpool_controller():
    """The process's ``threadpoolctl.ThreadpoolController``, made again when modules were imported
    since (a new extension may have loaded a BLAS or OpenMP runtime)."""
    from threadpoolctl import ThreadpoolController

    k = len(sys.modules)
    if _CONTROLLER[0] is None or _CONTROLLER[1] != k:
        _CONTROLLER[0], _CONTROLLER[1] = ThreadpoolController(), k
    return _CONTROLLER[0]


@contextmanager
def blas_threads(n: int | None = None) -> Iterator[None]:
    """Limit the BLAS and OpenMP libraries of this process to ``n`` threads while the block runs.

    ``threadpoolctl``'s ``limit(limits=n)`` on every loaded library (``threadpool_limits(n)``),
    restored when the block ends, also on an exception. A block nested in one with the same
    limit (in the same thread) changes nothing, so decorated functions calling each other set
    the limit once. The scan of the loaded libraries (``threadpoolctl.ThreadpoolController``,
    about 10 ms once the book's stack is imported) is made once, and again only after new modules
    were imported.

    Parameters
    ----------
    n : int, optional
        Threads, ``>= 1``; ``None`` (the default) takes ``defaults["blas_threads"]`` (``1``).

    Raises
    ------
    TypeError
        ``n`` (or the default) is not an integer.
    ValueError
        ``n`` (or the default) is below 1.

    Examples
    --------
    >>> from threadpoolctl import threadpool_info
    >>> with blas_threads(1):
    ...     print({d["num_threads"] for d in threadpool_info()} <= {1})
    True
    """
    n = _thread_count(n)
    outer = getattr(_STATE, "n", None)
    if outer == n:
        yield
        return
    _STATE.n = n
    try:
        with _threadpool_controller().limit(limits=n):
            yield
    finally:
        _STATE.n = outer


def with_blas_threads(fn):
    """Decorator: run ``fn`` inside ``blas_threads()``, with ``defaults["blas_threads"]`` threads
    read at each call (see :func:`blas_threads`); a call nested in a block with that limit runs
    ``fn`` directly. ``hddlib.lti._one_blas_thread`` and ``hddlib.datadriven._blas.one_blas_thread``
    (the designs, the exact LTI routines) are this decorator."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        if getattr(_STATE, "n", None) == defaults.get("blas_threads", 0):  # nested: the limit is set
            return fn(*args, **kwargs)
        with blas_threads():
            return fn(*args, **kwargs)

    return wrapper


def blas_env(n: int | None = None) -> dict[str, str]:
    """The environment that gives a process started with it ``n`` BLAS threads.

    ``{variable: str(n)}`` for each of :data:`BLAS_ENV_VARS`; ``n`` as in :func:`blas_threads`
    (``None``: ``defaults["blas_threads"]``). Pass it on, e.g. ``dict(os.environ, **blas_env())``
    for ``subprocess.run(..., env=...)``."""
    n = _thread_count(n)
    return {v: str(n) for v in BLAS_ENV_VARS}


@contextmanager
def blas_threads_env(n: int | None = None) -> Iterator[None]:
    """Set the variables of ``blas_env(n)`` (:func:`blas_env`) in ``os.environ`` while the block
    runs, then restore each variable (unset if it was unset).

    A BLAS reads these variables when it loads, so this sets the thread count of the processes
    started inside the block (a ``ProcessPoolExecutor`` with the ``spawn`` context, a notebook
    kernel); in this process, use :func:`blas_threads`. ``hddlib.reproduce.one_blas_thread_env``
    is this function (an alias)."""
    env = blas_env(n)
    saved = {v: os.environ.get(v) for v in env}
    os.environ.update(env)
    try:
        yield
    finally:
        for v, val in saved.items():
            if val is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = val
