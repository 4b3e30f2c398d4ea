"""Diagrams drawn in code: each draws something, and bad geometry is refused."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from hddlib.figures import diagrams  # noqa: E402


@pytest.mark.parametrize("name", [n for n in diagrams.__all__ if n != "Diagram"])
def test_diagram_draws(name):
    fig, data = getattr(diagrams, name)()
    ax = fig.axes[0]
    assert len(ax.patches) + len(ax.collections) >= 1
    assert ax.get_title()
    plt.close(fig)


def test_fig15_geometry():
    fig, data = diagrams.bagherieh_fig15(2 + 1j, 1.0)
    assert data["margin"] == pytest.approx(abs(2 + 1j) - 1.0)
    plt.close(fig)
    with pytest.raises(ValueError, match="outside the disk"):
        diagrams.bagherieh_fig15(0.5 + 0j, 1.0)
