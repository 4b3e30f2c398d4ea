"""Issue 25: after a fault the command line keeps what was done and says what went wrong in one
line; bad arguments are refused before any work; a cluster that is not there, or goes away, gives
one clear error instead of a hang or a traceback.

Every test is fast: the parts and the yield run are monkeypatched (no real figure or drive is
computed), and the Dask tests use fakes or an unused local port with a short timeout."""

from __future__ import annotations

import atexit
import contextlib
import io
import json
import math
import multiprocessing
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import textwrap
import time
import types
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hddlib import production as pr
from hddlib import reproduce as rp
from hddlib.__main__ import main

# ---------------------------------------------------------------------------------------------
# fake parts (in this process)
# ---------------------------------------------------------------------------------------------
BEHAVE: dict = {}


def _writer(name, tag, value, figs=("fig1", "fig2"), then=None):
    """A part's reproduce(out_dir): writes one text file per figure id, then ``then()`` if given."""

    def reproduce(out_dir):
        out_dir.mkdir(parents=True, exist_ok=True)
        for i, f in enumerate(figs):
            (out_dir / f"{f}.png").write_text(f"{name}-{tag}")
            if then is not None and i == 0:
                then()
        return rp.PartResult(list(figs), {"v": rp.Metric(value, paper=1.0, unit="u", note=tag)})

    return reproduce


def _behave_parts(fake_parts, names=("a", "b")):
    """The ``fake_parts`` fixture (conftest.py) with each part's reproduce ``BEHAVE[name]``, an "old"
    writer until a test replaces it."""
    fake_parts(names, make=lambda n: lambda out_dir: BEHAVE[n](out_dir))
    BEHAVE.clear()
    for n in names:
        BEHAVE[n] = _writer(n, "old", 1.0)


def _call(argv):
    """main(argv) -> exit code; any exception (also KeyboardInterrupt) is returned, not raised."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code
    except BaseException as exc:  # noqa: BLE001 - the tests assert there is none
        return exc


def _error_lines(err):
    return [ln for ln in err.splitlines() if "error" in ln or "interrupted" in ln]


def _leftovers(out: Path):
    return sorted(p.name for p in out.iterdir() if p.name.startswith(".") and not p.name.endswith(".lock"))


# ---------------------------------------------------------------------------------------------
# reproduce: lost or misleading output
# ---------------------------------------------------------------------------------------------
_DRIVER = textwrap.dedent("""
    import sys, time, types
    from pathlib import Path
    from hddlib import reproduce as rp
    import hddlib.__main__ as m

    part, out, sync = sys.argv[1], sys.argv[2], Path(sys.argv[3])
    other = "b" if part == "a" else "a"

    def reproduce(out_dir):
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "fig1.png").write_text(part)
        (sync / (part + ".started")).touch()
        t0 = time.time()  # both runs are inside their part (metrics.json read) before either ends
        while not (sync / (other + ".started")).exists() and time.time() - t0 < 60:
            time.sleep(0.02)
        return rp.PartResult(["fig1"], {"v": rp.Metric(1.0 if part == "a" else 2.0)})

    mod = types.ModuleType("hddlib_fault_" + part)
    mod.reproduce = reproduce
    sys.modules[mod.__name__] = mod
    parts = {"a": "hddlib_fault_a", "b": "hddlib_fault_b"}
    rp.PARTS = m.PARTS = parts
    rp.available_parts = m.available_parts = lambda: list(parts)
    sys.exit(m.main(["reproduce", part, "--out", out, "--workers", "1"]))
""")


def test_two_concurrent_runs_into_one_out_keep_both_parts(tmp_path):
    """Two `reproduce` processes into one --out at the same time: metrics.json has both parts."""
    driver = tmp_path / "driver.py"
    driver.write_text(_DRIVER)
    out, sync = tmp_path / "out", tmp_path / "sync"
    sync.mkdir()
    procs = [subprocess.Popen([sys.executable, str(driver), p, str(out), str(sync)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for p in ("a", "b")]
    res = [p.communicate(timeout=120) + (p.returncode,) for p in procs]
    for _, err, rc in res:
        assert rc == 0, err[-2000:]
    data = rp.read_metrics(out / "metrics.json")
    assert set(data) == {"a", "b"}
    assert data["a"]["metrics"]["v"]["value"] == 1.0 and data["b"]["metrics"]["v"]["value"] == 2.0
    assert (out / "a" / "fig1.png").read_text() == "a" and (out / "b" / "fig1.png").read_text() == "b"
    assert _leftovers(out) == []


def test_interleaved_runs_merge_metrics(fake_parts, tmp_path):
    """The same race in one process: while run 1 is inside part a, run 2 does part b; run 1's
    metrics.json write keeps b (it is merged under the lock, not overwritten from a stale read)."""
    _behave_parts(fake_parts)
    BEHAVE["a"] = _writer("a", "r1", 1.0, then=lambda: rp.run(["b"], tmp_path))
    rp.run(["a"], tmp_path)
    data = rp.read_metrics(tmp_path / "metrics.json")
    assert set(data) == {"a", "b"}


@pytest.mark.parametrize("how", ["file in the way", "part raises"])
def test_failed_part_is_one_line_and_the_others_are_kept(fake_parts, tmp_path, capsys, how):
    _behave_parts(fake_parts)
    if how == "file in the way":
        (tmp_path / "a").write_text("not a part directory")
    else:
        def boom(out_dir):
            out_dir.mkdir(parents=True, exist_ok=True)
            raise RuntimeError("boom in part a")
        BEHAVE["a"] = boom
    rc = _call(["reproduce", "a", "b", "--out", str(tmp_path), "--workers", "1"])
    err = capsys.readouterr().err
    assert rc == 1, rc
    lines = _error_lines(err)
    assert len(lines) == 1 and "'a'" in lines[0], err
    assert ("not a directory" if how == "file in the way" else "boom in part a") in lines[0]
    assert "Traceback" not in err
    assert (tmp_path / "b" / "fig1.png").read_text() == "b-old"
    raw = json.loads((tmp_path / "metrics.json").read_text())
    assert raw["b"]["metrics"]["v"]["value"] == 1.0 and "a" not in raw
    assert "reason" in raw["failed"]["a"]
    assert set(rp.read_metrics(tmp_path / "metrics.json")) == {"b"}
    assert set(rp.read_failed(tmp_path / "metrics.json")) == {"a"}
    if how == "file in the way":
        assert (tmp_path / "a").read_text() == "not a part directory"
    assert _leftovers(tmp_path) == []
    # the part done again, successfully: it leaves the "failed" list
    if how == "file in the way":
        (tmp_path / "a").unlink()
    else:
        BEHAVE["a"] = _writer("a", "old", 1.0)
    assert _call(["reproduce", "a", "--out", str(tmp_path), "--workers", "1"]) == 0
    raw = json.loads((tmp_path / "metrics.json").read_text())
    assert set(raw) == {"a", "b"}


def test_failed_part_in_a_worker_process_keeps_the_others(monkeypatch, tmp_path):
    """The same with the parts in two spawned processes (workers=2)."""
    mods = tmp_path / "mods"
    mods.mkdir()
    (mods / "hddlib_fault_pa.py").write_text(
        "def reproduce(out_dir):\n    raise RuntimeError('boom in pa')\n")
    (mods / "hddlib_fault_pb.py").write_text(
        "from hddlib import reproduce as rp\n"
        "def reproduce(out_dir):\n"
        "    out_dir.mkdir(parents=True, exist_ok=True)\n"
        "    (out_dir / 'done.txt').write_text('pb')\n"
        "    return rp.PartResult([], {'v': rp.Metric(3.0)})\n")
    monkeypatch.syspath_prepend(str(mods))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(mods), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setattr(rp, "PARTS", {"pa": "hddlib_fault_pa", "pb": "hddlib_fault_pb"})
    monkeypatch.setattr(rp, "available_parts", lambda: ["pa", "pb"])
    out = tmp_path / "out"
    with pytest.raises(rp.PartsFailed, match="pa") as ei:
        rp.run(["pa", "pb"], out, workers=2)
    assert set(ei.value.failed) == {"pa"} and "boom in pa" in ei.value.failed["pa"]
    assert set(ei.value.results) == {"pb"}
    assert (out / "pb" / "done.txt").read_text() == "pb"
    assert set(rp.read_metrics(out / "metrics.json")) == {"pb"}
    assert set(rp.read_failed(out / "metrics.json")) == {"pa"}
    assert _leftovers(out) == []


def test_interrupt_keeps_the_previous_complete_part(fake_parts, tmp_path, capsys):
    """Ctrl-C in part b of a second run: a (done) is new on disk and in metrics.json; b is the
    previous run's, file for file, and so is its metrics.json entry; no partial directory."""
    _behave_parts(fake_parts)
    assert _call(["reproduce", "a", "b", "--out", str(tmp_path), "--workers", "1"]) == 0
    BEHAVE["a"] = _writer("a", "new", 2.0)

    def ctrl_c():
        raise KeyboardInterrupt

    BEHAVE["b"] = _writer("b", "new", 2.0, figs=("fig1", "fig3"), then=ctrl_c)
    capsys.readouterr()
    rc = _call(["reproduce", "a", "b", "--out", str(tmp_path), "--workers", "1"])
    err = capsys.readouterr().err
    assert rc == 130, rc
    assert len(_error_lines(err)) == 1 and "'b'" in err and "Traceback" not in err, err
    assert (tmp_path / "a" / "fig1.png").read_text() == "a-new"
    assert sorted(p.name for p in (tmp_path / "b").iterdir()) == ["fig1.png", "fig2.png"]
    assert (tmp_path / "b" / "fig1.png").read_text() == "b-old"
    data = rp.read_metrics(tmp_path / "metrics.json")
    assert data["a"]["metrics"]["v"]["value"] == 2.0 and data["b"]["metrics"]["v"]["value"] == 1.0
    assert _leftovers(tmp_path) == []
    # the library call raises a KeyboardInterrupt naming what was done
    with pytest.raises(KeyboardInterrupt) as ei:
        rp.run(["a", "b"], tmp_path)
    assert ei.value.completed == ["a"] and ei.value.pending == ["b"]


# ---------------------------------------------------------------------------------------------
# yield: output checked first, written together, strict JSON
# ---------------------------------------------------------------------------------------------
RAN: list = []


def _fake_result(n=3):
    nan, inf = math.nan, math.inf
    data = {"index": np.arange(n), "pole_radius": np.array([0.9, 1.2, 0.95][:n]),
            "stable": np.array([True, False, True][:n]), "gm_db": np.array([6.0, nan, inf][:n]),
            "pm_deg": np.array([40.0, nan, 35.0][:n]), "s_peak_db": np.array([5.0, nan, 6.0][:n]),
            "pes_3sigma_nm": np.array([5.0, nan, 7.0][:n])}
    return pr.YieldResult(data, pr.DEFAULT_SPEC, 2027, 0.5, 0, 100, {"controller": "fake"})


def _fake_run_yield(monkeypatch, result=None):
    RAN.clear()

    def run_yield(n, **kw):
        RAN.append((n, kw))
        return result if result is not None else _fake_result()

    monkeypatch.setattr(pr, "run_yield", run_yield)


def _no_nan(s):
    raise ValueError(f"not strict JSON: {s}")


def test_yield_out_checked_before_any_work(monkeypatch, tmp_path, capsys):
    _fake_run_yield(monkeypatch)
    out = tmp_path / "y"
    out.mkdir()
    (out / "yield_hist.png").write_bytes(b"old")
    (out / "yield_summary.json").mkdir()
    assert _call(["yield", "--drives", "3", "--workers", "0", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(_error_lines(err)) == 1 and "yield_summary.json" in err, err
    assert RAN == [] and (out / "yield_hist.png").read_bytes() == b"old"
    afile = tmp_path / "afile"
    afile.write_text("x")
    for bad in (afile, afile / "sub"):
        assert _call(["yield", "--drives", "3", "--workers", "0", "--out", str(bad)]) == 2
        assert len(_error_lines(capsys.readouterr().err)) == 1
    assert RAN == []


class _HalfWrittenFigure:
    def savefig(self, path, **kw):
        Path(path).write_bytes(b"partial")
        raise OSError(28, "No space left on device")


@pytest.mark.parametrize("how", ["summary fails", "png write fails halfway"])
def test_yield_files_are_replaced_together(monkeypatch, tmp_path, capsys, how):
    """A failure while the outputs are made or written leaves the previous pair as it was (no new
    or half-written PNG beside an old JSON), and no temporary files."""
    _fake_run_yield(monkeypatch)
    (tmp_path / "yield_hist.png").write_bytes(b"old")
    (tmp_path / "yield_summary.json").write_text('{"old": true}')
    if how == "summary fails":
        def broken(self, n_worst=5):
            raise RuntimeError("summary failed")

        monkeypatch.setattr(pr.YieldResult, "summary", broken)
        with pytest.raises(RuntimeError, match="summary failed"):
            main(["yield", "--drives", "3", "--workers", "0", "--out", str(tmp_path)])
    else:
        from hddlib.figures import production as figures

        monkeypatch.setattr(figures, "plot_histogram", lambda lot_result: _HalfWrittenFigure())
        assert _call(["yield", "--drives", "3", "--workers", "0", "--out", str(tmp_path)]) == 1
        err = capsys.readouterr().err
        assert len(err.splitlines()) == 1 and "No space left" in err, err
    assert (tmp_path / "yield_hist.png").read_bytes() == b"old"
    assert json.loads((tmp_path / "yield_summary.json").read_text()) == {"old": True}
    assert _leftovers(tmp_path) == []


def test_yield_summary_is_strict_json(monkeypatch, tmp_path):
    _fake_run_yield(monkeypatch)
    assert _call(["yield", "--drives", "3", "--workers", "0", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "yield_summary.json").read_text()
    summ = json.loads(text, parse_constant=_no_nan)
    rows = {r["index"]: r for r in summ["worst_drives"]}
    assert rows[1]["gm_db"] == "nan" and rows[1]["stable"] is False  # the metrics.json convention
    assert rows[2]["gm_db"] == "inf"
    assert rp.decode_number(rows[2]["gm_db"]) == math.inf
    assert summ["drives"] == 3 and summ["pass_fraction"] == pytest.approx(2 / 3)
    assert (tmp_path / "yield_hist.png").stat().st_size > 1000
    assert _leftovers(tmp_path) == []


# ---------------------------------------------------------------------------------------------
# yield: hangs and unclear errors
# ---------------------------------------------------------------------------------------------
class _Sentinel(Exception):
    pass


def _no_work(monkeypatch):
    """prepare_controller (7 s) and the cluster must not be reached."""
    def stop(*a, **k):
        raise _Sentinel("work started")

    monkeypatch.setattr(pr, "prepare_controller", stop)
    import dask.distributed as dd

    monkeypatch.setattr(dd, "LocalCluster", stop)
    monkeypatch.setattr(dd, "Client", stop)


def test_absurd_drive_counts_refused_up_front(monkeypatch, tmp_path, capsys):
    _no_work(monkeypatch)
    with pytest.raises(ValueError, match="at most"):
        pr.run_yield(100_000_000, workers=0)
    with pytest.raises(ValueError, match="chunk"):
        pr.run_yield(1_000_000, chunk=1, workers=2)  # a million Dask tasks
    _fake_run_yield(monkeypatch)
    assert _call(["yield", "--drives", "100000000", "--workers", "0", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert len(_error_lines(err)) == 1 and "at most" in err, err
    assert RAN == []


def _free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_unreachable_scheduler_is_one_clear_line_soon(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(pr, "prepare_controller", lambda c=None: types.SimpleNamespace(meta={}))
    addr = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.perf_counter()
    with pytest.raises(pr.ClusterError) as ei:
        pr.run_yield(4, scheduler=addr, connect_timeout=1)
    assert time.perf_counter() - t0 < 10
    msg = str(ei.value)
    assert addr in msg and "dask scheduler" in msg and "dask worker" in msg and "\n" not in msg
    import inspect

    assert inspect.signature(pr.run_yield).parameters["connect_timeout"].default == 10
    t0 = time.perf_counter()
    rc = _call(["yield", "--drives", "4", "--scheduler", addr, "--connect-timeout", "1", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 1 and time.perf_counter() - t0 < 10
    assert len(err.splitlines()) == 1 and addr in err, err
    assert not (tmp_path / "yield_summary.json").exists()


class _FakeClient:
    """A Dask client whose gather fails as when every worker has died."""

    error: BaseException = RuntimeError

    def __init__(self, *a, **k):
        pass

    def scatter(self, x, broadcast=False):
        return x

    def submit(self, *a, **k):
        return object()

    def gather(self, futs):
        raise self.error

    def close(self):
        pass


def _killed():
    from distributed import KilledWorker

    return KilledWorker("evaluate_chunk-1", types.SimpleNamespace(address="tcp://127.0.0.1:1"), 3)


def _cancelled():
    from distributed.client import FutureCancelledError

    return FutureCancelledError("evaluate_chunk-1", "scheduler-connection-lost")


@pytest.mark.parametrize("make_error", [_cancelled, _killed], ids=["cancelled", "killed"])
def test_lost_workers_are_one_clear_error(monkeypatch, tmp_path, capsys, make_error):
    import dask.distributed as dd

    monkeypatch.setattr(pr, "prepare_controller", lambda c=None: types.SimpleNamespace(meta={}))
    client = type("C", (_FakeClient,), {"error": make_error()})
    monkeypatch.setattr(dd, "Client", client)
    monkeypatch.setattr(dd, "LocalCluster", lambda *a, **k: types.SimpleNamespace(close=lambda: None))
    monkeypatch.setattr(dd, "progress", lambda *a, **k: None)
    with pytest.raises(pr.ClusterError, match="workers") as ei:
        pr.run_yield(4, workers=2, chunk=2, progress=False)
    assert "\n" not in str(ei.value)
    rc = _call(["yield", "--drives", "4", "--chunk", "2", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.splitlines()) == 1 and "workers" in err, err


def test_run_yield_in_a_spawned_bootstrap_import_explains_the_guard(monkeypatch):
    """Called while a spawned process imports the main script (a script without the
    ``if __name__ == "__main__":`` guard): one clear error, and no cluster started."""
    _no_work(monkeypatch)
    monkeypatch.setattr(multiprocessing.current_process(), "_inheriting", True, raising=False)
    with pytest.raises(pr.BootstrapError, match="__name__") as ei:
        pr.run_yield(4, workers=2)
    assert "\n" not in str(ei.value)
    # workers=0 starts no process: allowed there
    monkeypatch.setattr(pr, "_run_chunks", lambda *a, **k: (_ for _ in ()).throw(_Sentinel("ran")))
    monkeypatch.setattr(pr, "prepare_controller", lambda c=None: types.SimpleNamespace(meta={}))
    with pytest.raises(_Sentinel):
        pr.run_yield(4, workers=0)


def test_docstring_example_has_the_main_guard():
    for doc in (pr.__doc__, pr.run_yield.__doc__):
        assert 'if __name__ == "__main__":' in doc


_UNGUARDED = textwrap.dedent("""
    import multiprocessing as mp
    from hddlib import production as pr
    # the bootstrap check of run_yield, seen from a real spawned child that re-imports this script
    # (no Dask: a plain spawn Process is what Dask's nanny starts)
    pr._check_not_bootstrapping("run_yield")
    p = mp.get_context("spawn").Process(target=print, args=("child ran",))
    p.start()
    p.join()
    print("parent exit", p.exitcode)
""")


def test_unguarded_script_in_a_real_spawned_child(tmp_path):
    script = tmp_path / "unguarded.py"
    script.write_text(_UNGUARDED)
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert "parent exit 1" in r.stdout, (r.stdout, r.stderr)
    assert "child ran" not in r.stdout
    assert 'if __name__ == "__main__":' in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_explicit_workers_with_scheduler_is_an_error(monkeypatch, tmp_path, capsys):
    _fake_run_yield(monkeypatch)
    for w in ("2", "0", "3"):
        rc = _call(["yield", "--drives", "4", "--workers", w, "--scheduler", "tcp://127.0.0.1:1",
                    "--out", str(tmp_path)])
        err = capsys.readouterr().err
        assert rc == 2 and len(_error_lines(err)) == 1 and "--scheduler" in err and "--workers" in err, err
    assert RAN == []


# ---------------------------------------------------------------------------------------------
# property: any argv gives a clean exit 2 with one line, or reaches the work with valid arguments
# ---------------------------------------------------------------------------------------------
class _Reached(Exception):
    pass


_TMP = Path(tempfile.mkdtemp(prefix="hddlib-argv-"))
atexit.register(shutil.rmtree, _TMP, True)
(_TMP / "afile").write_text("x")
(_TMP / "jsondir" / "yield_summary.json").mkdir(parents=True, exist_ok=True)
_OUTS = [str(_TMP / "ok"), str(_TMP / "afile"), str(_TMP / "afile" / "sub"), str(_TMP / "jsondir"), ""]
_TOKENS = (["reproduce", "yield", "all", "nosuchpart", "--out", "--workers", "--drives", "--chunk", "--seed",
            "--scheduler", "--connect-timeout", "--bogus", "-h", "-1", "0", "1", "2", "3", "100", "100000000",
            "1" + "0" * 25, "1.5", "abc", "nan", "inf", "1e3", "tcp://127.0.0.1:1", "--", "="]
           + list(rp.PARTS) + _OUTS)


def _check_reached_reproduce(parts, out, workers=1):
    assert Path(out).is_dir() and workers >= 1
    assert not (Path(out) / "metrics.json").is_dir()
    raise _Reached


def _check_reached_yield(argv):
    def run_yield(n, seed=2027, chunk=100, workers=2, scheduler=None, progress=None, **kw):
        assert 1 <= n <= getattr(pr, "MAX_DRIVES", 10**7)
        assert chunk >= 1 and seed >= 0 and workers >= 0
        assert not ("--workers" in argv and scheduler is not None), "explicit --workers with --scheduler"
        i = len(argv) - 1 - argv[::-1].index("--out")  # argparse keeps the last --out
        out = Path(argv[i + 1])
        assert out.is_dir() and not (out / "yield_summary.json").is_dir() and not (out / "yield_hist.png").is_dir()
        raise _Reached

    return run_yield


_VALUES = {"--out": _OUTS, "--workers": ["0", "1", "2", "3", "-1", "abc"],
           "--drives": ["1", "3", "0", "-2", "100000000", "1" + "0" * 25, "1e3", "abc"],
           "--chunk": ["1", "2", "100", "0", "-5", "x"], "--seed": ["0", "2027", "-1", "1.5"],
           "--scheduler": ["tcp://127.0.0.1:1", ""], "--connect-timeout": ["1", "0.5", "0", "-1", "nan", "inf", "a"],
           "--bogus": ["1"]}
# an argv item: an option with a value (so that well-formed commands are common), or a lone token
_ITEM = st.one_of(st.sampled_from(sorted(_VALUES)).flatmap(
    lambda o: st.sampled_from(_VALUES[o]).map(lambda v: [o, v])), st.sampled_from(_TOKENS).map(lambda t: [t]))


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_ITEM, max_size=6), st.sampled_from(["reproduce", "yield", "frobnicate"]))
def test_any_argv_gives_a_clean_error_or_valid_work(items, sub):
    """``main(argv)`` on random argument lists: a one-line error with exit status 2 (argparse's
    or a checked ValueError), or the work reached with valid arguments (the work is mocked)."""
    argv = [sub] + [t for item in items for t in item]
    if sub == "yield" and "--out" not in argv:
        argv += ["--out", str(_TMP / "ok")]  # not the default ./yield-out of the cwd
    if sub == "reproduce" and "--out" not in argv:
        argv += ["--out", str(_TMP / "ok")]
    out, err = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        # a lone "--out" token takes the next token ("chen", "1.5", ...) as a relative directory:
        # run in a scratch cwd, never the repository's
        (_TMP / "cwd").mkdir(exist_ok=True)
        mp.chdir(_TMP / "cwd")
        mp.setattr("hddlib.__main__.run", _check_reached_reproduce)
        mp.setattr(pr, "run_yield", _check_reached_yield(argv))
        try:
            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code
        except _Reached:
            return
    if rc == 0:
        assert {"-h", "--help"} & set(argv) and "usage" in out.getvalue()
        return
    assert rc == 2, (argv, rc, err.getvalue())
    lines = err.getvalue().splitlines()
    assert len(lines) == 1 and "error" in lines[0] and "Traceback" not in err.getvalue(), (argv, err.getvalue())
