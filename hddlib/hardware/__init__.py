"""The simulated dual-stage drive: published models, product variability, disturbances.

Modules: :mod:`~hddlib.hardware.models` (IEEJ benchmark plant, Kinney PZT-suspension rig),
:mod:`~hddlib.hardware.population` (seeded product variability),
:mod:`~hddlib.hardware.disturbances` (runout, vibration and noise spectra and time series).
The FRF rig (``rig``) and the track-following simulator (``servo``) add their exports below.
"""

from .models import (
    IEEJ_CASES,
    IEEJ_KP_VCM,
    IEEJ_MULTIRATE,
    IEEJ_PZT_STROKE_NM,
    IEEJ_TRACK_PITCH_NM,
    SUSPENSION_PZT_GAIN_NM_PER_V,
    SUSPENSION_RIG_TS,
    TS_IEEJ,
    DualStagePlant,
    ModalModel,
    PDController,
    c2d_zoh,
    ieej_dual_stage,
    ieej_modal,
    modal_ss,
    pd_controller,
    pzt_suspension,
)

__all__ = [
    "IEEJ_CASES",
    "IEEJ_KP_VCM",
    "IEEJ_MULTIRATE",
    "IEEJ_PZT_STROKE_NM",
    "IEEJ_TRACK_PITCH_NM",
    "SUSPENSION_PZT_GAIN_NM_PER_V",
    "SUSPENSION_RIG_TS",
    "TS_IEEJ",
    "DualStagePlant",
    "ModalModel",
    "PDController",
    "c2d_zoh",
    "ieej_dual_stage",
    "ieej_modal",
    "modal_ss",
    "pd_controller",
    "pzt_suspension",
]

from .disturbances import (
    IEEJ_FAN_MODES,
    IEEJ_SIM_TS,
    Disturbance,
    RepeatableRunout,
    RunoutSpectrum,
    ShapedNoise,
    SumDisturbance,
    WhiteNoise,
    audio_vibration,
    bagherieh_noise,
    bagherieh_runout,
    bagherieh_spectra,
    chen_rro,
    ieej_fan_vibration,
    ieej_rotational_vibration,
    ieej_rro,
    ieej_sensor_noise,
    spectral_sample,
)

__all__ += [
    "IEEJ_FAN_MODES",
    "IEEJ_SIM_TS",
    "Disturbance",
    "RepeatableRunout",
    "RunoutSpectrum",
    "ShapedNoise",
    "SumDisturbance",
    "WhiteNoise",
    "audio_vibration",
    "bagherieh_noise",
    "bagherieh_runout",
    "bagherieh_spectra",
    "chen_rro",
    "ieej_fan_vibration",
    "ieej_rotational_vibration",
    "ieej_rro",
    "ieej_sensor_noise",
    "spectral_sample",
]

# --- rig / servo exports (added by the rig/servo engineer) ---
