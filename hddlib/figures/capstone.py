"""The capstone chapter's figures: drawing only.

Each function takes results of :mod:`hddlib.experiments.capstone` (which computes and caches
them) and returns the :class:`matplotlib.figure.Figure`. No solver runs here.

* :func:`fig_weights` (two :class:`~hddlib.experiments.capstone.Uncertainty`) — ``delta_m`` and
  the refined ``|W|`` of both actuators;
* :func:`fig_theorem3` (:class:`~hddlib.experiments.capstone.Theorem3Lines` per loop) — the
  Theorem 3 index on the measured lines;
* :func:`fig_yield` (:class:`~hddlib.experiments.capstone.LotYields`) — the lot's PES and margin
  histograms per controller;
* :func:`fig_spec_sensitivity` (:class:`~hddlib.experiments.capstone.SpecSensitivity`) — the
  yields against each spec parameter;
* :func:`plot_tight_sweep` (:class:`~hddlib.experiments.capstone.TightSweep`) — Section 7's
  tightened designs.

:func:`reproduce` draws and saves the part's figures and returns the metrics of
:func:`hddlib.experiments.capstone.metrics`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..experiments import capstone as cp
from ..plotting import use_style

__all__ = ["THEOREM3_LOOPS", "fig_weights", "fig_theorem3", "fig_yield", "fig_spec_sensitivity",
           "plot_tight_sweep", "reproduce"]

#: The loops of :func:`fig_theorem3` in :func:`reproduce`: ``(design, with the add-on)``.
THEOREM3_LOOPS = (("data-driven", False), ("data-driven", True), ("nominal-W", False))


def fig_weights(vcm, pzt):
    """``delta_m`` and the refined ``|W|`` of the VCM and the PZT
    (:func:`hddlib.experiments.capstone.uncertainty` of each, same order)."""
    import matplotlib.pyplot as plt

    use_style()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), sharey=True)
    for ax, a, u in zip(axes, ("vcm", "pzt"), (vcm, pzt)):
        ax.semilogx(u.f, 20 * np.log10(u.delta_m), label="delta_m")
        ax.semilogx(u.f, 20 * np.log10(u.W_f), label=f"|W|, order {u.order}")
        ax.set_xlabel("Frequency [Hz]")
        ax.set_title(a.upper())
    axes[0].set_ylabel("Magnitude [dB]")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_theorem3(indices):
    """Theorem 3 index (Eq. 18, Kinney's weights) on the measured lines: ``indices`` maps
    ``(design, with_addon)`` to :func:`hddlib.experiments.capstone.theorem3` of that loop."""
    import matplotlib.pyplot as plt

    use_style()
    fig, ax = plt.subplots(figsize=(7, 3))
    for (w, a), r in indices.items():
        ax.semilogx(r.f, 20 * np.log10(r.value), label=f"{w}{' + add-on' if a else ''}")
    ax.axhline(0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("Frequency [Hz]")
    ax.set_ylabel("Index [dB]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_yield(res):
    """Histograms over the lot of the PES 3σ (stable drives, operating set) and of the gain and
    phase margins (finite values; a drive without a phase crossover has no gain margin) for every
    controller of ``res`` (:func:`hddlib.experiments.capstone.lot_yield`), with the spec limits."""
    import matplotlib.pyplot as plt

    use_style()
    names = [k for k in res if not k.startswith("_")]
    spec = res[names[0]].spec
    # 2 x 2 at the text column's width (7.5 in): the three histograms and the legend's panel
    fig, grid = plt.subplots(2, 2, figsize=(7.5, 5.6))
    axes = grid.flat[:3]
    for k in names:
        d = res[k].data
        pes = d["pes_3sigma_nm"][d["stable"]]
        gm = d["gm_db"][np.isfinite(d["gm_db"])]
        pm = d["pm_deg"][np.isfinite(d["pm_deg"])]
        n_st = int(np.sum(d["stable"]))
        y = 100 * float(np.mean(res[k].passed()))
        if pes.size:
            axes[0].hist(pes, bins=40, histtype="step", lw=1.2, label=f"{k}: {y:.3g} % pass, {n_st} stable")
        if gm.size:
            axes[1].hist(gm, bins=40, histtype="step", lw=1.2, label=k)
        if pm.size:
            axes[2].hist(pm, bins=40, histtype="step", lw=1.2, label=k)
    axes[0].axvline(spec.max_pes_nm, color="k", ls="--", lw=0.8)
    axes[1].axvline(spec.gm_db, color="k", ls="--", lw=0.8)
    axes[2].axvline(spec.pm_deg, color="k", ls="--", lw=0.8)
    axes[0].set_xlabel("PES 3σ, operating set [nm]")
    axes[1].set_xlabel("Gain margin [dB]")
    axes[2].set_xlabel("Phase margin [deg]")
    for ax in axes:
        ax.set_ylabel("Drives")
    # the legend in the fourth panel: inside the PES panel it covered the tallest bars
    h, lab = axes[0].get_legend_handles_labels()
    grid.flat[3].axis("off")
    grid.flat[3].legend(h, lab, loc="center", fontsize=8, frameon=False)
    fig.tight_layout()
    return fig


def fig_spec_sensitivity(sens):
    """Yield of each controller against each spec parameter, the others at the spec of the run
    (``sens``: :func:`hddlib.experiments.capstone.spec_sensitivity`): GM, PM and ``|S|``-peak
    limits, the PES limit and the audio vibration's level (the yield with the audio condition).
    Dashed: the spec's value."""
    import matplotlib.pyplot as plt

    use_style()
    fig, axes = plt.subplots(3, 2, figsize=(7.5, 8.4))  # the text column's width
    for ax, p in zip(axes.flat, sens.x):
        for k in sens.names:
            ax.plot(sens.x[p], sens.yields[p][k], lw=1.3, label=k)
        ax.axvline(sens.current[p], color="k", ls="--", lw=0.8)
        ax.set_xlabel(sens.labels[p])
        ax.set_ylabel("Yield [%]" + (" (audio condition)" if p == "audio" else ""))
        ax.set_ylim(-2, 102)
    axes.flat[-1].axis("off")
    h, lab = axes.flat[0].get_legend_handles_labels()
    axes.flat[-1].legend(h, lab, loc="center", fontsize=9, frameon=False)
    fig.tight_layout()
    return fig


def plot_tight_sweep(sweep, ax=None):
    """The tightened designs of :func:`hddlib.experiments.capstone.tight_sweep` against their
    ``|S|`` bound: (a) the lot's yield with its Wilson 95 % interval and the shipping rule (dashed:
    the yield asked, dotted: the interval's lower end asked); (b) the drives failing each criterion
    (a stable drive can fail several). ``ax``: two axes to draw on (default: a new figure)."""
    import matplotlib.pyplot as plt

    use_style()
    if ax is None:
        fig, ax = plt.subplots(1, 2, figsize=(7.5, 3.2))
    else:
        fig = ax[0].figure
    b = np.array(sweep.bounds)
    y = np.array([r.yield_pct for r in sweep.rows])
    ci = np.array([r.ci95_pct for r in sweep.rows])
    ax[0].errorbar(b, y, yerr=[y - ci[:, 0], ci[:, 1] - y], fmt="o-", capsize=3, lw=1.3)
    ax[0].axhline(cp.SHIP_YIELD_PCT, color="k", ls="--", lw=0.8, label=f"{cp.SHIP_YIELD_PCT:g} %")
    ax[0].axhline(cp.SHIP_LO_PCT, color="k", ls=":", lw=0.8, label=f"{cp.SHIP_LO_PCT:g} %")
    ax[0].set_xlabel("Design bound on |S| [dB]")
    ax[0].set_ylabel("Yield [%]")
    ax[0].set_title("(a) yield, 95 % interval", fontsize=10)
    ax[0].legend(fontsize=9)
    labels = {"s_max": "|S|", "gm": "GM", "pm": "PM", "pes": "PES", "unstable": "Unstable"}
    for k in ("unstable", "gm", "pm", "s_max", "pes"):
        ax[1].plot(b, [getattr(r, k) for r in sweep.rows], "o-", lw=1.3, label=labels[k])
    ax[1].set_xlabel("Design bound on |S| [dB]")
    ax[1].set_yscale("symlog", linthresh=1.0)  # 0, 1, 10, ... drives
    ax[1].set_ylim(-0.2, 10 ** (np.log10(max(1.0, ax[1].get_ylim()[1])) + 1.6))  # room for the legend
    ax[1].set_ylabel("Drives failing")
    ax[1].set_title("(b) failures by criterion", fontsize=10)
    ax[1].legend(fontsize=9, ncol=3, loc="upper center", columnspacing=1.0, handlelength=1.5)
    for a in ax:
        a.invert_xaxis()  # tighter to the right
    fig.tight_layout()
    return fig


def reproduce(out_dir: Path):
    """Save the figures; return the metrics of :func:`hddlib.experiments.capstone.metrics` as a
    ``PartResult`` (the numbers of the chapter: the same cached designs and the same lot)."""
    from ..reproduce import PartResult, save_figure

    out_dir = Path(out_dir)
    k = cp.weight_order()
    ids = [save_figure(fig_weights(cp.uncertainty("vcm", k), cp.uncertainty("pzt", k)), out_dir, "weights"),
           save_figure(fig_theorem3({key: cp.theorem3(*key) for key in THEOREM3_LOOPS}), out_dir, "theorem3")]
    ids.append(save_figure(fig_yield(cp.chapter_yields()), out_dir, "yield"))
    return PartResult(ids, cp.metrics())
