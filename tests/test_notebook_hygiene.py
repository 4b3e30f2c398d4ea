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


def glue_keys_used(nb: dict) -> set[str]:
    """Keys named by {glue:...} roles and directives in the markdown cells (same-page keys only)."""
    used: set[str] = set()
    for c in nb["cells"]:
        if c["cell_type"] != "markdown":
            continue
        text = "".join(c["source"])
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
