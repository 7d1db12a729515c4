"""Traverse pairs to try the method on: a synthetic generator and loaders for real data."""

from ._loaders import (
    ground_truth_from_position_files,
    load_descriptors,
    load_ground_truth,
    load_image_folder,
    load_positions,
)
from ._synthetic import TraversePair, make_traverse_pair

__all__ = [
    "TraversePair",
    "ground_truth_from_position_files",
    "load_descriptors",
    "load_ground_truth",
    "load_image_folder",
    "load_positions",
    "make_traverse_pair",
]
