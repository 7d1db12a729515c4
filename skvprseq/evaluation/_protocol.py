"""The paper's protocol on a traverse pair: split the route, tune, fit, score (Tables II-IV).

Calibrate on the start of the route (contiguous 30 % train, 20 % validation), report on the
rest (50 % test): No Seq, Ours, the fixed-length baselines, the operating curve of every fixed
length, and the ablation without feature selection. Each step is a small function; the
:class:`_Route` they share holds the sweep, the windows and the split.
"""

import inspect
import math
import warnings
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from sklearn.base import clone
from sklearn.feature_selection import SelectorMixin
from sklearn.model_selection import GridSearchCV
from sklearn.pipeline import Pipeline
from sklearn.utils import get_tags

from .._validation import check_numeric_array, check_target_recall
from ..engine._chunks import make_chunks
from ..engine._grid import (
    _curve_at,
    _operating_curve,
    _required_columns,
    _sects,
    _snap,
    grid_columns,
)
from ..engine._sweep import SweepResult, sequence_sweep
from ..model._modulation import FixedSeqLength, SeqLengthModulator, paper_pipeline
from ._metrics import neg_median_length_scorer, operating_margin_scorer, sects_scorer
from ._report import ABLATION_NAME, ProtocolReport, ReportRow
from ._splits import BlockedKFold, chunk_gap, paper_split

# Blocked folds of the calibration chunks for tuning (5 chose gamma better than 3 on the
# synthetic routes of benchmarks/bench_protocol.py); with fewer training chunks per fold
# than MIN_TUNING_CHUNKS a search means nothing.
TUNING_FOLDS = 5
MIN_TUNING_CHUNKS = 20
# The loss asymmetry decides where on the length/recall trade-off Ours lands.
DEFAULT_PARAM_GRID = MappingProxyType({"estimator__regress__gamma": (0.01, 0.03, 0.1, 0.3, 1.0)})


@dataclass(frozen=True, eq=False)
class _Route:
    """A sweep, its reference windows and the contiguous train/validation/test split."""

    sweep: SweepResult
    windows: object
    train: np.ndarray
    valid: np.ndarray
    test: np.ndarray

    @classmethod
    def split(cls, sweep, windows, fractions):
        _check_sweep_and_windows(sweep, windows)
        parts = paper_split(len(sweep.recall), fractions)
        if min(len(part) for part in parts) == 0 or len(parts[0]) < 2:
            sizes = "/".join(str(len(part)) for part in parts)
            raise ValueError(
                f"{len(sweep.recall)} chunks are too few for the train/validation/test split "
                f"(got {sizes}); use a longer route, or smaller chunks or step"
            )
        return cls(sweep, windows, *parts)

    @property
    def lengths(self):
        return self.sweep.lengths

    @property
    def calibration(self):
        return np.concatenate([self.train, self.valid])

    def windows_of(self, part):
        # Parts are contiguous: a slice keeps a strided view a view.
        return self.windows[part[0] : part[-1] + 1]

    def recall_of(self, part):
        return self.sweep.recall[part]

    @property
    def split_sizes(self):
        return {"train": len(self.train), "valid": len(self.valid), "test": len(self.test)}


def _check_sweep_and_windows(sweep, windows):
    if not isinstance(sweep, SweepResult):
        raise TypeError(f"sweep must be a SweepResult, got {type(sweep).__name__}")
    if len(windows) != len(sweep.recall):
        raise ValueError(
            f"windows has {len(windows)} chunks but the sweep has {len(sweep.recall)}; pass "
            "sweep.chunks.reference_windows(reference)"
        )
    if sweep.lengths[0] != 1:
        raise ValueError(
            f"the protocol compares with single-frame matching (No Seq): the sweep's lengths "
            f"must start at 1, got {sweep.lengths.tolist()}"
        )


def _calibration_notes(route, target_recall):
    """Warn (and note) when no calibration chunk reaches the target at any length."""
    if (route.recall_of(route.calibration) >= target_recall).any():
        return []
    message = (
        f"no calibration chunk reaches target_recall={target_recall:g} at any length; "
        "each chunk's required length falls back to its best length"
    )
    warnings.warn(message, UserWarning, stacklevel=3)
    return [message[0].upper() + message[1:] + "."]


def _default_estimator(route, random_state, progress):
    """The paper's pipeline, stopping early on the validation part of the calibration chunks."""
    return paper_pipeline(
        regress__validation_fraction=len(route.valid) / len(route.calibration),
        regress__random_state=random_state,
        regress__progress=progress is not False,
    )


def _tuning_folds(route, param_grid, cv):
    """The folds to tune on, or None (and why not) when the calibration part is too short."""
    if param_grid is None:
        return None, []
    if cv is not None:
        return cv, []
    cv = BlockedKFold(TUNING_FOLDS, gap=chunk_gap(route.sweep.chunks))
    n_calibration = len(route.calibration)
    if n_calibration - math.ceil(n_calibration / TUNING_FOLDS) - 2 * cv.gap < MIN_TUNING_CHUNKS:
        return None, [
            f"Not tuned: {n_calibration} calibration chunks leave fewer than "
            f"{MIN_TUNING_CHUNKS} training chunks in {TUNING_FOLDS} blocked folds (gap "
            f"{cv.gap}); the model keeps its own hyperparameters."
        ]
    return cv, []


def _precomputed_head(estimator, X):
    """Apply the stateless leading steps of a pipeline once: ``(rest of the pipeline, X)``.

    A step that needs no fitting (``requires_fit=False``, as :class:`AppearanceVariation`)
    gives the same output in every candidate and fold, so a search need not recompute it.
    """
    while (
        isinstance(estimator, Pipeline)
        and len(estimator.steps) > 1
        and not get_tags(estimator.steps[0][1]).requires_fit
    ):
        X = estimator.steps[0][1].transform(X)
        estimator = estimator[1:]
    return estimator, X


def _silenced(model):
    """``model`` with every nested progress bar off: a search fits it many times."""
    quiet = {key: False for key in model.get_params() if key.endswith("progress")}
    return clone(model).set_params(**quiet)


def _tune(model, route, param_grid, cv, n_jobs):
    """Grid search on the calibration chunks for the largest margin above the operating curve."""
    calibration = route.calibration
    estimator, X = _precomputed_head(model.estimator, route.windows_of(calibration))
    search = GridSearchCV(
        _silenced(model).set_params(estimator=estimator),
        dict(param_grid),
        scoring={
            "margin": operating_margin_scorer,
            "sects": sects_scorer,
            "median_length": neg_median_length_scorer,
        },
        refit=False,
        cv=cv,
        n_jobs=n_jobs,
        error_score="raise",
    )
    search.fit(X, route.recall_of(calibration))
    results = search.cv_results_
    best = int(np.argmax(results["mean_test_margin"]))
    return {
        "criterion": "mean margin above the operating curve (points), blocked CV folds",
        "n_splits": search.n_splits_,
        "best_params": dict(results["params"][best]),
        "candidates": [
            {
                "params": dict(params),
                "margin": float(results["mean_test_margin"][i]),
                "sects": float(results["mean_test_sects"][i]),
                "median_length": -float(results["mean_test_median_length"][i]),
            }
            for i, params in enumerate(results["params"])
        ],
    }


def _without_selection(model):
    """``model`` with its pipeline's feature-selection step passed through, or None."""
    steps = getattr(model.estimator, "steps", ())
    names = [name for name, step in steps if isinstance(step, SelectorMixin)]
    if not names:
        return None
    return clone(model).set_params(**{f"estimator__{name}": "passthrough" for name in names})


def _fit_models(model, route, ablation):
    """Ours, Fixed (Train Len) and the ablation, fitted on the calibration chunks."""
    windows, recall = route.windows_of(route.calibration), route.recall_of(route.calibration)
    model.fit(windows, recall)
    fixed = FixedSeqLength(target_recall=model.target_recall, lengths=route.lengths)
    fixed.fit(windows, recall)
    ablation_model = _without_selection(model) if ablation else None
    if ablation_model is not None:
        ablation_model.fit(windows, recall)
    return model, fixed, ablation_model


def _learned_rows(name, predicted, recall, lengths, target_recall, curve):
    """The row of a learned length and the fixed length matching its median."""
    median = float(np.median(predicted))
    matched = int(_snap(median, lengths))
    return (
        ReportRow(name, _sects(recall, grid_columns(predicted, lengths), target_recall), median),
        ReportRow("Fixed (Match Len)", float(curve[lengths == matched][0]), matched),
    )


def _score(models, route, target_recall, *, name, notes=(), tuning=None):
    """The report of fitted models on the test part of ``route``."""
    model, fixed_model, ablation_model = models
    lengths = route.lengths
    windows, recall = route.windows_of(route.test), route.recall_of(route.test)
    curve = _operating_curve(recall, target_recall)
    predicted = np.asarray(model.predict(windows))
    ours, match_len = _learned_rows("Ours", predicted, recall, lengths, target_recall, curve)
    fixed_length = int(fixed_model.length_)
    reaching = np.flatnonzero(curve >= ours.sects)
    if reaching.size:
        match_sects = ReportRow(
            "Fixed (Match Sects)", float(curve[reaching[0]]), int(lengths[reaching[0]])
        )
    else:
        match_sects = ReportRow("Fixed (Match Sects)", math.nan, math.nan)
    rows = (
        ReportRow("No Seq", float(curve[0]), 1),
        ours,
        ReportRow("Fixed (Train Len)", float(curve[lengths == fixed_length][0]), fixed_length),
        match_len,
        match_sects,
    )
    ablation = None
    if ablation_model is not None:
        ablation = _learned_rows(
            ABLATION_NAME,
            np.asarray(ablation_model.predict(windows)),
            recall,
            lengths,
            target_recall,
            curve,
        )
    curve_at_ours = _curve_at(curve, lengths, ours.median_length)
    notes = list(notes)
    if math.isnan(match_sects.sects):
        notes.append(
            f"No fixed length reaches Ours' {ours.sects:.1f} % of chunks on the test part: "
            "Fixed (Match Sects) does not exist."
        )
    if not (recall >= target_recall).any():
        notes.append(
            f"No test chunk reaches the target {target_recall:g} at any length: every method "
            "scores 0 %. Choose a lower target from the sweep (skvprseq sweep)."
        )
    return ProtocolReport(
        rows=rows,
        ablation=ablation,
        lengths=lengths,
        operating_curve=curve,
        curve_at_ours=curve_at_ours,
        above_curve=bool(ours.sects > curve_at_ours),
        target_recall=target_recall,
        split_sizes=route.split_sizes,
        query_start=route.sweep.chunks.query_start[route.test],
        predicted_lengths=predicted,
        required_lengths=lengths[_required_columns(recall, target_recall)],
        test_recall=recall,
        model=model,
        fixed_model=fixed_model,
        ablation_model=ablation_model,
        notes=tuple(notes),
        name=name,
        tuning=tuning,
        sweep=route.sweep,
    )


def protocol_from_sweep(
    sweep,
    windows,
    *,
    target_recall,
    estimator=None,
    param_grid=DEFAULT_PARAM_GRID,
    cv=None,
    fractions=(0.3, 0.2, 0.5),
    ablation=True,
    random_state=0,
    n_jobs=None,
    progress=None,
    name="",
):
    """Run the paper's protocol on a finished sweep and its reference windows.

    On the calibration chunks (the contiguous train and validation parts), tunes the
    model's hyperparameters (by default the loss asymmetry ``gamma``) with blocked
    cross-validation, then fits Ours (:class:`SeqLengthModulator`, early stopping on the
    validation part), the Fixed (Train Len) baseline and, with ``ablation``, Ours without
    feature selection; then reports on the test part.

    Parameters
    ----------
    sweep : SweepResult
        Recall of every chunk at every length; ``sweep.lengths`` must start at 1.
    windows : ndarray of shape (n_chunks, m, n_features) or sequence of ndarray
        The chunks' reference windows, ``sweep.chunks.reference_windows(reference)``.
    target_recall : float
        Target Recall@1, in (0, 1].
    estimator : estimator, optional
        The model inside the modulator; by default :func:`paper_pipeline` with its early
        stopping on the validation part, seeded with ``random_state``.
    param_grid : dict or None, default=DEFAULT_PARAM_GRID
        Candidates for the modulator's parameters, as for
        :class:`~sklearn.model_selection.GridSearchCV` (keys such as
        ``"estimator__regress__gamma"``); the one with the largest mean
        :func:`operating_margin_score` on the folds wins. The default tries ``gamma`` in
        0.01 (the paper's value), 0.03, 0.1, 0.3 and 1: the paper's value makes
        over-prediction nearly free and, where the features do not pin the length down,
        drives every prediction to the longest length. ``None`` keeps ``estimator``'s own
        parameters (the paper's, by default).
    cv : int, cross-validation generator or None, default=None
        Folds of the calibration chunks for the search; by default 5 contiguous folds with
        :func:`chunk_gap` chunks left out around each (:class:`BlockedKFold`), so that
        overlapping windows do not leak.
    fractions : tuple of 3 float, default=(0.3, 0.2, 0.5)
        Train, validation and test fractions of the chunk list, in route order.
    ablation : bool, default=True
        Also fit the model without its feature-selection step (Table III), when its
        pipeline has one.
    random_state : int or None, default=0
        Seed of the default networks.
    n_jobs : int, optional
        Parallel fits in the search (joblib; a Dask backend works too).
    progress : bool, optional
        A progress bar over the training epochs of the default networks, shown on a
        terminal; ``False`` hides it.
    name : str, default=""
        A label for the report.

    Returns
    -------
    report : ProtocolReport
    """
    target_recall = check_target_recall(target_recall)
    route = _Route.split(sweep, windows, fractions)
    notes = _calibration_notes(route, target_recall)
    if estimator is None:
        estimator = _default_estimator(route, random_state, progress)
    model = SeqLengthModulator(clone(estimator), target_recall=target_recall, lengths=route.lengths)
    cv, not_tuned = _tuning_folds(route, param_grid, cv)
    notes += not_tuned
    tuning = None
    if cv is not None:
        tuning = _tune(model, route, param_grid, cv, n_jobs)
        model.set_params(**tuning["best_params"])
    models = _fit_models(model, route, ablation)
    return _score(models, route, target_recall, name=name, notes=notes, tuning=tuning)


def transfer_protocol(report, sweep, windows, *, fractions=(0.3, 0.2, 0.5), name=""):
    """Test the models of ``report``, fitted on one traverse pair, on another one (Table IV).

    The models are not refitted: Ours, Fixed (Train Len) and the ablation keep what they
    learned from the first pair's calibration chunks, and are scored on the test part of the
    second pair (the same contiguous split).

    Parameters
    ----------
    report : ProtocolReport
        The report of the pair the models were calibrated on.
    sweep : SweepResult
        The sweep of the other pair, with the same lengths.
    windows : ndarray or sequence of ndarray
        The other pair's reference windows.
    fractions : tuple of 3 float, default=(0.3, 0.2, 0.5)
        The split whose test part is scored.
    name : str, default=""
        A label for the report, e.g. ``"Ford 1 -> Ford 3"``.

    Returns
    -------
    report : ProtocolReport
    """
    if not isinstance(report, ProtocolReport):
        raise TypeError(f"report must be a ProtocolReport, got {type(report).__name__}")
    route = _Route.split(sweep, windows, fractions)
    if not np.array_equal(sweep.lengths, report.lengths):
        raise ValueError(
            f"the sweep's lengths {sweep.lengths.tolist()} differ from the report's "
            f"{report.lengths.tolist()}"
        )
    models = (report.model, report.fixed_model, report.ablation_model)
    return _score(models, route, report.target_recall, name=name)


def paper_protocol(
    query,
    reference,
    ground_truth,
    *,
    target_recall,
    chunk_size=75,
    step=5,
    ref_scale=1.0,
    n_jobs=None,
    progress=None,
    **options,
):
    """The paper's whole protocol on a traverse pair: chunks, sweep, fit, report.

    Cuts the pair into chunks (:func:`make_chunks`), sweeps the lengths
    (:func:`sequence_sweep`), and runs :func:`protocol_from_sweep` on the result.

    Parameters
    ----------
    query : array-like of shape (n_query, n_features) or None
        Query descriptors; may be None when ``similarity`` is given.
    reference : array-like of shape (n_reference, n_features)
        Reference descriptors: the model reads their appearance variation.
    ground_truth : sparse matrix, ndarray or sequence
        Correct matches, in any form :func:`as_ground_truth` accepts.
    target_recall : float
        Target Recall@1, in (0, 1].
    chunk_size, step, ref_scale
        Window geometry: ``size``, ``step`` and ``ref_scale`` of :func:`make_chunks`.
    n_jobs : int, optional
        Parallel threads for the sweep and parallel fits for the tuning.
    progress : bool, optional
        Progress bars for the sweep and training; by default only on a terminal.
    **options
        Keyword arguments of :func:`sequence_sweep` (such as ``lengths``, ``metric``,
        ``alignment``, ``similarity``) and of :func:`protocol_from_sweep` (such as
        ``estimator``, ``param_grid``, ``ablation``, ``random_state``, ``name``).

    Returns
    -------
    report : ProtocolReport

    Examples
    --------
    >>> from skvprseq import paper_protocol
    >>> from skvprseq.datasets import make_traverse_pair
    >>> pair = make_traverse_pair(n_frames=1200, n_features=64, random_state=0)
    >>> report = paper_protocol(pair.query, pair.reference, pair.ground_truth,
    ...                         target_recall=0.7, param_grid=None, ablation=False,
    ...                         progress=False)
    >>> [row.name for row in report.rows]
    ['No Seq', 'Ours', 'Fixed (Train Len)', 'Fixed (Match Len)', 'Fixed (Match Sects)']
    >>> report.split_sizes
    {'train': 67, 'valid': 46, 'test': 113}
    """
    sweep_options = {key: options.pop(key) for key in _SWEEP_OPTIONS if key in options}
    unknown = sorted(set(options) - _PROTOCOL_OPTIONS)
    if unknown:
        raise TypeError(f"paper_protocol() got unexpected keyword arguments {unknown}")
    reference = check_numeric_array(reference, "reference", ndim=2, finite=False)
    similarity = sweep_options.get("similarity")
    if query is None and similarity is not None:
        n_query = len(similarity)
    else:
        query = check_numeric_array(query, "query", ndim=2, finite=False)
        n_query = len(query)
    chunks = make_chunks(
        n_query, size=chunk_size, step=step, n_reference=len(reference), ref_scale=ref_scale
    )
    sweep = sequence_sweep(
        query, reference, ground_truth, chunks, n_jobs=n_jobs, progress=progress, **sweep_options
    )
    return protocol_from_sweep(
        sweep,
        chunks.reference_windows(reference),
        target_recall=target_recall,
        n_jobs=n_jobs,
        progress=progress,
        **options,
    )


def _options_of(function, *shared):
    """The keyword-only parameters of ``function`` that paper_protocol passes on, as a set."""
    parameters = inspect.signature(function).parameters.values()
    return {p.name for p in parameters if p.kind is p.KEYWORD_ONLY} - set(shared)


# What paper_protocol forwards in **options: the options of the two functions it calls.
_SWEEP_OPTIONS = _options_of(sequence_sweep, "n_jobs", "progress")
_PROTOCOL_OPTIONS = _options_of(protocol_from_sweep, "target_recall", "n_jobs", "progress")
