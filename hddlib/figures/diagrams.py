"""Block diagrams drawn in code, in the house style.

Small drawing primitives (:class:`Diagram`: blocks, summing junctions, wires with arrow heads) and
the block diagrams of the papers that are not data plots: Fig. 1 of Kinney et al.; Figs. 1, 2, 3
and 15 of Bagherieh & Horowitz. (The Chen & Tomizuka diagrams live in :mod:`hddlib.figures.chen`
and use the same primitives.) Each diagram function returns its figure; the one diagram drawn from
numbers (Fig. 15) takes them from ``hddlib.experiments.bagherieh.fig15_disk``.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.patches as mpatches
import matplotlib.pyplot as plt
import numpy as np

from ..plotting import COLORS, use_style

__all__ = [
    "Diagram",
    "kinney_fig01",
    "bagherieh_fig01",
    "bagherieh_fig02",
    "bagherieh_fig03",
    "bagherieh_fig15",
]

Point = tuple[float, float]


class Diagram:
    """A blank canvas in data coordinates with block-diagram primitives.

    ``Diagram(w, h, xlim, ylim)`` opens a figure of ``w x h`` inches whose axes span ``xlim`` and
    ``ylim`` with equal scaling off; every method draws on ``self.ax`` and returns ``self`` so that
    calls can be chained.
    """

    def __init__(self, w: float = 8.0, h: float = 3.2, xlim: Point = (0, 10), ylim: Point = (0, 4),
                 title: str | None = None):
        use_style()
        self.fig, self.ax = plt.subplots(figsize=(w, h))
        self.ax.set_xlim(*xlim)
        self.ax.set_ylim(*ylim)
        self.ax.axis("off")
        if title:
            self.ax.set_title(title)

    def box(self, x: float, y: float, w: float, h: float, text: str, dashed: bool = False,
            fc: str = "white", fontsize: float = 11, ec: str = "black") -> Diagram:
        """A rounded block centred at ``(x, y)``."""
        self.ax.add_patch(mpatches.FancyBboxPatch(
            (x - w / 2, y - h / 2), w, h, boxstyle="round,pad=0.02", fc=fc, ec=ec, lw=1.2,
            ls="--" if dashed else "-"))
        self.ax.text(x, y, text, ha="center", va="center", fontsize=fontsize)
        return self

    def frame(self, x0: float, y0: float, x1: float, y1: float, label: str = "",
              color: str = COLORS["blue"]) -> Diagram:
        """A dashed rectangle grouping blocks, with an optional label in its lower right corner."""
        self.ax.add_patch(mpatches.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls="--", lw=1.0,
                                             ec=color))
        if label:
            self.ax.text(x1 - 0.08, y0 + 0.08, label, color=color, fontsize=9, ha="right", va="bottom")
        return self

    def wire(self, pts: Sequence[Point], text: str | None = None, tpos: Point | None = None,
             head: bool = True, ha: str = "center") -> Diagram:
        """A polyline through ``pts``, with an arrow head at the last point and an optional label."""
        xs, ys = zip(*pts)
        self.ax.plot(xs, ys, color="black", lw=1.0)
        if head:
            self.ax.annotate("", xy=pts[-1], xytext=pts[-2],
                             arrowprops=dict(arrowstyle="-|>", color="black", lw=1.0))
        if text:
            self.ax.text(*(tpos or pts[0]), text, fontsize=10, ha=ha, va="bottom")
        return self

    def junction(self, x: float, y: float, minus: str | None = None, r: float = 0.12) -> Diagram:
        """A summing junction; ``minus`` in {"left", "top", "bottom", "right"} marks a negative input."""
        self.ax.add_patch(mpatches.Circle((x, y), r, fc="white", ec="black", lw=1.0))
        self.ax.plot([x - r * 0.7, x + r * 0.7], [y, y], color="black", lw=0.8)
        self.ax.plot([x, x], [y - r * 0.7, y + r * 0.7], color="black", lw=0.8)
        if minus:
            dx, dy = {"left": (-2.2, 1.6), "top": (1.6, 2.2), "bottom": (1.6, -2.6), "right": (2.0, 1.6)}[minus]
            self.ax.text(x + dx * r, y + dy * r, "−", fontsize=12, ha="center", va="center")
        return self

    def text(self, x: float, y: float, s: str, **kw) -> Diagram:
        kw.setdefault("fontsize", 10)
        kw.setdefault("ha", "center")
        self.ax.text(x, y, s, **kw)
        return self


def kinney_fig01():
    """Fig. 1 of Kinney et al.: the robust-performance loop with multiplicative uncertainty.

    ``P_Delta = (1 + W1 Delta) P`` (their Eq. 3) in feedback with ``K``: the uncertainty branch
    takes the plant output ``P u``, passes it through ``W1`` and ``Delta`` and adds it to it, so
    ``y = (1 + W1 Delta) P u``. ``W2`` weights the sensitivity (performance) channel, as in their
    Eqs. (1)-(2).
    """
    d = Diagram(8.6, 3.6, (0, 11), (0, 4.6),
                "Kinney et al., Fig. 1: multiplicative uncertainty and robust performance")
    d.wire([(0.2, 2.0), (0.98, 2.0)], "r", (0.5, 2.05))
    d.junction(1.1, 2.0, minus="bottom")
    d.wire([(1.22, 2.0), (2.1, 2.0)], "e", (1.6, 2.05))
    d.box(2.7, 2.0, 1.1, 0.7, "$K$")
    d.wire([(3.25, 2.0), (4.35, 2.0)], "u", (3.8, 2.05))
    d.box(4.9, 2.0, 1.1, 0.7, "$P$")
    d.wire([(5.45, 2.0), (7.58, 2.0)])
    d.wire([(5.9, 2.0), (5.9, 3.6), (6.0, 3.6)])
    d.box(6.5, 3.6, 0.9, 0.6, "$W_1$")
    d.wire([(6.95, 3.6), (7.25, 3.6)])
    d.box(7.7, 3.6, 0.9, 0.6, r"$\Delta$")
    d.junction(7.7, 2.0)
    d.wire([(8.15, 3.6), (8.4, 3.6), (8.4, 2.6), (7.7, 2.6), (7.7, 2.12)])
    d.wire([(7.82, 2.0), (10.6, 2.0)], "y", (10.3, 2.05))
    d.wire([(9.7, 2.0), (9.7, 0.5), (1.1, 0.5), (1.1, 1.88)])
    d.wire([(1.6, 2.0), (1.6, 1.1), (2.35, 1.1)])
    d.box(2.9, 1.1, 1.0, 0.5, "$W_2$")
    d.wire([(3.4, 1.1), (4.2, 1.1)], "$z_2 = W_2 S r$", (4.7, 1.0), ha="left")
    d.frame(4.1, 1.45, 8.7, 4.1, r"$P_\Delta = (1 + W_1\Delta)P$")
    d.text(8.85, 3.9, r"$\|\Delta\|_\infty < 1$", fontsize=9, ha="left")
    return d.fig


def bagherieh_fig01():
    """Fig. 1 of Bagherieh & Horowitz: the SIMO loop on FRF data ``G(w)`` (1 x n), controller
    ``K = X Y^-1`` (n x 1), and the colouring filters R, N, W of the white noises (their Eqs. 3-4, 23)."""
    d = Diagram(8.8, 3.6, (0, 11), (0, 4.6), "Bagherieh & Horowitz, Fig. 1: SIMO loop on FRF data")
    d.box(0.7, 3.7, 0.8, 0.55, "$R$")
    d.wire([(0.7, 4.4), (0.7, 3.98)], r"$\bar r$", (0.9, 4.15))
    d.wire([(0.7, 3.42), (0.7, 2.0), (1.48, 2.0)], "r", (0.85, 2.6))
    d.junction(1.6, 2.0, minus="bottom")
    d.wire([(1.72, 2.0), (2.6, 2.0)], "e", (2.1, 2.05))
    d.box(3.3, 2.0, 1.3, 0.75, "$K = XY^{-1}$\n(n×1)", fontsize=10)
    d.wire([(3.95, 2.0), (4.98, 2.0)], "", None)
    d.junction(5.1, 2.0)
    d.box(5.1, 3.6, 0.8, 0.55, "$W$")
    d.wire([(5.1, 4.4), (5.1, 3.88)], r"$\bar w$", (5.3, 4.15))
    d.wire([(5.1, 3.32), (5.1, 2.12)], "w", (5.25, 2.6))
    d.wire([(5.22, 2.0), (6.3, 2.0)], "u", (5.8, 2.05))
    d.box(7.1, 2.0, 1.5, 0.75, r"$G(\omega)$" + "\n(1×n, data)", fontsize=10)
    d.wire([(7.85, 2.0), (9.9, 2.0)], "y", (9.6, 2.05))
    d.junction(9.0, 0.7)
    d.wire([(9.0, 2.0), (9.0, 0.82)])
    d.box(10.3, 0.7, 0.8, 0.5, "$N$")
    d.wire([(10.9, 1.4), (10.9, 0.7), (10.7, 0.7)], r"$\bar n$", (10.75, 1.45))
    d.wire([(9.9, 0.7), (9.12, 0.7)], "n", (9.5, 0.75))
    d.wire([(8.88, 0.7), (1.6, 0.7), (1.6, 1.88)])
    d.text(3.3, 2.7, "controller (n outputs)", fontsize=9)
    return d.fig


def bagherieh_fig02():
    """Fig. 2 of Bagherieh & Horowitz: the mixed H2/H-infinity iteration (flowchart).

    Iteration 1 imposes only the H-infinity constraints; iteration 2 adds the H2 objective;
    from iteration 3 on the H2 constraints too. After each solve the plant factorisations are
    renormalised with the new controller (their Eq. 41) and the loop repeats K times.
    """
    d = Diagram(7.4, 5.6, (0, 10), (0, 10), "Bagherieh & Horowitz, Fig. 2: mixed H2/H∞ iteration")
    steps = [
        (9.0, "start: stable factorisations $\\tilde N_i, \\tilde M_i$ (Eqs. 5-11), $k = 1$"),
        (7.4, "$k = 1$: minimise / satisfy H∞ constraints (Thm IV.1) → $X_1, Y_1$"),
        (5.8, "$k = 2$: minimise H2 objective (Thm IV.2) s.t. H∞ constraints"),
        (4.2, "$k \\geq 3$: H2 objective s.t. H∞ and H2 constraints"),
        (2.6, "normalise $\\tilde N_i, \\tilde M_i$ with $X_k, Y_k$ (Eq. 41); $k \\leftarrow k+1$"),
        (1.0, "$k = K$: controller $K = X_K Y_K^{-1}$"),
    ]
    for y, s in steps:
        d.box(4.6, y, 7.6, 0.95, s, fontsize=9.5)
    for (y0, _), (y1, _) in zip(steps[:-1], steps[1:]):
        d.wire([(4.6, y0 - 0.48), (4.6, y1 + 0.48)])
    d.wire([(8.4, 2.6), (9.4, 2.6), (9.4, 4.2), (8.4, 4.2)])
    d.text(9.55, 3.3, "$k < K$", fontsize=9, ha="left")
    return d.fig


def bagherieh_fig03():
    """Fig. 3 of Bagherieh & Horowitz: sensitivity decoupling. The VCM compensator ``K_v`` acts on
    ``e + Ĝm u_m`` (the error the VCM would see without the MA), ``K_m`` on ``e``; setting ``u_m``
    and ``ŷ_m`` to zero leaves the single-stage VCM loop."""
    d = Diagram(9.0, 4.4, (0, 12), (0, 5.6), "Bagherieh & Horowitz, Fig. 3: sensitivity decoupling")
    d.wire([(0.2, 2.8), (0.98, 2.8)], "r", (0.5, 2.85))
    d.junction(1.1, 2.8, minus="bottom")
    d.wire([(1.22, 2.8), (2.3, 2.8), (2.3, 1.4), (3.2, 1.4)], "e", (1.7, 2.85))
    d.box(3.8, 1.4, 1.0, 0.6, "$K_m$")
    d.wire([(4.3, 1.4), (6.48, 1.4)], "$u_m$", (5.0, 1.45))
    d.junction(6.6, 1.4)
    d.wire([(6.6, 0.55), (6.6, 1.28)], "$w_m$", (6.8, 0.5), ha="left")
    d.wire([(6.72, 1.4), (7.6, 1.4)])
    d.box(8.2, 1.4, 1.0, 0.6, "$G_m$")
    d.wire([(5.3, 1.4), (5.3, 2.4), (5.0, 2.4)])
    d.box(4.5, 2.4, 0.9, 0.5, r"$\hat G_m$", fontsize=10)
    d.wire([(4.05, 2.4), (3.2, 2.4), (3.2, 3.88)], r"$\hat y_m$", (3.6, 2.45))
    d.wire([(2.3, 2.8), (2.3, 4.6), (3.2, 4.6), (3.2, 4.12)])
    d.junction(3.2, 4.0)
    d.wire([(3.32, 4.0), (4.2, 4.0)])
    d.box(4.8, 4.0, 1.0, 0.6, "$K_v$")
    d.wire([(5.3, 4.0), (6.48, 4.0)], "$u_v$", (5.8, 4.05))
    d.junction(6.6, 4.0)
    d.wire([(6.6, 4.9), (6.6, 4.12)], "$w_v$", (6.8, 4.75), ha="left")
    d.wire([(6.72, 4.0), (7.6, 4.0)])
    d.box(8.2, 4.0, 1.0, 0.6, "$G_v$")
    d.junction(9.6, 2.8)
    d.wire([(8.7, 4.0), (9.6, 4.0), (9.6, 2.92)], "$y_v$", (9.1, 4.05))
    d.wire([(8.7, 1.4), (9.6, 1.4), (9.6, 2.68)], "$y_m$", (9.1, 1.45))
    d.wire([(9.72, 2.8), (11.7, 2.8)], "y", (11.4, 2.85))
    d.junction(10.6, 0.35 + 0.1)
    d.wire([(10.6, 2.8), (10.6, 0.57)])
    d.wire([(11.6, 0.45), (10.72, 0.45)], "n", (11.3, 0.5))
    d.wire([(10.48, 0.45), (1.1, 0.45), (1.1, 2.68)])
    return d.fig


def bagherieh_fig15(disk=None):
    """Fig. 15 of Bagherieh & Horowitz (appendix proof of Theorem IV.1): at one frequency the disk
    centred at ``z0 = Ñ X + M̃ Y`` with radius ``r = γ⁻¹ σ̄(W X Ñ)`` excludes the origin, so a line
    ``d`` through the origin misses it; rotating the axes by ``f(jω)`` makes ``d`` the new
    imaginary axis and puts the disk in the open right half plane, which is the linear condition
    ``Re(f z0) > r``. ``disk``: a ``hddlib.experiments.bagherieh.Fig15Disk`` (default: that of
    ``fig15_disk()``, illustrative values, not data)."""
    if disk is None:
        from ..experiments.bagherieh import fig15_disk

        disk = fig15_disk()
    center, radius = disk.center, disk.radius
    use_style()
    fig, ax = plt.subplots(figsize=(5.6, 4.6))
    ax.set_aspect("equal")
    t = np.linspace(0, 2 * np.pi, 200)
    ax.fill(center.real + radius * np.cos(t), center.imag + radius * np.sin(t), color=COLORS["blue"],
            alpha=0.2, label=r"disk $|z - z_0| \leq r$")
    ax.plot(center.real, center.imag, "o", color=COLORS["blue"])
    ax.annotate("$z_0$", (center.real, center.imag), xytext=(5, 5), textcoords="offset points")
    # rotation f = conj(center)/|center|: rotated real axis points to the disk centre
    phi = np.angle(center)
    L = 4.0
    ax.axhline(0, color="black", lw=0.8)
    ax.axvline(0, color="black", lw=0.8)
    ax.text(L - 0.3, -0.35, r"$\mathbb{R}$")
    ax.text(0.1, L - 0.5, r"$\mathbb{I}$")
    for ang, lab, style in [(phi, r"$\mathbb{R}'$", "--"), (phi + np.pi / 2, r"$\mathbb{I}'$  (line d)", "-.")]:
        ax.plot([-L * np.cos(ang), L * np.cos(ang)], [-L * np.sin(ang), L * np.sin(ang)], style,
                color=COLORS["red"], lw=1.0)
        ax.text(0.85 * L * np.cos(ang), 0.85 * L * np.sin(ang), lab, color=COLORS["red"])
    ax.plot([0, center.real], [0, center.imag], ":", color=COLORS["grey"])
    ax.set_xlim(-L, L)
    ax.set_ylim(-L, L)
    ax.set_xlabel("Real part")
    ax.set_ylabel("Imaginary part")
    ax.set_title("Bagherieh & Horowitz, Fig. 15: disk excluded from the origin")
    ax.legend(loc="lower left")
    return fig
