"""Issue 28: one settings place (:mod:`hddlib.config`) and one implementation per primitive.

Every public name that stays beside the one implementation is the same object, or a one-line
adapter giving the same result."""

from __future__ import annotations


# ---------------------------------------------------------------------------------------------
# is_solver_panic: hddlib._solvers, re-exported by datadriven and overbound
# ---------------------------------------------------------------------------------------------
def test_is_solver_panic_is_one_function():
    from hddlib import _solvers, datadriven, overbound
    from hddlib.datadriven import conic
    from hddlib.overbound import bounds

    f = _solvers.is_solver_panic
    assert datadriven.is_solver_panic is f and conic.is_solver_panic is f
    assert overbound.is_solver_panic is f and bounds.is_solver_panic is f

    PanicException = type("PanicException", (BaseException,), {})
    assert f(PanicException("boom"))
    assert not f(KeyboardInterrupt()) and not f(SystemExit()) and not f(RuntimeError("panic"))
