"""Speed of the data-driven design (Bagherieh & Horowitz chapter): ours vs the direct LMI transcription.

    .venv/bin/python benchmarks/bench_datadriven.py [--plants 5] [--step 4] [--full] [--design-only]

1. The stage-2 SIMO problem (H-infinity condition I for both loops + H2 objective, n = 25), on the
   rig-measured data of the chapter subsampled to ``--plants`` plants and every ``--step``-th line,
   solved (a) as written straight from the paper: Hermitian LMIs in the coefficients, cvxpy +
   Clarabel; (b) by hddlib: (rotated) second-order cones over lifted factor values, sparse conic
   data built directly for Clarabel. ``--full`` uses every plant and line (the LMI side then takes
   many minutes).
2. One full SIMO design (10 iterations, every plant and line) with hddlib, per-iteration timings
   (``--design-only`` runs just this part, ``--repeat N`` N times).
"""

from __future__ import annotations

import argparse
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plants", type=int, default=5)
    ap.add_argument("--step", type=int, default=4)
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--design-only", action="store_true")
    ap.add_argument("--repeat", type=int, default=1)
    a = ap.parse_args()
    from hddlib.datadriven import design_simo
    from hddlib.datadriven.benchmark import subsample
    from hddlib.figures.bagherieh import chapter_data

    data = chapter_data()["data"]
    if not a.design_only:
        _compare(data if a.full else subsample(data, a.plants, a.step))
    print("full SIMO design (SIMO1, 10 iterations, all plants and lines):")
    walls = []
    for _ in range(max(1, a.repeat)):
        t0 = time.perf_counter()
        d = design_simo(data)
        walls.append(time.perf_counter() - t0)
    for rec in d.results[0].records:
        print(f"  iteration {rec.k:2d} (stage {rec.stage}): {rec.info.seconds:.2f} s, {rec.info.note}")
    print("  total " + ", ".join(f"{w:.1f}" for w in walls) + " s")


def _compare(small) -> None:
    from hddlib.datadriven.benchmark import compare_stage2

    print(f"stage-2 SIMO problem: {small.n_plants} plants, {small.freq_hz.size} design + "
          f"{small.stab_freq_hz.size} extra lines, n = 25")
    r = compare_stage2(small)
    lm, us = r["lmi"], r["ours"]
    print(f"  LMI transcription (cvxpy + Clarabel): {lm['n_lmis']} LMIs, build {lm['build_seconds']:.2f} s, "
          f"compile + solve {lm['compile_plus_solve_seconds']:.2f} s (Clarabel {lm['solve_seconds']:.2f} s, "
          f"{lm['iterations']} iterations), status {lm['status']}, objective {lm['objective']:.6g}")
    print(f"  hddlib cones (active set, as in the designs): {us['seconds']:.3f} s (assembly + Clarabel; "
          f"{us['note']}), last solve {us['n_cones']} cones, {us['nnz']} nonzeros, objective {us['objective']:.6g}")
    ua = r["ours_all_cones"]
    if "seconds" in ua:
        print(f"  hddlib cones, every cone kept: {ua['seconds']:.3f} s, {ua['n_cones']} cones, objective {ua['objective']:.6g}")
    else:
        print(f"  hddlib cones, every cone kept: Clarabel status {ua['status']}")
    print(f"  speed-up: {r['speedup']:.1f}x")


if __name__ == "__main__":
    main()
