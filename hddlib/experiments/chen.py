"""The Chen & Tomizuka (2016) chapter: benchmark, add-on designs, time simulations and checks.

Everything the chapter computes, apart from its drawing (``hddlib.figures.chen`` takes these
results and draws them):

* :func:`chapter`: the benchmark (VCM gain matched), the inverse factorisation of Eqs. 12-13 and
  the frequency responses every figure shares (:class:`Chapter`); :func:`model_checks`: the
  cross-checks of the printed models (:class:`ModelChecks`); :func:`plant_responses` (Fig. 5)
  and :func:`decoupled_sensitivity` (Fig. 7);
* :func:`band_curves`: the band ``Q`` of Eq. 21 and the sensitivity with it on a grid
  (:class:`BandCurves`); :func:`narrow_bands` (Fig. 8) and :func:`wide_bands` (Fig. 9) add the
  stability of the true closed loop (:class:`BandDesign`);
* :func:`audio_pes_curves`, :func:`simulate_audio`, :func:`audio_pes`: the PES under the
  simulated audio vibration, from spectra and in the time domain (Fig. 10);
* :func:`peak_filter_design` (with the search of the deepest admissible depth),
  :func:`peak_curves`, :func:`matched_gain`, :func:`six_bands`: the Youla add-on against peak
  filters (Fig. 11, :class:`SixBandComparison`);
* :func:`rc_curves`, :func:`repetitive_factor` (Fig. 13), :func:`rc_pes_analytic`,
  :func:`simulate_rro` (Fig. 12), :func:`table1`: the repetitive ``Q`` of Section VI;
* :func:`theorem3_curves`, :func:`theorem3_exact`, :func:`theorem3_check`: robust stability
  (Theorem 3, Eq. 18) with the weights :data:`W1_SPEC`, :data:`W2_SPEC`;
* :func:`metrics`: the numbers ``python -m hddlib reproduce chen`` records.

Models: :func:`hddlib.hardware.chen_benchmark.chen_benchmark` with ``vcm_gain="matched"`` (the
printed ``Pv`` is 3.55e8 times larger than ``P1hat``; see :func:`model_checks`). Disturbances:
:mod:`hddlib.hardware.disturbances` (the paper's records are not public). Time-domain PES:
:class:`hddlib.hardware.servo.ServoLoop` with the add-on block :func:`hddlib.youla.youla_addon`.

Two kinds of verdict appear: **exact** (from the state-space models: eigenvalues of a closed
loop, or the Eq. 18 index over the whole unit circle by :func:`hddlib.youla.theorem3_index_exact`)
and **on the lines** of a stated frequency grid (the 1200 log lines of :attr:`Chapter.f`, the
linear grid :attr:`Chapter.fl`): what happens between the lines is not seen. Each field says which
it is.

Caching: every function that computes a result is cached per process and per argument set
(``functools.lru_cache``, arguments checked and normalised first, so that ``wide_bands()`` and
``wide_bands((1000.0, 2300.0), 0.9, True)`` share one entry); a call that raises is not cached.
:func:`clear_caches` empties them all. The results are frozen dataclasses, shared between
callers: do not modify their arrays in place.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import control
import numpy as np

from .. import youla as yk
from ..frequency import db, evaluate
from ..hardware import disturbances as dist
from ..hardware import servo
from ..hardware.chen_benchmark import ChenBenchmark, chen_benchmark, vcm_gain_mismatch
from ..reduction import balanced_truncation, ssbal
from ..validation import check_choice, check_int, check_real, describe

__all__ = [
    "TS", "SEED", "NYQUIST", "F_MIN", "F_MAX", "FIG8_CENTRES", "FIG8_ALPHA", "FIG9_CENTRES",
    "FIG9_ALPHA", "FIG11_CENTRES", "FIG11_ALPHA", "FIG11_GAP_HZ", "PEAK_SENS_LIMIT_DB", "RC_N", "RC_M",
    "RC_ALPHA_N", "RC_Q", "NRRO_SIGMA_NM", "NRRO_CORNER_HZ", "W1_SPEC", "W2_SPEC", "THM3_KINDS",
    "Chapter", "ModelChecks", "PlantResponses", "DecoupledSensitivity", "BandCurves", "BandDesign",
    "AudioPesCurves", "AudioSimulation", "AudioPes", "PeakFilterDesign", "PeakCurves", "BandStats",
    "SixBandComparison", "RcCurves", "RepetitiveFactor", "RcPesAnalytic", "RroSimulation", "Table1",
    "Theorem3Curves", "Theorem3Check",
    "chapter", "model_checks", "plant_responses", "decoupled_sensitivity", "addon_stable",
    "band_curves", "narrow_bands", "wide_bands", "audio_pes_curves", "simulate_audio", "audio_pes",
    "peak_filter_design", "peak_curves", "matched_gain", "six_bands", "rc_curves",
    "repetitive_factor", "rc_pes_analytic", "simulate_rro", "table1", "weight", "theorem3_curves",
    "theorem3_exact", "theorem3_check", "metrics", "clear_caches",
]

#: Sampling time of the benchmark (0.04 ms).
TS = 4e-5
#: Seed of every random disturbance record of the chapter.
SEED = 2016
#: Nyquist frequency of the benchmark, Hz.
NYQUIST = 0.5 / TS
#: Every frequency-domain result runs from 1 Hz to 1 Hz below Nyquist (12.5 kHz).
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
#: Names of the add-ons of :func:`theorem3_curves`, in plain words.
THM3_KINDS = {"fig9": "two wide bands (Fig. 9)", "fig11": "six bands, full depth (Fig. 11)",
              "fig11_matched": "six bands, matched depth (Fig. 11)", "rc": "repetitive Q (Fig. 13)"}

#: Samples dropped from the start of the audio-vibration records (the loops' transient).
_AUDIO_SKIP = 2000
#: The band add-ons of Theorem 3 and their (centres, alpha).
_BAND_KINDS = {"fig9": (FIG9_CENTRES, FIG9_ALPHA), "fig11": (FIG11_CENTRES, FIG11_ALPHA),
               "fig11_matched": (FIG11_CENTRES, FIG11_ALPHA)}


# ------------------------------------------------------------------------------------ results
@dataclass(frozen=True)
class Chapter:
    """Everything the chapter's results share (built once per process by :func:`chapter`).

    Attributes
    ----------
    bench : ChenBenchmark
        The printed models with the VCM gain matched to ``P1hat`` (``chen_benchmark("matched")``):
        every design and check of the chapter runs on it.
    printed : ChenBenchmark
        The models exactly as printed (``chen_benchmark("printed")``; Fig. 5 and the checks).
    fac : InverseFactorization
        ``N = z^-1``, ``D = z^-1 Lhat^-1`` (Eqs. 12-13) with ``Lhat`` the 4-state balanced
        truncation of ``L``.
    fac_printed : InverseFactorization
        The same from the printed ``Lhat = z^-1 Lm``.
    f : ndarray
        The log grid of the plots, Hz: 1200 lines from :data:`F_MIN` to :data:`F_MAX`.
    fl : ndarray
        The linear grid of the PSD integrals, Hz: 12499 lines 1 Hz apart, 1 Hz to :data:`F_MAX`.
    R : dict
        Complex responses on ``f``: ``P1``, ``P2`` (nm per input unit), ``C1``, ``C2``, ``Cv``,
        ``P1hat``, ``P2hat``, ``L``, ``Lhat`` (printed), ``N``, ``D``, ``Lhat_bt`` (balanced
        truncation), ``Dp`` (``D`` of the printed ``Lhat``), ``S0 = 1/(1 + L)``,
        ``S1o = 1/(1 + P1 Cv)``, ``S2o = 1/(1 + P2 C2)`` and ``zinv`` (``z^-1``).
    RL : dict
        The same responses on ``fl``.
    """

    bench: ChenBenchmark = field(repr=False)
    printed: ChenBenchmark = field(repr=False)
    fac: yk.InverseFactorization = field(repr=False)
    fac_printed: yk.InverseFactorization = field(repr=False)
    f: np.ndarray = field(repr=False)
    fl: np.ndarray = field(repr=False)
    R: dict = field(repr=False)
    RL: dict = field(repr=False)


@dataclass(frozen=True)
class ModelChecks:
    """Cross-checks of the printed models, all computed from the printed data
    (:func:`model_checks`). Frequency-domain numbers are on stated grids; poles, zeros, orders
    and spectral radii are exact (eigenvalues of the state-space models).

    Attributes
    ----------
    vcm_gain_factor : float
        ``P1hat(1) / (Pv_d(1) Nv(1))``: the factor that matches ``Pv Nv`` to ``P1hat`` at DC.
    p1_over_p1hat_printed : float
        ``|P1 / P1hat|`` at 10 Hz with ``Pv`` as printed (implied 1).
    p1_over_p1hat_matched : float
        The same after the DC gain match.
    p2_over_p2hat : float
        ``|P2 / P2hat|`` at 10 Hz.
    p1_phase_diff_max_deg_below_1k : float
        Largest ``|angle(P1 / P1hat)|``, deg, on the log lines from 10 Hz to 1 kHz.
    baseline_rho_printed : float
        Spectral radius of the baseline closed loop ``1/(1 + L)`` with ``Pv`` as printed
        (exact; above 1: unstable).
    baseline_rho_matched : float
        The same with the VCM gain matched (below 1: stable).
    l_order : int
        States of the realisation of ``L = P1 C1 + P2 C2``.
    hsv : ndarray
        Hankel singular values of ``L``, largest first.
    l_order_minimal : int
        States of python-control's minimal realisation of ``L`` (tolerance 1e-9).
    l_order_numerical : int
        Hankel singular values above 1e-12 of the largest.
    hsv_rel : ndarray
        ``hsv / hsv[0]``.
    l_numerical_rel_err : float
        Largest ``|L_r / L - 1|`` of the balanced truncation to ``l_order_numerical`` states, on
        20000 linear lines from 1 Hz to :data:`F_MAX`.
    shared_controller_poles : ndarray
        Poles of ``C2`` that ``C1`` also has (within 1e-9).
    lhat_order : int
        States of our ``Lhat`` (4).
    bt_bound : float
        The balanced-truncation bound ``2 * sum(hsv[4:])`` on ``||L - Lhat||_inf``.
    err_bt : float
        ``max |L - Lhat|`` of our ``Lhat`` on 20000 linear lines from 1 Hz to :data:`F_MAX`.
    err_printed : float
        The same for the printed ``Lhat``.
    err_matchdc : float
        The same for the 4-state truncation with matched DC gain (``method="matchdc"``).
    poles_bt, zeros_bt : ndarray
        Poles and zeros of our ``Lhat`` (sorted, exact).
    poles_printed, zeros_printed : ndarray
        Poles and zeros of the printed ``Lhat``.
    poles_matchdc, zeros_matchdc : ndarray
        Poles and zeros of the matched-DC truncation.
    d_matchdc : float
        The feedthrough ``D`` of the matched-DC truncation.
    lm_bt_vs_printed_max_db : float
        Largest ``|dB Lm - dB Lm(printed)|`` on the log lines, dB.
    l_max_zero_modulus : float
        Largest zero modulus of ``L`` (below 1: minimum phase).
    s0_vs_s1s2_max_db : float
        Largest ``|dB S0 - dB S1o S2o|`` on the log lines, dB.
    s0_vs_s1s2_fmax_hz : float
        The log line where it occurs, Hz.
    notch_depth_db : dict
        ``{"Nv": {f_zero_hz: dB}, "Nm": {...}}``: ``|Nv|``, ``|Nm|`` at their zero frequencies
        (rounded to 0.1 Hz), dB.
    crossover_hz : float
        Crossover of the baseline ``L`` (``|L| = 1`` above 200 Hz), on the linear 1 Hz lines.
    phase_margin_deg : float
        Phase margin at that crossover, deg.
    s0_peak_db : float
        ``max |S0|`` on the linear lines, dB.
    modulus_margin : float
        ``1 / max |S0|`` on the linear lines.
    """

    vcm_gain_factor: float
    p1_over_p1hat_printed: float
    p1_over_p1hat_matched: float
    p2_over_p2hat: float
    p1_phase_diff_max_deg_below_1k: float
    baseline_rho_printed: float
    baseline_rho_matched: float
    l_order: int
    hsv: np.ndarray = field(repr=False)
    l_order_minimal: int
    l_order_numerical: int
    hsv_rel: np.ndarray = field(repr=False)
    l_numerical_rel_err: float
    shared_controller_poles: np.ndarray
    lhat_order: int
    bt_bound: float
    err_bt: float
    err_printed: float
    err_matchdc: float
    poles_bt: np.ndarray = field(repr=False)
    zeros_bt: np.ndarray = field(repr=False)
    poles_printed: np.ndarray = field(repr=False)
    zeros_printed: np.ndarray = field(repr=False)
    poles_matchdc: np.ndarray = field(repr=False)
    zeros_matchdc: np.ndarray = field(repr=False)
    d_matchdc: float
    lm_bt_vs_printed_max_db: float
    l_max_zero_modulus: float
    s0_vs_s1s2_max_db: float
    s0_vs_s1s2_fmax_hz: float
    notch_depth_db: dict = field(repr=False)
    crossover_hz: float
    phase_margin_deg: float
    s0_peak_db: float
    modulus_margin: float


@dataclass(frozen=True)
class PlantResponses:
    """Fig. 5: the continuous plant responses (:func:`plant_responses`).

    Attributes
    ----------
    f : ndarray
        The log lines of :attr:`Chapter.f`, Hz.
    Pv_printed : ndarray
        ``Pv(s)`` as printed on them, complex.
    Pv_matched : ndarray
        ``Pv(s)`` times the VCM gain factor (matched to ``P1hat``), complex.
    Pm : ndarray
        ``Pm(s)``, complex.
    vcm_gain_scale : float
        The VCM gain factor of the matched benchmark.
    """

    f: np.ndarray = field(repr=False)
    Pv_printed: np.ndarray = field(repr=False)
    Pv_matched: np.ndarray = field(repr=False)
    Pm: np.ndarray = field(repr=False)
    vcm_gain_scale: float


@dataclass(frozen=True)
class DecoupledSensitivity:
    """Fig. 7: the decoupled sensitivities with scaled actuator gains
    (:func:`decoupled_sensitivity`).

    Attributes
    ----------
    p1_gain_error, p2_gain_error : float
        The VCM and MA gains are scaled by ``1 + error`` (``P2hat`` stays printed).
    f : ndarray
        The log lines, Hz.
    S1o : ndarray
        ``1/(1 + P1 Cv)`` on them, complex.
    S2o : ndarray
        ``1/(1 + P2 C2)``, complex.
    S0 : ndarray
        The true ``1/(1 + L)`` with the scaled gains, complex.
    max_gap_db : float
        Largest ``|dB S0 - dB S1o S2o|`` on the lines, dB.
    rho : float
        Spectral radius of the baseline closed loop with these gains (exact).
    """

    p1_gain_error: float
    p2_gain_error: float
    f: np.ndarray = field(repr=False)
    S1o: np.ndarray = field(repr=False)
    S2o: np.ndarray = field(repr=False)
    S0: np.ndarray = field(repr=False)
    max_gap_db: float
    rho: float


@dataclass(frozen=True)
class BandCurves:
    """The band ``Q`` of Eq. 21 and the sensitivity with it, on a grid (:func:`band_curves`).

    Attributes
    ----------
    centres : tuple
        Band centres, Hz.
    alpha : float
        Pole radius of the bands.
    grid : str
        ``"log"`` (the 1200 log lines with the band centres added) or ``"lin"`` (the 1 Hz lines).
    lhat : str
        ``"bt"`` (our ``Lhat`` inside ``D``) or ``"printed"``.
    gain : float
        The factor ``k`` on ``Q`` (``1 - k`` is the depth at the centres).
    f : ndarray
        The grid, Hz.
    Q : ndarray
        ``k Q`` on it, complex.
    S : ndarray
        The true sensitivity with the add-on (exact formula, any mismatch ``L`` vs ``Lhat``).
    S_eq14 : ndarray
        The approximation ``S0 (1 - z^-1 Q)`` of Eq. 14.
    S0 : ndarray
        The baseline ``1/(1 + L)``.
    L : ndarray
        The baseline open loop.
    LC : ndarray
        The open loop with the add-on, ``L C~``.
    BQ, AQ : ndarray
        Numerator and denominator of ``Q`` in ascending powers of ``z^-1`` (``gain`` not
        included).
    """

    centres: tuple
    alpha: float
    grid: str
    lhat: str
    gain: float
    f: np.ndarray = field(repr=False)
    Q: np.ndarray = field(repr=False)
    S: np.ndarray = field(repr=False)
    S_eq14: np.ndarray = field(repr=False)
    S0: np.ndarray = field(repr=False)
    L: np.ndarray = field(repr=False)
    LC: np.ndarray = field(repr=False)
    BQ: np.ndarray = field(repr=False)
    AQ: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class BandDesign:
    """Figs. 8 and 9: a band add-on and its true closed loop (:func:`narrow_bands`,
    :func:`wide_bands`).

    Attributes
    ----------
    centres : tuple
        Band centres, Hz.
    alpha : float
        Pole radius of the bands.
    curves : BandCurves
        The responses on the log lines (centres added).
    rho : float
        Spectral radius of the true closed loop with the add-on (exact; NaN when not asked for).
    max_amplification_db : float
        Largest ``dB(S/S0)`` on the lines, dB.
    """

    centres: tuple
    alpha: float
    curves: BandCurves = field(repr=False)
    rho: float
    max_amplification_db: float


@dataclass(frozen=True)
class AudioPesCurves:
    """PES spectra under the audio vibration from ``|S|^2 Phi`` (:func:`audio_pes_curves`), on
    the 1 Hz lines.

    Attributes
    ----------
    centres : tuple
        Band centres, Hz.
    alpha : float
        Pole radius of the bands.
    addon : bool
        Whether ``psd_addon`` has the add-on (``False``: it equals ``psd_base``).
    f : ndarray
        The linear lines, Hz.
    psd_in : ndarray
        Disturbance PSD, nm^2/Hz.
    psd_base : ndarray
        Baseline PES PSD ``|S0|^2 Phi``, nm^2/Hz.
    psd_addon : ndarray
        PES PSD with the add-on ``|S|^2 Phi``, nm^2/Hz.
    three_sigma_base, three_sigma_addon : float
        3 sigma of the PES from the integrals of the PSDs (trapezoidal rule on the lines), nm.
    reduction_pct : float
        ``100 (1 - three_sigma_addon / three_sigma_base)``, %.
    """

    centres: tuple
    alpha: float
    addon: bool
    f: np.ndarray = field(repr=False)
    psd_in: np.ndarray = field(repr=False)
    psd_base: np.ndarray = field(repr=False)
    psd_addon: np.ndarray = field(repr=False)
    three_sigma_base: float
    three_sigma_addon: float
    reduction_pct: float


@dataclass(frozen=True)
class AudioSimulation:
    """Time-domain PES under the simulated audio vibration (:func:`simulate_audio`).

    Attributes
    ----------
    centres : tuple
        Band centres, Hz.
    alpha : float
        Pole radius of the bands.
    n : int
        Samples simulated.
    seed : int
        Seed of the disturbance record.
    skip : int
        Samples dropped before the 3-sigma values (the transient).
    pes_base : ndarray
        Baseline PES (:class:`hddlib.hardware.servo.ServoLoop`), nm, ``n`` samples.
    pes_addon : ndarray
        PES with the add-on, same disturbance record, nm.
    pes_youla_module : ndarray
        The same record filtered by :func:`hddlib.youla.addon_closed_loop` (independent check), nm.
    three_sigma_base, three_sigma_addon : float
        3 sigma of the PES after ``skip``, nm.
    reduction_pct : float
        ``100 (1 - three_sigma_addon / three_sigma_base)``, %.
    max_diff_servo_vs_youla_nm : float
        Largest ``|pes_addon - pes_youla_module|``, nm (ideally 0).
    """

    centres: tuple
    alpha: float
    n: int
    seed: int
    skip: int
    pes_base: np.ndarray = field(repr=False)
    pes_addon: np.ndarray = field(repr=False)
    pes_youla_module: np.ndarray = field(repr=False)
    three_sigma_base: float
    three_sigma_addon: float
    reduction_pct: float
    max_diff_servo_vs_youla_nm: float


@dataclass(frozen=True)
class AudioPes:
    """Fig. 10: PES spectra under the audio vibration, measured from the time records (Welch)
    and from ``|S|^2 Phi`` (:func:`audio_pes`).

    Attributes
    ----------
    simulation : AudioSimulation
        The time-domain records (``2**17`` samples, seed :data:`SEED`).
    analytic : AudioPesCurves
        The spectra from ``|S|^2 Phi`` on the 1 Hz lines.
    welch_f : ndarray
        Frequencies of the Welch spectra (8192-sample segments), Hz.
    welch_base, welch_addon : ndarray
        Welch PSDs of the baseline and add-on PES after the transient, nm^2/Hz.
    three_sigma_base, three_sigma_addon : float
        3 sigma of the simulated PES, nm.
    reduction_pct : float
        Their reduction, % (time domain).
    analytic_reduction_pct : float
        The reduction from the spectra, %.
    max_diff_servo_vs_youla_nm : float
        Largest difference between the two time-domain simulations, nm.
    """

    simulation: AudioSimulation = field(repr=False)
    analytic: AudioPesCurves = field(repr=False)
    welch_f: np.ndarray = field(repr=False)
    welch_base: np.ndarray = field(repr=False)
    welch_addon: np.ndarray = field(repr=False)
    three_sigma_base: float
    three_sigma_addon: float
    reduction_pct: float
    analytic_reduction_pct: float
    max_diff_servo_vs_youla_nm: float


@dataclass(frozen=True)
class PeakFilterDesign:
    """Peak filters in the VCM path (:func:`peak_filter_design`).

    Attributes
    ----------
    centres : tuple
        Filter centres, Hz.
    alpha : float
        Pole radius of the Youla bands whose width the filters take.
    filters : list
        The peak filters (:func:`hddlib.youla.design_peak_filters`), one per centre.
    depth_db : float
        Their design depth, dB (the deepest admissible one when searched).
    width_hz : float
        Their width, Hz.
    rho : float
        Spectral radius of the true closed loop with them (exact).
    S_log : ndarray
        Sensitivity of that closed loop on the log lines, complex.
    S_lin : ndarray or None
        The same on the 1 Hz lines (``None`` when the loop is unstable).
    """

    centres: tuple
    alpha: float
    filters: list = field(repr=False)
    depth_db: float
    width_hz: float
    rho: float
    S_log: np.ndarray = field(repr=False)
    S_lin: np.ndarray | None = field(repr=False)


@dataclass(frozen=True)
class PeakCurves:
    """Peak-filter sensitivity from the grid design (:func:`peak_curves`).

    Attributes
    ----------
    centres : tuple
        Filter centres, Hz.
    depth_db : float
        Design depth, dB.
    width_hz : float
        Width, Hz.
    f : ndarray
        The log lines, Hz.
    S : ndarray
        Sensitivity with the filters on them (from the responses, no closed-loop model).
    rho : float
        Spectral radius of the true closed loop with the filters (exact).
    """

    centres: tuple
    depth_db: float
    width_hz: float
    f: np.ndarray = field(repr=False)
    S: np.ndarray = field(repr=False)
    rho: float


@dataclass(frozen=True)
class BandStats:
    """Changes of one Fig. 11 design against the baseline, on the 1 Hz lines.

    Attributes
    ----------
    mean_change_db, max_change_db : float
        Mean and largest ``dB(S/S0)`` over the span of the bands (100 Hz beyond the outer
        centres), dB.
    gap_mean_change_db, gap_max_change_db : float
        The same over the gap :data:`FIG11_GAP_HZ` between the two groups, dB.
    gap_max_abs_change_db : float
        Largest ``|dB(S/S0)|`` over the gap, dB.
    depth_at_centres_db : ndarray
        ``dB(S/S0)`` at the centres (interpolated between the lines), dB.
    audio_reduction_pct : float
        Reduction of the 3 sigma of the PES under the audio vibration (spectra), %.
    """

    mean_change_db: float
    max_change_db: float
    gap_mean_change_db: float
    gap_max_change_db: float
    gap_max_abs_change_db: float
    depth_at_centres_db: np.ndarray
    audio_reduction_pct: float


@dataclass(frozen=True)
class SixBandComparison:
    """Fig. 11: six wide bands, the Youla add-on (full and matched depth) against peak filters
    (:func:`six_bands`).

    Attributes
    ----------
    centres : tuple
        Band centres, Hz.
    alpha : float
        Pole radius of the Youla bands.
    f : ndarray
        The log lines with the centres added, Hz.
    S0 : ndarray
        Baseline sensitivity on them.
    S_youla : ndarray
        Sensitivity with the full-depth band ``Q`` (exact zeros at the centres).
    S_youla_matched : ndarray
        With the same ``Q`` scaled by :func:`matched_gain` to the peak filters' depth.
    f_peak : ndarray
        The log lines (no centres added), Hz.
    S_peak : ndarray
        Sensitivity with the peak filters on ``f_peak``.
    depth_db : float
        Depth of the peak filters, dB.
    gain_matched : float
        The factor ``k = 1 - 10^(depth_db/20)`` of the matched Youla ``Q``.
    width_hz : float
        Width of the peak filters, Hz.
    rho_peak, rho_youla, rho_youla_matched : float
        Spectral radii of the three true closed loops (exact).
    gap_hz : tuple
        The gap between the groups, Hz (:data:`FIG11_GAP_HZ`).
    stats : dict
        ``{"youla", "youla_matched", "peak"}`` to :class:`BandStats`, on the 1 Hz lines
        (``"peak"`` absent when the peak-filter loop is unstable).
    """

    centres: tuple
    alpha: float
    f: np.ndarray = field(repr=False)
    S0: np.ndarray = field(repr=False)
    S_youla: np.ndarray = field(repr=False)
    S_youla_matched: np.ndarray = field(repr=False)
    f_peak: np.ndarray = field(repr=False)
    S_peak: np.ndarray = field(repr=False)
    depth_db: float
    gain_matched: float
    width_hz: float
    rho_peak: float
    rho_youla: float
    rho_youla_matched: float
    gap_hz: tuple
    stats: dict = field(repr=False)


@dataclass(frozen=True)
class RcCurves:
    """The repetitive ``Q`` on a grid with every harmonic on it (:func:`rc_curves`).

    Attributes
    ----------
    N, m : int
        Period (samples) and delay of ``N = z^-m``.
    alpha_N : float
        ``alpha^N``.
    q : tuple
        Taps of the zero-phase low-pass.
    f : ndarray
        Linear grid, 20 lines per harmonic spacing ``1/(N Ts)`` (every harmonic on it), preceded
        by 11 log lines from 1 Hz, Hz.
    one_minus_NQ : ndarray
        ``1 - z^-m Q`` on it, complex.
    S : ndarray
        The true sensitivity with the add-on.
    S0 : ndarray
        The baseline sensitivity.
    """

    N: int
    m: int
    alpha_N: float
    q: tuple
    f: np.ndarray = field(repr=False)
    one_minus_NQ: np.ndarray = field(repr=False)
    S: np.ndarray = field(repr=False)
    S0: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class RepetitiveFactor:
    """Fig. 13: ``|1 - z^-m Q|`` of the repetitive ``Q`` (:func:`repetitive_factor`).

    Attributes
    ----------
    N, m : int
        Period and delay.
    alpha_N : float
        ``alpha^N``.
    q : tuple
        Low-pass taps.
    curves : RcCurves
        The factor and the sensitivities on the harmonic grid.
    harmonics_hz : ndarray
        The first 39 harmonics of ``1/(N Ts)`` below :data:`F_MAX`, Hz.
    at_harmonics_db : ndarray
        ``|1 - z^-m Q|`` exactly at them, dB.
    """

    N: int
    m: int
    alpha_N: float
    q: tuple
    curves: RcCurves = field(repr=False)
    harmonics_hz: np.ndarray = field(repr=False)
    at_harmonics_db: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class RcPesAnalytic:
    """3 sigma of the PES in the RRO experiment from spectra, no simulation
    (:func:`rc_pes_analytic`).

    Attributes
    ----------
    m : int
        Delay of ``N = z^-m``.
    alpha_N : float
        ``alpha^N``.
    nrro_sigma_nm : float
        1 sigma of the assumed broadband NRRO, nm.
    addon : bool
        Whether ``three_sigma_addon`` has the add-on.
    f : ndarray
        The harmonic grid of :class:`RcCurves`, Hz.
    one_minus_NQ : ndarray
        ``1 - z^-m Q`` on it.
    S, S0 : ndarray
        Sensitivity with the add-on and baseline on it.
    three_sigma_base, three_sigma_addon : float
        ``3 sqrt(RRO lines + NRRO integral + sensor-noise integral)``, nm: the RRO from
        ``|S|`` interpolated at the harmonics, the integrals on the grid.
    normalized : float
        ``100 three_sigma_addon / three_sigma_base`` (baseline 100).
    """

    m: int
    alpha_N: float
    nrro_sigma_nm: float
    addon: bool
    f: np.ndarray = field(repr=False)
    one_minus_NQ: np.ndarray = field(repr=False)
    S: np.ndarray = field(repr=False)
    S0: np.ndarray = field(repr=False)
    three_sigma_base: float
    three_sigma_addon: float
    normalized: float


@dataclass(frozen=True)
class RroSimulation:
    """Fig. 12: the time-domain RRO experiment of Section VI (:func:`simulate_rro`).

    Attributes
    ----------
    n_rev : int
        Revolutions simulated (``N`` = :data:`RC_N` samples each).
    n_eval : int
        Last revolutions the 3-sigma values and spectra use (the paper analyses 17).
    seed : int
        Seed of the NRRO and sensor-noise records.
    t : ndarray
        Time, s.
    pes_base, pes_addon : ndarray
        PES without and with the repetitive add-on (RRO + NRRO + sensor noise), nm.
    eval_slice : slice
        The samples of the last ``n_eval`` revolutions.
    three_sigma_base, three_sigma_addon : float
        3 sigma of the PES over them, nm.
    normalized : float
        ``100 three_sigma_addon / three_sigma_base``.
    rro_only_normalized : float
        The same with the RRO alone.
    rho : float
        Largest pole modulus of the closed loop with the add-on (exact).
    order : int
        Its states.
    fft_hz : ndarray
        Frequencies of the FFT over the evaluated revolutions (DC dropped), Hz.
    fft_base, fft_addon : ndarray
        FFT amplitude spectra of the mean-removed PES there, nm.
    """

    n_rev: int
    n_eval: int
    seed: int
    t: np.ndarray = field(repr=False)
    pes_base: np.ndarray = field(repr=False)
    pes_addon: np.ndarray = field(repr=False)
    eval_slice: slice
    three_sigma_base: float
    three_sigma_addon: float
    normalized: float
    rro_only_normalized: float
    rho: float
    order: int
    fft_hz: np.ndarray = field(repr=False)
    fft_base: np.ndarray = field(repr=False)
    fft_addon: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class Table1:
    """Table I: normalised 3 sigma of the PES, baseline 100 (:func:`table1`).

    Attributes
    ----------
    header : tuple
        Column titles.
    rows : tuple
        ``(label, baseline, with the add-on)`` rows: the paper's measured drive, ours with RRO
        + NRRO + sensor noise, ours with the RRO only (simulated, rounded to 0.01).
    simulation : RroSimulation
        The simulation the rows come from.
    """

    header: tuple
    rows: tuple
    simulation: RroSimulation = field(repr=False)


@dataclass(frozen=True)
class Theorem3Curves:
    """The Eq. 18 index on the log lines (:func:`theorem3_curves`): a verdict **on the lines**
    only (they can step over a narrow peak; :func:`theorem3_exact` gives the exact one).

    Attributes
    ----------
    Q_kind : str
        The add-on, a key of :data:`THM3_KINDS`.
    scale : float
        Factor on both weights.
    gain : float or None
        Factor on the band ``Q`` (``None`` for the repetitive add-on).
    f : ndarray
        The log lines, Hz.
    W1, W2 : ndarray
        ``scale W1``, ``scale W2`` on them (VCM, MA).
    base, addon : ndarray
        The index of the baseline (``C~ = 1``) and with the add-on.
    max_base, max_addon : float
        Their largest values on the lines.
    f_max_addon : float
        The line of ``max_addon``, Hz.
    robust_on_lines : bool
        ``max_addon < 1``: robustly stable on the lines (not a certificate).
    """

    Q_kind: str
    scale: float
    gain: float | None
    f: np.ndarray = field(repr=False)
    W1: np.ndarray = field(repr=False)
    W2: np.ndarray = field(repr=False)
    base: np.ndarray = field(repr=False)
    addon: np.ndarray = field(repr=False)
    max_base: float
    max_addon: float
    f_max_addon: float
    robust_on_lines: bool


@dataclass(frozen=True)
class Theorem3Check:
    """Theorem 3 for one add-on: the index on the lines and over the whole circle
    (:func:`theorem3_check`).

    Attributes
    ----------
    Q_kind : str
        The add-on, a key of :data:`THM3_KINDS`.
    scale : float
        Factor on both weights (the index is linear in it).
    curves : Theorem3Curves
        The index on the log lines.
    exact_base, exact_addon : Theorem3Index
        Whole-circle results (exact, tolerance 1e-3) for unit weights, baseline and add-on.
    max_base_exact, max_addon_exact : float
        ``scale`` times their values.
    f_max_addon_exact : float
        Frequency of the add-on's whole-circle peak, Hz.
    """

    Q_kind: str
    scale: float
    curves: Theorem3Curves = field(repr=False)
    exact_base: yk.Theorem3Index = field(repr=False)
    exact_addon: yk.Theorem3Index = field(repr=False)
    max_base_exact: float
    max_addon_exact: float
    f_max_addon_exact: float


# ------------------------------------------------------------------------------ argument checks
def _check_bool(x, name: str) -> bool:
    if not isinstance(x, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {describe(x)}")
    return bool(x)


def _check_centres(centres, name: str = "centres") -> tuple:
    """Band centres as a tuple of floats, each strictly between 0 and Nyquist, Hz."""
    if isinstance(centres, (str, bytes)) or not np.iterable(centres):
        raise TypeError(f"{name} must be a sequence of band centres in Hz, got {describe(centres)}")
    out = tuple(check_real(c, f"{name}[{i}]", lo=0.0, hi=NYQUIST, lo_open=True, hi_open=True, unit="Hz")
                for i, c in enumerate(centres))
    if not out:
        raise ValueError(f"{name} must hold at least one band centre")
    return out


def _check_alpha(alpha, name: str = "alpha") -> float:
    return check_real(alpha, name, lo=0.0, hi=1.0, lo_open=True, hi_open=True)


def _check_q(q) -> tuple:
    if isinstance(q, (str, bytes)) or not np.iterable(q):
        raise TypeError(f"q must be a sequence of low-pass taps, got {describe(q)}")
    out = tuple(check_real(x, f"q[{i}]") for i, x in enumerate(q))
    if not out:
        raise ValueError("q must hold at least one tap")
    return out


def _check_rc(N, m, alpha_N, q) -> tuple:
    return (check_int(N, "N", min_value=1), check_int(m, "m", min_value=1), _check_alpha(alpha_N, "alpha_N"),
            _check_q(q))


def _check_kind(Q_kind, allowed) -> str:
    return check_choice(Q_kind, "Q_kind", tuple(allowed))


# ------------------------------------------------------------------------------ chapter data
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
    """The benchmark (VCM gain matched), its factorisations and the shared frequency responses.

    Returns
    -------
    Chapter
        Cached: one object per process.
    """
    b = chen_benchmark("matched")
    p = chen_benchmark("printed")
    fac = yk.inverse_factorization(b.L, 4)
    facp = yk.inverse_factorization(Lhat=b.Lhat)
    f = np.geomspace(F_MIN, F_MAX, 1200)
    fl = np.linspace(1.0, F_MAX, 12499)
    return Chapter(b, p, fac, facp, f, fl, _responses(b, fac, facp, f), _responses(b, fac, facp, fl))


@functools.lru_cache(maxsize=1)
def model_checks() -> ModelChecks:
    """Cross-checks of the printed models, all computed from the printed data.

    Returns
    -------
    ModelChecks
        Low-frequency gain ratios, the VCM gain factor, baseline spectral radii (printed and
        matched), the order of ``L``, its Hankel singular values, our ``Lhat`` against the printed
        one, the decoupling gap, the notch depths and the baseline loop numbers. Cached.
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
    out["shared_controller_poles"] = np.array([z for z in pc2 if np.min(np.abs(pc1 - z)) < 1e-9])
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
    return ModelChecks(**out)


@functools.lru_cache(maxsize=1)
def plant_responses() -> PlantResponses:
    """Fig. 5: ``Pv(s)`` as printed and matched, and ``Pm(s)``, on the log lines.

    Returns
    -------
    PlantResponses
        Cached.
    """
    ch = chapter()
    return PlantResponses(ch.f, evaluate(ch.printed.Pv, ch.f), evaluate(ch.bench.Pv, ch.f),
                          evaluate(ch.bench.Pm, ch.f), float(ch.bench.vcm_gain_scale))


def decoupled_sensitivity(p2_gain_error: float = 0.0, p1_gain_error: float = 0.0) -> DecoupledSensitivity:
    """Fig. 7: ``S1o``, ``S2o``, their product and the true ``S0`` with the MA and VCM gains
    scaled by ``1 + error`` while ``P2hat`` stays printed (what the decoupling depends on).

    Parameters
    ----------
    p2_gain_error, p1_gain_error : float
        Relative gain errors of the MA and the VCM, above -1.

    Returns
    -------
    DecoupledSensitivity
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        A gain error that is not a real number above -1.
    """
    return _decoupled_sensitivity(check_real(p2_gain_error, "p2_gain_error", lo=-1.0, lo_open=True),
                                  check_real(p1_gain_error, "p1_gain_error", lo=-1.0, lo_open=True))


@functools.lru_cache(maxsize=32)
def _decoupled_sensitivity(p2_gain_error: float, p1_gain_error: float) -> DecoupledSensitivity:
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
    gap = float(np.max(np.abs(db(S0) - db(S1 * S2))))
    return DecoupledSensitivity(p1_gain_error, p2_gain_error, f, S1, S2, S0, gap, rho)


# ------------------------------------------------------------------------------ band designs
def addon_stable(Q, fac=None) -> float:
    """Spectral radius of the true closed loop (benchmark ``L``) with the add-on ``Q`` (exact).

    Parameters
    ----------
    Q : LTI
        The add-on's ``Q`` (discrete, ``dt`` = :data:`TS`).
    fac : InverseFactorization, optional
        The factorisation (default: :attr:`Chapter.fac`).

    Returns
    -------
    float
        Below 1: stable.
    """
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


def band_curves(centres, alpha, grid: str = "log", lhat: str = "bt", gain: float = 1.0) -> BandCurves:
    """The band ``Q`` of Eq. 21 (times ``gain``), the true sensitivity ``S`` (exact formula, any
    mismatch), the Eq. 14 approximation ``S0 (1 - z^-1 Q)`` and the open loop ``L C~`` on a grid
    (milliseconds: it combines the cached responses of :func:`chapter`).

    Parameters
    ----------
    centres : sequence of float
        Band centres, Hz, strictly between 0 and Nyquist.
    alpha : float
        Pole radius, in (0, 1).
    grid : str
        ``"log"`` (the log lines, with the centres added so that the notches show their depth)
        or ``"lin"`` (the 1 Hz lines).
    lhat : str
        ``"bt"`` (our ``Lhat`` inside ``D``) or ``"printed"``.
    gain : float
        ``k``; ``k < 1`` limits the depth at the centres to ``1 - k``
        (``1 - z^-1 k Q = 1 - k`` there).

    Returns
    -------
    BandCurves
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    """
    return _band_curves(_check_centres(centres), _check_alpha(alpha), check_choice(grid, "grid", ("log", "lin")),
                        check_choice(lhat, "lhat", ("bt", "printed")), check_real(gain, "gain"))


@functools.lru_cache(maxsize=64)
def _band_curves(centres: tuple, alpha: float, grid: str, lhat: str, gain: float) -> BandCurves:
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
    return BandCurves(centres, alpha, grid, lhat, gain, f, Qf, S, S14, R["S0"], R["L"], R["L"] * Ct, BQ, AQ)


def narrow_bands(centres=FIG8_CENTRES, alpha: float = FIG8_ALPHA, check_stability: bool = True) -> BandDesign:
    """Fig. 8: ``n = 3`` narrow bands (Eq. 21) and the true closed loop with them.

    Parameters
    ----------
    centres : sequence of float
        Band centres, Hz (default :data:`FIG8_CENTRES`).
    alpha : float
        Pole radius (default :data:`FIG8_ALPHA`).
    check_stability : bool
        Compute the spectral radius of the true closed loop (else NaN).

    Returns
    -------
    BandDesign
        Cached per argument set (shared with :func:`wide_bands`).

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    """
    return _band_design(_check_centres(centres), _check_alpha(alpha), _check_bool(check_stability, "check_stability"))


def wide_bands(centres=FIG9_CENTRES, alpha: float = FIG9_ALPHA, check_stability: bool = True) -> BandDesign:
    """Fig. 9: two wide bands at the audio-vibration peaks and the true closed loop with them.

    Parameters
    ----------
    centres : sequence of float
        Band centres, Hz (default :data:`FIG9_CENTRES`).
    alpha : float
        Pole radius (default :data:`FIG9_ALPHA`).
    check_stability : bool
        Compute the spectral radius of the true closed loop (else NaN).

    Returns
    -------
    BandDesign
        Cached per argument set (shared with :func:`narrow_bands`).

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    """
    return _band_design(_check_centres(centres), _check_alpha(alpha), _check_bool(check_stability, "check_stability"))


@functools.lru_cache(maxsize=32)
def _band_design(centres: tuple, alpha: float, check_stability: bool) -> BandDesign:
    c = _band_curves(centres, alpha, "log", "bt", 1.0)
    rho = addon_stable(yk.band_q(centres, alpha, TS)) if check_stability else float("nan")
    amp = float(np.max(db(c.S) - db(c.S0)))
    return BandDesign(centres, alpha, c, rho, amp)


# ------------------------------------------------------------------------------ audio PES (Fig. 10)
@functools.lru_cache(maxsize=1)
def _audio():
    return dist.audio_vibration()


def audio_pes_curves(centres=FIG9_CENTRES, alpha: float = FIG9_ALPHA, addon: bool = True) -> AudioPesCurves:
    """PES PSD ``|S|^2 Phi_audio`` with and without the band add-on on the 1 Hz lines, and the
    3-sigma values from its integral (no simulation; milliseconds).

    Parameters
    ----------
    centres : sequence of float
        Band centres, Hz (default :data:`FIG9_CENTRES`).
    alpha : float
        Pole radius (default :data:`FIG9_ALPHA`).
    addon : bool
        ``False``: the "add-on" PSD is the baseline's.

    Returns
    -------
    AudioPesCurves
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    """
    return _audio_pes_curves(_check_centres(centres), _check_alpha(alpha), _check_bool(addon, "addon"))


@functools.lru_cache(maxsize=32)
def _audio_pes_curves(centres: tuple, alpha: float, addon: bool) -> AudioPesCurves:
    ch = chapter()
    c = _band_curves(centres, alpha, "lin", "bt", 1.0)
    psd = _audio().psd(ch.fl)
    P0 = np.abs(c.S0) ** 2 * psd
    P1 = np.abs(c.S if addon else c.S0) ** 2 * psd
    s0 = 3 * np.sqrt(np.trapezoid(P0, ch.fl))
    s1 = 3 * np.sqrt(np.trapezoid(P1, ch.fl))
    return AudioPesCurves(centres, alpha, addon, ch.fl, psd, P0, P1, float(s0), float(s1),
                          float(100 * (1 - s1 / s0)))


def _loops(Q=None, fac=None):
    ch = chapter()
    b = ch.bench
    kw = dict(structure="decoupled", pzt_model=b.P2hat, Ts=TS)
    if Q is None:
        return servo.ServoLoop(b.P1, b.Cv, b.P2, b.C2, **kw)
    fac = fac or ch.fac
    return servo.ServoLoop(b.P1, b.Cv, b.P2, b.C2, addon=yk.youla_addon(Q, fac.N, fac.D, TS), **kw)


def simulate_audio(centres=FIG9_CENTRES, alpha: float = FIG9_ALPHA, n: int = 2**17, seed: int = SEED) -> AudioSimulation:
    """Time-domain PES under the simulated audio vibration with and without the band add-on
    (:class:`hddlib.hardware.servo.ServoLoop`, same disturbance record), plus the independent
    check: the same record filtered by :func:`hddlib.youla.addon_closed_loop` (must agree).

    Parameters
    ----------
    centres : sequence of float
        Band centres, Hz (default :data:`FIG9_CENTRES`).
    alpha : float
        Pole radius (default :data:`FIG9_ALPHA`).
    n : int
        Samples, more than twice the 2000-sample transient.
    seed : int
        Seed of the disturbance record (default :data:`SEED`).

    Returns
    -------
    AudioSimulation
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    """
    return _simulate_audio(_check_centres(centres), _check_alpha(alpha), check_int(n, "n", min_value=2 * _AUDIO_SKIP + 1),
                           check_int(seed, "seed", min_value=0))


@functools.lru_cache(maxsize=4)
def _simulate_audio(centres: tuple, alpha: float, n: int, seed: int) -> AudioSimulation:
    Q = yk.band_q(centres, alpha, TS)
    d = _audio().sample(n, TS, np.random.default_rng(seed))
    r0 = _loops().simulate(n, runout=d)
    r1 = _loops(Q).simulate(n, runout=d)
    ch = chapter()
    cl = ssbal(yk.addon_closed_loop(ch.bench.L, ch.fac.N, ch.fac.D, Q))
    mats = tuple(np.asarray(m, dtype=float) for m in (cl.A, cl.B, cl.C, cl.D))
    y = servo.simulate_ss(mats, d[:, None])[:, 0]  # PES = S d (y = L u + d, PES = y here)
    skip = _AUDIO_SKIP
    s0, s1 = servo.three_sigma(r0.pes[skip:]), servo.three_sigma(r1.pes[skip:])
    return AudioSimulation(centres, alpha, n, seed, skip, r0.pes, r1.pes, y, s0, s1, 100 * (1 - s1 / s0),
                           float(np.max(np.abs(r1.pes - y))))


def audio_pes(centres=FIG9_CENTRES, alpha: float = FIG9_ALPHA) -> AudioPes:
    """Fig. 10: PES spectra under the simulated audio vibration with and without the add-on:
    Welch spectra of the time-domain records (:func:`simulate_audio`, ``2**17`` samples, seed
    :data:`SEED`) and the analytic ``|S|^2 Phi`` (:func:`audio_pes_curves`).

    Parameters
    ----------
    centres : sequence of float
        Band centres, Hz (default :data:`FIG9_CENTRES`).
    alpha : float
        Pole radius (default :data:`FIG9_ALPHA`).

    Returns
    -------
    AudioPes
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    """
    return _audio_pes(_check_centres(centres), _check_alpha(alpha))


@functools.lru_cache(maxsize=4)
def _audio_pes(centres: tuple, alpha: float) -> AudioPes:
    sim = _simulate_audio(centres, alpha, 2**17, SEED)
    an = _audio_pes_curves(centres, alpha, True)
    f0, p0 = servo.pes_spectrum(sim.pes_base[sim.skip:], TS, nperseg=8192)
    _, p1 = servo.pes_spectrum(sim.pes_addon[sim.skip:], TS, nperseg=8192)
    return AudioPes(sim, an, f0, p0, p1, sim.three_sigma_base, sim.three_sigma_addon, sim.reduction_pct,
                    an.reduction_pct, sim.max_diff_servo_vs_youla_nm)


# ------------------------------------------------------------------------------ Fig. 11
def peak_filter_design(centres=FIG11_CENTRES, alpha: float = FIG11_ALPHA, depth_db: float | None = None,
                       width_hz: float | None = None) -> PeakFilterDesign:
    """Peak filters in the VCM path at the Fig. 11 centres.

    The width is the band width of the Youla design ``(1 - alpha)/(pi Ts)`` unless given;
    ``depth_db=None`` searches the deepest of -1, -2, ..., -20 dB for which the true closed loop
    is stable and ``max |S|`` (on the log lines) stays within :data:`PEAK_SENS_LIMIT_DB` of the
    baseline peak (the Youla design is stable at any depth).

    Parameters
    ----------
    centres : sequence of float
        Filter centres, Hz (default :data:`FIG11_CENTRES`).
    alpha : float
        Pole radius of the Youla bands whose width the filters take.
    depth_db : float, optional
        Design depth, dB, below 0 (default: the search above).
    width_hz : float, optional
        Width, Hz, positive.

    Returns
    -------
    PeakFilterDesign
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    RuntimeError
        No admissible depth down to -1 dB (not cached).
    """
    centres, alpha = _check_centres(centres), _check_alpha(alpha)
    depth = check_real(depth_db, "depth_db", hi=0.0, hi_open=True, unit="dB", none_ok=True)
    w = check_real(width_hz, "width_hz", lo=0.0, lo_open=True, unit="Hz", none_ok=True)
    return _peak_filter_design(centres, alpha, depth, (1 - alpha) / (np.pi * TS) if w is None else w)


def _peak_loop(filters, b):
    """The true closed loop ``1/(1 + L)`` with the peak filters ``filters`` in the VCM path."""
    one = control.ss([], [], [], [[1.0]], TS)
    F = filters[0]
    for x in filters[1:]:
        F = F + x
    Lp = control.parallel(control.series(control.parallel(ssbal(control.ss(F)), one), control.ss(b.C1), b.P1),
                          control.series(control.ss(b.C2), b.P2))
    return Lp, one


@functools.lru_cache(maxsize=8)
def _peak_filter_design(centres: tuple, alpha: float, depth_db: float | None, w: float) -> PeakFilterDesign:
    ch = chapter()
    b = ch.bench

    def build(depth):
        fl, _ = yk.design_peak_filters(ch.RL["S0"], ch.RL["P1"] * ch.RL["C1"], ch.fl, centres, depth, w, TS)
        Lp, one = _peak_loop(fl, b)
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
    return PeakFilterDesign(centres, alpha, fl, depth, w, rho, evaluate(cl, ch.f),
                            evaluate(cl, ch.fl) if rho < 1 else None)


def peak_curves(centres=FIG11_CENTRES, depth_db: float = -6.0, width_hz: float = 159.0) -> PeakCurves:
    """Peak-filter sensitivity on the log lines from the grid design (no closed-loop frequency
    evaluation) and the spectral radius of the true closed loop (tens of ms).

    Parameters
    ----------
    centres : sequence of float
        Filter centres, Hz.
    depth_db : float
        Design depth, dB, below 0.
    width_hz : float
        Width, Hz, positive.

    Returns
    -------
    PeakCurves
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    """
    return _peak_curves(_check_centres(centres), check_real(depth_db, "depth_db", hi=0.0, hi_open=True, unit="dB"),
                        check_real(width_hz, "width_hz", lo=0.0, lo_open=True, unit="Hz"))


@functools.lru_cache(maxsize=32)
def _peak_curves(centres: tuple, depth_db: float, width_hz: float) -> PeakCurves:
    ch = chapter()
    b = ch.bench
    fl, S = yk.design_peak_filters(ch.R["S0"], ch.R["P1"] * ch.R["C1"], ch.f, centres, depth_db, width_hz, TS)
    Lp, one = _peak_loop(fl, b)
    A = np.asarray(control.feedback(one, Lp).A)
    return PeakCurves(centres, depth_db, width_hz, ch.f, S, float(np.max(np.abs(np.linalg.eigvals(A)))))


def _band_stats(f, S, S0, lo, hi):
    m = (f >= lo) & (f <= hi)
    d = db(S[m]) - db(S0[m])
    return float(np.mean(d)), float(np.max(d))


def matched_gain(depth_db: float) -> float:
    """The factor ``k`` that gives the band ``Q`` of Eq. 21 the depth ``depth_db`` at its centres:
    ``1 - z^-1 k Q = 1 - k`` there, so ``k = 1 - 10^(depth_db/20)`` (``Q`` keeps its poles).

    Parameters
    ----------
    depth_db : float
        The depth, dB, below 0 (an attenuation).

    Returns
    -------
    float
        ``k`` in (0, 1).
    """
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


def six_bands(centres=FIG11_CENTRES, alpha: float = FIG11_ALPHA, depth_db: float | None = None) -> SixBandComparison:
    """Fig. 11: six wide bands, the Youla add-on against six peak filters in the VCM path.

    Three designs: the full-depth band ``Q`` of Eq. 21 (exact zeros at the centres), the same
    ``Q`` scaled by :func:`matched_gain` to the peak filters' depth (a comparison at matched
    depth), and the peak filters of :func:`peak_filter_design`.

    Parameters
    ----------
    centres : sequence of float
        Band centres, Hz (default :data:`FIG11_CENTRES`).
    alpha : float
        Pole radius (default :data:`FIG11_ALPHA`).
    depth_db : float, optional
        Depth of the peak filters, dB (default: the deepest admissible).

    Returns
    -------
    SixBandComparison
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    """
    return _six_bands(_check_centres(centres), _check_alpha(alpha),
                      check_real(depth_db, "depth_db", hi=0.0, hi_open=True, unit="dB", none_ok=True))


@functools.lru_cache(maxsize=4)
def _six_bands(centres: tuple, alpha: float, depth_db: float | None) -> SixBandComparison:
    ch = chapter()
    pf = _peak_filter_design(centres, alpha, depth_db, (1 - alpha) / (np.pi * TS))
    k = matched_gain(pf.depth_db)
    c = _band_curves(centres, alpha, "log", "bt", 1.0)
    cm = _band_curves(centres, alpha, "log", "bt", k)
    lo, hi = min(centres) - 100, max(centres) + 100
    gl, gh = FIG11_GAP_HZ
    cl_ = _band_curves(centres, alpha, "lin", "bt", 1.0)
    clm = _band_curves(centres, alpha, "lin", "bt", k)
    S0l = ch.RL["S0"]
    stats = {}
    for tag, S in (("youla", cl_.S), ("youla_matched", clm.S), ("peak", pf.S_lin)):
        if S is None:
            continue
        mean, mx = _band_stats(ch.fl, S, S0l, lo, hi)
        gmean, gmx = _band_stats(ch.fl, S, S0l, gl, gh)
        m = (ch.fl >= gl) & (ch.fl <= gh)
        stats[tag] = BandStats(mean, mx, gmean, gmx, float(np.max(np.abs(db(S[m]) - db(S0l[m])))),
                               _at(ch.fl, S, S0l, np.asarray(centres, dtype=float)), _audio_reduction(S, S0l, ch.fl))
    return SixBandComparison(
        centres, alpha, c.f, c.S0, c.S, cm.S, ch.f, pf.S_log, pf.depth_db, k, pf.width_hz, pf.rho,
        addon_stable(yk.band_q(centres, alpha, TS)), addon_stable(k * yk.band_q(centres, alpha, TS)), (gl, gh), stats)


# ------------------------------------------------------------------------------ repetitive (Figs. 12-13, Table I)
@functools.lru_cache(maxsize=4)
def _fac_m(m: int):
    ch = chapter()
    return ch.fac if m == ch.fac.m else yk.inverse_factorization(Lhat=ch.fac.Lhat, m=m)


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


def rc_curves(N: int = RC_N, m: int = RC_M, alpha_N: float = RC_ALPHA_N, q=RC_Q) -> RcCurves:
    """``1 - z^-m Q`` for the repetitive ``Q`` of Section VI and the true sensitivity with it, on
    a grid with every harmonic on it.

    Parameters
    ----------
    N : int
        Period, samples (default :data:`RC_N`).
    m : int
        Delay of ``N = z^-m`` (default :data:`RC_M`).
    alpha_N : float
        ``alpha^N``, in (0, 1).
    q : sequence of float
        Taps of the zero-phase low-pass (default :data:`RC_Q`).

    Returns
    -------
    RcCurves
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    """
    return _rc_curves(*_check_rc(N, m, alpha_N, q))


@functools.lru_cache(maxsize=32)
def _rc_curves(N: int, m: int, alpha_N: float, q: tuple) -> RcCurves:
    num, den = yk.repetitive_q_coefficients(N, m, alpha_N, q)
    R, f = _rc_grid(N, m)
    Qf = np.polyval(num[::-1], R["zinv"]) / np.polyval(den[::-1], R["zinv"])
    Nf = R["zinv"] ** m
    return RcCurves(N, m, alpha_N, q, f, 1 - Nf * Qf, yk.sensitivity_exact(R["L"], Nf, R["D"], Qf), R["S0"])


def repetitive_factor(N: int = RC_N, m: int = RC_M, alpha_N: float = RC_ALPHA_N, q=RC_Q) -> RepetitiveFactor:
    """Fig. 13: ``|1 - z^-m Q|`` for the repetitive ``Q``, on the harmonic grid and exactly at the
    first 39 harmonics.

    Parameters
    ----------
    N, m, alpha_N, q
        As in :func:`rc_curves`.

    Returns
    -------
    RepetitiveFactor
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values of :func:`rc_curves`.
    """
    return _repetitive_factor(*_check_rc(N, m, alpha_N, q))


@functools.lru_cache(maxsize=32)
def _repetitive_factor(N: int, m: int, alpha_N: float, q: tuple) -> RepetitiveFactor:
    c = _rc_curves(N, m, alpha_N, q)
    harm = np.arange(1, 40) / (N * TS)
    harm = harm[harm < F_MAX]
    zq = yk.zinv_response(*yk.repetitive_q_coefficients(N, m, alpha_N, q), harm, TS)
    g = db(1 - np.exp(-2j * np.pi * harm * TS * m) * zq)
    return RepetitiveFactor(N, m, alpha_N, q, c, harm, g)


def rc_pes_analytic(m: int = RC_M, alpha_N: float = RC_ALPHA_N, nrro_sigma_nm: float = NRRO_SIGMA_NM,
                    addon: bool = True) -> RcPesAnalytic:
    """3 sigma of the PES in the RRO experiment from spectra (no simulation): RRO lines
    ``sum |S(k f0)|^2 A_k^2/2`` + NRRO ``int |S|^2 Phi`` + sensor noise ``int |1-S|^2 Phi_n``, with
    ``N`` = :data:`RC_N` and ``q`` = :data:`RC_Q`.

    Parameters
    ----------
    m : int
        Delay of ``N = z^-m``.
    alpha_N : float
        ``alpha^N``, in (0, 1).
    nrro_sigma_nm : float
        1 sigma of the broadband NRRO, nm, at least 0 (default :data:`NRRO_SIGMA_NM`).
    addon : bool
        ``False``: the "add-on" value is the baseline's.

    Returns
    -------
    RcPesAnalytic
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    """
    return _rc_pes_analytic(check_int(m, "m", min_value=1), _check_alpha(alpha_N, "alpha_N"),
                            check_real(nrro_sigma_nm, "nrro_sigma_nm", lo=0.0, unit="nm"), _check_bool(addon, "addon"))


@functools.lru_cache(maxsize=32)
def _rc_pes_analytic(m: int, alpha_N: float, nrro_sigma_nm: float, addon: bool) -> RcPesAnalytic:
    c = _rc_curves(RC_N, m, alpha_N, RC_Q)
    f = c.f
    rro = dist.chen_rro(N=RC_N, Ts=TS)
    hk = rro.harmonics_hz
    out = {}
    for key, S in (("base", c.S0), ("addon", c.S if addon else c.S0)):
        Sk = np.interp(hk, f, np.real(S)) + 1j * np.interp(hk, f, np.imag(S))
        v_rro = float(np.sum(np.abs(Sk) ** 2 * rro.line_powers()))
        nr = dist.RunoutSpectrum.from_sigma(nrro_sigma_nm, NRRO_CORNER_HZ, TS) if nrro_sigma_nm > 0 else None
        v_nrro = float(np.trapezoid(np.abs(S) ** 2 * nr.psd(f), f)) if nr is not None else 0.0
        sn = dist.ieej_sensor_noise(Ts=TS)
        v_n = float(np.trapezoid(np.abs(1 - S) ** 2 * sn.psd(f), f))
        out[key] = 3 * np.sqrt(v_rro + v_nrro + v_n)
    return RcPesAnalytic(m, alpha_N, nrro_sigma_nm, addon, f, c.one_minus_NQ, c.S, c.S0, out["base"], out["addon"],
                         100 * out["addon"] / out["base"])


def _rro_disturbances():
    return [dist.chen_rro(N=RC_N, Ts=TS), dist.RunoutSpectrum.from_sigma(NRRO_SIGMA_NM, NRRO_CORNER_HZ, TS)]


def simulate_rro(n_rev: int = 300, n_eval: int = 17, seed: int = SEED) -> RroSimulation:
    """Time-domain RRO experiment of Section VI on the benchmark: repeatable runout at the
    harmonics of ``1/(N Ts)`` plus an assumed broadband NRRO and sensor noise, baseline and with
    the repetitive add-on (``N = 310``, ``m = 2``, ``alpha^N = 0.99``, ``q = (z + 2 + z^-1)/4``).

    Parameters
    ----------
    n_rev : int
        Revolutions simulated.
    n_eval : int
        Last revolutions of the 3-sigma values and spectra (the paper analyses 17), at most
        ``n_rev``.
    seed : int
        Seed of the NRRO and noise records (default :data:`SEED`).

    Returns
    -------
    RroSimulation
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    """
    n_rev = check_int(n_rev, "n_rev", min_value=1)
    n_eval = check_int(n_eval, "n_eval", min_value=1, max_value=n_rev)
    return _simulate_rro(n_rev, n_eval, check_int(seed, "seed", min_value=0))


@functools.lru_cache(maxsize=2)
def _simulate_rro(n_rev: int, n_eval: int, seed: int) -> RroSimulation:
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
    pb, pa = r0.pes[ev], r1.pes[ev]
    k = pb.size
    fr = np.fft.rfftfreq(k, TS)[1:]
    A0 = 2 * np.abs(np.fft.rfft(pb - pb.mean()))[1:] / k
    A1 = 2 * np.abs(np.fft.rfft(pa - pa.mean()))[1:] / k
    return RroSimulation(n_rev, n_eval, seed, r0.time, r0.pes, r1.pes, ev, s0, s1, 100 * s1 / s0, 100 * q1 / q0,
                         l1.max_pole_modulus, l1.order, fr, A0, A1)


@functools.lru_cache(maxsize=1)
def table1() -> Table1:
    """Table I: normalised 3 sigma of the PES (baseline = 100), the paper's measured drive and
    ours (:func:`simulate_rro` with its defaults).

    Returns
    -------
    Table1
        Cached.
    """
    sim = _simulate_rro(300, 17, SEED)
    header = ("", "baseline", "with proposed algorithm")
    rows = (("paper (WD drive, measured)", 100.0, 44.99),
            ("ours: RRO + NRRO + sensor noise", 100.0, round(sim.normalized, 2)),
            ("ours: RRO only", 100.0, round(sim.rro_only_normalized, 2)))
    return Table1(header, rows, sim)


# ------------------------------------------------------------------------------ Theorem 3
def weight(spec) -> control.TransferFunction:
    """Multiplicative weight from ``(low, high, corner_hz)`` (first order, Tustin;
    :func:`hddlib.youla.multiplicative_weight`).

    Parameters
    ----------
    spec : tuple of float
        ``(low, high, corner_hz)``, e.g. :data:`W1_SPEC`.

    Returns
    -------
    TransferFunction
        Discrete, ``dt`` = :data:`TS`.
    """
    low, high, corner = spec
    return yk.multiplicative_weight(low, high, corner, TS)


def _band_gain(Q_kind: str, gain):
    """The factor on the band ``Q`` of a band add-on (default 1; the matched gain for
    ``"fig11_matched"``)."""
    gain = check_real(gain, "gain", none_ok=True)
    if gain is None:
        gain = matched_gain(peak_filter_design().depth_db) if Q_kind == "fig11_matched" else 1.0
    return gain


def theorem3_curves(Q_kind: str = "fig9", scale: float = 1.0, gain: float | None = None) -> Theorem3Curves:
    """The Eq. 18 index on the log lines for the baseline (``C~ = 1``) and with an add-on,
    weights ``scale * W_i`` (a verdict on the lines; milliseconds).

    Parameters
    ----------
    Q_kind : str
        A key of :data:`THM3_KINDS`.
    scale : float
        Factor on both weights, positive.
    gain : float, optional
        Factor on the band ``Q`` (default 1; for ``"fig11_matched"`` the peak filters' matched
        gain). Not for ``"rc"``.

    Returns
    -------
    Theorem3Curves
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    """
    Q_kind = _check_kind(Q_kind, THM3_KINDS)
    scale = check_real(scale, "scale", lo=0.0, lo_open=True)
    if Q_kind == "rc":
        if gain is not None:
            raise ValueError("gain applies to the band add-ons only, not to Q_kind='rc'")
    else:
        gain = _band_gain(Q_kind, gain)
    return _theorem3_curves(Q_kind, scale, gain)


@functools.lru_cache(maxsize=32)
def _theorem3_curves(Q_kind: str, scale: float, gain: float | None) -> Theorem3Curves:
    ch = chapter()
    R = ch.R
    W1 = scale * evaluate(weight(W1_SPEC), ch.f)
    W2 = scale * evaluate(weight(W2_SPEC), ch.f)
    if Q_kind in _BAND_KINDS:
        cen, al = _BAND_KINDS[Q_kind]
        BQ, AQ = yk.band_q_coefficients(cen, al, TS)
        Qf = gain * np.polyval(BQ[::-1], R["zinv"]) / np.polyval(AQ[::-1], R["zinv"])
        Ct = (1 + R["D"] * Qf) / (1 - R["zinv"] * Qf)
    else:
        num, den = yk.repetitive_q_coefficients(RC_N, RC_M, RC_ALPHA_N, RC_Q)
        Qf = np.polyval(num[::-1], R["zinv"]) / np.polyval(den[::-1], R["zinv"])
        D = evaluate(_fac_m(RC_M).D, ch.f)
        Ct = (1 + D * Qf) / (1 - R["zinv"] ** RC_M * Qf)
    base = yk.theorem3_index(R["P1"], R["P2"], R["C1"], R["C2"], W1, W2)
    add = yk.theorem3_index(R["P1"], R["P2"], Ct * R["C1"], Ct * R["C2"], W1, W2)
    # verdict on the 1200 log lines only (they can step over a peak: the repetitive add-on's is
    # 0.26 Hz wide); the verdict of Theorem 3 is theorem3_exact's
    return Theorem3Curves(Q_kind, scale, gain, ch.f, W1, W2, base, add, float(base.max()), float(add.max()),
                          float(ch.f[np.argmax(add)]), bool(add.max() < 1.0))


def _thm3_addon(Q_kind: str, gain: float | None = None, q=None):
    """The add-on controller ``C~`` of ``Q_kind`` (state space, one copy of ``Q``); ``None`` for
    ``"base"``. ``q`` replaces the repetitive low-pass (``Q_kind="rc"``)."""
    ch = chapter()
    if Q_kind == "base":
        return None
    if Q_kind in _BAND_KINDS:
        cen, al = _BAND_KINDS[Q_kind]
        if gain is None:
            gain = matched_gain(peak_filter_design().depth_db) if Q_kind == "fig11_matched" else 1.0
        Q = control.ss(gain * yk.band_q(cen, al, TS))
        return yk.youla_controller(ch.fac.N, ch.fac.D, Q)
    if Q_kind == "rc":
        fac = _fac_m(RC_M)
        Q = yk.repetitive_q(RC_N, RC_M, RC_ALPHA_N, TS, RC_Q if q is None else tuple(q))
        return yk.youla_controller(fac.N, fac.D, Q)
    raise ValueError(f"Q_kind must be 'base' or one of {sorted(THM3_KINDS)}, got {Q_kind!r}")


def theorem3_exact(Q_kind: str = "fig9", gain: float | None = None, q=None, tol: float = 1e-3) -> yk.Theorem3Index:
    """Theorem 3 over the whole unit circle from the state-space models (exact):
    :func:`hddlib.youla.theorem3_index_exact` with the weights :data:`W1_SPEC`, :data:`W2_SPEC`,
    the Eq. 18 peak bracketed to ``tol`` and the verdict.

    The index is linear in a common weight scale: ``scale * value``. Seconds for the band
    add-ons, about half a minute for the repetitive one (310 states).

    Parameters
    ----------
    Q_kind : str
        ``"base"`` (``C~ = 1``) or a key of :data:`THM3_KINDS`.
    gain : float, optional
        Factor on the band ``Q``, as in :func:`theorem3_curves` (band add-ons only).
    q : sequence of float, optional
        Replaces the repetitive low-pass :data:`RC_Q` (``"rc"`` only).
    tol : float
        Relative tolerance of the bracket, in (0, 0.5).

    Returns
    -------
    Theorem3Index
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    """
    Q_kind = _check_kind(Q_kind, ("base", *THM3_KINDS))
    tol = check_real(tol, "tol", lo=0.0, hi=0.5, lo_open=True, hi_open=True)
    if Q_kind in _BAND_KINDS:
        gain = _band_gain(Q_kind, gain)
    elif gain is not None:
        raise ValueError(f"gain applies to the band add-ons only, not to Q_kind={Q_kind!r}")
    if Q_kind == "rc":
        q = RC_Q if q is None else _check_q(q)
    elif q is not None:
        raise ValueError(f"q applies to Q_kind='rc' only, not to Q_kind={Q_kind!r}")
    return _theorem3_exact(Q_kind, gain, q, tol)


@functools.lru_cache(maxsize=16)
def _theorem3_exact(Q_kind: str, gain: float | None, q: tuple | None, tol: float) -> yk.Theorem3Index:
    b = chapter().bench
    return yk.theorem3_index_exact(b.P1, b.P2, b.C1, b.C2, weight(W1_SPEC), weight(W2_SPEC),
                                   _thm3_addon(Q_kind, gain, q), tol=tol)


def theorem3_check(Q_kind: str = "fig9", scale: float = 1.0) -> Theorem3Check:
    """Robust stability (Theorem 3, Eq. 18) of the baseline and add-on loops with the weights
    ``scale * W_i``: the index on the lines (:func:`theorem3_curves`) and over the whole circle
    (:func:`theorem3_exact`, exact).

    Parameters
    ----------
    Q_kind : str
        A key of :data:`THM3_KINDS`.
    scale : float
        Factor on both weights, positive.

    Returns
    -------
    Theorem3Check
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        An argument outside the values above.
    """
    Q_kind = _check_kind(Q_kind, THM3_KINDS)
    return _theorem3_check(Q_kind, check_real(scale, "scale", lo=0.0, lo_open=True))


@functools.lru_cache(maxsize=32)
def _theorem3_check(Q_kind: str, scale: float) -> Theorem3Check:
    c = theorem3_curves(Q_kind, scale)
    eb, ea = theorem3_exact("base"), theorem3_exact(Q_kind)
    return Theorem3Check(Q_kind, scale, c, eb, ea, scale * eb.value, scale * ea.value, ea.freq_hz)


# ------------------------------------------------------------------------------ metrics
def metrics() -> dict:
    """The chapter's numbers as ``python -m hddlib reproduce chen`` records them, all from the
    cached results above.

    Returns
    -------
    dict
        ``{name: hddlib.reproduce.Metric}``; each ``note`` says what the number is and whether it
        is exact (whole circle, eigenvalues) or on a grid.
    """
    from ..reproduce import Metric

    d8, d9, d10, d11 = narrow_bands(), wide_bands(), audio_pes(), six_bands()
    sim = table1().simulation
    d13 = repetitive_factor()
    dt = theorem3_check().curves
    mc = model_checks()
    ch_ = chapter()
    M = {
        "p1_over_p1hat_lowfreq_gain": Metric(mc.p1_over_p1hat_printed, 1.0, "", "|Pv Nv / P1hat| at 10 Hz, printed Pv (implied 1)"),
        "p1_over_p1hat_lowfreq_gain_matched": Metric(mc.p1_over_p1hat_matched, 1.0, "", "after the DC gain match"),
        "p2_over_p2hat_lowfreq_gain": Metric(mc.p2_over_p2hat, 1.0, "", "|Pm Nm / P2hat| at 10 Hz"),
        "vcm_gain_factor": Metric(mc.vcm_gain_factor, None, "", "P1hat(1)/(Pv_d(1) Nv(1))"),
        "baseline_closed_loop_spectral_radius": Metric(mc.baseline_rho_matched, None, "", "VCM gain matched (stable)"),
        "baseline_closed_loop_spectral_radius_printed": Metric(mc.baseline_rho_printed, None, "", "printed Pv: unstable"),
        "s0_vs_s1s2_max_db": Metric(mc.s0_vs_s1s2_max_db, None, "dB", "max |dB S0 - dB S1o S2o|"),
        "l_order": Metric(mc.l_order, 24, "", "states of L = P1 C1 + P2 C2"),
        "lhat_order": Metric(mc.lhat_order, 4, "", "balanced truncation"),
        "lhat_bt_hinf_error": Metric(mc.err_bt, None, "", f"bound 2*tail HSV = {mc.bt_bound:.3g}"),
        "lhat_printed_hinf_error": Metric(mc.err_printed, None, "", "printed Lhat against our L"),
        "lm_bt_vs_printed_max_db": Metric(mc.lm_bt_vs_printed_max_db, None, "dB", "max |dB difference| of our Lm against the printed Lm (the paper prints Lm, no error)"),
        "crossover_hz": Metric(mc.crossover_hz, None, "Hz", "|L| = 1"),
        "baseline_phase_margin_deg": Metric(mc.phase_margin_deg, None, "deg", "at the crossover"),
        "baseline_s0_peak_db": Metric(mc.s0_peak_db, None, "dB", "max |S0|"),
    }
    for nm, dd in mc.notch_depth_db.items():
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
    M["fig8_max_amplification_db"] = Metric(d8.max_amplification_db, None, "dB", "max dB(S/S0)")
    M["fig9_max_amplification_db"] = Metric(d9.max_amplification_db, None, "dB", "max dB(S/S0)")
    M["fig9_closed_loop_spectral_radius"] = Metric(d9.rho, None, "", "true L with add-on")
    M["audio_pes_3sigma_reduction_pct"] = Metric(d10.reduction_pct, 42.3, "%", "time-domain, simulated audio vibration")
    M["audio_pes_3sigma_reduction_pct_analytic"] = Metric(d10.analytic_reduction_pct, 42.3, "%", "integral of |S|^2 PSD")
    M["audio_pes_3sigma_baseline_nm"] = Metric(d10.three_sigma_base, None, "nm", "")
    M["servo_vs_youla_pes_max_diff_nm"] = Metric(d10.max_diff_servo_vs_youla_nm, None, "nm", "two independent simulations, ideally 0 (not a paper number)")
    M["peak_filter_depth_db"] = Metric(d11.depth_db, None, "dB", "deepest depth (1 dB steps), stable, max|S| within 3 dB of max|S0|")
    M["peak_filter_closed_loop_spectral_radius"] = Metric(d11.rho_peak, None, "", "")
    st = d11.stats
    M["youla_six_band_mean_change_db"] = Metric(st["youla"].mean_change_db, None, "dB", "mean dB(S/S0) over the bands' span")
    M["peak_six_band_mean_change_db"] = Metric(st["peak"].mean_change_db, None, "dB", "")
    M["youla_six_band_max_change_db"] = Metric(st["youla"].max_change_db, None, "dB", "amplification inside the span")
    M["peak_six_band_max_change_db"] = Metric(st["peak"].max_change_db, None, "dB", "")
    if "peak" in st:
        M["youla_six_band_audio_reduction_pct"] = Metric(st["youla"].audio_reduction_pct, None, "%", "")
        M["peak_six_band_audio_reduction_pct"] = Metric(st["peak"].audio_reduction_pct, None, "%", "")
        M["youla_matched_six_band_audio_reduction_pct"] = Metric(
            st["youla_matched"].audio_reduction_pct, None, "%", "Youla Q scaled to the peak filters' depth")
        M["peak_gap_max_change_db"] = Metric(st["peak"].gap_max_change_db, None, "dB",
                                             "max dB(S/S0), 1.3-1.9 kHz, between the band groups")
    M["youla_matched_gain"] = Metric(d11.gain_matched, None, "", "k = 1 - 10^(depth/20)")
    M["youla_matched_six_band_mean_change_db"] = Metric(st["youla_matched"].mean_change_db, None, "dB",
                                                       "mean dB(S/S0) over the bands' span, matched depth")
    M["youla_gap_max_abs_change_db"] = Metric(st["youla"].gap_max_abs_change_db, None, "dB",
                                              "max |dB(S/S0)|, 1.3-1.9 kHz, full-depth Youla (S ~ S0)")
    M["youla_matched_gap_max_abs_change_db"] = Metric(st["youla_matched"].gap_max_abs_change_db, None, "dB",
                                                      "same, matched depth")
    M["rro_normalized_3sigma"] = Metric(sim.normalized, 44.99, "", "RRO + assumed NRRO + sensor noise, last 17 revolutions")
    M["rro_only_normalized_3sigma"] = Metric(sim.rro_only_normalized, None, "", "RRO alone")
    M["rc_closed_loop_spectral_radius"] = Metric(sim.rho, None, "", "")
    M["rc_max_at_harmonics_below_1khz_db"] = Metric(float(np.max(d13.at_harmonics_db[d13.harmonics_hz < 1000])), None, "dB", "|1 - z^-m Q|")
    M["thm3_index_max_baseline"] = Metric(dt.max_base, None, "", "Eq. 18, < 1 means robustly stable")
    M["thm3_index_max_addon_fig9"] = Metric(dt.max_addon, None, "", "on the 1200 log lines")
    for kind in ("base", *THM3_KINDS):
        M[f"thm3_index_exact_{kind}"] = Metric(theorem3_exact(kind).value, None, "",
                                               "Eq. 18 peak over the whole circle (exact, tol 1e-3)")
    for kind in ("fig11", "fig11_matched", "rc"):
        M[f"thm3_index_max_addon_{kind}"] = Metric(theorem3_curves(kind).max_addon, None, "",
                                                  f"Eq. 18, {THM3_KINDS[kind]}")
    M["l_order_minimal"] = Metric(mc.l_order_minimal, None, "", "minimal realisation of L (tol 1e-9)")
    M["l_order_numerical"] = Metric(mc.l_order_numerical, None, "", "Hankel singular values > 1e-12 of the largest")
    return M


#: The cached computations of this module (bound once: :func:`clear_caches` empties these even
#: when a test has replaced a module attribute).
_CACHED = (chapter, model_checks, plant_responses, _decoupled_sensitivity, _band_curves, _band_design, _audio,
           _audio_pes_curves, _simulate_audio, _audio_pes, _peak_filter_design, _peak_curves, _six_bands, _fac_m,
           _rc_grid, _rc_curves, _repetitive_factor, _rc_pes_analytic, _simulate_rro, table1, _theorem3_curves,
           _theorem3_exact, _theorem3_check)


def clear_caches() -> None:
    """Empty every cache of this module (the next call recomputes)."""
    for fn in _CACHED:
        fn.cache_clear()
