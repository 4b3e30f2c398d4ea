"""Entry checks of the single-stage design and of render_frames (issue 25, round 3)."""

import warnings

import control
import numpy as np
import pytest

from hddlib.datadriven import design_single_stage, initial_controller, nyquist_lines, verify_single_stage
from hddlib.datadriven.single_stage import single_stage_problem
from hddlib.frequency import FRFData, evaluate, log_grid
from hddlib.hardware.vcm44k import TS


@pytest.fixture(scope="module")
def data(easy_vcm_family):
    plants = easy_vcm_family(2)
    f = np.union1d(log_grid(30.0, 21000.0, 140), nyquist_lines(21000.0, TS))
    frf = FRFData(f, np.array([evaluate(p, f) for p in plants]), Ts=TS)
    return plants, frf


def test_order_bound_named_before_any_solve(data):
    plants, frf = data
    small = FRFData(frf.freq_hz[::10], frf.response[:1, ::10], Ts=TS)
    F = small.freq_hz.size
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ValueError, match=rf"order.*{F} lines.*largest admissible order is {F}"):
            design_single_stage(small, 3000)
        with pytest.raises(ValueError, match="order"):
            single_stage_problem(small, F + 1)
        single_stage_problem(small, F)  # the bound itself is accepted (no solve here)


def test_verify_refuses_a_two_output_plant(data):
    plants, frf = data
    K0 = initial_controller(frf)
    p2 = control.ss(np.array([[0.5]]), np.array([[1.0]]), np.array([[1.0], [2.0]]), np.zeros((2, 1)), TS)
    with pytest.raises(ValueError, match=r"plants_or_frf\[1\] must be SISO.*2x1"):
        verify_single_stage(K0, [plants[0], p2])


def test_non_finite_line_named_with_plant_and_frequency(data):
    plants, frf = data
    bad = FRFData(frf.freq_hz, frf.response.copy(), Ts=TS)
    bad.response[1, 7] = np.nan  # mutated after construction
    f7 = f"{frf.freq_hz[7]:.6g}"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for call in (lambda: design_single_stage(bad, 6), lambda: single_stage_problem(bad, 6),
                     lambda: verify_single_stage(initial_controller(frf), bad)):
            with pytest.raises(ValueError, match=rf"\.response.*plant 1, line 7 \({f7} Hz\)"):
                call()


def test_all_zero_plant_detected_up_front(data):
    plants, frf = data
    G = frf.response.copy()
    G[0] = 0
    z = FRFData(frf.freq_hz, G, Ts=TS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ValueError, match=r"frf.response.*plant 0 is zero on every line"):
            design_single_stage(z, 6)
        with pytest.raises(ValueError, match=r"plant 0 is zero on every line"):
            single_stage_problem(z, 6)


def test_unstable_K0_rejected_from_its_poles(data):
    plants, frf = data
    K0 = initial_controller(frf)
    bad = K0 * control.tf([1.0, 0.0], [1.0, -1.2], TS)
    osc = K0 * control.tf([1.0, 0.0, 0.0], [1.0, 0.0, 1.0], TS)  # poles at +-j on the circle
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ValueError, match=r"K0 has a pole of radius 1\.2.*stable initial controller"):
            design_single_stage(frf, 6, K0=bad)
        with pytest.raises(ValueError, match=r"K0 has a pole of radius 1"):
            single_stage_problem(frf, 6, K0=osc)


def test_destabilising_K0_refused_by_nyquist_on_the_lines(data):
    from hddlib.datadriven.single_stage import _nyquist_winding

    plants, frf = data
    K0 = initial_controller(frf)
    f, G = frf.freq_hz, frf.response
    # the default initial controller stabilises every plant, the Nyquist count agrees
    for i in range(G.shape[0]):
        assert _nyquist_winding(f, G[i], K0, TS) == 0
    assert all(r < 1 for r in verify_single_stage(K0, plants).max_pole_radius)
    for gain in (30.0, -1.0):
        Kb = gain * K0
        assert not verify_single_stage(Kb, plants).stable
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with pytest.raises(ValueError, match=r"K0 does not stabilise plant 0 on the measured lines "
                                                 r"\(Nyquist: winding number -?\d+, needed 0\)"):
                design_single_stage(frf, 6, K0=Kb)
    single_stage_problem(frf, 6, K0=K0)  # a stabilising user K0 passes


def test_render_frames_names_the_slider_value_of_a_failing_frame():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hddlib.widgets import SliderSpec, render_frames

    def draw(a):
        fig, ax = plt.subplots()
        ax.set_title(r"$\frac{1}{$" if a == 2 else "ok")  # bad mathtext fails only inside savefig
        return fig

    spec = SliderSpec("a", [1, 2, 3], "the value a")
    with pytest.raises(RuntimeError, match=r"a=2") as ei:
        render_frames(draw, spec)
    assert ei.value.__cause__ is not None
