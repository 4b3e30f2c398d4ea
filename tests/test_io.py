"""Round trips and validation of hddlib.io (CSV, MATLAB .mat, python-control FRD)."""

import control
import numpy as np
import pytest

from hddlib import io as hio
from hddlib.frequency import FRFData

TS = 1 / 44000


def _pop(n=3, F=40, seed=0):
    rng = np.random.default_rng(seed)
    f = np.geomspace(20.0, 21000.0, F)
    r = rng.standard_normal((n, F)) * 1e3 + 1j * rng.standard_normal((n, F)) * 1e-2
    return FRFData(f, r, Ts=TS, meta={"units": "nm/V", "unit_names": [f"d{i}" for i in range(n)]})


@pytest.mark.parametrize("fmt", ["reim", "magphase"])
def test_csv_round_trip(tmp_path, fmt):
    frf = _pop()
    p = hio.write_csv(tmp_path / "x.csv", frf, fmt=fmt)
    back = hio.read_csv(p)
    assert back.Ts == pytest.approx(TS, rel=1e-15)
    assert back.meta["units"] == "nm/V"
    assert back.meta["unit_names"] == ["d0", "d1", "d2"]
    np.testing.assert_array_equal(back.freq_hz, frf.freq_hz)
    tol = 0 if fmt == "reim" else 1e-12
    np.testing.assert_allclose(back.response, frf.response, rtol=tol, atol=0)


def test_csv_layout_is_the_documented_one(tmp_path):
    p = hio.write_csv(tmp_path / "x.csv", _pop(n=2, F=3), fmt="reim")
    lines = p.read_text().splitlines()
    assert lines[0] == "# hddlib FRF v1"
    assert lines[1].startswith("# Ts = ") and lines[1].endswith(" s")
    assert lines[2] == "# units = nm/V"
    assert lines[4] == "frequency_hz,d0_re,d0_im,d1_re,d1_im"
    assert len(lines) == 5 + 3


def _write(tmp_path, text):
    p = tmp_path / "u.csv"
    p.write_text(text)
    return p


def test_csv_validation(tmp_path):
    ok = "frequency_hz,a_re,a_im\n10,1,0\n20,2,0\n"
    with pytest.raises(ValueError, match="no sampling time"):
        hio.read_csv(_write(tmp_path, ok))
    assert hio.read_csv(_write(tmp_path, ok), Ts=TS).n_units == 1
    with pytest.raises(ValueError, match="file states Ts"):
        hio.read_csv(_write(tmp_path, "# Ts = 1e-4 s\n" + ok), Ts=TS)
    with pytest.raises(ValueError, match="seconds"):
        hio.read_csv(_write(tmp_path, "# Ts = 44000 Hz\n" + ok))
    with pytest.raises(ValueError, match="not increasing at line 1"):
        hio.read_csv(_write(tmp_path, "frequency_hz,a_re,a_im\n20,1,0\n10,2,0\n"), Ts=TS)
    with pytest.raises(ValueError, match="repeated"):
        hio.read_csv(_write(tmp_path, "frequency_hz,a_re,a_im\n10,1,0\n10,2,0\n"), Ts=TS)
    with pytest.raises(ValueError, match="Nyquist"):
        hio.read_csv(_write(tmp_path, "frequency_hz,a_re,a_im\n10,1,0\n22000,2,0\n"), Ts=TS)
    with pytest.raises(ValueError, match="non-finite response"):
        hio.read_csv(_write(tmp_path, "frequency_hz,a_re,a_im\n10,1,0\n20,nan,0\n"), Ts=TS)
    with pytest.raises(ValueError, match="do not pair"):
        hio.read_csv(_write(tmp_path, "frequency_hz,a_re,b_im\n10,1,0\n"), Ts=TS)
    with pytest.raises(ValueError, match="first column"):
        hio.read_csv(_write(tmp_path, "f,a_re,a_im\n10,1,0\n"), Ts=TS)


def test_write_rejects_bad_input(tmp_path):
    with pytest.raises(TypeError, match="FRFData"):
        hio.write_csv(tmp_path / "x.csv", np.ones(3))
    with pytest.raises(ValueError, match="Ts"):
        hio.write_csv(tmp_path / "x.csv", FRFData([1.0, 2.0], [1, 2]))
    with pytest.raises(ValueError, match="fmt"):
        hio.write_csv(tmp_path / "x.csv", _pop(), fmt="db")
    with pytest.raises(ValueError, match="comma"):
        hio.write_csv(tmp_path / "x.csv", _pop(n=1), unit_names=["a,b"])


def test_mat_round_trip(tmp_path):
    frf = _pop()
    p = hio.write_mat(tmp_path / "x.mat", frf)
    back = hio.read_mat(p)
    np.testing.assert_array_equal(back.freq_hz, frf.freq_hz)
    np.testing.assert_array_equal(back.response, frf.response)
    assert back.Ts == TS and back.meta["units"] == "nm/V" and back.meta["unit_names"] == ["d0", "d1", "d2"]


def test_mat_user_file_transposed_and_named_keys(tmp_path):
    import scipy.io

    frf = _pop(n=2, F=30)
    scipy.io.savemat(tmp_path / "u.mat", {"f": frf.freq_hz, "H": frf.response.T})
    with pytest.raises(ValueError, match="no variable 'freq_hz'"):
        hio.read_mat(tmp_path / "u.mat", Ts=TS)
    with pytest.raises(ValueError, match="no sampling time"):
        hio.read_mat(tmp_path / "u.mat", freq_key="f", response_key="H")
    back = hio.read_mat(tmp_path / "u.mat", Ts=TS, freq_key="f", response_key="H")
    np.testing.assert_array_equal(back.response, frf.response)


def test_frd_round_trip_and_checks():
    frf = _pop()
    frds = hio.to_frd(frf)
    assert len(frds) == 3 and all(d.dt == TS for d in frds)
    np.testing.assert_allclose(frds[1].omega, 2 * np.pi * frf.freq_hz)
    back = hio.from_frd(frds, units="nm/V")
    np.testing.assert_allclose(back.freq_hz, frf.freq_hz, rtol=1e-14)
    np.testing.assert_array_equal(back.response, frf.response)
    assert back.Ts == TS and back.meta["unit_names"] == ["d0", "d1", "d2"]
    # one FRD with several outputs
    multi = control.FrequencyResponseData(frf.response[:, None, :], 2 * np.pi * frf.freq_hz, dt=TS)
    assert hio.from_frd(multi).n_units == 3
    nodt = control.FrequencyResponseData(frf.response[0], 2 * np.pi * frf.freq_hz, dt=None)
    with pytest.raises(ValueError, match="no sampling time"):
        hio.from_frd(nodt)
    assert hio.from_frd(nodt, Ts=TS).n_units == 1
    # python-control's default dt = 0 is continuous time: not a sampled measurement, even with Ts=
    cont = control.FrequencyResponseData(frf.response[0], 2 * np.pi * frf.freq_hz)
    for kw in ({}, {"Ts": TS}):
        with pytest.raises(ValueError, match=r"continuous-time \(dt=0"):
            hio.from_frd(cont, **kw)
    other = control.FrequencyResponseData(frf.response[0][:-1], 2 * np.pi * frf.freq_hz[:-1], dt=TS)
    with pytest.raises(ValueError, match="grid"):
        hio.from_frd([frds[0], other])
    with pytest.raises(TypeError):
        hio.from_frd([frf])
