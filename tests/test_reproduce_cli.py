"""The `python -m hddlib reproduce` mechanism."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import types

import pytest

from hddlib import reproduce as rp
from hddlib.__main__ import main

FAKE_PART_SLEEP_S = 0.3  # the fake part's own run time: the wall time metrics.json records includes it


def _fake_part(monkeypatch):
    mod = types.ModuleType("hddlib_fake_part")

    def reproduce(out_dir):
        from hddlib.plotting import mag_axes, plot_mag

        time.sleep(FAKE_PART_SLEEP_S)

        fig, ax = mag_axes("fake")
        plot_mag(ax, [1.0, 10.0, 100.0], [1.0, 0.1, 0.01])
        figs = [rp.save_figure(fig, out_dir, "fig01")]
        figs.append(rp.save_table(["a", "b"], [[1, 2.5], [3, 4.25]], out_dir, "table1"))
        return rp.PartResult(figs, {"gain": rp.Metric(2.0, paper=2.5, unit="dB", note="test")})

    mod.reproduce = reproduce
    monkeypatch.setitem(sys.modules, "hddlib_fake_part", mod)
    monkeypatch.setattr(rp, "PARTS", {"fake": "hddlib_fake_part"})
    monkeypatch.setattr(rp, "available_parts", lambda: ["fake"])


def test_unknown_part_exits_nonzero_listing_parts():
    r = subprocess.run([sys.executable, "-m", "hddlib", "reproduce", "nosuchpart"], capture_output=True, text=True)
    assert r.returncode != 0
    for part in rp.PARTS:
        assert part in r.stderr


def test_run_writes_figures_tables_and_metrics(monkeypatch, tmp_path):
    _fake_part(monkeypatch)
    t0 = time.perf_counter()
    res = rp.run(["all"], tmp_path)
    elapsed = time.perf_counter() - t0
    assert (tmp_path / "fake" / "fig01.png").stat().st_size > 1000
    assert (tmp_path / "fake" / "table1.csv").read_text().splitlines()[0] == "a,b"
    assert (tmp_path / "fake" / "table1.png").exists()
    data = json.loads((tmp_path / "metrics.json").read_text())
    assert data == res
    part = data["fake"]
    assert part["figures"] == ["fig01", "table1"]
    # the part's wall time, measured around its reproduce(): at least its own sleep, and not the time
    # of the whole run (which also writes metrics.json), to the recorded two decimals
    assert FAKE_PART_SLEEP_S <= part["seconds"] <= elapsed + 0.01
    assert part["metrics"]["gain"] == {"value": 2.0, "paper": 2.5, "unit": "dB", "note": "test"}
    table = rp.format_metrics(res)
    assert "gain" in table and "2.5" in table
    wall = next(line for line in table.splitlines() if "(wall time)" in line)
    assert wall.startswith("fake") and f"{part['seconds']:.1f}" in wall.split()


def test_run_rejects_unknown_part(monkeypatch, tmp_path):
    _fake_part(monkeypatch)
    with pytest.raises(ValueError, match="unknown part 'kinneyy'"):
        rp.run(["kinneyy"], tmp_path)


def test_main_prints_table(monkeypatch, tmp_path, capsys):
    _fake_part(monkeypatch)
    monkeypatch.setattr("hddlib.__main__.PARTS", rp.PARTS)
    monkeypatch.setattr("hddlib.__main__.available_parts", rp.available_parts)
    assert main(["reproduce", "fake", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "gain" in out and "paper" in out


def test_every_available_part_has_reproduce():
    import importlib

    for part in rp.available_parts():
        mod = importlib.import_module(rp.PARTS[part])
        assert callable(getattr(mod, "reproduce", None)), f"{rp.PARTS[part]} has no reproduce(out_dir)"


def test_parts_in_parallel_processes_give_the_serial_results(monkeypatch, tmp_path):
    """workers=2: each part runs in its own (spawned) process with one BLAS thread; metrics.json is
    what the serial run writes, in the order the parts were asked for."""
    mods = tmp_path / "mods"
    mods.mkdir()
    for name, val in (("a", 1.5), ("b", 2.5)):
        (mods / f"hddlib_fake_{name}.py").write_text(
            "import os\n"
            "from hddlib import reproduce as rp\n"
            "def reproduce(out_dir):\n"
            "    out_dir.mkdir(parents=True, exist_ok=True)\n"
            f"    (out_dir / 'done.txt').write_text('{name}')\n"
            f"    return rp.PartResult([], {{'v': rp.Metric({val}), 'pid': rp.Metric(float(os.getpid())),\n"
            "        'blas1': rp.Metric(float(os.environ.get('OPENBLAS_NUM_THREADS') == '1'))})\n")
    monkeypatch.syspath_prepend(str(mods))
    monkeypatch.setattr(rp, "PARTS", {"a": "hddlib_fake_a", "b": "hddlib_fake_b"})
    monkeypatch.setattr(rp, "available_parts", lambda: ["a", "b"])
    par = rp.run(["b", "a"], tmp_path / "par", workers=2)
    ser = rp.run(["b", "a"], tmp_path / "ser", workers=1)
    assert list(par) == ["b", "a"]
    for p in ("a", "b"):
        assert par[p]["metrics"]["v"] == ser[p]["metrics"]["v"]
        assert par[p]["metrics"]["blas1"]["value"] == 1.0
        assert (tmp_path / "par" / p / "done.txt").read_text() == p
    pids = {par[p]["metrics"]["pid"]["value"] for p in ("a", "b")}
    assert len(pids) == 2 and os.getpid() not in pids
    with pytest.raises(ValueError, match="workers"):
        rp.run(["a"], tmp_path / "x", workers=0)


@pytest.mark.slow
def test_reproduce_a_real_part_end_to_end(tmp_path):
    """The CLI on a real part (the quickest, Chen & Tomizuka): figures and metrics.json written,
    metrics readable (the slow parts are run by `make reproduce`, not here)."""
    r = subprocess.run([sys.executable, "-m", "hddlib", "reproduce", "chen", "--out", str(tmp_path), "--workers", "1"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    res = rp.read_metrics(tmp_path / "metrics.json")
    assert res["chen"]["figures"] and all((tmp_path / "chen" / f"{f}.png").exists() for f in res["chen"]["figures"])
    assert res["chen"]["metrics"]["l_order_minimal"]["value"] >= 1


def test_cli_rejects_zero_workers(tmp_path, capsys):
    assert main(["reproduce", "chen", "--out", str(tmp_path), "--workers", "0"]) == 2
    assert "--workers must be >= 1" in capsys.readouterr().err
    assert not (tmp_path / "metrics.json").exists()
