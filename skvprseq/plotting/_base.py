"""What the displays share: the :class:`Display` base, axis labels, colour scales, checks."""

import numpy as np

from .._compat import _validate_style_kwargs, validate_params
from .._constraints import HasAttributes
from .._optional import import_optional
from .._validation import check_lengths, check_numeric_array
from ..engine._grid import grid_columns


class Display:
    """Base of the displays: a ``name``, and the ``ax_`` and ``figure_`` of the last plot.

    A subclass's ``plot(ax=None, ...)`` starts with :meth:`_axes` (the given axes, or those
    of a new figure) and ends with :meth:`_finish`, which titles the axes with ``name``
    when there is one and records where the display was drawn.

    Attributes
    ----------
    name : str or None
        What is shown (a traverse pair, a method); the title of the axes.
    ax_ : matplotlib.axes.Axes
        The axes drawn on.
    figure_ : matplotlib.figure.Figure
        Their figure.
    """

    name = None

    def _axes(self, ax, figsize=None):
        """``ax``, or the axes of a new figure; the one place that imports pyplot."""
        plt = import_optional("matplotlib.pyplot", f"{type(self).__name__}.plot")
        if ax is None:
            _, ax = plt.subplots(figsize=figsize, layout="constrained")
        return ax

    def _finish(self, ax):
        if self.name:
            ax.set_title(self.name)
        self.ax_, self.figure_ = ax, ax.figure
        return self


LENGTH_LABEL = "sequence length (frames)"
POSITION_LABEL = "chunk (query frame of window start)"
INDEX_LABEL = "chunk (index)"
RECALL_LABEL = "Recall@1"
SECTS_LABEL = "Sects % (chunks meeting the target)"
TARGET_STYLE = {"color": "black", "linestyle": ":", "linewidth": 1.5, "zorder": 4}
# Axes whose data fill the whole height get this much headroom, so the legend, placed at the
# top, covers no data.
HEADROOM = 1.3


# The constraints the displays' methods share: the axes to draw on (matplotlib's, by what a
# display uses of them; None for a new figure) and the title.
AXES = [HasAttributes("a matplotlib Axes", ["plot", "figure"]), None]
NAME = [str, None]
# A colormap, its name or a matplotlib Colormap: matplotlib checks which.
CMAP = "no_validation"
# Chunks that no length brings to the target: grey, outside the length colour scale.
UNREACHABLE_COLOR = (0.6, 0.6, 0.6, 1.0)


def validated(constraints):
    """scikit-learn's ``validate_params`` for the displays' methods, nested checks kept: a
    ``from_*`` passes the caller's values on (to another ``from_*``, to ``plot``), whose
    constraints must still see them."""
    return validate_params(constraints, prefer_skip_nested_validation=False)


def length_scale(lengths, cmap):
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


def colorbar(ax, cmap, norm, label, lengths=None):
    """An opaque colour scale (even when the artists are translucent); for a length grid, one
    tick per length, at most 12."""
    from matplotlib.cm import ScalarMappable

    ticks = None if lengths is None else np.asarray(lengths)[:: -(-len(lengths) // 12)]
    mappable = ScalarMappable(norm=norm, cmap=cmap)
    return ax.figure.colorbar(mappable, ax=ax, ticks=ticks, spacing="uniform", label=label)


def vector(values, name, size=None):
    """A finite 1-D float array, optionally of ``size`` entries (one per chunk)."""
    array = check_numeric_array(values, name, ndim=1, dtype=np.float64)
    if array.size == 0:
        raise ValueError(f"{name} must hold at least one value, got an empty array")
    if size is not None and array.shape[0] != size:
        raise ValueError(f"{name} must hold one value per chunk ({size}), got {array.shape[0]}")
    return array


def reached_chunks(values, size):
    """``reached``: one boolean per chunk, whether it reaches the target at some length."""
    reached = np.asarray(values)
    if reached.dtype != bool:
        raise TypeError(f"reached must be an array of booleans, got dtype {reached.dtype}")
    if reached.shape != (size,):
        raise ValueError(
            f"reached must hold one value per chunk ({size}), got shape {reached.shape}"
        )
    return reached


def chunk_lengths(values, name, size=None):
    """Per-chunk sequence lengths: positive integers."""
    values = vector(values, name, size)
    if np.any(values < 1) or np.any(values != np.round(values)):
        raise ValueError(f"{name} must hold positive integer sequence lengths")
    return values.astype(np.int64)


def length_grid(lengths, **per_chunk):
    """The checked grid ``lengths``, which every given array of ``per_chunk`` must stay on; by
    default (``lengths=None``) the distinct values of those arrays."""
    given = {name: values for name, values in per_chunk.items() if values is not None}
    if lengths is None:
        return np.unique(np.concatenate(list(given.values())))
    lengths = check_lengths(lengths)
    for name, values in given.items():
        grid_columns(values, lengths, name=name)
    return lengths


def route_positions(ax, positions, n_chunks):
    """x of each chunk along the route, with the axis label that says what it is."""
    if positions is None:
        ax.set_xlabel(INDEX_LABEL)
        return np.arange(n_chunks)
    ax.set_xlabel(POSITION_LABEL)
    return positions


def bars(ax, x, heights, colors, kwargs):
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


def length_ticks(axis, lengths):
    if len(lengths) <= 12:
        axis.set_ticks(lengths)
