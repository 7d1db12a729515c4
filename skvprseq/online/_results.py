"""What the online localizer returns: one frame's match, and a whole traverse's matches."""

from dataclasses import dataclass

import numpy as np

from .._validation import read_only

__all__ = ["LocalizationResult", "OnlineMatch"]


@dataclass(frozen=True, slots=True)
class OnlineMatch:
    """The match of one query frame, from :meth:`OnlineLocalizer.step`.

    Attributes
    ----------
    reference : int
        Index of the matched reference frame (inside the window).
    length : int
        The sequence length used.
    confidence : float
        Hypothesis strength of the match: its sequence score minus the best score among the
        window's candidates farther than ``exclusion`` frames from it (``inf`` where there is
        none), as ``SweepResult.confidence``.
    score : float
        The sequence score of the match: the mean frame similarity along its trailing
        sequence.
    tracked : bool, default=False
        Whether the candidates were a tracked window of the localizer's own prior (False: a
        global search, or the window the caller gave).
    """

    reference: int
    length: int
    confidence: float
    score: float
    tracked: bool = False


@dataclass(frozen=True, eq=False)
class LocalizationResult:
    """The matches of a traverse, from :meth:`OnlineLocalizer.localize`.

    Frozen: its arrays are read-only.

    Attributes
    ----------
    reference : ndarray of int64, shape (n_queries,)
        The matched reference frame of each query.
    length : ndarray of int64, shape (n_queries,)
        The sequence length each query used.
    confidence : ndarray of float32, shape (n_queries,)
        Hypothesis strength of each match (see :class:`OnlineMatch`).
    score : ndarray of float32, shape (n_queries,)
        Sequence score of each match.
    tracked : ndarray of bool, shape (n_queries,)
        Whether each query's candidates were a tracked window of the localizer's own prior
        (False: a global search, or the window the caller gave). All False when not given.
    """

    reference: np.ndarray
    length: np.ndarray
    confidence: np.ndarray
    score: np.ndarray
    tracked: np.ndarray = None

    def __post_init__(self):
        if self.tracked is None:
            object.__setattr__(self, "tracked", np.zeros(len(self.reference), dtype=bool))
        for name, dtype in (
            ("reference", np.int64),
            ("length", np.int64),
            ("confidence", np.float32),
            ("score", np.float32),
            ("tracked", np.bool_),
        ):
            object.__setattr__(self, name, read_only(getattr(self, name), dtype))
        sizes = {
            len(getattr(self, name))
            for name in ("reference", "length", "confidence", "score", "tracked")
        }
        if len(sizes) > 1:
            raise ValueError(
                "reference, length, confidence, score and tracked must have the same length"
            )

    def __len__(self):
        return len(self.reference)

    def __getitem__(self, index):
        """The :class:`OnlineMatch` of query ``index``."""
        return OnlineMatch(
            int(self.reference[index]),
            int(self.length[index]),
            float(self.confidence[index]),
            float(self.score[index]),
            bool(self.tracked[index]),
        )

    def __repr__(self):
        median = f"{np.median(self.length):g}" if len(self) else "n/a"
        return f"LocalizationResult(n_queries={len(self)}, median_length={median})"
