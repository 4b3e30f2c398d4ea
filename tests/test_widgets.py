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
from hddlib.widgets import MAX_FRAMES, Frames, SliderSpec, frame_widget, render_frames  # noqa: E402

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
            assert 400 <= im.size[0] <= 900
        assert 2_000 < len(png) < 25_000
    # different parameters give different pictures
    assert len({fr.png(i) for i in range(4)}) == 4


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
    s1, s2, outer = w.children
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
    s, st = w.children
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
