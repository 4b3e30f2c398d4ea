"""Speed of the over-bounding algorithms (Kinney et al. chapter, issue 5).

Run: ``.venv/bin/python benchmarks/bench_kinney.py`` (``make bench``). Budget of the issue: one SDP
bisection to 1e-4 relative tolerance on gamma, order <= 8, <= 400 grid points, in <= 3 s on the
2-core machine. Each figure is the best of 3 runs of a full call (problem build included), on the
chapter's rig-measured 36-unit population (the measurement itself, ~10 s, is not timed).
"""

from __future__ import annotations

import time

import numpy as np

from hddlib.experiments import kinney as K
from hddlib.overbound import (
    control_relevant_bounds,
    nominal_frf,
    overbound,
    refine_overbound,
    relative_error_bounds,
)

BUDGET_S = 3.0


def best_of(fn, repeat: int = 3):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> int:
    cd = K.chapter_data()
    fd, Ts = cd.freq_dense, cd.Ts
    print(f"data: 36 units x {fd.size} dense lines, Ts = {Ts:g} s")
    ok = True
    for n_pts in (50, 100, 200, 400):
        idx = K.design_indices(fd, n_pts)
        k = 0
        while idx.size < n_pts:  # 20 Hz lines are too coarse at the low end for a pure log grid
            k += n_pts - idx.size
            idx = np.unique(np.concatenate([K.design_indices(fd, n_pts),
                                            np.linspace(0, fd.size - 1, k).astype(int)]))[:n_pts]
        f = fd[idx]
        b = relative_error_bounds(cd.dm_dense[idx])
        t_nom, _ = best_of(lambda f=f, idx=idx: nominal_frf(f, cd.frf_dense[:, idx]))
        for order in (4, 8):
            t_lp, lp = best_of(lambda f=f, b=b, order=order: overbound(f, Ts, *b, order, method="lp"))
            t_sdp, sdp = best_of(lambda f=f, b=b, order=order: overbound(f, Ts, *b, order, method="sdp"))
            flag = "ok" if t_sdp <= BUDGET_S else "OVER BUDGET"
            if sdp.g < lp.g_lo:
                flag += ", SDP gamma below the LP's certified lower bound!"
                ok = False
            ok &= t_sdp <= BUDGET_S or order > 8 or idx.size > 400
            print(f"N={idx.size:4d} order={order}: nominal SOCP {t_nom:6.3f} s | LP bisection {t_lp:6.3f} s "
                  f"({lp.n_solves} solves, gamma {lp.gamma:.4g}) | SDP bisection {t_sdp:6.3f} s "
                  f"({sdp.n_solves} solves, build {sdp.build_seconds:.3f} s, gamma {sdp.gamma:.4g}) [{flag}]")
    T = K.robust_controller().T_dense
    bc = control_relevant_bounds(cd.dm_dense[idx], T[idx])
    t_cr, cr = best_of(lambda: overbound(fd[idx], Ts, *bc, 8, method="sdp", kind="control"))
    print(f"N={idx.size:4d} order=8: control-relevant SDP bisection {t_cr:6.3f} s ({cr.n_solves} solves)")
    t0 = time.perf_counter()
    ref = refine_overbound(fd, Ts, *relative_error_bounds(cd.dm_dense), cd.idx, 8, refine_upper=True)
    print(f"refinement from N={cd.idx.size} (order 8): {time.perf_counter() - t0:.2f} s, "
          f"{len(ref.rounds)} rounds, {len(ref.design_idx)} points at the end")
    print("budget (SDP bisection <= 3 s, order <= 8, <= 400 points):", "met" if ok else "NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
