"""skvprseq: learn, per place, how long a visual place recognition sequence must be.

An implementation of Malone, Vora, Peynot and Milford, "Dynamically Modulating Visual
Place Recognition Sequence Length For Minimum Acceptable Performance Scenarios"
(IROS 2024), as scikit-learn estimators. Data flows one way: descriptors -> chunks ->
sweep -> (windows, recall table) -> estimators -> metrics and report.
"""

from ._chunks import Chunks, make_chunks
from ._ground_truth import (
    as_ground_truth,
    ground_truth_from_positions,
    ground_truth_from_tolerance,
)
from ._sweep import SweepResult, required_lengths, sequence_sweep

__version__ = "0.1.0.dev0"

__all__ = [
    "Chunks",
    "SweepResult",
    "as_ground_truth",
    "ground_truth_from_positions",
    "ground_truth_from_tolerance",
    "make_chunks",
    "required_lengths",
    "sequence_sweep",
]
