"""Sliders that work in the static book: every slider position is a precomputed figure.

A widget of the book must move its figure in the rendered HTML page, where no Python kernel runs.
:func:`render_frames` draws the figure once for every slider position (every combination, for two
sliders) and keeps each as a small palette-quantised PNG; :func:`frame_widget` turns the frames into
an ipywidgets 8 widget: one :class:`ipywidgets.SelectionSlider` per parameter and a
:class:`ipywidgets.Stack` of :class:`ipywidgets.Image` frames whose ``selected_index`` is linked to
the slider's ``index`` with :func:`ipywidgets.jslink`. The link is a client-side model, saved with
the notebook's widget state, so the page needs only the browser. Two sliders nest the Stacks: the
outer Stack follows the first slider and holds one inner Stack per value of the first parameter,
each inner Stack linked to the second slider. With a live kernel a :func:`ipywidgets.link` is added
too, so that Python sees the slider positions.

The static page offers only the precomputed values, and a note under each widget says so. In a
running notebook the same widget also explores any value in the slider ranges: :func:`render_frames`
keeps the drawing function with the frames, and the widget's **live** button swaps the frame
sliders for continuous ones (:class:`ipywidgets.FloatSlider`, :class:`ipywidgets.IntSlider`, or a
:class:`ipywidgets.Dropdown` for values that are not numbers) whose Python observer shows the
precomputed frame when the value is one (the instant path) and calls the drawing function for any
other value. ``SliderSpec(..., live=...)`` sets or turns off the continuous range of one slider. The same
notebook call, ``frame_widget(render_frames(draw, *specs))``, makes both: the saved widget state
holds the frames (and the button, which needs a kernel), the live sliders exist only in a kernel.

Inline values of the prose (:func:`glue` and :func:`glued`): the markdown of a chapter writes a
computed number as ``{eval}`glued("key", ".3g")```, which JupyterLab (jupyterlab-myst) evaluates in
the kernel and the book renders from the result stored in the cell's ``user_expressions`` metadata
by ``tools/run_notebook.py`` (see ``tools/myst_lab.py``).

Examples
--------
>>> import matplotlib.pyplot as plt
>>> from hddlib.widgets import SliderSpec, render_frames
>>> def draw(alpha):
...     fig, ax = plt.subplots(figsize=(3, 2))
...     ax.plot([0, 1], [0, alpha])
...     return fig
>>> frames = render_frames(draw, SliderSpec("alpha", [0.8, 0.9], "pole radius"))
>>> frames.shape
(2,)
>>> frames.png(1)[:4] == b"\\x89PNG"
True
"""

from __future__ import annotations

import functools
import io
import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import ModuleType
from typing import TYPE_CHECKING, Any, Literal

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from .validation import check_int, check_real

if TYPE_CHECKING:
    from typing import TypeAlias

    import ipywidgets
    import traitlets
    from IPython.lib.pretty import PrettyPrinter
    from ipywidgets.widgets.widget_link import Link

    #: What :func:`live_range` returns: the kind of live control and its ``(lo, hi, step)``.
    LiveRange: TypeAlias = (tuple[Literal["int"], int, int, int] | tuple[Literal["float"], float, float, float]
                            | tuple[Literal["choice"], None, None, None])
    #: A live control of :class:`_LiveMode` (see :func:`live_range`).
    LiveControl: TypeAlias = ipywidgets.Dropdown | ipywidgets.IntSlider | ipywidgets.FloatSlider

__all__ = [
    "SliderSpec", "Frames", "render_frames", "frame_widget", "live_range", "glue", "glued",
    "MAX_FRAMES", "MAX_SLIDERS",
]

#: Most frames one widget may hold (every combination of the slider values): each frame is a PNG
#: in the page, and the page's HTML plus images must stay within about 3 MB.
MAX_FRAMES = 40
#: Most sliders one widget may have.
MAX_SLIDERS = 2
#: The first eight bytes of every PNG file.
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _format_value(v: Any) -> str:
    if isinstance(v, bool | np.bool_):
        return str(bool(v))
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        return f"{float(v):.4g}"
    return str(v)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool | np.bool_)


def _nice_step(span: float) -> float:
    """A round step giving about 100-1000 positions over ``span``."""
    return 10.0 ** math.floor(math.log10(span / 100.0)) if span > 0 else 1.0


def live_range(spec: SliderSpec) -> LiveRange | None:
    """What the slider of ``spec`` offers in a running notebook (the widget's *live* mode).

    Returns
    -------
    tuple or None
        ``("int", lo, hi, step)`` or ``("float", lo, hi, step)`` for a continuous slider,
        ``("choice", None, None, None)`` for a drop-down list of the values (values that are not
        all numbers), ``None`` if ``spec.live`` is ``False`` (precomputed values only).

    Raises
    ------
    ValueError
        If ``spec.live`` is not ``None``, ``False`` or an increasing ``(lo, hi[, step])`` of numbers.
    """
    live = spec.live
    if live is False:
        return None
    if live is None:
        if not all(_is_number(v) for v in spec.values):
            return ("choice", None, None, None)
        lo, hi = min(spec.values), max(spec.values)
        if all(isinstance(v, int | np.integer) for v in spec.values):
            return ("int", int(lo), int(hi), 1)
        return ("float", float(lo), float(hi), _nice_step(float(hi) - float(lo)))
    if live is True or not isinstance(live, tuple | list) or len(live) not in (2, 3) \
            or not all(_is_number(x) for x in live):
        raise ValueError(
            f"SliderSpec {spec.name!r}: live must be None (a slider over the values), False (precomputed "
            f"values only) or (lo, hi) / (lo, hi, step), got {live!r}"
        )
    lo, hi = live[0], live[1]
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"SliderSpec {spec.name!r}: live range needs finite lo < hi, got {live!r}")
    integer = all(isinstance(x, int | np.integer) for x in live)
    step = live[2] if len(live) == 3 else (1 if integer else _nice_step(float(hi) - float(lo)))
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"SliderSpec {spec.name!r}: live step must be > 0, got {step!r}")
    if integer:
        return ("int", int(lo), int(hi), int(step))
    return ("float", float(lo), float(hi), float(step))


@dataclass(frozen=True)
class SliderSpec:
    """One slider: the parameter it sets, the values offered, and a label in plain words.

    Attributes
    ----------
    name : str
        Keyword argument of the drawing function that the slider sets (a Python identifier).
    values : tuple
        The values offered, in slider order (at least one; given as a list, tuple, range or 1-D
        array, stored as a tuple). Only these are precomputed.
    label : str
        What the slider controls, in plain words (e.g. ``"pole radius α"``), shown beside it.
    labels : tuple of str
        The displayed string of each value (one per value, all distinct; given as a sequence or
        ``None``, stored as a tuple); by default the value printed with four significant digits.
    live : None, False or tuple
        What the slider offers in a running notebook (the widget's *live* mode, see
        :func:`live_range`). ``None`` (default): numbers get a continuous slider from the smallest
        to the largest value (integers in steps of 1), other values a drop-down list of the values.
        ``False``: only the precomputed values (e.g. when ``draw`` can only draw those).
        ``(lo, hi)`` or ``(lo, hi, step)``: a slider over that range.

    Raises
    ------
    TypeError
        If ``name`` or ``label`` is not a string, or ``values`` is a string or not a sequence
        (a list, tuple, range or 1-D array: a set or a dict has no slider order of its own).
    ValueError
        If ``name`` is not an identifier, ``label`` is empty, ``values`` is empty, or ``labels``
        has the wrong length or repeats a string (the slider could not tell the values apart);
        or ``live`` is not ``None``, ``False`` or an increasing numeric ``(lo, hi[, step])``.
    """

    name: str
    values: Sequence[Any]
    label: str
    labels: Sequence[str] | None = None
    live: Literal[False] | tuple[float, ...] | list[float] | None = None
    _labels: tuple[str, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise TypeError(f"SliderSpec: name must be a str, got {type(self.name).__name__}")
        if not self.name.isidentifier():
            raise ValueError(
                f"SliderSpec: name must be a keyword argument name of draw, got {self.name!r}"
            )
        if not isinstance(self.label, str):
            raise TypeError(f"SliderSpec {self.name!r}: label must be a str, got {type(self.label).__name__}")
        if not self.label.strip():
            raise ValueError(f"SliderSpec {self.name!r}: label is empty; say in plain words what the slider sets")
        vals = self.values
        if isinstance(vals, np.ndarray):
            if vals.ndim != 1:
                raise ValueError(
                    f"SliderSpec {self.name!r}: values must be a 1-D list/tuple/array, got an array of shape {vals.shape}"
                )
        elif isinstance(vals, str | bytes) or not isinstance(vals, Sequence):
            # a set (or dict, generator) has no order of its own: the slider order would be arbitrary
            raise TypeError(
                f"SliderSpec {self.name!r}: values must be a list/tuple/array of values in slider order, got "
                f"{type(vals).__name__}" + (" (a set has no order: pass sorted(values) or a list)"
                                            if isinstance(vals, set | frozenset) else "")
            )
        vals = tuple(np.asarray(vals).tolist()) if isinstance(vals, np.ndarray) else tuple(vals)
        if len(vals) == 0:
            raise ValueError(f"SliderSpec {self.name!r}: values is empty; give at least one value")
        object.__setattr__(self, "values", vals)
        if self.labels is None:
            labs = tuple(_format_value(v) for v in vals)
        else:
            if isinstance(self.labels, str) or not hasattr(self.labels, "__len__"):
                raise TypeError(f"SliderSpec {self.name!r}: labels must be a list of str, got {self.labels!r}")
            labs = tuple(self.labels)
            if len(labs) != len(vals):
                raise ValueError(
                    f"SliderSpec {self.name!r}: {len(labs)} labels for {len(vals)} values; give one label per value"
                )
            if not all(isinstance(s, str) for s in labs):
                raise TypeError(f"SliderSpec {self.name!r}: every label must be a str, got {labs!r}")
        if len(set(labs)) != len(labs):
            raise ValueError(
                f"SliderSpec {self.name!r}: the displayed labels {labs!r} repeat; pass distinct labels=[...]"
            )
        object.__setattr__(self, "labels", labs)
        object.__setattr__(self, "_labels", labs)
        live_range(self)  # checks `live`

    def frame_index(self, value: Any) -> int | None:
        """Index of ``value`` among the precomputed values (numbers within 1e-9 relative), or None."""
        for i, v in enumerate(self.values):
            if _is_number(v) and _is_number(value):
                if math.isclose(float(v), float(value), rel_tol=1e-9, abs_tol=1e-12):
                    return i
            elif v == value:
                return i
        return None

    def __len__(self) -> int:
        return len(self.values)


@dataclass(frozen=True)
class Frames:
    """The precomputed frames of a widget (returned by :func:`render_frames`).

    Attributes
    ----------
    specs : tuple of SliderSpec
        The sliders, outermost first.
    images : dict
        PNG bytes keyed by the tuple of value indices, one index per slider.
    draw : callable or None
        The drawing function (kept by :func:`render_frames` for the widget's live mode; ``None``:
        the widget offers the frames only).
    dpi, colors : float, int
        Resolution (dots per figure inch as shown on the page) and palette of the frames, used
        again for live figures.
    scale : int
        Pixel density: each frame holds ``scale`` image pixels per CSS pixel (2: sharp on a HiDPI
        screen and when zoomed), and the widget shows it at ``1/scale`` of its pixel width.
    """

    specs: tuple[SliderSpec, ...]
    images: dict[tuple[int, ...], bytes]
    draw: Callable[..., Figure] | None = field(default=None, repr=False, compare=False)
    dpi: float = field(default=90, repr=False, compare=False)
    colors: int = field(default=64, repr=False, compare=False)
    scale: int = field(default=2, repr=False, compare=False)

    def __post_init__(self) -> None:
        specs = tuple(self.specs) if isinstance(self.specs, list | tuple) else None
        if specs is None or not all(isinstance(s, SliderSpec) for s in specs):
            raise TypeError(f"Frames: specs must be a tuple of SliderSpec, got {self.specs!r}")
        object.__setattr__(self, "specs", specs)
        if isinstance(self.scale, bool) or not isinstance(self.scale, int | np.integer) or not 1 <= self.scale <= 3:
            raise ValueError(f"Frames: scale (image pixels per CSS pixel) must be an int within [1, 3], "
                             f"got {self.scale!r}")
        if not isinstance(self.images, dict):
            raise TypeError(f"Frames: images must be a dict of PNG bytes keyed by index tuples, got "
                            f"{type(self.images).__name__}")
        for key, png in self.images.items():
            if not isinstance(png, bytes | bytearray):
                raise TypeError(f"Frames: the frame at {key!r} must be PNG bytes, got {type(png).__name__}")
            if not png.startswith(_PNG_SIGNATURE):
                raise ValueError(
                    f"Frames: the frame at {key!r} is not a PNG image (it starts {bytes(png[:8])!r}, a PNG "
                    f"starts {_PNG_SIGNATURE!r}); make the frames with render_frames"
                )

    @property
    def shape(self) -> tuple[int, ...]:
        """Number of values of each slider."""
        return tuple(len(s) for s in self.specs)

    def __len__(self) -> int:
        return len(self.images)

    def png(self, *index: int) -> bytes:
        """The PNG bytes of the frame at the given value indices (one per slider)."""
        key = tuple(int(i) for i in index)
        if key not in self.images:
            raise IndexError(f"Frames.png: no frame at index {key}; the shape is {self.shape}")
        return self.images[key]

    @property
    def nbytes(self) -> int:
        """Total size of the PNG frames in bytes."""
        return sum(len(b) for b in self.images.values())

    def __repr__(self) -> str:
        names = ", ".join(f"{s.name}×{len(s)}" for s in self.specs)
        return f"Frames({names}: {len(self)} PNG frames, {self.nbytes / 1024:.0f} KiB)"


def _png_width(png: bytes) -> int:
    """Width in pixels of a PNG (its IHDR chunk, bytes 16-19)."""
    return int.from_bytes(png[16:20], "big")


def _png_quantised(fig: Figure, dpi: float, colors: int) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    buf.seek(0)
    with Image.open(buf) as im:
        rgb = im.convert("RGB")
    pal = rgb.quantize(colors=colors, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    out = io.BytesIO()
    pal.save(out, format="PNG", optimize=True)
    return out.getvalue()


def render_frames(
    draw: Callable[..., Figure],
    *specs: SliderSpec,
    dpi: float = 90,
    colors: int = 64,
    max_frames: int = MAX_FRAMES,
    scale: int = 2,
) -> Frames:
    """Draw the figure for every slider position and keep each as a small PNG.

    Parameters
    ----------
    draw : callable
        ``draw(**{spec.name: value, ...})`` returns a :class:`matplotlib.figure.Figure`. It is called
        once per combination of the slider values; each figure is closed after rendering.
    *specs : SliderSpec
        One or two sliders, outermost first.
    dpi : float, optional
        Resolution of the frames as shown (90: the house 7-inch figure is about 560-600 CSS px wide
        after the tight crop, inside the book's text column).
    colors : int, optional
        Palette size of the quantised PNGs (2 to 256); 64 keeps a Bode plot at about 10–20 KiB.
    max_frames : int, optional
        Largest number of frames allowed (default :data:`MAX_FRAMES`).
    scale : int, optional
        Pixel density (1 to 3): the frames are rendered at ``dpi * scale`` and shown at ``1/scale``
        of their pixel size, so their text and lines stay sharp on a HiDPI screen and when zoomed
        (default 2; about 2.5x the bytes of ``scale=1``).

    Returns
    -------
    Frames
        The PNG bytes of every combination, with the specs.

    Raises
    ------
    TypeError
        If ``draw`` is not callable, a spec is not a :class:`SliderSpec`, ``draw`` does not return a
        Figure, ``dpi`` is not a number or ``max_frames`` or ``scale`` not an int.
    ValueError
        If no spec or more than two are given, two specs share a name, the combinations exceed
        ``max_frames``, or ``dpi``/``colors``/``scale`` are out of range.
    RuntimeError
        If rendering a frame fails inside ``savefig`` (e.g. bad mathtext); it names the slider
        values of that frame and chains the original error.
    """
    if not callable(draw):
        raise TypeError(f"render_frames: draw must be a callable returning a Figure, got {type(draw).__name__}")
    if len(specs) == 0:
        raise ValueError("render_frames: give one or two SliderSpec after draw, got none")
    if len(specs) > MAX_SLIDERS:
        raise ValueError(
            f"render_frames: at most {MAX_SLIDERS} sliders per widget, got {len(specs)}; "
            "fix the other parameters or make two widgets"
        )
    for s in specs:
        if not isinstance(s, SliderSpec):
            raise TypeError(f"render_frames: each spec must be a SliderSpec, got {type(s).__name__}")
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise ValueError(f"render_frames: two sliders set the same parameter {names!r}")
    # TypeError for a string or None, ValueError out of range (the values themselves are used as given)
    check_int(max_frames, "render_frames: max_frames (the most frames allowed)", min_value=1)
    check_real(dpi, "render_frames: dpi", lo=10.0, hi=300.0, unit="dots per inch")
    check_int(scale, "render_frames: scale (image pixels per CSS pixel)", min_value=1, max_value=3)
    n = math.prod(len(s) for s in specs)
    if n > max_frames:
        raise ValueError(
            f"render_frames: {' x '.join(str(len(s)) for s in specs)} = {n} frames exceed max_frames={max_frames}; "
            "offer fewer values (10-30 frames per widget keep the page small)"
        )
    if not (isinstance(colors, int | np.integer) and 2 <= colors <= 256):
        raise ValueError(f"render_frames: colors must be an int within [2, 256], got {colors!r}")

    images: dict[tuple[int, ...], bytes] = {}
    for idx in itertools.product(*(range(len(s)) for s in specs)):
        kwargs = {s.name: s.values[i] for s, i in zip(specs, idx)}
        fig = draw(**kwargs)
        if not isinstance(fig, Figure):
            if fig is not None and hasattr(fig, "figure") and isinstance(fig.figure, Figure):
                plt.close(fig.figure)
            raise TypeError(
                f"render_frames: draw({', '.join(f'{k}={v!r}' for k, v in kwargs.items())}) returned "
                f"{type(fig).__name__}, not a matplotlib Figure; end draw with `return fig`"
            )
        try:
            images[idx] = _png_quantised(fig, dpi * scale, int(colors))
        except Exception as e:
            raise RuntimeError(
                f"render_frames: drawing or saving the frame "
                f"{', '.join(f'{k}={v!r}' for k, v in kwargs.items())} failed ({type(e).__name__}: {e}); "
                "call draw with these values on their own to find the cause"
            ) from e
        finally:
            plt.close(fig)
    return Frames(tuple(specs), images, draw=draw, dpi=dpi, colors=int(colors), scale=int(scale))


# --------------------------------------------------------------------------------------------
# layout: labels and readouts never cut, a usable track on a phone
# --------------------------------------------------------------------------------------------
#: The CSS emitted with every frame widget (an invisible HTML widget holds it, so the saved widget
#: state carries it to the static page, and JupyterLab shows the same). ipywidgets cuts a slider's
#: label at its width with an ellipsis and its readout at 64 px; here a label wraps onto more lines
#: within its width, a readout is as wide as its longest value (``hdd-ro-<n>``: n em), the track
#: takes the rest of the row and, when the row is too narrow for label, track and readout, moves to
#: the next line. On a narrow screen (the book's page at a phone's width) the label goes above the
#: track, which then has the whole width.
_CSS = """
.hdd-frame-widget .hdd-slider { flex-wrap: wrap; height: auto; min-height: 28px; row-gap: 2px; }
.hdd-frame-widget .hdd-slider > .widget-label { white-space: normal; overflow: visible;
  text-overflow: clip; height: auto; min-height: 28px; line-height: 1.25; flex: 0 0 auto;
  max-width: 100%; display: flex; align-items: center; justify-content: flex-end; text-align: right; }
.hdd-frame-widget .hdd-slider > .slider-container { flex: 1 1 10em; min-width: 8em; }
.hdd-frame-widget .hdd-slider > select { flex: 1 1 10em; min-width: 8em; }
.hdd-frame-widget .hdd-slider > .widget-readout { width: auto; max-width: calc(100% - 12px); overflow: visible;
  white-space: nowrap; flex: 0 1 auto; text-align: left; height: auto; line-height: 1.3; }
@media (max-width: 640px) {
  .hdd-frame-widget .hdd-slider > .widget-label { width: 100% !important; justify-content: flex-start;
    text-align: left; min-height: 0; margin: 0 0 2px 0; }
  .hdd-frame-widget .hdd-slider > .slider-container { margin-left: 10px; }
  .hdd-frame-widget .hdd-slider > .widget-readout { white-space: normal; }
}
"""
#: Widest readout class (em): a longer value wraps onto the next line instead.
_MAX_READOUT_EM = 24


def _readout_em(labels: Sequence[str]) -> int:
    """Width (em) of a readout that holds the longest of ``labels`` (about 0.6 em a character)."""
    return int(min(max(math.ceil(0.6 * max(len(s) for s in labels) + 1.0), 4), _MAX_READOUT_EM))


def _style(widgets: ModuleType) -> ipywidgets.HTML:
    """The invisible widget holding the CSS of a frame widget (see :data:`_CSS`)."""
    rules = "".join(f".hdd-frame-widget .hdd-ro-{n} > .widget-readout {{ min-width: min({n}em, calc(100% - 12px)); }}\n"
                    for n in range(4, _MAX_READOUT_EM + 1))
    w = widgets.HTML(f"<style>{_CSS}{rules}</style>", layout=widgets.Layout(display="none"))
    w.add_class("hdd-frame-style")
    return w


def _slider(spec: SliderSpec, widgets: ModuleType, label_width: str) -> ipywidgets.SelectionSlider:
    s = widgets.SelectionSlider(
        options=list(spec._labels),
        index=0,
        description=spec.label,
        continuous_update=True,
        readout=True,
        style={"description_width": label_width},
        layout=widgets.Layout(width="auto", max_width="100%", flex="0 1 auto"),
    )
    s.add_class("hdd-slider")
    s.add_class(f"hdd-ro-{_readout_em(spec._labels)}")
    return s


def _image_layout(png: bytes, scale: int, widgets: ModuleType) -> ipywidgets.Layout:
    """Shown at ``1/scale`` of the PNG's pixel width (never wider than the page), height to match."""
    return widgets.Layout(width=f"{_png_width(png) / scale:g}px", max_width="100%", height="auto")


def _image(png: bytes, scale: int, widgets: ModuleType) -> ipywidgets.Image:
    return widgets.Image(value=png, format="png", layout=_image_layout(png, scale, widgets))


def frame_widget(frames: Frames, *, index: Sequence[int] | None = None, live: bool = True) -> ipywidgets.VBox:
    """An ipywidgets widget that shows the precomputed frame of the slider positions, with no kernel.

    Parameters
    ----------
    frames : Frames
        The output of :func:`render_frames`.
    index : sequence of int, optional
        Initial value index of each slider (default: the first value of each).
    live : bool, optional
        Offer the *live* mode in a running notebook (default ``True``; needs ``frames.draw``, which
        :func:`render_frames` keeps): a **live** toggle swaps the frame sliders for continuous ones
        (see :func:`live_range`) that show the precomputed frame when the value is one and call
        ``draw`` for any other value. The static page keeps the frames.

    Returns
    -------
    ipywidgets.VBox
        The sliders (one per spec) above a :class:`ipywidgets.Stack` of :class:`ipywidgets.Image`
        frames, linked client side (``jslink`` of each slider's ``index`` to a Stack's
        ``selected_index``) and, for a live kernel, also in Python (``link``); below them a note
        saying that the page shows precomputed values, (live mode) the **live** toggle, and an
        invisible HTML widget with the widget's CSS: labels wrap instead of being cut, each
        readout is as wide as its longest value, and on a narrow screen the label goes above the
        track (the saved widget state carries it to the static page; JupyterLab shows the same).

    Raises
    ------
    TypeError
        If ``frames`` is not a :class:`Frames`.
    ValueError
        If ``index`` has the wrong length or an index out of range, or frames are missing.
    """
    import ipywidgets as widgets

    if not isinstance(frames, Frames):
        raise TypeError(
            f"frame_widget: frames must come from render_frames(...), got {type(frames).__name__}"
        )
    specs = frames.specs
    shape = frames.shape
    if not 1 <= len(specs) <= MAX_SLIDERS:
        raise ValueError(f"frame_widget: 1 or 2 sliders supported, got {len(specs)}")
    missing = [k for k in itertools.product(*(range(m) for m in shape)) if k not in frames.images]
    if missing:
        raise ValueError(f"frame_widget: frames missing at indices {missing[:5]}; re-run render_frames")
    if index is None:
        index = (0,) * len(specs)
    index = tuple(int(i) for i in index)
    if len(index) != len(specs) or any(not 0 <= i < m for i, m in zip(index, shape)):
        raise ValueError(f"frame_widget: index {index!r} does not fit the slider sizes {shape}")

    # one label width for all sliders, so that their tracks line up (about 0.6 em per character); a
    # longer label wraps within it (see _CSS)
    label_width = f"{min(0.6 * max(len(s.label) for s in specs) + 0.5, 16):.1f}em"
    sliders = [_slider(s, widgets, label_width) for s in specs]
    style = _style(widgets)
    links: list[Link | traitlets.link] = []

    def connect(slider: ipywidgets.SelectionSlider, stack: ipywidgets.Stack) -> None:
        links.append(widgets.jslink((slider, "index"), (stack, "selected_index")))
        links.append(widgets.link((slider, "index"), (stack, "selected_index")))

    if len(specs) == 1:
        stack = widgets.Stack(
            children=[_image(frames.png(i), frames.scale, widgets) for i in range(shape[0])],
            selected_index=0,
            layout=widgets.Layout(max_width="100%"),
        )
        connect(sliders[0], stack)
    else:
        inner = []
        for i in range(shape[0]):
            st = widgets.Stack(
                children=[_image(frames.png(i, j), frames.scale, widgets) for j in range(shape[1])],
                selected_index=0,
                layout=widgets.Layout(max_width="100%"),
            )
            connect(sliders[1], st)
            inner.append(st)
        stack = widgets.Stack(children=inner, selected_index=0, layout=widgets.Layout(max_width="100%"))
        connect(sliders[0], stack)
    for s, i in zip(sliders, index):
        s.index = i  # the Python links carry it to the stacks
    can_live = bool(live) and frames.draw is not None and any(live_range(sp) is not None for sp in specs)
    note = widgets.HTML(_static_note(frames, can_live),
                        layout=widgets.Layout(flex="1 1 12em", min_width="0", max_width="100%"))
    note.add_class("hdd-frames-note")
    static_children = [*sliders, stack, w_hbox(widgets, note, style)]
    box = _frame_box_class(widgets)(list(static_children), layout=widgets.Layout(max_width="100%"))
    box.add_class("hdd-frame-widget")
    if can_live:
        toggle = widgets.ToggleButton(
            value=False,
            description="live",
            tooltip="compute any value in the slider ranges (needs a running kernel)",
            # no icon: the offline page would fetch Font Awesome for it
            layout=widgets.Layout(width="auto"),
        )
        toggle.add_class("hdd-live-toggle")
        box.children = [*sliders, stack, w_hbox(widgets, toggle, note, style)]
        _LiveMode(box, frames, sliders, stack, toggle, note, label_width, widgets, style)
    box._hdd_links = links  # keep the links with the widget (they would be garbage-collected)
    box._hdd_repr = f"frame_widget({frames!r})"
    return box


def _static_note(frames: Frames, can_live: bool) -> str:
    sizes = " × ".join(str(len(s)) for s in frames.specs)
    n = len(frames)
    what = f"{n} precomputed figure{'s' if n != 1 else ''}" + (f" ({sizes})" if len(frames.specs) > 1 else "")
    if can_live:
        tail = "in a running notebook, press <b>live</b> to compute any value in the slider ranges."
    else:
        tail = "the sliders offer only these values."
    return f"<small>The slider shows {what}; {tail}</small>"


class _LiveMode:
    """The live sliders of one frame widget: created on the first press of its toggle (in a kernel)."""

    #: computed figures kept per widget (PNG bytes keyed by the slider values)
    CACHE = 32

    def __init__(self, box, frames, sliders, stack, toggle, note, label_width, widgets, style=None):
        self.box, self.frames, self.sliders, self.stack = box, frames, sliders, stack
        self.toggle, self.note, self.label_width, self.w = toggle, note, label_width, widgets
        self.style = style
        self.static_children = tuple(box.children)
        self.controls: list[LiveControl] | None = None
        self.image = None
        self.status = None
        self.cache: dict[tuple, bytes] = {}
        self.last_error: BaseException | None = None
        toggle.observe(self._toggled, names="value")
        box._hdd_live = self  # tests and the lab check reach the live part through the box

    # --- building ------------------------------------------------------------------------------
    def _control(self, spec: SliderSpec, value: Any) -> LiveControl:
        w = self.w
        kind = live_range(spec)
        common = dict(description=spec.label, style={"description_width": self.label_width},
                      layout=w.Layout(width="auto", max_width="100%", flex="0 1 auto"))
        if kind is None or kind[0] == "choice":
            c = w.Dropdown(options=list(zip(spec._labels, range(len(spec.values)))),
                           value=spec.values.index(value) if value in spec.values else 0, **common)
            c._hdd_values = spec.values
            c.add_class("hdd-slider")
            return c
        typ, lo, hi, step = kind
        if typ == "int":
            c = w.IntSlider(min=lo, max=hi, step=step, value=int(value), continuous_update=False, **common)
        else:
            c = w.FloatSlider(min=lo, max=hi, step=step, value=float(value), continuous_update=False,
                              readout_format=".4g", **common)
        c._hdd_values = None
        c.add_class("hdd-slider")
        c.add_class(f"hdd-ro-{_readout_em([_format_value(lo), _format_value(hi)])}")
        return c

    def _build(self) -> None:
        w = self.w
        values = [sp.values[sl.index] for sp, sl in zip(self.frames.specs, self.sliders)]
        self.controls = [self._control(sp, v) for sp, v in zip(self.frames.specs, values)]
        first = self.frames.png(*[sl.index for sl in self.sliders])
        self.image = w.Image(value=first, format="png", layout=_image_layout(first, self.frames.scale, w))
        self.image.add_class("hdd-live-image")
        self.status = w.HTML("<small>live: move a slider; values between the frames are computed.</small>",
                             layout=w.Layout(flex="1 1 12em", min_width="0", max_width="100%"))
        self.status.add_class("hdd-live-status")
        for c in self.controls:
            c.observe(self._changed, names="value")

    def _toggled(self, change: dict) -> None:
        if change["new"]:
            if self.controls is None:
                self._build()
            extra = [self.style] if self.style is not None else []
            self.box.children = [*self.controls, self.image, w_hbox(self.w, self.toggle, self.status, *extra)]
        else:
            self.box.children = list(self.static_children)

    # --- drawing -------------------------------------------------------------------------------
    def values(self) -> dict[str, Any]:
        """The keyword arguments of ``draw`` set by the live controls."""
        out = {}
        for sp, c in zip(self.frames.specs, self.controls or []):
            if c._hdd_values is not None:
                out[sp.name] = c._hdd_values[c.value]
            else:
                kind = live_range(sp)
                out[sp.name] = int(c.value) if kind and kind[0] == "int" else float(c.value)
        return out

    def render(self, **kwargs: Any) -> tuple[bytes, str]:
        """PNG of the figure at ``kwargs``: the precomputed frame if there is one, else drawn."""
        idx = tuple(sp.frame_index(kwargs[sp.name]) for sp in self.frames.specs)
        if all(i is not None for i in idx):
            return self.frames.png(*idx), "precomputed frame"
        key = tuple(kwargs[sp.name] for sp in self.frames.specs)
        if key in self.cache:
            return self.cache[key], "computed (cached)"
        t0 = time.perf_counter()
        fig = self.frames.draw(**kwargs)
        try:
            if not isinstance(fig, Figure):
                raise TypeError(f"draw returned {type(fig).__name__}, not a matplotlib Figure")
            png = _png_quantised(fig, self.frames.dpi * self.frames.scale, self.frames.colors)
        finally:
            if isinstance(fig, Figure):
                plt.close(fig)
        if len(self.cache) >= self.CACHE:
            self.cache.pop(next(iter(self.cache)))
        self.cache[key] = png
        return png, f"computed in {time.perf_counter() - t0:.1f} s"

    def _changed(self, change: dict | None = None) -> None:
        kwargs = self.values()
        shown = ", ".join(f"{k} = {_format_value(v)}" for k, v in kwargs.items())
        self.status.value = f"<small>computing {shown} …</small>"
        try:
            png, how = self.render(**kwargs)
        except Exception as e:  # shown under the figure: a value the model cannot take
            self.last_error = e
            self.status.value = f"<small>{shown}: failed ({type(e).__name__}: {_html_escape(str(e))[:300]})</small>"
            return
        self.last_error = None
        self.image.value = png
        self.image.layout.width = _image_layout(png, self.frames.scale, self.w).width
        self.status.value = f"<small>{shown}: {how}</small>"


def w_hbox(widgets: ModuleType, *children: ipywidgets.Widget) -> ipywidgets.HBox:
    """A row of widgets under a frame widget (the live toggle and its note or status)."""
    # wraps on a narrow screen (the note goes under the button) instead of scrolling sideways
    return widgets.HBox(list(children), layout=widgets.Layout(max_width="100%", align_items="center",
                                                              flex_flow="row wrap"))


def _html_escape(text: str) -> str:
    import html

    return html.escape(text)


@functools.cache
def _frame_box_class(widgets: ModuleType) -> type:
    class FrameBox(widgets.VBox):
        """A VBox whose text form is one short line (the notebook's text/plain output)."""

        def __repr__(self) -> str:
            return getattr(self, "_hdd_repr", "frame_widget(...)")

    return FrameBox


# --------------------------------------------------------------------------------------------
# inline values of the prose: {eval}`glued("key")` in JupyterLab and in the book
# --------------------------------------------------------------------------------------------
#: The values glued by :func:`glue` in this kernel, by key.
GLUED: dict[str, Any] = {}


class _Plain(str):
    """A string whose text form (``repr``, the kernel's ``text/plain``) is the string itself."""

    __slots__ = ()

    def __repr__(self) -> str:
        return str.__str__(self)

    def _repr_pretty_(self, p: PrettyPrinter, cycle: bool) -> None:
        p.text(str.__str__(self))


def round_bound(x: float, digits: int = 3, direction: str = "up") -> float:
    """``x`` rounded to ``digits`` significant digits towards ``direction`` (``"up"`` for an upper
    bound, ``"down"`` for a lower one), exactly (decimal arithmetic on the float's exact value).

    A certified bound printed rounded to nearest can fall on the wrong side of what it bounds,
    and it flips with the last bits of the computation whenever it sits near the half-way point;
    rounded in the bound's own direction it stays a bound, and the printed digit changes only
    where the bound crosses a printed value itself.

    >>> round_bound(9.0333, 3), round_bound(9.0355, 3), round_bound(9.03, 3)
    (9.04, 9.04, 9.03)
    >>> round_bound(1.886, 2, "down")
    1.8
    """
    import decimal

    if direction not in ("up", "down"):
        raise ValueError(f"round_bound: direction must be 'up' or 'down', got {direction!r}")
    if not isinstance(digits, (int, np.integer)) or isinstance(digits, bool) or digits < 1:
        raise ValueError(f"round_bound: digits must be an integer >= 1, got {digits!r}")
    x = float(x)
    if not math.isfinite(x) or x == 0.0:
        return x
    d = decimal.Decimal(x)
    q = decimal.Decimal(1).scaleb(d.adjusted() - int(digits) + 1)
    mode = decimal.ROUND_CEILING if direction == "up" else decimal.ROUND_FLOOR
    return float(d.quantize(q, rounding=mode))


def glue(name: str, variable: Any, display: bool = True) -> None:
    """:func:`myst_nb.glue`, keeping the value in this kernel for :func:`glued` too.

    The markdown writes ``{eval}`glued("name", ".3g")``` where it wrote
    ``{glue:text}`name:.3g```; ``tools/myst_lab.py`` converts a notebook.
    """
    if not isinstance(name, str) or not name:
        raise TypeError(f"glue: name must be a non-empty str, got {name!r}")
    GLUED[name] = variable
    from myst_nb import glue as _nb_glue

    _nb_glue(name, variable, display=display)


def glued(name: str, fmt: str = "") -> str:
    """The text of a glued value, as ``{glue:text}`name:fmt``` showed it (myst-nb's rule).

    Without ``fmt`` the value's plain-text form (strings without quotes); with ``fmt`` a Python
    format spec (``".3g"``, ``",d"``, ``".1%"``) applied to the value.

    Raises
    ------
    KeyError
        If nothing was glued under ``name`` in this kernel (run the cells above first).
    """
    if name not in GLUED:
        raise KeyError(f"glued: nothing glued as {name!r} in this kernel; run the cells above this one")
    from IPython.core.formatters import format_display_data

    value = GLUED[name]
    text = format_display_data(value)[0].get("text/plain", str(value))
    from myst_nb.core.variables import format_plain_text

    try:  # myst-nb's rule, on the value's text form
        return _Plain(format_plain_text(text, fmt))
    except ValueError:  # a text form that is no literal (a numpy scalar): format the value itself
        return _Plain(format(value, fmt))
