"""The shared parameter constraints: scikit-learn's intervals without bools and infinities."""

import numpy as np
import pytest

from skvprseq._compat import InvalidParameterError, validate_params
from skvprseq._constraints import (
    FRACTION,
    HOLDOUT_FRACTION,
    LENGTHS,
    N_JOBS,
    NON_NEGATIVE_INT,
    NON_NEGATIVE_REAL,
    POSITIVE_INT,
    POSITIVE_REAL,
)


def _satisfied(constraints, value):
    # What validate_params does: the value is valid if one of the constraints takes it.
    @validate_params({"value": list(constraints)}, prefer_skip_nested_validation=True)
    def take(value):
        return True

    try:
        return take(value)
    except InvalidParameterError:
        return False


@pytest.mark.parametrize(
    ("constraints", "valid", "invalid"),
    [
        (
            [POSITIVE_INT],
            [1, np.int64(7), np.uint8(1), 10**400],
            [0, -1, True, np.True_, 1.0, 2.5, "1", None],
        ),
        ([NON_NEGATIVE_INT], [0, np.int32(0), 3], [-1, False, 0.0]),
        (
            [POSITIVE_REAL],
            [1e-300, 1, np.float32(2.5), 10**400],
            [0, 0.0, -1e-300, np.inf, np.float32(np.inf), np.nan, True, "1.0"],
        ),
        ([NON_NEGATIVE_REAL], [0, 0.0, 1e300], [-1e-300, np.inf, np.nan, False]),
        ([FRACTION], [1, 1.0, 1e-12, np.float64(0.5)], [0, 0.0, 1.0 + 1e-12, np.nan, True]),
        ([HOLDOUT_FRACTION], [0, 0.0, 0.999], [1, 1.0, -1e-12, np.nan, False]),
        (N_JOBS, [None, 1, 8, -1, -2], [0, True, -1.5, 1.0]),
        (LENGTHS, [[1, 3, 5], np.arange(1, 4), (2,), 5], [0, True, "135", None, 1.5]),
    ],
)
def test_valid_and_invalid_values(constraints, valid, invalid):
    assert [value for value in valid if not _satisfied(constraints, value)] == []
    assert [value for value in invalid if _satisfied(constraints, value)] == []


def test_messages_are_scikit_learns():
    for constraint, expected in [
        (POSITIVE_INT, "an int in the range [1, inf)"),
        (NON_NEGATIVE_INT, "an int in the range [0, inf)"),
        (POSITIVE_REAL, "a finite float in the range (0.0, inf)"),
        (FRACTION, "a float in the range (0.0, 1.0]"),
        (HOLDOUT_FRACTION, "a float in the range [0.0, 1.0)"),
    ]:
        assert str(constraint) == expected
