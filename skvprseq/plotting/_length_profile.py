"""LengthProfileDisplay: the predicted length along the route (Fig. 1)."""

import numpy as np

from .._validation import check_lengths, check_recall_table, check_target_recall
from ..engine._grid import _required_columns, grid_columns
from ..model._tree import grid_settings
from ._base import (
    HEADROOM,
    LENGTH_LABEL,
    RECALL_LABEL,
    TARGET_STYLE,
    Display,
    bars,
    chunk_lengths,
    colorbar,
    length_grid,
    length_scale,
    length_ticks,
    route_positions,
    vector,
)


class LengthProfileDisplay(Display):
    """The predicted length along the route and the recall it achieves (the paper's Fig. 1).

    One bar per chunk at its window start frame: as high as the Recall@1 reached at the
    predicted length, coloured by that length, with the target as a black dotted line and,
    optionally, the required length as a thin line on a second y axis. Create it with
    :meth:`from_estimator`, :meth:`from_report` or :meth:`from_predictions`; the parameters
    are stored as attributes.

    Parameters
    ----------
    predicted_lengths : ndarray of int, shape (n_chunks,)
    recall_at_predicted : ndarray of shape (n_chunks,)
        Recall@1 of each chunk at its predicted length.
    lengths : ndarray of int
        The length grid (the colour scale).
    positions : ndarray of shape (n_chunks,) or None
        Window start frame of each chunk; None places the chunks by index.
    target_recall : float or None
    required_lengths : ndarray of int, shape (n_chunks,), or None
    name : str or None, default=None
        Title of the axes.

    Attributes
    ----------
    bars_ : matplotlib.collections.PolyCollection
        One rectangle per chunk.
    target_line_ : matplotlib.lines.Line2D or None
    required_line_ : matplotlib.lines.Line2D or None
        The required lengths, on ``ax2_``.
    ax2_ : matplotlib.axes.Axes or None
        The second y axis (lengths), when the required lengths are drawn.
    colorbar_ : matplotlib.colorbar.Colorbar
    ax_ : matplotlib.axes.Axes
    figure_ : matplotlib.figure.Figure

    Examples
    --------
    >>> from skvprseq.plotting import LengthProfileDisplay
    >>> display = LengthProfileDisplay.from_predictions(
    ...     [3, 5, 5, 9], [0.7, 0.4, 0.8, 0.9], positions=[0, 5, 10, 15], target_recall=0.6)
    >>> len(display.bars_.get_paths()), display.target_line_.get_ydata()[0]
    (4, 0.6)
    """

    def __init__(
        self,
        *,
        predicted_lengths,
        recall_at_predicted,
        lengths,
        positions=None,
        target_recall=None,
        required_lengths=None,
        name=None,
    ):
        self.predicted_lengths = predicted_lengths
        self.recall_at_predicted = recall_at_predicted
        self.lengths = lengths
        self.positions = positions
        self.target_recall = target_recall
        self.required_lengths = required_lengths
        self.name = name

    def plot(self, ax=None, *, cmap="viridis", show_required=True, **kwargs):
        """Draw the profile.

        Parameters
        ----------
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        cmap : str or matplotlib Colormap, default="viridis"
            Colormap of the lengths.
        show_required : bool, default=True
            Draw the required lengths (when known) on a second y axis.
        **kwargs
            Passed to the bars' :class:`~matplotlib.collections.PolyCollection`.

        Returns
        -------
        display : LengthProfileDisplay
        """
        ax = self._axes(ax)
        x = route_positions(ax, self.positions, len(self.predicted_lengths))
        colormap, norm = length_scale(self.lengths, cmap)
        colors = colormap(norm(self.predicted_lengths))
        self.bars_ = bars(ax, x, self.recall_at_predicted, colors, kwargs)
        handles = []
        self.target_line_ = None
        if self.target_recall is not None:
            meets = 100 * np.mean(self.recall_at_predicted >= self.target_recall)
            self.target_line_ = ax.axhline(
                self.target_recall,
                **TARGET_STYLE,
                label=f"target Recall@1 = {self.target_recall:g} (met by {meets:.1f} % of chunks)",
            )
            handles.append(self.target_line_)
        self.colorbar_ = colorbar(ax, colormap, norm, "predicted " + LENGTH_LABEL, self.lengths)
        ax.set(ylabel=RECALL_LABEL + " at the predicted length", ylim=(0, HEADROOM))
        ax.set_yticks(np.linspace(0, 1, 6))
        self.ax2_ = self.required_line_ = None
        legend_ax = ax
        if show_required and self.required_lengths is not None:
            self.ax2_ = legend_ax = ax.twinx()
            (self.required_line_,) = self.ax2_.step(
                x,
                self.required_lengths,
                where="mid",
                color="tab:red",
                linewidth=0.9,
                alpha=0.8,
                label="required length",
            )
            handles.append(self.required_line_)
            self.ax2_.set(ylabel="required " + LENGTH_LABEL, ylim=(0, HEADROOM * self.lengths[-1]))
            length_ticks(self.ax2_.yaxis, self.lengths)
        if handles:
            legend_ax.legend(handles=handles, loc="upper center", ncols=2, fontsize="small")
        return self._finish(ax)

    @classmethod
    def from_estimator(cls, modulator, X, Y, *, positions=None, ax=None, **kwargs):
        """Predict the lengths of ``X`` with a fitted modulator and draw them.

        Parameters
        ----------
        modulator : estimator
            A fitted :class:`~skvprseq.SeqLengthModulator` or
            :class:`~skvprseq.FixedSeqLength` (or a search wrapping one): ``predict(X)``
            returns grid lengths, ``target_recall`` and ``lengths`` give the target and grid.
        X : chunk windows
            What ``modulator.predict`` accepts, one entry per chunk.
        Y : array-like of shape (n_chunks, n_lengths)
            Recall table of the chunks of ``X``, columns ``lengths``.
        positions : array-like of shape (n_chunks,), optional
            Window start frame of each chunk (e.g. ``chunks.query_start``).
        ax : matplotlib Axes, default=None
        **kwargs
            ``name``, the title of the axes, and the keyword arguments of
            :meth:`plot`.

        Returns
        -------
        display : LengthProfileDisplay
        """
        target_recall, lengths = grid_settings(modulator)
        return cls._from_recall_table(
            modulator.predict(X), Y, lengths, target_recall, positions=positions, ax=ax, **kwargs
        )

    @classmethod
    def from_report(cls, report, *, ax=None, **kwargs):
        """Draw the test chunks of a protocol report.

        Parameters
        ----------
        report : ProtocolReport
            From :func:`~skvprseq.paper_protocol` (any object with ``predicted_lengths``,
            ``test_recall``, ``lengths``, ``target_recall``, ``query_start`` and
            ``required_lengths``).
        ax : matplotlib Axes, default=None
        **kwargs
            ``name``, the title of the axes (by default the report's name), and the
            keyword arguments of :meth:`plot`.

        Returns
        -------
        display : LengthProfileDisplay
        """
        kwargs.setdefault("name", getattr(report, "name", None) or None)
        return cls._from_recall_table(
            report.predicted_lengths,
            report.test_recall,
            report.lengths,
            report.target_recall,
            positions=report.query_start,
            required_lengths=report.required_lengths,
            ax=ax,
            **kwargs,
        )

    @classmethod
    def _from_recall_table(
        cls, predicted, Y, lengths, target_recall, *, positions, required_lengths=None, **kwargs
    ):
        lengths = check_lengths(lengths)
        Y = check_recall_table(Y, lengths)
        predicted = chunk_lengths(predicted, "predicted_lengths", len(Y))
        columns = grid_columns(predicted, lengths)
        if required_lengths is None:
            required_lengths = lengths[_required_columns(Y, target_recall)]
        return cls.from_predictions(
            predicted,
            Y[np.arange(len(Y)), columns],
            positions=positions,
            target_recall=target_recall,
            required_lengths=required_lengths,
            lengths=lengths,
            **kwargs,
        )

    @classmethod
    def from_predictions(
        cls,
        predicted_lengths,
        recall_at_predicted,
        *,
        positions=None,
        target_recall=None,
        required_lengths=None,
        lengths=None,
        name=None,
        ax=None,
        **kwargs,
    ):
        """Draw given lengths and recalls.

        Parameters
        ----------
        predicted_lengths : array-like of int, shape (n_chunks,)
            The length used for each chunk.
        recall_at_predicted : array-like of shape (n_chunks,)
            Recall@1 of each chunk at that length, in [0, 1].
        positions : array-like of shape (n_chunks,), optional
            Window start frame of each chunk; by default the chunk index.
        target_recall : float, optional
            Draw this target.
        required_lengths : array-like of int, shape (n_chunks,), optional
            Draw the length each chunk needs, on a second y axis.
        lengths : array-like of int, optional
            The length grid of the colour scale; by default the distinct lengths given.
            When given, every length must be one of it.
        name : str, optional
            Title of the axes.
        ax : matplotlib Axes, default=None
        **kwargs
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : LengthProfileDisplay
        """
        predicted = chunk_lengths(predicted_lengths, "predicted_lengths")
        n_chunks = len(predicted)
        recall = vector(recall_at_predicted, "recall_at_predicted", n_chunks)
        if recall.min() < 0 or recall.max() > 1:
            raise ValueError("recall_at_predicted must hold recall values in [0, 1]")
        if required_lengths is not None:
            required_lengths = chunk_lengths(required_lengths, "required_lengths", n_chunks)
        lengths = length_grid(
            lengths, predicted_lengths=predicted, required_lengths=required_lengths
        )
        display = cls(
            predicted_lengths=predicted,
            recall_at_predicted=recall,
            lengths=lengths,
            positions=None if positions is None else vector(positions, "positions", n_chunks),
            target_recall=None if target_recall is None else check_target_recall(target_recall),
            required_lengths=required_lengths,
            name=name,
        )
        return display.plot(ax=ax, **kwargs)
