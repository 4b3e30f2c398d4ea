"""Figures of Chen & Tomizuka (2016): reduced-complexity Youla parameterisation for DISO systems.

One function per paper figure, each returning ``(fig, data)`` (``data`` a dict of the plotted
arrays and the numbers the book prints):

* :func:`fig01` - :func:`fig04` — block diagrams drawn in code (Figs. 1-3) and the general loop
  shape (Fig. 4, drawn from the benchmark's own ``L``);
* :func:`fig05` — ``Pv``, ``Pm``; :func:`fig06` — ``P1 = Pv Nv``, ``P2 = Pm Nm`` and ``P1hat``,
  ``P2hat``; :func:`fig07` — ``S1o``, ``S2o``, ``S1o S2o`` and ``S0``;
* :func:`fig08` (three narrow bands), :func:`fig09` (two wide bands, S and open loops),
  :func:`fig10` (PES spectra under audio vibration), :func:`fig11` (against peak filters);
* :func:`fig12` (repetitive Q: PES trace and spectrum), :func:`fig13` (``|1 - z^-m Q|``),
  :func:`table1` (normalised 3 sigma);
* :func:`fig_thm3` — beyond the printed figures: Theorem 3 with stated weights;
* :func:`model_checks` — the cross-checks of the printed models.

:func:`reproduce` draws and saves them all and returns the metrics.

Models: :func:`hddlib.hardware.chen_benchmark.chen_benchmark` with ``vcm_gain="matched"`` (the
printed ``Pv`` is 3.55e8 times larger than ``P1hat``; see :func:`model_checks`). Disturbances:
:mod:`hddlib.hardware.disturbances` (the paper's records are not public). Time-domain PES:
:class:`hddlib.hardware.servo.ServoLoop` with the Youla add-on. Expensive objects are cached per
process (``functools.lru_cache``); the widget helpers (``*_curves``) only combine cached frequency
responses and run in milliseconds.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import control
import numpy as np

from .. import youla as yk
from ..frequency import db, evaluate
from ..hardware import disturbances as dist
from ..hardware import servo
from ..hardware.chen_benchmark import ChenBenchmark, chen_benchmark, vcm_gain_mismatch
from ..plotting import COLORS, ROLE, bode_axes, finish_freq_axis, mag_axes, plot_mag, plot_phase, use_style
from ..reduction import balanced_truncation, ssbal
from .diagrams import Diagram

__all__ = [
    "TS", "SEED", "F_MIN", "F_MAX", "FIG8_CENTRES", "FIG8_ALPHA", "FIG9_CENTRES", "FIG9_ALPHA",
    "FIG11_CENTRES", "FIG11_ALPHA", "FIG11_GAP_HZ", "NYQUIST", "matched_gain", "PEAK_SENS_LIMIT_DB", "RC_N", "RC_M", "RC_ALPHA_N", "RC_Q", "NRRO_SIGMA_NM",
    "NRRO_CORNER_HZ", "W1_SPEC", "W2_SPEC", "Chapter", "chapter", "model_checks", "band_curves",
    "addon_stable", "peak_filter_design", "peak_curves", "rc_curves", "rc_pes_analytic", "audio_pes_curves", "theorem3_curves", "theorem3_exact",
    "THM3_KINDS", "weight", "simulate_audio", "simulate_rro", "fig01", "fig02", "fig03", "fig04", "fig05",
    "fig06", "fig07", "fig_lhat", "fig08", "fig09", "fig10", "fig11", "fig12", "fig13", "table1", "fig_thm3",
    "reproduce",
]

#: Sampling time of the benchmark (0.04 ms).
TS = 4e-5
#: Seed of every random disturbance record of the chapter.
SEED = 2016
#: Nyquist frequency of the benchmark, Hz.
NYQUIST = 0.5 / TS
#: Band of every frequency-domain result: from 1 Hz to 1 Hz below Nyquist (12.5 kHz).
F_MIN, F_MAX = 1.0, NYQUIST - 1.0
#: Fig. 8: three narrow bands (centres not printed in the paper: chosen close together near 1 kHz).
FIG8_CENTRES = (900.0, 1000.0, 1100.0)
FIG8_ALPHA = 0.995
#: Fig. 9/10: two wide bands at the audio-vibration peaks named in the paper (1000 and 2300 Hz);
#: alpha = 0.9 is the best 3-sigma of a scan over 0.7..0.97 (see the book).
FIG9_CENTRES = (1000.0, 2300.0)
FIG9_ALPHA = 0.9
#: Fig. 11: six wide bands (centres not printed; chosen over the audio-vibration range).
FIG11_CENTRES = (800.0, 1000.0, 1200.0, 2000.0, 2300.0, 2600.0)
FIG11_ALPHA = 0.98
#: Fig. 11: the gap between the two groups of bands, Hz.
FIG11_GAP_HZ = (1300.0, 1900.0)
#: Fig. 11: admissible rise of the sensitivity peak for the peak-filter design, dB.
PEAK_SENS_LIMIT_DB = 3.0
#: Section VI repetitive Q: period N, delay m, alpha^N, zero-phase q (n_q = 1; q not printed).
RC_N, RC_M, RC_ALPHA_N = 310, 2, 0.99
RC_Q = (0.25, 0.5, 0.25)
#: ASSUMED non-repeatable runout in the RRO experiment (broadband, 1/f above the corner).
NRRO_SIGMA_NM, NRRO_CORNER_HZ = 1.5, 100.0
#: Theorem 3 weights ``(low, high, corner_hz)`` of :func:`hddlib.youla.multiplicative_weight`:
#: 10 % gain uncertainty at low frequency (the NSS benchmark's +-10 % loop-gain spread) rising to
#: 100 % above the corner (resonance-frequency spreads of +-2..15 % make the relative error of a
#: lightly damped mode reach 100 %); corner 5 kHz for the VCM (first notched mode 6.6 kHz) and 8 kHz
#: for the MA (modes 6.6, 7.3, 9.6 kHz and the Nyquist-near dynamics).
W1_SPEC = (0.1, 1.0, 5000.0)
W2_SPEC = (0.1, 1.0, 8000.0)


# ============================================================================ cached chapter data
@dataclass(frozen=True)
class Chapter:
    """Everything the chapter's figures share (built once per process by :func:`chapter`)."""

    bench: ChenBenchmark
    printed: ChenBenchmark
    fac: yk.InverseFactorization  # m = 1, Lhat from balanced truncation of L (order 4)
    fac_printed: yk.InverseFactorization  # the printed Lhat = z^-1 Lm
    f: np.ndarray  # log grid for plots
    fl: np.ndarray  # linear grid for PSD integrals
    R: dict  # frequency responses on f
    RL: dict  # frequency responses on fl


def _responses(b: ChenBenchmark, fac, facp, f):
    R = {k: evaluate(getattr(b, k), f) for k in ("P1", "P2", "C1", "C2", "Cv", "P1hat", "P2hat", "L", "Lhat")}
    R["N"] = evaluate(fac.N, f)
    R["D"] = evaluate(fac.D, f)
    R["Lhat_bt"] = evaluate(fac.Lhat, f)
    R["Dp"] = evaluate(facp.D, f)
    R["S0"] = 1 / (1 + R["L"])
    R["S1o"] = 1 / (1 + R["P1"] * R["Cv"])
    R["S2o"] = 1 / (1 + R["P2"] * R["C2"])
    R["zinv"] = np.exp(-2j * np.pi * f * TS)
    return R


@functools.lru_cache(maxsize=1)
def chapter() -> Chapter:
    """The benchmark (VCM gain matched), its factorisations and cached frequency responses."""
    b = chen_benchmark("matched")
    p = chen_benchmark("printed")
    fac = yk.inverse_factorization(b.L, 4)
    facp = yk.inverse_factorization(Lhat=b.Lhat)
    f = np.geomspace(F_MIN, F_MAX, 1200)
    fl = np.linspace(1.0, F_MAX, 12499)
    return Chapter(b, p, fac, facp, f, fl, _responses(b, fac, facp, f), _responses(b, fac, facp, fl))


def _no_minor_labels(ax):
    from matplotlib.ticker import NullFormatter

    ax.xaxis.set_minor_formatter(NullFormatter())


def _hz_ticks(ax, lo, hi):
    """Plain-number ticks in Hz on a zoomed log axis (1-2-5 steps inside ``[lo, hi]``)."""
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    t = [m * 10.0**e for e in range(0, 5) for m in (1, 1.5, 2, 3, 5, 7)]
    t = [x for x in t if lo <= x <= hi]
    ax.xaxis.set_major_locator(FixedLocator(t))
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())


def _z(R, m):
    return R["zinv"] ** m


# ============================================================================ model checks
@functools.lru_cache(maxsize=1)
def model_checks() -> dict:
    """Cross-checks of the printed models (issue item 2), all computed from the printed data.

    Returns a dict: low-frequency gain ratios ``|P1/P1hat|``, ``|P2/P2hat|`` (at 10 Hz, printed
    and matched VCM gain), the VCM gain factor, the baseline closed-loop spectral radius (printed
    and matched), the order of ``L``, HSVs, the balanced-truncation ``Lhat`` and its distance to the
    printed one, ``max |dB(S0) - dB(S1o S2o)|``, notch depths of ``Nv``, ``Nm``.
    """
    ch = chapter()
    b, p = ch.bench, ch.printed
    f10 = np.array([10.0])
    out: dict = {}
    out["vcm_gain_factor"] = vcm_gain_mismatch()
    out["p1_over_p1hat_printed"] = float(np.abs(evaluate(p.P1, f10) / evaluate(p.P1hat, f10))[0])
    out["p1_over_p1hat_matched"] = float(np.abs(evaluate(b.P1, f10) / evaluate(b.P1hat, f10))[0])
    out["p2_over_p2hat"] = float(np.abs(evaluate(b.P2, f10) / evaluate(b.P2hat, f10))[0])
    band = (ch.f >= 10) & (ch.f <= 1000)
    out["p1_phase_diff_max_deg_below_1k"] = float(np.max(np.abs(np.angle(ch.R["P1"][band] / ch.R["P1hat"][band], deg=True))))
    one = control.ss([], [], [], [[1.0]], TS)
    for name, bb in (("printed", p), ("matched", b)):
        cl = control.feedback(one, bb.L)
        out[f"baseline_rho_{name}"] = float(np.max(np.abs(np.linalg.eigvals(np.asarray(cl.A)))))
    out["l_order"] = int(b.L.nstates)
    # minimal order from the Hankel singular values (a zero HSV is an uncontrollable or unobservable
    # state); python-control's minreal depends on its tolerance here
    out["hsv"] = ch.fac.hsv
    out["l_order_minimal"] = int(control.minreal(b.L, tol=1e-9, verbose=False).nstates)
    out["l_order_numerical"] = int(np.sum(ch.fac.hsv > 1e-12 * ch.fac.hsv[0]))
    out["hsv_rel"] = ch.fac.hsv / ch.fac.hsv[0]
    Lr, _ = balanced_truncation(b.L, out["l_order_numerical"])
    fz = np.linspace(1.0, F_MAX, 20000)
    out["l_numerical_rel_err"] = float(np.max(np.abs(evaluate(Lr, fz) / evaluate(b.L, fz) - 1)))
    pc1 = np.atleast_1d(control.poles(b.C1))
    pc2 = np.atleast_1d(control.poles(b.C2))
    out["shared_controller_poles"] = np.array([p for p in pc2 if np.min(np.abs(pc1 - p)) < 1e-9])
    out["lhat_order"] = int(ch.fac.Lhat.nstates)
    out["bt_bound"] = float(2 * ch.fac.hsv[4:].sum())
    fine = np.linspace(1.0, F_MAX, 20000)
    L = evaluate(b.L, fine)
    out["err_bt"] = float(np.max(np.abs(L - evaluate(ch.fac.Lhat, fine))))
    out["err_printed"] = float(np.max(np.abs(L - evaluate(b.Lhat, fine))))
    mdc, _ = balanced_truncation(b.L, 4, method="matchdc")
    out["err_matchdc"] = float(np.max(np.abs(L - evaluate(mdc, fine))))
    out["poles_bt"] = np.sort_complex(control.poles(ch.fac.Lhat))
    out["zeros_bt"] = np.sort_complex(control.zeros(ch.fac.Lhat))
    out["poles_printed"] = np.sort_complex(control.poles(b.Lhat))
    out["zeros_printed"] = np.sort_complex(control.zeros(b.Lhat))
    out["poles_matchdc"] = np.sort_complex(control.poles(mdc))
    out["zeros_matchdc"] = np.sort_complex(control.zeros(mdc))
    out["d_matchdc"] = float(np.asarray(mdc.D)[0, 0])
    Lm_bt = evaluate(ch.fac.Lm, ch.f)
    Lm_p = evaluate(b.Lm, ch.f)
    out["lm_bt_vs_printed_max_db"] = float(np.max(np.abs(db(Lm_bt) - db(Lm_p))))
    zl = np.atleast_1d(control.zeros(b.L))
    out["l_max_zero_modulus"] = float(np.max(np.abs(zl)))
    S0, S12 = ch.R["S0"], ch.R["S1o"] * ch.R["S2o"]
    out["s0_vs_s1s2_max_db"] = float(np.max(np.abs(db(S0) - db(S12))))
    out["s0_vs_s1s2_fmax_hz"] = float(ch.f[np.argmax(np.abs(db(S0) - db(S12)))])
    # notch depth: |Nv| and |Nm| at their zero frequencies (the design frequencies)
    depths = {}
    for nm, N in (("Nv", b.Nv), ("Nm", b.Nm)):
        zz = np.atleast_1d(control.zeros(N))
        fz = np.unique(np.round(np.abs(np.angle(zz)) / (2 * np.pi * TS), 1))
        fz = fz[(fz > 0) & (fz < 0.5 / TS)]
        depths[nm] = {float(fzi): float(db(evaluate(N, [fzi]))[0]) for fzi in fz}
    out["notch_depth_db"] = depths
    # baseline loop numbers
    Lf = ch.RL["L"]
    i = np.argmin(np.abs(np.abs(Lf) - 1) + (ch.fl < 200) * 1e3)
    out["crossover_hz"] = float(ch.fl[i])
    out["phase_margin_deg"] = float(180.0 + np.degrees(np.angle(Lf[i])))
    out["s0_peak_db"] = float(np.max(db(ch.RL["S0"])))
    out["modulus_margin"] = float(1.0 / np.max(np.abs(ch.RL["S0"])))
    return out


# ============================================================================ diagrams
def fig01():
    """Fig. 1: general DISO loop, SIDO controller ``[C1; C2]`` and plant ``[P1, P2]``."""
    d = Diagram()
    fig, ax = d.fig, d.ax
    d.junction(1.2, 2.0)
    ax.text(0.95, 2.2, "−", fontsize=12)
    d.wire([(0.2, 2.0), (1.08, 2.0)], "r = 0", (0.45, 2.05))
    d.wire([(1.32, 2.0), (2.2, 2.0)], "e", (1.75, 2.05))
    d.wire([(2.2, 2.0), (2.2, 3.0), (3.0, 3.0)])
    d.wire([(2.2, 2.0), (2.2, 1.0), (3.0, 1.0)])
    d.box(3.6, 3.0, 1.2, 0.7, "$C_1$")
    d.box(3.6, 1.0, 1.2, 0.7, "$C_2$")
    d.wire([(4.2, 3.0), (5.4, 3.0)], "$u_1$", (4.8, 3.05))
    d.wire([(4.2, 1.0), (5.4, 1.0)], "$u_2$", (4.8, 1.05))
    d.box(6.0, 3.0, 1.2, 0.7, "$P_1$ (VCM)")
    d.box(6.0, 1.0, 1.2, 0.7, "$P_2$ (MA)")
    d.junction(7.6, 2.0)
    d.wire([(6.6, 3.0), (7.6, 3.0), (7.6, 2.12)])
    d.wire([(6.6, 1.0), (7.6, 1.0), (7.6, 1.88)])
    d.junction(8.3, 2.0)
    d.wire([(8.3, 3.0), (8.3, 2.12)], "d", (8.45, 2.7))
    d.wire([(7.72, 2.0), (8.18, 2.0)])
    d.wire([(8.42, 2.0), (9.6, 2.0)], "y", (9.2, 2.05))
    d.wire([(8.9, 2.0), (8.9, 0.25), (1.2, 0.25), (1.2, 1.88)])
    ax.text(3.6, 3.7, "SIDO controller C", ha="center", fontsize=9)
    ax.text(6.0, 3.7, "DISO plant P", ha="center", fontsize=9)
    ax.set_title("Fig. 1: DISO feedback loop (drawn after Chen & Tomizuka)")
    return fig, {}


def fig02():
    """Fig. 2: the SISO viewpoint, fictitious plant ``L = P1 C1 + P2 C2`` with unit feedback."""
    d = Diagram(h=2.4, ylim=(0, 3))
    fig, ax = d.fig, d.ax
    d.junction(1.5, 1.7)
    ax.text(1.25, 1.9, "−", fontsize=12)
    d.wire([(0.3, 1.7), (1.38, 1.7)], "r = 0", (0.7, 1.75))
    d.box(3.0, 1.7, 1.0, 0.7, "1")
    d.wire([(1.62, 1.7), (2.5, 1.7)], "e", (2.0, 1.75))
    d.box(5.5, 1.7, 2.6, 0.8, "$L = P_1C_1 + P_2C_2$")
    d.wire([(3.5, 1.7), (4.2, 1.7)])
    d.wire([(6.8, 1.7), (9.0, 1.7)], "y", (8.2, 1.75))
    d.wire([(8.5, 1.7), (8.5, 0.5), (1.5, 0.5), (1.5, 1.58)])
    ax.set_title("Fig. 2: SISO viewpoint of the DISO loop (identity controller)")
    return fig, {}


def fig03():
    """Fig. 3: the add-on Youla box around the identity controller: ``u = e + Q (D e + N u)``."""
    d = Diagram(h=3.6, ylim=(0, 4.4))
    fig, ax = d.fig, d.ax
    d.junction(1.0, 3.2)
    ax.text(0.75, 3.4, "−", fontsize=12)
    d.wire([(0.1, 3.2), (0.88, 3.2)], "r = 0", (0.4, 3.25))
    d.wire([(1.12, 3.2), (3.88, 3.2)], "e", (1.6, 3.25))
    d.junction(4.0, 3.2)
    d.wire([(4.12, 3.2), (7.2, 3.2)], "u", (6.3, 3.25))
    d.box(8.0, 3.2, 1.6, 0.7, "$[C_1; C_2]$,\n$[P_1, P_2]$")
    d.wire([(8.8, 3.2), (9.8, 3.2)], "y", (9.4, 3.25))
    d.wire([(9.5, 3.2), (9.5, 0.15), (1.0, 0.15), (1.0, 3.08)])
    d.box(2.5, 1.9, 1.0, 0.6, "$D$")
    d.box(5.6, 1.9, 1.0, 0.6, "$N$")
    d.wire([(2.0, 3.2), (2.0, 2.5), (2.5, 2.5), (2.5, 2.2)])
    d.wire([(6.8, 3.2), (6.8, 2.5), (5.6, 2.5), (5.6, 2.2)])
    d.junction(4.0, 1.0)
    d.wire([(2.5, 1.6), (2.5, 1.0), (3.88, 1.0)])
    d.wire([(5.6, 1.6), (5.6, 1.0), (4.12, 1.0)])
    d.box(4.0, 2.05, 0.8, 0.55, "$Q$")
    d.wire([(4.0, 1.12), (4.0, 1.77)])
    d.wire([(4.0, 2.33), (4.0, 3.08)])
    import matplotlib.patches as mp

    ax.add_patch(mp.Rectangle((1.7, 0.55), 5.5, 2.95, fill=False, ls="--", lw=1.0, ec=COLORS["blue"]))
    ax.text(6.9, 0.65, "add-on, on/off", color=COLORS["blue"], fontsize=9, ha="right")
    ax.set_title("Fig. 3: reduced-complexity Youla add-on, C~ = (1 + DQ)/(1 − NQ) (Eq. 8)")
    return fig, {}


def fig04():
    """Fig. 4: general loop shape; drawn from the benchmark's own ``|L|`` with its regions marked."""
    ch = chapter()
    fig, ax = mag_axes("Fig. 4: loop shape |L| of the baseline design (benchmark)")
    plot_mag(ax, ch.f, ch.R["L"], role="design", label="|L| = |P1 C1 + P2 C2|")
    ax.axhline(0, color="black", lw=0.8)
    mc = model_checks()
    ax.axvline(mc["crossover_hz"], color=COLORS["grey"], ls=":", lw=1)
    ax.text(30, 25, "high gain:\ndisturbance rejection", fontsize=9)
    ax.text(mc["crossover_hz"] * 1.1, 10, f"crossover\n≈ {mc['crossover_hz']:.0f} Hz", fontsize=9)
    ax.text(3900, 30, "roll-off:\nrobustness", fontsize=9)
    finish_freq_axis(ax, F_MIN, NYQUIST)
    ax.set_ylim(-20, 55)
    ax.legend(loc="lower left")
    return fig, {"f": ch.f, "L": ch.R["L"], "crossover_hz": mc["crossover_hz"]}


def fig_lhat():
    """Beyond the printed figures: ``|L|`` (22 states), our balanced truncation ``Lhat`` (4 states)
    and the printed ``Lhat = z^-1 Lm`` (top), and their relative errors ``|Lhat/L - 1|`` (bottom)."""
    import matplotlib.pyplot as plt

    ch = chapter()
    R = ch.R
    use_style()
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(7.0, 5.6))
    plot_mag(a1, ch.f, R["L"], role="true", lw=2.0, label=f"L ({ch.bench.L.nstates} states)")
    plot_mag(a1, ch.f, R["Lhat_bt"], role="design", ls="--", label="L̂, balanced truncation (4 states)")
    plot_mag(a1, ch.f, R["Lhat"], role="paper", label="L̂ printed (z⁻¹ Lm)")
    a1.set_ylabel("Magnitude [dB]")
    a1.legend(loc="lower left")
    a1.set_title("Nominal loop L̂ for the inverse factorisation (Eqs. 12-13)")
    plot_mag(a2, ch.f, R["Lhat_bt"] / R["L"] - 1, role="design", label="|L̂/L − 1|, balanced truncation")
    plot_mag(a2, ch.f, R["Lhat"] / R["L"] - 1, role="paper", label="|L̂/L − 1|, printed")
    a2.set_ylabel("Relative error [dB]")
    a2.set_ylim(-60, 10)
    a2.legend(loc="upper left")
    finish_freq_axis(a2, F_MIN, NYQUIST)
    a1.set_xscale("log")
    return fig, {"f": ch.f}


# ============================================================================ Figs. 5-7
@functools.lru_cache(maxsize=1)
def _fig05_data():
    ch = chapter()
    return evaluate(ch.printed.Pv, ch.f), evaluate(ch.bench.Pv, ch.f), evaluate(ch.bench.Pm, ch.f)


def fig05(show_matched: bool = True):
    """Fig. 5: continuous plant responses ``Pv(s)``, ``Pm(s)`` as printed (and ``Pv`` scaled by the
    VCM gain factor of :func:`model_checks`)."""
    ch = chapter()
    f = ch.f
    Pv_p, Pv_m, Pm = _fig05_data()
    fig, (am, ap) = bode_axes("Fig. 5: plant frequency responses (continuous)")
    plot_mag(am, f, Pv_p, role="true", label="Pv as printed")
    plot_phase(ap, f, Pv_p, role="true")
    if show_matched:
        plot_mag(am, f, Pv_m, role="design", label=f"Pv × {ch.bench.vcm_gain_scale:.3g} (matched to P̂1)")
        plot_phase(ap, f, Pv_m, role="design", ls="--")
    plot_mag(am, f, Pm, role="nominal", label="Pm")
    plot_phase(ap, f, Pm, role="nominal")
    am.legend(loc="lower left")
    finish_freq_axis(ap, F_MIN, NYQUIST)
    return fig, {"f": f, "Pv_printed": Pv_p, "Pv_matched": Pv_m, "Pm": Pm}


def fig06():
    """Fig. 6: notch-compensated plants ``P1 = Pv Nv`` (matched gain), ``P2 = Pm Nm`` and the
    printed nominal models ``P1hat``, ``P2hat``."""
    ch = chapter()
    f, R = ch.f, ch.R
    fig, (am, ap) = bode_axes("Fig. 6: P1, P2 and their nominal models")
    plot_mag(am, f, R["P1"], role="true", label="P1 = Pv Nv (VCM gain matched)")
    plot_mag(am, f, R["P1hat"], role="nominal", ls="--", label="P̂1 (printed)")
    plot_mag(am, f, R["P2"], color=COLORS["blue"], label="P2 = Pm Nm")
    plot_mag(am, f, R["P2hat"], color=COLORS["orange"], ls="--", label="P̂2 = 0.3675 z⁻¹ (printed)")
    plot_phase(ap, f, R["P1"], role="true")
    plot_phase(ap, f, R["P1hat"], role="nominal", ls="--")
    plot_phase(ap, f, R["P2"], color=COLORS["blue"])
    plot_phase(ap, f, R["P2hat"], color=COLORS["orange"], ls="--")
    am.legend(loc="lower left")
    finish_freq_axis(ap, F_MIN, NYQUIST)
    return fig, {"f": f, **{k: R[k] for k in ("P1", "P1hat", "P2", "P2hat")}}


def fig07(p2_gain_error: float = 0.0, p1_gain_error: float = 0.0):
    """Fig. 7: decoupled sensitivities ``S1o = 1/(1+P1 Cv)``, ``S2o = 1/(1+P2 C2)``, their product
    and the true ``S0 = 1/(1+L)``. ``p2_gain_error`` and ``p1_gain_error`` (widget) scale the MA and
    VCM gains by ``1 + error`` while ``P2hat`` stays printed, to show what the decoupling depends
    on. ``data["rho"]`` is the spectral radius of the baseline closed loop with those gains."""
    ch = chapter()
    f, R = ch.f, ch.R
    b = ch.bench
    P1 = R["P1"] * (1 + p1_gain_error)
    P2 = R["P2"] * (1 + p2_gain_error)
    L = P1 * R["C1"] + P2 * R["C2"]
    S0 = 1 / (1 + L)
    S1, S2 = 1 / (1 + P1 * R["Cv"]), 1 / (1 + P2 * R["C2"])
    Ls = yk.loop_transfer((1 + p1_gain_error) * control.ss(b.P1), (1 + p2_gain_error) * control.ss(b.P2),
                          b.C1, b.C2)
    one = control.ss([], [], [], [[1.0]], TS)
    rho = float(np.max(np.abs(np.linalg.eigvals(np.asarray(control.feedback(one, Ls).A)))))
    fig, ax = mag_axes("Fig. 7: decoupled-sensitivity design")
    plot_mag(ax, f, S1, color=COLORS["blue"], label="S1o = 1/(1 + P1 Cv)")
    plot_mag(ax, f, S2, color=COLORS["green"], label="S2o = 1/(1 + P2 C2)")
    plot_mag(ax, f, S1 * S2, role="baseline", label="S1o S2o")
    plot_mag(ax, f, S0, role="nominal", lw=1.0, label="S0 = 1/(1 + L)")
    finish_freq_axis(ax, F_MIN, NYQUIST)
    ax.set_ylim(-80, 20)
    ax.legend(loc="lower right")
    gap = float(np.max(np.abs(db(S0) - db(S1 * S2))))
    return fig, {"f": f, "S1o": S1, "S2o": S2, "S0": S0, "max_gap_db": gap, "rho": rho}


# ============================================================================ band designs
def addon_stable(Q, fac=None) -> float:
    """Spectral radius of the true closed loop (benchmark ``L``) with the add-on ``Q``."""
    ch = chapter()
    fac = fac or ch.fac
    cl = yk.addon_closed_loop(ch.bench.L, fac.N, fac.D, Q)
    return float(np.max(np.abs(np.linalg.eigvals(np.asarray(cl.A)))))


def _with_points(ch, extra):
    extra = extra[(extra > ch.f[0]) & (extra < ch.f[-1])]
    extra = np.setdiff1d(extra, ch.f)
    if extra.size == 0:
        return ch.R, ch.f
    Rx = {k: np.asarray(evaluate(getattr(ch.bench, k), extra)) for k in ("L",)}
    Rx["D"] = evaluate(ch.fac.D, extra)
    Rx["Dp"] = evaluate(ch.fac_printed.D, extra)
    Rx["S0"] = 1 / (1 + Rx["L"])
    Rx["zinv"] = np.exp(-2j * np.pi * extra * TS)
    f = np.concatenate([ch.f, extra])
    order = np.argsort(f)
    R = {k: np.concatenate([ch.R[k], Rx[k]])[order] for k in Rx}
    return R, f[order]


def band_curves(centres, alpha, grid: str = "log", lhat: str = "bt", gain: float = 1.0) -> dict:
    """Widget helper (milliseconds): for the band ``Q`` of Eq. 21 (times ``gain``), the true
    sensitivity ``S`` (exact formula, any mismatch), the Eq. 14 approximation ``S0 (1 - z^-1 Q)``,
    ``Q`` and the open loop ``L C~``, on the cached log (``grid="log"``) or linear grid.
    ``lhat="printed"`` uses the printed ``Lhat`` for ``D``. ``gain = k < 1`` limits the depth at
    the band centres to ``1 - k`` (``1 - z^-1 k Q = 1 - k`` there)."""
    ch = chapter()
    R = ch.R if grid == "log" else ch.RL
    f = ch.f if grid == "log" else ch.fl
    BQ, AQ = yk.band_q_coefficients(centres, alpha, TS)
    if grid == "log":  # put the band centres on the grid so that the notches show their depth
        R, f = _with_points(ch, np.asarray(centres, dtype=float))
    Qf = gain * np.polyval(BQ[::-1], R["zinv"]) / np.polyval(AQ[::-1], R["zinv"])
    D = R["D"] if lhat == "bt" else R["Dp"]
    N = R["zinv"]
    S = yk.sensitivity_exact(R["L"], N, D, Qf)
    S14 = yk.sensitivity_eq9(R["S0"], N, Qf)
    Ct = (1 + D * Qf) / (1 - N * Qf)
    return {"f": f, "Q": Qf, "S": S, "S_eq14": S14, "S0": R["S0"], "L": R["L"], "LC": R["L"] * Ct, "BQ": BQ, "AQ": AQ}


def _sens_plot(title, c, centres, zoom):
    """Two panels: the whole band (1 Hz to Nyquist) on top, the band region ``zoom`` below."""
    import matplotlib.pyplot as plt

    use_style()
    fig, axes = plt.subplots(2, 1, figsize=(7.0, 6.4))
    for ax, (lo, hi) in zip(axes, ((F_MIN, NYQUIST), zoom)):
        plot_mag(ax, c["f"], c["S0"], role="baseline", label="S0 (baseline)")
        plot_mag(ax, c["f"], c["S"], role="design", label="S with add-on (true L)")
        plot_mag(ax, c["f"], c["S_eq14"], role="paper", lw=1.0, label="S0 (1 − z⁻¹Q), Eq. 14")
        for x in centres:
            ax.axvline(x, color=COLORS["grey"], lw=0.6, ls=":")
        finish_freq_axis(ax, lo, hi)
        ax.set_ylabel("Magnitude [dB]")
        ax.set_ylim(-80, 20)
    _hz_ticks(axes[1], *zoom)
    axes[0].set_title(title)
    axes[0].text(0.01, 0.04, "whole band, 1 Hz to Nyquist", transform=axes[0].transAxes, fontsize=8)
    axes[1].legend(loc="lower right")
    fig.tight_layout()
    return fig, axes


def fig08(centres=FIG8_CENTRES, alpha=FIG8_ALPHA, check_stability: bool = True):
    """Fig. 8: sensitivity with ``n = 3`` narrow bands (Eq. 21): whole band and a zoom."""
    c = band_curves(centres, alpha)
    rho = addon_stable(yk.band_q(centres, alpha, TS)) if check_stability else float("nan")
    lo, hi = 0.5 * min(centres), 2.0 * max(centres)
    fig, ax = _sens_plot(f"Fig. 8: {len(centres)} narrow bands, α = {alpha:g}", c, centres, (lo, hi))
    amp = float(np.max(db(c["S"]) - db(c["S0"])))
    return fig, {**c, "rho": rho, "max_amplification_db": amp}


def fig09(centres=FIG9_CENTRES, alpha=FIG9_ALPHA, check_stability: bool = True):
    """Fig. 9: two wide bands: (top) ``S0`` and ``S``; (bottom) open loops ``L`` and ``L C~``."""
    import matplotlib.pyplot as plt

    c = band_curves(centres, alpha)
    rho = addon_stable(yk.band_q(centres, alpha, TS)) if check_stability else float("nan")
    use_style()
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(7.0, 6.0))
    for a in (a1, a2):
        a.set_ylabel("Magnitude [dB]")
        for x in centres:
            a.axvline(x, color=COLORS["grey"], lw=0.6, ls=":")
    plot_mag(a1, c["f"], c["S0"], role="baseline", label="S0")
    plot_mag(a1, c["f"], c["S"], role="design", label="S (add-on, true L)")
    a1.set_ylim(-60, 20)
    a1.legend(loc="lower right")
    a1.set_title(f"Fig. 9: two wide bands at {', '.join(f'{x:g}' for x in centres)} Hz, α = {alpha:g}")
    plot_mag(a2, c["f"], c["L"], role="baseline", label="L")
    plot_mag(a2, c["f"], c["LC"], role="design", label="L C~ (with add-on)")
    a2.set_ylim(-40, 80)
    a2.legend(loc="lower left")
    finish_freq_axis(a2, F_MIN, NYQUIST)
    a1.set_xscale("log")
    amp = float(np.max(db(c["S"]) - db(c["S0"])))
    return fig, {**c, "rho": rho, "max_amplification_db": amp}


# ============================================================================ audio PES (Fig. 10)
@functools.lru_cache(maxsize=1)
def _audio():
    return dist.audio_vibration()


def audio_pes_curves(centres=FIG9_CENTRES, alpha=FIG9_ALPHA, addon: bool = True) -> dict:
    """Widget helper: PES PSD ``|S|^2 Phi_audio`` (nm^2/Hz) with/without the add-on on the linear
    grid, and the 3-sigma values from its integral (no simulation; milliseconds)."""
    ch = chapter()
    c = band_curves(centres, alpha, grid="lin")
    psd = _audio().psd(ch.fl)
    P0 = np.abs(c["S0"]) ** 2 * psd
    P1 = np.abs(c["S"] if addon else c["S0"]) ** 2 * psd
    s0 = 3 * np.sqrt(np.trapezoid(P0, ch.fl))
    s1 = 3 * np.sqrt(np.trapezoid(P1, ch.fl))
    return {"f": ch.fl, "psd_in": psd, "psd_base": P0, "psd_addon": P1, "three_sigma_base": float(s0),
            "three_sigma_addon": float(s1), "reduction_pct": float(100 * (1 - s1 / s0))}


def _loops(Q=None, fac=None):
    ch = chapter()
    b = ch.bench
    kw = dict(structure="decoupled", pzt_model=b.P2hat, Ts=TS)
    if Q is None:
        return servo.ServoLoop(b.P1, b.Cv, b.P2, b.C2, **kw)
    fac = fac or ch.fac
    return servo.ServoLoop(b.P1, b.Cv, b.P2, b.C2, addon=servo.youla_addon(Q, fac.N, fac.D, TS), **kw)


@functools.lru_cache(maxsize=4)
def simulate_audio(centres=FIG9_CENTRES, alpha=FIG9_ALPHA, n: int = 2**17, seed: int = SEED) -> dict:
    """Time-domain PES under the simulated audio vibration with and without the Fig. 9 add-on
    (:class:`hddlib.hardware.servo.ServoLoop`, same disturbance record), plus the independent
    check: the same record filtered by ``youla.addon_closed_loop`` (must agree)."""
    Q = yk.band_q(centres, alpha, TS)
    d = _audio().sample(n, TS, np.random.default_rng(seed))
    r0 = _loops().simulate(n, runout=d)
    r1 = _loops(Q).simulate(n, runout=d)
    ch = chapter()
    cl = ssbal(yk.addon_closed_loop(ch.bench.L, ch.fac.N, ch.fac.D, Q))
    mats = tuple(np.asarray(m, dtype=float) for m in (cl.A, cl.B, cl.C, cl.D))
    y = servo.simulate_ss(mats, d[:, None])[:, 0]  # PES = S d (y = L u + d, PES = y here)
    skip = 2000  # transient
    out = {"n": n, "skip": skip, "pes_base": r0.pes, "pes_addon": r1.pes, "pes_youla_module": y,
           "three_sigma_base": servo.three_sigma(r0.pes[skip:]), "three_sigma_addon": servo.three_sigma(r1.pes[skip:])}
    out["reduction_pct"] = 100 * (1 - out["three_sigma_addon"] / out["three_sigma_base"])
    out["max_diff_servo_vs_youla_nm"] = float(np.max(np.abs(r1.pes - y)))
    return out


def fig10(centres=FIG9_CENTRES, alpha=FIG9_ALPHA):
    """Fig. 10: PES spectra under the simulated audio vibration with and without the add-on
    (Welch spectra of the time-domain records, and the analytic ``|S|^2 Phi``)."""
    sim = simulate_audio(tuple(centres), float(alpha))
    an = audio_pes_curves(centres, alpha)
    f0, p0 = servo.pes_spectrum(sim["pes_base"][sim["skip"]:], TS, nperseg=8192)
    f1, p1 = servo.pes_spectrum(sim["pes_addon"][sim["skip"]:], TS, nperseg=8192)
    fig, ax = mag_axes("Fig. 10: PES spectra under audio vibration")
    ax.set_ylabel("PSD [dB re nm²/Hz]")
    k0, k1 = f0 > 0, f1 > 0
    ax.plot(f0[k0], 10 * np.log10(p0[k0]), **{**ROLE["baseline"], "lw": 0.8},
            label=f"baseline, 3σ = {sim['three_sigma_base']:.3g} nm")
    ax.plot(f1[k1], 10 * np.log10(p1[k1]), **{**ROLE["design"], "lw": 0.8},
            label=f"with add-on, 3σ = {sim['three_sigma_addon']:.3g} nm")
    ax.plot(an["f"], 10 * np.log10(an["psd_base"]), color="black", lw=0.6, ls=":", label="|S0|² Φ (analytic)")
    ax.plot(an["f"], 10 * np.log10(an["psd_addon"]), color=COLORS["red"], lw=0.6, ls=":", label="|S|² Φ (analytic)")
    finish_freq_axis(ax, F_MIN, NYQUIST)
    ax.set_ylim(-90, -10)
    ax.legend(loc="lower left")
    return fig, {"welch_f": f0, "welch_base": p0, "welch_addon": p1, **{k: v for k, v in sim.items() if not k.startswith("pes")},
                 "analytic_reduction_pct": an["reduction_pct"]}


# ============================================================================ Fig. 11
@functools.lru_cache(maxsize=8)
def peak_filter_design(centres=FIG11_CENTRES, alpha=FIG11_ALPHA, depth_db: float | None = None,
                       width_hz: float | None = None) -> dict:
    """Peak filters in the VCM path at the Fig. 11 centres, width = the band width of the Youla
    design ``(1 - alpha)/(pi Ts)`` unless given; ``depth_db=None`` picks the deepest of -1, -2, ...,
    -20 dB for which the true closed loop is stable and ``max |S|`` stays within
    :data:`PEAK_SENS_LIMIT_DB` of the baseline peak (the Youla design is stable at any depth).
    Returns the filters, the sensitivity on both grids, the spectral radius and the chosen depth."""
    ch = chapter()
    b = ch.bench
    w = (1 - alpha) / (np.pi * TS) if width_hz is None else float(width_hz)
    one = control.ss([], [], [], [[1.0]], TS)

    def build(depth):
        fl, _ = yk.design_peak_filters(ch.RL["S0"], ch.RL["P1"] * ch.RL["C1"], ch.fl, centres, depth, w, TS)
        F = fl[0]
        for x in fl[1:]:
            F = F + x
        Lp = control.parallel(control.series(control.parallel(ssbal(control.ss(F)), one), control.ss(b.C1), b.P1),
                              control.series(control.ss(b.C2), b.P2))
        cl = ssbal(control.feedback(one, Lp))
        return fl, cl, float(np.max(np.abs(np.linalg.eigvals(np.asarray(cl.A)))))

    if depth_db is None:
        chosen = None
        s0_peak = float(np.max(db(ch.R["S0"])))
        for dpt in np.arange(-1.0, -20.5, -1.0):
            fl, S_grid = yk.design_peak_filters(ch.R["S0"], ch.R["P1"] * ch.R["C1"], ch.f, centres, float(dpt), w, TS)
            if np.max(db(S_grid)) > s0_peak + PEAK_SENS_LIMIT_DB:
                break
            fl, cl, rho = build(float(dpt))
            if rho >= 1:
                break
            chosen = (float(dpt), fl, cl, rho)
        if chosen is None:
            raise RuntimeError("no admissible peak-filter depth found down to -1 dB; relax PEAK_SENS_LIMIT_DB")
        depth, fl, cl, rho = chosen
    else:
        depth = float(depth_db)
        fl, cl, rho = build(depth)
    return {"filters": fl, "depth_db": depth, "width_hz": w, "rho": rho, "S_log": evaluate(cl, ch.f),
            "S_lin": evaluate(cl, ch.fl) if rho < 1 else None}


def peak_curves(centres=FIG11_CENTRES, depth_db: float = -6.0, width_hz: float = 159.0) -> dict:
    """Widget helper: peak-filter sensitivity on the log grid from the grid design (no closed-loop
    frequency evaluation) and the spectral radius of the true closed loop (tens of ms)."""
    ch = chapter()
    b = ch.bench
    fl, S = yk.design_peak_filters(ch.R["S0"], ch.R["P1"] * ch.R["C1"], ch.f, centres, depth_db, width_hz, TS)
    F = fl[0]
    for x in fl[1:]:
        F = F + x
    one = control.ss([], [], [], [[1.0]], TS)
    Lp = control.parallel(control.series(control.parallel(ssbal(control.ss(F)), one), control.ss(b.C1), b.P1),
                          control.series(control.ss(b.C2), b.P2))
    A = np.asarray(control.feedback(one, Lp).A)
    return {"f": ch.f, "S": S, "rho": float(np.max(np.abs(np.linalg.eigvals(A))))}


def _band_stats(f, S, S0, lo, hi):
    m = (f >= lo) & (f <= hi)
    d = db(S[m]) - db(S0[m])
    return float(np.mean(d)), float(np.max(d))


def matched_gain(depth_db: float) -> float:
    """The factor ``k`` that gives the band ``Q`` of Eq. 21 the depth ``depth_db`` at its centres:
    ``1 - z^-1 k Q = 1 - k`` there, so ``k = 1 - 10^(depth_db/20)`` (``Q`` keeps its poles)."""
    if not depth_db < 0:
        raise ValueError(f"depth_db must be negative (an attenuation), got {depth_db!r}")
    return float(1.0 - 10 ** (depth_db / 20))


def _audio_reduction(S_lin, S0_lin, fl):
    psd = _audio().psd(fl)
    s0 = np.sqrt(np.trapezoid(np.abs(S0_lin) ** 2 * psd, fl))
    return float(100 * (1 - np.sqrt(np.trapezoid(np.abs(S_lin) ** 2 * psd, fl)) / s0))


def _at(f, S, S0, pts):
    """dB(S/S0) interpolated (complex) at the points ``pts``."""
    r = S / S0
    return db(np.interp(pts, f, np.real(r)) + 1j * np.interp(pts, f, np.imag(r)))


def fig11(centres=FIG11_CENTRES, alpha=FIG11_ALPHA, depth_db: float | None = None):
    """Fig. 11: six wide bands, Youla add-on against six peak filters in the VCM path.

    Three designs: the full-depth band ``Q`` of Eq. 21 (exact zeros at the centres), the same
    ``Q`` scaled by :func:`matched_gain` to the peak filters' depth (a comparison at matched
    depth), and the peak filters of :func:`peak_filter_design`. Top: the whole band; bottom: the
    band region, with the gap between the two band groups (:data:`FIG11_GAP_HZ`) shaded.
    """
    import matplotlib.pyplot as plt

    ch = chapter()
    pf = peak_filter_design(tuple(centres), float(alpha), depth_db)
    k = matched_gain(pf["depth_db"])
    c = band_curves(centres, alpha)
    cm = band_curves(centres, alpha, gain=k)
    lo, hi = min(centres) - 100, max(centres) + 100
    gl, gh = FIG11_GAP_HZ
    cl_ = band_curves(centres, alpha, grid="lin")
    clm = band_curves(centres, alpha, grid="lin", gain=k)
    S0l = ch.RL["S0"]
    Spl = pf["S_lin"]
    out = {"f": c["f"], "S0": c["S0"], "S_youla": c["S"], "S_youla_matched": cm["S"], "f_peak": ch.f,
           "S_peak": pf["S_log"], "depth_db": pf["depth_db"], "gain_matched": k, "width_hz": pf["width_hz"],
           "rho_peak": pf["rho"], "rho_youla": addon_stable(yk.band_q(centres, alpha, TS)),
           "rho_youla_matched": addon_stable(k * yk.band_q(centres, alpha, TS)), "gap_hz": (gl, gh)}
    for tag, S in (("youla", cl_["S"]), ("youla_matched", clm["S"]), ("peak", Spl)):
        if S is None:
            continue
        out[f"{tag}_mean_change_db"], out[f"{tag}_max_change_db"] = _band_stats(ch.fl, S, S0l, lo, hi)
        out[f"{tag}_gap_mean_change_db"], out[f"{tag}_gap_max_change_db"] = _band_stats(ch.fl, S, S0l, gl, gh)
        m = (ch.fl >= gl) & (ch.fl <= gh)
        out[f"{tag}_gap_max_abs_change_db"] = float(np.max(np.abs(db(S[m]) - db(S0l[m]))))
        out[f"{tag}_depth_at_centres_db"] = _at(ch.fl, S, S0l, np.asarray(centres, dtype=float))
        out[f"{tag}_audio_reduction_pct"] = _audio_reduction(S, S0l, ch.fl)
    use_style()
    fig, axes = plt.subplots(2, 1, figsize=(7.0, 6.4))
    for ax, (x0, x1) in zip(axes, ((F_MIN, NYQUIST), (500.0, 4000.0))):
        plot_mag(ax, c["f"], c["S0"], role="baseline", label="baseline S0")
        plot_mag(ax, c["f"], c["S"], role="design", lw=1.2, label=f"Youla, full depth (α = {alpha:g})")
        plot_mag(ax, c["f"], cm["S"], color=COLORS["green"], lw=1.4,
                 label=f"Youla, k = {k:.3g}: depth {pf['depth_db']:g} dB")
        lab = f"peak filters, depth {pf['depth_db']:g} dB" + ("" if pf["rho"] < 1 else " (UNSTABLE)")
        plot_mag(ax, ch.f, pf["S_log"], role="nominal", lw=1.1, label=lab)
        for x in centres:
            ax.axvline(x, color=COLORS["grey"], lw=0.6, ls=":")
        ax.axvspan(gl, gh, color=COLORS["gold"], alpha=0.12, lw=0)
        finish_freq_axis(ax, x0, x1)
        ax.set_ylabel("Magnitude [dB]")
        ax.set_ylim(-60, 20)
    _hz_ticks(axes[1], 500.0, 4000.0)
    axes[0].set_title("Fig. 11: Youla add-on vs peak filters (six bands)")
    axes[0].text(0.01, 0.04, "whole band, 1 Hz to Nyquist", transform=axes[0].transAxes, fontsize=8)
    axes[1].text(gl * 1.02, 13, "gap between\nthe groups", fontsize=8)
    axes[1].legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return fig, out


# ============================================================================ repetitive (Figs. 12-13, Table I)
@functools.lru_cache(maxsize=4)
def _fac_m(m: int):
    ch = chapter()
    return ch.fac if m == ch.fac.m else yk.inverse_factorization(Lhat=ch.fac.Lhat, m=m)


def rc_curves(N: int = RC_N, m: int = RC_M, alpha_N: float = RC_ALPHA_N, q=RC_Q) -> dict:
    """Widget helper: ``1 - z^-m Q`` for the repetitive ``Q`` and the true sensitivity with it."""
    num, den = yk.repetitive_q_coefficients(N, m, alpha_N, q)
    R, f = _rc_grid(int(N), int(m))
    Qf = np.polyval(num[::-1], R["zinv"]) / np.polyval(den[::-1], R["zinv"])
    Nf = R["zinv"] ** m
    return {"f": f, "one_minus_NQ": 1 - Nf * Qf, "S": yk.sensitivity_exact(R["L"], Nf, R["D"], Qf), "S0": R["S0"]}


@functools.lru_cache(maxsize=8)
def _rc_grid(N: int, m: int):
    """A linear grid with 20 points per harmonic spacing ``1/(N Ts)`` (every harmonic on the
    grid, so the notches of ``1 - z^-m Q`` show their depth), with cached ``L``, ``D``, ``S0``."""
    ch = chapter()
    f0 = 1.0 / (N * TS)
    f = np.arange(1, int(F_MAX / (f0 / 20))) * (f0 / 20)
    f = np.concatenate([np.geomspace(F_MIN, f[0], 12)[:-1], f])  # from 1 Hz
    R = {"L": evaluate(ch.bench.L, f), "D": evaluate(_fac_m(m).D, f), "zinv": np.exp(-2j * np.pi * f * TS)}
    R["S0"] = 1 / (1 + R["L"])
    return R, f


def rc_pes_analytic(m: int = RC_M, alpha_N: float = RC_ALPHA_N, nrro_sigma_nm: float = NRRO_SIGMA_NM,
                    addon: bool = True) -> dict:
    """Widget helper: 3-sigma of the PES for the RRO experiment from spectra (no simulation):
    RRO lines ``sum |S(k f0)|^2 A_k^2/2`` + NRRO ``int |S|^2 Phi`` + sensor noise ``int |1-S|^2 Phi_n``.
    Returns baseline and add-on values and the normalised 3 sigma (baseline 100)."""
    c = rc_curves(RC_N, m, alpha_N, RC_Q)
    f = c["f"]
    rro = dist.chen_rro(N=RC_N, Ts=TS)
    hk = rro.harmonics_hz
    out = {}
    for key, S in (("base", c["S0"]), ("addon", c["S"] if addon else c["S0"])):
        Sk = np.interp(hk, f, np.real(S)) + 1j * np.interp(hk, f, np.imag(S))
        v_rro = float(np.sum(np.abs(Sk) ** 2 * rro.line_powers()))
        nr = dist.RunoutSpectrum.from_sigma(nrro_sigma_nm, NRRO_CORNER_HZ, TS) if nrro_sigma_nm > 0 else None
        v_nrro = float(np.trapezoid(np.abs(S) ** 2 * nr.psd(f), f)) if nr is not None else 0.0
        sn = dist.ieej_sensor_noise(Ts=TS)
        v_n = float(np.trapezoid(np.abs(1 - S) ** 2 * sn.psd(f), f))
        out[key] = 3 * np.sqrt(v_rro + v_nrro + v_n)
    out["normalized"] = 100 * out["addon"] / out["base"]
    return {**c, **out}


def _rro_disturbances():
    return [dist.chen_rro(N=RC_N, Ts=TS), dist.RunoutSpectrum.from_sigma(NRRO_SIGMA_NM, NRRO_CORNER_HZ, TS)]


@functools.lru_cache(maxsize=2)
def simulate_rro(n_rev: int = 300, n_eval: int = 17, seed: int = SEED) -> dict:
    """Time-domain RRO experiment of Section VI on the benchmark: repeatable runout at the
    harmonics of ``1/(N Ts)`` plus an assumed broadband NRRO and sensor noise, baseline and with the
    repetitive add-on (``N = 310``, ``m = 2``, ``alpha^N = 0.99``, ``q = (z + 2 + z^-1)/4``).
    The 3-sigma values use the last ``n_eval`` revolutions (the paper analyses 17)."""
    Q = yk.repetitive_q(RC_N, RC_M, RC_ALPHA_N, TS, RC_Q)
    fac = _fac_m(RC_M)
    n = RC_N * n_rev
    noise = dist.ieej_sensor_noise(Ts=TS)
    l0, l1 = _loops(), _loops(Q, fac)
    r0 = l0.simulate(n, runout=_rro_disturbances(), noise=noise, seed=seed)
    r1 = l1.simulate(n, runout=_rro_disturbances(), noise=noise, seed=seed)
    rr0 = l0.simulate(n, runout=_rro_disturbances()[0], seed=seed)
    rr1 = l1.simulate(n, runout=_rro_disturbances()[0], seed=seed)
    ev = slice(n - n_eval * RC_N, n)
    s0, s1 = servo.three_sigma(r0.pes[ev]), servo.three_sigma(r1.pes[ev])
    q0, q1 = servo.three_sigma(rr0.pes[ev]), servo.three_sigma(rr1.pes[ev])
    return {"t": r0.time, "pes_base": r0.pes, "pes_addon": r1.pes, "eval": ev, "three_sigma_base": s0,
            "three_sigma_addon": s1, "normalized": 100 * s1 / s0, "rro_only_normalized": 100 * q1 / q0,
            "rho": l1.max_pole_modulus, "order": l1.order}


def fig12(n_show_rev: int = 5):
    """Fig. 12: PES time trace (top, the last ``n_show_rev`` revolutions) and its FFT amplitude
    spectrum over the last 17 revolutions (bottom), with and without the repetitive add-on."""
    import matplotlib.pyplot as plt

    sim = simulate_rro()
    ev = sim["eval"]
    use_style()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.0, 6.0))
    pb, pa = sim["pes_base"][ev], sim["pes_addon"][ev]
    k = n_show_rev * RC_N
    t = np.arange(k) * TS * 1e3
    a1.plot(t, pb[-k:], **{**ROLE["baseline"], "lw": 0.7}, label=f"baseline, 3σ = {sim['three_sigma_base']:.3g} nm")
    a1.plot(t, pa[-k:], **{**ROLE["design"], "lw": 0.7}, label=f"with repetitive Q, 3σ = {sim['three_sigma_addon']:.3g} nm")
    a1.set_xlabel(f"Time [ms] (last {n_show_rev} revolutions)")
    a1.set_ylabel("PES [nm]")
    a1.legend(loc="upper right")
    a1.set_title(f"Fig. 12: repeatable-runout rejection ($N$ = {RC_N}, $m$ = {RC_M}, "
                 f"$\\alpha^N$ = {RC_ALPHA_N:g})")
    n = pb.size
    fr = np.fft.rfftfreq(n, TS)[1:]
    A0 = 2 * np.abs(np.fft.rfft(pb - pb.mean()))[1:] / n
    A1 = 2 * np.abs(np.fft.rfft(pa - pa.mean()))[1:] / n
    a2.plot(fr, A0, **{**ROLE["baseline"], "lw": 0.7}, label="baseline")
    a2.plot(fr, A1, **{**ROLE["design"], "lw": 0.7}, label="with repetitive Q")
    a2.set_ylabel("FFT amplitude [nm]")
    a2.set_xscale("log")
    a2.set_xlabel("Frequency [Hz]")
    a2.set_xlim(F_MIN, NYQUIST)
    a2.legend(loc="upper right")
    return fig, {k: v for k, v in sim.items() if not k.startswith("pes") and k not in ("t", "eval")}


def fig13(N: int = RC_N, m: int = RC_M, alpha_N: float = RC_ALPHA_N, q=RC_Q):
    """Fig. 13: magnitude of ``1 - z^-m Q`` for the repetitive ``Q``."""
    c = rc_curves(N, m, alpha_N, q)
    fig, ax = mag_axes(f"Fig. 13: $|1 - z^{{-{m}}}Q|$ ($N$ = {N}, $\\alpha^N$ = {alpha_N:g})")
    plot_mag(ax, c["f"], c["one_minus_NQ"], role="design", lw=0.8)
    finish_freq_axis(ax, F_MIN, NYQUIST)
    ax.set_ylim(-60, 10)
    harm = np.arange(1, 40) / (N * TS)
    harm = harm[harm < F_MAX]
    zq = yk.zinv_response(*yk.repetitive_q_coefficients(N, m, alpha_N, q), harm, TS)
    g = db(1 - np.exp(-2j * np.pi * harm * TS * m) * zq)
    return fig, {**c, "harmonics_hz": harm, "at_harmonics_db": g}


def table1():
    """Table I: normalised 3 sigma of the PES (baseline = 100)."""
    sim = simulate_rro()
    header = ["", "baseline", "with proposed algorithm"]
    rows = [["paper (WD drive, measured)", 100.0, 44.99],
            ["ours: RRO + NRRO + sensor noise", 100.0, round(sim["normalized"], 2)],
            ["ours: RRO only", 100.0, round(sim["rro_only_normalized"], 2)]]
    return header, rows, sim


# ============================================================================ Theorem 3
def weight(spec) -> control.TransferFunction:
    """Multiplicative weight from ``(low, high, corner_hz)`` (first order, Tustin;
    :func:`hddlib.youla.multiplicative_weight`)."""
    low, high, corner = spec
    return yk.multiplicative_weight(low, high, corner, TS)


#: Names of the add-ons of :func:`theorem3_curves`, in plain words.
THM3_KINDS = {"fig9": "two wide bands (Fig. 9)", "fig11": "six bands, full depth (Fig. 11)",
              "fig11_matched": "six bands, matched depth (Fig. 11)", "rc": "repetitive Q (Fig. 13)"}


def theorem3_curves(Q_kind: str = "fig9", scale: float = 1.0, gain: float | None = None) -> dict:
    """Widget helper: Eq. 18 index on the log grid for the baseline (``C~ = 1``) and with the
    add-on ``Q_kind`` (a key of :data:`THM3_KINDS`), weights ``scale * W_i``. ``gain`` scales the
    band ``Q`` (default 1; for ``"fig11_matched"`` the peak filters' matched gain)."""
    ch = chapter()
    R = ch.R
    W1 = scale * evaluate(weight(W1_SPEC), ch.f)
    W2 = scale * evaluate(weight(W2_SPEC), ch.f)
    if Q_kind in ("fig9", "fig11", "fig11_matched"):
        cen, al = (FIG9_CENTRES, FIG9_ALPHA) if Q_kind == "fig9" else (FIG11_CENTRES, FIG11_ALPHA)
        if gain is None:
            gain = matched_gain(peak_filter_design()["depth_db"]) if Q_kind == "fig11_matched" else 1.0
        BQ, AQ = yk.band_q_coefficients(cen, al, TS)
        Qf = gain * np.polyval(BQ[::-1], R["zinv"]) / np.polyval(AQ[::-1], R["zinv"])
        Ct = (1 + R["D"] * Qf) / (1 - R["zinv"] * Qf)
    elif Q_kind == "rc":
        num, den = yk.repetitive_q_coefficients(RC_N, RC_M, RC_ALPHA_N, RC_Q)
        Qf = np.polyval(num[::-1], R["zinv"]) / np.polyval(den[::-1], R["zinv"])
        D = evaluate(_fac_m(RC_M).D, ch.f)
        Ct = (1 + D * Qf) / (1 - R["zinv"] ** RC_M * Qf)
    else:
        raise ValueError(f"Q_kind must be one of {sorted(THM3_KINDS)}, got {Q_kind!r}")
    base = yk.theorem3_index(R["P1"], R["P2"], R["C1"], R["C2"], W1, W2)
    add = yk.theorem3_index(R["P1"], R["P2"], Ct * R["C1"], Ct * R["C2"], W1, W2)
    # verdict on the 1200 log lines only (they can step over a peak: the repetitive add-on's is
    # 0.26 Hz wide); the verdict of Theorem 3 is theorem3_exact's
    return {"f": ch.f, "W1": W1, "W2": W2, "base": base, "addon": add, "max_base": float(base.max()),
            "max_addon": float(add.max()), "f_max_addon": float(ch.f[np.argmax(add)]),
            "robust_on_lines": bool(add.max() < 1.0)}


def _thm3_addon(Q_kind: str, gain: float | None = None, q=None):
    """The add-on controller ``C~`` of ``Q_kind`` (state space, one copy of ``Q``); ``None`` for
    ``"base"``. ``q`` replaces the repetitive low-pass (``Q_kind="rc"``)."""
    ch = chapter()
    if Q_kind == "base":
        return None
    if Q_kind in ("fig9", "fig11", "fig11_matched"):
        cen, al = (FIG9_CENTRES, FIG9_ALPHA) if Q_kind == "fig9" else (FIG11_CENTRES, FIG11_ALPHA)
        if gain is None:
            gain = matched_gain(peak_filter_design()["depth_db"]) if Q_kind == "fig11_matched" else 1.0
        Q = control.ss(gain * yk.band_q(cen, al, TS))
        return yk.youla_controller(ch.fac.N, ch.fac.D, Q)
    if Q_kind == "rc":
        fac = _fac_m(RC_M)
        Q = yk.repetitive_q(RC_N, RC_M, RC_ALPHA_N, TS, RC_Q if q is None else tuple(q))
        return yk.youla_controller(fac.N, fac.D, Q)
    raise ValueError(f"Q_kind must be 'base' or one of {sorted(THM3_KINDS)}, got {Q_kind!r}")


@functools.lru_cache(maxsize=16)
def theorem3_exact(Q_kind: str = "fig9", gain: float | None = None, q=None, tol: float = 1e-3):
    """Theorem 3 over the whole unit circle from the state-space models
    (:func:`hddlib.youla.theorem3_index_exact`, weights ``W1_SPEC``, ``W2_SPEC``): the Eq. 18 peak
    bracketed to ``tol`` and the verdict. ``Q_kind``: ``"base"`` (``C~ = 1``) or a key of
    :data:`THM3_KINDS`; ``gain`` as in :func:`theorem3_curves`; ``q`` (a tuple) replaces the
    repetitive low-pass. The index is linear in a common weight scale: ``scale * value``.
    Seconds for the band add-ons, about half a minute for the repetitive one (310 states)."""
    b = chapter().bench
    return yk.theorem3_index_exact(b.P1, b.P2, b.C1, b.C2, weight(W1_SPEC), weight(W2_SPEC),
                                   _thm3_addon(Q_kind, gain, q), tol=tol)


def fig_thm3(Q_kind: str = "fig9", scale: float = 1.0):
    """Robust stability (Theorem 3, Eq. 18) of the baseline and add-on loops with weights W1, W2."""
    c = theorem3_curves(Q_kind, scale)
    eb, ea = theorem3_exact("base"), theorem3_exact(Q_kind)
    c = {**c, "exact_base": eb, "exact_addon": ea, "max_base_exact": scale * eb.value,
         "max_addon_exact": scale * ea.value, "f_max_addon_exact": ea.freq_hz}
    fig, ax = mag_axes(f"Theorem 3: {THM3_KINDS[Q_kind]}, weights × {scale:g}")
    plot_mag(ax, c["f"], c["base"], role="baseline",
             label=f"index, baseline: peak {c['max_base_exact']:.3g}")
    plot_mag(ax, c["f"], c["addon"], role="design",
             label=f"index, with add-on: peak {c['max_addon_exact']:.3g} "
                   f"(on the lines {c['max_addon']:.3g})")
    for e, role in ((eb, "baseline"), (ea, "design")):
        ax.plot([e.freq_hz], [20 * np.log10(scale * e.value)], "o", mfc="none", ms=7,
                color=ROLE[role].get("color", "black"))
    plot_mag(ax, c["f"], c["W1"], role="weight", label="|W1| (VCM)")
    plot_mag(ax, c["f"], c["W2"], role="weight", color=COLORS["purple"], label="|W2| (MA)")
    ax.axhline(0, color="black", lw=0.8)
    ax.text(1.5, 2, "robustly stable below 0 dB (index < 1)", fontsize=8)
    finish_freq_axis(ax, F_MIN, NYQUIST)
    ax.set_ylim(-60, 20)
    ax.legend(loc="lower right", fontsize=8)
    return fig, c


# ============================================================================ reproduce
def reproduce(out_dir: Path):
    """Draw and save every figure of the chapter; return the metrics (``PartResult``)."""
    from ..reproduce import Metric, PartResult, save_figure, save_table

    out_dir = Path(out_dir)
    figs = []
    for fid, fn in (("fig01", fig01), ("fig02", fig02), ("fig03", fig03), ("fig04", fig04), ("fig05", fig05),
                    ("fig06", fig06), ("fig07", fig07)):
        figs.append(save_figure(fn()[0], out_dir, fid))
    figs.append(save_figure(fig_lhat()[0], out_dir, "lhat"))
    fig, d8 = fig08()
    figs.append(save_figure(fig, out_dir, "fig08"))
    fig, d9 = fig09()
    figs.append(save_figure(fig, out_dir, "fig09"))
    fig, d10 = fig10()
    figs.append(save_figure(fig, out_dir, "fig10"))
    fig, d11 = fig11()
    figs.append(save_figure(fig, out_dir, "fig11"))
    fig, d12 = fig12()
    figs.append(save_figure(fig, out_dir, "fig12"))
    fig, d13 = fig13()
    figs.append(save_figure(fig, out_dir, "fig13"))
    header, rows, sim = table1()
    figs.append(save_table(header, rows, out_dir, "table1", title="Table I: normalised 3σ of the PES"))
    fig, dt = fig_thm3()
    figs.append(save_figure(fig, out_dir, "thm3"))
    mc = model_checks()
    ch_ = chapter()
    M = {
        "p1_over_p1hat_lowfreq_gain": Metric(mc["p1_over_p1hat_printed"], 1.0, "", "|Pv Nv / P1hat| at 10 Hz, printed Pv (implied 1)"),
        "p1_over_p1hat_lowfreq_gain_matched": Metric(mc["p1_over_p1hat_matched"], 1.0, "", "after the DC gain match"),
        "p2_over_p2hat_lowfreq_gain": Metric(mc["p2_over_p2hat"], 1.0, "", "|Pm Nm / P2hat| at 10 Hz"),
        "vcm_gain_factor": Metric(mc["vcm_gain_factor"], None, "", "P1hat(1)/(Pv_d(1) Nv(1))"),
        "baseline_closed_loop_spectral_radius": Metric(mc["baseline_rho_matched"], None, "", "VCM gain matched (stable)"),
        "baseline_closed_loop_spectral_radius_printed": Metric(mc["baseline_rho_printed"], None, "", "printed Pv: unstable"),
        "s0_vs_s1s2_max_db": Metric(mc["s0_vs_s1s2_max_db"], None, "dB", "max |dB S0 - dB S1o S2o|"),
        "l_order": Metric(mc["l_order"], 24, "", "states of L = P1 C1 + P2 C2"),
        "lhat_order": Metric(mc["lhat_order"], 4, "", "balanced truncation"),
        "lhat_bt_hinf_error": Metric(mc["err_bt"], None, "", f"bound 2*tail HSV = {mc['bt_bound']:.3g}"),
        "lhat_printed_hinf_error": Metric(mc["err_printed"], None, "", "printed Lhat against our L"),
        "lm_bt_vs_printed_max_db": Metric(mc["lm_bt_vs_printed_max_db"], None, "dB", "max |dB difference| of our Lm against the printed Lm (the paper prints Lm, no error)"),
        "crossover_hz": Metric(mc["crossover_hz"], None, "Hz", "|L| = 1"),
        "baseline_phase_margin_deg": Metric(mc["phase_margin_deg"], None, "deg", "at the crossover"),
        "baseline_s0_peak_db": Metric(mc["s0_peak_db"], None, "dB", "max |S0|"),
    }
    for nm, dd in mc["notch_depth_db"].items():
        for fz, v in dd.items():
            M[f"notch_depth_db_{nm}_{fz:.0f}Hz"] = Metric(v, None, "dB", f"|{nm}| at its zero frequency")
    for tag, cen, al in (("fig8", FIG8_CENTRES, FIG8_ALPHA), ("fig9", FIG9_CENTRES, FIG9_ALPHA)):
        for fc in cen:
            pts = np.array([0.99 * fc, fc, 1.01 * fc])
            BQ, AQ = yk.band_q_coefficients(cen, al, TS)
            Qp = yk.zinv_response(BQ, AQ, pts, TS)
            Lp = evaluate(ch_.bench.L, pts)
            Sp = yk.sensitivity_exact(Lp, np.exp(-2j * np.pi * pts * TS), evaluate(ch_.fac.D, pts), Qp)
            ratio = db(Sp) - db(1 / (1 + Lp))
            M[f"notch_depth_db_{tag}_{fc:.0f}Hz"] = Metric(float(max(ratio[1], -150.0)), None, "dB",
                                                          "dB(S/S0) at the band centre, clipped at -150 (exact zero up to rounding)")
            M[f"notch_depth_db_{tag}_{fc:.0f}Hz_detuned_1pct"] = Metric(float(max(ratio[0], ratio[2])), None, "dB", "dB(S/S0) 1 % off the centre (worse side)")
    M["fig8_max_amplification_db"] = Metric(d8["max_amplification_db"], None, "dB", "max dB(S/S0)")
    M["fig9_max_amplification_db"] = Metric(d9["max_amplification_db"], None, "dB", "max dB(S/S0)")
    M["fig9_closed_loop_spectral_radius"] = Metric(d9["rho"], None, "", "true L with add-on")
    M["audio_pes_3sigma_reduction_pct"] = Metric(d10["reduction_pct"], 42.3, "%", "time-domain, simulated audio vibration")
    M["audio_pes_3sigma_reduction_pct_analytic"] = Metric(d10["analytic_reduction_pct"], 42.3, "%", "integral of |S|^2 PSD")
    M["audio_pes_3sigma_baseline_nm"] = Metric(d10["three_sigma_base"], None, "nm", "")
    M["servo_vs_youla_pes_max_diff_nm"] = Metric(d10["max_diff_servo_vs_youla_nm"], None, "nm", "two independent simulations, ideally 0 (not a paper number)")
    M["peak_filter_depth_db"] = Metric(d11["depth_db"], None, "dB", "deepest depth (1 dB steps), stable, max|S| within 3 dB of max|S0|")
    M["peak_filter_closed_loop_spectral_radius"] = Metric(d11["rho_peak"], None, "", "")
    M["youla_six_band_mean_change_db"] = Metric(d11["youla_mean_change_db"], None, "dB", "mean dB(S/S0) over the bands' span")
    M["peak_six_band_mean_change_db"] = Metric(d11["peak_mean_change_db"], None, "dB", "")
    M["youla_six_band_max_change_db"] = Metric(d11["youla_max_change_db"], None, "dB", "amplification inside the span")
    M["peak_six_band_max_change_db"] = Metric(d11["peak_max_change_db"], None, "dB", "")
    if "peak_audio_reduction_pct" in d11:
        M["youla_six_band_audio_reduction_pct"] = Metric(d11["youla_audio_reduction_pct"], None, "%", "")
        M["peak_six_band_audio_reduction_pct"] = Metric(d11["peak_audio_reduction_pct"], None, "%", "")
        M["youla_matched_six_band_audio_reduction_pct"] = Metric(
            d11["youla_matched_audio_reduction_pct"], None, "%", "Youla Q scaled to the peak filters' depth")
        M["peak_gap_max_change_db"] = Metric(d11["peak_gap_max_change_db"], None, "dB",
                                             "max dB(S/S0), 1.3-1.9 kHz, between the band groups")
    M["youla_matched_gain"] = Metric(d11["gain_matched"], None, "", "k = 1 - 10^(depth/20)")
    M["youla_matched_six_band_mean_change_db"] = Metric(d11["youla_matched_mean_change_db"], None, "dB",
                                                       "mean dB(S/S0) over the bands' span, matched depth")
    M["youla_gap_max_abs_change_db"] = Metric(d11["youla_gap_max_abs_change_db"], None, "dB",
                                              "max |dB(S/S0)|, 1.3-1.9 kHz, full-depth Youla (S ~ S0)")
    M["youla_matched_gap_max_abs_change_db"] = Metric(d11["youla_matched_gap_max_abs_change_db"], None, "dB",
                                                      "same, matched depth")
    M["rro_normalized_3sigma"] = Metric(sim["normalized"], 44.99, "", "RRO + assumed NRRO + sensor noise, last 17 revolutions")
    M["rro_only_normalized_3sigma"] = Metric(sim["rro_only_normalized"], None, "", "RRO alone")
    M["rc_closed_loop_spectral_radius"] = Metric(sim["rho"], None, "", "")
    M["rc_max_at_harmonics_below_1khz_db"] = Metric(float(np.max(d13["at_harmonics_db"][d13["harmonics_hz"] < 1000])), None, "dB", "|1 - z^-m Q|")
    M["thm3_index_max_baseline"] = Metric(dt["max_base"], None, "", "Eq. 18, < 1 means robustly stable")
    M["thm3_index_max_addon_fig9"] = Metric(dt["max_addon"], None, "", "on the 1200 log lines")
    for kind in ("base", *THM3_KINDS):
        M[f"thm3_index_exact_{kind}"] = Metric(theorem3_exact(kind).value, None, "",
                                               "Eq. 18 peak over the whole circle (exact, tol 1e-3)")
    for kind in ("fig11", "fig11_matched", "rc"):
        M[f"thm3_index_max_addon_{kind}"] = Metric(theorem3_curves(kind)["max_addon"], None, "",
                                                  f"Eq. 18, {THM3_KINDS[kind]}")
    M["l_order_minimal"] = Metric(mc["l_order_minimal"], None, "", "minimal realisation of L (tol 1e-9)")
    M["l_order_numerical"] = Metric(mc["l_order_numerical"], None, "", "Hankel singular values > 1e-12 of the largest")
    return PartResult(figures=figs, metrics=M)
