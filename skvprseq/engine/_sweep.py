"""The sequence-length sweep: Recall@1 of every chunk at every length."""

from contextlib import nullcontext
from dataclasses import dataclass, field

import numpy as np
from joblib import Parallel, delayed, effective_n_jobs, parallel_config
from threadpoolctl import threadpool_limits
from tqdm.auto import tqdm

from .._compat import StrOptions, validate_params
from .._constraints import LENGTHS, N_JOBS, NON_NEGATIVE_INT, POSITIVE_INT, POSITIVE_REAL
from .._validation import check_lengths, check_numeric_array, read_only
from ._candidates import BLOCK_FRAMES, CandidateSetup, candidate_search, groups_of
from ._chunks import Chunks
from ._contrast import check_enhance
from ._distributed import distributed_search, remote_sources
from ._grid import DEFAULT_LENGTHS, required_lengths
from ._ground_truth import as_ground_truth
from ._index import INDEXES, check_index_params, import_faiss
from ._sequences import ALIGNMENTS, SequencePlan, sequence_frames
from ._similarity import METRICS, DescriptorSimilarity, PrecomputedSimilarity
from ._speed_range import SpeedRangePlan, check_speed_setting
from ._sweep_blocks import SweepSetup, sweep_block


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
    candidates : int or None
        ``K`` of a candidate search (None: every candidate of each window was scored).
    index : str or None
        How a candidate search found its single-frame matches (``"exact"``, ``"faiss"``).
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
    candidates: int | None = None
    index: str | None = None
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
        (or end, centered). ``QueryAdaptiveLength(evidence="sum")`` multiplies by it."""
        chunks = self.chunks
        queries = chunks.query_start[:, None] + np.arange(chunks.query_size)
        return sequence_frames(queries, self.lengths, self.alignment, chunks.n_query)

    @validate_params({"n": [POSITIVE_INT]}, prefer_skip_nested_validation=True)
    def recall_at(self, n):
        """Recall@N of each chunk at each length (needs ``per_query=True``).

        Parameters
        ----------
        n : int
            The ``N`` of Recall@N, at least 1.

        Returns
        -------
        ndarray of float64, shape (n_chunks, n_lengths)
            The share of each chunk's queries whose best correct candidate ranks ``n`` or
            better.
        """
        if self.rank is None:
            raise ValueError("recall_at needs the per-query ranks: sweep with per_query=True")
        return ((self.rank >= 1) & (self.rank <= n)).mean(axis=1)

    def required_lengths(self, target_recall):
        """The length each chunk needs to reach ``target_recall``.

        Parameters
        ----------
        target_recall : float
            Target Recall@1, in (0, 1].

        Returns
        -------
        ndarray of int64, shape (n_chunks,)
            :func:`required_lengths` of ``recall``.
        """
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
        if self.candidates is not None:
            extra += f", candidates={self.candidates}, index={self.index!r}"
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
        "candidates": [POSITIVE_INT, None],
        "index": [StrOptions(set(INDEXES))],
        "index_params": [dict, None],
        "client": "no_validation",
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
    candidates=None,
    index="exact",
    index_params=None,
    client=None,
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
    block_size : int, optional
        Chunks per block. By default about 32 MiB of candidate scores per block. With
        ``candidates``: query frames per block (default 4096), each finding its matches in
        one pass over the window's references; with ``client``, a block is one task.
    per_query : bool, default=False
        Also keep, for every query of every chunk at every length, whether its match is
        correct, how strong the match is and where its best correct candidate ranks
        (``correct``, ``confidence`` and ``rank`` of the result).
    exclusion : int, default=2
        With ``per_query``: the hypothesis strength of a match is its sequence score minus
        the best score among the window's candidates farther than ``exclusion`` frames from
        it (SeqSLAM's uniqueness; ``+inf`` where no candidate is that far). Any exclusion
        of at least the window's ``reference_size`` leaves no rival, and costs no more.
    n_jobs : int, optional
        Blocks computed in parallel threads of this process, whatever joblib backend is
        active (joblib's convention, :func:`joblib.effective_n_jobs`: None is 1 unless a
        :class:`joblib.parallel_config` context sets ``n_jobs``, -1 every core); each block's
        matrix products then use one BLAS thread. Memory grows with the number of blocks in
        flight.
    progress : bool, optional
        Show a progress bar. By default, only when the output is a terminal.
    candidates : int, optional
        ``K``: score, for each query, only the reference frames that the ``K`` best
        single-frame matches (inside the chunk's window) of the frames of its sequence vote
        for, each shifted back by its offset in the sequence (at each velocity's step):
        a candidate search, for windows of thousands to millions of frames (a global search
        of a city-scale map). The candidates are scored by the exact rule above. ``K`` at
        least the window scores every frame of it, the full search's decisions (at a higher
        cost than ``None``). None: the full search. See the :ref:`def-candidate-vote`
        definition for the vote and what the confidence's rivals are.
    index : {"exact", "faiss"}, default="exact"
        With ``candidates``, how the single-frame matches are found: ``"exact"`` by blocked
        float32 matrix products (memory bounded; memory-mapped references are read one block
        at a time, once per block of queries), ``"faiss"`` by an approximate faiss index
        (``pip install skvprseq[ann]``), for maps where the exact products are too slow.
    index_params : dict, optional
        With ``index="faiss"``: ``"factory"``, a faiss ``index_factory`` string (default
        ``"HNSW32,Flat"``), and search parameters faiss's ``ParameterSpace`` sets (such as
        ``"efSearch"`` or ``"nprobe"``).
    client : dask.distributed.Client, optional
        With ``candidates``: fan the blocks of queries out over this Dask client. The
        descriptors travel as file paths that each worker memory-maps: ``query`` and
        ``reference`` must be ``numpy.memmap`` arrays of ``.npy`` files (``np.load(path,
        mmap_mode="r")``) on paths the workers can read. The results equal the in-process
        run's; a lost worker's blocks are computed again by Dask.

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

    A global search (one window holding the whole route) that scores, for each query, only
    the frames the 5 best single-frame matches of its sequence vote for:

    >>> whole = make_chunks(300, size=300)
    >>> truth = ground_truth_from_tolerance(300, tolerance=1)
    >>> full = sequence_sweep(query, route, truth, whole, lengths=[1, 9])
    >>> voted = sequence_sweep(query, route, truth, whole, lengths=[1, 9], candidates=5)
    >>> voted.candidates, voted.index
    (5, 'exact')
    >>> bool(np.array_equal(voted.recall, full.recall))
    True
    """
    if len(chunks) == 0:
        raise ValueError("chunks must hold at least one chunk")
    # Chunks checks at construction that its windows lie inside the traverses.
    lengths = _check_sweep_lengths(lengths, chunks)
    # The values of a sequence of velocities, and a radius against the traverse.
    velocities, speed_range = check_speed_setting(velocities, speed_range)
    enhance = check_enhance(enhance, chunks.n_reference)
    exclusion = int(exclusion) if per_query else None
    # The workers open the files the arrays map, so they are checked as given.
    sources = None if client is None else remote_sources(query, reference, similarity, metric)
    source = _similarity_source(query, reference, similarity, chunks, metric)
    ground_truth = as_ground_truth(ground_truth, chunks.n_query, chunks.n_reference)

    if speed_range is None:
        plan = SequencePlan.build(lengths, alignment, velocities, chunks.ref_scale)
    elif candidates is not None or client is not None:
        # The candidate search scores each voted frame velocity by velocity; a speed range's
        # shared sums are laid out over a band of candidates, which it does not have.
        raise ValueError(
            "speed_range does not combine with candidates or client: give velocities (such "
            "as the e / (L - 1) of one length) for a candidate search"
        )
    else:
        plan = SpeedRangePlan.build(lengths, alignment, speed_range, chunks.ref_scale)
        velocities = plan.all_velocities
    if candidates is not None or client is not None:
        correct, confidence, rank = _candidate_search(
            source,
            ground_truth,
            chunks,
            plan,
            candidates,
            index,
            index_params,
            exclusion,
            enhance,
            (client, sources),
            progress,
            block_size,
        )
    else:
        if index_params is not None or index != "exact":
            raise ValueError(
                "index and index_params choose how a candidate search finds its matches; "
                "pass candidates=K with them"
            )
        setup = SweepSetup.from_chunks(
            chunks, plan, source, ground_truth, enhance=enhance, exclusion=exclusion
        )
        blocks = setup.blocks(None if block_size is None else int(block_size))
        n_threads = _n_threads(n_jobs)
        # One BLAS thread per thread: the threads already keep the cores busy.
        with (
            tqdm(total=len(chunks), desc="sweep", unit="chunk", disable=_disabled(progress)) as bar,
            threadpool_limits(1, user_api="blas") if n_threads > 1 else nullcontext(),
        ):
            outcomes = _run_blocks(setup, blocks, n_threads)
            correct, confidence, rank = _assemble(outcomes, setup, len(lengths), bar.update)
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
        rank=rank,
        exclusion=exclusion,
        candidates=None if candidates is None else int(candidates),
        index=None if candidates is None else index,
        speed_range=speed_range,
    )


def _candidate_search(
    source,
    ground_truth,
    chunks,
    plan,
    candidates,
    index,
    index_params,
    exclusion,
    enhance,
    client,
    progress,
    block_size,
):
    """``(correct, confidence, rank)`` of a candidate search, in this process or over
    ``client`` (with the files ``sources`` its workers open); its degenerate frames are added
    to the source's."""
    client, sources = client
    if client is not None and not callable(getattr(client, "submit", None)):
        raise TypeError(f"client must be a dask.distributed Client, got {type(client).__name__}")
    if candidates is None:
        raise ValueError(
            "client fans out the blocks of a candidate search: pass candidates=K with it"
        )
    if enhance is not None:
        raise ValueError(
            "candidates does not combine with enhance: the contrast of a frame similarity "
            "needs its 2 R + 1 neighbours, which a candidate search never computes; "
            "drop enhance or candidates"
        )
    index_params = check_index_params(index, index_params)
    if index == "faiss":
        import_faiss()
    setup = CandidateSetup(
        plan=plan,
        n_query=chunks.n_query,
        n_reference=chunks.n_reference,
        k=min(int(candidates), chunks.reference_size),
        exclusion=None if exclusion is None else min(exclusion, chunks.reference_size),
        index=index,
        index_params=index_params,
        block_frames=BLOCK_FRAMES if block_size is None else int(block_size),
    )
    total = sum(len(frames) for _, _, frames in groups_of(chunks))
    with tqdm(
        total=total, desc="sweep (candidates)", unit="query", disable=_disabled(progress)
    ) as bar:
        if client is None:
            correct, confidence, rank, degenerate = candidate_search(
                source, ground_truth, chunks, setup, bar.update
            )
        else:
            correct, confidence, rank, degenerate = distributed_search(
                client, sources, source, ground_truth, chunks, setup, bar.update
            )
    if isinstance(source, DescriptorSimilarity):
        for name, frames in degenerate.items():
            source.degenerate[name].update(frames)
    return correct, confidence, rank


def _n_threads(n_jobs):
    """Threads of this process for the blocks, by joblib's convention (None: 1, unless a
    :class:`joblib.parallel_config` sets ``n_jobs``; -1: every core), whatever joblib backend
    is active: the blocks share the inputs in memory, which a process or Dask backend would
    have to ship."""
    with parallel_config(backend="threading"):
        return effective_n_jobs(None if n_jobs is None else int(n_jobs))


def _assemble(outcomes, setup, n_lengths, finished):
    """``(correct, confidence, rank)`` of every chunk, query and length, from the blocks'
    outcomes in any order; ``finished(n)`` is told of the chunks each block completes."""
    shape = (setup.n_chunks, setup.query_size, n_lengths)
    correct = np.empty(shape, dtype=bool)
    confidence = np.empty(shape, dtype=np.float32) if setup.per_query else None
    rank = np.empty(shape, dtype=np.int32) if setup.per_query else None
    for outcome in outcomes:
        correct[outcome.chunks, outcome.queries] = outcome.correct
        if setup.per_query:
            confidence[outcome.chunks, outcome.queries] = outcome.confidence
            rank[outcome.chunks, outcome.queries] = outcome.rank
        finished(outcome.finished)
    return correct, confidence, rank


def _disabled(progress):
    """tqdm's ``disable`` of a ``progress`` flag: None shows the bar on a terminal only."""
    return None if progress is None else not progress


def _run_blocks(setup, blocks, n_threads):
    """The outcomes of the blocks, computed in this thread or, as they finish, in
    ``n_threads`` threads."""
    if n_threads == 1:
        return (sweep_block(setup, block) for block in blocks)
    parallel = Parallel(n_threads, backend="threading", return_as="generator_unordered")
    return parallel(delayed(sweep_block)(setup, block) for block in blocks)
