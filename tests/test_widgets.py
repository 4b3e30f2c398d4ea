"""hddlib.widgets: precomputed frames and the client-side slider links of the static book."""

import io

import matplotlib

matplotlib.use("Agg")

import ipywidgets as widgets  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PIL import Image  # noqa: E402

from hddlib import plotting  # noqa: E402
from hddlib import widgets as hw  # noqa: E402
from hddlib.widgets import MAX_FRAMES, Frames, SliderSpec, frame_widget, live_range, render_frames  # noqa: E402

F = np.logspace(1, 4, 300)


def bode(alpha, k=1.0):
    plotting.use_style()
    fig, ax = plt.subplots()
    H = k / (1 + 2 * alpha * 1j * F / 500 + (1j * F / 500) ** 2)
    ax.semilogx(F, 20 * np.log10(np.abs(H)))
    ax.set_xlabel("Frequency [Hz]")
    ax.set_title(f"alpha = {alpha}, k = {k}")
    return fig


A = SliderSpec("alpha", [0.05, 0.1, 0.3, 0.7], "damping ratio ζ")
K = SliderSpec("k", [0.5, 1.0, 2.0], "loop gain", labels=["half", "nominal", "double"])


def _links(w):
    """(source model, source trait, target model, target trait) of every jslink in the state."""
    state = widgets.Widget.get_manager_state(drop_defaults=False)["state"]
    out = []
    for m in state.values():
        if m["model_name"] == "LinkModel":
            (s, st), (t, tt) = m["state"]["source"], m["state"]["target"]
            out.append((s.removeprefix("IPY_MODEL_"), st, t.removeprefix("IPY_MODEL_"), tt))
    return out


@pytest.fixture(scope="module")
def fr1():
    return render_frames(bode, A)


@pytest.fixture(scope="module")
def fr2():
    return render_frames(bode, A, K)


def test_one_slider_frames_are_small_palette_pngs_and_figures_closed(fr1):
    before = plt.get_fignums()
    render_frames(bode, SliderSpec("alpha", [0.2], "ζ"))
    assert plt.get_fignums() == before
    fr = fr1
    assert isinstance(fr, Frames) and fr.shape == (4,) and len(fr) == 4
    for i in range(4):
        png = fr.png(i)
        assert png[:8] == b"\x89PNG\r\n\x1a\n"
        with Image.open(io.BytesIO(png)) as im:
            assert im.mode == "P"  # palette-quantised
            assert 2 * 400 <= im.size[0] <= 2 * 900  # 2 image pixels per CSS pixel (scale=2)
        assert 2_000 < len(png) < 60_000
    # different parameters give different pictures
    assert len({fr.png(i) for i in range(4)}) == 4


def test_frames_are_shown_at_their_css_size_whatever_their_pixel_density():
    """scale=2 renders twice the pixels of scale=1 and the widget shows both at the same CSS width."""
    from hddlib.widgets import frame_widget

    spec = SliderSpec("alpha", [0.2, 0.5], "ζ")
    one, two = (render_frames(bode, spec, scale=k) for k in (1, 2))
    w1, w2 = (Image.open(io.BytesIO(f.png(0))).size[0] for f in (one, two))
    assert abs(w2 - 2 * w1) <= 2  # the tight crop rounds to whole pixels
    for f, w in ((one, w1), (two, w2)):
        shown = [c for c in _walk(frame_widget(f, live=False)) if type(c).__name__ == "Image"]
        assert shown and all(c.layout.width == f"{w / f.scale:g}px" and c.layout.max_width == "100%"
                             for c in shown[:1])
    for bad in (0, 4, 1.5, True):
        with pytest.raises((TypeError, ValueError), match="scale"):
            render_frames(bode, spec, scale=bad)


def _walk(w):
    yield w
    for c in getattr(w, "children", ()):
        yield from _walk(c)


def test_two_sliders_every_combination():
    seen = []

    def draw(alpha, k):
        seen.append((alpha, k))
        return bode(alpha, k)

    fr = render_frames(draw, A, K)
    assert fr.shape == (4, 3) and len(fr) == 12
    assert sorted(seen) == sorted((a, k) for a in A.values for k in K.values)
    assert fr.nbytes < 12 * 25_000


def test_widget_structure_and_client_side_links(fr2):
    fr = fr2
    w = frame_widget(fr)
    s1, s2, outer, footer = w.children
    assert isinstance(footer, widgets.HBox)  # the live toggle and the note under the widget
    assert isinstance(s1, widgets.SelectionSlider) and isinstance(s2, widgets.SelectionSlider)
    assert s1.options == ("0.05", "0.1", "0.3", "0.7") and s2.options == ("half", "nominal", "double")
    assert s1.description == "damping ratio ζ"
    assert isinstance(outer, widgets.Stack) and len(outer.children) == 4
    for i, inner in enumerate(outer.children):
        assert isinstance(inner, widgets.Stack) and len(inner.children) == 3
        for j, img in enumerate(inner.children):
            assert isinstance(img, widgets.Image) and img.value == fr.png(i, j)
    links = _links(w)
    assert (s1.model_id, "index", outer.model_id, "selected_index") in links
    for inner in outer.children:  # one jslink per inner Stack
        assert (s2.model_id, "index", inner.model_id, "selected_index") in links
    # with a kernel the Python-side link moves the stacks too
    s1.index, s2.index = 2, 1
    assert outer.selected_index == 2 and all(st.selected_index == 1 for st in outer.children)


def test_one_slider_widget_and_initial_index(fr1):
    w = frame_widget(fr1, index=[3])
    s, st, _footer = w.children
    assert s.index == 3 and st.selected_index == 3
    assert (s.model_id, "index", st.model_id, "selected_index") in _links(w)


def test_bad_specs():
    with pytest.raises(ValueError, match="values is empty"):
        SliderSpec("a", [], "x")
    with pytest.raises(TypeError, match="values must be"):
        SliderSpec("a", "abc", "x")
    with pytest.raises(ValueError, match="label is empty"):
        SliderSpec("a", [1], " ")
    with pytest.raises(ValueError, match="keyword argument"):
        SliderSpec("not a name", [1], "x")
    with pytest.raises(ValueError, match="2 labels for 3 values"):
        SliderSpec("a", [1, 2, 3], "x", labels=["1", "2"])
    with pytest.raises(ValueError, match="repeat"):
        SliderSpec("a", [1.00001, 1.00002], "x")


def test_bad_render_calls():
    with pytest.raises(ValueError, match="at most 2 sliders"):
        render_frames(bode, A, K, SliderSpec("c", [1], "c"))
    with pytest.raises(ValueError, match="none"):
        render_frames(bode)
    with pytest.raises(TypeError, match="SliderSpec"):
        render_frames(bode, {"alpha": [1]})
    with pytest.raises(ValueError, match="same parameter"):
        render_frames(bode, A, SliderSpec("alpha", [1, 2], "again"))
    many = SliderSpec("alpha", list(np.linspace(0.01, 1, MAX_FRAMES + 1)), "ζ")
    with pytest.raises(ValueError, match="exceed max_frames"):
        render_frames(bode, many)
    with pytest.raises(ValueError, match="exceed max_frames"):
        render_frames(bode, SliderSpec("alpha", list(range(1, 8)), "a"), SliderSpec("k", list(range(1, 8)), "k"))

    def axes_not_fig(alpha):
        return plt.subplots()[1]

    before = plt.get_fignums()
    with pytest.raises(TypeError, match="not a matplotlib Figure"):
        render_frames(axes_not_fig, A)
    assert plt.get_fignums() == before
    with pytest.raises(TypeError, match="callable"):
        render_frames(None, A)
    with pytest.raises(TypeError, match="render_frames"):
        frame_widget({"alpha": b""})
    with pytest.raises(ValueError, match="does not fit"):
        frame_widget(Frames((SliderSpec("alpha", [0.1], "ζ"),), {(0,): b"\x89PNG\r\n\x1a\n"}), index=[2])
    with pytest.raises(ValueError, match="not a PNG"):
        Frames((SliderSpec("alpha", [0.1], "ζ"),), {(0,): b""})
    with pytest.raises(TypeError, match="list/tuple/array"):
        SliderSpec("alpha", {0.1, 0.2}, "ζ")


# --------------------------------------------------------------------------------------------
# live mode: any value in the slider ranges when a kernel runs the widget
# --------------------------------------------------------------------------------------------
def _texts(w):
    out = []
    for c in w.children:
        out += _texts(c) if isinstance(c, widgets.Box) else [getattr(c, "value", "")]
    return [t for t in out if isinstance(t, str)]


def test_static_page_says_the_slider_shows_precomputed_frames(fr2):
    w = frame_widget(fr2)
    note = " ".join(_texts(w))
    assert "12 precomputed figures (4 × 3)" in note and "live" in note
    # frames without their drawing function (made by hand) offer the frames only, and say so
    bare = frame_widget(Frames(fr2.specs, dict(fr2.images)))
    assert not hasattr(bare, "_hdd_live")
    assert "offer only these values" in " ".join(_texts(bare))
    assert not hasattr(frame_widget(fr2, live=False), "_hdd_live")


def test_live_slider_computes_a_value_between_frames_and_reuses_frames(fr2):
    calls = []

    def draw(alpha, k):
        calls.append((alpha, k))
        return bode(alpha, k)

    fr = render_frames(draw, A, K)
    calls.clear()
    w = frame_widget(fr, index=[1, 2])
    live = w._hdd_live
    static = list(w.children)
    live.toggle.value = True
    a, k, img, _ = w.children
    assert isinstance(a, widgets.FloatSlider) and isinstance(k, widgets.FloatSlider)  # labelled numbers
    assert (a.min, a.max) == (0.05, 0.7) and a.step <= 0.01 and not a.continuous_update
    assert a.value == 0.1 and k.value == 2.0  # starts where the frame sliders were
    assert img.value == fr.png(1, 2)
    a.value = 0.2  # not a frame: drawn
    assert calls == [(0.2, 2.0)]
    assert img.value not in fr.images.values() and img.value[:4] == b"\x89PNG"
    assert "computed" in live.status.value
    a.value = 0.3  # a frame: the instant path, no drawing
    assert calls == [(0.2, 2.0)] and img.value == fr.png(2, 2)
    assert "precomputed" in live.status.value
    a.value = 0.2  # computed once, cached
    assert calls == [(0.2, 2.0)] and "cached" in live.status.value
    k.value = 0.5
    assert calls[-1] == (0.2, 0.5)
    a.value = 0.1
    assert img.value == fr.png(1, 0)
    live.toggle.value = False
    assert list(w.children) == static
    plt.close("all")


def test_live_draw_failure_is_shown_not_raised():
    def draw(x):
        if x > 1.5:
            raise ValueError("model undefined above 1.5")
        return bode(0.3, x)

    fr = Frames((SliderSpec("x", [1.0, 1.2], "x", live=(1.0, 3.0)),),
                render_frames(draw, SliderSpec("x", [1.0, 1.2], "x")).images, draw=draw)
    w = frame_widget(fr)
    w._hdd_live.toggle.value = True
    x = w._hdd_live.controls[0]
    assert (x.min, x.max) == (1.0, 3.0)
    before = w._hdd_live.image.value
    x.value = 2.5
    assert "failed" in w._hdd_live.status.value and "undefined above 1.5" in w._hdd_live.status.value
    assert w._hdd_live.image.value == before and isinstance(w._hdd_live.last_error, ValueError)


def test_live_ranges():
    assert live_range(SliderSpec("n", [4, 6, 10], "order")) == ("int", 4, 10, 1)
    assert live_range(SliderSpec("a", [0.8, 0.95], "α")) == ("float", 0.8, 0.95, 0.001)
    assert live_range(SliderSpec("s", [0.0, 3.0], "spread")) == ("float", 0.0, 3.0, 0.01)
    assert live_range(SliderSpec("kind", ["a", "b"], "kind")) == ("choice", None, None, None)
    assert live_range(SliderSpec("n", [120, 240], "lines", live=False)) is None
    assert live_range(SliderSpec("n", [120, 240], "lines", live=(100, 1000, 10))) == ("int", 100, 1000, 10)
    assert live_range(SliderSpec("a", [0.8, 0.9], "α", live=(0.5, 0.99))) == ("float", 0.5, 0.99, 0.001)
    for bad in [True, (1,), (2, 1), (0, 1, 0), ("a", "b"), (0.0, float("inf"))]:
        with pytest.raises(ValueError, match="live"):
            SliderSpec("a", [0.8, 0.9], "α", live=bad)
    s = SliderSpec("a", [0.1, 0.3], "α")
    assert s.frame_index(0.3) == 1 and s.frame_index(0.1 + 1e-14) == 0 and s.frame_index(0.2) is None


def test_live_choice_for_values_that_are_not_numbers():
    fr = render_frames(lambda kind: bode(0.1 if kind == "a" else 0.5), SliderSpec("kind", ["a", "b"], "kind"))
    w = frame_widget(fr)
    w._hdd_live.toggle.value = True
    c = w._hdd_live.controls[0]
    assert isinstance(c, widgets.Dropdown) and c.options == (("a", 0), ("b", 1))
    c.value = 1
    assert w._hdd_live.image.value == fr.png(1) and w._hdd_live.values() == {"kind": "b"}
    plt.close("all")


def test_live_int_slider_and_widget_without_live_specs():
    fr = render_frames(lambda n: bode(0.1 * n), SliderSpec("n", [1, 3], "n"))
    w = frame_widget(fr)
    w._hdd_live.toggle.value = True
    c = w._hdd_live.controls[0]
    assert isinstance(c, widgets.IntSlider) and (c.min, c.max, c.step) == (1, 3, 1)
    c.value = 2
    assert w._hdd_live.values() == {"n": 2} and "computed" in w._hdd_live.status.value
    fixed = render_frames(lambda n: bode(0.1 * n), SliderSpec("n", [1, 3], "n", live=False))
    assert not hasattr(frame_widget(fixed), "_hdd_live")  # nothing to explore: frames only
    plt.close("all")


def test_glued_text_matches_myst_nb_glue_text():
    hw.glue("t_float", 0.123456, display=False)
    hw.glue("t_str", "two wide bands", display=False)
    hw.glue("t_int", 3000, display=False)
    hw.glue("t_np", np.float64(2.5), display=False)
    assert hw.glued("t_float") == "0.123456" and hw.glued("t_float", ".3g") == "0.123"
    assert hw.glued("t_str") == "two wide bands" and repr(hw.glued("t_str")) == "two wide bands"
    assert hw.glued("t_int", ",d") == "3,000" and hw.glued("t_np", ".1f") == "2.5"
    with pytest.raises(KeyError, match="run the cells above"):
        hw.glued("never_glued")


# --------------------------------------------------------------------------------------------
# layout: labels and readouts not cut, a usable track on a narrow screen (CSS sent with the widget)
# --------------------------------------------------------------------------------------------
def _style_html(w):
    found = []

    def walk(c):
        if isinstance(c, widgets.Box):
            for k in c.children:
                walk(k)
        elif isinstance(c, widgets.HTML) and "hdd-frame-style" in c._dom_classes:
            found.append(c)

    walk(w)
    return found


def test_widget_carries_its_css_and_sizes_each_readout_to_its_longest_value():
    long_values = ["two wide bands (Fig. 9)", "one band", "six bands, matched depth (Fig. 11)"]
    fr = render_frames(_draw_ab, SliderSpec("a", [1, 2, 3], "add-on", labels=long_values),
                       SliderSpec("b", [1, 2], "spread × the default standard deviations"))
    w = frame_widget(fr)
    s_a, s_b = w.children[:2]
    style = _style_html(w)
    assert len(style) == 1 and style[0].layout.display == "none"
    css = style[0].value
    # a label wraps instead of being cut, the label goes above the track on a narrow screen
    assert "white-space: normal" in css and "text-overflow: clip" in css and "@media (max-width: 640px)" in css
    assert "hdd-slider" in s_a._dom_classes and "hdd-slider" in s_b._dom_classes
    # the readout holds the longest value: 34 characters -> 22 em; a short one keeps the default
    ro = {c for c in s_a._dom_classes if c.startswith("hdd-ro-")}
    assert ro == {"hdd-ro-22"} and ".hdd-ro-22 > .widget-readout { min-width: min(22em, calc(100% - 12px)); }" in css
    assert "hdd-ro-4" in s_b._dom_classes
    # one label width for both sliders (tracks aligned), capped: the long label wraps within it
    assert s_a.style.description_width == s_b.style.description_width == "16.0em"


def test_live_mode_keeps_the_css(fr2):
    w = frame_widget(fr2)
    live = w._hdd_live
    live.toggle.value = True
    assert len(_style_html(w)) == 1  # the live controls are styled as the frame sliders
    assert all("hdd-slider" in c._dom_classes for c in live.controls)
    live.toggle.value = False
    assert len(_style_html(w)) == 1


def _draw_ab(a, b=1):
    fig, ax = plt.subplots(figsize=(2, 1.5))
    ax.plot([0, 1], [0, a * b])
    return fig
