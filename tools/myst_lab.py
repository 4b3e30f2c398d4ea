"""Numbers of the prose that show in JupyterLab and in the book: ``{eval}`` with stored results.

JupyterLab renders markdown cells with jupyterlab-myst, which knows MyST roles and directives and
the ``{eval}`` inline role, but not myst-nb's ``{glue:text}`` (jupyterlab-myst issue 165). myst-nb
1.4 knows ``{eval}`` only while it executes the notebook itself (``nb_execution_mode: inline``),
and the book is built from the committed outputs (``execute_notebooks: off``). One mechanism for
both:

* the markdown writes ``{eval}`glued("key", ".3g")``` (it wrote ``{glue:text}`key:.3g```); the
  notebook glues with :func:`hddlib.widgets.glue` (a drop-in for ``myst_nb.glue`` that keeps the
  value in the kernel), so the expression is valid in a live kernel;
* ``tools/run_notebook.py`` evaluates each ``{eval}`` when the run reaches its markdown cell and
  stores the result in the cell's ``metadata.user_expressions``, jupyterlab-myst's own format, so
  JupyterLab shows the numbers before the reader runs anything (and recomputes them when the reader
  runs the cell);
* Python cross-references, which jupyterlab-myst shows as their bare target
  (``~hddlib.youla.loop_transfer``), become MyST links that both render: ``{py:func}`~a.b.f``` is
  written ``[`f()`](#a.b.f)`` (myst-parser resolves ``#a.b.f`` to the API entry, a missing target
  is a ``-n`` warning; JupyterLab shows ``f()`` as code);
* this module is also a Sphinx extension (``local_extensions: {myst_lab: tools}`` in
  ``_config.yml``) whose ``eval`` role renders the stored result: the book shows what JupyterLab
  shows, and an ``{eval}`` without a stored result is a build warning (an error under ``-W``).

Usage::

    python tools/myst_lab.py convert book/chen/youla.ipynb [...]   # rewrite glue/py roles, the import
    python tools/myst_lab.py check book/**/*.ipynb                 # counts per notebook; exit 1 if
                                                                   # glue roles or unstored {eval}

A converted notebook must then be re-executed (``python tools/run_notebook.py NB``) to store the
results. The conversion leaves code outputs alone, so nbval's references do not change.
"""

from __future__ import annotations

import argparse
import functools
import json
import re
import sys
from pathlib import Path

#: {glue:text}`key` or {glue:text}`key:fmt` or {glue}`key` (cross-document ``doc::key`` refused).
GLUE_ROLE = re.compile(r"\{glue(?::text)?\}`([^`]+)`")
#: Any other glue role or directive (glue:md, glue:figure, glue:math ...): not converted.
OTHER_GLUE = re.compile(r"\{glue:(?!text\})[a-z]+\}|```\{glue")
EVAL_ROLE = re.compile(r"\{eval\}`([^`]+)`")
#: Python-domain roles: {py:func}`~a.b.f`, {py:class}`C <a.b.C>`, {func}`a.b.f` ...
PY_ROLE = re.compile(r"\{(?:py:)?(func|meth|class|mod|data|attr|obj|exc|const)\}`([^`]+)`")
IMPORT = re.compile(r"^from myst_nb import glue\s*$", re.M)
NEW_IMPORT = "from hddlib.widgets import glue, glued"


def _glued_call(body: str) -> str:
    if "::" in body:
        raise ValueError(f"cross-notebook glue {{glue:text}}`{body}` cannot be evaluated in this kernel")
    key, _, fmt = body.partition(":")
    key, fmt = key.strip(), fmt.strip()
    if not re.fullmatch(r"[\w.\-]+", key):
        raise ValueError(f"glue key {key!r} is not a plain name")
    return f'glued("{key}", "{fmt}")' if fmt else f'glued("{key}")'


def py_link(kind: str, body: str) -> str:
    """A MyST link to a Python object, shown as Sphinx shows the role (``~`` keeps the last part)."""
    m = re.fullmatch(r"(.*?)\s*<([^<>]+)>", body.strip(), re.S)
    if m:
        title, target = m.group(1).strip(), m.group(2).strip().lstrip("~!")
    else:
        target = body.strip().lstrip("~!")
        title = target.rsplit(".", 1)[-1] if body.strip().startswith("~") else target
        if kind in ("func", "meth"):
            title += "()"
    if not re.fullmatch(r"[\w.]+", target):
        raise ValueError(f"Python target {target!r} of {{py:{kind}}}`{body}` is not a dotted name")
    return f"[`{title}`](#{target})"


def convert_source(md: str) -> tuple[str, int, int]:
    """Markdown with ``{glue:text}`` roles written as ``{eval}`glued(...)``` and Python roles as
    links; returns the text and the two counts."""
    n = 0

    def sub(m: re.Match) -> str:
        nonlocal n
        n += 1
        return "{eval}`" + _glued_call(m.group(1)) + "`"

    out = GLUE_ROLE.sub(sub, md)
    out, k = PY_ROLE.subn(lambda m: py_link(m.group(1), m.group(2)), out)
    return out, n, k


def _source(cell: dict) -> str:
    src = cell.get("source", "")
    return "".join(src) if isinstance(src, list) else src


def convert(path: Path) -> dict:
    """Convert one notebook in place; returns counts. Code outputs are not touched."""
    nb = json.loads(path.read_text())
    roles = imports = pyrefs = 0
    for cell in nb["cells"]:
        src = _source(cell)
        if cell["cell_type"] == "markdown":
            if OTHER_GLUE.search(src):
                raise ValueError(f"{path}: a glue role/directive other than glue:text: {OTHER_GLUE.search(src)[0]}")
            new, k, kp = convert_source(src)
            roles += k
            pyrefs += kp
        elif cell["cell_type"] == "code":
            new, k = IMPORT.subn(NEW_IMPORT, src)
            imports += k
        else:
            continue
        if new != src:
            cell["source"] = new.splitlines(keepends=True)
    uses_glue = any("glue(" in _source(c) for c in nb["cells"] if c["cell_type"] == "code")
    if roles and not imports and not any(NEW_IMPORT in _source(c) for c in nb["cells"]):
        raise ValueError(f"{path}: {roles} glue roles but no `from myst_nb import glue` to replace; "
                         f"import glue, glued from hddlib.widgets by hand")
    if uses_glue and not imports and not any(NEW_IMPORT in _source(c) for c in nb["cells"]):
        raise ValueError(f"{path}: glue() is called but not imported from myst_nb")
    path.write_text(json.dumps(nb, indent=1, ensure_ascii=False) + "\n")
    return {"glue_roles": roles, "imports": imports, "py_roles": pyrefs}


def check(path: Path) -> dict:
    """Per-notebook counts: glue roles left, {eval} roles, and {eval} without a stored ok result."""
    nb = json.loads(path.read_text())
    out = {"glue_roles": 0, "py_roles": 0, "eval_roles": 0, "eval_unstored": 0, "unstored": []}
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] != "markdown":
            continue
        src = _source(cell)
        out["glue_roles"] += len(GLUE_ROLE.findall(src)) + len(OTHER_GLUE.findall(src))
        out["py_roles"] += len(PY_ROLE.findall(src))
        exprs = [e.strip() for e in EVAL_ROLE.findall(src)]
        out["eval_roles"] += len(exprs)
        stored = {u.get("expression"): u.get("result", {}) for u in cell.get("metadata", {}).get("user_expressions", [])}
        for e in dict.fromkeys(exprs):
            if stored.get(e, {}).get("status") != "ok":
                out["eval_unstored"] += 1
                out["unstored"].append(f"cell {i}: {e}")
    return out


# --------------------------------------------------------------------------------------------
# Sphinx: the eval role from the stored results
# --------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=64)
def _stored_results(path: str, mtime: float) -> dict[str, list[str]]:
    nb = json.loads(Path(path).read_text())
    table: dict[str, list[str]] = {}
    for cell in nb.get("cells", []):
        if cell.get("cell_type") != "markdown":
            continue
        for u in cell.get("metadata", {}).get("user_expressions", []):
            r = u.get("result", {})
            if r.get("status") == "ok" and "text/plain" in r.get("data", {}):
                table.setdefault(u["expression"], []).append(plain_text(r["data"]["text/plain"]))
    return table


def plain_text(text: str) -> str:
    """The text jupyterlab-myst shows for a ``text/plain`` result (surrounding quotes removed)."""
    m = re.fullmatch(r"(['\"])(.*)\1", text, re.S)
    return m.group(2) if m else text


def eval_role(name, rawtext, text, lineno, inliner, options=None, content=None):
    """``{eval}`expr``` rendered from the result ``tools/run_notebook.py`` stored in the cell."""
    from docutils import nodes

    document = inliner.document
    env = document.settings.env
    path = Path(env.doc2path(env.docname))
    expr = text.strip()

    def fail(why: str):
        msg = inliner.reporter.warning(f"{{eval}}`{expr}`: {why}", line=lineno)
        prb = inliner.problematic(rawtext, rawtext, msg)
        return [prb], [msg]

    if path.suffix != ".ipynb":
        return fail("the eval role needs a notebook with stored results (tools/myst_lab.py)")
    table = _stored_results(str(path), path.stat().st_mtime)
    texts = table.get(expr)
    if not texts:
        return fail("no stored result in the cell's user_expressions; re-run "
                    f"`python tools/run_notebook.py {path.name}`")
    if len(set(texts)) > 1:
        return fail(f"the notebook stores different results for it ({sorted(set(texts))}); use distinct keys")
    return [nodes.inline(texts[0], texts[0], classes=["pasted-text", "eval-text"])], []


def _register(app) -> None:
    app.add_role("eval", eval_role, override=True)  # after myst-nb's kernel-only eval role


def setup(app):
    app.connect("builder-inited", _register)
    return {"parallel_read_safe": True, "parallel_write_safe": True}


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("command", choices=["convert", "check"])
    ap.add_argument("notebooks", nargs="+", type=Path)
    a = ap.parse_args(argv)
    bad = 0
    for p in a.notebooks:
        if a.command == "convert":
            r = convert(p)
            print(f"{p}: {r['glue_roles']} glue roles -> {{eval}}, {r['py_roles']} Python roles -> links, "
                  f"{r['imports']} import(s) -> {NEW_IMPORT!r}")
        else:
            r = check(p)
            ok = r["glue_roles"] == 0 and r["py_roles"] == 0 and r["eval_unstored"] == 0
            bad += not ok
            print(f"{'ok  ' if ok else 'FAIL'} {p}: {r['glue_roles']} glue roles left, {r['py_roles']} Python "
                  f"roles left, {r['eval_roles']} {{eval}}, "
                  f"{r['eval_unstored']} without a stored result")
            for u in r["unstored"][:5]:
                print(f"       {u}")
    if a.command == "convert":
        print("now re-execute each notebook: python tools/run_notebook.py NOTEBOOK")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
