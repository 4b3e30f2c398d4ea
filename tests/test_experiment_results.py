"""Every result of the experiments layer (issue 28.1): a frozen dataclass whose fields are all
documented in its numpydoc Attributes section. One check for every chapter module, over the
dataclasses each exports, so a new result class is checked without being listed."""

from __future__ import annotations

import dataclasses
import importlib
import re
from pathlib import Path

import pytest

from hddlib import production, youla
from hddlib.datadriven import SingleStageVerification, benchmark, conic, single_stage, strategies
from hddlib.hardware import ieej_example, levels, population

PKG = Path(__file__).resolve().parents[1] / "hddlib" / "experiments"
MODULES = [importlib.import_module(f"hddlib.experiments.{p.stem}") for p in sorted(PKG.glob("*.py"))
           if p.stem != "__init__"]
#: Result records of core functions (one frozen, documented class each instead of a many-key dict).
CORE_RESULTS = {
    SingleStageVerification,
    strategies.DesignVerification,
    strategies.FRFMargins,
    strategies.WorstMargins,
    strategies.KmPointwiseFloor,
    conic.KKTResiduals,
    benchmark.Stage2Solve,
    benchmark.LMISolve,
    benchmark.Stage2Comparison,
    single_stage.ClosedLoops,
    ieej_example.CaseCertificate,
    ieej_example.CaseCertificates,
    levels.PESSigma,
    levels.Level,
    population.UnitFactors,
    youla.Theorem2Poles,
    production.PairedComparison,
    production.DriveEvaluation,
    production.ControllerParts,
    production.YieldIntervals,
}
RESULTS = sorted({obj for m in MODULES for name in getattr(m, "__all__", ())
                  if isinstance(obj := getattr(m, name), type) and dataclasses.is_dataclass(obj)}
                 | CORE_RESULTS, key=lambda c: f"{c.__module__}.{c.__name__}")


def attribute_names(doc: str) -> set[str]:
    """Entry names of the numpydoc Attributes section (``a, b : type`` counts both)."""
    m = re.search(r"\n(\s*)Attributes\n\1-+\n(.*?)(?:\n\1[A-Z][a-z]+\n\1-+\n|\Z)", doc, re.S)
    assert m, "no Attributes section"
    indent = m.group(1)
    names: set[str] = set()
    for line in m.group(2).splitlines():
        if line.startswith(indent) and not line.startswith(indent + " ") and " : " in line:
            names.update(n.strip() for n in line.split(" : ", 1)[0].split(","))
    return names


def test_every_chapter_exports_results():
    assert len(MODULES) >= 5 and len(RESULTS) >= 70


@pytest.mark.parametrize("cls", RESULTS, ids=lambda c: f"{c.__module__.rsplit('.', 1)[-1]}.{c.__name__}")
def test_results_are_frozen_dataclasses_with_every_field_documented(cls):
    assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen
    fields = {f.name for f in dataclasses.fields(cls)}
    documented = attribute_names(cls.__doc__)
    assert fields == documented, f"{cls.__name__}: undocumented {fields - documented}, stale {documented - fields}"
    obj = cls(**{f: None for f in fields})
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(obj, next(iter(fields)), 1)


def _core_dataclasses() -> list[type]:
    """Every public dataclass defined in a core module (``hddlib`` outside experiments and figures)."""
    import pkgutil

    import hddlib

    found = {}
    for info in pkgutil.walk_packages(hddlib.__path__, "hddlib."):
        if info.name.startswith(("hddlib.experiments", "hddlib.figures")) or info.name == "hddlib.__main__":
            continue
        mod = importlib.import_module(info.name)
        for name, obj in vars(mod).items():
            if (not name.startswith("_") and isinstance(obj, type) and dataclasses.is_dataclass(obj)
                    and obj.__module__ == mod.__name__):
                found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return [found[k] for k in sorted(found)]


CORE_DATACLASSES = _core_dataclasses()


def test_the_core_scan_finds_the_results():
    assert len(CORE_DATACLASSES) >= 60 and CORE_RESULTS <= set(CORE_DATACLASSES)


@pytest.mark.parametrize("cls", CORE_DATACLASSES, ids=lambda c: f"{c.__module__.removeprefix('hddlib.')}.{c.__name__}")
def test_every_core_dataclass_documents_every_field(cls):
    """Inputs and results alike: a reader of the API page sees what each field holds."""
    fields = {f.name for f in dataclasses.fields(cls) if not f.name.startswith("_")}
    documented = attribute_names(cls.__doc__ or "")
    assert fields == documented, f"{cls.__name__}: undocumented {fields - documented}, stale {documented - fields}"
