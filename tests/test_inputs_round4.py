"""Issue 25, round 4: a third hostile probe of the entry points (the "hidden set").

Each case gives a clear exception at the entry point (type, and a message naming the argument
and the fix) or the correct result. Every case here failed before the fixes of this round:
silently wrong results (a string ``unit_names`` split into letters, ``polyval_zinv`` with
``Ts = 0``, ``check_data_support`` on magnitudes, ``nonpositive_ranges(n_grid=0)``, bare ``NaN``
in a written ``meta`` line), hangs (a NaN ``K0`` in slycot, ``n_iter = 10**9``, a repetitive ``Q``
of period 10**8), raw tracebacks (``bounds_db`` a list, a PSD of the wrong length, an empty
system in ``peak_gain``) and misleading messages (a tab-separated CSV, a ``stab_frf`` at another
``Ts`` reported as an unsorted grid). The hypothesis tests at the end feed random malformed
``.mat`` files to ``read_mat``, random line orders to ``from_frd`` and random ``--out`` places to
the ``reproduce`` command line.
"""

from __future__ import annotations

import contextlib
import io
import json
import types
import warnings

import control
import numpy as np
import pytest
import scipy.io
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hddlib import io as hio
from hddlib import lti
from hddlib.frequency import FRFData, evaluate, log_grid

TS = 1 / 44000
OK_ROWS = "frequency_hz,a_re,a_im\n10,1,0\n20,2,0\n"
HEAD = f"# Ts = {TS!r} s\n"


def _pop(n=2, F=6, meta=None):
    rng = np.random.default_rng(4)
    f = np.geomspace(20.0, 20000.0, F)
    r = rng.standard_normal((n, F)) * 1e3 + 1j * rng.standard_normal((n, F))
    md = {"units": "nm/V", "unit_names": [f"d{i}" for i in range(n)]}
    md.update(meta or {})
    return FRFData(f, r, Ts=TS, meta=md)


def _csv(tmp_path, text, name="u.csv"):
    p = tmp_path / name
    p.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return p


# ---------------------------------------------------------------------------------------------
# read_csv / write_csv
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("sep,what", [("\t", "tab"), (";", "semicolon")])
def test_csv_other_delimiter_is_named(tmp_path, sep, what):
    p = _csv(tmp_path, HEAD + OK_ROWS.replace(",", sep))
    with pytest.raises(ValueError, match=f"{what}-separated.*comma-separated"):
        hio.read_csv(p)


def test_csv_column_suffixes_in_other_case(tmp_path):
    p = _csv(tmp_path, HEAD + "FREQUENCY_HZ,A_RE,A_IM,A_COH\n10,1,2,0.5\n20,3,4,0.25\n")
    out = hio.read_csv(p)
    assert out.meta["unit_names"] == ["A"]
    np.testing.assert_array_equal(out.response, [[1 + 2j, 3 + 4j]])
    np.testing.assert_array_equal(out.coherence, [[0.5, 0.25]])
    p = _csv(tmp_path, HEAD + "frequency_hz,b_Mag_dB,b_Phase_Deg\n10,0,90\n", "m.csv")
    np.testing.assert_allclose(hio.read_csv(p).response, [[1j]], atol=1e-15)


def test_csv_trailing_comma_names_the_empty_column(tmp_path):
    p = _csv(tmp_path, HEAD + "frequency_hz,a_re,a_im,\n10,1,0,\n")
    with pytest.raises(ValueError, match=r"column 4 .*no name.*trailing comma"):
        hio.read_csv(p)


def test_csv_digit_group_underscore_is_not_a_number(tmp_path):
    p = _csv(tmp_path, HEAD + "frequency_hz,a_re,a_im\n1_0,1,0\n")  # float("1_0") == 10.0
    with pytest.raises(ValueError, match=r"line 3, column 'frequency_hz'.*'1_0'"):
        hio.read_csv(p)


def test_csv_colon_key_line_is_named_when_Ts_is_missing(tmp_path):
    p = _csv(tmp_path, f"# Ts: {TS!r} s\n" + OK_ROWS)
    with pytest.raises(ValueError, match=r"no sampling time stated \(line 1 'Ts: \.\.\.' is read as a free comment"):
        hio.read_csv(p)
    assert hio.read_csv(p, Ts=TS).Ts == TS  # a free comment, as before


@pytest.mark.parametrize("key", ["units", "unit_names", "source"])
def test_csv_meta_line_repeating_an_own_key_is_an_error(tmp_path, key):
    p = _csv(tmp_path, HEAD + "# units = nm/V\n" + f'# meta = {{"{key}": "V"}}\n' + OK_ROWS)
    with pytest.raises(ValueError, match=rf"meta = \.\.\.' holds \['{key}'\].*carries itself"):
        hio.read_csv(p)


@pytest.mark.parametrize("bad", [3, None, 2.5, True])
def test_csv_path_of_the_wrong_type(bad):
    with pytest.raises(TypeError, match="path must be a file path"):
        hio.read_csv(bad)
    with pytest.raises(TypeError, match="path must be a file path"):
        hio.write_csv(bad, _pop())


def test_write_csv_unit_names_as_one_string_is_refused(tmp_path):
    frf = _pop(n=2)
    with pytest.raises(TypeError, match=r"unit_names must be a list.*'ab'"):
        hio.write_csv(tmp_path / "x.csv", frf, unit_names="ab")  # was split into 'a', 'b'
    with pytest.raises(TypeError, match="unit_names"):
        hio.write_mat(tmp_path / "x.mat", frf, unit_names="ab")


@pytest.mark.parametrize("value", [float("nan"), float("inf"), [1.0, float("-inf")]])
def test_written_meta_is_strict_json(tmp_path, value):
    frf = _pop(meta={"x": value, "n": np.int64(3)})
    with pytest.warns(UserWarning, match=r"\['x'\].*no NaN or infinity"):
        p = hio.write_csv(tmp_path / "x.csv", frf)
    line = next(ln for ln in p.read_text().splitlines() if ln.startswith("# meta = "))
    json.loads(line[len("# meta = "):], parse_constant=lambda c: pytest.fail(f"bare {c} in {line}"))
    assert hio.read_csv(p).meta["n"] == 3
    with pytest.warns(UserWarning, match="x"):
        q = hio.write_mat(tmp_path / "x.mat", frf)
    json.loads(str(scipy.io.loadmat(q, squeeze_me=True)["meta_json"]),
               parse_constant=lambda c: pytest.fail(f"bare {c}"))


def test_write_csv_failure_keeps_the_previous_file(tmp_path, monkeypatch):
    p = hio.write_csv(tmp_path / "x.csv", _pop())
    before = p.read_bytes()
    import csv as _csvmod

    class Boom(_csvmod.Error):
        pass

    real = _csvmod.writer

    def failing_writer(fh, *a, **k):
        w = real(fh, *a, **k)
        calls = {"n": 0}

        class W:
            def writerow(self, row):
                calls["n"] += 1
                if calls["n"] > 3:
                    raise Boom("disk full")
                return w.writerow(row)

        return W()

    monkeypatch.setattr(hio.csv, "writer", failing_writer)
    with pytest.raises(Boom):
        hio.write_csv(p, _pop(n=3))
    assert p.read_bytes() == before  # not half a file
    assert [q.name for q in tmp_path.iterdir()] == ["x.csv"]  # no temporary file left


def test_write_csv_into_a_directory_path(tmp_path):
    with pytest.raises(IsADirectoryError, match="is a directory"):
        hio.write_csv(tmp_path, _pop())


def test_write_mat_returns_the_path_it_wrote(tmp_path):
    p = hio.write_mat(tmp_path / "noext", _pop())
    assert p.name == "noext.mat" and p.is_file()  # scipy appends .mat; the old return value did not exist
    assert hio.read_mat(p).Ts == TS


# ---------------------------------------------------------------------------------------------
# read_mat
# ---------------------------------------------------------------------------------------------
def _mat(tmp_path, name="a.mat", **v):
    frf = _pop()
    base = {"freq_hz": frf.freq_hz, "response": frf.response, "Ts": TS}
    base.update(v)
    base = {k: val for k, val in base.items() if val is not None}
    scipy.io.savemat(tmp_path / name, base)
    return tmp_path / name


@pytest.mark.parametrize("Ts,match", [("2e-5", "not a number"), (np.nan, "positive, finite"), (0.0, "positive, finite"),
                                      (-1e-5, "positive, finite"), (np.inf, "positive, finite")])
def test_mat_bad_Ts_names_the_file_and_variable(tmp_path, Ts, match):
    p = _mat(tmp_path, Ts=Ts)
    with pytest.raises(ValueError, match=rf"a\.mat: 'Ts'.*{match}"):
        hio.read_mat(p)


def test_mat_units_must_be_one_string(tmp_path):
    p = _mat(tmp_path, units=np.array(["nm", "V"], dtype=object))  # read as "['nm' 'V']" before
    with pytest.raises(ValueError, match="'units' must be one string"):
        hio.read_mat(p)
    p = _mat(tmp_path, "b.mat", units=5.0)
    with pytest.raises(ValueError, match="'units' must be one string"):
        hio.read_mat(p)
    assert hio.read_mat(_mat(tmp_path, "c.mat", units="nm/V")).meta["units"] == "nm/V"


def test_mat_meta_json_repeating_an_own_key(tmp_path):
    p = _mat(tmp_path, meta_json=json.dumps({"units": "V", "averages": 8}))
    with pytest.raises(ValueError, match=r"'meta_json' holds \['units'\]"):
        hio.read_mat(p)


@pytest.mark.parametrize("kw,exc,match", [({"real_ok": "no"}, TypeError, "real_ok must be True or False"),
                                          ({"freq_key": 3}, TypeError, "freq_key must be the name"),
                                          ({"Ts_key": None}, TypeError, "Ts_key must be the name")])
def test_mat_argument_types(tmp_path, kw, exc, match):
    with pytest.raises(exc, match=match):
        hio.read_mat(_mat(tmp_path), **kw)


# ---------------------------------------------------------------------------------------------
# from_frd / to_frd / FRFData
# ---------------------------------------------------------------------------------------------
def test_from_frd_unsorted_omega_keeps_each_value_with_its_line():
    frf = _pop(n=1)
    o = np.array([3, 0, 5, 1, 4, 2])
    d = control.FrequencyResponseData(frf.response[0][o], 2 * np.pi * frf.freq_hz[o], dt=TS)
    out = hio.from_frd(d)
    np.testing.assert_allclose(out.freq_hz, frf.freq_hz, rtol=1e-15)
    np.testing.assert_array_equal(out.response, frf.response)


def test_from_frd_mixed_sampling_times_name_both():
    frf = _pop()
    a = control.FrequencyResponseData(frf.response[0], 2 * np.pi * frf.freq_hz, dt=TS)
    b = control.FrequencyResponseData(frf.response[1], 2 * np.pi * frf.freq_hz, dt=2 * TS)
    with pytest.raises(ValueError, match=r"frd\[0\] has dt=.* but frd\[1\] dt="):
        hio.from_frd([a, b])


def test_from_frd_without_any_sampling_time_says_pass_Ts():
    frf = _pop(n=1)
    d = control.FrequencyResponseData(frf.response[0], 2 * np.pi * frf.freq_hz, dt=True)
    with pytest.raises(ValueError, match=r"frd states no sampling time \(dt=True\); pass Ts="):
        hio.from_frd(d)
    assert hio.from_frd(d, Ts=TS).Ts == TS
    with pytest.raises(TypeError, match="units must be a str"):
        hio.from_frd(d, Ts=TS, units=5)


@pytest.mark.parametrize("i,exc", [(-1, IndexError), (2, IndexError), ("0", TypeError), (1.0, TypeError),
                                   (True, TypeError)])
def test_frfdata_unit_index_checked(i, exc):
    frf = _pop(n=2)
    with pytest.raises(exc, match=r"unit index|i must be an integer"):
        frf.unit(i)
    with pytest.raises(exc):
        frf.to_frd(i)
    assert frf.unit(np.int64(1)).meta["unit"] == 1


# ---------------------------------------------------------------------------------------------
# lti: evaluation and certificates
# ---------------------------------------------------------------------------------------------
EMPTY = (np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0)))


@pytest.mark.parametrize("call", [lambda: lti.freqresp(EMPTY, [100.0], Ts=TS), lambda: lti.peak_gain(EMPTY, Ts=TS)],
                         ids=["freqresp", "peak_gain"])
def test_empty_system_is_refused(call):
    with pytest.raises(ValueError, match=r"0 output\(s\) and 0 input\(s\)"):
        call()


def test_Ts_as_a_0d_array_is_a_number():
    H = lti.freqresp(([1.0], [1.0, -0.5]), [0.0], Ts=np.array(TS))
    assert H[0] == pytest.approx(2.0)
    assert lti.is_stable(([1.0], [1.0, -0.5]), Ts=np.array(TS)).radius == pytest.approx(0.5)


@pytest.mark.parametrize("kw,exc,match", [
    ({"Ts": 0.0}, ValueError, r"Ts must be a finite sampling time > 0"),  # gave sum(coef) at every f
    ({"Ts": "1e-3"}, TypeError, "Ts must be a sampling time"),
    ({"Ts": float("nan")}, ValueError, "Ts"),
    ({"freq_hz": [10.0, np.nan]}, ValueError, "freq_hz contains non-finite"),
    ({"freq_hz": "10"}, TypeError, "freq_hz must be an array"),
    ({"coef": [1.0, np.nan]}, ValueError, "coef contains non-finite"),
    ({"coef": ["a", "b"]}, TypeError, "coef must be real or complex"),
])
@pytest.mark.parametrize("method", ["horner", "powers"])
def test_polyval_zinv_checks_its_arguments(kw, exc, match, method):
    args = {"coef": [1.0, -1.0], "freq_hz": [250.0], "Ts": 1e-3}
    args.update(kw)
    with pytest.raises(exc, match=match):
        lti.polyval_zinv(args["coef"], args["freq_hz"], args["Ts"], method=method)


@pytest.mark.parametrize("n", [0, -1, 2.5, True])
def test_zinv_powers_n_checked(n):
    with pytest.raises(ValueError, match="n must be an integer >= 1"):
        lti.zinv_powers([10.0], TS, n)
    assert lti.zinv_powers([10.0], TS, 3.0).shape == (1, 3)


# ---------------------------------------------------------------------------------------------
# data-driven design entry points (every case is refused before any solve)
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dd(easy_vcm_family):
    from hddlib.datadriven import initial_controller, nyquist_lines
    from hddlib.hardware.vcm44k import TS as TSD

    plants = easy_vcm_family(2)
    f = np.union1d(log_grid(30.0, 21000.0, 140), nyquist_lines(21000.0, TSD))
    frf = FRFData(f, np.array([evaluate(p, f) for p in plants]), Ts=TSD)
    return types.SimpleNamespace(plants=plants, frf=frf, Ts=TSD, K0=initial_controller(frf))


def _design(dd, **kw):
    from hddlib.datadriven import design_single_stage

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return design_single_stage(dd.frf, kw.pop("order", 6), **kw)


@pytest.mark.parametrize("kw,exc,match", [
    ({"alpha": float("nan")}, ValueError, "alpha"), ({"alpha": 1.5}, ValueError, "alpha"),
    ({"alpha": "0.5"}, TypeError, "alpha"), ({"tol": 0.0}, ValueError, "tol"), ({"tol": "1e-6"}, TypeError, "tol"),
    ({"callback": 3}, TypeError, "callback must be callable"), ({"stop_rtol": -1.0}, ValueError, "stop_rtol"),
    ({"stop_rtol": float("nan")}, ValueError, "stop_rtol"), ({"u_var_max": "1"}, TypeError, "u_var_max"),
    ({"n_iter": 10**9}, ValueError, r"n_iter must be an integer <= 1000"),
    ({"bounds_db": [6.0]}, TypeError, "bounds_db must be a dict"),
    ({"bounds_db": {"S": "6"}}, TypeError, r"bounds_db\['S'\] must be a number"),
    ({"bounds_db": {"S": True}}, TypeError, r"bounds_db\['S'\] must be a number"),
    ({"runout_psd": np.ones(3)}, ValueError, r"runout_psd must be a number or hold one value per line"),
    ({"runout_psd": "flat"}, TypeError, "runout_psd must be a real PSD"),
    ({"noise_psd": 1 + 1j}, TypeError, "noise_psd must be a real PSD"),
])
def test_design_arguments_named_before_the_data_support_verdict(dd, kw, exc, match):
    # these lines fail check_data_support: each bad argument used to be hidden behind its refusal
    with pytest.raises(exc, match=match):
        _design(dd, **kw)


def test_K0_with_nan_coefficients_is_refused_not_a_hang(dd):
    K0 = control.tf([np.nan, 1.0], [1.0, -0.5], dd.Ts)  # slycot's td04ad never returned
    with pytest.raises(ValueError, match=r"K0 is not a usable controller.*non-finite"):
        _design(dd, K0=K0)
    improper = control.tf([1.0, 0.0, 0.0], [1.0, -0.5], dd.Ts)
    with pytest.raises(ValueError, match=r"K0 is not a usable controller.*improper"):
        _design(dd, K0=improper)


def test_stab_frf_at_another_Ts_or_on_the_same_lines(dd):
    f, G = dd.frf.freq_hz, dd.frf.response
    other = FRFData(f[:5], G[:, :5], Ts=dd.Ts * 0.99)
    with pytest.raises(ValueError, match=r"stab_frf\.Ts = .* differs from frf\.Ts"):  # was "not increasing"
        _design(dd, stab_frf=other)
    same = FRFData(f[:5], G[:, :5], Ts=dd.Ts)
    with pytest.raises(ValueError, match=r"stab_frf repeats 5 line\(s\) of frf"):
        _design(dd, stab_frf=same)


def test_bounds_weight_with_unspecified_timebase(dd):
    W = control.tf([1.0, 0.0], [1.0, -0.5], True)
    with pytest.raises(TypeError, match=r"bounds_db\['T'\] as an LTI weight.*numeric dt"):
        _design(dd, bounds_db={"S": 6.0, "T": W})


@pytest.mark.parametrize("n_dense,exc", [("10", TypeError), (10**9, ValueError), (1, ValueError)])
def test_verify_n_dense_checked(dd, n_dense, exc):
    from hddlib.datadriven import verify_single_stage

    with pytest.raises(exc, match="n_dense"):
        verify_single_stage(dd.K0, dd.plants, n_dense=n_dense)


def test_check_data_support_refuses_magnitudes_and_4d(dd):
    from hddlib.datadriven.grids import check_data_support

    f, G = dd.frf.freq_hz, dd.frf.response
    with pytest.raises(TypeError, match="G must be complex"):  # magnitudes: every phase step reads 0
        check_data_support(f, np.abs(G), dd.Ts, action="report")
    with pytest.raises(ValueError, match=r"G must be \(F,\), \(l, F\) or \(l, n_in, F\)"):
        check_data_support(f, G[None, None], dd.Ts, action="report")


@pytest.mark.parametrize("kw,exc,match", [({"f_last": float("nan")}, ValueError, "f_last must be a finite"),
                                          ({"n": 0}, ValueError, "n must be an integer >= 1"),
                                          ({"n": "3"}, TypeError, "n must be an integer"),
                                          ({"top": "0.9"}, TypeError, "top")])
def test_nyquist_lines_arguments(kw, exc, match):
    from hddlib.datadriven.grids import nyquist_lines

    args = {"f_last": 21000.0, "Ts": TS}
    args.update(kw)
    with pytest.raises(exc, match=match):
        nyquist_lines(**args)


@pytest.mark.parametrize("kw,match", [({"step_hz": 0.0}, "step_hz must be > 0"), ({"step_hz": -1.0}, "step_hz"),
                                      ({"n": 0}, "n must be an integer >= 1"),
                                      ({"ranges": [(np.nan, 200.0)]}, r"ranges\[0\]\[0\]"),
                                      ({"step_hz": 1e-6, "ranges": [(100.0, 2e5)]}, "more than 1000000 lines")])
def test_dense_lines_arguments(kw, match):
    from hddlib.datadriven.grids import dense_lines

    args = {"ranges": [(100.0, 200.0)]}
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        dense_lines(**args)
    assert dense_lines([(200.0, 100.0)]).size == 0  # an empty range holds no line (as before)


# ---------------------------------------------------------------------------------------------
# Youla, over-bound, hardware
# ---------------------------------------------------------------------------------------------
def test_tf_zinv_and_ss_zinv_need_a_sampling_time():
    from hddlib.youla import ss_zinv, tf_zinv

    for fn in (tf_zinv, ss_zinv):
        with pytest.raises(ValueError, match="Ts must be a positive"):
            fn([1.0], [1.0, -0.5], 0)  # tf_zinv(..., 0) was a continuous-time 1/(s - 0.5)-like object
        with pytest.raises(TypeError, match="Ts"):
            fn([1.0], [1.0, -0.5], None)


def test_repetitive_q_period_far_too_long_is_refused_at_once():
    from hddlib.youla import repetitive_q

    with pytest.raises(ValueError, match=r"N=100000000: the repetitive Q has order 100000000, above MAX_SS_ORDER"):
        repetitive_q(10**8, 1, 0.9, TS)


@pytest.mark.parametrize("kw,exc", [({"max_degree": "5"}, TypeError), ({"max_degree": 0}, ValueError),
                                    ({"tol": -1.0}, ValueError)])
def test_relative_degree_arguments(kw, exc):
    from hddlib.youla import relative_degree

    with pytest.raises(exc, match="max_degree|tol"):
        relative_degree(control.tf([1.0], [1.0, -0.5], TS), **kw)
    with pytest.raises(ValueError, match="SISO"):
        relative_degree(control.ss([[0.5]], [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]], TS))


def test_nonpositive_ranges_needs_a_grid_that_resolves_the_polynomial():
    from hddlib.overbound.spectral import nonpositive_ranges

    c = [1.0, 0.9]  # 1 + 1.8 cos w: negative near pi
    assert nonpositive_ranges(c)  # found
    for n_grid in (0, 1, 3):  # n_grid=0 reported no negative range: a positive spectrum
        with pytest.raises(ValueError, match="n_grid"):
            nonpositive_ranges(c, n_grid=n_grid)


def test_model_response_noncausal_den_refused():
    from hddlib.overbound.nominal import model_response

    with pytest.raises(ValueError, match="den must start with a nonzero constant term"):
        model_response([1.0], [0.0, 1.0], [100.0], TS)


def test_overbound_g_range_and_tie_break_checked():
    from hddlib.overbound.bounds import overbound

    f = np.geomspace(100, 10000, 30)
    lo = np.full(30, 0.1)
    with pytest.raises(ValueError, match="g_lo=5.0 .* must be below g_hi=1.0"):
        overbound(f, TS, lo, lo * 2, lo * 3, 4, g_lo=5.0, g_hi=1.0)
    with pytest.raises(ValueError, match="g_lo"):
        overbound(f, TS, lo, lo * 2, lo * 3, 4, g_lo=-1.0)
    with pytest.raises(TypeError, match="tie_break must be True or False"):
        overbound(f, TS, lo, lo * 2, lo * 3, 4, tie_break="no")


def test_robust_loop_with_plant_and_controller_at_different_Ts():
    from hddlib.overbound.robust import closed_loop_stable, complementary_sensitivity

    P = control.tf([0.1], [1.0, -0.5], TS)
    K = control.tf([1.0], [1.0, -0.5], 2 * TS)
    with pytest.raises(ValueError, match=r"P has dt=.* but K dt=.*share one sampling time"):
        complementary_sensitivity(P, K, [100.0])  # was: a Nyquist error about K's grid
    with pytest.raises(ValueError, match="share one sampling time"):
        closed_loop_stable(P, K)
    with pytest.raises(ValueError, match="discrete"):
        closed_loop_stable(control.tf([1.0], [1.0, 1.0]), control.tf([1.0], [1.0, 2.0]))


def test_draw_factors_needs_a_generator():
    from hddlib.hardware.population import draw_factors

    with pytest.raises(TypeError, match="rng must be a numpy.random.Generator"):
        draw_factors(3, 0)
    assert draw_factors(3, np.random.default_rng(0)).freq.shape == (3,)


def test_simulate_ss_with_a_transfer_function_says_realise_it():
    from hddlib.hardware.servo import simulate_ss

    G = control.tf([0.1], [1.0, -0.5], TS)
    with pytest.raises(TypeError, match=r"realise a transfer function first"):  # was an OSError about indices
        simulate_ss(G, np.ones(4))
    assert simulate_ss(control.ss(G), np.ones(4)).shape == (4, 1)


# ---------------------------------------------------------------------------------------------
# reproduce command line: --out inside an earlier run, the metrics lock in the way
# ---------------------------------------------------------------------------------------------
def _main(argv):
    from hddlib.__main__ import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code
    return rc, err.getvalue()


def test_out_inside_a_part_directory_of_an_earlier_run(fake_parts, tmp_path):
    fake_parts()
    assert _main(["reproduce", "a", "b", "--out", str(tmp_path), "--workers", "1"])[0] == 0
    for inner in (tmp_path / "a", tmp_path / "a" / "sub"):
        rc, err = _main(["reproduce", "b", "--out", str(inner), "--workers", "1"])
        assert rc == 2 and len(err.splitlines()) == 1
        assert "inside" in err and "part 'a'" in err
    assert not (tmp_path / "a" / "metrics.json").exists()
    assert (tmp_path / "a" / "fig1.png").read_text() == "a"


def test_default_fake_parts_run_in_worker_processes(fake_parts, tmp_path):
    """The command line's default on two cores is --workers 2: the fake parts (conftest.py) are
    importable by the spawned workers, so a property example without --workers runs them."""
    fake_parts()
    rc, err = _main(["reproduce", "a", "b", "--out", str(tmp_path), "--workers", "2"])
    assert rc == 0, err
    assert (tmp_path / "a" / "fig1.png").read_text() == "a" and (tmp_path / "b" / "fig1.png").read_text() == "b"
    assert json.loads((tmp_path / "metrics.json").read_text())["b"]["metrics"]["v"]["value"] == 1.0


def test_metrics_lock_that_is_a_directory_is_refused_up_front(fake_parts, tmp_path):
    fake_parts()
    (tmp_path / ".metrics.json.lock").mkdir()
    rc, err = _main(["reproduce", "a", "--out", str(tmp_path), "--workers", "1"])  # was a raw IsADirectoryError
    assert rc == 2 and ".metrics.json.lock exists and is not a file" in err and "Traceback" not in err
    assert not (tmp_path / "a").exists()


# ---------------------------------------------------------------------------------------------
# hypothesis: random malformed .mat files, FRD line orders, --out places
# ---------------------------------------------------------------------------------------------
PROP = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

_arr = st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=6).map(np.array),
    st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=6).map(lambda v: np.array(v) + 1j * np.array(v[::-1])),
    st.integers(-5, 5).map(np.array),
    st.text(max_size=5),
    st.just(np.zeros((2, 3, 2))),
    st.lists(st.text(max_size=3), min_size=1, max_size=3).map(lambda v: np.array(v, dtype=object)),
)
_var = st.one_of(st.none(), _arr)


@PROP
@given(freq=_var, resp=_var, Ts=_var, units=_var, names=_var, coh=_var, meta=st.one_of(
    st.none(), st.sampled_from(['{"a": 1}', "[1]", "{bad", '{"units": "V"}', '{"x": NaN}'])))
def test_property_read_mat_random_variables(tmp_path, freq, resp, Ts, units, names, coh, meta):
    """read_mat returns a valid FRFData or raises ValueError naming the file, whatever the variables."""
    var = {k: v for k, v in dict(freq_hz=freq, response=resp, Ts=Ts, units=units, unit_names=names,
                                  coherence=coh, meta_json=meta).items() if v is not None}
    p = tmp_path / "r.mat"
    try:
        scipy.io.savemat(p, var)
    except Exception:  # noqa: BLE001 - scipy cannot write some of these; nothing to read then
        return
    try:
        out = hio.read_mat(p)
    except ValueError as e:
        assert str(p) in str(e) or "Ts" in str(e)
        return
    assert isinstance(out, FRFData)
    assert out.Ts is not None and np.isfinite(out.Ts) and out.Ts > 0
    assert np.all(np.diff(out.freq_hz) > 0) and np.all(np.isfinite(out.response))
    assert np.iscomplexobj(out.response) and isinstance(out.meta["units"], str)


@PROP
@given(perm=st.permutations(range(6)), dt=st.sampled_from([TS, True, None, 0]), Ts_arg=st.booleans())
def test_property_from_frd_any_line_order(perm, dt, Ts_arg):
    frf = _pop(n=1)
    o = np.array(perm)
    d = control.FrequencyResponseData(frf.response[0][o], 2 * np.pi * frf.freq_hz[o], dt=dt)
    kw = {"Ts": TS} if Ts_arg else {}
    if dt == 0 or (dt is not TS and not Ts_arg):
        with pytest.raises(ValueError, match=r"dt=0|no sampling time"):
            hio.from_frd(d, **kw)
        return
    out = hio.from_frd(d, **kw)
    np.testing.assert_allclose(out.freq_hz, frf.freq_hz, rtol=1e-14)
    np.testing.assert_array_equal(out.response, frf.response)
    assert out.Ts == TS


_PLACE = st.sampled_from(["fresh", "run", "run/a", "run/a/x", "run/b/y/z", "run/.a.partial-q", "file",
                          "file/sub", "run/metrics.json", "lockdir"])


@settings(max_examples=40, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(place=_PLACE, parts=st.lists(st.sampled_from(["a", "b", "all", "zz"]), min_size=0, max_size=3),
       workers=st.sampled_from(["1", "0", "x", None]))
def test_property_reproduce_out_places(fake_parts, tmp_path_factory, place, parts, workers):
    """Wherever --out points, reproduce either refuses with one line (exit 2) before any part
    runs, or writes a complete run whose metrics.json is strict JSON; an earlier run is never
    changed by a refused one."""
    fake_parts()
    root = tmp_path_factory.mktemp("out")
    assert _main(["reproduce", "--out", str(root / "run"), "--workers", "1"])[0] == 0
    (root / "file").write_text("x")
    (root / "lockdir" / ".metrics.json.lock").mkdir(parents=True)
    before = {p: p.read_bytes() for p in (root / "run").rglob("*") if p.is_file()}
    argv = ["reproduce", *parts, "--out", str(root / place)] + ([] if workers is None else ["--workers", workers])
    rc, err = _main(argv)
    if rc == 0:
        out = root / place
        text = (out / "metrics.json").read_text()
        json.loads(text, parse_constant=lambda c: pytest.fail(f"bare {c}"))
        assert not place.startswith("run/")  # never inside the earlier run's parts
    else:
        assert rc == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, (argv, err)
        after = {p: p.read_bytes() for p in (root / "run").rglob("*") if p.is_file()}
        assert after == before



# --- sizes known before any work (left open by the probe, closed here) -----------------------------
def test_grid_sizes_are_bounded_before_memory_is_taken():
    from hddlib.frequency import MAX_GRID_LINES, linear_grid, log_grid

    for fn in (linear_grid, log_grid):
        with pytest.raises(ValueError, match="n"):
            fn(1.0, 10.0, MAX_GRID_LINES + 1)
        assert fn(1.0, 10.0, 3).size == 3


def test_population_sizes_are_bounded():
    from hddlib.hardware import population as pop

    with pytest.raises(ValueError, match="draw_lot"):
        pop.dual_stage_sets(pop.MAX_UNITS + 1)
    with pytest.raises(ValueError, match="n_arms \\* n_per_arm"):
        pop.suspension_population(1000, 1000)


def test_measure_frf_refuses_a_record_it_cannot_hold():
    import control

    from hddlib.frequency import linear_grid
    from hddlib.hardware import rig

    P = control.tf([0.1], [1.0, -0.9], 1e-4)
    with pytest.raises(ValueError, match="n_avg=10000000"):
        rig.measure_frf(P, linear_grid(100.0, 1000.0, 10), 1e-4, n_avg=10**7)
