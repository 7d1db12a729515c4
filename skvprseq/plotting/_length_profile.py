"""LengthProfileDisplay: the predicted length along the route (Fig. 1)."""

import numpy as np

from .._constraints import LENGTHS, TARGET_RECALL, HasAttributes
from .._validation import check_lengths, check_outcomes
from ..engine._grid import grid_columns
from ..engine._grid_rules import recall_at, recall_table, required_columns, snap
from ..evaluation._methods import OURS
from ..model._tree import grid_settings
from ._base import (
    AXES,
    CMAP,
    HEADROOM,
    LENGTH_LABEL,
    NAME,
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
    validated,
    vector,
)

# What from_report reads of a report.
_REPORT = HasAttributes(
    "a ProtocolReport",
    ["test_recall", "lengths", "target_recall", "query_start", "required_lengths"],
)


def _lengths_of(values, name, shape=None):
    """Per-chunk (1-D) or per-query (2-D) sequence lengths, positive integers; ``shape`` is
    that of per-query lengths, or the number of chunks first."""
    array = np.asarray(values)
    if array.ndim == 2:
        if shape is not None and array.shape != tuple(shape):
            raise ValueError(f"{name} must have shape {tuple(shape)}, got {array.shape}")
        return chunk_lengths(array.ravel(), name).reshape(array.shape)
    return chunk_lengths(array, name, None if shape is None else shape[0])


class LengthProfileDisplay(Display):
    """The predicted length along the route and the recall it achieves (the paper's Fig. 1).

    One bar per chunk at its window start frame: as high as the Recall@1 reached at the
    predicted length, coloured by that length, with the target as a black dotted line and,
    optionally, the required length as a thin line on a second y axis. Per-query lengths
    (one per query of each chunk, as :class:`~skvprseq.QueryAdaptiveLength` predicts) work
    too: a bar is then as high as the chunk's recall with each query at its own length,
    coloured by the median of its queries' lengths, and the second axis also shows the mean
    length of its queries. Create it with :meth:`from_estimator`, :meth:`from_report` or
    :meth:`from_predictions`; the parameters are stored as attributes.

    Parameters
    ----------
    predicted_lengths : ndarray of int, shape (n_chunks,) or (n_chunks, query_size)
        One length per chunk, or per query.
    recall_at_predicted : ndarray of shape (n_chunks,)
        Recall@1 of each chunk at its predicted length(s).
    lengths : ndarray of int
        The length grid (the colour scale).
    positions : ndarray of shape (n_chunks,) or None
        Window start frame of each chunk; None places the chunks by index.
    target_recall : float or None
        Target Recall@1 the chunks are measured against, or None.
    required_lengths : ndarray of int, shape (n_chunks,), or None
        The length each chunk needs, or None.
    name : str or None, default=None
        Title of the axes.

    Attributes
    ----------
    bars_ : matplotlib.collections.PolyCollection
        One rectangle per chunk.
    target_line_ : matplotlib.lines.Line2D or None
    required_line_ : matplotlib.lines.Line2D or None
        The required lengths, on ``ax2_``.
    mean_line_ : matplotlib.lines.Line2D or None
        With per-query lengths: the mean length of each chunk's queries, on ``ax2_``.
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

    @validated({"ax": AXES, "cmap": CMAP, "show_required": ["boolean"]})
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
        per_query = self.predicted_lengths.ndim == 2
        chunk_length = self.predicted_lengths
        if per_query:
            chunk_length = snap(np.median(self.predicted_lengths, axis=1), self.lengths)
        colors = colormap(norm(chunk_length))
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
        label = ("median of the queries' " if per_query else "predicted ") + LENGTH_LABEL
        self.colorbar_ = colorbar(ax, colormap, norm, label, self.lengths)
        ax.set(ylabel=RECALL_LABEL + " at the predicted length", ylim=(0, HEADROOM))
        ax.set_yticks(np.linspace(0, 1, 6))
        self.ax2_ = self.required_line_ = self.mean_line_ = None
        legend_ax = ax
        if per_query or (show_required and self.required_lengths is not None):
            self.ax2_ = legend_ax = ax.twinx()
            self.ax2_.set(ylabel=LENGTH_LABEL, ylim=(0, HEADROOM * self.lengths[-1]))
            length_ticks(self.ax2_.yaxis, self.lengths)
        if per_query:
            (self.mean_line_,) = self.ax2_.plot(
                x,
                self.predicted_lengths.mean(axis=1),
                color="black",
                linewidth=0.9,
                alpha=0.8,
                label="mean length of the chunk's queries",
            )
            handles.append(self.mean_line_)
        if show_required and self.required_lengths is not None:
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
        if handles:
            legend_ax.legend(handles=handles, loc="upper center", ncols=2, fontsize="small")
        return self._finish(ax)

    @classmethod
    @validated(
        {
            "modulator": [
                HasAttributes(
                    "a fitted SeqLengthModulator, FixedSeqLength or QueryAdaptiveLength",
                    ["predict"],
                )
            ],
            # What the modulator's predict accepts, which checks it.
            "X": "no_validation",
            "Y": ["array-like"],
            "positions": ["array-like", None],
            "ax": AXES,
        }
    )
    def from_estimator(cls, modulator, X, Y, *, positions=None, ax=None, **kwargs):
        """Predict the lengths of ``X`` with a fitted modulator and draw them.

        Parameters
        ----------
        modulator : estimator
            A fitted :class:`~skvprseq.SeqLengthModulator`,
            :class:`~skvprseq.FixedSeqLength` or :class:`~skvprseq.QueryAdaptiveLength` (or
            a search wrapping one): ``predict(X)`` returns grid lengths, ``target_recall``
            and ``lengths`` give the target and grid.
        X : chunk windows, or per-query confidences
            What ``modulator.predict`` accepts, one entry per chunk.
        Y : array-like of shape (n_chunks, n_lengths) or (n_chunks, query_size, n_lengths)
            Recall table of the chunks of ``X``, columns ``lengths``; for per-query lengths,
            the per-query outcomes ``correct``.
        positions : array-like of shape (n_chunks,), optional
            Window start frame of each chunk (e.g. ``chunks.query_start``).
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        **kwargs
            ``name``, the title of the axes, and the keyword arguments of
            :meth:`plot`.

        Returns
        -------
        display : LengthProfileDisplay
        """
        target_recall, lengths = grid_settings(modulator)
        return cls._from_outcomes(
            modulator.predict(X), Y, lengths, target_recall, positions=positions, ax=ax, **kwargs
        )

    @classmethod
    @validated({"report": [_REPORT], "method": [str], "ax": AXES})
    def from_report(cls, report, *, method=OURS, ax=None, **kwargs):
        """Draw the lengths a method of a protocol report uses on the test chunks.

        Parameters
        ----------
        report : ProtocolReport
            From :func:`~skvprseq.paper_protocol` (any object with ``predicted_lengths``,
            ``test_recall``, ``lengths``, ``target_recall``, ``query_start`` and
            ``required_lengths``; ``test_lengths`` and ``test_correct`` for other methods).
        method : str, default="Ours"
            The row whose lengths to draw, one of ``report.test_lengths`` (such as
            ``"Adaptive (query)"``, whose lengths are per query).
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        **kwargs
            ``name``, the title of the axes (by default the report's name), and the
            keyword arguments of :meth:`plot`.

        Returns
        -------
        display : LengthProfileDisplay
        """
        kwargs.setdefault("name", getattr(report, "name", None) or None)
        available = getattr(report, "test_lengths", {}) or {OURS: report.predicted_lengths}
        if method not in available:
            raise ValueError(f"method must be one of {sorted(available)}, got {method!r}")
        predicted = np.asarray(available[method])
        return cls._from_outcomes(
            predicted,
            report.test_correct if predicted.ndim == 2 else report.test_recall,
            report.lengths,
            report.target_recall,
            positions=report.query_start,
            required_lengths=report.required_lengths,
            ax=ax,
            **kwargs,
        )

    @classmethod
    def _from_outcomes(
        cls, predicted, Y, lengths, target_recall, *, positions, required_lengths=None, **kwargs
    ):
        lengths = check_lengths(lengths)
        Y = check_outcomes(Y, lengths)
        predicted = _lengths_of(predicted, "predicted_lengths", Y.shape[: Y.ndim - 1])
        columns = grid_columns(predicted, lengths)
        if required_lengths is None:
            required_lengths = lengths[required_columns(recall_table(Y), target_recall)]
        return cls.from_predictions(
            predicted,
            recall_at(Y, columns),
            positions=positions,
            target_recall=target_recall,
            required_lengths=required_lengths,
            lengths=lengths,
            **kwargs,
        )

    @classmethod
    @validated(
        {
            "predicted_lengths": ["array-like"],
            "recall_at_predicted": ["array-like"],
            "positions": ["array-like", None],
            "target_recall": [TARGET_RECALL, None],
            "required_lengths": ["array-like", None],
            "lengths": [*LENGTHS, None],
            "name": NAME,
            "ax": AXES,
        }
    )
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
        predicted_lengths : array-like of int, shape (n_chunks,) or (n_chunks, query_size)
            The length used for each chunk, or for each query of each chunk.
        recall_at_predicted : array-like of shape (n_chunks,)
            Recall@1 of each chunk at that length (those lengths), in [0, 1].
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
            Axes to draw on; a new figure when None.
        **kwargs
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : LengthProfileDisplay
        """
        predicted = _lengths_of(predicted_lengths, "predicted_lengths")
        n_chunks = len(predicted)
        recall = vector(recall_at_predicted, "recall_at_predicted", n_chunks)
        if recall.min() < 0 or recall.max() > 1:
            raise ValueError("recall_at_predicted must hold recall values in [0, 1]")
        if required_lengths is not None:
            required_lengths = chunk_lengths(required_lengths, "required_lengths", n_chunks)
        lengths = length_grid(
            lengths, predicted_lengths=predicted.ravel(), required_lengths=required_lengths
        )
        display = cls(
            predicted_lengths=predicted,
            recall_at_predicted=recall,
            lengths=lengths,
            positions=None if positions is None else vector(positions, "positions", n_chunks),
            target_recall=None if target_recall is None else float(target_recall),
            required_lengths=required_lengths,
            name=name,
        )
        return display.plot(ax=ax, **kwargs)
