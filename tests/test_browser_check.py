"""The offline-book tooling: the browser check's reading of saved widget state, and the assets."""

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import ipywidgets as widgets  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

from hddlib.widgets import SliderSpec, frame_widget, render_frames  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import browser_check as bc  # noqa: E402


def _draw(a, b=1):
    fig, ax = plt.subplots(figsize=(2, 1.5))
    ax.plot([0, 1], [0, a * b])
    return fig


def _state():
    return widgets.Widget.get_manager_state(drop_defaults=False)["state"]


def test_describe_widget_finds_sliders_and_frames():
    fr = render_frames(_draw, SliderSpec("a", [1, 2, 3], "slope"), SliderSpec("b", [1, -1], "sign"))
    w = frame_widget(fr)
    state = json.loads(json.dumps(_state(), default=lambda o: None))  # as saved: JSON only
    # buffers are saved base64-encoded next to the state, as nbclient writes them
    full = widgets.Widget.get_manager_state(drop_defaults=False)["state"]
    for mid, m in full.items():
        if "buffers" in m:
            state[mid]["buffers"] = m["buffers"]
    info = bc.describe_widget(state, w.model_id)
    assert info["problem"] is None
    assert [s["labels"] for s in info["sliders"]] == [["1", "2", "3"], ["1", "-1"]]
    assert [s["description"] for s in info["sliders"]] == ["slope", "sign"]
    frames = info["frames"]
    assert len(frames) == 3 and all(len(r) == 2 for r in frames)
    assert frames[2][1] == fr.png(2, 1)


def test_describe_widget_flags_a_kernel_only_slider():
    out = widgets.Output()
    box = widgets.VBox([widgets.IntSlider(1, 0, 3, description="arm"), out])
    info = bc.describe_widget(_state(), box.model_id)
    assert len(info["sliders"]) == 1 and "convert this widget" in info["problem"]


def test_link_checker(tmp_path):
    (tmp_path / "a.html").write_text('<h1 id="top">x</h1>')
    origin = "http://127.0.0.1:1"
    assert bc.check_link(f"{origin}/a.html#top", tmp_path / "a.html", tmp_path, origin) is None
    assert "missing anchor" in bc.check_link(f"{origin}/a.html#nope", tmp_path / "a.html", tmp_path, origin)
    assert "missing file" in bc.check_link(f"{origin}/b.html", tmp_path / "a.html", tmp_path, origin)
    assert bc.check_link("https://example.org/", tmp_path / "a.html", tmp_path, origin) is None


def test_asset_pins_match_the_lock_file():
    pkg = json.loads((ROOT / "package.json").read_text())["dependencies"]
    lock = json.loads((ROOT / "package-lock.json").read_text())["packages"]
    for name, version in pkg.items():
        assert lock[f"node_modules/{name}"]["version"] == version
    assert pkg["mathjax"].startswith("3."), "the pages are written for MathJax 3"
    assert pkg["@jupyter-widgets/html-manager"].startswith("1."), "html-manager 1.x matches ipywidgets 8"


def test_api_page_check_finds_raw_markup_and_prose_heads():
    bad = (
        '<article><dl class="field-list simple"><dt class="field-odd">Parameters</dt>'
        '<dd class="field-odd"><ul class="simple">'
        "<li><p><strong>tol</strong> (<em>float</em>) – a bound.</p></li>"
        "<li><p><strong>Returns ``(F_nom, delta_f)`` with ``return_mask``</strong></p></li>"
        "</ul></dd></dl><p>PSD in units``²/Hz, see :class:`Spread`.</p></article>"
    )
    probs = bc.api_markup_problems(bad)
    assert any("bold head is prose" in p and "Returns" in p for p in probs), probs
    assert any("markup printed raw" in p and "units``" in p for p in probs), probs
    assert any(":class:`Spread`" in p for p in probs), probs
    good = (
        '<article><dl class="field-list simple"><dt class="field-odd">Raises</dt>'
        '<dd class="field-odd"><p><strong>ValueError</strong><strong>, </strong><strong>TypeError</strong>'
        " – bad input.</p></dd><dt>Returns</dt><dd class=\"field-even\"><ul><li><p><strong>(freq_hz, G)</strong>"
        " – a pair, <strong>on the lines</strong> only.</p></li></ul></dd></dl>"
        "<ul><li><p><strong>upper bound</strong> (certified): prose in bold.</p></li></ul>"
        '<pre>x = ``literal``</pre><p><code class="literal">``a``</code> and <span class="math">\\(`x`\\)</span></p>'
        "</article>"
    )
    assert bc.api_markup_problems(good) == []
