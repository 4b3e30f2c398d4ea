"""The package's layers (issue 28): core below experiments below figures below the notebooks and
``hddlib.reproduce``.

* ``hddlib/figures/*.py`` draw results: they import no solver, no model and no design module
  (``FORBIDDEN_IN_FIGURES``); they take the results of ``hddlib.experiments``.
* ``hddlib/experiments/*.py`` import no figure module.
* The core (every other module but the command line: ``__main__``, ``reproduce``, ``yield_cli``;
  and ``plotting``, ``widgets``) imports neither experiments nor figures, nor matplotlib.
* The hardware layer (models, rig, disturbances, servo loop) imports no algorithm of the papers.

Imports are read from the source (module level and inside functions), so a lazy import counts.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "hddlib"

#: What a drawing module must not import: solvers, and hddlib's model, design and solver layers.
FORBIDDEN_IN_FIGURES = ("cvxpy", "clarabel", "scipy.optimize", "scipy.signal", "scipy.linalg", "control",
                        "hddlib.overbound", "hddlib.datadriven", "hddlib.hardware", "hddlib.lti", "hddlib.youla",
                        "hddlib.reduction", "hddlib.production", "hddlib._solvers")
#: The algorithms of the papers, which the hardware layer (the simulated drive) must not need.
ALGORITHMS = ("hddlib.overbound", "hddlib.datadriven", "hddlib.youla", "hddlib.production", "hddlib.experiments",
              "hddlib.figures")
#: Modules above the experiments (they may use any layer).
TOP = {"hddlib/__main__.py", "hddlib/reproduce.py", "hddlib/yield_cli.py", "hddlib/plotting.py", "hddlib/widgets.py"}


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imported_modules(source: str, module: str, is_package: bool = False) -> set[str]:
    """Absolute names of every module ``source`` (the module ``module``) imports, relative imports
    resolved; ``from m import name`` counts ``m`` and ``m.name`` (the name may be a submodule)."""
    package = module if is_package else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            found.add(mod)
            found.update(f"{mod}.{a.name}" for a in node.names)
    return found


def imports_of(path: Path) -> set[str]:
    return imported_modules(path.read_text(), module_name(path), path.name == "__init__.py")


def matching(mods: set[str], prefixes: tuple[str, ...]) -> list[str]:
    return sorted(m for m in mods if any(m == p or m.startswith(p + ".") for p in prefixes))


def rel(p: Path) -> str:
    return p.relative_to(ROOT).as_posix()


FIGURES = sorted((PKG / "figures").glob("*.py"))
EXPERIMENTS = sorted((PKG / "experiments").glob("*.py"))
CORE = sorted(p for p in PKG.rglob("*.py")
              if "figures" not in p.parts and "experiments" not in p.parts and rel(p) not in TOP)
HARDWARE = sorted((PKG / "hardware").glob("*.py"))


@pytest.mark.parametrize("path", FIGURES, ids=rel)
def test_figures_import_no_solver_model_or_design_module(path: Path):
    bad = matching(imports_of(path), FORBIDDEN_IN_FIGURES)
    assert not bad, f"{rel(path)} imports {bad}: draw from the results of hddlib.experiments instead"


@pytest.mark.parametrize("path", EXPERIMENTS, ids=rel)
def test_experiments_import_no_figures(path: Path):
    bad = matching(imports_of(path), ("hddlib.figures", "matplotlib"))
    assert not bad, f"{rel(path)} imports {bad}: an experiment returns results; hddlib.figures draws them"


@pytest.mark.parametrize("path", CORE, ids=rel)
def test_core_imports_no_experiments_or_figures(path: Path):
    bad = matching(imports_of(path), ("hddlib.experiments", "hddlib.figures", "hddlib.reproduce", "matplotlib"))
    assert not bad, f"{rel(path)} imports {bad}: the core sits below the chapters and draws nothing"


@pytest.mark.parametrize("path", HARDWARE, ids=rel)
def test_hardware_layer_needs_no_algorithm(path: Path):
    bad = matching(imports_of(path), ALGORITHMS)
    assert not bad, f"{rel(path)} imports {bad}: the simulated drive must not depend on the papers' algorithms"


CHAPTERS = sorted(p.stem for p in EXPERIMENTS if p.stem != "__init__")


@pytest.mark.parametrize("chapter", CHAPTERS)
def test_each_chapter_draws_from_its_experiments(chapter: str):
    """A chapter with an experiments module has a figures module that takes its results from it."""
    path = PKG / "figures" / f"{chapter}.py"
    assert path.is_file(), f"hddlib/experiments/{chapter}.py has no drawing module hddlib/figures/{chapter}.py"
    assert f"hddlib.experiments.{chapter}" in imports_of(path)


def test_the_layers_are_not_empty():
    """The globs find the modules (a moved folder would otherwise make every check above vacuous)."""
    assert len(FIGURES) >= 6 and len(EXPERIMENTS) >= 2 and len(CORE) >= 20 and len(HARDWARE) >= 5


def test_import_reader_resolves_relative_and_lazy_imports():
    src = ("import numpy as np\nfrom ..overbound import overbound\nfrom .. import lti\nfrom . import diagrams\n"
           "def f():\n    import cvxpy as cp\n    from hddlib.datadriven.strategies import design_simo\n"
           "from ..experiments.kinney import chapter_data\n")
    mods = imported_modules(src, "hddlib.figures.x")
    assert matching(mods, FORBIDDEN_IN_FIGURES) == [
        "cvxpy", "hddlib.datadriven.strategies", "hddlib.datadriven.strategies.design_simo", "hddlib.lti",
        "hddlib.overbound", "hddlib.overbound.overbound"]
    assert {"hddlib.figures.diagrams", "hddlib.experiments.kinney.chapter_data"} <= mods
    # in a package's __init__, "." is the package itself
    assert "hddlib.hardware.models" in imported_modules("from .models import c2d_zoh\n", "hddlib.hardware", True)
    assert "hddlib.hardware.models" in imported_modules("from .models import c2d_zoh\n", "hddlib.hardware.servo")
    assert "hddlib.models" in imported_modules("from .models import c2d_zoh\n", "hddlib.hardware")
