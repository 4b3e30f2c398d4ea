"""Throughput of the production-yield engine (hddlib.production): drives per second, new vs old.

Prints, in one run on the same drives and the same controller (the hardware baseline, or a
controller file of ``hddlib.controller_store.save_controller`` given by ``--controller``, e.g. the
capstone's data-driven design):

* the engine of before issue 26 (a copy below, ``_old_*``: 4000-point margin grid with linear
  interpolation of the crossovers, per-mode numpy temporaries, per-drive population objects), in
  this process;
* the current engine (:func:`hddlib.production.evaluate_chunk`: compiled modal responses, exact
  margins and ``|S|`` peak), in this process;
* the ratio of the two, by wall-clock and by CPU seconds of this process (``time.process_time``,
  less sensitive to other work on a shared machine);
* a lot on a local Dask cluster of 2 worker processes (wall clock, with and without the cluster's
  start-up), i.e. drives per second on 2 cores.

Usage: ``python benchmarks/bench_yield.py [--drives N] [--chunk C] [--old-drives M] [--lot L]
[--controller FILE]``
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from hddlib import production as pr


# ---------------------------------------------------------------------------------------------
# the engine before issue 26 (hddlib/production.py at 27df5a1), kept for the ratio
# ---------------------------------------------------------------------------------------------
def _old_draw_lot(start: int, stop: int, seed: int = 2027, spread: Any = None) -> dict:
    """Modal parameters of drives ``start .. stop-1`` of the lot drawn with ``seed``.

    Drive ``i`` uses ``default_rng(SeedSequence(seed, spawn_key=(i,)))`` and
    :func:`~hddlib.hardware.population.draw_factors` (VCM first, then PZT), as
    :func:`~hddlib.hardware.population.dual_stage_sets` does for its units. Returns arrays
    ``{"vcm": {"f", "zeta", "r"}, "pzt": {...}}`` of shape ``(stop - start, n_modes)``.
    """
    from hddlib.hardware.models import ieej_modal
    from hddlib.hardware.population import draw_factors, perturb_modal

    v0, p0 = ieej_modal("nominal")
    out = {"vcm": {"f": [], "zeta": [], "r": []}, "pzt": {"f": [], "zeta": [], "r": []}}
    for i in range(int(start), int(stop)):
        rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(i,)))
        for key, base in (("vcm", v0), ("pzt", p0)):
            mm = perturb_modal(base, draw_factors(base.n_modes, rng, spread))
            out[key]["f"].append(mm.freq_hz)
            out[key]["zeta"].append(mm.zeta)
            out[key]["r"].append(mm.residue)
    return {k: {q: np.array(v) for q, v in d.items()} for k, d in out.items()}


def _old_zoh_response(mod: dict, z: np.ndarray, T: float) -> np.ndarray:
    """ZOH (sample time T) response of each drive's modal sum at points z: (n, z.size).

    One mode at a time on ``(n, z.size)`` arrays (a ``(n, modes, z.size)`` temporary of a 100-drive
    chunk on the 9000-point grid is 200 MB and slower)."""
    f, zeta, r = mod["f"], mod["zeta"], mod["r"]
    out = np.zeros((f.shape[0], z.size), dtype=complex)
    zr = z[None, :]
    for k in np.flatnonzero(f[0] == 0.0):
        out += (r[:, k:k + 1] * T**2 / 2) * ((zr + 1) / (zr - 1) ** 2)
    kf = np.flatnonzero(f[0] > 0.0)
    p = pr._poles(f[:, kf], zeta[:, kf])
    # the conjugate pair c a/(z - e) + conj: a = (e - 1)/p, c = r/(p - conj p), as one real-
    # coefficient second-order fraction (b1 z + b0)/(z^2 + a1 z + a0): one division per mode
    e = np.exp(p * T)
    a = (r[:, kf] / (p - np.conj(p))) * (e - 1) / p
    b1, b0 = 2 * a.real, -2 * (a * np.conj(e)).real
    a1, a0 = -2 * e.real, np.abs(e) ** 2
    z2 = zr * zr
    for q in range(kf.size):
        out += (b1[:, q:q + 1] * zr + b0[:, q:q + 1]) / (z2 + a1[:, q:q + 1] * zr + a0[:, q:q + 1])
    return out



def _old_effective_response(mod: dict, cd, act: str) -> np.ndarray:
    m = cd.multirate
    Tf = cd.Ts / m
    return sum(_old_zoh_response(mod, cd.resp[f"z_{b}"], Tf) * cd.resp[f"{act}_branch{b}"] for b in range(m))



def _old_margins(L: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`~hddlib.hardware.baseline.loop_margins`: (GM dB, PM deg) per row of L."""
    lm = np.log(np.abs(L))
    cross = np.sign(lm[:, :-1]) != np.sign(lm[:, 1:])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = lm[:, :-1] / (lm[:, :-1] - lm[:, 1:])
    ph = np.unwrap(np.angle(L), axis=1)
    p = ph[:, :-1] + t * (ph[:, 1:] - ph[:, :-1])
    pm = (np.degrees(p) + 360.0) % 360.0 - 180.0
    pm = np.where(cross, pm, np.inf)
    pick = np.argmin(np.abs(pm), axis=1)
    pm_out = pm[np.arange(L.shape[0]), pick]
    pm_out = np.where(np.isfinite(pm_out), pm_out, np.nan)
    im = np.imag(L)
    pc = (np.sign(im[:, :-1]) != np.sign(im[:, 1:])) & (np.real(L[:, :-1]) < 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t2 = im[:, :-1] / (im[:, :-1] - im[:, 1:])
    with np.errstate(over="ignore", invalid="ignore"):
        mag = np.exp(lm[:, :-1] + t2 * (lm[:, 1:] - lm[:, :-1]))
    gm = np.where(pc & (mag < 1), -20 * np.log10(np.where(mag > 0, mag, 1e-300)), np.inf)
    return np.min(gm, axis=1), pm_out



def _old_evaluate_chunk(start: int, stop: int, lot: dict, cd, cache: dict) -> dict:
    Pv, Pm, (Av, Bv, Cv), (Ap, Bp, Cp) = _old_plant_part(lot, cd, cache)
    L = Pv * cd.resp["kvbar"] + Pm * cd.resp["km"]
    S = 1.0 / (1.0 + L)
    a, b = cd.n_margin, cd.n_margin + cd.n_pes
    fmar, fpes = cd.f[:a], cd.f[a:b]
    gm, pm = _old_margins(L[:, :a], fmar)
    s_peak = 20 * np.log10(np.max(np.abs(S[:, :a]), axis=1))
    Sp, Pvp = S[:, a:b], Pv[:, a:b]
    S2 = Sp.real**2 + Sp.imag**2
    PS = Pvp * Sp
    T1 = 1.0 - Sp
    var = np.trapezoid(S2 * cd.psd["fan"] + (PS.real**2 + PS.imag**2) * cd.psd["rv"]
                       + (T1.real**2 + T1.imag**2) * cd.psd["noise"], fpes, axis=1)
    Sh = S[:, b:]
    # A row-wise sum, not a matrix-vector product: BLAS gemv kernels (OpenBLAS SkylakeX) sum a row
    # differently by its position in a block of rows, so a drive's PES depended on the chunk size.
    # numpy's pairwise sum along a row is the same for a row whatever the other rows are.
    var = var + np.sum((Sh.real**2 + Sh.imag**2) * cd.rro_powers[None, :], axis=1)
    extra = {}
    if "audio" in cd.psd:  # an extra condition: the operating set plus the audio vibration at the head
        extra["pes_audio_3sigma_nm"] = 3.0 * np.sqrt(var + np.trapezoid(S2 * cd.psd["audio"], fpes, axis=1))
    # closed-loop eigenvalues (stability), real arithmetic (the closed loop is the engine's)
    Acl = pr._closed_loop_matrix(cd.kbar, Av, Bv, Cv, Ap, Bp, Cp)
    radius = np.max(np.abs(np.linalg.eigvals(Acl)), axis=1)
    stable = radius < 1.0
    pes = np.where(stable, 3.0 * np.sqrt(var), np.nan)
    out = {"index": np.arange(int(start), int(stop)), "pole_radius": radius, "stable": stable,
           "gm_db": np.where(stable, gm, np.nan), "pm_deg": np.where(stable, pm, np.nan),
           "s_peak_db": np.where(stable, s_peak, np.nan), "pes_3sigma_nm": pes}
    out.update({k: np.where(stable, v, np.nan) for k, v in extra.items()})
    return out




def _old_plant_part(lot: dict, cd, cache: dict) -> tuple:
    key = "old"
    if key not in cache:
        cache[key] = (_old_effective_response(lot["vcm"], cd, "vcm"), _old_effective_response(lot["pzt"], cd, "pzt"),
                      pr._effective_ss(lot["vcm"], cd, "vcm"), pr._effective_ss(lot["pzt"], cd, "pzt"))
    return cache[key]


def old_evaluate_chunk(start: int, stop: int, seed: int, cd) -> dict:
    """The old :func:`hddlib.production.evaluate_chunk` (one controller, one BLAS thread)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        lot = _old_draw_lot(start, stop, seed)
        return _old_evaluate_chunk(start, stop, lot, cd, {})


def _timed(fn) -> tuple[float, float, Any]:
    w, c = time.perf_counter(), time.process_time()
    r = fn()
    return time.perf_counter() - w, time.process_time() - c, r


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--drives", type=int, default=300, help="drives of the in-process comparison")
    ap.add_argument("--old-drives", type=int, default=100, help="drives for the old engine (slower)")
    ap.add_argument("--chunk", type=int, default=100)
    ap.add_argument("--lot", type=int, default=4000, help="drives of the 2-worker Dask run (0: skip)")
    ap.add_argument("--controller", default=None, help="a controller file (default: the hardware baseline)")
    a = ap.parse_args()
    ctrl = None
    if a.controller:
        from hddlib.controller_store import load_controller

        ctrl = load_controller(a.controller)
    cd_old = pr.prepare_controller(ctrl, n_margin=4000)  # the old engine's grid
    cd = pr.prepare_controller(ctrl)
    old_evaluate_chunk(0, 2, 2027, cd_old)
    pr.evaluate_chunk(0, 2, 2027, cd)  # warm-up (numba compile or cache load)
    wo = co = 0.0
    for s in range(0, a.old_drives, a.chunk):
        w, c, _ = _timed(lambda s=s: old_evaluate_chunk(s, min(s + a.chunk, a.old_drives), 2027, cd_old))
        wo, co = wo + w, co + c
    wn = cn = 0.0
    for s in range(0, a.drives, a.chunk):
        w, c, _ = _timed(lambda s=s: pr.evaluate_chunk(s, min(s + a.chunk, a.drives), 2027, cd))
        wn, cn = wn + w, cn + c
    ro, rn = a.old_drives / wo, a.drives / wn
    print(f"old engine, this process, {a.old_drives} drives: {ro:.1f} drives/s wall, "
          f"{a.old_drives / co:.1f} drives/s per CPU second")
    print(f"new engine, this process, {a.drives} drives: {rn:.1f} drives/s wall, "
          f"{a.drives / cn:.1f} drives/s per CPU second")
    print(f"ratio new/old: {rn / ro:.2f} (wall), {(a.drives / cn) / (a.old_drives / co):.2f} (CPU)")
    if a.lot:
        w, _, res = _timed(lambda: pr.run_yield(a.lot, controller=ctrl, chunk=a.chunk, workers=2))
        print(f"new engine, Dask LocalCluster of 2 workers, {a.lot} drives: {a.lot / res.seconds:.1f} drives/s "
              f"(evaluation {res.seconds:.2f} s; {a.lot / w:.1f} drives/s with the cluster's start-up, {w:.2f} s)")


if __name__ == "__main__":
    main()
