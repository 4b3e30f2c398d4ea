"""Install the rendered book's browser assets from the npm registry and copy them into the build.

The pages of the book must load nothing from outside the build (issue 12): MathJax 3, require.js and
the ipywidgets 8 HTML manager come from the npm registry, pinned by the committed ``package.json``
and ``package-lock.json``. This script runs ``npm ci`` when ``node_modules`` is missing or older than
the lock file, then copies the files the pages need into ``book_assets/`` (a root folder listed in
Sphinx's ``html_static_path``, so its content lands in ``_build/html/_static/``; it is deliberately
not named ``_static``, because Jupyter Book 1 injects every script of a root ``_static`` into every
page). ``_config.yml`` points ``mathjax_path`` and ``nb_ipywidgets_js`` at these copies.

Usage: ``python tools/book_assets.py`` (``make book`` and ``make test`` call it).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NODE_MODULES = ROOT / "node_modules"
OUT = ROOT / "book_assets"

# (source under node_modules, destination under book_assets, file suffixes to keep or None for all)
COPIES: list[tuple[str, str, tuple[str, ...] | None]] = [
    ("mathjax/es5/tex-mml-chtml.js", "mathjax/tex-mml-chtml.js", None),
    # MathJax loads TeX extensions (ams, boldsymbol, ...), the CHTML fonts, the menu and the
    # assistive-MathML code on demand from next to tex-mml-chtml.js.
    ("mathjax/es5/input/tex/extensions", "mathjax/input/tex/extensions", None),
    ("mathjax/es5/input/mml", "mathjax/input/mml", None),
    ("mathjax/es5/output/chtml/fonts/woff-v2", "mathjax/output/chtml/fonts/woff-v2", None),
    ("mathjax/es5/a11y", "mathjax/a11y", None),
    ("mathjax/es5/ui", "mathjax/ui", None),
    ("mathjax/es5/adaptors", "mathjax/adaptors", None),
    ("mathjax/LICENSE", "mathjax/LICENSE", None),
    ("requirejs/require.js", "requirejs/require.js", None),
    # The widget manager and the Font Awesome files its CSS refers to by relative URL.
    ("@jupyter-widgets/html-manager/dist", "html-manager", (".js", ".woff2", ".woff", ".txt")),
]
EXCLUDE_FILES = {"embed.js", "libembed-amd.js"}  # the non-AMD bundle and the library build


def die(msg: str) -> None:
    print(f"book_assets: {msg}", file=sys.stderr)
    sys.exit(2)


def need_npm_ci() -> bool:
    stamp = NODE_MODULES / ".package-lock.json"  # written by npm ci / npm install
    lock = ROOT / "package-lock.json"
    if not lock.exists():
        die("package-lock.json is missing; it is committed with package.json (run `npm install` to recreate)")
    return not stamp.exists() or stamp.stat().st_mtime < lock.stat().st_mtime


def npm_ci() -> None:
    npm = shutil.which("npm")
    node = shutil.which("node")
    if npm is None or node is None:
        die(
            "Node.js and npm are needed to install the book's MathJax and widget scripts from the npm "
            "registry, but `node`/`npm` are not on PATH. Install them, e.g. `sudo apt-get install nodejs npm` "
            "(Debian/Ubuntu) or from https://nodejs.org, then run make again."
        )
    print("book_assets: npm ci (MathJax 3, require.js, @jupyter-widgets/html-manager) ...", flush=True)
    cmd = [npm, "ci", "--no-audit", "--no-fund", "--ignore-scripts", "--loglevel=error"]
    r = subprocess.run(cmd, cwd=ROOT)
    if r.returncode != 0:
        die(f"`{' '.join(cmd)}` failed with exit code {r.returncode} (is the npm registry reachable?)")


def check_versions() -> None:
    want = json.loads((ROOT / "package.json").read_text())["dependencies"]
    for name, version in want.items():
        pj = NODE_MODULES / name / "package.json"
        if not pj.exists():
            die(f"{name} is missing from node_modules after npm ci")
        got = json.loads(pj.read_text())["version"]
        if got != version:
            die(f"{name} {got} installed but package.json pins {version}; delete node_modules and run again")


def copy_assets() -> int:
    if OUT.exists():
        shutil.rmtree(OUT)
    total = 0
    for src_rel, dst_rel, suffixes in COPIES:
        src = NODE_MODULES / src_rel
        dst = OUT / dst_rel
        if not src.exists():
            die(f"{src} not found; the pinned package layout changed")
        files = [src] if src.is_file() else sorted(p for p in src.rglob("*") if p.is_file())
        for f in files:
            if f.name in EXCLUDE_FILES or f.suffix == ".map":
                continue
            if suffixes is not None and f.suffix not in suffixes:
                continue
            target = dst if src.is_file() else dst / f.relative_to(src)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, target)
            total += f.stat().st_size
    return total


def main() -> None:
    if need_npm_ci():
        npm_ci()
    check_versions()
    total = copy_assets()
    print(f"book_assets: {total / 1e6:.1f} MB copied into {OUT.relative_to(ROOT)}/")


if __name__ == "__main__":
    main()
