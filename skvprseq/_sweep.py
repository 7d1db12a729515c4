"""The sequence-length sweep: Recall@1 of every chunk at every length, and the lengths it requires."""

from dataclasses import dataclass

import numpy as np

from ._validation import check_lengths, check_recall_table, check_target_recall


def required_lengths(recall, lengths, *, target_recall):
    """The sequence length each chunk needs to reach ``target_recall``.

    The smallest length whose recall meets the target; where no length meets it, the
    length with the highest recall (ties go to the shorter one). This is the paper's rule
    (Sect. III-B); the authors' notebooks instead pick the length whose recall is closest
    above the target.

    Parameters
    ----------
    recall : array-like of shape (n_chunks, n_lengths)
        Recall@1 of each chunk (rows) at each length (columns).
    lengths : array-like of int, shape (n_lengths,)
        The lengths of the columns, strictly increasing.
    target_recall : float
        Target Recall@1, in (0, 1].

    Returns
    -------
    required : ndarray of int64, shape (n_chunks,)

    Examples
    --------
    >>> from skvprseq import required_lengths
    >>> recall = [[0.2, 0.6, 0.9], [0.1, 0.3, 0.2]]
    >>> required_lengths(recall, [1, 3, 5], target_recall=0.5).tolist()
    [3, 3]
    """
    lengths = check_lengths(lengths)
    recall = check_recall_table(recall, lengths, name="recall")
    target_recall = check_target_recall(target_recall)
    meets = recall >= target_recall
    # argmax returns the first maximum: the shortest length that meets the target, or
    # (where none does) the shortest length with the best recall.
    column = np.where(meets.any(axis=1), meets.argmax(axis=1), recall.argmax(axis=1))
    return lengths[column]


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Recall@1 of every chunk at every sequence length, from :func:`sequence_sweep`.

    Attributes
    ----------
    recall : ndarray of float64, shape (n_chunks, n_lengths)
        Fraction of each chunk's queries whose best match inside the chunk's reference
        window is correct, at each length.
    lengths : ndarray of int64, shape (n_lengths,)
        The sequence lengths of the columns of ``recall``.
    chunks : Chunks
        The windows of the rows of ``recall``.
    metric, alignment : str
        How frames were compared and how sequences were placed.
    """

    recall: np.ndarray
    lengths: np.ndarray
    chunks: object
    metric: str = "cosine"
    alignment: str = "centered"

    def required_lengths(self, target_recall):
        """The length each chunk needs to reach ``target_recall`` (see :func:`required_lengths`)."""
        return required_lengths(self.recall, self.lengths, target_recall=target_recall)

    def mean_recall(self):
        """Recall@1 at each length averaged over the chunks, shape (n_lengths,)."""
        return self.recall.mean(axis=0)

    def __repr__(self):
        return (
            f"SweepResult(n_chunks={len(self.recall)}, lengths={self.lengths.tolist()}, "
            f"metric={self.metric!r}, alignment={self.alignment!r})"
        )
