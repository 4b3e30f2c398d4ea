"""Figures for screens: every stored figure is a 2x PNG with its display size, and one axis-label
style holds in the library and in the chapters' own drawing code."""

from __future__ import annotations

import ast
import base64
import json
import re
import struct
from pathlib import Path

import pytest

from hddlib import plotting

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted(p for p in (ROOT / "book").rglob("*.ipynb") if ".ipynb_checkpoints" not in p.parts)


def _png_size(b64: str) -> tuple[int, int]:
    raw = base64.b64decode(b64)
    assert raw[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    return struct.unpack(">II", raw[16:24])


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=[str(p.relative_to(ROOT)) for p in NOTEBOOKS])
def test_every_figure_is_stored_at_twice_its_display_size(nb):
    """The inline backend's retina format (hddlib.plotting.use_style): a PNG of 2x the pixels and
    the display size in the output's metadata, which JupyterLab and the book's pages both honour."""
    cells = json.loads(nb.read_text())["cells"]
    n = 0
    for i, c in enumerate(cells):
        for o in c.get("outputs", []):
            png = o.get("data", {}).get("image/png")
            if png is None:
                continue
            n += 1
            meta = o.get("metadata", {}).get("image/png", {})
            assert "width" in meta and "height" in meta, f"cell {i}: a 1x figure (no display size)"
            w, h = _png_size(png if isinstance(png, str) else "".join(png))
            # matplotlib rounds each dimension of the 2x canvas separately: one pixel either way
            assert abs(w - 2 * meta["width"]) <= 2 and abs(h - 2 * meta["height"]) <= 2, (i, w, h, meta)
    assert n > 0 or nb.stem in {"intro"}, "a chapter without a figure"


def test_sharp_inline_figures_outside_a_kernel_does_nothing():
    assert plotting.sharp_inline_figures() is False


_LABEL_CALLS = {"set_xlabel", "set_ylabel", "xlabel", "ylabel", "supxlabel", "supylabel"}
_UNIT_IN_PARENS = re.compile(r"\((dB|Hz|kHz|nm|ms|s|deg|%|rad)\b[^)]*\)")


def _label_literals(source: str):
    """(line, text) of every string literal given as an axis label in ``source``."""
    try:
        tree = ast.parse(source)
    except SyntaxError:  # a notebook cell with IPython magics: drop those lines
        tree = ast.parse("\n".join(line for line in source.splitlines() if not line.lstrip().startswith(("%", "!"))))
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        name = getattr(node.func, "attr", getattr(node.func, "id", ""))
        args = []
        if name in _LABEL_CALLS and node.args:
            args.append(node.args[0])
        args += [k.value for k in node.keywords if k.arg in {"xlabel", "ylabel"}]
        for a in args:
            if isinstance(a, ast.Constant) and isinstance(a.value, str):
                yield a.lineno, a.value
            elif isinstance(a, ast.JoinedStr):
                parts = [v.value for v in a.values if isinstance(v, ast.Constant)]
                if parts and a.values and isinstance(a.values[0], ast.Constant):
                    yield a.lineno, "".join(parts)


def _sources():
    for p in sorted((ROOT / "hddlib").rglob("*.py")):
        yield str(p.relative_to(ROOT)), p.read_text()
    for nb in NOTEBOOKS:
        for i, c in enumerate(json.loads(nb.read_text())["cells"]):
            if c["cell_type"] == "code":
                yield f"{nb.relative_to(ROOT)} cell {i}", "".join(c["source"])


def test_one_axis_label_style():
    """Sentence case with the unit in brackets: "Frequency [Hz]", "Magnitude [dB]", "Drives"."""
    bad = []
    for where, src in _sources():
        for line, text in _label_literals(src):
            first = next((ch for ch in text if ch.isalpha() or ch == "$"), "")
            if first.isalpha() and first.islower():
                bad.append(f"{where}:{line}: {text!r} (capitalise the first word)")
            if _UNIT_IN_PARENS.search(text):
                bad.append(f"{where}:{line}: {text!r} (unit in brackets, not parentheses)")
    assert not bad, "\n".join(bad)


#: The smallest font of a legend and of any other figure text, in points. At the style's 100 dpi a
#: point is 100/72 px; the page check (tools/browser_check.py) asserts that no figure is shown below
#: 81 % of its size, so a legend reads at >= 8 * 100/72 * 0.81 = 9.0 px on the 1280 px page.
MIN_LEGEND_PT, MIN_TEXT_PT = 8.0, 7.0


def test_no_figure_text_below_the_readable_size():
    bad = []
    for where, src in _sources():
        try:
            tree = ast.parse(src)
        except SyntaxError:
            tree = ast.parse("\n".join(x for x in src.splitlines() if not x.lstrip().startswith(("%", "!"))))
        for node in ast.walk(tree):
            if not isinstance(node, ast.Call):
                continue
            name = getattr(node.func, "attr", getattr(node.func, "id", ""))
            for k in node.keywords:
                if k.arg == "fontsize" and isinstance(k.value, ast.Constant) and isinstance(k.value.value, int | float):
                    lim = MIN_LEGEND_PT if name == "legend" else MIN_TEXT_PT
                    if k.value.value < lim:
                        bad.append(f"{where}:{node.lineno}: {name}(fontsize={k.value.value}) < {lim} pt")
                if k.arg == "fontsize" and isinstance(k.value, ast.Constant) and k.value.value in ("xx-small", "x-small"):
                    bad.append(f"{where}:{node.lineno}: {name}(fontsize={k.value.value!r})")
    assert not bad, "\n".join(bad)
