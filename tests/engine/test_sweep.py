import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skvprseq import (
    SweepResult,
    as_ground_truth,
    ground_truth_from_tolerance,
    make_chunks,
    sequence_sweep,
)


def noisy_route(n_query, n_reference, n_features, seed, noise=0.8):
    """A smooth route seen at n_reference frames; queries resample it with noise."""
    rng = np.random.default_rng(seed)
    route = np.cumsum(rng.normal(size=(n_reference, n_features)), axis=0)
    # Softplus: positive, like image descriptors, and never a constant (blank) frame.
    reference = np.logaddexp(route, 0).astype(np.float32) + 0.1
    positions = np.minimum(np.arange(n_query) * n_reference // n_query, n_reference - 1)
    query = reference[positions] + noise * rng.normal(size=(n_query, n_features))
    return query.astype(np.float32), reference


def check_precomputed(oracle, similarity, ground_truth, chunks, lengths, alignment, **options):
    """The sweep of a precomputed similarity matrix, checked against the definition."""
    sweep = sequence_sweep(
        None,
        None,
        ground_truth,
        chunks,
        lengths=lengths,
        alignment=alignment,
        similarity=similarity,
        **options,
    )
    expected = oracle.sweep(similarity, ground_truth, chunks, lengths, alignment)
    np.testing.assert_array_equal(sweep.recall, expected)
    return sweep


LENGTHS = [1, 2, 3, 4, 5, 8, 11]


@pytest.mark.parametrize("alignment", ["centered", "trailing"])
@pytest.mark.parametrize("metric", ["cosine", "euclidean"])
def test_descriptors_match_the_definition(oracle, alignment, metric):
    query, reference = noisy_route(90, 90, 6, seed=3)
    ground_truth = ground_truth_from_tolerance(90, tolerance=1)
    # Windows at both traverse ends, sequences reaching past them.
    chunks = make_chunks(90, size=14, step=4)
    sweep = sequence_sweep(
        query, reference, ground_truth, chunks, lengths=LENGTHS, metric=metric, alignment=alignment
    )
    similarity = getattr(oracle, metric)(query, reference)
    expected = oracle.sweep(similarity, ground_truth, chunks, LENGTHS, alignment)
    np.testing.assert_array_equal(sweep.recall, expected)
    assert 0 < sweep.recall.mean() < 1  # the case must not be trivial


def scaled_route(n_query, ref_scale, *, size=10, step=3, seed=4, noise=0.5):
    """A reference recorded ``ref_scale`` times as often as the query, its chunks, and ground
    truth within one reference frame of the query's place."""
    geometry = make_chunks(n_query, size=size, step=step, n_reference=10**4, ref_scale=ref_scale)
    n_reference = int(geometry.reference_start[-1]) + geometry.reference_size + 2
    query, reference = noisy_route(n_query, n_reference, 5, seed=seed, noise=noise)
    chunks = make_chunks(
        n_query, size=size, step=step, n_reference=n_reference, ref_scale=ref_scale
    )
    rows = np.arange(n_query)
    near = np.round(rows * n_reference / n_query).astype(int)
    pairs = np.c_[np.repeat(rows, 3), (near[:, None] + [-1, 0, 1]).ravel()]
    pairs = pairs[(pairs[:, 1] >= 0) & (pairs[:, 1] < n_reference)]
    return query, reference, chunks, as_ground_truth(pairs, n_query, n_reference)


def check_routes(
    oracle, sweep, similarity, truth, chunks, lengths, alignment, velocities, tolerance=1e-5
):
    """Per-query outcomes of a sweep against the plain loop with a velocity search; the
    confidences within ``tolerance`` (absolute) of the loop's float64 ones."""
    correct, confidence = oracle.route_per_query(
        similarity, truth, chunks, lengths, alignment, velocities
    )
    np.testing.assert_array_equal(sweep.correct, correct)
    finite = np.isfinite(confidence)
    np.testing.assert_array_equal(np.isfinite(sweep.confidence), finite)
    np.testing.assert_allclose(
        sweep.confidence[finite], confidence[finite], rtol=1e-4, atol=tolerance
    )
    np.testing.assert_array_equal(sweep.recall, correct.mean(axis=1))


@pytest.mark.parametrize("ref_scale", [2.0, 1.5, 0.6])
@pytest.mark.parametrize("alignment", ["centered", "trailing"])
def test_ref_scale_sets_the_slope_of_the_sequences(oracle, ref_scale, alignment):
    query, reference, chunks, truth = scaled_route(80, ref_scale)
    sweep = sequence_sweep(
        query,
        reference,
        truth,
        chunks,
        lengths=LENGTHS,
        alignment=alignment,
        block_size=4,
        per_query=True,
    )
    similarity = oracle.cosine(query, reference)
    check_routes(oracle, sweep, similarity, truth, chunks, LENGTHS, alignment, (1.0,))


def test_longer_sequences_help_on_a_reference_recorded_twice_as_often():
    # The motivating failure: sequences that took consecutive reference frames matched the
    # wrong frames more the longer they were (Recall@1 1.00 at L=1 down to 0.19 at L=21).
    rng = np.random.default_rng(0)
    reference = np.cumsum(rng.normal(size=(1200, 32)), axis=0).astype(np.float32)
    reference = np.maximum(reference, 0) + 0.1
    query = reference[::2] + rng.normal(scale=4.0, size=(600, 32)).astype(np.float32)
    pairs = [(i, 2 * i + d) for i in range(600) for d in (-1, 0, 1) if 0 <= 2 * i + d < 1200]
    truth = as_ground_truth(np.array(pairs), 600, 1200)
    chunks = make_chunks(600, size=50, step=10, n_reference=1200, ref_scale=2.0)
    recall = sequence_sweep(query, reference, truth, chunks, lengths=[1, 5, 11, 21]).mean_recall()
    assert recall[0] < 0.5 and recall[0] < recall[1] < recall[2] < recall[3]
    assert recall[3] > 0.99


@pytest.mark.parametrize("alignment", ["centered", "trailing"])
@pytest.mark.parametrize("metric", ["cosine", "euclidean"])
@pytest.mark.parametrize("ref_scale", [1.0, 1.15, 0.8])
def test_velocities_match_the_definition(oracle, alignment, metric, ref_scale):
    # Slopes chosen so that no slope * k lands on a rounding edge of floor(x + 0.5).
    query, reference, chunks, truth = scaled_route(60, ref_scale, size=12, step=7, seed=5)
    velocities = (0.7, 1.0, 1.3)
    lengths = [1, 4, 7, 10]
    sweep = sequence_sweep(
        query,
        reference,
        truth,
        chunks,
        lengths=lengths,
        metric=metric,
        alignment=alignment,
        velocities=velocities,
        per_query=True,
        block_size=2,
    )
    similarity = getattr(oracle, metric)(query, reference)
    check_routes(oracle, sweep, similarity, truth, chunks, lengths, alignment, velocities)
    assert 0 < sweep.recall.mean() < 1


@pytest.mark.parametrize("alignment", ["centered", "trailing"])
@pytest.mark.parametrize("radius", [1, 3, 40])
def test_contrast_enhancement_matches_the_definition(oracle, alignment, radius):
    # Windows at both ends of the reference traverse, where the contrast window is cut short;
    # a radius of 40 reaches past both ends for every frame.
    query, reference = noisy_route(70, 70, 6, seed=6)
    truth = ground_truth_from_tolerance(70, tolerance=1)
    chunks = make_chunks(70, size=14, step=8)
    lengths = [1, 3, 6]
    sweep = sequence_sweep(
        query,
        reference,
        truth,
        chunks,
        lengths=lengths,
        alignment=alignment,
        enhance=radius,
        velocities=(0.8, 1.0, 1.25),
        per_query=True,
    )
    similarity = oracle.contrast_enhanced(oracle.cosine(query, reference), radius)
    # Enhanced values are z-scores: the float32 similarities' rounding, divided by a local
    # spread of about 1e-3, leaves them within about 1e-4 of the float64 loop's.
    check_routes(
        oracle, sweep, similarity, truth, chunks, lengths, alignment, (0.8, 1.0, 1.25), 3e-4
    )


@settings(max_examples=30, deadline=None)
@given(
    n_query=st.integers(8, 30),
    extra_reference=st.integers(0, 30),
    size=st.integers(1, 8),
    step=st.integers(1, 6),
    lengths=st.lists(st.integers(1, 9), min_size=1, max_size=3, unique=True).map(sorted),
    alignment=st.sampled_from(["centered", "trailing"]),
    velocities=st.lists(
        st.sampled_from([0.5, 0.75, 1.0, 1.5, 2.0]), min_size=1, max_size=3, unique=True
    ),
    ref_scale=st.sampled_from([0.5, 1.0, 2.0]),
    seed=st.integers(0, 2**31 - 1),
)
def test_precomputed_velocities_ties_and_ends_match_the_definition(
    oracle, n_query, extra_reference, size, step, lengths, alignment, velocities, ref_scale, seed
):
    # Integer similarities: every mean is computed exactly enough that ties are exact, and
    # must go to the smallest candidate; slopes of 0.5, 0.75, 1, 1.5, 2 and 4 exercise the
    # rounding of floor(slope * k + 0.5) at its edges (k / 2 + 0.5 is an integer for odd k).
    rng = np.random.default_rng(seed)
    size = min(size, n_query)
    n_reference = max(n_query + extra_reference, int(np.ceil(n_query * ref_scale)) + 1)
    try:
        chunks = make_chunks(
            n_query, size=size, step=step, n_reference=n_reference, ref_scale=ref_scale
        )
    except ValueError:
        return  # the windows do not fit: make_chunks says so, tested elsewhere
    similarity = rng.integers(0, 4, size=(n_query, n_reference)).astype(np.float64)
    truth = as_ground_truth(rng.random((n_query, n_reference)) < 0.3, n_query, n_reference)
    sweep = sequence_sweep(
        None,
        None,
        truth,
        chunks,
        similarity=similarity,
        lengths=lengths,
        alignment=alignment,
        velocities=velocities,
        per_query=True,
        block_size=int(rng.integers(1, 4)),
    )
    correct, _ = oracle.route_per_query(similarity, truth, chunks, lengths, alignment, velocities)
    np.testing.assert_array_equal(sweep.correct, correct)


@settings(max_examples=40, deadline=None)
@given(
    n_query=st.integers(8, 40),
    extra_reference=st.integers(0, 10),
    size=st.integers(1, 8),
    step=st.integers(1, 6),
    lengths=st.lists(st.integers(1, 12), min_size=1, max_size=4, unique=True).map(sorted),
    alignment=st.sampled_from(["centered", "trailing"]),
    block_size=st.sampled_from([None, 1, 3]),
    seed=st.integers(0, 2**31 - 1),
)
def test_precomputed_ties_and_ends_match_the_definition(
    oracle, n_query, extra_reference, size, step, lengths, alignment, block_size, seed
):
    # Small integer similarities make exact ties common: they must go to the smallest j.
    rng = np.random.default_rng(seed)
    n_reference = n_query + extra_reference
    similarity = rng.integers(0, 4, size=(n_query, n_reference)).astype(np.float64)
    ground_truth = as_ground_truth(rng.random((n_query, n_reference)) < 0.3, n_query, n_reference)
    size = min(size, n_query)
    chunks = make_chunks(n_query, size=size, step=step, n_reference=n_reference)
    sweep = check_precomputed(
        oracle, similarity, ground_truth, chunks, lengths, alignment, block_size=block_size
    )
    assert np.all((sweep.recall >= 0) & (sweep.recall <= 1))


@settings(max_examples=25, deadline=None)
@given(n_frames=st.integers(20, 120), n_features=st.integers(8, 32), seed=st.integers(0, 1000))
def test_a_traverse_matched_against_itself_is_perfect_at_length_one(n_frames, n_features, seed):
    # Enough features that no two random frames are near-parallel: float32 rounding of a
    # self-similarity (1 - 1e-7) must not lose to another frame.
    descriptors = np.random.default_rng(seed).normal(size=(n_frames, n_features)).astype(np.float32)
    chunks = make_chunks(n_frames, size=min(15, n_frames), step=5)
    ground_truth = ground_truth_from_tolerance(n_frames, tolerance=0)
    for metric in ("cosine", "euclidean"):
        sweep = sequence_sweep(
            descriptors, descriptors, ground_truth, chunks, lengths=[1, 3], metric=metric
        )
        np.testing.assert_array_equal(sweep.recall[:, 0], 1.0)


def test_block_size_and_chunk_order_do_not_change_results():
    query, reference = noisy_route(300, 300, 8, seed=5, noise=1.5)
    ground_truth = ground_truth_from_tolerance(300, tolerance=2)
    chunks = make_chunks(300, size=30, step=7)
    whole = sequence_sweep(query, reference, ground_truth, chunks, lengths=LENGTHS)
    for block_size in (1, 2, 5, 1000):
        blocked = sequence_sweep(
            query, reference, ground_truth, chunks, lengths=LENGTHS, block_size=block_size
        )
        np.testing.assert_array_equal(blocked.recall, whole.recall)
    order = np.random.default_rng(0).permutation(len(chunks))
    shuffled = sequence_sweep(query, reference, ground_truth, chunks[order], lengths=LENGTHS)
    np.testing.assert_array_equal(shuffled.recall, whole.recall[order])


def test_parallel_blocks_give_the_same_recall():
    query, reference = noisy_route(400, 400, 8, seed=9, noise=1.5)
    ground_truth = ground_truth_from_tolerance(400, tolerance=2)
    chunks = make_chunks(400, size=30, step=5)
    serial = sequence_sweep(query, reference, ground_truth, chunks, block_size=7)
    for n_jobs in (2, -1):
        parallel = sequence_sweep(
            query, reference, ground_truth, chunks, block_size=7, n_jobs=n_jobs
        )
        np.testing.assert_array_equal(parallel.recall, serial.recall)
    n_jobs = r"an int in the range \(-inf, -1\], an int in the range \[1, inf\) or None"
    with pytest.raises(ValueError, match=invalid("n_jobs", n_jobs, "0")):
        sequence_sweep(query, reference, ground_truth, chunks, n_jobs=0)
    with pytest.raises(TypeError, match=invalid("n_jobs", n_jobs, "1.5")):
        sequence_sweep(query, reference, ground_truth, chunks, n_jobs=1.5)


def test_n_jobs_follows_joblib(monkeypatch):
    # joblib's convention: None is 1 unless a parallel_config sets n_jobs, -1 every core,
    # -2 all but one; the sweep's threads whatever backend that context names.
    import joblib

    import skvprseq.engine._sweep as sweep_module

    cores = joblib.cpu_count()
    assert sweep_module._n_threads(None) == 1
    assert sweep_module._n_threads(3) == 3
    assert sweep_module._n_threads(-1) == cores
    assert sweep_module._n_threads(-2) == max(1, cores - 1)
    with joblib.parallel_config(backend="loky", n_jobs=2):
        assert sweep_module._n_threads(None) == 2
        assert sweep_module._n_threads(1) == 1
    seen = []
    monkeypatch.setattr(
        sweep_module,
        "Parallel",
        lambda n, **options: seen.append(n) or joblib.Parallel(n, **options),
    )
    query, reference = noisy_route(120, 120, 8, seed=9, noise=1.5)
    ground_truth = ground_truth_from_tolerance(120, tolerance=2)
    chunks = make_chunks(120, size=30, step=10)
    serial = sequence_sweep(query, reference, ground_truth, chunks, block_size=2)
    assert seen == []
    with joblib.parallel_config(n_jobs=2):
        threaded = sequence_sweep(query, reference, ground_truth, chunks, block_size=2)
    assert seen == [2]
    np.testing.assert_array_equal(threaded.recall, serial.recall)


def test_memory_mapped_descriptors(tmp_path):
    query, reference = noisy_route(200, 200, 8, seed=6)
    np.save(tmp_path / "query.npy", query)
    np.save(tmp_path / "reference.npy", reference.astype(np.float64))
    chunks = make_chunks(200, size=25, step=5)
    ground_truth = ground_truth_from_tolerance(200, tolerance=1)
    mapped = sequence_sweep(
        np.load(tmp_path / "query.npy", mmap_mode="r"),
        np.load(tmp_path / "reference.npy", mmap_mode="r"),
        ground_truth,
        chunks,
    )
    in_memory = sequence_sweep(query, reference, ground_truth, chunks)
    np.testing.assert_array_equal(mapped.recall, in_memory.recall)


def test_result_and_required_lengths(oracle):
    query, reference = noisy_route(120, 120, 6, seed=7, noise=1.2)
    ground_truth = ground_truth_from_tolerance(120, tolerance=1)
    chunks = make_chunks(120, size=20, step=10)
    sweep = sequence_sweep(query, reference, ground_truth, chunks, lengths=[1, 3, 5])
    assert isinstance(sweep, SweepResult)
    assert sweep.recall.dtype == np.float64 and sweep.recall.shape == (len(chunks), 3)
    assert sweep.lengths.tolist() == [1, 3, 5] and sweep.chunks is chunks
    assert (sweep.metric, sweep.alignment) == ("cosine", "centered")
    np.testing.assert_allclose(sweep.mean_recall(), sweep.recall.mean(axis=0))
    for target in (0.2, 0.5, 0.9, 1.0):
        np.testing.assert_array_equal(
            sweep.required_lengths(target), oracle.required_lengths(sweep.recall, [1, 3, 5], target)
        )
    assert "n_chunks=11" in repr(sweep)


def test_result_arrays_are_read_only_copies():
    recall, lengths = np.full((4, 3), 0.5), np.array([1, 3, 5])
    sweep = SweepResult(recall, lengths, make_chunks(40, size=10, step=10))
    for name in ("recall", "lengths"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(sweep, name)[0] = 1
    # A copy: the caller's arrays stay writeable, and changing them leaves the result alone.
    recall[0, 0], lengths[0] = 0.9, 2
    assert sweep.recall[0, 0] == 0.5 and sweep.lengths[0] == 1
    with pytest.raises(AttributeError):
        sweep.recall = recall


@pytest.fixture
def small_case():
    query, reference = noisy_route(60, 60, 4, seed=8)
    return query, reference, ground_truth_from_tolerance(60), make_chunks(60, size=10, step=5)


def invalid(name, rule, got):
    """The message (a regex) of scikit-learn's ``validate_params`` when sequence_sweep's
    parameter ``name`` is refused: it must be ``rule`` and got ``got``."""
    return rf"The '{name}' parameter of sequence_sweep must be {rule}\. Got {got} instead\."


COUNT = r"an int in the range \[1, inf\)"
NON_NEGATIVE = r"an int in the range \[0, inf\)"
BOOLEAN = r"an instance of 'bool' or an instance of 'numpy.bool_?'"
VELOCITIES = r"an array-like, a finite float in the range \(0\.0, inf\) or None"
EACH_VELOCITY = r"each of velocities must be a finite float in the range \(0\.0, inf\), got {}"


@pytest.mark.parametrize(
    "change, error, message",
    [
        (dict(lengths=[0, 1]), ValueError, "strictly increasing positive integers"),
        (dict(lengths=[3, 3]), ValueError, "strictly increasing positive integers"),
        (dict(lengths=[1.5]), TypeError, "lengths must hold integers"),
        # A bool is no length, though numpy reads [True, 3] as the integers [1, 3].
        (
            dict(lengths=[True, 3]),
            TypeError,
            r"lengths must hold integers, not booleans, got \[True, 3\]",
        ),
        (dict(lengths=(1, np.True_)), TypeError, r"not booleans, got \[1, True\]"),
        (dict(lengths=np.array([True])), TypeError, r"not booleans, got \[True\]"),
        (dict(lengths=[]), ValueError, "non-empty"),
        (dict(metric="manhattan"), ValueError, invalid("metric", "a str among .*", "'manhattan'")),
        (
            dict(alignment="leading"),
            ValueError,
            invalid("alignment", "a str among .*", "'leading'"),
        ),
        (dict(block_size=0), ValueError, invalid("block_size", rf"{COUNT} or None", "0")),
        (dict(progress="yes"), TypeError, invalid("progress", rf"{BOOLEAN} or None", "'yes'")),
        (dict(query=np.zeros(60)), ValueError, "query must be a 2-D array"),
        (dict(reference=np.zeros((60, 5))), ValueError, "same number of features"),
        (dict(query=np.zeros((61, 4))), ValueError, "query has 61 frames"),
        (dict(reference=np.zeros((59, 4))), ValueError, "reference has 59 frames"),
        (dict(query=np.zeros((60, 4), dtype=object)), TypeError, "query must hold real numbers"),
        (dict(query=None), TypeError, "pass query and reference descriptors"),
        (dict(ground_truth=np.eye(59, dtype=bool)), ValueError, "ground_truth must have shape"),
        (dict(ground_truth=np.array([[0, 60]])), ValueError, "reference indices must lie in"),
        (dict(chunks=[(0, 10)]), TypeError, invalid("chunks", ".*'skvprseq.*Chunks'", ".*")),
        (dict(similarity=np.zeros((60, 59))), ValueError, r"similarity must have shape"),
        (dict(similarity=np.zeros((60, 60, 1))), ValueError, "similarity must be a 2-D array"),
        (dict(velocities=[1.0, 0.0]), ValueError, EACH_VELOCITY.format(r"0\.0")),
        (dict(velocities=[1.0, -2.0]), ValueError, EACH_VELOCITY.format(r"-2\.0")),
        # Said finite, so that refusing inf does not read as a contradiction.
        (dict(velocities=[1.0, np.inf]), ValueError, EACH_VELOCITY.format("inf")),
        (dict(velocities=[1.0, np.nan]), ValueError, EACH_VELOCITY.format("nan")),
        (dict(velocities=[0.8, 1.0, 0.8]), ValueError, "velocities must not repeat a value"),
        (dict(velocities=[]), ValueError, "velocities must hold at least one velocity"),
        (dict(velocities="fast"), TypeError, invalid("velocities", VELOCITIES, "'fast'")),
        (dict(velocities=np.inf), TypeError, invalid("velocities", VELOCITIES, "inf")),
        (dict(velocities=[1.0, "2"]), TypeError, EACH_VELOCITY.format("'2'")),
        (dict(enhance=0), ValueError, invalid("enhance", rf"{COUNT} or None", "0")),
        (dict(enhance=2.5), TypeError, invalid("enhance", rf"{COUNT} or None", "2.5")),
        (dict(enhance=True), TypeError, invalid("enhance", rf"{COUNT} or None", "True")),
        (dict(enhance=60), ValueError, "enhance must be shorter than the reference traverse"),
    ],
)
def test_bad_input(small_case, change, error, message):
    query, reference, ground_truth, chunks = small_case
    arguments = dict(query=query, reference=reference, ground_truth=ground_truth, chunks=chunks)
    arguments |= change
    with pytest.raises(error, match=message):
        sequence_sweep(
            arguments.pop("query"),
            arguments.pop("reference"),
            arguments.pop("ground_truth"),
            arguments.pop("chunks"),
            **arguments,
        )


@pytest.mark.parametrize("name", ["query", "reference", "similarity"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_input_is_named(oracle, small_case, name, bad):
    query, reference, ground_truth, chunks = small_case
    arrays = dict(query=query.copy(), reference=reference.copy(), similarity=None)
    if name == "similarity":
        arrays["similarity"] = oracle.cosine(query, reference)
    arrays[name][37, 1] = bad
    with pytest.raises(ValueError, match=f"{name} must be finite: row 37"):
        sequence_sweep(
            arrays["query"],
            arrays["reference"],
            ground_truth,
            chunks,
            similarity=arrays["similarity"],
        )


def test_inputs_are_not_modified(small_case):
    query, reference, ground_truth, chunks = small_case
    copies = query.copy(), reference.copy(), ground_truth.copy()
    for metric in ("cosine", "euclidean"):
        sequence_sweep(query, reference, ground_truth, chunks, metric=metric)
    np.testing.assert_array_equal(query, copies[0])
    np.testing.assert_array_equal(reference, copies[1])
    assert (ground_truth != copies[2]).nnz == 0


def test_progress_bar_can_be_forced(small_case, capsys):
    query, reference, ground_truth, chunks = small_case
    sequence_sweep(query, reference, ground_truth, chunks, progress=True)
    assert "sweep" in capsys.readouterr().err
    sequence_sweep(query, reference, ground_truth, chunks, progress=False)
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("technique", ["HybridNet", "NetVLAD", "CALC", "CoHOG"])
@pytest.mark.parametrize("alignment", ["centered", "trailing"])
def test_real_corridor_similarities(oracle, corridor, technique, alignment):
    similarity = np.load(corridor / "similarity" / f"{technique}.npy")
    ground_truth = as_ground_truth(np.load(corridor / "ground_truth_pairs.npy"), 111, 111)
    chunks = make_chunks(111, size=25, step=2)
    lengths = [1, 2, 3, 5, 9]
    sweep = check_precomputed(oracle, similarity, ground_truth, chunks, lengths, alignment)
    assert sweep.metric == "precomputed"


# Per-query outcomes (the Definitions page).


@pytest.mark.parametrize("alignment", ["centered", "trailing"])
@pytest.mark.parametrize("metric", ["cosine", "euclidean"])
@pytest.mark.parametrize("exclusion", [0, 2, 5])
def test_per_query_outcomes_match_the_definition(oracle, alignment, metric, exclusion):
    query, reference = noisy_route(70, 70, 6, seed=7)
    ground_truth = ground_truth_from_tolerance(70, tolerance=1)
    # Windows at both traverse ends; at size 9, exclusion 5 leaves some best candidates with
    # no rival farther than 5 frames (+inf).
    chunks = make_chunks(70, size=9, step=6)
    sweep = sequence_sweep(
        query,
        reference,
        ground_truth,
        chunks,
        lengths=LENGTHS,
        metric=metric,
        alignment=alignment,
        per_query=True,
        exclusion=exclusion,
    )
    similarity = getattr(oracle, metric)(query, reference)
    correct, confidence = oracle.per_query(
        similarity, ground_truth, chunks, LENGTHS, alignment, exclusion
    )
    np.testing.assert_array_equal(sweep.correct, correct)
    assert sweep.confidence.dtype == np.float32
    np.testing.assert_array_equal(np.isinf(sweep.confidence), np.isinf(confidence))
    finite = np.isfinite(confidence)
    np.testing.assert_allclose(sweep.confidence[finite], confidence[finite], rtol=1e-4, atol=1e-5)
    assert (sweep.confidence >= 0).all()
    # The recall table is the mean over each chunk's queries, exactly.
    np.testing.assert_array_equal(sweep.recall, sweep.correct.mean(axis=1))
    assert sweep.exclusion == exclusion and sweep.per_query


@pytest.mark.parametrize(("size", "step"), [(20, 5), (100, 2)])  # window by window; sliding
def test_an_exclusion_wider_than_the_window_means_the_window_and_costs_no_more(size, step):
    # No candidate lies farther than its window's width from the match, so any wider
    # exclusion leaves no rival (+inf strength) and must not size the masks: 50000 on 600
    # frames peaked at 4.4 GiB.
    query, reference = noisy_route(300, 300, 8, seed=5)
    ground_truth = ground_truth_from_tolerance(300, tolerance=1)
    chunks = make_chunks(300, size=size, step=step)

    def run(exclusion):
        tracemalloc.start()
        try:
            sweep = sequence_sweep(
                query,
                reference,
                ground_truth,
                chunks,
                lengths=LENGTHS,
                per_query=True,
                exclusion=exclusion,
                progress=False,
            )
            return sweep, tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    usual, usual_peak = run(2)
    window, _ = run(chunks.reference_size)
    assert np.isinf(window.confidence).all() and np.isfinite(usual.confidence).any()
    for exclusion in (chunks.reference_size + 1, 5000, 10**12):
        wide, peak = run(exclusion)
        assert wide.exclusion == exclusion
        np.testing.assert_array_equal(wide.correct, window.correct)
        np.testing.assert_array_equal(wide.confidence, window.confidence)
        np.testing.assert_array_equal(wide.rank, window.rank)
        assert peak < 1.5 * usual_peak, (exclusion, peak, usual_peak)


@settings(max_examples=30)
@given(
    n_query=st.integers(8, 30),
    size=st.integers(1, 8),
    step=st.integers(1, 6),
    lengths=st.lists(st.integers(1, 9), min_size=1, max_size=3, unique=True).map(sorted),
    alignment=st.sampled_from(["centered", "trailing"]),
    exclusion=st.integers(0, 4),
    block_size=st.sampled_from([None, 1, 3]),
    seed=st.integers(0, 2**31 - 1),
)
def test_per_query_ties_and_ends_match_the_definition(
    oracle, n_query, size, step, lengths, alignment, exclusion, block_size, seed
):
    # Integer similarities: exact ties everywhere, and exact confidences.
    rng = np.random.default_rng(seed)
    similarity = rng.integers(0, 4, size=(n_query, n_query + 3)).astype(np.float64)
    ground_truth = as_ground_truth(rng.random(similarity.shape) < 0.3, *similarity.shape)
    chunks = make_chunks(n_query, size=min(size, n_query), step=step, n_reference=n_query + 3)
    sweep = sequence_sweep(
        None,
        None,
        ground_truth,
        chunks,
        lengths=lengths,
        alignment=alignment,
        similarity=similarity,
        per_query=True,
        exclusion=exclusion,
        block_size=block_size,
    )
    correct, confidence = oracle.per_query(
        similarity, ground_truth, chunks, lengths, alignment, exclusion
    )
    np.testing.assert_array_equal(sweep.correct, correct)
    np.testing.assert_allclose(sweep.confidence, confidence, rtol=1e-6)


def test_per_query_outcomes_do_not_change_the_recall_and_keep_chunk_order():
    query, reference = noisy_route(300, 300, 8, seed=5, noise=1.5)
    ground_truth = ground_truth_from_tolerance(300, tolerance=2)
    chunks = make_chunks(300, size=30, step=7)
    plain = sequence_sweep(query, reference, ground_truth, chunks, lengths=LENGTHS)
    assert plain.correct is None and plain.confidence is None and not plain.per_query
    detailed = sequence_sweep(
        query, reference, ground_truth, chunks, lengths=LENGTHS, per_query=True, n_jobs=2
    )
    np.testing.assert_array_equal(detailed.recall, plain.recall)
    order = np.random.default_rng(1).permutation(len(chunks))
    shuffled = sequence_sweep(
        query, reference, ground_truth, chunks[order], lengths=LENGTHS, per_query=True
    )
    np.testing.assert_array_equal(shuffled.correct, detailed.correct[order])
    np.testing.assert_array_equal(shuffled.confidence, detailed.confidence[order])
    for name in ("correct", "confidence"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(detailed, name)[0, 0, 0] = 0


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        ({"per_query": 1}, TypeError, invalid("per_query", BOOLEAN, "1")),
        (
            {"per_query": True, "exclusion": -1},
            ValueError,
            invalid("exclusion", NON_NEGATIVE, "-1"),
        ),
        (
            {"per_query": True, "exclusion": 1.5},
            TypeError,
            invalid("exclusion", NON_NEGATIVE, "1.5"),
        ),
    ],
)
def test_per_query_options_are_checked(options, error, match):
    query, reference = noisy_route(40, 40, 4, seed=0)
    chunks = make_chunks(40, size=10, step=10)
    with pytest.raises(error, match=match):
        sequence_sweep(
            query, reference, ground_truth_from_tolerance(40), chunks, lengths=[1, 3], **options
        )


# Lengths longer than both traverses are refused before any work.


@pytest.mark.parametrize("length", [81, 3_000_000, 2**40])
def test_lengths_beyond_both_traverses_are_refused(length):
    query, reference = noisy_route(40, 40, 4, seed=0)
    chunks = make_chunks(40, size=10, step=10)
    with pytest.raises(
        ValueError, match=f"lengths must be at most n_query \\+ n_reference = 80.*got {length}"
    ):
        sequence_sweep(
            query, reference, ground_truth_from_tolerance(40), chunks, lengths=[1, length]
        )


@pytest.mark.parametrize("alignment", ["centered", "trailing"])
def test_the_longest_accepted_length_still_matches_the_definition(oracle, alignment):
    rng = np.random.default_rng(5)
    similarity = rng.integers(0, 4, size=(12, 15)).astype(np.float64)
    ground_truth = as_ground_truth(rng.random((12, 15)) < 0.3, 12, 15)
    chunks = make_chunks(12, size=4, step=3, n_reference=15)
    check_precomputed(oracle, similarity, ground_truth, chunks, [1, 24, 27], alignment)


# Precision: the sweep must not depend on the descriptors' scale.


@pytest.mark.parametrize("metric", ["cosine", "euclidean"])
@pytest.mark.parametrize("exponent", [66, -83, 120])
def test_scaling_by_a_power_of_two_changes_nothing(metric, exponent):
    # 2**66 ~ 7e19 (whose squares overflow float32), 2**-83 ~ 1e-25 (whose squares
    # underflow); dividing by a power of two is exact, so the sweep must be bit-identical.
    query, reference = noisy_route(200, 200, 16, seed=2, noise=1.0)
    ground_truth = ground_truth_from_tolerance(200, tolerance=1)
    chunks = make_chunks(200, size=30, step=10)
    options = {"lengths": LENGTHS, "metric": metric, "per_query": True}
    plain = sequence_sweep(query, reference, ground_truth, chunks, **options)
    factor = np.float32(2.0**exponent) if exponent < 120 else 2.0**exponent
    dtype = np.float32 if exponent < 120 else np.float64  # 2**120 * x overflows float32
    scaled = sequence_sweep(
        (query * factor).astype(dtype),
        (reference * factor).astype(dtype),
        ground_truth,
        chunks,
        **options,
    )
    np.testing.assert_array_equal(scaled.correct, plain.correct)
    expected = plain.confidence * (factor if metric == "euclidean" else 1)
    if dtype == np.float64 and metric == "euclidean":
        return  # the distances themselves exceed float32: see the next test
    np.testing.assert_array_equal(scaled.confidence, expected.astype(np.float32))


def test_distances_beyond_float32_are_a_clear_error_and_values_a_finite_one():
    query, reference = noisy_route(60, 60, 8, seed=1)
    ground_truth = ground_truth_from_tolerance(60)
    chunks = make_chunks(60, size=20, step=20)
    huge = 2.0**900 * query.astype(np.float64), 2.0**900 * reference.astype(np.float64)
    # Cosine similarities of float64 descriptors far beyond float32 are fine...
    cosine = sequence_sweep(*huge, ground_truth, chunks, lengths=[1, 3])
    plain = sequence_sweep(query, reference, ground_truth, chunks, lengths=[1, 3])
    np.testing.assert_array_equal(cosine.recall, plain.recall)
    # ... their distances cannot be float32 numbers: said so, not "NaN or inf".
    with pytest.raises(ValueError, match="distances between the descriptors exceed the float32"):
        sequence_sweep(*huge, ground_truth, chunks, lengths=[1, 3], metric="euclidean")
    bad = query.astype(np.float64)
    bad[7, 2] = np.inf
    with pytest.raises(ValueError, match="query must be finite: row 7 holds NaN or inf"):
        sequence_sweep(bad, reference, ground_truth, chunks, lengths=[1, 3])


def test_a_large_common_offset_in_float64_keeps_euclidean_precision():
    query, reference = noisy_route(150, 150, 12, seed=4, noise=0.8)
    ground_truth = ground_truth_from_tolerance(150, tolerance=1)
    chunks = make_chunks(150, size=30, step=10)
    plain = sequence_sweep(query, reference, ground_truth, chunks, metric="euclidean")
    offset = 1e8  # in float32 (ulp 8 at 1e8) the descriptors' detail would be gone
    shifted = sequence_sweep(
        query.astype(np.float64) + offset,
        reference.astype(np.float64) + offset,
        ground_truth,
        chunks,
        metric="euclidean",
    )
    np.testing.assert_allclose(shifted.recall, plain.recall, atol=1 / 30)
    # Cast to float32 first, frames whose detail is below the ulp become constant: named.
    with pytest.warns(UserWarning, match=r"4 query frames are constant \(blank\): 0, 1, 2, 3;"):
        lost = sequence_sweep(
            (query.astype(np.float64) + offset).astype(np.float32),
            (reference.astype(np.float64) + offset).astype(np.float32),
            ground_truth,
            chunks,
            metric="euclidean",
        )
    assert lost.recall.mean() < shifted.recall.mean() - 0.05  # what a float32 cast costs


@pytest.mark.parametrize("alignment", ["centered", "trailing"])
@pytest.mark.parametrize("metric", ["cosine", "euclidean"])
def test_ranks_match_the_definition(oracle, alignment, metric):
    query, reference = noisy_route(80, 80, 6, seed=12, noise=1.2)
    band = ground_truth_from_tolerance(80, tolerance=1).toarray()
    band[30:36] = False  # queries with no correct reference: rank 0
    truth = as_ground_truth(band, 80, 80)
    chunks = make_chunks(80, size=15, step=6)
    sweep = sequence_sweep(
        query,
        reference,
        truth,
        chunks,
        lengths=LENGTHS,
        metric=metric,
        alignment=alignment,
        per_query=True,
        block_size=3,
    )
    similarity = getattr(oracle, metric)(query, reference)
    expected = oracle.ranks(similarity, truth, chunks, LENGTHS, alignment)
    assert sweep.rank.dtype == np.int32
    np.testing.assert_array_equal(sweep.rank, expected)
    assert (sweep.rank > 1).any() and (sweep.rank == 0).any()  # not a trivial case
    # Without exact ties, rank 1 is a correct match, and Recall@N grows with N.
    np.testing.assert_array_equal(sweep.rank == 1, sweep.correct)
    np.testing.assert_array_equal(sweep.recall_at(1), sweep.recall)
    assert np.all(sweep.recall_at(5) >= sweep.recall_at(1))
    np.testing.assert_array_equal(sweep.recall_at(15), (sweep.rank >= 1).mean(axis=1))


@settings(max_examples=30, deadline=None)
@given(
    n_query=st.integers(6, 30),
    size=st.integers(1, 8),
    step=st.integers(1, 5),
    lengths=st.lists(st.integers(1, 7), min_size=1, max_size=3, unique=True).map(sorted),
    alignment=st.sampled_from(["centered", "trailing"]),
    seed=st.integers(0, 2**31 - 1),
)
def test_ranks_with_exact_ties_match_the_definition(
    oracle, n_query, size, step, lengths, alignment, seed
):
    rng = np.random.default_rng(seed)
    similarity = rng.integers(0, 3, size=(n_query, n_query)).astype(np.float64)
    truth = as_ground_truth(rng.random((n_query, n_query)) < 0.2, n_query, n_query)
    chunks = make_chunks(n_query, size=min(size, n_query), step=step)
    sweep = sequence_sweep(
        None,
        None,
        truth,
        chunks,
        similarity=similarity,
        lengths=lengths,
        alignment=alignment,
        per_query=True,
    )
    np.testing.assert_array_equal(
        sweep.rank, oracle.ranks(similarity, truth, chunks, lengths, alignment)
    )


def test_recall_at_needs_the_ranks(small_case):
    query, reference, ground_truth, chunks = small_case
    sweep = sequence_sweep(query, reference, ground_truth, chunks, lengths=[1, 3])
    with pytest.raises(ValueError, match="recall_at needs the per-query ranks"):
        sweep.recall_at(5)
    sweep = sequence_sweep(query, reference, ground_truth, chunks, lengths=[1, 3], per_query=True)
    with pytest.raises(
        ValueError,
        match=r"The 'n' parameter of SweepResult.recall_at must be an int in the range \[1, inf\)",
    ):
        sweep.recall_at(0)


@pytest.mark.parametrize("alignment", ["centered", "trailing"])
def test_a_global_search_is_cut_into_blocks_of_queries(oracle, alignment, monkeypatch):
    # One chunk holding the whole traverse (global search: every reference a candidate),
    # swept with a block budget of a few query rows: the same outcomes as the definition.
    import skvprseq.engine._sweep_blocks as blocks_module

    query, reference = noisy_route(60, 70, 6, seed=13, noise=1.0)
    truth = as_ground_truth(
        np.c_[np.repeat(np.arange(60), 3), (np.arange(60)[:, None] + [0, 1, 2]).ravel()], 60, 70
    )
    chunks = make_chunks(60, size=60, step=1, n_reference=70, ref_scale=70 / 60)
    lengths = [1, 3, 6]
    options = dict(lengths=lengths, alignment=alignment, per_query=True, velocities=(1.0,))
    whole = sequence_sweep(query, reference, truth, chunks, **options)
    # Budget for 4 query rows of 70 candidates at 3 lengths.
    monkeypatch.setattr(blocks_module, "BLOCK_BYTES", 4 * 70 * 3 * 4)
    cut = sequence_sweep(query, reference, truth, chunks, **options)
    np.testing.assert_array_equal(cut.correct, whole.correct)
    np.testing.assert_array_equal(cut.confidence, whole.confidence)
    np.testing.assert_array_equal(cut.rank, whole.rank)
    similarity = oracle.cosine(query, reference)
    correct, _ = oracle.route_per_query(similarity, truth, chunks, lengths, alignment)
    np.testing.assert_array_equal(cut.correct, correct)


@pytest.mark.parametrize("alignment", ["centered", "trailing"])
def test_frames_count_the_query_frames_each_sequence_holds(alignment):
    # Definitions: def-query-adaptive. A sequence of length L around query i holds the
    # offsets k of its alignment with 0 <= i + k < n_query.
    lengths = [1, 2, 3, 6, 9]
    chunks = make_chunks(20, size=7, step=4)
    sweep = SweepResult(np.zeros((len(chunks), len(lengths))), lengths, chunks, alignment=alignment)
    expected = np.zeros((len(chunks), 7, len(lengths)), dtype=int)
    for c, start in enumerate(chunks.query_start):
        for q in range(7):
            i = start + q
            for column, L in enumerate(lengths):
                offsets = (
                    range(-(L - 1), 1) if alignment == "trailing" else range(-(L // 2), L - L // 2)
                )
                expected[c, q, column] = sum(0 <= i + k < 20 for k in offsets)
    np.testing.assert_array_equal(sweep.frames, expected)
    assert (expected < lengths).any() and (expected == lengths).all(axis=-1).any()


def test_the_degenerate_frames_warning_points_at_the_callers_line():
    query, reference = noisy_route(40, 40, 4, seed=0)
    query[:3] = 1.0  # constant frames
    with pytest.warns(UserWarning, match=r"3 query frames are constant \(blank\)") as record:
        sequence_sweep(query, reference, ground_truth_from_tolerance(40), make_chunks(40, size=10))
    assert [warning.filename for warning in record] == [__file__]
