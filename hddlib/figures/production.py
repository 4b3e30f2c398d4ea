"""Figures of a production lot (:mod:`hddlib.production`): drawing only.

* :func:`plot_histogram` — the PES 3σ and gain-margin histograms of a lot with the spec limits,
  from :meth:`hddlib.production.YieldResult.histogram` (a streamed lot's counts or a lot held in
  memory alike);
* :func:`save_histogram` — the same written as the PNG of ``python -m hddlib yield``
  (``yield_hist.png``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..plotting import COLORS, use_style

__all__ = ["plot_histogram", "save_histogram"]


def plot_histogram(lot_result):
    """Histograms of the PES 3σ and the gain margin over the lot (the stable drives), with the
    spec limits; the title gives the yield with its Wilson 95 % interval.

    Parameters
    ----------
    lot_result : YieldResult
        A lot of :func:`hddlib.production.run_yield` (streamed or not): anything with a
        ``histogram()`` method returning a :class:`~hddlib.production.LotHistogram`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    use_style()
    h = lot_result.histogram()
    s = h.spec
    pes_bins, gm_bins = h.pes_edges_nm, h.gm_edges_db
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.4))
    w = np.diff(pes_bins)
    axes[0].bar(pes_bins[:-1], h.pes_counts, width=w, align="edge", color=COLORS["blue"])
    axes[0].axvline(s.max_pes_nm, color=COLORS["red"], ls="--", label=f"spec {s.max_pes_nm:.3g} nm")
    axes[0].set_xlabel("PES 3σ [nm]")
    nz = np.flatnonzero(h.pes_counts)
    if nz.size:
        axes[0].set_xlim(pes_bins[max(nz[0] - 5, 0)], max(pes_bins[min(nz[-1] + 6, pes_bins.size - 1)],
                                                           1.05 * s.max_pes_nm))
    g = h.gm_counts
    axes[1].bar(gm_bins[:-1], g, width=np.diff(gm_bins), align="edge", color=COLORS["green"])
    nz = np.flatnonzero(g)
    if nz.size:
        axes[1].set_xlim(min(gm_bins[max(nz[0] - 5, 0)], s.gm_db - 1), gm_bins[min(nz[-1] + 6, gm_bins.size - 1)])
    axes[1].axvline(s.gm_db, color=COLORS["red"], ls="--", label=f"spec {s.gm_db:.3g} dB")
    axes[1].set_xlabel("Gain margin [dB]" + (f" ({h.n_gm_inf} drives with GM = inf not shown)"
                                              if h.n_gm_inf else ""))
    for ax in axes:
        ax.set_ylabel("Drives")
        ax.legend(loc="upper right", fontsize=8)
    lo, hi = h.pass_ci95
    fig.suptitle(f"{h.n_drives} drives, yield {100 * h.n_pass / h.n_drives:.3g} % "
                 f"(95 % CI {100 * lo:.3g}–{100 * hi:.3g})", fontsize=10)
    fig.tight_layout()
    return fig


def save_histogram(lot_result, path, dpi: int = 110) -> Path:
    """Draw :func:`plot_histogram` of ``lot_result`` and write it to ``path`` as a PNG of
    ``dpi`` dots per inch; the figure is closed afterwards, also when the write fails (the
    ``OSError`` is raised). Returns the path."""
    fig = plot_histogram(lot_result)
    try:
        fig.savefig(path, dpi=dpi, format="png")
    finally:
        from matplotlib.figure import Figure

        if isinstance(fig, Figure):
            import matplotlib.pyplot as plt

            plt.close(fig)
    return Path(path)
