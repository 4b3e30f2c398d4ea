"""The knife-edge test of the Bagherieh chapter's iteration counts (experiments.bagherieh.stop_knife_edge)."""

import numpy as np
import pytest

from hddlib.experiments.bagherieh import KNIFE_EDGE_SPREADS, stop_knife_edge

# SIMO4, condition II: the objective after each iteration, solver tolerance 1e-8 and 1e-10 (this
# machine, measured once); the stop at iteration 20 rests on a change 1.10e-3 -> 0.92e-3.
J8 = [3189.953026398, 269.687570965, 1325.159040191, 2306.970112841, 2738.394402793, 2571.107297237,
      2253.237844642, 2070.148171808, 812.713400477, 676.128672647, 642.0085617, 633.196433443,
      629.424858451, 627.111725101, 625.523019725, 624.338808036, 623.447262971, 622.761380584,
      622.185722833, 621.659613014]
J10 = [3189.9563623, 269.687599413, 1325.160452695, 2306.987529841, 2737.461739589, 2569.989061466,
       2254.248627513, 2078.905754526, 806.061706862, 668.789358069, 638.949214132, 631.467685055,
       628.174448119, 626.110231223, 624.636411849, 623.512872876, 622.577807858, 621.85224339,
       621.281674073, 620.929162381]


def _converging(n, ratio=0.8, first=0.5, J0=100.0):
    """An objective whose relative change falls geometrically: first, first*ratio, ..."""
    J = [J0]
    for k in range(n - 1):
        J.append(J[-1] * (1 - first * ratio ** k))
    return np.array(J)


def test_condition_ii_count_is_a_knife_edge_and_rounded():
    out = stop_knife_edge(J8, J10)
    assert out.iterations == out.shadow_iterations == 20
    # the deciding changes are within 10 % of the rule, the shadow moves the last ones by ~30 %
    assert out.margin < 0.1 and out.spread > 0.25
    assert out.knife_edge and out.label == "≈20"


def test_a_determined_count_is_printed_as_is():
    J = _converging(14, ratio=0.7, first=0.3)
    rel = np.abs(np.diff(J)) / J[:-1] / 1e-3
    shadow = J * (1 + 1e-9 * np.arange(J.size))  # rounding-sized perturbation
    out = stop_knife_edge(J, shadow)
    assert out.margin == pytest.approx(np.min(np.abs(rel[-3:] - 1)))
    assert out.spread < 1e-4 and out.margin > KNIFE_EDGE_SPREADS * out.spread
    assert not out.knife_edge and out.label == "14"


def test_shadow_stopping_elsewhere_or_no_convergence_is_a_knife_edge():
    J = _converging(13)
    assert stop_knife_edge(J, J[:-1]).knife_edge  # the shadow stopped one earlier
    assert stop_knife_edge(J, J, converged=False).knife_edge
    assert stop_knife_edge(J, J, converged=False).label == "≈15"


def test_bad_histories_are_refused():
    with pytest.raises(ValueError, match="histories"):
        stop_knife_edge([1.0], [1.0, 2.0])
