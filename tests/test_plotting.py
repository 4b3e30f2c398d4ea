"""The house plotting style."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

from hddlib import plotting  # noqa: E402


def test_style_file_applies():
    plotting.use_style()
    assert matplotlib.rcParams["axes.grid"] is True
    assert matplotlib.rcParams["axes.prop_cycle"].by_key()["color"][0].lower() == plotting.COLORS["blue"]


def test_mag_and_phase_in_house_units():
    fig, (am, ap) = plotting.bode_axes("t")
    f = np.array([1.0, 10.0, 100.0])
    H = np.array([1.0, 1j * 0.1, -0.01])
    plotting.plot_bode((am, ap), f, H, role="nominal", label="x")
    np.testing.assert_allclose(am.lines[0].get_ydata(), [0.0, -20.0, -40.0])
    np.testing.assert_allclose(ap.lines[0].get_ydata(), [0.0, 90.0, 180.0])
    assert am.get_xscale() == "log" and ap.get_xlabel() == "Frequency [Hz]"
    assert am.get_ylabel() == "Magnitude [dB]" and ap.get_ylabel() == "Phase [deg]"
    assert am.lines[0].get_color() == plotting.ROLE["nominal"]["color"]
    matplotlib.pyplot.close(fig)
