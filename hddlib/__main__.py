"""Command line: ``python -m hddlib reproduce [PART ...] [--out DIR]``, or ``hddlib reproduce ...``
(the console script that ``pip install`` puts beside the interpreter).

Bad arguments (an unknown part, ``--out`` naming a file or an unwritable place, an existing
malformed ``DIR/metrics.json``) end the program with exit status 2 and one line on stderr,
before any part runs.

A part that fails is reported in one line (``part 'NAME' failed: reason``) after the others have
been written; ``DIR/metrics.json`` lists it under ``"failed"`` (with the traceback) and the exit
status is 1. Ctrl-C ends the program with status 130 and one line naming the parts written and
those left as the previous run wrote them. ``python -m hddlib yield`` is described in
:mod:`hddlib.production`.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .reproduce import PARTS, PartsFailed, available_parts, check_out_dir, format_metrics, read_metrics, run


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (exit status 2, as argparse's own)."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def _prog() -> str:
    """How the user called the program: ``hddlib`` (the console script) or ``python -m hddlib``."""
    return "hddlib" if Path(sys.argv[0]).name == "hddlib" else "python -m hddlib"


def _fail(msg: str) -> int:
    print(f"{_prog()}: error: {msg}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    ap = _Parser(prog=_prog(), description="hddlib: reproduce the book's figures")
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    rp = sub.add_parser("reproduce", help="regenerate figures and metrics.json for book parts")
    rp.add_argument("parts", nargs="*", default=["all"],
                    help=f"parts to reproduce: {', '.join(PARTS)} or all (default: all)")
    rp.add_argument("--out", default="figures-out", help="output directory (default: figures-out)")
    rp.add_argument("--workers", type=int, default=None,
                    help="parts run at a time, each in its own process (default: the number of cores, "
                         "at most 2); 1 runs them one after the other, for timing metrics on quiet cores")
    from .yield_cli import add_cli as _add_yield
    from .yield_cli import cli_main as _yield_main

    _add_yield(sub)
    args = ap.parse_args(argv)
    if args.cmd == "yield":
        import matplotlib

        matplotlib.use("Agg")  # the histogram is written to a file (hddlib.figures.production)
        return _yield_main(args)
    parts = list(dict.fromkeys(args.parts or ["all"]))
    bad = [p for p in parts if p != "all" and p not in PARTS]
    if bad:
        return _fail(f"unknown part(s): {', '.join(bad)}; choose from: {', '.join(list(PARTS) + ['all'])}")
    avail = available_parts()
    missing = [p for p in parts if p != "all" and p not in avail]
    if missing:
        return _fail(f"part(s) not available yet: {', '.join(missing)}; available: {', '.join(avail)}")
    if "all" in parts:
        parts = ["all"]
    if not args.out:
        return _fail("--out must name a directory, got an empty string")
    out = Path(args.out)
    try:
        check_out_dir(out)
        read_metrics(out / "metrics.json")
    except ValueError as exc:
        return _fail(str(exc))
    workers = args.workers if args.workers is not None else max(1, min(2, os.cpu_count() or 1))
    if workers < 1:
        return _fail(f"--workers must be >= 1, got {workers}")
    import matplotlib

    matplotlib.use("Agg")
    try:
        results = run(parts, out, workers=workers)
    except ValueError as exc:
        return _fail(str(exc))
    except PartsFailed as exc:
        if exc.results:
            print(format_metrics(exc.results))
        for p, reason in exc.failed.items():
            print(f"{_prog()}: error: part {p!r} failed: {reason}", file=sys.stderr)
        print(f"\n{len(exc.results)} part(s) written to {args.out} ({', '.join(exc.results) or 'none'}); "
              f"failed: {', '.join(exc.failed)} (reasons and tracebacks under \"failed\" in metrics.json)")
        return 1
    except KeyboardInterrupt as exc:
        done, pending = getattr(exc, "completed", []), getattr(exc, "pending", [])
        print(f"{_prog()}: interrupted; written to {args.out}: {', '.join(map(repr, done)) or 'no part'}; "
              f"not written (previous figures and metrics.json entries kept): "
              f"{', '.join(map(repr, pending)) or 'none'}", file=sys.stderr)
        return 130
    print(format_metrics(results))
    print(f"\nfigures and metrics.json written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
