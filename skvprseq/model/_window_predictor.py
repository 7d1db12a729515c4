"""The paper's model applied to one window at a time, as a robot needs it at every new prior
window: the same arithmetic as the fitted pipeline's ``predict``, without scikit-learn's and
skorch's checks and data loaders around each call.

Only the paper's pipeline (:func:`paper_pipeline`: appearance variation, AMI selection or
none, standardization, the neural regressor) has such a path; any other model keeps its
``predict``.
"""

import numpy as np
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler

from ..engine._grid import _shifted, grid_columns, snap_to_grid
from ._ami import AMIFeatureSelector
from ._variation import AppearanceVariation

__all__ = ["window_predictor"]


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
    predict_window : callable or None
        ``predict_window(window)`` for a ``(m, n_features)`` array gives an int.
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
    n_features = variation.n_features_in_ if hasattr(variation, "n_features_in_") else None
    support = None if selector is None else np.flatnonzero(selector.get_support())
    mean = scaler.mean_ if scaler.with_mean else None
    scale = scaler.scale_ if scaler.with_std else None
    lengths, offset, ddof = modulator.lengths_, modulator.offset_, variation.ddof

    def predict_window(window):
        if n_features is not None and window.shape[1] != n_features:
            raise ValueError(
                f"the window has {window.shape[1]} features, but the modulator was fitted on "
                f"{n_features}"
            )
        selected = window if support is None else window[:, support]
        # AppearanceVariation: float64 arithmetic, float32 out for float32 windows.
        features = np.std(selected, axis=0, ddof=ddof, dtype=np.float64)
        if window.dtype != np.float64:
            features = features.astype(np.float32)
        features = features[None]
        # StandardScaler.transform, in place in the features' dtype.
        if mean is not None:
            features -= mean
        if scale is not None:
            features /= scale
        raw = regressor._forward(np.asarray(features, dtype=np.float32))
        length = snap_to_grid(raw, lengths)
        if offset:
            length = lengths[_shifted(grid_columns(length, lengths), offset, len(lengths))]
        return int(length[0])

    return predict_window
