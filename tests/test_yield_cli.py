"""python -m hddlib yield: controllers by name or file, the per-drive table, strict JSON, streaming."""

import csv
import json
import math
from pathlib import Path

import control
import numpy as np
import pytest

from hddlib import controller_store as cs
from hddlib import production as pr
from hddlib import yield_cli as ycli
from hddlib.__main__ import main


def _no_nan(s):
    raise ValueError(f"not strict JSON: {s}")


def _read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_cli_writes_table_summary_and_histogram(tmp_path, capsys):
    out = tmp_path / "D"
    assert main(["yield", "--drives", "7", "--workers", "0", "--chunk", "3", "--out", str(out)]) == 0
    rows = _read_csv(out / "drives.csv")
    assert [int(r["index"]) for r in rows] == list(range(7))  # drive order, whatever the chunking
    assert set(rows[0]) == set(ycli.CSV_COLUMNS) | {"failed"}
    summ = json.loads((out / "yield_summary.json").read_text(), parse_constant=_no_nan)
    for k in ("yield_pct", "ci95_pct", "n_drives", "drives_per_second", "failures"):
        assert k in summ, k
    assert summ["n_drives"] == 7 and set(summ["failures"]) == set(pr.CRITERIA)
    passed = sum(r["failed"] == "none" for r in rows)
    assert summ["yield_pct"] == pytest.approx(100 * passed / 7)
    lo, hi = pr.wilson_interval(passed, 7)
    assert summ["ci95_pct"] == pytest.approx([100 * lo, 100 * hi])
    # the table is the in-memory run's, drive by drive
    ref = pr.run_yield(7, workers=0, chunk=7)
    for r, j in zip(rows, range(7)):
        assert (r["stable"] == "1") == bool(ref.data["stable"][j])
        for c in ("pole_radius", "gm_db", "pm_deg", "s_peak_db", "pes_3sigma_nm"):
            v, w = float(r[c]), float(ref.data[c][j])
            assert (math.isnan(v) and math.isnan(w)) or v == pytest.approx(w, rel=1e-10, abs=1e-12), c
    assert (out / "yield_hist.png").stat().st_size > 1000
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []
    err = capsys.readouterr()
    assert "yield" in err.out


def test_streamed_result_equals_the_in_memory_summary():
    got = []
    s = pr.run_yield(9, workers=0, chunk=4, sink=lambda a, b, d: got.append((a, b, d["index"].copy())))
    m = pr.run_yield(9, workers=0, chunk=9)
    assert [g[:2] for g in got] == [(0, 4), (4, 8), (8, 9)]
    assert s.data is None and s.tally.n == 9
    a, b = s.summary(), m.summary()
    for k in ("n_drives", "yield_pct", "ci95_pct", "failures", "gm_db_min", "pm_deg_min", "max_pole_radius"):
        assert a[k] == pytest.approx(b[k], rel=1e-9) if isinstance(a[k], float) else a[k] == b[k], k
    with pytest.raises(TypeError, match="sink"):
        pr.run_yield(3, workers=0, sink=5)


def test_controller_file_round_trip_is_bit_for_bit(tmp_path):
    p = cs.save_controller(None, tmp_path / "baseline.json")
    c = cs.load_controller(p)
    assert c.multirate == 2 and c.name == "baseline"
    a = pr.evaluate_chunk(0, 3, 2027, pr.prepare_controller())
    b = pr.evaluate_chunk(0, 3, 2027, pr.prepare_controller(c))
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
    # a composite (kbar) controller, single rate
    Ts = c.Ts
    kb = control.ss([[0.5]], [[1.0]], [[0.2], [0.1]], [[0.3], [0.05]], Ts)
    cls = type("K", (), {"kbar": kb, "design": {"name": "toy"}})
    q = cs.load_controller(cs.save_controller(cls(), tmp_path / "toy.json"))
    assert q.name == "toy" and q.multirate == 1 and q.fm_vcm is None
    assert np.array_equal(q.kbar.C, kb.C) and q.Ts == Ts


@pytest.mark.parametrize("edit, match", [
    (lambda d: d.update(format="other"), "not an hddlib controller file"),
    (lambda d: d.update(version=99), "newer"),
    (lambda d: d.update(Ts=-1.0), "Ts"),
    (lambda d: d["kbar"].update(C=[[1.0]]), "kbar.C must be 2 x"),
    (lambda d: d["kbar"]["A"][0].__setitem__(0, float("inf")), "non-finite|not JSON"),
    (lambda d: d.update(multirate=0), "multirate"),
])
def test_bad_controller_files_are_refused_clearly(tmp_path, edit, match):
    p = cs.save_controller(None, tmp_path / "c.json")
    d = json.loads(p.read_text())
    edit(d)
    p.write_text(json.dumps(d))
    with pytest.raises(ValueError, match=match) as ei:
        cs.load_controller(p)
    assert str(p) in str(ei.value)


def test_unreadable_controller_file_and_unknown_name(tmp_path, capsys):
    with pytest.raises(ValueError, match="cannot be read"):
        cs.load_controller(tmp_path / "missing.json")
    (tmp_path / "junk.json").write_text("{not json")
    with pytest.raises(ValueError, match="not JSON"):
        cs.load_controller(tmp_path / "junk.json")
    out = tmp_path / "o"
    assert main(["yield", "--drives", "3", "--workers", "0", "--controller", "nosuch", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "nosuch" in err and "save_controller" in err and len(err.strip().splitlines()) == 1
    assert not (out / "drives.csv").exists()


def test_capstone_names_read_the_cache_and_refuse_without_design(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("HDDLIB_CACHE_DIR", str(tmp_path / "cache"))
    path = ycli.controller_cache_path("data-driven")
    assert str(tmp_path / "cache") in str(path)
    with pytest.raises(ValueError, match="not cached"):
        ycli.resolve_controller("data-driven", design=False)
    # a cached file (here the baseline written under the name) is used without designing
    path.parent.mkdir(parents=True)
    cs.save_controller(None, path, name="data-driven")
    monkeypatch.setattr(ycli, "_capstone_controller", lambda name: pytest.fail("designed although cached"))
    c, what = ycli.resolve_controller("data-driven")
    assert isinstance(c, cs.StoredController) and "data-driven" in what
    out = tmp_path / "o"
    assert main(["yield", "--drives", "2", "--workers", "0", "--controller", "data-driven", "--no-design",
                 "--out", str(out)]) == 0
    assert "data-driven" in json.loads((out / "yield_summary.json").read_text())["controller"]


def test_audio_column(tmp_path):
    out = tmp_path / "a"
    assert main(["yield", "--drives", "2", "--workers", "0", "--audio", "--out", str(out)]) == 0
    rows = _read_csv(out / "drives.csv")
    assert "pes_audio_3sigma_nm" in rows[0]
    summ = json.loads((out / "yield_summary.json").read_text())
    assert "audio_yield_pct" in summ


def test_cache_key_covers_every_design_input(tmp_path, monkeypatch):
    """A capstone controller's cache file is keyed on every input that changes it: each upper-case
    constant of hddlib.experiments.capstone (among them N_LOW, LOW_TOP_HZ and PZT_NOTCH, which the
    key once missed, so a changed chapter read a stale controller), the design's stopping rule, the
    design code (the chapter's experiments module among it) and nothing that cannot change the
    controller (a figure module)."""
    import shutil

    from hddlib.datadriven import strategies as st
    from hddlib.experiments import capstone as cp

    monkeypatch.setenv("HDDLIB_CACHE_DIR", str(tmp_path / "cache"))
    base = ycli.controller_cache_path("data-driven")
    assert base == ycli.controller_cache_path("data-driven")  # deterministic
    assert base != ycli.controller_cache_path("data-driven+notch")
    changed = {"N_LOW": cp.N_LOW + 1, "LOW_TOP_HZ": cp.LOW_TOP_HZ * 1.5,
               "PZT_NOTCH": (cp.PZT_NOTCH[0] + 100.0,) + tuple(cp.PZT_NOTCH[1:])}
    for k in sorted(vars(cp)):
        v = getattr(cp, k)
        if k.isupper() and k not in changed and isinstance(v, (int, float)) and not isinstance(v, bool):
            changed[k] = v + 1
    assert {"N_LOW", "LOW_TOP_HZ", "PZT_NOTCH", "N_DRIVES", "S_BOUND_DB"} <= set(changed)
    for k, v in changed.items():
        with monkeypatch.context() as m:
            m.setattr(cp, k, v)
            assert ycli.controller_cache_path("data-driven") != base, k
    with monkeypatch.context() as m:
        m.setattr(st, "STOP_RTOL", st.STOP_RTOL * 2)
        assert ycli.controller_cache_path("data-driven") != base
    # the source digest: an edit of the design code changes it, an edit of a figure module not
    pkg = Path(pr.__file__).resolve().parent
    copy = tmp_path / "pkg"
    shutil.copytree(pkg, copy, ignore=shutil.ignore_patterns("__pycache__"))
    d0 = ycli._source_digest(copy)
    assert d0 == ycli._source_digest(pkg)
    for fig in ("capstone.py", "production.py"):
        (copy / "figures" / fig).write_text((copy / "figures" / fig).read_text() + "\n# x\n")
    assert ycli._source_digest(copy) == d0
    (copy / "experiments" / "capstone.py").write_text((copy / "experiments" / "capstone.py").read_text() + "\n# x\n")
    d1 = ycli._source_digest(copy)
    assert d1 != d0
    (copy / "datadriven" / "strategies.py").write_text((copy / "datadriven" / "strategies.py").read_text() + "\n# x\n")
    assert ycli._source_digest(copy) not in (d0, d1)
    assert not (pkg / "capstone.py").exists()  # the chapter lives in hddlib/experiments/ only
