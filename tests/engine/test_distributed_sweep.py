"""One pair's candidate search over a Dask client equals the in-process run (the workers
memory-map the descriptor files); arrays that are not memory maps of files are refused."""

import numpy as np
import pytest

from skvprseq import ground_truth_from_tolerance, make_chunks, sequence_sweep
from skvprseq.engine import _candidates

distributed = pytest.importorskip("dask.distributed")


def route_files(folder, seed, n_query, n_reference, n_features=8):
    """A noisy revisit of a smooth route, saved as .npy files and opened memory-mapped."""
    rng = np.random.default_rng(seed)
    route = np.logaddexp(np.cumsum(rng.normal(size=(n_reference, n_features)), axis=0), 0)
    reference = (route + 0.1).astype(np.float32)
    positions = np.minimum(np.arange(n_query) * n_reference // n_query, n_reference - 1)
    query = (reference[positions] + 2.0 * rng.normal(size=(n_query, n_features))).astype(np.float32)
    np.save(folder / f"query-{seed}.npy", query)
    np.save(folder / f"reference-{seed}.npy", reference)
    return [
        np.load(folder / f"{name}-{seed}.npy", mmap_mode="r") for name in ("query", "reference")
    ]


@pytest.fixture(params=["one product", "per pair"])
def arithmetic(request, monkeypatch):
    """Blocks of small windows compute their similarities in one product, of large ones pair
    by pair (the workers are threads of this process: the setting reaches them)."""
    if request.param == "per pair":
        monkeypatch.setattr(_candidates, "DENSE_BYTES", 0)
    return request.param


@pytest.fixture(scope="module")
def client():
    with distributed.Client(
        processes=False, n_workers=2, threads_per_worker=1, dashboard_address=None
    ) as client:
        yield client


@pytest.mark.parametrize(
    ("seed", "n_query", "n_reference", "size", "options"),
    [
        (0, 150, 150, 150, {"lengths": [1, 5, 11]}),
        (1, 120, 300, 40, {"lengths": [1, 4], "velocities": (0.8, 1.0, 1.25), "per_query": True}),
        (2, 200, 200, 60, {"lengths": [2, 7], "metric": "euclidean", "alignment": "trailing"}),
    ],
)
def test_a_client_gives_the_in_process_results(
    tmp_path, client, arithmetic, seed, n_query, n_reference, size, options
):
    query, reference = route_files(tmp_path, seed, n_query, n_reference)
    ground_truth = ground_truth_from_tolerance(n_query, n_reference, tolerance=2)
    chunks = make_chunks(n_query, size=size, step=20, n_reference=n_reference)
    # Blocks of 32 query frames: several tasks per pair.
    common = dict(candidates=4, block_size=32, progress=False, **options)
    here = sequence_sweep(query, reference, ground_truth, chunks, **common)
    there = sequence_sweep(query, reference, ground_truth, chunks, client=client, **common)
    np.testing.assert_array_equal(there.recall, here.recall)
    if here.per_query:
        np.testing.assert_array_equal(there.correct, here.correct)
        np.testing.assert_array_equal(there.confidence, here.confidence)
        np.testing.assert_array_equal(there.rank, here.rank)
    assert 0 < here.recall.mean() < 1


def test_arrays_that_are_not_whole_memory_maps_are_refused(tmp_path, client):
    query, reference = route_files(tmp_path, 3, 50, 50)
    ground_truth = ground_truth_from_tolerance(50, tolerance=2)
    chunks = make_chunks(50, size=50)
    with pytest.raises(ValueError, match=r"query must be a memory map of a \.npy file"):
        sequence_sweep(
            np.array(query), reference, ground_truth, chunks, candidates=3, client=client
        )
    longer = route_files(tmp_path, 4, 50, 80)[1]
    with pytest.raises(ValueError, match="not a slice or a view"):
        sequence_sweep(query, longer[:50], ground_truth, chunks, candidates=3, client=client)
    with pytest.raises(ValueError, match="pass candidates=K with it"):
        sequence_sweep(query, reference, ground_truth, chunks, client=client)


def test_a_faiss_index_is_built_once_and_its_matches_travel(tmp_path, client, arithmetic):
    pytest.importorskip("faiss")
    query, reference = route_files(tmp_path, 5, 100, 240)
    ground_truth = ground_truth_from_tolerance(100, 240, tolerance=3)
    chunks = make_chunks(100, size=100, n_reference=240)
    common = dict(
        lengths=[1, 5],
        candidates=4,
        index="faiss",
        index_params={"factory": "Flat"},
        block_size=32,
        per_query=True,
        progress=False,
    )
    here = sequence_sweep(query, reference, ground_truth, chunks, **common)
    there = sequence_sweep(query, reference, ground_truth, chunks, client=client, **common)
    np.testing.assert_array_equal(there.correct, here.correct)
    np.testing.assert_array_equal(there.confidence, here.confidence)
