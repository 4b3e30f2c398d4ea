"""A simulated FRF measurement rig that runs the experiment in discrete time.

What a servo engineer does on a drive or on a laser-Doppler (LDV) bench, done in simulation:

1. choose an excitation that is **periodic** with period ``N`` samples: a random-phase multisine
   on the requested lines, or a logarithmic swept sine repeated back to back;
2. play it through the DAC (zero-order hold) into the actuator, **in closed loop** around a
   low-bandwidth stabilising controller when the actuator needs one (the VCM is a double
   integrator and drifts away open loop), open loop otherwise (a PZT);
3. record the output with the output disturbance (runout, vibration) and sensor noise on it,
   and the actuator input;
4. discard the transient (whole periods), FFT every remaining period and average over the
   ``n_avg`` periods;
5. estimate ``Ĝ = Ŝ_yr / Ŝ_ur`` (cross-spectra with the known excitation ``r``, the classical
   indirect closed-loop estimate, unbiased under feedback). In open loop ``u = r`` and this is
   exactly the H1 estimate ``Ŝ_yu / Ŝ_uu``. The direct H1 estimate ``Ŝ_yu / Ŝ_uu`` in closed
   loop is available (``estimator="h1"``) to show its bias: noise fed back through the
   controller correlates ``u`` with the noise.

Coherence is the squared coherence between the excitation and the measured output over the
averaged periods, ``|Ŝ_yr|² / (Ŝ_rr Ŝ_yy)`` (with ``u`` in place of ``r`` for ``estimator="h1"``).
With one period it is identically 1: a single record cannot tell signal from noise.

**How a requested grid maps onto excited lines.** A periodic excitation of ``N`` samples has
energy only at the DFT lines ``f_k = k / (N Ts)``. Each requested frequency ``f_i`` is moved to the
nearest line ``k_i = round(f_i N Ts)``. ``N`` is chosen (unless given as ``period``) as the
smallest FFT-friendly length (a product of 2, 3 and 5, at least 1024) with ``1/(N Ts)`` no larger
than the smallest spacing of the requested grid, so distinct requested frequencies get distinct
lines and each moves by at most half a line spacing. The returned ``FRFData.freq_hz`` are the
**excited lines** (the frequencies the data truly belong to); ``meta["requested_freq_hz"]``
keeps the request and ``meta["max_line_offset_hz"]`` the largest move. A grid that already lies
on multiples of ``1/(N Ts)`` is returned unchanged; :func:`excited_lines` gives the lines before
measuring. Compare with a true model on ``frf.freq_hz``, not on the request.

The response measured is that of the sampled-data plant from the DAC value to the ADC sample,
i.e. the ZOH discretisation of a continuous plant (the transfer function a digital controller
sees), not the continuous response at ``j 2 pi f``.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any, Literal

import control
import numpy as np
from numpy.typing import ArrayLike

from ..frequency import FRFData, check_grid, check_Ts, evaluate
from ..validation import as_seed_sequence, check_positive
from .servo import _describe, _Net, as_discrete, resolve_signal, simulate_ss

if TYPE_CHECKING:
    from .servo import SignalSpec

__all__ = ["excited_lines", "rig_controller", "measure_frf", "measure_population", "double_integrator_weights"]


def _smooth_at_least(n: int) -> int:
    """Smallest integer >= n whose prime factors are 2, 3 and 5 (fast FFT lengths)."""
    n = max(int(n), 1)
    best = 1 << (n - 1).bit_length()
    p5 = 1
    while p5 <= best:
        p35 = p5
        while p35 <= best:
            q = -(-n // p35)
            p2 = 1 << (q - 1).bit_length()
            cand = p2 * p35
            if cand < best:
                best = cand
            p35 *= 3
        p5 *= 5
    return best


def excited_lines(freq_hz: ArrayLike, Ts: float, period: int | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """The excited lines a request maps onto (see the module docstring).

    Returns ``(lines_hz, k, N)``: the line frequencies in Hz, their DFT indices and the period in
    samples. Raises ``ValueError`` for a bad grid (naming ``freq_hz``), a frequency <= 0 Hz or at
    or above Nyquist, a bad ``period``, or a ``period`` too short to give distinct lines.
    """
    f = check_grid(freq_hz, Ts=Ts, name="freq_hz")
    if f[0] <= 0:
        raise ValueError("freq_hz must be > 0 Hz: the rig cannot excite DC; drop the 0 Hz point")
    if period is None:
        gap = np.min(np.diff(f)) if f.size > 1 else f[0]
        gap = min(gap, f[0])
        N = _smooth_at_least(max(1024, int(np.ceil(1.0 / (Ts * gap) - 1e-9))))
    else:
        if isinstance(period, bool) or int(period) != period or period < 8:
            raise ValueError(f"period must be an integer number of samples >= 8, got {period!r}")
        N = int(period)
    k = np.rint(f * N * Ts).astype(int)
    if k[0] < 1:
        raise ValueError(f"period={N} is too short: {f[0]:.6g} Hz maps onto DC; use a longer period")
    if np.any(k >= N / 2):
        raise ValueError(f"freq_hz maps onto the Nyquist line with period={N}; keep frequencies lower")
    if np.any(np.diff(k) <= 0):
        raise ValueError(
            f"period={N} samples (line spacing {1 / (N * Ts):.6g} Hz) is too short for the spacing of "
            "freq_hz: two requested frequencies share a line; use a longer period or a coarser grid"
        )
    return k / (N * Ts), k, N


def double_integrator_weights(freq_hz: ArrayLike, bandwidth_hz: float = 100.0) -> np.ndarray:
    """Multisine line weights for a double-integrator-like actuator measured in closed loop.

    ``w = (f² + (2 f_b)²) / f_0²``: rising like ``f²`` above the rig loop's bandwidth ``f_b``, so
    that every line produces a similar output despite the ``1/f²`` plant, and levelling off below
    ``2 f_b``, where the rig loop already suppresses the response (``|S| ~ (f/f_b)²``) and the low
    lines need the extra amplitude. Pass as ``line_weights`` to :func:`measure_frf`.
    """
    f = np.asarray(freq_hz, dtype=float)
    if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise ValueError("freq_hz must be a non-empty 1-D array of positive, finite frequencies in Hz")
    if not (np.isfinite(bandwidth_hz) and bandwidth_hz > 0):
        raise ValueError(f"bandwidth_hz must be a positive frequency in Hz, got {bandwidth_hz!r}")
    return (f**2 + (2.0 * bandwidth_hz) ** 2) / f[0] ** 2


def _is_stable_discrete(sys: control.StateSpace) -> bool:
    A = np.asarray(sys.A, dtype=float)
    return A.size == 0 or float(np.max(np.abs(np.linalg.eigvals(A)))) < 1.0 - 1e-9


def rig_controller(plant: control.LTI, Ts: float, bandwidth_hz: float = 100.0) -> control.TransferFunction:
    """A low-bandwidth lead (PD-like) controller that holds a double-integrator-like actuator.

    ``C(s) = k (1 + s/ω_z) / (1 + s/ω_p)`` with ``ω_z = ω_c / 3``, ``ω_p = 3 ω_c`` (about 53° of
    phase lead at ``ω_c = 2π bandwidth_hz``), ``|P C| = 1`` at ``ω_c`` and the sign of ``k`` that
    stabilises the loop; discretised by Tustin at ``Ts``. This is the PD loop that holds the VCM
    during an LDV or in-drive measurement (Kinney et al., Sec. V). Raises ``ValueError`` if
    neither sign gives a stable loop (pass your own controller then).
    """
    if not (np.isfinite(bandwidth_hz) and 0 < bandwidth_hz < 0.25 / Ts):
        raise ValueError(f"bandwidth_hz must be in (0, {0.25 / Ts:.6g}) Hz, got {bandwidth_hz!r}")
    Pd = as_discrete(plant, Ts, "plant")
    wc = 2 * np.pi * bandwidth_hz
    s = control.tf("s")
    lead = (1 + s / (wc / 3)) / (1 + s / (3 * wc))
    lead_d = control.sample_system(lead, Ts, method="tustin")
    g = evaluate(Pd, [bandwidth_hz])[0] * evaluate(lead_d, [bandwidth_hz])[0]
    if not np.isfinite(g) or abs(g) == 0:
        raise ValueError("plant has no usable gain at bandwidth_hz; choose another bandwidth")
    for sign in (1.0, -1.0):
        C = lead_d * (sign / abs(g))
        if _is_stable_discrete(_rig_loop(Pd, C, Ts)):
            return C
    raise ValueError(
        f"no lead controller at {bandwidth_hz:g} Hz stabilises this plant; pass controller=..."
    )


def _rig_loop(Pd: control.StateSpace, C: control.LTI, Ts: float) -> control.StateSpace:
    """Closed loop of the rig: inputs [r (excitation at the plant input), d (disturbance and
    noise on the measured output), w (input disturbance)], outputs [y_meas, u]."""
    net = _Net(3)
    r, d, w = (net.ext(j) for j in range(3))
    p_out = net.add(Pd)
    y_meas = {**p_out[0]}
    y_meas[("w", 1)] = 1.0
    c_out = net.add(as_discrete(C, Ts, "controller"))
    net.connect(c_out, [{k: -v for k, v in y_meas.items()}])
    u = {**c_out[0], ("w", 0): 1.0}
    net.connect(p_out, [{**u, ("w", 2): 1.0}])
    return net.build([y_meas, u], Ts)


def _excitation(kind: str, k: np.ndarray, N: int, Ts: float, rng: np.random.Generator,
                weights: np.ndarray | None) -> np.ndarray:
    """One period (N samples) of the excitation with unit RMS."""
    if kind == "multisine":
        X = np.zeros(N // 2 + 1, dtype=complex)
        X[k] = (1.0 if weights is None else weights) * np.exp(1j * rng.uniform(0.0, 2 * np.pi, k.size))
        r = np.fft.irfft(X, N)
    else:  # logarithmic sweep from 0.8 f_min to 1.2 f_max (capped below Nyquist), once per period
        f1 = 0.8 * k[0] / (N * Ts)
        f2 = min(1.2 * k[-1] / (N * Ts), 0.45 / Ts)
        if f2 <= f1 * 1.0001:
            f2 = f1 * 1.5
        T = N * Ts
        t = np.arange(N) * Ts
        beta = np.log(f2 / f1)
        phase = 2 * np.pi * f1 * T / beta * (np.exp(t / T * beta) - 1.0)
        r = np.sin(phase + rng.uniform(0.0, 2 * np.pi))
    r = r - r.mean()
    return r / np.sqrt(np.mean(r**2))


#: The longest simulated record :func:`measure_frf` runs (samples; 8 bytes each per signal).
MAX_RECORD_SAMPLES = 50_000_000


def measure_frf(plant: control.LTI, freq_hz: ArrayLike, Ts: float, excitation: str = "multisine",
                n_avg: int = 16, noise: SignalSpec = None, controller: control.LTI | Literal["open"] | None = None,
                seed: int | np.random.SeedSequence | np.random.Generator = 0, amplitude: float | None = None,
                target_rms_nm: float = 10.0, line_weights: ArrayLike | None = None,
                input_disturbance: SignalSpec = None, period: int | None = None, n_transient: int | None = None,
                estimator: str = "indirect", bandwidth_hz: float = 100.0) -> FRFData:
    """Measure the FRF of ``plant`` by running the experiment in simulated discrete time.

    Parameters
    ----------
    plant : LTI
        SISO actuator model, input in actuator units, output in nm; continuous models are played
        through a zero-order hold at ``Ts`` (the measured response is the ZOH-sampled one).
    freq_hz : array
        Requested frequencies, Hz, strictly increasing, ``0 < f < 1/(2 Ts)``; mapped onto excited
        lines as described in the module docstring.
    Ts : float
        Sampling time of DAC and ADC, s.
    excitation : "multisine" | "sweep"
        Random-phase multisine with equal amplitudes on the excited lines, or a logarithmic sweep
        over ``[0.8 f_min, 1.2 f_max]`` lasting one period, repeated.
    n_avg : int
        Number of periods averaged (after the transient). The random error of the estimate falls
        like ``1/sqrt(n_avg)``.
    noise : optional
        What corrupts the measured output (nm): ``None``, a white-noise standard deviation in nm,
        an array, a disturbance object with ``.sample(n, Ts, rng)``, or a list of these (summed).
        In closed loop it is also what the controller sees.
    controller : LTI, "open" or None
        ``None``: open loop if the discretised plant is asymptotically stable, otherwise the
        low-bandwidth :func:`rig_controller` at ``bandwidth_hz``. ``"open"`` forces open loop.
        An LTI controller (discrete at ``Ts``, negative feedback ``u = r - C y``) is used as given.
    seed : int >= 0, SeedSequence or Generator
        Seed of ``numpy.random.default_rng``; children generators for the excitation phases,
        the noise and the input disturbance. ``None`` is rejected (not reproducible).
    amplitude : float, optional
        RMS of the excitation, actuator input units. Default ``None``: the operator's knob turned
        until the noise-free measured output has an RMS of ``target_rms_nm`` (computed from the
        rig's loop at the excited lines; it sets the signal-to-noise ratio, nothing else).
    target_rms_nm : float
        Output RMS (nm) aimed at when ``amplitude`` is ``None``; default 10 nm.
    line_weights : array, optional
        Relative amplitudes of the multisine lines, one positive number per requested frequency
        (e.g. ``(f / f[0])**2`` for a double-integrator-like VCM, so that every line gives a
        similar output); flat by default. Multisine only.
    input_disturbance : optional
        Disturbance at the actuator input (same kinds as ``noise``, input units).
    period : int, optional
        Period ``N`` in samples (default: chosen from the grid).
    n_transient : int, optional
        Whole periods discarded before averaging; default: enough to cover ten time constants of
        the slowest pole of the (closed-loop) system, at least one.
    estimator : "indirect" | "h1"
        ``Ŝ_yr/Ŝ_ur`` (default) or the direct ``Ŝ_yu/Ŝ_uu`` (biased in closed loop).

    Returns
    -------
    FRFData
        ``freq_hz`` = excited lines, ``response`` complex ``(n_freq,)`` in nm per input unit,
        ``coherence`` ``(n_freq,)``, ``Ts``, and ``meta`` with ``requested_freq_hz``,
        ``period_samples``, ``line_spacing_hz``, ``max_line_offset_hz``, ``excitation``,
        ``n_avg``, ``n_transient``, ``seed``, ``amplitude_rms``, ``loop`` ("open" or
        "closed"), ``estimator``, ``noise``, ``samples``.

    Raises
    ------
    ValueError, TypeError
        Naming the argument: a bad grid (<= 0 Hz, at/above Nyquist, not increasing, non-finite),
        ``n_avg`` or ``n_transient`` not a positive integer, an unknown ``excitation`` or
        ``estimator``, a non-positive ``amplitude``, a non-SISO plant, an unstable open loop with
        ``controller="open"``, an unstable closed loop.
    """
    Ts = check_Ts(Ts)
    if isinstance(n_avg, bool) or not isinstance(n_avg, (int, np.integer)) or n_avg < 1:
        raise ValueError(f"n_avg must be a positive integer number of averaged periods, got {n_avg!r}")
    if n_transient is not None and (isinstance(n_transient, bool) or not isinstance(n_transient, (int, np.integer))
                                    or n_transient < 0):
        raise ValueError(f"n_transient must be a non-negative integer number of periods, got {n_transient!r}")
    if excitation not in ("multisine", "sweep"):
        raise ValueError(f"excitation must be 'multisine' or 'sweep', got {excitation!r}")
    if estimator not in ("indirect", "h1"):
        raise ValueError(f"estimator must be 'indirect' or 'h1', got {estimator!r}")
    amplitude = check_positive(amplitude, "amplitude", "(RMS in actuator input units)", none_ok=True)
    target_rms_nm = check_positive(target_rms_nm, "target_rms_nm", "nm")
    bandwidth_hz = check_positive(bandwidth_hz, "bandwidth_hz", "Hz")
    freq_req = check_grid(freq_hz, Ts=Ts, name="freq_hz")
    lines, k, N = excited_lines(freq_req, Ts, period)
    weights = None
    if line_weights is not None:
        if excitation != "multisine":
            raise ValueError("line_weights applies to excitation='multisine' only")
        weights = np.asarray(line_weights, dtype=float).reshape(-1)
        if weights.shape != freq_req.shape or not np.all(np.isfinite(weights)) or np.any(weights <= 0):
            raise ValueError(f"line_weights must hold {freq_req.size} finite positive numbers, one per frequency")

    Pd = as_discrete(plant, Ts, "plant")
    if Pd.ninputs != 1 or Pd.noutputs != 1:
        raise ValueError("plant must be SISO (one actuator input, one position output)")
    open_loop_stable = _is_stable_discrete(Pd)
    if isinstance(controller, str):
        if controller != "open":
            raise ValueError(f"controller must be None, 'open' or an LTI controller, got {controller!r}")
        if not open_loop_stable:
            raise ValueError("plant is not asymptotically stable: it cannot be measured open loop; "
                             "use controller=None (automatic) or pass a stabilising controller")
        C = None
    elif controller is None:
        C = None if open_loop_stable else rig_controller(Pd, Ts, bandwidth_hz)
    else:
        C = controller
    if C is None:
        A, B, Cm, D = (np.asarray(m, dtype=float) for m in (Pd.A, Pd.B, Pd.C, Pd.D))
        # inputs [r, d, w]; outputs [y_meas, u]
        n = A.shape[0]
        sys = (A.reshape(n, n), np.hstack([B.reshape(n, 1), np.zeros((n, 1)), B.reshape(n, 1)]),
               np.vstack([Cm.reshape(1, n), np.zeros((1, n))]),
               np.array([[D.item(), 1.0, D.item()], [1.0, 0.0, 0.0]]))
        loop = "open"
        ctrl_desc = "open loop"
    else:
        cl = _rig_loop(Pd, C, Ts)
        if not _is_stable_discrete(cl):
            raise ValueError("the rig's closed loop with this controller is unstable; pass a stabilising controller")
        sys = tuple(np.asarray(m, dtype=float) for m in (cl.A, cl.B, cl.C, cl.D))
        loop = "closed"
        ctrl_desc = f"automatic lead controller at {bandwidth_hz:g} Hz" if controller is None else "user controller"
    if n_transient is None:
        A = sys[0]
        rho = float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0
        tau = 1.0 / max(-np.log(max(rho, 1e-300)), 1e-12)
        n_transient = max(1, int(np.ceil(10.0 * tau / N)))
    n_transient = int(n_transient)

    if isinstance(seed, np.random.Generator):
        g_exc, g_noise, g_in = seed.spawn(3)
    else:
        ss = as_seed_sequence(seed, "seed")
        g_exc, g_noise, g_in = (np.random.default_rng(c) for c in ss.spawn(3))
    r1 = _excitation(excitation, k, N, Ts, g_exc, weights)
    if amplitude is None:
        # noise-free output RMS per unit excitation, from the loop's r -> y_meas response on all lines
        Arl, Brl, Crl, Drl = sys
        sub = control.ss(Arl, Brl[:, [0]], Crl[[0], :], Drl[0, 0], dt=Ts)
        R1 = np.fft.rfft(r1)
        kk = np.flatnonzero(np.abs(R1[1:N // 2]) > 1e-12 * np.max(np.abs(R1))) + 1
        Y1 = evaluate(sub, kk / (N * Ts)) * R1[kk]
        rms1 = np.sqrt(2.0 * np.sum(np.abs(Y1) ** 2)) / N
        if not (np.isfinite(rms1) and rms1 > 0):
            raise ValueError("cannot scale the excitation automatically; pass amplitude")
        amplitude = float(target_rms_nm) / rms1
    r1 = r1 * float(amplitude)
    P = n_transient + int(n_avg)
    n_samples = P * N
    if n_samples > MAX_RECORD_SAMPLES:
        raise ValueError(f"measure_frf: n_avg={n_avg} periods of {N} samples (plus {n_transient} transient) "
                         f"is a record of {n_samples:.3g} samples, above {MAX_RECORD_SAMPLES:.0e}: average fewer "
                         "periods (the error falls only like 1/sqrt(n_avg)) or measure fewer, coarser lines")
    r = np.tile(r1, P)
    d = resolve_signal(noise, n_samples, Ts, g_noise, "noise")
    w = resolve_signal(input_disturbance, n_samples, Ts, g_in, "input_disturbance")
    zeros = np.zeros(n_samples)
    W = np.column_stack([r, zeros if d is None else d, zeros if w is None else w])
    Y = simulate_ss(sys, W)
    y_meas, u = Y[:, 0], Y[:, 1]
    if not (np.all(np.isfinite(y_meas)) and np.all(np.isfinite(u))):
        raise ValueError("the simulated records are not finite (unstable loop or overflow)")

    seg = slice(n_transient * N, n_samples)
    Yf = np.fft.rfft(y_meas[seg].reshape(n_avg, N), axis=1)[:, k]
    Uf = np.fft.rfft(u[seg].reshape(n_avg, N), axis=1)[:, k]
    Rf = np.fft.rfft(r1)[k][None, :]
    ref = Rf if estimator == "indirect" else Uf
    Syr = np.sum(Yf * np.conj(ref), axis=0)
    Sur = np.sum(Uf * np.conj(ref), axis=0)
    Syy = np.sum(np.abs(Yf) ** 2, axis=0)
    Srr = np.sum(np.abs(np.broadcast_to(ref, Yf.shape)) ** 2, axis=0)
    if np.any(np.abs(Sur) == 0):
        raise ValueError("the excitation has no energy on some requested lines; widen the sweep or use multisine")
    G = Syr / Sur
    coh = np.clip(np.abs(Syr) ** 2 / (Srr * Syy), 0.0, 1.0)
    meta = {
        "Ts": Ts,
        "requested_freq_hz": freq_req,
        "excited_lines": k,
        "period_samples": N,
        "line_spacing_hz": 1.0 / (N * Ts),
        "max_line_offset_hz": float(np.max(np.abs(lines - freq_req))),
        "excitation": excitation,
        "n_avg": int(n_avg),
        "n_transient": n_transient,
        "samples": n_samples,
        "seed": (seed.entropy if isinstance(seed, np.random.SeedSequence)
                 else "generator" if isinstance(seed, np.random.Generator) else seed),
        "amplitude_rms": float(amplitude),
        "line_weights": None if weights is None else "user",
        "loop": loop,
        "controller": ctrl_desc,
        "estimator": estimator,
        "noise": _describe(noise),
        "input_disturbance": _describe(input_disturbance),
        "units": "nm per actuator input unit",
    }
    return FRFData(lines, G, Ts=Ts, coherence=coh, meta=meta)


def measure_population(plants: Iterable[control.LTI] | control.LTI, freq_hz: ArrayLike, Ts: float,
                       seed: int = 0, controller: control.LTI | Literal["open"] | None = None,
                       bandwidth_hz: float = 100.0, **kwargs: Any) -> FRFData:
    """Measure every unit of a population with the same rig settings.

    ``plants`` is a non-empty sequence of SISO LTI models. Every unit uses the same period (so
    the same lines) and, when the actuator needs one, the same rig controller: ``controller=None``
    designs :func:`rig_controller` once on the first unit, as a rig would be tuned once for a
    product line. Unit ``i`` uses the ``i``-th child of ``numpy.random.SeedSequence(seed)``, so a
    population measurement is reproducible and units are independent. Other keywords go to
    :func:`measure_frf`.

    Returns ``FRFData`` with ``response`` and ``coherence`` of shape ``(n_units, n_freq)``;
    ``meta`` as for :func:`measure_frf` plus ``n_units``. Raises ``ValueError`` for an empty
    population and the errors of :func:`measure_frf`.
    """
    plants = list(plants) if not isinstance(plants, control.LTI) else [plants]
    if len(plants) == 0:
        raise ValueError("plants must be a non-empty sequence of LTI models")
    Ts = check_Ts(Ts)
    f = check_grid(freq_hz, Ts=Ts, name="freq_hz")
    _, _, N = excited_lines(f, Ts, kwargs.pop("period", None))
    if controller is None:
        P0 = as_discrete(plants[0], Ts, "plants[0]")
        controller = "open" if _is_stable_discrete(P0) else rig_controller(P0, Ts, bandwidth_hz)
        desc = None if isinstance(controller, str) else f"automatic lead controller at {bandwidth_hz:g} Hz (unit 0)"
    else:
        desc = None
    children = (seed.spawn(len(plants)) if isinstance(seed, np.random.Generator)
                else as_seed_sequence(seed, "seed").spawn(len(plants)))
    res = [measure_frf(p, f, Ts, seed=c, controller=controller, period=N, **kwargs)
           for p, c in zip(plants, children)]
    meta = dict(res[0].meta)
    meta.update(seed=seed, n_units=len(plants))
    if desc:
        meta["controller"] = desc
    return FRFData(res[0].freq_hz, np.vstack([r.response for r in res]), Ts=Ts,
                   coherence=np.vstack([r.coherence for r in res]), meta=meta)
