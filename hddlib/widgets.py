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

Only the precomputed values are offered: a slider cannot stop between two frames.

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
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from .validation import check_int, check_real

__all__ = ["SliderSpec", "Frames", "render_frames", "frame_widget", "MAX_FRAMES", "MAX_SLIDERS"]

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


@dataclass(frozen=True)
class SliderSpec:
    """One slider: the parameter it sets, the values offered, and a label in plain words.

    Parameters
    ----------
    name : str
        Keyword argument of the drawing function that the slider sets (a Python identifier).
    values : sequence
        The values offered, in slider order (at least one). Only these are precomputed.
    label : str
        What the slider controls, in plain words (e.g. ``"pole radius α"``), shown beside it.
    labels : sequence of str, optional
        The displayed string of each value (same length as ``values``); by default the value
        printed with four significant digits.

    Raises
    ------
    TypeError
        If ``name`` or ``label`` is not a string, or ``values`` is a string or not a sequence
        (a list, tuple, range or 1-D array: a set or a dict has no slider order of its own).
    ValueError
        If ``name`` is not an identifier, ``label`` is empty, ``values`` is empty, or ``labels``
        has the wrong length or repeats a string (the slider could not tell the values apart).
    """

    name: str
    values: Sequence[Any]
    label: str
    labels: Sequence[str] | None = None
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
    """

    specs: tuple[SliderSpec, ...]
    images: dict[tuple[int, ...], bytes]

    def __post_init__(self) -> None:
        specs = tuple(self.specs) if isinstance(self.specs, list | tuple) else None
        if specs is None or not all(isinstance(s, SliderSpec) for s in specs):
            raise TypeError(f"Frames: specs must be a tuple of SliderSpec, got {self.specs!r}")
        object.__setattr__(self, "specs", specs)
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
        Resolution of the frames (90: the house 7-inch figure is about 560-600 px wide after the
        tight crop, inside the book's text column).
    colors : int, optional
        Palette size of the quantised PNGs (2 to 256); 64 keeps a Bode plot at about 10–20 KiB.
    max_frames : int, optional
        Largest number of frames allowed (default :data:`MAX_FRAMES`).

    Returns
    -------
    Frames
        The PNG bytes of every combination, with the specs.

    Raises
    ------
    TypeError
        If ``draw`` is not callable, a spec is not a :class:`SliderSpec`, ``draw`` does not return a
        Figure, ``dpi`` is not a number or ``max_frames`` not an int.
    ValueError
        If no spec or more than two are given, two specs share a name, the combinations exceed
        ``max_frames``, or ``dpi``/``colors`` are out of range.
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
            images[idx] = _png_quantised(fig, dpi, int(colors))
        except Exception as e:
            raise RuntimeError(
                f"render_frames: drawing or saving the frame "
                f"{', '.join(f'{k}={v!r}' for k, v in kwargs.items())} failed ({type(e).__name__}: {e}); "
                "call draw with these values on their own to find the cause"
            ) from e
        finally:
            plt.close(fig)
    return Frames(tuple(specs), images)


def _slider(spec: SliderSpec, widgets: Any, label_width: str) -> Any:
    return widgets.SelectionSlider(
        options=list(spec._labels),
        index=0,
        description=spec.label,
        continuous_update=True,
        readout=True,
        style={"description_width": label_width},
        layout=widgets.Layout(width="auto", max_width="100%", flex="0 1 auto"),
    )


def _image(png: bytes, widgets: Any) -> Any:
    return widgets.Image(value=png, format="png", layout=widgets.Layout(max_width="100%", height="auto"))


def frame_widget(frames: Frames, *, index: Sequence[int] | None = None) -> Any:
    """An ipywidgets widget that shows the precomputed frame of the slider positions, with no kernel.

    Parameters
    ----------
    frames : Frames
        The output of :func:`render_frames`.
    index : sequence of int, optional
        Initial value index of each slider (default: the first value of each).

    Returns
    -------
    ipywidgets.VBox
        The sliders (one per spec) above a :class:`ipywidgets.Stack` of :class:`ipywidgets.Image`
        frames, linked client side (``jslink`` of each slider's ``index`` to a Stack's
        ``selected_index``) and, for a live kernel, also in Python (``link``).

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

    # one label width for all sliders, so that their tracks line up (about 0.6 em per character)
    label_width = f"{min(0.6 * max(len(s.label) for s in specs) + 0.5, 18):.1f}em"
    sliders = [_slider(s, widgets, label_width) for s in specs]
    links: list[Any] = []

    def connect(slider: Any, stack: Any) -> None:
        links.append(widgets.jslink((slider, "index"), (stack, "selected_index")))
        links.append(widgets.link((slider, "index"), (stack, "selected_index")))

    if len(specs) == 1:
        stack = widgets.Stack(
            children=[_image(frames.png(i), widgets) for i in range(shape[0])],
            selected_index=0,
            layout=widgets.Layout(max_width="100%"),
        )
        connect(sliders[0], stack)
    else:
        inner = []
        for i in range(shape[0]):
            st = widgets.Stack(
                children=[_image(frames.png(i, j), widgets) for j in range(shape[1])],
                selected_index=0,
                layout=widgets.Layout(max_width="100%"),
            )
            connect(sliders[1], st)
            inner.append(st)
        stack = widgets.Stack(children=inner, selected_index=0, layout=widgets.Layout(max_width="100%"))
        connect(sliders[0], stack)
    for s, i in zip(sliders, index):
        s.index = i  # the Python links carry it to the stacks
    box = _frame_box_class(widgets)(
        [*sliders, stack],
        layout=widgets.Layout(max_width="100%"),
    )
    box._hdd_links = links  # keep the links with the widget (they would be garbage-collected)
    box._hdd_repr = f"frame_widget({frames!r})"
    return box


@functools.cache
def _frame_box_class(widgets: Any) -> type:
    class FrameBox(widgets.VBox):
        """A VBox whose text form is one short line (the notebook's text/plain output)."""

        def __repr__(self) -> str:
            return getattr(self, "_hdd_repr", "frame_widget(...)")

    return FrameBox
