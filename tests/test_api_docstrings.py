"""The API pages read: every numpydoc section of hddlib's docstrings renders (tools/docstring_check.py).

The same check runs inside the -W book build (a warning per malformed section); here it runs on the
docstrings directly, in a second, and on hand-made docstrings that show what it catches.
"""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import docstring_check as dc  # noqa: E402


def test_every_hddlib_docstring_has_sections_that_render():
    found = dc.check_package("hddlib")
    lines = [f"{q}: {p}" for q, probs in found.items() for p in probs]
    assert not lines, "malformed numpydoc sections (they render as raw bullets):\n" + "\n".join(lines[:20])


PROSE_UNDER_PARAMETERS = '''Nominal FRF.

    Parameters
    ----------
    frf : (p, N) complex population.

    Returns ``(F_nom, delta_f)``: the nominal FRF and its error.
    '''

WRAPPED_RETURNS = '''Check a controller.

    Returns
    -------
    dict with ``source`` (``"models"`` / ``"data"``), ``stable`` (models: every closed loop
    has its poles inside the unit circle).
    '''

RAISES_PROSE = '''Measure.

    Raises
    ------
    ValueError / TypeError naming the argument: a bad grid.
    '''

GOOD = '''Nominal FRF.

    Parameters
    ----------
    frf : ndarray, shape (p, N)
        The complex population ``F_l(w_k)``; see :func:`nominal_frf`.
    *args, **kwargs
        Passed on.

    Returns
    -------
    F_nom : ndarray
        The nominal FRF ``(N,)``.
    (freq_hz, G) : tuple
        A pair.
    float
        A type-only entry.

    Raises
    ------
    ValueError, TypeError
        Bad input.
    hddlib.overbound.OverboundError
        The solver failed.

    Notes
    -----
    Prose of any kind, ``literals`` and :class:`roles` included.

    Examples
    --------
    >>> 1 + 1
    2
    '''


@pytest.mark.parametrize(
    ("doc", "expect"),
    [
        (PROSE_UNDER_PARAMETERS, "entry name with double backticks"),
        (WRAPPED_RETURNS, "reads as a sentence"),
        (RAISES_PROSE, "is not an exception name"),
        ("Title.\n\n    Parameter\n    ---------\n    x : int\n        A value.\n", "is not a numpydoc section"),
    ],
)
def test_a_malformed_section_is_reported(doc, expect):
    probs = dc.check_docstring(doc)
    assert probs and any(expect in p for p in probs), probs


def test_well_formed_sections_and_module_headings_pass():
    assert dc.check_docstring(GOOD) == []
    # a module's own headings over dashes are text headings, not sections
    assert dc.check_docstring("Module.\n\nCSV layout\n----------\nfree text, ``x`` and more.\n") == []
    assert dc.check_docstring(None) == []


def test_raw_markup_finds_literals_and_roles_left_as_text():
    assert dc.raw_markup("PSD in units``²/Hz on ``freq_hz")
    assert dc.raw_markup("an :class:`UninformativeLinesWarning` names them")
    assert dc.raw_markup("a single `x` and plain text") == []
