"""The command ``python -m hddlib yield``: a production lot's yield for a named or stored controller.

The top layer over the lot engine :mod:`hddlib.production` (which it calls) and the capstone
chapter (:mod:`hddlib.experiments.capstone`, whose controllers it designs once and caches):

* :data:`CONTROLLER_NAMES`, :func:`resolve_controller`: ``--controller NAME`` or a controller file
  (``hddlib.controller_store``); a capstone controller is designed once and cached in
  :func:`controller_cache_dir`, keyed by every input that changes it
  (:func:`controller_cache_path`);
* :func:`add_cli`, :func:`cli_main`: the argparse subcommand and its run, streaming the lot into
  ``drives.csv``, ``yield_summary.json`` and ``yield_hist.png`` (:data:`YIELD_FILES`), written
  together at the end.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import production as pr

if TYPE_CHECKING:
    import argparse
    from collections.abc import Callable

    from .controller_store import StoredController
    from .experiments.capstone import ShippedController

__all__ = ["CONTROLLER_NAMES", "controller_cache_dir", "controller_cache_path", "resolve_controller", "add_cli",
           "cli_main", "YIELD_FILES", "CSV_COLUMNS"]


#: Controllers ``python -m hddlib yield --controller NAME`` knows (besides a controller file).
CONTROLLER_NAMES = ("baseline", "data-driven", "data-driven+addon", "nominal-w", "full-width-addon",
                    "data-driven+notch", "data-driven-tight+notch")


def _capstone_controller(name: str) -> ShippedController:
    from .experiments import capstone as cp

    if name == "data-driven":
        return cp.shipped(cp.data_driven_design(), name="data-driven")
    if name == "data-driven+addon":
        return cp.addon().controller
    if name == "full-width-addon":
        return cp.addon("data-driven", cp.addon_bands()[1]).controller
    if name == "data-driven+notch":
        return cp.notched()
    if name == "data-driven-tight+notch":  # the capstone's Section 7: the controller that ships
        return cp.tight_notched(cp.SHIP_S_BOUND_DB)
    nw = cp.nominal_w_design()
    if not hasattr(nw, "controller"):
        raise ValueError(f"the capstone's nominal |WT|<1 design failed ({nw}); no controller 'nominal-w'")
    return cp.shipped(nw, name="nominal + |WT|<1")


def controller_cache_dir() -> Path:
    """Where designed capstone controllers are cached: ``$HDDLIB_CACHE_DIR/controllers`` or
    ``~/.cache/hddlib/controllers``."""
    import os

    root = os.environ.get("HDDLIB_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "hddlib")
    return Path(root) / "controllers"


#: Modules whose module-level constants (upper-case names) are design inputs of the capstone's
#: controllers: the chapter's own choices, the design's stopping rule, the drive family and levels.
_DESIGN_MODULES = ("hddlib.experiments.capstone", "hddlib.datadriven.strategies", "hddlib.datadriven.grids",
                   "hddlib.hardware.levels", "hddlib.hardware.population", "hddlib.hardware.models",
                   "hddlib.hardware.disturbances", "hddlib.hardware.rig")
#: Parts of the package that cannot change a designed controller (output, plotting, the command
#: line, this cache): left out of the source digest so that editing them keeps the cache.
_NOT_DESIGN_SOURCES = ("figures/", "widgets.py", "plotting.py", "reproduce.py", "__main__.py", "yield_cli.py",
                       "_atomic.py", "controller_store.py", "io.py", "strict_json.py")
#: Libraries whose versions change a design's numbers (solvers, linear algebra).
_DESIGN_LIBRARIES = ("numpy", "scipy", "control", "clarabel", "cvxpy", "numba", "slycot")


def _const_text(v: Any) -> str | None:
    """A stable text of a design constant (arrays by their bytes), ``None`` for what is not one."""
    import hashlib

    if isinstance(v, np.ndarray):
        return f"array{v.shape}{v.dtype}:{hashlib.sha256(np.ascontiguousarray(v).tobytes()).hexdigest()}"
    if isinstance(v, (bool, int, float, str, complex, np.generic, type(None))):
        return repr(v)
    if isinstance(v, (tuple, list)):
        items = [_const_text(x) for x in v]
        return None if any(x is None for x in items) else f"{type(v).__name__}({', '.join(items)})"
    if hasattr(v, "__dataclass_fields__") and not isinstance(v, type):
        return repr(v)
    return None


def _design_inputs() -> dict:
    """Every input that changes a capstone controller: the upper-case module constants of
    :data:`_DESIGN_MODULES` (all of them, so that a new one cannot be forgotten; their values
    now, e.g. a notebook's ``hddlib.experiments.capstone.N_LOW = 20``), a digest of the
    package's source (every ``.py`` file but :data:`_NOT_DESIGN_SOURCES`: the design's code) and
    the versions of :data:`_DESIGN_LIBRARIES`."""
    import importlib
    from importlib import metadata

    consts = {}
    for mod in _DESIGN_MODULES:
        m = importlib.import_module(mod)  # imported: its values may have been changed at run time
        for k in sorted(vars(m)):
            if k.isupper() and not k.startswith("__"):
                t = _const_text(getattr(m, k))
                if t is not None:
                    consts[f"{mod}.{k}"] = t
    libs = {}
    for lib in _DESIGN_LIBRARIES:
        try:
            libs[lib] = metadata.version(lib)
        except metadata.PackageNotFoundError:
            libs[lib] = None
    return {"constants": consts, "source": _source_digest(Path(__file__).resolve().parent), "libraries": libs}


def _source_digest(root: Path) -> str:
    """SHA-256 of the package's design code: every ``.py`` file under ``root`` but
    :data:`_NOT_DESIGN_SOURCES`, with its relative path, in sorted order."""
    import hashlib

    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        rel = f.relative_to(root).as_posix()
        if any(rel == x or rel.startswith(x) for x in _NOT_DESIGN_SOURCES):
            continue
        h.update(rel.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def controller_cache_path(name: str) -> Path:
    """The cache file of capstone controller ``name``: keyed by the hddlib version and every
    input that changes the controller (``_design_inputs``: the capstone's and the design's
    module constants, the package's source, the numerical libraries' versions), so a change of
    any of them designs anew instead of reading a stale file."""
    import hashlib

    from . import __version__

    key = hashlib.sha256(json.dumps([__version__, name, _design_inputs()], sort_keys=True).encode()).hexdigest()[:16]
    return controller_cache_dir() / f"{name}-{__version__}-{key}.json"


def resolve_controller(spec: str, design: bool = True,
                       log: Callable[[str], object] | None = None) -> tuple[StoredController | None, str]:
    """The controller named by ``spec``: ``"baseline"`` (the hardware chapter's), a capstone
    controller of :data:`CONTROLLER_NAMES`, or the path of a file written by
    ``hddlib.controller_store.save_controller``. Returns ``(controller, description)``
    (``None`` for the baseline).

    A capstone controller is read from its cache file (:func:`controller_cache_path`); if there
    is none and ``design`` is true it is designed (the capstone chapter's design: minutes), saved
    there and read back; ``log(message)`` is told first. With ``design=False`` a missing cache
    file is a ``ValueError`` naming the way to make it.

    Raises ``ValueError`` for an unknown name that is no file, or a bad controller file."""
    from .controller_store import load_controller, save_controller

    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"--controller must be a name ({', '.join(CONTROLLER_NAMES)}) or a controller file, "
                         f"got {spec!r}")
    spec = spec.strip()
    alias = {"addon": "data-driven+addon", "data-driven + add-on": "data-driven+addon",
             "nominal-W": "nominal-w", "nominal + |WT|<1": "nominal-w", "full-width add-on": "full-width-addon",
             "data-driven + PZT notch": "data-driven+notch", "notch": "data-driven+notch"}
    name = alias.get(spec, spec)
    if name == "baseline":
        return None, "baseline (hardware chapter)"
    if name in CONTROLLER_NAMES:
        path = controller_cache_path(name)
        if not path.is_file():
            if not design:
                raise ValueError(f"controller {name!r} is not cached at {path}; design it once with "
                                 f"hddlib.controller_store.save_controller(hddlib.yield_cli._capstone_controller("
                                 f"{name!r}), {str(path)!r}) or run without --no-design")
            if log is not None:
                log(f"designing the capstone controller {name!r} (the chapter's design, minutes); "
                    f"cached at {path}")
            ctrl = _capstone_controller(name)
            path.parent.mkdir(parents=True, exist_ok=True)
            save_controller(ctrl, path, name=name)
        return load_controller(path), f"{name} (capstone, {path})"
    p = Path(spec)
    if p.is_file():
        c = load_controller(p)
        return c, f"{c.name or p.name} (file {p})"
    raise ValueError(f"--controller {spec!r} is neither a known controller ({', '.join(CONTROLLER_NAMES)}) nor "
                     "a file; write a controller file with hddlib.controller_store.save_controller(ctrl, path)")


def add_cli(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``yield`` subcommand to an argparse subparsers object (used by ``python -m hddlib``)."""
    y = subparsers.add_parser("yield", help="production-lot yield of a controller on Dask")
    y.add_argument("--drives", type=int, required=True,
                   help=f"number of drives in the lot (1 to {pr.MAX_DRIVES:_}; streamed, memory independent of it)")
    y.add_argument("--controller", default="baseline",
                   help=f"a name ({', '.join(CONTROLLER_NAMES)}; capstone ones are designed once and cached) "
                        "or a file of hddlib.controller_store.save_controller (default: baseline)")
    y.add_argument("--no-design", action="store_true",
                   help="refuse to design an uncached capstone controller (minutes) instead of designing it")
    y.add_argument("--audio", action="store_true",
                   help="also evaluate the audio condition (the operating set plus the audio vibration)")
    g = y.add_mutually_exclusive_group()
    # default None, not 2: an explicit --workers (even 2) with --scheduler is refused by the group
    g.add_argument("--workers", type=int, default=None, help="local Dask worker processes (default 2; 0: no Dask)")
    g.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler (tcp://HOST:PORT)")
    y.add_argument("--connect-timeout", type=float, default=pr.CONNECT_TIMEOUT,
                   help=f"seconds to wait for --scheduler (default {pr.CONNECT_TIMEOUT:g})")
    y.add_argument("--chunk", type=int, default=100, help="drives per task (default 100)")
    y.add_argument("--seed", type=int, default=2027, help="seed of the lot (default 2027)")
    y.add_argument("--out", default="yield-out", help="output directory (default: yield-out)")


#: The files ``python -m hddlib yield`` writes into ``--out``.
YIELD_FILES = ("drives.csv", "yield_hist.png", "yield_summary.json")

#: Columns of ``drives.csv`` (``pes_audio_3sigma_nm`` only with ``--audio``).
CSV_COLUMNS = ("index", "stable", "pole_radius", "gm_db", "pm_deg", "s_peak_db", "pes_3sigma_nm")


def _csv_rows(d: dict, spec: pr.YieldSpec, audio: bool) -> str:
    """``drives.csv`` lines of one chunk: numbers to 12 significant digits (``nan``, ``inf`` as
    such), ``failed``: the criteria the drive fails joined by ``+`` (``none`` if it passes)."""
    fl = pr._failing(d, spec)
    cols = list(CSV_COLUMNS) + (["pes_audio_3sigma_nm"] if audio else [])
    lines = []
    for j in range(int(d["index"].size)):
        row = [str(int(d["index"][j])), "1" if d["stable"][j] else "0"]
        row += [f"{float(d[c][j]):.12g}" for c in cols[2:]]
        why = [k for k in pr.CRITERIA if fl[k][j]]
        if audio and not why and not (d["pes_audio_3sigma_nm"][j] <= spec.max_pes_nm):
            why = ["pes_audio"]
        row.append("+".join(why) or "none")
        lines.append(",".join(row))
    return "\n".join(lines) + ("\n" if lines else "")


def cli_main(args: argparse.Namespace) -> int:
    """Run the ``yield`` subcommand; returns the exit code: 2 for bad arguments (checked, with
    ``--out`` and the controller, before any drive is evaluated), 1 when the cluster cannot be
    reached or fails or the outputs cannot be written, 130 on Ctrl-C; one line on stderr for each.

    Streams the lot (:func:`hddlib.production.run_yield` with a ``sink``): each chunk's rows are appended to
    ``drives.csv`` in a hidden staging directory of ``--out`` as the chunk is done (in drive
    order), the summary is accumulated from counts (:class:`hddlib.production.LotTally`), so memory does not grow
    with ``--drives``; ``drives.csv``, ``yield_summary.json`` and ``yield_hist.png`` are moved into
    ``--out`` together at the end (a failure or Ctrl-C leaves the previous files as they were)."""
    import os
    import sys

    from . import _atomic
    from .strict_json import encode_tree

    def fail(msg: str | Exception, code: int = 2) -> int:
        print(f"python -m hddlib yield: error: {msg}", file=sys.stderr)
        return code

    workers, scheduler = getattr(args, "workers", None), getattr(args, "scheduler", None)
    if workers is not None and scheduler is not None:
        return fail("--workers and --scheduler exclude each other: the workers are the scheduler's")
    try:
        scheduler = pr._check_scheduler(scheduler)
        timeout = pr._check_timeout(getattr(args, "connect_timeout", pr.CONNECT_TIMEOUT))
        w = 0 if scheduler is not None else (2 if workers is None else workers)
        n, ch, w, seed = pr._check_run_args(args.drives, args.chunk, w, args.seed, pr.DEFAULT_SPEC,
                                         dask=scheduler is not None or w != 0)
        if not args.out:
            raise ValueError("--out must name a directory, got an empty string")
        out = _atomic.check_out_dir(Path(args.out), YIELD_FILES)
        ctrl, what = resolve_controller(getattr(args, "controller", "baseline") or "baseline",
                                        design=not getattr(args, "no_design", False),
                                        log=lambda m: print(f"python -m hddlib yield: {m}", file=sys.stderr))
    except (ValueError, TypeError) as err:
        return fail(err)
    audio = bool(getattr(args, "audio", False))
    with _atomic.staging_dir(out, "output") as stage:
        csv_path = stage / "drives.csv"
        fh = open(csv_path, "w")
        rows = [0]
        try:
            fh.write(",".join(list(CSV_COLUMNS) + (["pes_audio_3sigma_nm"] if audio else []) + ["failed"]) + "\n")

            def sink(a, b, d):
                fh.write(_csv_rows(d, pr.DEFAULT_SPEC, audio))
                rows[0] += b - a

            prepared = None
            if audio:
                prepared = pr.prepare_controller(ctrl)
                prepared.psd["audio"] = _audio_psd(prepared)
                prepared.meta["audio"] = True
            kw = {"prepared": prepared} if prepared is not None else {}
            res = pr.run_yield(n, controller=ctrl, seed=seed, chunk=ch, workers=w, scheduler=scheduler,
                            progress=True, connect_timeout=timeout, sink=sink, **kw)
            if rows[0] == 0 and res.data is not None:  # a result held in memory: its rows at once
                fh.write(_csv_rows(res.data, res.spec, audio and "pes_audio_3sigma_nm" in res.data))
        except (ValueError, TypeError) as err:
            return fail(err)
        except pr.ClusterError as err:
            return fail(err, 1)
        except KeyboardInterrupt:
            print(f"python -m hddlib yield: interrupted; nothing written to {out}", file=sys.stderr)
            return 130
        except OSError as err:
            return fail(f"could not write drives.csv in {out} ({err}); the previous files, if any, are unchanged", 1)
        finally:
            fh.close()
        from .figures import production as figures

        summ = res.summary()
        summ["controller"] = what
        text = json.dumps(encode_tree(summ), indent=1, allow_nan=False)
        try:
            figures.save_histogram(res, stage / "yield_hist.png")
            (stage / "yield_summary.json").write_text(text)
            with _atomic.defer_sigint():
                for name in YIELD_FILES:
                    os.replace(stage / name, out / name)
        except OSError as err:
            return fail(f"could not write {', '.join(YIELD_FILES)} to {out} ({err}); the previous files, "
                        "if any, are unchanged", 1)
    print(f"{summ['drives']} drives of {what}: yield {summ['yield_pct']:.4g} % (95 % CI "
          f"{summ['ci95_pct'][0]:.4g}-{summ['ci95_pct'][1]:.4g}), {summ['drives_per_second']:.3g} drives/s; "
          f"written to {out}")
    return 0


def _audio_psd(cd: pr.ControllerData) -> np.ndarray:
    """The audio vibration's spectrum (:data:`hddlib.hardware.levels.AUDIO_SIGMAS_NM`) on the PES grid."""
    from .hardware import levels as lv
    from .hardware.disturbances import audio_vibration

    a, b = cd.n_margin, cd.n_margin + cd.n_pes
    return audio_vibration(lv.AUDIO_PEAKS_HZ, lv.AUDIO_SIGMAS_NM).psd(cd.f[a:b])
