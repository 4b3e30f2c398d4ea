"""A second simulated drive: a family of single-stage VCM actuators sampled at 44 kHz.

Not one of the papers' drives: a drive a reader might bring (the chapter *Using hddlib on your
drive*). Sampling at 44 kHz (``Ts = 1/44000`` s, Nyquist 22 kHz), a rigid-body mode and six
flexible modes, among them a lightly damped one (``zeta = 0.001``) at 5.25 kHz, and a 10 us delay
between the controller's output and the current in the coil (a computation and amplifier delay
shorter than one sample). Unit-to-unit variations are those of
:class:`hddlib.hardware.population.Spread` (frequencies 3 % 1 sigma, damping x0.5-x2, residues
10 %, gain 3.3 %). Positions in nm, the input in "A" of coil current.

The models are exact: ZOH discretisation of the continuous modal model with the input delay
(:func:`hddlib.hardware.models.c2d_zoh_delay`), one extra state holding the previous input.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import control
import numpy as np

from ..validation import as_generator, check_int, check_real, check_Ts
from .models import ModalModel, c2d_zoh_delay
from .population import draw_factors, perturb_modal

if TYPE_CHECKING:
    from ..validation import SeedLike

__all__ = ["TS", "DELAY_S", "KP", "NOMINAL", "vcm_family"]

#: Sampling time, s (44 kHz).
TS: float = 1.0 / 44000.0
#: Input delay, s.
DELAY_S: float = 10e-6
#: Rigid-body acceleration gain, nm/s^2 per A (|G| is about 100 nm/A at 1 kHz).
KP: float = 4.0e9
#: Nominal modes: frequency (Hz), damping ratio, residue relative to the rigid body.
NOMINAL = ModalModel(
    freq_hz=np.array([0.0, 4100.0, 5250.0, 7800.0, 11500.0, 15200.0, 19500.0]),
    zeta=np.array([0.0, 0.02, 0.001, 0.005, 0.003, 0.002, 0.01]),
    residue=KP * np.array([1.0, -0.25, 0.03, -0.4, 0.2, -0.15, 0.3]),
    name="single-stage VCM (nominal)",
)


def vcm_family(n: int = 30, seed: SeedLike = 0, Ts: float = TS,
               delay_s: float = DELAY_S) -> tuple[list[control.StateSpace], list[ModalModel]]:
    """``n`` units of the family, drawn around :data:`NOMINAL` (unit 0 is a random unit too).

    Each unit perturbs every mode of :data:`NOMINAL` by the factors of
    :func:`~hddlib.hardware.population.draw_factors` (default spread), drawn in turn from one
    generator seeded by ``seed``; the discrete model is
    :func:`~hddlib.hardware.models.c2d_zoh_delay` of the unit's continuous modal model.

    Parameters
    ----------
    n : int
        Number of units, >= 1.
    seed : int >= 0, SeedSequence or Generator
        Fixes the family: the same seed gives the same units.
    Ts : float
        Sampling time, s.
    delay_s : float
        Input delay, s, in ``[0, Ts]``.

    Returns
    -------
    plants : list of control.StateSpace
        The discrete models (``dt = Ts``, input A, output nm), 14 + 1 states each.
    modal : list of ModalModel
        Their continuous modal models (the truth, for verification).

    Raises
    ------
    TypeError, ValueError
        ``n`` not an integer >= 1, a bad ``seed``, ``Ts`` or ``delay_s``.
    """
    n = check_int(n, "n", min_value=1)
    rng = as_generator(seed, "seed")
    Ts = check_Ts(Ts)
    delay_s = check_real(delay_s, "delay_s", lo=0.0, hi=Ts, unit="s")
    modal = [perturb_modal(NOMINAL, draw_factors(NOMINAL.n_modes, rng), name=f"drive {i}") for i in range(n)]
    return [c2d_zoh_delay(m.ss(), Ts, delay_s) for m in modal], modal
