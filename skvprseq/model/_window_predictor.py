"""The paper's model applied to one window at a time, as a robot needs it at every new prior
window: the same arithmetic as the fitted pipeline's ``predict``, without scikit-learn's and
skorch's checks and data loaders around each call.

Only the paper's pipeline (:func:`paper_pipeline`: appearance variation, AMI selection or
none, standardization, the neural regressor) has such a path; any other model keeps its
``predict``.
"""

from dataclasses import dataclass

import numpy as np
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler

from ..engine._grid_rules import shifted_columns, snap
from ._ami import AMIFeatureSelector
from ._variation import AppearanceVariation

__all__ = ["WindowPredictor", "window_predictor"]


def _steps(pipeline):
    """The pipeline's steps, ``"passthrough"`` and None dropped."""
    return [step for _, step in pipeline.steps if step is not None and step != "passthrough"]


def window_predictor(modulator):
    """A function from one reference window to the fitted ``modulator``'s grid length, or
    None when its model is not the paper's pipeline.

    The function computes the appearance variation of the selected features only, the
    standardization as :class:`~sklearn.preprocessing.StandardScaler` does (in place, in the
    variation's float32), and the regressor's networks' forward pass
    (:meth:`SeqLengthRegressor._forward`), then snaps and offsets as
    :meth:`SeqLengthModulator.predict` does. Its lengths are ``predict``'s: the network's
    float32 products may round differently for one window than in a batch, which moves a
    length only where the raw prediction lies within about 1e-6 of a midpoint between two
    grid lengths.

    Parameters
    ----------
    modulator : SeqLengthModulator
        Fitted.

    Returns
    -------
    predict_window : WindowPredictor or None
        ``predict_window(window)`` for a ``(m, n_features)`` array gives an int;
        ``predict_window.slide(rows, start, stop)`` the same along a reference.
    """
    from ._neural import SeqLengthRegressor

    estimator = getattr(modulator, "estimator_", None)
    if not isinstance(estimator, Pipeline):
        return None
    steps = _steps(estimator)
    if len(steps) == 4:
        variation, selector, scaler, regressor = steps
    elif len(steps) == 3:
        (variation, scaler, regressor), selector = steps, None
    else:
        return None
    if not (
        isinstance(variation, AppearanceVariation)
        and (selector is None or isinstance(selector, AMIFeatureSelector))
        and isinstance(scaler, StandardScaler)
        and isinstance(regressor, SeqLengthRegressor)
    ):
        return None
    return WindowPredictor(
        n_features=getattr(variation, "n_features_in_", None),
        support=None if selector is None else np.flatnonzero(selector.get_support()),
        ddof=variation.ddof,
        mean=scaler.mean_ if scaler.with_mean else None,
        scale=scaler.scale_ if scaler.with_std else None,
        regressor=regressor,
        lengths=modulator.lengths_,
        offset=modulator.offset_,
    )


@dataclass
class _Sums:
    """The sums of the last window's selected features about a pivot, and of their squares."""

    start: int
    stop: int
    pivot: np.ndarray
    total: np.ndarray
    squares: np.ndarray
    dtype: np.dtype
    moves: int = 0


class WindowPredictor:
    """The fitted paper's model applied to one window (see :func:`window_predictor`).

    Called with a window, it computes the variation of the selected features afresh.
    :meth:`slide` gives the same for a window of a reference that moves along it (a robot's
    prior, one frame on at a time): the sums of the selected features and of their squares
    follow the window row by row, so a step reads the rows that entered and left instead of
    the whole window.
    """

    # Sums moved this many times are computed afresh: their rounding stays that of a few
    # additions, far below the float32 of the variation.
    REFRESH = 64

    def __init__(self, *, n_features, support, ddof, mean, scale, regressor, lengths, offset):
        self._n_features, self._support, self._ddof = n_features, support, ddof
        self._mean, self._scale, self._regressor = mean, scale, regressor
        self._lengths, self._offset = lengths, offset
        self._sums = None

    def __call__(self, window):
        return self._length(self._std(self._selected(window)), window.dtype)

    def slide(self, rows, start, stop):
        """The length of the window ``start .. stop - 1`` of a reference whose rows ``lo ..
        hi - 1`` are ``rows(lo, hi)``: the last window's sums moved where it shares most of
        its rows, else as a call with the window."""
        sums, size = self._sums, stop - start
        if (
            sums is None
            or sums.moves >= self.REFRESH
            or size <= self._ddof
            or abs(start - sums.start) + abs(stop - sums.stop) > size // 2
        ):
            window = rows(start, stop)
            selected = self._selected(window)
            # Sums about the window's mean (the pivot): no cancellation in the variance.
            pivot = selected.mean(axis=0, dtype=np.float64)
            centred = selected - pivot
            total, squares = centred.sum(axis=0), np.square(centred).sum(axis=0)
            self._sums = _Sums(start, stop, pivot, total, squares, window.dtype)
            return self._length(self._std(selected), window.dtype)
        total, squares = sums.total.copy(), sums.squares.copy()
        for lo, hi, sign in (
            (start, sums.start, 1.0),  # entered at the front
            (sums.stop, stop, 1.0),  # entered at the back
            (sums.start, start, -1.0),  # left at the front
            (stop, sums.stop, -1.0),  # left at the back
        ):
            if lo < hi:
                centred = self._selected(rows(lo, hi)) - sums.pivot
                total += sign * centred.sum(axis=0)
                squares += sign * np.square(centred).sum(axis=0)
        self._sums = _Sums(start, stop, sums.pivot, total, squares, sums.dtype, sums.moves + 1)
        variance = (squares - np.square(total) / size) / (size - self._ddof)
        return self._length(np.sqrt(np.maximum(variance, 0.0)), sums.dtype)

    def _selected(self, window):
        if self._n_features is not None and window.shape[1] != self._n_features:
            raise ValueError(
                f"the window has {window.shape[1]} features, but the modulator was fitted on "
                f"{self._n_features}"
            )
        return window if self._support is None else window[:, self._support]

    def _std(self, selected):
        # AppearanceVariation: float64 arithmetic (float32 out for float32 windows).
        return np.std(selected, axis=0, ddof=self._ddof, dtype=np.float64)

    def _length(self, variation, dtype):
        """The grid length of one window's variation (float64), as the pipeline gives it."""
        features = variation.astype(np.float32) if dtype != np.float64 else variation
        features = features[None]
        # StandardScaler.transform, in place in the features' dtype.
        if self._mean is not None:
            features -= self._mean
        if self._scale is not None:
            features /= self._scale
        raw = self._regressor._forward(np.asarray(features, dtype=np.float32))
        raw = np.asarray(raw, dtype=np.float64).reshape(-1)
        # snap_to_grid and the modulator's offset, without their checks of arguments that
        # are known good here (a third of the step's time).
        if not np.isfinite(raw).all():
            raise ValueError("raw_lengths must be finite: the estimator predicted NaN or inf")
        lengths = self._lengths
        column = np.searchsorted(lengths, snap(raw, lengths))
        return int(lengths[shifted_columns(column, self._offset, len(lengths))][0])
