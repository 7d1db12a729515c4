"""Chunks for a short route: the rule against a plain loop over the geometries, the protocol
using and saying what it chose, explicit sizes winning."""

import math

import numpy as np
import pytest

from skvprseq import (
    chunk_gap,
    ground_truth_from_tolerance,
    make_chunks,
    paper_protocol,
    paper_split,
)
from skvprseq.evaluation._chunk_sizing import _parts, short_route_chunks


def _plain_choice(n_query):
    """The rule as the docs state it, in plain loops: 75 every 5 when they tune; else the
    largest size from 75 to 10 and the largest step from 5 to 1 that tune; else 10 frames
    every 1 as long as the split has its parts."""

    def parts(size, step):
        n_chunks = (n_query - size) // step + 1 if n_query >= size else 0
        if n_chunks < 3:
            return None
        n_train = int(0.3 * n_chunks)
        n_valid = int(0.5 * n_chunks) - n_train
        if n_train < 2 or n_valid < 1 or n_chunks - n_train - n_valid < 1:
            return None
        return n_train + n_valid

    def tunes(size, step):
        n_calibration = parts(size, step)
        gap = math.ceil(size / step) - 1
        # Five blocked folds, a gap each side of a middle test block, 20 training chunks.
        return (
            n_calibration is not None
            and n_calibration - math.ceil(n_calibration / 5) - 2 * gap >= 20
        )

    if tunes(75, 5):
        return 75, 5
    for size in range(75, 9, -1):
        for step in range(5, 0, -1):
            if tunes(size, step):
                return size, step
    if parts(10, 1) is not None:
        return 10, 1
    return None


@pytest.mark.parametrize(("n_query", "size", "step"), [(200, 25, 1), (600, 75, 3), (111, 11, 2)])
def test_the_counts_are_those_of_the_functions(n_query, size, step):
    chunks = make_chunks(n_query, size=size, step=step)
    train, valid, _ = paper_split(len(chunks))
    assert _parts(n_query, size, step, (0.3, 0.2, 0.5)) == (
        len(chunks),
        len(train) + len(valid),
        chunk_gap(chunks),
    )


def test_a_huge_route_is_answered_at_once():
    assert short_route_chunks(2 * 10**9) == (75, 5, None)


@pytest.mark.parametrize("n_query", [*range(8, 140, 7), 200, 333, 500, 600, 777, 900, 1200])
def test_the_rule_follows_a_plain_loop(n_query):
    expected = _plain_choice(n_query)
    if expected is None:
        with pytest.raises(ValueError, match="too few for the train/validation/test split"):
            short_route_chunks(n_query)
        return
    size, step, note = short_route_chunks(n_query)
    assert (size, step) == expected
    assert (note is None) == (expected == (75, 5))
    if note is not None:
        assert note.startswith(f"Chunks of {size} frames every {step} chosen: the {n_query}")


def test_the_protocol_chooses_for_a_short_route_and_says_so(route, ridge_pipeline):
    query, reference = route(200, seed=3)
    truth = ground_truth_from_tolerance(200, 200, tolerance=1)
    quick = {
        "estimator": ridge_pipeline(),
        "param_grid": {"estimator__regress__alpha": (1.0,)},
        "ablation": False,
        "velocities": (1.0,),
        "enhance": None,
        "lengths": [1, 3, 5],
        "progress": False,
    }
    report = paper_protocol(query, reference, truth, target_recall=0.7, **quick)
    size, step, note = short_route_chunks(200)
    assert (size, step) == (25, 1)
    assert report.sweep.chunks.query_size == 25
    np.testing.assert_array_equal(np.diff(report.sweep.chunks.query_start), 1)
    n_chunks = 200 - 25 + 1
    assert sum(report.split_sizes.values()) == n_chunks
    assert report.notes[0] == note
    assert report.tuning is not None  # the point of the choice: enough chunks to tune
    # Either size given wins: the other keeps its default.
    given = paper_protocol(query, reference, truth, target_recall=0.7, step=2, **quick)
    assert given.sweep.chunks.query_size == 75 and not any("chosen" in n for n in given.notes)
    assert sum(given.split_sizes.values()) == (200 - 75) // 2 + 1
