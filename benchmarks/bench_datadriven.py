"""Speed of the data-driven design (Bagherieh & Horowitz chapter): ours vs the direct LMI transcription.

    .venv/bin/python benchmarks/bench_datadriven.py [--plants 5] [--step 4] [--full] [--design-only]
                                                    [--repeat N] [--profile] [--solver auto|clarabel]

1. The stage-2 SIMO problem (H-infinity condition I for both loops + H2 objective, n = 25), on the
   rig-measured data of the chapter subsampled to ``--plants`` plants and every ``--step``-th line,
   solved (a) as written straight from the paper: Hermitian LMIs in the coefficients, cvxpy +
   Clarabel; (b) by hddlib: (rotated) second-order cones over lifted factor values, solved by the
   lifted interior-point method (:mod:`hddlib.datadriven.lifted_ipm`). ``--full`` uses every plant
   and line (the LMI side then takes many minutes).
2. One full SIMO design (SIMO1: 10 iterations, every plant and line), run ``--repeat N`` times as
   a user calls it (the minimum is the figure of the goal), then once more with every program
   recorded: per iteration the solves, the solver's setup and IPM time, IPM iterations, program
   size (``--design-only`` runs just this part; ``--profile`` adds a cProfile summary of the
   recorded run; ``--solver clarabel`` solves every program with Clarabel instead, the state
   before issue 16).
3. References on the stage-2 program of that design: the lifted method's own floor (its IPM
   iterations x forming and factorising its reduced system once), Clarabel on the same program,
   Clarabel's sparse-KKT floor (its IPM iterations x one QDLDL factorisation of its KKT matrix),
   and SCS.
4. The goals of issue 16 (SIMO1 <= 5 s, one stage-2 solve <= 0.3 s, >= 100x the LMI transcription),
   met or not, with the CPU model beside each figure.

Times are wall-clock on a machine shared with other jobs: the minimum over ``--repeat`` runs
(default 3) is the figure to compare; IPM iteration counts and program sizes do not depend on the
load. The reference block's "forming + factorising" time is a fixed piece of dense algebra: compared
between runs it shows whether the machine itself was slower (on the 2-core AMD EPYC of issue 16's
last sessions: 2.0 ms when quiet, 3.2-3.6 ms in the slow phases of the shared host, when the design
took 4.6-5.3 s instead of 4.25 s).
"""

from __future__ import annotations

import argparse
import os
import time


def _cpu() -> str:
    model = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return f"{model}, {os.cpu_count()} cores, load {load:.1f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plants", type=int, default=5)
    ap.add_argument("--step", type=int, default=4)
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--design-only", action="store_true")
    ap.add_argument("--repeat", type=int, default=3,
                    help="runs of the SIMO1 design as a user calls it; the goal figure is the fastest")
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--solver", choices=("auto", "clarabel"), default="auto",
                    help="auto: the lifted interior-point method (Clarabel where it hands back); clarabel: Clarabel only")
    ap.add_argument("--settings", action="store_true",
                    help="re-solve the design's programs under Clarabel setting variants")
    a = ap.parse_args()
    from hddlib.datadriven.benchmark import subsample
    from hddlib.experiments.bagherieh import chapter_data

    print(f"machine: {_cpu()}")
    data = chapter_data().data
    goals = {}
    if not a.design_only:
        goals["speedup"] = _compare(data if a.full else subsample(data, a.plants, a.step))
    wall, stage2, progs, all_progs = _design(data, a.repeat, a.profile, a.solver)
    goals["design"] = wall
    goals["stage2"] = stage2
    _limit(progs)
    if a.settings:
        _settings(all_progs)
    print(f"goals (issue 16), {_cpu()}:")
    print(f"  SIMO1 design <= 5 s:           {goals['design']:.2f} s  "
          f"{'met' if goals['design'] <= 5 else 'NOT met'}")
    print(f"  one stage-2 solve <= 0.3 s:    {goals['stage2']:.3f} s  "
          f"{'met' if goals['stage2'] <= 0.3 else 'NOT met'}")
    if "speedup" in goals:
        print(f"  speed-up vs LMI >= 100x:       {goals['speedup']:.0f}x  "
              f"{'met' if goals['speedup'] >= 100 else 'NOT met'}")


def _design(data, repeat: int, profile: bool, solver: str = "auto"):
    """SIMO1 design ``repeat`` times with ``solver`` as a user runs it (the wall time of the goal),
    then once more with every program recorded, for the per-iteration breakdown."""
    import cProfile
    import pstats

    from hddlib.datadriven import conic, design_simo

    plain = []
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        design_simo(data, solver=solver, require_data_support=False)  # the chapter's data (paper grid)
        plain.append(time.perf_counter() - t0)
    progs = []  # then once more, every program and its solve recorded
    orig = conic.ConicProgram.solve

    def hook(self, *args, _orig=orig, **kw):
        x, info = _orig(self, *args, **kw)
        col_scale = kw.get("col_scale", args[0] if args else None)
        tol = kw.get("tol", args[1] if len(args) > 1 else 1e-7)
        q, A, b, spec, scale = self.assemble(col_scale)
        progs.append({"q": q, "A": A, "b": b, "spec": spec, "tol": tol, "scale": scale, "lift": self.lifting, "x": x,
                      "iters": info.iterations, "solver": info.solver, "solve": info.seconds - info.setup_seconds,
                      "setup": info.setup_seconds, "note": info.note})
        return x, info

    def mark(rec):  # the programs solved since the last record are its
        for p in progs:
            p.setdefault("k", rec.k)

    conic.ConicProgram.solve = hook
    pr = cProfile.Profile() if profile else None
    try:
        t0 = time.perf_counter()
        if pr is not None:
            pr.enable()
        d = design_simo(data, callback=mark, solver=solver, require_data_support=False)
        wall = time.perf_counter() - t0
    finally:
        if pr is not None:
            pr.disable()
        conic.ConicProgram.solve = orig
    if pr is not None:
        print("cProfile of the recorded design (cumulative, top 16):")
        pstats.Stats(pr).sort_stats("cumtime").print_stats(16)
    used = sorted({p["solver"] for p in progs})
    print(f"full SIMO design (SIMO1, 10 iterations, all plants and lines), solver={solver!r} "
          f"(programs solved by: {', '.join(used)}):")
    print("   k st  solves  build s  setup s  IPM s  IPM it  variables    rows  cones")
    recs = d.results[0].records
    for rec in recs:
        ps = [p for p in progs if p.get("k") == rec.k]
        print(f"  {rec.k:2d} {rec.stage:2d}  {len(ps):6d}  {rec.info.build_seconds:7.3f}  "
              f"{sum(p['setup'] for p in ps):7.2f}  {sum(p['solve'] for p in ps):5.2f}  "
              f"{sum(p['iters'] for p in ps):6d}  {rec.info.n_vars:9d}  {rec.info.n_rows:6d}  {rec.info.n_cones:5d}")
    for p in progs:
        if p["note"] and "handed back" in p["note"]:
            print(f"  iteration {p.get('k')}: {p['note']}")
    tot_setup = sum(p["setup"] for p in progs)
    tot_ipm = sum(p["solve"] for p in progs)
    tot_it = sum(p["iters"] for p in progs)
    print(f"  recorded run {wall:.2f} s (each program assembled once more for the record): {len(progs)} solves, "
          f"{tot_it} IPM iterations; setup {tot_setup:.2f} s + IPM {tot_ipm:.2f} s "
          f"({(tot_setup + tot_ipm) / wall:.0%} of its wall time), {tot_ipm / max(tot_it, 1) * 1e3:.1f} ms per IPM "
          "iteration; the rest is assembly (numpy/scipy) and the re-checks")
    print(f"  the design as called (no recording): {', '.join(f'{w:.2f}' for w in plain)} s, "
          f"min {min(plain):.2f} s (the first run of a process includes loading the compiled cone loops)")
    wall = min(plain)
    s2 = [p for p in progs if p.get("k") == 2]
    stage2 = sum(p["setup"] + p["solve"] for p in s2) / max(len(s2), 1)
    print(f"  one stage-2 solve (iteration 2, mean of {len(s2)} in the recorded run): {stage2:.3f} s")
    if s2 and all(p["lift"] is not None and p["solver"] == "lifted-ipm" for p in s2):
        from hddlib.datadriven.lifted_ipm import solve_lifted

        best = []  # each recorded stage-2 program solved 3 more times: a single sample is noisy
        for p in s2:
            ts = [solve_lifted(p["q"], p["A"], p["b"], p["spec"], p["lift"], p["scale"], tol=p["tol"])[4]
                  for _ in range(3)]
            best.append(min(ts))
        stage2 = sum(best) / len(best)
        print(f"  one stage-2 solve (the same program{'s' if len(s2) > 1 else ''} solved again, min of 3"
              f"{', mean over programs' if len(s2) > 1 else ''}): {stage2:.3f} s")
    return wall, stage2, s2, progs


#: Clarabel setting variants tried on the design's programs (``--settings``); ``{}`` is hddlib's
#: :data:`hddlib.datadriven.conic.CLARABEL_SETTINGS`, the second Clarabel's own refinement defaults
SETTING_VARIANTS = (
    {},
    {"iterative_refinement_reltol": 1e-13, "iterative_refinement_max_iter": 10},
    {"equilibrate_enable": False},
    {"presolve_enable": False},
    {"direct_solve_method": "faer"},
    {"static_regularization_constant": 1e-7},
)


def _settings(progs) -> None:
    """Every program of the SIMO1 design solved again under each variant: total time, IPM
    iterations, and the largest change of an optimal value (relative to max(1, |value|)) against
    the default settings. A change above the solver tolerance moves the design's printed digits."""
    import numpy as np

    from hddlib.datadriven.conic import _clarabel_solve

    def solve(p, kw):  # (seconds, IPM iterations, status, objective)
        _x, status, iters, obj, seconds, _setup = _clarabel_solve(p["q"], p["A"], p["b"], p["spec"], p["tol"],
                                                                  200, settings=kw)
        return seconds, iters, status, obj

    print(f"Clarabel settings on the {len(progs)} programs of the SIMO1 design ({_cpu()}):")
    base = None
    for kw in SETTING_VARIANTS:
        rows = [solve(p, kw) for p in progs]
        objs = np.array([r[3] for r in rows])
        if base is None:
            base = objs
        d = np.max(np.abs(objs - base) / np.maximum(1.0, np.abs(base)))
        ok = all(r[2] == "Solved" for r in rows)
        print(f"  {str(kw or 'hddlib CLARABEL_SETTINGS'):72s} {sum(r[0] for r in rows):6.2f} s  {sum(r[1] for r in rows):4d} it  "
              f"max change {d:.1e}  {'all solved' if ok else 'NOT all solved'}")


def _limit(progs) -> None:
    """IPM iterations x one KKT factorisation, and SCS, on the last stage-2 program."""
    import numpy as np
    import scipy.sparse as sp

    if not progs:
        return
    from hddlib.datadriven import lifted_ipm
    from hddlib.datadriven.conic import _clarabel_solve

    p = progs[-1]
    A = p["A"]
    m, n = A.shape
    ours = p["setup"] + p["solve"]
    print(f"reference on the stage-2 program ({n} variables, {m} rows, nnz(A) = {A.nnz}; solved in the "
          f"design by {p['solver']}: {p['iters']} IPM iterations, {ours:.3f} s):")
    # the lifted method's own floor: its IPM iterations x (forming + factorising the reduced system)
    if p.get("lift") is not None:
        R = lifted_ipm._Reduced(p["q"], A, p["b"], p["spec"], p["lift"], p["scale"])
        e = np.zeros((R.D, R.L))
        e[0] = 1.0
        from hddlib.datadriven._blas import one_blas_thread

        @one_blas_thread  # as the solves run
        def form_and_factorise():
            t0 = time.perf_counter()
            kkt = lifted_ipm._KKT(R, np.ones(R.L), e, np.ones(R.hpl.size), np.ones(R.hcp.size))
            return kkt, time.perf_counter() - t0

        runs = [form_and_factorise() for _ in range(5)]
        kkt, ts = runs[-1][0], [t for _, t in runs]
        n_k = kkt.lu[0].shape[0]
        it_l = p["iters"] if p["solver"] == "lifted-ipm" else None
        if it_l:
            print(f"  lifted IPM: reduced system {n_k} x {n_k} from {R.L} cones on {R.F} lines; forming + "
                  f"factorising it {min(ts) * 1e3:.1f} ms; {it_l} x that = {it_l * min(ts):.3f} s; "
                  f"ours = {ours / (it_l * min(ts)):.1f}x (the rest: two Newton solves per iteration, "
                  "residuals, step lengths)")
    x_c, st_c, it_c, obj_c, t_c, _ = _clarabel_solve(p["q"], A, p["b"], p["spec"], p["tol"], 200)
    print(f"  Clarabel on the same program: {t_c:.3f} s, {it_c} iterations, status {st_c}, objective "
          f"{obj_c:.8g}; ours = {ours / t_c:.2f}x Clarabel's time")
    try:
        import qdldl
    except ImportError:
        print("  (qdldl not installed: no factorisation reference)")
    else:
        K = sp.bmat([[sp.eye(n) * 1e-8, A.T], [A, -sp.eye(m)]]).tocsc()
        F = qdldl.Solver(K)
        ts = []
        for _ in range(5):
            t0 = time.perf_counter()
            F.update(K)
            ts.append(time.perf_counter() - t0)
        nnz_l = F.factors()[0].nnz
        lim = it_c * min(ts)
        print(f"  Clarabel's KKT {K.shape[0]} x {K.shape[0]}, nnz {K.nnz}, nnz(L) {nnz_l}: one QDLDL factorisation "
              f"{min(ts) * 1e3:.1f} ms; sparse-KKT limit = {it_c} x {min(ts) * 1e3:.1f} ms = {lim:.3f} s; "
              f"ours = {ours / lim:.2f}x that limit")
    from hddlib.datadriven.conic import _scs_solve

    t0 = time.perf_counter()
    x, status, it, obj, _ = _scs_solve(p["q"], A, p["b"], p["spec"], p["tol"])
    t_scs = time.perf_counter() - t0
    print(f"  SCS 3 on the same cone program (eps {max(p['tol'], 1e-6):g}): {t_scs:.2f} s, {it} iterations, "
          f"status {status}; ours = {ours / t_scs:.2f}x SCS's time")
    if x is not None and np.all(np.isfinite(x)):
        print(f"  SCS objective {obj:.8g}, ours {float(p['q'] @ (p['x'] / p['scale'])) if 'x' in p else float('nan'):.8g}")


def _compare(small) -> float:
    from hddlib.datadriven.benchmark import compare_stage2

    print(f"stage-2 SIMO problem: {small.n_plants} plants, {small.freq_hz.size} design + "
          f"{small.stab_freq_hz.size} extra lines, n = 25")
    r = compare_stage2(small)
    lm, us = r.lmi, r.ours
    print(f"  LMI transcription (cvxpy + Clarabel): {lm.n_lmis} LMIs, build {lm.build_seconds:.2f} s, "
          f"compile + solve {lm.compile_plus_solve_seconds:.2f} s (Clarabel {lm.solve_seconds:.2f} s, "
          f"{lm.iterations} iterations), status {lm.status}, objective {lm.objective:.6g}")
    print(f"  hddlib cones (active set, as in the designs): {us.seconds:.3f} s (assembly + Clarabel; "
          f"{us.note}), last solve {us.n_cones} cones, {us.nnz} nonzeros, objective {us.objective:.6g}")
    ua = r.ours_all_cones
    if ua.seconds is not None:
        print(f"  hddlib cones, every cone kept: {ua.seconds:.3f} s, {ua.n_cones} cones, objective {ua.objective:.6g}")
    else:
        print(f"  hddlib cones, every cone kept: Clarabel status {ua.status}")
    print(f"  speed-up: {r.speedup:.1f}x ({_cpu()})")
    return float(r.speedup)


if __name__ == "__main__":
    main()
