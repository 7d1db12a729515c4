"""Pytest setup for the tests and the doctests: draw figures off screen and close them after use."""

import sys

import pytest

try:
    import matplotlib
except ImportError:
    # The plotting doctests need matplotlib, an optional dependency.
    collect_ignore = ["skvprseq/plotting"]
else:
    matplotlib.use("Agg")


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    # Only tests that drew something imported pyplot; the others need no cleanup.
    pyplot = sys.modules.get("matplotlib.pyplot")
    if pyplot is not None:
        pyplot.close("all")
