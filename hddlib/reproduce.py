"""Regenerate the book's figures and metrics from the command line.

``python -m hddlib reproduce [PART ...] [--out DIR]`` calls ``reproduce(out_dir)`` of each part's
figure module (``hddlib.figures.<part>``). That function draws every figure of the part with the
same code the book uses, saves it with :func:`save_figure` / :func:`save_table`, and returns a
:class:`PartResult`. This module writes ``DIR/metrics.json`` and prints the metrics, the paper's
value beside ours.
"""

from __future__ import annotations

import csv
import importlib
import importlib.util
import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["PARTS", "Metric", "PartResult", "available_parts", "save_figure", "save_table", "run", "format_metrics"]

#: The book's parts, in book order, and the module that reproduces each.
PARTS: dict[str, str] = {
    "hardware": "hddlib.figures.hardware",
    "kinney": "hddlib.figures.kinney",
    "bagherieh": "hddlib.figures.bagherieh",
    "chen": "hddlib.figures.chen",
}


@dataclass
class Metric:
    """One reproduced number: ours, the paper's (``None`` if the paper prints none), unit, note."""

    value: float
    paper: float | None = None
    unit: str = ""
    note: str = ""

    def to_json(self) -> dict[str, Any]:
        v = float(self.value)
        return {
            "value": v if math.isfinite(v) else None,
            "paper": None if self.paper is None else float(self.paper),
            "unit": self.unit,
            "note": self.note,
        }


@dataclass
class PartResult:
    """What a part's ``reproduce(out_dir)`` returns: the figure ids it wrote and its metrics."""

    figures: list[str] = field(default_factory=list)
    metrics: dict[str, Metric] = field(default_factory=dict)


def available_parts() -> list[str]:
    """Parts whose figure module exists in this installation, in book order."""
    return [p for p, mod in PARTS.items() if importlib.util.find_spec(mod) is not None]


def save_figure(fig: Any, out_dir: Path, fig_id: str) -> str:
    """Save a matplotlib figure as ``out_dir/<fig_id>.png``, close it, and return ``fig_id``."""
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_dir / f"{fig_id}.png")
    plt.close(fig)
    return fig_id


def save_table(header: Sequence[str], rows: Sequence[Sequence[Any]], out_dir: Path, table_id: str,
               title: str | None = None) -> str:
    """Save a table as ``out_dir/<table_id>.csv`` and as a rendered ``.png``; return ``table_id``."""
    import matplotlib.pyplot as plt

    from .plotting import use_style

    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / f"{table_id}.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    use_style()
    fig, ax = plt.subplots(figsize=(1.6 + 1.3 * len(header), 0.6 + 0.32 * (len(rows) + 1)))
    ax.axis("off")
    cells = [[f"{c:.4g}" if isinstance(c, float) else str(c) for c in r] for r in rows]
    tab = ax.table(cellText=cells, colLabels=list(header), loc="center")
    tab.auto_set_font_size(False)
    tab.set_fontsize(8)
    if title:
        ax.set_title(title)
    fig.savefig(out_dir / f"{table_id}.png")
    plt.close(fig)
    return table_id


def format_metrics(results: dict[str, dict[str, Any]]) -> str:
    """A plain-text table of every metric: part, name, ours, paper, unit."""
    lines = [f"{'part':<10} {'metric':<42} {'ours':>12} {'paper':>12}  unit"]
    for part, res in results.items():
        for name, m in res["metrics"].items():
            ours = "n/a" if m["value"] is None else f"{m['value']:.4g}"
            paper = "-" if m["paper"] is None else f"{m['paper']:.4g}"
            lines.append(f"{part:<10} {name:<42} {ours:>12} {paper:>12}  {m['unit']}")
        lines.append(f"{part:<10} {'(wall time)':<42} {res['seconds']:>12.1f} {'-':>12}  s")
    return "\n".join(lines)


def run(parts: Sequence[str], out: Path) -> dict[str, dict[str, Any]]:
    """Reproduce ``parts`` (or every available part for ``["all"]``) into ``out``.

    Writes ``out/PART/<id>.png`` (and ``.csv`` for tables) and ``out/metrics.json``; returns the
    metrics dictionary. Raises ``ValueError`` for an unknown or unavailable part.
    """
    avail = available_parts()
    if not parts or list(parts) == ["all"]:
        parts = avail
    for p in parts:
        if p not in PARTS:
            raise ValueError(f"unknown part {p!r}; choose from {', '.join(list(PARTS) + ['all'])}")
        if p not in avail:
            raise ValueError(f"part {p!r} is not available in this installation; available: {', '.join(avail)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, dict[str, Any]] = {}
    mpath = out / "metrics.json"
    if mpath.exists():  # keep the parts not regenerated this time
        try:
            results = json.loads(mpath.read_text())
        except json.JSONDecodeError:
            results = {}
    for p in parts:
        mod = importlib.import_module(PARTS[p])
        t0 = time.perf_counter()
        res: PartResult = mod.reproduce(out / p)
        results[p] = {
            "figures": list(res.figures),
            "seconds": round(time.perf_counter() - t0, 2),
            "metrics": {k: m.to_json() for k, m in res.metrics.items()},
        }
    mpath.write_text(json.dumps(results, indent=2) + "\n")
    return {p: results[p] for p in parts}
