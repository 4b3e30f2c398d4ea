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
        assert r["stable"][i] == d["stable"]
        assert r["pole_radius"][i] == pytest.approx(d["pole_radius"], rel=1e-6)
        assert r["gm_db"][i] == pytest.approx(d["gm_db"], abs=1e-3)
        assert r["pm_deg"][i] == pytest.approx(d["pm_deg"], abs=1e-2)
        assert r["s_peak_db"][i] == pytest.approx(d["s_peak_db"], abs=1e-3)
        assert r["pes_3sigma_nm"][i] == pytest.approx(d["pes_3sigma_nm"], rel=1e-3)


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
    fig = r.fig_histogram()
    assert "GM = inf" in fig.axes[1].get_xlabel()
