"""Pytest setup for the tests and the doctests: draw figures off screen and close them after use;
the fixtures the tests share: the plain-loop oracles (tests/oracle.py), the paper's length
grid, the real data.
"""

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

# No per-example deadline: the suite shares two cores with other work, and a slow example is
# not a wrong one.
settings.register_profile("skvprseq", deadline=None)
settings.load_profile("skvprseq")

try:
    import matplotlib
except ImportError:
    # The plotting doctests need matplotlib, an optional dependency.
    collect_ignore = ["skvprseq/plotting"]
else:
    matplotlib.use("Agg")

# The project's shared data, beside this checkout; read only through the fixtures below.
DATA = Path(__file__).resolve().parent.parent / "shared" / "data"


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    # Only tests that drew something imported pyplot; the others need no cleanup.
    pyplot = sys.modules.get("matplotlib.pyplot")
    if pyplot is not None:
        pyplot.close("all")


@pytest.fixture(scope="session")
def oracle():
    """The definitions as plain loops, independent of the package: ``oracle.sweep(...)``."""
    import oracle as definitions  # tests/, on pytest's pythonpath

    return definitions


@pytest.fixture(scope="session")
def paper_lengths():
    """The paper's grid, odd lengths 1 to 21 (the estimators' default), written out here so
    that a change of the package's default shows."""
    lengths = np.arange(1, 22, 2)
    lengths.setflags(write=False)
    return lengths


def _data_folder(name, *content):
    folder = DATA / name
    missing = [part for part in content if not (folder / part).exists()]
    if missing:
        pytest.skip(f"the shared {name} data is absent: no {folder / missing[0]}")
    return folder


@pytest.fixture(scope="session")
def corridor():
    """The corridor pair's folder (111 frames, see its README); skips the test when absent."""
    return _data_folder(
        "corridor",
        "query",
        "ref",
        "similarity",
        "ground_truth_pairs.npy",
        "ground_truth_new.npy",
    )


@pytest.fixture(scope="session")
def nordland_folder():
    """The Nordland summer/winter folder (1788 frames each); skips the test when absent."""
    return _data_folder("nordland", "summer", "winter")
