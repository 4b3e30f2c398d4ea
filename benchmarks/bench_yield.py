"""Throughput of the production-yield engine (hddlib.production): drives per second.

Prints drives/s for the vectorised chunk in this process, for a local Dask cluster of 1 and of 2
worker processes, and for the per-drive loop (one DualStagePlant, ServoLoop and margin evaluation
per drive), and one run of several controllers on the same lot (each chunk draws its drives once).
Timings are noisy on a shared machine: they are wall-clock seconds.

Usage: ``python benchmarks/bench_yield.py [--drives N] [--loop-drives M] [--controllers K]``
"""

from __future__ import annotations

import argparse
import time

from hddlib import production as pr


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--drives", type=int, default=400, help="lot size for the chunked runs")
    ap.add_argument("--loop-drives", type=int, default=3, help="drives for the per-drive loop")
    ap.add_argument("--chunk", type=int, default=100)
    ap.add_argument("--controllers", type=int, default=4, help="controllers in the shared run")
    a = ap.parse_args()
    cd = pr.prepare_controller()
    pr.evaluate_chunk(0, 2, 2027, cd)  # warm-up
    t0 = time.perf_counter()
    pr.evaluate_chunk(0, a.chunk, 2027, cd)
    t_chunk = time.perf_counter() - t0
    print(f"vectorised chunk of {a.chunk} drives, this process: {a.chunk / t_chunk:.3g} drives/s")
    t0 = time.perf_counter()
    for i in range(a.loop_drives):
        pr.evaluate_drive(i, 2027)
    t_loop = time.perf_counter() - t0
    print(f"per-drive loop ({a.loop_drives} drives): {a.loop_drives / t_loop:.3g} drives/s"
          f" (vectorised / loop = {(a.chunk / t_chunk) / (a.loop_drives / t_loop):.3g})")
    for w in (1, 2):
        res = pr.run_yield(a.drives, chunk=a.chunk, workers=w)
        print(f"Dask LocalCluster, {w} worker(s), {a.drives} drives: {a.drives / res.seconds:.3g} drives/s"
              f" ({res.seconds:.3g} s incl. cluster start-up)")
    cds = {f"c{i}": cd for i in range(a.controllers)}
    out = pr.run_lot(None, a.drives, chunk=a.chunk, workers=2, prepared=cds)
    sec = sum(r.seconds for r in out.values())
    print(f"Dask LocalCluster, 2 workers, {a.drives} drives x {a.controllers} controllers in one run: "
          f"{a.drives / sec:.3g} drives/s, {a.drives * a.controllers / sec:.3g} drive evaluations/s")


if __name__ == "__main__":
    main()
