"""Property tests (hypothesis): random bad values fed to every public entry point.

For each function the arguments a user could get wrong are listed with the bad values they could
plausibly pass (NaN, infinities, negative or zero where a positive number is meant, ``True`` for a
number, ``None``, strings, complex numbers, wrong shapes, unsorted or duplicated grids, points at or
above Nyquist, magnitudes where complex FRF data are needed, seeds of the wrong kind). Every such
call must raise ``TypeError``/``ValueError`` (or the module's own error class, a subclass of one of
them) whose message names the argument -- never return a value.
"""

from __future__ import annotations

import functools
import math

import control
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hddlib import frequency as fq
from hddlib import validation as V
from hddlib import youla as y
from hddlib.datadriven import (
    DualStageData,
    factorize_marginal,
    factorize_stable,
    margins_from_frf,
    simo_problem,
)
from hddlib.hardware import (
    ServoLoop,
    WhiteNoise,
    chen_rro,
    dual_stage_sets,
    ieej_rro,
    measure_frf,
    simulate_ss,
    suspension_population,
    three_sigma,
)
from hddlib.hardware.models import c2d_zoh, modal_ss
from hddlib.overbound import (
    check_dense,
    fit_nominal_model,
    multiplicative_uncertainty,
    nominal_frf,
    overbound,
    relative_error_bounds,
    spectral_factor,
    trig_eval,
)
from hddlib.reduction import balanced_truncation

TS = 1e-4
SETTINGS = settings(max_examples=30, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
CASES = {"n": 0}  # how many bad calls ran (reported by the last test)

NAN, INF = math.nan, math.inf
# bad values by the kind of argument
BAD_TS = [NAN, INF, -INF, -1e-4, 0.0, True, False, None, "1e-4", 1e-4 + 1j, [1e-4], np.array([1e-4, 2e-4])]
BAD_POSITIVE = [NAN, INF, -INF, -1.0, 0.0, True, None, "1", 1 + 1j, [1.0]]
BAD_INT_GE1 = [NAN, INF, 2.5, -1, 0, True, None, "3", 1 + 0j, [2]]
BAD_SEED = [1.5, "abc", -1, True, None, [1, 2], NAN, 1 + 1j]
BAD_UNIT = [NAN, INF, -0.1, 1.0, 1.5, True, None, "0.5"]  # a value meant to lie in (0, 1)
BAD_STR = ["nope", "", None, 3, True, "SDP"]


def _expect(call, name, exc=(TypeError, ValueError)):
    """``call()`` must raise ``exc`` with ``name`` in the message."""
    CASES["n"] += 1
    with pytest.raises(exc) as ei:
        call()
    msg = str(ei.value)
    assert name.lower() in msg.lower(), f"error does not name {name!r}: {msg}"
    assert len(msg) > 15


# ------------------------------------------------------------------------------ bad arrays
@st.composite
def bad_grid(draw, n=20, nyquist=0.5 / TS):
    """A frequency grid with one thing wrong (and which one)."""
    f = np.geomspace(10.0, 0.8 * nyquist, n)
    kind = draw(st.sampled_from(["nan", "inf", "negative", "unsorted", "duplicate", "nyquist", "2d",
                                 "empty", "strings", "complex"]))
    i = draw(st.integers(1, n - 2))
    if kind == "nan":
        f[i] = NAN
    elif kind == "inf":
        f[i] = INF
    elif kind == "negative":
        f[0] = -draw(st.floats(1e-3, 1e3))
    elif kind == "unsorted":
        f[[i, i + 1]] = f[[i + 1, i]]
    elif kind == "duplicate":
        f[i + 1] = f[i]
    elif kind == "nyquist":
        f[-1] = nyquist * draw(st.floats(1.0, 3.0))
    elif kind == "2d":
        return np.vstack([f, f])
    elif kind == "empty":
        return np.array([])
    elif kind == "strings":
        return [str(x) for x in f]
    elif kind == "complex":
        return f + 1j
    return f


@st.composite
def corrupt_frf(draw, G, allow_shape=True):
    """``G`` (complex, last axis frequency) with one thing wrong."""
    G = np.array(G, dtype=complex, copy=True)
    kinds = ["nan", "inf", "magnitude"] + (["short", "long"] if allow_shape else [])
    kind = draw(st.sampled_from(kinds))
    idx = tuple(draw(st.integers(0, s - 1)) for s in G.shape)
    if kind == "nan":
        G[idx] = complex(NAN, 0) if draw(st.booleans()) else complex(0, NAN)
    elif kind == "inf":
        G[idx] = INF
    elif kind == "magnitude":
        return np.abs(G)
    elif kind == "short":
        return G[..., :-1]
    else:
        return np.concatenate([G, G[..., :1]], axis=-1)
    return G


# ------------------------------------------------------------------------------ small data
F = np.geomspace(20.0, 4000.0, 20)


@functools.cache
def _ob():
    f = np.geomspace(100, 40e3, 30)
    s = 2j * np.pi * f
    rng = np.random.default_rng(0)
    Fpop = np.array([(1 + 0.05 * rng.standard_normal()) * (2e5 / (s + 2e5)) * np.exp(-s * 5e-6)
                     for _ in range(4)])
    Fn, _ = nominal_frf(f, Fpop)
    P = fit_nominal_model(f, Fn, 1e-5, 2)
    dm = multiplicative_uncertainty(Fpop, fq.evaluate(P, f))
    res = overbound(f, 1e-5, *relative_error_bounds(dm), 2, method="lp")
    return f, Fpop, Fn, P, dm, res


@functools.cache
def _loop():
    vcm = modal_ss([0.0, 6000.0], [0.0, 0.02], [3.8e16, -0.5 * 3.8e16])
    K = control.tf([3e-9, -2.7e-9], [1.0, -0.3], 1 / 50400)
    return ServoLoop(vcm, K, Ts=1 / 50400)


def _plant():
    return control.ss(control.tf([1.0], [1.0, 2 * 0.1 * 2e3 * np.pi, (2e3 * np.pi) ** 2]) * (2e3 * np.pi) ** 2)


# ------------------------------------------------------------------------------ frequency
@SETTINGS
@given(st.sampled_from(BAD_TS))
def test_check_Ts_and_frfdata_reject_bad_sampling_times(Ts):
    _expect(lambda: fq.check_Ts(Ts), "Ts")
    if Ts is not None:
        _expect(lambda: fq.FRFData(F, np.ones(F.size, complex), Ts=Ts), "Ts")
    _expect(lambda: fq.h2_norm_grid(np.ones(F.size), F, Ts), "Ts")


@SETTINGS
@given(bad_grid())
def test_grids_are_checked_everywhere(f):
    _expect(lambda: fq.check_grid(f, Ts=TS), "freq_hz")
    _expect(lambda: fq.evaluate(control.tf([1.0], [1.0, -0.5], TS), f), "freq_hz")
    _expect(lambda: fq.FRFData(f, np.ones(np.size(f), complex), Ts=TS), "freq_hz")
    _expect(lambda: y.zinv_response([1.0], [1.0, -0.5], f, TS), "freq_hz")


@SETTINGS
@given(st.sampled_from([NAN, INF, -1.0, True, None, "a"]), st.sampled_from([NAN, INF, True, None, "b", -5.0]),
       st.sampled_from(BAD_INT_GE1))
def test_linear_and_log_grid(a, b, n):
    _expect(lambda: fq.log_grid(a, 100.0, 10), "f_min")
    _expect(lambda: fq.linear_grid(0.0, b, 10), "f_max")
    _expect(lambda: fq.log_grid(1.0, 10.0, n), "n")


@SETTINGS
@given(corrupt_frf(np.exp(1j * np.linspace(0, 3, F.size)), allow_shape=True))
def test_frfdata_and_norms_reject_corrupt_responses(G):
    if np.iscomplexobj(G):  # a magnitude is a legitimate FRFData response (e.g. a gain)
        _expect(lambda: fq.FRFData(F, G), "response")
    if G.shape[-1] == F.size and np.iscomplexobj(G):
        _expect(lambda: fq.hinf_norm_grid(G), "H")
    if np.iscomplexobj(G):
        _expect(lambda: fq.h2_norm_grid(G, F, TS), "H")


@SETTINGS
@given(st.sampled_from([2.0, -1.0, NAN, INF, 1.0000001]), st.integers(0, F.size - 1))
def test_coherence_in_unit_interval(c, i):
    coh = np.full(F.size, 0.9)
    coh[i] = c
    _expect(lambda: fq.FRFData(F, np.ones(F.size, complex), coherence=coh), "coherence")


# ------------------------------------------------------------------------------ seeds and hardware
@SETTINGS
@given(st.sampled_from(BAD_SEED))
def test_every_seeded_function_rejects_bad_seeds(seed):
    _expect(lambda: V.as_generator(seed), "seed")
    _expect(lambda: dual_stage_sets(2, seed=seed), "seed")
    _expect(lambda: suspension_population(1, 2, seed=seed), "seed")
    _expect(lambda: ieej_rro(seed=seed), "seed")
    _expect(lambda: chen_rro(seed=seed), "seed")
    _expect(lambda: _loop().simulate(20, runout=1.0, seed=seed), "seed")
    _expect(lambda: measure_frf(_plant(), [100.0, 200.0], TS, seed=seed), "seed")
    _expect(lambda: WhiteNoise(1.0).sample(10, TS, seed), "rng")


@SETTINGS
@given(st.sampled_from(BAD_INT_GE1 + [1]), st.sampled_from(["n", "runout", "noise"]),
       st.sampled_from([NAN, -1.0, "loud", 1j, np.ones(7), np.full(20, NAN), [1.0] * 19, np.zeros((2, 20))]))
def test_servo_simulate(n, which, bad):
    loop = _loop()
    if which == "n":
        _expect(lambda: loop.simulate(n), "n")
    else:
        _expect(lambda: loop.simulate(20, **{which: bad}), which)


@SETTINGS
@given(st.sampled_from(["Ts", "n_avg", "amplitude", "target_rms_nm", "excitation", "estimator", "noise",
                        "bandwidth_hz"]), st.data())
def test_measure_frf(arg, data):
    bad = {"Ts": BAD_TS, "n_avg": BAD_INT_GE1, "amplitude": BAD_POSITIVE, "target_rms_nm": BAD_POSITIVE,
           "excitation": BAD_STR, "estimator": BAD_STR, "noise": [NAN, -1.0, "x", np.ones(3)],
           "bandwidth_hz": BAD_POSITIVE}[arg]
    v = data.draw(st.sampled_from([b for b in bad if not (arg == "amplitude" and b is None)]))
    kw = {"n_avg": 1}
    kw[arg] = v
    Ts = kw.pop("Ts", TS)
    _expect(lambda: measure_frf(_plant(), [100.0, 200.0], Ts, **kw), arg)


@SETTINGS
@given(st.sampled_from(["w", "x0", "A"]), st.sampled_from([NAN, INF]))
def test_simulate_ss_rejects_non_finite(which, bad):
    A, B, C, D = np.array([[0.5]]), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1))
    w, x0 = np.ones(5), np.zeros(1)
    if which == "w":
        w = np.r_[w[:2], bad, w[3:]]
    elif which == "x0":
        x0 = np.array([bad])
    else:
        A = np.array([[bad]])
    _expect(lambda: simulate_ss((A, B, C, D), w, x0=x0), "non-finite")
    _expect(lambda: three_sigma(np.r_[1.0, 2.0, bad]), "non-finite")


@SETTINGS
@given(st.sampled_from(BAD_TS))
def test_c2d_and_population_sampling_times(Ts):
    G = control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    _expect(lambda: c2d_zoh(G, Ts), "Ts")
    if Ts is not None:
        _expect(lambda: dual_stage_sets(1, seed=0, Ts=Ts), "Ts")


# ------------------------------------------------------------------------------ overbound
@SETTINGS
@given(st.sampled_from(["order", "eps", "rtol", "method", "kind", "lower_margin", "Ts", "max_solves"]),
       st.data())
def test_overbound_arguments(arg, data):
    f, _, _, _, dm, _ = _ob()
    bad = {"order": BAD_INT_GE1, "eps": [NAN, INF, -1.0, 1.0, 10.0, True, None, "1e-4"],
           "rtol": BAD_UNIT + [0.0], "method": BAD_STR, "kind": BAD_STR,
           "lower_margin": [NAN, -1e-6, 1.0, True, None], "Ts": BAD_TS, "max_solves": BAD_INT_GE1}[arg]
    v = data.draw(st.sampled_from(bad))
    kw = {arg: v}
    Ts = kw.pop("Ts", 1e-5)
    order = kw.pop("order", 2)
    _expect(lambda: overbound(f, Ts, *relative_error_bounds(dm), order, **kw), arg)


@SETTINGS
@given(st.data())
def test_overbound_bound_arrays(data):
    f, _, _, _, dm, res = _ob()
    L, U0, U1 = relative_error_bounds(dm)
    which = data.draw(st.sampled_from(["lower", "upper0", "upper1"]))
    arr = {"lower": L, "upper0": U0, "upper1": U1}[which].copy()
    i = data.draw(st.integers(0, arr.size - 1))
    kind = data.draw(st.sampled_from(["nan", "inf", "negative", "short", "complex"]))
    if kind == "nan":
        arr[i] = NAN
    elif kind == "inf":
        arr[i] = INF
    elif kind == "negative":
        arr[i] = -1.0
    elif kind == "short":
        arr = arr[:-1]
    else:
        arr = arr + 1j
    args = {"lower": L, "upper0": U0, "upper1": U1}
    args[which] = arr
    _expect(lambda: overbound(f, 1e-5, args["lower"], args["upper0"], args["upper1"], 2, method="lp"), which)
    if which == "lower":
        _expect(lambda: check_dense(res, f, arr), "lower_dense")
        if kind != "short":
            _expect(lambda: relative_error_bounds(arr), "delta_m")


@SETTINGS
@given(st.data())
def test_nominal_and_uncertainty_reject_corrupt_frfs(data):
    f, Fpop, Fn, P, _, _ = _ob()
    G = data.draw(corrupt_frf(Fpop))
    _expect(lambda: nominal_frf(f, G), "frf")
    if G.shape == Fpop.shape:
        _expect(lambda: multiplicative_uncertainty(G, fq.evaluate(P, f)), "frf")
    g = data.draw(corrupt_frf(Fn))
    _expect(lambda: fit_nominal_model(f, g, 1e-5, 2), "F_nom")


@SETTINGS
@given(st.sampled_from(["order", "relative_degree", "n_iter", "max_pole_radius", "Ts", "dc_zeros"]), st.data())
def test_fit_nominal_model_arguments(arg, data):
    f, _, Fn, _, _, _ = _ob()
    bad = {"order": BAD_INT_GE1, "relative_degree": [-1, -2, 2.5, NAN, True, None, 99],
           "n_iter": BAD_INT_GE1, "max_pole_radius": BAD_UNIT + [0.0], "Ts": BAD_TS,
           "dc_zeros": [-1, 2.5, NAN, True, None, 99]}[arg]
    kw = {arg: data.draw(st.sampled_from(bad))}
    Ts = kw.pop("Ts", 1e-5)
    order = kw.pop("order", 2)
    _expect(lambda: fit_nominal_model(f, Fn, Ts, order, **kw), arg)


@SETTINGS
@given(st.sampled_from([[NAN, 0.1], [1.0, INF], [], [[1.0, 0.1]], ["a"], [1.0 + 1j]]))
def test_trig_and_spectral_factor_coefficients(c):
    _expect(lambda: trig_eval(c, [0.1, 0.2]), "c")
    _expect(lambda: spectral_factor(c), "c")


# ------------------------------------------------------------------------------ youla, reduction
@SETTINGS
@given(st.sampled_from(["alpha", "Ts", "centres_hz"]), st.data())
def test_band_q(arg, data):
    bad = {"alpha": BAD_UNIT + [0.0], "Ts": BAD_TS,
           "centres_hz": [[NAN], [-100.0], [0.0], [6000.0], [], [[100.0, 200.0], [1.0, 2.0]]]}[arg]
    kw = {"centres_hz": [1000.0], "alpha": 0.9, "Ts": TS}
    kw[arg] = data.draw(st.sampled_from(bad))
    name = {"centres_hz": "centre", "alpha": "alpha", "Ts": "Ts"}[arg]
    _expect(lambda: y.band_q(**kw), name)


@SETTINGS
@given(st.sampled_from(["N", "m", "alpha_N", "q"]), st.data())
def test_repetitive_q(arg, data):
    bad = {"N": BAD_INT_GE1, "m": [-1, 2.5, NAN, True, None], "alpha_N": [NAN, -0.1, 1.0, 2.0, True, None],
           "q": [[0.25, 0.5], [0.1, 0.5, 0.3], [NAN, 0.5, NAN], ["a"]]}[arg]
    kw = {"N": 10, "m": 1, "alpha_N": 0.5}
    kw[arg] = data.draw(st.sampled_from(bad))
    _expect(lambda: y.repetitive_q_coefficients(**kw), arg)


@SETTINGS
@given(st.sampled_from(["centre_hz", "gain", "zeta", "phase_deg", "Ts", "form"]), st.data())
def test_peak_filter(arg, data):
    bad = {"centre_hz": [NAN, -1.0, 0.0, 5000.0, 9e3, True, None], "gain": [NAN, -1.0, INF, True, None],
           "zeta": BAD_POSITIVE, "phase_deg": [NAN, INF, None, "90", True], "Ts": BAD_TS,
           "form": BAD_STR}[arg]
    kw = {"centre_hz": 1000.0, "gain": 1.0, "zeta": 0.1, "phase_deg": 30.0, "Ts": TS}
    kw[arg] = data.draw(st.sampled_from(bad))
    _expect(lambda: y.peak_filter(**kw), arg)


@SETTINGS
@given(st.integers(0, 5), st.sampled_from(["nan", "magnitude", "short"]))
def test_theorem3_index_and_sensitivities(k, kind):
    n = 8
    resp = [np.exp(1j * np.linspace(0, 2, n)) * (j + 1) for j in range(6)]
    names = ["P1_f", "P2_f", "C1bar_f", "C2bar_f", "W1_f", "W2_f"]
    if kind == "magnitude" and k >= 4:
        return  # the weights may be magnitudes
    bad = resp[k].copy()
    bad = {"nan": np.r_[bad[:3], NAN, bad[4:]], "magnitude": np.abs(bad), "short": bad[:-1]}[kind]
    args = list(resp)
    args[k] = bad
    _expect(lambda: y.theorem3_index(*args), names[k])
    if k < 4 and kind != "magnitude":
        _expect(lambda: y.sensitivity_exact(*args[:4]), ["L_f", "N_f", "D_f", "Q_f"][k])


@SETTINGS
@given(st.sampled_from(BAD_INT_GE1 + [7, 100]), st.sampled_from(BAD_STR))
def test_balanced_truncation(order, method):
    sys = c2d_zoh(control.ss(control.tf([1.0], [1.0, 3.0, 2.0])), 0.05)
    _expect(lambda: balanced_truncation(sys, order), "order")
    _expect(lambda: balanced_truncation(sys, 1, method=method), "method")


@SETTINGS
@given(st.sampled_from([NAN, -0.1, 1.0, True, "0"]))
def test_check_stable_margin(margin):
    _expect(lambda: y.check_stable(control.tf([1.0], [1.0, -0.5], TS), "Q", margin=margin), "margin")


# ------------------------------------------------------------------------------ data-driven
@functools.cache
def _dd():
    Ts = 1 / 50400
    s = control.tf("s")
    vcm = control.ss(3.8e8 / s**2)
    wp = 2 * np.pi * 15000
    pzt = control.ss(wp**2 / (s**2 + 2 * 0.03 * wp * s + wp**2))
    vd, pd = control.c2d(vcm, Ts, "zoh"), control.c2d(pzt, Ts, "zoh")
    f = np.linspace(10, 19000, 30)
    R = 1e2 / (1 + (f / 100) ** 2)
    N = np.full(f.size, 1e-4)
    return f, Ts, fq.evaluate(vd, f)[None], fq.evaluate(pd, f)[None], R, N


@SETTINGS
@given(st.sampled_from(["Gv", "Gm", "R", "N", "Ts"]), st.data())
def test_dualstagedata_fields(arg, data):
    f, Ts, Gv, Gm, R, N = _dd()
    kw = {"freq_hz": f, "Ts": Ts, "Gv": Gv, "Gm": Gm, "R": R, "N": N}
    if arg in ("Gv", "Gm"):
        kw[arg] = data.draw(corrupt_frf(kw[arg]))
    elif arg == "Ts":
        kw[arg] = data.draw(st.sampled_from([b for b in BAD_TS if b is not None]))
    else:
        i = data.draw(st.integers(0, f.size - 1))
        v = kw[arg].copy()
        v[i] = data.draw(st.sampled_from([NAN, INF, -1.0]))
        kw[arg] = v
    _expect(lambda: DualStageData(**kw), arg)


@SETTINGS
@given(st.sampled_from(["n", "eta_ym", "eta_uv", "alpha", "n_iter", "tol"]), st.data())
def test_simo_problem_arguments(arg, data):
    f, Ts, Gv, Gm, R, N = _dd()
    d = DualStageData(f, Ts, Gv, Gm, R, N)
    bad = {"n": BAD_INT_GE1 + [40], "eta_ym": BAD_POSITIVE, "eta_uv": BAD_POSITIVE, "alpha": [NAN, -0.1, 1.0, True],
           "n_iter": BAD_INT_GE1, "tol": BAD_POSITIVE}[arg]
    _expect(lambda: simo_problem(d, **{arg: data.draw(st.sampled_from(bad))}), arg)


@SETTINGS
@given(st.data())
def test_margins_and_factorisations_reject_corrupt_frfs(data):
    f, Ts, Gv, _, _, _ = _dd()
    L = data.draw(corrupt_frf(Gv * 1e9))
    _expect(lambda: margins_from_frf(f, L), "L")
    G = data.draw(corrupt_frf(Gv))
    _expect(lambda: factorize_stable(f, G, Ts), "G")
    _expect(lambda: factorize_marginal(f, Gv, Ts, n_int=data.draw(st.sampled_from([-1, 2.5, NAN, True, None]))),
            "n_int")


def test_zz_report_number_of_bad_calls():
    """Runs last in this module: how many bad calls the property tests made (>= 500)."""
    print(f"\nbad-input calls checked by hypothesis: {CASES['n']}")
    assert CASES["n"] >= 500
