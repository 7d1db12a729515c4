"""The coverage promise's lower bound, against a plain block-bootstrap loop."""

import math
from itertools import pairwise

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from skvprseq.model._coverage import choose_setting, coverage_bound, stretch_edges, worst_stretch


def plain_block_bootstrap_bound(met, block_size, confidence_level, n_bootstrap, seed):
    """The definition: replicates strung together from blocks of consecutive chunks."""
    n_chunks = len(met)
    if n_chunks < 2 * block_size:
        return 0.0
    n_blocks = math.ceil(n_chunks / block_size)
    starts = np.random.default_rng(seed).integers(
        0, n_chunks - block_size + 1, size=(n_bootstrap, n_blocks)
    )
    means = []
    for replicate in starts:
        sample = []
        for start in replicate:
            sample.extend(bool(value) for value in met[start : start + block_size])
        means.append(sum(sample[:n_chunks]) / n_chunks)
    return 100.0 * float(np.quantile(means, 1.0 - confidence_level))


@settings(max_examples=40, deadline=None)
@given(
    met=arrays(bool, st.tuples(st.integers(1, 3), st.integers(1, 60))),
    block_size=st.integers(1, 12),
    confidence_level=st.floats(0.5, 0.99),
    seed=st.integers(0, 5),
)
def test_the_bound_is_the_plain_block_bootstrap(met, block_size, confidence_level, seed):
    bound = coverage_bound(
        met, block_size=block_size, confidence_level=confidence_level, n_bootstrap=200, seed=seed
    )
    expected = [
        plain_block_bootstrap_bound(row, block_size, confidence_level, 200, seed) for row in met
    ]
    np.testing.assert_allclose(bound, expected, atol=1e-9)


def test_overlap_widens_the_bound():
    # 12 windows, 9 of which meet the target, each seen by 15 overlapping chunks.
    met = np.repeat(np.array([1, 1, 0, 1, 1, 1, 0, 1, 1, 1, 1, 0], dtype=bool), 15)
    assert coverage_bound(met, block_size=1, confidence_level=None) == 75.0
    independent = coverage_bound(met, block_size=1, confidence_level=0.9)
    overlapping = coverage_bound(met, block_size=15, confidence_level=0.9)
    # Taken as 180 independent chunks, the bound is near the normal one,
    # 75 - 1.28 * sqrt(p q / n); resampling windows widens it towards 12 windows' width.
    assert independent == pytest.approx(75 - 128.16 * math.sqrt(0.75 * 0.25 / 180), abs=1.0)
    assert overlapping < independent - 5


def test_too_few_windows_promise_nothing():
    met = np.ones(29, dtype=bool)
    assert coverage_bound(met, block_size=15, confidence_level=0.9) == 0.0
    assert coverage_bound(np.ones(30, bool), block_size=15, confidence_level=0.9) == 100.0


def plain_worst_stretch(met, block_size):
    """Up to 4 stretches of at least two blocks each, the worst Sects %; NaN for a single
    stretch, which compared with itself checks nothing."""
    n_chunks = len(met)
    count = max(1, min(4, n_chunks // (2 * block_size)))
    if count == 1:
        return math.nan
    edges = [round(n_chunks * k / count) for k in range(count + 1)]
    return min(100.0 * sum(met[a:b]) / (b - a) for a, b in pairwise(edges))


@given(
    met=arrays(bool, st.tuples(st.integers(1, 3), st.integers(1, 80))),
    block_size=st.integers(1, 12),
)
def test_the_worst_stretch_is_the_plain_minimum(met, block_size):
    expected = [plain_worst_stretch(row.tolist(), block_size) for row in met]
    np.testing.assert_allclose(worst_stretch(met, block_size), expected)
    assert stretch_edges(171, 15).tolist() == [0, 43, 86, 128, 171]


def test_the_choice_is_the_cheapest_supported_else_the_safest():
    # Three settings of costs 1, 3, 5 over 80 chunks: the cheapest meets the target in 75 %,
    # the others in 97.5 % and 100 %.
    met = np.ones((3, 80), dtype=bool)
    met[0, ::4] = False
    met[1, ::40] = False
    cost = np.repeat([[1.0], [3.0], [5.0]], 80, axis=1)
    best, supported, criterion = choose_setting(met, cost, 0.8, block_size=1, confidence_level=None)
    assert (best, supported) == (1, True)
    np.testing.assert_allclose(criterion, [75, 97.5, 100])
    best, supported, _ = choose_setting(met, cost, 0.8, block_size=1, confidence_level=0.9)
    assert (best, supported) == (1, True)
    # A harder last stretch: setting 1 meets the target on 92.5 % of the chunks but on 80 %
    # of the last quarter only; asked 0.85, the bound alone would take it, the worst stretch
    # not.
    harder = met.copy()
    harder[1, 70:74] = False
    best, supported, criterion = choose_setting(
        harder, cost, 0.85, block_size=1, confidence_level=0.9
    )
    assert (best, supported) == (2, True)
    assert coverage_bound(harder[1], block_size=1, confidence_level=0.9) >= 85
    assert criterion[1] == pytest.approx(80.0)
    # On too few windows every bound is 0: the safest is then the highest Sects %.
    best, supported, criterion = choose_setting(met, cost, 0.8, block_size=41, confidence_level=0.9)
    assert (best, supported) == (2, False)
    np.testing.assert_array_equal(criterion, [0, 0, 0])
