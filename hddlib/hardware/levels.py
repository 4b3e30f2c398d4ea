"""One drive, one set of units: the disturbance levels and actuator units every chapter uses.

The book simulates one drive, the IEEJ dual-stage benchmark drive (Atsumi 2022): 7200 rpm, 420
sectors, track pitch 52.7 nm. Every disturbance level and actuator unit of every chapter is stated
here once, with the public number it is justified against. A chapter that departs from a level says
why in its text.

Levels (1 sigma unless stated; at the IEEJ rate ``Ts = 1/50400`` s)
-----------------------------------------------------------------
=============================  ===========  =====================================================
name                           value        justified against
=============================  ===========  =====================================================
:data:`TRACK_PITCH_NM`         52.7 nm      IEEJ benchmark, 482 kTPI (``Tp = 5.2697e-8`` m)
:data:`IEEJ_EXAMPLE_PES_NM`    7 nm (3σ)    IEEJ benchmark example controllers (head position)
:data:`SENSOR_NOISE_NM`        0.79 nm      NSS benchmark rule: 1.5 % of the track pitch
:data:`RRO_RMS_NM`             0.5 nm       IEEJ RRO record (``Data_RRO.txt`` x 0.5e-10 m)
fan-induced vibration          2.84 nm      IEEJ benchmark's 13 shaping filters (open loop)
rotational vibration           1.8e-9 u.    IEEJ benchmark's filter, at the VCM input
:data:`AUDIO_SIGMAS_NM`        4, 3 nm      Chen & Tomizuka Table I / Fig. 10 (see below)
:data:`PZT_STROKE_NM`          50 nm        IEEJ benchmark PZT stroke limit (peak)
:data:`LUMPED_RUNOUT_NM`       see below    same PES as the detailed set under the baseline
:data:`LUMPED_NOISE_NM`        0.79 nm      = :data:`SENSOR_NOISE_NM`
:data:`VCM_VOLT`               see below    Bagherieh & Horowitz η_uv = 2 V at ω_PM ≈ 1.24 kHz
=============================  ===========  =====================================================

Units: positions in nm; PZT input in nm of static stroke (the benchmark normalises the PZT to unit
DC gain); VCM input in the benchmark's drive unit ("u.", ``Kp = 3.7976e7`` m/s^2 per unit, no
physical unit given). Where a chapter needs the VCM input in volts (Bagherieh & Horowitz limit it
to 5 V, 3σ, and set η_uv = 2 V, 1σ, their Eq. 54), one volt is :data:`VCM_VOLT` drive units.

How the derived levels are set
------------------------------
* **Audio vibration** (peaks at 1 and 2.3 kHz, Chen & Tomizuka Sec. V). The records are not
  public. Their Table I reports a 42.3 % reduction of the PES 3σ when the add-on rejects the audio
  bands; removing a component ``a`` from a PES ``sqrt(a^2 + b^2)`` completely gives at most
  ``1 - b / sqrt(a^2 + b^2)``, so on their drive the audio part was at least
  ``sqrt(1 - 0.577^2) / 0.577 = 1.4`` times the rest. The levels 4 and 3 nm make the audio part
  under the baseline loop larger than the rest of the PES, as in their Fig. 10
  (:func:`audio_share` computes the ratio for a loop).
* **Lumped run-out R and noise N** (Bagherieh & Horowitz Fig. 5: ``R`` dominant, magnitude falling
  as 1/f; they lump every disturbance into ``R`` and ``N``, ``W_v = W_m = 0``). The shape is the
  paper's (:func:`~hddlib.hardware.disturbances.bagherieh_runout`, 100 Hz corner); the level
  :data:`LUMPED_RUNOUT_NM` is the one for which the lumped pair ``R + N`` gives **the same PES 3σ
  as the detailed IEEJ set** (fan vibration, RRO, rotational vibration, sensor noise) under the
  baseline controller (:func:`lumped_runout_sigma`), and ``N`` is the drive's sensor noise. Both
  descriptions then describe the same drive.
* **Scaling the paper's H2 problem.** The mixed H2/H∞ problem of Bagherieh & Horowitz is
  homogeneous: multiplying ``R``, ``N`` and the square roots of the H2 limits (η_ym, η_uv) by one
  factor ``k`` leaves the optimal controller unchanged and multiplies every H2 value by ``k``. A
  chapter that keeps the paper's limits (η_ym = 38-44 nm, η_uv = 2 V) at another level of R states
  the factor :data:`BAGHERIEH_SCALE` = :data:`LUMPED_RUNOUT_NM` / 100 nm.
* **One volt of VCM drive** (:data:`VCM_VOLT`): the drive signal at which a single-stage VCM loop
  with the paper's worst-case bandwidth ω_PM ≈ 1.24 kHz (Table II) uses exactly the paper's
  η_uv = 2 V (1σ, Eq. 54) under the lumped ``R + N`` of this drive (:func:`vcm_volt_calibration`).
  With that unit the paper's VCM-input limit is active at the paper's bandwidth.

The tests recompute :data:`LUMPED_RUNOUT_NM` and :data:`VCM_VOLT` from the baseline controller and
fail if the rounded constants drift from the computation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .models import IEEJ_PZT_STROKE_NM, IEEJ_TRACK_PITCH_NM, TS_IEEJ

if TYPE_CHECKING:
    from .disturbances import Disturbance
    from .models import DualStagePlant
    from .servo import ServoLoop

__all__ = [
    "TRACK_PITCH_NM",
    "IEEJ_EXAMPLE_PES_NM",
    "IEEJ_EXAMPLE_CROSSOVER_HZ",
    "SENSOR_NOISE_FRACTION",
    "SENSOR_NOISE_NM",
    "RRO_RMS_NM",
    "AUDIO_PEAKS_HZ",
    "AUDIO_SIGMAS_NM",
    "PZT_STROKE_NM",
    "BAGHERIEH_PAPER_RUNOUT_NM",
    "LUMPED_RUNOUT_NM",
    "LUMPED_NOISE_NM",
    "BAGHERIEH_SCALE",
    "BAGHERIEH_BANDWIDTH_HZ",
    "BAGHERIEH_ETA_UV_V",
    "VCM_VOLT",
    "Level",
    "levels_table",
    "drive_disturbances",
    "lumped_disturbances",
    "PESSigma",
    "pes_sigma",
    "lumped_runout_sigma",
    "vcm_volt_calibration",
    "audio_share",
]

#: Track pitch of the drive, nm (IEEJ benchmark: 482 kTPI, ``Tp = 5.2697e-8`` m).
TRACK_PITCH_NM: float = IEEJ_TRACK_PITCH_NM
#: Head-position 3σ of the IEEJ benchmark's example controllers, nm (the benchmark's reference).
IEEJ_EXAMPLE_PES_NM: float = 7.0
#: Open-loop crossover range of the IEEJ example controllers, Hz.
IEEJ_EXAMPLE_CROSSOVER_HZ: tuple[float, float] = (2800.0, 3000.0)
#: Sensor noise as a fraction of the track pitch (NSS benchmark rule, Hirata & Hara 2007).
SENSOR_NOISE_FRACTION: float = 0.015
#: PES sensor noise, nm 1σ per sample at the IEEJ rate: 1.5 % of 52.7 nm.
SENSOR_NOISE_NM: float = SENSOR_NOISE_FRACTION * TRACK_PITCH_NM
#: Repeatable runout, nm RMS (IEEJ benchmark RRO record: flat over the harmonics of 120 Hz).
RRO_RMS_NM: float = 0.5
#: Audio-vibration peaks, Hz (Chen & Tomizuka Sec. V, Fig. 10).
AUDIO_PEAKS_HZ: tuple[float, float] = (1000.0, 2300.0)
#: Audio-vibration levels, nm 1σ per peak (module docstring: at least 1.4x the rest of the PES).
AUDIO_SIGMAS_NM: tuple[float, float] = (4.0, 3.0)
#: PZT stroke limit, nm (IEEJ benchmark; a peak value).
PZT_STROKE_NM: float = IEEJ_PZT_STROKE_NM
#: The run-out level the Bagherieh chapter used before the levels were unified, nm 1σ.
BAGHERIEH_PAPER_RUNOUT_NM: float = 100.0
#: Lumped run-out R (Bagherieh Fig. 5 shape) of this drive, nm 1σ: the level that gives the same
#: baseline PES 3σ as the detailed IEEJ set (:func:`lumped_runout_sigma`; rounded, tested).
LUMPED_RUNOUT_NM: float = 7.6
#: Lumped measurement noise N of this drive, nm 1σ: the drive's sensor noise.
LUMPED_NOISE_NM: float = SENSOR_NOISE_NM
#: Factor from the Bagherieh chapter's former level (100 nm) to this drive's lumped run-out.
BAGHERIEH_SCALE: float = LUMPED_RUNOUT_NM / BAGHERIEH_PAPER_RUNOUT_NM
#: Worst-case single-stage bandwidth ω_PM of Bagherieh & Horowitz Table II (SIMO1 1242 Hz ...
#: SISO1 1344 Hz), Hz: the calibration point of :data:`VCM_VOLT`.
BAGHERIEH_BANDWIDTH_HZ: float = 1240.0
#: The paper's limit on the VCM input, V 1σ (η_uv = 2² V², Eq. 54).
BAGHERIEH_ETA_UV_V: float = 2.0
#: One volt of VCM drive in benchmark drive units (:func:`vcm_volt_calibration`; rounded, tested).
VCM_VOLT: float = 3.8e-9


@dataclass(frozen=True)
class Level:
    """One row of :func:`levels_table`: a level, its unit, where it enters and its justification.

    Attributes
    ----------
    name : str
        What the level is (e.g. ``"sensor noise"``).
    value : float
        Its value, in ``unit``.
    unit : str
        ``"nm"`` at the head, or the benchmark's drive unit at the VCM input.
    enters : str
        Where it enters the loop (``"head"``, ``"VCM input"``, ``"sensor"``, ``"-"`` for a
        reference level).
    source : str
        Where the number comes from.
    """

    name: str
    value: float
    unit: str
    enters: str
    source: str

    def as_row(self, width: int = 24) -> str:
        return f"{self.name:{width}s} {self.value:9.3g} {self.unit:8s} {self.enters:10s} {self.source}"


def levels_table(Ts: float = TS_IEEJ) -> list[Level]:
    """The drive's levels as :class:`Level` rows; the spectral ones computed from their models."""
    from . import disturbances as d

    return [
        Level("track pitch", TRACK_PITCH_NM, "nm", "-", "IEEJ, 482 kTPI"),
        Level("example PES (3σ)", IEEJ_EXAMPLE_PES_NM, "nm", "-", "IEEJ example controllers"),
        Level("fan vibration", float(np.sqrt(d.ieej_fan_vibration().variance(Ts))), "nm", "head",
              "IEEJ filters"),
        Level("RRO (RMS)", RRO_RMS_NM, "nm", "head", "IEEJ RRO record"),
        Level("rotational vibration", float(np.sqrt(d.ieej_rotational_vibration().variance(Ts))),
              "unit", "VCM input", "IEEJ filter"),
        Level("sensor noise", SENSOR_NOISE_NM, "nm", "sensor", "NSS: 1.5 % of pitch"),
        Level("audio, 1 kHz", AUDIO_SIGMAS_NM[0], "nm", "head", "Chen Table I"),
        Level("audio, 2.3 kHz", AUDIO_SIGMAS_NM[1], "nm", "head", "Chen Table I"),
        Level("PZT stroke (peak)", PZT_STROKE_NM, "nm", "-", "IEEJ limit"),
        Level("lumped run-out R", LUMPED_RUNOUT_NM, "nm", "head", "same baseline PES"),
        Level("lumped noise N", LUMPED_NOISE_NM, "nm", "sensor", "= sensor noise"),
        Level("1 V of VCM drive", VCM_VOLT, "unit", "VCM input", "Bagherieh Eq. 54"),
    ]


def drive_disturbances(sensor_noise: bool = True, audio: bool = False, rro_seed: int = 0) -> dict:
    """The drive's detailed disturbance set, keyed by where it enters ``ServoLoop.simulate``.

    ``runout``: IEEJ fan-induced vibration + RRO (+ audio vibration at :data:`AUDIO_SIGMAS_NM` if
    ``audio``); ``vcm_input``: IEEJ rotational vibration; ``noise``: white sensor noise of
    :data:`SENSOR_NOISE_NM` (or ``None``; the IEEJ benchmark itself has none).
    """
    from . import disturbances as d

    runout: list[Disturbance] = [d.ieej_fan_vibration(), d.ieej_rro(seed=rro_seed, rms_nm=RRO_RMS_NM)]
    if audio:
        runout.append(d.audio_vibration(AUDIO_PEAKS_HZ, AUDIO_SIGMAS_NM))
    return {"runout": runout, "vcm_input": d.ieej_rotational_vibration(),
            "noise": d.ieej_sensor_noise(TRACK_PITCH_NM, SENSOR_NOISE_FRACTION) if sensor_noise else None}


def lumped_disturbances(runout_nm: float = LUMPED_RUNOUT_NM, noise_nm: float = LUMPED_NOISE_NM,
                        Ts: float = TS_IEEJ) -> dict:
    """The lumped pair of Bagherieh & Horowitz (Fig. 5 shapes) at this drive's levels."""
    from . import disturbances as d

    return {"runout": d.bagherieh_runout(runout_nm, Ts=Ts), "noise": d.bagherieh_noise(noise_nm, Ts=Ts)}


def _grid(Ts: float, n: int = 20001) -> np.ndarray:
    return np.linspace(0.5, 0.49999 / Ts, n)


#: The inputs of a loop a disturbance of :func:`pes_sigma` can enter (``ServoLoop``'s inputs).
_PES_CHANNELS = ("runout", "vcm_input", "noise", "pzt_input")


@dataclass(frozen=True)
class PESSigma:
    """Predicted PES 1σ of a loop per disturbance channel (:func:`pes_sigma`), nm.

    Each part is ``sqrt(∫ |H(f)|^2 psd(f) df)`` of the disturbances entering at that point,
    integrated by the trapezoidal rule on :func:`pes_sigma`'s linear grid (a numerical value on
    that grid, not exact); the lines of a repeatable runout are summed line by line through
    ``|H|^2`` (``|S|^2`` at the head). A channel without a disturbance is ``0.0``.

    Attributes
    ----------
    runout : float
        PES 1σ from the disturbances at the head (``"runout"``: fan vibration, RRO, audio), nm.
    vcm_input : float
        PES 1σ from those at the VCM input (``"vcm_input"``: rotational vibration), nm.
    noise : float
        PES 1σ from the sensor noise (``"noise"``), nm.
    pzt_input : float
        PES 1σ from disturbances at the PZT input (``"pzt_input"``; none in the drive's sets), nm.
    total : float
        ``sqrt`` of the sum of the four variances (independent channels), nm.
    """

    runout: float
    vcm_input: float
    noise: float
    pzt_input: float
    total: float


def pes_sigma(loop: ServoLoop, disturbances: dict, n_grid: int = 20001) -> PESSigma:
    """Predicted PES 1σ (nm) of ``loop`` (a :class:`~hddlib.hardware.servo.ServoLoop`) per channel.

    ``sqrt(∫ |H(f)|^2 psd(f) df)`` for each random disturbance on a linear grid of ``n_grid``
    points to 0.99998 Nyquist, the RRO lines through ``|S|^2``. ``disturbances`` maps a loop
    input (``"runout"``, ``"vcm_input"``, ``"noise"``, ``"pzt_input"``) to a disturbance, a list
    of them or ``None``, as :func:`drive_disturbances` does; absent channels are 0. Raises
    ``ValueError`` for another key.

    Returns
    -------
    PESSigma
        The PES 1σ of each channel and the total, nm.
    """
    f = _grid(loop.Ts, n_grid)
    out = dict.fromkeys(_PES_CHANNELS, 0.0)
    for ch, spec in disturbances.items():
        if ch not in out:
            raise ValueError(f"disturbances: unknown channel {ch!r}; the loop's inputs are {_PES_CHANNELS}")
        if spec is None:
            continue
        parts = spec if isinstance(spec, (list, tuple)) else [spec]
        H2 = None
        var = 0.0
        for p in parts:
            if hasattr(p, "line_powers"):
                fh = p.harmonics_hz[p.harmonics_hz < f[-1]]
                var += float(np.sum(np.abs(loop.response("pes", ch, fh)) ** 2 * p.line_powers()[: fh.size]))
            else:
                if H2 is None:
                    H2 = np.abs(loop.response("pes", ch, f)) ** 2
                var += float(np.trapezoid(H2 * p.psd(f), f))
        out[ch] = var
    out["total"] = sum(out.values())
    return PESSigma(**{k: float(np.sqrt(v)) for k, v in out.items()})


def lumped_runout_sigma(loop: ServoLoop, noise_nm: float = LUMPED_NOISE_NM) -> float:
    """The lumped run-out level (nm 1σ, Bagherieh Fig. 5 shape) giving ``loop`` the same PES as the
    detailed set :func:`drive_disturbances`; the basis of :data:`LUMPED_RUNOUT_NM`.

    Raises ``ValueError`` if the sensor noise alone already exceeds the detailed PES.
    """
    target = pes_sigma(loop, drive_disturbances()).total
    unit = pes_sigma(loop, lumped_disturbances(1.0, noise_nm))
    n = unit.noise
    r1 = unit.runout
    if target <= n:
        raise ValueError("the noise alone exceeds the detailed PES; lower noise_nm")
    return float(np.sqrt(target**2 - n**2) / r1)


def vcm_volt_calibration(plant: DualStagePlant | None = None, bandwidth_hz: float = BAGHERIEH_BANDWIDTH_HZ,
                         runout_nm: float = LUMPED_RUNOUT_NM, eta_uv_v: float = BAGHERIEH_ETA_UV_V) -> float:
    """Drive units per volt: the VCM input 1σ of a single-stage VCM loop crossing over at
    ``bandwidth_hz`` (the baseline's VCM compensator, :func:`~hddlib.hardware.baseline.vcm_compensator`)
    under the lumped ``R + N``, divided by ``eta_uv_v``; the basis of :data:`VCM_VOLT`."""
    from .baseline import vcm_compensator
    from .models import ieej_dual_stage
    from .servo import ServoLoop

    p = ieej_dual_stage() if plant is None else plant
    loop = ServoLoop(p.vcm_d, vcm_compensator(p, bandwidth_hz), Ts=p.Ts)
    f = _grid(p.Ts)
    dist = lumped_disturbances(runout_nm)
    var = (np.trapezoid(np.abs(loop.response("u_vcm", "runout", f)) ** 2 * dist["runout"].psd(f), f)
           + np.trapezoid(np.abs(loop.response("u_vcm", "noise", f)) ** 2 * dist["noise"].psd(f), f))
    return float(np.sqrt(var) / eta_uv_v)


def audio_share(loop: ServoLoop) -> float:
    """Ratio of the audio-vibration part of ``loop``'s PES to the rest of it (detailed set)."""
    from . import disturbances as d

    rest = pes_sigma(loop, drive_disturbances()).total
    aud = pes_sigma(loop, {"runout": d.audio_vibration(AUDIO_PEAKS_HZ, AUDIO_SIGMAS_NM)}).total
    return float(aud / rest)
