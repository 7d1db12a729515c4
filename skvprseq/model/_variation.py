"""AppearanceVariation: the paper's appearance-variation descriptor (eq. 1-2) of each window."""

import numpy as np
from sklearn.base import BaseEstimator, OneToOneFeatureMixin, TransformerMixin

from .._compat import _fit_context
from .._constraints import NON_NEGATIVE_INT
from .._validation import check_finite, check_numeric_array

# Frames converted to float64 at a time: bounds the working memory (32 MiB) whatever the
# number of windows, so a strided view over a memory-mapped traverse is read block by block.
_BLOCK_ELEMENTS = 1 << 22


class AppearanceVariation(OneToOneFeatureMixin, TransformerMixin, BaseEstimator):
    r"""Per-feature appearance variation of each reference window (eq. 1-2 of the paper).

    For a window :math:`R` of :math:`m` frames, the paper first takes, for each frame
    :math:`i` and feature :math:`j`, the mean difference to the window's frames

    .. math:: \bar\Delta_{ij} = \frac{1}{m} \sum_{k=1}^{m} (R_{ij} - R_{kj})
              = R_{ij} - \bar R_j, \qquad \bar R_j = \frac{1}{m} \sum_{k=1}^{m} R_{kj},

    then the standard deviation of :math:`\bar\Delta_{\cdot j}` over the frames:

    .. math:: v_j = \sqrt{\frac{1}{m - \mathrm{ddof}} \sum_{i=1}^{m}
              (\bar\Delta_{ij} - \bar{\bar\Delta}_j)^2}.

    :math:`\bar\Delta_{\cdot j}` is feature :math:`j` shifted by the constant
    :math:`-\bar R_j` (its mean :math:`\bar{\bar\Delta}_j` is 0), and a shift does not change a
    standard deviation, so :math:`v_j` is exactly the sample standard deviation of feature
    :math:`j` over the window (``ddof=1`` in the paper). It is computed that way, in
    :math:`O(m n)` per window instead of the literal :math:`O(m^2 n)`, with two passes in
    float64 (mean, then squared deviations) so that features with large offsets keep their
    precision.

    The transformer is stateless: :meth:`fit` only checks the parameters and records the
    number of features, and :meth:`transform` works without it. Windows are read in blocks,
    so the zero-copy view of :meth:`Chunks.reference_windows`, even over a memory-mapped
    traverse, is never copied whole.

    Parameters
    ----------
    ddof : int, default=1
        Delta degrees of freedom: the divisor is ``m - ddof``. Every window needs at least
        ``ddof + 1`` frames.

    Attributes
    ----------
    n_features_in_ : int
        Number of descriptor features seen in :meth:`fit`.

    See Also
    --------
    Chunks.reference_windows : The windows this transformer expects.
    AMIFeatureSelector : Selects the variation features that inform the required length.

    Notes
    -----
    ``X`` is 3-D, so the transformer declares ``three_d_array`` and not ``two_d_array`` in its
    scikit-learn tags, and ``requires_fit=False``; scikit-learn's common checks assume 2-D
    data and only the data-free ones apply. The output is float64 for float64 windows and
    float32 otherwise (descriptors are float32 by convention); the arithmetic is float64.

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import AppearanceVariation, make_chunks
    >>> reference = np.arange(40, dtype=np.float32).reshape(10, 4) ** 2
    >>> windows = make_chunks(10, size=4, step=3).reference_windows(reference)
    >>> windows.shape
    (3, 4, 4)
    >>> variation = AppearanceVariation().fit_transform(windows)
    >>> variation[:, 0]
    array([ 64.66323, 186.81898, 310.389  ], dtype=float32)
    >>> bool(np.allclose(variation[0], windows[0].std(axis=0, ddof=1)))
    True
    """

    _parameter_constraints: dict = {"ddof": [NON_NEGATIVE_INT]}

    def __init__(self, ddof=1):
        self.ddof = ddof

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Check ``X`` and record its number of features (nothing is learned).

        Parameters
        ----------
        X : ndarray of shape (n_chunks, m, n_features) or sequence of (m_i, n_features) arrays
            Reference windows, e.g. from :meth:`Chunks.reference_windows`.
        y : None
            Ignored.

        Returns
        -------
        self : AppearanceVariation
        """
        _, n_features = self._check_windows(X)
        self.n_features_in_ = n_features
        return self

    def transform(self, X):
        """Per-feature standard deviation of every window.

        Parameters
        ----------
        X : ndarray of shape (n_chunks, m, n_features) or sequence of (m_i, n_features) arrays
            Reference windows, e.g. from :meth:`Chunks.reference_windows`.

        Returns
        -------
        variation : ndarray of shape (n_chunks, n_features)
            Float64 for float64 windows, float32 otherwise.
        """
        self._validate_params()
        windows, n_features = self._check_windows(X)
        if hasattr(self, "n_features_in_") and n_features != self.n_features_in_:
            raise ValueError(
                f"X has {n_features} features, but AppearanceVariation is expecting "
                f"{self.n_features_in_} features as input."
            )
        if isinstance(windows, np.ndarray):
            dtype = np.float64 if windows.dtype == np.float64 else np.float32
            out = np.empty((windows.shape[0], n_features), dtype=dtype)
            step = max(1, _BLOCK_ELEMENTS // max(1, windows.shape[1] * n_features))
            for start in range(0, windows.shape[0], step):
                block = windows[start : start + step]
                out[start : start + step] = self._std(block, axis=1, row_offset=start)
            return out
        dtype = np.float64 if all(w.dtype == np.float64 for w in windows) else np.float32
        out = np.empty((len(windows), n_features), dtype=dtype)
        for index, window in enumerate(windows):
            out[index] = self._std(window[None], axis=1, row_offset=index)[0]
        return out

    def _std(self, block, *, axis, row_offset):
        check_finite(block, "X", row_offset=row_offset)
        return np.std(block, axis=axis, ddof=self.ddof, dtype=np.float64)

    def _check_windows(self, X):
        """Return ``(windows, n_features)``: a 3-D ndarray or a list of 2-D ones, unread."""
        expected = (
            "X must be a 3-D array of windows of shape (n_chunks, m, n_features), such as "
            "make_chunks(...).reference_windows(reference) returns, or a sequence of 2-D "
            "windows (m_i, n_features)"
        )
        if isinstance(X, (list, tuple)):
            if not X:
                raise ValueError(f"{expected}; got an empty sequence")
            windows = [check_numeric_array(w, f"X[{i}]", finite=False) for i, w in enumerate(X)]
            if windows[0].ndim == 1:
                raise ValueError(f"{expected}; got a 2-D input (a sequence of 1-D rows)")
            for index, window in enumerate(windows):
                if window.ndim != 2:
                    raise ValueError(
                        f"X[{index}] must be a 2-D window (m, n_features), got shape {window.shape}"
                    )
                if window.shape[1] != windows[0].shape[1]:
                    raise ValueError(
                        f"all windows must have the same number of features: X[0] has "
                        f"{windows[0].shape[1]}, X[{index}] has {window.shape[1]}"
                    )
                self._check_frames(window.shape[0], f"X[{index}]")
            return windows, windows[0].shape[1]
        windows = check_numeric_array(X, "X", finite=False)
        if windows.ndim != 3:
            raise ValueError(f"{expected}; got a {windows.ndim}-D array of shape {windows.shape}")
        if windows.shape[0] == 0:
            raise ValueError(f"{expected}; got no windows (shape {windows.shape})")
        self._check_frames(windows.shape[1], "every window")
        return windows, windows.shape[2]

    def _check_frames(self, n_frames, what):
        if n_frames < self.ddof + 1:
            raise ValueError(
                f"{what} must have at least ddof + 1 = {self.ddof + 1} frames to compute a "
                f"standard deviation with ddof={self.ddof}, got {n_frames}"
            )

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.two_d_array = False
        tags.input_tags.three_d_array = True
        tags.requires_fit = False
        tags.transformer_tags.preserves_dtype = ["float64", "float32"]
        return tags
