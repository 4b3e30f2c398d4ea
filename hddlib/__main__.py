"""Command line: ``python -m hddlib reproduce [PART ...] [--out DIR]``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .reproduce import PARTS, available_parts, format_metrics, run


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hddlib", description="hddlib: reproduce the book's figures")
    sub = ap.add_subparsers(dest="cmd", required=True)
    rp = sub.add_parser("reproduce", help="regenerate figures and metrics.json for book parts")
    rp.add_argument("parts", nargs="*", default=["all"],
                    help=f"parts to reproduce: {', '.join(PARTS)} or all (default: all)")
    rp.add_argument("--out", default="figures-out", help="output directory (default: figures-out)")
    args = ap.parse_args(argv)
    parts = args.parts or ["all"]
    if "all" in parts and len(parts) > 1:
        parts = ["all"]
    bad = [p for p in parts if p != "all" and p not in PARTS]
    if bad:
        print(f"unknown part(s): {', '.join(bad)}; choose from: {', '.join(list(PARTS) + ['all'])}",
              file=sys.stderr)
        return 2
    missing = [p for p in parts if p != "all" and p not in available_parts()]
    if missing:
        print(f"part(s) not available yet: {', '.join(missing)}; available: {', '.join(available_parts())}",
              file=sys.stderr)
        return 2
    import matplotlib

    matplotlib.use("Agg")
    results = run(parts, Path(args.out))
    print(format_metrics(results))
    print(f"\nfigures and metrics.json written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
