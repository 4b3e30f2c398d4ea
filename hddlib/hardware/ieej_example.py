"""The IEEJ benchmark's own example controllers, in this library's units and loop.

The IEEJ dual-stage HDD benchmark (T. Atsumi, "Magnetic-head positioning control system in
HDDs", IEEJ technical committee, 2022; MATLAB original on MathWorks File Exchange 111515, BSD-3)
ships, besides the plant, one example controller set:

* ``Cd_vcm``: the VCM feedback controller, discrete at ``Ts``, 9 states (an integrator among
  them), input the position error in **metres**, output the VCM drive signal;
* ``Cd_pzt``: the PZT feedback controller, discrete at ``Ts``, 5 states, metres -> metres of
  PZT stroke;
* ``Fm_vcm``, ``Fm_pzt``: the multirate interpolation filters, discrete at ``Ts/2`` (24 and 10
  states, each a cascade of second-order sections), through which each controller output passes
  before it is held for ``Ts/2`` (the benchmark's x2 multirate hold on the control inputs).

The benchmark closes them in **parallel**: ``e = r - y``, ``u_v = Cd_vcm e``, ``u_m = Cd_pzt e``,
so the open loop is ``L = P_v Cd_vcm + P_m Cd_pzt`` with ``P_v``, ``P_m`` the actuators seen
through ``F_m`` and the hold (its ``Plot_control_system``: ``Fr_L = Fr_Pd_vcm*Fr_Cd_vcm +
Fr_Pd_pzt*Fr_Cd_pzt``; its time simulation forms ``e = -y + d_RRO`` and feeds ``e`` to both).
The benchmark adds no computation delay and no sensor noise.

Source of the numbers
---------------------
The MATLAB original stores the four systems in ``Data_Cd.mat`` and ``Data_Fm.mat`` (binary).
Their state-space matrices are printed, to four significant digits (MATLAB's display precision),
in the public Python translations of the benchmark, ``utils.py`` of ``liuzd1997/PyHDDBenchmark``
and of ``macs-lab/HDDBenchmarkProblem`` (MIT), which agree entry by entry. The matrices below are
those printed values; the printed sampling times (1.9841e-05 s and 9.9206e-06 s) are the rounded
``Ts = 1/50400`` s and ``Ts/2``, used here exactly. With four digits the controllers are the
benchmark's to within about 1e-4 relative in each coefficient, not bit for bit.

Units in this library
---------------------
Positions are in nm here (:mod:`hddlib.hardware.models`), so the VCM controller's output
matrices ``C``, ``D`` carry a factor 1e-9 (error in nm -> drive units); the PZT controller is
dimensionless (m/m = nm/nm) and the filters act on actuator commands, so they are unchanged.

How it plugs in
---------------
:func:`ieej_example_controller` returns an :class:`IEEJExampleController`, a
:class:`~hddlib.hardware.baseline.BaselineController` whose structure is parallel (``Ĝ_m = 0``):
``loop``, ``effective_plant``, ``responses`` and ``margins`` behave as for the baseline, so
:class:`~hddlib.hardware.servo.ServoLoop`, :func:`~hddlib.hardware.baseline.simulate_baseline`
(``controller=``) and :func:`~hddlib.hardware.levels.pes_sigma` take it as they take the
baseline. :func:`dual_stage_open_loop` gives the open loop of either controller as one discrete
state-space model, for the exact margins of :func:`hddlib.lti.margins`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import control
import numpy as np

from .baseline import BaselineController
from .models import IEEJ_CASES, IEEJ_MULTIRATE, TS_IEEJ, DualStagePlant, ieej_dual_stage
from .servo import ServoLoop, frequency_response

if TYPE_CHECKING:
    from collections.abc import Iterable

    from numpy.typing import ArrayLike

__all__ = [
    "IEEJ_CD_VCM",
    "IEEJ_CD_PZT",
    "IEEJ_FM_VCM",
    "IEEJ_FM_PZT",
    "IEEJExampleController",
    "ieej_example_controller",
    "dual_stage_open_loop",
    "CaseCertificate",
    "CaseCertificates",
    "case_certificates",
]

# ---------------------------------------------------------------------------------------------
# The benchmark's matrices (module docstring: four significant digits, metres)
# ---------------------------------------------------------------------------------------------
_CV_A = (
    (0.3698, -0.1788, 0, 0.06347, 0.07123, 0.0108, 0.1905, -0.007906, 0.3993),
    (0.4453, 0.9419, 0, 0.02063, 0.02315, 0.003512, 0.06192, -0.00257, 0.1298),
    (0.01809, 0.07891, 1, 0.0008384, 0.0009409, 0.0001427, 0.002516, -0.0001044, 0.005275),
    (0, 0, 0, -0.9378, 0.06619, 0.01004, 0.177, -0.007347, 0.3711),
    (0, 0, 0, 0, 1.124, -0.02249, 0.1706, -0.00708, 0.3576),
    (0, 0, 0, 0, 16, 0, 0, 0, 0),
    (0, 0, 0, 0, 0, 0, 0.5258, -0.02182, 1.102),
    (0, 0, 0, 0, 0, 0, 8, 0, 0),
    (0, 0, 0, 0, 0, 0, 0, 0, 0.2038),
)
_CV_B = (0.004101, 0.001333, 5.417e-05, -0.0006892, -0.0006641, 0, -0.002047, 0, 0.008734)
_CV_C = (-226.7, -143.1, 3.927, 62.47, 70.11, 10.63, 187.5, -7.782, 393.1)
_CV_D = 4.037

_CP_A = (
    (-0.9378, 0.01655, 0.0803, 0.0885, -0.05877),
    (0, 1.124, -0.7196, 0.3411, -0.2265),
    (0, 0.5, 0, 0, 0),
    (0, 0, 0, 0.5258, -0.3492),
    (0, 0, 0, 0.5, 0),
)
_CP_B = (0.09679, 0.3731, 0, 0.575, 0)
_CP_C = (0.4578, 0.1285, 0.6235, 0.6871, -0.4563)
_CP_D = 0.7514

# Fm_pzt: 5 second-order sections, each (a11, a12) on the diagonal and a coupling row to the
# following sections; stored as the full upper block-triangular A.
_FP_A = (
    (1.088, -0.8294, -0.0265, 0.1441, 0.1051, 0.2489, 0.1747, 0.24, 0.06976, 0.09637),
    (1, 0, 0, 0, 0, 0, 0, 0, 0, 0),
    (0, 0, 0.4113, -0.7649, 0.115, 0.2725, 0.1913, 0.2629, 0.0764, 0.1055),
    (0, 0, 1, 0, 0, 0, 0, 0, 0, 0),
    (0, 0, 0, 0, -0.2773, -0.4853, 0.2452, 0.337, 0.09793, 0.1353),
    (0, 0, 0, 0, 1, 0, 0, 0, 0, 0),
    (0, 0, 0, 0, 0, 0, -0.3191, -0.1653, 0.478, 0.6604),
    (0, 0, 0, 0, 0, 0, 0.5, 0, 0, 0),
    (0, 0, 0, 0, 0, 0, 0, 0, -0.7463, -0.4005),
    (0, 0, 0, 0, 0, 0, 0, 0, 0.5, 0),
)
_FP_B = (0.08534, 0, 0.09346, 0, 0.1198, 0, 0.5848, 0, 1.0, 0)
_FP_C = (-0.1256, 0.2176, -0.04971, 0.2704, 0.1971, 0.4668, 0.3277, 0.4503, 0.1309, 0.1808)
_FP_D = 0.1601

# Fm_vcm: 12 second-order sections in the same upper block-triangular form. Row 2i holds the
# section's own pair (a, b) at columns 2i, 2i+1 and its coupling to the later sections; row
# 2i+1 is the shift row (1 or 0.5 at column 2i). Stored as (diagonal pair, shift, coupling).
_FV_TOP = (
    (1.82, -0.9386, (-0.01716, 0.01955, -0.02081, 0.03475, -0.0347, 0.07612, -0.0244, 0.1173, 0.007164,
                     0.08666, 0.00505, 0.04144, 0.01156, 0.04172, 0.04099, 0.07872, 0.03279, 0.04083,
                     0.0405, 0.04084, 0.0389, 0.03774)),
    (1.739, -0.9803, (-0.01046, 0.01746, -0.01744, 0.03825, -0.01226, 0.05892, 0.0036, 0.04354, 0.002537,
                      0.02082, 0.005811, 0.02096, 0.0206, 0.03956, 0.01647, 0.02052, 0.02035, 0.02052,
                      0.01955, 0.01897)),
    (1.175, -0.9462, (-0.03552, 0.07791, -0.02498, 0.12, 0.007333, 0.0887, 0.005169, 0.04242, 0.01184,
                      0.04271, 0.04196, 0.08058, 0.03356, 0.04179, 0.04145, 0.04181, 0.03982, 0.03863)),
    (0.8875, -0.8972, (-0.02607, 0.1253, 0.007654, 0.09259, 0.005395, 0.04428, 0.01236, 0.04458, 0.0438,
                       0.08411, 0.03503, 0.04362, 0.04327, 0.04364, 0.04157, 0.04033)),
    (0.4488, -0.6752, (0.01826, 0.2209, 0.01287, 0.1057, 0.02948, 0.1064, 0.1045, 0.2007, 0.08358, 0.1041,
                       0.1032, 0.1041, 0.09918, 0.09622)),
    (-0.0882, -0.8504, (0.00686, 0.0563, 0.01571, 0.05668, 0.05569, 0.1069, 0.04454, 0.05547, 0.05502,
                        0.05548, 0.05285, 0.05127)),
    (-0.1566, -0.8472, (0.03353, 0.121, 0.1189, 0.2283, 0.09507, 0.1184, 0.1174, 0.1184, 0.1128, 0.1094)),
    (-0.4247, -0.8346, (0.1276, 0.245, 0.102, 0.1271, 0.1261, 0.1271, 0.1211, 0.1175)),
    (-0.6766, -0.6694, (0.1213, 0.1511, 0.1499, 0.1511, 0.144, 0.1397)),
    (-1.29, -0.7876, (0.1644, 0.1658, 0.1579, 0.1532)),
    (-1.577, -0.7635, (0.1753, 0.17)),
    (-1.632, -0.7563, ()),
)
_FV_B_TOP = (0.09968, 0.05009, 0.102, 0.1065, 0.2541, 0.1354, 0.289, 0.3103, 0.3688, 0.4047, 0.4491, 0.5)
_FV_C = (-0.1736, 0.1852, -0.06698, 0.07632, -0.08124, 0.1356, -0.1354, 0.2971, -0.09525, 0.4577, 0.02796,
         0.3382, 0.01971, 0.1618, 0.04514, 0.1628, 0.16, 0.3073, 0.128, 0.1594, 0.1581, 0.1594, 0.1519,
         0.1473)
_FV_D = 0.3891


def _fm_vcm_matrices() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    n = 2 * len(_FV_TOP)
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    for i, (a, b, coupling) in enumerate(_FV_TOP):
        r = 2 * i
        A[r, r], A[r, r + 1] = a, b
        A[r, r + 2:] = coupling
        A[r + 1, r] = 1.0
        B[r, 0] = _FV_B_TOP[i]
    return A, B, np.array([_FV_C], dtype=float), np.array([[_FV_D]])


def _mats(A, B, C, D) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    return (np.array(A, dtype=float), np.array(B, dtype=float).reshape(-1, 1),
            np.array(C, dtype=float).reshape(1, -1), np.array([[float(D)]]))


#: ``Cd_vcm`` of the benchmark as ``(A, B, C, D)``: position error in **metres** -> VCM drive
#: signal, discrete at ``Ts = 1/50400`` s (module docstring for the source and precision).
IEEJ_CD_VCM: tuple = _mats(_CV_A, _CV_B, _CV_C, _CV_D)
#: ``Cd_pzt`` of the benchmark as ``(A, B, C, D)``: metres -> metres of PZT stroke, at ``Ts``.
IEEJ_CD_PZT: tuple = _mats(_CP_A, _CP_B, _CP_C, _CP_D)
#: ``Fm_vcm``, the VCM multirate interpolation filter, ``(A, B, C, D)`` at ``Ts/2``.
IEEJ_FM_VCM: tuple = _fm_vcm_matrices()
#: ``Fm_pzt``, the PZT multirate interpolation filter, ``(A, B, C, D)`` at ``Ts/2``.
IEEJ_FM_PZT: tuple = _mats(_FP_A, _FP_B, _FP_C, _FP_D)

_NM = 1e-9  # metres per nm


@dataclass(frozen=True)
class IEEJExampleController(BaselineController):
    """The benchmark's example controllers as a :class:`~hddlib.hardware.baseline.BaselineController`.

    The same fields, filled by :func:`ieej_example_controller`, with the **parallel** structure of
    the benchmark: ``u_v = K_v e`` and ``u_m = K_m e``. :meth:`loop` builds a
    ``structure="parallel"`` :class:`~hddlib.hardware.servo.ServoLoop` (the same closed loop as
    the decoupled structure with ``Ĝ_m = 0``) and :meth:`responses` uses ``L = P_v K_v + P_m K_m``.

    Attributes
    ----------
    Kv : control.StateSpace
        ``Cd_vcm`` for errors in nm (its output matrices ``C``, ``D`` times 1e-9): PES in nm ->
        VCM drive signal, 9 states, at ``Ts``.
    Km : control.StateSpace
        ``Cd_pzt``: PES in nm -> PZT input in nm of stroke (dimensionless, unchanged), 5 states,
        at ``Ts``.
    pzt_model : control.TransferFunction
        The zero system at ``Ts`` (``Ĝ_m = 0``: the parallel structure).
    Ts : float
        Sampling time, s: exactly ``1/50400`` (:data:`~hddlib.hardware.models.TS_IEEJ`).
    design : dict
        What the controllers are: ``source``, ``structure``, ``multirate``, ``units`` (the 1e-9
        factor) and ``orders`` (state counts of ``Cd_vcm``, ``Cd_pzt``, ``Fm_vcm``, ``Fm_pzt``).
    fm_vcm, fm_pzt : control.StateSpace
        ``Fm_vcm`` (24 states) and ``Fm_pzt`` (10 states), the benchmark's multirate
        interpolation filters, discrete at ``Ts/2``.
    multirate : int
        Factor of the multirate hold, 2 (:data:`~hddlib.hardware.models.IEEJ_MULTIRATE`).
    """

    def loop(self, plant: DualStagePlant, structure: str = "parallel",
             addon: control.LTI | None = None) -> ServoLoop:
        """The benchmark's parallel dual-stage loop on ``plant`` (``"parallel"``; ``"decoupled"``
        is accepted and gives the same loop, ``Ĝ_m = 0``), or the single-stage VCM loop
        (``"siso"``, the PZT switched off). Disturbances enter as in the baseline's loop (the
        ``vcm_input`` before the multirate filter, whose gain is 1 to within 0.1 dB below 2 kHz)."""
        vcm, pzt = self.effective_plant(plant)
        if structure == "siso":
            return ServoLoop(vcm, self.Kv, Ts=self.Ts, addon=addon)
        if structure not in ("parallel", "decoupled"):
            raise ValueError(f"structure must be 'parallel', 'decoupled' or 'siso', got {structure!r}")
        return ServoLoop(vcm, self.Kv, pzt, self.Km, structure="parallel", addon=addon, Ts=self.Ts)

    def responses(self, plant: DualStagePlant, freq_hz: ArrayLike) -> dict:
        """As :meth:`BaselineController.responses` for the parallel structure:
        ``L = P_v K_v + P_m K_m``, ``S = 1/(1 + L)``; ``Sv``, ``Sm`` the single loops."""
        f = np.asarray(freq_hz, dtype=float)
        vcm, pzt = self.effective_plant(plant)
        Pv, Pm = frequency_response(vcm, f), frequency_response(pzt, f)
        Kv, Km = frequency_response(self.Kv, f), frequency_response(self.Km, f)
        L = Pv * Kv + Pm * Km
        S = 1.0 / (1.0 + L)
        return {"f": f, "Pv": Pv, "Pm": Pm, "Kv": Kv, "Km": Km, "L": L, "S": S, "T": 1.0 - S,
                "Sv": 1 / (1 + Pv * Kv), "Sm": 1 / (1 + Pm * Km)}


def ieej_example_controller(Ts: float = TS_IEEJ) -> IEEJExampleController:
    """The IEEJ benchmark's example controllers ``Cd_vcm``, ``Cd_pzt`` and multirate filters
    ``Fm_vcm``, ``Fm_pzt`` (Atsumi 2022; module docstring for the source), ready for this
    library's loop: errors in nm, VCM output in drive units, PZT output in nm of stroke.

    The controllers are fixed discrete systems designed for the benchmark's rate, so ``Ts`` must
    be ``1/50400`` s (the argument exists to make that explicit; anything else raises
    ``ValueError``). The returned :class:`IEEJExampleController` is stable on all nine plant
    cases of the benchmark (``tests/test_ieej_example.py``).
    """
    if not (isinstance(Ts, (int, float)) and abs(float(Ts) - TS_IEEJ) <= 1e-9 * TS_IEEJ):
        raise ValueError(f"the IEEJ example controllers are designed for Ts = 1/50400 s, got Ts={Ts!r}")
    Ts = TS_IEEJ
    A, B, C, D = IEEJ_CD_VCM
    Kv = control.ss(A, B, C * _NM, D * _NM, Ts)
    Km = control.ss(*IEEJ_CD_PZT, Ts)
    Tf = Ts / IEEJ_MULTIRATE
    fmv = control.ss(*IEEJ_FM_VCM, Tf)
    fmp = control.ss(*IEEJ_FM_PZT, Tf)
    zero = control.tf([0.0], [1.0], Ts)
    design = {
        "source": "IEEJ benchmark example controllers (Atsumi 2022), matrices as printed (4 digits) in "
                  "utils.py of liuzd1997/PyHDDBenchmark and macs-lab/HDDBenchmarkProblem",
        "structure": "parallel: u_v = Cd_vcm e, u_m = Cd_pzt e (Gm_hat = 0)",
        "multirate": IEEJ_MULTIRATE,
        "units": "Cd_vcm output matrices x 1e-9 (error in nm); Cd_pzt, Fm_vcm, Fm_pzt unchanged",
        "orders": {"Cd_vcm": Kv.nstates, "Cd_pzt": Km.nstates, "Fm_vcm": fmv.nstates, "Fm_pzt": fmp.nstates},
    }
    return IEEJExampleController(Kv, Km, zero, Ts, design, fmv, fmp, IEEJ_MULTIRATE)


def dual_stage_open_loop(controller: BaselineController, plant: DualStagePlant) -> control.StateSpace:
    """The dual-stage open loop ``L = 1/S - 1`` of ``controller`` on ``plant`` as one discrete
    state-space model, for exact margins (:func:`hddlib.lti.margins`) and peaks.

    ``L = P_v K_v (1 + Ĝ_m K_m) + P_m K_m`` with the actuators as the controller sees them
    (:meth:`~hddlib.hardware.baseline.BaselineController.effective_plant`) and ``Ĝ_m`` the
    controller's ``pzt_model`` (``z^-1`` for the baseline, ``0`` for the benchmark's parallel
    controllers, where the first term is ``P_v K_v``). Its sensitivity ``1/(1 + L)`` is the
    loop's ``E_{r->e}``. Raises ``TypeError`` for arguments of the wrong kind.
    """
    if not isinstance(controller, BaselineController):
        raise TypeError("controller must be a BaselineController (baseline_controller() or ieej_example_controller())")
    if not isinstance(plant, DualStagePlant):
        raise TypeError("plant must be a DualStagePlant")
    vcm, pzt = controller.effective_plant(plant)
    Ts = controller.Ts
    Kv, Km = control.ss(controller.Kv), control.ss(controller.Km)
    pm_path = control.series(Km, control.ss(pzt))
    gm = controller.pzt_model
    gm_zero = isinstance(gm, control.TransferFunction) and not np.any(np.asarray(gm.num[0][0]))
    if gm_zero:
        v_in = control.ss([], [], [], [[1.0]], dt=Ts)
    else:
        one = control.ss([], [], [], [[1.0]], dt=Ts)
        v_in = control.parallel(one, control.series(Km, control.ss(gm)))
    v_path = control.series(v_in, Kv, control.ss(vcm))
    return control.parallel(v_path, pm_path)


@dataclass(frozen=True)
class CaseCertificate:
    """Exact stability and margins of a controller's dual-stage loop on one benchmark plant case
    (:func:`case_certificates`). Every figure is exact: from the eigenvalues of the assembled
    closed loop or from :func:`hddlib.lti.margins` of :func:`dual_stage_open_loop` (every
    crossover a root, no grid).

    Attributes
    ----------
    label : str
        The case's name in the benchmark (:data:`~hddlib.hardware.models.IEEJ_CASES`), e.g.
        ``"HT/PZT+5%"``.
    stable : bool
        Closed-loop stability, :func:`hddlib.lti.is_stable` on ``controller.loop(plant).closed_loop``.
    pole_radius : float
        Largest closed-loop pole modulus (spectral radius of that closed loop).
    gm_db : float
        Gain margin, dB: the smallest over the phase crossovers with ``|L| < 1`` (the upper gain
        margin, the definition of the baseline's search); ``inf`` without such a crossover.
    pm_deg : float
        Phase margin, degrees: the smallest ``|PM|`` (with its sign) over all gain crossovers;
        ``inf`` without a gain crossover.
    s_peak_db : float
        Peak of the sensitivity ``|S|`` over the whole band, dB (``-20 log10`` of the stability
        margin ``sm``).
    s_peak_hz : float
        Where that peak is attained, Hz.
    """

    label: str
    stable: bool
    pole_radius: float
    gm_db: float
    pm_deg: float
    s_peak_db: float
    s_peak_hz: float


@dataclass(frozen=True)
class CaseCertificates:
    """Exact stability and margins of a controller's dual-stage loop on a set of benchmark plant
    cases, and the worst of each over them (:func:`case_certificates`). Exact, as each
    :class:`CaseCertificate`.

    Attributes
    ----------
    cases : dict
        Case number (a key of :data:`~hddlib.hardware.models.IEEJ_CASES`) -> its
        :class:`CaseCertificate`, in the order the cases were given.
    worst_gm_db : float
        Smallest ``gm_db`` over the cases, dB.
    worst_gm_case : int
        The case where it is attained (the first one on a tie).
    worst_pm_deg : float
        Smallest ``pm_deg`` over the cases, degrees.
    worst_pm_case : int
        The case where it is attained (the first one on a tie).
    worst_s_peak_db : float
        Largest ``s_peak_db`` over the cases, dB.
    worst_s_case : int
        The case where it is attained (the first one on a tie).
    max_pole_radius : float
        Largest ``pole_radius`` over the cases.
    all_stable : bool
        Every case's loop is stable.
    """

    cases: dict
    worst_gm_db: float
    worst_gm_case: int
    worst_pm_deg: float
    worst_pm_case: int
    worst_s_peak_db: float
    worst_s_case: int
    max_pole_radius: float
    all_stable: bool


def case_certificates(controller: BaselineController, cases: Iterable[int] | None = None) -> CaseCertificates:
    """Exact stability and margins of ``controller``'s dual-stage loop on the benchmark's plant
    cases (default all nine, :data:`~hddlib.hardware.models.IEEJ_CASES`).

    Per case: ``stable`` and ``pole_radius`` from the eigenvalues of the assembled closed loop
    (:func:`hddlib.lti.is_stable` on ``controller.loop(plant).closed_loop``); from
    :func:`hddlib.lti.margins` of :func:`dual_stage_open_loop` (every crossover found exactly, no
    grid): ``gm_db``, the smallest gain margin over the phase crossovers with ``|L| < 1`` (the
    upper gain margin, the definition of the baseline's search), ``pm_deg``, the smallest phase
    margin (smallest ``|PM|``, with its sign) over all gain crossovers, and
    ``s_peak_db``/``s_peak_hz``, the peak of ``|S|`` over the whole band (``1/sm``). Also the
    worst of each over the cases (and the case of each) and ``max_pole_radius``.

    Returns
    -------
    CaseCertificates
        One :class:`CaseCertificate` per case and the worst figures over them.
    """
    from .. import lti

    ks = list(IEEJ_CASES) if cases is None else list(cases)
    rows = {}
    for k in ks:
        p = ieej_dual_stage(k)
        cert = lti.is_stable(controller.loop(p).closed_loop)
        m = lti.margins(dual_stage_open_loop(controller, p))
        upper = [g for g in m.phase_crossovers_gm if g > 1.0]
        pms = sorted(m.gain_crossovers_pm_deg, key=abs)
        rows[k] = CaseCertificate(
            label=IEEJ_CASES[k][0],
            stable=bool(cert.stable),
            pole_radius=float(cert.radius),
            gm_db=float(20 * np.log10(min(upper))) if upper else float("inf"),
            pm_deg=float(pms[0]) if pms else float("inf"),
            s_peak_db=float(-20 * np.log10(m.sm)),
            s_peak_hz=float(m.sm_freq_hz),
        )

    def worst(key, fn):
        k = fn(rows, key=lambda j: getattr(rows[j], key))
        return getattr(rows[k], key), k

    gm, kg = worst("gm_db", min)
    pm, kp = worst("pm_deg", min)
    sp, ks_ = worst("s_peak_db", max)
    return CaseCertificates(cases=rows, worst_gm_db=gm, worst_gm_case=kg, worst_pm_deg=pm,
                            worst_pm_case=kp, worst_s_peak_db=sp, worst_s_case=ks_,
                            max_pole_radius=max(r.pole_radius for r in rows.values()),
                            all_stable=all(r.stable for r in rows.values()))
