"""Numbers of the prose in JupyterLab and the book ({eval} with stored results), and the lab check's parts.

The browser run itself is `make lab-check` (tools/lab_check.py); these tests cover the conversion
(tools/myst_lab.py), the storing of inline results by tools/run_notebook.py, the Sphinx side's
reading of them, and the lab check's detection of raw MyST.
"""

import json
import sys
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import lab_check as lc  # noqa: E402
import myst_lab as ml  # noqa: E402
import run_notebook as rn  # noqa: E402


def test_glue_roles_become_eval_of_glued():
    md = "gap {glue:text}`chen_gap_db:.2g` dB, {glue:text}`chen_n` lines, {glue}`k`; {cite:t}`chen2016`"
    out, n, k = ml.convert_source(md)
    assert out == ('gap {eval}`glued("chen_gap_db", ".2g")` dB, {eval}`glued("chen_n")` lines, '
                   '{eval}`glued("k")`; {cite:t}`chen2016`')
    assert (n, k) == (3, 0)
    with pytest.raises(ValueError, match="cross-notebook"):
        ml.convert_source("{glue:text}`other.ipynb::key`")


def test_python_roles_become_links_both_renderers_resolve():
    assert ml.py_link("func", "~hddlib.youla.loop_transfer") == "[`loop_transfer()`](#hddlib.youla.loop_transfer)"
    assert ml.py_link("func", "hddlib.frequency.db") == "[`hddlib.frequency.db()`](#hddlib.frequency.db)"
    assert ml.py_link("func", "render() <hddlib.widgets.render_frames>") == "[`render()`](#hddlib.widgets.render_frames)"
    assert ml.py_link("mod", "hddlib.youla") == "[`hddlib.youla`](#hddlib.youla)"
    assert ml.py_link("class", "~hddlib.widgets.Frames") == "[`Frames`](#hddlib.widgets.Frames)"
    out, n, k = ml.convert_source("see {py:func}`~a.b.f` and {py:data}`N <a.N>`")
    assert out == "see [`f()`](#a.b.f) and [`N`](#a.N)" and k == 2


def _nb(tmp_path, cells):
    nb = nbformat.v4.new_notebook()
    nb.cells = cells
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    p = tmp_path / "t.ipynb"
    nbformat.write(nb, p)
    return p


def test_convert_then_check_counts(tmp_path):
    p = _nb(tmp_path, [
        nbformat.v4.new_code_cell("from myst_nb import glue\nglue('x', 0.5, display=False)"),
        nbformat.v4.new_markdown_cell("x is {glue:text}`x:.2f`, see {py:func}`~m.f`."),
    ])
    before = ml.check(p)
    assert before["glue_roles"] == 1 and before["py_roles"] == 1
    r = ml.convert(p)
    assert r == {"glue_roles": 1, "imports": 1, "py_roles": 1}
    nb = json.loads(p.read_text())
    assert "from hddlib.widgets import glue, glued" in "".join(nb["cells"][0]["source"])
    after = ml.check(p)
    assert after["glue_roles"] == 0 and after["py_roles"] == 0
    assert after["eval_roles"] == 1 and after["eval_unstored"] == 1  # not executed yet


def test_convert_refuses_glue_roles_without_the_import(tmp_path):
    p = _nb(tmp_path, [nbformat.v4.new_markdown_cell("{glue:text}`x`")])
    with pytest.raises(ValueError, match="no `from myst_nb import glue`"):
        ml.convert(p)


def test_run_notebook_stores_inline_results_in_jupyterlab_myst_format(tmp_path):
    p = _nb(tmp_path, [
        nbformat.v4.new_code_cell("from hddlib.widgets import glue, glued\nglue('g', 1234.5678, display=False)\n"
                                  "x = 2"),
        nbformat.v4.new_markdown_cell('x·3 = {eval}`x * 3`, g = {eval}`glued("g", ".3g")`, '
                                      'again {eval}`x * 3`, {eval}`"text"`'),
        nbformat.v4.new_code_cell("x = 10"),
        nbformat.v4.new_markdown_cell("now {eval}`x * 3`"),  # evaluated in order, as JupyterLab does
    ])
    rn.run(p, timeout=120)
    nb = json.loads(p.read_text())
    ue = nb["cells"][1]["metadata"]["user_expressions"]
    assert [u["expression"] for u in ue] == ["x * 3", 'glued("g", ".3g")', '"text"']
    assert all(u["result"]["status"] == "ok" for u in ue)
    assert [u["result"]["data"]["text/plain"] for u in ue] == ["6", "1.23e+03", "'text'"]
    assert nb["cells"][3]["metadata"]["user_expressions"][0]["result"]["data"]["text/plain"] == "30"
    assert ml.check(p)["eval_unstored"] == 0
    table = ml._stored_results(str(p), p.stat().st_mtime)
    assert table['glued("g", ".3g")'] == ["1.23e+03"] and table['"text"'] == ["text"]  # quotes removed
    assert table["x * 3"] == ["6", "30"]  # the Sphinx role refuses this ambiguity (a warning)


def test_run_notebook_stops_on_an_inline_expression_that_raises(tmp_path):
    p = _nb(tmp_path, [nbformat.v4.new_markdown_cell("{eval}`undefined_name + 1`")])
    with pytest.raises(rn.InlineEvalError, match="markdown cell 0.*NameError"):
        rn.run(p, timeout=120)


def test_lab_check_finds_raw_myst_in_rendered_cells():
    cells = [
        {"index": 0, "text": "Section VI of {cite:t} chen2016 rejects it", "fences": [], "bareEval": [], "bare": []},
        {"index": 1, "text": "gap chen_gap_db dB", "fences": ["language-{exercise}"], "bareEval": [],
         "bare": ["chen_gap_db", "~hddlib.youla.q"]},
        {"index": 2, "text": "all good: 3.5 dB, set {1, 2}", "fences": [], "bareEval": ['glued("k")'], "bare": []},
    ]
    sources = ["Section VI of {cite:t}`chen2016`", "gap {glue:text}`chen_gap_db` dB, {py:func}`~hddlib.youla.q`",
               'all good: {eval}`glued("k")` dB']
    found = lc.raw_myst(cells, sources)
    assert any("raw role '{cite:t}'" in f for f in found)
    assert any("{glue:text}`chen_gap_db` shows as the bare text" in f for f in found)
    assert any("{py:func}`~hddlib.youla.q`" in f for f in found)
    assert any("unrendered directive" in f for f in found)
    assert any("shows as code (no stored result)" in f for f in found)
    assert not any("{1, 2}" in f for f in found)
    assert lc.raw_myst([{"index": 0, "text": "fine", "fences": [], "bareEval": [], "bare": ["x"]}], ["x"]) == []


def test_lab_check_picks_a_value_between_frames():
    assert lc.between_frames(["0.9", "0.95", "0.99"]) == pytest.approx(0.925)
    assert lc.between_frames(["relative error", "control relevant"]) is None
    assert lc.between_frames(["1"]) is None
