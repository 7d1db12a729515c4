"""The paper's figures as scikit-learn style ``*Display`` classes; matplotlib is optional.

Each display has ``from_*`` class methods that check the data and draw it, and ``plot(ax=None,
...)``, which draws on ``ax`` (a new figure when None), stores the artists, ``ax_`` and
``figure_``, and returns the display; ``name`` titles the axes. Nothing here calls
``plt.show()``. Install matplotlib with ``pip install "skvprseq[plot]"``.
"""

from ._ami_scores import AMIScoresDisplay
from ._benchmark_deltas import BenchmarkDeltaDisplay
from ._length_profile import LengthProfileDisplay
from ._operating_curve import OperatingCurveDisplay
from ._precision_recall import LengthPrecisionRecallDisplay
from ._recall_sweep import RecallSweepDisplay
from ._required_length import RequiredLengthDisplay

__all__ = [
    "AMIScoresDisplay",
    "BenchmarkDeltaDisplay",
    "LengthPrecisionRecallDisplay",
    "LengthProfileDisplay",
    "OperatingCurveDisplay",
    "RecallSweepDisplay",
    "RequiredLengthDisplay",
]
