"""RequiredLengthDisplay: the length each chunk needs, along the route (Fig. 2b)."""

import numpy as np

from .._constraints import LENGTHS, TARGET_RECALL, HasAttributes
from ._base import (
    AXES,
    CMAP,
    HEADROOM,
    LENGTH_LABEL,
    NAME,
    UNREACHABLE_COLOR,
    Display,
    bars,
    chunk_lengths,
    colorbar,
    length_grid,
    length_scale,
    length_ticks,
    reached_chunks,
    route_positions,
    validated,
    vector,
)


class RequiredLengthDisplay(Display):
    """The sequence length each chunk needs, along the route (the paper's Fig. 2b).

    One bar per chunk at its window start frame, as high as and coloured by the smallest
    length that reaches the target, with their median as a dashed line. A chunk that no
    length brings to the target is grey, as high as its best length, and counted in the
    legend ("never reaches the target"): it needs no length of the grid, and a colour of the
    scale would say it needs the longest. Create it with :meth:`from_sweep` or
    :meth:`from_predictions`; the parameters are stored as attributes.

    Parameters
    ----------
    required_lengths : ndarray of int, shape (n_chunks,)
        The length each chunk needs.
    lengths : ndarray of int
        The length grid (the colour scale).
    positions : ndarray of shape (n_chunks,) or None
        Window start frame of each chunk; None places the chunks by index.
    target_recall : float or None
        The target the lengths reach, shown in the legend.
    name : str or None, default=None
        Title of the axes.
    reached : ndarray of bool, shape (n_chunks,), or None, default=None
        Whether each chunk reaches the target at some length; None: every chunk does.

    Attributes
    ----------
    bars_ : matplotlib.collections.PolyCollection
        One rectangle per chunk.
    unreachable_ : matplotlib.patches.Patch or None
        The legend entry of the chunks that never reach the target, None when all do.
    median_line_ : matplotlib.lines.Line2D or None
        The median over the chunks that reach the target; None when none does.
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

    def __init__(
        self,
        *,
        required_lengths,
        lengths,
        positions=None,
        target_recall=None,
        name=None,
        reached=None,
    ):
        self.required_lengths = required_lengths
        self.lengths = lengths
        self.positions = positions
        self.target_recall = target_recall
        self.name = name
        self.reached = reached

    @validated({"ax": AXES, "cmap": CMAP})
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
        ax = self._axes(ax)
        x = route_positions(ax, self.positions, len(self.required_lengths))
        colormap, norm = length_scale(self.lengths, cmap)
        colors = colormap(norm(self.required_lengths))
        n_chunks = len(self.required_lengths)
        reached = np.ones(n_chunks, bool) if self.reached is None else self.reached
        colors[~reached] = UNREACHABLE_COLOR
        self.bars_ = bars(ax, x, self.required_lengths.astype(np.float64), colors, kwargs)
        self.unreachable_ = None
        n_unreached = int(n_chunks - reached.sum())
        if n_unreached:
            from matplotlib.patches import Patch

            self.unreachable_ = Patch(
                color=UNREACHABLE_COLOR,
                label=f"never reaches the target: {n_unreached} of {n_chunks} chunks "
                f"({100 * n_unreached / n_chunks:.1f} %), at their best length",
            )
            ax.add_artist(self.unreachable_)
            self.unreachable_.set_visible(False)  # a legend entry only
        self.median_line_ = None
        if reached.any():
            median = float(np.median(self.required_lengths[reached]))
            over = "" if not n_unreached else f" of the {int(reached.sum())} reaching it"
            self.median_line_ = ax.axhline(
                median,
                color="black",
                linestyle="--",
                linewidth=1,
                label=f"median{over} = {median:g}",
            )
        self.colorbar_ = colorbar(ax, colormap, norm, LENGTH_LABEL, self.lengths)
        ax.set_ylabel("required " + LENGTH_LABEL)
        ax.set_ylim(0, HEADROOM * self.lengths[-1])
        length_ticks(ax.yaxis, self.lengths)
        title = None if self.target_recall is None else f"target Recall@1 = {self.target_recall:g}"
        handles = [h for h in (self.median_line_, self.unreachable_) if h is not None]
        ax.legend(
            handles=handles,
            loc="upper right",
            title=title,
            fontsize="small",
            title_fontsize="small",
        )
        return self._finish(ax)

    @classmethod
    @validated(
        {
            "sweep": [HasAttributes("a SweepResult", ["required_lengths", "lengths", "chunks"])],
            "target_recall": [TARGET_RECALL],
            "ax": AXES,
        }
    )
    def from_sweep(cls, sweep, *, target_recall, ax=None, **kwargs):
        """Draw the lengths a :class:`~skvprseq.SweepResult` requires for ``target_recall``.

        Parameters
        ----------
        sweep : SweepResult
            From :func:`~skvprseq.sequence_sweep`.
        target_recall : float
            Target Recall@1, in (0, 1].
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        **kwargs
            ``name``, the title of the axes, and the keyword arguments of
            :meth:`plot`.

        Returns
        -------
        display : RequiredLengthDisplay
        """
        return cls.from_predictions(
            sweep.required_lengths(target_recall),
            reached=(np.asarray(sweep.recall) >= target_recall).any(axis=1),
            positions=getattr(sweep.chunks, "query_start", None),
            lengths=sweep.lengths,
            target_recall=target_recall,
            ax=ax,
            **kwargs,
        )

    @classmethod
    @validated(
        {
            "required_lengths": ["array-like"],
            "positions": ["array-like", None],
            "lengths": [*LENGTHS, None],
            "target_recall": [TARGET_RECALL, None],
            "reached": ["array-like", None],
            "name": NAME,
            "ax": AXES,
        }
    )
    def from_predictions(
        cls,
        required_lengths,
        *,
        positions=None,
        lengths=None,
        target_recall=None,
        name=None,
        reached=None,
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
        name : str, optional
            Title of the axes.
        reached : array-like of bool, shape (n_chunks,), optional
            Whether each chunk reaches the target at some length (the others are drawn
            grey and counted in the legend); by default every chunk does.
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        **kwargs
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : RequiredLengthDisplay
        """
        required = chunk_lengths(required_lengths, "required_lengths")
        if reached is not None:
            reached = reached_chunks(reached, len(required))
        lengths = length_grid(lengths, required_lengths=required)
        if positions is not None:
            positions = vector(positions, "positions", len(required))
        if target_recall is not None:
            target_recall = float(target_recall)
        display = cls(
            required_lengths=required,
            lengths=lengths,
            positions=positions,
            target_recall=target_recall,
            name=name,
            reached=reached,
        )
        return display.plot(ax=ax, **kwargs)
