"""One BLAS thread for the data-driven designs.

Every step of the designs works on dense matrices of about a hundred rows (the reduced systems of
:mod:`~hddlib.datadriven.lifted_ipm`, the per-line products). At that size OpenBLAS's threads cost
far more than they save: the SIMO1 design of the Bagherieh chapter took 15 s with two threads
against 5 s with one, measured on a two-core machine. With one thread the iterates also do not
depend on the machine's thread setting.
"""

from __future__ import annotations

# One mechanism for the whole package: hddlib.lti's decorator (core layer; nested calls limit once).
from ..lti import _one_blas_thread as one_blas_thread

__all__ = ["one_blas_thread"]
