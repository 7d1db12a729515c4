"""The sweep's unit of work: a block of chunks (or of one chunk's queries), what it reads, how it
is cut, and its per-query outcomes. Callers validate.

A block is computed by :func:`sweep_block` from a :class:`SweepSetup` alone, a module-level
function of plain data and a similarity source, so that blocks can run anywhere the setup can
be sent: in this process, in threads, or elsewhere.
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ._contrast import enhance_rows
from ._matching import ground_truth_band, plan_blocks, window_best
from ._sequences import band_scores
from ._similarity import valid_cells
from ._sliding import sliding_window_best
from ._speed_range import SpeedRangePlan, speed_range_scores

# Candidate scores per block of chunks, in bytes: the argmax reads each chunk's
# (n_lengths, query_size, reference_size) block, so this bounds the working memory.
BLOCK_BYTES = 32 * 2**20


def _slides(chunks):
    """The step between chunks, when their best candidates are cheaper from the maxima of
    sliding blocks (:mod:`._sliding`) than window by window; else 0.

    Each query row lies in about ``query_size / step`` windows of ``reference_size``
    candidates: window by window costs that many passes over them, the blocks a few passes
    over the row's ``query_size + reference_size`` candidates and a few lookups per window
    (measured: blocks win from about 25 windows per row).
    """
    steps = np.diff(chunks.query_start)
    if len(chunks) < 2 or not chunks.reference_step or np.any(steps != steps[0]) or steps[0] < 1:
        return 0
    step = int(steps[0])
    windows_per_row = chunks.query_size / step
    by_window = windows_per_row * chunks.reference_size
    by_blocks = 6 * (chunks.query_size + chunks.reference_size) + 5 * windows_per_row
    return step if by_window > 2 * by_blocks else 0


class Block(NamedTuple):
    """The chunks ``first .. stop - 1`` (in query order) and their queries ``a0 .. a1 - 1``."""

    first: int
    stop: int
    a0: int
    a1: int


@dataclass(frozen=True, eq=False)
class SweepSetup:
    """What every block of a sweep reads: the similarity source, the sequence plan, the
    ground truth and the chunks' windows in query order. Build it with :meth:`from_chunks`.

    Attributes
    ----------
    source : DescriptorSimilarity or PrecomputedSimilarity
        Where the bands of frame similarities come from.
    ground_truth : scipy.sparse.csr_array of bool, shape (n_query, n_reference)
    plan : SequencePlan or SpeedRangePlan
        The terms of every sequence of the length grid (over a speed range: its shared
        sums).
    order : ndarray of int
        The chunks' indices in query order: position ``p`` of the arrays below, and of a
        block, is chunk ``order[p]``.
    query_start, reference_start : ndarray of int
        The windows' starts, in query order.
    query_size, reference_size : int
    enhance : int or None
        The radius of the contrast enhancement.
    exclusion : int or None
        With per-query outcomes, the confidence's exclusion, at most ``reference_size``: a
        zone as wide as the window leaves no rival, so a wider one means the same.
    sliding : int
        The step between chunks when their windows' best candidates come from sliding block
        maxima, else 0.
    """

    source: object
    ground_truth: object
    plan: object
    order: np.ndarray
    query_start: np.ndarray
    reference_start: np.ndarray
    query_size: int
    reference_size: int
    enhance: int | None
    exclusion: int | None
    sliding: int

    @classmethod
    def from_chunks(cls, chunks, plan, source, ground_truth, *, enhance, exclusion):
        """The setup of sweeping ``chunks``; ``exclusion`` None for recall alone."""
        order = np.argsort(chunks.query_start, kind="stable")
        return cls(
            source=source,
            ground_truth=ground_truth,
            plan=plan,
            order=order,
            query_start=chunks.query_start[order],
            reference_start=chunks.reference_start[order],
            query_size=chunks.query_size,
            reference_size=chunks.reference_size,
            enhance=enhance,
            exclusion=None if exclusion is None else min(exclusion, chunks.reference_size),
            sliding=_slides(chunks),
        )

    @property
    def per_query(self):
        return self.exclusion is not None

    @property
    def n_chunks(self):
        return len(self.order)

    def blocks(self, block_size=None):
        """The blocks of the sweep (:class:`Block`), each about :data:`BLOCK_BYTES` of
        candidate scores, or of ``block_size`` chunks."""
        query_size, reference_size = self.query_size, self.reference_size
        itemsize = len(self.plan.lengths) * self.source.dtype.itemsize
        if block_size is None and self.sliding:
            # Blocks bounded by their band of scores: a query row holds its windows' width.
            # But at least the chunks of two windows' worth of rows, else the blocks would
            # not slide at all on windows of several hundred frames, and each chunk would
            # cost its query_size x reference_size block again: memory then grows as the
            # window's square (about 120 MiB of scores for windows of 675), not the time.
            rows = BLOCK_BYTES // (itemsize * (query_size + reference_size))
            block_size = max(
                (rows - query_size) // self.sliding + 1, 2 * query_size // self.sliding
            )
        elif block_size is None:
            # Blocks bounded by their windows of candidates.
            block_size = max(1, BLOCK_BYTES // (itemsize * query_size * reference_size))
        for block in plan_blocks(
            self.query_start,
            self.reference_start,
            query_size,
            reference_size,
            max_chunks=block_size,
            max_width=2 * (query_size + reference_size - 1),
            max_rows=max(1, BLOCK_BYTES // (itemsize * reference_size)),
        ):
            yield Block(*block)


@dataclass(frozen=True, eq=False)
class BlockOutcome:
    """One block's per-query outcomes, from :func:`sweep_block`.

    Attributes
    ----------
    chunks : ndarray of int
        The indices of the block's chunks (into the swept chunks).
    queries : slice
        The block's queries of each of its chunks.
    finished : int
        The chunks whose last queries the block holds.
    correct : ndarray of bool, shape (n_chunks, n_queries, n_lengths)
        Whether each query's match is correct, at each length.
    confidence, rank : ndarray of float32 and int32, same shape, or None
        With per-query outcomes: the hypothesis strength of each match and the rank of the
        best correct candidate.
    """

    chunks: np.ndarray
    queries: slice
    finished: int
    correct: np.ndarray
    confidence: np.ndarray | None = None
    rank: np.ndarray | None = None


def _band_geometry(setup, block):
    """``(skew, d0, width, col_offset)``: the band of the block's candidates in the coordinates
    where it is narrower, diagonals (windows that follow the route; query ``a0 + u`` of chunk
    ``c`` has its candidate ``t`` on the diagonal ``lag[c] + t - a0 - u``, ``skew=1``), or
    reference frames (windows wider than the run of queries: a global search, ``skew=0``);
    its first column, its width, and each chunk's first column (of its query ``a0``)."""
    first, stop, a0, a1 = block
    starts = setup.query_start[first:stop]
    references = setup.reference_start[first:stop]
    lags = references - starts
    diagonal_width = int(lags.max()) - int(lags.min()) + (a1 - a0) + setup.reference_size - 1
    reference_width = int(references.max()) - int(references.min()) + setup.reference_size
    if reference_width < diagonal_width:
        d0 = int(references.min())
        return 0, d0, reference_width, references - d0
    d0 = int(lags.min()) - (a1 - 1)
    return 1, d0, diagonal_width, lags - a0 - d0


def sweep_block(setup, block):
    """The per-query outcomes of one :class:`Block` of the sweep described by ``setup``."""
    first, stop, a0, a1 = block
    plan, n_query = setup.plan, setup.ground_truth.shape[0]
    n_reference = setup.ground_truth.shape[1]
    starts = setup.query_start[first:stop]
    n_queries = a1 - a0
    candidate_lo, candidate_hi = int(starts[0]) + a0, int(starts[-1]) + a1
    row_offset = starts - starts[0]
    skew, d0, width, col_offset = _band_geometry(setup, block)
    behind, ahead = plan.query_reach
    lo, hi = max(0, candidate_lo - behind), min(n_query, candidate_hi + ahead)
    # The band reaches past the candidates' columns by the trajectories' reach, and by the
    # contrast window beyond that.
    left, right = plan.reach(skew)
    radius = setup.enhance or 0
    band_d0, band_width = d0 - left, width + left + right
    band = setup.source.band(lo, hi, band_d0 - radius, band_width + 2 * radius, skew)
    if setup.enhance is not None:
        first_references = skew * np.arange(lo, hi) + band_d0 - radius
        band = enhance_rows(band, first_references, n_reference, radius)
    if isinstance(plan, SpeedRangePlan):
        scores = speed_range_scores(
            band,
            candidate_lo - lo,
            candidate_hi - candidate_lo,
            plan,
            (left, right),
            skew,
            (candidate_lo, d0, n_query, n_reference),
        )
    else:
        valid = valid_cells(lo, hi, band_d0, band_width, n_reference, skew)
        scores = band_scores(
            band, valid, candidate_lo - lo, candidate_hi - candidate_lo, plan, (left, right), skew
        )
    truth = ground_truth_band(setup.ground_truth, candidate_lo, candidate_hi, d0, width, skew)
    find_best = sliding_window_best if setup.sliding and len(starts) > 1 else window_best
    best, strength, rank = find_best(
        scores,
        row_offset,
        col_offset,
        n_queries,
        setup.reference_size,
        setup.exclusion,
        truth if setup.per_query else None,
        skew,
    )
    queries = np.arange(n_queries)
    rows = row_offset[:, None] + queries
    cols = col_offset[:, None] + best - skew * queries

    def per_query(values):
        # (n_lengths, n_chunks, n_queries) -> (n_chunks, n_queries, n_lengths)
        return None if values is None else values.transpose(1, 2, 0)

    return BlockOutcome(
        chunks=setup.order[first:stop],
        queries=slice(a0, a1),
        finished=(stop - first) * (a1 == setup.query_size),
        correct=per_query(truth[rows, cols]),
        confidence=per_query(strength),
        rank=per_query(rank),
    )
