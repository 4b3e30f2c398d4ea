"""Hygiene of the committed notebooks: they are nbval's references and the rendered book's pages."""

from __future__ import annotations

import json
import os
import re
import sys
import tempfile
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"
WIDGET_STATE = "application/vnd.jupyter.widget-state+json"


def notebooks() -> list[Path]:
    return sorted(p for p in (ROOT / "book").rglob("*.ipynb") if ".ipynb_checkpoints" not in p.parts)


def toc_files() -> set[str]:
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text())
    found: set[str] = {toc["root"]}

    def walk(node):
        if isinstance(node, dict):
            if "file" in node:
                found.add(node["file"])
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(toc)
    return {str(Path(f).with_suffix("")) for f in found}


def code_cells(nb: dict) -> list[dict]:
    return [c for c in nb["cells"] if c["cell_type"] == "code" and "".join(c["source"]).strip()]


def machine_path_pattern() -> re.Pattern:
    roots = {str(ROOT), str(ROOT.parent), os.path.expanduser("~"), tempfile.gettempdir(), sys.prefix}
    roots = {r.rstrip("/") + "/" for r in roots if len(r) > 1}
    return re.compile("|".join(re.escape(r) for r in sorted(roots)))


NB = notebooks()
IDS = [str(p.relative_to(ROOT)) for p in NB]


def test_toc_entries_exist():
    for f in toc_files():
        matches = [p for p in (ROOT / f).parent.glob(Path(f).name + ".*") if p.suffix in (".md", ".ipynb")]
        assert matches, f"_toc.yml lists {f}, which has no .md or .ipynb file"


@pytest.mark.parametrize("path", NB, ids=IDS)
def test_notebook_in_toc(path: Path):
    rel = str(path.relative_to(ROOT).with_suffix(""))
    assert rel in toc_files(), f"{rel}.ipynb is not listed in _toc.yml"


@pytest.mark.parametrize("path", NB, ids=IDS)
def test_notebook_executed_without_errors(path: Path):
    nb = json.loads(path.read_text())
    cells = code_cells(nb)
    assert cells, f"{path.name} has no code cells"
    unrun = [i for i, c in enumerate(cells) if c.get("execution_count") is None]
    assert not unrun, f"{path.name}: code cells {unrun} were never executed (nbval would compare nothing)"
    counts = [c["execution_count"] for c in cells]
    assert counts == sorted(counts), f"{path.name}: cells were executed out of order {counts}"
    errors = [i for i, c in enumerate(cells) for o in c.get("outputs", []) if o["output_type"] == "error"]
    assert not errors, f"{path.name}: code cells {errors} have error outputs"


@pytest.mark.parametrize("path", NB, ids=IDS)
def test_widgets_have_state_and_tag(path: Path):
    nb = json.loads(path.read_text())
    widget_cells = [
        c for c in code_cells(nb) if any(WIDGET_VIEW in o.get("data", {}) for o in c.get("outputs", []))
    ]
    if not widget_cells:
        return
    state = nb.get("metadata", {}).get("widgets", {}).get(WIDGET_STATE, {}).get("state", {})
    assert state, f"{path.name}: widget outputs but no saved widget state (the page would show a blank cell)"
    for c in widget_cells:
        tags = c.get("metadata", {}).get("tags", [])
        assert "nbval-ignore-output" in tags, (
            f"{path.name}: widget cell {''.join(c['source'])[:60]!r} is not tagged nbval-ignore-output"
        )
        for o in c["outputs"]:
            if WIDGET_VIEW in o.get("data", {}):
                mid = o["data"][WIDGET_VIEW]["model_id"]
                assert mid in state, f"{path.name}: widget model {mid} missing from the saved state"


@pytest.mark.parametrize("path", NB, ids=IDS)
def test_no_machine_paths_in_outputs(path: Path):
    nb = json.loads(path.read_text())
    pat = machine_path_pattern()
    for c in code_cells(nb):
        for o in c.get("outputs", []):
            text = json.dumps({k: v for k, v in o.items() if k != "data"}) + json.dumps(
                {k: v for k, v in o.get("data", {}).items() if not k.startswith("image/")}
            )
            m = pat.search(text)
            assert not m, f"{path.name}: an output shows a path of this machine: {m.group(0)!r}"


GLUE_ROLE = re.compile(r"\{glue(?::\w+)?\}`([^`]+)`")
GLUE_DIRECTIVE = re.compile(r"^[`:]{3,}\{glue(?::\w+)?\}\s+(\S+)", re.M)
GLUE_CALL = re.compile(r"""\bglue\(\s*["']([^"'{}]+)["']""")
# the form JupyterLab renders too (tools/myst_lab.py): {eval}`glued("key", ".3g")`
EVAL_GLUED = re.compile(r"""\{eval\}`glued\(\s*["']([^"']+)["']""")


def glue_keys_used(nb: dict) -> set[str]:
    """Keys named by {glue:...} roles and directives in the markdown cells (same-page keys only)."""
    used: set[str] = set()
    for c in nb["cells"]:
        if c["cell_type"] != "markdown":
            continue
        text = "".join(c["source"])
        used.update(m.group(1).strip() for m in EVAL_GLUED.finditer(text))
        for m in list(GLUE_ROLE.finditer(text)) + list(GLUE_DIRECTIVE.finditer(text)):
            key = m.group(1).strip()
            if "::" in key:  # path::key glues from another page
                continue
            used.add(key.split(":", 1)[0].strip())  # name:.3g -> name
    return used


def glue_keys_defined(nb: dict) -> set[str]:
    """Keys glued by the code cells: recorded in the executed outputs, or named literally in a call."""
    keys: set[str] = set()
    for c in code_cells(nb):
        keys.update(GLUE_CALL.findall("".join(c["source"])))
        for o in c.get("outputs", []):
            name = o.get("metadata", {}).get("scrapbook", {}).get("name")
            if name:
                keys.add(name)
    return keys


@pytest.mark.parametrize("path", NB, ids=IDS)
def test_glue_keys_are_glued(path: Path):
    """Every {glue:...} in the text names a key that a code cell of the same notebook glues; otherwise
    the book build shows nothing there (or fails under -W)."""
    nb = json.loads(path.read_text())
    missing = sorted(glue_keys_used(nb) - glue_keys_defined(nb))
    assert not missing, f"{path.name}: the text uses glue keys no code cell glues: {missing[:10]}"


def test_checker_detects_problems(tmp_path: Path):
    """The checks above must be able to fail: feed them a bad notebook."""
    bad = {
        "cells": [
            {"cell_type": "code", "source": ["1+1"], "metadata": {}, "outputs": [], "execution_count": None},
            {
                "cell_type": "code",
                "source": ["w"],
                "metadata": {},
                "execution_count": 2,
                "outputs": [{"output_type": "display_data", "metadata": {},
                             "data": {WIDGET_VIEW: {"model_id": "abc"}, "text/plain": [f"{ROOT}/x"]}}],
            },
        ],
        "metadata": {},
        "nbformat": 4,
        "nbformat_minor": 5,
    }
    p = tmp_path / "bad.ipynb"
    p.write_text(json.dumps(bad))
    with pytest.raises(AssertionError, match="never executed"):
        test_notebook_executed_without_errors(p)
    with pytest.raises(AssertionError, match="no saved widget state"):
        test_widgets_have_state_and_tag(p)
    with pytest.raises(AssertionError, match="path of this machine"):
        test_no_machine_paths_in_outputs(p)
    glued = {
        "cells": [
            {"cell_type": "markdown", "metadata": {}, "source": [
                "Peak {glue:text}`kin_peak:.3g` dB, gain {glue}`kin_gain`, other {glue:text}`a.ipynb::x`\n",
                "```{glue:figure} kin_fig\n```\n"]},
            {"cell_type": "code", "metadata": {}, "execution_count": 1, "source": ["glue('kin_peak', 1.0)"],
             "outputs": [{"output_type": "display_data", "metadata": {"scrapbook": {"name": "kin_gain"}},
                          "data": {"text/plain": ["2"]}}]},
        ],
        "metadata": {}, "nbformat": 4, "nbformat_minor": 5,
    }
    assert glue_keys_used(glued) == {"kin_peak", "kin_gain", "kin_fig"}
    assert glue_keys_defined(glued) == {"kin_peak", "kin_gain"}
    p.write_text(json.dumps(glued))
    with pytest.raises(AssertionError, match=r"kin_fig"):
        test_glue_keys_are_glued(p)


# --- The chapter text links every hddlib function its code calls to the API reference (issue 13) ---
# A public function or class of a module documented in book/api/*.md, called in a code cell (as
# `mod.func(...)` through an imported module or alias, or as `func(...)` after `from mod import
# func`), must be named by a {py:...} role somewhere in the notebook's markdown. Roles are matched
# by the object they resolve to, so `~hddlib.datadriven.design_simo` and
# `hddlib.datadriven.strategies.design_simo` both count. Figure wrappers, plotting and widgets
# have no API entry and are not checked.
API_MODULES = ("hddlib.frequency", "hddlib.hardware", "hddlib.overbound", "hddlib.datadriven",
               "hddlib.youla", "hddlib.reduction", "hddlib.io", "hddlib.validation",
               "hddlib.production", "hddlib.experiments")
NOT_LINKED = ("hddlib.figures", "hddlib.plotting", "hddlib.widgets")
PY_ROLE = re.compile(r"\{py:(?:func|class|meth|obj|data|attr|exc|mod)\}`(?:[^`<]*<)?~?\.?([\w.]+)>?`")
# the same reference as a MyST link (tools/myst_lab.py converts roles so that JupyterLab renders them)
PY_LINK = re.compile(r"\]\(#(hddlib(?:\.\w+)*)\)")
LINK_CHECK_SKIP: set = set()  # every chapter is checked
CHAPTERS = [p for p in NB if str(p.relative_to(ROOT)) not in LINK_CHECK_SKIP]


def _in(name: str, prefixes: tuple[str, ...]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def _module(name: str):
    import importlib

    try:
        return importlib.import_module(name)
    except ImportError:
        return None


def resolve_dotted(dotted: str):
    """The object a dotted name refers to (longest importable module, then attributes), or None."""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        obj = _module(".".join(parts[:k]))
        if obj is None:
            continue
        try:
            for p in parts[k:]:
                obj = getattr(obj, p)
        except AttributeError:
            return None
        return obj
    return None


def _is_public(module, name: str) -> bool:
    names = getattr(module, "__all__", None)
    return name in names if names is not None else not name.startswith("_")


def hddlib_calls(nb: dict) -> dict[str, object]:
    """Public functions/classes of the API modules that the code cells call: {"module.name": object}."""
    import ast

    mods: dict[str, str] = {}  # local name -> hddlib module
    objs: dict[str, tuple[str, str]] = {}  # local name -> (module, attribute)
    trees = []
    for c in code_cells(nb):
        src = "\n".join(ln for ln in "".join(c["source"]).splitlines() if not ln.lstrip().startswith(("%", "!")))
        try:
            trees.append(ast.parse(src))
        except SyntaxError:
            continue
    for tree in trees:
        for n in ast.walk(tree):
            if isinstance(n, ast.Import):
                for a in n.names:
                    if a.name.split(".")[0] == "hddlib":  # `import hddlib.x` binds `hddlib`
                        mods[a.asname or "hddlib"] = a.name if a.asname else "hddlib"
            elif isinstance(n, ast.ImportFrom) and n.level == 0 and (n.module or "").startswith("hddlib"):
                for a in n.names:
                    full = f"{n.module}.{a.name}"
                    if _module(full) is not None:
                        mods[a.asname or a.name] = full
                    else:
                        objs[a.asname or a.name] = (n.module, a.name)
    found: dict[str, object] = {}
    for tree in trees:
        for n in ast.walk(tree):
            if not isinstance(n, ast.Call):
                continue
            chain, f = [], n.func
            while isinstance(f, ast.Attribute):
                chain.insert(0, f.attr)
                f = f.value
            if not isinstance(f, ast.Name):
                continue
            if not chain and f.id in objs:
                mod_name, attr = objs[f.id]
            elif chain and f.id in mods:
                mod_name, rest = mods[f.id], list(chain)
                while len(rest) > 1 and _module(f"{mod_name}.{rest[0]}") is not None:
                    mod_name = f"{mod_name}.{rest.pop(0)}"
                attr = rest[0]  # a function, or the class whose method is called
            else:
                continue
            if not _in(mod_name, API_MODULES) or _in(mod_name, NOT_LINKED):
                continue
            module = _module(mod_name)
            obj = getattr(module, attr, None)
            if obj is None or not callable(obj) or not _is_public(module, attr):
                continue
            found.setdefault(f"{mod_name}.{attr}", obj)
    return found


def linked_targets(nb: dict) -> list[str]:
    """Targets of the {py:...} roles and of the API links ``[`f()`](#hddlib.x.f)`` in the markdown."""
    text = "\n".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "markdown")
    return PY_ROLE.findall(text) + PY_LINK.findall(text)


@pytest.mark.parametrize("path", CHAPTERS, ids=[str(p.relative_to(ROOT)) for p in CHAPTERS])
def test_text_links_called_functions(path: Path):
    nb = json.loads(path.read_text())
    targets = linked_targets(nb)
    unresolved = sorted(t for t in targets if not t.startswith("hddlib") or resolve_dotted(t) is None)
    assert not unresolved, f"{path.name}: py roles naming no hddlib object: {unresolved}"
    linked = {id(resolve_dotted(t)) for t in targets}
    missing = sorted(name for name, obj in hddlib_calls(nb).items() if id(obj) not in linked)
    assert not missing, (
        f"{path.name}: the code calls these hddlib functions but the text never links them to the API "
        f"reference (name each where the text introduces the step, e.g. "
        f"{{py:func}}`~hddlib.overbound.nominal_frf`): {missing}"
    )


def test_link_checker_detects_unlinked_calls(tmp_path: Path):
    nb = {
        "cells": [
            {"cell_type": "markdown", "metadata": {}, "source": [
                "The nominal FRF ({py:func}`ob.nominal_frf <hddlib.overbound.nominal_frf>`) and\n",
                "the design ({py:func}`~hddlib.datadriven.design_simo`).\n"]},
            {"cell_type": "code", "metadata": {}, "execution_count": 1, "outputs": [], "source": [
                "%matplotlib inline\n",
                "from hddlib import overbound as ob\n",
                "import hddlib.figures.kinney as K\n",
                "from hddlib.frequency import evaluate\n",
                "from hddlib.datadriven.strategies import design_simo, _initial_channels\n",
                "F, d = ob.nominal_frf(f, G)\n",
                "g = evaluate(P, f)\n",
                "W = ob.spectral.spectral_factor(B)\n",
                "K.fig3(); design_simo(data); _initial_channels(f)\n"]},
        ],
        "metadata": {}, "nbformat": 4, "nbformat_minor": 5,
    }
    assert set(hddlib_calls(nb)) == {"hddlib.overbound.nominal_frf", "hddlib.frequency.evaluate",
                                     "hddlib.overbound.spectral.spectral_factor",
                                     "hddlib.datadriven.strategies.design_simo"}
    p = tmp_path / "unlinked.ipynb"
    p.write_text(json.dumps(nb))
    with pytest.raises(AssertionError, match=r"evaluate.*spectral_factor"):
        test_text_links_called_functions(p)
    nb["cells"][0]["source"].append("A typo: {py:func}`~hddlib.frequency.evaluat`.\n")
    p.write_text(json.dumps(nb))
    with pytest.raises(AssertionError, match=r"hddlib.frequency.evaluat\b"):
        test_text_links_called_functions(p)
