"""Execute notebooks in place, saving outputs and widget state (nbval's references).

Usage: ``python tools/run_notebook.py book/part/chapter.ipynb [...]``

Each notebook runs with nbclient in its own folder (as Jupyter Book and nbval run it), with
``store_widget_state=True`` so that the rendered page can show the widgets, and with
``MPLBACKEND`` removed from the environment (it changes figure outputs; see facts.md) and one
BLAS thread (:data:`SINGLE_THREAD`).

Inline expressions of the prose: every ``{eval}`expr``` of a markdown cell is evaluated in the
kernel when the run reaches that cell (after the code cells above it, as JupyterLab does when the
reader runs the cell; a cell that names a value glued further down is evaluated after the last
cell), and the results are stored in the cell's ``metadata.user_expressions`` in
the format of jupyterlab-myst (``[{"expression": ..., "result": {"status", "data", "metadata"}}]``).
JupyterLab shows them without a kernel; the book renders them (``tools/myst_lab.py``, the Sphinx
side). An expression that raises stops the run with the cell's number.

Figures: the kernel stores each figure at twice its display size (``hddlib.plotting.use_style``
selects the inline backend's retina format). Before the notebook is written, each such PNG is
re-encoded with a palette of at most 256 colours (median cut, no dithering; :func:`compact_figures`)
when that is smaller, which for line plots is about 2.5 times smaller and looks the same; the size
and its display-size metadata do not change. ``--compact-only`` applies that to notebooks as they
are, without executing them.
"""

from __future__ import annotations

import base64
import hashlib
import io
import os
import re
import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

from hddlib.config import blas_env

sys.path.insert(0, str(Path(__file__).resolve().parent))
from kernels import EncryptedKernelManager  # noqa: E402

#: One BLAS thread in every kernel, as in `make test`: a multi-threaded BLAS sums in an order that
#: depends on the thread count, and the iterative designs carry that rounding to printed digits
#: (seen: the Kinney chapter's SDP gamma 0.6129 with one thread, 0.6131 with two).
SINGLE_THREAD = blas_env(1)
os.environ.update(SINGLE_THREAD)


def _cell_timeout(cell) -> int:
    """Widget cells (tagged nbval-ignore-output) get 30 s. nbclient 0.11 sometimes waits idle for the
    whole cell timeout after a cell that opens widget comms, with every output already received and
    no error; a short timeout caps that stall. Other cells get nbval's own limit, 2000 s (the
    Bagherieh chapter's precomputed designs take about 10 minutes on two loaded cores)."""
    return 30 if "nbval-ignore-output" in cell.get("metadata", {}).get("tags", []) else 2000


#: An inline expression of MyST markdown: {eval}`expr` (the expression holds no backtick).
EVAL_ROLE = re.compile(r"\{eval\}`([^`]+)`")


def eval_expressions(source: str) -> list[str]:
    """The distinct ``{eval}`` expressions of a markdown source, in order of first use."""
    return list(dict.fromkeys(m.strip() for m in EVAL_ROLE.findall(source)))


class InlineEvalError(RuntimeError):
    """An ``{eval}`` expression of a markdown cell raised in the kernel."""


class Client(NotebookClient):
    """nbclient's client that also evaluates the ``{eval}`` expressions of markdown cells, in order."""

    async def async_execute_cell(self, cell, cell_index, execution_count=None, store_history=True):
        if cell.cell_type == "markdown":
            try:
                await self._eval_markdown(cell, cell_index)
            except InlineEvalError:
                # prose that names a value computed further down (the static book allows it):
                # evaluated once the last cell has run
                self._deferred = getattr(self, "_deferred", []) + [(cell, cell_index)]
            out = cell
        else:
            out = await super().async_execute_cell(cell, cell_index, execution_count, store_history)
        if cell_index == len(self.nb.cells) - 1:
            for c, i in getattr(self, "_deferred", []):
                await self._eval_markdown(c, i)  # raises if the value is still missing
            self._deferred = []
        return out

    async def _eval_markdown(self, cell, cell_index: int) -> None:
        exprs = eval_expressions(cell.source)
        if not exprs:
            cell.metadata.pop("user_expressions", None)
            return
        msg_id = self.kc.execute("", silent=True, store_history=False,
                                 user_expressions={str(i): e for i, e in enumerate(exprs)})
        reply = await self.async_wait_for_reply(msg_id, cell)
        results = (reply or {}).get("content", {}).get("user_expressions", {})
        stored = []
        for i, e in enumerate(exprs):
            r = results.get(str(i))
            if r is None or r.get("status") != "ok":
                why = "no reply" if r is None else f"{r.get('ename')}: {r.get('evalue')}"
                raise InlineEvalError(f"markdown cell {cell_index}: {{eval}}`{e}` failed ({why})")
            stored.append({"expression": e, "result": {"status": "ok", "data": dict(r.get("data", {})),
                                                       "metadata": dict(r.get("metadata", {}))}})
        cell.metadata["user_expressions"] = stored


def _palette_png(raw: bytes) -> bytes | None:
    """``raw`` re-encoded as a palette PNG of <= 256 colours, or ``None`` if it is one already, has
    transparent pixels, or would not get smaller."""
    from PIL import Image

    im = Image.open(io.BytesIO(raw))
    if im.mode not in ("RGB", "RGBA"):
        return None
    if im.mode == "RGBA":
        if im.getchannel("A").getextrema()[0] < 255:
            return None
        im = im.convert("RGB")
    q = im.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    out = io.BytesIO()
    q.save(out, format="PNG", optimize=True)
    return out.getvalue() if out.tell() < len(raw) else None


def compact_figures(nb) -> tuple[int, int]:
    """Re-encode the PNG figure outputs of ``nb`` in place (see the module docstring); returns the
    bytes before and after."""
    before = after = 0
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            data = out.get("data", {})
            if "image/png" not in data:
                continue
            raw = base64.b64decode(data["image/png"])
            new = _palette_png(raw)
            before += len(raw)
            if new is not None:
                data["image/png"] = base64.b64encode(new).decode("ascii")
                raw = new
            after += len(raw)
    return before, after


def run(path: Path, timeout: int = 600) -> float:
    nb = nbformat.read(path, as_version=4)
    for i, cell in enumerate(nb.cells):  # cells added by hand lack the id nbformat 4.5 requires
        if not cell.get("id"):
            cell["id"] = hashlib.sha1(f"{path.name}:{i}:{cell.source}".encode()).hexdigest()[:12]
    t0 = time.perf_counter()
    client = Client(
        nb,
        timeout=timeout,
        timeout_func=_cell_timeout,
        kernel_name="python3",
        kernel_manager_class=EncryptedKernelManager,
        resources={"metadata": {"path": str(path.parent)}},
        store_widget_state=True,
    )
    client.execute()
    compact_figures(nb)
    nbformat.write(nb, path)
    return time.perf_counter() - t0


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__)
        return 2
    if argv[0] == "--compact-only":
        for p in argv[1:]:
            nb = nbformat.read(p, as_version=4)
            b, a = compact_figures(nb)
            nbformat.write(nb, p)
            print(f"{p}: figures {b / 1e6:.2f} MB -> {a / 1e6:.2f} MB")
        return 0
    os.environ.pop("MPLBACKEND", None)
    for p in argv:
        dt = run(Path(p))
        print(f"executed {p} in {dt:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
