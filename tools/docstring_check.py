"""Numpydoc sections that render: a check of every docstring the API pages show.

napoleon (``sphinx.ext.napoleon``, numpy style) turns each line at the base indentation of a
field section (Parameters, Returns, Raises, ...) into an entry head: ``name : type`` or, in
Returns/Raises, a type. A paragraph of prose left at that indentation (``Returns ``x`` with ...``
under Parameters, or the keys of a returned dict as unindented lines) becomes one bold bullet
per line, with its double backticks and ``:class:`` roles printed raw, because an entry head is
not parsed as reStructuredText. This module finds such lines in the docstrings themselves:

* as a Sphinx extension (``local_extensions: {docstring_check: tools}`` in ``_config.yml``) it
  warns for each malformed section of a documented object, so the ``-W`` build fails;
* it also warns for any double backticks or role left as text on an API page (markup that
  reStructuredText did not parse, e.g. ````x``²`` where an inline literal must end before a
  space or punctuation);
* :func:`check_docstring` and :func:`check_package` do the same outside Sphinx (the unit test
  ``tests/test_api_docstrings.py`` runs it over ``hddlib``).

Rules, for a section header (a known section name over a line of dashes):

* a field section's entry heads are ``name : type`` (Parameters, Other Parameters, Attributes,
  Keyword Arguments: ``name`` a Python identifier, or several separated by commas, with optional
  ``*``/``**``), ``type`` or ``name : type`` (Returns, Yields, Receives; the name may be a
  tuple ``(a, b)``) or an exception name (Raises, Warns); no name holds double backticks or a
  role, and a Returns type is not a sentence (a wrapped sentence is one entry per line);
* a near miss of a section name over dashes (``Parameter``, ``Result``) is reported: napoleon
  leaves it a heading of the text (other titles over dashes are headings of a module's own text,
  which autodoc keeps).

Usage::

    python tools/docstring_check.py [package]      # print every problem; exit 1 if any
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
import sys

FIELD_NAMED = {"parameters", "other parameters", "attributes", "keyword arguments", "keyword args",
               "params", "args", "arguments", "other params", "kwargs"}
FIELD_RETURNS = {"returns", "return", "yields", "yield", "receives", "receive"}
FIELD_RAISES = {"raises", "raise", "warns", "warn"}
FREE = {"notes", "note", "examples", "example", "references", "see also", "warnings", "warning",
        "methods", "todo", "tip", "hint", "important", "caution", "danger", "error", "attention",
        "admonition", "seealso"}
SECTIONS = FIELD_NAMED | FIELD_RETURNS | FIELD_RAISES | FREE

_IDENT = r"\*{0,2}[A-Za-z_]\w*"
NAMES = re.compile(rf"^{_IDENT}(\s*,\s*{_IDENT})*$")
EXC = re.compile(r"^~?[A-Za-z_][\w.]*(\s*(,|or)\s*~?[A-Za-z_][\w.]*)*$")
TUPLE = re.compile(rf"^\(\s*{_IDENT}(\s*,\s*{_IDENT})*\s*\)$")
NEAR_MISSES = {"parameter": "Parameters", "param": "Parameters", "attribute": "Attributes",
               "exception": "Raises", "exceptions": "Raises", "result": "Returns",
               "results": "Returns", "output": "Returns", "outputs": "Returns",
               "note:": "Notes", "example:": "Examples"}
ROLE = re.compile(r":[a-z]+(:[a-z]+)?:`")


def _split_colon(head: str) -> tuple[str, str | None]:
    """napoleon's split of an entry head: at the first single colon outside backticks."""
    depth = 0
    i = 0
    while i < len(head):
        c = head[i]
        if c == "`":
            depth ^= 1
        elif c == ":" and not depth and head[i:i + 2] != "::" and (i == 0 or head[i - 1] != ":"):
            return head[:i].strip(), head[i + 1:].strip()
        i += 1
    return head.strip(), None


def _markup(text: str) -> str | None:
    if "``" in text:
        return "double backticks"
    if ROLE.search(text):
        return "a role"
    return None


def check_docstring(doc: str | None) -> list[str]:
    """Problems of one docstring's numpydoc sections (an empty list when it renders)."""
    if not doc:
        return []
    lines = inspect.cleandoc(doc).splitlines()
    probs: list[str] = []
    i = 0
    section = None  # (kind, name, indent)
    while i < len(lines):
        line = lines[i]
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        stripped = line.strip()
        indent = len(line) - len(line.lstrip())
        is_rule = bool(re.fullmatch(r"-{3,}", nxt.strip())) and stripped and not re.fullmatch(r"-+", stripped)
        if is_rule and (len(nxt) - len(nxt.lstrip())) == indent:
            key = stripped.lower()
            if key in NEAR_MISSES:
                probs.append(f"line {i + 1}: {stripped!r} over dashes is not a numpydoc section "
                             f"(napoleon knows {NEAR_MISSES[key]!r}); it renders as a heading")
                section = None
            elif key not in SECTIONS:
                section = None  # a heading of the module's own text (autodoc parses titles)
            else:
                kind = ("named" if key in FIELD_NAMED else "returns" if key in FIELD_RETURNS
                        else "raises" if key in FIELD_RAISES else "free")
                section = (kind, stripped, indent)
            i += 2
            continue
        if section and stripped and section[0] != "free" and indent <= section[2]:
            kind, name, base = section
            if indent < base:
                section = None
            else:
                where = f"line {i + 1} ({name})"
                first, rest = _split_colon(stripped)
                if kind == "returns" and rest is None:
                    first, rest = "", stripped
                bad = _markup(first)
                if bad:
                    probs.append(f"{where}: entry name with {bad}, printed raw: {stripped[:70]!r}")
                elif kind == "named" and not NAMES.match(first):
                    probs.append(f"{where}: {first[:50]!r} is not a parameter name "
                                 "(prose at the entry indentation: indent it, or start a Notes section)")
                elif kind == "raises" and not EXC.match(first):
                    probs.append(f"{where}: {first[:50]!r} is not an exception name")
                elif kind == "returns" and first and not (NAMES.match(first) or TUPLE.match(first)):
                    probs.append(f"{where}: {first[:50]!r} is not a name for a returned value")
                elif kind == "returns" and (re.search(r"[.;,]\s*$", rest) or len(rest.split()) > 8):
                    probs.append(f"{where}: {stripped[:60]!r} reads as a sentence, not a type "
                                 "(indent the description under a 'name : type' line)")
        i += 1
    return probs


def _members(module):
    """(qualified name, object) of what ``automodule :members:`` shows: public functions and
    classes defined in the module, and the public methods and properties of those classes."""
    yield module.__name__, module
    for name, obj in vars(module).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
            continue
        if inspect.isfunction(obj) or inspect.isclass(obj):
            yield f"{module.__name__}.{name}", obj
        if inspect.isclass(obj):
            for mname, m in vars(obj).items():
                if mname.startswith("_"):
                    continue
                f = m.fget if isinstance(m, property) else getattr(m, "__func__", m)
                if inspect.isfunction(f) or isinstance(m, property):
                    yield f"{module.__name__}.{name}.{mname}", f


def check_package(package: str = "hddlib") -> dict[str, list[str]]:
    """Every documented object of ``package`` (all its modules) with a malformed section."""
    pkg = importlib.import_module(package)
    mods = [pkg]
    for info in pkgutil.walk_packages(pkg.__path__, package + "."):
        if info.name.rsplit(".", 1)[-1].startswith("_") or info.name.endswith("__main__"):
            continue
        mods.append(importlib.import_module(info.name))
    out: dict[str, list[str]] = {}
    for mod in mods:
        for qual, obj in _members(mod):
            probs = check_docstring(getattr(obj, "__doc__", None))
            if probs:
                out[qual] = probs
    return out


# ---------------------------------------------------------------------------------------------
# Sphinx: a warning per malformed section, before napoleon converts the docstring
# ---------------------------------------------------------------------------------------------
def _on_docstring(app, what, name, obj, options, lines):
    from sphinx.util import logging

    for p in check_docstring("\n".join(lines)):
        logging.getLogger(__name__).warning(f"malformed numpydoc section in {name}: {p}",
                                            type="docstring", subtype="numpydoc")


RAW = re.compile(r"``|:[a-z]+(:[a-z]+)?:`[^`]*`")


def raw_markup(text: str) -> list[str]:
    """Markup left as text: double backticks or a role (``:class:`X```) that reStructuredText did
    not parse (an inline literal must be followed by a space or punctuation, not ``²`` or ``..``;
    a field name is never parsed)."""
    out = []
    for m in RAW.finditer(text):
        out.append(text[max(0, m.start() - 30):m.end() + 30].replace("\n", " "))
    return out


def _on_doctree(app, doctree, docname):
    """A warning for each text node of an API page that shows markup raw."""
    from docutils import nodes
    from sphinx.util import logging

    if not docname.startswith(app.config.docstring_check_prefix):
        return
    skip = (nodes.literal, nodes.literal_block, nodes.raw, nodes.comment, nodes.math,
            nodes.math_block, nodes.doctest_block)
    log = logging.getLogger(__name__)
    for node in doctree.findall(nodes.Text):
        parent = node.parent
        if any(isinstance(a, skip) for a in _ancestors(parent)):
            continue
        for hit in raw_markup(node.astext()):
            log.warning(f"markup printed raw on the page: ...{hit}...", location=parent,
                        type="docstring", subtype="raw")


def _ancestors(node):
    while node is not None:
        yield node
        node = node.parent


def setup(app):
    app.add_config_value("docstring_check_prefix", "book/api/", "env")
    # priority 400: before napoleon (500), which rewrites the lines into reStructuredText
    app.connect("autodoc-process-docstring", _on_docstring, priority=400)
    app.connect("doctree-resolved", _on_doctree)
    return {"parallel_read_safe": True, "parallel_write_safe": True}


def main(argv: list[str]) -> int:
    found = check_package(argv[0] if argv else "hddlib")
    for qual, probs in found.items():
        for p in probs:
            print(f"{qual}: {p}")
    print(f"{sum(map(len, found.values()))} problems in {len(found)} docstrings")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
