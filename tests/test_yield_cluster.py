"""A real Dask cluster over TCP: `dask scheduler` and two `dask worker` processes (not a LocalCluster).

The lot evaluated through the scheduler must give the same summary (and the same per-drive arrays)
as the run in this process (workers=0), and so must ``python -m hddlib yield --scheduler``.
Every process started here is stopped in a ``finally``, by its own handle.
"""

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hddlib import production as pr
from hddlib.__main__ import main
from hddlib.reproduce import encode_tree

DASK = Path(sys.executable).with_name("dask")

pytestmark = pytest.mark.skipif(not DASK.exists(), reason="the dask command-line tool is not installed")


def _free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _stop(procs) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=10)


_SAME = ("n_drives", "yield_pct", "ci95_pct", "failures", "failure_ci95_pct", "knife_edge", "gm_db_min",
         "pm_deg_min", "max_pole_radius", "worst_drives", "pes_3sigma_nm", "seed", "spec")


@pytest.mark.slow
def test_scheduler_and_two_workers_over_tcp_give_the_in_process_summary(tmp_path):
    t0 = time.perf_counter()
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONUNBUFFERED="1")
    logs = [open(tmp_path / f"{k}.log", "w") for k in ("scheduler", "w1", "w2")]
    procs = []
    try:
        procs.append(subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                       "--no-dashboard"], stdout=logs[0], stderr=subprocess.STDOUT, env=env))
        for lg in logs[1:]:
            procs.append(subprocess.Popen([str(DASK), "worker", addr, "--nthreads", "1", "--no-nanny",
                                           "--no-dashboard", "--host", "127.0.0.1"],
                                          stdout=lg, stderr=subprocess.STDOUT, env=env))
        from dask.distributed import Client

        deadline = time.time() + 60
        while True:  # the scheduler takes a moment to listen
            try:
                with Client(addr, timeout=5) as c:
                    c.wait_for_workers(2, timeout=max(5, deadline - time.time()))
                    assert len(c.scheduler_info()["workers"]) == 2
                break
            except OSError:
                if time.time() > deadline:
                    raise
                time.sleep(0.5)
        n = 8
        remote = pr.run_yield(n, scheduler=addr, chunk=4, connect_timeout=20)
        local = pr.run_yield(n, workers=0, chunk=4)
        for k in local.data:
            assert np.array_equal(remote.data[k], local.data[k], equal_nan=True), k
        a, b = remote.summary(), local.summary()
        for k in _SAME:  # as strict JSON (nan == nan there)
            assert json.dumps(encode_tree(a[k])) == json.dumps(encode_tree(b[k])), k
        assert a["workers"] == addr
        out = tmp_path / "out"
        assert main(["yield", "--drives", str(n), "--chunk", "5", "--scheduler", addr, "--connect-timeout", "20",
                     "--out", str(out)]) == 0
        summ = json.loads((out / "yield_summary.json").read_text())
        assert summ["yield_pct"] == b["yield_pct"] and summ["failures"] == b["failures"]
        assert summ["ci95_pct"] == b["ci95_pct"] and summ["n_drives"] == n
    finally:
        _stop(procs)
        for lg in logs:
            lg.close()
    assert all(p.poll() is not None for p in procs)
    print(f"cluster test: {time.perf_counter() - t0:.1f} s")
