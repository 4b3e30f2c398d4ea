"""Figures of the chapter "The simulated drive" (book/hardware/simulated_drive.ipynb).

One function per figure, each returning ``(fig, data)``:

* :func:`fig_actuators` — the IEEJ benchmark VCM and PZT (continuous and ZOH at 50.4 kHz);
* :func:`fig_chen_fig05` — Fig. 5 of Chen & Tomizuka: the printed VCM and MA models;
* :func:`fig_population` — product variability: 5 VCM + 5 PZT sets (Bagherieh chapter) and the
  36 PZT suspensions (Kinney chapter);
* :func:`fig_disturbances` — disturbance spectra and, on top, Welch spectra of their time series;
* :func:`fig_frf_measured` — rig measurements (1 and 16 averages) against the true responses,
  with coherence and relative error;
* :func:`fig_baseline_loop` — sensitivities and open loop of the baseline controller;
* :func:`fig_pes` — PES time trace and spectrum of the baseline loop under the IEEJ disturbances.

:func:`reproduce` draws and saves them all and returns the metrics. Expensive steps are cached
per process (``functools.lru_cache``); every random draw has an explicit seed.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..frequency import db, evaluate, linear_grid
from ..plotting import COLORS, finish_freq_axis, plot_mag, plot_phase, use_style

__all__ = [
    "SEED", "FRF_GRID", "N_AVG_LOW", "N_AVG_HIGH", "TARGET_RMS_NM", "rig_noise", "measured_frfs",
    "frf_errors", "baseline", "baseline_cases", "baseline_pes", "sim_speed", "fig_actuators", "fig_chen_fig05",
    "fig_population", "fig_disturbances", "fig_frf_measured", "fig_baseline_loop", "fig_pes", "reproduce",
]

#: Seed of every random draw of the chapter.
SEED = 3
#: The FRF grid of the data-driven chapter (Bagherieh & Horowitz, Sec. V-C: 200 linear points,
#: 10 Hz - 19 kHz); the rig moves each point to its nearest excited line (<= 4.9 Hz here).
FRF_GRID = linear_grid(10.0, 19000.0, 200)
#: Averages compared in the chapter.
N_AVG_LOW, N_AVG_HIGH = 1, 16
#: Noise-free output RMS of the rig's excitation, nm (the operator's amplitude setting).
TARGET_RMS_NM = 10.0


def _hw():
    from .. import hardware

    return hardware


def rig_noise(sensor_sigma_nm: float | None = None) -> list:
    """What corrupts an in-drive FRF measurement: the IEEJ fan-induced vibration at the head plus
    white PES sensor noise (default: the NSS rule, 0.79 nm 1σ)."""
    hw = _hw()
    sensor = hw.ieej_sensor_noise() if sensor_sigma_nm is None else float(sensor_sigma_nm)
    return [hw.ieej_fan_vibration(), sensor]


@functools.lru_cache(maxsize=32)
def measured_frfs(n_avg: int = N_AVG_HIGH, sensor_sigma_nm: float | None = None, seed: int = SEED,
                  excitation: str = "multisine"):
    """Rig measurements of the nominal IEEJ VCM (closed loop around the rig's 100 Hz lead loop,
    lines weighted by :func:`~hddlib.hardware.rig.double_integrator_weights`) and PZT (open loop,
    flat multisine) on :data:`FRF_GRID`. Returns ``(vcm_frf, pzt_frf)``."""
    hw = _hw()
    p = hw.ieej_dual_stage()
    f = FRF_GRID
    noise = rig_noise(sensor_sigma_nm)
    kw = dict(n_avg=int(n_avg), noise=noise, seed=seed, target_rms_nm=TARGET_RMS_NM, excitation=excitation)
    weights = hw.double_integrator_weights(f) if excitation == "multisine" else None
    v = hw.measure_frf(p.vcm, f, p.Ts, line_weights=weights, **kw)
    z = hw.measure_frf(p.pzt, f, p.Ts, **kw)
    return v, z


def frf_errors(vcm_frf, pzt_frf) -> dict:
    """Relative errors ``|Ĝ/G - 1|`` against the true ZOH responses on the excited lines."""
    p = _hw().ieej_dual_stage()
    ev = np.abs(vcm_frf.response / evaluate(p.vcm_d, vcm_frf.freq_hz) - 1)
    ez = np.abs(pzt_frf.response / evaluate(p.pzt_d, pzt_frf.freq_hz) - 1)
    return {"vcm": ev, "pzt": ez, "median_vcm": float(np.median(ev)), "median_pzt": float(np.median(ez)),
            "median": float(np.median(np.concatenate([ev, ez])))}


@functools.lru_cache(maxsize=1)
def baseline():
    """``(plant, controller, margins)``: the nominal IEEJ plant and the baseline controller."""
    hw = _hw()
    p = hw.ieej_dual_stage()
    c = hw.baseline_controller(p)
    return p, c, c.margins(p)


@functools.lru_cache(maxsize=8)
def _pes_parts(n: int, seed: int, structure: str):
    """The baseline loop's response to the IEEJ disturbances without sensor noise, and to unit
    (1 nm, 1σ) white sensor noise, from the same seed. The loop is linear and
    :meth:`~hddlib.hardware.servo.ServoLoop.simulate` draws each channel from its own child
    generator, so ``parts[0] + σ·parts[1]`` is exactly the record simulated with sensor noise σ:
    a widget can move σ without re-simulating."""
    hw = _hw()
    p, c, _ = baseline()
    loop = c.loop(p, structure=structure)
    m = n + n // 20
    dist = hw.ieej_disturbances(sensor_noise=False)
    dist.pop("noise", None)
    return loop.simulate(m, seed=seed, **dist), loop.simulate(m, seed=seed, noise=1.0), m - n


def baseline_pes(n: int = 2**17, seed: int = SEED, sensor_sigma_nm: float | None = None,
                 structure: str = "decoupled"):
    """Baseline PES simulation under the IEEJ disturbances, ``(ServoResult, cut)`` with the first
    ``cut`` samples a start-up transient. ``sensor_sigma_nm`` overrides the NSS-rule sensor noise
    level (0.79 nm; 0 switches it off). Built by superposition from the cached :func:`_pes_parts`."""
    sigma = _hw().ieej_sensor_noise().variance(_hw().TS_IEEJ) ** 0.5 if sensor_sigma_nm is None \
        else float(sensor_sigma_nm)
    if not np.isfinite(sigma) or sigma < 0:
        raise ValueError(f"sensor_sigma_nm must be a finite level >= 0 nm, got {sensor_sigma_nm!r}")
    d, u, cut = _pes_parts(int(n), int(seed), structure)
    arrays = {k: (None if getattr(d, k) is None else getattr(d, k) + sigma * getattr(u, k))
              for k in ("pes", "pes_measured", "u_vcm", "u_pzt", "y_vcm", "y_pzt", "y", "controller_input")}
    return dataclasses.replace(d, meta=dict(d.meta, sensor_sigma_nm=sigma), **arrays), cut


def sim_speed(n: int = 1_000_000) -> tuple[float, int]:
    """Samples per second of :meth:`ServoLoop.simulate` on a 30th-order loop (best of 3) and the
    order: the IEEJ VCM truncated to its first 12 modes plus the baseline VCM compensator."""
    hw = _hw()
    p, c, _ = baseline()
    k = 12
    vcm = hw.modal_ss(hw.models.IEEJ_VCM_FREQ_HZ[:k], hw.models.IEEJ_VCM_ZETA[:k],
                      hw.models.IEEJ_VCM_KAPPA[:k] * hw.IEEJ_KP_VCM * 1e9)
    loop = hw.ServoLoop(hw.as_discrete(vcm, p.Ts), c.Kv, Ts=p.Ts)
    r = np.random.default_rng(0).standard_normal(n)
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        loop.simulate(n, runout=r)
        best = min(best, time.perf_counter() - t0)
    return n / best, loop.order


# --------------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------------
def _grid(Ts: float, f_min: float = 10.0, n: int = 2000) -> np.ndarray:
    return np.geomspace(f_min, 0.999 * 0.5 / Ts, n)


def fig_actuators():
    """IEEJ benchmark actuators (room temperature, case 2): continuous model and its ZOH
    discretisation at Ts = 1/(120*420) s, magnitude and phase, up to the 25.2 kHz Nyquist
    frequency. Above Nyquist modes fold back: the ZOH PZT shows images of its 40-46 kHz modes."""
    hw = _hw()
    p = hw.ieej_dual_stage()
    f = _grid(p.Ts)
    fc = np.geomspace(10.0, 60000.0, 2500)
    data = {"f": f, "f_c": fc, "vcm_c": evaluate(p.vcm, fc), "pzt_c": evaluate(p.pzt, fc),
            "vcm_d": hw.frequency_response(p.vcm_d, f), "pzt_d": hw.frequency_response(p.pzt_d, f), "Ts": p.Ts}
    use_style()
    fig, axes = plt.subplots(2, 2, sharex=True, figsize=(6.8, 5.8), gridspec_kw={"height_ratios": [3, 2]})
    for col, (name, c, d) in enumerate([("VCM", "vcm_c", "vcm_d"), ("PZT", "pzt_c", "pzt_d")]):
        am, ap = axes[0, col], axes[1, col]
        plot_mag(am, fc, data[c], role="true", label="continuous model")
        plot_mag(am, f, data[d], role="design", label="ZOH at 50.4 kHz")
        plot_phase(ap, fc, data[c], role="true", unwrap=False)
        plot_phase(ap, f, data[d], role="design", unwrap=False)
        for a in (am, ap):
            a.axvline(0.5 / p.Ts, color=COLORS["grey"], ls=":", lw=0.8)
            finish_freq_axis(a, 10.0, 60000.0)
        am.set_xlabel("")
        am.set_title(f"IEEJ {name}" + (" [nm per input unit]" if name == "VCM" else " [nm per nm]"))
        am.set_ylabel("Magnitude [dB]" if col == 0 else "")
        ap.set_ylabel("Phase [deg]" if col == 0 else "")
        ap.set_yticks([-180, -90, 0, 90, 180])
    axes[0, 0].legend(loc="lower left")
    axes[0, 1].text(0.5 / p.Ts, 0.05, " Nyquist", transform=axes[0, 1].get_xaxis_transform(), fontsize=8)
    fig.tight_layout()
    return fig, data


def fig_chen_fig05():
    """Fig. 5 of Chen & Tomizuka: magnitude responses of the printed VCM ``Pv(s)`` and micro-actuator
    ``Pm(s)`` (continuous), with their ZOH discretisation at the printed Ts = 0.04 ms (Nyquist
    12.5 kHz). ``Pv`` is drawn with its printed gain (see the chapter's note)."""
    from ..hardware import chen_benchmark as cb

    b = cb.chen_benchmark("printed")
    fc = np.geomspace(10.0, 20000.0, 1500)
    fd = _grid(b.Ts, n=1500)
    hw = _hw()
    data = {"f_c": fc, "f_d": fd, "Pv": evaluate(b.Pv, fc), "Pm": evaluate(b.Pm, fc),
            "Pv_d": hw.frequency_response(b.Pv_d, fd), "Pm_d": hw.frequency_response(b.Pm_d, fd), "Ts": b.Ts}
    use_style()
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(6.8, 5.6))
    for ax, (name, c, d) in zip(axes, [("VCM $P_v$", "Pv", "Pv_d"), ("micro-actuator $P_m$", "Pm", "Pm_d")]):
        plot_mag(ax, fc, data[c], role="true", label="continuous (printed)")
        plot_mag(ax, fd, data[d], role="design", label="ZOH, $T_s$ = 0.04 ms")
        ax.axvline(0.5 / b.Ts, color=COLORS["grey"], ls=":", lw=0.8)
        finish_freq_axis(ax, 10.0, 20000.0)
        ax.set_ylabel("Magnitude [dB]")
        ax.set_title(name)
    axes[0].set_xlabel("")
    axes[1].legend(loc="lower left")
    fig.tight_layout()
    return fig, data


@functools.lru_cache(maxsize=16)
def _population(spread_scale: float, seed: int):
    hw = _hw()
    sp = hw.DEFAULT_SPREAD.scaled(spread_scale) if spread_scale != 1.0 else hw.DEFAULT_SPREAD
    sets = hw.dual_stage_sets(5, seed=seed, spread=sp)
    susp = hw.suspension_population(4, 9, seed=seed, spread=sp)
    return sets, susp


def fig_population(spread_scale: float = 1.0, seed: int = SEED, with_suspensions: bool = True):
    """Product variability: 5 VCM and 5 PZT units of :func:`dual_stage_sets` (ZOH, IEEJ rate) around
    the nominal model, and the 36 PZT suspensions (4 arms × 9) of :func:`suspension_population`
    (continuous rig models), coloured by E-block arm. ``spread_scale`` multiplies every standard
    deviation of the default :class:`Spread`."""
    hw = _hw()
    sets, susp = _population(float(spread_scale), int(seed))
    p = hw.ieej_dual_stage()
    f = _grid(p.Ts, f_min=100.0, n=800)
    fr = hw.frequency_response
    data = {"f": f, "vcm": np.array([fr(u.vcm_d, f) for u in sets]), "pzt": np.array([fr(u.pzt_d, f) for u in sets]),
            "vcm_nominal": fr(p.vcm_d, f), "pzt_nominal": fr(p.pzt_d, f), "spread_scale": spread_scale}
    use_style()
    if with_suspensions:  # the two unit sets side by side, the suspensions below across the width
        fig = plt.figure(figsize=(6.8, 6.4))
        gs = fig.add_gridspec(2, 2)
        axes = [fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1]), fig.add_subplot(gs[1, :])]
    else:
        fig, axes = plt.subplots(1, 2, figsize=(6.8, 3.4))
    for ax, key, title in [(axes[0], "vcm", "5 VCMs (ZOH)"), (axes[1], "pzt", "5 PZTs (ZOH)")]:
        plot_mag(ax, f, data[key], role="population", label="units")
        plot_mag(ax, f, data[key + "_nominal"], role="nominal", lw=1.0, label="nominal")
        finish_freq_axis(ax, 100.0, 0.5 / p.Ts)
        ax.set_ylabel("Magnitude [dB]")
        ax.set_title(title)
    axes[1].set_ylim(-40, 30)
    axes[0].legend(loc="lower left")
    if with_suspensions:
        fs = np.geomspace(100.0, 49000.0, 800)
        H = np.array([evaluate(u, fs) for u in susp])
        data.update(f_susp=fs, susp=H)
        ax = axes[2]
        cols = [COLORS["blue"], COLORS["red"], COLORS["green"], COLORS["orange"]]
        for arm in range(4):
            plot_mag(ax, fs, H[9 * arm:9 * arm + 9], color=cols[arm], lw=0.6, alpha=0.6, label=f"arm {arm + 1}")
        finish_freq_axis(ax, 100.0, 49000.0)
        ax.set_ylabel("Magnitude [dB]")
        ax.set_title("36 PZT suspensions on the LDV rig")
        ax.legend(loc="lower left", fontsize=8, ncol=2)
    fig.tight_layout()
    return fig, data


def fig_disturbances(n: int = 2**18, seed: int = SEED):
    """Disturbance spectra (one-sided PSD, dB re 1 nm²/Hz) with the Welch spectra of seeded time
    series drawn from each (thin lines): at the head — IEEJ fan-induced vibration, IEEJ-like RRO
    (a line spectrum: dots = each harmonic's power divided by the 12.3 Hz Welch bin), audio vibration,
    Bagherieh-shaped run-out R; at the sensor — NSS-rule sensor noise and Bagherieh-shaped N; at
    the VCM input — IEEJ rotational vibration (benchmark input units²/Hz)."""
    hw = _hw()
    Ts = hw.TS_IEEJ
    rng = np.random.default_rng(seed)
    f = _grid(Ts, f_min=10.0, n=3000)
    items = [("fan-induced vibration (IEEJ)", hw.ieej_fan_vibration(), COLORS["blue"], 0),
             ("audio vibration", hw.audio_vibration(), COLORS["orange"], 0),
             ("run-out R (Bagherieh shape)", hw.bagherieh_runout(), COLORS["purple"], 0),
             ("sensor noise (NSS rule)", hw.ieej_sensor_noise(), COLORS["green"], 0),
             ("measurement noise N (Bagherieh shape)", hw.bagherieh_noise(), COLORS["cyan"], 0),
             ("rotational vibration (IEEJ)", hw.ieej_rotational_vibration(), COLORS["red"], 1)]
    data = {"f": f, "psd": {}, "welch": {}, "sigma_model": {}, "sigma_series": {}}
    use_style()
    fig, axes = plt.subplots(2, 1, figsize=(6.8, 7.6), gridspec_kw={"height_ratios": [2.2, 1]})
    for name, d, col, panel in items:
        psd = d.psd(f)
        x = d.sample(n, Ts, rng)
        fw, pw = hw.pes_spectrum(x, Ts, nperseg=4096)
        data["psd"][name], data["welch"][name] = psd, (fw, pw)
        data["sigma_model"][name] = float(np.sqrt(d.variance(Ts)))
        data["sigma_series"][name] = float(np.std(x))
        ax = axes[panel]
        ax.plot(fw[1:], 10 * np.log10(pw[1:]), color=col, lw=0.5, alpha=0.45)
        ax.plot(f, 10 * np.log10(psd), color=col, lw=1.4, label=name)
    rro = hw.ieej_rro()
    x = np.tile(rro.sample(420, Ts, None), n // 420 + 1)[:n]
    data["sigma_series"]["RRO (IEEJ-like)"] = float(np.std(x))
    data["sigma_model"]["RRO (IEEJ-like)"] = float(np.sqrt(rro.variance(Ts)))
    df_w = 1.0 / (4096 * Ts)
    data["rro_lines"] = (rro.harmonics_hz, rro.line_powers() / df_w)
    axes[0].plot(rro.harmonics_hz, 10 * np.log10(rro.line_powers() / df_w), ls="none", marker=".", ms=2.5,
                 color=COLORS["grey"], label=f"RRO lines (IEEJ-like), power per {df_w:.3g} Hz")
    axes[0].set_ylim(-90, 30)
    axes[0].set_title("at the head and at the sensor [nm²/Hz]")
    axes[1].set_title("at the VCM input [unit²/Hz]")
    axes[1].set_ylim(-260, -180)
    for ax in axes:
        finish_freq_axis(ax, 10.0, 0.5 / Ts)
        ax.set_ylabel("PSD [dB]")
        ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return fig, data


@functools.lru_cache(maxsize=1)
def _true_responses():
    """True ZOH responses of the nominal IEEJ VCM and PZT on a dense log grid (cached)."""
    hw = _hw()
    p = hw.ieej_dual_stage()
    f_true = _grid(p.Ts, f_min=10.0, n=2000)
    return f_true, hw.frequency_response(p.vcm_d, f_true), hw.frequency_response(p.pzt_d, f_true)


#: Slider values of the chapter's FRF widget; :func:`frf_widget_cache` measures them all up front.
WIDGET_AVERAGES = (1, 4, 16, 64)
WIDGET_SENSOR_NM = (0.0, 0.79, 2.0, 5.0)


def frf_widget_cache() -> int:
    """Run the rig once for every widget setting (:data:`WIDGET_AVERAGES` x
    :data:`WIDGET_SENSOR_NM`), filling the cache of :func:`measured_frfs` so that the widget
    only redraws. Returns the number of experiments run."""
    for s in WIDGET_SENSOR_NM:
        for n in WIDGET_AVERAGES:
            measured_frfs(n, s, SEED)
    return len(WIDGET_SENSOR_NM) * len(WIDGET_AVERAGES)


def fig_frf_measured(n_avgs: tuple = (N_AVG_LOW, N_AVG_HIGH), sensor_sigma_nm: float | None = None,
                     seed: int = SEED, coherence: bool = True):
    """Rig measurements on :data:`FRF_GRID` against the true ZOH responses: magnitude (top),
    coherence (middle), relative error |Ĝ/G - 1| (bottom) for the VCM (closed loop) and the PZT
    (open loop), with ``n_avgs`` averages; noise = fan vibration + sensor noise."""
    meas = {n: measured_frfs(int(n), sensor_sigma_nm, seed) for n in n_avgs}
    f_true, vcm_true, pzt_true = _true_responses()
    data = {"n_avgs": tuple(n_avgs), "meas": meas, "f_true": f_true, "vcm_true": vcm_true, "pzt_true": pzt_true,
            "errors": {n: frf_errors(*meas[n]) for n in n_avgs}}
    styles = [dict(color=COLORS["orange"], lw=0.9, alpha=0.9), dict(color=COLORS["blue"], lw=1.1)]
    use_style()
    if coherence:
        fig, axes = plt.subplots(3, 2, sharex=True, figsize=(6.8, 7.4),
                                 gridspec_kw={"height_ratios": [3, 1.4, 1.8]})
    else:  # the lighter widget version: magnitude and error only
        fig, ax2 = plt.subplots(2, 2, sharex=True, figsize=(6.8, 5.2), gridspec_kw={"height_ratios": [3, 1.8]})
        axes = np.array([ax2[0], [None, None], ax2[1]], dtype=object)
    for col, key in enumerate(("vcm", "pzt")):
        ax = axes[0, col]
        plot_mag(ax, f_true, data[key + "_true"], role="true", lw=1.6, label="true (ZOH model)")
        for i, n in enumerate(n_avgs):
            frf = meas[n][col]
            st = styles[min(i, 1)]
            plot_mag(ax, frf.freq_hz, frf.response, label=f"measured, {n} avg.", **st)
            if coherence:
                axes[1, col].plot(frf.freq_hz, frf.coherence, **st)
            axes[2, col].plot(frf.freq_hz, db(data["errors"][n][key]), **st)
        ax.set_title("VCM, closed loop (in-drive)" if key == "vcm" else "PZT, open loop")
        ax.set_ylabel("Magnitude [dB]")
        if coherence:
            axes[1, col].set_ylabel("Coherence")
            axes[1, col].set_ylim(0, 1.05)
        axes[2, col].set_ylabel("|Ĝ/G - 1| [dB]")
        axes[2, col].set_ylim(-80, 20)
        col_axes = [a for a in axes[:, col] if a is not None]
        for a in col_axes:
            finish_freq_axis(a, 10.0, 20000.0)
        for a in col_axes[:-1]:
            a.set_xlabel("")
    axes[0, 1].set_ylim(-30, 25)
    axes[0, 0].legend(loc="lower left", fontsize=8)
    if coherence:
        fig.tight_layout()
    else:  # fixed margins: tight_layout costs more than the drawing itself in a widget callback
        fig.subplots_adjust(left=0.11, right=0.98, top=0.94, bottom=0.1, hspace=0.12, wspace=0.34)
    return fig, data


def baseline_cases(n_grid: int = 20000) -> dict:
    """The baseline controller on the nine IEEJ plant cases (the true models), checked on a dense
    log grid of ``n_grid`` points from 1 Hz to 0.99995 Nyquist: margins of the dual-stage loop,
    peak |S| and |T| on the whole band, and the largest closed-loop pole modulus."""
    hw = _hw()
    _, c, _ = baseline()
    f = np.geomspace(1.0, 0.99995 * 0.5 / c.Ts, int(n_grid))
    rows = {}
    for k in hw.IEEJ_CASES:
        p = hw.ieej_dual_stage(k)
        r = c.responses(p, f)
        m = hw.loop_margins(r["L"], f)
        rows[k] = {"margins": m, "s_peak_db": float(np.max(db(r["S"]))), "t_peak_db": float(np.max(db(r["T"]))),
                   "pole_radius": c.loop(p).max_pole_modulus, "label": hw.IEEJ_CASES[k][0]}
    return {"f": f, "cases": rows,
            "worst_gm_db": min(v["margins"].gain_margin_db for v in rows.values()),
            "worst_pm_deg": min(v["margins"].phase_margin_deg for v in rows.values()),
            "worst_s_peak_db": max(v["s_peak_db"] for v in rows.values()),
            "worst_t_peak_db": max(v["t_peak_db"] for v in rows.values()),
            "max_pole_radius": max(v["pole_radius"] for v in rows.values())}


def fig_baseline_loop():
    """Baseline controller on the nominal IEEJ plant, 1 Hz to Nyquist: dual-stage sensitivity |S|
    and the decoupled factors |S_v| (VCM loop alone, the single-stage loop) and |S_m| (PZT loop
    alone), the fan-mode frequencies marked; and the dual-stage open loop |L| = |1/S - 1|."""
    hw = _hw()
    p, c, margins = baseline()
    f = np.geomspace(1.0, 0.9995 * 0.5 / p.Ts, 4000)
    r = c.responses(p, f)
    data = dict(r, margins=margins)
    use_style()
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(6.8, 6.6))
    ax = axes[0]
    plot_mag(ax, f, r["Sv"], role="baseline", label="$S_v$ (VCM loop alone)")
    plot_mag(ax, f, r["Sm"], role="weight", label="$S_m$ (PZT loop alone)")
    plot_mag(ax, f, r["S"], role="design", label="$S$ dual stage")
    for g, fk, _ in hw.IEEJ_FAN_MODES:
        if g >= 2:
            ax.axvline(fk, color=COLORS["grey"], ls=":", lw=0.7)
    ax.axhline(0, color=COLORS["grey"], lw=0.6)
    ax.set_ylim(-80, 15)
    ax.set_title("sensitivity (dotted: strongest fan modes)")
    ax.legend(loc="lower right", fontsize=8)
    ax = axes[1]
    plot_mag(ax, f, r["L"], role="design", label="dual-stage open loop $L = 1/S - 1$")
    z1 = np.exp(-2j * np.pi * f * p.Ts)
    plot_mag(ax, f, r["Pv"] * r["Kv"] * (1.0 + z1 * r["Km"]), role="baseline", label="VCM path")
    plot_mag(ax, f, r["Pm"] * r["Km"], role="weight", label="PZT path")
    ax.axhline(0, color=COLORS["grey"], lw=0.6)
    ax.set_ylim(-60, 140)
    ax.set_title("open loop, 1 Hz to Nyquist")
    ax.legend(loc="upper right", fontsize=8)
    for ax in axes:
        finish_freq_axis(ax, 1.0, 0.5 / p.Ts)
        ax.set_ylabel("Magnitude [dB]")
    axes[0].set_xlabel("")
    fig.tight_layout()
    return fig, data


@functools.lru_cache(maxsize=2)
def _pes_prediction(nperseg: int):
    """Frequency-domain prediction of the baseline PES spectrum on the Welch grid of ``nperseg``
    samples: ``Σ |closed-loop response|² × PSD`` for runout and rotational vibration, the same for
    1 nm (1σ) white sensor noise (to be scaled by σ²), and the RRO lines through ``|S|²`` (a line's
    peak in a Hann-window Welch estimate is its power over the window's noise bandwidth, 1.5 bins)."""
    hw = _hw()
    p, c, _ = baseline()
    loop = c.loop(p)
    fw = np.fft.rfftfreq(nperseg, d=p.Ts)
    fg = fw[1:-1]
    dist = hw.ieej_disturbances()
    pred_dist = (np.abs(loop.response("pes", "runout", fg)) ** 2 * dist["runout"][0].psd(fg)
                 + np.abs(loop.response("pes", "vcm_input", fg)) ** 2 * dist["vcm_input"].psd(fg))
    pred_unit = np.abs(loop.response("pes", "noise", fg)) ** 2 * 2 * p.Ts
    rro = dist["runout"][1]
    fh = rro.harmonics_hz[rro.harmonics_hz < fg[-1]]
    rro_pred = np.abs(loop.sensitivity(fh)) ** 2 * rro.line_powers()[: fh.size] / (1.5 * (fw[1] - fw[0]))
    return fg, pred_dist, pred_unit, fh, rro_pred


def fig_pes(n: int = 2**17, seed: int = SEED, sensor_sigma_nm: float | None = None, revolutions: int = 3):
    """Baseline PES under the IEEJ disturbances (fan vibration + RRO at the head, rotational
    vibration at the VCM input, NSS-rule sensor noise): time trace of the first ``revolutions``
    revolutions (dual stage and single-stage VCM loop) and the Welch spectrum of the dual-stage PES
    with the prediction ``Σ |closed-loop response|² × disturbance PSD`` of the random parts and the
    RRO harmonics through ``|S|²`` (a line's peak in a Hann-window Welch estimate is its power over
    the window's noise bandwidth, 1.5 bins)."""
    hw = _hw()
    p, c, _ = baseline()
    res, cut = baseline_pes(n, seed, sensor_sigma_nm)
    res_s, cut_s = baseline_pes(n, seed, sensor_sigma_nm, "siso")
    pes, pes_s = res.pes[cut:], res_s.pes[cut_s:]
    fw, pw = hw.pes_spectrum(pes, p.Ts, nperseg=8192)
    fg, pred_dist, pred_unit_noise, fh, rro_pred = _pes_prediction(8192)
    sigma = res.meta["sensor_sigma_nm"]
    pred = pred_dist + sigma**2 * pred_unit_noise
    k = revolutions * 420
    data = {"rro_f": fh, "rro_pred": rro_pred, "t": np.arange(k) * p.Ts, "pes": pes, "pes_single": pes_s, "f": fw, "psd": pw, "f_pred": fg,
            "psd_pred": pred, "three_sigma": hw.three_sigma(pes), "three_sigma_single": hw.three_sigma(pes_s),
            "pzt_stroke_3sigma": hw.three_sigma(res.y_pzt[cut:]), "pzt_stroke_max": float(np.max(np.abs(res.y_pzt[cut:])))}
    use_style()
    fig, axes = plt.subplots(2, 1, figsize=(6.8, 6.6))
    ax = axes[0]
    ax.plot(data["t"] * 1e3, pes_s[:k], color=COLORS["grey"], lw=0.7,
            label=f"single stage (VCM), 3σ = {data['three_sigma_single']:.3g} nm")
    ax.plot(data["t"] * 1e3, pes[:k], color=COLORS["blue"], lw=0.8,
            label=f"dual stage, 3σ = {data['three_sigma']:.3g} nm")
    ax.set_xlabel("Time [ms]")
    ax.set_ylabel("PES [nm]")
    ax.set_title(f"position error, first {revolutions} revolutions")
    ax.legend(loc="lower left", fontsize=8)
    ax = axes[1]
    # the Welch estimate is light and below; the prediction is drawn solid on top, so that it stays
    # visible where the dense bins of a log axis merge into a band (above about 5 kHz)
    ax.plot(fw[1:], 10 * np.log10(pw[1:]), color=COLORS["blue"], lw=0.5, alpha=0.45,
            label="simulated PES (Welch)")
    ax.plot(fg, 10 * np.log10(pred), color=COLORS["red"], lw=1.3, zorder=4, label="Σ |closed loop|² × PSD")
    ax.plot(fh, 10 * np.log10(rro_pred), ls="none", marker=".", ms=3, color=COLORS["orange"], zorder=5,
            label="RRO lines × |S|²")
    finish_freq_axis(ax, 10.0, 0.5 / p.Ts)
    ax.set_ylabel("PSD [dB re nm²/Hz]")
    ax.set_ylim(-70, 10)
    ax.set_title("PES spectrum, dual stage")
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return fig, data


# --------------------------------------------------------------------------------------------
def reproduce(out_dir: Path):
    """Draw and save every figure of the chapter; return the metrics (``PartResult``)."""
    from ..reproduce import Metric, PartResult, save_figure

    out_dir = Path(out_dir)
    ids = []
    for fn, fid in [(fig_actuators, "actuators"), (fig_chen_fig05, "chen_fig05"), (fig_population, "population"),
                    (fig_disturbances, "disturbances")]:
        fig, _ = fn()
        ids.append(save_figure(fig, out_dir, fid))
    fig, frf = fig_frf_measured()
    ids.append(save_figure(fig, out_dir, "frf_measured"))
    fig, loopd = fig_baseline_loop()
    ids.append(save_figure(fig, out_dir, "baseline_loop"))
    fig, pes = fig_pes()
    ids.append(save_figure(fig, out_dir, "pes"))
    from ..hardware import levels as lv

    cases = baseline_cases()
    res0, cut0 = baseline_pes(sensor_sigma_nm=0.0)
    bench_pes = _hw().three_sigma(res0.pes[cut0:])
    e1, e16 = frf["errors"][N_AVG_LOW], frf["errors"][N_AVG_HIGH]
    v16 = frf["meas"][N_AVG_HIGH][0]
    t0 = time.perf_counter()
    measured_frfs.__wrapped__(N_AVG_HIGH, None, SEED + 1)
    t_rig = time.perf_counter() - t0
    sps, order = sim_speed()
    m = frf["errors"]
    md = loopd["margins"]["dual"]
    grid_note = (f"median over the {FRF_GRID.size} lines of the VCM (closed loop) and PZT (open loop) "
                 f"on the 10 Hz-19 kHz grid, fan vibration + sensor noise, seed {SEED}")
    metrics = {
        "frf_rel_error_avg1": Metric(e1["median"], note=f"{N_AVG_LOW} average; " + grid_note),
        "frf_rel_error_avg16": Metric(e16["median"], note=f"{N_AVG_HIGH} averages; " + grid_note),
        "frf_error_ratio_avg1_over_avg16": Metric(e1["median"] / e16["median"],
                                                  note="expected sqrt(16) = 4 for noise-limited errors"),
        "frf_rel_error_avg16_vcm": Metric(m[N_AVG_HIGH]["median_vcm"], note="VCM alone"),
        "frf_rel_error_avg16_pzt": Metric(m[N_AVG_HIGH]["median_pzt"], note="PZT alone"),
        "rig_seconds_vcm_pzt_16avg": Metric(t_rig, unit="s",
                                            note=f"both actuators, {v16.meta['samples']} samples each"),
        "sim_samples_per_second": Metric(sps, unit="samples/s",
                                         note=f"order-{order} SISO loop, 1e6 samples, best of 3 (issue: >= 1e6)"),
        "baseline_pes_3sigma_nm": Metric(bench_pes, paper=lv.IEEJ_EXAMPLE_PES_NM, unit="nm",
                                         note="dual stage, nominal plant, the benchmark's setting (IEEJ "
                                              "disturbances, no sensor noise); paper value: the IEEJ "
                                              "benchmark's example controllers"),
        "baseline_pes_3sigma_with_sensor_noise_nm": Metric(pes["three_sigma"], unit="nm",
                                                           note="same, plus the NSS-rule sensor noise"),
        "baseline_worst_gm_db_9_cases": Metric(cases["worst_gm_db"], unit="dB",
                                               note="dual-stage loop, 9 IEEJ cases, 1 Hz-Nyquist, 20000 points"),
        "baseline_worst_pm_deg_9_cases": Metric(cases["worst_pm_deg"], unit="deg", note="same grid"),
        "baseline_worst_s_peak_db_9_cases": Metric(cases["worst_s_peak_db"], unit="dB", note="same grid"),
        "baseline_worst_t_peak_db_9_cases": Metric(cases["worst_t_peak_db"], unit="dB", note="same grid"),
        "baseline_max_cl_pole_radius_9_cases": Metric(cases["max_pole_radius"],
                                                      note="closed-loop eigenvalues, 9 IEEJ cases"),
        "baseline_pes_3sigma_single_stage_nm": Metric(pes["three_sigma_single"], unit="nm",
                                                      note="same disturbances, PZT off"),
        "baseline_pzt_stroke_max_nm": Metric(pes["pzt_stroke_max"], unit="nm", note="benchmark limit 50 nm"),
        "baseline_crossover_hz": Metric(md.crossover_hz, unit="Hz",
                                        note="highest gain crossover of L; IEEJ example: about 2.8-3 kHz"),
        "baseline_phase_margin_deg": Metric(md.phase_margin_deg, unit="deg"),
        "baseline_gain_margin_db": Metric(md.gain_margin_db, unit="dB"),
        "baseline_peak_sensitivity_db": Metric(md.peak_sensitivity_db, unit="dB"),
    }
    return PartResult(figures=ids, metrics=metrics)



