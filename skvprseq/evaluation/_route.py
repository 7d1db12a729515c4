"""A traverse pair as the protocol splits it: the sweep, the reference windows, and the
contiguous train, validation and test parts of the chunk list."""

from dataclasses import dataclass

import numpy as np

from ..engine._sweep import SweepResult
from ._splits import paper_split


@dataclass(frozen=True, eq=False)
class Route:
    """A sweep, its reference windows and the contiguous train/validation/test split.

    What the protocol fits on (the calibration part: train and validation) and what its
    report scores (the test part), built by :meth:`split`.
    """

    sweep: SweepResult
    windows: object
    train: np.ndarray
    valid: np.ndarray
    test: np.ndarray

    @classmethod
    def split(cls, sweep, windows, fractions):
        _check_sweep_and_windows(sweep, windows)
        parts = paper_split(len(sweep.recall), fractions)
        if min(len(part) for part in parts) == 0 or len(parts[0]) < 2:
            sizes = "/".join(str(len(part)) for part in parts)
            raise ValueError(
                f"{len(sweep.recall)} chunks are too few for the train/validation/test split "
                f"(got {sizes}); use a longer route, or smaller chunks or step"
            )
        return cls(sweep, windows, *parts)

    @property
    def lengths(self):
        return self.sweep.lengths

    @property
    def calibration(self):
        return np.concatenate([self.train, self.valid])

    def windows_of(self, part):
        # Parts are contiguous: a slice keeps a strided view a view.
        return self.windows[part[0] : part[-1] + 1]

    def recall_of(self, part):
        return self.sweep.recall[part]

    @property
    def split_sizes(self):
        return {"train": len(self.train), "valid": len(self.valid), "test": len(self.test)}


def _check_sweep_and_windows(sweep, windows):
    if not isinstance(sweep, SweepResult):
        raise TypeError(f"sweep must be a SweepResult, got {type(sweep).__name__}")
    if len(windows) != len(sweep.recall):
        raise ValueError(
            f"windows has {len(windows)} chunks but the sweep has {len(sweep.recall)}; pass "
            "sweep.chunks.reference_windows(reference)"
        )
    check_starts_at_one(sweep.lengths)


def check_starts_at_one(lengths):
    """Refuse a grid of lengths (checked by :func:`check_lengths`) that lacks length 1."""
    if lengths[0] != 1:
        raise ValueError(
            f"the protocol compares with single-frame matching (No Seq): the sweep's lengths "
            f"must start at 1, got {list(map(int, lengths))}"
        )
