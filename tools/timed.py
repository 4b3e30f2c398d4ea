"""Run one stage of `make test` and print a one-line timing for it.

Usage: ``python tools/timed.py LABEL COMMAND [ARGS ...]``; exits with the command's exit code.
"""

import subprocess
import sys
import time

label, cmd = sys.argv[1], sys.argv[2:]
print(f"==> {label}", flush=True)
t0 = time.perf_counter()
rc = subprocess.call(cmd)
dt = time.perf_counter() - t0
status = "ok" if rc == 0 else f"FAILED (exit {rc})"
print(f"[stage] {label:<24} {status:<16} {dt:7.1f} s", flush=True)
sys.exit(rc)
