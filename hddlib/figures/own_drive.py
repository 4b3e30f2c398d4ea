"""The second simulated drive of the chapter *Using hddlib on your drive*: a family of single-stage
VCM actuators that is not the papers' drive.

Not one of the papers' figures: a drive a reader might bring. Sampling at 44 kHz (``Ts = 1/44000``
s, Nyquist 22 kHz), a rigid-body mode and six flexible modes, among them a lightly damped one
(``zeta = 0.001``) at 5.25 kHz, and a 10 us delay between the controller's output and the current
in the coil (a computation and amplifier delay shorter than one sample). Unit-to-unit variations
are those of :class:`hddlib.hardware.population.Spread` (frequencies 3 % 1 sigma, damping
x0.5-x2, residues 10 %, gain 3.3 %). Positions in nm, the input in "A" of coil current.

The models are exact: ZOH discretisation of the continuous modal model with the input delay
(:func:`c2d_zoh_delay`), one extra state holding the previous input.
"""

from __future__ import annotations

import control
import numpy as np
import scipy.linalg as sla

from ..frequency import check_Ts
from ..hardware.models import ModalModel
from ..hardware.population import draw_factors, perturb_modal

__all__ = ["TS", "DELAY_S", "NOMINAL", "c2d_zoh_delay", "vcm_family"]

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


def c2d_zoh_delay(sys: control.StateSpace, Ts: float, delay_s: float) -> control.StateSpace:
    """Exact ZOH discretisation of a continuous ``StateSpace`` with an input delay ``0 <= tau < Ts``.

    With ``u(t) = u[k-1]`` on ``[kTs, kTs + tau)`` and ``u[k]`` on ``[kTs + tau, (k+1)Ts)``:
    ``x[k+1] = e^{A Ts} x[k] + G1 u[k-1] + G0 u[k]``, ``G0 = int_0^{Ts-tau} e^{As} ds B``,
    ``G1 = e^{A(Ts-tau)} int_0^tau e^{As} ds B``; the state is augmented with ``u[k-1]``.
    Raises ``ValueError`` for a delay outside ``[0, Ts)``.
    """
    Ts = check_Ts(Ts)
    tau = float(delay_s)
    if not 0 <= tau < Ts:
        raise ValueError(f"delay_s must be in [0, Ts) = [0, {Ts:.6g}) s, got {delay_s!r}")
    A, B, C, D = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]

    def phi_gam(t):
        M = np.zeros((n + 1, n + 1))
        M[:n, :n], M[:n, n:] = A * t, B
        M[:n, n:] *= t
        E = sla.expm(M)
        return E[:n, :n], E[:n, n:]

    P, G0 = phi_gam(Ts - tau)
    Pt, Gt = phi_gam(tau)
    Ad = np.zeros((n + 1, n + 1))
    Ad[:n, :n] = P @ Pt
    Ad[:n, n:] = P @ Gt
    Bd = np.zeros((n + 1, 1))
    Bd[:n] = G0
    Bd[n, 0] = 1.0
    Cd = np.hstack([C, np.zeros((1, 1))])
    return control.ss(Ad, Bd, Cd, D, Ts)


def vcm_family(n: int = 30, seed: int = 14, Ts: float = TS, delay_s: float = DELAY_S):
    """``n`` discrete plant models of the family (unit 0 is a random unit, not the nominal one).

    Returns a list of ``control.StateSpace`` (``dt = Ts``, input A, output nm) and the list of their
    continuous :class:`ModalModel` (the truth, for verification). Seeded: ``seed`` fixes the family.
    """
    rng = np.random.default_rng(seed)
    modal = [perturb_modal(NOMINAL, draw_factors(NOMINAL.n_modes, rng), name=f"drive {i}") for i in range(int(n))]
    return [c2d_zoh_delay(m.ss(), Ts, delay_s) for m in modal], modal
