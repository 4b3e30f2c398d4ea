"""Diagrams drawn in code: each draws something, and bad geometry is refused."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from hddlib.experiments import bagherieh as BE  # noqa: E402
from hddlib.figures import diagrams  # noqa: E402


@pytest.mark.parametrize("name", [n for n in diagrams.__all__ if n != "Diagram"])
def test_diagram_draws(name):
    fig = getattr(diagrams, name)()
    ax = fig.axes[0]
    assert len(ax.patches) + len(ax.collections) >= 1
    assert ax.get_title()
    plt.close(fig)


def test_fig15_geometry():
    disk = BE.fig15_disk(2 + 1j, 1.0)
    assert disk.margin == pytest.approx(abs(2 + 1j) - 1.0)
    fig = diagrams.bagherieh_fig15(disk)
    # the filled disk is the one given: its vertices lie on |z - z0| = r
    xy = fig.axes[0].patches[0].get_xy()
    np.testing.assert_allclose(np.abs(xy[:, 0] + 1j * xy[:, 1] - disk.center), disk.radius, rtol=1e-12)
    plt.close(fig)
    with pytest.raises(ValueError, match="outside the disk"):
        BE.fig15_disk(0.5 + 0j, 1.0)
    with pytest.raises(ValueError, match="radius a positive number"):
        BE.fig15_disk(2 + 0j, -1.0)
