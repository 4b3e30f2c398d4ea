"""The Chen-Tomizuka chapter: key numbers of hddlib.experiments.chen, widget speed, independent
checks, and the block diagrams of hddlib.figures.chen."""

import time

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.patches import FancyBboxPatch  # noqa: E402

from hddlib.experiments import chen as CE  # noqa: E402
from hddlib.figures import chen as C  # noqa: E402


def test_model_checks_numbers():
    mc = CE.model_checks()
    assert mc.baseline_rho_printed > 1 > mc.baseline_rho_matched
    assert mc.lhat_order == 4
    assert mc.err_bt <= mc.bt_bound
    assert mc.s0_vs_s1s2_max_db < 2.0


def test_widget_helpers_are_fast():
    CE.chapter()
    CE.band_curves(CE.FIG9_CENTRES, CE.FIG9_ALPHA)
    CE.rc_pes_analytic()
    for fn in (lambda: CE.band_curves((950.0, 2200.0), 0.93), lambda: CE.audio_pes_curves((950.0, 2200.0), 0.93),
               lambda: CE.rc_pes_analytic(2, 0.98), lambda: CE.theorem3_curves("fig9", 0.8)):
        t = time.perf_counter()
        fn()
        assert time.perf_counter() - t < 0.2


def test_band_curves_attenuate_at_centres():
    c = CE.band_curves((1234.0, 2345.0), 0.95)
    for fc in (1234.0, 2345.0):
        i = np.argmin(np.abs(c.f - fc))
        assert abs(c.S[i]) < 1e-6 * abs(c.S0[i])


def test_audio_time_domain_matches_analytic_and_youla_module():
    sim = CE.simulate_audio(n=2**15)
    assert sim.max_diff_servo_vs_youla_nm < 1e-8
    an = CE.audio_pes_curves()
    assert sim.reduction_pct == pytest.approx(an.reduction_pct, abs=5.0)


def test_rc_analytic_matches_simulation():
    sim = CE.simulate_rro()
    an = CE.rc_pes_analytic()
    assert sim.rho < 1
    assert sim.normalized == pytest.approx(an.normalized, abs=5.0)
    assert sim.rro_only_normalized < 20


@pytest.mark.parametrize("fig, blocks, signals", [
    ("fig01", ["$C_1$", "$C_2$", "$P_1$ (VCM)", "$P_2$ (MA)"], ["r = 0", "e", "$u_1$", "$u_2$", "d", "y"]),
    ("fig02", ["1", "$L = P_1C_1 + P_2C_2$"], ["r = 0", "e", "y"]),
    ("fig03", ["$D$", "$N$", "$Q$", "$[C_1; C_2]$,\n$[P_1, P_2]$"], ["r = 0", "e", "u", "y"]),
])
def test_diagrams_draw_the_papers_blocks_and_signals(fig, blocks, signals):
    """Each block diagram has the paper's figure number, one box per block with its label inside it,
    the paper's signal names, and no label outside the drawing."""
    f = getattr(C, fig)()
    ax = f.axes[0]
    f.canvas.draw()
    r = f.canvas.get_renderer()
    frame = ax.get_window_extent(r)
    texts = {t.get_text(): t.get_window_extent(r) for t in ax.texts if t.get_text()}
    boxes = [p.get_window_extent(r) for p in ax.patches if isinstance(p, FancyBboxPatch)]
    plt.close(f)
    assert ax.get_title().startswith(f"Fig. {int(fig[3:])}:")
    assert set(blocks) | set(signals) <= set(texts)
    assert len(boxes) == len(blocks)
    for b in blocks:
        centre = ((texts[b].x0 + texts[b].x1) / 2, (texts[b].y0 + texts[b].y1) / 2)
        assert sum(box.contains(*centre) for box in boxes) == 1, b
    for name, bb in texts.items():
        assert frame.contains(bb.x0, bb.y0) and frame.contains(bb.x1, bb.y1), name


def test_whole_band_grid():
    ch = CE.chapter()
    assert ch.f[0] <= 1.0 and ch.f[-1] >= CE.NYQUIST - 1.0 - 1e-9
    f_rc = CE.rc_curves().f
    assert f_rc[0] <= 1.0 + 1e-9 and f_rc[-1] > 0.99 * CE.NYQUIST


def test_state_count_of_L():
    mc = CE.model_checks()
    assert mc.l_order == 22
    assert mc.l_order_minimal == 21
    assert mc.l_order_numerical <= mc.l_order_minimal
    assert mc.l_numerical_rel_err < 1e-9
    assert np.allclose(mc.shared_controller_poles, [0.9158])


def test_theorem3_claims_of_the_chapter():
    base = CE.theorem3_curves("rc").max_base
    assert base < 1
    # on the 1200 log lines the repetitive add-on looks robust; over the whole circle it is not
    # (tests/test_youla_theorem3_exact.py, slow): the field says where the verdict comes from
    assert CE.theorem3_curves("rc").robust_on_lines
    assert not hasattr(CE.theorem3_curves("rc"), "robust")
    for kind in ("fig9", "fig11", "fig11_matched"):
        assert not CE.theorem3_curves(kind).robust_on_lines
    assert CE.theorem3_curves("fig11_matched").max_addon < CE.theorem3_curves("fig11").max_addon


def test_theorem3_exact_verdicts_of_the_chapter():
    """Whole-circle Eq. 18 peaks (band add-ons: seconds), each at least the value on the lines."""
    eb = CE.theorem3_exact("base")
    assert eb.certified and eb.robust is True
    assert eb.value >= CE.theorem3_curves("fig9").max_base
    for kind in ("fig9", "fig11", "fig11_matched"):
        e = CE.theorem3_exact(kind)
        assert e.certified and e.nominal.stable
        assert e.robust is False
        assert e.value >= CE.theorem3_curves(kind).max_addon * (1 - 1e-12)
        assert e.upper <= e.value * (1 + 1e-3)
    assert CE.theorem3_exact("fig11_matched").value < CE.theorem3_exact("fig11").value


def test_reduced_factorisation_counter_example_to_theorem2():
    """Issue 24: with the reduced Lhat, a stable Q (10 band_q([6600], 0.9)) destabilises the
    loop (radius 1.087); with the exact factorisation N = L, D = 1 it does not."""
    import control

    from hddlib import lti
    from hddlib import youla as yk

    ch = CE.chapter()
    L = ch.bench.L
    Qx = control.ss(10 * yk.band_q([6600.0], 0.9, CE.TS))
    assert lti.is_stable(Qx)
    r_red = lti.pole_radius(yk.addon_closed_loop(L, ch.fac.N, ch.fac.D, Qx))
    assert 1.08 < r_red < 1.095
    one = control.ss([], [], [], [[1.0]], CE.TS)
    assert lti.is_stable(yk.addon_closed_loop(L, L, one, Qx))
    # the small-gain index of the modelling error says so too
    S0 = lti.closed_loop(L)
    sg = lti.peak_gain(control.series(Qx, ch.fac.D, L - ch.fac.Lhat, S0)).value
    assert sg > 1


def test_fig11_matched_depth_comparison():
    d = CE.six_bands()
    plt.close(C.fig11(d))
    st = d.stats
    assert d.rho_peak < 1 and d.rho_youla_matched < 1
    # matched depth: the scaled Youla Q reaches the peak filters' design depth within 0.5 dB
    assert np.all(np.abs(st["youla_matched"].depth_at_centres_db - d.depth_db) < 0.5)
    # between the groups the peak filters amplify, the Youla designs keep S ~ S0
    assert st["peak"].gap_max_change_db > 5.0
    assert st["youla_matched"].gap_max_abs_change_db < 2.0
    assert st["youla"].gap_max_abs_change_db < 2.0
    # over the span the Youla add-on at matched depth attenuates more than the peak filters
    assert st["youla_matched"].mean_change_db < st["peak"].mean_change_db
