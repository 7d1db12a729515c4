"""LengthPrecisionRecallDisplay: the precision-recall curve of the match confidence at each
sequence length."""

import numpy as np

from .._compat import StrOptions, _validate_style_kwargs
from .._constraints import LENGTHS, HasAttributes
from .._validation import check_lengths, check_numeric_array
from ..evaluation._vpr_metrics import QUERY_RULES, pr_curve, vpr_metrics
from ._base import AXES, CMAP, LENGTH_LABEL, NAME, Display, colorbar, length_scale, validated


def _outcomes(correct, confidence, lengths):
    correct = np.asarray(correct)
    if correct.dtype != bool:
        raise TypeError(f"correct must be a boolean array, got dtype {correct.dtype}")
    confidence = check_numeric_array(confidence, "confidence", finite=False)
    for name, array in (("correct", correct), ("confidence", confidence)):
        if array.ndim != 2 or array.shape[1] != len(lengths):
            raise ValueError(
                f"{name} must have shape (n_queries, n_lengths) with n_lengths = "
                f"{len(lengths)}, got {array.shape}"
            )
    if correct.shape != confidence.shape:
        raise ValueError(
            f"correct and confidence must have one shape, got {correct.shape} and "
            f"{confidence.shape}"
        )
    if np.isnan(confidence).any() or np.isneginf(confidence).any():
        raise ValueError("confidence must hold numbers or +inf (no rival candidate), not NaN")
    return correct, confidence


class LengthPrecisionRecallDisplay(Display):
    """Precision-recall curves of the match confidence, one per sequence length.

    At each length, the matches are ranked by their hypothesis strength: accepting those
    above a threshold gives a precision (the share of them that are correct) and a recall
    (the share of the correct matches they keep), from
    :func:`sklearn.metrics.precision_recall_curve`; the legend gives the area under each
    curve (:func:`sklearn.metrics.auc`). Curves are drawn as steps, as scikit-learn's
    :class:`~sklearn.metrics.PrecisionRecallDisplay` draws them, and coloured by length.
    Create it with :meth:`from_sweep` or :meth:`from_predictions`; the parameters are stored
    as attributes.

    Parameters
    ----------
    precision, recall : dict of int to ndarray
        The curve of each length.
    auc_pr : dict of int to float
        The area under each curve.
    lengths : ndarray of int
        The length grid (the colour scale).
    name : str or None, default=None
        Title of the axes.

    Attributes
    ----------
    lines_ : dict of int to matplotlib.lines.Line2D
        The curve of each length.
    colorbar_ : matplotlib.colorbar.Colorbar
    ax_ : matplotlib.axes.Axes
    figure_ : matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq.plotting import LengthPrecisionRecallDisplay
    >>> correct = np.array([[True, True], [False, True], [True, False], [False, True]])
    >>> confidence = np.array([[0.9, 0.8], [0.7, 0.6], [0.2, 0.1], [0.1, 0.5]])
    >>> display = LengthPrecisionRecallDisplay.from_predictions(correct, confidence,
    ...                                                          lengths=[1, 5])
    >>> sorted(display.lines_), round(display.auc_pr[5], 3)
    ([1, 5], 1.0)
    """

    def __init__(self, *, precision, recall, auc_pr, lengths, name=None):
        self.precision = precision
        self.recall = recall
        self.auc_pr = auc_pr
        self.lengths = lengths
        self.name = name

    @validated({"ax": AXES, "cmap": CMAP})
    def plot(self, ax=None, *, cmap="viridis", **kwargs):
        """Draw the curves.

        Parameters
        ----------
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        cmap : str or matplotlib Colormap, default="viridis"
            Colormap of the lengths.
        **kwargs
            Passed to :meth:`matplotlib.axes.Axes.plot` for every curve.

        Returns
        -------
        display : LengthPrecisionRecallDisplay
        """
        ax = self._axes(ax)
        colormap, norm = length_scale(self.lengths, cmap)
        self.lines_ = {}
        for length, precision in self.precision.items():
            style = _validate_style_kwargs(
                {
                    "color": colormap(norm(length)),
                    "drawstyle": "steps-post",
                    "label": f"L = {length} (AUC {self.auc_pr[length]:.3f})",
                },
                kwargs,
            )
            (self.lines_[length],) = ax.plot(self.recall[length], precision, **style)
        self.colorbar_ = colorbar(ax, colormap, norm, LENGTH_LABEL, self.lengths)
        ax.set_xlabel("recall (share of the correct matches kept)")
        ax.set_ylabel("precision")
        ax.set_xlim(-0.01, 1.01)
        ax.set_ylim(-0.01, 1.05)
        if self.lines_:
            ax.legend(loc="lower left", fontsize="small")
        return self._finish(ax)

    @classmethod
    @validated(
        {
            "sweep": [HasAttributes("a SweepResult", ["correct", "confidence", "rank", "lengths"])],
            "lengths": [*LENGTHS, None],
            "queries": [StrOptions(set(QUERY_RULES))],
            "chunk_indices": ["array-like", None],
            "ax": AXES,
        }
    )
    def from_sweep(
        cls, sweep, *, lengths=None, queries="centered", chunk_indices=None, ax=None, **kwargs
    ):
        """Draw the curves of a sweep with per-query outcomes.

        Parameters
        ----------
        sweep : SweepResult
            From :func:`~skvprseq.sequence_sweep` with ``per_query=True``.
        lengths : sequence of int, optional
            The lengths to draw, of the sweep's grid; all by default.
        queries : {"centered", "window"}, default="centered"
            Which outcomes count (see :func:`~skvprseq.vpr_metrics`).
        chunk_indices : array-like of int, optional
            The indices of the chunks to count; all by default.
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        **kwargs
            ``name``, the title of the axes, and the keyword arguments of :meth:`plot`.

        Returns
        -------
        display : LengthPrecisionRecallDisplay
        """
        metrics = vpr_metrics(sweep, queries=queries, chunk_indices=chunk_indices)
        return cls.from_predictions(
            metrics.correct,
            metrics.confidence,
            lengths=sweep.lengths,
            shown=lengths,
            ax=ax,
            **kwargs,
        )

    @classmethod
    @validated(
        {
            "correct": ["array-like"],
            "confidence": ["array-like"],
            "lengths": LENGTHS,
            "shown": [*LENGTHS, None],
            "name": NAME,
            "ax": AXES,
        }
    )
    def from_predictions(
        cls, correct, confidence, *, lengths, shown=None, name=None, ax=None, **kwargs
    ):
        """Draw the curves of given outcomes.

        Parameters
        ----------
        correct : array-like of bool, shape (n_queries, n_lengths)
            Whether each query's match is correct at each length.
        confidence : array-like of float, shape (n_queries, n_lengths)
            Its hypothesis strength (``+inf`` where it has no rival).
        lengths : sequence of int
            The lengths of the columns.
        shown : sequence of int, optional
            The lengths to draw, of ``lengths``; all by default. A length where no match is
            correct has no curve and is left out.
        name : str, optional
            Title of the axes.
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        **kwargs
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : LengthPrecisionRecallDisplay
        """
        lengths = check_lengths(lengths)
        correct, confidence = _outcomes(correct, confidence, lengths)
        shown = lengths if shown is None else check_lengths(shown, "lengths to draw")
        missing = sorted(set(shown.tolist()) - set(lengths.tolist()))
        if missing:
            raise ValueError(f"lengths to draw must be of the grid {lengths.tolist()}: {missing}")
        from sklearn.metrics import auc

        precision, recall, area = {}, {}, {}
        for length in shown.tolist():
            column = lengths.tolist().index(length)
            curve = pr_curve(correct[:, column], confidence[:, column])
            if curve is None:
                continue
            precision[length], recall[length], _ = curve
            area[length] = float(auc(recall[length], precision[length]))
        display = cls(precision=precision, recall=recall, auc_pr=area, lengths=lengths, name=name)
        return display.plot(ax=ax, **kwargs)
