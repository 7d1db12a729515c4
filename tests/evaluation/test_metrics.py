import numpy as np
import pytest
from fuzzing import FUZZ, GRIDS, TARGETS, expect, is_target, mostly, outcome, recall_tables
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sklearn.model_selection import GridSearchCV
from sklearn.pipeline import make_pipeline

from skvprseq import (
    BlockedKFold,
    FixedSeqLength,
    SeqLengthModulator,
    SeqLengthRegressor,
    most_sects_then_shortest,
    neg_median_length_scorer,
    operating_margin_score,
    operating_margin_scorer,
    sects_score,
    sects_scorer,
)


@st.composite
def tables_and_columns(draw):
    """A recall table of 11 lengths, a column per chunk (its predicted length) and a target."""
    Y = draw(
        arrays(np.float64, st.tuples(st.integers(1, 30), st.just(11)), elements=st.floats(0, 1))
    )
    columns = draw(arrays(np.int64, Y.shape[0], elements=st.integers(0, 10)))
    return Y, columns, draw(st.floats(0.01, 1.0))


@given(case=tables_and_columns())
def test_sects_score_is_the_percentage_of_chunks_meeting_the_target(oracle, paper_lengths, case):
    Y, columns, target = case
    predicted = paper_lengths[columns]
    got = sects_score(Y, predicted, lengths=paper_lengths, target_recall=target)
    assert got == pytest.approx(oracle.sects(Y, predicted, paper_lengths, target), abs=1e-12)
    assert 0.0 <= got <= 100.0


def test_sects_score_numbers_and_float_lengths():
    Y = [[0.2, 0.6, 0.9], [0.1, 0.3, 0.4], [0.5, 0.5, 0.5], [0.0, 0.49, 1.0]]
    assert sects_score(Y, [3, 5, 1, 3], lengths=[1, 3, 5], target_recall=0.5) == 50.0
    # Float lengths on the grid are fine.
    assert sects_score(Y, [3.0, 5.0, 1.0, 5.0], lengths=[1, 3, 5], target_recall=0.5) == 75.0


@pytest.mark.parametrize(
    ("Y", "predicted", "kwargs", "error", "match"),
    [
        ([[0.5, 0.5]], [1], {}, ValueError, r"shape \(n_chunks, 3\)"),
        ([[0.5, 0.5, 1.5]], [1], {}, ValueError, r"recall values in \[0, 1\]"),
        ([[0.5, np.nan, 0.5]], [1], {}, ValueError, "must be finite"),
        ([[0.5, 0.5, 0.5]], [2], {}, ValueError, r"lengths of the grid \[1, 3, 5\], got \[2\]"),
        ([[0.5, 0.5, 0.5]], [3.5], {}, ValueError, "lengths of the grid"),
        ([[0.5, 0.5, 0.5]], [1, 3], {}, ValueError, r"shape \(1,\) \(one length per chunk of Y\)"),
        ([[0.5, 0.5, 0.5]], ["a"], {}, TypeError, "predicted_lengths must hold numbers"),
        ([[0.5, 0.5, 0.5]], [1], {"target_recall": 0.0}, ValueError, "target_recall"),
        ([[0.5, 0.5, 0.5]], [1], {"target_recall": 1.5}, ValueError, "target_recall"),
        ([[0.5, 0.5, 0.5]], [1], {"lengths": [1, 5, 3]}, ValueError, "strictly increasing"),
        ([[0.5, 0.5, 0.5]], [1], {"lengths": [0, 1, 2]}, ValueError, "positive integers"),
        (np.zeros((0, 3)), [], {}, ValueError, "at least one chunk"),
    ],
)
def test_sects_score_rejects_bad_input(Y, predicted, kwargs, error, match):
    kwargs = {"lengths": [1, 3, 5], "target_recall": 0.5, **kwargs}
    with pytest.raises(error, match=match):
        sects_score(Y, predicted, **kwargs)


def _table(n=12, seed=0):
    return np.sort(np.random.default_rng(seed).random((n, 11)), axis=1)


def test_scorers_read_settings_through_wrappers(oracle, paper_lengths):
    Y = _table()
    X = np.zeros((12, 3, 2))
    fixed = FixedSeqLength(7, target_recall=0.6).fit(X, Y)
    want = oracle.sects(Y, [7] * 12, paper_lengths, 0.6)
    assert sects_scorer(fixed, X, Y) == pytest.approx(want)
    assert neg_median_length_scorer(fixed, X, Y) == -7.0
    # A pipeline whose last step is the baseline, and a fitted search around it.
    pipeline = make_pipeline(FixedSeqLength(7, target_recall=0.6)).fit(X, Y)
    assert sects_scorer(pipeline, X, Y) == pytest.approx(want)
    search = GridSearchCV(
        FixedSeqLength(target_recall=0.6), {"length": [5, 7]}, scoring=sects_scorer, cv=2
    ).fit(X, Y)
    best = search.best_estimator_.length_
    assert sects_scorer(search, X, Y) == pytest.approx(
        oracle.sects(Y, [best] * 12, paper_lengths, 0.6)
    )


def test_scorers_reject_estimators_without_settings():
    class Plain:
        def predict(self, X):
            return np.ones(len(X))

    with pytest.raises(TypeError, match="has no target_recall and lengths"):
        sects_scorer(Plain(), np.zeros((2, 1)), np.zeros((2, 11)))


def test_scorers_reject_off_grid_predictions():
    class OffGrid(FixedSeqLength):
        def predict(self, X):
            return np.full(len(X), 4)

    Y = _table()
    model = OffGrid(target_recall=0.5).fit(np.zeros((12, 1)), Y)
    with pytest.raises(ValueError, match="lengths of the grid"):
        sects_scorer(model, np.zeros((12, 1)), Y)
    with pytest.raises(ValueError, match="lengths of the grid"):
        neg_median_length_scorer(model, np.zeros((12, 1)), Y)


def _plain_refit(sects, neg_lengths):
    best = None
    for i, (s, m) in enumerate(zip(sects, neg_lengths)):
        if np.isnan(s):
            continue
        top = np.nanmax(sects)
        if np.isclose(s, top) and (best is None or m > neg_lengths[best]):
            best = i
    return best


@given(
    sects=st.lists(
        st.sampled_from([50.0, 60.0, 60.0 + 1e-9, 70.0, np.nan]), min_size=1, max_size=8
    ),
    data=st.data(),
)
def test_refit_rule_matches_a_plain_loop(sects, data):
    neg = data.draw(
        st.lists(st.sampled_from([-3.0, -5.0, -7.0]), min_size=len(sects), max_size=len(sects))
    )
    results = {"mean_test_sects": sects, "mean_test_median_length": neg}
    if all(np.isnan(sects)):
        with pytest.raises(ValueError, match="all fits failed"):
            most_sects_then_shortest(results)
        return
    assert most_sects_then_shortest(results) == _plain_refit(sects, neg)


def test_refit_rule_ties_and_bad_input():
    tied = {"mean_test_sects": [90.0, 90.0 - 1e-12, 80.0], "mean_test_median_length": [-9, -5, -1]}
    assert most_sects_then_shortest(tied) == 1
    with pytest.raises(KeyError, match="scoring="):
        most_sects_then_shortest({"mean_test_score": [1.0]})
    with pytest.raises(ValueError, match="equal length"):
        most_sects_then_shortest({"mean_test_sects": [1.0], "mean_test_median_length": [1, 2]})


def test_scorers_in_a_search_with_a_modulator_are_consistent():
    rng = np.random.default_rng(1)
    X = rng.standard_normal((40, 3))
    Y = _table(40, seed=2)
    search = GridSearchCV(
        SeqLengthModulator(SeqLengthRegressor((8,), max_epochs=3, random_state=0)),
        {"target_recall": [0.4, 0.6]},
        scoring={"sects": sects_scorer, "median_length": neg_median_length_scorer},
        refit=most_sects_then_shortest,
        cv=BlockedKFold(2),
    ).fit(X, Y)
    assert search.best_index_ == most_sects_then_shortest(search.cv_results_)


@given(case=tables_and_columns())
def test_operating_margin_is_sects_minus_the_envelope_of_the_fixed_curve(
    oracle, paper_lengths, case
):
    Y, columns, target = case
    predicted = paper_lengths[columns]
    got = operating_margin_score(Y, predicted, lengths=paper_lengths, target_recall=target)
    assert got == pytest.approx(oracle.margin(Y, predicted, paper_lengths, target), abs=1e-9)
    # A fixed length sits on the curve, which may lie below a shorter fixed length's.
    curve = oracle.operating_curve(Y, paper_lengths, target)
    for length in (1, 11, 21):
        fixed = np.full(Y.shape[0], length)
        got = operating_margin_score(Y, fixed, lengths=paper_lengths, target_recall=target)
        at = list(paper_lengths).index(length)
        assert got == pytest.approx(curve[at] - max(curve[: at + 1]), abs=1e-9) and got <= 0


def test_operating_margin_scorer_reads_the_estimator():
    rng = np.random.default_rng(0)
    Y = rng.random((40, 3))
    X = np.zeros((40, 2))
    fixed = FixedSeqLength(3, target_recall=0.4, lengths=[1, 3, 5]).fit(X, Y)
    assert operating_margin_scorer(fixed, X, Y) == 0
    with pytest.raises(ValueError, match="predicted_lengths must be lengths of the grid"):
        operating_margin_score(Y, np.full(40, 2), lengths=[1, 3, 5], target_recall=0.4)


@st.composite
def outcomes_and_lengths(draw):
    """Per-query outcomes at 11 lengths, per-query (or per-chunk) lengths and a target."""
    shape = (draw(st.integers(1, 12)), draw(st.integers(1, 6)), 11)
    correct = draw(arrays(np.bool_, shape))
    per_query = draw(st.booleans())
    columns = draw(
        arrays(np.int64, shape[:2] if per_query else shape[:1], elements=st.integers(0, 10))
    )
    return correct, columns, draw(st.floats(0.01, 1.0))


@given(case=outcomes_and_lengths())
def test_sects_of_per_query_lengths_is_the_share_of_chunks_meeting_the_target(
    oracle, paper_lengths, case
):
    correct, columns, target = case
    predicted = paper_lengths[columns]
    chosen = (
        predicted if predicted.ndim == 2 else np.repeat(predicted[:, None], correct.shape[1], 1)
    )
    recall = oracle.per_query_recall(correct, chosen, paper_lengths)
    expected = 100.0 * sum(r >= target for r in recall) / len(recall)
    got = sects_score(correct, predicted, lengths=paper_lengths, target_recall=target)
    assert got == pytest.approx(expected, abs=1e-12)
    # The operating curve is that of the chunks' recall tables, at the median of all lengths.
    table = correct.mean(axis=1)
    curve = oracle.operating_curve(table, paper_lengths, target)
    margin = operating_margin_score(correct, predicted, lengths=paper_lengths, target_recall=target)
    at = oracle.envelope_at(curve, paper_lengths, oracle.median(chosen.ravel().tolist()))
    assert margin == pytest.approx(expected - at, abs=1e-9)


@pytest.mark.parametrize(
    ("Y", "predicted", "error", "match"),
    [
        (np.zeros((2, 3, 3)), [[1, 1, 1], [1, 1, 1]], TypeError, "boolean per-query outcomes"),
        (np.zeros((2, 3, 2), bool), [1, 1], ValueError, r"shape \(n_chunks, query_size, 3\)"),
        (np.zeros((2, 3, 3), bool), [[1, 1], [1, 1]], ValueError, r"\(2,\) or \(2, 3\)"),
    ],
)
def test_per_query_sects_rejects_bad_input(Y, predicted, error, match):
    with pytest.raises(error, match=match):
        sects_score(Y, predicted, lengths=[1, 3, 5], target_recall=0.5)


# Fuzzing: any dtype, shape, layout or value; the plain rule or a named error.


@FUZZ
@given(data=st.data(), lengths=GRIDS, target=TARGETS)
def test_fuzz_sects_score(oracle, data, lengths, target):
    Y, bad = data.draw(recall_tables(len(lengths)))
    n_chunks = Y.shape[0]
    on_grid = st.sampled_from(lengths)
    predicted = data.draw(
        mostly(
            st.lists(on_grid, min_size=n_chunks, max_size=n_chunks),
            st.one_of(
                st.lists(st.integers(0, 30), min_size=n_chunks, max_size=n_chunks),
                st.lists(on_grid, min_size=n_chunks + 1, max_size=n_chunks + 1),
            ),
        ).map(np.array)
    )
    result, error = outcome(
        lambda: sects_score(Y, predicted, lengths=lengths, target_recall=target)
    )
    problems = {"Y"} if bad or n_chunks == 0 else set()
    if not is_target(target):
        problems.add("target_recall")
    if len(predicted) != n_chunks or not np.isin(predicted, lengths).all():
        problems.add("predicted_lengths")
    if not expect(error, problems):
        return
    expected = oracle.sects(Y.astype(np.float64), predicted, lengths, target)
    assert result == pytest.approx(expected, rel=1e-12)
