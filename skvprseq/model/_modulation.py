"""Sequence-length modulation: per window, the grid length that meets a target recall, and the
fixed-length baseline it is compared with."""

import copy
from numbers import Integral

import numpy as np
from sklearn.base import BaseEstimator, MetaEstimatorMixin, clone
from sklearn.model_selection import check_cv, cross_val_predict
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils import get_tags
from sklearn.utils.validation import check_is_fitted

from .._compat import HasMethods, _fit_context, validate_params
from .._constraints import LENGTHS, POSITIVE_INT, TARGET_RECALL
from .._validation import (
    check_lengths,
    check_recall_table,
    check_saved_grid,
    n_samples,
)
from ..engine._grid import DEFAULT_LENGTHS, grid_columns, sects_score, snap_to_grid
from ..engine._grid_rules import offset_outcomes, required_columns, shifted_columns
from ._ami import AMIFeatureSelector
from ._coverage import COVERAGE_CONSTRAINTS, calibrate
from ._tree import find_estimator
from ._variation import AppearanceVariation


@validate_params({}, prefer_skip_nested_validation=True)  # set_params checks the params
def paper_pipeline(**params):
    """The paper's model: appearance variation, AMI selection, standardization, MLP.

    ``Pipeline([("variation", AppearanceVariation()), ("select", AMIFeatureSelector()),
    ("scale", StandardScaler()), ("regress", SeqLengthRegressor())])``, then
    ``set_params(**params)``.

    Parameters
    ----------
    **params
        Pipeline parameters, e.g. ``select__alpha=0.1``, ``regress__random_state=0`` or
        ``memory="cache_dir"``.

    Returns
    -------
    pipeline : sklearn.pipeline.Pipeline
        Unfitted; it maps chunk windows to raw (unrounded) required lengths.

    Examples
    --------
    >>> from skvprseq import paper_pipeline
    >>> pipeline = paper_pipeline(select__alpha=0.1, regress__random_state=0)
    >>> [name for name, _ in pipeline.steps]
    ['variation', 'select', 'scale', 'regress']
    >>> pipeline.get_params()["select__alpha"]
    0.1
    """
    # torch loads here, when a model is built, not when skvprseq is imported.
    from ._neural import SeqLengthRegressor

    pipeline = Pipeline(
        [
            ("variation", AppearanceVariation()),
            ("select", AMIFeatureSelector()),
            ("scale", StandardScaler()),
            ("regress", SeqLengthRegressor()),
        ]
    )
    return pipeline.set_params(**params)


def precomputed_head(estimator, X):
    """Apply the stateless leading steps of a pipeline once: ``(rest of the pipeline, X)``.

    A step that needs no fitting (``requires_fit=False``, as :class:`AppearanceVariation`)
    gives the same output in every fold and candidate, so a search or a cross-validation
    need not recompute it (nor copy the windows of every training fold).
    """
    while isinstance(estimator, Pipeline) and len(estimator.steps) > 1:
        step = estimator.steps[0][1]
        skipped = step is None or (isinstance(step, str) and step == "passthrough")
        if not skipped and get_tags(step).requires_fit:
            break
        if not skipped:
            X = step.transform(X)
        estimator = estimator[1:]
    return estimator, X


class _GridLengthMixin:
    """What a modulator and the fixed baseline share: the grid, the recall table, Sects%."""

    def _check_table(self, X, Y):
        lengths = check_lengths(self.lengths)
        Y = check_recall_table(Y, lengths)
        n_chunks = n_samples(X)
        if n_chunks != Y.shape[0]:
            raise ValueError(
                f"X holds {n_chunks} chunks but the recall table Y has {Y.shape[0]} rows"
            )
        if n_chunks == 0:
            raise ValueError("X and Y must hold at least one chunk")
        return lengths, Y

    def score(self, X, Y):
        """Sects%: percentage of chunks whose recall at the predicted length meets the target.

        Parameters
        ----------
        X : chunk windows
            Whatever :meth:`predict` accepts.
        Y : array-like of shape (n_chunks, n_lengths)
            Recall table of the chunks of ``X``, columns ``lengths``.

        Returns
        -------
        score : float
            Between 0 and 100 (see :func:`sects_score`).
        """
        check_is_fitted(self)
        Y = check_recall_table(Y, self.lengths_)
        predicted = self.predict(X)
        if len(predicted) != Y.shape[0]:
            raise ValueError(f"X holds {len(predicted)} chunks but Y has {Y.shape[0]} rows")
        return sects_score(Y, predicted, lengths=self.lengths_, target_recall=self.target_recall)

    def _grid_tags(self, tags, input_tags):
        tags.input_tags = input_tags
        tags.target_tags.required = True
        # Y is the recall table, one column per length.
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = False
        return tags


# The most features per frame a loaded modulator may read (its check at load allocates a
# window of them): far beyond global descriptors (4096 for NetVLAD with PCA) and thumbnails.
_MAX_LOADED_FEATURES = 1 << 24


class SeqLengthModulator(_GridLengthMixin, MetaEstimatorMixin, BaseEstimator):
    """Predict, per chunk, the sequence length that reaches ``target_recall`` (the paper's method).

    ``fit(X, Y)`` labels every chunk with its required length (the smallest length of
    ``lengths`` whose recall in ``Y`` meets ``target_recall``, else the one with the best
    recall; see :func:`required_lengths`) and fits a clone of ``estimator`` to predict it
    from ``X``. ``predict`` snaps the estimator's raw prediction to the nearest grid length,
    ties to the longer one (:func:`snap_to_grid`; over-predicting is cheap). ``score`` is
    Sects%.

    With ``coverage=c``, ``fit`` also calibrates a grid offset added to every prediction:
    the cheapest (lowest mean length) offset whose *lower confidence bound* of Sects %, at
    ``confidence_level``, on out-of-fold predictions of the training chunks reaches
    ``100 c``, and whose Sects % reaches it on each of up to 4 consecutive stretches of them
    (the worst stretch): the "minimum acceptable performance" promise. The bound is a
    moving-block bootstrap over blocks of ``block_size`` consecutive chunks (overlapping
    chunks are not independent; give ``block_size=chunk_gap(chunks) + 1``), and a stretch
    holds at least two blocks. The folds come from ``cv``;
    give blocked folds with a gap (``BlockedKFold(5, gap=chunk_gap(chunks))``) so that
    overlapping windows do not leak into the out-of-fold predictions.

    Parameters
    ----------
    estimator : estimator or None, default=None
        Regressor from chunk windows to lengths; ``None`` is :func:`paper_pipeline`. To
        tune its parameters with a search, pass the pipeline explicitly (scikit-learn
        cannot reach inside ``None``): ``SeqLengthModulator(paper_pipeline(),
        target_recall=0.5)`` with ``{"estimator__select__alpha": [...]}``.
    target_recall : float, default=0.5
        Recall@1 each chunk should reach, in (0, 1].
    lengths : sequence of int, default=(1, 3, ..., 21)
        The sequence lengths of the columns of ``Y``, strictly increasing.
    coverage : float or None, default=None
        Calibrate ``offset_`` so that, at ``confidence_level``, at least this fraction of
        the chunks meets the target (judged on the out-of-fold training chunks); None adds
        no offset. Where no offset's bound and worst stretch reach it, fitting warns that
        the coverage cannot be promised and keeps the safest offset (the highest of the
        smaller of the two).
    confidence_level : float or None, default=0.9
        The level of the lower bound, in (0, 1); None compares the Sects % itself with the
        coverage, without stretches (a point estimate on the calibration chunks: no
        promise).
    block_size : int, default=1
        Consecutive chunks per block of the bootstrap: ``chunk_gap(chunks) + 1`` for
        overlapping windows (15 for 75 frames every 5); 1 treats the chunks as independent,
        which overstates the bound when they overlap.
    cv : int or cross-validation generator, default=5
        The folds of the out-of-fold predictions for ``coverage``: an int is that many
        contiguous, unshuffled folds (no gap); pass :class:`BlockedKFold` with a gap for
        overlapping windows.

    Attributes
    ----------
    estimator_ : estimator
        The fitted clone of ``estimator``.
    lengths_ : ndarray of int64
        The validated ``lengths``.
    offset_ : int
        Grid steps added to every prediction (clipped to the grid); 0 without ``coverage``.
        May be negative when the model predicts longer than the coverage needs.
    coverage_ : dict or None
        With ``coverage``: the candidate offsets (``settings``), their out-of-fold
        ``sects``, lower ``bound`` and ``mean_length``, the per-chunk tables ``met`` and
        ``chunk_length`` (settings x chunks), ``confidence_level``, ``block_size``,
        ``n_windows`` (about as many independent windows), the index of the ``chosen``
        offset and whether the coverage is ``supported`` by the bound and ``reached`` by the
        point estimate.

    See Also
    --------
    FixedSeqLength : The fixed-length baseline, with the same interface.
    sects_scorer, neg_median_length_scorer, most_sects_then_shortest : For searches.

    Notes
    -----
    ``X`` is whatever ``estimator`` accepts; for the paper's pipeline, chunk windows: the
    3-D view of :meth:`Chunks.reference_windows` or a sequence of 2-D windows. The input
    tags are those of ``estimator``'s first step (``three_d_array`` for the paper's), the
    target is the 2-D recall table. In a search, precompute the (stateless)
    :class:`AppearanceVariation` once and pass ``paper_pipeline()[1:]`` with the 2-D
    variation, or pass ``paper_pipeline(memory=...)``, instead of recomputing it for every
    candidate and fold (which also copies the windows of every training fold;
    ``benchmarks/bench_modulator.py`` measures the difference).

    .. warning::
       Persisting a fitted modulator with :mod:`pickle` or :func:`joblib.dump` works, but
       loading a pickle runs arbitrary code: load only files you trust.
       :func:`save_length_rule` and :func:`load_length_rule` store the network weights as
       safetensors and the rest as JSON and ``.npz``, without pickle.

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import SeqLengthModulator, paper_pipeline
    >>> rng = np.random.default_rng(0)
    >>> windows = rng.standard_normal((80, 10, 6)).astype(np.float32)
    >>> Y = np.sort(rng.random((80, 11)), axis=1)  # recall grows with the length
    >>> model = paper_pipeline(select__alpha=0.0, regress__hidden_layer_sizes=(8,),
    ...                        regress__max_epochs=5, regress__random_state=0)
    >>> modulator = SeqLengthModulator(model, target_recall=0.5).fit(windows, Y)
    >>> predicted = modulator.predict(windows)
    >>> bool(np.isin(predicted, np.arange(1, 22, 2)).all())
    True
    >>> 0 <= modulator.score(windows, Y) <= 100
    True
    """

    _parameter_constraints = {
        "estimator": [HasMethods(["fit", "predict"]), None],
        "target_recall": [TARGET_RECALL],
        "lengths": LENGTHS,
        **COVERAGE_CONSTRAINTS,
        "cv": ["cv_object"],
    }

    def __init__(
        self,
        estimator=None,
        *,
        target_recall=0.5,
        lengths=DEFAULT_LENGTHS,
        coverage=None,
        confidence_level=0.9,
        block_size=1,
        cv=5,
    ):
        self.estimator = estimator
        self.target_recall = target_recall
        self.lengths = lengths
        self.coverage = coverage
        self.confidence_level = confidence_level
        self.block_size = block_size
        self.cv = cv

    def _estimator(self):
        return paper_pipeline() if self.estimator is None else self.estimator

    def set_params(self, **params):
        """Set the parameters of this estimator and of ``estimator`` (``estimator__<name>``).

        With ``estimator=None`` there is no estimator to set nested parameters on: pass the
        pipeline explicitly, ``SeqLengthModulator(paper_pipeline(), ...)``.

        Parameters
        ----------
        **params : dict
            Estimator parameters, ``estimator__<name>`` for those of ``estimator``.

        Returns
        -------
        self : SeqLengthModulator
            This estimator.
        """
        nested = sorted(key for key in params if key.startswith("estimator__"))
        if nested and self.estimator is None and params.get("estimator") is None:
            raise ValueError(
                f"cannot set {', '.join(nested)} on SeqLengthModulator(estimator=None): None "
                "stands for paper_pipeline() built at fit time, which has no parameters to "
                "set before. Pass the pipeline explicitly: SeqLengthModulator(paper_pipeline(), "
                "...) (e.g. GridSearchCV(SeqLengthModulator(paper_pipeline(), target_recall=0.5), "
                '{"estimator__select__alpha": [...]}))'
            )
        return super().set_params(**params)

    # The nested estimator validates its own parameters when it is fitted.
    @_fit_context(prefer_skip_nested_validation=False)
    def fit(self, X, Y):
        """Label each chunk with its required length and fit the estimator to it.

        Parameters
        ----------
        X : chunk windows
            What ``estimator`` accepts, one entry per chunk (for the paper's pipeline an
            array ``(n_chunks, m, n_features)`` or a sequence of ``(m_i, n_features)``
            arrays).
        Y : array-like of shape (n_chunks, n_lengths)
            Recall table, e.g. ``sequence_sweep(...).recall``, columns ``lengths``.

        Returns
        -------
        self : SeqLengthModulator
        """
        lengths, Y = self._check_table(X, Y)
        required = lengths[required_columns(Y, self.target_recall)]
        self.lengths_ = lengths
        self.offset_, self.coverage_ = 0, None
        if self.coverage is not None:
            self.offset_, self.coverage_ = self._calibrate_offset(X, Y, required)
        self.estimator_ = clone(self._estimator()).fit(X, required)
        return self

    def _calibrate_offset(self, X, Y, required):
        """The cheapest grid offset whose out-of-fold bound and worst stretch reach the
        coverage."""
        estimator, X = precomputed_head(self._estimator(), X)
        raw = cross_val_predict(clone(estimator), X, required, cv=check_cv(self.cv))
        columns = grid_columns(snap_to_grid(raw, self.lengths_), self.lengths_)
        offsets, met, chosen = offset_outcomes(Y, columns, self.lengths_, self.target_recall)
        # Above: calibrate, _calibrate_offset, fit, its validation wrapper, then the caller.
        best, record = calibrate(self, offsets, met, chosen.astype(float), "offset", 4)
        return int(offsets[best]), record

    def predict(self, X):
        """The grid length each chunk needs, as predicted.

        Parameters
        ----------
        X : chunk windows
            What ``estimator`` accepts, one entry per chunk (see :meth:`fit`).

        Returns
        -------
        lengths : ndarray of int64, shape (n_chunks,)
            Each one of ``lengths``.
        """
        check_is_fitted(self)
        predicted = snap_to_grid(self.estimator_.predict(X), self.lengths_)
        if self.offset_ == 0:
            return predicted
        columns = grid_columns(predicted, self.lengths_)
        return self.lengths_[shifted_columns(columns, self.offset_, len(self.lengths_))]

    def _save_state(self, storage):
        """The fitted state, for :func:`save_length_rule`."""
        return {
            "estimator_": self.estimator_,
            "lengths_": self.lengths_,
            "offset_": self.offset_,
            "coverage_": self.coverage_,
        }

    def _load_state(self, state, storage):
        """Restore what :meth:`_save_state` exported, checking every field, then predict one
        chunk of zeros: a restored estimator that does not fit together fails now."""
        lengths = check_saved_grid(state["lengths_"], self.lengths)
        offset, coverage = state["offset_"], state["coverage_"]
        if isinstance(offset, bool) or not isinstance(offset, Integral):
            raise ValueError(f"offset_={offset!r} must be a whole number of grid steps")
        if abs(offset) >= len(lengths):
            raise ValueError(f"offset_={offset} is more grid steps than lengths_ has")
        if coverage is not None and not isinstance(coverage, dict):
            raise ValueError(f"coverage_ must be a dict or None, got {type(coverage).__name__}")
        self.estimator_, self.lengths_ = state["estimator_"], lengths
        self.offset_, self.coverage_ = int(offset), coverage
        self.predict(self._zero_chunk())

    def _zero_chunk(self):
        """One chunk of zeros of the shape ``estimator_`` reads: a window of two frames, or
        a row of features."""
        first = find_estimator(self.estimator_, lambda e: not isinstance(e, Pipeline))
        n_features = getattr(first, "n_features_in_", None)
        if isinstance(n_features, bool) or not isinstance(n_features, Integral) or n_features < 1:
            raise ValueError("the model does not say how many features it reads")
        if n_features > _MAX_LOADED_FEATURES:
            raise ValueError(
                f"the model says it reads {n_features} features, more than a loaded model "
                f"can ({_MAX_LOADED_FEATURES})"
            )
        windows = not get_tags(first).input_tags.two_d_array
        return np.zeros((1, 2, n_features) if windows else (1, n_features))

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        first_step = find_estimator(self._estimator(), lambda e: not isinstance(e, Pipeline))
        input_tags = copy.deepcopy(get_tags(first_step).input_tags)
        return self._grid_tags(tags, input_tags)


class FixedSeqLength(_GridLengthMixin, BaseEstimator):
    """The fixed-length baseline: the same length for every chunk.

    With ``length=None`` it learns the paper's "Fixed (Train Len)": the smallest length
    whose *mean* recall over the training chunks meets ``target_recall``, or, when none
    does, the length with the best mean recall (ties to the shorter). With ``coverage=c``
    it learns instead the shortest length whose lower confidence bound (at
    ``confidence_level``, a moving-block bootstrap over blocks of ``block_size`` chunks) of
    the share of training chunks meeting the target reaches ``c``, as does that share on each
    of up to 4 consecutive stretches of them (see :class:`SeqLengthModulator`).

    Parameters
    ----------
    length : int or None, default=None
        The length to use, one of ``lengths``; ``None`` learns it in ``fit``.
    target_recall : float, default=0.5
        Recall@1 to reach, in (0, 1].
    lengths : sequence of int, default=(1, 3, ..., 21)
        The sequence lengths of the columns of ``Y``, strictly increasing.
    coverage : float or None, default=None
        Learn the shortest length that, at ``confidence_level``, meets the target in this
        fraction of the chunks (with ``length=None`` only). Where no length's bound and worst
        stretch reach it, fitting warns that the coverage cannot be promised and keeps the
        safest length (the highest of the smaller of the two).
    confidence_level : float or None, default=0.9
        The level of the lower bound, in (0, 1); None compares the Sects % itself with the
        coverage, without stretches (no promise).
    block_size : int, default=1
        Consecutive chunks per block of the bootstrap: ``chunk_gap(chunks) + 1`` for
        overlapping windows; 1 treats the chunks as independent.

    Attributes
    ----------
    length_ : int
        The length predicted for every chunk.
    lengths_ : ndarray of int64
        The validated ``lengths``.
    coverage_ : dict or None
        With ``coverage``: what the choice saw, as ``SeqLengthModulator.coverage_``
        (the candidate ``settings`` are the lengths).

    See Also
    --------
    SeqLengthModulator : The learned, per-chunk length.

    Notes
    -----
    ``X`` is only counted, never read: 3-D windows, 2-D features or a sequence of windows
    all work, and the tags say so.

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq import FixedSeqLength
    >>> Y = np.array([[0.3, 0.6, 0.8], [0.1, 0.4, 0.9]])  # mean recall 0.2, 0.5, 0.85
    >>> FixedSeqLength(target_recall=0.5, lengths=[1, 3, 5]).fit(np.zeros((2, 4, 8)), Y).length_
    3
    >>> FixedSeqLength(5, target_recall=0.5, lengths=[1, 3, 5]).fit([0, 0], Y).predict([0])
    array([5])
    """

    _parameter_constraints = {
        "length": [POSITIVE_INT, None],
        "target_recall": [TARGET_RECALL],
        "lengths": LENGTHS,
        **COVERAGE_CONSTRAINTS,
    }

    def __init__(
        self,
        length=None,
        *,
        target_recall=0.5,
        lengths=DEFAULT_LENGTHS,
        coverage=None,
        confidence_level=0.9,
        block_size=1,
    ):
        self.length = length
        self.target_recall = target_recall
        self.lengths = lengths
        self.coverage = coverage
        self.confidence_level = confidence_level
        self.block_size = block_size

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, Y):
        """Learn (or check) the fixed length.

        Parameters
        ----------
        X : chunk windows or features
            Only their number is used.
        Y : array-like of shape (n_chunks, n_lengths)
            Recall table, columns ``lengths``.

        Returns
        -------
        self : FixedSeqLength
        """
        lengths, Y = self._check_table(X, Y)
        length = None if self.length is None else int(self.length)
        if length is not None and self.coverage is not None:
            raise ValueError("give length or coverage, not both: coverage chooses the length")
        self.coverage_ = None
        if self.coverage is not None:
            met = (Y >= self.target_recall).T
            cost = np.broadcast_to(lengths[:, None], met.shape).astype(float)
            # Above: calibrate, fit, its validation wrapper, then the caller.
            best, self.coverage_ = calibrate(self, lengths, met, cost, "fixed length", 3)
            self.length_ = int(lengths[best])
        elif length is None:
            # The required length of the route's mean recall.
            self.length_ = int(lengths[required_columns(Y.mean(axis=0), self.target_recall)])
        elif length in lengths:
            self.length_ = length
        else:
            raise ValueError(f"length={length} is not one of lengths {lengths.tolist()}")
        self.lengths_ = lengths
        return self

    def predict(self, X):
        """``length_`` for every chunk of ``X``.

        Parameters
        ----------
        X : chunk windows or features
            Only its number of samples is used.

        Returns
        -------
        lengths : ndarray of int64, shape (n_chunks,)
        """
        check_is_fitted(self)
        return np.full(n_samples(X), self.length_, dtype=np.int64)

    def _save_state(self, storage):
        """The fitted state, for :func:`save_length_rule`."""
        return {"length_": self.length_, "lengths_": self.lengths_, "coverage_": self.coverage_}

    def _load_state(self, state, storage):
        """Restore what :meth:`_save_state` exported: a length of the grid (``length`` if
        given), on the grid of ``lengths``; saves made before ``coverage_`` have none."""
        lengths = check_saved_grid(state["lengths_"], self.lengths)
        length, coverage = state["length_"], state.get("coverage_")
        if coverage is not None and not isinstance(coverage, dict):
            raise ValueError(f"coverage_ must be a dict or None, got {type(coverage).__name__}")
        integral = isinstance(length, Integral) and not isinstance(length, bool)
        if not integral or int(length) not in lengths.tolist():
            raise ValueError(f"length_={length!r} is not one of lengths_ {lengths.tolist()}")
        if self.length is not None and length != self.length:
            raise ValueError(f"length_={length} differs from length={self.length}")
        self.length_, self.lengths_, self.coverage_ = int(length), lengths, coverage

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        input_tags = copy.deepcopy(tags.input_tags)
        input_tags.two_d_array = True
        input_tags.three_d_array = True
        return self._grid_tags(tags, input_tags)
