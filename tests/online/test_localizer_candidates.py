"""Candidate steps of the online localizer: frame by frame, the offline candidate search with
trailing sequences; the index kept between steps; saved and loaded."""

import numpy as np
import pytest

from skvprseq import (
    OnlineLocalizer,
    ground_truth_from_tolerance,
    load_localizer,
    make_chunks,
    sequence_sweep,
)
from skvprseq.online import save_localizer


def noisy_route(n_frames, n_features, seed):
    rng = np.random.default_rng(seed)
    route = np.cumsum(rng.normal(size=(n_frames, n_features)), axis=0)
    reference = (np.logaddexp(route, 0) + 0.1).astype(np.float32)
    query = (reference + 2.0 * rng.normal(size=reference.shape)).astype(np.float32)
    return query, reference


@pytest.mark.parametrize("velocities", [(1.0,), (0.8, 1.0, 1.25)])
@pytest.mark.parametrize("metric", ["cosine", "euclidean"])
def test_global_candidate_steps_are_the_offline_candidate_search(velocities, metric):
    query, reference = noisy_route(240, 8, seed=0)
    truth = ground_truth_from_tolerance(240, tolerance=1)
    lengths = [1, 3, 7]
    sweep = sequence_sweep(
        query,
        reference,
        truth,
        make_chunks(240, size=240),
        lengths=lengths,
        alignment="trailing",
        metric=metric,
        velocities=velocities,
        candidates=4,
        per_query=True,
    )
    localizer = OnlineLocalizer(
        reference, length=7, lengths=lengths, metric=metric, velocities=velocities, candidates=4
    )
    matches = [localizer.step(query[t], (0, 240)) for t in range(240)]
    found = np.array([m.reference for m in matches])
    confidence = np.array([m.confidence for m in matches], dtype=np.float32)
    np.testing.assert_array_equal(truth.toarray()[np.arange(240), found], sweep.correct[0, :, 2])
    np.testing.assert_allclose(confidence, sweep.confidence[0, :, 2], rtol=1e-4, atol=1e-5)
    # A narrow window (at most K frames) scores every candidate: the plain step.
    localizer.reset()
    plain = OnlineLocalizer(
        reference, length=7, lengths=lengths, metric=metric, velocities=velocities
    )
    for t in range(240):
        window = (min(max(0, t - 2), 236), min(max(0, t - 2), 236) + 4)
        assert localizer.step(query[t], window).reference == plain.step(query[t], window).reference
    assert 0.2 < sweep.recall[0, 2] < 1


def test_the_index_is_kept_between_steps():
    query, reference = noisy_route(60, 6, seed=1)
    localizer = OnlineLocalizer(reference, length=3, lengths=[1, 3], candidates=5)
    localizer.step(query[0], (0, 60))
    index = localizer._index
    localizer.reset()
    localizer.step(query[1], (0, 60))
    assert localizer._index is index


def test_saved_and_loaded_with_its_candidates(tmp_path):
    query, reference = noisy_route(50, 6, seed=2)
    localizer = OnlineLocalizer(reference, length=3, lengths=[1, 3], candidates=5)
    save_localizer(localizer, tmp_path / "saved")
    loaded = load_localizer(tmp_path / "saved", reference)
    assert (loaded.candidates, loaded.index) == (5, "exact")
    for t in range(50):
        assert loaded.step(query[t], (0, 50)) == localizer.step(query[t], (0, 50))


def test_bad_candidate_settings():
    _, reference = noisy_route(30, 4, seed=3)
    with pytest.raises(ValueError, match="candidates"):
        OnlineLocalizer(reference, length=3, lengths=[1, 3], candidates=0)
    with pytest.raises(ValueError, match="candidates does not combine with enhance"):
        OnlineLocalizer(reference, length=3, lengths=[1, 3], candidates=3, enhance=2)
    with pytest.raises(ValueError, match="pass candidates=K with them"):
        OnlineLocalizer(reference, length=3, lengths=[1, 3], index="faiss")
    with pytest.raises(
        ValueError, match="The 'index' parameter of OnlineLocalizer must be a str among"
    ):
        OnlineLocalizer(reference, length=3, lengths=[1, 3], candidates=3, index="annoy")
