"""AMIScoresDisplay: the AMI score of every feature and the threshold (Fig. 3a)."""

import numpy as np

from .._compat import StrOptions
from .._constraints import NON_NEGATIVE_REAL
from ..model._tree import find_estimator
from ._base import AXES, HEADROOM, NAME, Display, bars, validated, vector


def _is_fitted_selector(estimator):
    return all(hasattr(estimator, name) for name in ("scores_", "alpha", "get_support"))


class AMIScoresDisplay(Display):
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
    name : str or None, default=None
        Title of the axes.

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

    def __init__(self, *, scores, alpha, support, name=None):
        self.scores = scores
        self.alpha = alpha
        self.support = support
        self.name = name

    @validated(
        {
            "ax": AXES,
            "order": [StrOptions({"descending", "feature"})],
            "selected_color": "no_validation",
            "other_color": "no_validation",
        }
    )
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
        ax = self._axes(ax)
        from matplotlib.patches import Patch

        n_features = len(self.scores)
        self.order_ = (
            np.argsort(-self.scores, kind="stable")
            if order == "descending"
            else np.arange(n_features)
        )
        selected = self.support[self.order_]
        color = np.where(selected, selected_color, other_color)
        self.bars_ = bars(ax, np.arange(n_features), self.scores[self.order_], color, kwargs)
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
        return self._finish(ax)

    @classmethod
    # The estimator is searched for a fitted selector; the search's error says what it needs.
    @validated({"estimator": "no_validation", "ax": AXES})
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
            Axes to draw on; a new figure when None.
        **kwargs
            ``name``, the title of the axes, and the keyword arguments of
            :meth:`plot`.

        Returns
        -------
        display : AMIScoresDisplay
        """
        selector = find_estimator(estimator, _is_fitted_selector)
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
    @validated(
        {
            "scores": ["array-like"],
            "alpha": [NON_NEGATIVE_REAL],
            "support": ["array-like", None],
            "name": NAME,
            "ax": AXES,
        }
    )
    def from_predictions(cls, scores, *, alpha, support=None, name=None, ax=None, **kwargs):
        """Draw given scores.

        Parameters
        ----------
        scores : array-like of shape (n_features,)
            AMI score of each feature.
        alpha : float
            The threshold, >= 0.
        support : array-like of bool, shape (n_features,), optional
            The selected features; by default ``scores > alpha``.
        name : str, optional
            Title of the axes.
        ax : matplotlib Axes, default=None
            Axes to draw on; a new figure when None.
        **kwargs
            Keyword arguments of :meth:`plot`.

        Returns
        -------
        display : AMIScoresDisplay
        """
        scores = vector(scores, "scores")
        alpha = float(alpha)
        if support is None:
            support = scores > alpha
        else:
            support = np.asarray(support)
            if support.dtype != bool or support.shape != scores.shape:
                raise ValueError(
                    f"support must be a boolean mask of shape {scores.shape} like scores, got "
                    f"dtype {support.dtype} and shape {support.shape}"
                )
        return cls(scores=scores, alpha=alpha, support=support, name=name).plot(ax=ax, **kwargs)
