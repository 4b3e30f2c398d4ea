"""Published dual-stage actuator models, in modal state-space form, outputs in nm.

Two models live here:

* :func:`ieej_dual_stage` — the IEEJ dual-stage HDD benchmark (T. Atsumi, 2022; MATLAB original on
  MathWorks File Exchange 111515, BSD-3; parameters as in ``plant.py`` of the Python port
  ``macs-lab/HDDBenchmarkProblem``, MIT). A 7200 rpm nearline drive with 420 servo sectors, hence
  ``Ts = 1/(120*420) s`` (50.4 kHz, Nyquist 25.2 kHz), a 16-mode VCM and an 8-mode PZT
  milli-actuator, in the benchmark's nine plant cases (temperature x PZT gain).
* :func:`pzt_suspension` — a PZT-actuated suspension as measured on the rig of Kinney, de Callafon
  and de Oliveira (Sec. II): PZT input to slider position seen by a laser Doppler vibrometer (LDV),
  with the VCM + E-block held by a low-bandwidth PD loop closed on that LDV signal.

Modal form
----------
Every model is a modal sum ``P(s) = sum_i r_i / (s^2 + 2 zeta_i w_i s + w_i^2)`` kept in state space
(a 32nd-order polynomial transfer function would not survive ``c2d``; see facts.md). Mode ``i``
has the states ``(y_i, dy_i/dt / w_i)``, ``y_i`` its contribution to the output in nm, for a
flexible mode (so that the A block ``[[0, w], [-w, -2 zeta w]]`` is well scaled) and
``(y_i, dy_i/dt)`` for a rigid-body mode (``w_i = 0``); ``C_i = [1, 0]`` and the input column
carries the residue. The A matrix is block
diagonal, and so is its zero-order-hold discretisation (:func:`c2d_zoh`).

Units
-----
Positions are in **nm** (the benchmark works in metres; its VCM residues are scaled by 1e9 here).
The VCM input is the benchmark's VCM drive signal: ``plant.py`` gives no unit for it, only the
gain ``Kp = 3.7976e7`` (m/s^2 per input unit) of the rigid-body mode. The PZT input is in nm of
static stroke: the benchmark normalises each PZT case to unit DC gain (metres per metre), which
stays 1 nm/nm here. A benchmark controller written for metres (error in m -> VCM input) therefore
needs a factor 1e-9 on its gain when it is fed errors in nm; the PZT path needs no factor.

Delays
------
``plant.py`` contains no delay: the plants are pure modal sums. The benchmark's own time-domain
simulation (``function_simulation.py``) applies the controller output without computation delay,
through a multirate (x2) hold at ``Ts/2`` on both inputs. The discrete models here are plain
single-rate ZOH models at ``Ts``; add a delay or multirate hold in the loop simulation if wanted,
or discretise with an input delay inside the sample by :func:`c2d_zoh_delay`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import control
import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike

from ..frequency import check_Ts as _check_Ts
from ..validation import check_real

__all__ = [
    "TS_IEEJ",
    "IEEJ_KP_VCM",
    "IEEJ_VCM_FREQ_HZ",
    "IEEJ_VCM_KAPPA",
    "IEEJ_VCM_ZETA",
    "IEEJ_PZT_FREQ_HZ",
    "IEEJ_PZT_KAPPA",
    "IEEJ_PZT_ZETA",
    "IEEJ_CASES",
    "IEEJ_TRACK_PITCH_NM",
    "IEEJ_PZT_STROKE_NM",
    "IEEJ_MULTIRATE",
    "ModalModel",
    "modal_ss",
    "c2d_zoh",
    "c2d_zoh_delay",
    "DualStagePlant",
    "ieej_modal",
    "ieej_dual_stage",
    "PDController",
    "pd_controller",
    "pzt_suspension",
    "SUSPENSION_RIG_TS",
    "SUSPENSION_PZT_GAIN_NM_PER_V",
]

# ---------------------------------------------------------------------------------------------
# IEEJ benchmark parameters (plant.py of macs-lab/HDDBenchmarkProblem; Atsumi 2022)
# ---------------------------------------------------------------------------------------------
#: Sampling time of the IEEJ benchmark, 1/(7200/60 * 420) s = 19.84 us (420 sectors at 7200 rpm).
TS_IEEJ: float = 1.0 / (120.0 * 420.0)
#: Input multirate factor of the benchmark (the controller output is held at Ts/2).
IEEJ_MULTIRATE: int = 2
#: Track pitch of the benchmark drive, nm (482 kTPI; ``Tp = 5.2697e-8`` m in the benchmark scripts).
IEEJ_TRACK_PITCH_NM: float = 52.697
#: PZT stroke limit of the benchmark, nm.
IEEJ_PZT_STROKE_NM: float = 50.0
#: VCM rigid-body gain of the benchmark, m/s^2 per VCM input unit.
IEEJ_KP_VCM: float = 3.7976e7

#: VCM mode frequencies, Hz (16 modes, the first is the rigid body).
IEEJ_VCM_FREQ_HZ = np.array(
    [0, 5300, 6100, 6500, 8050, 9600, 14800, 17400, 21000, 26000, 26600, 29000, 32200, 38300, 43300, 44800],
    dtype=float,
)
#: VCM modal residue factors kappa_i (residue = kappa_i * Kp).
IEEJ_VCM_KAPPA = np.array(
    [1, -1.0, 0.1, -0.1, 0.04, -0.7, -0.2, -1.0, 3.0, -3.2, 2.1, -1.5, 2.0, -0.2, 0.3, -0.5], dtype=float
)
#: VCM modal damping ratios.
IEEJ_VCM_ZETA = np.array(
    [0, 0.02, 0.04, 0.02, 0.01, 0.03, 0.01, 0.02, 0.02, 0.012, 0.007, 0.01, 0.03, 0.01, 0.01, 0.01], dtype=float
)
#: PZT mode frequencies, Hz (8 modes; the 100 kHz mode shapes the static gain).
IEEJ_PZT_FREQ_HZ = np.array([14800, 21500, 28000, 40200, 42050, 44400, 46500, 100000], dtype=float)
#: PZT modal residue factors before the unit-DC-gain normalisation.
IEEJ_PZT_KAPPA = np.array([-0.005, -0.01, -0.1, 0.8, 0.3, -0.25, 0.3, 10.0], dtype=float)
#: PZT modal damping ratios.
IEEJ_PZT_ZETA = np.array([0.025, 0.03, 0.05, 0.008, 0.008, 0.01, 0.02, 0.3], dtype=float)

#: The benchmark's nine plant cases: number -> (label, temperature, VCM freq. factor,
#: PZT freq. factor, damping factor, PZT gain factor). LT/RT/HT = low/room/high temperature.
IEEJ_CASES: dict[int, tuple[str, str, float, float, float, float]] = {
    1: ("LT", "low", 1.04, 1.06, 0.8, 1.00),
    2: ("RT", "room", 1.00, 1.00, 1.0, 1.00),
    3: ("HT", "high", 0.96, 0.94, 1.2, 1.00),
    4: ("LT/PZT+5%", "low", 1.04, 1.06, 0.8, 1.05),
    5: ("RT/PZT+5%", "room", 1.00, 1.00, 1.0, 1.05),
    6: ("HT/PZT+5%", "high", 0.96, 0.94, 1.2, 1.05),
    7: ("LT/PZT-5%", "low", 1.04, 1.06, 0.8, 0.95),
    8: ("RT/PZT-5%", "room", 1.00, 1.00, 1.0, 0.95),
    9: ("HT/PZT-5%", "high", 0.96, 0.94, 1.2, 0.95),
}

_NM_PER_M = 1e9


def _as_vector(x: ArrayLike, name: str, n: int | None = None) -> np.ndarray:
    v = np.atleast_1d(np.asarray(x, dtype=float))
    if v.ndim != 1 or v.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} contains non-finite values; pass finite numbers")
    if n is not None and v.size not in (1, n):
        raise ValueError(f"{name} must have {n} entries (one per mode) or be a scalar, got {v.size}")
    return v if n is None or v.size == n else np.full(n, v[0])




# ---------------------------------------------------------------------------------------------
# Modal models
# ---------------------------------------------------------------------------------------------
def modal_ss(freq_hz: ArrayLike, zeta: ArrayLike, residue: ArrayLike) -> control.StateSpace:
    """Continuous modal-sum state space ``sum_i r_i / (s^2 + 2 zeta_i w_i s + w_i^2)``, ``w_i = 2 pi f_i``.

    Block ``i`` has ``A_i = [[0, w_i], [-w_i, -2 zeta_i w_i]]``, ``B_i = [0, r_i / w_i]^T``,
    ``C_i = [1, 0]`` for ``f_i > 0`` and the double integrator ``A_i = [[0, 1], [0, 0]]``,
    ``B_i = [0, r_i]^T`` for a rigid-body mode ``f_i = 0`` (then ``zeta_i`` is ignored): the first
    state of each block is that mode's contribution to the output (nm), the second its rate
    (divided by ``w_i``). The order is ``2 * n_modes``; ``D = 0``.

    Raises ``ValueError`` for mismatched lengths, negative frequencies or damping, non-finite values.
    """
    f = _as_vector(freq_hz, "freq_hz")
    n = f.size
    z = _as_vector(zeta, "zeta", n)
    r = _as_vector(residue, "residue", n)
    if np.any(f < 0):
        raise ValueError("freq_hz must be >= 0 Hz (0 marks a rigid-body mode)")
    if np.any(z < 0):
        raise ValueError("zeta must be >= 0 (damping ratios)")
    A = np.zeros((2 * n, 2 * n))
    B = np.zeros((2 * n, 1))
    C = np.zeros((1, 2 * n))
    for i, (fi, zi, ri) in enumerate(zip(f, z, r)):
        w = 2 * np.pi * fi
        k = 2 * i
        C[0, k] = 1.0
        if w == 0:
            A[k, k + 1] = 1.0
            B[k + 1, 0] = ri
        else:
            A[k, k + 1] = w
            A[k + 1, k] = -w
            A[k + 1, k + 1] = -2 * zi * w
            B[k + 1, 0] = ri / w
    return control.ss(A, B, C, np.zeros((1, 1)))


@dataclass(frozen=True)
class ModalModel:
    """A SISO modal-sum model ``P(s) = sum_i residue_i / (s^2 + 2 zeta_i w_i s + w_i^2)``.

    Attributes
    ----------
    freq_hz : (n,) natural frequencies in Hz (0 = rigid body).
    zeta : (n,) damping ratios.
    residue : (n,) modal residues in output units per input unit per s^2 (nm/(unit s^2) here).
    name : label.
    """

    freq_hz: np.ndarray
    zeta: np.ndarray
    residue: np.ndarray
    name: str = ""

    def __post_init__(self) -> None:
        f = _as_vector(self.freq_hz, "freq_hz")
        z = _as_vector(self.zeta, "zeta", f.size)
        r = _as_vector(self.residue, "residue", f.size)
        if np.any(f < 0):
            raise ValueError("freq_hz must be >= 0 Hz (0 marks a rigid-body mode)")
        if np.any(z < 0):
            raise ValueError("zeta must be >= 0")
        object.__setattr__(self, "freq_hz", f)
        object.__setattr__(self, "zeta", z)
        object.__setattr__(self, "residue", r)

    @property
    def n_modes(self) -> int:
        return int(self.freq_hz.size)

    def ss(self) -> control.StateSpace:
        """Continuous modal state space (see :func:`modal_ss`)."""
        return modal_ss(self.freq_hz, self.zeta, self.residue)

    def response(self, freq_hz: ArrayLike) -> np.ndarray:
        """Continuous frequency response on a grid in Hz, evaluated mode by mode (complex array)."""
        f = np.asarray(freq_hz, dtype=float)
        if not np.all(np.isfinite(f)):
            raise ValueError("freq_hz contains non-finite values")
        s = 2j * np.pi * f[..., None]
        w = 2 * np.pi * self.freq_hz
        return np.sum(self.residue / (s**2 + 2 * self.zeta * w * s + w**2), axis=-1)

    def dc_gain(self) -> float:
        """Static gain ``sum r_i / w_i^2`` (``inf`` with a rigid-body mode)."""
        if np.any(self.freq_hz == 0):
            return float("inf")
        return float(np.sum(self.residue / (2 * np.pi * self.freq_hz) ** 2))

    def scaled(self, freq: ArrayLike = 1.0, damping: ArrayLike = 1.0, residue: ArrayLike = 1.0, gain: float = 1.0,
               name: str | None = None) -> ModalModel:
        """A copy with frequencies x ``freq``, damping x ``damping``, residues x ``residue`` x ``gain``.

        ``freq``, ``damping``, ``residue`` are scalars or per-mode arrays. Note that scaling a mode
        frequency by ``a`` at fixed residue scales that mode's static contribution by ``1/a^2``,
        exactly as the IEEJ benchmark's temperature cases do.
        """
        n = self.n_modes
        fs = _as_vector(freq, "freq", n)
        ds = _as_vector(damping, "damping", n)
        rs = _as_vector(residue, "residue", n)
        if np.any(fs <= 0) or np.any(ds < 0):
            raise ValueError("freq factors must be > 0 and damping factors >= 0")
        return ModalModel(self.freq_hz * fs, self.zeta * ds, self.residue * rs * float(gain),
                          self.name if name is None else name)


def c2d_zoh(sys: control.StateSpace, Ts: float) -> control.StateSpace:
    """Zero-order-hold discretisation of a continuous ``StateSpace`` with sampling time ``Ts`` (s).

    ``[Ad Bd; 0 I] = expm([A B; 0 0] Ts)`` (the augmented-matrix exponential), ``Cd = C``,
    ``Dd = D``. A block-diagonal (modal) A stays block diagonal. Raises ``TypeError`` for a
    non-StateSpace or discrete input and ``ValueError`` for a bad ``Ts``.
    """
    if not isinstance(sys, control.StateSpace):
        raise TypeError(f"sys must be a continuous control.StateSpace, got {type(sys).__name__}")
    if control.isdtime(sys, strict=True):
        raise TypeError("sys is already discrete; pass a continuous-time StateSpace")
    T = _check_Ts(Ts)
    A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * T
    M[:n, n:] = B * T
    E = sla.expm(M)
    return control.ss(E[:n, :n], E[:n, n:], C, D, T)


def c2d_zoh_delay(sys: control.StateSpace, Ts: float, delay_s: float) -> control.StateSpace:
    """Exact zero-order-hold discretisation of a continuous ``StateSpace`` with an input delay.

    The command ``u[k]``, issued at ``k Ts``, reaches the plant ``tau = delay_s`` later (a
    computation and amplifier delay, ``0 <= tau <= Ts``) and is held until ``(k+1) Ts + tau``.
    Over one sample the plant sees ``u[k-1]`` on ``[k Ts, k Ts + tau)`` and ``u[k]`` on
    ``[k Ts + tau, (k+1) Ts)``, so that

    ``x[k+1] = e^{A Ts} x[k] + G1 u[k-1] + G0 u[k]``, ``G0 = int_0^{Ts-tau} e^{A s} ds B``,
    ``G1 = e^{A (Ts-tau)} int_0^{tau} e^{A s} ds B``,

    each block from one augmented-matrix exponential as in :func:`c2d_zoh`. The state is
    augmented with ``u[k-1]`` (one state per input). The output sampled at ``k Ts`` sees the
    input held then: ``y[k] = C x[k] + D u[k]`` for ``tau = 0`` and ``C x[k] + D u[k-1]`` for
    ``tau > 0``. A delay of zero gives :func:`c2d_zoh` (the extra states do not act); a delay of
    one sample gives :func:`c2d_zoh` times ``z^-1``.

    Parameters
    ----------
    sys : control.StateSpace
        Continuous-time model, ``m`` inputs and ``p`` outputs.
    Ts : float
        Sampling time, s.
    delay_s : float
        Input delay ``tau``, s, in ``[0, Ts]``.

    Returns
    -------
    control.StateSpace
        Discrete model (``dt = Ts``) with ``n + m`` states: the ``n`` states of ``sys`` and the
        previous input ``u[k-1]``.

    Raises
    ------
    TypeError
        ``sys`` not a continuous ``StateSpace``; ``Ts`` or ``delay_s`` not a real number.
    ValueError
        A bad ``Ts``; ``delay_s`` outside ``[0, Ts]``.
    """
    if not isinstance(sys, control.StateSpace):
        raise TypeError(f"sys must be a continuous control.StateSpace, got {type(sys).__name__}")
    if control.isdtime(sys, strict=True):
        raise TypeError("sys is already discrete; pass a continuous-time StateSpace")
    Ts = _check_Ts(Ts)
    tau = check_real(delay_s, "delay_s", unit="s")
    if not 0 <= tau <= Ts:
        raise ValueError(f"delay_s must be in [0, Ts] = [0, {Ts:.6g}] s, got {delay_s!r}")
    A, B, C, D = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
    n, m = B.shape

    def phi_gam(t):
        M = np.zeros((n + m, n + m))
        M[:n, :n], M[:n, n:] = A * t, B
        M[:n, n:] *= t
        E = sla.expm(M)
        return E[:n, :n], E[:n, n:]

    P, G0 = phi_gam(Ts - tau)
    Pt, Gt = phi_gam(tau)
    Ad = np.zeros((n + m, n + m))
    Ad[:n, :n] = P @ Pt
    Ad[:n, n:] = P @ Gt
    Bd = np.zeros((n + m, m))
    Bd[:n] = G0
    Bd[n:] = np.eye(m)
    if tau > 0:  # the output at k Ts sees the previous command, still held
        Cd, Dd = np.hstack([C, D]), np.zeros_like(D)
    else:
        Cd, Dd = np.hstack([C, np.zeros_like(D)]), D
    return control.ss(Ad, Bd, Cd, Dd, Ts)


# ---------------------------------------------------------------------------------------------
# IEEJ benchmark
# ---------------------------------------------------------------------------------------------
def _case_number(case: int | str) -> int:
    if isinstance(case, bool):
        raise TypeError("case must be 1..9, 'nominal', 'caseN' or a label such as 'LT/PZT+5%'")
    if isinstance(case, (int, np.integer)):
        if int(case) in IEEJ_CASES:
            return int(case)
        raise ValueError(f"case must be one of 1..9 (the IEEJ benchmark's plant cases), got {case!r}")
    if isinstance(case, str):
        key = case.strip()
        if key.lower() == "nominal":
            return 2
        if key.lower().startswith("case") and key[4:].strip().isdigit():
            return _case_number(int(key[4:]))
        for k, v in IEEJ_CASES.items():
            if key.upper() == v[0].upper():
                return k
        labels = ", ".join(repr(v[0]) for v in IEEJ_CASES.values())
        raise ValueError(f"unknown case {case!r}; use 1..9, 'nominal', 'case1'..'case9' or one of {labels}")
    raise TypeError(f"case must be an int 1..9 or a string, got {type(case).__name__}")


def ieej_modal(case: int | str = "nominal") -> tuple[ModalModel, ModalModel]:
    """The IEEJ benchmark's VCM and PZT modal parameters for one plant case (outputs in nm).

    VCM: ``kappa_i Kp 1e9 / (s^2 + 2 (c_z zeta_i)(c_v w_i) s + (c_v w_i)^2)``; PZT: the 8 modes with
    ``c_p w_i`` and ``c_z zeta_i``, divided by their own static gain (the benchmark normalises each
    temperature case to unit DC gain) and multiplied by the case's PZT gain factor (1, 1.05, 0.95).
    Factors ``(c_v, c_p, c_z)`` = (1.04, 1.06, 0.8) low, (1, 1, 1) room, (0.96, 0.94, 1.2) high
    temperature. Source: ``plant.py`` of macs-lab/HDDBenchmarkProblem (Atsumi 2022).

    ``case``: 1..9, ``"nominal"`` (= 2, room temperature, nominal PZT gain), ``"case1"`` to ``"case9"``
    or a label from :data:`IEEJ_CASES` (``"LT"``, ``"RT/PZT-5%"``, ...). Raises ``ValueError``
    otherwise.
    """
    k = _case_number(case)
    label, _, cv, cp, cz, g = IEEJ_CASES[k]
    vcm = ModalModel(IEEJ_VCM_FREQ_HZ * cv, IEEJ_VCM_ZETA * cz, IEEJ_VCM_KAPPA * IEEJ_KP_VCM * _NM_PER_M,
                     f"IEEJ VCM case {k} ({label})")
    pzt0 = ModalModel(IEEJ_PZT_FREQ_HZ * cp, IEEJ_PZT_ZETA * cz, IEEJ_PZT_KAPPA, "")
    pzt = ModalModel(pzt0.freq_hz, pzt0.zeta, pzt0.residue * (g / abs(pzt0.dc_gain())),
                     f"IEEJ PZT case {k} ({label})")
    return vcm, pzt


@dataclass(frozen=True)
class DualStagePlant:
    """A dual-stage actuator pair: VCM and milli-actuator (PZT), continuous and ZOH-discretised.

    Attributes
    ----------
    vcm, pzt : control.StateSpace
        Continuous models, input (actuator units) -> head position in nm.
    vcm_d, pzt_d : control.StateSpace
        Their ZOH discretisations (``dt = Ts``), same state coordinates.
    Ts : float
        Sampling time in s.
    name : str
        Label.
    case : int or None
        IEEJ plant case number (1..9).
    meta : dict
        Provenance (source, temperature, factors, units, seed, unit index ...).
    vcm_modal, pzt_modal : ModalModel or None
        The :class:`ModalModel` parameters behind ``vcm`` and ``pzt``.

    Notes
    -----
    The head position is ``y = vcm(u_vcm) + pzt(u_pzt)`` (a SIDO plant seen from the controller:
    two inputs, one output). See the module docstring for units and delays.
    """

    vcm: control.StateSpace
    pzt: control.StateSpace
    vcm_d: control.StateSpace
    pzt_d: control.StateSpace
    Ts: float
    name: str = ""
    case: int | None = None
    meta: dict = field(default_factory=dict)
    vcm_modal: ModalModel | None = None
    pzt_modal: ModalModel | None = None

    @classmethod
    def from_modal(cls, vcm: ModalModel, pzt: ModalModel, Ts: float = TS_IEEJ, name: str = "",
                   case: int | None = None, meta: dict | None = None) -> DualStagePlant:
        """Build the plant (continuous + ZOH) from two :class:`ModalModel` objects."""
        if not isinstance(vcm, ModalModel) or not isinstance(pzt, ModalModel):
            raise TypeError("vcm and pzt must be ModalModel objects")
        T = _check_Ts(Ts)
        v, p = vcm.ss(), pzt.ss()
        return cls(v, p, c2d_zoh(v, T), c2d_zoh(p, T), T, name, case, dict(meta or {}), vcm, pzt)

    def with_Ts(self, Ts: float) -> DualStagePlant:
        """The same plant discretised at another sampling time (e.g. ``Ts/2`` for a multirate hold)."""
        T = _check_Ts(Ts)
        return replace(self, vcm_d=c2d_zoh(self.vcm, T), pzt_d=c2d_zoh(self.pzt, T), Ts=T)

    def dual_input(self, discrete: bool = True) -> control.StateSpace:
        """The two-input, one-output plant ``[u_vcm, u_pzt] -> y`` (nm), discrete by default."""
        a, b = (self.vcm_d, self.pzt_d) if discrete else (self.vcm, self.pzt)
        A = sla.block_diag(a.A, b.A)
        B = sla.block_diag(a.B, b.B)
        C = np.hstack([a.C, b.C])
        D = np.hstack([a.D, b.D])
        return control.ss(A, B, C, D, self.Ts) if discrete else control.ss(A, B, C, D)


def ieej_dual_stage(case: int | str = "nominal", Ts: float = TS_IEEJ) -> DualStagePlant:
    """The IEEJ dual-stage HDD benchmark plant (Atsumi 2022) for one of its nine cases.

    VCM: 16 modes (rigid body + 15 resonances from 5.3 to 44.8 kHz), ``Kp = 3.7976e7`` m/s^2 per
    input unit, output in nm. PZT: 8 modes (14.8 ... 100 kHz), unit DC gain (nm per nm of static
    stroke) times the case's gain factor. Both in modal state space (order 32 and 16) and ZOH
    discretised at ``Ts`` (default ``1/(120*420)`` s, the benchmark's rate; Nyquist 25.2 kHz). No
    delay is included (``plant.py`` has none; see the module docstring). Parameters: ``plant.py``
    of macs-lab/HDDBenchmarkProblem.

    ``case`` as in :func:`ieej_modal` (``"nominal"`` = case 2, room temperature). Raises
    ``ValueError``/``TypeError`` for a bad case or ``Ts``.
    """
    k = _case_number(case)
    vcm, pzt = ieej_modal(k)
    label, temp, cv, cp, cz, g = IEEJ_CASES[k]
    meta = {
        "source": "IEEJ dual-stage HDD benchmark, plant.py (Atsumi 2022; macs-lab/HDDBenchmarkProblem)",
        "case_label": label,
        "temperature": temp,
        "vcm_freq_factor": cv,
        "pzt_freq_factor": cp,
        "damping_factor": cz,
        "pzt_gain_factor": g,
        "units": "output nm; VCM input: benchmark drive unit; PZT input: nm of static stroke",
        "delay": "none (plant.py has none)",
    }
    return DualStagePlant.from_modal(vcm, pzt, Ts, f"IEEJ case {k} ({label})", k, meta)


# ---------------------------------------------------------------------------------------------
# Kinney et al. PZT-actuated suspension on an LDV rig
# ---------------------------------------------------------------------------------------------
#: Sampling time of the simulated Kinney rig (DSP running the PD loop and the signal analyser), s.
#: ASSUMPTION: Kinney et al. do not state it; 100 kHz puts the Nyquist frequency (50 kHz) above the
#: suspension modes of the PZT model (14.8 - 46.5 kHz) that an LDV measurement would show.
SUSPENSION_RIG_TS: float = 1e-5
#: PZT suspension stroke sensitivity, nm/V. ASSUMPTION: the Kinney paper gives no gain; tens of
#: nm/V is the usual order for PZT-actuated suspensions. Only the dB offset of the FRFs depends on it.
SUSPENSION_PZT_GAIN_NM_PER_V: float = 20.0


@dataclass(frozen=True)
class PDController:
    """A PD controller with roll-off, ``K(s) = k (s + w_z) / (1 + s / w_p)`` (error in nm -> VCM input).

    Designed by :func:`pd_controller` for crossover ``bandwidth_hz`` on the rigid-body VCM gain.
    Continuous time; :meth:`ss` gives its one-state realisation.

    Attributes
    ----------
    k : float
        Gain, in VCM input units per nm times s (``K(0) = k w_z``), set so that
        ``|K(jw_c) Kp / w_c^2| = 1`` at ``w_c = 2 pi bandwidth_hz``; its sign is that of the
        rigid-body residue ``Kp``.
    wz : float
        Zero ``w_z``, rad/s: ``w_c / lead_ratio``.
    wp : float
        Roll-off pole ``w_p``, rad/s: ``w_c lead_ratio``.
    bandwidth_hz : float
        The crossover frequency it is designed for, Hz.
    """

    k: float
    wz: float
    wp: float
    bandwidth_hz: float

    def ss(self) -> control.StateSpace:
        """Continuous state space of K(s) (one state)."""
        # K(s) = k wp (s + wz)/(s + wp) = k wp [1 + (wz - wp)/(s + wp)]
        kw = self.k * self.wp
        return control.ss([[-self.wp]], [[1.0]], [[kw * (self.wz - self.wp)]], [[kw]])


def pd_controller(vcm: ModalModel, bandwidth_hz: float = 200.0, lead_ratio: float = 3.0) -> PDController:
    """A low-bandwidth PD (lead) loop for the VCM rigid-body mode, crossover at ``bandwidth_hz``.

    Zero at ``bandwidth_hz / lead_ratio``, roll-off pole at ``bandwidth_hz * lead_ratio`` (phase
    margin on the rigid body ``atan(r) - atan(1/r)`` = 53 deg for r = 3), gain set so that
    ``|K(jw_c) Kp / w_c^2| = 1`` with ``Kp`` the rigid-body residue. ASSUMPTION: Kinney et al.
    (Sec. II) only say that a simple PD loop on the LDV signal stabilised the VCM; 200 Hz is a
    plausible "low" bandwidth (well below the 5.3 kHz first VCM resonance).
    Raises ``ValueError`` for a non-positive bandwidth or lead ratio <= 1, or a VCM without a
    rigid-body mode.
    """
    if not (np.isfinite(bandwidth_hz) and bandwidth_hz > 0):
        raise ValueError(f"bandwidth_hz must be a positive frequency in Hz, got {bandwidth_hz!r}")
    if not (np.isfinite(lead_ratio) and lead_ratio > 1):
        raise ValueError(f"lead_ratio must be > 1, got {lead_ratio!r}")
    rigid = np.flatnonzero(vcm.freq_hz == 0)
    if rigid.size == 0:
        raise ValueError("vcm must contain a rigid-body mode (freq 0) for the PD design")
    kp = float(np.sum(vcm.residue[rigid]))
    wc = 2 * np.pi * bandwidth_hz
    wz, wp = wc / lead_ratio, wc * lead_ratio
    k = wc**2 * np.sqrt(1 + (wc / wp) ** 2) / (abs(kp) * np.sqrt(wc**2 + wz**2))
    return PDController(float(np.sign(kp) * k), wz, wp, float(bandwidth_hz))


def pzt_suspension(pzt: ModalModel | None = None, vcm: ModalModel | None = None,
                   pd_bandwidth_hz: float = 200.0,
                   pzt_gain_nm_per_v: float = SUSPENSION_PZT_GAIN_NM_PER_V,
                   pd: PDController | None = None) -> control.StateSpace:
    """PZT-actuated suspension on the Kinney et al. rig: PZT voltage -> LDV slider position (nm).

    The rig of Kinney, de Callafon and de Oliveira (Sec. II): a Hutchinson Magnum 5E PZT-actuated
    suspension on an E-block, the slider position measured by an LDV and fed back through a simple
    PD loop that holds the VCM/E-block. With ``y = P_v u_v + P_p u_p`` and ``u_v = -K y``, the
    measured response is ``P_p / (1 + K P_v)`` (continuous; the DSP loop is fast relative to its
    bandwidth, see :data:`SUSPENSION_RIG_TS`).

    Sources / assumptions (the paper gives no model):

    * PZT and VCM dynamics: the IEEJ benchmark's room-temperature PZT and VCM modal models
      (``plant.py``, Atsumi 2022) — a public, physically plausible dual-stage pair with arm/E-block
      modes coupling into the PZT path (14.8, 21.5 kHz) and suspension modes above 25 kHz. They
      stand in for the Magnum 5E, whose measured FRFs are not public.
    * PZT gain: ``pzt_gain_nm_per_v`` (default 20 nm/V, an assumption) times the unit-DC-gain PZT.
    * PD loop: ``pd`` if given, else :func:`pd_controller` designed on the **nominal** IEEJ VCM
      for ``pd_bandwidth_hz`` (default 200 Hz, an assumption): one fixed rig controller for every
      unit of a population, as on a real rig.

    ``pzt``/``vcm`` default to :func:`ieej_modal` ``("nominal")`` (the population generator passes
    perturbed ones; ``pzt`` is used as given, then scaled by ``pzt_gain_nm_per_v``). Returns a
    continuous ``StateSpace`` of order ``2 n_pzt + 2 n_vcm + 1``; raises ``ValueError`` for a bad
    gain or bandwidth and ``RuntimeError`` if the PD loop does not stabilise the given VCM.
    """
    v0, p0 = ieej_modal("nominal")
    vcm = v0 if vcm is None else vcm
    pzt = p0 if pzt is None else pzt
    if not isinstance(vcm, ModalModel) or not isinstance(pzt, ModalModel):
        raise TypeError("pzt and vcm must be ModalModel objects (or None for the defaults)")
    if not (np.isfinite(pzt_gain_nm_per_v) and pzt_gain_nm_per_v != 0):
        raise ValueError(f"pzt_gain_nm_per_v must be finite and non-zero, got {pzt_gain_nm_per_v!r}")
    if pd is None:
        pd = pd_controller(v0, pd_bandwidth_hz)
    elif not isinstance(pd, PDController):
        raise TypeError(f"pd must be a PDController (see pd_controller) or None, got {type(pd).__name__}")
    K = pd.ss()
    Pv, Pp = vcm.ss(), pzt.ss()
    Av, Bv, Cv = (np.asarray(m, float) for m in (Pv.A, Pv.B, Pv.C))
    Ap, Bp, Cp = (np.asarray(m, float) for m in (Pp.A, Pp.B, Pp.C))
    Bp = Bp * pzt_gain_nm_per_v
    Ak, Bk, Ck, Dk = (np.asarray(m, float) for m in (K.A, K.B, K.C, K.D))
    nv, npz, nk = Av.shape[0], Ap.shape[0], Ak.shape[0]
    # states (x_p, x_v, x_k); y = Cp x_p + Cv x_v; u_v = Ck x_k - Dk y; dx_k = Ak x_k - Bk y
    Cy = np.hstack([Cp, Cv, np.zeros((1, nk))])
    A = np.zeros((npz + nv + nk,) * 2)
    A[:npz, :npz] = Ap
    A[npz:npz + nv, npz:npz + nv] = Av
    A[npz:npz + nv, npz + nv:] = Bv @ Ck
    A[npz:npz + nv, :] -= Bv @ Dk @ Cy
    A[npz + nv:, npz + nv:] = Ak
    A[npz + nv:, :] -= Bk @ Cy
    B = np.vstack([Bp, np.zeros((nv + nk, 1))])
    sys = control.ss(A, B, Cy, np.zeros((1, 1)))
    if np.max(np.real(np.linalg.eigvals(A))) >= 0:
        raise RuntimeError(
            f"the PD loop (bandwidth {pd.bandwidth_hz} Hz) does not stabilise this VCM; lower pd_bandwidth_hz"
        )
    return sys
