"""Production yield on Dask (hddlib.production)."""

import numpy as np
import pytest

from hddlib import production as pr


@pytest.fixture(scope="module")
def cd():
    return pr.prepare_controller()


def test_vectorised_chunk_matches_the_per_drive_evaluation(cd):
    r = pr.evaluate_chunk(0, 3, 2027, cd)
    for i in range(1):  # the reference evaluation takes ~15 s per drive
        d = pr.evaluate_drive(i, 2027)
        assert isinstance(d, pr.DriveEvaluation) and d.index == i
        assert r["stable"][i] == d.stable
        assert r["pole_radius"][i] == pytest.approx(d.pole_radius, rel=1e-6)
        # the reference reads GM, PM and |S| on a 4000-point grid (GM 7.661 dB for drive 0, exact
        # 7.647 dB by hddlib.lti.margins); the engine's are exact (compared with hddlib.lti in
        # test_margins_and_peak_match_hddlib_lti): here they agree to the grid's resolution
        assert r["gm_db"][i] == pytest.approx(d.gm_db, abs=0.05)
        assert r["pm_deg"][i] == pytest.approx(d.pm_deg, abs=0.05)
        assert r["s_peak_db"][i] == pytest.approx(d.s_peak_db, abs=0.05)
        assert r["pes_3sigma_nm"][i] == pytest.approx(d.pes_3sigma_nm, rel=1e-3)


def test_evaluate_drive_of_an_unstable_loop_has_no_margins():
    """An unstable drive: stability and pole radius only (the loop's eigenvalues), the rest None."""
    import dataclasses

    from hddlib.hardware.baseline import baseline_controller

    c = baseline_controller()
    d = pr.evaluate_drive(0, 2027, controller=dataclasses.replace(c, Kv=-c.Kv))
    assert isinstance(d, pr.DriveEvaluation) and (d.index, d.stable) == (0, False) and d.pole_radius > 1
    assert (d.gm_db, d.pm_deg, d.s_peak_db, d.pes_3sigma_nm) == (None, None, None, None)


def test_controller_parts_are_the_controllers_matrices():
    """The baseline reduced to matrices: its filters' own realisations, its Ts and multirate factor;
    a ready composite kbar without filters is single-rate."""
    import types

    import control

    from hddlib.hardware.baseline import baseline_controller

    c = baseline_controller()
    parts = pr.controller_parts(c)
    assert isinstance(parts, pr.ControllerParts) and parts.controller is c
    assert parts.Ts == float(c.Kv.dt) and parts.multirate == c.multirate
    fv = control.ss(c.fm_vcm)
    for got, want in zip(parts.fm_vcm, (fv.A, fv.B, fv.C, fv.D)):
        np.testing.assert_array_equal(got, want)
    n = c.Kv.nstates + c.Km.nstates + control.ss(c.pzt_model).nstates
    assert parts.kbar[0].shape == (n, n) and parts.kbar[3].shape == (2, 1)
    kb = control.ss([[0.5]], [[1.0]], [[1.0], [2.0]], [[0.0], [0.0]], 1e-4)
    one = pr.controller_parts(types.SimpleNamespace(kbar=kb))
    assert (one.Ts, one.multirate, one.fm_vcm, one.fm_pzt) == (1e-4, 1, None, None)
    np.testing.assert_array_equal(one.kbar[2], [[1.0], [2.0]])


def _loop_ss(cd, i, seed=2027):
    """Drive i's loop L = P kbar as one state-space model at Ts (plant lifted as in the engine)."""
    import control

    lot = pr.draw_lot(i, i + 1, seed)
    (Av, Bv, Cv), (Ap, Bp, Cp) = (pr._effective_ss(lot[a], cd, a) for a in ("vcm", "pzt"))
    nv, npz = Av.shape[1], Ap.shape[1]
    A = np.zeros((nv + npz, nv + npz))
    A[:nv, :nv], A[nv:, nv:] = Av[0], Ap[0]
    B = np.zeros((nv + npz, 2))
    B[:nv, 0:1], B[nv:, 1:2] = Bv[0], Bp[0]
    P = control.ss(A, B, np.concatenate([Cv[0], Cp[0]], axis=1), np.zeros((1, 2)), cd.Ts)
    return control.series(control.ss(*cd.kbar, cd.Ts), P)


def test_margins_and_peak_match_hddlib_lti(cd):
    """GM, PM and |S|max of the engine (located on a 2000-point grid plus the closed-loop pole
    angles, refined on the closed-form response) against hddlib.lti's exact margins and level-set
    peak, on drives 0, 1, 3 (marginal: GM 0.83 dB, |S| 21.4 dB) and 157. Stated accuracy: 1e-6 dB
    and 1e-6 deg (seen: ~1e-11)."""
    from hddlib import lti

    idx = [0, 1, 3, 157]
    for i in idx:
        r = pr.evaluate_chunk(i, i + 1, 2027, cd)
        L = _loop_ss(cd, i)
        m = lti.margins(L)
        pk = lti.peak_gain(lti.closed_loop(L), stable_only=False)
        gms = [g for g in m.phase_crossovers_gm if g > 1]  # the engine's GM: the smallest upper margin
        assert r["stable"][0]
        assert r["gm_db"][0] == pytest.approx(20 * np.log10(min(gms)), abs=1e-6), i
        assert r["pm_deg"][0] == pytest.approx(m.pm_deg, abs=1e-6), i
        assert r["s_peak_db"][0] == pytest.approx(20 * np.log10(pk.value), abs=1e-6), i
    assert pr.evaluate_chunk(3, 4, 2027, cd)["s_peak_db"][0] > 20.0  # the marginal drive is in the set


def test_draw_lot_is_the_population_model_bit_for_bit():
    from hddlib.hardware.models import ieej_modal
    from hddlib.hardware.population import draw_factors, perturb_modal

    lot = pr.draw_lot(40, 60, 2027)
    v0, p0 = ieej_modal("nominal")
    for j, i in enumerate(range(40, 60)):
        rng = np.random.default_rng(np.random.SeedSequence(2027, spawn_key=(i,)))
        for key, base in (("vcm", v0), ("pzt", p0)):
            mm = perturb_modal(base, draw_factors(base.n_modes, rng, None))
            assert np.array_equal(lot[key]["f"][j], mm.freq_hz)
            assert np.array_equal(lot[key]["zeta"][j], mm.zeta)
            assert np.array_equal(lot[key]["r"][j], mm.residue)


@pytest.mark.slow
def test_results_do_not_depend_on_chunking_or_workers(cd):
    """Same chunks in this process or in Dask workers: the same function on the same inputs with one
    BLAS thread, so bit for bit. Other chunk sizes: every per-drive operation is per drive by design
    (batched LAPACK per matrix, row-wise numpy sums; no BLAS product whose rows span drives), so
    they agree bit for bit too on this machine; across chunk sizes the test allows the rounding of
    the longest sum (the PES integral over ~6,500 lines: a pairwise sum, relative error below
    log2(6500) eps ~ 13 eps; 64 eps allowed) in case a vector unit treats a chunk's last rows apart."""
    a = pr.run_yield(12, chunk=12, workers=0)
    a2 = pr.run_yield(12, chunk=12, workers=2)
    b = pr.run_yield(12, chunk=5, workers=0)
    c = pr.run_yield(12, chunk=4, workers=1)
    d = pr.run_yield(12, chunk=4, workers=2)
    e4 = pr.run_yield(12, chunk=4, workers=0)
    for x, y in ((a, a2), (c, d), (c, e4)):
        for k in a.data:
            assert np.array_equal(x.data[k], y.data[k], equal_nan=True), k
    eps = np.finfo(float).eps
    for other in (b, c):
        for k in a.data:
            if a.data[k].dtype.kind == "f":
                np.testing.assert_allclose(other.data[k], a.data[k], rtol=64 * eps, atol=0, err_msg=k)
            else:
                assert np.array_equal(a.data[k], other.data[k]), k
    s = a.summary()
    assert s["drives"] == 12 and 0.0 <= s["pass_fraction"] <= 1.0
    assert sum(s["failures"].values()) >= round(12 * (1 - s["pass_fraction"]))
    # another seed is another lot
    e = pr.run_yield(3, seed=1, workers=0)
    assert not np.array_equal(e.data["pes_3sigma_nm"], a.data["pes_3sigma_nm"][:3])


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="n_drives"):
        pr.run_yield(0)
    with pytest.raises(ValueError, match="chunk"):
        pr.run_yield(5, chunk=0, workers=0)
    with pytest.raises(ValueError, match="pes_fraction"):
        pr.YieldSpec(pes_fraction=0.0)
    with pytest.raises(TypeError, match="Kv and Km"):
        pr.prepare_controller(object())


def test_cli_writes_histogram_and_summary(tmp_path):
    import json

    from hddlib.__main__ import main

    assert main(["yield", "--drives", "4", "--workers", "0", "--chunk", "2", "--out", str(tmp_path)]) == 0
    summ = json.loads((tmp_path / "yield_summary.json").read_text())
    assert summ["drives"] == 4 and (tmp_path / "yield_hist.png").stat().st_size > 1000
    assert main(["yield", "--drives", "-3", "--workers", "0", "--out", str(tmp_path)]) == 2


def test_histogram_with_an_infinite_gain_margin():
    """A drive without a phase crossover has GM = inf; the histogram leaves it out and says so."""
    r = pr.run_yield(3, chunk=3, workers=0)
    r.data["gm_db"] = r.data["gm_db"].copy()
    r.data["gm_db"][0] = np.inf
    r.data["stable"] = np.ones_like(r.data["stable"], dtype=bool)
    from hddlib.figures.production import plot_histogram

    fig = plot_histogram(r)
    assert "GM = inf" in fig.axes[1].get_xlabel()


def _shared_denominator_controller(coupling: float = 0.0):
    """A composite ``e -> [u_v, u_m] = [N_v; N_m] / Y`` with one denominator (the SIMO data-driven
    designs' form), realised output by output: Y twice, one copy not controllable from e. With
    ``coupling``, one more mode at 0.7 whose input is ``coupling`` (a weakly controllable mode)."""
    import control

    from hddlib.hardware.baseline import baseline_controller

    Ts = baseline_controller().Ts
    Y = np.poly([0.95, 0.9 + 0.1j, 0.9 - 0.1j]).real
    kv = pr._ss_mats(control.ss(control.tf(0.02 * np.poly([0.5, 0.2]), Y, Ts)))
    km = pr._ss_mats(control.ss(control.tf(0.3 * np.poly([0.6, -0.3]), Y, Ts)))
    n = kv[0].shape[0] + km[0].shape[0]
    A = np.zeros((n + 1, n + 1))
    A[:3, :3], A[3:n, 3:n], A[n, n] = kv[0], km[0], 0.7
    B = np.concatenate([kv[1], km[1], [[coupling]]])
    C = np.zeros((2, n + 1))
    C[0, :3], C[1, 3:n], C[:, n] = kv[2][0], km[2][0], 1.0
    D = np.array([[kv[3][0, 0]], [km[3][0, 0]]])
    if not coupling:
        A, B, C = A[:n, :n], B[:n], C[:, :n]
    return (A, B, C, D), Ts


def test_hidden_controller_modes_are_closed_loop_poles():
    """The closed-loop poles from the controller's minimal part plus its hidden modes
    (production._minimal_part) are those of the full composite loop: the same spectrum to the
    eigenvalue solver's accuracy (a backward-stable QR: eps ||A_cl|| / separation), the same
    response, and a minimal controller (the baseline) is left as it is."""
    from hddlib import lti

    kbar, Ts = _shared_denominator_controller()
    kmin, hidden = pr._minimal_part(kbar)
    assert kbar[0].shape[0] == 6 and kmin[0].shape[0] == 3  # Y twice; Y once
    np.testing.assert_allclose(np.sort_complex(hidden), np.sort_complex(np.array([0.95, 0.9 + 0.1j, 0.9 - 0.1j])),
                               atol=1e-9)
    f = np.geomspace(1.0, 0.49 / Ts, 300)
    H, Hm = lti.freqresp(kbar, f, Ts=Ts), lti.freqresp(kmin, f, Ts=Ts)
    np.testing.assert_allclose(Hm, H, rtol=1e-10, atol=0)
    lot = pr.draw_lot(0, 4, 2027)
    cd = pr.prepare_controller()
    (Av, Bv, Cv), (Ap, Bp, Cp) = (pr._effective_ss(lot[a], cd, a) for a in ("vcm", "pzt"))
    full = np.linalg.eigvals(pr._closed_loop_matrix(kbar, Av, Bv, Cv, Ap, Bp, Cp))
    red = np.linalg.eigvals(pr._closed_loop_matrix(kmin, Av, Bv, Cv, Ap, Bp, Cp))
    red = np.concatenate([red, np.broadcast_to(hidden, (4, hidden.size))], axis=1)
    for i in range(4):
        d = np.abs(full[i][:, None] - red[i][None, :])
        # every eigenvalue of the full loop has its partner in the reduced set and vice versa
        tol = 1e-6 * np.abs(full[i]).max()
        assert np.max(d.min(axis=1)) < tol and np.max(d.min(axis=0)) < tol
        assert np.max(np.abs(full[i])) == pytest.approx(np.max(np.abs(red[i])), rel=1e-9)
    # a minimal controller is not touched
    kb, hid = pr._minimal_part(cd.kbar)
    assert kb is cd.kbar and hid.size == 0
    assert cd.kmin is cd.kbar and cd.hidden.size == 0


def test_no_reduction_without_a_clear_rank_gap():
    """A mode coupled at 1e-8 is accepted with a component far below HIDDEN_ACCEPT (the next
    Krylov directions would carry its normalisation's rounding): no clear gap, nothing removed.
    A mode coupled at 1e-11 alone is rejected at ~1e-13 <= HIDDEN_REJECT, the others accepted at
    >= 0.3: removed, with the duplicate of Y."""
    kbar, _ = _shared_denominator_controller(coupling=1e-11)
    kmin, hidden = pr._minimal_part(kbar)
    assert kmin[0].shape == (3, 3) and np.sort(hidden.real)[-1] == pytest.approx(0.95)
    assert np.min(np.abs(hidden - 0.7)) < 1e-9
    A, B, C, D = kbar
    n = A.shape[0]
    A2, B2, C2 = np.zeros((n + 1, n + 1)), np.zeros((n + 1, 1)), np.zeros((2, n + 1))
    A2[:n, :n], A2[n, n], B2[:n], B2[n, 0], C2[:, :n], C2[:, n] = A, -0.4, B, 1e-8, C, 1.0
    _, acc, _ = pr._krylov_basis(A2, B2)
    assert acc < pr.HIDDEN_ACCEPT
    kmin, hidden = pr._minimal_part((A2, B2, C2, D))
    assert kmin[0] is A2 and hidden.size == 0


def test_controller_with_an_internal_model_on_a_grid_line():
    """An internal model (poles on the unit circle at a run-out harmonic, as the add-on's): its
    response on that grid line is ~1/eps of its size, not a pole error, so |S| is 0 there to
    rounding and the PES sums stay finite."""
    import control

    cd0 = pr.prepare_controller()
    Ts = cd0.Ts
    f0 = float(cd0.rro_f[0])  # 120 Hz, a line of the grid
    th = 2 * np.pi * f0 * Ts
    A, B, C, D = cd0.kbar
    n = A.shape[0]
    A2 = np.zeros((n + 2, n + 2))
    A2[:n, :n] = A
    A2[n:, n:] = [[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]]
    B2 = np.concatenate([B, [[1e-3], [0.0]]])
    C2 = np.concatenate([C, np.array([[1e-3, 0.0], [0.0, 0.0]])], axis=1)

    class K:
        kbar = control.ss(A2, B2, C2, D, Ts)

    cd = pr.prepare_controller(K())
    j = int(np.flatnonzero(cd.f == f0)[0])
    kv = cd.resp["kvbar"]
    assert np.all(np.isfinite(kv)) and abs(kv[j]) > 1e8 * abs(cd0.resp["kvbar"][j])
    r = pr.evaluate_chunk(0, 2, 2027, cd)
    assert np.all(np.isfinite(r["pole_radius"]))
    assert np.all(np.isfinite(r["pes_3sigma_nm"][r["stable"]]))


class _BumpLoop:
    """A loop of one drive whose |L| sits at ``base`` dB with a Gaussian bump (``height`` dB,
    ``width`` Hz, centre ``f0``) and a constant phase: the bump crosses 0 dB twice between
    sample points when it is narrower than their spacing."""

    def __init__(self, base=-0.3, height=0.6, f0=1000.0, width=2.0, phase_deg=-160.0):
        self.base, self.height, self.f0, self.width, self.phase = base, height, f0, width, phase_deg

    def db(self, f):
        f = np.asarray(f, float)
        hump = 0.05 * np.exp(-(((f - 1003.0) / 10.0) ** 2))  # makes the middle sample a local maximum
        return self.base + hump + self.height * np.exp(-(((f - self.f0) / self.width) ** 2))

    def at(self, drv, f, exact=False):
        f = np.asarray(f, float)
        return 10 ** (self.db(f) / 20) * np.exp(1j * np.radians(self.phase)) * np.ones_like(f)


def _crossings_of(loop, f_samples):
    f_all = np.asarray([f_samples], float)
    lm = pr._log_abs(loop.at(np.zeros(f_all.size, int), f_all[0]))[None, :]
    return pr._missed_crossings(loop, np.array([0]), f_all, lm, pr.LOG_ABS)


@pytest.mark.parametrize("f0,width", [(1000.0, 2.0), (1000.9, 0.3)])
def test_missed_crossing_pair_between_samples_is_found(f0, width):
    """A 0 dB crossing pair between two samples whose values are all below 0 dB (the sign-change
    search sees none): found by the sub-grid (bump 2 Hz wide) or by the golden-section search about
    the best sub-grid point (0.3 Hz, narrower than the sub-grid's 1.6 Hz), each root where the
    bump's formula puts it, and the phase margin of the constant phase."""
    loop = _BumpLoop(f0=f0, width=width)
    samples = [990.0, 1003.0, 1016.0]
    assert np.all(loop.db(samples) < 0)  # the premise: no sign change on the samples
    d, L = _crossings_of(loop, samples)
    assert d.tolist() == [0, 0]
    assert np.abs(np.log(np.abs(L))) == pytest.approx([0, 0], abs=1e-9)
    assert pr._pm_of(L) == pytest.approx([20.0, 20.0], abs=1e-9)


def test_no_crossing_invented_below_0_db():
    """A bump that peaks at -0.15 dB between the samples has no crossing: none returned."""
    d, L = _crossings_of(_BumpLoop(base=-0.75, height=0.6), [990.0, 1003.0, 1016.0])
    assert d.size == 0 and L.size == 0
