"""Execute the book's notebooks under a forced OpenBLAS kernel and list every output that differs.

Usage: ``python tools/kernel_diff.py KERNEL [notebook ...] [--jobs N] [--report FILE]``

A diagnostic for the portability check (``make portability KERNEL=...`` runs the strict test
suite itself): each notebook is copied to a temporary folder beside it, executed there with
``OPENBLAS_CORETYPE=KERNEL`` (and ``NUMBA_CPU_NAME=generic`` with ``--generic-numba``), and the text
of every output (streams, ``text/plain``, ``text/html``) is compared with the committed one after
the nbval sanitizers of ``book/sanitize.cfg``. The report shows the whole differing text of each
cell, where nbval stops at the first differing line. Nothing in the repository is modified.

The kernel is forced here only, by hand: tests and CI keep the machine's own settings.
"""

from __future__ import annotations

import argparse
import configparser
import difflib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import nbformat

from hddlib.config import blas_env

ROOT = Path(__file__).resolve().parents[1]


def _sanitizers() -> list[tuple[re.Pattern, str]]:
    cp = configparser.ConfigParser()
    cp.read(ROOT / "book" / "sanitize.cfg")
    return [(re.compile(cp[s]["regex"]), cp[s]["replace"]) for s in cp.sections()]


SAN = _sanitizers()


def _text(cell) -> str:
    parts = []
    for o in cell.get("outputs", []):
        if o.get("output_type") == "stream":
            parts.append(o.get("text", ""))
        elif o.get("output_type") in ("execute_result", "display_data"):
            d = o.get("data", {})
            if "text/plain" in d and "application/vnd.jupyter.widget-view+json" not in d:
                parts.append(d["text/plain"] if isinstance(d["text/plain"], str) else "".join(d["text/plain"]))
        elif o.get("output_type") == "error":
            parts.append(f"ERROR {o.get('ename')}: {o.get('evalue')}")
    # consecutive stream chunks are one text (their split is the kernel's timing); empty glue
    # outputs carry nothing
    s = "".join(p if p.endswith("\n") else p + "\n" for p in parts if p)
    for rx, rep in SAN:
        s = rx.sub(rep, s)
    return s


def _execute(nb_path: Path, env: dict) -> Path:
    tmp = Path(tempfile.mkdtemp(prefix=".kdiff-", dir=nb_path.parent))
    out = tmp / nb_path.name
    shutil.copy(nb_path, out)
    cmd = [sys.executable, str(ROOT / "tools" / "run_notebook.py"), str(out)]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=str(nb_path.parent))
    if r.returncode != 0:
        print(r.stdout[-2000:], r.stderr[-4000:], file=sys.stderr)
    return out


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kernel", help="OpenBLAS kernel family, e.g. Sandybridge, Haswell, Prescott ('' = default)")
    ap.add_argument("notebooks", nargs="*")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--generic-numba", action="store_true", help="also set NUMBA_CPU_NAME=generic")
    ap.add_argument("--report", default=None, help="write the report to this file as well")
    a = ap.parse_args(argv)
    nbs = [Path(p).resolve() for p in a.notebooks] or sorted((ROOT / "book").glob("*/*.ipynb"))
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)
    env.update(blas_env(1))
    if a.kernel:
        env["OPENBLAS_CORETYPE"] = a.kernel
    if a.generic_numba:
        env["NUMBA_CPU_NAME"] = "generic"
    t0 = time.perf_counter()
    with ThreadPoolExecutor(max(1, a.jobs)) as ex:
        outs = list(ex.map(lambda p: _execute(p, env), nbs))
    lines, ndiff, ncells = [], 0, 0
    for ref_p, new_p in zip(nbs, outs):
        ref, new = nbformat.read(ref_p, 4), nbformat.read(new_p, 4)
        code_i = 0
        for rc, nc in zip(ref.cells, new.cells):
            if rc.cell_type != "code":
                continue
            code_i += 1
            if "nbval-ignore-output" in rc.get("metadata", {}).get("tags", []):
                continue
            ncells += 1
            a_, b_ = _text(rc), _text(nc)
            if a_ != b_:
                ndiff += 1
                lines.append(f"=== {ref_p.relative_to(ROOT)} code cell {code_i} (source starts: "
                             f"{rc.source.strip().splitlines()[0][:60] if rc.source.strip() else ''})")
                lines += list(difflib.unified_diff(a_.splitlines(), b_.splitlines(), "committed", a.kernel or
                                                   "default", lineterm="", n=0))[2:]
        shutil.rmtree(new_p.parent, ignore_errors=True)
    lines.append(f"{ndiff} of {ncells} compared cells differ under OPENBLAS_CORETYPE={a.kernel or '(default)'}"
                 f"{' NUMBA_CPU_NAME=generic' if a.generic_numba else ''} ({time.perf_counter() - t0:.0f} s)")
    text = "\n".join(lines)
    print(text)
    if a.report:
        Path(a.report).write_text(text + "\n")
    return 1 if ndiff else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
