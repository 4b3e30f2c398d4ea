"""The dual-stage HDD benchmark printed in Chen & Tomizuka, exactly as printed.

Source: X. Chen and M. Tomizuka, *Discrete-time reduced-complexity Youla parameterization for
dual-input single-output systems*, IEEE TCST 2016, Section VI (``chen2016youla``), who take the
plant from A. Al Mamun, G. Guo and C. Bi, *Hard Disk Drive: Mechatronics and Control*, CRC Press
2007, p. 195 (``almamun2007hdd``). Every coefficient below is the printed one; nothing is fitted.

What is printed (all discrete objects at ``TS = 4e-5`` s, i.e. 25 kHz sampling, Nyquist 12.5 kHz):

* ``Pv(s)`` VCM (5th order) and ``Pm(s)`` micro-actuator (MA, 4th order), continuous time,
  discretised here by zero-order hold (in state space: the VCM gain is 2.04e21);
* notch filters ``Nv(z)``, ``Nm(z)`` (printed in powers of ``z``, each 4th order);
* nominal models ``P1hat(z^-1)`` (3rd order, two delays) and ``P2hat(z^-1) = 0.3674868 z^-1``;
* baseline controllers (decoupled-sensitivity design, printed in powers of ``z^-1``)
  ``Cv``, ``C2`` and ``C1 = Cv (1 + C2 P2hat)``;
* the 4th-order ``Lm(z^-1)`` with ``N = z^-1`` and ``D^-1 = Lm``, i.e. the nominal loop
  ``Lhat = z^-1 Lm`` (Eq. 13 of the paper).

Units are not stated in the source. The loop is linear, so a position disturbance in nm gives a
PES in nm whatever the actuator input units are.

Consistency of the printed data (checked in the book, ``book/chen``): ``Pm Nm`` agrees with
``P2hat`` (ratio 1.00 at low frequency), but ``Pv Nv`` is about 3.55e8 (171 dB) larger than
``P1hat`` at low frequency, with the same shape (phase difference < 1 degree below 1 kHz). With the
printed ``Pv`` the printed baseline loop is unstable. ``chen_benchmark(vcm_gain="matched")``
rescales ``Pv`` by the printed-data ratio ``P1hat(1) / (Pv_d(1) Nv(1))`` (a DC-gain match to the
nominal model on which the controllers were designed); the default ``"printed"`` leaves it as
printed. Neither choice changes any printed coefficient other than this one gain, and the book
says which one each figure uses.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

__all__ = [
    "TS",
    "ChenBenchmark",
    "chen_benchmark",
    "vcm_continuous",
    "ma_continuous",
    "notch_vcm",
    "notch_ma",
    "p1_nominal",
    "p2_nominal",
    "controller_cv",
    "controller_c2",
    "controller_c1",
    "lm_printed",
    "lhat_printed",
    "vcm_gain_mismatch",
]

#: Sampling time of the benchmark, seconds (printed: 0.04 ms).
TS = 4e-5

#: The printed VCM gain, and the MA gain 20 x 5.45e7.
VCM_GAIN = 2.04e21
MA_GAIN = 20 * 5.45e7


def _zpoly(*coeffs: float) -> np.ndarray:
    return np.asarray(coeffs, dtype=float)


def _tf_zinv(num_zinv, den_zinv, Ts: float = TS) -> control.TransferFunction:
    """Transfer function from polynomials in ``z^-1`` (ascending powers of ``z^-1``).

    ``num_zinv = [b0, b1, ...]`` means ``b0 + b1 z^-1 + ...``. Both are padded to the same length,
    which turns them into polynomials in ``z`` (descending powers) of equal degree.
    """
    b = np.atleast_1d(np.asarray(num_zinv, dtype=float))
    a = np.atleast_1d(np.asarray(den_zinv, dtype=float))
    n = max(b.size, a.size)
    b = np.concatenate([b, np.zeros(n - b.size)])
    a = np.concatenate([a, np.zeros(n - a.size)])
    return control.tf(b, a, Ts)


def _ss_series(*systems) -> control.StateSpace:
    out = control.ss(systems[0])
    for s in systems[1:]:
        out = control.series(out, control.ss(s))
    return out


def vcm_continuous(gain_scale: float = 1.0) -> control.StateSpace:
    """VCM ``Pv(s)`` as printed (Section VI of Chen & Tomizuka, from Al Mamun et al. p. 195).

    ``Pv(s) = 2.04e21 / (s + 3.14e4) * (s^2 + 2073 s + 4.3e8)
    / ((s^2 + 301.6 s + 2.58e5)(s^2 + 1244 s + 1.7e9))`` (s in rad/s), times ``gain_scale``.
    Built as a series of low-order sections in state space (the gain sits in the output matrix;
    :func:`chen_benchmark` rescales the states with ``hddlib.reduction.ssbal``). Continuous, 5 states.
    """
    if not (np.isfinite(gain_scale) and gain_scale > 0):
        raise ValueError(f"gain_scale must be a positive finite number, got {gain_scale!r}")
    s1 = control.tf([1.0], [1.0, 3.14e4])
    s2 = control.tf([1.0, 2073.0, 4.3e8], [1.0, 1244.0, 1.7e9])
    s3 = control.tf([1.0], [1.0, 301.6, 2.58e5])
    sys = _ss_series(s1, s2, s3)
    return control.ss(sys.A, sys.B, sys.C * VCM_GAIN * gain_scale, sys.D * VCM_GAIN * gain_scale)


def ma_continuous() -> control.StateSpace:
    """Micro-actuator ``Pm(s)`` as printed: ``20*5.45e7/(s^2 + 2450 s + 1.7e9)
    * (s^2 + 4524 s + 2.08e9)/(s^2 + 6032 s + 3.64e9)``. Continuous time, 4 states."""
    s1 = control.tf([MA_GAIN], [1.0, 2450.0, 1.7e9])
    s2 = control.tf([1.0, 4524.0, 2.08e9], [1.0, 6032.0, 3.64e9])
    return _ss_series(s1, s2)


def notch_vcm() -> control.TransferFunction:
    """VCM notch ``Nv`` as printed, polynomials in ``z``:
    ``(1/1.2356) (z^2 - 1.416 z + 0.9415)/(z^2 - 1.297 z + 0.92)
    * (z^2 + 0.1525 z + 0.95)/(z^2 + 0.4155 z + 0.0144)``; ``dt = TS``."""
    n1 = control.tf(_zpoly(1, -1.416, 0.9415), _zpoly(1, -1.297, 0.92), TS)
    n2 = control.tf(_zpoly(1, 0.1525, 0.95), _zpoly(1, 0.4155, 0.0144), TS)
    return (1 / 1.2356) * n1 * n2


def notch_ma() -> control.TransferFunction:
    """MA notch ``Nm`` as printed, polynomials in ``z``:
    ``(1/2.0669) (z^2 + 1.32 z + 0.7856)/(z^2 + 0.6232 z - 0.277)
    * (z^2 + 0.148 z + 0.9)/(z^2 + 0.439 z + 0.84)``; ``dt = TS``."""
    n1 = control.tf(_zpoly(1, 1.32, 0.7856), _zpoly(1, 0.6232, -0.277), TS)
    n2 = control.tf(_zpoly(1, 0.148, 0.9), _zpoly(1, 0.439, 0.84), TS)
    return (1 / 2.0669) * n1 * n2


def p1_nominal() -> control.TransferFunction:
    """Nominal ``P1hat(z^-1) = z^-2 (0.0247 + 0.02444 z^-1 + 0.00374 z^-2)
    / (1 - 2.272389 z^-1 + 1.5540584 z^-2 - 0.281376 z^-3)`` as printed; ``dt = TS``."""
    return _tf_zinv([0, 0, 0.0247, 0.02444, 0.00374], [1, -2.272389, 1.5540584, -0.281376])


def p2_nominal() -> control.TransferFunction:
    """Nominal ``P2hat(z^-1) = 0.3674868 z^-1`` as printed; ``dt = TS``."""
    return _tf_zinv([0, 0.3674868], [1])


def controller_cv() -> control.TransferFunction:
    """Baseline VCM-loop controller ``Cv(z^-1) = 1.6*1.2356 (1 - 0.9875 z^-1)^2
    / ((1 - 0.2846 z^-1)(1 - 0.99 z^-1))`` as printed; ``dt = TS``."""
    num = 1.6 * 1.2356 * np.polymul([1, -0.9875], [1, -0.9875])
    den = np.polymul([1, -0.2846], [1, -0.99])
    return _tf_zinv(num, den)


def controller_c2() -> control.TransferFunction:
    """Baseline MA controller ``C2(z^-1) = 1.227*2.0669 (1 - 0.081 z^-1)/(1 - 0.9158 z^-1)``
    as printed; ``dt = TS``."""
    return _tf_zinv(1.227 * 2.0669 * np.array([1, -0.081]), [1, -0.9158])


def controller_c1() -> control.TransferFunction:
    """Baseline VCM controller of the decoupled-sensitivity design, ``C1 = Cv (1 + C2 P2hat)``
    (printed as a formula); ``dt = TS``. 4th order."""
    return controller_cv() * (1 + controller_c2() * p2_nominal())


def lm_printed() -> control.TransferFunction:
    """The printed ``Lm(z^-1) = D^-1(z^-1)`` (Eq. 13 with ``m = 1``):
    ``0.639743 (1 - 0.9894 z^-1)(1 - 0.984 z^-1)(1 - 0.71196 z^-1)
    / ((1 - 0.99044 z^-1)(1 - 0.918129 z^-1)(1 - 1.987587 z^-1 + 0.9879973 z^-2))``.
    Biproper in ``z``, minimum phase (zeros at 0, 0.9894, 0.984, 0.71196); ``dt = TS``."""
    num = 0.639743 * np.polymul(np.polymul([1, -0.9894], [1, -0.984]), [1, -0.71196])
    den = np.polymul(np.polymul([1, -0.99044], [1, -0.918129]), [1, -1.987587, 0.9879973])
    return _tf_zinv(num, den)


def lhat_printed() -> control.TransferFunction:
    """The printed 4th-order nominal loop ``Lhat = z^-1 Lm`` (Eq. 13, ``N = z^-1``); ``dt = TS``."""
    num = 0.639743 * np.polymul(np.polymul([1, -0.9894], [1, -0.984]), [1, -0.71196])
    den = np.polymul(np.polymul([1, -0.99044], [1, -0.918129]), [1, -1.987587, 0.9879973])
    return _tf_zinv(np.concatenate([[0.0], num]), den)


def _dc(sys) -> float:
    return float(np.real(control.evalfr(sys, 1.0)))


def vcm_gain_mismatch() -> float:
    """``P1hat(1) / (Pv_d(1) Nv(1))``: the factor by which the printed ``Pv`` must be scaled for
    ``Pv Nv`` to match the printed nominal ``P1hat`` at DC (about 2.8e-9, i.e. -171 dB).

    Computed from the printed data only (ZOH discretisation of ``Pv`` at ``TS``)."""
    pvd = control.c2d(vcm_continuous(), TS, method="zoh")
    return _dc(p1_nominal()) / (_dc(pvd) * _dc(notch_vcm()))


@dataclass(frozen=True)
class ChenBenchmark:
    """All printed objects of the Chen & Tomizuka benchmark, plus the derived loop.

    Made by :func:`chen_benchmark`. Every discrete object has ``dt = Ts``; the printed ones are
    low-order transfer functions, the plants and the derived loop state space (balanced by
    ``hddlib.reduction.ssbal``). Units are not stated in the source (module docstring).

    Attributes
    ----------
    Ts : float
        Sampling time, s: :data:`TS` = 4e-5 (25 kHz, Nyquist 12.5 kHz).
    Pv : control.StateSpace
        The printed continuous VCM ``Pv(s)`` (5 states, :func:`vcm_continuous`), its gain times
        ``vcm_gain_scale``.
    Pm : control.StateSpace
        The printed continuous micro-actuator ``Pm(s)`` (4 states, :func:`ma_continuous`).
    Pv_d, Pm_d : control.StateSpace
        Their zero-order-hold discretisations at ``Ts``.
    Nv, Nm : control.TransferFunction
        The printed notch filters of the VCM and the MA (4th order each, :func:`notch_vcm`,
        :func:`notch_ma`).
    P1hat, P2hat : control.TransferFunction
        The printed nominal models: ``P1hat`` (3rd order, two delays) and
        ``P2hat = 0.3674868 z^-1``.
    Cv, C2 : control.TransferFunction
        The printed baseline controllers of the VCM loop and the MA (:func:`controller_cv`,
        :func:`controller_c2`).
    C1 : control.TransferFunction
        The VCM controller of the decoupled-sensitivity design, ``Cv (1 + C2 P2hat)`` (4th order).
    Lm : control.TransferFunction
        The printed ``Lm(z^-1) = D^-1`` (Eq. 13 with ``m = 1``; biproper, minimum phase).
    Lhat : control.TransferFunction
        The printed 4th-order nominal loop ``Lhat = z^-1 Lm`` (Eq. 13, ``N = z^-1``).
    P1, P2 : control.StateSpace
        The derived plants seen by the controllers, ``P1 = Pv_d Nv`` and ``P2 = Pm_d Nm``.
    L : control.StateSpace
        The derived open loop ``L = P1 C1 + P2 C2`` (Eq. 6); its closed loop is unstable with the
        printed VCM gain (module docstring).
    vcm_gain_scale : float
        The factor applied to the printed VCM gain: 1.0 for ``vcm_gain="printed"``,
        :func:`vcm_gain_mismatch` (about 2.8e-9) for ``"matched"``, else the float given.
    name : str
        ``"Chen-Tomizuka benchmark"``, with the VCM gain factor appended when it is not 1.
    """

    Ts: float
    Pv: control.StateSpace
    Pm: control.StateSpace
    Pv_d: control.StateSpace
    Pm_d: control.StateSpace
    Nv: control.TransferFunction
    Nm: control.TransferFunction
    P1hat: control.TransferFunction
    P2hat: control.TransferFunction
    Cv: control.TransferFunction
    C2: control.TransferFunction
    C1: control.TransferFunction
    Lm: control.TransferFunction
    Lhat: control.TransferFunction
    P1: control.StateSpace
    P2: control.StateSpace
    L: control.StateSpace
    vcm_gain_scale: float
    name: str


def chen_benchmark(vcm_gain: str | float = "printed") -> ChenBenchmark:
    """The printed benchmark (Section VI of Chen & Tomizuka; Al Mamun et al. 2007, p. 195).

    Parameters
    ----------
    vcm_gain : {"printed", "matched"} or float
        ``"printed"`` (default) keeps ``Pv`` exactly as printed; ``"matched"`` scales it by
        :func:`vcm_gain_mismatch` so that ``Pv Nv`` matches ``P1hat`` at DC (the printed baseline
        loop is unstable otherwise; see the module docstring); a positive float scales the
        printed gain by that factor.

    Raises
    ------
    ValueError
        Any other ``vcm_gain``.
    """
    if isinstance(vcm_gain, str):
        if vcm_gain == "printed":
            scale = 1.0
        elif vcm_gain == "matched":
            scale = vcm_gain_mismatch()
        else:
            raise ValueError(f"vcm_gain must be 'printed', 'matched' or a positive float, got {vcm_gain!r}")
    else:
        scale = float(vcm_gain)
        if not (np.isfinite(scale) and scale > 0):
            raise ValueError(f"vcm_gain must be 'printed', 'matched' or a positive float, got {vcm_gain!r}")
    from ..reduction import ssbal

    Pv = ssbal(vcm_continuous(scale))
    Pm = ssbal(ma_continuous())
    Pv_d = control.c2d(Pv, TS, method="zoh")
    Pm_d = control.c2d(Pm, TS, method="zoh")
    Nv, Nm = notch_vcm(), notch_ma()
    Cv, C2, C1 = controller_cv(), controller_c2(), controller_c1()
    P1 = control.series(control.ss(Nv), Pv_d)
    P2 = control.series(control.ss(Nm), Pm_d)
    P1, P2 = ssbal(P1), ssbal(P2)
    L = ssbal(control.parallel(control.series(control.ss(C1), P1), control.series(control.ss(C2), P2)))
    name = "Chen-Tomizuka benchmark" + ("" if scale == 1.0 else f" (VCM gain x {scale:.4g})")
    return ChenBenchmark(
        Ts=TS, Pv=Pv, Pm=Pm, Pv_d=Pv_d, Pm_d=Pm_d, Nv=Nv, Nm=Nm, P1hat=p1_nominal(),
        P2hat=p2_nominal(), Cv=Cv, C2=C2, C1=C1, Lm=lm_printed(), Lhat=lhat_printed(), P1=P1, P2=P2,
        L=L, vcm_gain_scale=scale, name=name,
    )
