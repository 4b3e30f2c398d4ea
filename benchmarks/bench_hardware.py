"""Speed of the simulated drive: track-following simulation (samples/s) and the FRF rig.

Run: ``.venv/bin/python benchmarks/bench_hardware.py`` (``make bench``). Issue 3 asks for at least
1e6 samples/s for a 30th-order loop. Prints one line per measurement; best of 3 runs each.
"""

from __future__ import annotations

import time

import numpy as np

from hddlib.frequency import log_grid
from hddlib.hardware.baseline import baseline_controller, ieej_disturbances
from hddlib.hardware.models import (
    IEEJ_KP_VCM,
    IEEJ_VCM_FREQ_HZ,
    IEEJ_VCM_KAPPA,
    IEEJ_VCM_ZETA,
    ieej_dual_stage,
    modal_ss,
)
from hddlib.hardware.rig import measure_frf, measure_population
from hddlib.hardware.servo import ServoLoop, as_discrete


def best_of(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def loop_30th_order() -> ServoLoop:
    """IEEJ VCM truncated to its first 12 modes (24 states) + the baseline VCM compensator (6 states)."""
    plant = ieej_dual_stage()
    ctrl = baseline_controller(plant)
    k = 12
    vcm = modal_ss(IEEJ_VCM_FREQ_HZ[:k], IEEJ_VCM_ZETA[:k], IEEJ_VCM_KAPPA[:k] * IEEJ_KP_VCM * 1e9)
    return ServoLoop(as_discrete(vcm, plant.Ts), ctrl.Kv, Ts=plant.Ts)


def main() -> None:
    n = 2_000_000
    loop = loop_30th_order()
    rng = np.random.default_rng(0)
    r = rng.standard_normal(n)
    t = best_of(lambda: loop.simulate(n, runout=r))
    print(f"servo: order-{loop.order} SISO loop, 1 input, {n} samples: {n / t:.3g} samples/s")
    nz = rng.standard_normal(n)
    w = 1e-9 * rng.standard_normal(n)
    t = best_of(lambda: loop.simulate(n, runout=r, noise=nz, vcm_input=w))
    print(f"servo: order-{loop.order} SISO loop, 3 inputs, {n} samples: {n / t:.3g} samples/s")

    plant = ieej_dual_stage()
    ctrl = baseline_controller(plant)
    dual = ctrl.loop(plant)
    t = best_of(lambda: dual.simulate(n, runout=r, noise=nz, vcm_input=w, pzt_input=0.1 * nz))
    print(f"servo: order-{dual.order} dual-stage baseline loop, 4 inputs, {n} samples: {n / t:.3g} samples/s")
    m = 2**18
    dist = ieej_disturbances()
    t = best_of(lambda: dual.simulate(m, seed=0, **dist))
    print(f"servo: baseline loop with IEEJ disturbances (sampling included), {m} samples: {t:.3g} s")

    f = log_grid(100.0, 19000.0, 200)
    weights = (f / f[0]) ** 2
    for n_avg in (1, 16):
        t = best_of(lambda n_avg=n_avg: measure_frf(plant.vcm, f, plant.Ts, n_avg=n_avg, noise=0.5,
                                                    line_weights=weights, seed=0))
        print(f"rig: VCM (closed loop), 200 lines, {n_avg} average(s): {t:.3g} s")
        t = best_of(lambda n_avg=n_avg: measure_frf(plant.pzt, f, plant.Ts, n_avg=n_avg, noise=0.5, seed=0))
        print(f"rig: PZT (open loop), 200 lines, {n_avg} average(s): {t:.3g} s")
    pzts = [plant.pzt * g for g in np.linspace(0.9, 1.1, 5)]
    t = best_of(lambda: measure_population(pzts, f, plant.Ts, n_avg=16, noise=0.5, seed=0), repeat=1)
    print(f"rig: population of 5 PZTs, 200 lines, 16 averages: {t:.3g} s")


if __name__ == "__main__":
    main()
