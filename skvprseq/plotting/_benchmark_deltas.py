"""BenchmarkDeltaDisplay: what Ours gains over fixed lengths on each pair of a benchmark
(the paper's Fig. 4)."""

import math

import numpy as np

from .._compat import StrOptions, _validate_style_kwargs
from .._constraints import HasAttributes
from ._base import AXES, NAME, Display, validated

# What each kind of delta compares, and its axis label.
KINDS = {
    "sects": "Ours - Fixed (Match Len), Sects % (points)",
    "length": "Fixed (Match Sects) - Ours, median length (frames)",
}
KIND = [StrOptions(set(KINDS))]
# The default title of each kind: what the bars say, and the paper's panel.
TITLES = {
    "sects": "Sects % gained by Ours, per pair (Fig. 4 top)",
    "length": "Frames saved by Ours, per pair (Fig. 4 bottom)",
}
GAIN, LOSS, EVEN = "tab:green", "tab:red", "tab:gray"
# A zero delta has no bar to see: a marker on the axis says it is there.
ZERO_MARKER = {"marker": "D", "color": EVEN, "markeredgecolor": "black", "linestyle": "none"}


class BenchmarkDeltaDisplay(Display):
    """One bar per traverse pair: Ours' gain over the fixed length that matches it (the
    paper's Fig. 4).

    ``kind="sects"`` (Fig. 4 top): Ours' Sects % minus that of the fixed length nearest its
    median length, in points. ``kind="length"`` (Fig. 4 bottom): the median length of the
    shortest fixed length reaching Ours' Sects % minus Ours' median length, in frames. Above
    zero (green), Ours does better; below (red), worse. Each bar is labelled with its value;
    a zero delta, which has no bar to see, is a grey diamond on the axis labelled "0", and a
    pair where no fixed length reaches Ours is marked "none". Pairs are numbered in the order
    of the table, as in the paper. Create it with
    :meth:`from_benchmark` or :meth:`from_predictions`; the parameters are stored as
    attributes.

    Parameters
    ----------
    names : list of str
        The pairs, in the table's order.
    deltas : ndarray of float, shape (n_pairs,)
        The gain of each pair; NaN where there is no fixed length to compare with.
    kind : {"sects", "length"}
    name : str or None, default=None
        Title of the axes; by default what the kind of bars says (``TITLES``).

    Attributes
    ----------
    bars_ : matplotlib.container.BarContainer
    values_ : list of matplotlib.text.Annotation
        The label of each pair: its value, "0" or "none".
    zeros_ : matplotlib.lines.Line2D or None
        The markers of the zero deltas, None without any.
    ax_ : matplotlib.axes.Axes
    figure_ : matplotlib.figure.Figure

    Examples
    --------
    >>> from skvprseq.plotting import BenchmarkDeltaDisplay
    >>> display = BenchmarkDeltaDisplay.from_predictions(
    ...     ["RC Dusk", "Ford 3", "Nord Fall-Spring"], [8.5, -1.0, 3.2], kind="sects")
    >>> [float(bar.get_height()) for bar in display.bars_]
    [8.5, -1.0, 3.2]
    >>> [text.get_text() for text in display.values_]
    ['+8.5', '-1.0', '+3.2']
    """

    def __init__(self, *, names, deltas, kind, name=None):
        self.names = names
        self.deltas = deltas
        self.kind = kind
        self.name = name

    @validated({"ax": AXES})
    def plot(self, ax=None, **kwargs):
        """Draw the bars.

        Parameters
        ----------
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        **kwargs
            Passed to :meth:`matplotlib.axes.Axes.bar`.

        Returns
        -------
        display : BenchmarkDeltaDisplay
        """
        ax = self._axes(ax, figsize=(max(4.0, 0.6 * len(self.names) + 2), 3.6))
        x = np.arange(1, len(self.names) + 1)
        heights = np.nan_to_num(self.deltas, nan=0.0)
        colors = [GAIN if delta > 0 else LOSS if delta < 0 else EVEN for delta in heights]
        style = _validate_style_kwargs({"color": colors, "edgecolor": "black"}, kwargs)
        self.bars_ = ax.bar(x, heights, **style)
        ax.axhline(0, color="black", linewidth=0.8)
        zero = np.flatnonzero(self.deltas == 0)
        self.zeros_ = ax.plot(x[zero], heights[zero], **ZERO_MARKER)[0] if zero.size else None
        self.values_ = []
        spec = "+.1f" if self.kind == "sects" else "+g"
        for position, delta in zip(x, self.deltas):
            if math.isnan(delta):
                text = "none"
            else:
                text = "0" if delta == 0 else format(delta, spec)
            below = not math.isnan(delta) and delta < 0
            # Outside the bar's end, 3 points away: above a gain (and a zero), below a loss.
            self.values_.append(
                ax.annotate(
                    text,
                    (position, 0.0 if math.isnan(delta) else delta),
                    xytext=(0, -3 if below else 3),
                    textcoords="offset points",
                    ha="center",
                    va="top" if below else "bottom",
                    fontsize="small",
                )
            )
        ax.margins(y=0.15)  # room for the labels beyond the longest bars
        ax.set_xticks(x, [f"{i}. {n}" for i, n in zip(x, self.names)], rotation=30, ha="right")
        ax.set_xlabel("traverse pair")
        ax.set_ylabel(KINDS[self.kind])
        self._finish(ax)
        if not self.name:
            ax.set_title(TITLES[self.kind], fontsize="medium")
        return self

    @classmethod
    @validated(
        {
            "result": [HasAttributes("a BenchmarkResult", ["names", "deltas"])],
            "kind": KIND,
            "ax": AXES,
        }
    )
    def from_benchmark(cls, result, *, kind="sects", ax=None, **kwargs):
        """Draw the deltas of a :class:`~skvprseq.BenchmarkResult`.

        Parameters
        ----------
        result : BenchmarkResult
            From :func:`~skvprseq.paper_benchmark`.
        kind : {"sects", "length"}, default="sects"
            Ours against the fixed length of its median length (Sects % gained) or against
            the fixed length of its Sects % (frames saved).
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        **kwargs
            ``name``, the title of the axes (by default what the bars say), and the keyword
            arguments of :meth:`plot`.

        Returns
        -------
        display : BenchmarkDeltaDisplay
        """
        return cls.from_predictions(result.names, result.deltas()[kind], kind=kind, ax=ax, **kwargs)

    @classmethod
    @validated(
        {"names": ["array-like"], "deltas": ["array-like"], "kind": KIND, "name": NAME, "ax": AXES}
    )
    def from_predictions(cls, names, deltas, *, kind="sects", name=None, ax=None, **kwargs):
        """Draw given deltas.

        Parameters
        ----------
        names : sequence of str
            The pairs.
        deltas : array-like of float, shape (n_pairs,)
            The gain of each pair; NaN where there is no fixed length to compare with.
        kind : {"sects", "length"}, default="sects"
        name : str, optional
            Title of the axes; by default what the kind of bars says.
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        **kwargs
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : BenchmarkDeltaDisplay
        """
        if isinstance(names, str) or not all(isinstance(n, str) for n in names):
            raise TypeError(f"names must be a sequence of strings, got {names!r}")
        names = list(names)
        deltas = np.asarray(deltas, dtype=np.float64)
        if deltas.shape != (len(names),) or not names:
            raise ValueError(
                f"deltas must hold one value per pair ({len(names)}), got shape {deltas.shape}"
            )
        if np.isinf(deltas).any():
            raise ValueError("deltas must be finite, or NaN where there is nothing to compare")
        return cls(names=names, deltas=deltas, kind=kind, name=name).plot(ax=ax, **kwargs)
