"""The shared argument checks: messages that name the argument."""

import numpy as np
import pytest

from skvprseq import make_chunks, sequence_sweep
from skvprseq._validation import check_numeric_array


def test_issue18_masked_descriptors_are_refused():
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
