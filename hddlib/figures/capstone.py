"""The capstone chapter's figures and metrics (issue 15): the pipeline of :mod:`hddlib.capstone`
(cached there, shared with the chapter), saved by :func:`reproduce`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import capstone as cp

__all__ = ["fig_weights", "fig_theorem3", "fig_yield", "fig_spec_sensitivity", "plot_tight_sweep", "SPEC_RANGES",
           "yields", "reproduce"]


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
        ax.set_xlabel("Frequency [Hz]")
        ax.set_title(a.upper())
    axes[0].set_ylabel("Magnitude [dB]")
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
    ax.set_xlabel("Frequency [Hz]")
    ax.set_ylabel("Index [dB]")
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


#: The ranges of :func:`fig_spec_sensitivity`: spec parameter -> (values, axis label, scale of the
#: shown value: the PES limit is drawn in nm).
SPEC_RANGES = {
    "gm_db": (np.linspace(0.0, 10.0, 101), "GM limit [dB]", 1.0),
    "pm_deg": (np.linspace(0.0, 60.0, 121), "PM limit [deg]", 1.0),
    "max_s_db": (np.linspace(3.0, 15.0, 121), "|S| peak limit [dB]", 1.0),
    "pes_fraction": (np.linspace(0.10, 0.40, 121), "PES 3σ limit [nm]", None),
    "audio": (np.linspace(0.0, 1.2, 121), "audio level [× the chapter's]", 1.0),
}


def fig_spec_sensitivity(res: dict, names=None):
    """Yield of each controller of ``res`` (:func:`hddlib.capstone.lot_yield`, per-drive data)
    against each spec parameter, the others at the spec of the run
    (:func:`hddlib.capstone.spec_curve`): GM, PM and ``|S|``-peak limits, the PES limit and the
    audio vibration's level (the yield with the audio condition). Dashed: the spec's value."""
    import matplotlib.pyplot as plt

    from ..hardware.levels import TRACK_PITCH_NM
    from ..plotting import use_style

    use_style()
    names = [k for k in res if not k.startswith("_")] if names is None else list(names)
    spec = res[names[0]].spec
    fig, axes = plt.subplots(3, 2, figsize=(7.5, 8.4))  # the text column's width
    now = {"gm_db": spec.gm_db, "pm_deg": spec.pm_deg, "max_s_db": spec.max_s_db,
           "pes_fraction": spec.max_pes_nm, "audio": 1.0}
    for ax, (p, (vals, lab, sc)) in zip(axes.flat, SPEC_RANGES.items()):
        x = vals * (TRACK_PITCH_NM if sc is None else sc)
        for k in names:
            ax.plot(x, cp.spec_curve(res[k], p, vals), lw=1.3, label=k)
        ax.axvline(now[p], color="k", ls="--", lw=0.8)
        ax.set_xlabel(lab)
        ax.set_ylabel("Yield [%]" + (" (audio condition)" if p == "audio" else ""))
        ax.set_ylim(-2, 102)
    axes.flat[-1].axis("off")
    h, lab = axes.flat[0].get_legend_handles_labels()
    axes.flat[-1].legend(h, lab, loc="center", fontsize=9, frameon=False)
    fig.tight_layout()
    return fig


def plot_tight_sweep(sweep, ax=None):
    """The tightened designs of :func:`hddlib.capstone.tight_sweep` against their ``|S|`` bound:
    (a) the lot's yield with its Wilson 95 % interval and the shipping rule (dashed: the yield
    asked, dotted: the interval's lower end asked); (b) the drives failing each criterion (a
    stable drive can fail several). ``ax``: two axes to draw on (default: a new figure)."""
    import matplotlib.pyplot as plt

    from ..plotting import use_style

    use_style()
    if ax is None:
        fig, ax = plt.subplots(1, 2, figsize=(7.5, 3.2))
    else:
        fig = ax[0].figure
    b = np.array(sweep.bounds)
    summ = [sweep.result(s).summary() for s in sweep.bounds]
    y = np.array([q["yield_pct"] for q in summ])
    ci = np.array([q["ci95_pct"] for q in summ])
    ax[0].errorbar(b, y, yerr=[y - ci[:, 0], ci[:, 1] - y], fmt="o-", capsize=3, lw=1.3)
    ax[0].axhline(cp.SHIP_YIELD_PCT, color="k", ls="--", lw=0.8, label=f"{cp.SHIP_YIELD_PCT:g} %")
    ax[0].axhline(cp.SHIP_LO_PCT, color="k", ls=":", lw=0.8, label=f"{cp.SHIP_LO_PCT:g} %")
    ax[0].set_xlabel("Design bound on |S| [dB]")
    ax[0].set_ylabel("Yield [%]")
    ax[0].set_title("(a) yield, 95 % interval", fontsize=10)
    ax[0].legend(fontsize=9)
    for k in ("unstable", "gm", "pm", "s_max", "pes"):
        n = [int(sweep.result(s).failing()[k].sum()) for s in sweep.bounds]
        ax[1].plot(b, n, "o-", lw=1.3, label={"s_max": "|S|", "gm": "GM", "pm": "PM", "pes": "PES", "unstable": "Unstable"}[k])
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


def yields(n_drives: int = cp.N_LOT, workers: int = 2) -> dict:
    """The chapter's yield run (:func:`hddlib.capstone.chapter_yields`, cached)."""
    return cp.chapter_yields(n_drives, workers)


def _ship_metrics() -> dict:
    """Section 7's metrics: the |S| bound chosen on the lot, the chosen controller's yield on the
    check lot with its interval, and the paired test against the notched design there."""
    from ..production import paired_comparison
    from ..reproduce import Metric

    sweep = cp.tight_sweep()
    b = cp.ship_choice(sweep)
    check = cp.ship_check(b)
    t, nt = check[sweep.names[b]], check["data-driven + PZT notch"]
    st = t.summary()
    c = paired_comparison(t, nt)
    lot = f"{t.n} drives, seed {cp.CHECK_SEED}, never used to design or choose"
    return {
        "ship_s_bound_db": Metric(b, unit="dB", note="the tightened design's |S| bound with the most drives passing "
                                                     f"the chapter's lot, of {', '.join(f'{x:g}' for x in sweep.bounds)}"),
        "yield_ship_check_pct": Metric(st["yield_pct"], unit="%",
                                       note=f"{lot}; Wilson 95 % CI {st['ci95_pct'][0]:.2f}-{st['ci95_pct'][1]:.2f} %; "
                                            f"ships: {cp.ships(st['yield_pct'], st['ci95_pct'])}"),
        "yield_ship_check_ci95_lo_pct": Metric(st["ci95_pct"][0], unit="%", note="Wilson 95 %"),
        "yield_ship_check_ci95_hi_pct": Metric(st["ci95_pct"][1], unit="%", note="Wilson 95 %"),
        "paired_p_ship_vs_design_notch": Metric(
            c["p_value"], note=f"McNemar exact on the check lot: {c['a_only']} pass only with the tightened design, "
                               f"{c['b_only']} only with the notched design"),
    }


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
           f"PM>={spec.pm_deg:g} deg, |S|<={spec.max_s_db:g} dB, PES 3s<={100 * spec.pes_fraction:g}% of the track pitch")
    nw = rows.get("nominal + |WT|<1")
    keys = {"baseline": "baseline", "data-driven": "design", "data-driven + add-on": "design_addon",
            "nominal + |WT|<1": "nominal_w", "full-width add-on": "full_addon",
            "data-driven + PZT notch": "design_notch"}
    pairs = [(a, b) for a, b in (("data-driven", "baseline"), ("data-driven + add-on", "data-driven"),
                                 ("nominal + |WT|<1", "data-driven"), ("full-width add-on", "data-driven"),
                                 ("data-driven + PZT notch", "data-driven")) if a in rows and b in rows]
    paired = cp.paired_rows(res, pairs)
    m = {
        "weight_order": Metric(cp.weight_order(), note="lowest order within 1 dB of order 6 (both actuators)"),
        "ddesign_worst_gm_db": Metric(rows["data-driven"]["gm_min"], unit="dB",
                                      note=f"smallest GM over the stable drives of the lot ({lot})"),
        "nominal_w_design_worst_gm_db": Metric(np.nan if nw is None else nw["gm_min"], unit="dB",
                                               note="same for the nominal design with |W T| < 1 (nan: no design)"),
        "addon_thm3_index": Metric(cp.theorem3_exact("data-driven", True).value,
                                   note="Eq. 18 with Kinney's W over the whole circle (theorem3_exact; "
                                        "< 1 with nominal stability: robust)"),
        "addon_thm3_index_delta_m": Metric(cp.theorem3_delta_m("data-driven", True)["index"],
                                           note="Eq. 18 with W = delta_m on the lines: a lower bound for "
                                                "every weight that covers the lot"),
        **{f"yield_{key}_pct": Metric(rows[k]["yield_pct"], unit="%",
                                       note=f"{lot}; Wilson 95 % CI {rows[k]['ci95_pct'][0]:.2f}-"
                                            f"{rows[k]['ci95_pct'][1]:.2f} %")
           for k, key in keys.items() if k in rows},
        **{f"yield_{key}_ci95_lo_pct": Metric(rows[k]["ci95_pct"][0], unit="%", note="Wilson 95 %")
           for k, key in keys.items() if k in rows},
        **{f"yield_{key}_ci95_hi_pct": Metric(rows[k]["ci95_pct"][1], unit="%", note="Wilson 95 %")
           for k, key in keys.items() if k in rows},
        **{f"paired_p_{keys[r['a']]}_vs_{keys[r['b']]}": Metric(
            r["p_value"], note=f"McNemar exact, same drives: {r['a_only']} pass only with {r['a']}, "
                               f"{r['b_only']} only with {r['b']}")
           for r in paired},
        **_ship_metrics(),
        "yield_drives": Metric(n),
        "yield_drives_per_second": Metric(n / sec, unit="1/s",
                                          note=f"drives of the lot per second, each with {len(names)} controllers, "
                                               "2 local Dask workers, cluster start-up included"),
    }
    return PartResult(ids, m)
