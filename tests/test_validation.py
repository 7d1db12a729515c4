"""The shared argument checks: messages that name the argument."""

import numpy as np
import pytest

from skvprseq import make_chunks, sequence_sweep
from skvprseq._validation import check_numeric_array


def test_masked_descriptors_are_refused():
    masked = np.ma.masked_array(np.ones((4, 3)), mask=[[0, 0, 0], [0, 1, 0], [0, 0, 0], [0] * 3])
    with pytest.raises(TypeError, match=r"query is a masked array with 1 masked value"):
        check_numeric_array(masked, "query")
    reference = np.random.default_rng(0).random((20, 3))
    chunks = make_chunks(20, size=10, step=5)
    query = np.ma.masked_invalid(np.where(np.eye(20, 3) > 0, np.nan, reference))
    with pytest.raises(TypeError, match=r"query is a masked array"):
        sequence_sweep(query, reference, np.eye(20, dtype=bool), chunks, lengths=[1])


def test_a_masked_array_without_masked_values_is_its_data():
    array = np.ma.masked_array(np.arange(6.0).reshape(2, 3))
    checked = check_numeric_array(array, "X")
    assert type(checked) is np.ndarray
    np.testing.assert_array_equal(checked, np.arange(6.0).reshape(2, 3))


def _given_bool_lengths():
    import skvprseq as sv

    recall = np.random.default_rng(0).random((20, 2))
    windows = np.random.default_rng(1).random((20, 5, 3))
    per_query = np.random.default_rng(2).random((20, 5, 2)).astype(np.float32)
    lengths = [True, 3]
    return {
        "FixedSeqLength": lambda: sv.FixedSeqLength(lengths=lengths).fit(None, recall),
        "QueryAdaptiveLength": lambda: sv.QueryAdaptiveLength(lengths=lengths).fit(
            per_query, per_query > 0.5
        ),
        "SeqLengthModulator": lambda: sv.SeqLengthModulator(lengths=lengths).fit(windows, recall),
        "required_lengths": lambda: sv.required_lengths(recall, lengths, target_recall=0.5),
        "snap_to_grid": lambda: sv.snap_to_grid([1.2], lengths),
        "sects_score": lambda: sv.sects_score(recall, [1, 3], lengths=lengths, target_recall=0.5),
        "OnlineLocalizer": lambda: sv.OnlineLocalizer(np.ones((5, 2)), length=1, lengths=lengths),
    }


@pytest.mark.parametrize("where", sorted(_given_bool_lengths()))
def test_booleans_are_no_lengths_anywhere(where):
    # numpy reads [True, 3] as the lengths [1, 3]: the entries are looked at before.
    with pytest.raises(
        TypeError, match=r"lengths must hold integers, not booleans, got \[True, 3\]"
    ):
        _given_bool_lengths()[where]()
