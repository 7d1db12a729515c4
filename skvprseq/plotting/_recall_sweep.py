"""RecallSweepDisplay: Recall@1 against sequence length, one line per chunk (Fig. 2a)."""

import numpy as np

from .._compat import StrOptions, _validate_style_kwargs
from .._constraints import LENGTHS, POSITIVE_INT, TARGET_RECALL, HasAttributes
from .._validation import check_lengths, check_recall_table
from ..engine._grid_rules import required_columns
from ._base import (
    AXES,
    CMAP,
    HEADROOM,
    INDEX_LABEL,
    LENGTH_LABEL,
    NAME,
    POSITION_LABEL,
    RECALL_LABEL,
    TARGET_STYLE,
    UNREACHABLE_COLOR,
    Display,
    colorbar,
    length_scale,
    length_ticks,
    validated,
    vector,
)


class RecallSweepDisplay(Display):
    """Recall@1 against sequence length, one line per chunk (the paper's Fig. 2a).

    Thin lines show each chunk's recall at each length, coloured by the chunk's required
    length (or its position along the route); the bold line is the mean over all chunks and
    the black dotted line the target. Coloured by the required length, the chunks that no
    length brings to the target are grey dashed lines, counted in the legend ("never reach
    the target"): a colour of the scale would say they need the longest length. Create it
    with :meth:`from_sweep` or :meth:`from_predictions`; the parameters are stored as
    attributes.

    Parameters
    ----------
    recall : ndarray of shape (n_chunks, n_lengths)
        Recall@1 of each chunk at each length.
    lengths : ndarray of int, shape (n_lengths,)
        The lengths of the columns of ``recall``.
    target_recall : float or None
        The target Recall@1, drawn as a horizontal line.
    required_lengths : ndarray of int, shape (n_chunks,), or None
        The length each chunk needs to reach ``target_recall``.
    positions : ndarray of shape (n_chunks,) or None
        Window start frame of each chunk.
    name : str or None, default=None
        Title of the axes.

    Attributes
    ----------
    lines_ : matplotlib.collections.LineCollection
        The chunks' lines (those of ``shown_``; coloured by the required length, only those
        that reach the target).
    unreachable_lines_ : matplotlib.collections.LineCollection or None
        Coloured by the required length, the lines of the shown chunks that never reach the
        target; None when there are none or the colour is the position.
    shown_ : ndarray of int
        Rows of ``recall`` drawn: all of them, or ``max_lines`` evenly spaced along the route.
    mean_line_ : matplotlib.lines.Line2D
        Mean recall over all chunks.
    target_line_ : matplotlib.lines.Line2D or None
        The target, when ``target_recall`` is set.
    colorbar_ : matplotlib.colorbar.Colorbar
    ax_ : matplotlib.axes.Axes
    figure_ : matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq.plotting import RecallSweepDisplay
    >>> rng = np.random.default_rng(0)
    >>> recall = np.sort(rng.random((40, 6)), axis=1)
    >>> display = RecallSweepDisplay.from_predictions(recall, [1, 3, 5, 7, 9, 11],
    ...                                               target_recall=0.6)
    >>> len(display.lines_.get_segments()), display.target_line_.get_ydata()[0]
    (40, 0.6)
    """

    def __init__(
        self,
        *,
        recall,
        lengths,
        target_recall=None,
        required_lengths=None,
        positions=None,
        name=None,
    ):
        self.recall = recall
        self.lengths = lengths
        self.target_recall = target_recall
        self.required_lengths = required_lengths
        self.positions = positions
        self.name = name

    @validated(
        {
            "ax": AXES,
            "color_by": [StrOptions({"required_length", "position"}), None],
            "max_lines": [POSITIVE_INT, None],
            "cmap": CMAP,
        }
    )
    def plot(self, ax=None, *, color_by=None, max_lines=500, cmap="viridis", **kwargs):
        """Draw the sweep.

        Parameters
        ----------
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        color_by : {"required_length", "position"} or None, default=None
            What the colour of a chunk's line shows. None: the required length when it is
            known (a target was given), else the position.
        max_lines : int or None, default=500
            Draw at most this many chunk lines, evenly spaced along the route, so that a sweep
            of thousands of chunks stays light and legible; the mean is over all chunks.
            None draws every chunk.
        cmap : str or matplotlib Colormap, default="viridis"
            Colormap of the chunk lines.
        **kwargs
            Passed to the chunks' :class:`~matplotlib.collections.LineCollection`.

        Returns
        -------
        display : RecallSweepDisplay
        """
        if color_by is None:
            color_by = "position" if self.required_lengths is None else "required_length"
        if color_by == "required_length" and self.required_lengths is None:
            raise ValueError("color_by='required_length' needs a target_recall")
        n_chunks = len(self.recall)
        self.shown_ = np.arange(n_chunks)
        if max_lines is not None and n_chunks > max_lines:
            self.shown_ = np.unique(np.linspace(0, n_chunks - 1, max_lines).round().astype(int))
        ax = self._axes(ax)
        from matplotlib.collections import LineCollection
        from matplotlib.colors import Normalize

        if color_by == "required_length":
            values = self.required_lengths
            colormap, norm = length_scale(self.lengths, cmap)
        else:
            values = np.arange(n_chunks) if self.positions is None else self.positions
            colormap, norm = cmap, Normalize(values.min(), values.max())
        segments = np.stack(np.broadcast_arrays(self.lengths, self.recall[self.shown_]), axis=-1)
        coloured = np.ones(len(self.shown_), bool)
        self.unreachable_lines_ = None
        if color_by == "required_length":
            reached = (self.recall >= self.target_recall).any(axis=1)
            coloured = reached[self.shown_]
            if not coloured.all():
                n_never = int(n_chunks - reached.sum())
                self.unreachable_lines_ = ax.add_collection(
                    LineCollection(
                        segments[~coloured],
                        colors=[UNREACHABLE_COLOR],
                        linestyles="--",
                        linewidth=0.8,
                        alpha=0.6,
                        label=f"never reach the target ({n_never} of {n_chunks} chunks, "
                        f"{100 * n_never / n_chunks:.1f} %)",
                    )
                )
        label = f"chunks ({len(self.shown_)} of {n_chunks} shown)"
        style = _validate_style_kwargs({"linewidth": 0.8, "alpha": 0.35, "label": label}, kwargs)
        self.lines_ = ax.add_collection(
            LineCollection(
                segments[coloured],
                array=values[self.shown_][coloured],
                cmap=colormap,
                norm=norm,
                **style,
            )
        )
        (self.mean_line_,) = ax.plot(
            self.lengths,
            self.recall.mean(axis=0),
            color="tab:red",
            linewidth=2.5,
            marker="o",
            label="mean recall",
            zorder=3,
        )
        self.target_line_ = None
        if self.target_recall is not None:
            self.target_line_ = ax.axhline(
                self.target_recall,
                label=f"target Recall@1 = {self.target_recall:g}",
                **TARGET_STYLE,
            )
        if color_by == "required_length":
            self.colorbar_ = colorbar(ax, colormap, norm, "required " + LENGTH_LABEL, self.lengths)
        else:
            label = INDEX_LABEL if self.positions is None else POSITION_LABEL
            self.colorbar_ = colorbar(ax, colormap, norm, label)
        ax.set(xlabel=LENGTH_LABEL, ylabel=RECALL_LABEL, ylim=(0, HEADROOM))
        ax.set_xlim(self.lengths[0] - 0.5, self.lengths[-1] + 0.5)
        length_ticks(ax.xaxis, self.lengths)
        ax.set_yticks(np.linspace(0, 1, 6))
        ax.legend(loc="upper center", ncols=3, fontsize="small")
        return self._finish(ax)

    @classmethod
    @validated(
        {
            "sweep": [HasAttributes("a SweepResult", ["recall", "lengths", "chunks"])],
            "target_recall": [TARGET_RECALL, None],
            "ax": AXES,
        }
    )
    def from_sweep(cls, sweep, *, target_recall=None, ax=None, **kwargs):
        """Draw a :class:`~skvprseq.SweepResult`.

        Parameters
        ----------
        sweep : SweepResult
            From :func:`~skvprseq.sequence_sweep`: ``recall``, ``lengths`` and ``chunks``
            (whose ``query_start`` places the chunks along the route).
        target_recall : float, optional
            Draw this target and colour the chunks by the length they need to reach it.
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        **kwargs
            ``name``, the title of the axes, and the keyword arguments of
            :meth:`plot`.

        Returns
        -------
        display : RecallSweepDisplay
        """
        return cls.from_predictions(
            sweep.recall,
            sweep.lengths,
            target_recall=target_recall,
            positions=getattr(sweep.chunks, "query_start", None),
            ax=ax,
            **kwargs,
        )

    @classmethod
    @validated(
        {
            "recall": ["array-like"],
            "lengths": LENGTHS,
            "target_recall": [TARGET_RECALL, None],
            "positions": ["array-like", None],
            "name": NAME,
            "ax": AXES,
        }
    )
    def from_predictions(
        cls, recall, lengths, *, target_recall=None, positions=None, name=None, ax=None, **kwargs
    ):
        """Draw a recall table.

        Parameters
        ----------
        recall : array-like of shape (n_chunks, n_lengths)
            Recall@1 of each chunk (rows) at each length (columns), in [0, 1].
        lengths : array-like of int, shape (n_lengths,)
            The lengths of the columns, strictly increasing.
        target_recall : float, optional
            Draw this target and colour the chunks by the length they need to reach it.
        positions : array-like of shape (n_chunks,), optional
            Window start frame of each chunk, for ``color_by="position"``.
        name : str, optional
            Title of the axes.
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        **kwargs
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : RecallSweepDisplay
        """
        lengths = check_lengths(lengths)
        recall = check_recall_table(recall, lengths, name="recall")
        if recall.shape[0] == 0:
            raise ValueError("recall must hold at least one chunk, got 0 rows")
        required = None
        if target_recall is not None:
            target_recall = float(target_recall)
            required = lengths[required_columns(recall, target_recall)]
        if positions is not None:
            positions = vector(positions, "positions", len(recall))
        display = cls(
            recall=recall,
            lengths=lengths,
            target_recall=target_recall,
            required_lengths=required,
            positions=positions,
            name=name,
        )
        return display.plot(ax=ax, **kwargs)
