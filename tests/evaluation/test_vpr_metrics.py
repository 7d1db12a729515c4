"""The VPR metrics against plain loops over their definitions, and against sklearn.metrics on
the same arrays."""

import math

import numpy as np
import pytest
from sklearn.metrics import auc, precision_recall_curve

from skvprseq import (
    SweepResult,
    VPRMetrics,
    ground_truth_from_tolerance,
    make_chunks,
    sequence_sweep,
    vpr_metrics,
)
from skvprseq.evaluation._vpr_metrics import centered_windows


def nearest_centered(query_start, size):
    """For each frame some window holds, the window whose centre is nearest (ties: the one
    that starts first), and the frame's position in it: one window at a time."""
    chosen = {}
    for frame in range(min(query_start), max(query_start) + size):
        best = None
        for c, start in enumerate(query_start):
            if not start <= frame < start + size:
                continue
            distance = abs(frame - (start + (size - 1) / 2))
            if best is None or (distance, start) < (best[0], query_start[best[1]]):
                best = (distance, c)
        if best is not None:
            chosen[frame] = (best[1], frame - query_start[best[1]])
    return chosen


@pytest.fixture(scope="module")
def similarity_case(oracle):
    """A small route, its frame similarity, and the sweep's per-query outcomes, with windows
    that leave gaps (some frames in no window) and overlap."""
    rng = np.random.default_rng(3)
    route = rng.random((140, 24))
    query = route + rng.normal(scale=0.5, size=route.shape)
    similarity = oracle.cosine(query, route)
    chunks = make_chunks(140, size=20, step=7)
    truth = ground_truth_from_tolerance(140, tolerance=1)
    lengths = [1, 3, 7]
    sweep = sequence_sweep(
        None,
        None,
        truth,
        chunks,
        similarity=similarity,
        lengths=lengths,
        per_query=True,
        progress=False,
    )
    return similarity, truth, chunks, lengths, sweep


def test_centered_windows_match_a_loop_over_the_windows():
    for query_start, size in [
        ([0, 5, 10], 10),
        ([0, 7, 14, 40], 20),
        ([3], 4),
        ([0, 10], 4),
        ([10, 0, 5], 9),
    ]:
        window, position = centered_windows(query_start, size)
        expected = nearest_centered(query_start, size)
        covered = sorted(expected)
        frames = np.asarray(query_start)[window] + position
        assert frames.tolist() == covered
        assert list(zip(window.tolist(), position.tolist())) == [expected[f] for f in covered]


def test_recall_at_n_is_a_loop_over_the_ranks_of_centered_queries(oracle, similarity_case):
    similarity, truth, chunks, lengths, sweep = similarity_case
    ranks = oracle.ranks(similarity, truth, chunks, lengths)
    chosen = nearest_centered(chunks.query_start.tolist(), chunks.query_size)
    metrics = vpr_metrics(sweep, n_values=(1, 2, 5))
    assert metrics.n_queries == len(chosen)
    for column in range(len(lengths)):
        for k, n in enumerate((1, 2, 5)):
            hits = [1 <= ranks[c, q, column] <= n for c, q in chosen.values()]
            assert metrics.recall_at_n[column, k] == pytest.approx(sum(hits) / len(hits))


def test_window_rule_counts_every_query_of_every_chunk(oracle, similarity_case):
    similarity, truth, chunks, lengths, sweep = similarity_case
    ranks = oracle.ranks(similarity, truth, chunks, lengths)
    metrics = vpr_metrics(sweep, queries="window", n_values=[1, 3])
    assert metrics.n_queries == len(chunks) * chunks.query_size
    for column in range(len(lengths)):
        hits = [1 <= r <= 3 for r in ranks[:, :, column].ravel()]
        assert metrics.recall_at_n[column, 1] == pytest.approx(sum(hits) / len(hits))
    # Averaged over equal windows, Recall@1 is the sweep's own per-chunk Recall@N mean.
    np.testing.assert_allclose(metrics.recall_at_n[:, 0], sweep.recall_at(1).mean(axis=0))


def test_precision_recall_numbers_are_sklearns_on_the_same_arrays(oracle, similarity_case):
    similarity, truth, chunks, lengths, sweep = similarity_case
    correct, confidence = oracle.per_query(similarity, truth, chunks, lengths)
    chosen = nearest_centered(chunks.query_start.tolist(), chunks.query_size)
    metrics = vpr_metrics(sweep)
    for column in range(len(lengths)):
        labels = np.array([correct[c, q, column] for c, q in chosen.values()])
        scores = np.array([confidence[c, q, column] for c, q in chosen.values()])
        precision, recall, _ = precision_recall_curve(labels, scores)
        assert metrics.auc_pr[column] == pytest.approx(auc(recall, precision), abs=1e-6)
        # Recall at 100 % precision, as a loop: the correct matches ranked above the
        # strongest wrong one, over all the correct matches.
        strongest_wrong = max((s for s, ok in zip(scores, labels) if not ok), default=-np.inf)
        above = sum(1 for s, ok in zip(scores, labels) if ok and s > strongest_wrong)
        assert metrics.recall_at_full_precision[column] == pytest.approx(above / labels.sum())
        got_precision, got_recall, _ = metrics.precision_recall_curve(column)
        np.testing.assert_allclose(got_precision, precision, atol=1e-6)
        np.testing.assert_allclose(got_recall, recall, atol=1e-6)


def test_chunk_indices_restrict_the_outcomes_to_a_part_of_the_route(similarity_case):
    *_, sweep = similarity_case
    tail = np.arange(10, len(sweep.recall))
    part = vpr_metrics(sweep, chunk_indices=tail, queries="window")
    np.testing.assert_array_equal(part.correct, sweep.correct[tail].reshape(-1, 3))
    np.testing.assert_array_equal(part.rank, sweep.rank[tail].reshape(-1, 3))


def test_unrivalled_matches_rank_first_and_lengths_without_a_correct_match_are_nan():
    # Windows of 3 candidates with exclusion 2: no rival anywhere, every confidence +inf.
    correct = np.zeros((2, 3, 2), dtype=bool)
    correct[:, :, 1] = [[True, False, True], [True, True, False]]
    confidence = np.full((2, 3, 2), np.inf, dtype=np.float32)
    confidence[1, :, 1] = [0.5, 0.2, 0.9]
    rank = np.where(correct, 1, 0).astype(np.int32)
    sweep = SweepResult(
        correct.mean(axis=1),
        [1, 3],
        make_chunks(6, size=3, step=3),
        correct=correct,
        confidence=confidence,
        rank=rank,
        exclusion=2,
    )
    metrics = vpr_metrics(sweep)
    assert math.isnan(metrics.auc_pr[0]) and math.isnan(metrics.recall_at_full_precision[0])
    # The two unrivalled correct matches and the unrivalled wrong one tie at the top.
    precision, recall, thresholds = metrics.precision_recall_curve(1)
    assert thresholds[-1] == np.finfo(np.float64).max
    labels = correct[:, :, 1].ravel()
    scores = confidence[:, :, 1].astype(np.float64).ravel()
    scores[np.isinf(scores)] = 1e300
    expected_precision, expected_recall, _ = precision_recall_curve(labels, scores)
    np.testing.assert_allclose(precision, expected_precision)
    np.testing.assert_allclose(recall, expected_recall)
    assert metrics.to_dict()["auc_pr"][0] is None


def test_metrics_render_as_a_table_and_plain_data(similarity_case):
    *_, sweep = similarity_case
    metrics = vpr_metrics(sweep)
    lines = metrics.table()
    assert lines[0].split() == ["Len", "R@1", "R@5", "R@10", "AUC-PR", "R@100%P"]
    assert [line.split()[0] for line in lines[1:]] == ["1", "3", "7"]
    assert metrics.table(markdown=True)[0].startswith("| Len | R@1 |")
    data = metrics.to_dict()
    assert data["recall_at_n"]["5"] == pytest.approx(metrics.recall_at_n[:, 1].tolist())
    assert data["queries"] == "centered" and data["n_queries"] == metrics.n_queries
    assert "each query once" in metrics.describe()
    assert isinstance(metrics, VPRMetrics)
    with pytest.raises(ValueError, match="read-only"):
        metrics.auc_pr[0] = 1.0


@pytest.mark.parametrize(
    ("change", "error", "match"),
    [
        (
            {"sweep": "not a sweep"},
            TypeError,
            r"The 'sweep' parameter of vpr_metrics must be an instance of .*SweepResult",
        ),
        ({"n_values": [5, 1]}, ValueError, "n_values must be strictly increasing"),
        ({"n_values": [0]}, ValueError, "n_values must be strictly increasing"),
        (
            {"queries": "all"},
            ValueError,
            r"The 'queries' parameter of vpr_metrics must be a str among .* Got 'all'",
        ),
        ({"chunk_indices": [0, 0]}, ValueError, "chunk_indices must be distinct chunk indices"),
        (
            {"chunk_indices": [99]},
            ValueError,
            r"chunk_indices must be distinct chunk indices in \[0, 18\)",
        ),
        ({"chunk_indices": []}, ValueError, "chunk_indices must be a non-empty 1-D array"),
        # The parameter holds indices of the sweep's rows; ``chunks`` elsewhere is a Chunks.
        ({"chunks": [0]}, TypeError, "unexpected keyword argument 'chunks'"),
        # One spelling, scikit-learn's, as alignment="centered" has.
        (
            {"queries": "centred"},
            ValueError,
            r"The 'queries' parameter of vpr_metrics must be a str among .*'centered'.* "
            r"Got 'centred'",
        ),
    ],
)
def test_bad_input_is_named(similarity_case, change, error, match):
    kwargs = {"sweep": similarity_case[-1], **change}
    with pytest.raises(error, match=match):
        vpr_metrics(kwargs.pop("sweep"), **kwargs)


def test_a_sweep_without_per_query_outcomes_is_refused(case):
    with pytest.raises(ValueError, match="need the per-query outcomes: sweep with per_query"):
        vpr_metrics(case[3])


def test_the_report_gives_the_metrics_of_its_test_chunks(per_query_case, ridge_pipeline):
    from skvprseq import protocol_from_sweep

    sweep, windows = per_query_case
    report = protocol_from_sweep(
        sweep,
        windows,
        target_recall=0.6,
        estimator=ridge_pipeline(),
        param_grid=None,
        ablation=False,
    )
    metrics = report.vpr_metrics()
    n_test = report.split_sizes["test"]
    test = np.arange(len(sweep.recall) - n_test, len(sweep.recall))
    expected = vpr_metrics(sweep, chunk_indices=test)
    np.testing.assert_array_equal(metrics.recall_at_n, expected.recall_at_n)
    np.testing.assert_array_equal(metrics.auc_pr, expected.auc_pr)
    assert report.to_dict()["vpr_metrics"] == expected.to_dict()
    assert "VPR metrics over" in str(report) and "| Len | R@1 |" in report.to_markdown()
