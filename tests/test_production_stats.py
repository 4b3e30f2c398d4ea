"""Yield statistics of hddlib.production: Wilson intervals, McNemar's paired test, strict-JSON summary."""

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.stats import binom, norm

from hddlib import production as pr
from hddlib.reproduce import encode_tree


def _score_interval(k, n, conf=0.95):
    """Independent reference: invert the score test numerically, (p_hat - p)^2 = z^2 p (1 - p)/n."""
    z = norm.ppf(0.5 + conf / 2)
    ph = k / n

    def g(p):
        return (ph - p) ** 2 - z * z * p * (1 - p) / n

    lo = 0.0 if k == 0 else brentq(g, 1e-300, ph - 1e-12, xtol=1e-15)
    hi = 1.0 if k == n else brentq(g, ph + 1e-12, 1.0, xtol=1e-15)
    return lo, hi


def test_wilson_textbook_value_and_score_inversion():
    lo, hi = pr.wilson_interval(81, 263)
    # k = 81, n = 263: the textbook example (Newcombe 1998 style), [0.2553, 0.3662]
    assert lo == pytest.approx(0.2553, abs=6e-5) and hi == pytest.approx(0.3662, abs=6e-5)
    # hand computation: z = 1.959964, centre (81 + z^2/2)/(263 + z^2), half z/(263+z^2) sqrt(81*182/263 + z^2/4)
    z = 1.959963984540054
    c = (81 + z * z / 2) / (263 + z * z)
    h = z / (263 + z * z) * math.sqrt(81 * 182 / 263 + z * z / 4)
    assert (lo, hi) == pytest.approx((c - h, c + h), rel=1e-14)
    for k, n, conf in ((0, 10, 0.95), (10, 10, 0.95), (3, 2000, 0.95), (1735, 2000, 0.95), (7, 50, 0.9)):
        assert pr.wilson_interval(k, n, conf) == pytest.approx(_score_interval(k, n, conf), abs=1e-10)


def test_wilson_coverage_is_near_nominal():
    """Exact coverage of the 95 % interval at p = 0.87, n = 2000 (binomial sum): 0.94-0.96."""
    n, p = 2000, 0.87
    ks = np.arange(n + 1)
    cov = sum(binom.pmf(k, n, p) for k in ks[1600:1900] if pr.wilson_interval(int(k), n)[0] <= p
              <= pr.wilson_interval(int(k), n)[1])
    assert 0.94 <= cov <= 0.96


def test_wilson_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="n must be"):
        pr.wilson_interval(0, 0)
    with pytest.raises(ValueError, match="k must be at most n"):
        pr.wilson_interval(5, 4)
    with pytest.raises(ValueError, match="k must be"):
        pr.wilson_interval(-1, 4)
    with pytest.raises(ValueError, match="conf"):
        pr.wilson_interval(1, 4, conf=1.5)


def _result(stable, gm, pm, s, pes, seed=2027, index=None, audio=None):
    n = len(stable)
    d = {"index": np.arange(n) if index is None else np.asarray(index), "pole_radius": np.full(n, 0.99),
         "stable": np.asarray(stable, bool), "gm_db": np.asarray(gm, float), "pm_deg": np.asarray(pm, float),
         "s_peak_db": np.asarray(s, float), "pes_3sigma_nm": np.asarray(pes, float)}
    if audio is not None:
        d["pes_audio_3sigma_nm"] = np.asarray(audio, float)
    return pr.YieldResult(d, pr.DEFAULT_SPEC, seed, 1.0, 0, 10)


def test_summary_counts_cis_and_strict_json():
    nan = math.nan
    r = _result([True, False, True, True, True], [6, nan, 3, 6, 8], [40, nan, 40, 25, 45],
                [5, nan, 5, 5, 7.5], [5, nan, 5, 5, 5], audio=[9, nan, 9, 9, 12])
    s = r.summary()
    assert s["n_drives"] == 5 and s["yield_pct"] == pytest.approx(20.0)
    assert s["failures"] == {"unstable": 1, "gm": 1, "pm": 1, "s_max": 1, "pes": 0}
    assert s["ci95_pct"] == pytest.approx([100 * x for x in pr.wilson_interval(1, 5)])
    assert s["failure_ci95_pct"]["pes"][0] == 0.0 and s["failure_ci95_pct"]["pes"][1] > 0
    assert s["audio_yield_pct"] == pytest.approx(20.0)
    ci = r.ci95()
    assert isinstance(ci, pr.YieldIntervals)
    assert ci.pass_fraction == pr.wilson_interval(1, 5) and ci.audio_pass_fraction == pr.wilson_interval(1, 5)
    assert set(ci.failures) == set(pr.CRITERIA) and ci.failures["unstable"] == pr.wilson_interval(1, 5)
    assert _result([True], [6], [40], [5], [5]).ci95().audio_pass_fraction is None
    text = json.dumps(encode_tree(s), allow_nan=False)
    assert "NaN" not in text and json.loads(text)["yield_pct"] == pytest.approx(20.0)


def test_s_max_criterion_default_and_check():
    assert pr.DEFAULT_SPEC.max_s_db == 6.0
    with pytest.raises(ValueError, match="max_s_db"):
        pr.YieldSpec(max_s_db=0.0)
    with pytest.raises(TypeError, match="max_s_db"):
        pr.YieldSpec(max_s_db=float("nan"))


def test_paired_comparison_mcnemar_exact():
    rng = np.random.default_rng(5)
    n = 400
    pa = rng.random(n) < 0.85
    pb = pa.copy()
    flip = rng.choice(n, 40, replace=False)
    pb[flip[:30]] = False   # a passes, b fails (if a passed)
    pb[flip[30:]] = True
    ones = np.ones(n)

    def res(p, seed=2027):
        return _result(np.ones(n, bool), np.where(p, 6, 1), 40 * ones, 5 * ones, 5 * ones, seed=seed)

    ra, rb = res(pa), res(pb)
    c = pr.paired_comparison(ra, rb)
    assert isinstance(c, pr.PairedComparison) and c.n_drives == n
    a_only, b_only = int(np.sum(pa & ~pb)), int(np.sum(~pa & pb))
    assert (c.a_only, c.b_only) == (a_only, b_only)
    assert c.both + c.neither + a_only + b_only == n
    assert (c.yield_a_pct, c.yield_b_pct) == (100 * np.mean(pa), 100 * np.mean(pb))
    assert c.difference_pct == pytest.approx(c.yield_a_pct - c.yield_b_pct, rel=1e-12)
    # exact two-sided binomial p by hand: 2 * P(X <= min) for X ~ Bin(m, 1/2), capped at 1
    m = a_only + b_only
    ref = min(1.0, 2 * binom.cdf(min(a_only, b_only), m, 0.5))
    assert c.p_value == pytest.approx(ref, rel=1e-12)
    assert pr.paired_comparison(ra, ra).p_value == 1.0
    with pytest.raises(ValueError, match="same drives"):
        pr.paired_comparison(ra, res(pb, seed=1))
    shifted = _result(np.ones(n, bool), 6 * ones, 40 * ones, 5 * ones, 5 * ones, index=np.arange(1, n + 1))
    with pytest.raises(ValueError, match="same drives"):
        pr.paired_comparison(ra, shifted)
    with pytest.raises(ValueError, match="audio"):
        pr.paired_comparison(ra, rb, audio=True)
    with pytest.raises(TypeError, match="res_b"):
        pr.paired_comparison(ra, None)


def test_streamed_tally_matches_the_in_memory_summary():
    rng = np.random.default_rng(1)
    n = 300
    st = rng.random(n) > 0.05
    d = {"index": np.arange(n), "pole_radius": rng.uniform(0.9, 1.1, n), "stable": st,
         "gm_db": np.where(st, rng.normal(6, 2, n), np.nan), "pm_deg": np.where(st, rng.normal(40, 8, n), np.nan),
         "s_peak_db": np.where(st, rng.normal(5, 1, n), np.nan),
         "pes_3sigma_nm": np.where(st, rng.normal(9, 1.5, n), np.nan)}
    full = pr.YieldResult(d, pr.DEFAULT_SPEC, 2027, 1.0, 0, 50).summary()
    t = pr.LotTally(pr.DEFAULT_SPEC)
    for a in range(0, n, 37):
        t.add({k: v[a:a + 37] for k, v in d.items()})
    streamed = pr.YieldResult(None, pr.DEFAULT_SPEC, 2027, 1.0, 0, 37, tally=t).summary()
    for k in ("n_drives", "yield_pct", "ci95_pct", "failures", "failure_ci95_pct", "knife_edge",
              "gm_db_min", "pm_deg_min", "max_pole_radius"):
        assert streamed[k] == full[k], k
    assert [r["index"] for r in streamed["worst_drives"]] == [r["index"] for r in full["worst_drives"]]
    # a streamed percentile is the upper edge of the 0.1 nm bin holding the order statistic
    v = np.sort(d["pes_3sigma_nm"][st])
    for q, key in ((50, "median"), (99, "p99")):
        x = v[int(np.ceil(q / 100 * v.size)) - 1]
        assert x <= streamed["pes_3sigma_nm"][key] <= x + 0.1 + 1e-12, key
    with pytest.raises(ValueError, match="streamed"):
        pr.YieldResult(None, pr.DEFAULT_SPEC, 2027, 1.0, 0, 37, tally=t).passed()
