"""FRF data at the public boundaries (issue 28, point 3).

Every public function of the core that takes FRF data as a grid plus values accepts an
``FRFData`` or a python-control FRD (a list of them for a population) in the grid's position,
through ``hddlib.frequency.as_frf_data``; the raw positional form keeps working. For each entry
point the three forms give bit-identical results (the FRD is built on ``omega`` and the raw grid
is ``omega / (2 pi)``, the conversion's own arithmetic, so all three see the same numbers), bad
input raises naming the argument, and ``loop_margins`` takes the grid first, refusing the old
order ``loop_margins(L, freq_hz)``.
"""

from __future__ import annotations

import dataclasses
import warnings

import control
import numpy as np
import pytest

from hddlib import io
from hddlib.datadriven.grids import DataSupportWarning, check_data_support, nyquist_lines, nyquist_on_lines
from hddlib.datadriven.single_stage import (
    ClosedLoops,
    closed_loops,
    design_single_stage,
    initial_controller,
    single_stage_problem,
    verify_single_stage,
)
from hddlib.frequency import FRFData, as_frf_data, check_population, evaluate, h2_norm_grid, log_grid
from hddlib.hardware.baseline import loop_margins
from hddlib.hardware.vcm44k import TS
from hddlib.overbound import (
    design_robust_lag,
    fit_nominal_model,
    multiplicative_uncertainty,
    nominal_frf,
    overbound,
    relative_error_bounds,
    select_nominal_order,
    worst_relative_error,
)


# --------------------------------------------------------------------------- data in three forms
def _forms(omega, response, Ts):
    """``{"raw": (f, response, Ts), "frfdata": FRFData, "frd": FRD or list of FRDs}`` of the same
    numbers: ``f = omega / (2 pi)`` as the conversion computes it."""
    f = omega / (2 * np.pi)
    r = np.asarray(response, complex)
    kw = {"dt": Ts} if Ts is not None else {}
    frd = (control.FrequencyResponseData(r, omega, **kw) if r.ndim == 1
           else [control.FrequencyResponseData(g, omega, **kw) for g in r])
    return {"raw": (f, r, Ts), "frfdata": FRFData(f, r, Ts), "frd": frd}


def _easy_plants(n=3, seed=1):
    """Rigid body + two well-damped modes, 10 us delay (the single-stage test family)."""
    from hddlib.hardware.models import ModalModel, c2d_zoh_delay

    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        a = 1 + 0.05 * rng.standard_normal()
        m = ModalModel([0.0, 6000.0 * a, 12000.0], [0.0, 0.05, 0.05], 4e9 * np.array([1.0, -0.3, 0.2]) * a)
        out.append(c2d_zoh_delay(m.ss(), TS, 10e-6))
    return out


@pytest.fixture(scope="module")
def vcm():
    """Three VCM plants on lines that support a design (densified where the check asks)."""
    plants = _easy_plants()
    f = np.union1d(log_grid(30.0, 21000.0, 140), nyquist_lines(21000.0, TS))
    for _ in range(3):
        G = np.array([evaluate(p, f) for p in plants])
        f = np.union1d(f, check_data_support(f, G, TS, action="report").suggested_freq_hz)
    omega = 2 * np.pi * f
    f = omega / (2 * np.pi)
    G = np.array([evaluate(p, f) for p in plants])
    K0 = initial_controller(FRFData(f, G, TS))
    return {"omega": omega, "f": f, "G": G, "K0": K0, "forms": _forms(omega, G, TS),
            "L": G[0] * evaluate(K0, f)}


def _population(freq_hz, n=5, seed=0):
    """Two-mode units with a 200 Hz high-pass and a half-sample delay (the overbound user data)."""
    rng = np.random.default_rng(seed)
    s = 2j * np.pi * np.asarray(freq_hz)
    w0 = 2 * np.pi * 200
    hp = s**2 / (s**2 + 2 * 0.7 * w0 * s + w0**2)
    out = []
    for _ in range(n):
        wi = 2 * np.pi * np.array([14.8e3, 21.5e3]) * (1 + 0.02 * rng.standard_normal(2))
        H = 0.5 + sum(r * w**2 / (s**2 + 2 * 0.02 * w * s + w**2) for r, w in zip((0.6, -0.1), wi))
        out.append(20 * (1 + 0.03 * rng.standard_normal()) * H * hp * np.exp(-s * 5e-6))
    return np.array(out)


OB_TS = 1e-5


@pytest.fixture(scope="module")
def units():
    omega = 2 * np.pi * np.geomspace(100, 40e3, 80)
    f = omega / (2 * np.pi)
    F = _population(f)
    Fn, _ = nominal_frf(f, F)
    return {"omega": omega, "f": f, "F": F, "Fn": Fn, "forms": _forms(omega, F, OB_TS),
            "nominal": _forms(omega, Fn, OB_TS)}


def _same(a, b):
    """Bit-identical results: arrays by ``array_equal``, dataclasses and dicts field by field."""
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b)
        for fld in dataclasses.fields(a):
            _same(getattr(a, fld.name), getattr(b, fld.name))
    elif isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _same(a[k], b[k])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _same(x, y)
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        assert a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)
    elif isinstance(a, control.TransferFunction):
        assert a.dt == b.dt
        _same(np.asarray(a.num[0][0]), np.asarray(b.num[0][0]))
        _same(np.asarray(a.den[0][0]), np.asarray(b.den[0][0]))
    elif isinstance(a, float) and np.isnan(a):
        assert np.isnan(b)
    else:
        assert a == b


# --------------------------------------------------------------------------- the helper
def test_as_frf_data_takes_the_three_forms_alike(vcm):
    fo = vcm["forms"]
    a, b, c = as_frf_data(*fo["raw"]), as_frf_data(fo["frfdata"]), as_frf_data(fo["frd"])
    assert b is fo["frfdata"]
    for x in (a, c):
        assert np.array_equal(x.freq_hz, b.freq_hz) and np.array_equal(x.response, b.response) and x.Ts == b.Ts
        assert x.response.flags.c_contiguous
    # one FRD is one unit, a list a population; the conversion is io.from_frd's for sampled FRDs
    one = as_frf_data(fo["frd"][0])
    assert one.response.shape == (vcm["f"].size,) and one.meta["name"] == fo["frd"][0].name
    ref = io.from_frd(fo["frd"])
    assert np.array_equal(ref.freq_hz, c.freq_hz) and np.array_equal(ref.response, c.response) and ref.Ts == c.Ts
    # FRFData.to_frd and back: the same lines up to one rounding of omega / (2 pi)
    back = as_frf_data(FRFData(vcm["f"], vcm["G"][1], TS).to_frd())
    assert back.Ts == TS and np.allclose(back.freq_hz, vcm["f"], rtol=1e-15, atol=0)
    assert np.array_equal(back.response, vcm["G"][1])
    # continuous FRDs (python-control's default dt = 0): Ts from the argument, None for analytic data
    cont = control.FrequencyResponseData(vcm["G"][0], vcm["omega"])
    assert as_frf_data(cont).Ts is None and as_frf_data(cont, Ts=TS).Ts == TS
    assert as_frf_data(FRFData(vcm["f"], vcm["G"][0]).to_frd()).Ts is None
    # single: a population of one unit is that unit, unsorted FRD lines are sorted with their values
    assert as_frf_data(FRFData(vcm["f"], vcm["G"][:1], TS), single=True).response.shape == (vcm["f"].size,)
    rev = control.FrequencyResponseData(vcm["G"][0][::-1], vcm["omega"][::-1], dt=TS)
    assert np.array_equal(as_frf_data(rev).response, vcm["G"][0])


def test_as_frf_data_refuses_bad_input_naming_the_argument(vcm):
    f, G, omega = vcm["f"], vcm["G"], vcm["omega"]
    frf = FRFData(f, G, TS)
    with pytest.raises(TypeError, match="freq_hz is an FRFData.*leave response out"):
        as_frf_data(frf, G)
    with pytest.raises(TypeError, match="carries its sampling time.*leave Ts out"):
        as_frf_data(frf, Ts=TS)
    with pytest.raises(TypeError, match="mine is an FRFData.*leave vals out"):
        as_frf_data(frf, G, name="mine", response_name="vals")
    with pytest.raises(TypeError, match="leave response out"):
        as_frf_data(frf.to_frd(), G[0])
    with pytest.raises(TypeError, match="response is missing"):
        as_frf_data(f)
    with pytest.raises(TypeError, match="mixes FRF objects"):
        as_frf_data([frf.to_frd(), G[0]])
    with pytest.raises(TypeError, match="mixes FRF objects"):
        as_frf_data([frf, frf])
    with pytest.raises(ValueError, match=r"freq_hz\[1\] has another frequency grid"):
        as_frf_data([control.FrequencyResponseData(G[0], omega, dt=TS),
                     control.FrequencyResponseData(G[1], omega * 1.01, dt=TS)])
    with pytest.raises(ValueError, match="same sampling time"):
        as_frf_data([control.FrequencyResponseData(G[0], omega, dt=TS), control.FrequencyResponseData(G[1], omega)])
    with pytest.raises(ValueError, match="share one sampling time"):
        as_frf_data([control.FrequencyResponseData(G[0], omega, dt=TS),
                     control.FrequencyResponseData(G[1], omega, dt=2 * TS)])
    with pytest.raises(ValueError, match="Ts=.*given, but freq_hz has dt"):
        as_frf_data(frf.to_frd(), Ts=2 * TS)
    mimo = control.FrequencyResponseData(np.stack([G[:2], G[1:]]), omega, dt=TS)
    with pytest.raises(ValueError, match="2x2 FRD; pass SISO FRDs"):
        as_frf_data(mimo)
    with pytest.raises(ValueError, match="holds 3 units but one is wanted"):
        as_frf_data(frf, single=True)
    with pytest.raises(ValueError, match="states no sampling time"):
        as_frf_data(control.FrequencyResponseData(G[0], omega), require_Ts=True)
    with pytest.raises(ValueError, match="the lines of freq_hz .*Nyquist"):
        as_frf_data(control.FrequencyResponseData(G[0], omega), Ts=4 * TS)
    bad = G[0].copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="freq_hz: response contains non-finite"):
        as_frf_data(control.FrequencyResponseData(bad, omega, dt=TS))
    with pytest.raises(ValueError, match="vals must have shape"):
        as_frf_data(f, G[:, :-1], TS, response_name="vals")


# --------------------------------------------------------------------------- frequency
def test_check_population_and_h2_norm_grid(vcm):
    fo = vcm["forms"]
    ref = check_population(*fo["raw"])
    for form in ("frfdata", "frd"):
        _same(check_population(fo[form]), ref)
    _same(check_population(fo["frd"], miso=True), check_population(*fo["raw"], miso=True))
    with pytest.raises(TypeError, match="leave frf out"):
        check_population(fo["frfdata"], vcm["G"])
    one = _forms(vcm["omega"], vcm["G"][0], TS)
    ref = h2_norm_grid(one["raw"][1], one["raw"][0], TS)
    assert h2_norm_grid(one["frfdata"]) == ref and h2_norm_grid(one["frd"]) == ref
    with pytest.raises(TypeError, match="leave freq_hz out"):
        h2_norm_grid(one["frfdata"], vcm["f"])
    with pytest.raises(ValueError, match="H states no sampling time"):
        h2_norm_grid(control.FrequencyResponseData(vcm["G"][0], vcm["omega"]))
    with pytest.raises(ValueError, match="H holds 3 units"):
        h2_norm_grid(fo["frfdata"])


# --------------------------------------------------------------------------- datadriven
def test_check_data_support_forms(vcm):
    fo = vcm["forms"]
    coarse = _forms(vcm["omega"][::4], vcm["G"][:, ::4], TS)
    for forms in (fo, coarse):
        ref = check_data_support(*forms["raw"], action="report")
        for form in ("frfdata", "frd"):
            _same(check_data_support(forms[form], action="report"), ref)
    assert not ref.ok  # the coarse lines fail: the comparison covered ranges and suggested lines
    with pytest.warns(DataSupportWarning):
        check_data_support(coarse["frd"])
    with pytest.raises(TypeError, match="leave G out"):
        check_data_support(fo["frfdata"], vcm["G"])
    with pytest.raises(TypeError, match="leave Ts out"):
        check_data_support(fo["frfdata"], Ts=TS)
    with pytest.raises(ValueError, match="freq_hz states no sampling time"):
        check_data_support([control.FrequencyResponseData(g, vcm["omega"]) for g in vcm["G"]])
    # the continuous FRDs with the sampling time as the argument: the raw result again
    cont = [control.FrequencyResponseData(g, vcm["omega"]) for g in vcm["G"]]
    _same(check_data_support(cont, Ts=TS, action="report"), check_data_support(*fo["raw"], action="report"))


def test_nyquist_on_lines_forms(vcm):
    one = _forms(vcm["omega"], vcm["L"], TS)
    kp = control.ss(vcm["K0"]).poles()
    ref = nyquist_on_lines(one["raw"][0], one["raw"][1], kp)
    assert ref.determined
    for form in ("frfdata", "frd"):
        _same(nyquist_on_lines(one[form], ctrl_poles=kp), ref)
    with pytest.raises(TypeError, match="leave L out"):
        nyquist_on_lines(one["frfdata"], vcm["L"])
    with pytest.raises(ValueError, match="holds 3 units"):
        nyquist_on_lines(vcm["forms"]["frd"], ctrl_poles=kp)


def test_closed_loops_forms_and_the_freq_hz_name(vcm):
    fo, K = vcm["forms"], vcm["K0"]
    f, G, _ = fo["raw"]
    ref = closed_loops(K, f, G, TS)
    assert isinstance(ref, ClosedLoops)
    L = G * evaluate(K, f)[None]  # the loop, evaluated independently
    np.testing.assert_allclose(ref.S, 1 / (1 + L), rtol=1e-12)
    np.testing.assert_allclose(ref.T, L / (1 + L), rtol=1e-12)
    _same(closed_loops(K, freq_hz=f, G=G, Ts=TS), ref)
    for form in ("frfdata", "frd"):
        _same(closed_loops(K, fo[form]), ref)
    with pytest.raises(TypeError, match="leave G out"):
        closed_loops(K, fo["frfdata"], G)


def test_single_stage_entry_points_take_frds(vcm):
    fo = vcm["forms"]
    ref = initial_controller(fo["frfdata"])
    _same(initial_controller(fo["frd"]), ref)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataSupportWarning)
        _same(verify_single_stage(vcm["K0"], fo["frd"]), verify_single_stage(vcm["K0"], fo["frfdata"]))
        one = _forms(vcm["omega"], vcm["G"][0], TS)
        _same(verify_single_stage(vcm["K0"], one["frd"]), verify_single_stage(vcm["K0"], one["frfdata"]))
    p1, par1, k1 = single_stage_problem(fo["frfdata"], 6, n_iter=1)
    p2, par2, k2 = single_stage_problem(fo["frd"], 6, n_iter=1)
    _same(p1.freq_hz, p2.freq_hz)
    _same(k1, k2)
    d1 = design_single_stage(fo["frfdata"], 6, n_iter=1)
    d2 = design_single_stage(fo["frd"], 6, n_iter=1)
    _same(d1.controller, d2.controller)
    _same(d1.report.margins, d2.report.margins)
    # stability-only lines as FRDs too
    stab = nyquist_lines(vcm["f"][-1], TS, top=0.99999, n=3)
    Gs = np.array([evaluate(p, stab) for p in _easy_plants()])
    s_frd = [control.FrequencyResponseData(g, 2 * np.pi * stab, dt=TS) for g in Gs]
    s_frf = as_frf_data(s_frd)
    _same(design_single_stage(fo["frd"], 6, n_iter=1, stab_frf=s_frd).controller,
          design_single_stage(fo["frfdata"], 6, n_iter=1, stab_frf=s_frf).controller)
    with pytest.raises(TypeError, match="frf must be hddlib.frequency.FRFData or control.FrequencyResponseData"):
        design_single_stage(fo["raw"], 6)
    with pytest.raises(ValueError, match="frf states no sampling time"):
        design_single_stage([control.FrequencyResponseData(g, vcm["omega"]) for g in vcm["G"]], 6)
    with pytest.raises(TypeError, match=r"plants_or_frf\[1\] must be a discrete python-control model"):
        verify_single_stage(vcm["K0"], [_easy_plants(1)[0], fo["frd"][0]])


# --------------------------------------------------------------------------- overbound
def test_nominal_frf_and_relative_errors(units):
    fo = units["forms"]
    ref = nominal_frf(*fo["raw"][:2])
    for form in ("frfdata", "frd"):
        _same(nominal_frf(fo[form]), ref)
    _same(nominal_frf(fo["frd"], return_mask=True), nominal_frf(*fo["raw"][:2], return_mask=True))
    with pytest.raises(TypeError, match="leave frf out"):
        nominal_frf(fo["frfdata"], "SCS")
    Fn, nom = units["Fn"], units["nominal"]
    ref = multiplicative_uncertainty(units["F"], Fn)
    for a in (fo["frfdata"], fo["frd"], units["F"]):
        for b in (nom["frfdata"], nom["frd"], Fn):
            _same(multiplicative_uncertainty(a, b), ref)
    _same(worst_relative_error(fo["frd"], nom["frfdata"]), worst_relative_error(units["F"], Fn))
    with pytest.raises(ValueError, match="P_o_response is on another frequency grid"):
        multiplicative_uncertainty(fo["frfdata"], FRFData(units["f"][:-1], Fn[:-1], OB_TS))
    with pytest.raises(ValueError, match="P_o_response holds 5 units"):
        multiplicative_uncertainty(fo["frfdata"], fo["frfdata"])


def test_fit_and_select_nominal_order(units):
    nom, fo = units["nominal"], units["forms"]
    f, Fn, _ = nom["raw"]
    ref = fit_nominal_model(f, Fn, OB_TS, 6, dc_zeros=2, return_info=True)
    for form in ("frfdata", "frd"):
        _same(fit_nominal_model(nom[form], order=6, dc_zeros=2, return_info=True), ref)
    with pytest.raises(TypeError, match="order must be an integer"):
        fit_nominal_model(nom["frfdata"])
    with pytest.raises(TypeError, match="leave F_nom out"):
        fit_nominal_model(nom["frfdata"], Fn, order=6)
    with pytest.raises(ValueError, match="freq_hz holds 5 units"):
        fit_nominal_model(fo["frfdata"], order=6)
    ref = select_nominal_order(f, Fn, OB_TS, f, units["F"], orders=(4, 6), dc_zeros=2)
    for a in ("frfdata", "frd"):
        for b in ("frfdata", "frd"):
            _same(select_nominal_order(nom[a], freq_check=fo[b], orders=(4, 6), dc_zeros=2), ref)
    _same(select_nominal_order(f, Fn, OB_TS, fo["frd"], orders=(4, 6), dc_zeros=2), ref)
    with pytest.raises(ValueError, match="freq_check has Ts"):
        select_nominal_order(nom["frfdata"], freq_check=FRFData(f, units["F"], OB_TS / 2), orders=(4,))
    with pytest.raises(TypeError, match="leave frf_check out"):
        select_nominal_order(nom["frfdata"], freq_check=fo["frfdata"], frf_check=units["F"], orders=(4,))


def test_design_robust_lag_frf_perf_forms(units):
    f, F, fo = units["f"], units["F"], units["forms"]
    P = fit_nominal_model(f, units["Fn"], OB_TS, 8, dc_zeros=2)
    dm = multiplicative_uncertainty(F, evaluate(P, f))
    W = overbound(f, OB_TS, *relative_error_bounds(dm), 2).weight()
    kw = dict(corners_hz=((1.0, 3000.0),), freq_perf=np.geomspace(1, 0.4999 / OB_TS, 400), s_max_db=6.0,
              t_max_db=3.0, n_scan=11, n_bisect=10)
    ref = design_robust_lag(P, W, f, frf_perf=(f, F), **kw)
    for form in ("frfdata", "frd"):
        _same(design_robust_lag(P, W, f, frf_perf=fo[form], **kw), ref)
    _same(design_robust_lag(P, W, f, frf_perf=tuple(fo["frd"]), **kw), ref)
    with pytest.raises(ValueError, match="frf_perf has Ts"):
        design_robust_lag(P, W, f, frf_perf=FRFData(f, F, OB_TS / 2), **kw)
    with pytest.raises(TypeError, match="frf_perf"):
        design_robust_lag(P, W, f, frf_perf=[f, F], **kw)


# --------------------------------------------------------------------------- hardware
def test_a_swapped_grid_and_values_raise(vcm, units):
    """The grid comes first everywhere: complex values in its place are refused, never computed."""
    from hddlib.validation import check_grid

    f, G, L = vcm["f"], vcm["G"], vcm["L"]
    with pytest.raises(TypeError, match="freq_hz must be real, got complex values"):
        check_grid(L)
    with pytest.raises(TypeError, match=r"order is nyquist_on_lines\(freq_hz, L"):
        nyquist_on_lines(L, f)
    with pytest.raises(TypeError, match=r"order is closed_loops\(K, freq_hz, G, Ts\)"):
        closed_loops(vcm["K0"], G[0], f, TS)
    with pytest.raises(TypeError, match="freq_hz must be real"):
        check_data_support(G[0], f, TS, action="report")
    with pytest.raises(TypeError, match="freq_hz must be real"):
        nominal_frf(units["F"][0], units["f"])
    with pytest.raises(TypeError, match="freq_hz must be real"):
        fit_nominal_model(units["Fn"], units["f"], OB_TS, 4)


def test_loop_margins_grid_first_and_the_old_order_refused(vcm):
    one = _forms(vcm["omega"], vcm["L"], TS)
    f, L, _ = one["raw"]
    ref = loop_margins(f, L)
    assert np.isfinite(ref.gain_margin_db) and ref.crossover_hz > 0
    _same(loop_margins(freq_hz=f, L=L), ref)
    for form in ("frfdata", "frd"):
        _same(loop_margins(one[form]), ref)
    _same(loop_margins(control.FrequencyResponseData(L, vcm["omega"])), ref)  # Ts plays no part
    # the old order, loop_margins(L, freq_hz): never a silently wrong answer
    with pytest.raises(TypeError, match=r"order is loop_margins\(freq_hz, L\).*swap the arguments"):
        loop_margins(L, f)
    with pytest.raises(TypeError, match="L must be complex"):
        loop_margins(f, np.abs(L))
    with pytest.raises(TypeError, match="leave L out"):
        loop_margins(one["frfdata"], L)
    with pytest.raises(ValueError, match="freq_hz holds 3 units"):
        loop_margins(vcm["forms"]["frfdata"])
    with pytest.raises(ValueError, match="strictly increasing"):
        loop_margins(f[::-1], L[::-1])
