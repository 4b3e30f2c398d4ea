"""Small HTML fixes for the rendered book (a local Sphinx extension).

* sphinx-thebe and sphinx-togglebutton register their inline configuration
  scripts twice (once with filename ``None``, once with ``''``), so every page
  carried ``const THEBE_JS_URL = ...`` twice and the browser reported a
  redeclaration error. Each page keeps only the first copy of every script.
* ``static/book.css`` lets long inline code names break across lines, so that
  a narrow screen does not scroll sideways; ``static/hdd-widgets-offline.js``
  lets the widget manager run from the build with MathJax 3.
"""

from __future__ import annotations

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


def _add_static(app: Sphinx) -> None:
    app.config.html_static_path.append(str(Path(__file__).with_name("static")))


def setup(app: Sphinx) -> dict:
    app.connect("builder-inited", _add_static)
    app.add_css_file("book.css")
    app.connect("html-page-context", _dedupe_scripts, priority=900)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
