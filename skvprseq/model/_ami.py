"""Adjusted mutual information of every feature with the required sequence length, and the
selector that keeps the features above a threshold (section III-B of the paper)."""

import warnings
from numbers import Integral

import numpy as np
from scipy.special import gammaln
from sklearn.base import BaseEstimator
from sklearn.feature_selection import SelectorMixin
from sklearn.utils import check_X_y
from sklearn.utils.validation import check_is_fitted, validate_data

from .._compat import _fit_context, validate_params
from .._constraints import NON_NEGATIVE_REAL, StrictInterval

# At least two bins: one bin says nothing about any feature.
_N_BINS = [StrictInterval(Integral, 2, None, closed="left"), None]

# Cap on the elements of one batched temporary (contingency tables, EMI terms): 32 MiB of float64.
_BLOCK_ELEMENTS = 1 << 22
_EPS = np.finfo(np.float64).eps


class AMIFeatureSelector(SelectorMixin, BaseEstimator):
    """Select the features whose adjusted mutual information with the target exceeds ``alpha``.

    Each feature is cut into ``n_bins`` quantile bins and scored with the adjusted mutual
    information (AMI, Vinh et al., 2009) between its bin codes and ``y``, the required sequence
    lengths (:func:`feature_ami_scores`): ``scores_[j]`` equals
    ``sklearn.metrics.adjusted_mutual_info_score(codes[:, j], y)`` with ``codes =
    KBinsDiscretizer(n_bins=n_bins, encode="ordinal", strategy="quantile").fit_transform(X)``.
    The scores of all features are computed together: one batched contingency table, batched
    entropies and mutual information, and an expected mutual information tabulated once per
    distinct bin size (it depends only on the marginals), which is exact for any marginals and
    much faster than calling scikit-learn per feature.

    Parameters
    ----------
    alpha : float, default=0.125
        Features with ``scores_ > alpha`` are kept (the paper's threshold). If none passes, the
        best-scoring feature alone is kept and fitting warns.
    n_bins : int >= 2 or None, default=10
        Number of quantile bins per feature. ``None`` uses the raw values as labels, as the
        authors' notebooks do; this is degenerate, see the warning below.

    Attributes
    ----------
    scores_ : ndarray of float64, shape (``n_features_in_``,)
        AMI between each binned feature and ``y``.
    n_features_in_ : int
        Number of features seen in :meth:`fit`.
    feature_names_in_ : ndarray of str, shape (``n_features_in_``,)
        Names of the features seen in :meth:`fit`, when ``X`` has string column names.

    See Also
    --------
    feature_ami_scores : The scores alone.
    AppearanceVariation : The features this selector is designed for.
    sklearn.feature_selection.VarianceThreshold : A simpler unsupervised filter.

    Notes
    -----
    The codes are those of ``KBinsDiscretizer(n_bins=n_bins, encode="ordinal",
    strategy="quantile", quantile_method="averaged_inverted_cdf",
    subsample=None).fit_transform(X)`` (the tests check they are identical), computed for all
    features in one vectorized pass: ``KBinsDiscretizer`` loops over the features in Python,
    which at 4096 features costs several times the whole batched AMI. The codes do not
    depend on the installed scikit-learn. The two explicit values are what the plain call
    uses from scikit-learn 1.9 on: ``"averaged_inverted_cdf"`` is its default there (1.7 and
    1.8 accept it explicitly, 1.6 uses linear interpolation of the percentiles), and the
    plain call bins on every sample up to its 200 000-sample subsampling limit; beyond that
    limit it would draw a random subsample, where this class still uses every sample. As in
    ``KBinsDiscretizer``, a constant feature becomes a single bin (score 0, or 1 if ``y`` is
    constant too) and quantile edges closer than 1e-8 are merged. Unlike ``KBinsDiscretizer``
    this does not warn: ReLU features that stay at zero over many windows make both cases
    routine, and a warning per fit would bury the ones that matter in a grid search.

    .. warning::
        ``n_bins=None`` reproduces the authors' behaviour and is degenerate. A continuous
        feature takes a different value in every chunk, so it splits the chunks into
        singletons: the mutual information is ``H(y)`` whatever its relation to ``y``, the
        mutual information expected by chance is ``H(y)`` as well, and the chance correction
        leaves its score at ~0 (rounding noise). Only features that repeat values (e.g. a
        ReLU output that stays at zero over whole windows) score above 0, and then through
        their ties, not through how they vary with ``y``.

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import AMIFeatureSelector
    >>> rng = np.random.default_rng(0)
    >>> y = rng.choice([1, 3, 5], size=60)
    >>> X = np.column_stack([y + rng.normal(0, 0.1, 60), rng.normal(size=60)])
    >>> selector = AMIFeatureSelector(n_bins=3).fit(X, y)
    >>> selector.scores_.round(2)
    array([0.94, 0.04])
    >>> selector.get_support()
    array([ True, False])
    """

    _parameter_constraints: dict = {
        "alpha": [NON_NEGATIVE_REAL],
        "n_bins": _N_BINS,
    }

    def __init__(self, alpha=0.125, *, n_bins=10):
        self.alpha = alpha
        self.n_bins = n_bins

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y):
        """Score every feature against ``y``.

        Parameters
        ----------
        X : array-like of shape (n_chunks, n_features)
            Features per chunk, e.g. the output of :class:`AppearanceVariation`.
        y : array-like of shape (n_chunks,)
            Labels, typically the required sequence lengths; any hashable labels work.

        Returns
        -------
        self : AMIFeatureSelector
        """
        # Booleans and integers are binned as the numbers they are, as KBinsDiscretizer does.
        X, y = validate_data(self, X, y, dtype=(np.float64, np.float32))
        self.scores_ = _feature_ami_scores(X, y, self.n_bins)
        if not np.any(self.scores_ > self.alpha):
            best = int(np.argmax(self.scores_))
            warnings.warn(
                f"no feature has an AMI score above alpha={self.alpha}; keeping only the "
                f"best-scoring feature {best} (score {self.scores_[best]:.4g}). Lower alpha "
                "or check that y carries information.",
                UserWarning,
                stacklevel=3,
            )
        return self

    def _get_support_mask(self):
        check_is_fitted(self)
        mask = self.scores_ > self.alpha
        if not mask.any():
            mask[np.argmax(self.scores_)] = True
        return mask

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.required = True
        tags.transformer_tags.preserves_dtype = ["float64", "float32"]
        return tags


@validate_params(
    {"X": ["array-like"], "y": ["array-like"], "n_bins": _N_BINS},
    prefer_skip_nested_validation=True,
)
def feature_ami_scores(X, y, *, n_bins=10):
    """Adjusted mutual information between each quantile-binned feature and ``y``.

    ``scores[j]`` equals ``sklearn.metrics.adjusted_mutual_info_score(codes[:, j], y)`` with
    ``codes = KBinsDiscretizer(n_bins=n_bins, encode="ordinal", strategy="quantile",
    quantile_method="averaged_inverted_cdf", subsample=None).fit_transform(X)``, computed for
    all features at once (see :class:`AMIFeatureSelector`, which thresholds these scores, as
    :func:`~sklearn.feature_selection.f_classif` serves
    :class:`~sklearn.feature_selection.SelectKBest`).

    Parameters
    ----------
    X : array-like of shape (n_samples, n_features)
        Features, e.g. the appearance variation of each chunk.
    y : array-like of shape (n_samples,)
        Labels, typically the required sequence lengths; any hashable labels work.
    n_bins : int >= 2 or None, default=10
        Quantile bins per feature; ``None`` uses the raw values as labels (degenerate, see
        :class:`AMIFeatureSelector`).

    Returns
    -------
    scores : ndarray of float64, shape (n_features,)

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import feature_ami_scores
    >>> rng = np.random.default_rng(0)
    >>> y = rng.choice([1, 3, 5], size=60)
    >>> X = np.column_stack([y + rng.normal(0, 0.1, 60), rng.normal(size=60)])
    >>> feature_ami_scores(X, y, n_bins=3).round(2)
    array([0.94, 0.04])
    """
    n_bins = None if n_bins is None else int(n_bins)
    X, y = check_X_y(X, y, dtype=(np.float64, np.float32))
    return _feature_ami_scores(X, y, n_bins)


def _feature_ami_scores(X, y, n_bins):
    codes = _dense_ranks(X) if n_bins is None else _quantile_codes(X, n_bins)
    _, labels = np.unique(y, return_inverse=True)
    return _adjusted_mutual_info_scores(codes, labels)


def _quantile_codes(X, n_bins):
    """Ordinal quantile-bin codes of every feature, exactly as ``KBinsDiscretizer`` bins them.

    Reproduces ``KBinsDiscretizer(n_bins=n_bins, encode="ordinal", strategy="quantile",
    quantile_method="averaged_inverted_cdf", subsample=None).fit_transform(X).T``: the same
    ``np.percentile`` edges (on each feature's sorted values, which are the same order
    statistics), bins narrower than 1e-8 merged, constant features in bin 0, and a value's
    code the number of interior edges ``<= value`` (``searchsorted(..., side="right")``).
    Returns small unsigned ints of shape ``(n_features, n_samples)``.
    """
    n_samples, n_features = X.shape
    levels = np.linspace(0, 100, n_bins + 1)
    codes = np.zeros((n_features, n_samples), dtype=np.min_scalar_type(n_bins))
    constant = np.zeros(n_features, dtype=bool)
    block = max(1, _BLOCK_ELEMENTS // max(n_samples, n_bins + 1))
    for start in range(0, n_features, block):
        part = slice(start, min(start + block, n_features))
        # Sorting contiguous rows is several times faster than partitioning strided columns.
        values = np.ascontiguousarray(X[:, part].T)
        ordered = np.sort(values, axis=1)
        edges = np.percentile(ordered, levels, axis=1, method="averaged_inverted_cdf")
        edges = edges.astype(np.float64)
        constant[part] = ordered[:, 0] == ordered[:, -1]
        kept = np.ones(edges.shape, dtype=bool)
        kept[1:] = (edges[1:] - edges[:-1]) > 1e-8
        kept[:, constant[part]] = False
        # The first and the last kept edge bound the range; only the ones between cut it.
        kept[0] = False
        kept[n_bins - np.argmax(kept[::-1], axis=0), np.arange(kept.shape[1])] = False
        if values.dtype.kind != "f":
            values = values.astype(np.float64)
        for position in np.flatnonzero(kept.any(axis=1)):
            cut = np.where(kept[position], edges[position], np.inf)
            codes[part] += values >= cut[:, None]
    return codes


def _dense_ranks(X):
    """Rank of each value among its feature's distinct values, shape (n_features, n_samples)."""
    values = np.ascontiguousarray(X.T)
    order = np.argsort(values, axis=1)
    ordered = np.take_along_axis(values, order, axis=1)
    ranks = np.zeros(values.shape, dtype=np.intp)
    np.cumsum(ordered[:, 1:] != ordered[:, :-1], axis=1, out=ranks[:, 1:])
    codes = np.empty_like(ranks)
    np.put_along_axis(codes, order, ranks, axis=1)
    return codes


def _adjusted_mutual_info_scores(codes, labels):
    """AMI between every row of ``codes`` and ``labels``, as scikit-learn computes it.

    Parameters
    ----------
    codes : ndarray of int, shape (n_features, n_samples)
        Non-negative cluster codes of each feature (need not be contiguous).
    labels : ndarray of int, shape (n_samples,)
        Class indices ``0 .. n_classes - 1``, every class present.

    Returns
    -------
    scores : ndarray of float64, shape (n_features,)
        ``adjusted_mutual_info_score(codes[j], labels)`` (arithmetic average), including its
        special cases and the clipping of numerator and denominator away from zero.
    """
    n_features, n_samples = codes.shape
    class_counts = np.bincount(labels)
    n_classes = class_counts.size
    n_codes = int(codes.max()) + 1
    log_n = np.log(n_samples)

    # One bincount per block of features over cell = (feature, code, class) fills all their
    # contingency tables at once.
    cluster_counts = np.empty((n_features, n_codes), dtype=np.int64)
    mi = np.empty(n_features)
    block = max(1, _BLOCK_ELEMENTS // (n_codes * n_classes + n_samples))
    for start in range(0, n_features, block):
        stop = min(start + block, n_features)
        cells = codes[start:stop].astype(np.intp)
        cells += (np.arange(stop - start) * n_codes)[:, None]
        cells *= n_classes
        cells += labels
        table = np.bincount(cells.ravel(), minlength=(stop - start) * n_codes * n_classes)
        table = table.reshape(stop - start, n_codes, n_classes)
        cluster_counts[start:stop] = table.sum(axis=2)
        mi[start:stop] = _mutual_information(
            table, cluster_counts[start:stop], class_counts, n_samples, log_n
        )
    n_clusters = np.count_nonzero(cluster_counts, axis=1)
    h_codes = _entropies(cluster_counts, n_samples)
    h_labels = _entropies(class_counts[None, :], n_samples)[0]
    emi = _emi_per_cluster_size(cluster_counts, class_counts, n_samples)[cluster_counts].sum(axis=1)

    normalizer = (h_codes + h_labels) / 2
    # scikit-learn keeps the sign of numerator and denominator but moves them at least eps
    # away from zero (a perfect match would otherwise be 0 / 0).
    denominator = normalizer - emi
    denominator = np.where(
        denominator < 0, np.minimum(denominator, -_EPS), np.maximum(denominator, _EPS)
    )
    numerator = mi - emi
    numerator = np.where(numerator < 0, np.minimum(numerator, -_EPS), np.maximum(numerator, _EPS))
    scores = numerator / denominator
    # Both labelings split the samples into singletons: MI, EMI and both entropies all equal
    # log(n_samples), so the score is 0 / 0 in exact arithmetic; scikit-learn's clipping turns
    # its rounding into eps / eps = 1.0 (identical partitions), which is set here explicitly.
    scores[(n_clusters == n_samples) & (n_classes == n_samples)] = 1.0
    # One cluster in one labeling: zero entropy, so MI = 0; one in both: a perfect match.
    single = (n_clusters == 1) | (n_classes == 1)
    scores[single] = 0.0
    scores[(n_clusters == 1) & (n_classes == 1)] = 1.0
    return scores


def _entropies(counts, n_samples):
    """Entropy (nats) of each row of cluster sizes, zero sizes ignored."""
    sizes = np.maximum(counts, 1)
    terms = (counts / n_samples) * (np.log(sizes) - np.log(n_samples))
    return -terms.sum(axis=1)


def _mutual_information(table, cluster_counts, class_counts, n_samples, log_n):
    """MI of each (cluster, class) contingency table, term by term as scikit-learn writes it."""
    occupied = table > 0
    share = table / n_samples
    outer = cluster_counts[:, :, None] * class_counts[None, None, :]
    terms = share * (np.log(np.maximum(table, 1)) - log_n) + share * (
        -np.log(np.maximum(outer, 1)) + log_n + log_n
    )
    terms[~occupied | (np.abs(terms) < _EPS)] = 0.0
    return np.clip(terms.sum(axis=(1, 2)), 0.0, None)


def _emi_per_cluster_size(cluster_counts, class_counts, n_samples):
    """Expected mutual information contributed by one cluster of each size ``a``.

    The EMI of two labelings under the permutation model (Vinh et al., 2009) is the sum over
    clusters ``i`` and classes ``j`` of ``sum_nij nij/N log(N nij / (a_i b_j)) P(nij | a_i, b_j,
    N)`` with a hypergeometric ``P``. With the classes ``b`` shared by every feature, a
    cluster's share depends only on its size, so it is tabulated once per distinct size
    present and each feature's EMI is a sum of lookups. Returns a table indexed by size
    (size 0 contributes 0).
    """
    table = np.zeros(n_samples + 1)
    if class_counts.size == 1:
        return table
    sizes = np.unique(cluster_counts[cluster_counts > 0])
    log_factorial = gammaln(np.arange(n_samples + 1) + 1.0)
    log_n = np.log(n_samples)
    b = class_counts[None, :, None]
    gln_b = log_factorial[b] + log_factorial[n_samples - b]
    longest = int(min(sizes.max(), class_counts.max()))
    nij = np.arange(1, longest + 1)[None, None, :]
    per_size = max(1, _BLOCK_ELEMENTS // (class_counts.size * longest))
    for start in range(0, sizes.size, per_size):
        a = sizes[start : start + per_size, None, None]
        valid = (nij >= a - n_samples + b) & (nij <= np.minimum(a, b))
        term2 = log_n + np.log(nij) - np.log(a) - np.log(b)
        gln = (
            log_factorial[a]
            + log_factorial[n_samples - a]
            + gln_b
            - (log_factorial[nij] + log_factorial[n_samples])
            - log_factorial[np.clip(a - nij, 0, None)]
            - log_factorial[np.clip(b - nij, 0, None)]
            - log_factorial[np.clip(n_samples - a - b + nij, 0, n_samples)]
        )
        terms = np.where(valid, (nij / n_samples) * term2 * np.exp(gln), 0.0)
        table[a[:, 0, 0]] = terms.sum(axis=(1, 2))
    return table
