"""Numbers of the book's boxes: one scheme, stated by the numbers themselves.

Sphinx numbers every enumerable box (``numfig``) through the whole book, because the table of
contents is not numbered: the third chapter's first exercise was "Exercise 16", and a theorem box
said "Theorem 6" under a title that gave the paper's "Theorem 2". This Sphinx extension
(``local_extensions: {book_numbering: tools}`` in ``_config.yml``) replaces those numbers:

* **a theorem carries the paper's number and its authors**: a box whose title ends in
  ``(<authors>, Theorem <n>[, <more>])`` is numbered ``<n> (<authors>)`` and its title keeps the
  rest, so the box reads "Theorem 2 (Chen & Tomizuka) — Reduced-complexity DISO
  parameterisation" and every ``{prf:ref}`` to it "Theorem 2 (Chen & Tomizuka)", in any chapter.
  A theorem-like box (theorem, lemma, corollary, proposition) without the paper's number in its
  title is a build warning;
* **exercises and the book's own boxes (definitions, ...) are numbered within their chapter**
  (each page of the table of contents): Exercise 1, 2, ... restart on every page;
* **a solution's title does not link back to its exercise**: "Solution to Exercise 2" stays the
  title of a dropdown, so a click on it (on a phone, the link covered most of the title) opens the
  solution instead of jumping to the exercise just above it.

JupyterLab (jupyterlab-myst) numbers the boxes of each notebook itself and shows the titles as
written, which name the paper's theorem.
"""

from __future__ import annotations

import re

from docutils import nodes

PAPER_THEOREM = re.compile(
    r"\s*\((?P<authors>[^()]*?)(,\s*)?\bTheorem\s+(?P<num>[0-9IVXL]+(\.[0-9]+)*)(?P<rest>[^()]*)\)\)\s*$"
)
THEOREM_LIKE = {"theorem", "lemma", "corollary", "proposition", "conjecture", "criterion"}


def _proof_nodes(doctree):
    from sphinx_proof.nodes import NODE_TYPES

    kinds = tuple(NODE_TYPES.values())
    for node in doctree.findall(lambda n: isinstance(n, kinds)):
        if node.children and isinstance(node.children[0], nodes.title):
            yield node


def _on_doctree_read(app, doctree):
    """Read the paper's number off each theorem box's title and keep the rest of the title."""
    from sphinx.util import logging

    env = app.env
    store = env.__dict__.setdefault("book_paper_numbers", {})
    store.pop(env.docname, None)
    for node in _proof_nodes(doctree):
        realtype = node.get("realtype", "")
        if realtype not in THEOREM_LIKE:
            continue
        title = node.children[0]
        texts = [t for t in title.findall(nodes.Text)]
        m = PAPER_THEOREM.search(texts[-1].astext()) if texts else None
        if not m:
            logging.getLogger(__name__).warning(
                f"{realtype} box {node.get('label', '')!r} has no paper number: end its title with "
                "'(<authors>, Theorem <n>)' (the book numbers theorems as the papers do)",
                location=node, type="numbering")
            continue
        authors = m["authors"].strip().rstrip(",")
        number = m["num"] + (f" ({authors})" if authors else "")
        rest = m["rest"].strip().lstrip(",").strip()
        last = texts[-1]
        tail = last.astext()[:m.start()] + (f" ({rest})" if rest else "")
        last.parent.replace(last, nodes.Text(tail))
        texts = [t for t in title.findall(nodes.Text)]
        first = texts[0]
        if first.astext().startswith(" ("):
            first.parent.replace(first, nodes.Text(" \u2014 " + first.astext()[2:]))
        store.setdefault(env.docname, {})[node["ids"][0]] = number


def _on_env_updated(app, env):
    """After Sphinx's own numbering: theorems by the paper, every other box per chapter."""
    from sphinx_proof.nodes import NODE_TYPES

    papers = env.__dict__.get("book_paper_numbers", {})
    boxes = {"exercise"} | set(NODE_TYPES)  # sphinx-exercise's and sphinx-proof's figtypes
    for docname, per_type in env.toc_fignumbers.items():
        for figtype, numbers in per_type.items():
            if figtype not in boxes:
                continue  # figures, tables, code blocks: Sphinx's numbering
            k = 0
            for node_id in list(numbers):
                paper = papers.get(docname, {}).get(node_id)
                if paper is not None:
                    numbers[node_id] = (paper,)
                else:
                    k += 1
                    numbers[node_id] = (k,)
    return []


def _on_doctree_resolved(app, doctree, docname):
    """A solution's title: its text, without the link back to the exercise."""
    from sphinx_exercise.nodes import solution_node

    for sol in doctree.findall(solution_node):
        title = sol.children[0] if sol.children else None
        if not isinstance(title, nodes.title):
            continue
        for ref in list(title.findall(nodes.reference)):
            ref.parent.replace(ref, ref.children or [nodes.Text(ref.astext())])


def _purge(app, env, docname):
    env.__dict__.get("book_paper_numbers", {}).pop(docname, None)


def _merge(app, env, docnames, other):
    mine = env.__dict__.setdefault("book_paper_numbers", {})
    for d in docnames:
        if d in other.__dict__.get("book_paper_numbers", {}):
            mine[d] = other.book_paper_numbers[d]


def setup(app):
    app.connect("doctree-read", _on_doctree_read)
    # after the toctree collector (priority 500) has numbered the boxes
    app.connect("env-get-updated", _on_env_updated, priority=900)
    app.connect("doctree-resolved", _on_doctree_resolved)
    app.connect("env-purge-doc", _purge)
    app.connect("env-merge-info", _merge)
    return {"parallel_read_safe": True, "parallel_write_safe": True, "env_version": 1}
