"""Small HTML fixes for the rendered book (a local Sphinx extension).

* sphinx-thebe and sphinx-togglebutton register their inline configuration
  scripts twice (once with filename ``None``, once with ``''``), so every page
  carried ``const THEBE_JS_URL = ...`` twice and the browser reported a
  redeclaration error. Each page keeps only the first copy of every script.
* ``static/book.css`` lets long inline code names break across lines, so that
  a narrow screen does not scroll sideways; ``static/hdd-widgets-offline.js``
  lets the widget manager run from the build with MathJax 3.
* In the API reference, a docstring may name another hddlib object by its
  short name (``:func:`run_mixed``` from a sibling module, or a name the
  package re-exports). When Sphinx cannot resolve such a reference, it is
  resolved to the one documented ``hddlib`` object of that name, if there is
  exactly one; otherwise it stays unresolved (a warning under ``-W -n``).
* Docstrings write magnitudes as ``|S|``; reStructuredText would read that as
  a substitution reference (an error). Bars outside backquotes are escaped
  before autodoc parses a docstring (table rows are left alone).
* A module docstring may carry section titles (a line underlined with
  ``---``), which reStructuredText does not allow inside an autodoc entry.
  After napoleon has turned its own sections (Parameters, Examples, ...)
  into fields and rubrics, any remaining underlined title becomes a
  ``.. rubric::``.
* The bibliography style ``authoryear``: the list is labelled and sorted
  "Kinney et al., 2007", the same form the text cites with
  ``bibtex_reference_style: author_year``, instead of numbers.
"""

from __future__ import annotations

import re
from pathlib import Path

from sphinx.application import Sphinx


def _dedupe_scripts(
    app: Sphinx, pagename: str, templatename: str, context: dict, doctree
) -> None:
    scripts = context.get("script_files")
    if not scripts:
        return
    seen: set[tuple[str, str]] = set()
    kept = []
    for js in scripts:
        attrs = getattr(js, "attributes", {})
        key = (
            str(getattr(js, "filename", js) or ""),
            tuple(sorted((k, str(v)) for k, v in attrs.items())),
        )
        if key in seen:
            continue
        seen.add(key)
        kept.append(js)
    scripts[:] = kept


def _resolve_hddlib(app: Sphinx, env, node, contnode):
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "").lstrip("~.")
    if not target or target.startswith("hddlib.") and "." not in target[7:]:
        return None
    dom = env.get_domain("py")
    objtypes = dom.objtypes_for_role(node.get("reftype", "")) or []
    entries = dict(dom.objects)
    entries.update({k: v for k, v in dom.modules.items() if k not in entries})
    suffix = "." + target.split("hddlib.", 1)[-1]

    parts = target.split(".")

    def matches(name: str) -> bool:
        if not name.startswith("hddlib."):
            return False
        if name.endswith(suffix):
            return True  # e.g. spectral.solve_with_fallback
        if parts[0] != "hddlib":
            return False
        # re-exported by a package: hddlib.datadriven.run_mixed is
        # hddlib.datadriven.iterations.run_mixed
        for k in range(len(parts) - 1, 1, -1):
            pre, rest = ".".join(parts[:k]), ".".join(parts[k:])
            if name.startswith(pre + ".") and name.endswith("." + rest):
                return True
        return False

    def find(restrict: bool):
        out = []
        for name, entry in entries.items():
            if not matches(name) or getattr(entry, "aliased", False):
                continue
            objtype = getattr(entry, "objtype", "module")
            if restrict and objtypes and objtype not in objtypes:
                continue
            out.append((name, entry))
        return out

    hits = find(True) or find(False)  # a property named with :meth:, say
    if len(hits) != 1:
        return None
    from sphinx.util.nodes import make_refnode

    name, entry = hits[0]
    node_id = getattr(entry, "node_id", None) or f"module-{name}"
    return make_refnode(
        app.builder, node["refdoc"], entry.docname, node_id, contnode, name
    )


def _register_bib_style() -> None:
    from pybtex.plugin import register_plugin
    from pybtex.style.formatting.unsrt import Style as UnsrtStyle
    from pybtex.style.labels import BaseLabelStyle

    class AuthorYearLabels(BaseLabelStyle):
        def format_labels(self, sorted_entries):
            seen: dict[str, int] = {}
            labels = [self._label(e) for e in sorted_entries]
            for lab in labels:
                seen[lab] = seen.get(lab, 0) + 1
            count: dict[str, int] = {}
            for lab in labels:
                if seen[lab] > 1:  # Smith, 2007a / Smith, 2007b
                    count[lab] = count.get(lab, 0) + 1
                    yield lab + "abcdefghij"[count[lab] - 1]
                else:
                    yield lab

        @staticmethod
        def _label(entry) -> str:
            people = entry.persons.get("author") or entry.persons.get("editor")
            names = [
                " ".join(p.prelast_names + p.last_names).replace("{", "")
                for p in people or []
            ]
            names = [n.replace("}", "") for n in names]
            if not names:
                who = entry.fields.get("title", entry.key).strip("{}")
            elif len(names) == 1:
                who = names[0]
            elif len(names) == 2:
                who = f"{names[0]} and {names[1]}"
            else:
                who = f"{names[0]} et al."
            return f"{who}, {entry.fields.get('year', 'n.d.')}"

    class AuthorYearStyle(UnsrtStyle):
        default_label_style = AuthorYearLabels
        default_sorting_style = "author_year_title"

    register_plugin("pybtex.style.formatting", "authoryear", AuthorYearStyle)


_CODE = re.compile(r"(``.*?``|`[^`]*`)")


def _escape_bars(app, what, name, obj, options, lines: list[str]) -> None:
    for i, line in enumerate(lines):
        if "|" not in line or line.lstrip().startswith(("|", "+")):
            continue
        parts = _CODE.split(line)
        for k in range(0, len(parts), 2):  # even parts are outside backquotes
            parts[k] = re.sub(r"(?<!\\)\|", r"\\|", parts[k])
        lines[i] = "".join(parts)


_UNDERLINE = re.compile(r"^([-=~^\"'`#*+])\1{2,}\s*$")


def _rubric_titles(app, what, name, obj, options, lines: list[str]) -> None:
    for i in range(len(lines) - 1):
        title, under = lines[i], lines[i + 1]
        if not title.strip() or title[0].isspace() or _UNDERLINE.match(title):
            continue
        if not _UNDERLINE.match(under) or (i and lines[i - 1].strip()):
            continue
        lines[i], lines[i + 1] = f".. rubric:: {title.strip()}", ""


def _add_static(app: Sphinx) -> None:
    app.config.html_static_path.append(str(Path(__file__).with_name("static")))


def setup(app: Sphinx) -> dict:
    _register_bib_style()
    app.connect("builder-inited", _add_static)
    app.add_css_file("book.css")
    app.connect("html-page-context", _dedupe_scripts, priority=900)
    app.connect("missing-reference", _resolve_hddlib)
    app.connect("autodoc-process-docstring", _escape_bars)
    # after napoleon, which has turned its own sections into fields
    app.connect("autodoc-process-docstring", _rubric_titles, priority=900)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
