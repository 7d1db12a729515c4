"""The candidate search: a sweep that scores, for each query, only the reference frames that the
single-frame matches of its sequence's frames vote for. Callers validate.

For query ``i`` at length ``L`` (Definitions: def-candidate-vote), every frame ``i + k`` of its
sequence (offsets ``k`` inside the query traverse) takes its ``K`` best single-frame matches
``m`` inside the chunk's reference window (an index, :mod:`._index`), and votes for the
reference frame the sequence would start from to pass through ``m`` at that offset: ``m -
floor(s * k + 0.5)`` for each slope ``s`` searched. The candidates of ``(i, L)`` are the
votes that land inside the window; they grow with ``L`` (a longer sequence has more voters).
Only they are scored, by the sweep's exact sequence rule, and the best wins, ties to the
smallest frame. With ``K`` at least the window, the ``k = 0`` frame alone votes for every
frame of the window: the full search.

A *group* is the chunks sharing one reference window (a global search has one); a *block* is
a run of a group's query frames whose matches are found with one pass over the window's
references. A block is computed by :func:`candidate_block` from plain data, so that it can
run in this process or on a Dask worker (:mod:`._distributed`).
"""

from dataclasses import dataclass

import numpy as np

from .._validation import check_finite
from ._index import (
    ExactIndex,
    FaissIndex,
    PrecomputedIndex,
    degenerate_collector,
    merge_top_k,
)
from ._similarity import (
    DescriptorSimilarity,
    degenerate_rows,
    prepare_pair,
    read_rows,
)

# Query frames per block by default: its matches come from one pass over the window's
# references (read once per block), so a larger block reads them less often; its top-K table
# is small. A block is also what a Dask worker computes.
BLOCK_FRAMES = 4096
# Query frames scored together: the candidate table holds (n_lengths, frames, candidates).
SCORE_FRAMES = 128
_NONE = np.iinfo(np.int64).max  # an empty slot of a candidate table, sorted last
# A block whose voters' similarities to the window (and the sequences' reach past it) fit in
# this many bytes computes them in one product and reads matches and terms from it: cheaper
# than a dot product per pair when the window is small (a route's window, the Nordland half).
DENSE_BYTES = 64 * 2**20


@dataclass(frozen=True, eq=False)
class CandidateSetup:
    """What every block of a candidate search reads (plain data, no arrays of frames).

    Attributes
    ----------
    plan : SequencePlan
    n_query, n_reference : int
    k : int
        Matches per frame, at most the window's size.
    exclusion : int or None
        The confidence's exclusion (None: recall alone).
    index : {"exact", "faiss"}
    index_params : dict
    block_frames : int
        Query frames per block.
    """

    plan: object
    n_query: int
    n_reference: int
    k: int
    exclusion: int | None
    index: str = "exact"
    index_params: dict | None = None
    block_frames: int = BLOCK_FRAMES

    @property
    def per_query(self):
        return self.exclusion is not None


class DescriptorPairs:
    """Frame similarities of chosen ``(query frame, reference frame)`` pairs, computed from
    descriptors by the sweep's arithmetic (:func:`prepare_pair`), rows read from memory or a
    memory map only where a pair needs them, checked for NaN and inf, constant rows recorded
    in ``degenerate``."""

    def __init__(self, query, reference, metric):
        self.query, self.reference, self.metric = query, reference, metric
        self.degenerate = {"query": set(), "reference": set()}

    def _rows(self, name, frames):
        """The rows ``frames`` (sorted, distinct) of one traverse, as read and checked."""
        array = getattr(self, name)
        if len(frames) and frames[-1] - frames[0] + 1 == len(frames):
            rows = read_rows(array, int(frames[0]), int(frames[-1]) + 1)
        else:
            rows = read_rows(array[frames], 0, len(frames))
        check_finite(rows, name)
        blank = np.flatnonzero(degenerate_rows(rows))
        if blank.size:
            self.degenerate[name].update(frames[blank].tolist())
        return rows

    def query_rows(self, frames):
        return self._rows("query", frames)

    def dense(self, frames, r0, r1):
        """``S[frames, r0:r1]`` in one product, by the sweep's arithmetic."""
        queries = self._rows("query", frames)
        references = self._rows("reference", np.arange(r0, r1))
        return prepare_pair(queries, references, self.metric).similarity()

    def index(self, setup):
        """The top-K index of the references (searched inside a window at each call)."""
        on_rows = degenerate_collector(self.degenerate)
        if setup.index == "faiss":
            return FaissIndex(self.reference, self.metric, setup.index_params, on_rows=on_rows)
        return ExactIndex(self.reference, self.metric, on_rows=on_rows)

    def values(self, query_frames, reference_frames, pair_query, pair_reference):
        """``S[query_frames[pair_query], reference_frames[pair_reference]]``, float32, for
        pairs grouped by query frame (``pair_query`` sorted)."""
        queries = self._rows("query", query_frames)
        references = self._rows("reference", reference_frames)
        pair = prepare_pair(queries, references, self.metric)
        values = np.empty(len(pair_query), dtype=np.float32)
        bounds = np.searchsorted(pair_query, np.arange(len(query_frames) + 1))
        for row in range(len(query_frames)):
            start, stop = bounds[row], bounds[row + 1]
            if start == stop:
                continue
            columns = pair_reference[start:stop]
            products = pair.reference[columns] @ pair.query[row]
            if self.metric == "cosine":
                values[start:stop] = products
                continue
            squared = pair.query_sq[row] + pair.reference_sq[columns] - 2 * products
            distance = np.sqrt(np.maximum(squared, 0))
            if pair.scale != 1:
                with np.errstate(over="ignore"):
                    distance *= np.float32(pair.scale)
                if not np.isfinite(distance).all():
                    raise ValueError(
                        "the Euclidean distances between the descriptors exceed the float32 "
                        "range; divide the descriptors by a common factor"
                    )
            values[start:stop] = -distance
        return values


class PrecomputedPairs:
    """Frame similarities of chosen pairs, read from a precomputed matrix."""

    def __init__(self, similarity):
        self.similarity = similarity
        self.degenerate = {"query": set(), "reference": set()}

    def query_rows(self, frames):
        return frames

    def dense(self, frames, r0, r1):
        values = np.asarray(self.similarity[frames, r0:r1], dtype=np.float32)
        check_finite(values, "similarity")
        return values

    def index(self, setup):
        if setup.index == "faiss":
            raise ValueError(
                "index='faiss' indexes descriptors; with a precomputed similarity the exact "
                "index reads the matrix (index='exact')"
            )
        return PrecomputedIndex(self.similarity)

    def values(self, query_frames, reference_frames, pair_query, pair_reference):
        values = np.empty(len(pair_query), dtype=np.float32)
        bounds = np.searchsorted(pair_query, np.arange(len(query_frames) + 1))
        for row, frame in enumerate(query_frames.tolist()):
            start, stop = bounds[row], bounds[row + 1]
            if start < stop:
                columns = reference_frames[pair_reference[start:stop]]
                values[start:stop] = np.asarray(self.similarity[frame], dtype=np.float32)[columns]
        check_finite(values, "similarity")
        return values


class DenseValues:
    """Frame similarities of pairs read from a block ``S[frames, r0:r1]`` computed at once."""

    def __init__(self, block, frames, r0, degenerate):
        self.block, self.frames, self.r0, self.degenerate = block, frames, r0, degenerate

    def lookup(self, query_frames, reference_frames):
        """``S[query_frames, reference_frames]``, element by element."""
        return self.block[np.searchsorted(self.frames, query_frames), reference_frames - self.r0]


def pairs_of(source):
    """The pair reader of a sweep's similarity source."""
    if isinstance(source, DescriptorSimilarity):
        return DescriptorPairs(source.query, source.reference, source.metric)
    return PrecomputedPairs(source.similarity)


def voters(queries, setup):
    """The query frames whose matches the sequences of ``queries`` read: each query's frames
    ``i + k`` for every offset of the longest length, inside the query traverse."""
    behind, ahead = setup.plan.query_reach
    lo = max(0, int(queries.min()) - behind)
    hi = min(setup.n_query, int(queries.max()) + ahead + 1)
    reach = np.zeros(hi - lo, dtype=bool)
    for offset in range(-behind, ahead + 1):
        frames = queries + offset
        reach[frames[(frames >= lo) & (frames < hi)] - lo] = True
    return np.flatnonzero(reach) + lo


def vote(queries, frames, matches, setup, lo, hi):
    """The candidates of each query at each length.

    Parameters
    ----------
    queries : ndarray of int, shape (n,)
    frames, matches : ndarray of int, shapes (n_frames,) and (n_frames, K)
        The voting frames (sorted) and their matches, best first, ``-1`` for none.
    setup : CandidateSetup
    lo, hi : int
        The reference window.

    Returns
    -------
    candidates : ndarray of int64, shape (n, n_candidates)
        Each query's candidates, ascending, padded with a value past every frame.
    entry : ndarray of int8, same shape
        The index of the first length at which each candidate is voted for.
    """
    n_lengths = len(setup.plan.lengths)
    keys = []
    for length_index, offset, steps in setup.plan.terms():
        voter = queries + offset
        inside = (voter >= 0) & (voter < setup.n_query)
        position = np.searchsorted(frames, np.where(inside, voter, frames[0]))
        found = matches[position]
        found = np.where(inside[:, None], found, -1)
        for step in steps.tolist():
            candidate = found - step
            ok = (found >= 0) & (candidate >= lo) & (candidate < hi)
            keys.append(np.where(ok, candidate * n_lengths + length_index, _NONE))
    keys = np.sort(np.concatenate(keys, axis=1), axis=1)
    candidate = np.where(keys == _NONE, _NONE, keys // n_lengths)
    # A candidate's first key holds its first length (keys sort by frame, then length).
    first = np.ones(keys.shape, dtype=bool)
    first[:, 1:] = candidate[:, 1:] != candidate[:, :-1]
    first &= candidate != _NONE
    rows, columns = np.nonzero(first)
    counts = np.bincount(rows, minlength=len(queries))
    position = np.arange(rows.size) - np.repeat(np.cumsum(counts) - counts, counts)
    width = max(1, int(counts.max(initial=0)))
    candidates = np.full((len(queries), width), _NONE, dtype=np.int64)
    entry = np.full((len(queries), width), n_lengths, dtype=np.int8)
    candidates[rows, position] = candidate[rows, columns]
    entry[rows, position] = keys[rows, columns] % n_lengths
    return candidates, entry


def score(queries, candidates, entry, pairs, setup):
    """Sequence scores ``(n_lengths, n, n_candidates)`` float32 of each query's candidates,
    by the exact rule (:func:`band_scores`' arithmetic: terms summed in plan order in float64,
    the mean cast to float32, the best over the slopes); ``-inf`` where a slot holds no
    candidate at that length."""
    plan = setup.plan
    terms = list(plan.terms())
    has = candidates != _NONE
    # Every (query frame, reference frame) pair the terms read.
    frame_of, reference_of, usable = [], [], []
    for _, offset, steps in terms:
        voter = queries + offset
        inside = (voter >= 0) & (voter < setup.n_query)
        for step in steps.tolist():
            reference = candidates + step
            ok = has & inside[:, None] & (reference >= 0) & (reference < setup.n_reference)
            frame_of.append(np.broadcast_to(voter[:, None], candidates.shape))
            reference_of.append(np.where(ok, reference, 0))
            usable.append(ok)
    frame_of = np.stack(frame_of)
    reference_of = np.stack(reference_of)
    usable = np.stack(usable)
    term_values = np.zeros(usable.shape, dtype=np.float32)
    if isinstance(pairs, DenseValues):
        # Read straight from the block: nothing to deduplicate.
        term_values[usable] = pairs.lookup(frame_of[usable], reference_of[usable])
    else:
        term_values[usable] = _pair_values(frame_of, reference_of, usable, pairs, setup)
    return _sequence_scores(terms, term_values, usable, candidates, entry, has, plan)


def _pair_values(frame_of, reference_of, usable, pairs, setup):
    """The similarities of the usable pairs, each distinct pair computed once."""
    # The query frames read are a run; the reference frames, marked in a traverse-long mask
    # (cheaper than sorting the pairs' frames).
    first_frame = int(frame_of[usable].min())
    query_frames = np.arange(first_frame, int(frame_of[usable].max()) + 1)
    marked = np.zeros(setup.n_reference, dtype=bool)
    marked[reference_of[usable]] = True
    reference_frames = np.flatnonzero(marked)
    reference_pos = np.cumsum(marked, dtype=np.int64) - 1
    keys = (frame_of[usable] - first_frame) * len(reference_frames) + reference_pos[
        reference_of[usable]
    ]
    pair_keys, pair_of_term = np.unique(keys, return_inverse=True)
    values = pairs.values(
        query_frames,
        reference_frames,
        pair_keys // len(reference_frames),
        pair_keys % len(reference_frames),
    )
    return values[pair_of_term]


def _sequence_scores(terms, term_values, usable, candidates, entry, has, plan):
    """The scores of :func:`score` from every term's similarities (0 where not usable)."""
    n_lengths = len(plan.lengths)
    n_slopes = plan.n_slopes
    total = np.zeros((n_slopes, *candidates.shape), dtype=np.float64)
    count = np.zeros((n_slopes, *candidates.shape), dtype=np.int32)
    scores = np.full((n_lengths, *candidates.shape), -np.inf, dtype=np.float32)
    term = 0
    for index in range(n_lengths):
        while term < len(terms) * n_slopes and terms[term // n_slopes][0] == index:
            slope = term % n_slopes
            total[slope] += term_values[term]
            count[slope] += usable[term]
            term += 1
        best = None
        for slope in range(n_slopes):
            mean = np.divide(total[slope], np.maximum(count[slope], 1)).astype(np.float32)
            best = mean if best is None else np.maximum(best, mean)
        scored = has & (entry <= index)
        scores[index][scored] = best[scored]
    return scores


def truth_of(ground_truth, queries, candidates):
    """``ground_truth[queries[a], candidates[a, t]]`` as a bool array (False for empty slots)."""
    rows = ground_truth[queries]
    rows.sort_indices()
    n_reference = ground_truth.shape[1]
    owner = np.repeat(np.arange(len(queries), dtype=np.int64), np.diff(rows.indptr))
    keys = owner * n_reference + rows.indices
    wanted = np.arange(len(queries), dtype=np.int64)[:, None] * n_reference + np.minimum(
        candidates, n_reference - 1
    )
    position = np.minimum(np.searchsorted(keys, wanted), max(len(keys) - 1, 0))
    if len(keys) == 0:
        return np.zeros(candidates.shape, dtype=bool)
    return (keys[position] == wanted) & (candidates != _NONE)


def decide(scores, candidates, truth, exclusion):
    """Per length and query: whether the best candidate (ties to the smallest frame) is
    correct, its hypothesis strength against the scored candidates farther than
    ``exclusion`` from it, and the rank of the best correct scored candidate (0: none).

    Returns arrays of shape ``(n, n_lengths)``; the last two None without ``exclusion``.
    """
    best = scores.argmax(axis=-1)  # candidates ascend: the first maximum is the smallest frame
    rows = np.arange(candidates.shape[0])
    correct = truth[rows, best].T
    if exclusion is None:
        return correct, None, None
    chosen = candidates[rows, best]  # (n_lengths, n)
    best_score = np.take_along_axis(scores, best[..., None], axis=-1)[..., 0]
    far = np.abs(candidates[None] - chosen[..., None]) > exclusion
    rival = np.where(far, scores, -np.inf).max(axis=-1)
    with np.errstate(invalid="ignore"):
        # +inf where no candidate is that far; -inf where an approximate index left a query
        # no candidate at all (its match is then a miss).
        strength = np.where(best_score > -np.inf, best_score - rival, -np.inf)
    best_correct = np.where(truth[None], scores, -np.inf).max(axis=-1)
    above = (scores > best_correct[..., None]).sum(axis=-1)
    rank = np.where(best_correct > -np.inf, 1 + above, 0).astype(np.int32)
    return correct, strength.T.astype(np.float32), rank.T


@dataclass(frozen=True, eq=False)
class FrameOutcome:
    """Outcomes of a block's query frames (rows) at each length (columns); ``degenerate``:
    the constant frames met."""

    frames: np.ndarray
    correct: np.ndarray
    confidence: np.ndarray | None
    rank: np.ndarray | None
    degenerate: dict


def block_matches(pairs, setup, queries, lo, hi, index=None):
    """The voting frames of ``queries`` and their top-K matches in ``lo .. hi - 1``."""
    frames = voters(queries, setup)
    if index is None:
        index = pairs.index(setup)
    matches, _ = index.search(pairs.query_rows(frames), setup.k, lo, hi)
    return frames, matches


def candidate_block(pairs, setup, queries, ground_truth, lo, hi, matched=None, index=None):
    """The outcomes of the query frames ``queries`` (sorted) against the window ``lo .. hi -
    1``: their voters' matches (``matched``, or found here), the vote, the scores, the
    decisions. ``ground_truth`` holds the rows of ``queries``."""
    values = pairs
    left, right = setup.plan.reach(0)
    r0, r1 = max(0, lo - left), min(setup.n_reference, hi + right)
    frames = voters(queries, setup) if matched is None else matched[0]
    if len(frames) * (r1 - r0) * 4 <= DENSE_BYTES:
        block = pairs.dense(frames, r0, r1)
        values = DenseValues(block, frames, r0, pairs.degenerate)
        if matched is None and setup.index == "exact":
            k = setup.k
            scores = np.full((len(frames), k), -np.inf, dtype=np.float32)
            found = np.full((len(frames), k), -1, dtype=np.int64)
            merge_top_k(scores, found, block[:, lo - r0 : hi - r0], lo, k)
            matched = frames, found
    frames, matches = (
        matched if matched is not None else block_matches(pairs, setup, queries, lo, hi, index)
    )
    n_lengths = len(setup.plan.lengths)
    shape = (len(queries), n_lengths)
    correct = np.empty(shape, dtype=bool)
    confidence = np.empty(shape, dtype=np.float32) if setup.per_query else None
    rank = np.empty(shape, dtype=np.int32) if setup.per_query else None
    local = np.arange(len(queries))
    for start in range(0, len(queries), SCORE_FRAMES):
        part = slice(start, start + SCORE_FRAMES)
        some = queries[part]
        candidates, entry = vote(some, frames, matches, setup, lo, hi)
        scores = score(some, candidates, entry, values, setup)
        truth = truth_of(ground_truth, local[part], candidates)
        hits, strength, ranks = decide(scores, candidates, truth, setup.exclusion)
        correct[part] = hits
        if setup.per_query:
            confidence[part], rank[part] = strength, ranks
    return FrameOutcome(queries, correct, confidence, rank, pairs.degenerate)


def groups_of(chunks):
    """``(reference_start, chunk indices, query frames)`` of each group of chunks sharing a
    reference window; the query frames are the union of the group's query windows."""
    for start in np.unique(chunks.reference_start).tolist():
        members = np.flatnonzero(chunks.reference_start == start)
        covered = np.zeros(chunks.n_query, dtype=bool)
        for first in chunks.query_start[members].tolist():
            covered[first : first + chunks.query_size] = True
        yield start, members, np.flatnonzero(covered)


def frame_blocks(frames, size):
    """The blocks of a group's query frames, ``size`` each."""
    for start in range(0, len(frames), size):
        yield frames[start : start + size]


def assemble(outcomes, chunks, setup, finished):
    """``(correct, confidence, rank)`` of every chunk, query and length, from the outcomes of
    every group's blocks: ``outcomes`` yields ``(members, outcome)``."""
    shape = (len(chunks), chunks.query_size, len(setup.plan.lengths))
    correct = np.empty(shape, dtype=bool)
    confidence = np.empty(shape, dtype=np.float32) if setup.per_query else None
    rank = np.empty(shape, dtype=np.int32) if setup.per_query else None
    for members, outcome in outcomes:
        for chunk in members.tolist():
            first = int(chunks.query_start[chunk])
            a = outcome.frames - first
            inside = (a >= 0) & (a < chunks.query_size)
            correct[chunk, a[inside]] = outcome.correct[inside]
            if setup.per_query:
                confidence[chunk, a[inside]] = outcome.confidence[inside]
                rank[chunk, a[inside]] = outcome.rank[inside]
        finished(len(outcome.frames))
    return correct, confidence, rank


def candidate_search(source, ground_truth, chunks, setup, finished):
    """``(correct, confidence, rank, degenerate)`` of a candidate search in this process."""
    pairs = pairs_of(source)
    # One index for every window and block: a faiss index is built once.
    index = pairs.index(setup)

    def outcomes():
        for lo, members, frames in groups_of(chunks):
            hi = lo + chunks.reference_size
            for queries in frame_blocks(frames, setup.block_frames):
                yield (
                    members,
                    candidate_block(
                        pairs, setup, queries, ground_truth[queries], lo, hi, index=index
                    ),
                )

    correct, confidence, rank = assemble(outcomes(), chunks, setup, finished)
    return correct, confidence, rank, pairs.degenerate
