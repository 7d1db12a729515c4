"""Traverse pairs to try the method on: a synthetic generator, loaders for real data, and image
descriptors that keep the spatial layout the appearance variation needs."""

from ._arrays import load_descriptors
from ._descriptors import HOGDescriptor, PatchNormalizedThumbnail
from ._images import load_image_folder
from ._positions import ground_truth_from_position_files, load_positions
from ._synthetic import TraversePair, make_traverse_pair
from ._tables import load_ground_truth

__all__ = [
    "HOGDescriptor",
    "PatchNormalizedThumbnail",
    "TraversePair",
    "ground_truth_from_position_files",
    "load_descriptors",
    "load_ground_truth",
    "load_image_folder",
    "load_positions",
    "make_traverse_pair",
]
