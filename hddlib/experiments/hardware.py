"""The chapter "The simulated drive": its actuators, populations, disturbances, rig measurements,
baseline loop and PES, apart from their drawing.

Everything the chapter computes (``hddlib.figures.hardware`` takes these results and draws them):

* :func:`actuators`: the IEEJ benchmark VCM and PZT, continuous and ZOH (:class:`Actuators`);
* :func:`chen_fig05`: Fig. 5 of Chen & Tomizuka, the printed VCM and micro-actuator
  (:class:`ChenFig05`);
* :func:`population`: product variability, 5 VCM + 5 PZT units and the 36 PZT suspensions
  (:class:`Population`);
* :func:`disturbances`: the disturbance spectra and the Welch spectra of seeded records drawn from
  them (:class:`DisturbanceSpectra`);
* :func:`rig_noise`, :func:`measured_frfs`, :func:`frf_errors`, :func:`frf_comparison`,
  :func:`frf_widget_cache`: rig measurements on :data:`FRF_GRID` and their errors against the true
  ZOH responses (:class:`RigMeasurement`, :class:`FRFErrors`, :class:`FRFComparison`);
* :func:`baseline`, :func:`baseline_loop`, :func:`baseline_cases`: the baseline controller, its
  loop on the nominal plant and on the nine IEEJ cases (:class:`Baseline`, :class:`BaselineLoop`,
  :class:`BaselineCases`, :class:`CaseCheck`);
* :func:`baseline_pes`, :func:`pes_spectra`: PES records of the baseline loop under the IEEJ
  disturbances, their spectrum and its prediction (:class:`PESRecord`, :class:`PESSpectra`);
* :func:`sim_speed`: the simulator's rate (:class:`SimSpeed`);
* :func:`metrics`: the numbers ``python -m hddlib reproduce hardware`` records.

Verdicts: nothing here is certified over the whole unit circle (the chapter does that with
:func:`hddlib.hardware.ieej_example.case_certificates`). Margins and peaks are **on a stated
grid**, rig errors **on the excited lines**, and PES levels are estimates from **finite simulated
records** (or, for the predictions, integrals of closed-loop responses times PSDs on a grid). Each
field says which it is.

Caching: every function that computes a result is cached per process and per argument set
(``functools.lru_cache``, arguments checked and normalised first, so that ``measured_frfs()`` and
``measured_frfs(16, None, 3, "multisine")`` share one entry); a call that raises is not cached.
:func:`sim_speed` and :func:`metrics` measure times and are never cached. :func:`clear_caches`
empties the caches. The results are frozen dataclasses, shared between callers: do not modify
their arrays in place. Every random draw has an explicit seed (:data:`SEED` by default).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass, field

import numpy as np

from ..frequency import FRFData, db, evaluate, linear_grid
from ..hardware import (
    DEFAULT_SPREAD,
    IEEJ_CASES,
    IEEJ_FAN_MODES,
    IEEJ_KP_VCM,
    TS_IEEJ,
    ServoLoop,
    as_discrete,
    audio_vibration,
    bagherieh_noise,
    bagherieh_runout,
    baseline_controller,
    double_integrator_weights,
    dual_stage_sets,
    frequency_response,
    ieej_disturbances,
    ieej_dual_stage,
    ieej_fan_vibration,
    ieej_rotational_vibration,
    ieej_rro,
    ieej_sensor_noise,
    loop_margins,
    measure_frf,
    modal_ss,
    pes_spectrum,
    suspension_population,
    three_sigma,
)
from ..hardware import models as _models
from ..hardware.chen_benchmark import chen_benchmark
from ..validation import check_choice, check_int, check_real

__all__ = [
    "SEED", "FRF_GRID", "N_AVG_LOW", "N_AVG_HIGH", "TARGET_RMS_NM", "SECTORS", "WIDGET_AVERAGES",
    "WIDGET_SENSOR_NM",
    "Actuators", "ChenFig05", "Population", "DisturbanceSpectra", "FRFErrors", "RigMeasurement",
    "FRFComparison", "Baseline", "BaselineLoop", "CaseCheck", "BaselineCases", "PESRecord",
    "PESSpectra", "SimSpeed",
    "actuators", "chen_fig05", "population", "disturbances", "rig_noise", "measured_frfs",
    "frf_errors", "frf_comparison", "frf_widget_cache", "baseline", "baseline_loop",
    "baseline_cases", "baseline_pes", "pes_spectra", "sim_speed", "metrics", "clear_caches",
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
#: Servo sectors per revolution of the IEEJ drive: PES samples per revolution.
SECTORS = 420
#: Slider values of the chapter's FRF widget; :func:`frf_widget_cache` measures them all up front.
WIDGET_AVERAGES = (1, 4, 16, 64)
WIDGET_SENSOR_NM = (0.0, 0.79, 2.0, 5.0)

_EXCITATIONS = ("multisine", "sweep")
_STRUCTURES = ("decoupled", "siso")
#: Welch segment lengths of the disturbance and PES spectra, samples.
_NPERSEG_DIST, _NPERSEG_PES = 4096, 8192


# ------------------------------------------------------------------------------------ results
@dataclass(frozen=True)
class Actuators:
    """The IEEJ benchmark actuators (room temperature, case 2), continuous and ZOH (:func:`actuators`).

    Attributes
    ----------
    f : ndarray
        Grid of the ZOH responses, Hz: 2000 log-spaced points from 10 Hz to 0.999 Nyquist.
    f_c : ndarray
        Grid of the continuous responses, Hz: 2500 log-spaced points from 10 Hz to 60 kHz (past
        Nyquist, where the PZT's 40-46 kHz modes lie).
    vcm_c, pzt_c : ndarray
        Continuous responses on ``f_c`` (VCM in nm per input unit, PZT in nm/nm), exact values of
        the models on the grid.
    vcm_d, pzt_d : ndarray
        ZOH responses at ``Ts`` on ``f``, exact values of the discrete models on the grid.
    Ts : float
        Sampling time, s (1/(120*420)).
    """

    f: np.ndarray
    f_c: np.ndarray
    vcm_c: np.ndarray
    pzt_c: np.ndarray
    vcm_d: np.ndarray
    pzt_d: np.ndarray
    Ts: float


@dataclass(frozen=True)
class ChenFig05:
    """Fig. 5 of Chen & Tomizuka: the printed VCM ``Pv(s)`` and micro-actuator ``Pm(s)``
    (:func:`chen_fig05`).

    Attributes
    ----------
    f_c : ndarray
        Grid of the continuous responses, Hz: 1500 log-spaced points from 10 Hz to 20 kHz.
    f_d : ndarray
        Grid of the ZOH responses, Hz: 1500 log-spaced points from 10 Hz to 0.999 Nyquist.
    Pv, Pm : ndarray
        Continuous responses on ``f_c``; ``Pv`` with its printed gain (the chapter's note).
    Pv_d, Pm_d : ndarray
        ZOH responses at the printed ``Ts`` on ``f_d``.
    Ts : float
        The printed sampling time, s (0.04 ms).
    """

    f_c: np.ndarray
    f_d: np.ndarray
    Pv: np.ndarray
    Pm: np.ndarray
    Pv_d: np.ndarray
    Pm_d: np.ndarray
    Ts: float


@dataclass(frozen=True)
class Population:
    """Product variability (:func:`population`).

    Attributes
    ----------
    f : ndarray
        Grid of the unit sets, Hz: 800 log-spaced points from 100 Hz to 0.999 Nyquist.
    vcm, pzt : ndarray
        Shape ``(5, 800)``: ZOH responses of the 5 VCM and 5 PZT units of
        :func:`~hddlib.hardware.population.dual_stage_sets` at the IEEJ rate, on ``f``.
    vcm_nominal, pzt_nominal : ndarray
        ZOH responses of the nominal IEEJ VCM and PZT on ``f``.
    Ts : float
        Sampling time of the unit sets, s.
    spread_scale : float
        Factor on every standard deviation of the default
        :class:`~hddlib.hardware.population.Spread` (0: copies of the nominal model).
    seed : int
        Seed of both populations.
    f_susp : ndarray or None
        Grid of the suspensions, Hz: 800 log-spaced points from 100 Hz to 49 kHz; ``None`` when
        the suspensions were left out.
    susp : ndarray or None
        Shape ``(n_arms * n_per_arm, 800)``: continuous responses of the PZT suspensions of
        :func:`~hddlib.hardware.population.suspension_population` (rig models, nm/V) on
        ``f_susp``, arm by arm; ``None`` when left out.
    n_arms, n_per_arm : int
        E-block arms and suspensions per arm (4 and 9).
    """

    f: np.ndarray
    vcm: np.ndarray
    pzt: np.ndarray
    vcm_nominal: np.ndarray
    pzt_nominal: np.ndarray
    Ts: float
    spread_scale: float
    seed: int
    f_susp: np.ndarray | None
    susp: np.ndarray | None
    n_arms: int
    n_per_arm: int


@dataclass(frozen=True)
class DisturbanceSpectra:
    """Disturbance spectra and Welch spectra of seeded records drawn from them (:func:`disturbances`).

    Attributes
    ----------
    f : ndarray
        Grid of the model PSDs, Hz: 3000 log-spaced points from 10 Hz to 0.999 Nyquist.
    Ts : float
        Sampling time of the records, s (the IEEJ rate).
    n, seed : int
        Samples of each record and the seed of the one generator they are drawn from in turn.
    psd : dict
        ``{name: ndarray}``: the one-sided model PSD of each random disturbance on ``f``
        (nm²/Hz at the head and at the sensor; benchmark input units²/Hz at the VCM input).
    welch : dict
        ``{name: (freq_hz, psd)}``: Welch spectrum of the record of each (Hann window, 4096
        samples).
    sigma_model, sigma_series : dict
        ``{name: float}``: the standard deviation of the model (its PSD integrated at ``Ts``) and
        of the record, for every random disturbance and the RRO (``"RRO (IEEJ-like)"``, last).
    at_vcm_input : tuple of str
        The names of ``psd`` that enter at the VCM input (the others at the head or the sensor).
    rro_f : ndarray
        RRO harmonics, Hz (multiples of the 120 Hz spindle frequency).
    rro_power : ndarray
        Power of each harmonic divided by the Welch bin ``welch_bin_hz`` (nm²/Hz): where a line
        stands against the Welch spectra.
    welch_bin_hz : float
        The Welch bin, ``1/(4096 Ts)`` Hz.
    """

    f: np.ndarray
    Ts: float
    n: int
    seed: int
    psd: dict
    welch: dict
    sigma_model: dict
    sigma_series: dict
    at_vcm_input: tuple
    rro_f: np.ndarray
    rro_power: np.ndarray
    welch_bin_hz: float


@dataclass(frozen=True)
class FRFErrors:
    """Relative errors ``|Ĝ/G - 1|`` of a VCM and a PZT measurement against the true ZOH responses
    of the nominal IEEJ plant (:func:`frf_errors`), **on the excited lines**.

    Attributes
    ----------
    vcm, pzt : ndarray
        The error on each excited line of the VCM and of the PZT measurement.
    median_vcm, median_pzt : float
        Their medians.
    median : float
        The median over the lines of both.
    """

    vcm: np.ndarray
    pzt: np.ndarray
    median_vcm: float
    median_pzt: float
    median: float


@dataclass(frozen=True)
class RigMeasurement:
    """One rig experiment on the nominal IEEJ VCM and PZT (:func:`measured_frfs`).

    Attributes
    ----------
    vcm : FRFData
        The VCM, measured closed loop around the rig's 100 Hz lead loop, lines weighted by
        :func:`~hddlib.hardware.rig.double_integrator_weights` (multisine); ``meta`` holds the
        rig's settings (``loop``, ``samples``, ``line_spacing_hz``, ...).
    pzt : FRFData
        The PZT, measured open loop (flat multisine).
    errors : FRFErrors
        Their relative errors on the excited lines.
    n_avg : int
        Averaged periods.
    sensor_sigma_nm : float or None
        White sensor noise, nm (1σ); ``None``: the NSS-rule sensor noise of
        :func:`~hddlib.hardware.disturbances.ieej_sensor_noise` (0.79 nm).
    seed : int
        Seed of the rig.
    excitation : str
        ``"multisine"`` or ``"sweep"``.
    """

    vcm: FRFData
    pzt: FRFData
    errors: FRFErrors
    n_avg: int
    sensor_sigma_nm: float | None
    seed: int
    excitation: str


@dataclass(frozen=True)
class FRFComparison:
    """Rig measurements with several numbers of averages against the true ZOH responses
    (:func:`frf_comparison`).

    Attributes
    ----------
    n_avgs : tuple of int
        The numbers of averages, in the order given.
    sensor_sigma_nm : float or None
        Sensor noise of every measurement (``None``: the NSS rule), nm.
    seed : int
        Seed of the rig.
    measurements : dict
        ``{n_avg: RigMeasurement}``, errors included (on the excited lines).
    f_true : ndarray
        Grid of the true responses, Hz: 2000 log-spaced points from 10 Hz to 0.999 Nyquist.
    vcm_true, pzt_true : ndarray
        ZOH responses of the nominal IEEJ VCM and PZT on ``f_true``.
    """

    n_avgs: tuple
    sensor_sigma_nm: float | None
    seed: int
    measurements: dict
    f_true: np.ndarray
    vcm_true: np.ndarray
    pzt_true: np.ndarray


@dataclass(frozen=True)
class Baseline:
    """The nominal IEEJ plant and the baseline controller (:func:`baseline`).

    Attributes
    ----------
    plant : DualStagePlant
        The IEEJ drive, case 2 (room temperature, nominal PZT gain).
    controller : BaselineController
        :func:`~hddlib.hardware.baseline.baseline_controller` designed on ``plant``.
    margins : dict
        ``{"vcm", "pzt", "dual": Margins}``: margins of the VCM loop, the PZT loop and the
        dual-stage open loop, **on a grid** of 8000 log-spaced points from 1 Hz to 0.9995 Nyquist.
    """

    plant: object = field(repr=False)
    controller: object = field(repr=False)
    margins: dict


@dataclass(frozen=True)
class BaselineLoop:
    """The baseline controller's loop on the nominal plant, 1 Hz to Nyquist (:func:`baseline_loop`).

    Attributes
    ----------
    f : ndarray
        Grid, Hz: 4000 log-spaced points from 1 Hz to 0.9995 Nyquist.
    Pv, Pm : ndarray
        Effective VCM and PZT responses seen by the controller (multirate hold included) on ``f``.
    Kv, Km : ndarray
        VCM and PZT compensators on ``f``.
    S, T : ndarray
        Dual-stage sensitivity and complementary sensitivity ``T = 1 - S`` on ``f``.
    L : ndarray
        Dual-stage open loop ``L = 1/S - 1`` on ``f``.
    Sv, Sm : ndarray
        Decoupled factors: ``1/(1 + Pv Kv)`` (the VCM loop alone, the single-stage loop) and
        ``1/(1 + Pm Km)`` (the PZT loop alone).
    vcm_path, pzt_path : ndarray
        The two terms of ``L``: ``Pv Kv (1 + z^-1 Km)`` and ``Pm Km``.
    margins : dict
        The margins of :attr:`Baseline.margins` (on their 8000-point grid).
    fan_modes_hz : tuple of float
        Frequencies of the strongest fan-vibration modes (gain >= 2 in
        :data:`~hddlib.hardware.disturbances.IEEJ_FAN_MODES`), Hz.
    Ts : float
        Sampling time, s.
    """

    f: np.ndarray
    Pv: np.ndarray
    Pm: np.ndarray
    Kv: np.ndarray
    Km: np.ndarray
    S: np.ndarray
    T: np.ndarray
    L: np.ndarray
    Sv: np.ndarray
    Sm: np.ndarray
    vcm_path: np.ndarray
    pzt_path: np.ndarray
    margins: dict
    fan_modes_hz: tuple
    Ts: float


@dataclass(frozen=True)
class CaseCheck:
    """The baseline controller on one IEEJ plant case (a row of :class:`BaselineCases`).

    Attributes
    ----------
    label : str
        The benchmark's name of the case (e.g. ``"RT/PZT+0%"``).
    margins : hddlib.hardware.baseline.Margins
        Margins of the dual-stage loop, **on the grid** of :attr:`BaselineCases.f`.
    s_peak_db, t_peak_db : float
        Largest ``|S|`` and ``|T|`` on that grid, dB.
    pole_radius : float
        Largest closed-loop pole modulus (exact, from the loop's state-space model; < 1: stable).
    """

    label: str
    margins: object
    s_peak_db: float
    t_peak_db: float
    pole_radius: float


@dataclass(frozen=True)
class BaselineCases:
    """The baseline controller on the nine IEEJ plant cases, the true models (:func:`baseline_cases`).

    Attributes
    ----------
    f : ndarray
        Grid, Hz: ``n_grid`` log-spaced points from 1 Hz to 0.99995 Nyquist.
    n_grid : int
        Its size.
    cases : dict
        ``{case number 1..9: CaseCheck}``.
    worst_gm_db, worst_pm_deg : float
        Smallest gain margin (dB) and phase margin (deg) over the cases, **on the grid**.
    worst_s_peak_db, worst_t_peak_db : float
        Largest ``|S|`` and ``|T|`` over the cases, dB, on the grid.
    max_pole_radius : float
        Largest closed-loop pole modulus over the cases (exact).
    """

    f: np.ndarray
    n_grid: int
    cases: dict
    worst_gm_db: float
    worst_pm_deg: float
    worst_s_peak_db: float
    worst_t_peak_db: float
    max_pole_radius: float


@dataclass(frozen=True)
class PESRecord:
    """A simulated record of the baseline loop under the IEEJ disturbances (:func:`baseline_pes`).

    Attributes
    ----------
    result : ServoResult
        The time records, ``n + cut`` samples (nm; ``meta["sensor_sigma_nm"]`` the noise level).
    cut : int
        Samples of the start-up transient at the start of ``result`` (``n // 20``): use
        ``result.pes[cut:]``.
    n, seed : int
        Samples after the transient and the seed of the disturbances.
    sensor_sigma_nm : float
        White sensor noise, nm (1σ); 0: none.
    structure : str
        ``"decoupled"`` (dual stage) or ``"siso"`` (the single-stage VCM loop, PZT off).
    """

    result: object = field(repr=False)
    cut: int
    n: int
    seed: int
    sensor_sigma_nm: float
    structure: str


@dataclass(frozen=True)
class PESSpectra:
    """The baseline PES, its Welch spectrum and its prediction (:func:`pes_spectra`).

    Attributes
    ----------
    Ts : float
        Sampling time, s.
    samples_per_rev : int
        PES samples per revolution (:data:`SECTORS`).
    n, seed : int
        Samples of each record (after the transient) and the seed of the disturbances.
    sensor_sigma_nm : float
        White sensor noise of the records, nm (1σ).
    pes, pes_single : ndarray
        The dual-stage PES and the single-stage (VCM loop, PZT off) PES under the same
        disturbances, transient removed, nm.
    f, psd : ndarray
        Welch spectrum of ``pes`` (Hann window, 8192 samples), Hz and nm²/Hz.
    f_pred, psd_pred : ndarray
        The prediction ``Σ |closed-loop response|² × PSD`` of the random parts (run-out,
        rotational vibration, sensor noise) on the Welch bins without DC and Nyquist, nm²/Hz.
    rro_f, rro_pred : ndarray
        RRO harmonics below the last bin (Hz) and their predicted Welch peaks: a line's power
        through ``|S|²`` over the Hann window's noise bandwidth (1.5 bins), nm²/Hz.
    three_sigma, three_sigma_single : float
        PES 3σ of the records, dual and single stage, nm (estimates from finite records).
    pzt_stroke_3sigma, pzt_stroke_max : float
        3σ and largest magnitude of the PZT stroke in the dual-stage record, nm.
    """

    Ts: float
    samples_per_rev: int
    n: int
    seed: int
    sensor_sigma_nm: float
    pes: np.ndarray
    pes_single: np.ndarray
    f: np.ndarray
    psd: np.ndarray
    f_pred: np.ndarray
    psd_pred: np.ndarray
    rro_f: np.ndarray
    rro_pred: np.ndarray
    three_sigma: float
    three_sigma_single: float
    pzt_stroke_3sigma: float
    pzt_stroke_max: float


@dataclass(frozen=True)
class SimSpeed:
    """Rate of :meth:`~hddlib.hardware.servo.ServoLoop.simulate` (:func:`sim_speed`); a timing on
    this machine, never cached.

    Attributes
    ----------
    samples_per_second : float
        ``n / best_seconds``.
    order : int
        Order of the simulated loop (30).
    n : int
        Samples simulated in each run.
    best_seconds : float
        Fastest of 3 runs, s.
    """

    samples_per_second: float
    order: int
    n: int
    best_seconds: float


# ------------------------------------------------------------------------------------ helpers
def _grid(Ts: float, f_min: float = 10.0, n: int = 2000) -> np.ndarray:
    return np.geomspace(f_min, 0.999 * 0.5 / Ts, n)


def _sigma(sensor_sigma_nm, none_ok: bool = True) -> float | None:
    return check_real(sensor_sigma_nm, "sensor_sigma_nm", lo=0.0, unit="nm", none_ok=none_ok)


def _seed(seed) -> int:
    return check_int(seed, "seed", min_value=0)


def _bool(x, name: str) -> bool:
    if not isinstance(x, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {x!r} ({type(x).__name__})")
    return bool(x)


# ------------------------------------------------------------------------------------ actuators
def actuators() -> Actuators:
    """The IEEJ benchmark actuators (room temperature, case 2): continuous model and its ZOH
    discretisation at ``Ts = 1/(120*420)`` s, up to 60 kHz and to the 25.2 kHz Nyquist frequency.

    Returns
    -------
    Actuators
        Cached (one entry).
    """
    return _actuators()


@functools.lru_cache(maxsize=1)
def _actuators() -> Actuators:
    p = ieej_dual_stage()
    f = _grid(p.Ts)
    fc = np.geomspace(10.0, 60000.0, 2500)
    return Actuators(f, fc, evaluate(p.vcm, fc), evaluate(p.pzt, fc), frequency_response(p.vcm_d, f),
                     frequency_response(p.pzt_d, f), p.Ts)


def chen_fig05() -> ChenFig05:
    """Fig. 5 of Chen & Tomizuka: the printed VCM ``Pv(s)`` and micro-actuator ``Pm(s)``
    (continuous, :func:`~hddlib.hardware.chen_benchmark.chen_benchmark` ``("printed")``) and their
    ZOH discretisation at the printed ``Ts = 0.04 ms`` (Nyquist 12.5 kHz).

    Returns
    -------
    ChenFig05
        Cached (one entry).
    """
    return _chen_fig05()


@functools.lru_cache(maxsize=1)
def _chen_fig05() -> ChenFig05:
    b = chen_benchmark("printed")
    fc = np.geomspace(10.0, 20000.0, 1500)
    fd = _grid(b.Ts, n=1500)
    return ChenFig05(fc, fd, evaluate(b.Pv, fc), evaluate(b.Pm, fc), frequency_response(b.Pv_d, fd),
                     frequency_response(b.Pm_d, fd), b.Ts)


# ------------------------------------------------------------------------------------ population
def population(spread_scale: float = 1.0, seed: int = SEED, with_suspensions: bool = True) -> Population:
    """Product variability: 5 VCM and 5 PZT units of
    :func:`~hddlib.hardware.population.dual_stage_sets` (ZOH, IEEJ rate) around the nominal model,
    and the 36 PZT suspensions (4 arms x 9) of
    :func:`~hddlib.hardware.population.suspension_population` (continuous rig models).

    Parameters
    ----------
    spread_scale : float
        Multiplies every standard deviation of the default
        :class:`~hddlib.hardware.population.Spread` (>= 0; 0 gives copies of the nominal model).
    seed : int
        Seed of both populations (each is drawn from its own generator).
    with_suspensions : bool
        Include the suspensions (``False`` leaves ``f_susp`` and ``susp`` ``None``).

    Returns
    -------
    Population
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        ``spread_scale`` not a finite number >= 0, ``seed`` not an integer >= 0,
        ``with_suspensions`` not a bool.
    """
    s = check_real(spread_scale, "spread_scale", lo=0.0)
    return _population(s, _seed(seed), _bool(with_suspensions, "with_suspensions"))


@functools.lru_cache(maxsize=16)
def _population(spread_scale: float, seed: int, with_suspensions: bool) -> Population:
    sp = DEFAULT_SPREAD.scaled(spread_scale) if spread_scale != 1.0 else DEFAULT_SPREAD
    sets = dual_stage_sets(5, seed=seed, spread=sp)
    p = ieej_dual_stage()
    f = _grid(p.Ts, f_min=100.0, n=800)
    fr = frequency_response
    n_arms, n_per_arm = 4, 9
    f_susp = susp = None
    if with_suspensions:
        units = suspension_population(n_arms, n_per_arm, seed=seed, spread=sp)
        f_susp = np.geomspace(100.0, 49000.0, 800)
        susp = np.array([evaluate(u, f_susp) for u in units])
    return Population(f, np.array([fr(u.vcm_d, f) for u in sets]), np.array([fr(u.pzt_d, f) for u in sets]),
                      fr(p.vcm_d, f), fr(p.pzt_d, f), p.Ts, spread_scale, seed, f_susp, susp, n_arms, n_per_arm)


# ------------------------------------------------------------------------------------ disturbances
def disturbances(n: int = 2**18, seed: int = SEED) -> DisturbanceSpectra:
    """Disturbance spectra with the Welch spectra of seeded records drawn from each: at the head,
    the IEEJ fan-induced vibration, audio vibration, Bagherieh-shaped run-out ``R``; at the sensor,
    the NSS-rule sensor noise and Bagherieh-shaped ``N``; at the VCM input, the IEEJ rotational
    vibration; and the IEEJ-like RRO, a line spectrum (its record repeats every revolution).

    Parameters
    ----------
    n : int
        Samples of each record, >= 4096 (one Welch segment).
    seed : int
        Seed of the generator the records are drawn from, in turn.

    Returns
    -------
    DisturbanceSpectra
        Cached per argument set.

    Raises
    ------
    TypeError, ValueError
        ``n`` not an integer >= 4096, ``seed`` not an integer >= 0.
    """
    return _disturbances(check_int(n, "n", min_value=_NPERSEG_DIST), _seed(seed))


@functools.lru_cache(maxsize=4)
def _disturbances(n: int, seed: int) -> DisturbanceSpectra:
    Ts = TS_IEEJ
    rng = np.random.default_rng(seed)
    f = _grid(Ts, f_min=10.0, n=3000)
    items = [("fan-induced vibration (IEEJ)", ieej_fan_vibration()),
             ("audio vibration", audio_vibration()),
             ("run-out R (Bagherieh shape)", bagherieh_runout()),
             ("sensor noise (NSS rule)", ieej_sensor_noise()),
             ("measurement noise N (Bagherieh shape)", bagherieh_noise()),
             ("rotational vibration (IEEJ)", ieej_rotational_vibration())]
    psd, welch, sigma_model, sigma_series = {}, {}, {}, {}
    for name, d in items:
        psd[name] = d.psd(f)
        x = d.sample(n, Ts, rng)
        welch[name] = pes_spectrum(x, Ts, nperseg=_NPERSEG_DIST)
        sigma_model[name] = float(np.sqrt(d.variance(Ts)))
        sigma_series[name] = float(np.std(x))
    rro = ieej_rro()
    x = np.tile(rro.sample(SECTORS, Ts, None), n // SECTORS + 1)[:n]
    sigma_series["RRO (IEEJ-like)"] = float(np.std(x))
    sigma_model["RRO (IEEJ-like)"] = float(np.sqrt(rro.variance(Ts)))
    df_w = 1.0 / (_NPERSEG_DIST * Ts)
    return DisturbanceSpectra(f, Ts, n, seed, psd, welch, sigma_model, sigma_series,
                              ("rotational vibration (IEEJ)",), rro.harmonics_hz, rro.line_powers() / df_w, df_w)


# ------------------------------------------------------------------------------------ the rig
def rig_noise(sensor_sigma_nm: float | None = None) -> list:
    """What corrupts an in-drive FRF measurement: the IEEJ fan-induced vibration at the head plus
    white PES sensor noise.

    Parameters
    ----------
    sensor_sigma_nm : float or None
        Sensor noise, nm (1σ, >= 0); ``None``: the NSS rule of
        :func:`~hddlib.hardware.disturbances.ieej_sensor_noise` (0.79 nm).

    Returns
    -------
    list
        ``[fan vibration, sensor noise]``, the ``noise`` argument of
        :func:`~hddlib.hardware.rig.measure_frf`.

    Raises
    ------
    TypeError, ValueError
        ``sensor_sigma_nm`` not ``None`` nor a finite number >= 0.
    """
    s = _sigma(sensor_sigma_nm)
    return [ieej_fan_vibration(), ieej_sensor_noise() if s is None else s]


def measured_frfs(n_avg: int = N_AVG_HIGH, sensor_sigma_nm: float | None = None, seed: int = SEED,
                  excitation: str = "multisine") -> RigMeasurement:
    """Rig measurements of the nominal IEEJ VCM and PZT on :data:`FRF_GRID`.

    The VCM is measured closed loop around the rig's 100 Hz lead loop (multisine lines weighted
    by :func:`~hddlib.hardware.rig.double_integrator_weights`), the PZT open loop (flat
    multisine), both by :func:`~hddlib.hardware.rig.measure_frf` with the noise of
    :func:`rig_noise` and an output of :data:`TARGET_RMS_NM` nm RMS.

    Parameters
    ----------
    n_avg : int
        Averaged periods, >= 1.
    sensor_sigma_nm : float or None
        Sensor noise, nm (1σ); ``None``: the NSS rule.
    seed : int
        Seed of the rig.
    excitation : {"multisine", "sweep"}
        The excitation signal (the sweep's lines are not weighted).

    Returns
    -------
    RigMeasurement
        Both measurements and their errors; cached per argument set.

    Raises
    ------
    TypeError, ValueError
        A bad argument, named.
    """
    return _measured_frfs(check_int(n_avg, "n_avg", min_value=1), _sigma(sensor_sigma_nm), _seed(seed),
                          check_choice(excitation, "excitation", _EXCITATIONS))


@functools.lru_cache(maxsize=32)
def _measured_frfs(n_avg: int, sensor_sigma_nm: float | None, seed: int, excitation: str) -> RigMeasurement:
    p = ieej_dual_stage()
    f = FRF_GRID
    noise = rig_noise(sensor_sigma_nm)
    kw = dict(n_avg=n_avg, noise=noise, seed=seed, target_rms_nm=TARGET_RMS_NM, excitation=excitation)
    weights = double_integrator_weights(f) if excitation == "multisine" else None
    v = measure_frf(p.vcm, f, p.Ts, line_weights=weights, **kw)
    z = measure_frf(p.pzt, f, p.Ts, **kw)
    return RigMeasurement(v, z, frf_errors(v, z), n_avg, sensor_sigma_nm, seed, excitation)


def frf_errors(vcm_frf: FRFData, pzt_frf: FRFData) -> FRFErrors:
    """Relative errors ``|Ĝ/G - 1|`` of a VCM and a PZT measurement against the true ZOH responses
    of the nominal IEEJ plant, on their excited lines.

    Parameters
    ----------
    vcm_frf, pzt_frf : FRFData
        Single-unit measurements of the IEEJ VCM and PZT at the IEEJ rate.

    Returns
    -------
    FRFErrors

    Raises
    ------
    TypeError
        ``vcm_frf`` or ``pzt_frf`` not an ``FRFData``.
    """
    for name, x in (("vcm_frf", vcm_frf), ("pzt_frf", pzt_frf)):
        if not isinstance(x, FRFData):
            raise TypeError(f"{name} must be an FRFData measurement, got {type(x).__name__}")
    p = ieej_dual_stage()
    ev = np.abs(vcm_frf.response / evaluate(p.vcm_d, vcm_frf.freq_hz) - 1)
    ez = np.abs(pzt_frf.response / evaluate(p.pzt_d, pzt_frf.freq_hz) - 1)
    return FRFErrors(ev, ez, float(np.median(ev)), float(np.median(ez)), float(np.median(np.concatenate([ev, ez]))))


def frf_comparison(n_avgs: tuple = (N_AVG_LOW, N_AVG_HIGH), sensor_sigma_nm: float | None = None,
                   seed: int = SEED) -> FRFComparison:
    """Rig measurements (:func:`measured_frfs`) with each number of averages of ``n_avgs``, and the
    true ZOH responses of the nominal IEEJ VCM and PZT on a dense log grid.

    Parameters
    ----------
    n_avgs : sequence of int
        Numbers of averages, each >= 1 (at least one).
    sensor_sigma_nm : float or None
        Sensor noise, nm (1σ); ``None``: the NSS rule.
    seed : int
        Seed of the rig.

    Returns
    -------
    FRFComparison
        Cached per argument set (``n_avgs`` as a tuple of ints).

    Raises
    ------
    TypeError, ValueError
        A bad argument, named.
    """
    if isinstance(n_avgs, (str, bytes)) or not hasattr(n_avgs, "__iter__"):
        raise TypeError(f"n_avgs must be a sequence of integers, got {n_avgs!r}")
    navg = tuple(check_int(n, "n_avgs", min_value=1) for n in n_avgs)
    if not navg:
        raise ValueError("n_avgs must hold at least one number of averages")
    return _frf_comparison(navg, _sigma(sensor_sigma_nm), _seed(seed))


@functools.lru_cache(maxsize=32)
def _frf_comparison(n_avgs: tuple, sensor_sigma_nm: float | None, seed: int) -> FRFComparison:
    meas = {n: _measured_frfs(n, sensor_sigma_nm, seed, "multisine") for n in n_avgs}
    f_true, vcm_true, pzt_true = _true_responses()
    return FRFComparison(n_avgs, sensor_sigma_nm, seed, meas, f_true, vcm_true, pzt_true)


@functools.lru_cache(maxsize=1)
def _true_responses():
    """True ZOH responses of the nominal IEEJ VCM and PZT on a dense log grid."""
    p = ieej_dual_stage()
    f_true = _grid(p.Ts, f_min=10.0, n=2000)
    return f_true, frequency_response(p.vcm_d, f_true), frequency_response(p.pzt_d, f_true)


def frf_widget_cache() -> int:
    """Run the rig once for every setting of the chapter's FRF widget (:data:`WIDGET_AVERAGES` x
    :data:`WIDGET_SENSOR_NM`, each beside 1 average), filling the caches of :func:`measured_frfs`
    and :func:`frf_comparison` so that the widget only redraws.

    Returns
    -------
    int
        The number of settings (rig experiments of ``n_avg`` averages) run.
    """
    for s in WIDGET_SENSOR_NM:
        for n in WIDGET_AVERAGES:
            measured_frfs(n, s, SEED)
            frf_comparison((1, n), s, SEED)
    return len(WIDGET_SENSOR_NM) * len(WIDGET_AVERAGES)


# ------------------------------------------------------------------------------------ baseline
def baseline() -> Baseline:
    """The nominal IEEJ plant, the baseline controller designed on it
    (:func:`~hddlib.hardware.baseline.baseline_controller`) and its margins.

    Returns
    -------
    Baseline
        Cached (one entry).
    """
    return _baseline()


@functools.lru_cache(maxsize=1)
def _baseline() -> Baseline:
    p = ieej_dual_stage()
    c = baseline_controller(p)
    return Baseline(p, c, c.margins(p))


def baseline_loop() -> BaselineLoop:
    """The baseline controller on the nominal IEEJ plant, 1 Hz to Nyquist: dual-stage ``S``, ``T``
    and ``L``, the decoupled factors ``Sv`` and ``Sm``, the two paths of ``L`` (Bagherieh &
    Horowitz's sensitivity decoupling, their Fig. 3 and Eq. 60) and the margins.

    Returns
    -------
    BaselineLoop
        Cached (one entry).
    """
    return _baseline_loop()


@functools.lru_cache(maxsize=1)
def _baseline_loop() -> BaselineLoop:
    b = _baseline()
    p, c = b.plant, b.controller
    f = np.geomspace(1.0, 0.9995 * 0.5 / p.Ts, 4000)
    r = c.responses(p, f)
    z1 = np.exp(-2j * np.pi * f * p.Ts)
    return BaselineLoop(f, r["Pv"], r["Pm"], r["Kv"], r["Km"], r["S"], r["T"], r["L"], r["Sv"], r["Sm"],
                        r["Pv"] * r["Kv"] * (1.0 + z1 * r["Km"]), r["Pm"] * r["Km"], b.margins,
                        tuple(fk for g, fk, _ in IEEJ_FAN_MODES if g >= 2), p.Ts)


def baseline_cases(n_grid: int = 20000) -> BaselineCases:
    """The baseline controller on the nine IEEJ plant cases (the true models), checked on a dense
    log grid of ``n_grid`` points from 1 Hz to 0.99995 Nyquist: margins of the dual-stage loop,
    peak ``|S|`` and ``|T|`` on the whole band, and the largest closed-loop pole modulus.

    Parameters
    ----------
    n_grid : int
        Grid points, >= 3.

    Returns
    -------
    BaselineCases
        Cached per ``n_grid``.

    Raises
    ------
    TypeError, ValueError
        ``n_grid`` not an integer >= 3.
    """
    return _baseline_cases(check_int(n_grid, "n_grid", min_value=3))


@functools.lru_cache(maxsize=4)
def _baseline_cases(n_grid: int) -> BaselineCases:
    c = _baseline().controller
    f = np.geomspace(1.0, 0.99995 * 0.5 / c.Ts, n_grid)
    rows = {}
    for k in IEEJ_CASES:
        p = ieej_dual_stage(k)
        r = c.responses(p, f)
        rows[k] = CaseCheck(IEEJ_CASES[k][0], loop_margins(f, r["L"]), float(np.max(db(r["S"]))),
                            float(np.max(db(r["T"]))), c.loop(p).max_pole_modulus)
    return BaselineCases(f, n_grid, rows,
                         min(v.margins.gain_margin_db for v in rows.values()),
                         min(v.margins.phase_margin_deg for v in rows.values()),
                         max(v.s_peak_db for v in rows.values()),
                         max(v.t_peak_db for v in rows.values()),
                         max(v.pole_radius for v in rows.values()))


# ------------------------------------------------------------------------------------ PES
@functools.lru_cache(maxsize=8)
def _pes_parts(n: int, seed: int, structure: str):
    """The baseline loop's response to the IEEJ disturbances without sensor noise, and to unit
    (1 nm, 1σ) white sensor noise, from the same seed. The loop is linear and
    :meth:`~hddlib.hardware.servo.ServoLoop.simulate` draws each channel from its own child
    generator, so ``parts[0] + σ·parts[1]`` is exactly the record simulated with sensor noise σ:
    a widget can move σ without re-simulating."""
    b = _baseline()
    loop = b.controller.loop(b.plant, structure=structure)
    m = n + n // 20
    dist = ieej_disturbances(sensor_noise=False)
    dist.pop("noise", None)
    return loop.simulate(m, seed=seed, **dist), loop.simulate(m, seed=seed, noise=1.0), m - n


def _nss_sigma_nm() -> float:
    return ieej_sensor_noise().variance(TS_IEEJ) ** 0.5


def baseline_pes(n: int = 2**17, seed: int = SEED, sensor_sigma_nm: float | None = None,
                 structure: str = "decoupled") -> PESRecord:
    """A PES record of the baseline loop on the nominal plant under the IEEJ disturbances (fan
    vibration and RRO at the head, rotational vibration at the VCM input) and white sensor noise.

    Built by superposition from two cached simulations (disturbances alone, unit sensor noise
    alone), which is exact for the linear loop: moving ``sensor_sigma_nm`` does not re-simulate.

    Parameters
    ----------
    n : int
        Samples after the start-up transient (``n // 20`` more are simulated first), >= 1.
    seed : int
        Seed of the disturbances.
    sensor_sigma_nm : float or None
        Sensor noise, nm (1σ, >= 0); ``None``: the NSS rule (0.79 nm); 0 switches it off.
    structure : {"decoupled", "siso"}
        The dual-stage loop, or the single-stage VCM loop (PZT off).

    Returns
    -------
    PESRecord
        Cached per argument set (``None`` normalised to the NSS level).

    Raises
    ------
    TypeError, ValueError
        A bad argument, named.
    """
    n = check_int(n, "n", min_value=1)
    seed = _seed(seed)
    sigma = _nss_sigma_nm() if sensor_sigma_nm is None else _sigma(sensor_sigma_nm, none_ok=False)
    return _baseline_pes(n, seed, sigma, check_choice(structure, "structure", _STRUCTURES))


@functools.lru_cache(maxsize=4)
def _baseline_pes(n: int, seed: int, sigma: float, structure: str) -> PESRecord:
    d, u, cut = _pes_parts(n, seed, structure)
    arrays = {k: (None if getattr(d, k) is None else getattr(d, k) + sigma * getattr(u, k))
              for k in ("pes", "pes_measured", "u_vcm", "u_pzt", "y_vcm", "y_pzt", "y", "controller_input")}
    res = dataclasses.replace(d, meta=dict(d.meta, sensor_sigma_nm=sigma), **arrays)
    return PESRecord(res, cut, n, seed, sigma, structure)


@functools.lru_cache(maxsize=2)
def _pes_prediction(nperseg: int):
    """Frequency-domain prediction of the baseline PES spectrum on the Welch grid of ``nperseg``
    samples: ``Σ |closed-loop response|² × PSD`` for runout and rotational vibration, the same for
    1 nm (1σ) white sensor noise (to be scaled by σ²), and the RRO lines through ``|S|²`` (a line's
    peak in a Hann-window Welch estimate is its power over the window's noise bandwidth, 1.5 bins)."""
    b = _baseline()
    p = b.plant
    loop = b.controller.loop(p)
    fw = np.fft.rfftfreq(nperseg, d=p.Ts)
    fg = fw[1:-1]
    dist = ieej_disturbances()
    pred_dist = (np.abs(loop.response("pes", "runout", fg)) ** 2 * dist["runout"][0].psd(fg)
                 + np.abs(loop.response("pes", "vcm_input", fg)) ** 2 * dist["vcm_input"].psd(fg))
    pred_unit = np.abs(loop.response("pes", "noise", fg)) ** 2 * 2 * p.Ts
    rro = dist["runout"][1]
    fh = rro.harmonics_hz[rro.harmonics_hz < fg[-1]]
    rro_pred = np.abs(loop.sensitivity(fh)) ** 2 * rro.line_powers()[: fh.size] / (1.5 * (fw[1] - fw[0]))
    return fg, pred_dist, pred_unit, fh, rro_pred


def pes_spectra(n: int = 2**17, seed: int = SEED, sensor_sigma_nm: float | None = None) -> PESSpectra:
    """The baseline PES under the IEEJ disturbances and sensor noise (:func:`baseline_pes`), dual
    and single stage, with the Welch spectrum of the dual-stage PES and its prediction
    ``Σ |closed-loop response|² × disturbance PSD`` of the random parts and of the RRO harmonics
    through ``|S|²``.

    Parameters
    ----------
    n : int
        Samples of each record after the transient, >= 8192 (one Welch segment).
    seed : int
        Seed of the disturbances.
    sensor_sigma_nm : float or None
        Sensor noise, nm (1σ); ``None``: the NSS rule (0.79 nm).

    Returns
    -------
    PESSpectra
        Cached per argument set (``None`` normalised to the NSS level).

    Raises
    ------
    TypeError, ValueError
        A bad argument, named.
    """
    n = check_int(n, "n", min_value=_NPERSEG_PES)
    seed = _seed(seed)
    sigma = _nss_sigma_nm() if sensor_sigma_nm is None else _sigma(sensor_sigma_nm, none_ok=False)
    return _pes_spectra(n, seed, sigma)


@functools.lru_cache(maxsize=16)
def _pes_spectra(n: int, seed: int, sigma: float) -> PESSpectra:
    Ts = _baseline().plant.Ts
    rec = _baseline_pes(n, seed, sigma, "decoupled")
    rec_s = _baseline_pes(n, seed, sigma, "siso")
    res, cut = rec.result, rec.cut
    pes, pes_s = res.pes[cut:], rec_s.result.pes[rec_s.cut:]
    fw, pw = pes_spectrum(pes, Ts, nperseg=_NPERSEG_PES)
    fg, pred_dist, pred_unit_noise, fh, rro_pred = _pes_prediction(_NPERSEG_PES)
    sigma = res.meta["sensor_sigma_nm"]
    pred = pred_dist + sigma**2 * pred_unit_noise
    return PESSpectra(Ts, SECTORS, n, seed, sigma, pes, pes_s, fw, pw, fg, pred, fh, rro_pred,
                      three_sigma(pes), three_sigma(pes_s), three_sigma(res.y_pzt[cut:]),
                      float(np.max(np.abs(res.y_pzt[cut:]))))


# ------------------------------------------------------------------------------------ speed
def sim_speed(n: int = 1_000_000) -> SimSpeed:
    """Samples per second of :meth:`~hddlib.hardware.servo.ServoLoop.simulate` on a 30th-order
    loop, best of 3 runs: the IEEJ VCM truncated to its first 12 modes plus the baseline VCM
    compensator, driven by ``n`` samples of white run-out. A timing on this machine: not cached.

    Parameters
    ----------
    n : int
        Samples of each run, >= 1.

    Returns
    -------
    SimSpeed

    Raises
    ------
    TypeError, ValueError
        ``n`` not an integer >= 1.
    """
    n = check_int(n, "n", min_value=1)
    b = _baseline()
    p, c = b.plant, b.controller
    k = 12
    vcm = modal_ss(_models.IEEJ_VCM_FREQ_HZ[:k], _models.IEEJ_VCM_ZETA[:k],
                   _models.IEEJ_VCM_KAPPA[:k] * IEEJ_KP_VCM * 1e9)
    loop = ServoLoop(as_discrete(vcm, p.Ts), c.Kv, Ts=p.Ts)
    r = np.random.default_rng(0).standard_normal(n)
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        loop.simulate(n, runout=r)
        best = min(best, time.perf_counter() - t0)
    return SimSpeed(n / best, loop.order, n, best)


# ------------------------------------------------------------------------------------ metrics
def metrics() -> dict:
    """The chapter's numbers as ``python -m hddlib reproduce hardware`` records them.

    Every number comes from the cached results above, except two timings: one rig experiment
    (both actuators, 16 averages, seed ``SEED + 1``, not cached) and :func:`sim_speed`.

    Returns
    -------
    dict
        ``{name: hddlib.reproduce.Metric}``; each ``note`` says what the number is and on which
        grid or record.
    """
    from ..hardware import levels as lv
    from ..reproduce import Metric

    frf = frf_comparison()
    e1, e16 = frf.measurements[N_AVG_LOW].errors, frf.measurements[N_AVG_HIGH].errors
    v16 = frf.measurements[N_AVG_HIGH].vcm
    md = baseline().margins["dual"]
    pes = pes_spectra()
    cases = baseline_cases()
    rec0 = baseline_pes(sensor_sigma_nm=0.0)
    bench_pes = three_sigma(rec0.result.pes[rec0.cut:])
    t0 = time.perf_counter()
    _measured_frfs.__wrapped__(N_AVG_HIGH, None, SEED + 1, "multisine")
    t_rig = time.perf_counter() - t0
    speed = sim_speed()
    grid_note = (f"median over the {FRF_GRID.size} lines of the VCM (closed loop) and PZT (open loop) "
                 f"on the 10 Hz-19 kHz grid, fan vibration + sensor noise, seed {SEED}")
    return {
        "frf_rel_error_avg1": Metric(e1.median, note=f"{N_AVG_LOW} average; " + grid_note),
        "frf_rel_error_avg16": Metric(e16.median, note=f"{N_AVG_HIGH} averages; " + grid_note),
        "frf_error_ratio_avg1_over_avg16": Metric(e1.median / e16.median,
                                                  note="expected sqrt(16) = 4 for noise-limited errors"),
        "frf_rel_error_avg16_vcm": Metric(e16.median_vcm, note="VCM alone"),
        "frf_rel_error_avg16_pzt": Metric(e16.median_pzt, note="PZT alone"),
        "rig_seconds_vcm_pzt_16avg": Metric(t_rig, unit="s",
                                            note=f"both actuators, {v16.meta['samples']} samples each"),
        "sim_samples_per_second": Metric(speed.samples_per_second, unit="samples/s",
                                         note=f"order-{speed.order} SISO loop, 1e6 samples, best of 3 "
                                              "(issue: >= 1e6)"),
        "baseline_pes_3sigma_nm": Metric(bench_pes, paper=lv.IEEJ_EXAMPLE_PES_NM, unit="nm",
                                         note="dual stage, nominal plant, the benchmark's setting (IEEJ "
                                              "disturbances, no sensor noise); paper value: the IEEJ "
                                              "benchmark's example controllers"),
        "baseline_pes_3sigma_with_sensor_noise_nm": Metric(pes.three_sigma, unit="nm",
                                                           note="same, plus the NSS-rule sensor noise"),
        "baseline_worst_gm_db_9_cases": Metric(cases.worst_gm_db, unit="dB",
                                               note="dual-stage loop, 9 IEEJ cases, 1 Hz-Nyquist, 20000 points"),
        "baseline_worst_pm_deg_9_cases": Metric(cases.worst_pm_deg, unit="deg", note="same grid"),
        "baseline_worst_s_peak_db_9_cases": Metric(cases.worst_s_peak_db, unit="dB", note="same grid"),
        "baseline_worst_t_peak_db_9_cases": Metric(cases.worst_t_peak_db, unit="dB", note="same grid"),
        "baseline_max_cl_pole_radius_9_cases": Metric(cases.max_pole_radius,
                                                      note="closed-loop eigenvalues, 9 IEEJ cases"),
        "baseline_pes_3sigma_single_stage_nm": Metric(pes.three_sigma_single, unit="nm",
                                                      note="same disturbances, PZT off"),
        "baseline_pzt_stroke_max_nm": Metric(pes.pzt_stroke_max, unit="nm", note="benchmark limit 50 nm"),
        "baseline_crossover_hz": Metric(md.crossover_hz, unit="Hz",
                                        note="highest gain crossover of L; IEEJ example: about 2.8-3 kHz"),
        "baseline_phase_margin_deg": Metric(md.phase_margin_deg, unit="deg"),
        "baseline_gain_margin_db": Metric(md.gain_margin_db, unit="dB"),
        "baseline_peak_sensitivity_db": Metric(md.peak_sensitivity_db, unit="dB"),
    }


#: The cached computations of this module (bound once: :func:`clear_caches` empties these even
#: when a test has replaced a module attribute).
_CACHED = (_actuators, _chen_fig05, _population, _disturbances, _measured_frfs, _frf_comparison,
           _true_responses, _baseline, _baseline_loop, _baseline_cases, _pes_parts, _baseline_pes,
           _pes_prediction, _pes_spectra)


def clear_caches() -> None:
    """Empty every cache of this module (the next call recomputes)."""
    for fn in _CACHED:
        fn.cache_clear()
