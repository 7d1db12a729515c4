import numpy as np
import pytest

plt = pytest.importorskip("matplotlib.pyplot")
from matplotlib.colors import to_rgba  # noqa: E402

from skvprseq.plotting import RecallSweepDisplay  # noqa: E402


def test_recall_sweep_draws_every_chunk_the_mean_and_the_target(
    oracle, artists, paper_lengths, recall
):
    display = RecallSweepDisplay.from_predictions(recall, paper_lengths, target_recall=0.6)
    segments = display.lines_.get_segments()
    assert len(segments) == len(recall)
    for segment, row in zip(segments, recall):
        np.testing.assert_array_equal(segment[:, 0], paper_lengths)
        np.testing.assert_array_equal(segment[:, 1], row)
    mean = [sum(row[j] for row in recall) / len(recall) for j in range(len(paper_lengths))]
    np.testing.assert_allclose(display.mean_line_.get_ydata(), mean)
    assert display.mean_line_.get_linewidth() > display.lines_.get_linewidth()[0]
    assert list(display.target_line_.get_ydata()) == [0.6, 0.6]
    assert display.target_line_.get_linestyle() == ":"
    assert to_rgba(display.target_line_.get_color()) == to_rgba("black")
    # Coloured by the length each chunk needs.
    np.testing.assert_array_equal(
        display.lines_.get_array(), oracle.required_lengths(recall, paper_lengths, 0.6)
    )
    assert display.colorbar_.ax.get_ylabel() == "required sequence length (frames)"
    np.testing.assert_array_equal(display.colorbar_.get_ticks(), paper_lengths)
    assert display.ax_.get_xlabel() == "sequence length (frames)"
    assert display.ax_.get_ylabel() == "Recall@1"
    assert display.ax_.get_title() == ""
    assert artists.legend_texts(display.ax_) == [
        "chunks (30 of 30 shown)",
        "mean recall",
        "target Recall@1 = 0.6",
    ]


def test_chunks_that_never_reach_the_target_are_grey_dashed_and_in_the_legend(oracle, artists):
    lengths = [1, 3, 5]
    recall = np.array([[0.2, 0.7, 0.9], [0.1, 0.2, 0.3], [0.6, 0.8, 0.9], [0.1, 0.4, 0.2]])
    display = RecallSweepDisplay.from_predictions(recall, lengths, target_recall=0.5)
    never = display.unreachable_lines_.get_segments()
    np.testing.assert_array_equal([segment[:, 1] for segment in never], recall[[1, 3]])
    np.testing.assert_array_equal(
        [segment[:, 1] for segment in display.lines_.get_segments()], recall[[0, 2]]
    )
    np.testing.assert_array_equal(display.lines_.get_array(), [3, 1])
    assert "never reach the target (2 of 4 chunks, 50.0 %)" in artists.legend_texts(display.ax_)
    by_position = RecallSweepDisplay.from_predictions(
        recall, lengths, target_recall=0.5, color_by="position"
    )
    assert by_position.unreachable_lines_ is None
    assert len(by_position.lines_.get_segments()) == 4


def test_recall_sweep_from_sweep_colours_by_position_without_a_target(sweep):
    display = RecallSweepDisplay.from_sweep(sweep)
    assert display.target_line_ is None
    np.testing.assert_array_equal(display.lines_.get_array(), sweep.chunks.query_start)
    assert display.colorbar_.ax.get_ylabel() == "chunk (query frame of window start)"
    forced = RecallSweepDisplay.from_sweep(sweep, target_recall=0.5, color_by="position")
    np.testing.assert_array_equal(forced.lines_.get_array(), sweep.chunks.query_start)


def test_recall_sweep_subsamples_lines_but_not_the_mean(artists):
    rng = np.random.default_rng(3)
    recall = rng.random((2001, 4))
    display = RecallSweepDisplay.from_predictions(recall, [1, 2, 3, 4], max_lines=100)
    assert len(display.lines_.get_segments()) == 100
    assert display.shown_[0] == 0 and display.shown_[-1] == 2000
    assert np.all(np.diff(display.shown_) >= 19)
    np.testing.assert_allclose(display.mean_line_.get_ydata(), recall.mean(axis=0))
    assert "100 of 2001 shown" in artists.legend_texts(display.ax_)[0]
    everything = RecallSweepDisplay.from_predictions(recall, [1, 2, 3, 4], max_lines=None)
    assert len(everything.lines_.get_segments()) == 2001


def test_recall_sweep_passes_style_keywords_to_the_chunk_lines(paper_lengths, recall):
    display = RecallSweepDisplay.from_predictions(recall, paper_lengths, lw=2.5, alpha=0.9)
    assert display.lines_.get_linewidth()[0] == 2.5
    assert display.lines_.get_alpha() == 0.9


TARGET = (
    r"The 'target_recall' parameter of RecallSweepDisplay\.from_predictions must be a float in "
    r"the range \(0\.0, 1\.0\] or None\. Got {} instead\."
)
COLOR_BY = (
    r"The 'color_by' parameter of RecallSweepDisplay\.plot must be a str among .* Got 'length'"
)
MAX_LINES = (
    r"The 'max_lines' parameter of RecallSweepDisplay\.plot must be an int in the range "
    r"\[1, inf\) or None\. Got {} instead\."
)


@pytest.mark.parametrize(
    ("recall", "lengths", "kwargs", "error", "match"),
    [
        (np.full((3, 2), np.nan), [1, 3], {}, ValueError, "recall must be finite"),
        (np.zeros((3, 4)), [1, 3], {}, ValueError, "recall must be a recall table"),
        (
            np.full((3, 2), 1.5),
            [1, 3],
            {},
            ValueError,
            r"recall must hold recall values in \[0, 1\]",
        ),
        (np.zeros((0, 2)), [1, 3], {}, ValueError, "at least one chunk"),
        (np.zeros((3, 2)), [3, 1], {}, ValueError, "lengths must be strictly increasing"),
        (np.zeros((3, 2)), [1, 3], {"target_recall": 1.5}, ValueError, TARGET.format("1.5")),
        (np.zeros((3, 2)), [1, 3], {"positions": [0, 5]}, ValueError, "positions must hold one"),
        (np.zeros((3, 2)), [1, 3], {"color_by": "length"}, ValueError, COLOR_BY),
        (np.zeros((3, 2)), [1, 3], {"color_by": "required_length"}, ValueError, "needs a target"),
        (np.zeros((3, 2)), [1, 3], {"max_lines": 0}, ValueError, MAX_LINES.format("0")),
        (np.zeros((3, 2)), [1, 3], {"max_lines": 2.5}, TypeError, MAX_LINES.format("2.5")),
        ([["a", "b"]], [1, 3], {}, TypeError, "recall must hold real numbers"),
    ],
)
def test_recall_sweep_rejects_bad_input(recall, lengths, kwargs, error, match):
    with pytest.raises(error, match=match):
        RecallSweepDisplay.from_predictions(recall, lengths, **kwargs)
    assert plt.get_fignums() == []  # nothing half-drawn is left open
