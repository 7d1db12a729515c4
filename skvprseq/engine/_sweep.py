"""The sequence-length sweep: Recall@1 of every chunk at every length."""

from contextlib import nullcontext
from dataclasses import dataclass, field

import numpy as np
from joblib import Parallel, cpu_count, delayed
from threadpoolctl import threadpool_limits
from tqdm.auto import tqdm

from .._compat import StrOptions, validate_params
from .._constraints import LENGTHS, N_JOBS, NON_NEGATIVE_INT, POSITIVE_INT, POSITIVE_REAL
from .._validation import check_lengths, check_numeric_array, read_only
from ._chunks import Chunks
from ._contrast import check_enhance, enhance_rows
from ._grid import DEFAULT_LENGTHS, required_lengths
from ._ground_truth import as_ground_truth
from ._matching import ground_truth_band, plan_blocks, running_count, window_best, window_pairs
from ._sequences import ALIGNMENTS, SequencePlan, band_scores, check_velocities, sequence_frames
from ._similarity import METRICS, DescriptorSimilarity, PrecomputedSimilarity, valid_cells
from ._sliding import sliding_best
from ._speed_range import SpeedRangePlan, check_speed_range, speed_range_scores

# Candidate scores per block of chunks, in bytes: the argmax reads each chunk's
# (n_lengths, query_size, reference_size) block, so this bounds the working memory.
BLOCK_BYTES = 32 * 2**20


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Recall@1 of every chunk at every sequence length, from :func:`sequence_sweep`.

    Frozen: its arrays are read-only.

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
    velocities : ndarray of float64
        The velocities searched (reference frames per query frame, relative to the
        chunks' ``ref_scale``).
    enhance : int or None
        The radius of the contrast enhancement, or None.
    speed_range : tuple of float or None
        ``(lo, hi)`` when the sweep searched a speed range (then ``velocities`` holds every
        velocity searched at some length), else None.
    correct : ndarray of bool, shape (n_chunks, query_size, n_lengths), or None
        With ``per_query=True``: whether query ``q`` of chunk ``c`` is matched correctly at
        each length; ``recall`` is ``correct.mean(axis=1)``.
    confidence : ndarray of float32, shape (n_chunks, query_size, n_lengths), or None
        With ``per_query=True``: the hypothesis strength of each match, its sequence score
        minus the best score among the window's candidates farther than ``exclusion``
        frames from it (``+inf`` where there is none).
    rank : ndarray of int32, shape (n_chunks, query_size, n_lengths), or None
        With ``per_query=True``: 1 + the number of the window's candidates scoring strictly
        higher than the query's best correct candidate, 0 where the window holds none, so
        that Recall@N is ``mean(1 <= rank <= N)``. An exact tie with a wrong candidate of
        smaller index counts as rank 1 here but as a miss in ``correct``, whose match goes
        to the smallest index.
    exclusion : int or None
        The ``exclusion`` of ``confidence``.
    """

    recall: np.ndarray
    lengths: np.ndarray
    chunks: object
    metric: str = "cosine"
    alignment: str = "centered"
    velocities: np.ndarray = field(default=(1.0,), repr=False)
    enhance: int | None = None
    correct: np.ndarray | None = field(default=None, repr=False)
    confidence: np.ndarray | None = field(default=None, repr=False)
    rank: np.ndarray | None = field(default=None, repr=False)
    exclusion: int | None = None
    speed_range: tuple | None = None

    def __post_init__(self):
        object.__setattr__(self, "recall", read_only(self.recall, np.float64))
        object.__setattr__(self, "lengths", read_only(self.lengths, np.int64))
        object.__setattr__(self, "velocities", read_only(self.velocities, np.float64))
        for name, dtype in (("correct", bool), ("confidence", np.float32), ("rank", np.int32)):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, read_only(getattr(self, name), dtype))

    @property
    def per_query(self):
        """Whether the per-query outcomes ``correct``, ``confidence`` and ``rank`` are there."""
        return self.correct is not None

    @property
    def frames(self):
        """Query frames each sequence really holds, int64 of shape (n_chunks, query_size,
        n_lengths): the length, except where the sequence reaches past the traverse's start
        (or end, centred). ``QueryAdaptiveLength(evidence="sum")`` multiplies by it."""
        chunks = self.chunks
        queries = chunks.query_start[:, None] + np.arange(chunks.query_size)
        return sequence_frames(queries, self.lengths, self.alignment, chunks.n_query)

    @validate_params({"n": [POSITIVE_INT]}, prefer_skip_nested_validation=True)
    def recall_at(self, n):
        """Recall@N of each chunk at each length, shape (n_chunks, n_lengths): the share of
        its queries whose best correct candidate ranks ``n`` or better (needs
        ``per_query=True``)."""
        if self.rank is None:
            raise ValueError("recall_at needs the per-query ranks: sweep with per_query=True")
        return ((self.rank >= 1) & (self.rank <= n)).mean(axis=1)

    def required_lengths(self, target_recall):
        """The length each chunk needs to reach ``target_recall`` (see :func:`required_lengths`)."""
        return required_lengths(self.recall, self.lengths, target_recall=target_recall)

    def mean_recall(self):
        """Recall@1 at each length averaged over the chunks, shape (n_lengths,)."""
        return self.recall.mean(axis=0)

    def __repr__(self):
        extra = ""
        if self.speed_range is not None:
            extra += f", speed_range={tuple(self.speed_range)}"
        elif not np.array_equal(self.velocities, [1.0]):
            extra += f", velocities={self.velocities.tolist()}"
        if self.enhance is not None:
            extra += f", enhance={self.enhance}"
        return (
            f"SweepResult(n_chunks={len(self.recall)}, lengths={self.lengths.tolist()}, "
            f"metric={self.metric!r}, alignment={self.alignment!r}{extra})"
        )


def _similarity_source(query, reference, similarity, chunks, metric):
    if similarity is not None:
        similarity = check_numeric_array(similarity, "similarity", ndim=2, finite=False)
        expected = (chunks.n_query, chunks.n_reference)
        if similarity.shape != expected:
            raise ValueError(
                f"similarity must have shape (n_query, n_reference) = {expected} to match the "
                f"chunks, got {similarity.shape}"
            )
        for name, array, n_frames in (
            ("query", query, expected[0]),
            ("reference", reference, expected[1]),
        ):
            if array is not None and len(array) != n_frames:
                raise ValueError(f"{name} has {len(array)} frames but similarity has {n_frames}")
        return PrecomputedSimilarity(similarity)
    if query is None or reference is None:
        raise TypeError("pass query and reference descriptors, or a precomputed similarity=")
    query = check_numeric_array(query, "query", ndim=2, finite=False)
    reference = check_numeric_array(reference, "reference", ndim=2, finite=False)
    if query.shape[1] != reference.shape[1]:
        raise ValueError(
            f"query and reference must have the same number of features, got {query.shape[1]} "
            f"and {reference.shape[1]}"
        )
    for name, array, n_frames in (
        ("query", query, chunks.n_query),
        ("reference", reference, chunks.n_reference),
    ):
        if len(array) != n_frames:
            raise ValueError(
                f"{name} has {len(array)} frames but the chunks were made for {n_frames}; "
                f"pass n_{name}={len(array)} to make_chunks"
            )
    return DescriptorSimilarity(query, reference, metric)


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


def _sliding_best(
    scores, row_offset, col_offset, query_size, reference_size, exclusion, truth, skew
):
    """:func:`window_best` by :func:`sliding_best`, one length at a time."""
    rows, starts = window_pairs(row_offset, col_offset, query_size, skew)
    # Every window of a row starts on the grid of the spacing of the reference windows.
    delta = int(np.gcd.reduce(np.abs(np.diff(col_offset + skew * row_offset))))
    shape = (scores.shape[0], len(row_offset), query_size)
    best = np.empty(shape, dtype=np.intp)
    strength = None if exclusion is None else np.empty(shape, dtype=np.float32)
    rank = None if truth is None else np.empty(shape, dtype=np.int32)
    truth_count = None if truth is None else running_count(truth)
    for index, values in enumerate(scores):
        found, gap, ranks = sliding_best(
            values, rows, starts, reference_size, max(delta, 1), exclusion, truth, truth_count
        )
        best[index] = found.reshape(shape[1:])
        if strength is not None:
            strength[index] = gap.reshape(shape[1:])
        if rank is not None:
            rank[index] = ranks.reshape(shape[1:])
    return best, strength, rank


def _check_sweep_lengths(lengths, chunks):
    """Lengths of the grid, at most ``n_query + n_reference``.

    A sequence's terms lie where it overlaps both traverses, so every length from
    ``2 * min(n_query, n_reference)`` on (``min(...)`` for trailing sequences) scores exactly
    as that one: a longer length adds no frame, only cost.
    """
    lengths = check_lengths(lengths)
    longest = chunks.n_query + chunks.n_reference
    if lengths[-1] > longest:
        raise ValueError(
            f"lengths must be at most n_query + n_reference = {longest} (a longer sequence adds "
            f"no frame of either traverse), got {int(lengths[-1])}"
        )
    return lengths


@validate_params(
    {
        "query": ["array-like", None],
        "reference": ["array-like", None],
        "ground_truth": ["array-like", "sparse matrix"],
        "chunks": [Chunks],
        "lengths": LENGTHS,
        "metric": [StrOptions(set(METRICS))],
        "alignment": [StrOptions(set(ALIGNMENTS))],
        "similarity": ["array-like", None],
        "velocities": ["array-like", POSITIVE_REAL, None],
        "speed_range": ["array-like", None],
        "enhance": [POSITIVE_INT, None],
        "block_size": [POSITIVE_INT, None],
        "per_query": ["boolean"],
        "exclusion": [NON_NEGATIVE_INT],
        "n_jobs": N_JOBS,
        "progress": ["boolean", None],
    },
    prefer_skip_nested_validation=True,
)
def sequence_sweep(
    query,
    reference,
    ground_truth,
    chunks,
    *,
    lengths=DEFAULT_LENGTHS,
    metric="cosine",
    alignment="centered",
    similarity=None,
    velocities=None,
    speed_range=None,
    enhance=None,
    block_size=None,
    per_query=False,
    exclusion=2,
    n_jobs=None,
    progress=None,
):
    """Recall@1 of every chunk at every sequence length.

    For each chunk and length ``L``, each query ``i`` of the chunk is matched to the reference
    ``j`` of the chunk's reference window with the highest sequence score: the mean of the
    frame similarities ``S[i + k, j + floor(ref_scale * v * k + 0.5)]`` over the sequence's
    offsets ``k`` whose query and reference frames stay inside both traverses, at the best of
    the ``velocities`` ``v`` (SeqSLAM's trajectory search; ``ref_scale`` is the chunks'). With
    one velocity 1 and ``ref_scale=1`` that is the mean of ``S[i + k, j + k]``. Sequences may
    reach outside the chunk; only the candidates are restricted to it. Ties go to the
    smallest ``j``. The chunk's recall is the fraction of its queries matched to a correct
    reference; a query with no correct reference in the window counts as a miss.

    Only the band of frame similarities the windows need is computed, block by block, so
    memory does not grow with the traverse, and memory-mapped descriptors are read a block at
    a time.

    Parameters
    ----------
    query : array-like of shape (n_query, n_features) or None
        Query descriptors in traverse order. May be None when ``similarity`` is given.
    reference : array-like of shape (n_reference, n_features) or None
        Reference descriptors in traverse order. May be None when ``similarity`` is given.
    ground_truth : sparse matrix, ndarray or sequence
        Correct matches, in any form :func:`as_ground_truth` accepts.
    chunks : Chunks
        The windows, from :func:`make_chunks`, :func:`chunks_from_ground_truth` or
        :func:`chunks_from_positions`; their ``ref_scale`` sets the slope of the sequences.
    lengths : sequence of int, default=(1, 3, ..., 21)
        Sequence lengths to sweep, strictly increasing (odd and even lengths both work), at
        most ``n_query + n_reference`` (no longer sequence scores differently).
    metric : {"cosine", "euclidean"}, default="cosine"
        Frame similarity: cosine similarity, or negative Euclidean distance.
    alignment : {"centered", "trailing"}, default="centered"
        Where the sequence sits around query ``i``: ``"centered"`` uses offsets
        ``-floor(L/2) .. L - 1 - floor(L/2)``; ``"trailing"`` uses ``-(L - 1) .. 0``, only past
        frames, as a robot localizing online would.
    similarity : array-like of shape (n_query, n_reference), optional
        Precomputed frame similarities (higher is better), used instead of ``metric``.
    velocities : sequence of float, optional
        Relative speeds of the reference traverse to search, in reference frames per query
        frame (times the chunks' ``ref_scale``): distinct, positive, finite. Each candidate
        scores its best velocity. None (the default) is ``(1.0,)``, straight sequences;
        when the two traverses were driven at changing speeds, search a range such as
        ``(0.6, 0.8, 1.0, 1.25, 1.6)``, or give ``speed_range`` instead (the
        :ref:`real-routes` page measures the choices).
    speed_range : (float, float), optional
        ``(lo, hi)`` with ``0 < lo < hi``, instead of ``velocities``: at length ``L`` the
        velocities searched are ``e / (L - 1)`` for every integer ``e`` in ``[lo (L - 1),
        hi (L - 1)]`` (``1.0`` at ``L = 1``), every end offset a sequence of that length
        tells apart (SeqSLAM's search); ties as with ``velocities``.
    enhance : int, optional
        Local contrast enhancement of radius ``R``: each frame similarity ``S[i, j]`` is
        replaced by ``(S[i, j] - mu) / sigma``, the mean and population standard deviation of
        ``S[i, j']`` over ``|j' - j| <= R`` inside the reference traverse (0 where ``sigma``
        is 0), before sequences are scored (SeqSLAM's normalization). None: no enhancement.
    per_query : bool, default=False
        Also keep, for every query of every chunk at every length, whether its match is
        correct, how strong the match is and where its best correct candidate ranks
        (``correct``, ``confidence`` and ``rank`` of the result).
    exclusion : int, default=2
        With ``per_query``: the hypothesis strength of a match is its sequence score minus
        the best score among the window's candidates farther than ``exclusion`` frames from
        it (SeqSLAM's uniqueness; ``+inf`` where no candidate is that far).
    block_size : int, optional
        Chunks per block. By default about 32 MiB of candidate scores per block.
    n_jobs : int, optional
        Blocks computed in parallel threads of this process (joblib's convention: None is 1,
        -1 every core), whatever joblib backend is active; each block's matrix products then
        use one BLAS thread. Memory grows with the number of blocks in flight.
    progress : bool, optional
        Show a progress bar. By default, only when the output is a terminal.

    Returns
    -------
    result : SweepResult

    Warns
    -----
    UserWarning
        When descriptors are degenerate (a zero or constant row, such as a black frame),
        naming how many and the first ones: every frame is equally far from them by the
        cosine, and close to them by the Euclidean distance, so they attract matches.

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import ground_truth_from_tolerance, make_chunks, sequence_sweep
    >>> rng = np.random.default_rng(0)
    >>> route = rng.random((300, 32)).astype(np.float32)
    >>> query = route + rng.normal(scale=0.4, size=route.shape).astype(np.float32)
    >>> chunks = make_chunks(300, size=50, step=25)
    >>> sweep = sequence_sweep(query, route, ground_truth_from_tolerance(300, tolerance=1),
    ...                        chunks, lengths=[1, 5, 9])
    >>> sweep.recall.shape
    (11, 3)
    >>> bool(sweep.mean_recall()[2] > sweep.mean_recall()[0])
    True
    """
    if len(chunks) == 0:
        raise ValueError("chunks must hold at least one chunk")
    # Chunks checks at construction that its windows lie inside the traverses.
    lengths = _check_sweep_lengths(lengths, chunks)
    # The values of a sequence of velocities, and a radius against the traverse.
    if speed_range is not None:
        if velocities is not None:
            raise ValueError(
                "give velocities or speed_range, not both: speed_range=(lo, hi) chooses the "
                "velocities of every length"
            )
        speed_range = check_speed_range(speed_range)
    velocities = check_velocities((1.0,) if velocities is None else velocities)
    enhance = check_enhance(enhance, chunks.n_reference)
    block_size = None if block_size is None else int(block_size)
    exclusion = int(exclusion) if per_query else None
    n_jobs = None if n_jobs is None else int(n_jobs)
    source = _similarity_source(query, reference, similarity, chunks, metric)
    ground_truth = as_ground_truth(ground_truth, chunks.n_query, chunks.n_reference)

    if speed_range is None:
        plan = SequencePlan.build(lengths, alignment, velocities, chunks.ref_scale)
    else:
        plan = SpeedRangePlan.build(lengths, alignment, speed_range, chunks.ref_scale)
        velocities = plan.all_velocities
    behind, ahead = plan.query_reach
    radius = enhance or 0
    query_size, reference_size = chunks.query_size, chunks.reference_size
    sliding = _slides(chunks)
    if block_size is None:
        itemsize = len(lengths) * source.dtype.itemsize
        if sliding:
            # Blocks bounded by their band of scores: a query row holds its windows' width.
            # But at least the chunks of two windows' worth of rows, else the blocks would
            # not slide at all on windows of several hundred frames, and each chunk would
            # cost its query_size x reference_size block again: memory then grows as the
            # window's square (about 120 MiB of scores for windows of 675), not the time.
            rows = BLOCK_BYTES // (itemsize * (query_size + reference_size))
            block_size = max((rows - query_size) // sliding + 1, 2 * query_size // sliding)
        else:
            # Blocks bounded by their windows of candidates.
            block_size = max(1, BLOCK_BYTES // (itemsize * query_size * reference_size))

    order = np.argsort(chunks.query_start, kind="stable")
    query_start = chunks.query_start[order]
    reference_start = chunks.reference_start[order]
    lag = reference_start - query_start
    blocks = plan_blocks(
        query_start,
        reference_start,
        query_size,
        reference_size,
        max_chunks=block_size,
        max_width=2 * (query_size + reference_size - 1),
        max_rows=max(1, BLOCK_BYTES // (len(lengths) * reference_size * source.dtype.itemsize)),
    )

    def block_recall(first, stop, a0, a1):
        """The chunks ``first .. stop - 1`` (in query order), their queries ``a0 .. a1 - 1``."""
        starts, lags = query_start[first:stop], lag[first:stop]
        n_queries = a1 - a0
        candidate_lo, candidate_hi = int(starts[0]) + a0, int(starts[-1]) + a1
        row_offset = starts - starts[0]
        # The band in the coordinates where it is narrower: diagonals (windows that follow
        # the route; query a0 + u of chunk c has its candidate t on the diagonal lag[c] + t -
        # a0 - u), or reference frames (windows wider than the run of queries: a global
        # search).
        references = reference_start[first:stop]
        diagonal_width = int(lags.max()) - int(lags.min()) + n_queries + reference_size - 1
        reference_width = int(references.max()) - int(references.min()) + reference_size
        if reference_width < diagonal_width:
            skew, d0, width = 0, int(references.min()), reference_width
            col_offset = references - d0
        else:
            skew, d0, width = 1, int(lags.min()) - (a1 - 1), diagonal_width
            col_offset = lags - a0 - d0
        lo = max(0, candidate_lo - behind)
        hi = min(chunks.n_query, candidate_hi + ahead)
        # The band reaches past the candidates' columns by the trajectories' reach, and by
        # the contrast window beyond that.
        left, right = plan.reach(skew)
        band_d0, band_width = d0 - left, width + left + right
        band = source.band(lo, hi, band_d0 - radius, band_width + 2 * radius, skew)
        if enhance is not None:
            first_references = skew * np.arange(lo, hi) + band_d0 - radius
            band = enhance_rows(band, first_references, chunks.n_reference, radius)
        if speed_range is None:
            valid = valid_cells(lo, hi, band_d0, band_width, chunks.n_reference, skew)
            scores = band_scores(
                band,
                valid,
                candidate_lo - lo,
                candidate_hi - candidate_lo,
                plan,
                (left, right),
                skew,
            )
        else:
            scores = speed_range_scores(
                band,
                candidate_lo - lo,
                candidate_hi - candidate_lo,
                plan,
                (left, right),
                skew,
                (candidate_lo, d0, chunks.n_query, chunks.n_reference),
            )
        truth = ground_truth_band(ground_truth, candidate_lo, candidate_hi, d0, width, skew)
        find_best = window_best if not sliding or len(starts) < 2 else _sliding_best
        best, strength, rank = find_best(
            scores,
            row_offset,
            col_offset,
            n_queries,
            reference_size,
            exclusion,
            truth if per_query else None,
            skew,
        )
        queries = np.arange(n_queries)
        rows = row_offset[:, None] + queries
        cols = col_offset[:, None] + best - skew * queries
        # (n_lengths, n_chunks, n_queries) -> (n_chunks, n_queries, n_lengths)
        hits = truth[rows, cols].transpose(1, 2, 0)
        if strength is None:
            return first, stop, a0, a1, hits, None, None
        return first, stop, a0, a1, hits, strength.transpose(1, 2, 0), rank.transpose(1, 2, 0)

    per_query_shape = (len(chunks), query_size, len(lengths))
    correct = np.empty(per_query_shape, dtype=bool)
    confidence = np.empty(per_query_shape, dtype=np.float32) if per_query else None
    ranks = np.empty(per_query_shape, dtype=np.int32) if per_query else None
    # Threads of this process, whatever joblib backend is active: the blocks share the
    # inputs in memory, which a process or Dask backend would have to ship.
    if n_jobs is None:
        n_workers = 1
    else:
        n_workers = n_jobs if n_jobs > 0 else max(1, cpu_count() + 1 + n_jobs)
    disable = None if progress is None else not progress
    # One BLAS thread per worker: the workers already keep the cores busy.
    with (
        tqdm(total=len(chunks), desc="sweep", unit="chunk", disable=disable) as bar,
        threadpool_limits(1, user_api="blas") if n_workers > 1 else nullcontext(),
    ):
        if n_workers == 1:
            results = (block_recall(*block) for block in blocks)
        else:
            parallel = Parallel(n_workers, backend="threading", return_as="generator_unordered")
            results = parallel(delayed(block_recall)(*block) for block in blocks)
        for first, stop, a0, a1, hits, strength, rank in results:
            chunks_of_block = order[first:stop]
            correct[chunks_of_block, a0:a1] = hits
            if per_query:
                confidence[chunks_of_block, a0:a1] = strength
                ranks[chunks_of_block, a0:a1] = rank
            # Chunks count when their last queries are done.
            bar.update((stop - first) * (a1 == query_size))
    if isinstance(source, DescriptorSimilarity):
        source.warn_degenerate()
    return SweepResult(
        correct.mean(axis=1),
        lengths,
        chunks,
        metric if similarity is None else "precomputed",
        alignment,
        velocities=velocities,
        enhance=enhance,
        correct=correct if per_query else None,
        confidence=confidence,
        rank=ranks,
        exclusion=exclusion if per_query else None,
        speed_range=speed_range,
    )
