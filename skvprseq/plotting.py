"""The paper's figures as scikit-learn style ``*Display`` classes; matplotlib is optional.

Each display has ``from_*`` class methods that check the data and draw it, and ``plot(ax=None,
...)``, which draws on ``ax`` (a new figure when None), stores the artists, ``ax_`` and
``figure_``, and returns the display. Nothing here calls ``plt.show()``. Install matplotlib
with ``pip install "skvprseq[plot]"``.
"""

import numpy as np
from sklearn.utils._plotting import _validate_style_kwargs

from ._metrics import _settings
from ._sweep import required_lengths as _required_lengths
from ._validation import (
    check_int,
    check_lengths,
    check_numeric_array,
    check_real,
    check_recall_table,
    check_target_recall,
)

__all__ = [
    "AMIScoresDisplay",
    "LengthProfileDisplay",
    "OperatingCurveDisplay",
    "RecallSweepDisplay",
    "RequiredLengthDisplay",
]

LENGTH_LABEL = "sequence length (frames)"
POSITION_LABEL = "chunk (query frame of window start)"
INDEX_LABEL = "chunk (index)"
RECALL_LABEL = "Recall@1"
SECTS_LABEL = "Sects % (chunks meeting the target)"
ABLATION = "Ours (no feat. sel.)"
TARGET_STYLE = {"color": "black", "linestyle": ":", "linewidth": 1.5, "zorder": 4}
# Axes whose data fill the whole height get this much headroom, so the legend, placed at the
# top, covers no data.
HEADROOM = 1.3


def _axes(ax, caller, figsize=None):
    """``ax``, or the axes of a new figure; the one place that imports pyplot."""
    try:
        import matplotlib.pyplot as plt
    except ImportError as error:
        raise ImportError(
            f'{caller} requires matplotlib, an optional dependency: pip install "skvprseq[plot]"'
        ) from error
    if ax is None:
        _, ax = plt.subplots(figsize=figsize, layout="constrained")
    return ax


def _length_scale(lengths, cmap):
    """One colour per grid length: a resampled colormap and the norm mapping a length to it."""
    from matplotlib import colormaps
    from matplotlib.colors import BoundaryNorm

    lengths = np.asarray(lengths, dtype=np.float64)
    if len(lengths) == 1:
        edges = lengths[0] + np.array([-1.0, 1.0])
    else:
        middles = (lengths[1:] + lengths[:-1]) / 2
        edges = np.concatenate(
            [[2 * lengths[0] - middles[0]], middles, [2 * lengths[-1] - middles[-1]]]
        )
    return colormaps.get_cmap(cmap).resampled(len(lengths)), BoundaryNorm(edges, len(lengths))


def _colorbar(ax, cmap, norm, label, lengths=None):
    """An opaque colour scale (even when the artists are translucent); for a length grid, one
    tick per length, at most 12."""
    from matplotlib.cm import ScalarMappable

    ticks = None if lengths is None else np.asarray(lengths)[:: -(-len(lengths) // 12)]
    mappable = ScalarMappable(norm=norm, cmap=cmap)
    return ax.figure.colorbar(mappable, ax=ax, ticks=ticks, spacing="uniform", label=label)


def _vector(values, name, size=None):
    """A finite 1-D float array, optionally of ``size`` entries (one per chunk)."""
    array = check_numeric_array(values, name, ndim=1, dtype=np.float64)
    if array.size == 0:
        raise ValueError(f"{name} must hold at least one value, got an empty array")
    if size is not None and array.shape[0] != size:
        raise ValueError(f"{name} must hold one value per chunk ({size}), got {array.shape[0]}")
    return array


def _chunk_lengths(values, name, size=None):
    """Per-chunk sequence lengths: positive integers."""
    values = _vector(values, name, size)
    if np.any(values < 1) or np.any(values != np.round(values)):
        raise ValueError(f"{name} must hold positive integer sequence lengths")
    return values.astype(np.int64)


def _length_grid(lengths, **per_chunk):
    """The checked grid ``lengths``, which every given array of ``per_chunk`` must stay on; by
    default (``lengths=None``) the distinct values of those arrays."""
    given = {name: values for name, values in per_chunk.items() if values is not None}
    if lengths is None:
        return np.unique(np.concatenate(list(given.values())))
    lengths = check_lengths(lengths)
    for name, values in given.items():
        off_grid = ~np.isin(values, lengths)
        if off_grid.any():
            raise ValueError(
                f"{name} must be lengths of the grid {lengths.tolist()}, got "
                f"{np.unique(values[off_grid])[:5].tolist()}"
            )
    return lengths


def _route(ax, positions, n_chunks):
    """x of each chunk along the route, with the axis label that says what it is."""
    if positions is None:
        ax.set_xlabel(INDEX_LABEL)
        return np.arange(n_chunks)
    ax.set_xlabel(POSITION_LABEL)
    return positions


def _bars(ax, x, heights, colors, kwargs):
    """One rectangle per bar, all in one collection: ``Axes.bar`` makes an artist per bar,
    which for the thousands of chunks or features of a real route is 15 times slower."""
    from matplotlib.collections import PolyCollection

    gaps = np.diff(np.unique(x))
    half = (gaps.min() if gaps.size else 1.0) / 2
    left, right, base = x - half, x + half, np.zeros_like(heights)
    corners = ((left, base), (left, heights), (right, heights), (right, base))
    style = _validate_style_kwargs({"facecolor": colors, "linewidth": 0}, kwargs)
    bars = ax.add_collection(
        PolyCollection(np.stack([np.column_stack(c) for c in corners], 1), **style)
    )
    ax.autoscale_view()
    return bars


def _length_ticks(axis, lengths):
    if len(lengths) <= 12:
        axis.set_ticks(lengths)


class RecallSweepDisplay:
    """Recall@1 against sequence length, one line per chunk (the paper's Fig. 2a).

    Thin lines show each chunk's recall at each length, coloured by the chunk's required
    length (or its position along the route); the bold line is the mean over all chunks and
    the black dotted line the target. Create it with :meth:`from_sweep` or
    :meth:`from_predictions`; the parameters are stored as attributes.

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

    Attributes
    ----------
    lines_ : matplotlib.collections.LineCollection
        The chunks' lines (those of ``shown_``).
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
        self, *, recall, lengths, target_recall=None, required_lengths=None, positions=None
    ):
        self.recall = recall
        self.lengths = lengths
        self.target_recall = target_recall
        self.required_lengths = required_lengths
        self.positions = positions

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
        if color_by not in ("required_length", "position"):
            raise ValueError(f"color_by must be 'required_length' or 'position', got {color_by!r}")
        if color_by == "required_length" and self.required_lengths is None:
            raise ValueError("color_by='required_length' needs a target_recall")
        n_chunks = len(self.recall)
        self.shown_ = np.arange(n_chunks)
        if max_lines is not None and n_chunks > check_int(max_lines, "max_lines", minimum=1):
            self.shown_ = np.unique(np.linspace(0, n_chunks - 1, max_lines).round().astype(int))
        ax = _axes(ax, "RecallSweepDisplay.plot")
        from matplotlib.collections import LineCollection
        from matplotlib.colors import Normalize

        if color_by == "required_length":
            values = self.required_lengths
            colormap, norm = _length_scale(self.lengths, cmap)
        else:
            values = np.arange(n_chunks) if self.positions is None else self.positions
            colormap, norm = cmap, Normalize(values.min(), values.max())
        segments = np.stack(np.broadcast_arrays(self.lengths, self.recall[self.shown_]), axis=-1)
        label = f"chunks ({len(self.shown_)} of {n_chunks} shown)"
        style = _validate_style_kwargs({"linewidth": 0.8, "alpha": 0.35, "label": label}, kwargs)
        self.lines_ = ax.add_collection(
            LineCollection(segments, array=values[self.shown_], cmap=colormap, norm=norm, **style)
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
            self.colorbar_ = _colorbar(ax, colormap, norm, "required " + LENGTH_LABEL, self.lengths)
        else:
            label = INDEX_LABEL if self.positions is None else POSITION_LABEL
            self.colorbar_ = _colorbar(ax, colormap, norm, label)
        ax.set(xlabel=LENGTH_LABEL, ylabel=RECALL_LABEL, ylim=(0, HEADROOM))
        ax.set_xlim(self.lengths[0] - 0.5, self.lengths[-1] + 0.5)
        _length_ticks(ax.xaxis, self.lengths)
        ax.set_yticks(np.linspace(0, 1, 6))
        ax.legend(loc="upper center", ncols=3, fontsize="small")
        self.ax_, self.figure_ = ax, ax.figure
        return self

    @classmethod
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
        **kwargs
            Keyword arguments of :meth:`plot`.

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
    def from_predictions(
        cls, recall, lengths, *, target_recall=None, positions=None, ax=None, **kwargs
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
        ax : matplotlib Axes, default=None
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
            target_recall = check_target_recall(target_recall)
            required = _required_lengths(recall, lengths, target_recall=target_recall)
        if positions is not None:
            positions = _vector(positions, "positions", len(recall))
        display = cls(
            recall=recall,
            lengths=lengths,
            target_recall=target_recall,
            required_lengths=required,
            positions=positions,
        )
        return display.plot(ax=ax, **kwargs)


class RequiredLengthDisplay:
    """The sequence length each chunk needs, along the route (the paper's Fig. 2b).

    One bar per chunk at its window start frame, as high as and coloured by the smallest
    length that reaches the target (or, where none does, the length with the best recall),
    with the median as a dashed line. Create it with :meth:`from_sweep` or
    :meth:`from_predictions`; the parameters are stored as attributes.

    Parameters
    ----------
    required_lengths : ndarray of int, shape (n_chunks,)
    lengths : ndarray of int
        The length grid (the colour scale).
    positions : ndarray of shape (n_chunks,) or None
        Window start frame of each chunk; None places the chunks by index.
    target_recall : float or None
        The target the lengths reach, shown in the legend.

    Attributes
    ----------
    bars_ : matplotlib.collections.PolyCollection
        One rectangle per chunk.
    median_line_ : matplotlib.lines.Line2D
    colorbar_ : matplotlib.colorbar.Colorbar
    ax_ : matplotlib.axes.Axes
    figure_ : matplotlib.figure.Figure

    Examples
    --------
    >>> from skvprseq.plotting import RequiredLengthDisplay
    >>> display = RequiredLengthDisplay.from_predictions([1, 3, 3, 9, 5],
    ...                                                  positions=[0, 5, 10, 15, 20])
    >>> len(display.bars_.get_paths()), display.median_line_.get_ydata()[0]
    (5, 3.0)
    """

    def __init__(self, *, required_lengths, lengths, positions=None, target_recall=None):
        self.required_lengths = required_lengths
        self.lengths = lengths
        self.positions = positions
        self.target_recall = target_recall

    def plot(self, ax=None, *, cmap="viridis", **kwargs):
        """Draw the required lengths.

        Parameters
        ----------
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        cmap : str or matplotlib Colormap, default="viridis"
            Colormap of the lengths.
        **kwargs
            Passed to the bars' :class:`~matplotlib.collections.PolyCollection`.

        Returns
        -------
        display : RequiredLengthDisplay
        """
        ax = _axes(ax, "RequiredLengthDisplay.plot")
        x = _route(ax, self.positions, len(self.required_lengths))
        colormap, norm = _length_scale(self.lengths, cmap)
        colors = colormap(norm(self.required_lengths))
        self.bars_ = _bars(ax, x, self.required_lengths.astype(np.float64), colors, kwargs)
        median = float(np.median(self.required_lengths))
        self.median_line_ = ax.axhline(
            median, color="black", linestyle="--", linewidth=1, label=f"median = {median:g}"
        )
        self.colorbar_ = _colorbar(ax, colormap, norm, LENGTH_LABEL, self.lengths)
        ax.set_ylabel("required " + LENGTH_LABEL)
        ax.set_ylim(0, HEADROOM * self.lengths[-1])
        _length_ticks(ax.yaxis, self.lengths)
        title = None if self.target_recall is None else f"target Recall@1 = {self.target_recall:g}"
        ax.legend(loc="upper right", title=title, fontsize="small", title_fontsize="small")
        self.ax_, self.figure_ = ax, ax.figure
        return self

    @classmethod
    def from_sweep(cls, sweep, *, target_recall, ax=None, **kwargs):
        """Draw the lengths a :class:`~skvprseq.SweepResult` requires for ``target_recall``.

        Parameters
        ----------
        sweep : SweepResult
            From :func:`~skvprseq.sequence_sweep`.
        target_recall : float
            Target Recall@1, in (0, 1].
        ax : matplotlib Axes, default=None
        **kwargs
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : RequiredLengthDisplay
        """
        return cls.from_predictions(
            sweep.required_lengths(check_target_recall(target_recall)),
            positions=getattr(sweep.chunks, "query_start", None),
            lengths=sweep.lengths,
            target_recall=target_recall,
            ax=ax,
            **kwargs,
        )

    @classmethod
    def from_predictions(
        cls,
        required_lengths,
        *,
        positions=None,
        lengths=None,
        target_recall=None,
        ax=None,
        **kwargs,
    ):
        """Draw given required lengths.

        Parameters
        ----------
        required_lengths : array-like of int, shape (n_chunks,)
            The length each chunk needs (e.g. from :func:`~skvprseq.required_lengths`).
        positions : array-like of shape (n_chunks,), optional
            Window start frame of each chunk; by default the chunk index.
        lengths : array-like of int, optional
            The length grid of the colour scale; by default the distinct required lengths.
            When given, every required length must be one of it.
        target_recall : float, optional
            The target the lengths reach, shown in the legend.
        ax : matplotlib Axes, default=None
        **kwargs
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : RequiredLengthDisplay
        """
        required = _chunk_lengths(required_lengths, "required_lengths")
        lengths = _length_grid(lengths, required_lengths=required)
        if positions is not None:
            positions = _vector(positions, "positions", len(required))
        if target_recall is not None:
            target_recall = check_target_recall(target_recall)
        display = cls(
            required_lengths=required,
            lengths=lengths,
            positions=positions,
            target_recall=target_recall,
        )
        return display.plot(ax=ax, **kwargs)


def _is_selector(estimator):
    return all(hasattr(estimator, name) for name in ("scores_", "alpha", "get_support"))


def _find_selector(estimator):
    """The fitted AMI selector inside a selector, a pipeline, a modulator or a search; or None."""
    if _is_selector(estimator):
        return estimator
    for name in ("best_estimator_", "estimator_"):
        if hasattr(estimator, name):
            return _find_selector(getattr(estimator, name))
    for _, step in getattr(estimator, "steps", ()):
        found = _find_selector(step)
        if found is not None:
            return found
    return None


class AMIScoresDisplay:
    """The AMI score of every feature with the required length, and the threshold (Fig. 3a).

    One bar per feature, the selected ones highlighted, the threshold ``alpha`` as a dashed
    line. Create it with :meth:`from_estimator` or :meth:`from_predictions`; the parameters
    are stored as attributes.

    Parameters
    ----------
    scores : ndarray of shape (n_features,)
        AMI score of each feature.
    alpha : float
        The selection threshold.
    support : ndarray of bool, shape (n_features,)
        Which features are selected.

    Attributes
    ----------
    bars_ : matplotlib.collections.PolyCollection
        One rectangle per feature, in the drawn order.
    order_ : ndarray of int
        Feature index of each bar.
    threshold_line_ : matplotlib.lines.Line2D
    ax_ : matplotlib.axes.Axes
    figure_ : matplotlib.figure.Figure

    Examples
    --------
    >>> from skvprseq.plotting import AMIScoresDisplay
    >>> display = AMIScoresDisplay.from_predictions([0.05, 0.3, 0.2, 0.01], alpha=0.125)
    >>> display.order_.tolist(), display.threshold_line_.get_ydata()[0]
    ([1, 2, 0, 3], 0.125)
    """

    def __init__(self, *, scores, alpha, support):
        self.scores = scores
        self.alpha = alpha
        self.support = support

    def plot(
        self,
        ax=None,
        *,
        order="descending",
        selected_color="tab:orange",
        other_color="tab:gray",
        **kwargs,
    ):
        """Draw the scores.

        Parameters
        ----------
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        order : {"descending", "feature"}, default="descending"
            Bars sorted by score (best first), or in feature order.
        selected_color, other_color : matplotlib colour
            Colours of the selected and of the other features.
        **kwargs
            Passed to the bars' :class:`~matplotlib.collections.PolyCollection`.

        Returns
        -------
        display : AMIScoresDisplay
        """
        if order not in ("descending", "feature"):
            raise ValueError(f"order must be 'descending' or 'feature', got {order!r}")
        ax = _axes(ax, "AMIScoresDisplay.plot")
        from matplotlib.patches import Patch

        n_features = len(self.scores)
        self.order_ = (
            np.argsort(-self.scores, kind="stable")
            if order == "descending"
            else np.arange(n_features)
        )
        selected = self.support[self.order_]
        color = np.where(selected, selected_color, other_color)
        self.bars_ = _bars(ax, np.arange(n_features), self.scores[self.order_], color, kwargs)
        self.threshold_line_ = ax.axhline(
            self.alpha,
            color="black",
            linestyle="--",
            linewidth=1.2,
            label=f"alpha = {self.alpha:g}",
        )
        handles = [
            Patch(color=selected_color, label=f"selected ({selected.sum()} of {n_features})"),
            Patch(color=other_color, label="not selected"),
            self.threshold_line_,
        ]
        ax.legend(handles=handles, loc="upper right", fontsize="small")
        where = "sorted by AMI score" if order == "descending" else "index"
        ax.set(xlabel=f"feature ({where})", ylabel="AMI score with the required length")
        ax.set_xlim(-0.5 - 0.01 * n_features, n_features - 0.5 + 0.01 * n_features)
        top = max(float(self.scores.max()), self.alpha)
        ax.set_ylim(min(0.0, float(self.scores.min()) * 1.1), HEADROOM * top if top > 0 else 1.0)
        self.ax_, self.figure_ = ax, ax.figure
        return self

    @classmethod
    def from_estimator(cls, estimator, *, ax=None, **kwargs):
        """Draw the scores of a fitted :class:`~skvprseq.AMIFeatureSelector`.

        Parameters
        ----------
        estimator : estimator
            A fitted ``AMIFeatureSelector`` (or any selector with ``scores_``, ``alpha`` and
            ``get_support()``), a fitted pipeline holding one, a fitted
            :class:`~skvprseq.SeqLengthModulator` (its ``estimator_``), or a fitted search
            over one of these (its ``best_estimator_``).
        ax : matplotlib Axes, default=None
        **kwargs
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : AMIScoresDisplay
        """
        selector = _find_selector(estimator)
        if selector is None:
            raise TypeError(
                "estimator must be a fitted AMIFeatureSelector, a fitted pipeline holding one, "
                f"or a fitted SeqLengthModulator around such a pipeline; got "
                f"{type(estimator).__name__} with no fitted selector (call fit first?)"
            )
        return cls.from_predictions(
            selector.scores_,
            alpha=selector.alpha,
            support=selector.get_support(),
            ax=ax,
            **kwargs,
        )

    @classmethod
    def from_predictions(cls, scores, *, alpha, support=None, ax=None, **kwargs):
        """Draw given scores.

        Parameters
        ----------
        scores : array-like of shape (n_features,)
            AMI score of each feature.
        alpha : float
            The threshold, >= 0.
        support : array-like of bool, shape (n_features,), optional
            The selected features; by default ``scores > alpha``.
        ax : matplotlib Axes, default=None
        **kwargs
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : AMIScoresDisplay
        """
        scores = _vector(scores, "scores")
        alpha = check_real(alpha, "alpha", low=0.0)
        if support is None:
            support = scores > alpha
        else:
            support = np.asarray(support)
            if support.dtype != bool or support.shape != scores.shape:
                raise ValueError(
                    f"support must be a boolean mask of shape {scores.shape} like scores, got "
                    f"dtype {support.dtype} and shape {support.shape}"
                )
        return cls(scores=scores, alpha=alpha, support=support).plot(ax=ax, **kwargs)


def _point(value, name):
    """An operating point ``(median_length, sects)``, as two floats."""
    point = check_numeric_array(value, name, dtype=np.float64)
    if point.shape != (2,):
        raise ValueError(f"{name} must be a pair (median_length, sects), got {value!r}")
    check_real(point[0], f"{name}'s median_length", low=0.0, low_open=True)
    check_real(point[1], f"{name}'s sects", low=0.0, high=100.0)
    return float(point[0]), float(point[1])


class OperatingCurveDisplay:
    """Sects % of every fixed sequence length, and where the learned lengths land (the
    RobotCar-Dusk figure of the paper).

    The operating curve joins the Sects % of the fixed lengths; Ours is the point (median
    predicted length, Sects %), above the curve when it beats the fixed lengths of the same
    median length. Other methods (the ablation, a model trained on another traverse, a
    baseline) are extra labelled points. Create it with :meth:`from_report` or
    :meth:`from_predictions`; the parameters are stored as attributes.

    Parameters
    ----------
    lengths : ndarray of int, shape (n_lengths,)
    fixed_sects : ndarray of shape (n_lengths,)
        Sects % of each fixed length.
    ours : tuple of (float, float)
        Our ``(median_length, sects)``.
    others : dict of str to (float, float)
        More labelled ``(median_length, sects)`` points.

    Attributes
    ----------
    curve_ : matplotlib.lines.Line2D
        The operating curve.
    ours_ : matplotlib.lines.Line2D
        Our point.
    others_ : dict of str to matplotlib.lines.Line2D
        The other points.
    fill_ : matplotlib.collections.PolyCollection or None
        The region above the curve, when shaded.
    ax_ : matplotlib.axes.Axes
    figure_ : matplotlib.figure.Figure

    Examples
    --------
    >>> from skvprseq.plotting import OperatingCurveDisplay
    >>> display = OperatingCurveDisplay.from_predictions(
    ...     [1, 3, 5, 7], [20.0, 45.0, 60.0, 70.0], ours=(4, 66.0),
    ...     others={"Ours (no feat. sel.)": (5, 58.0)})
    >>> display.ours_.get_xydata().tolist()
    [[4.0, 66.0]]
    """

    def __init__(self, *, lengths, fixed_sects, ours, others=None):
        self.lengths = lengths
        self.fixed_sects = fixed_sects
        self.ours = ours
        self.others = others

    def plot(self, ax=None, *, shade=True, **kwargs):
        """Draw the operating curve and the points.

        Parameters
        ----------
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        shade : bool, default=True
            Shade the region above the curve, where a point beats the fixed lengths.
        **kwargs
            Passed to :meth:`matplotlib.axes.Axes.plot` for the curve.

        Returns
        -------
        display : OperatingCurveDisplay
        """
        # Wider than the default, for the legend beside the axes.
        ax = _axes(ax, "OperatingCurveDisplay.plot", figsize=(9, 4.8))
        style = _validate_style_kwargs(
            {"color": "tab:blue", "marker": "o", "label": "fixed lengths (operating curve)"}, kwargs
        )
        (self.curve_,) = ax.plot(self.lengths, self.fixed_sects, **style)
        self.fill_ = None
        if shade:
            self.fill_ = ax.fill_between(
                self.lengths,
                self.fixed_sects,
                100,
                color=self.curve_.get_color(),
                alpha=0.08,
                linewidth=0,
                label="above the operating curve",
            )
        median, sects = self.ours
        (self.ours_,) = ax.plot(
            [median],
            [sects],
            linestyle="none",
            marker="*",
            markersize=16,
            color="tab:red",
            markeredgecolor="black",
            zorder=5,
            label=f"Ours ({sects:.1f} % at length {median:g})",
        )
        self.others_ = {}
        markers = "sD^vPX<>"
        colors = ["tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive"]
        for i, (name, (median, sects)) in enumerate((self.others or {}).items()):
            (self.others_[name],) = ax.plot(
                [median],
                [sects],
                linestyle="none",
                marker=markers[i % len(markers)],
                markersize=9,
                color=colors[i % len(colors)],
                markeredgecolor="black",
                zorder=4,
                label=f"{name} ({sects:.1f} % at length {median:g})",
            )
        ax.set(
            xlabel="sequence length (frames; the median for learned lengths)", ylabel=SECTS_LABEL
        )
        _length_ticks(ax.xaxis, self.lengths)
        ax.set_ylim(top=102)
        # Points may fall anywhere, above or below the curve: keep the legend off the axes.
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1), borderaxespad=0, fontsize="small")
        self.ax_, self.figure_ = ax, ax.figure
        return self

    @classmethod
    def from_report(
        cls, report, *, baselines=("Fixed (Train Len)",), others=None, ax=None, **kwargs
    ):
        """Draw the operating curve of a protocol report, with Ours and the ablation.

        Parameters
        ----------
        report : ProtocolReport
            From :func:`~skvprseq.paper_protocol` (any object with ``lengths``,
            ``operating_curve``, ``row(name)`` returning rows with ``sects`` and
            ``median_length``, and ``ablation``, None or holding the row
            ``"Ours (no feat. sel.)"``).
        baselines : sequence of str, default=("Fixed (Train Len)",)
            Report rows to mark as extra points; rows without a value (NaN) are skipped.
        others : dict of str to (float, float), optional
            More labelled ``(median_length, sects)`` points, e.g. a model trained on another
            traverse pair.
        ax : matplotlib Axes, default=None
        **kwargs
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : OperatingCurveDisplay
        """
        owners = dict.fromkeys(baselines, report)
        ablation = getattr(report, "ablation", None)
        if ablation is not None:
            # A ProtocolReport finds the ablation's rows itself; other reports may nest them.
            owners = {ABLATION: ablation if hasattr(ablation, "row") else report, **owners}
        points = {}
        for name, owner in owners.items():
            row = owner.row(name)
            if np.isfinite(row.median_length) and np.isfinite(row.sects):
                points[name] = (row.median_length, row.sects)
        points.update(others or {})
        ours = report.row("Ours")
        return cls.from_predictions(
            report.lengths,
            report.operating_curve,
            ours=(ours.median_length, ours.sects),
            others=points,
            ax=ax,
            **kwargs,
        )

    @classmethod
    def from_predictions(cls, lengths, fixed_sects, *, ours, others=None, ax=None, **kwargs):
        """Draw given Sects % values.

        Parameters
        ----------
        lengths : array-like of int, shape (n_lengths,)
            The fixed lengths, strictly increasing.
        fixed_sects : array-like of shape (n_lengths,)
            Sects % (0-100) of each fixed length.
        ours : tuple of (float, float)
            Our ``(median_length, sects)``.
        others : dict of str to (float, float), optional
            More labelled ``(median_length, sects)`` points.
        ax : matplotlib Axes, default=None
        **kwargs
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : OperatingCurveDisplay
        """
        lengths = check_lengths(lengths)
        fixed_sects = _vector(fixed_sects, "fixed_sects")
        if fixed_sects.shape != lengths.shape:
            raise ValueError(
                f"fixed_sects must hold one Sects % per length ({len(lengths)}), got "
                f"{len(fixed_sects)}"
            )
        if fixed_sects.min() < 0 or fixed_sects.max() > 100:
            raise ValueError("fixed_sects must hold percentages in [0, 100]")
        if others is not None and not isinstance(others, dict):
            raise TypeError(
                f"others must be a dict of label to (median_length, sects), got {others!r}"
            )
        others = {
            str(name): _point(point, f"others[{name!r}]") for name, point in (others or {}).items()
        }
        display = cls(
            lengths=lengths, fixed_sects=fixed_sects, ours=_point(ours, "ours"), others=others
        )
        return display.plot(ax=ax, **kwargs)


class LengthProfileDisplay:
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
    ):
        self.predicted_lengths = predicted_lengths
        self.recall_at_predicted = recall_at_predicted
        self.lengths = lengths
        self.positions = positions
        self.target_recall = target_recall
        self.required_lengths = required_lengths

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
        ax = _axes(ax, "LengthProfileDisplay.plot")
        x = _route(ax, self.positions, len(self.predicted_lengths))
        colormap, norm = _length_scale(self.lengths, cmap)
        colors = colormap(norm(self.predicted_lengths))
        self.bars_ = _bars(ax, x, self.recall_at_predicted, colors, kwargs)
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
        self.colorbar_ = _colorbar(ax, colormap, norm, "predicted " + LENGTH_LABEL, self.lengths)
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
            _length_ticks(self.ax2_.yaxis, self.lengths)
        if handles:
            legend_ax.legend(handles=handles, loc="upper center", ncols=2, fontsize="small")
        self.ax_, self.figure_ = ax, ax.figure
        return self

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
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : LengthProfileDisplay
        """
        target_recall, lengths = _settings(modulator)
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
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : LengthProfileDisplay
        """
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
        predicted = _chunk_lengths(predicted, "predicted_lengths", len(Y))
        _length_grid(lengths, predicted_lengths=predicted)
        if required_lengths is None:
            required_lengths = _required_lengths(Y, lengths, target_recall=target_recall)
        return cls.from_predictions(
            predicted,
            Y[np.arange(len(Y)), np.searchsorted(lengths, predicted)],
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
        ax : matplotlib Axes, default=None
        **kwargs
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : LengthProfileDisplay
        """
        predicted = _chunk_lengths(predicted_lengths, "predicted_lengths")
        n_chunks = len(predicted)
        recall = _vector(recall_at_predicted, "recall_at_predicted", n_chunks)
        if recall.min() < 0 or recall.max() > 1:
            raise ValueError("recall_at_predicted must hold recall values in [0, 1]")
        if required_lengths is not None:
            required_lengths = _chunk_lengths(required_lengths, "required_lengths", n_chunks)
        lengths = _length_grid(
            lengths, predicted_lengths=predicted, required_lengths=required_lengths
        )
        display = cls(
            predicted_lengths=predicted,
            recall_at_predicted=recall,
            lengths=lengths,
            positions=None if positions is None else _vector(positions, "positions", n_chunks),
            target_recall=None if target_recall is None else check_target_recall(target_recall),
            required_lengths=required_lengths,
        )
        return display.plot(ax=ax, **kwargs)
