"""Box numbers of the book (tools/book_numbering.py) in a two-page Sphinx project.

Exercises restart on each page, theorems carry the paper's number and authors (in the box and in a
``prf:ref`` from another page), and a solution's title is not a link back to its exercise.
"""

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import browser_check as bc  # noqa: E402

CONF = f"""
import sys
sys.path.insert(0, {str(ROOT / 'tools')!r})
extensions = ["sphinx_togglebutton", "sphinx_exercise", "sphinx_proof", "book_numbering"]
numfig = True
html_theme = "basic"
"""

A = """Page A
======

.. prf:theorem:: All stabilising controllers (Chen & Tomizuka, Theorem 2)
   :label: a-thm

   Text.

.. prf:definition:: A word
   :label: a-def

   Text.

.. exercise::
   :label: a-ex1

   First.

.. solution:: a-ex1
   :class: dropdown

   Answer.

.. exercise::
   :label: a-ex2

   Second.
"""

B = """Page B
======

.. prf:theorem:: A bound (Theorem IV.2, Karimi and Kammer)
   :label: b-thm

   Text.

.. prf:definition:: Another word
   :label: b-def

   Text.

.. exercise::
   :label: b-ex1

   Only one, see :prf:ref:`a-thm`.

.. solution:: b-ex1
   :class: dropdown

   Answer.
"""


def _build(tmp_path):
    from sphinx.cmd.build import build_main

    src = tmp_path / "src"
    src.mkdir()
    (src / "conf.py").write_text(CONF)
    (src / "index.rst").write_text("Book\n====\n\n.. toctree::\n\n   a\n   b\n")
    (src / "a.rst").write_text(A)
    (src / "b.rst").write_text(B)
    out = tmp_path / "html"
    rc = build_main(["-q", "-W", "--keep-going", "-w", str(tmp_path / "warnings.txt"), "-b", "html", str(src), str(out)])
    return rc, out


def test_exercises_per_page_theorems_by_the_paper_solutions_unlinked(tmp_path):
    rc, out = _build(tmp_path)
    assert rc == 0, (tmp_path / "warnings.txt").read_text()
    a, b = (out / "a.html").read_text(), (out / "b.html").read_text()
    assert bc.numbering_problems(a) == [] and bc.numbering_problems(b) == []
    text_a = re.sub(r"\s+", " ", bc._plain(a))
    text_b = re.sub(r"\s+", " ", bc._plain(b))
    assert "Theorem 2 (Chen & Tomizuka) \u2014 All stabilising controllers" in text_a
    assert "Theorem IV.2 \u2014 A bound (Karimi and Kammer)" in text_b
    # the book's own boxes and the exercises count within their page
    assert "Definition 1 (A word)" in text_a and "Definition 1 (Another word)" in text_b
    assert "Exercise 1" in text_a and "Exercise 2" in text_a and "Exercise 1" in text_b
    assert "Exercise 3" not in text_b and "Exercise 2" not in text_b
    # a reference from the other page names the paper's theorem
    assert "see Theorem 2 (Chen & Tomizuka)" in text_b
    assert "Solution to Exercise 1" in text_b


def test_a_theorem_without_the_papers_number_is_a_build_warning(tmp_path):
    global A
    saved = A
    try:
        A = A.replace("(Chen & Tomizuka, Theorem 2)", "")
        rc, _ = _build(tmp_path)
    finally:
        A = saved
    assert rc != 0  # -W: the warning fails the build
    assert "theorem box 'a-thm' has no paper number" in (tmp_path / "warnings.txt").read_text()
