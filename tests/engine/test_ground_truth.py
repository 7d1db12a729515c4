import time
import warnings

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


def ambiguous(lists, n_reference):
    """The documented rule: equal-length ordered entries of 2 numbers, or of n_reference 0/1s."""
    widths = {len(refs) for refs in lists}
    if len(widths) != 1:
        return False
    width = widths.pop()
    return width == 2 or (width == n_reference and all(set(refs) <= {0, 1} for refs in lists))


@pytest.mark.filterwarnings("ignore:ground_truth names a correct reference:UserWarning")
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
    per_query = np.empty(n_query, dtype=object)
    per_query[:] = [sorted(refs) for refs in sets]
    forms = [
        expected,
        sp.csr_matrix(expected),
        sp.coo_array(expected.astype(np.float64)),
        [set(refs) for refs in sets],
        per_query,
        pairs,
        rows[::-1],  # the object form is keyed by its query column, not its row order
    ]
    ordered = [
        [sorted(refs) for refs in sets],
        [tuple(sorted(refs)) for refs in sets],
        [np.array(sorted(refs), dtype=np.int32) for refs in sets],
    ]
    if ambiguous(ordered[0], n_reference):
        for form in ordered:
            with pytest.raises(ValueError, match="ground_truth is ambiguous"):
                as_ground_truth(form, n_query, n_reference)
    else:
        forms += ordered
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


# What scikit-learn's validate_params says of a ground truth that is not even array-like
# (older versions of scikit-learn say "a sparse matrix").
GT_FORM = (
    r"The 'gt' parameter of as_ground_truth must be an array-like or a sparse "
    r"(array or )?matrix\."
)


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
        ({0, 1}, "ground_truth must be a matrix, a sequence of per-query reference lists"),
        ("pairs.npy", GT_FORM),
        (3, GT_FORM),
    ],
)
def test_bad_ground_truth(form, message):
    with pytest.raises((ValueError, TypeError), match=message):
        as_ground_truth(form, 4, 3)


def test_bad_sizes():
    count = r"The '{}' parameter of as_ground_truth must be an int in the range \[1, inf\)\."
    with pytest.raises(ValueError, match=count.format("n_query") + " Got 0 instead"):
        as_ground_truth([], 0, 3)
    with pytest.raises(TypeError, match=count.format("n_reference") + " Got 2.0 instead"):
        as_ground_truth([[0]], 1, 2.0)
    with pytest.raises(TypeError, match=count.format("n_reference") + " Got True instead"):
        as_ground_truth([[0]], 1, True)


@pytest.mark.filterwarnings("ignore:tolerance=.* reaches past both traverses:UserWarning")
@given(st.integers(1, 40), st.integers(1, 40), st.integers(0, 6))
def test_tolerance_matches_definition(oracle, n_query, n_reference, tolerance):
    matrix = ground_truth_from_tolerance(n_query, n_reference, tolerance=tolerance)
    check_csr(matrix, (n_query, n_reference))
    expected = oracle.tolerance_band(n_query, n_reference, tolerance)
    np.testing.assert_array_equal(matrix.toarray(), expected)


def test_tolerance_defaults_to_square():
    assert ground_truth_from_tolerance(5).shape == (5, 5)
    tolerance = (
        r"The 'tolerance' parameter of ground_truth_from_tolerance must be an int in the range "
        r"\[0, inf\)\. Got {} instead"
    )
    with pytest.raises(ValueError, match=tolerance.format("-1")):
        ground_truth_from_tolerance(5, tolerance=-1)
    with pytest.raises(TypeError, match=tolerance.format("1.5")):
        ground_truth_from_tolerance(5, tolerance=1.5)


@pytest.mark.filterwarnings("ignore:radius=.* reaches every reference position:UserWarning")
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


def test_a_radius_that_reaches_every_reference_warns_as_a_tolerance_does():
    xy = np.c_[np.arange(600.0), np.zeros(600)]
    with pytest.warns(UserWarning) as record:
        matrix = ground_truth_from_positions(xy, xy, radius=1e5)
    (warning,) = record
    assert str(warning.message) == (
        "radius=100000 reaches every reference position from every query position (600 query "
        "and 600 reference frames): every reference is a correct match for every query"
    )
    assert warning.filename == __file__
    assert matrix.nnz == 600 * 600
    # The farthest pair, 599 apart: a radius just short of it leaves that pair out, silently.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ground_truth_from_positions(xy, xy, radius=598.9).nnz == 600 * 600 - 2
        ground_truth_from_positions(xy[:1], xy[:1], radius=1e5)  # one pair: nothing to say
    with pytest.warns(UserWarning, match="every reference is a correct match"):
        ground_truth_from_positions(xy, xy, radius=599.0)


def test_positions_utm_scale():
    # UTM coordinates are large: distances must not lose metres to rounding.
    easting = 500_000.0 + np.arange(0, 100, 1.0)
    xy = np.c_[easting, np.full(100, 6_000_000.0)]
    matrix = ground_truth_from_positions(xy, xy + np.array([0.4, 0.0]), radius=1.0)
    # Query i is 0.4 m from reference i and 0.6 m from reference i - 1.
    assert matrix.sum(axis=1).tolist() == [1] + [2] * 99


POSITIVE_RADIUS = (
    r"The 'radius' parameter of ground_truth_from_positions must be a finite float in the range "
    r"\(0\.0, inf\)\."
)


@pytest.mark.parametrize(
    "query_xy, reference_xy, radius, error, message",
    [
        (np.zeros((3, 2)), np.zeros((3, 3)), 1.0, ValueError, "same number of coordinates"),
        (np.zeros(3), np.zeros((3, 2)), 1.0, ValueError, "query_xy must be a 2-D array"),
        (np.full((3, 2), np.nan), np.zeros((3, 2)), 1.0, ValueError, "query_xy must be finite"),
        (np.zeros((3, 2)), np.zeros((3, 2)), 0.0, ValueError, POSITIVE_RADIUS),
        (np.zeros((3, 2)), np.zeros((3, 2)), np.inf, ValueError, POSITIVE_RADIUS),
        (np.zeros((3, 2)), np.array([["a", "b"]]), 1.0, TypeError, "reference_xy must hold real"),
    ],
)
def test_bad_positions(query_xy, reference_xy, radius, error, message):
    with pytest.raises(error, match=message):
        ground_truth_from_positions(query_xy, reference_xy, radius=radius)


# Ambiguous lists, raw errors, unbounded tolerance, queries without a match.


@pytest.mark.parametrize(
    "form, n_reference, other",
    [
        (np.eye(4, dtype=int).tolist(), 4, "the 0/1 rows of a matrix"),
        ([[0, 1], [1, 2], [2, 3], [3, 0]], 4, r"\(query, reference\) pairs"),
        ([(0, 1), (1, 2), (2, 3), (3, 0)], 4, r"\(query, reference\) pairs"),
        ([np.array([0, 0, 1])] * 4, 3, "the 0/1 rows of a matrix"),
        ([[0], [0], [0], [0]], 1, "the 0/1 rows of a matrix"),
    ],
)
def test_ambiguous_lists_are_refused_naming_the_explicit_forms(form, n_reference, other):
    with pytest.raises(ValueError, match=f"ambiguous: .* also as {other}") as info:
        as_ground_truth(form, 4, n_reference)
    for alternative in ("pairs as an integer array", "a boolean matrix", "per-query lists"):
        assert alternative in str(info.value)


def test_the_explicit_forms_of_an_ambiguous_list_are_read_as_they_say(oracle):
    rows = np.eye(4, dtype=int).tolist()
    np.testing.assert_array_equal(
        as_ground_truth(np.asarray(rows, dtype=bool), 4, 4).toarray(), np.eye(4, dtype=bool)
    )
    pairs = [[0, 1], [1, 2], [2, 3], [3, 0]]
    np.testing.assert_array_equal(
        as_ground_truth(np.asarray(pairs), 4, 4).toarray(),
        oracle.dense_ground_truth(pairs, 4, 4),
    )
    sets = as_ground_truth([set(refs) for refs in pairs], 4, 4).toarray()
    np.testing.assert_array_equal(
        sets,
        oracle.dense_ground_truth([(q, r) for q, refs in enumerate(pairs) for r in refs], 4, 4),
    )
    per_query = np.empty(4, dtype=object)
    per_query[:] = pairs
    np.testing.assert_array_equal(as_ground_truth(per_query, 4, 4).toarray(), sets)


def test_unambiguous_lists_still_work(oracle):
    # Ragged per-query lists of ints (Definitions: def-ground-truth), scalars and empty entries.
    lists = [[0, 1, 2], [1], [], 3, range(2, 4)]
    expected = oracle.dense_ground_truth(
        [(0, 0), (0, 1), (0, 2), (1, 1), (3, 3), (4, 2), (4, 3)], 5, 4
    )
    np.testing.assert_array_equal(as_ground_truth(lists, 5, 4).toarray(), expected)
    # Equal lengths, but 3 values per query with a 2 in them: neither pairs nor 0/1 rows.
    assert as_ground_truth([[0, 1, 2]] * 3, 3, 3).nnz == 9


@pytest.mark.parametrize(
    "form, error, message",
    [
        ([[True], [False], [True]], TypeError, "holds the boolean True, not a reference index"),
        ([True, 1, 2], TypeError, "is the boolean True"),
        ([np.array([True]), [1], [2]], TypeError, "holds booleans"),
        ([[0], None, [1]], TypeError, "entry 1 .* is None; give an empty list"),
        ([[0, [1, 2]], [1], [2]], ValueError, "entry 0 .* must be a flat list"),
        ([[0], "ab", [1]], TypeError, "entry 1 .* must be an integer or an iterable"),
        ([[0], [1.5], [1]], TypeError, "must be integer frame indices"),
        ([[0], [np.inf], [1]], TypeError, "must be integer frame indices"),
        ([[0], [object()], [1]], TypeError, "must be integer frame indices"),
        (np.array([[0.0, np.inf]]), TypeError, "reference indices must be integer frame"),
        (np.array([["a", "b"]]), TypeError, "must hold integer indices or booleans"),
        (np.empty((3, 3), dtype=object), ValueError, "an object ground_truth array must be"),
    ],
)
def test_ragged_none_and_boolean_entries_raise_named_errors(form, error, message):
    with pytest.raises(error, match=message):
        as_ground_truth(form, 3, 3)


def test_vpr_bench_rows_with_bad_entries_raise_named_errors():
    rows = np.empty((2, 2), dtype=object)
    rows[0], rows[1] = [0, [1]], [None, [0]]
    with pytest.raises(TypeError, match="row 1 must start with a query index, got None"):
        as_ground_truth(rows, 2, 2)
    rows[1] = [1, [[0, 1], [1]]]
    with pytest.raises(ValueError, match="must be a flat list of reference indices"):
        as_ground_truth(rows, 2, 2)


def test_ground_truth_naming_few_queries_warns():
    with pytest.warns(UserWarning, match="only 1 of 40 queries: most queries have none"):
        as_ground_truth(np.array([[0, 3]]), 40, 40)
    rows = np.empty((1, 2), dtype=object)
    rows[0] = [0, [1, 2]]
    with pytest.warns(UserWarning, match="only 1 of 40 queries"):
        as_ground_truth(rows, 40, 40)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        as_ground_truth(np.c_[np.arange(20), np.arange(20)], 40, 40)  # half: no warning
        ground_truth_from_tolerance(40)


def test_a_huge_tolerance_is_cheap_and_warns(oracle):
    with pytest.warns(UserWarning, match="tolerance=300000 reaches past both traverses"):
        start = time.perf_counter()
        matrix = ground_truth_from_tolerance(200, tolerance=300_000)
        elapsed = time.perf_counter() - start
    assert elapsed < 0.5  # 8 s and 3 GB before the fix
    assert matrix.nnz == 200 * 200
    with pytest.warns(UserWarning, match="reaches past both traverses"):
        ragged = ground_truth_from_tolerance(7, 30, tolerance=30)
    np.testing.assert_array_equal(ragged.toarray(), oracle.tolerance_band(7, 30, 30))


@pytest.mark.parametrize(
    "query_xy, reference_xy",
    [(np.zeros((0, 2)), np.zeros((3, 2))), (np.zeros((3, 2)), np.zeros((0, 2)))],
)
def test_positions_without_rows_raise_a_named_error(query_xy, reference_xy):
    name = "query_xy" if len(query_xy) == 0 else "reference_xy"
    with pytest.raises(ValueError, match=f"{name} must hold at least one position"):
        ground_truth_from_positions(query_xy, reference_xy, radius=1.0)


# Forms read by type, never by iterating whatever has a length.


def test_a_dict_is_refused_not_read_as_its_keys():
    with pytest.raises(TypeError, match=r"ground_truth is a dict"):
        as_ground_truth({0: [0], 1: [1], 2: [2]}, 3, 3)


def test_a_dataframe_is_refused_not_read_as_its_column_labels():
    pandas = pytest.importorskip("pandas")
    frame = pandas.DataFrame({"query": np.arange(120), "reference": np.arange(120)})
    with pytest.raises(TypeError, match=r"ground_truth is a DataFrame"):
        as_ground_truth(frame, 120, 120)
    # What the message suggests reads the pairs.
    assert as_ground_truth(frame[["query", "reference"]].to_numpy(), 120, 120).nnz == 120


def test_warnings_point_at_the_callers_line():
    # Through validate_params's wrapper: the warning names this file, not scikit-learn's.
    with pytest.warns(UserWarning, match="only 1 of 40 queries") as record:
        as_ground_truth(np.array([[0, 3]]), 40, 40)
    with pytest.warns(UserWarning, match="reaches past both traverses") as more:
        ground_truth_from_tolerance(7, tolerance=30)
    assert [warning.filename for warning in [*record, *more]] == [__file__, __file__]
