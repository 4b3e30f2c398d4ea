"""Shared fixtures of the unit tests.

* ``siso_toy``: the small SISO data-driven design used by the data-driven, lifted-IPM, soundness and
  solver-check tests (three perturbed first-order plants, an FIR controller; solves in about a second).
* ``easy_vcm_family``: rigid body plus two well-damped modes with a 10 us delay, the plants of the
  single-stage design tests (resolvable on a short log grid).
* ``fake_parts``: replaces the parts of ``hddlib reproduce`` by fake modules in this process (the
  command-line tests of ``test_cli_faults.py`` and ``test_inputs_round4.py``).

Tests marked ``@pytest.mark.slow`` (more than about 10 s on one core) are left out by
``make test-fast`` (``pytest -m "not slow"``); ``make test`` runs everything.
"""

from __future__ import annotations

import os
import sys
import types
from types import SimpleNamespace

import numpy as np
import pytest

# --------------------------------------------------------------------------- data-driven toy problem
TOY_TS = 1e-4


def _toy_grid(n: int = 60) -> np.ndarray:
    return np.linspace(10.0, 4500.0, n)


def _toy_plant_frf(f, gain=0.1, pole=0.9, seed=None) -> np.ndarray:
    """A stable first-order plant 0.1 z^-1 / (1 - 0.9 z^-1), optionally perturbed."""
    import control

    if seed is not None:
        rng = np.random.default_rng(seed)
        gain *= 1 + 0.1 * rng.standard_normal()
        pole = min(0.95, pole * (1 + 0.02 * rng.standard_normal()))
    G = control.tf([0, gain], [1, -pole], TOY_TS)
    return np.asarray(G(np.exp(2j * np.pi * f * TOY_TS))).ravel()


def _toy_problem(f, weights, eta=None, n=4, n_iter=3, soft=True):
    """A small SISO FIR design on 3 perturbed first-order plants: ``(MixedProblem, ControllerParam)``."""
    from hddlib.datadriven import ControllerParam, H2Term, Loop, MixedProblem, factorize_stable

    G = np.array([_toy_plant_frf(f, seed=s) for s in range(3)])
    fac = factorize_stable(f, G, TOY_TS)
    par = ControllerParam(n=n, m=1, kind="fir")
    BX, BY = par.basis(f, TOY_TS)
    F = f.size
    one, zero = np.ones(F), np.zeros(F)
    loop = Loop("l", fac, np.array([[one, zero]]), np.array([zero, one]))
    psd = np.full(F, 1.0)
    obj = H2Term("e", "l", [("S", psd)])
    cons = [] if eta is None else [H2Term("e_bound", "l", [("S", psd)], eta=eta)]
    k0 = 2.0 * np.ones(F)  # K0 = 2 stabilises 0.1 z^-1/(1 - 0.9 z^-1)
    prob = MixedProblem(f, TOY_TS, np.stack([BX[0], BY]), np.repeat(np.arange(2), par.n_num), {"l": loop},
                        weights, obj, cons, init={"l": (k0[None], one)}, n_iter=n_iter, soft_h2=soft)
    return prob, par


def _toy_weights():
    """|S| <= 8 dB below 1 and |U| <= -20 dB: the H-infinity bounds of the lifted-IPM tests."""
    from hddlib.datadriven import HinfSpec

    return [HinfSpec("l", "S", lambda x: np.full(np.shape(x), 10 ** (-8 / 20)), "S"),
            HinfSpec("l", "U_r_u0", lambda x: np.full(np.shape(x), 10 ** (-20 / 20)), "U")]


def _toy_programs(prob):
    """Every cone program of a design, assembled, with Clarabel's answer:
    ``[(q, A, b, spec, scale, lifting, tol, clarabel_objective), ...]``."""
    from hddlib.datadriven import run_mixed
    from hddlib.datadriven.conic import ConicProgram

    out = []
    orig = ConicProgram.solve

    def keep(self, col_scale=None, tol=1e-7, max_iter=200, fallback="scs", _solve_fn=None, solver="auto"):
        x, info = orig(self, col_scale=col_scale, tol=tol, max_iter=max_iter, solver="clarabel")
        out.append((*self.assemble(col_scale), self.lifting, tol, info.objective))
        return x, info

    ConicProgram.solve = keep
    try:
        run_mixed(prob)
    finally:
        ConicProgram.solve = orig
    return out


@pytest.fixture(scope="session")
def siso_toy():
    """The data-driven toy problem: ``TS``, ``grid(n=60)``, ``plant_frf(f, gain, pole, seed)``,
    ``problem(f, weights, eta, n, n_iter, soft)``, ``weights()`` and ``programs(prob)``."""
    return SimpleNamespace(TS=TOY_TS, grid=_toy_grid, plant_frf=_toy_plant_frf, problem=_toy_problem,
                           weights=_toy_weights, programs=_toy_programs)


# --------------------------------------------------------------------------- single-stage plants
def _easy_vcm_family(n: int = 3, seed: int = 1):
    """Rigid body + two well-damped modes, 10 us delay: resolvable by a short log grid."""
    from hddlib.hardware.models import ModalModel, c2d_zoh_delay
    from hddlib.hardware.vcm44k import TS

    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        a = 1 + 0.05 * rng.standard_normal()
        m = ModalModel([0.0, 6000.0 * a, 12000.0], [0.0, 0.05, 0.05], 4e9 * np.array([1.0, -0.3, 0.2]) * a)
        out.append(c2d_zoh_delay(m.ss(), TS, 10e-6))
    return out


@pytest.fixture(scope="session")
def easy_vcm_family():
    """``easy_vcm_family(n=3, seed=1)``: a list of ``n`` discrete plants (the own drive's ``TS``)."""
    return _easy_vcm_family


# --------------------------------------------------------------------------- fake reproduce parts
#: The default fake part (``NAME`` is put in front): written to a file too, so that a worker process
#: of ``reproduce --workers 2`` (the command line's default on two cores) imports the same part.
_FAKE_PART = """
from hddlib import reproduce as rp


def reproduce(out_dir):
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "fig1.png").write_text(NAME)
    return rp.PartResult(["fig1"], {"v": rp.Metric(1.0)})
"""


@pytest.fixture
def fake_parts(monkeypatch, tmp_path_factory):
    """``fake_parts(names=("a", "b"), make=None)``: make ``names`` the parts of ``hddlib.reproduce``
    and of the command line (``hddlib.__main__``) for this test. Returns ``{part: module name}``;
    everything is restored after the test.

    By default each part writes ``fig1.png`` holding its name and returns one metric ``v = 1.0``;
    its module is also a file on ``sys.path`` (and ``PYTHONPATH``), so the parts run in worker
    processes too. ``make(name)`` gives another part's ``reproduce(out_dir)``: a function of this
    process, so those parts run with ``--workers 1`` only."""
    from hddlib import reproduce as rp

    def install(names=("a", "b"), make=None):
        where = None if make is not None else tmp_path_factory.mktemp("fake_parts")
        parts = {}
        for n in names:
            mod = types.ModuleType(f"hddlib_fake_part_{n}")
            if make is None:
                src = f"NAME = {n!r}\n" + _FAKE_PART
                (where / f"{mod.__name__}.py").write_text(src)
                exec(compile(src, str(where / f"{mod.__name__}.py"), "exec"), mod.__dict__)
            else:
                mod.reproduce = make(n)
            monkeypatch.setitem(sys.modules, mod.__name__, mod)
            parts[n] = mod.__name__
        if where is not None:
            monkeypatch.syspath_prepend(str(where))
            monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(where), os.environ.get("PYTHONPATH", "")]))
        monkeypatch.setattr(rp, "PARTS", parts)
        monkeypatch.setattr(rp, "available_parts", lambda: list(parts))
        monkeypatch.setattr("hddlib.__main__.PARTS", parts)
        monkeypatch.setattr("hddlib.__main__.available_parts", rp.available_parts)
        return parts

    return install
