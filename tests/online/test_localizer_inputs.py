"""OnlineLocalizer refuses bad steps, traverses and settings, naming the argument."""

import re

import numpy as np
import pytest
from routes import walk

from skvprseq import (
    FixedSeqLength,
    LocalizationResult,
    OnlineLocalizer,
    OnlineMatch,
    QueryAdaptiveLength,
    aligned_windows,
    make_chunks,
)

# Validation.


@pytest.mark.parametrize(
    "descriptor, window, error, message",
    [
        (np.full(6, np.nan), (0, 5), ValueError, "descriptor must be finite"),
        (np.r_[np.ones(5), np.inf], (0, 5), ValueError, "descriptor must be finite"),
        (np.ones(5), (0, 5), ValueError, r"descriptor must be one query frame of 6 features"),
        (np.ones((2, 6)), (0, 5), ValueError, r"descriptor must be one query frame"),
        (np.array(["a"] * 6), (0, 5), TypeError, "descriptor must hold real numbers"),
        (np.ones(6), (5, 5), ValueError, r"window must be a non-empty range .* got \(5, 5\)"),
        (np.ones(6), (30, 41), ValueError, r"0 <= start < stop <= 40, got \(30, 41\)"),
        (np.ones(6), (-1, 3), ValueError, "window must be a non-empty range"),
        (np.ones(6), (0.0, 3), TypeError, "window must be a pair .* of integers"),
        (np.ones(6), (True, 3), TypeError, "window must be a pair .* of integers"),
        (np.ones(6), 7, TypeError, "window must be a pair"),
        (np.ones(6), (1, 2, 3), TypeError, "window must be a pair"),
    ],
)
def test_bad_steps_name_the_argument(small, descriptor, window, error, message):
    localizer = OnlineLocalizer(small, length=3)
    with pytest.raises(error, match=message):
        localizer.step(descriptor, window)
    assert localizer.n_seen == 0  # nothing was pushed


@pytest.mark.parametrize(
    "queries, windows, error, message",
    [
        (np.ones((3, 6)), np.ones((3, 2)), TypeError, "windows must be an integer array"),
        (np.ones((3, 6)), np.array([[0, 5], [0, 5]]), ValueError, r"shape \(n_queries, 2\)"),
        (np.ones((3, 6)), np.array([[0, 5], [4, 2], [0, 5]]), ValueError, r"windows\[1\] = \(4"),
        (np.ones((3, 6)), np.array([[0, 5], [0, 5], [38, 41]]), ValueError, r"windows\[2\]"),
        (np.ones((3, 5)), np.array([0, 5]), ValueError, "queries have 5 features"),
        (np.ones(6), np.array([0, 5]), ValueError, "queries must be a 2-D array"),
        (np.r_[np.ones((2, 6)), np.full((1, 6), np.nan)], np.array([0, 5]), ValueError,
         "queries must be finite: row 2"),
    ],
)  # fmt: skip
def test_bad_traverses_name_the_argument(small, queries, windows, error, message):
    with pytest.raises(error, match=message):
        OnlineLocalizer(small, length=3).localize(queries, windows)


def setting(name, rule, got):
    """scikit-learn's message (a regex) when the localizer's setting ``name`` is refused."""
    return rf"The '{name}' parameter of OnlineLocalizer must be {rule}\. Got {got} instead\."


COUNT = r"an int in the range \[1, inf\)"
NON_NEGATIVE = r"an int in the range \[0, inf\)"
SCALE = r"a finite float in the range \(0\.0, inf\)"
SELECTOR = (
    r"a fitted SeqLengthModulator, FixedSeqLength or QueryAdaptiveLength \(an object with "
    r"predict\)"
)
NO_BOOLS = "lengths must hold integers, not booleans"


@pytest.mark.parametrize(
    "settings, error, message",
    [
        ({"metric": "manhattan"}, ValueError, setting("metric", "a str among .*", "'manhattan'")),
        ({"exclusion": -1}, ValueError, setting("exclusion", NON_NEGATIVE, "-1")),
        ({"length": 0}, ValueError, setting("length", f"{COUNT} or None", "0")),
        ({"length": 2.5}, TypeError, setting("length", f"{COUNT} or None", r"2\.5")),
        # A bool is no length (True would be a length-1 localizer).
        ({"length": True}, TypeError, setting("length", f"{COUNT} or None", "True")),
        # Said finite, so that refusing inf does not read as a contradiction.
        ({"ref_scale": np.inf}, ValueError, setting("ref_scale", SCALE, "inf")),
        ({"enhance": 0}, ValueError, setting("enhance", f"{COUNT} or None", "0")),
        (
            {"velocities": "fast"},
            TypeError,
            setting("velocities", f"an array-like, {SCALE} or None", "'fast'"),
        ),
        ({"lengths": [True, 3]}, TypeError, NO_BOOLS),
        (
            {"length": None, "selector": "fast"},
            TypeError,
            setting("selector", f"{SELECTOR} or None", "'fast'"),
        ),
    ],
)
def test_bad_settings_are_named_as_scikit_learn_names_them(small, settings, error, message):
    with pytest.raises(error, match=message):
        OnlineLocalizer(small, **{"length": 3, **settings})


def test_a_bad_setting_reads_as_a_bad_parameter_of_make_chunks():
    with pytest.raises(TypeError) as localizer:
        OnlineLocalizer(np.ones((5, 2)), length=True)
    with pytest.raises(TypeError) as chunks:
        make_chunks(10, size=True)
    shape = rf"The '\w+' parameter of \w+ must be {COUNT}( or None)?\. Got True instead\."
    assert re.fullmatch(shape, str(localizer.value)) and re.fullmatch(shape, str(chunks.value))


def test_bad_localize_arguments_are_named(small):
    localizer = OnlineLocalizer(small, length=3)
    queries, windows = small[:2], np.array([[0, 10], [0, 10]])
    for change, name in [({"reset": "yes"}, "reset"), ({"progress": 1}, "progress")]:
        with pytest.raises(
            TypeError, match=rf"The '{name}' parameter of OnlineLocalizer\.localize"
        ):
            localizer.localize(queries, windows, **change)


def test_bad_settings_name_the_argument(small):
    with pytest.raises(ValueError, match=r"give exactly one of length= .* and selector="):
        OnlineLocalizer(small)
    fixed = FixedSeqLength(3).fit([0], np.full((1, 11), 0.5))
    with pytest.raises(ValueError, match="give exactly one of length="):
        OnlineLocalizer(small, length=3, selector=fixed)
    with pytest.raises(ValueError, match="reference must be a 2-D array"):
        OnlineLocalizer(small[0], length=3)
    with pytest.raises(ValueError, match="reference must hold at least one frame"):
        OnlineLocalizer(small[:0], length=3)
    with pytest.raises(ValueError, match=r"lengths must be the grid the selector was fitted on"):
        OnlineLocalizer(small, selector=fixed, lengths=[1, 3, 5])
    from sklearn.exceptions import NotFittedError

    with pytest.raises(NotFittedError):
        OnlineLocalizer(small, selector=QueryAdaptiveLength())


def test_a_reference_frame_holding_nan_is_named_when_a_window_reaches_it(small):
    reference = small.copy()
    reference[25, 3] = np.nan
    localizer = OnlineLocalizer(reference, length=3)
    localizer.step(small[0], (0, 10))  # the bad frame is outside: fine
    with pytest.raises(ValueError, match="reference must be finite: row 25"):
        localizer.step(small[1], (20, 30))


def test_results_are_frozen_and_read_only():
    query, reference = walk(30, 4, seed=17)
    result = OnlineLocalizer(reference, length=3).localize(query, aligned_windows(30, size=8))
    assert isinstance(result, LocalizationResult) and len(result) == 30
    assert result.reference.dtype == np.int64 and result.confidence.dtype == np.float32
    with pytest.raises(ValueError, match="read-only"):
        result.reference[0] = 1
    match = result[3]
    assert isinstance(match, OnlineMatch) and match.length == 3
    with pytest.raises(AttributeError):
        match.reference = 2
    assert repr(result) == "LocalizationResult(n_queries=30, median_length=3)"
    localizer = OnlineLocalizer(reference, length=3)
    assert (
        repr(localizer) == "OnlineLocalizer(n_reference=30, length=3, metric='cosine', exclusion=2)"
    )
    with pytest.raises(AttributeError):
        localizer.length = 5
