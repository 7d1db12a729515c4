"""The engine: ground truth, chunks and position priors, banded sequence matching, the sweep,
and the rules of the length grid. numpy and scipy only; nothing here imports torch."""

from ._chunks import Chunks, chunks_from_ground_truth, chunks_from_positions, make_chunks
from ._grid import required_lengths, snap_to_grid
from ._ground_truth import as_ground_truth, ground_truth_from_positions, ground_truth_from_tolerance
from ._priors import aligned_windows, resample_by_distance, windows_from_positions
from ._sweep import SweepResult, sequence_sweep

__all__ = [
    "Chunks",
    "SweepResult",
    "aligned_windows",
    "as_ground_truth",
    "chunks_from_ground_truth",
    "chunks_from_positions",
    "ground_truth_from_positions",
    "ground_truth_from_tolerance",
    "make_chunks",
    "required_lengths",
    "resample_by_distance",
    "sequence_sweep",
    "snap_to_grid",
    "windows_from_positions",
]
