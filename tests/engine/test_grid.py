from fractions import Fraction

import numpy as np
import pytest
from fuzzing import FUZZ, GRIDS, TARGETS, expect, is_target, laid_out, outcome, recall_tables
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import array_shapes, arrays

from skvprseq import required_lengths, snap_to_grid
from skvprseq.engine._grid import grid_columns
from skvprseq.engine._grid_rules import (
    curve_at,
    margin_above_curve,
    offset_trade_off,
    operating_curve,
    sects_percent,
)


@st.composite
def grids(draw, max_size=8):
    """A strictly increasing grid of positive lengths."""
    return sorted(draw(st.sets(st.integers(1, 60), min_size=1, max_size=max_size)))


@st.composite
def tables_and_predictions(draw):
    """A recall table on a grid, a grid length per chunk and a target."""
    lengths = draw(grids())
    n_chunks = draw(st.integers(1, 30))
    Y = draw(arrays(np.float64, (n_chunks, len(lengths)), elements=st.floats(0, 1)))
    predicted = draw(st.lists(st.sampled_from(lengths), min_size=n_chunks, max_size=n_chunks))
    return Y, predicted, lengths, draw(st.floats(0.01, 1.0))


# Required lengths


@given(
    recall=st.lists(
        st.lists(st.sampled_from([0.0, 0.2, 0.4, 0.5, 0.6, 0.8, 1.0]), min_size=4, max_size=4),
        min_size=1,
        max_size=20,
    ),
    target=st.sampled_from([0.1, 0.5, 0.55, 0.8, 1.0]),
)
def test_required_lengths_rule(oracle, recall, target):
    lengths = [1, 3, 7, 21]
    assert (
        required_lengths(recall, lengths, target_recall=target).tolist()
        == oracle.required_lengths(recall, lengths, target).tolist()
    )


TARGET_RECALL = (
    r"The 'target_recall' parameter of required_lengths must be a float in the range "
    r"\(0\.0, 1\.0\]\. "
)


@pytest.mark.parametrize(
    "kwargs, error, message",
    [
        (dict(target_recall=0), ValueError, TARGET_RECALL + "Got 0 instead"),
        (dict(target_recall=1.5), ValueError, TARGET_RECALL + "Got 1.5 instead"),
        (dict(target_recall="0.5"), TypeError, TARGET_RECALL + "Got '0.5' instead"),
        (dict(target_recall=np.nan), ValueError, TARGET_RECALL + "Got nan instead"),
        (dict(target_recall=0.5, lengths=[1, 3]), ValueError, r"shape \(n_chunks, 2\)"),
        (dict(target_recall=0.5, lengths=[3, 1, 5]), ValueError, "strictly increasing"),
        (dict(target_recall=0.5, recall=[[0.1, 1.2, 0.3]]), ValueError, r"values in \[0, 1\]"),
        (dict(target_recall=0.5, recall=[[0.1, np.nan, 0.3]]), ValueError, "must be finite"),
    ],
)
def test_required_lengths_bad_input(kwargs, error, message):
    arguments = dict(recall=[[0.1, 0.6, 0.9]], lengths=[1, 3, 5]) | kwargs
    with pytest.raises(error, match=message):
        required_lengths(
            arguments["recall"], arguments["lengths"], target_recall=arguments["target_recall"]
        )


# Snapping to the grid


@given(raw=st.lists(st.floats(-5, 30, allow_nan=False), min_size=1, max_size=30))
def test_snap_to_grid_is_the_nearest_length_ties_to_the_longer(oracle, paper_lengths, raw):
    np.testing.assert_array_equal(snap_to_grid(raw, paper_lengths), oracle.snap(raw, paper_lengths))


def test_snap_to_grid_numbers_and_bad_input(paper_lengths):
    assert snap_to_grid([2.0, 4.0, 3.99, 6.0, 0.0, 99.0], paper_lengths).tolist() == [
        3,
        5,
        3,
        7,
        1,
        21,
    ]
    assert snap_to_grid(np.array([[2.5]]), [1, 2, 4]).tolist() == [2]
    assert snap_to_grid([7.3], [5]).tolist() == [5]
    with pytest.raises(ValueError, match="must be finite"):
        snap_to_grid([np.nan], paper_lengths)
    with pytest.raises(ValueError, match="must be 1-D"):
        snap_to_grid(np.zeros((2, 2)), paper_lengths)


# Columns of grid lengths


@given(data=st.data())
def test_grid_columns_are_the_positions_on_the_grid(data):
    lengths = data.draw(grids())
    values = data.draw(st.lists(st.sampled_from(lengths), max_size=20))
    as_float = data.draw(st.booleans())
    columns = grid_columns(np.array(values, dtype=float if as_float else int), np.array(lengths))
    assert columns.tolist() == [lengths.index(value) for value in values]


def test_grid_columns_name_the_values_off_the_grid():
    lengths = np.array([1, 3, 5, 7, 9, 11, 13])
    with pytest.raises(
        ValueError,
        match=r"^predicted_lengths must be lengths of the grid \[1, 3, 5, 7, 9, 11, 13\]",
    ):
        grid_columns([1, 2], lengths)
    # The distinct offending values, sorted, the first five of them.
    with pytest.raises(ValueError, match=r"^Y_len must be .*, got \[0, 2, 4, 6, 8\]$"):
        grid_columns([3, 10, 8, 6, 4, 2, 0, 2, 5], lengths, name="Y_len")
    with pytest.raises(ValueError, match=r"got \[3.5, 30.0\]$"):
        grid_columns([3.5, 30.0, 3.0], lengths)
    with pytest.raises(TypeError, match=r"predicted_lengths must hold numbers, got .* dtype <U1"):
        grid_columns(["a"], lengths)


# Sects % and the operating curve


@given(case=tables_and_predictions())
def test_sects_is_the_percentage_of_chunks_meeting_the_target(oracle, case):
    Y, predicted, lengths, target = case
    columns = [lengths.index(length) for length in predicted]
    assert sects_percent(Y, np.array(columns), target) == pytest.approx(
        oracle.sects(Y, predicted, lengths, target), abs=1e-12
    )


@given(case=tables_and_predictions())
def test_operating_curve_is_the_sects_of_each_fixed_length(oracle, case):
    Y, _, lengths, target = case
    np.testing.assert_allclose(
        operating_curve(Y, target), oracle.operating_curve(Y, lengths, target), rtol=0, atol=1e-12
    )


@given(data=st.data())
def test_curve_at_interpolates_the_envelope_linearly_and_is_flat_beyond_the_grid(oracle, data):
    lengths = data.draw(grids())
    curve = data.draw(st.lists(st.floats(0, 100), min_size=len(lengths), max_size=len(lengths)))
    length = data.draw(st.one_of(st.sampled_from(lengths), st.floats(0, 70)))
    assert curve_at(np.array(curve), np.array(lengths), length) == pytest.approx(
        oracle.envelope_at(curve, lengths, length), abs=1e-9
    )


@given(case=tables_and_predictions(), at=st.lists(st.floats(0, 70), min_size=1, max_size=5))
def test_margin_is_sects_minus_the_envelope_of_the_curve_at_a_length(oracle, case, at):
    Y, _, lengths, target = case
    curve = oracle.operating_curve(Y, lengths, target)
    sects = np.linspace(0, 100, len(at))
    expected = [s - oracle.envelope_at(curve, lengths, length) for s, length in zip(sects, at)]
    np.testing.assert_allclose(
        margin_above_curve(sects, curve, lengths, at), expected, rtol=0, atol=1e-9
    )
    scalar = margin_above_curve(50.0, curve, lengths, at[0])
    assert isinstance(scalar, float)
    assert scalar == pytest.approx(50.0 - oracle.envelope_at(curve, lengths, at[0]), abs=1e-9)


def test_a_margin_is_taken_against_the_best_fixed_length_no_longer(oracle):
    # A walk's curve is not monotone: 88.6 % at 13, 77.3 % at 15, 90.9 % at 19. A rule at
    # median 15 scoring 80 % lies below what 13 frames already gave.
    lengths = [1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21]
    curve = [20.0, 40.0, 55.0, 70.0, 80.0, 85.0, 88.6, 77.3, 84.0, 90.9, 90.0]
    assert oracle.envelope(curve)[6:] == [88.6, 88.6, 88.6, 90.9, 90.9]
    for length, expected in [(15, 88.6), (16, 88.6), (18, 88.6 + 0.5 * (90.9 - 88.6)), (21, 90.9)]:
        assert margin_above_curve(80.0, curve, lengths, length) == pytest.approx(
            80.0 - expected, abs=1e-9
        )
        assert margin_above_curve(80.0, curve, lengths, length) == pytest.approx(
            80.0 - oracle.envelope_at(curve, lengths, length), abs=1e-9
        )
    # Against the plain curve the rule would look 2.7 points above it at 15.
    assert 80.0 - oracle.curve_at(curve, lengths, 15) == pytest.approx(2.7)
    assert margin_above_curve(80.0, curve, lengths, 15) < 0


@given(case=tables_and_predictions())
def test_offset_trade_off_shifts_every_chunk_by_each_offset(oracle, case):
    Y, predicted, lengths, target = case
    columns = np.searchsorted(lengths, predicted)
    offsets, sects, median, mean = offset_trade_off(
        np.asarray(Y), columns, np.asarray(lengths), target
    )
    n = len(lengths)
    assert offsets.tolist() == list(range(-(n - 1), n))
    for k, offset in enumerate(range(-(n - 1), n)):
        shifted = [lengths[min(max(column + offset, 0), n - 1)] for column in columns]
        assert sects[k] == pytest.approx(oracle.sects(Y, shifted, lengths, target), abs=1e-12)
        assert median[k] == np.median(shifted)
        assert mean[k] == pytest.approx(sum(shifted) / len(shifted))


def test_curve_at_numbers():
    curve, lengths = np.array([10.0, 40.0, 50.0]), np.array([1, 3, 7])
    assert [curve_at(curve, lengths, x) for x in (0.5, 1, 2, 3, 5, 7, 9)] == [
        10.0,
        10.0,
        25.0,
        40.0,
        45.0,
        50.0,
        50.0,
    ]


# Named errors for odd raw lengths and grids; plain numbers in messages.


@pytest.mark.parametrize(
    "raw, error, message",
    [
        (["a"], TypeError, "raw_lengths must hold numbers"),
        ([[1.0, 2.0], [3.0]], ValueError, "raw_lengths must be a 1-D array of numbers"),
        ([None], TypeError, "raw_lengths must hold numbers"),
        ([np.nan], ValueError, "raw_lengths must be finite"),
    ],
)
def test_snap_to_grid_names_raw_lengths(raw, error, message):
    with pytest.raises(error, match=message):
        snap_to_grid(raw, [1, 3])


@pytest.mark.parametrize(
    "lengths, error, message",
    [
        ([[1], [1, 2]], ValueError, r"lengths must be a non-empty 1-D sequence of integers"),
        ([np.float64(1.5), np.float64(2.0)], TypeError, r"must hold integers, got \[1.5, 2.0\]"),
        # A boolean among integers is not a length, though numpy makes it 1.
        ([True, 3], TypeError, r"must hold integers, not booleans, got \[True, 3\]"),
        ([np.True_, np.int64(5)], TypeError, r"not booleans, got \[True, 5\]"),
        (np.array([True, False]), TypeError, r"not booleans, got \[True, False\]"),
        # Integral floats past int64 would convert to garbage.
        ([1.0, 1e300], ValueError, r"lengths must be below 2\*\*62, got \[1.0, 1e\+300\]"),
    ],
)
def test_bad_grids_are_named_with_plain_numbers(lengths, error, message):
    with pytest.raises(error, match=message) as info:
        snap_to_grid([1.0], lengths)
    assert "np.float64" not in str(info.value)


def test_recall_table_messages_print_plain_lengths():
    with pytest.raises(ValueError, match=r"the lengths \[1, 3, 5, 7\], got shape") as info:
        required_lengths(np.zeros((2, 3)), np.array([1, 3, 5, 7]), target_recall=0.5)
    assert "np.int64" not in str(info.value)


# Fuzzing: any dtype, shape, layout or value; the plain rule or a named error.


@FUZZ
@given(data=st.data(), lengths=GRIDS, target=TARGETS)
def test_fuzz_required_lengths(oracle, data, lengths, target):
    recall, bad = data.draw(recall_tables(len(lengths)))
    result, error = outcome(lambda: required_lengths(recall, lengths, target_recall=target))
    problems = {"recall"} if bad else set()
    if not is_target(target):
        problems.add("target_recall")
    if not expect(error, problems):
        return
    expected = oracle.required_lengths(recall.astype(np.float64), lengths, target)
    np.testing.assert_array_equal(result, expected)


@FUZZ
@given(
    raw=arrays(
        st.sampled_from([np.float16, np.float32, np.float64, np.int16, np.uint8, np.int64]),
        array_shapes(min_dims=0, max_dims=2, min_side=0, max_side=5),
    ).flatmap(laid_out),
    lengths=GRIDS,
)
def test_fuzz_snap_to_grid(oracle, raw, lengths):
    result, error = outcome(lambda: snap_to_grid(raw, lengths))
    flat = raw[:, 0] if raw.ndim == 2 and raw.shape[1] == 1 else raw
    valid = flat.ndim == 1 and np.isfinite(flat.astype(np.float64)).all()
    if not expect(error, () if valid else {"raw_lengths"}):
        return
    # Exact distances: a float like -1e308 is not at the same distance from every length.
    expected = oracle.snap([Fraction(float(value)) for value in flat], lengths)
    np.testing.assert_array_equal(result, expected)
