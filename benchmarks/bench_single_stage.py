"""Speed of a single-stage data-driven design (issue 14): order 12, 30 plants x 600 lines, 8 iterations.

    .venv/bin/python benchmarks/bench_single_stage.py [--plants 30] [--lines 600] [--order 12] [--iters 8]

The plants are the own-drive family of the chapter *Using hddlib on your drive*
(:func:`hddlib.hardware.vcm44k.vcm_family`, 44 kHz, 10 us delay); the lines are ``--lines``
frequencies: 60 % log-spaced from 20 Hz to 0.9995 Nyquist, 40 % linearly spaced within +-9 % of
the nominal 5.25 kHz mode (zeta = 0.001, the sharpest) and of the other modes. Prints the CPU model,
the wall time per iteration and in total, the data-support verdict, and the verification of the
controller on the 30 true models (largest closed-loop pole radius, dense-grid margins).
"""

from __future__ import annotations

import argparse
import platform
import time
import warnings


def _cpu() -> str:
    try:
        for ln in open("/proc/cpuinfo"):
            if ln.startswith("model name"):
                return ln.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plants", type=int, default=30)
    ap.add_argument("--lines", type=int, default=600)
    ap.add_argument("--order", type=int, default=12)
    ap.add_argument("--iters", type=int, default=8)
    a = ap.parse_args()
    import os

    import numpy as np

    from hddlib.datadriven import DataSupportWarning, design_single_stage, verify_single_stage
    from hddlib.frequency import FRFData, evaluate
    from hddlib.hardware.vcm44k import NOMINAL, TS, vcm_family

    print(f"CPU: {_cpu()} ({os.cpu_count()} logical cores, shared)")
    plants, _ = vcm_family(a.plants, seed=14)
    nyq = 0.5 / TS
    n_log = int(0.6 * a.lines)
    f_log = np.geomspace(20.0, 0.9995 * nyq, n_log)
    modes = NOMINAL.freq_hz[NOMINAL.freq_hz > 0]
    n_rest = a.lines - n_log
    share = np.where(modes == 5250.0, 0.4, 0.6 / (modes.size - 1))
    dense = [np.linspace(0.91 * fm, min(1.09 * fm, 0.999 * nyq), max(2, int(round(s * n_rest))))
             for fm, s in zip(modes, share)]
    f = np.unique(np.concatenate([f_log, *dense]))
    while f.size > a.lines:  # rounding: drop log lines from the middle of the band
        f = np.delete(f, f.size // 2)
    G = np.array([evaluate(p, f) for p in plants])
    frf = FRFData(f, G, TS)
    R = lambda ff: 1e2 * (100.0 / np.maximum(ff, 1.0)) ** 2 + 1e-2  # noqa: E731  nm^2/Hz
    print(f"{a.plants} plants x {f.size} lines, order {a.order}, {a.iters} iterations")
    t_it = []

    def cb(rec):
        t_it.append(time.perf_counter())
        print(f"  iteration {rec.k} (stage {rec.stage}): {rec.info.status}, "
              f"{t_it[-1] - t0:.1f} s so far; {rec.info.note}", flush=True)

    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as wl:
        warnings.simplefilter("always", DataSupportWarning)
        d = design_single_stage(frf, a.order, runout_psd=R, noise_psd=1e-3, n_iter=a.iters, callback=cb)
    wall = time.perf_counter() - t0
    for w in wl:
        print(f"  data-support warning: {str(w.message)[:300]}")
    print(f"design: {wall:.1f} s wall ({wall / a.iters:.2f} s per iteration); budget 60 s, goal 20 s")
    print("report:", d.report.summary())
    v = verify_single_stage(d.controller, plants)
    m = v.margins["worst"]
    print(f"true models: stable on {int(np.sum(v.max_pole_radius < 1))}/{len(plants)}, largest pole radius "
          f"{v.max_pole_radius.max():.5f}; dense grid GM {m['gm_db']:.3g} dB, PM {m['pm_deg']:.3g} deg, "
          f"|S| peak {m['peak_db']:.3g} dB")


if __name__ == "__main__":
    main()
