"""Issue 25: bad input gets a clear exception at the entry point; nothing returns a silently wrong
result (hddlib.io readers, check_data_support, evaluation at a pole, spectral_sample, widgets).

Each test failed on the code before the fix. The hypothesis tests at the end feed random,
malformed CSV files to ``read_csv``: it returns a valid FRFData or raises ``ValueError``, and
never returns a sampling time other than the one the header (or the caller) states.
"""

import json
import string
import warnings

import control
import numpy as np
import pytest
import scipy.io
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hddlib import io as hio
from hddlib.frequency import FRFData, evaluate

TS = 1 / 44000
FS = 44000.0


def _pop(n=2, F=8, seed=0, coherence=False, meta=None):
    rng = np.random.default_rng(seed)
    f = np.geomspace(20.0, 20000.0, F)
    r = rng.standard_normal((n, F)) * 1e3 + 1j * rng.standard_normal((n, F))
    md = {"units": "nm/V", "unit_names": [f"d{i}" for i in range(n)]}
    md.update(meta or {})
    coh = rng.uniform(0.5, 1.0, (n, F)) if coherence else None
    return FRFData(f, r, Ts=TS, coherence=coh, meta=md)


def _write(tmp_path, text, name="u.csv", mode="w"):
    p = tmp_path / name
    if mode == "wb":
        p.write_bytes(text)
    else:
        p.write_text(text, encoding="utf-8")
    return p


OK_ROWS = "frequency_hz,a_re,a_im\n10,1,0\n20,2,0\n"


# ---------------------------------------------------------------------------------------------
# read_csv: a header key comes from the header only, once; comments never set keys
# ---------------------------------------------------------------------------------------------
def test_csv_comment_looking_like_Ts_does_not_set_Ts(tmp_path):
    frf = _pop()
    p = hio.write_csv(tmp_path / "x.csv", frf, comment="Ts = 2e-05 s (the old rig), units = V")
    back = hio.read_csv(p)
    assert back.Ts == TS  # was 2e-05: the comment was read as the header
    assert back.meta["units"] == "nm/V"
    # the comment is still in the file, marked as a note
    assert any("Ts = 2e-05 s (the old rig)" in ln for ln in p.read_text().splitlines())


def test_csv_comment_looking_like_units_does_not_replace_units(tmp_path):
    p = hio.write_csv(tmp_path / "x.csv", _pop(), comment="units = V (before the gain change)")
    back = hio.read_csv(p)
    assert back.meta["units"] == "nm/V"


def test_csv_repeated_Ts_line_is_an_error(tmp_path):
    text = f"# Ts = {TS!r} s\n# Ts = 2e-05 s\n" + OK_ROWS
    with pytest.raises(ValueError, match=r"Ts.*(twice|more than once|repeat)"):
        hio.read_csv(_write(tmp_path, text))
    # a pasted units line as well
    with pytest.raises(ValueError, match=r"units.*(twice|more than once|repeat)"):
        hio.read_csv(_write(tmp_path, f"# Ts = {TS!r} s\n# units = nm/V\n# units = V\n" + OK_ROWS))


def test_csv_key_line_among_the_data_is_an_error(tmp_path):
    text = f"# Ts = {TS!r} s\n" + OK_ROWS + "# Ts = 2e-05 s\n"
    with pytest.raises(ValueError, match="after the column header"):
        hio.read_csv(_write(tmp_path, text))


def test_csv_file_of_the_previous_write_csv_still_reads(tmp_path):
    # the layout written before this change: a plain comment line after the key lines
    text = (f"# hddlib FRF v1\n# Ts = {TS:.17g} s\n# units = nm/A\n# format = reim\n"
            "# VCM current -> head position\n" + OK_ROWS)
    back = hio.read_csv(_write(tmp_path, text))
    assert back.Ts == TS and back.meta["units"] == "nm/A"


def test_csv_plain_comment_is_written_as_before(tmp_path):
    # the book prints these lines (own_drive.ipynb): unchanged for a comment that is no key line
    p = hio.write_csv(tmp_path / "x.csv", _pop(), comment="VCM current -> head position")
    assert p.read_text().splitlines()[4] == "# VCM current -> head position"


# ---------------------------------------------------------------------------------------------
# read_csv: clear messages
# ---------------------------------------------------------------------------------------------
def test_csv_header_without_data_rows(tmp_path):
    with pytest.raises(ValueError, match="no data rows"):
        hio.read_csv(_write(tmp_path, f"# Ts = {TS!r} s\nfrequency_hz,a_re,a_im\n"))


def test_csv_ragged_row_names_the_line(tmp_path):
    text = f"# Ts = {TS!r} s\nfrequency_hz,a_re,a_im\n10,1,0\n20,2\n30,3,0\n"
    with pytest.raises(ValueError, match=r"line 4 has 2 cells.*3"):
        hio.read_csv(_write(tmp_path, text))
    text = f"# Ts = {TS!r} s\nfrequency_hz,a_re,a_im\n10,1,0,7\n"
    with pytest.raises(ValueError, match=r"line 3 has 4 cells"):
        hio.read_csv(_write(tmp_path, text))


def test_csv_utf8_bom_is_accepted(tmp_path):
    p = hio.write_csv(tmp_path / "x.csv", _pop())
    q = _write(tmp_path, b"\xef\xbb\xbf" + p.read_bytes(), name="bom.csv", mode="wb")
    back = hio.read_csv(q)
    assert back.Ts == TS and back.meta["units"] == "nm/V"
    # also before a file without a header
    q2 = _write(tmp_path, b"\xef\xbb\xbf" + OK_ROWS.encode(), name="bom2.csv", mode="wb")
    assert hio.read_csv(q2, Ts=TS).n_units == 1


def test_csv_not_utf8_text(tmp_path):
    with pytest.raises(ValueError, match="UTF-8"):
        hio.read_csv(_write(tmp_path, b"\xff\xfe\x00frequency_hz", mode="wb"))


def test_csv_nan_in_one_line_names_the_line_and_column(tmp_path):
    text = f"# Ts = {TS!r} s\nfrequency_hz,a_re,a_im\n10,1,0\n20,nan,0\n"
    with pytest.raises(ValueError, match=r"line 4.*a_re.*20 Hz"):
        hio.read_csv(_write(tmp_path, text))


def test_frfdata_nan_in_one_line_names_the_argument_and_line():
    r = np.ones((2, 3), complex)
    r[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"response.*unit 1.*index 2.*30 Hz"):
        FRFData([10.0, 20.0, 30.0], r, Ts=TS)
    with pytest.raises(ValueError, match=r"freq_hz.*index 1"):
        FRFData([10.0, np.nan, 30.0], np.ones(3), Ts=TS)


def test_validate_frf_nan_response_names_argument_and_line():
    with pytest.raises(ValueError, match=r"response.*unit 0.*line 1.*20 Hz"):
        hio.validate_frf([10.0, 20.0], [[1.0, np.nan]], TS)


def test_validate_frf_2d_frequency_must_be_1d():
    f = np.array([[10.0, 20.0], [10.0, 20.0]])
    with pytest.raises(ValueError, match="1-D"):
        hio.validate_frf(f, np.ones((1, 4)), TS)


# ---------------------------------------------------------------------------------------------
# coherence and meta survive CSV and .mat round trips
# ---------------------------------------------------------------------------------------------
META = {"excitation": "stepped sine", "averages": 8, "seed": 140, "temperature_C": 25.5,
        "notes": ["warm", "arm 2"]}


@pytest.mark.parametrize("fmt", ["reim", "magphase"])
def test_csv_round_trips_coherence_and_meta(tmp_path, fmt):
    frf = _pop(coherence=True, meta=META)
    back = hio.read_csv(hio.write_csv(tmp_path / "x.csv", frf, fmt=fmt))
    np.testing.assert_array_equal(back.coherence, frf.coherence)
    for k, v in META.items():
        assert back.meta[k] == v
    assert back.Ts == TS and back.meta["units"] == "nm/V"


def test_csv_coherence_for_some_units_only_is_an_error(tmp_path):
    text = f"# Ts = {TS!r} s\nfrequency_hz,a_re,a_im,a_coh,b_re,b_im\n10,1,0,0.9,1,0\n"
    with pytest.raises(ValueError, match=r"coherence columns \(<name>_coh\) for units \['a'\] only"):
        hio.read_csv(_write(tmp_path, text))


def test_csv_meta_that_json_cannot_hold_warns(tmp_path):
    frf = _pop(meta={"model": object()})
    with pytest.warns(UserWarning, match="model"):
        hio.write_csv(tmp_path / "x.csv", frf)


def test_mat_round_trips_coherence_and_meta(tmp_path):
    frf = _pop(coherence=True, meta=META)
    back = hio.read_mat(hio.write_mat(tmp_path / "x.mat", frf))
    np.testing.assert_array_equal(back.coherence, frf.coherence)
    for k, v in META.items():
        assert back.meta[k] == v


# ---------------------------------------------------------------------------------------------
# read_mat
# ---------------------------------------------------------------------------------------------
def test_mat_real_response_needs_real_ok(tmp_path):
    frf = _pop()
    scipy.io.savemat(tmp_path / "r.mat", {"freq_hz": frf.freq_hz, "response": np.abs(frf.response),
                                          "Ts": TS})
    with pytest.raises(ValueError, match="real_ok=True"):
        hio.read_mat(tmp_path / "r.mat")
    back = hio.read_mat(tmp_path / "r.mat", real_ok=True)
    np.testing.assert_array_equal(back.response, np.abs(frf.response))


def test_mat_Ts_as_a_vector(tmp_path):
    frf = _pop()
    scipy.io.savemat(tmp_path / "a.mat", {"freq_hz": frf.freq_hz, "response": frf.response,
                                          "Ts": np.array([[TS]])})
    assert hio.read_mat(tmp_path / "a.mat").Ts == TS
    scipy.io.savemat(tmp_path / "b.mat", {"freq_hz": frf.freq_hz, "response": frf.response,
                                          "Ts": np.array([TS, 2 * TS])})
    with pytest.raises(ValueError, match=r"Ts.*2 values"):
        hio.read_mat(tmp_path / "b.mat")


def test_mat_not_a_mat_file(tmp_path):
    p = hio.write_csv(tmp_path / "x.mat", _pop())  # a CSV file named .mat
    with pytest.raises(ValueError, match="not a MATLAB .mat file"):
        hio.read_mat(p)
    (tmp_path / "e.mat").write_bytes(b"")
    with pytest.raises(ValueError, match="not a MATLAB .mat file"):
        hio.read_mat(tmp_path / "e.mat")


def test_mat_2d_frequency_must_be_1d(tmp_path):
    frf = _pop(F=4)
    scipy.io.savemat(tmp_path / "f.mat", {"freq_hz": np.vstack([frf.freq_hz, frf.freq_hz]),
                                          "response": np.ones((1, 8), complex), "Ts": TS})
    with pytest.raises(ValueError, match="1-D"):
        hio.read_mat(tmp_path / "f.mat")


# ---------------------------------------------------------------------------------------------
# from_frd: continuous FRDs are not sampled measurements
# ---------------------------------------------------------------------------------------------
def test_from_frd_continuous_with_Ts_raises():
    frf = _pop(n=1)
    cont = control.FrequencyResponseData(frf.response[0], 2 * np.pi * frf.freq_hz, dt=0)
    with pytest.raises(ValueError, match=r"dt=0.*dt=Ts"):
        hio.from_frd(cont, Ts=TS)


def test_from_frd_continuous_mixed_with_sampled_raises():
    frf = _pop(n=2)
    sampled, _ = hio.to_frd(frf)
    cont = control.FrequencyResponseData(frf.response[1], 2 * np.pi * frf.freq_hz, dt=0)
    with pytest.raises(ValueError, match=r"frd\[1\].*dt=0"):
        hio.from_frd([sampled, cont])


# ---------------------------------------------------------------------------------------------
# check_data_support: every numeric argument checked
# ---------------------------------------------------------------------------------------------
def _support_data():
    f = np.linspace(100.0, 21970.0, 400)
    G = 1.0 / (1j * f / 1000.0 + 1.0)
    return f, G


@pytest.mark.parametrize("kw", ["nyquist_fraction", "max_phase_step_deg", "max_peak_ratio_db"])
def test_check_data_support_nan_tolerance_raises(kw):
    from hddlib.datadriven.grids import check_data_support

    f, G = _support_data()
    with pytest.raises(ValueError, match=kw):
        check_data_support(f, G, TS, action="raise", **{kw: float("nan")})


@pytest.mark.parametrize("kw,val", [("max_phase_step_deg", 0.0), ("max_phase_step_deg", -5.0),
                                    ("max_peak_ratio_db", 0.0), ("max_peak_ratio_db", -1.0),
                                    ("max_phase_step_deg", 400.0), ("nyquist_fraction", 1.5)])
def test_check_data_support_out_of_range_tolerance_raises(kw, val):
    from hddlib.datadriven.grids import check_data_support

    f, G = _support_data()
    G = G * np.exp(-1j * np.pi * f / 2000)  # phase steps that the check flags
    with pytest.raises(ValueError, match=kw):
        check_data_support(f, G, TS, action="report", **{kw: val})


def test_check_data_support_nonfinite_G_raises():
    from hddlib.datadriven.grids import check_data_support

    f, G = _support_data()
    G = G.copy()
    G[3] = np.nan
    with pytest.raises(ValueError, match="G"):
        check_data_support(f, G, TS, action="report")


def test_check_data_support_type_errors():
    from hddlib.datadriven.grids import check_data_support

    f, G = _support_data()
    with pytest.raises(TypeError, match="max_phase_step_deg"):
        check_data_support(f, G, TS, max_phase_step_deg="20")


# ---------------------------------------------------------------------------------------------
# a state-space (or filter) evaluated at a pole on the grid
# ---------------------------------------------------------------------------------------------
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_evaluate_continuous_integrator_at_0_Hz_raises():
    G = control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]])  # 1/s
    with pytest.raises(ValueError, match=r"pole.*0 Hz"):
        evaluate(G, [0.0, 10.0])


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_evaluate_discrete_double_integrator_at_0_Hz_raises():
    P = control.c2d(control.tf([1.0], [1.0, 0.0, 0.0]), TS)  # poles at z = 1
    for sys in (control.ss(P), P):
        with pytest.raises(ValueError, match=r"pole.*0 Hz"):
            evaluate(sys, [0.0, 100.0])


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_evaluate_undamped_mode_on_the_grid_raises():
    w = 2 * np.pi * 1000.0
    G = control.ss([[0.0, 1.0], [-w * w, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    with pytest.raises(ValueError, match=r"pole.*1000 Hz"):
        evaluate(G, [500.0, 1000.0, 2000.0])
    # beside the pole the response is returned (large, finite)
    assert np.all(np.isfinite(evaluate(G, [999.0, 1001.0])))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_servo_frequency_response_at_pole_raises():
    from hddlib.hardware.servo import frequency_response

    P = control.ss(control.c2d(control.tf([1.0], [1.0, 0.0, 0.0]), TS))
    with pytest.raises(ValueError, match=r"pole.*0 Hz"):
        frequency_response(P, [0.0, 100.0])
    assert np.all(np.isfinite(frequency_response(P, [1.0, 100.0])))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_zinv_response_at_pole_raises():
    from hddlib.youla import zinv_response

    N = 40
    den = np.zeros(N + 1)
    den[0], den[N] = 1.0, -1.0  # 1 / (1 - z^-N): poles at every harmonic k / (N Ts)
    harm = np.arange(1, 5) / (N * TS)
    with pytest.raises(ValueError, match=r"pole.*1100 Hz"):
        zinv_response([1.0], den, harm, TS)
    with pytest.raises(ValueError, match="pole"):
        zinv_response([1.0], [1.0, -1.0], [0.0, 10.0], TS)  # integrator at DC
    assert np.all(np.isfinite(zinv_response([1.0], den, harm + 3.0, TS)))


def test_spectral_sample_nan_min_df_raises():
    from hddlib.hardware.disturbances import spectral_sample

    psd = lambda f: np.ones_like(f)  # noqa: E731
    for bad in (float("nan"), -1.0, 0.0, float("inf")):
        with pytest.raises(ValueError, match="min_df_hz"):
            spectral_sample(psd, 64, TS, 0, min_df_hz=bad)
    with pytest.raises(TypeError, match="min_df_hz"):
        spectral_sample(psd, 64, TS, 0, min_df_hz="1")
    with pytest.raises(TypeError, match="psd"):
        spectral_sample(None, 64, TS, 0)
    assert spectral_sample(psd, 64, TS, 0, min_df_hz=10.0).shape == (64,)


# ---------------------------------------------------------------------------------------------
# widgets
# ---------------------------------------------------------------------------------------------
def test_sliderspec_rejects_a_set():
    from hddlib.widgets import SliderSpec

    for bad in ({0.1, 0.2, 0.3}, frozenset({1, 2}), {"a": 1, "b": 2}, (x for x in [1, 2])):
        with pytest.raises(TypeError, match="list/tuple/array"):
            SliderSpec("alpha", bad, "pole radius")
    assert SliderSpec("alpha", np.array([0.1, 0.2]), "pole radius").values == (0.1, 0.2)
    assert SliderSpec("alpha", range(3), "pole radius").values == (0, 1, 2)


def test_frames_reject_non_png_bytes():
    from hddlib.widgets import Frames, SliderSpec

    s = SliderSpec("alpha", [0.1], "pole radius")
    with pytest.raises(ValueError, match="PNG"):
        Frames((s,), {(0,): b"GIF89a..."})
    with pytest.raises(TypeError, match="bytes"):
        Frames((s,), {(0,): "not bytes"})


def test_render_frames_dpi_and_max_frames_types():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hddlib.widgets import SliderSpec, render_frames

    def draw(a):
        fig, ax = plt.subplots(figsize=(2, 1))
        ax.plot([0, a])
        return fig

    s = SliderSpec("a", [1.0], "a")
    with pytest.raises(TypeError, match="dpi"):
        render_frames(draw, s, dpi="90")
    with pytest.raises(TypeError, match="max_frames"):
        render_frames(draw, s, max_frames=None)
    with pytest.raises(TypeError, match="dpi"):
        render_frames(draw, s, dpi=True)


# ---------------------------------------------------------------------------------------------
# hypothesis: random, malformed CSV files
# ---------------------------------------------------------------------------------------------
PROP = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

T0 = 2.2727272727272726e-05  # the true sampling time stated by the good header line
T1 = 2e-05  # a decoy


def _read_or_valueerror(path, **kw):
    """read_csv's result, or None if it raised ValueError (any other exception fails)."""
    try:
        out = hio.read_csv(path, **kw)
    except ValueError:
        return None
    assert isinstance(out, FRFData)
    assert np.all(np.isfinite(out.response)) and np.all(np.diff(out.freq_hz) > 0)
    return out


@PROP
@given(data=st.binary(max_size=400))
def test_property_random_bytes(tmp_path, data):
    p = tmp_path / "rb.csv"
    p.write_bytes(data)
    out = _read_or_valueerror(p, Ts=T0)
    if out is not None:
        assert out.Ts == T0


_cell = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**6, 10**6).map(str),
    st.sampled_from(["", "abc", "1e", "0x10", " 1.5 ", "nan", "-inf", "1,2", '"3"', "#", "1_0", "\x00"]),
    st.text(alphabet=string.printable, max_size=6),
)
_free_line = st.one_of(
    st.text(max_size=40),
    st.lists(_cell, max_size=6).map(",".join),
    st.sampled_from(["", "   ", "#", "# ", "frequency_hz,a_re,a_im", "frequency_hz,a_mag_db,a_phase_deg",
                     "frequency_hz", "frequency_hz,a_re"]),
)


@PROP
@given(lines=st.lists(_free_line, max_size=12), header_ts=st.booleans(), use_arg=st.booleans())
def test_property_random_lines(tmp_path, lines, header_ts, use_arg):
    head = [f"# Ts = {T0!r} s"] if header_ts else []
    p = tmp_path / "rl.csv"
    p.write_bytes("\n".join(head + lines).encode("utf-8", "surrogatepass"))
    out = _read_or_valueerror(p, **({"Ts": T0} if use_arg else {}))
    if out is not None:
        assert out.Ts == T0  # the only Ts key line the file can hold states T0


def _good_rows(n_rows, fmt):
    f = [float(x) for x in np.linspace(10.0, 20000.0, n_rows)]
    if fmt == "reim":
        return [f"{x!r},{1.0 + i!r},{-0.5 * i!r}" for i, x in enumerate(f)]
    return [f"{x!r},{-3.0 * i!r},{-10.0 * i!r}" for i, x in enumerate(f)]


_decoy = st.sampled_from([
    f"# note: Ts = {T1!r} s", f"# measured at Ts = {T1!r} s", "# units: V", f"# the Ts = {T1!r} line is old",
    "# sampling 50 kHz", "# hddlib FRF v1", "# format is reim", "#", "# meta is none", "",
])
_key_decoy = st.sampled_from([f"# Ts = {T1!r} s", f"#Ts={T1!r}", f"## ts = {T1!r} s", "# units = V",
                              "# format = magphase", f"# TS = {T1!r}"])


@PROP
@given(
    fmt=st.sampled_from(["reim", "magphase"]),
    order=st.permutations(range(4)),
    keep=st.lists(st.booleans(), min_size=4, max_size=4),
    decoys=st.lists(st.tuples(st.integers(0, 10), _decoy), max_size=4),
    key_decoy=st.one_of(st.none(), st.tuples(st.booleans(), _key_decoy)),
    n_rows=st.integers(1, 6),
    mutate=st.one_of(st.none(), st.tuples(st.integers(0, 5), st.sampled_from(
        ["truncate", "extra", "text", "empty", "nan", "drop_header", "swap"]))),
    bom=st.booleans(),
    use_arg=st.booleans(),
)
def test_property_header_permutations_and_mutations(tmp_path, fmt, order, keep, decoys, key_decoy,
                                                    n_rows, mutate, bom, use_arg):
    keys = ["# hddlib FRF v1", f"# Ts = {T0!r} s", "# units = nm/V", f"# format = {fmt}"]
    head = [keys[i] for i in order if keep[i]]
    for pos, d in decoys:
        head.insert(min(pos, len(head)), d)
    cols = "frequency_hz,u_re,u_im" if fmt == "reim" else "frequency_hz,u_mag_db,u_phase_deg"
    rows = _good_rows(n_rows, fmt)
    if mutate is not None:
        k, how = mutate
        k = min(k, len(rows) - 1)
        cells = rows[k].split(",")
        if how == "truncate":
            rows[k] = ",".join(cells[:-1])
        elif how == "extra":
            rows[k] = rows[k] + ",1.0"
        elif how == "text":
            rows[k] = ",".join([cells[0], "abc", cells[2]])
        elif how == "empty":
            rows[k] = ",".join([cells[0], "", cells[2]])
        elif how == "nan":
            rows[k] = ",".join([cells[0], "nan", cells[2]])
        elif how == "drop_header":
            cols = None
        elif how == "swap" and len(rows) > 1:
            rows[0], rows[-1] = rows[-1], rows[0]
    body = ([cols] if cols else []) + rows
    expect_ok = (mutate is None or (mutate[1] == "swap" and n_rows == 1)) and (keep[1] or use_arg)
    units = "nm/V" if keep[2] else ""
    if key_decoy is not None:
        in_header, line = key_decoy
        key = line.lstrip("#").split("=")[0].strip().lower()
        slot = {"ts": 1, "units": 2, "format": 3}[key]
        if not in_header:
            body.insert(min(1, len(body)), line)
            expect_ok = False  # a key line after the column header
        else:
            head.append(line)
            if keep[slot]:
                expect_ok = False  # the key is stated twice
            elif key == "ts":
                return  # the decoy is the file's only Ts key line: then T1 is right
            elif key == "units":
                units = "V"
            elif fmt != "magphase":
                expect_ok = False  # format = magphase over reim columns
    text = "\n".join(head + body) + "\n"
    p = tmp_path / "hp.csv"
    p.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode("utf-8"))
    out = _read_or_valueerror(p, **({"Ts": T0} if use_arg else {}))
    if out is not None:
        assert out.Ts == T0
    if expect_ok:
        assert out is not None, text  # a valid file reads, in any header order
        assert out.meta["units"] == units
    else:
        assert out is None, text


_comment = st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=40)
_json_val = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-10**9, 10**9),
              st.floats(allow_nan=False, allow_infinity=False), st.text(max_size=10)),
    lambda c: st.one_of(st.lists(c, max_size=3), st.dictionaries(st.text(max_size=5), c, max_size=3)),
    max_leaves=6,
)


@PROP
@given(comment=_comment, meta=st.dictionaries(st.text(min_size=1, max_size=8), _json_val, max_size=3),
       fmt=st.sampled_from(["reim", "magphase"]))
def test_property_write_read_round_trip(tmp_path, comment, meta, fmt):
    meta = {k: v for k, v in meta.items() if k not in ("units", "unit_names", "source")}
    frf = _pop(n=2, F=5, meta=meta)
    p = tmp_path / "rt.csv"
    if comment and comment.splitlines() != [comment]:  # more than one line
        with pytest.raises(ValueError, match="single line"):
            hio.write_csv(p, frf, fmt=fmt, comment=comment)
        return
    hio.write_csv(p, frf, fmt=fmt, comment=comment)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        back = hio.read_csv(p)
    assert back.Ts == TS and back.meta["units"] == "nm/V"
    assert back.meta["unit_names"] == ["d0", "d1"]
    for k, v in meta.items():
        assert back.meta[k] == v
    tol = 0 if fmt == "reim" else 1e-12
    np.testing.assert_allclose(back.response, frf.response, rtol=tol, atol=0)


def test_json_module_is_the_meta_encoding(tmp_path):
    # documented layout: one '# meta = {...}' line of JSON
    p = hio.write_csv(tmp_path / "x.csv", _pop(meta={"averages": 8}))
    line = next(ln for ln in p.read_text().splitlines() if ln.startswith("# meta = "))
    assert json.loads(line[len("# meta = "):]) == {"averages": 8}
