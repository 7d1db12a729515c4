import numpy as np
import pytest

from skvprseq import ground_truth_from_tolerance, make_chunks, sequence_sweep
from skvprseq.engine import _candidates
from skvprseq.engine._candidates import CandidateSetup, vote
from skvprseq.engine._sequences import SequencePlan


def noisy_route(n_query, n_reference, n_features, seed, noise=2.0):
    """A smooth route seen at n_reference frames; queries resample it with much noise, so
    that single frames often match wrongly and the vote matters."""
    rng = np.random.default_rng(seed)
    route = np.cumsum(rng.normal(size=(n_reference, n_features)), axis=0)
    reference = np.logaddexp(route, 0).astype(np.float32) + 0.1
    positions = np.minimum(np.arange(n_query) * n_reference // n_query, n_reference - 1)
    query = reference[positions] + noise * rng.normal(size=(n_query, n_features))
    return query.astype(np.float32), reference


LENGTHS = [1, 2, 5, 8]


@pytest.fixture(params=["one product", "per pair"])
def arithmetic(request, monkeypatch):
    """A small window's block of similarities comes from one product; a large one's matches
    from the index and its terms pair by pair: both ways, on the same small cases."""
    if request.param == "per pair":
        monkeypatch.setattr(_candidates, "DENSE_BYTES", 0)
    return request.param


@pytest.mark.parametrize("alignment", ["centered", "trailing"])
def test_the_vote_follows_the_definition(oracle, alignment):
    query, reference = noisy_route(40, 50, 5, seed=0)
    similarity = oracle.cosine(query, reference).astype(np.float32)
    plan = SequencePlan.build(np.array(LENGTHS), alignment, (0.8, 1.0, 1.5))
    setup = CandidateSetup(plan, 40, 50, k=3, exclusion=None)
    window = (10, 45)
    frames = np.arange(40)
    matches = np.array([oracle.top_matches(similarity, f, window, 3) for f in frames])
    queries = np.arange(40)
    candidates, entry = vote(queries, frames, matches, setup, *window)
    for a, i in enumerate(queries):
        for index, length in enumerate(LENGTHS):
            expected = oracle.candidate_vote(
                similarity, i, window, length, alignment, 3, (0.8, 1.0, 1.5)
            )
            got = candidates[a][entry[a] <= index].tolist()
            assert got == expected, (i, length)


@pytest.mark.parametrize("alignment", ["centered", "trailing"])
@pytest.mark.parametrize("velocities", [(1.0,), (0.75, 1.0, 1.5)])
def test_candidate_search_follows_the_definition(oracle, alignment, velocities, arithmetic):
    query, reference = noisy_route(60, 70, 6, seed=1)
    similarity = oracle.cosine(query, reference)
    ground_truth = ground_truth_from_tolerance(60, 70, tolerance=1)
    chunks = make_chunks(60, size=20, step=10, n_reference=70)
    sweep = sequence_sweep(
        None,
        None,
        ground_truth,
        chunks,
        lengths=LENGTHS,
        alignment=alignment,
        similarity=similarity,
        velocities=velocities,
        per_query=True,
        candidates=2,
    )
    correct, confidence, rank = oracle.candidate_per_query(
        similarity, ground_truth, chunks, LENGTHS, 2, alignment, velocities
    )
    np.testing.assert_array_equal(sweep.correct, correct)
    np.testing.assert_allclose(sweep.confidence, confidence, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(sweep.rank, rank)
    full = sequence_sweep(
        None,
        None,
        ground_truth,
        chunks,
        lengths=LENGTHS,
        alignment=alignment,
        similarity=similarity,
        velocities=velocities,
    )
    # Two matches per frame miss some of the full search's decisions: the case is not trivial.
    assert not np.array_equal(sweep.recall, full.recall)


@pytest.mark.parametrize("metric", ["cosine", "euclidean"])
@pytest.mark.parametrize("velocities", [(1.0,), (0.8, 1.0, 1.25)])
@pytest.mark.parametrize("size", [120, 30])
def test_k_at_least_the_window_is_the_full_search(metric, velocities, size, arithmetic):
    query, reference = noisy_route(120, 120, 8, seed=2)
    ground_truth = ground_truth_from_tolerance(120, tolerance=1)
    chunks = make_chunks(120, size=size, step=10)
    options = dict(lengths=[1, 3, 6, 11], metric=metric, velocities=velocities, per_query=True)
    full = sequence_sweep(query, reference, ground_truth, chunks, **options)
    for k in (size, size + 7):
        search = sequence_sweep(query, reference, ground_truth, chunks, candidates=k, **options)
        np.testing.assert_array_equal(search.correct, full.correct)
        np.testing.assert_array_equal(search.rank, full.rank)
        # The Euclidean arithmetic centres each call's rows on their own mean.
        np.testing.assert_allclose(search.confidence, full.confidence, rtol=1e-4, atol=1e-4)
    assert 0 < full.recall.mean() < 1


def test_descriptors_and_precomputed_similarity_agree(oracle, arithmetic):
    query, reference = noisy_route(80, 80, 6, seed=3)
    ground_truth = ground_truth_from_tolerance(80, tolerance=1)
    chunks = make_chunks(80, size=80)
    from_descriptors = sequence_sweep(
        query, reference, ground_truth, chunks, lengths=[1, 5], candidates=4, per_query=True
    )
    similarity = oracle.cosine(query, reference).astype(np.float32)
    from_matrix = sequence_sweep(
        None,
        None,
        ground_truth,
        chunks,
        lengths=[1, 5],
        similarity=similarity,
        candidates=4,
        per_query=True,
    )
    np.testing.assert_array_equal(from_descriptors.correct, from_matrix.correct)


def test_memory_mapped_descriptors(tmp_path, arithmetic):
    query, reference = noisy_route(90, 400, 6, seed=4)
    np.save(tmp_path / "q.npy", query)
    np.save(tmp_path / "r.npy", reference)
    ground_truth = ground_truth_from_tolerance(90, 400, tolerance=4)
    chunks = make_chunks(90, size=90, n_reference=400)
    mapped = [np.load(tmp_path / name, mmap_mode="r") for name in ("q.npy", "r.npy")]
    in_memory = sequence_sweep(query, reference, ground_truth, chunks, lengths=[1, 5], candidates=6)
    from_files = sequence_sweep(*mapped, ground_truth, chunks, lengths=[1, 5], candidates=6)
    np.testing.assert_array_equal(in_memory.recall, from_files.recall)


def test_bad_input():
    query, reference = noisy_route(30, 30, 4, seed=5)
    ground_truth = ground_truth_from_tolerance(30, tolerance=1)
    chunks = make_chunks(30, size=30)
    args = (query, reference, ground_truth, chunks)
    with pytest.raises(ValueError, match="candidates"):
        sequence_sweep(*args, candidates=0)
    with pytest.raises(ValueError, match="candidates does not combine with enhance"):
        sequence_sweep(*args, candidates=3, enhance=2)
    with pytest.raises(ValueError, match="pass candidates=K"):
        sequence_sweep(*args, index="faiss")
    with pytest.raises(ValueError, match="index_params sets the parameters of index='faiss'"):
        sequence_sweep(*args, candidates=3, index_params={"nprobe": 4})
    with pytest.raises(ValueError, match="index"):
        sequence_sweep(*args, candidates=3, index="annoy")


def test_faiss_without_the_extra(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_faiss(name, *args, **kwargs):
        if name == "faiss" or name.startswith("faiss."):
            raise ImportError("No module named 'faiss'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_faiss)
    monkeypatch.delitem(__import__("sys").modules, "faiss", raising=False)
    query, reference = noisy_route(30, 30, 4, seed=5)
    chunks = make_chunks(30, size=30)
    with pytest.raises(ImportError, match=r"pip install \"skvprseq\[ann\]\""):
        sequence_sweep(
            query,
            reference,
            ground_truth_from_tolerance(30),
            chunks,
            candidates=3,
            index="faiss",
        )


def test_faiss_flat_index_is_the_exact_vote():
    pytest.importorskip("faiss")
    query, reference = noisy_route(100, 300, 8, seed=6)
    ground_truth = ground_truth_from_tolerance(100, 300, tolerance=3)
    chunks = make_chunks(100, size=50, step=25, n_reference=300)
    options = dict(lengths=[1, 5, 9], candidates=5, per_query=True)
    exact = sequence_sweep(query, reference, ground_truth, chunks, **options)
    flat = sequence_sweep(
        query,
        reference,
        ground_truth,
        chunks,
        index="faiss",
        index_params={"factory": "Flat"},
        **options,
    )
    np.testing.assert_array_equal(flat.correct, exact.correct)
    graph = sequence_sweep(query, reference, ground_truth, chunks, index="faiss", **options)
    assert abs(graph.recall.mean() - exact.recall.mean()) < 0.05
