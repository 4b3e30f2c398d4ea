"""Every result of the experiments layer (issue 28.1): a frozen dataclass whose fields are all
documented in its numpydoc Attributes section. One check for every chapter module, over the
dataclasses each exports, so a new result class is checked without being listed."""

from __future__ import annotations

import dataclasses
import importlib
import re
from pathlib import Path

import pytest

from hddlib.datadriven import SingleStageVerification

PKG = Path(__file__).resolve().parents[1] / "hddlib" / "experiments"
MODULES = [importlib.import_module(f"hddlib.experiments.{p.stem}") for p in sorted(PKG.glob("*.py"))
           if p.stem != "__init__"]
RESULTS = sorted({obj for m in MODULES for name in getattr(m, "__all__", ())
                  if isinstance(obj := getattr(m, name), type) and dataclasses.is_dataclass(obj)}
                 | {SingleStageVerification}, key=lambda c: f"{c.__module__}.{c.__name__}")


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
