"""Kernels for the book's notebook runs, talking over CurveZMQ-encrypted TCP.

A kernel started by a manager that provisions no CurveZMQ keys warns, at every start, that it
"is running over TCP without encryption". jupyter_client (>= 8.10) provisions the keys when the
manager's ``transport_encryption`` is ``"auto"`` and the kernelspec declares ``curve`` support
(ipykernel's does); the default is ``"disabled"``. The two places that start the book's kernels
use ``"auto"`` (nbval discards its kernels' stderr, so it shows no such warning):

* ``tools/run_notebook.py`` (nbclient): :class:`EncryptedKernelManager` as its kernel manager;
* JupyterLab (``make lab``, ``tools/lab_check.py``): :data:`LAB_ARGS` on the command line.
"""

from __future__ import annotations

from jupyter_client.manager import KernelManager
from traitlets import default

#: JupyterLab's command-line setting with the same effect (applies to its kernel managers, which
#: derive from ``KernelManager``).
LAB_ARGS = ("--KernelManager.transport_encryption=auto",)


class EncryptedKernelManager(KernelManager):
    """``jupyter_client.KernelManager`` with ``transport_encryption = "auto"`` by default."""

    @default("transport_encryption")
    def _transport_encryption_default(self) -> str:
        return "auto"

