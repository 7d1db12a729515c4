import math
from fractions import Fraction

import numpy as np
import pytest
from fuzzing import FUZZ, expect, is_count, mostly, outcome
from hypothesis import given
from hypothesis import strategies as st
from sklearn.model_selection import cross_val_score

from skvprseq import BlockedKFold, FixedSeqLength, chunk_gap, make_chunks, paper_split


@pytest.mark.parametrize(
    ("n_chunks", "counts"),
    [
        # Table I of the paper: train / valid / test chunks.
        (765, (229, 153, 383)),
        (1170, (351, 234, 585)),
        (915, (274, 183, 458)),
        (615, (184, 123, 308)),
        (795, (238, 159, 398)),
        (2370, (711, 474, 1185)),
    ],
)
def test_paper_split_reproduces_table_one(n_chunks, counts):
    parts = paper_split(n_chunks)
    assert tuple(len(part) for part in parts) == counts
    np.testing.assert_array_equal(np.concatenate(parts), np.arange(n_chunks))
    assert all(part.dtype == np.int64 for part in parts)


@given(n=st.integers(3, 5000), a=st.integers(0, 10), b=st.integers(0, 10))
def test_paper_split_follows_the_authors_rule(n, a, b):
    if a + b > 10:
        a, b = 10 - b, b
    fractions = (a / 10, b / 10, (10 - a - b) / 10)
    train, valid, test = paper_split(n, fractions)
    # The authors' rule in exact (integer) arithmetic: int(0.3 n), int(0.5 n) - int(0.3 n).
    n_train = a * n // 10
    n_valid = (a + b) * n // 10 - n_train
    assert (len(train), len(valid), len(test)) == (n_train, n_valid, n - n_train - n_valid)
    np.testing.assert_array_equal(np.concatenate([train, valid, test]), np.arange(n))


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"n_chunks": 2}, ValueError, r"'n_chunks' parameter of paper_split .* \[3, inf\)"),
        ({"n_chunks": 10.0}, TypeError, r"'n_chunks' parameter of paper_split must be an int"),
        ({"n_chunks": 10, "fractions": (0.5, 0.5)}, ValueError, "must hold 3 numbers"),
        ({"n_chunks": 10, "fractions": (0.5, 0.5, 0.5)}, ValueError, "must sum to 1"),
        (
            {"n_chunks": 10, "fractions": (1.5, -0.5, 0.0)},
            ValueError,
            r"each of fractions must be a float in the range \[0\.0, 1\.0\], got 1\.5",
        ),
        ({"n_chunks": 10, "fractions": 0.3}, TypeError, "'fractions' parameter .* array-like"),
    ],
)
def test_paper_split_rejects_bad_input(kwargs, error, match):
    with pytest.raises(error, match=match):
        paper_split(**kwargs)


def _plain_blocked_folds(n, k, gap):
    """KFold without shuffling, then drop training rows within ``gap`` of the test block."""
    folds = []
    start = 0
    for fold in range(k):
        size = n // k + (1 if fold < n % k else 0)
        test = list(range(start, start + size))
        train = [i for i in range(n) if i < start - gap or i >= start + size + gap]
        folds.append((train, test))
        start += size
    return folds


@given(n=st.integers(2, 300), k=st.integers(2, 10), gap=st.integers(0, 30))
def test_blocked_kfold_matches_the_definition(n, k, gap):
    cv = BlockedKFold(k, gap=gap)
    expected = _plain_blocked_folds(n, k, gap) if k <= n else None
    if expected is None:
        with pytest.raises(ValueError, match="larger than the number of samples"):
            list(cv.split(np.zeros((n, 1))))
        return
    if any(not train for train, _ in expected):
        with pytest.raises(ValueError, match="leaves no training chunks"):
            list(cv.split(np.zeros((n, 1))))
        return
    folds = list(cv.split(np.zeros((n, 1))))
    assert cv.get_n_splits() == k == len(folds)
    for (train, test), (want_train, want_test) in zip(folds, expected):
        assert train.tolist() == want_train
        assert test.tolist() == want_test


def test_blocked_kfold_accepts_windows_and_works_in_sklearn():
    windows = np.zeros((30, 4, 2))
    Y = np.tile(np.linspace(0.1, 0.9, 11), (30, 1))
    scores = cross_val_score(
        FixedSeqLength(target_recall=0.5), windows, Y, cv=BlockedKFold(3, gap=2)
    )
    np.testing.assert_array_equal(scores, [100.0, 100.0, 100.0])
    assert repr(BlockedKFold(4, gap=14)) == "BlockedKFold(gap=14, n_splits=4)"


@pytest.mark.parametrize(
    ("cv", "error", "match"),
    [
        (
            BlockedKFold(1),
            ValueError,
            r"The 'n_splits' parameter of BlockedKFold must be an int in the range \[2, inf\)\. "
            r"Got 1 ",
        ),
        (
            BlockedKFold(2.5),
            TypeError,
            r"The 'n_splits' parameter of BlockedKFold must be an int .* Got 2\.5 ",
        ),
        (
            BlockedKFold(3, gap=-1),
            ValueError,
            r"The 'gap' parameter of BlockedKFold must be an int in the range \[0, inf\)\. Got -1 ",
        ),
    ],
)
def test_blocked_kfold_rejects_bad_parameters(cv, error, match):
    with pytest.raises(error, match=match):
        list(cv.split(np.zeros((10, 1))))


def _plain_gap(starts, size):
    """Largest k such that some chunk overlaps the chunk k positions later, in frames."""
    worst = 0
    for i in range(len(starts)):
        for j in range(i + 1, len(starts)):
            if starts[j] < starts[i] + size:
                worst = max(worst, j - i)
    return worst


@given(
    n=st.integers(20, 300),
    size=st.integers(1, 20),
    step=st.integers(1, 25),
    ref_scale=st.sampled_from([1.0, 0.5, 1.5]),
)
def test_chunk_gap_makes_folds_disjoint_in_frames(n, size, step, ref_scale):
    if size > n:
        return
    n_reference = math.floor((n - size) * ref_scale) + round(size * ref_scale) + 1
    try:
        chunks = make_chunks(n, size=size, step=step, n_reference=n_reference, ref_scale=ref_scale)
    except ValueError:
        return
    gap = chunk_gap(chunks)
    assert gap == max(
        _plain_gap(chunks.query_start.tolist(), chunks.query_size),
        _plain_gap(chunks.reference_start.tolist(), chunks.reference_size),
    )
    if ref_scale == 1.0:
        assert gap == min(math.ceil(size / step) - 1, len(chunks) - 1)


def test_chunk_gap_of_the_paper_chunks_and_bad_input():
    assert chunk_gap(make_chunks(3876, size=75, step=5)) == 14
    with pytest.raises(TypeError, match="The 'chunks' parameter of chunk_gap must be an instance"):
        chunk_gap(np.arange(10))


# Fuzzing: any count or fractions; the authors' rule or a named error.


@FUZZ
@given(
    n_chunks=mostly(st.integers(3, 800), st.sampled_from([-1, 0, 2, True, 10.0, "9"])),
    fractions=mostly(
        st.lists(st.integers(0, 20), min_size=2, max_size=2)
        .filter(lambda parts: sum(parts) <= 20)
        .map(lambda parts: (parts[0] / 20, parts[1] / 20, (20 - sum(parts)) / 20)),
        st.sampled_from(
            [(0.5, 0.5), (0.3, 0.2, 0.4), (0.3, np.nan, 0.7), (-0.1, 0.6, 0.5), "abc", 0.3]
        ),
    ),
)
def test_fuzz_paper_split(n_chunks, fractions):
    result, error = outcome(lambda: paper_split(n_chunks, fractions))
    problems = set() if is_count(n_chunks, minimum=3) else {"n_chunks"}
    parts = fractions if isinstance(fractions, tuple) else ()
    exact = [Fraction(str(f)) for f in parts if isinstance(f, float) and math.isfinite(f)]
    if len(exact) != 3 or min(exact) < 0 or sum(exact) != 1:
        problems.add("fractions")
    if not expect(error, problems):
        return
    n_train = math.floor(exact[0] * n_chunks)
    n_first_two = math.floor((exact[0] + exact[1]) * n_chunks)
    expected = (range(n_train), range(n_train, n_first_two), range(n_first_two, n_chunks))
    for part, indices in zip(result, expected):
        assert part.tolist() == list(indices)
