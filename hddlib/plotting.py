"""The house style for every figure of the book.

Magnitude in dB over a logarithmic frequency axis in Hz, phase in degrees, one colour cycle, and a
small set of named styles so that the same quantity looks the same in every chapter. Call
:func:`use_style` once (the figure functions do it themselves).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import ArrayLike

from .frequency import db

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = [
    "STYLE_FILE",
    "COLORS",
    "ROLE",
    "use_style",
    "sharp_inline_figures",
    "bode_axes",
    "mag_axes",
    "plot_mag",
    "plot_phase",
    "plot_bode",
    "finish_freq_axis",
]

STYLE_FILE = Path(__file__).with_name("hddlib.mplstyle")

#: The colour cycle of the style file, by name.
COLORS = {
    "blue": "#1f4e79",
    "red": "#c0392b",
    "green": "#2e8b57",
    "orange": "#e67e22",
    "purple": "#7d3c98",
    "cyan": "#17a2b8",
    "grey": "#6c757d",
    "gold": "#b8860b",
}

#: Line styles for recurring roles, so a "true model" or a "bound" looks alike in every chapter.
ROLE: dict[str, dict[str, str | float]] = {
    "true": {"color": COLORS["grey"], "lw": 1.0, "ls": "-"},
    "measured": {"color": COLORS["blue"], "lw": 0.9, "ls": "-", "alpha": 0.8},
    "nominal": {"color": COLORS["red"], "lw": 1.8, "ls": "-"},
    "population": {"color": COLORS["blue"], "lw": 0.6, "ls": "-", "alpha": 0.45},
    "bound": {"color": COLORS["green"], "lw": 1.6, "ls": "--"},
    "weight": {"color": COLORS["orange"], "lw": 1.6, "ls": ":"},
    "baseline": {"color": COLORS["grey"], "lw": 1.4, "ls": "--"},
    "design": {"color": COLORS["blue"], "lw": 1.6, "ls": "-"},
    "data": {"color": COLORS["purple"], "ls": "none", "marker": "o", "ms": 3},
    "paper": {"color": COLORS["gold"], "lw": 1.2, "ls": "-."},
}


def use_style() -> None:
    """Apply the house style file to matplotlib's global parameters.

    In a Jupyter kernel with the inline backend it also selects the backend's ``"retina"`` format:
    each figure is stored as a PNG of twice the pixels, displayed at its natural size (the output
    carries the display width), so that it stays sharp on high-density screens and when zoomed, in
    JupyterLab and on the book's pages alike. Outside a kernel nothing else changes.
    """
    plt.style.use(str(STYLE_FILE))
    sharp_inline_figures()


def sharp_inline_figures() -> bool:
    """Ask the inline backend of a running IPython kernel for 2x ("retina") PNG figures.

    Sets the kernel's ``InlineBackend.figure_formats`` (the setting ``%config`` changes), so it holds
    whether or not the backend has drawn yet. Returns whether a kernel was found; calling it again is
    harmless.
    """
    import sys

    if "IPython" not in sys.modules:
        return False
    from IPython import get_ipython

    shell = get_ipython()
    if shell is None or not hasattr(shell, "kernel"):
        return False
    from matplotlib_inline.config import InlineBackend

    cfg = InlineBackend.instance(parent=shell)
    if cfg.figure_formats != {"retina"}:
        cfg.figure_formats = {"retina"}
    if "matplotlib_inline.backend_inline" in sys.modules:
        from IPython.core.pylabtools import select_figure_formats

        select_figure_formats(shell, {"retina"}, **cfg.print_figure_kwargs)
    return True


def finish_freq_axis(ax: Axes, f_min: float | None = None, f_max: float | None = None) -> None:
    """Log frequency axis in Hz with the house label."""
    ax.set_xscale("log")
    ax.set_xlabel("Frequency [Hz]")
    if f_min is not None or f_max is not None:
        ax.set_xlim(f_min, f_max)


def mag_axes(title: str | None = None, figsize: tuple[float, float] | None = None):
    """A new figure with one magnitude axis; returns ``(fig, ax)``."""
    use_style()
    fig, ax = plt.subplots(figsize=figsize)
    ax.set_ylabel("Magnitude [dB]")
    finish_freq_axis(ax)
    if title:
        ax.set_title(title)
    return fig, ax


def bode_axes(title: str | None = None, figsize: tuple[float, float] | None = None):
    """A new figure with magnitude (top) and phase (bottom) axes sharing a log-Hz axis.

    Returns ``(fig, (ax_mag, ax_phase))``.
    """
    use_style()
    fig, (am, ap) = plt.subplots(
        2, 1, sharex=True, figsize=figsize or (7.0, 5.2), gridspec_kw={"height_ratios": [3, 2]}
    )
    am.set_ylabel("Magnitude [dB]")
    ap.set_ylabel("Phase [deg]")
    finish_freq_axis(ap)
    am.set_xscale("log")
    am.set_xlabel("")
    if title:
        am.set_title(title)
    return fig, (am, ap)


def _style(role: str | None, kw: dict) -> dict:
    base = dict(ROLE[role]) if role else {}
    base.update(kw)
    return base


def plot_mag(ax: Axes, freq_hz: ArrayLike, H: ArrayLike, role: str | None = None, **kw: Any):
    """Plot ``20 log10 |H|`` against frequency in Hz. ``H`` may be ``(n_freq,)`` or
    ``(n_curves, n_freq)``; extra keywords go to ``Axes.plot``. Returns the lines."""
    H = np.atleast_2d(np.asarray(H))
    lines = []
    label = kw.pop("label", None)
    for i, h in enumerate(H):
        lines += ax.plot(freq_hz, db(h), label=label if i == 0 else None, **_style(role, kw))
    return lines


def plot_phase(ax: Axes, freq_hz: ArrayLike, H: ArrayLike, role: str | None = None, unwrap: bool = True,
               **kw: Any):
    """Plot the phase of ``H`` in degrees (unwrapped along frequency by default)."""
    H = np.atleast_2d(np.asarray(H))
    lines = []
    label = kw.pop("label", None)
    for i, h in enumerate(H):
        ph = np.angle(h)
        ph = np.degrees(np.unwrap(ph) if unwrap else ph)
        lines += ax.plot(freq_hz, ph, label=label if i == 0 else None, **_style(role, kw))
    return lines


def plot_bode(axes: Iterable[Axes], freq_hz: ArrayLike, H: ArrayLike, role: str | None = None, **kw: Any):
    """Magnitude and phase on the two axes from :func:`bode_axes`."""
    am, ap = axes
    plot_mag(am, freq_hz, H, role=role, **kw)
    kw.pop("label", None)
    plot_phase(ap, freq_hz, H, role=role, **kw)

