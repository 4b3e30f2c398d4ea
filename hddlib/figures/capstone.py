"""The capstone chapter's figures and metrics (issue 15): the pipeline of :mod:`hddlib.capstone`
(cached there, shared with the chapter), saved by :func:`reproduce`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import capstone as cp

__all__ = ["fig_weights", "fig_theorem3", "fig_yield", "yields", "reproduce"]


def fig_weights():
    """``delta_m`` and the refined ``|W|`` of the chosen order for both actuators."""
    import matplotlib.pyplot as plt

    from ..plotting import use_style

    use_style()
    k = cp.weight_order()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), sharey=True)
    for ax, a in zip(axes, ("vcm", "pzt")):
        u = cp.uncertainty(a, k)
        ax.semilogx(u.f, 20 * np.log10(u.delta_m), label="delta_m")
        ax.semilogx(u.f, 20 * np.log10(u.W_f), label=f"|W|, order {k}")
        ax.set_xlabel("frequency [Hz]")
        ax.set_title(a.upper())
    axes[0].set_ylabel("magnitude [dB]")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_theorem3():
    """Theorem 3 index (Eq. 18, Kinney's weights) of both designs, with and without the add-on."""
    import matplotlib.pyplot as plt

    from ..plotting import use_style

    use_style()
    fig, ax = plt.subplots(figsize=(7, 3))
    for w, a in (("data-driven", False), ("data-driven", True), ("nominal-W", False)):
        r = cp.theorem3(w, a)
        ax.semilogx(r["f"], 20 * np.log10(r["value"]), label=f"{w}{' + add-on' if a else ''}")
    ax.axhline(0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("index [dB]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_yield(res: dict):
    """Histograms over the lot of the PES 3σ (stable drives, operating set) and of the gain and
    phase margins (finite values; a drive without a phase crossover has no gain margin) for every
    controller of ``res`` (:func:`hddlib.capstone.lot_yield`), with the spec limits."""
    import matplotlib.pyplot as plt

    from ..plotting import use_style

    use_style()
    names = [k for k in res if not k.startswith("_")]
    spec = res[names[0]].spec
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.9))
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
    axes[1].set_xlabel("gain margin [dB]")
    axes[2].set_xlabel("phase margin [deg]")
    for ax in axes:
        ax.set_ylabel("drives")
    # one legend under the three panels: inside the PES panel it covered the tallest bars
    h, lab = axes[0].get_legend_handles_labels()
    fig.legend(h, lab, loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.13, 1, 1))
    return fig


def yields(n_drives: int = cp.N_LOT, workers: int = 2) -> dict:
    """The chapter's yield run (:func:`hddlib.capstone.chapter_yields`, cached)."""
    return cp.chapter_yields(n_drives, workers)


def reproduce(out_dir: Path):
    """Save the figures; return the metrics of issue 15 point 3 as a ``PartResult`` (the numbers
    of the chapter: the same cached designs and the same lot)."""
    from ..reproduce import Metric, PartResult, save_figure

    out_dir = Path(out_dir)
    ids = [save_figure(fig_weights(), out_dir, "weights"), save_figure(fig_theorem3(), out_dir, "theorem3")]
    res = yields()
    ids.append(save_figure(fig_yield(res), out_dir, "yield"))
    rows = {r["name"]: r for r in cp.yield_rows(res)}
    names = [k for k in res if not k.startswith("_")]
    n = res["baseline"].n
    sec = res["_seconds"]
    spec = res["baseline"].spec
    lot = (f"{n} drives, seed {cp.LOT_SEED}, audio vibration included; spec stable, GM>={spec.gm_db:g} dB, "
           f"PM>={spec.pm_deg:g} deg, PES 3s<={100 * spec.pes_fraction:g}% of the track pitch")
    nw = rows.get("nominal + |WT|<1")
    m = {
        "weight_order": Metric(cp.weight_order(), note="lowest order within 1 dB of order 6 (both actuators)"),
        "ddesign_worst_gm_db": Metric(rows["data-driven"]["gm_min"], unit="dB",
                                      note=f"smallest GM over the stable drives of the lot ({lot})"),
        "nominal_w_design_worst_gm_db": Metric(np.nan if nw is None else nw["gm_min"], unit="dB",
                                               note="same for the nominal design with |W T| < 1 (nan: no design)"),
        "addon_thm3_index": Metric(cp.theorem3("data-driven", True)["index"],
                                   note="Eq. 18 with Kinney's W on the measured lines (< 1: robust)"),
        "yield_baseline_pct": Metric(rows["baseline"]["yield_pct"], unit="%", note=lot),
        "yield_design_pct": Metric(rows["data-driven"]["yield_pct"], unit="%", note=lot),
        "yield_design_addon_pct": Metric(rows["data-driven + add-on"]["yield_pct"], unit="%", note=lot),
        "yield_drives": Metric(n),
        "yield_drives_per_second": Metric(n / sec, unit="1/s",
                                          note=f"drives of the lot per second, each with {len(names)} controllers, "
                                               "2 local Dask workers, cluster start-up included"),
    }
    return PartResult(ids, m)
