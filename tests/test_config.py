"""Issue 28: one settings place (:mod:`hddlib.config`) and one implementation per primitive.

Every public name that stays beside the one implementation is the same object, or a one-line
adapter giving the same result."""

from __future__ import annotations

import pytest


# ---------------------------------------------------------------------------------------------
# is_solver_panic: hddlib._solvers, re-exported by datadriven and overbound
# ---------------------------------------------------------------------------------------------
def test_is_solver_panic_is_one_function():
    from hddlib import _solvers, datadriven, overbound
    from hddlib.datadriven import conic
    from hddlib.overbound import bounds

    f = _solvers.is_solver_panic
    assert datadriven.is_solver_panic is f and conic.is_solver_panic is f
    assert overbound.is_solver_panic is f and bounds.is_solver_panic is f

    PanicException = type("PanicException", (BaseException,), {})
    assert f(PanicException("boom"))
    assert not f(KeyboardInterrupt()) and not f(SystemExit()) and not f(RuntimeError("panic"))


# ---------------------------------------------------------------------------------------------
# check_population: hddlib.frequency, (n_units, n_freq); the data-driven adapter adds the input axis
# ---------------------------------------------------------------------------------------------
TS = 1e-4


def test_check_population_is_one_function():
    import numpy as np

    from hddlib import frequency, overbound
    from hddlib.datadriven import factorizations
    from hddlib.overbound import nominal

    assert overbound.check_population is frequency.check_population
    assert nominal.check_population is frequency.check_population
    f = np.array([10.0, 20.0, 30.0])
    G = np.array([[1 + 1j, 2 - 1j, 0.5j], [1.0 + 0j, 2j, -1 + 0j]])
    f1, F1 = frequency.check_population(f, G, TS)
    f2, F2 = factorizations.check_population(f, G, TS)
    assert F1.shape == (2, 3) and F2.shape == (2, 1, 3)
    assert np.array_equal(f1, f2) and np.array_equal(F1, F2[:, 0, :])
    G3 = np.stack([G, 2 * G], axis=1)
    assert np.array_equal(factorizations.check_population(f, G3, TS)[1],
                          frequency.check_population(f, G3, TS, miso=True, nonzero=False)[1])


def test_check_population_messages_name_the_argument_and_the_fix():
    import numpy as np

    from hddlib import frequency
    from hddlib.datadriven import factorizations

    f = np.array([10.0, 20.0, 30.0])
    with pytest.raises(ValueError, match=r"frf_check must have shape \(n_freq,\) or \(n_units, n_freq\).*same grid"):
        frequency.check_population(f, np.ones((2, 2), complex), name="frf_check")
    with pytest.raises(ValueError, match=r"frf_check must have shape"):  # an input axis only with miso
        frequency.check_population(f, np.ones((2, 1, 3), complex), name="frf_check")
    with pytest.raises(ValueError, match="exact zeros; the relative error"):
        frequency.check_population(f, [1j, 0, 1j])
    assert factorizations.check_population(f, [1j, 0, 1j], TS)[1].shape == (1, 1, 3)  # zeros allowed there
    with pytest.raises(TypeError, match="Ts must be a positive sampling time"):  # Ts required, checked first
        factorizations.check_population([30.0, 10.0], [1j, 1j], None)
    with pytest.raises(ValueError, match=r"G must have shape \(n_freq,\), \(l, n_freq\) or \(l, n_in, n_freq\)"):
        factorizations.check_population(f, np.ones((2, 2), complex), TS)
    with pytest.raises(TypeError, match="real"):
        frequency.check_population(f, [1.0, 2.0, 3.0])


# ---------------------------------------------------------------------------------------------
# to_frd: FRFData.to_frd is the one conversion, hddlib.io.to_frd calls it per unit
# ---------------------------------------------------------------------------------------------
def test_io_to_frd_is_frfdata_to_frd_per_unit_with_the_old_results():
    import control
    import numpy as np

    from hddlib import io as hio
    from hddlib.frequency import FRFData

    f = np.array([10.0, 20.0, 30.0])
    R = np.array([[1 + 1j, 2 - 1j, 0.5j], [1.0 + 0j, 2j, -1 + 0j]])
    frf = FRFData(f, R, Ts=TS, meta={"unit_names": ["d0", "d1"]})
    got = hio.to_frd(frf)
    assert [d.name for d in got] == ["d0", "d1"]
    for i, d in enumerate(got):
        # what the former body of hddlib.io.to_frd built
        ref = control.FrequencyResponseData(R[i], 2 * np.pi * f, dt=TS, name=f"d{i}")
        one = frf.to_frd(i, name=f"d{i}")
        for x in (ref, one):
            assert np.array_equal(d.frdata, x.frdata) and np.array_equal(d.omega, x.omega)
            assert d.dt == x.dt == TS and d.name == x.name
    back = hio.from_frd(got)  # the own-drive notebook's round trip
    assert np.array_equal(back.response, R) and np.allclose(back.freq_hz, f, rtol=1e-15, atol=0)
    assert back.meta["unit_names"] == ["d0", "d1"]
    # unnamed units: unit0, unit1; FRFData.to_frd without a name keeps python-control's generic name
    assert [d.name for d in hio.to_frd(FRFData(f, R, Ts=TS))] == ["unit0", "unit1"]
    assert frf.to_frd(1).name.startswith("sys[") and frf.to_frd(1).dt == TS
    assert FRFData(f, R[0]).to_frd().dt == 0  # no Ts: continuous time, as before
    with pytest.raises(ValueError, match=r"frf\.Ts is None"):
        hio.to_frd(FRFData(f, R))


# ---------------------------------------------------------------------------------------------
# validate_frf: the grid is checked by validation.check_grid; the file's line is named on failure
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("freq", "msg"), [
    ([10.0, float("nan")], r"^src: non-finite frequency at line\(s\) \[1\]; remove those lines$"),
    ([10.0, 10.0], r"^src: repeated frequencies \[10\.0\] Hz; keep one line each \(average repeated "
                   r"measurements first\)$"),
    ([20.0, 10.0], r"^src: frequencies not increasing at line 1 \(20 Hz then 10 Hz\); sort the lines by frequency$"),
    ([-1.0, 10.0], r"^src: negative frequency -1 Hz; frequencies are in Hz, >= 0$"),
    ([10.0, 5000.0], r"^src: lines up to 5000 Hz reach the Nyquist frequency 5000 Hz of Ts=0\.0001 s; check Ts "
                     r"\(seconds, not Hz\) or drop the lines >= Nyquist$"),
])
def test_validate_frf_uses_check_grid_and_names_the_line(monkeypatch, freq, msg):
    import numpy as np

    from hddlib import io as hio
    from hddlib import validation

    calls = []

    def spy(*a, **k):
        calls.append((a, k))
        return validation.check_grid(*a, **k)

    monkeypatch.setattr(hio, "check_grid", spy)
    with pytest.raises(ValueError, match=msg):
        hio.validate_frf(freq, np.ones((1, 2), complex), TS, source="src")
    assert len(calls) == 1 and calls[0][1]["Ts"] == TS
    calls.clear()
    ok = hio.validate_frf([10.0, 20.0], np.ones((1, 2), complex), TS, source="src")
    assert len(calls) == 1 and ok.freq_hz.tolist() == [10.0, 20.0]


def test_validate_frf_falls_back_to_the_message_of_check_grid(monkeypatch):
    import numpy as np

    from hddlib import io as hio

    def refuse(f, Ts=None, name="freq_hz", **k):
        raise ValueError(f"{name} breaks a new rule; fix it so")

    monkeypatch.setattr(hio, "check_grid", refuse)
    with pytest.raises(ValueError, match=r"^src: frequencies breaks a new rule; fix it so$"):
        hio.validate_frf([10.0, 20.0], np.ones((1, 2), complex), TS, source="src")


# ---------------------------------------------------------------------------------------------
# hddlib.config: the one settings place; blas_threads limits the threads (threadpoolctl)
# ---------------------------------------------------------------------------------------------
def _blas_counts():
    """Threads per loaded BLAS library (some builds are single-threaded whatever is asked)."""
    from threadpoolctl import threadpool_info

    return {d["filepath"]: d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"}


def test_defaults_and_reset():
    from hddlib import config

    assert config.defaults == {"blas_threads": 1}
    config.defaults["blas_threads"] = 3
    config.defaults["unknown"] = 0
    try:
        assert config.blas_env() == dict.fromkeys(config.BLAS_ENV_VARS, "3")
    finally:
        config.reset_defaults()
    assert config.defaults == {"blas_threads": 1}


def test_blas_threads_limits_and_restores_the_threads():
    import numpy as np
    from threadpoolctl import threadpool_limits

    from hddlib import config

    np.ones((4, 4)) @ np.ones((4, 4))  # a BLAS is loaded
    with threadpool_limits(2, user_api="blas"):
        before = _blas_counts()
        assert 2 in before.values()  # else the test would not see the limit
        with config.blas_threads():
            assert set(_blas_counts().values()) == {1}
            with config.blas_threads(1):  # nested, same limit: nothing changes
                assert set(_blas_counts().values()) == {1}
            with config.blas_threads(2):  # nested, another limit: applied, then back to 1
                assert 2 in _blas_counts().values()
            assert set(_blas_counts().values()) == {1}
        assert _blas_counts() == before
        with pytest.raises(ZeroDivisionError), config.blas_threads(1):  # restored on an exception
            raise ZeroDivisionError
        assert _blas_counts() == before


def test_blas_threads_reads_the_default_at_each_call(monkeypatch):
    from threadpoolctl import threadpool_limits

    from hddlib import config

    seen = []
    probe = config.with_blas_threads(lambda: seen.append(set(_blas_counts().values())))
    with threadpool_limits(1, user_api="blas"):
        monkeypatch.setitem(config.defaults, "blas_threads", 2)
        probe()
        with config.blas_threads():
            assert 2 in _blas_counts().values()
        monkeypatch.setitem(config.defaults, "blas_threads", 1)
        with threadpool_limits(2, user_api="blas"):
            probe()
    assert 2 in seen[0] and seen[1] == {1}


def test_blas_threads_bad_counts_name_the_argument_and_the_fix(monkeypatch):
    from hddlib import config

    for bad, exc in ((0, ValueError), (-1, ValueError), (1.5, TypeError), (True, TypeError), ("1", TypeError)):
        with pytest.raises(exc, match=r"^n must be .*pass e\.g\. 1"), config.blas_threads(bad):
            pass
        with pytest.raises(exc, match=r"^n must be"):
            config.blas_env(bad)
    monkeypatch.setitem(config.defaults, "blas_threads", 0)
    with pytest.raises(ValueError, match=r"hddlib\.config\.defaults\['blas_threads'\] must be >= 1"):
        config.with_blas_threads(lambda: None)()
    monkeypatch.delitem(config.defaults, "blas_threads")
    with pytest.raises(KeyError, match="reset_defaults"):
        config.blas_env()


def test_one_mechanism_for_blas_threads():
    from hddlib import config, lti
    from hddlib import reproduce as rp
    from hddlib.datadriven import _blas

    assert lti._one_blas_thread is config.with_blas_threads
    assert _blas.one_blas_thread is config.with_blas_threads
    assert rp.one_blas_thread_env is config.blas_threads_env


def test_blas_threads_env_sets_and_restores_the_variables(monkeypatch):
    import os

    from hddlib import config

    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "4")
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    with config.blas_threads_env():
        assert {v: os.environ[v] for v in config.BLAS_ENV_VARS} == config.blas_env() == dict.fromkeys(
            config.BLAS_ENV_VARS, "1")
    assert os.environ["OPENBLAS_NUM_THREADS"] == "4" and "MKL_NUM_THREADS" not in os.environ
    with pytest.raises(RuntimeError), config.blas_threads_env(2):
        assert os.environ["OMP_NUM_THREADS"] == "2"
        raise RuntimeError
    assert os.environ["OPENBLAS_NUM_THREADS"] == "4" and "MKL_NUM_THREADS" not in os.environ
