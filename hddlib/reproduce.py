"""Regenerate the book's figures and metrics from the command line.

``python -m hddlib reproduce [PART ...] [--out DIR]`` calls ``reproduce(out_dir)`` of each part's
figure module (``hddlib.figures.<part>``). That function draws every figure of the part with the
same code the book uses, saves it with :func:`save_figure` / :func:`save_table`, and returns a
:class:`PartResult`. This module writes ``DIR/metrics.json`` and prints the metrics, the paper's
value beside ours.

Faults (issue 25): each part draws into a hidden temporary directory of ``DIR`` and replaces
``DIR/PART`` only once it is complete, and ``metrics.json`` is updated for that part right then,
merged under a lock (``DIR/.metrics.json.lock``) with whatever another run wrote meanwhile. So two
runs into one ``DIR`` keep both runs' parts; a failing part is recorded under ``"failed"`` while the
others are written; and an interrupted run (Ctrl-C) leaves every part either complete and new or
as the previous run left it, with ``metrics.json`` describing what is on disk.
"""

from __future__ import annotations

import csv
import importlib
import importlib.util
import json
import shutil
import tempfile
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import _atomic
from .config import blas_threads_env
from .strict_json import decode_number, encode_number, encode_tree

if TYPE_CHECKING:
    from typing import TypedDict

    from matplotlib.figure import Figure

    class MetricRecord(TypedDict):
        """One metric of a part in ``metrics.json`` (numbers decoded)."""

        value: float | None
        paper: float | None
        unit: str
        note: str

    class PartRecord(TypedDict):
        """One part in ``metrics.json`` (numbers decoded): what :func:`run` and :func:`read_metrics` return."""

        figures: list[str]
        seconds: float | None
        metrics: dict[str, MetricRecord]

    class FailedRecord(TypedDict):
        """One entry of the ``"failed"`` object of ``metrics.json`` (:func:`read_failed`)."""

        reason: str
        traceback: str | None

__all__ = ["PARTS", "Metric", "PartResult", "available_parts", "save_figure", "save_table", "run", "format_metrics",
           "encode_number", "decode_number", "encode_tree", "read_metrics", "read_failed", "check_parts",
           "check_out_dir", "one_blas_thread_env", "PartsFailed", "RunInterrupted"]

#: The book's parts, in book order, and the module that reproduces each.
PARTS: dict[str, str] = {
    "hardware": "hddlib.figures.hardware",
    "kinney": "hddlib.figures.kinney",
    "bagherieh": "hddlib.figures.bagherieh",
    "chen": "hddlib.figures.chen",
    "capstone": "hddlib.figures.capstone",
}


@dataclass
class Metric:
    """One reproduced number: ours, the paper's, its unit and a note (one entry of ``metrics.json``).

    Attributes
    ----------
    value : float
        Our number (``None`` is written as ``null``; ``inf``/``nan`` as the strings ``"inf"``,
        ``"-inf"``, ``"nan"``, as ``encode_number`` does).
    paper : float or None
        The paper's number, ``None`` if the paper prints none.
    unit : str
        Unit of both numbers (e.g. ``"dB"``, ``"nm"``, ``"s"``); ``""`` if dimensionless.
    note : str
        What the number is or how it compares, in plain words (may be empty).
    """

    value: float
    paper: float | None = None
    unit: str = ""
    note: str = ""

    def to_json(self) -> dict[str, float | str | None]:
        return {
            "value": encode_number(self.value),
            "paper": encode_number(self.paper),
            "unit": self.unit,
            "note": self.note,
        }


@dataclass
class PartResult:
    """What a part's ``reproduce(out_dir)`` returns: the figure ids it wrote and its metrics.

    Attributes
    ----------
    figures : list of str
        Ids of the figures and tables the part wrote into ``out_dir`` (``<id>.png``, tables also
        ``<id>.csv``), as ``save_figure`` / ``save_table`` return them.
    metrics : dict
        Metric name -> ``Metric``: the part's reproduced numbers, written to ``metrics.json``.
    """

    figures: list[str] = field(default_factory=list)
    metrics: dict[str, Metric] = field(default_factory=dict)


def available_parts() -> list[str]:
    """Parts whose figure module exists in this installation, in book order."""
    return [p for p, mod in PARTS.items() if importlib.util.find_spec(mod) is not None]


def save_figure(fig: Figure, out_dir: Path, fig_id: str) -> str:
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


def format_metrics(results: dict[str, PartRecord]) -> str:
    """A plain-text table of every metric: part, name, ours, paper, unit."""
    lines = [f"{'part':<10} {'metric':<42} {'ours':>12} {'paper':>12}  unit"]
    for part, res in results.items():
        for name, m in res["metrics"].items():
            ours = "n/a" if m["value"] is None else f"{m['value']:.4g}"
            paper = "-" if m["paper"] is None else f"{m['paper']:.4g}"
            lines.append(f"{part:<10} {name:<42} {ours:>12} {paper:>12}  {m['unit']}")
        lines.append(f"{part:<10} {'(wall time)':<42} {res['seconds']:>12.1f} {'-':>12}  s")
    return "\n".join(lines)


#: The key of ``metrics.json`` that lists the parts whose last run failed (not a part name).
FAILED_KEY = "failed"


def read_metrics(path: Path) -> dict[str, PartRecord]:
    """Read a ``metrics.json`` written by :func:`run`, with non-finite values decoded.

    Returns ``{}`` if the file does not exist. Raises ``ValueError`` naming the file and the
    problem when it is not valid JSON or not ``{part: {"figures": [...], "seconds": s,
    "metrics": {name: {"value", "paper", "unit", "note"}}}}`` (plus, optionally,
    ``"failed": {part: {"reason": str, ...}}``, which :func:`read_failed` returns; it is not part of
    this function's result).
    """
    return _read_metrics_file(Path(path))[0]


def read_failed(path: Path) -> dict[str, FailedRecord]:
    """The ``"failed"`` entry of a ``metrics.json``: part -> ``{"reason": one line, "traceback":
    text or None}`` for each part whose last run failed (its previous results, if any, are still in
    the file and on disk). ``{}`` if there is none or no file; ``ValueError`` as :func:`read_metrics`."""
    return _read_metrics_file(Path(path))[1]


def _read_metrics_file(path: Path) -> tuple[dict[str, PartRecord], dict[str, FailedRecord]]:
    if not path.exists():
        return {}, {}
    bad = f"existing {path} is malformed"
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{bad} ({exc}); delete or fix it, or choose another --out") from None
    except OSError as exc:
        raise ValueError(f"cannot read {path}: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{bad}: top level must be an object of parts, got {type(data).__name__}")
    out: dict[str, PartRecord] = {}
    failed: dict[str, FailedRecord] = {}
    try:
        for part, res in data.items():
            if part == FAILED_KEY:
                if not isinstance(res, dict) or not all(isinstance(v, dict) and isinstance(v.get("reason"), str)
                                                        for v in res.values()):
                    raise ValueError(f"{FAILED_KEY!r} must be an object part -> {{'reason': text}}")
                failed = {p: {"reason": v["reason"], "traceback": v.get("traceback")} for p, v in res.items()}
                continue
            if not isinstance(res, dict) or not {"figures", "seconds", "metrics"} <= set(res):
                raise ValueError(f"part {part!r} must have 'figures', 'seconds' and 'metrics'")
            if not isinstance(res["figures"], list) or not all(isinstance(x, str) for x in res["figures"]):
                raise ValueError(f"{part}.figures must be a list of figure ids")
            if not isinstance(res["metrics"], dict):
                raise ValueError(f"{part}.metrics must be an object")
            mets: dict[str, MetricRecord] = {}
            for name, m in res["metrics"].items():
                if not isinstance(m, dict) or not {"value", "paper", "unit", "note"} <= set(m):
                    raise ValueError(f"{part}.metrics.{name} must have value, paper, unit and note")
                mets[name] = {"value": decode_number(m["value"], f"{part}.metrics.{name}.value"),
                              "paper": decode_number(m["paper"], f"{part}.metrics.{name}.paper"),
                              "unit": str(m["unit"]), "note": str(m["note"])}
            out[part] = {"figures": list(res["figures"]),
                         "seconds": decode_number(res["seconds"], f"{part}.seconds"),
                         "metrics": mets}
    except ValueError as exc:
        raise ValueError(f"{bad}: {exc}; delete or fix it, or choose another --out") from None
    return out, failed


def _encode_results(results: dict[str, PartRecord]) -> dict[str, dict[str, Any]]:
    return {p: {"figures": r["figures"], "seconds": encode_number(r["seconds"]),
                "metrics": {k: dict(m, value=encode_number(m["value"]), paper=encode_number(m["paper"]))
                            for k, m in r["metrics"].items()}}
            for p, r in results.items()}


def check_parts(parts: Sequence[str] | None) -> list[str]:
    """The parts to run: every available part for ``[]``/``["all"]``, else the named ones in the
    order given (duplicates dropped). ``ValueError`` for an unknown or unavailable name, also
    when it comes with ``all``."""
    parts = list(parts or ["all"])
    if any(not isinstance(p, str) for p in parts):
        raise ValueError(f"parts must be names (strings), got {parts!r}")
    bad = [p for p in parts if p != "all" and p not in PARTS]
    if bad:
        raise ValueError(f"unknown part {', '.join(map(repr, bad))}; choose from {', '.join(list(PARTS) + ['all'])}")
    avail = available_parts()
    missing = [p for p in parts if p != "all" and p not in avail]
    if missing:
        raise ValueError(f"part(s) {', '.join(map(repr, missing))} not available in this installation; "
                         f"available: {', '.join(avail)}")
    if "all" in parts:
        return avail
    return list(dict.fromkeys(parts))


def check_out_dir(out: Path) -> Path:
    """Make sure ``out`` is, or can be created as, a writable directory (it is created, and a
    probe file written and removed) whose ``metrics.json`` (and its lock file
    ``.metrics.json.lock``) is absent or a file, and that does not lie inside a part's directory
    (or a part's hidden staging directory) of an earlier run: the next run there replaces that
    directory as a whole, with what this run wrote inside. ``ValueError`` naming the path
    otherwise."""
    out = Path(out)
    probe = out.resolve()
    for child, parent in zip([probe, *probe.parents], probe.parents):
        name = child.name
        if (parent / "metrics.json").is_file() and (name in PARTS or any(name.startswith(f".{p}.partial-")
                                                                         for p in PARTS)):
            raise ValueError(f"--out {out} lies inside {child}, the directory of part {name.split('.partial-')[0]!r} "
                             f"of the earlier run in {parent} (its metrics.json): the next run there replaces that "
                             "directory as a whole; choose a directory outside it")
    return _atomic.check_out_dir(out, ["metrics.json", ".metrics.json.lock"])


class PartsFailed(RuntimeError):
    """Raised by :func:`run` after every part has run, when some failed: ``results`` holds the
    parts that succeeded (written, and in ``metrics.json``), ``failed`` part -> one-line reason
    (recorded under ``"failed"`` in ``metrics.json``)."""

    def __init__(self, results: dict[str, PartRecord], failed: dict[str, str]):
        self.results, self.failed = results, failed
        super().__init__("part(s) failed: " + "; ".join(f"{p}: {r}" for p, r in failed.items()))


class RunInterrupted(KeyboardInterrupt):
    """The ``KeyboardInterrupt`` :func:`run` raises when interrupted: ``completed``, the parts
    written (new figures, ``metrics.json`` updated), ``pending``, the parts not written (their
    previous figures and ``metrics.json`` entries, if any, kept as they were)."""

    def __init__(self, completed: list[str], pending: list[str]):
        self.completed, self.pending = completed, pending
        super().__init__(f"interrupted; completed: {completed}, not written: {pending}")


def _one_line(text: str, limit: int = 600) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _reason(exc: BaseException) -> str:
    return _one_line(f"{type(exc).__name__}: {exc}")


def _target_problem(target: Path) -> str | None:
    """Why ``target`` cannot become a part's directory, or ``None``."""
    if target.is_symlink():
        return f"{target} is a symbolic link; the part's directory is replaced as a whole, remove the link"
    if target.exists() and not target.is_dir():
        return f"{target} exists and is not a directory; move it away (the part's figures go there)"
    return None


class _Writer:
    """Commits each finished (or failed) part of one :func:`run` to ``out``: the part's directory
    swapped in and ``metrics.json`` re-read, updated and replaced, all under the lock."""

    def __init__(self, out: Path):
        self.out, self.mpath = out, out / "metrics.json"
        self.lock = out / ".metrics.json.lock"
        self.done: dict[str, PartRecord] = {}
        self.failed: dict[str, str] = {}

    def _update(self, change) -> None:
        results, failed = _read_metrics_file(self.mpath)
        change(results, failed)
        payload = _encode_results(results)
        if failed:
            payload[FAILED_KEY] = {p: {k: v for k, v in f.items() if v is not None} for p, f in failed.items()}
        _atomic.atomic_write_text(self.mpath, json.dumps(payload, indent=2, allow_nan=False) + "\n")

    def finish(self, p: str, stage: Path, get) -> None:
        """``get()`` -> ``(part, result, seconds)`` of part ``p`` drawn into ``stage``: committed, or
        the exception it raises (any but ``KeyboardInterrupt``) recorded as the part's failure."""
        try:
            _, res, sec = get()
            self.success(p, stage, res, sec)
        except Exception as exc:
            self.failure(p, _reason(exc), exc)

    def success(self, p: str, stage: Path, res: PartResult, sec: float) -> None:
        entry: PartRecord = {
            "figures": list(res.figures),
            "seconds": round(sec, 2),
            "metrics": {k: {"value": None if m.value is None else float(m.value),
                            "paper": None if m.paper is None else float(m.paper),
                            "unit": m.unit, "note": m.note} for k, m in res.metrics.items()},
        }
        _encode_results({p: entry})  # a bad metric fails here, before anything is moved
        with _atomic.defer_sigint(), _atomic.locked(self.lock):
            problem = _target_problem(self.out / p)
            if problem is None:
                _atomic.replace_dir(stage, self.out / p)

                def change(results, failed):
                    results[p] = entry
                    failed.pop(p, None)

                self._update(change)
                self.done[p] = entry
                return
        self.failure(p, problem)

    def failure(self, p: str, reason: str, exc: BaseException | None = None) -> None:
        tb = None if exc is None else "".join(traceback.format_exception(exc))
        with _atomic.defer_sigint(), _atomic.locked(self.lock):
            self._update(lambda results, failed: failed.__setitem__(p, {"reason": reason, "traceback": tb}))
        self.failed[p] = reason


def _stop_pool(ex) -> None:
    """Terminate the worker processes of a ProcessPoolExecutor (on Ctrl-C: do not wait for them)."""
    stop = getattr(ex, "terminate_workers", None)  # Python >= 3.14
    if stop is not None:
        stop()
        return
    for proc in list((getattr(ex, "_processes", None) or {}).values()):
        proc.terminate()


#: Rough wall time of each part on one core of a 2-core machine (s): the order parts are started in
#: when they run in parallel (longest first, so both lanes end together).
_PART_COST = {"bagherieh": 300, "capstone": 180, "kinney": 40, "hardware": 20, "chen": 15}
#: Alias of :func:`hddlib.config.blas_threads_env`, the one place of the BLAS thread setting: sets
#: ``OPENBLAS_NUM_THREADS`` etc. to ``hddlib.config.defaults["blas_threads"]`` (one thread) while the
#: block runs, for the worker processes spawned inside it, then restores them. Kept under this name
#: for the figure modules.
one_blas_thread_env = blas_threads_env


def _run_part(p: str, module: str, target: Path) -> tuple[str, PartResult, float]:
    """Part ``p`` (figure module ``module``) drawn into ``target``, in this process:
    ``(part, result, seconds)``."""
    import matplotlib

    matplotlib.use("Agg")
    mod = importlib.import_module(module)
    t0 = time.perf_counter()
    res: PartResult = mod.reproduce(Path(target))
    return p, res, time.perf_counter() - t0


def run(parts: Sequence[str], out: Path, workers: int = 1) -> dict[str, PartRecord]:
    """Reproduce ``parts`` (or every available part for ``["all"]``) into ``out``.

    Writes ``out/PART/<id>.png`` (and ``.csv`` for tables) and ``out/metrics.json`` (non-finite
    values as the strings ``"inf"``, ``"-inf"``, ``"nan"``; read it back with
    :func:`read_metrics`); returns the metrics dictionary (numbers decoded).

    Each part draws into a hidden temporary directory of ``out`` that replaces ``out/PART`` when
    the part has finished; ``metrics.json`` is then updated for that part, under a lock, keeping
    what other runs wrote there. The parts of other runs, and those not asked for, are kept.

    ``workers > 1`` runs that many parts at a time, each in its own process (longest first; the
    data-driven part also computes its designs in two processes), with one BLAS thread each as in
    the notebooks, so every number is the one a serial run gives; only the timing metrics see the
    shared cores. ``workers=1`` runs the parts here, one after the other.

    Raises
    ------
    ValueError
        Before any part runs: an unknown or unavailable part, an ``out`` that is not a writable
        directory, an existing ``out/metrics.json`` that is malformed, or ``workers < 1``.
    PartsFailed
        After all parts have run, if some failed (an exception, or ``out/PART`` is a file): the
        others are written and in ``metrics.json``, the failed ones under its ``"failed"`` key
        with the reason and traceback; a failed part's previous directory and entry are kept.
    RunInterrupted
        (a ``KeyboardInterrupt``) on Ctrl-C: the parts finished so far are written, the others
        are as the previous run left them, and ``metrics.json`` says so.
    """
    parts = check_parts(parts)
    out = check_out_dir(Path(out))
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    read_metrics(out / "metrics.json")  # malformed: refused before any part runs
    w = _Writer(out)
    stages: dict[str, Path] = {}
    try:
        for p in parts:
            problem = _target_problem(out / p)
            if problem is not None:
                w.failure(p, problem)
            else:
                stages[p] = Path(tempfile.mkdtemp(prefix=f".{p}.partial-", dir=out))
        todo = [p for p in parts if p in stages]
        if workers == 1 or len(todo) <= 1:
            for p in todo:
                w.finish(p, stages[p], lambda p=p: _run_part(p, PARTS[p], stages[p]))
        else:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor, as_completed

            order = sorted(todo, key=lambda p: -_PART_COST.get(p, 60))
            with blas_threads_env():
                ex = ProcessPoolExecutor(min(workers, len(order)), mp_context=mp.get_context("spawn"))
                try:
                    futs = {ex.submit(_run_part, p, PARTS[p], stages[p]): p for p in order}
                    for f in as_completed(futs):
                        w.finish(futs[f], stages[futs[f]], f.result)
                except BaseException:
                    _stop_pool(ex)
                    raise
                finally:
                    ex.shutdown(wait=True, cancel_futures=True)
    except KeyboardInterrupt:
        raise RunInterrupted([p for p in parts if p in w.done],
                             [p for p in parts if p not in w.done and p not in w.failed]) from None
    finally:
        for d in stages.values():
            shutil.rmtree(d, ignore_errors=True)
    if w.failed:
        raise PartsFailed({p: w.done[p] for p in parts if p in w.done}, dict(w.failed))
    return {p: w.done[p] for p in parts}
