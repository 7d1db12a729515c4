import numpy as np
import pytest

plt = pytest.importorskip("matplotlib.pyplot")

from skvprseq.plotting import RequiredLengthDisplay  # noqa: E402


def test_required_length_bars_along_the_route(oracle, artists, paper_lengths, sweep, recall):
    display = RequiredLengthDisplay.from_sweep(sweep, target_recall=0.5)
    expected = oracle.required_lengths(recall, paper_lengths, 0.5)
    np.testing.assert_array_equal(artists.heights(display.bars_), expected)
    np.testing.assert_allclose(artists.centres(display.bars_), sweep.chunks.query_start)
    colours = display.bars_.get_facecolor()
    for length in np.unique(expected):
        same = colours[expected == length]
        assert np.all(same == same[0])
    assert len({tuple(c) for c in colours}) == len(np.unique(expected))
    assert display.median_line_.get_ydata()[0] == np.median(expected)
    np.testing.assert_array_equal(display.colorbar_.get_ticks(), paper_lengths)
    assert display.colorbar_.ax.get_ylabel() == "sequence length (frames)"
    assert display.ax_.get_xlabel() == "chunk (query frame of window start)"
    assert display.ax_.get_ylabel() == "required sequence length (frames)"
    assert display.ax_.get_legend().get_title().get_text() == "target Recall@1 = 0.5"


def test_chunks_that_never_reach_the_target_are_grey_and_in_the_legend(oracle, artists):
    lengths = [1, 3, 5]
    recall = np.array([[0.2, 0.7, 0.9], [0.1, 0.2, 0.3], [0.6, 0.8, 0.9], [0.1, 0.4, 0.2]])
    sweep = type("Sweep", (), {})()
    sweep.recall, sweep.lengths = recall, np.array(lengths)
    sweep.chunks = type("Chunks", (), {"query_start": np.arange(4) * 5})()
    sweep.required_lengths = lambda target: np.array(lengths)[
        oracle_columns(oracle, recall, lengths, target)
    ]
    display = RequiredLengthDisplay.from_sweep(sweep, target_recall=0.5)
    colours = display.bars_.get_facecolor()
    # Chunks 1 and 3 reach 0.5 at no length: grey, as high as their best length (5 and 3).
    np.testing.assert_allclose(colours[[1, 3]], [[0.6, 0.6, 0.6, 1.0]] * 2)
    assert not np.allclose(colours[0], colours[1])
    np.testing.assert_array_equal(artists.heights(display.bars_), [3, 5, 1, 3])
    # The median is over the chunks that reach the target: 3 and 1.
    assert display.median_line_.get_ydata()[0] == 2.0
    assert [text.get_text() for text in display.ax_.get_legend().get_texts()] == [
        "median of the 2 reaching it = 2",
        "never reaches the target: 2 of 4 chunks (50.0 %), at their best length",
    ]
    with pytest.raises(TypeError, match="reached must be an array of booleans"):
        RequiredLengthDisplay.from_predictions([1, 3], reached=[1, 0])
    none = RequiredLengthDisplay.from_predictions([3, 5], reached=np.array([False, False]))
    assert none.median_line_ is None and none.unreachable_ is not None


def oracle_columns(oracle, recall, lengths, target):
    required = oracle.required_lengths(recall, lengths, target)
    return [lengths.index(length) for length in required]


def test_required_length_from_predictions_defaults(artists):
    magma = plt.get_cmap("magma")
    display = RequiredLengthDisplay.from_predictions([5, 1, 5, 9], cmap=magma)
    np.testing.assert_allclose(display.bars_.get_facecolor()[1], magma(0))
    np.testing.assert_array_equal(display.lengths, [1, 5, 9])
    np.testing.assert_allclose(artists.centres(display.bars_), [0, 1, 2, 3])
    assert display.ax_.get_xlabel() == "chunk (index)"
    np.testing.assert_array_equal(display.colorbar_.get_ticks(), [1, 5, 9])


@pytest.mark.parametrize(
    ("values", "kwargs", "error", "match"),
    [
        (
            [1, 4],
            {"lengths": [1, 3, 5]},
            ValueError,
            r"must be lengths of the grid \[1, 3, 5\], got \[4\]",
        ),
        ([1, 2.5], {}, ValueError, "required_lengths must hold positive integer"),
        ([0, 3], {}, ValueError, "required_lengths must hold positive integer"),
        ([1, np.nan], {}, ValueError, "required_lengths must be finite"),
        ([[1, 3]], {}, ValueError, "required_lengths must be a 1-D array"),
        ([], {}, ValueError, "required_lengths must hold at least one value"),
        (
            [1, 3],
            {"positions": [0, 1, 2]},
            ValueError,
            r"positions must hold one value per chunk \(2\)",
        ),
        (
            [1, 3],
            {"target_recall": 0},
            ValueError,
            r"The 'target_recall' parameter of RequiredLengthDisplay\.from_predictions must be a "
            r"float in the range \(0\.0, 1\.0\] or None\. Got 0 instead",
        ),
    ],
)
def test_required_length_rejects_bad_input(values, kwargs, error, match):
    with pytest.raises(error, match=match):
        RequiredLengthDisplay.from_predictions(values, **kwargs)
