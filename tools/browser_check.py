"""Open every page of the built book in headless Chromium, offline, and check what a reader sees.

Usage::

    python tools/browser_check.py [--build _build/html] [--pages GLOB ...] [--shots _build/screenshots]

The build is served from 127.0.0.1; every other request is blocked and recorded. Chromium is
Debian's ``/usr/bin/chromium`` (never a downloaded browser), driven by Python ``playwright``. On
every page it asserts (issue 12):

* no request leaves the build, no local file is missing (HTTP 4xx) and no script error is raised;
* every formula is typeset (each ``.math`` element holds an ``mjx-container``) and no raw TeX
  delimiter (``\\(``, ``\\)``, ``\\[``, ``\\]``, ``$$``) is left in the text outside code;
* every widget cell renders, with as many sliders as its saved state has;
* moving each slider shows the frame precomputed for that value: for every combination of slider
  positions, the one visible image must be byte-identical to the PNG stored at that position of the
  widget's nested ``Stack`` in the notebook's saved widget state (``hddlib.widgets``); a slider
  widget without precomputed frames fails (its figure cannot move without a kernel);
* no broken image, and every internal link resolves (file and ``#anchor``);
* code cells and their outputs do not overflow horizontally at 1280 px;
* at 1280 and at 400 px, at every position of every slider, its label and its readout are not cut
  and its track is at least 200 px (1280) or 150 px (400) wide;
* at 400 px the page does not scroll sideways;
* the page's HTML plus its images are at most 4 MB;
* exercises are numbered 1, 2, ... on each page, a solution's title is not a link, and theorem
  boxes carry the paper's number ("Theorem 2 (Chen & Tomizuka) — ...");
* on the API pages (``book/api/``), no reStructuredText printed raw (double backticks or a
  ``:class:`` role outside code) and no Parameters/Returns/Raises entry whose bold head is prose.

A screenshot of each page (1280 px, full page) goes to ``_build/screenshots/``, a report to
``_build/browser_report.json``. Exit status 1 if any page fails. With no browser: exit 1 under
``CI=true``, otherwise print how to install one and exit 0.
"""

from __future__ import annotations

import argparse
import base64
import fnmatch
import functools
import hashlib
import http.server
import json
import os
import re
import shutil
import socketserver
import sys
import tempfile
import threading
import time
from pathlib import Path
from urllib.parse import unquote, urldefrag, urlparse

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = os.environ.get("HDD_CHROMIUM", "/usr/bin/chromium")
CHROME_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
# bytes of HTML + images per page: the widget frames at 2x (render_frames scale=2, sharp on HiDPI
# screens) made the two pages with the most frames 3.5-3.7 MB (were 2-2.5 MB at 1x)
PAGE_BUDGET = 4_000_000
SLIDER_MODELS = {
    "IntSliderModel",
    "FloatSliderModel",
    "FloatLogSliderModel",
    "SelectionSliderModel",
    "IntRangeSliderModel",
    "FloatRangeSliderModel",
    "SelectionRangeSliderModel",
}
INSTALL_HINT = (
    "The browser check needs Debian's Chromium and the Python playwright package (already in "
    "requirements.txt):\n    sudo apt-get install chromium chromium-driver\n"
    "(set HDD_CHROMIUM=/path/to/chromium for another binary)."
)


# --------------------------------------------------------------------------------------------
# widget state of the notebooks
# --------------------------------------------------------------------------------------------
def _mid(ref: str) -> str:
    return ref.removeprefix("IPY_MODEL_")


def load_state(html_path: Path, build: Path) -> dict:
    """The notebook's saved widget state, as the page embeds it (``metadata.widgets`` of the
    notebook at build time; the page is what the reader sees, and a notebook re-executed since the
    build has new model ids). Falls back to the notebook file next to the sources."""
    m = re.search(
        r'<script type="application/vnd\.jupyter\.widget-state\+json">(.*?)</script>',
        html_path.read_text(),
        re.S,
    )
    if m:
        return json.loads(m.group(1)).get("state", {})
    nb = ROOT / html_path.relative_to(build).with_suffix(".ipynb")
    if nb.exists():
        meta = json.loads(nb.read_text()).get("metadata", {})
        return meta.get("widgets", {}).get("application/vnd.jupyter.widget-state+json", {}).get("state", {})
    return {}


def _children(state: dict, mid: str) -> list[str]:
    m = state.get(mid)
    if not m:
        return []
    kids = m["state"].get("children") or []
    return [_mid(k) for k in kids if isinstance(k, str)]


def _walk(state: dict, mid: str) -> list[str]:
    """Depth-first model ids under mid (children only: the DOM order of the views)."""
    out = [mid]
    for c in _children(state, mid):
        out += _walk(state, c)
    return out


def _image_png(state: dict, mid: str) -> bytes | None:
    m = state.get(mid)
    if not m or m["model_name"] != "ImageModel":
        return None
    for b in m.get("buffers", []):
        if b.get("path") == ["value"]:
            return base64.b64decode(b["data"])
    v = m["state"].get("value")
    return base64.b64decode(v) if isinstance(v, str) else None


def describe_widget(state: dict, root: str) -> dict:
    """Sliders and precomputed frames of one widget view (see hddlib.widgets for the layout)."""
    ids = _walk(state, root)
    sliders = [i for i in ids if state.get(i, {}).get("model_name") in SLIDER_MODELS]
    info: dict = {"root": root, "sliders": [], "frames": None, "problem": None}
    for s in sliders:
        st = state[s]["state"]
        name = state[s]["model_name"]
        if name == "SelectionSliderModel":
            labels = list(st.get("_options_labels", []))
        else:
            labels = None
        info["sliders"].append({"id": s, "model": name, "description": st.get("description", ""), "labels": labels})
    if not sliders:
        return info
    stacks = [i for i in ids if state.get(i, {}).get("model_name") == "StackModel"]
    if not stacks:
        info["problem"] = (
            "sliders without precomputed frames (the figure is drawn by Python, so it cannot move in the "
            "static page): convert this widget to hddlib.widgets"
        )
        return info
    outer = stacks[0]

    def frames_of(mid: str, depth: int):
        if depth == 0:
            return _image_png(state, mid)
        kids = _children(state, mid)
        if state.get(mid, {}).get("model_name") != "StackModel":
            return None
        return [frames_of(k, depth - 1) for k in kids]

    nsl = len(sliders)
    frames = frames_of(outer, nsl)

    def complete(fr, depth):
        if depth == 0:
            return isinstance(fr, bytes | bytearray)
        return isinstance(fr, list) and len(fr) > 0 and all(complete(f, depth - 1) for f in fr)

    if not complete(frames, nsl):
        info["problem"] = f"the Stack tree under the {nsl} slider(s) does not end in Image frames at depth {nsl}"
        return info
    info["frames"] = frames
    return info


# --------------------------------------------------------------------------------------------
# static checks of the build
# --------------------------------------------------------------------------------------------
@functools.cache
def ids_of(path: Path) -> frozenset[str]:
    text = path.read_text(errors="replace")
    return frozenset(re.findall(r'\bid="([^"]+)"', text)) | frozenset(re.findall(r'\bname="([^"]+)"', text))


def check_link(href: str, page: Path, build: Path, origin: str) -> str | None:
    if not href.startswith(origin):
        return None
    url, frag = urldefrag(href)
    path = unquote(urlparse(url).path).lstrip("/")
    target = build / path
    if path.endswith("/") or target.is_dir():
        target = target / "index.html"
    if not target.exists():
        return f"missing file {path}"
    if frag and target.suffix == ".html" and unquote(frag) not in ids_of(target):
        return f"missing anchor {path}#{frag}"
    return None


API_HEAD = re.compile(r"\*{0,2}[A-Za-z_][\w.]*(\s*,\s*\*{0,2}[A-Za-z_][\w.]*)*|\(\s*[\w\s,]+\)")
RAW_MARKUP = re.compile(r"``|:[a-z]+(:[a-z]+)?:`[^`]*`")


def _plain(fragment: str) -> str:
    import html

    return html.unescape(re.sub(r"<[^>]+>", "", fragment))


def api_markup_problems(text: str) -> list[str]:
    """What an API page shows that its docstrings did not mean to (issue 27): reStructuredText
    printed raw (double backticks, ``:class:`X``` roles) outside code, and entries of a
    Parameters/Returns/Raises list whose bold head is not a name (a line of prose at the entry
    indentation of a numpydoc section becomes one bold bullet per line)."""
    a, b = text.find("<article"), text.rfind("</article>")
    body = text[a:b] if a >= 0 and b > a else text
    out: list[str] = []
    for field in re.findall(r'<dd class="field-(?:odd|even)">(.*?)</dd>', body, re.S):
        for m in re.finditer(r'(?:^\s*|<li>\s*)<p>((?:<strong>.*?</strong>)+)', field, re.S):
            name = _plain(m.group(1)).strip()
            if not API_HEAD.fullmatch(name):
                out.append(f"a field entry's bold head is prose: {name[:70]!r}")
    clean = re.sub(r"<(pre|code|script|style|textarea)\b[^>]*>.*?</\1>", " ", body, flags=re.S)
    clean = re.sub(r'<span class="math[^"]*">.*?</span>', " ", clean, flags=re.S)
    words = re.sub(r"\s+", " ", _plain(clean))
    for m in RAW_MARKUP.finditer(words):
        out.append(f"markup printed raw: ...{words[max(0, m.start() - 40):m.end() + 30]}...")
    return out


def numbering_problems(text: str) -> list[str]:
    """The book's box numbers (tools/book_numbering.py): exercises 1, 2, ... within the page, a
    solution's title without a link (a click on it opens the dropdown), and theorem boxes with the
    paper's number, not a number counted through the book."""
    out: list[str] = []
    titles = re.findall(r'<div class="(exercise|solution|proof theorem|proof lemma|proof corollary|proof proposition)'
                        r'[^"]*"[^>]*>\s*<p class="admonition-title"[^>]*>(.*?)</p>', text, re.S)
    n = 0
    for kind, title in titles:
        plain = re.sub(r"\s+", " ", _plain(title)).strip()
        if kind == "exercise":
            n += 1
            m = re.match(r"Exercise (\d+)\b", plain)
            if not m or int(m.group(1)) != n:
                out.append(f"exercise {n} of the page is titled {plain[:40]!r} (exercises count from 1 on each page)")
        elif kind == "solution":
            if "<a " in title:
                out.append(f"the solution title {plain[:40]!r} is a link (a click jumps away instead of opening it)")
        elif not re.match(r"(Theorem|Lemma|Corollary|Proposition) [0-9IVXL]+(\.[0-9]+)*( \([^()]+\))? \u2014 ", plain):
            out.append(f"theorem box {plain[:60]!r} does not carry the paper's number ('Theorem 2 (Authors) \u2014 title')")
    return out


def page_weight(page: Path, build: Path) -> int:
    text = page.read_text(errors="replace")
    total = len(text.encode())
    for src in set(re.findall(r'<img[^>]+src="([^"]+)"', text)):
        if src.startswith(("data:", "http")):
            continue
        p = (page.parent / unquote(src.split("?")[0])).resolve()
        if p.exists():
            total += p.stat().st_size
    return total


# --------------------------------------------------------------------------------------------
# the browser
# --------------------------------------------------------------------------------------------
class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *a):  # noqa: D401
        pass


def serve(build: Path):
    handler = functools.partial(_Quiet, directory=str(build))
    httpd = socketserver.ThreadingTCPServer(("127.0.0.1", 0), handler)
    httpd.daemon_threads = True
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    return httpd, f"http://127.0.0.1:{httpd.server_address[1]}"


JS_MATH = r"""
() => {
  if (!document.body) return {n: 0, nmath: 0, untypeset: [], raw: []};
  const maths = Array.from(document.querySelectorAll('.math'));
  const untypeset = maths.filter(m => !m.querySelector('mjx-container')).map(m => m.textContent.slice(0, 60));
  const n = document.querySelectorAll('mjx-container').length;
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  const raw = [];
  const skip = 'PRE,CODE,SCRIPT,STYLE,TEXTAREA,MJX-CONTAINER,MJX-ASSISTIVE-MML,KBD,SAMP';
  let node;
  while ((node = walker.nextNode())) {
    let el = node.parentElement, bad = false;
    while (el) { if (skip.includes(el.tagName)) { bad = true; break; } el = el.parentElement; }
    if (bad) continue;
    const t = node.textContent;
    if (/\\\(|\\\)|\\\[|\\\]|\$\$|\$\\[a-zA-Z]/.test(t)) raw.push(t.trim().slice(0, 80));
  }
  return {n, nmath: maths.length, untypeset, raw};
}
"""

JS_WIDGETS = r"""
() => Array.from(document.querySelectorAll('script[type="application/vnd.jupyter.widget-view+json"]')).map(s => {
  let id = null; try { id = JSON.parse(s.textContent).model_id; } catch (e) {}
  const area = s.parentElement;
  const w = area.querySelector('.jupyter-widgets');
  const r = area.getBoundingClientRect();
  return {id, rendered: !!w, height: r.height, sliders: area.querySelectorAll('.widget-slider').length};
})
"""

JS_LAYOUT = r"""
() => {
  const sel = ['.cell_input pre', '.cell_output pre', '.cell_output .output', '.cell_output img',
               '.cell_output .jupyter-widgets', '.cell_output table'];
  const over = [];
  for (const el of document.querySelectorAll(sel.join(','))) {
    if (el.offsetParent === null) continue;
    const box = el.closest('.cell') || el.parentElement;
    if (el.scrollWidth > el.clientWidth + 2 || el.getBoundingClientRect().right > box.getBoundingClientRect().right + 2) {
      const line = (el.textContent || '').split('\n').reduce((a, b) => (b.length > a.length ? b : a), '');
      over.push({tag: el.tagName, cls: el.className.toString().slice(0, 40), sw: el.scrollWidth, cw: el.clientWidth,
                 line: line.slice(0, 90)});
    }
  }
  return over;
}
"""

JS_IMAGES = r"""
() => Array.from(document.images).filter(i => i.getAttribute('src') && i.complete && i.naturalWidth === 0
        && !(i.closest('.widget-image') && i.offsetParent === null)).map(i => i.getAttribute('src').slice(0, 80))
"""

# Figures of the cell outputs (not the widget frames): the inline backend stores them at twice
# their display size with that size as the image's width (hddlib.plotting.use_style), and each must
# be shown at >= FIGURE_MIN_SCALE of it, so that the style's 8 pt legend (8 * 100/72 px at its 100
# dpi) reads at >= 9 px on the 1280 px page.
FIGURE_MIN_SCALE = 9.0 / (8.0 * 100.0 / 72.0)
JS_FIGURES = r"""
() => Array.from(document.querySelectorAll('.cell_output img')).filter(i => !i.closest('.widget-image')
        && i.offsetParent !== null && i.naturalWidth > 0).map(i => ({
  src: i.getAttribute('src').split('/').pop().slice(0, 16), natural: i.naturalWidth,
  width: i.style.width ? parseFloat(i.style.width) : (i.getAttribute('width') ? parseFloat(i.getAttribute('width')) : null),
  shown: i.getBoundingClientRect().width, ratio: i.getBoundingClientRect().height / i.getBoundingClientRect().width,
  natural_ratio: i.naturalHeight / i.naturalWidth}))
"""

# The widget frames (hddlib.widgets.render_frames, scale=2): stored at twice the CSS width their
# layout gives them, like the figures above.
JS_FRAMES = r"""
() => Array.from(document.querySelectorAll('img.widget-image')).filter(i => i.offsetParent !== null
        && i.naturalWidth > 0).map(i => ({natural: i.naturalWidth,
  width: i.style.width ? parseFloat(i.style.width) : null, shown: i.getBoundingClientRect().width}))
"""

JS_WIDE = r"""
(iw) => {
  const out = [];
  for (const e of document.querySelectorAll('body *')) {
    const r = e.getBoundingClientRect();
    if (r.right <= iw + 1 || r.width === 0 || e.offsetParent === null) continue;
    let p = e.parentElement, clipped = false;
    while (p && p !== document.body) {
      const s = getComputedStyle(p);
      if (s.overflowX !== 'visible' || s.position === 'fixed') { clipped = true; break; }
      p = p.parentElement;
    }
    if (!clipped) out.push(e.tagName + '.' + e.className.toString().split(' ')[0] + ' ' + (e.textContent || '').trim().slice(0, 50));
  }
  return out.slice(0, 3);
}
"""

JS_LINKS = "() => Array.from(document.querySelectorAll('a[href]')).map(a => a.href)"

JS_VISIBLE_FRAME = r"""
async (idx) => {
  const s = document.querySelectorAll('script[type="application/vnd.jupyter.widget-view+json"]')[idx];
  const imgs = Array.from(s.parentElement.querySelectorAll('img')).filter(i => {
    if (i.offsetParent === null) return false;
    const r = i.getBoundingClientRect(); return r.width > 0 && r.height > 0;
  });
  if (imgs.length !== 1) return {n: imgs.length};
  const buf = await (await fetch(imgs[0].src)).arrayBuffer();
  const h = new Uint8Array(await crypto.subtle.digest('SHA-256', buf));
  return {n: 1, sha: Array.from(h, x => x.toString(16).padStart(2, '0')).join('')};
}
"""

JS_READOUTS = r"""
(idx) => {
  const s = document.querySelectorAll('script[type="application/vnd.jupyter.widget-view+json"]')[idx];
  return Array.from(s.parentElement.querySelectorAll('.widget-slider')).map(w => {
    const r = w.querySelector('.widget-readout'); return r ? r.textContent.trim() : null; });
}
"""


JS_SLIDER_FIT = r"""
([idx, k]) => {
  const s = document.querySelectorAll('script[type="application/vnd.jupyter.widget-view+json"]')[idx];
  const w = Array.from(s.parentElement.querySelectorAll('.widget-slider'))[k];
  if (!w || w.offsetParent === null) return null;
  const lab = w.querySelector(':scope > .widget-label');
  const ro = w.querySelector(':scope > .widget-readout');
  const tr = w.querySelector(':scope > .slider-container');
  const box = w.getBoundingClientRect();
  const text = lab ? lab.textContent.trim() : '';
  return {label: text, readout: ro ? ro.textContent.trim() : '',
    labelCut: text !== '' && (lab.scrollWidth > lab.clientWidth + 1 || lab.scrollHeight > lab.clientHeight + 2),
    readoutCut: !!ro && (ro.scrollWidth > ro.clientWidth + 1 || ro.getBoundingClientRect().right > box.right + 1),
    track: tr ? tr.getBoundingClientRect().width : 0};
}
"""
#: Narrowest usable slider track (px) at each width of the check.
MIN_TRACK_PX = {1280: 200, 400: 150}


def check_slider_fit(page, view_idx: int, info: dict, width: int, fails: list[str]) -> None:
    """At every position of every slider of a widget: the label is not cut, the readout (the
    value's label) is not cut, and the track is at least ``MIN_TRACK_PX[width]`` wide."""
    problems: list[str] = []
    for k, sl in enumerate(info["sliders"]):
        n = len(sl["labels"]) if sl["labels"] else 1
        cur = None
        for pos in range(n):
            if sl["labels"]:
                set_slider(page, view_idx, k, pos, cur)
                cur = pos
                page.wait_for_timeout(20)
            fit = page.evaluate(JS_SLIDER_FIT, [view_idx, k])
            if fit is None:
                continue
            if fit["labelCut"] and pos == 0:
                problems.append(f"label {fit['label'][:40]!r} cut")
            if fit["readoutCut"]:
                problems.append(f"readout {fit['readout'][:40]!r} cut")
            if fit["track"] < MIN_TRACK_PX[width] and pos == 0:
                problems.append(f"track of {fit['label'][:30]!r} {fit['track']:.0f} px < {MIN_TRACK_PX[width]} px")
        if sl["labels"] and cur:
            set_slider(page, view_idx, k, 0, cur)
    if problems:
        fails.append(f"widget {view_idx + 1} at {width} px: " + "; ".join(problems[:4]))


def set_slider(page, view_idx: int, slider_idx: int, pos: int, cur: int | None) -> None:
    """Move a slider with the keyboard, as a reader would: Home, then one ArrowRight per step
    (or the difference from the current position ``cur``)."""
    handle = page.locator('script[type="application/vnd.jupyter.widget-view+json"]').nth(view_idx).locator(
        "xpath=.."
    ).locator(".widget-slider .noUi-handle").nth(slider_idx)
    handle.focus()
    if cur is None:
        page.keyboard.press("Home")
        cur = 0
    key = "ArrowRight" if pos > cur else "ArrowLeft"
    for _ in range(abs(pos - cur)):
        page.keyboard.press(key)


def check_frames(page, view_idx: int, info: dict, fails: list[str]) -> int:
    """Move every slider through every position; compare the visible frame. Returns frames checked."""
    frames = info["frames"]
    sl = info["sliders"]
    shape = []
    f = frames
    for _ in sl:
        shape.append(len(f))
        f = f[0]
    import itertools

    checked = 0
    prev = None
    for combo in itertools.product(*(range(n) for n in shape)):
        for k, pos in enumerate(combo):
            if prev is None or prev[k] != pos:
                set_slider(page, view_idx, k, pos, None if prev is None else prev[k])
        prev = combo
        want = frames
        for pos in combo:
            want = want[pos]
        want_sha = hashlib.sha256(want).hexdigest()
        got = None
        for _ in range(40):
            got = page.evaluate(JS_VISIBLE_FRAME, view_idx)
            if got.get("sha") == want_sha:
                break
            page.wait_for_timeout(50)
        checked += 1
        if got.get("sha") != want_sha:
            labels = [s["labels"][p] if s["labels"] else str(p) for s, p in zip(sl, combo)]
            readouts = page.evaluate(JS_READOUTS, view_idx)
            why = f"{got['n']} visible images" if got.get("n") != 1 else "a different frame is shown"
            fails.append(
                f"widget {view_idx + 1}: at {dict(zip([s['description'] for s in sl], labels))} "
                f"(readouts {readouts}) {why}, not the precomputed one"
            )
            return checked
    return checked


def _benign(text: str) -> bool:
    """Console errors that are not faults of the page: the theme's first-visit message (a fresh
    profile has no saved light/dark mode) and the load failures already reported as requests."""
    return text.startswith("Got invalid theme mode: .") or "Failed to load resource" in text


def check_page(ctx, url: str, page_path: Path, build: Path, origin: str, shots: Path, blocked: list) -> dict:
    res: dict = {"page": str(page_path.relative_to(build)), "fails": [], "notes": []}
    fails = res["fails"]
    page = ctx.new_page()
    errors: list[str] = []
    missing: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)[:200]))
    page.on("console", lambda m: errors.append(m.text[:200]) if m.type == "error" and not _benign(m.text) else None)
    page.on(
        "response",
        lambda r: missing.append(f"{r.status} {r.url.removeprefix(origin)}") if r.status >= 400 and r.url.startswith(origin) else None,
    )
    nblocked0 = len(blocked)
    t0 = time.perf_counter()
    page.set_viewport_size({"width": 1280, "height": 900})
    page.goto(url, wait_until="load")
    page.wait_for_function(
        "() => !window.MathJax || !MathJax.startup || !MathJax.startup.promise || MathJax.startup.document"
        " && MathJax.startup.document.processed !== undefined",
        timeout=15000,
    )
    try:
        page.evaluate("async () => { if (window.MathJax && MathJax.startup && MathJax.startup.promise) await MathJax.startup.promise; }")
    except Exception as e:  # noqa: BLE001
        fails.append(f"MathJax did not start: {e}")
    state = load_state(page_path, build)
    # widgets render asynchronously: wait until every view has rendered (or time out)
    nviews = page.locator('script[type="application/vnd.jupyter.widget-view+json"]').count()
    if nviews:
        try:
            page.wait_for_function(
                "() => Array.from(document.querySelectorAll('script[type=\"application/vnd.jupyter.widget-view+json\"]'))"
                ".every(s => s.parentElement.querySelector('.jupyter-widgets'))",
                timeout=20000,
            )
        except Exception:  # noqa: BLE001
            pass
    # --- math
    m = page.evaluate(JS_MATH)
    res["formulas"] = m["n"]
    if m["untypeset"]:
        fails.append(f"{len(m['untypeset'])} of {m['nmath']} formulas not typeset, e.g. {m['untypeset'][:2]}")
    if m["raw"]:
        fails.append(f"raw TeX left in the text ({len(m['raw'])}), e.g. {m['raw'][:2]}")
    # --- widget cells of the notebook that carry no widget output (a stripped or unexecuted cell
    #     would leave the page without its sliders, and nothing above would notice)
    nb_path = ROOT / page_path.relative_to(build).with_suffix(".ipynb")
    if nb_path.exists():
        cells = json.loads(nb_path.read_text()).get("cells", [])
        bare = [
            "".join(c.get("source", ""))[:50]
            for c in cells
            if c.get("cell_type") == "code"
            and re.search(r"\b(frame_widget|interact|interactive)\(", "".join(c.get("source", "")))
            and not any("application/vnd.jupyter.widget-view+json" in o.get("data", {}) for o in c.get("outputs", []))
        ]
        if bare:
            fails.append(f"{len(bare)} widget cells without a saved widget output, e.g. {bare[:2]}")
    # --- API pages: numpydoc sections that render (tools/docstring_check.py warns in the build)
    if res["page"].startswith("book/api/"):
        api = api_markup_problems(page_path.read_text(errors="replace"))
        if api:
            fails.append(f"{len(api)} malformed docstring sections on the page, e.g. {api[:3]}")
    # --- exercise and theorem numbers
    num = numbering_problems(page_path.read_text(errors="replace"))
    if num:
        fails.append(f"{len(num)} box numbers or titles off, e.g. {num[:2]}")
    # --- images, links
    broken = page.evaluate(JS_IMAGES)
    if broken:
        fails.append(f"{len(broken)} broken images, e.g. {broken[:2]}")
    figs = page.evaluate(JS_FIGURES)
    res["figures"] = len(figs)
    flat = [f["src"] for f in figs if f["width"] is None or abs(f["natural"] - 2 * f["width"]) > 2]
    if flat:
        fails.append(f"{len(flat)} figures not stored at twice their display size (1x PNG), e.g. {flat[:2]}")
    small = [(f["src"], round(f["shown"] / f["width"], 2)) for f in figs
             if f["width"] and f["shown"] < FIGURE_MIN_SCALE * f["width"] - 0.5]
    if small:
        fails.append(f"{len(small)} figures shown below {FIGURE_MIN_SCALE:.0%} of their size at 1280 px (legend "
                     f"text under 9 px), e.g. {small[:3]}")
    squashed = [f["src"] for f in figs if abs(f["ratio"] - f["natural_ratio"]) > 0.02 * f["natural_ratio"]]
    if squashed:
        fails.append(f"{len(squashed)} figures drawn at another aspect ratio than stored, e.g. {squashed[:2]}")
    frames = page.evaluate(JS_FRAMES)
    res["widget_frames"] = len(frames)
    if not frames and page.evaluate("() => document.querySelectorAll('.hdd-frame-widget').length"):
        fails.append("the page has frame widgets but no visible frame image (img.widget-image)")
    flat = [f["natural"] for f in frames if f["width"] is None or abs(f["natural"] - 2 * f["width"]) > 2]
    if flat:
        fails.append(f"{len(flat)} widget frames not stored at twice their display width (render_frames "
                     f"scale=2), e.g. natural widths {flat[:3]}")
    res["min_figure_scale"] = round(min((f["shown"] / f["width"] for f in figs if f["width"]), default=1.0), 3)
    bad_links = sorted({r for h in page.evaluate(JS_LINKS) if (r := check_link(h, page_path, build, origin))})
    if bad_links:
        fails.append(f"{len(bad_links)} internal links do not resolve, e.g. {bad_links[:3]}")
    # --- layout at 1280 px
    over = page.evaluate(JS_LAYOUT)
    res["overflow_1280"] = len(over)
    if over:
        ex = "; ".join(f"{o['tag']}.{o['cls'].split()[0] if o['cls'] else ''} {o['sw']}>{o['cw']}px '{o['line']}'" for o in over[:3])
        fails.append(f"{len(over)} code cells/outputs overflow at 1280 px, e.g. {ex}")
    shots.mkdir(parents=True, exist_ok=True)
    name = res["page"].replace("/", "__").removesuffix(".html")
    page.evaluate("() => window.scrollTo(0, 0)")
    page.screenshot(path=str(shots / f"{name}.png"), full_page=True, scale="css", animations="disabled")
    # --- widgets
    views = page.evaluate(JS_WIDGETS)
    res["widgets"] = []
    for vi, v in enumerate(views):
        info = describe_widget(state, v["id"]) if v["id"] in state else None
        w = {"index": vi + 1, "sliders": v["sliders"], "rendered": v["rendered"], "frames_checked": 0}
        res["widgets"].append(w)
        if info is None:
            fails.append(f"widget {vi + 1}: model {v['id']} not in the saved widget state")
            continue
        w["expected_sliders"] = len(info["sliders"])
        w["labels"] = [s["description"] for s in info["sliders"]]
        if not v["rendered"] or v["height"] < 5:
            fails.append(f"widget {vi + 1}: not rendered ({v['height']:.0f} px tall)")
            continue
        if v["sliders"] < len(info["sliders"]):
            fails.append(f"widget {vi + 1}: {v['sliders']} of {len(info['sliders'])} sliders rendered")
            continue
        if info["problem"]:
            fails.append(f"widget {vi + 1} ({', '.join(w['labels'])}): {info['problem']}")
            continue
        if info["frames"] is not None:
            w["frames_checked"] = check_frames(page, vi, info, fails)
            check_slider_fit(page, vi, info, 1280, fails)
            w["fit_checked"] = True
    # --- 400 px
    page.set_viewport_size({"width": 400, "height": 900})
    page.wait_for_timeout(300)
    for vi, v in enumerate(views):
        info = describe_widget(state, v["id"]) if v["id"] in state else None
        if info and info["frames"] is not None and res["widgets"][vi].get("fit_checked"):
            check_slider_fit(page, vi, info, 400, fails)
    sq400 = [f["src"] for f in page.evaluate(JS_FIGURES) if abs(f["ratio"] - f["natural_ratio"]) > 0.02 * f["natural_ratio"]]
    if sq400:
        fails.append(f"at 400 px {len(sq400)} figures drawn at another aspect ratio than stored, e.g. {sq400[:2]}")
    sw = page.evaluate("() => Math.max(document.documentElement.scrollWidth, document.body.scrollWidth)")
    iw = page.evaluate("() => window.innerWidth")
    res["width_400"] = sw
    if sw > iw + 1:
        wide = page.evaluate(JS_WIDE, iw)
        fails.append(f"at 400 px the page scrolls sideways ({sw} px wide), e.g. {wide}")
    page.screenshot(path=str(shots / f"{name}__400px.png"), full_page=False)
    # --- requests, errors, weight
    ext = blocked[nblocked0:]
    if ext:
        fails.append(f"{len(ext)} requests outside the build blocked, e.g. {sorted(set(ext))[:3]}")
    if missing:
        fails.append(f"{len(missing)} local files missing, e.g. {sorted(set(missing))[:3]}")
    if errors:
        fails.append(f"{len(errors)} script errors, e.g. {errors[:2]}")
    weight = page_weight(page_path, build)
    res["bytes"] = weight
    if weight > PAGE_BUDGET:
        fails.append(f"page HTML + images {weight / 1e6:.2f} MB > {PAGE_BUDGET / 1e6:.0f} MB")
    res["seconds"] = round(time.perf_counter() - t0, 1)
    page.close()
    return res


def _print_result(res: dict) -> None:
    status = "PASS" if not res["fails"] else "FAIL"
    extra = ""
    if "formulas" in res:
        nw = len(res.get("widgets", []))
        nf = sum(w.get("frames_checked", 0) for w in res.get("widgets", []))
        extra = (
            f"  ({res['formulas']} formulas, {nw} widgets, {nf} frames checked, "
            f"{res['bytes'] / 1e6:.2f} MB, {res['seconds']} s)"
        )
    lines = [f"{status} {res['page']}{extra}"] + [f"     - {f}" for f in res["fails"]]
    print("\n".join(lines), flush=True)


def run_pages(pages: list[Path], build: Path, origin: str, shots: Path, echo: bool) -> list[dict]:
    """Check pages in one Chromium with a fresh profile (one per worker process)."""
    from playwright.sync_api import sync_playwright

    blocked: list[str] = []
    results = []
    with sync_playwright() as pw, tempfile.TemporaryDirectory(prefix="hdd-chromium-") as profile:
        ctx = pw.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, headless=True, args=CHROME_ARGS, service_workers="block"
        )

        def route(r):
            u = r.request.url
            if u.startswith(origin) or u.startswith(("data:", "blob:")):
                return r.continue_()
            blocked.append(u)
            return r.abort()

        ctx.route("**/*", route)
        for p in pages:
            url = f"{origin}/{p.relative_to(build).as_posix()}"
            try:
                res = check_page(ctx, url, p, build, origin, shots, blocked)
            except Exception as e:  # noqa: BLE001 - report the page, go on with the next
                res = {"page": str(p.relative_to(build)), "fails": [f"check crashed: {type(e).__name__}: {e}"[:400]]}
            results.append(res)
            if echo:
                _print_result(res)
        ctx.close()
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", default=str(ROOT / "_build" / "html"))
    ap.add_argument("--pages", nargs="*", default=None, help="glob(s) of pages relative to the build, e.g. 'book/kinney/*'")
    ap.add_argument("--shots", default=None, help="screenshot folder (default: <build>/../screenshots)")
    ap.add_argument("--report", default=None)
    ap.add_argument("--jobs", type=int, default=2, help="browsers in parallel (default 2)")
    args = ap.parse_args(argv)
    build = Path(args.build).resolve()
    shots = Path(args.shots) if args.shots else build.parent / "screenshots"
    report = Path(args.report) if args.report else build.parent / "browser_report.json"
    ci = os.environ.get("CI", "").lower() in ("1", "true", "yes")

    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        msg = "browser check: Python playwright is not installed (pip install -r requirements.txt)."
        print(msg + "\n" + INSTALL_HINT, file=sys.stderr)
        return 1 if ci else 0
    if not (Path(CHROMIUM).exists() or shutil.which(CHROMIUM)):
        print(f"browser check: no Chromium at {CHROMIUM}.\n{INSTALL_HINT}", file=sys.stderr)
        if ci:
            print("browser check: FAILED (CI=true requires the browser)", file=sys.stderr)
            return 1
        print("browser check: skipped (not CI)", file=sys.stderr)
        return 0
    if not (build / "index.html").exists():
        print(f"browser check: no built book at {build} (run make book first)", file=sys.stderr)
        return 1

    pages = sorted(p for p in build.rglob("*.html") if not p.relative_to(build).parts[0].startswith("_"))
    pages = [p for p in pages if p.name not in ("search.html", "genindex.html", "py-modindex.html")]
    pages = [p for p in pages if 'http-equiv="Refresh"' not in p.read_text(errors="replace")[:500]]
    if args.pages:
        pages = [p for p in pages if any(fnmatch.fnmatch(str(p.relative_to(build)), g) for g in args.pages)]
    httpd, origin = serve(build)
    t0 = time.perf_counter()
    jobs = max(1, min(args.jobs, len(pages)))
    # balance the workers by page size (long pages cost the most: typesetting, screenshots)
    chunks: list[list[Path]] = [[] for _ in range(jobs)]
    loads = [0] * jobs
    for p in sorted(pages, key=lambda q: -q.stat().st_size):
        k = loads.index(min(loads))
        chunks[k].append(p)
        loads[k] += p.stat().st_size
    results: list[dict] = []
    if jobs == 1:
        results = run_pages(chunks[0], build, origin, shots, True)
    else:
        import multiprocessing as mp

        with mp.get_context("fork").Pool(jobs) as pool:
            for part in pool.starmap(run_pages, [(c, build, origin, shots, True) for c in chunks]):
                results += part
    results.sort(key=lambda r: r["page"])
    httpd.shutdown()
    dt = time.perf_counter() - t0
    nfail = sum(1 for r in results if r["fails"])
    report.write_text(json.dumps({"seconds": round(dt, 1), "pages": results}, indent=1))
    print(f"browser check: {len(results) - nfail} of {len(results)} pages pass, {dt:.0f} s; screenshots in {shots}")
    return 1 if nfail else 0


if __name__ == "__main__":
    sys.exit(main())
