"""Open the book's notebooks in JupyterLab (headless Chromium, offline) and check what a student sees.

Usage::

    python tools/lab_check.py [--root .] [--notebooks GLOB ...] [--run book/chen/youla_repetitive.ipynb]
                              [--allow-raw] [--shots _build/lab_screenshots]

JupyterLab is started from the venv (``jupyter lab``, ``--allow-root`` when run as root) on a free
port of 127.0.0.1 with a random token, fresh settings (every cell attached to the page: windowing
mode ``none``) and no workspace; Chromium is Debian's ``/usr/bin/chromium`` driven by playwright,
and every request that leaves 127.0.0.1 is blocked. It asserts:

* jupyterlab-myst renders the markdown cells (each rendered cell is a MyST one);
* for every notebook: no raw MyST in the rendered markdown (``{glue:text}``, ``{cite:t}``,
  ``{py:func}``, any ``{role}``, a fenced ```` ```{directive} ```` or ``:::{directive}``, a code block
  whose language is ``{...}``), and every ``{eval}`` of the source shows a stored result (none is left
  as bare code). Counts are printed per notebook; ``--allow-raw`` reports them without failing
  (notebooks not yet converted by ``tools/myst_lab.py``);
* in the ``--run`` notebook: every cell runs without error; the first slider widget
  (``hddlib.widgets.frame_widget``) goes live, a live slider is set to a value between two frames,
  and the figure changes to one that is none of the precomputed frames.

Screenshots go to ``--shots``. Exit 1 on a failure. With no browser: exit 1 under ``CI=true``,
otherwise print how to install one and exit 0.
"""

from __future__ import annotations

import argparse
import base64
import fnmatch
import json
import os
import re
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
import browser_check as bc  # noqa: E402  (Chromium path, flags, widget-state reader)
from kernels import LAB_ARGS  # noqa: E402  (kernels over CurveZMQ-encrypted TCP)

from hddlib.config import blas_env  # noqa: E402

BIN = Path(sys.executable).parent
DEFAULT_RUN = "book/chen/youla_repetitive.ipynb"

#: Raw MyST left in the rendered text of a markdown cell (outside code and math).
RAW_PATTERNS = {
    "role": re.compile(r"\{[a-z][a-z0-9_-]*(?::[a-z0-9_-]+)*\}"),
    "fence": re.compile(r"```\s*\{|:::\s*\{"),
}

# Text of the rendered markdown cells, outside code, math and hidden nodes; plus code blocks
# whose language is a MyST directive (plain Markdown renders ```{exercise} as such a block).
_JS_MARKDOWN = r"""
() => {
  const skip = 'code, pre, .katex, .katex-mathml, mjx-container, mjx-assistive-mml, math, .MathJax, script, style,'
             + ' .cm-editor';
  const cells = [...document.querySelectorAll('.jp-Notebook .jp-MarkdownCell')];
  return cells.map((cell, i) => {
    // jupyterlab-myst renders into a `.myst` widget; JupyterLab's own renderer into .jp-MarkdownOutput
    const mystOut = cell.querySelector('.jp-InputArea .myst');
    const out = mystOut || cell.querySelector('.jp-MarkdownOutput');
    if (!out) return {index: i, myst: false, rendered: false, text: '', fences: [], bareEval: [], bare: []};
    const walker = document.createTreeWalker(out, NodeFilter.SHOW_TEXT);
    let text = '';
    while (walker.nextNode()) {
      const n = walker.currentNode;
      if (n.parentElement && n.parentElement.closest(skip)) continue;
      text += n.nodeValue + ' ';
    }
    const fences = [...out.querySelectorAll('code[class*="{"], pre[class*="{"]')].map(e => e.className);
    const bareEval = [...out.querySelectorAll('code')].map(e => e.textContent).filter(t => /^glued\(/.test(t));
    // jupyterlab-myst shows a role it does not know as a bare <span> holding the role's body
    const bare = [...out.querySelectorAll('span:not([class])')].filter(e => e.children.length === 0)
                 .map(e => e.textContent);
    return {index: i, myst: !!mystOut, rendered: true, text, fences, bareEval, bare};
  });
}
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


#: What a kernel prints when its manager provisioned no CurveZMQ keys (tools/kernels.py).
PLAIN_TCP_WARNING = "Kernel is running over TCP without encryption"
#: Roles of the book that jupyterlab-myst does not know: it shows their body as plain text.
UNKNOWN_ROLE = re.compile(r"\{(glue(?::[a-z]+)?|py:[a-z]+|func|meth|class|mod|data|attr|obj|exc|any|numref|doc)\}"
                          r"`([^`]+)`")


def markdown_sources(nb: dict) -> list[str]:
    return ["".join(c["source"]) if isinstance(c["source"], list) else c["source"]
            for c in nb["cells"] if c["cell_type"] == "markdown"]


def raw_myst(cells: list[dict], sources: list[str] | None = None) -> list[str]:
    """Raw MyST found in the rendered markdown cells (one line per finding); with the cells'
    sources, also the roles jupyterlab-myst left as their bare body (e.g. a glue key)."""
    found = []
    for c in cells:
        src = sources[c["index"]] if sources and c["index"] < len(sources) else ""
        bare = set(c.get("bare", []))
        for m in UNKNOWN_ROLE.finditer(src):
            body = m.group(2).strip()
            if body in bare:
                found.append(f"cell {c['index']}: {{{m.group(1)}}}`{body}` shows as the bare text {body!r}")
        for kind, rx in RAW_PATTERNS.items():
            for m in rx.finditer(c["text"]):
                ctx = c["text"][max(0, m.start() - 20): m.end() + 30].replace("\n", " ")
                found.append(f"cell {c['index']}: raw {kind} {m.group(0)!r} in …{ctx}…")
        for f in c["fences"]:
            found.append(f"cell {c['index']}: a code block of language {f!r} (an unrendered directive)")
        for e in c["bareEval"]:
            found.append(f"cell {c['index']}: {{eval}}`{e}` shows as code (no stored result)")
    return found


class Lab:
    """A JupyterLab server from the venv on a free port, with fresh settings and a token."""

    def __init__(self, root: Path, tmp: Path):
        self.root, self.tmp = root, tmp
        self.port, self.token = free_port(), secrets.token_hex(16)
        self.origin = f"http://127.0.0.1:{self.port}"
        settings = tmp / "settings"
        for name, value in {
            "@jupyterlab/notebook-extension/tracker": {"windowingMode": "none"},
            "@jupyterlab/apputils-extension/notification": {"fetchNews": "false", "checkForUpdates": False},
            # never write the notebooks: jupyterlab-myst marks them changed, Run All adds outputs
            "@jupyterlab/docmanager-extension/plugin": {"autosave": False},
        }.items():
            f = settings / (name + ".jupyterlab-settings")
            f.parent.mkdir(parents=True, exist_ok=True)
            f.write_text(json.dumps(value))
        self.env = {
            **os.environ,
            "JUPYTERLAB_SETTINGS_DIR": str(settings),
            "JUPYTERLAB_WORKSPACES_DIR": str(tmp / "workspaces"),
            "JUPYTER_RUNTIME_DIR": str(tmp / "runtime"),
            **blas_env(1),
        }
        self.env.pop("MPLBACKEND", None)
        self.cmd = [
            str(BIN / "jupyter"), "lab", "--no-browser", "--ServerApp.ip=127.0.0.1",
            f"--ServerApp.port={self.port}", "--ServerApp.port_retries=0",
            f"--IdentityProvider.token={self.token}", f"--ServerApp.root_dir={root}",
            "--expose-app-in-browser", "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
            *LAB_ARGS,
        ] + (["--allow-root"] if os.geteuid() == 0 else [])
        self.proc: subprocess.Popen | None = None

    def api(self, path: str, method: str = "GET"):
        req = urllib.request.Request(f"{self.origin}{path}", method=method,
                                     headers={"Authorization": f"token {self.token}"})
        with urllib.request.urlopen(req, timeout=10) as r:
            body = r.read()
        return json.loads(body) if body else None

    def __enter__(self) -> Lab:
        self.log = open(self.tmp / "lab.log", "w")
        self.proc = subprocess.Popen(self.cmd, env=self.env, stdout=self.log, stderr=subprocess.STDOUT,
                                     cwd=self.root)
        t0 = time.time()
        while time.time() - t0 < 90:
            if self.proc.poll() is not None:
                raise RuntimeError(f"jupyter lab exited ({self.proc.returncode}); see {self.tmp / 'lab.log'}:\n"
                                   + (self.tmp / "lab.log").read_text()[-2000:])
            try:
                self.api("/api/status")
                return self
            except OSError:
                time.sleep(0.5)
        raise RuntimeError("jupyter lab did not answer within 90 s")

    def stop_kernels(self) -> None:
        for s in self.api("/api/sessions") or []:
            self.api(f"/api/sessions/{s['id']}", method="DELETE")

    def __exit__(self, *exc) -> None:
        if self.proc and self.proc.poll() is None:
            try:
                self.stop_kernels()
            except OSError:
                pass
            self.proc.terminate()
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        self.log.close()


def start_lab_page(page, lab: Lab, timeout_s: float = 120) -> None:
    """Load JupyterLab once (empty workspace) and wait until the app has restored."""
    page.goto(f"{lab.origin}/lab?reset&token={lab.token}", wait_until="domcontentloaded")
    page.wait_for_function("() => window.jupyterapp && window.jupyterapp.shell", timeout=timeout_s * 1000)
    page.evaluate("async () => { await window.jupyterapp.restored; return true; }")


def open_notebook(page, rel: str, n_markdown: int, timeout_s: float = 90) -> list[dict]:
    """Open one notebook in the running app; wait until its markdown cells are rendered."""
    page.evaluate(
        "async (path) => { const app = window.jupyterapp;"
        " const w = await app.commands.execute('docmanager:open', {path, factory: 'Notebook'});"
        " await w.context.ready; await w.revealed; return true; }", rel)
    t0 = time.time()
    cells: list[dict] = []
    while time.time() - t0 < timeout_s:
        cells = page.evaluate(_JS_MARKDOWN)
        if len(cells) >= n_markdown and all(c["rendered"] for c in cells):
            break
        time.sleep(0.5)
    time.sleep(1.0)  # inline expressions render just after their cell
    return page.evaluate(_JS_MARKDOWN)


def close_notebook(page) -> None:
    """Close the open notebook without saving (jupyterlab-myst may mark it changed)."""
    page.evaluate("() => { const app = window.jupyterapp;"
                  " for (const w of [...app.shell.widgets('main')]) w.dispose(); return true; }")


def _js_app(page, code: str):
    return page.evaluate("async () => { const app = window.jupyterapp; " + code + " }")


def wait_run_all(page, timeout_s: float) -> list[str]:
    """Run every cell of the open notebook (JupyterLab's Run All, awaited); return the errors shown."""
    page.wait_for_function(
        "() => { const w = window.jupyterapp && window.jupyterapp.shell.currentWidget;"
        " return w && w.sessionContext && w.sessionContext.session && w.sessionContext.session.kernel"
        " && w.sessionContext.session.kernel.status === 'idle'; }", timeout=120_000)
    done = page.evaluate(
        "async (ms) => { const app = window.jupyterapp;"
        " const run = app.commands.execute('notebook:run-all-cells');"
        " const late = new Promise(r => setTimeout(() => r('timeout'), ms));"
        " return String(await Promise.race([run, late])); }", int(timeout_s * 1000))
    if done == "timeout":
        raise TimeoutError(f"the cells did not finish within {timeout_s:.0f} s")
    page.wait_for_function(
        "() => window.jupyterapp.shell.currentWidget.sessionContext.session.kernel.status === 'idle'",
        timeout=60_000)
    return page.evaluate(
        "() => [...document.querySelectorAll('.jp-OutputArea-output[data-mime-type=\"application/"
        "vnd.jupyter.stderr\"]')].map(e => e.textContent).filter(t => /Error|Traceback/.test(t))"
        ".map(t => t.slice(0, 300))") + ([] if done == "true" else [f"Run All answered {done!r}"])


def first_widget_frames(nb: dict) -> tuple[list[bytes], list[str]]:
    """PNG frames and the first slider's labels of the notebook's first frame widget (saved state)."""
    state = nb.get("metadata", {}).get("widgets", {}).get("application/vnd.jupyter.widget-state+json", {}) \
        .get("state", {})
    for cell in nb["cells"]:
        for out in cell.get("outputs", []):
            view = out.get("data", {}).get("application/vnd.jupyter.widget-view+json")
            if not view:
                continue
            info = bc.describe_widget(state, view["model_id"])
            if info["frames"] is None:
                continue

            def flat(fr):
                return [fr] if isinstance(fr, bytes | bytearray) else [x for f in fr for x in flat(f)]

            return flat(info["frames"]), list(info["sliders"][0]["labels"] or [])
    return [], []


def between_frames(labels: list[str]) -> float | None:
    """A value halfway between the first two numeric slider labels (not a frame value)."""
    try:
        vals = [float(s) for s in labels]
    except ValueError:
        return None
    return (vals[0] + vals[1]) / 2 if len(vals) >= 2 else None


def image_bytes(page, src: str | None) -> bytes | None:
    """The bytes behind an <img> src (ipywidgets 8 shows images as blob: URLs)."""
    if not src:
        return None
    if src.startswith("data:"):
        return base64.b64decode(src.split(",", 1)[1])
    b64 = page.evaluate(
        "async (u) => { const b = new Uint8Array(await (await fetch(u)).arrayBuffer()); let s = '';"
        " for (let i = 0; i < b.length; i++) s += String.fromCharCode(b[i]); return btoa(s); }", src)
    return base64.b64decode(b64)


def live_slider_check(page, nb: dict, shots: Path, timeout_s: float = 90) -> tuple[list[str], dict]:
    fails: list[str] = []
    frames, labels = first_widget_frames(nb)
    target = between_frames(labels)
    info = {"target": target, "frames": len(frames)}
    if target is None:
        return [f"the first slider's values {labels!r} are not numbers: pick a --run notebook whose first "
                "widget slides over numbers"], info
    box = page.locator(".hdd-frame-widget").first
    box.scroll_into_view_if_needed()
    toggle = box.locator(".hdd-live-toggle")
    if toggle.count() == 0:
        return ["the first frame widget has no live toggle (hddlib.widgets.frame_widget with frames.draw)"], info
    toggle.first.click()
    img = box.locator("img.hdd-live-image")
    img.wait_for(timeout=30_000)
    before = img.get_attribute("src")
    readout = box.locator(".widget-slider .widget-readout").first
    readout.click()
    page.keyboard.press("Control+A")
    page.keyboard.type(f"{target:g}")
    page.keyboard.press("Enter")
    t0 = time.time()
    after = before
    while time.time() - t0 < timeout_s:
        after = img.get_attribute("src")
        status = box.locator(".hdd-live-status").inner_text()
        if after != before and "computing" not in status:
            break
        time.sleep(0.5)
    info["status"] = box.locator(".hdd-live-status").inner_text()
    info["readout"] = readout.inner_text()
    box.screenshot(path=str(shots / "live_slider.png"))
    if after == before:
        fails.append(f"the live figure did not change after setting the slider to {target:g} "
                     f"(status: {info['status']!r})")
        return fails, info
    png = image_bytes(page, after)
    if png is None or not png.startswith(b"\x89PNG"):
        fails.append(f"the live figure is not a PNG ({(after or '')[:40]!r})")
    elif png in frames:
        fails.append(f"the figure at {target:g} is one of the precomputed frames: nothing was computed")
    if "computed" not in info["status"]:
        fails.append(f"the status line does not say the figure was computed: {info['status']!r}")
    return fails, info


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=str(ROOT), help="JupyterLab root (the notebooks are relative to it)")
    ap.add_argument("--notebooks", nargs="*", default=["book/**/*.ipynb"], help="globs under --root")
    ap.add_argument("--run", default=DEFAULT_RUN, help="notebook (under --root) whose cells are run and "
                    "whose first slider goes live; 'none' to skip")
    ap.add_argument("--allow-raw", action="store_true", help="report raw MyST per notebook, do not fail on it")
    ap.add_argument("--shots", default=str(ROOT / "_build" / "lab_screenshots"))
    ap.add_argument("--run-timeout", type=float, default=240.0)
    args = ap.parse_args(argv)
    root = Path(args.root).resolve()
    shots = Path(args.shots)
    shots.mkdir(parents=True, exist_ok=True)
    ci = os.environ.get("CI", "").lower() in ("1", "true", "yes")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        print("lab check: Python playwright is not installed (pip install -r requirements.txt).\n"
              + bc.INSTALL_HINT, file=sys.stderr)
        return 1 if ci else 0
    if not (Path(bc.CHROMIUM).exists() or shutil.which(bc.CHROMIUM)):
        print(f"lab check: no Chromium at {bc.CHROMIUM}.\n{bc.INSTALL_HINT}", file=sys.stderr)
        if ci:
            print("lab check: FAILED (CI=true requires the browser)", file=sys.stderr)
            return 1
        print("lab check: skipped (not CI)", file=sys.stderr)
        return 0

    notebooks = sorted({p for g in args.notebooks for p in root.glob(g)
                        if ".ipynb_checkpoints" not in p.parts and p.suffix == ".ipynb"})
    if not notebooks:
        print(f"lab check: no notebook matches {args.notebooks} under {root}", file=sys.stderr)
        return 1
    run_rel = None if args.run.lower() == "none" else args.run
    if run_rel and not (root / run_rel).exists():
        print(f"lab check: --run {run_rel} not found under {root}", file=sys.stderr)
        return 1
    from playwright.sync_api import sync_playwright

    t0 = time.perf_counter()
    failed = 0
    blocked: list[str] = []
    with tempfile.TemporaryDirectory(prefix="hdd-lab-") as tmp_s, sync_playwright() as pw:
        tmp = Path(tmp_s)
        with Lab(root, tmp) as lab:
            ctx = pw.chromium.launch_persistent_context(
                str(tmp / "profile"), executable_path=bc.CHROMIUM, headless=True, args=bc.CHROME_ARGS,
                viewport={"width": 1280, "height": 900})

            def route(r):
                u = r.request.url
                if u.startswith((lab.origin, "data:", "blob:", "ws://127.0.0.1")):
                    return r.continue_()
                blocked.append(u)
                return r.abort()

            ctx.route("**/*", route)
            page = ctx.new_page()
            page.set_default_timeout(60_000)
            start_lab_page(page, lab)
            for nbp in notebooks:
                rel = nbp.relative_to(root).as_posix()
                before = nbp.read_bytes()
                nb = json.loads(before)
                n_md = sum(c["cell_type"] == "markdown" for c in nb["cells"])
                t1 = time.perf_counter()
                fails: list[str] = []
                raw: list[str] = []
                try:
                    cells = open_notebook(page, rel, n_md)
                    if len(cells) < n_md:
                        fails.append(f"{len(cells)} of {n_md} markdown cells on the page")
                    if cells and not any(c["myst"] for c in cells):
                        fails.append("no markdown cell is rendered by jupyterlab-myst (is it installed and "
                                     "enabled? `jupyter labextension list`)")
                    raw = raw_myst(cells, markdown_sources(nb))
                    page.screenshot(path=str(shots / (rel.replace("/", "__") + ".png")))
                    note = f"{len(raw)} raw MyST"
                    if raw and not args.allow_raw:
                        fails += raw
                    if run_rel == rel:
                        errors = wait_run_all(page, args.run_timeout)
                        fails += [f"cell error: {e}" for e in errors]
                        more, info = live_slider_check(page, nb, shots)
                        fails += more
                        note += f"; ran every cell; live slider at {info.get('target')}: {info.get('status', '')!r}"
                        # after the run, the prose re-renders with kernel results: check it again
                        raw2 = raw_myst(page.evaluate(_JS_MARKDOWN), markdown_sources(nb))
                        if raw2 and not args.allow_raw:
                            fails += [f"after the run: {r}" for r in raw2]
                except Exception as e:  # noqa: BLE001 - report the notebook, go on
                    fails.append(f"check crashed: {type(e).__name__}: {e}"[:600])
                    note = "crashed"
                finally:
                    try:
                        close_notebook(page)
                        lab.stop_kernels()
                    except Exception:  # noqa: BLE001 - the next notebook starts clean anyway
                        pass
                if nbp.read_bytes() != before:
                    fails.append("the notebook file changed during the check (JupyterLab saved it)")
                status = "FAIL" if fails else "ok  "
                failed += bool(fails)
                print(f"{status} {rel}: {n_md} markdown cells, {note} ({time.perf_counter() - t1:.0f} s)", flush=True)
                for f in fails[:12]:
                    print(f"     - {f}")
                if args.allow_raw and raw:
                    for r in raw[:3]:
                        print(f"     (allowed) {r}")
            ctx.close()
        # the kernels' start-up messages are in the server's log (closed and complete by now)
        plain = (tmp / "lab.log").read_text(errors="replace").count(PLAIN_TCP_WARNING)
        if plain:
            failed += 1
            print(f"FAIL {plain} kernel start(s) warned {PLAIN_TCP_WARNING!r} (tools/kernels.py)")
    outside = sorted({u for u in blocked if not fnmatch.fnmatch(u, "*127.0.0.1*")})
    if outside:
        print(f"lab check: {len(outside)} request(s) outside 127.0.0.1 blocked, e.g. {outside[:3]}")
    dt = time.perf_counter() - t0
    print(f"lab check: {len(notebooks) - failed} of {len(notebooks)} notebooks pass, {dt:.0f} s; "
          f"screenshots in {shots}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
