"""Execute notebooks in place, saving outputs and widget state (nbval's references).

Usage: ``python tools/run_notebook.py book/part/chapter.ipynb [...]``

Each notebook runs with nbclient in its own folder (as Jupyter Book and nbval run it), with
``store_widget_state=True`` so that the rendered page can show the widgets, and with
``MPLBACKEND`` removed from the environment (it changes figure outputs; see facts.md) and one
BLAS thread (:data:`SINGLE_THREAD`).
"""

from __future__ import annotations

import hashlib
import os
import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

#: One BLAS thread in every kernel, as in `make test`: a multi-threaded BLAS sums in an order that
#: depends on the thread count, and the iterative designs carry that rounding to printed digits
#: (seen: the Kinney chapter's SDP gamma 0.6129 with one thread, 0.6131 with two).
SINGLE_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
os.environ.update(SINGLE_THREAD)


def _cell_timeout(cell) -> int:
    """Widget cells (tagged nbval-ignore-output) get 30 s. nbclient 0.11 sometimes waits idle for the
    whole cell timeout after a cell that opens widget comms, with every output already received and
    no error; a short timeout caps that stall. Other cells keep the long default."""
    return 30 if "nbval-ignore-output" in cell.get("metadata", {}).get("tags", []) else 600


def run(path: Path, timeout: int = 600) -> float:
    nb = nbformat.read(path, as_version=4)
    for i, cell in enumerate(nb.cells):  # cells added by hand lack the id nbformat 4.5 requires
        if not cell.get("id"):
            cell["id"] = hashlib.sha1(f"{path.name}:{i}:{cell.source}".encode()).hexdigest()[:12]
    t0 = time.perf_counter()
    client = NotebookClient(
        nb,
        timeout=timeout,
        timeout_func=_cell_timeout,
        kernel_name="python3",
        resources={"metadata": {"path": str(path.parent)}},
        store_widget_state=True,
    )
    client.execute()
    nbformat.write(nb, path)
    return time.perf_counter() - t0


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__)
        return 2
    os.environ.pop("MPLBACKEND", None)
    for p in argv:
        dt = run(Path(p))
        print(f"executed {p} in {dt:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
