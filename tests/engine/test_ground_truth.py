import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given
from hypothesis import strategies as st

from skvprseq import as_ground_truth, ground_truth_from_positions, ground_truth_from_tolerance


def check_csr(matrix, shape):
    assert isinstance(matrix, sp.csr_array)
    assert matrix.dtype == bool
    assert matrix.shape == shape


@st.composite
def ground_truth_sets(draw):
    n_query = draw(st.integers(1, 12))
    n_reference = draw(st.integers(1, 12))
    sets = [
        draw(st.sets(st.integers(0, n_reference - 1), max_size=n_reference)) for _ in range(n_query)
    ]
    return sets, n_reference


@given(ground_truth_sets())
def test_every_form_gives_the_same_matrix(oracle, case):
    sets, n_reference = case
    n_query = len(sets)
    pairs = np.array([(q, r) for q, refs in enumerate(sets) for r in refs], dtype=np.int64)
    pairs = pairs.reshape(-1, 2)
    expected = oracle.dense_ground_truth(pairs, n_query, n_reference)
    rows = np.empty((n_query, 2), dtype=object)
    for q, refs in enumerate(sets):
        rows[q, 0], rows[q, 1] = q, sorted(refs)
    forms = [
        expected,
        sp.csr_matrix(expected),
        sp.coo_array(expected.astype(np.float64)),
        [sorted(refs) for refs in sets],
        [set(refs) for refs in sets],
        [np.array(sorted(refs), dtype=np.int32) for refs in sets],
        pairs,
        rows[::-1],  # the object form is keyed by its query column, not its row order
    ]
    for form in forms:
        matrix = as_ground_truth(form, n_query, n_reference)
        check_csr(matrix, (n_query, n_reference))
        np.testing.assert_array_equal(matrix.toarray(), expected)


def test_object_rows_with_scalar_references_and_repeated_queries():
    rows = np.empty((3, 2), dtype=object)
    rows[0] = [0, 2]
    rows[1] = [1, [0, 1]]
    rows[2] = [1, np.array([3])]
    matrix = as_ground_truth(rows, 2, 4)
    np.testing.assert_array_equal(
        matrix.toarray(), [[False, False, True, False], [True, True, False, True]]
    )


def test_input_is_not_modified():
    dense = np.eye(4, dtype=bool)
    sparse = sp.csr_array(dense)
    matrix = as_ground_truth(sparse, 4, 4)
    matrix.data[:] = False
    assert sparse.toarray().trace() == 4
    as_ground_truth(dense, 4, 4)
    assert dense.trace() == 4


@pytest.mark.parametrize(
    "form, message",
    [
        (np.eye(3, dtype=bool), r"shape \(n_query, n_reference\) = \(4, 3\)"),
        (np.array([[0, 5]]), r"reference indices must lie in \[0, 3\)"),
        (np.array([[-1, 0]]), r"query indices must lie in \[0, 4\)"),
        (np.array([[0.5, 1.0]]), "must be integer frame indices"),
        ([[0], [1]], "one entry per query: expected 4, got 2"),
        ([[0], [1], [7], []], r"reference indices must lie in \[0, 3\)"),
        (np.eye(4, 3), "a matrix must have dtype bool"),
        ("pairs.npy", "ground_truth must be a matrix"),
        (3, "ground_truth must be a matrix"),
    ],
)
def test_bad_ground_truth(form, message):
    with pytest.raises((ValueError, TypeError), match=message):
        as_ground_truth(form, 4, 3)


def test_bad_sizes():
    with pytest.raises(ValueError, match="n_query must be >= 1"):
        as_ground_truth([], 0, 3)
    with pytest.raises(TypeError, match="n_reference must be an integer"):
        as_ground_truth([[0]], 1, 2.0)


@given(st.integers(1, 40), st.integers(1, 40), st.integers(0, 6))
def test_tolerance_matches_definition(oracle, n_query, n_reference, tolerance):
    matrix = ground_truth_from_tolerance(n_query, n_reference, tolerance=tolerance)
    check_csr(matrix, (n_query, n_reference))
    expected = oracle.tolerance_band(n_query, n_reference, tolerance)
    np.testing.assert_array_equal(matrix.toarray(), expected)


def test_tolerance_defaults_to_square():
    assert ground_truth_from_tolerance(5).shape == (5, 5)
    with pytest.raises(ValueError, match="tolerance must be >= 0"):
        ground_truth_from_tolerance(5, tolerance=-1)
    with pytest.raises(TypeError, match="tolerance must be an integer"):
        ground_truth_from_tolerance(5, tolerance=1.5)


@given(
    st.integers(1, 25),
    st.integers(1, 25),
    st.floats(0.05, 3.0),
    st.integers(0, 2**31 - 1),
)
def test_positions_match_definition(oracle, n_query, n_reference, radius, seed):
    rng = np.random.default_rng(seed)
    query_xy = rng.uniform(0, 5, size=(n_query, 2))
    reference_xy = rng.uniform(0, 5, size=(n_reference, 2))
    matrix = ground_truth_from_positions(query_xy, reference_xy, radius=radius)
    check_csr(matrix, (n_query, n_reference))
    expected = oracle.within_radius(query_xy, reference_xy, radius)
    np.testing.assert_array_equal(matrix.toarray(), expected)


def test_positions_utm_scale():
    # UTM coordinates are large: distances must not lose metres to rounding.
    easting = 500_000.0 + np.arange(0, 100, 1.0)
    xy = np.c_[easting, np.full(100, 6_000_000.0)]
    matrix = ground_truth_from_positions(xy, xy + np.array([0.4, 0.0]), radius=1.0)
    # Query i is 0.4 m from reference i and 0.6 m from reference i - 1.
    assert matrix.sum(axis=1).tolist() == [1] + [2] * 99


@pytest.mark.parametrize(
    "query_xy, reference_xy, radius, error, message",
    [
        (np.zeros((3, 2)), np.zeros((3, 3)), 1.0, ValueError, "same number of coordinates"),
        (np.zeros(3), np.zeros((3, 2)), 1.0, ValueError, "query_xy must be a 2-D array"),
        (np.full((3, 2), np.nan), np.zeros((3, 2)), 1.0, ValueError, "query_xy must be finite"),
        (np.zeros((3, 2)), np.zeros((3, 2)), 0.0, ValueError, r"radius must be in \(0, inf\]"),
        (np.zeros((3, 2)), np.array([["a", "b"]]), 1.0, TypeError, "reference_xy must hold real"),
    ],
)
def test_bad_positions(query_xy, reference_xy, radius, error, message):
    with pytest.raises(error, match=message):
        ground_truth_from_positions(query_xy, reference_xy, radius=radius)
