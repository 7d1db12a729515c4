"""The paper's protocol on a traverse pair: split the route, tune, fit, score (Tables II-IV).

Calibrate on the start of the route (contiguous 30 % train, 20 % validation), report on the
rest (50 % test): No Seq, Ours, the fixed-length baselines, the operating curve of every fixed
length, and the ablation without feature selection. Each step is a small function; the
:class:`Route` they share holds the sweep, the windows and the split. The report
(:mod:`._report`) presents what the fitted models do on the test part.
"""

import inspect
import math
import warnings
from collections.abc import Mapping
from dataclasses import replace
from numbers import Real
from types import MappingProxyType

import numpy as np
from sklearn.base import clone
from sklearn.feature_selection import SelectorMixin
from sklearn.model_selection import GridSearchCV

from .._compat import HasMethods, StrOptions, validate_params
from .._constraints import (
    CONFIDENCE_LEVEL,
    FRACTION,
    N_JOBS,
    POSITIVE_INT,
    POSITIVE_REAL,
    TARGET_RECALL,
)
from .._validation import check_numeric_array
from ..engine._chunks import WINDOWS, chunks_by
from ..engine._grid import DEFAULT_LENGTHS, grid_columns
from ..engine._grid_rules import offset_trade_off
from ..engine._sweep import SweepResult, sequence_sweep
from ..model._adaptive import QueryAdaptiveLength, evidence_of, threshold_trade_off
from ..model._modulation import (
    FixedSeqLength,
    SeqLengthModulator,
    paper_pipeline,
    precomputed_head,
)
from ._chunk_sizing import chunk_geometry
from ._deployed_windows import DEPLOYED, deployed_chunks
from ._matching import (
    AUTO,
    VELOCITY_SEARCH,
    check_enhance_setting,
    check_speed_range_setting,
    check_velocities_setting,
)
from ._matching import choose as choose_matching
from ._methods import (
    ABLATION,
    ADAPTIVE,
    ADAPTIVE_CALIBRATED,
    ADAPTIVE_THRESHOLD_CURVE,
    FIXED_CALIBRATED,
    FIXED_TRAIN_LEN,
    OURS,
    OURS_CALIBRATED,
    OURS_OFFSET_CURVE,
)
from ._metrics import neg_median_length_scorer, operating_margin_scorer, sects_scorer
from ._report import ProtocolReport, build_report
from ._route import Route
from ._splits import PAPER_FRACTIONS, BlockedKFold, chunk_gap, paper_split

# Blocked folds of the calibration chunks for tuning (5 chose gamma better than 3 on the
# synthetic routes of benchmarks/bench_protocol.py); with fewer training chunks per fold
# than MIN_TUNING_CHUNKS a search means nothing.
TUNING_FOLDS = 5
MIN_TUNING_CHUNKS = 20
# The loss asymmetry decides where on the length/recall trade-off Ours lands. One value, not
# a search: the folds' margins of gamma = 0.1, 0.3 and 1 differ by less than their noise
# (each fold's median length jumps between grid lengths; averaging networks does not remove
# that), so a search picked a different gamma, and Sects %, for a different random_state.
# The user guide's "Seed dependence" section has the measurements (bench_stability.py).
DEFAULT_PARAM_GRID = MappingProxyType({"estimator__regress__gamma": (0.3,)})
# Networks averaged by the default model: one network's lengths move with its seeds.
DEFAULT_N_NETWORKS = 3
# The adaptive rows stop on summed evidence: a longer sequence may stop with a smaller gap
# per frame. On the real Nordland half and the synthetic worlds it lies further above the
# fixed lengths than the per-frame gap (the user guide's adaptive page has the numbers).
ADAPTIVE_EVIDENCE = "sum"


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
    """The paper's pipeline: DEFAULT_N_NETWORKS networks, early stopping on the validation part."""
    return paper_pipeline(
        regress__validation_fraction=len(route.valid) / len(route.calibration),
        regress__n_networks=DEFAULT_N_NETWORKS,
        regress__random_state=random_state,
        regress__progress=progress is not False,
    )


def blocked_folds(n_chunks, gap, n_splits=TUNING_FOLDS):
    """``BlockedKFold(n_splits, gap=gap)``, or None where a fold would train on fewer than
    MIN_TUNING_CHUNKS of ``n_chunks`` chunks (a middle test block loses a gap each side)."""
    if n_chunks - math.ceil(n_chunks / n_splits) - 2 * gap < MIN_TUNING_CHUNKS:
        return None
    return BlockedKFold(n_splits, gap=gap)


def _fewest_for_folds(gap):
    """The fewest chunks for which :func:`blocked_folds` gives folds (60 for gap 14)."""
    n_chunks = MIN_TUNING_CHUNKS + 2 * gap
    while blocked_folds(n_chunks, gap) is None:
        n_chunks += 1
    return n_chunks


# What a calibration part too short for blocked folds leaves out, filled in by
# _calibration_folds: why (shortfall), the folds' gap, and how many chunks would do (fewest).
_NOT_TUNED = (
    "Not tuned: {shortfall} (gap {gap}; tuning needs at least {fewest} calibration chunks); "
    "the model keeps its own hyperparameters."
)
_NOT_CALIBRATED = (
    f"{OURS_CALIBRATED} not fitted: {{shortfall}} (gap {{gap}}) for its out-of-fold offset; "
    "it needs at least {fewest} calibration chunks."
)


def _calibration_folds(n_chunks, gap, note):
    """Blocked folds of ``n_chunks`` calibration chunks and no notes, or None and ``note``
    (``_NOT_TUNED`` or ``_NOT_CALIBRATED``) saying why not."""
    folds = blocked_folds(n_chunks, gap)
    if folds is not None:
        return folds, []
    shortfall = (
        f"{n_chunks} calibration chunks leave fewer than {MIN_TUNING_CHUNKS} training chunks "
        f"in {TUNING_FOLDS} blocked folds"
    )
    return None, [note.format(shortfall=shortfall, gap=gap, fewest=_fewest_for_folds(gap))]


def _tuning_folds(route, param_grid, cv):
    """The folds to tune on, or None (and why not) when the calibration part is too short."""
    if param_grid is None:
        return None, []
    if cv is not None:
        return cv, []
    return _calibration_folds(len(route.calibration), chunk_gap(route.sweep.chunks), _NOT_TUNED)


def _silenced(model):
    """``model`` with every nested progress bar off: a search fits it many times."""
    quiet = {key: False for key in model.get_params() if key.endswith("progress")}
    return clone(model).set_params(**quiet)


def _tune(model, route, param_grid, cv, n_jobs):
    """Grid search on the calibration chunks for the largest margin above the operating curve."""
    calibration = route.calibration
    estimator, X = precomputed_head(model.estimator, route.windows_of(calibration))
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


def _fit_models(model, route, ablation, coverage, confidence_level):
    """Every method, fitted on the calibration chunks only: ``({row name: estimator},
    notes)``; the notes say which calibrated method a short route leaves out."""
    part = route.calibration
    windows, recall = route.windows_of(part), route.recall_of(part)
    grid = {"target_recall": model.target_recall, "lengths": route.lengths}
    models = {
        OURS: model.fit(windows, recall),
        FIXED_TRAIN_LEN: FixedSeqLength(**grid).fit(windows, recall),
    }
    ablation_model = _without_selection(model) if ablation else None
    if ablation_model is not None:
        models[ABLATION] = ablation_model.fit(windows, recall)
    sweep = route.sweep
    if sweep.per_query:
        outcomes = (sweep.confidence[part], sweep.correct[part])
        frames = sweep.frames[part]
        adaptive = QueryAdaptiveLength(**grid, evidence=ADAPTIVE_EVIDENCE)
        models[ADAPTIVE] = adaptive.fit(*outcomes, frames=frames)
    if coverage is None:
        return models, []
    gap = chunk_gap(sweep.chunks)
    # A block of the bootstrap spans the chunks that share frames with one window.
    promise = {"coverage": coverage, "confidence_level": confidence_level, "block_size": gap + 1}
    with warnings.catch_warnings():
        # The report says, per method, whether the coverage can be promised.
        warnings.filterwarnings("ignore", message="coverage=.* cannot be promised")
        models[FIXED_CALIBRATED] = FixedSeqLength(**grid, **promise).fit(windows, recall)
        folds, notes = _calibration_folds(len(part), gap, _NOT_CALIBRATED)
        if folds is not None:
            calibrated = clone(model).set_params(**promise, cv=folds)
            models[OURS_CALIBRATED] = calibrated.fit(windows, recall)
        if sweep.per_query:
            adaptive = QueryAdaptiveLength(**grid, **promise, evidence=ADAPTIVE_EVIDENCE)
            models[ADAPTIVE_CALIBRATED] = adaptive.fit(*outcomes, frames=frames)
    return models, notes


def _lengths_on(model, route, part):
    """The lengths ``model`` uses on the chunks ``part``: per chunk, or per query."""
    if isinstance(model, QueryAdaptiveLength):
        return model.predict(route.sweep.confidence[part], frames=route.sweep.frames[part])
    return np.asarray(model.predict(route.windows_of(part)))


def _method_curves(models, test_lengths, route, target_recall):
    """Each adaptive method's own operating curve on the test chunks, swept over its knob.

    Ours over a grid offset added to its lengths; the query-adaptive length over its
    threshold. ``{name: (median lengths, Sects %)}``.
    """
    curves = {}
    lengths, test = route.lengths, route.test
    if OURS in test_lengths:
        columns = grid_columns(test_lengths[OURS], lengths)
        _, sects, median, _ = offset_trade_off(
            route.recall_of(test), columns, lengths, target_recall
        )
        curves[OURS_OFFSET_CURVE] = (median, sects)
    if ADAPTIVE in models:
        sweep = route.sweep
        adaptive = models[ADAPTIVE]
        evidence = evidence_of(sweep.confidence[test], sweep.frames[test], adaptive.evidence)
        thresholds = adaptive.calibration_["thresholds"]
        sects, median, _ = threshold_trade_off(
            evidence, sweep.correct[test], thresholds, lengths, target_recall
        )
        curves[ADAPTIVE_THRESHOLD_CURVE] = (median, sects)
    return curves


def _test_report(models, route, target_recall, **report):
    """Run the fitted ``models`` on the test part of ``route`` and report what they did
    (``report``: the keyword arguments of :func:`build_report`)."""
    test_lengths = {
        method: _lengths_on(model, route, route.test)
        for method, model in models.items()
        if method != FIXED_TRAIN_LEN
    }
    # What the recommendation is chosen from: the deployable methods on the calibration part.
    calibration_lengths = {
        method: _lengths_on(model, route, route.calibration)
        for method, model in models.items()
        if method not in (FIXED_TRAIN_LEN, ABLATION)
    }
    return build_report(
        models,
        route,
        target_recall,
        test_lengths=test_lengths,
        method_curves=_method_curves(models, test_lengths, route, target_recall),
        calibration_lengths=calibration_lengths,
        **report,
    )


# The protocol's functions check their own parameters and let the functions they call check
# theirs (prefer_skip_nested_validation=False): options pass through to them unchecked here.
@validate_params(
    {
        "sweep": [SweepResult],
        "windows": ["array-like"],
        "target_recall": [TARGET_RECALL],
        "estimator": [HasMethods(["fit", "predict"]), None],
        "param_grid": [Mapping, list, None],
        "cv": ["cv_object"],
        "fractions": ["array-like"],
        "ablation": ["boolean"],
        "coverage": [FRACTION, None],
        "confidence_level": [CONFIDENCE_LEVEL, None],
        "random_state": ["random_state"],
        "n_jobs": N_JOBS,
        "progress": ["boolean", None],
        "name": [str],
    },
    prefer_skip_nested_validation=False,
)
def protocol_from_sweep(
    sweep,
    windows,
    *,
    target_recall,
    estimator=None,
    param_grid=DEFAULT_PARAM_GRID,
    cv=None,
    fractions=PAPER_FRACTIONS,
    ablation=True,
    coverage=None,
    confidence_level=0.9,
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
    feature selection; then reports on the test part. A sweep with per-query outcomes
    (``per_query=True``) adds "Adaptive (query)", a :class:`QueryAdaptiveLength` on summed
    evidence (``evidence="sum"``) whose threshold is chosen on the calibration chunks. With
    ``coverage``, "Fixed (calibrated)", "Ours (calibrated)" (out-of-fold offset on blocked
    folds) and "Adaptive (calibrated)" are each fitted on the calibration chunks: the
    cheapest setting whose lower confidence bound (at ``confidence_level``, a moving-block
    bootstrap over blocks of one window's overlapping chunks) of Sects % reaches
    ``100 * coverage``, as does its Sects % on each of up to 4 consecutive stretches of the
    calibration part, else the safest. The report says, per method, what was promised, at
    which level, on how many independent windows, what a forward check inside the
    calibration part gave (calibrate on the stretches so far, check the next) and what the
    test part achieved.

    A short calibration part shrinks the protocol rather than stopping it: without enough
    chunks for blocked folds the model is not tuned and "Ours (calibrated)" is left out,
    with fewer than two windows' worth of chunks no coverage can be promised, and each is
    said in the report's notes.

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
        stopping on the validation part and 3 networks averaged (``regress__n_networks=3``,
        see :class:`SeqLengthRegressor`), seeded with ``random_state``.
    param_grid : dict or None, default=DEFAULT_PARAM_GRID
        Candidates for the modulator's parameters, as for
        :class:`~sklearn.model_selection.GridSearchCV` (keys such as
        ``"estimator__regress__gamma"``); the one with the largest mean
        :func:`operating_margin_score` on the folds wins. The default is the single value
        ``gamma=0.3``, whose margin on the folds the report gives: the paper's 0.01 makes
        over-prediction nearly free and, where the features do not pin the length down,
        drives every prediction to the longest length; and a search among 0.01, 0.03, 0.1,
        0.3 and 1 (the default before) cannot tell them apart on the folds, so it picked a
        different ``gamma``, and a different Sects %, for a different ``random_state``
        (:ref:`seed-dependence`). ``None`` keeps ``estimator``'s own parameters (the
        paper's, by default).
    cv : int, cross-validation generator or None, default=None
        Folds of the calibration chunks for the search; by default 5 contiguous folds with
        :func:`chunk_gap` chunks left out around each (:class:`BlockedKFold`), so that
        overlapping windows do not leak.
    fractions : tuple of 3 float, default=(0.3, 0.2, 0.5)
        Train, validation and test fractions of the chunk list, in route order.
    ablation : bool, default=True
        Also fit the model without its feature-selection step (Table III), when its
        pipeline has one.
    coverage : float or None, default=None
        The share of chunks, in (0, 1], that should meet the target: adds the calibrated
        rows (see above).
    confidence_level : float or None, default=0.9
        The level of the coverage promise's lower bound, in (0, 1); None compares the
        calibration Sects % itself with the coverage (no promise).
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
    route = Route.split(sweep, windows, fractions)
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
    models, not_fitted = _fit_models(model, route, ablation, coverage, confidence_level)
    return _test_report(
        models,
        route,
        target_recall,
        coverage=coverage,
        confidence_level=confidence_level,
        name=name,
        notes=notes + not_fitted,
        tuning=tuning,
    )


@validate_params(
    {
        "report": [ProtocolReport],
        "sweep": [SweepResult],
        "windows": ["array-like"],
        "fractions": ["array-like"],
        "name": [str],
    },
    prefer_skip_nested_validation=False,
)
def transfer_protocol(report, sweep, windows, *, fractions=PAPER_FRACTIONS, name=""):
    """Test the models of ``report``, fitted on one traverse pair, on another one (Table IV).

    The models are not refitted: Ours, Fixed (Train Len), the ablation and the other
    methods keep what they learned from the first pair's calibration chunks, and are scored
    on the test part of the second pair (the same contiguous split). The query-adaptive
    methods need per-query outcomes in ``sweep``; without them they are left out.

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
    route = Route.split(sweep, windows, fractions)
    if not np.array_equal(sweep.lengths, report.lengths):
        raise ValueError(
            f"the sweep's lengths {sweep.lengths.tolist()} differ from the report's "
            f"{report.lengths.tolist()}"
        )
    models = {
        method: model
        for method, model in report.models.items()
        if sweep.per_query or not isinstance(model, QueryAdaptiveLength)
    }
    # The calibrated rows keep their calibration on the first pair; the coverage summary,
    # which compares calibration with test chunks of one pair, does not apply.
    return _test_report(models, route, report.target_recall, name=name)


@validate_params(
    {
        "query": ["array-like", None],  # None with a precomputed similarity=
        "reference": ["array-like"],
        "ground_truth": "no_validation",  # its many forms: as_ground_truth checks them
        "target_recall": [TARGET_RECALL],
        "chunk_size": [POSITIVE_INT, None],
        "step": [POSITIVE_INT, None],
        "ref_scale": [POSITIVE_REAL],
        "windows": [StrOptions(set(WINDOWS) | set(DEPLOYED))],
        "query_xy": ["array-like", None],
        "reference_xy": ["array-like", None],
        "velocities": [StrOptions({AUTO}), "array-like", Real],
        "speed_range": ["array-like", None],
        "enhance": [StrOptions({AUTO}), POSITIVE_INT, None],
        "n_jobs": N_JOBS,
        "progress": ["boolean", None],
    },
    prefer_skip_nested_validation=False,
)
def paper_protocol(
    query,
    reference,
    ground_truth,
    *,
    target_recall,
    chunk_size=None,
    step=None,
    ref_scale=1.0,
    windows="linear",
    query_xy=None,
    reference_xy=None,
    velocities=AUTO,
    enhance=AUTO,
    speed_range=None,
    n_jobs=None,
    progress=None,
    **options,
):
    """The paper's whole protocol on a traverse pair: chunks, sweep, fit, report.

    Cuts the pair into chunks (:func:`make_chunks`, or where the route is:
    :func:`chunks_from_ground_truth`, :func:`chunks_from_positions`), chooses on the
    calibration chunks whether to search velocities and whether to enhance contrast, sweeps
    the lengths (:func:`sequence_sweep`), and runs :func:`protocol_from_sweep` on the result.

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
    chunk_size, step : int, optional
        Window geometry: ``size`` and ``step`` of :func:`make_chunks`. They default to the
        paper's 75 and 5; when neither is given and
        the route is too short for them to leave enough calibration chunks for the tuning,
        they are chosen: the largest chunk size from 75 down to 10 and for it the largest step
        from 5 down to 1 that do (chunks of 10 frames every frame, untuned, on a route too
        short even for that: at least 16 query frames); the report's first note says what
        was chosen and why.
    ref_scale : float, default=1.0
        Reference frames per query frame, ``ref_scale`` of :func:`make_chunks`: the reference
        windows hold ``round(chunk_size * ref_scale)`` frames whatever places them.
    windows : {"linear", "ground-truth", "positions", "tracked", "global"}, default="linear"
        Where the reference windows are: from the frame rates (frame-aligned traverses, or
        traverses recorded at known rates), centered where the ground truth says the route is
        (what sequences can do where the prior is right), where noisy positions say
        (a GPS prior; give ``query_xy`` and ``reference_xy``), or the windows a robot's own
        localizer will search: ``"tracked"``, simulated causally by running
        ``OnlineLocalizer(prior="track")`` over the query traverse, and ``"global"``, the
        whole reference (see :ref:`def-deployed-windows`). These two need ``query``.
    query_xy, reference_xy : array-like of shape (n, n_dims), optional
        The traverses' positions, for ``windows="positions"``.
    velocities : "auto" or sequence of float, default="auto"
        The velocities of the sweep (see :func:`sequence_sweep`); ``"auto"`` chooses, on the
        calibration chunks, between straight sequences, the search over
        ``VELOCITY_SEARCH`` = (0.6, 0.8, 1, 1.25, 1.6) and the speed range
        ``SPEED_RANGE_SEARCH`` = (0.6, 1.6) (every velocity ``e / (L - 1)`` of each length).
    enhance : "auto", int or None, default="auto"
        The contrast enhancement of the sweep; ``"auto"`` chooses between none and a radius
        of ``CONTRAST_RADIUS`` = 10.
    speed_range : (float, float), optional
        A speed range for the sweep instead of ``velocities`` (see :func:`sequence_sweep`);
        leave ``velocities`` to ``"auto"`` then.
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
        Its ``matching`` says how frames and sequences were matched and, where the protocol
        chose, what each candidate setting gave on the calibration chunks.

    Notes
    -----
    With ``"auto"``, every candidate setting sweeps the calibration chunks (at most six
    sweeps of half the route); the one with the largest mean Sects % over the fixed lengths
    wins, a costlier one (a velocity search, enhancement) only if it beats a cheaper one by
    ``MIN_GAIN`` = 1 point. The test chunks take no part in the choice.

    Examples
    --------
    >>> from skvprseq import paper_protocol
    >>> from skvprseq.datasets import make_traverse_pair
    >>> pair = make_traverse_pair(n_frames=1200, n_features=64, random_state=0)
    >>> report = paper_protocol(pair.query, pair.reference, pair.ground_truth,
    ...                         target_recall=0.7, param_grid=None, ablation=False,
    ...                         progress=False)
    >>> [row.name for row in report.rows]  # doctest: +NORMALIZE_WHITESPACE
    ['No Seq', 'Ours', 'Fixed (Train Len)', 'Fixed (Match Len)', 'Fixed (Match Sects)',
     'Adaptive (query)']
    >>> report.split_sizes
    {'train': 67, 'valid': 46, 'test': 113}
    """
    sweep_options = {key: options.pop(key) for key in _SWEEP_OPTIONS if key in options}
    # Per-query outcomes give the query-adaptive rows.
    sweep_options.setdefault("per_query", True)
    unknown = sorted(set(options) - _PROTOCOL_OPTIONS)
    if unknown:
        raise TypeError(f"paper_protocol() got unexpected keyword arguments {unknown}")
    # A client's workers open the files the arrays map: the sweep gets them as given.
    given = (query, reference)
    reference = check_numeric_array(reference, "reference", ndim=2, finite=False)
    similarity = sweep_options.get("similarity")
    if query is None and similarity is not None:
        n_query = len(similarity)
    else:
        query = check_numeric_array(query, "query", ndim=2, finite=False)
        n_query = len(query)
    velocities = check_velocities_setting(velocities)
    speed_range = check_speed_range_setting(speed_range, velocities)
    enhance = check_enhance_setting(enhance, len(reference))
    if sweep_options.get("candidates") is not None and enhance == AUTO:
        # Contrast enhancement needs every similarity's neighbours, which a candidate search
        # never computes: the choice is among the velocities only.
        enhance = None
    fractions = options.get("fractions", PAPER_FRACTIONS)
    chunk_size, step, sizing = chunk_geometry(n_query, chunk_size, step, fractions)
    if windows in DEPLOYED:
        if query is None or query_xy is not None or reference_xy is not None:
            raise ValueError(
                f"windows={windows!r} runs the localizer over the query descriptors: give query "
                "(not only a similarity), and no query_xy or reference_xy"
            )
        chunks, _ = deployed_chunks(
            windows,
            query,
            reference,
            size=chunk_size,
            step=step,
            ref_scale=ref_scale,
            length=int(np.max(sweep_options.get("lengths", DEFAULT_LENGTHS))),
            # The track of the velocities the deployed localizer searches, as far as they
            # are known before the choice: a speed range, or the five velocities for "auto".
            velocities=(
                None
                if speed_range is not None
                else VELOCITY_SEARCH
                if isinstance(velocities, str)
                else velocities
            ),
            speed_range=speed_range,
            metric=sweep_options.get("metric", "cosine"),
            enhance=None if isinstance(enhance, str) else enhance,
        )
    else:
        chunks = chunks_by(
            windows,
            n_query,
            len(reference),
            ground_truth,
            query_xy,
            reference_xy,
            size=chunk_size,
            step=step,
            ref_scale=ref_scale,
        )
    train, valid, _ = paper_split(len(chunks), fractions)
    # The calibration sweeps run in this process.
    choice_options = {k: v for k, v in sweep_options.items() if k not in ("per_query", "client")}
    with warnings.catch_warnings():
        # The sweep of the whole route below names every blank frame: once is enough.
        warnings.filterwarnings("ignore", message=r".*frames? (are|is) constant \(blank\)")
        velocities, speed_range, enhance, choice = choose_matching(
            query,
            reference,
            ground_truth,
            chunks,
            np.concatenate([train, valid]),
            target_recall=target_recall,
            velocities=velocities,
            enhance=enhance,
            speed_range=speed_range,
            n_jobs=n_jobs,
            progress=False,
            **choice_options,
        )
    if sweep_options.get("client") is not None:
        query, reference = given
    sweep = sequence_sweep(
        query,
        reference,
        ground_truth,
        chunks,
        velocities=velocities,
        speed_range=speed_range,
        enhance=enhance,
        n_jobs=n_jobs,
        progress=progress,
        **sweep_options,
    )
    report = protocol_from_sweep(
        sweep,
        chunks.reference_windows(reference),
        target_recall=target_recall,
        n_jobs=n_jobs,
        progress=progress,
        **options,
    )
    notes = report.notes if sizing is None else (sizing, *report.notes)
    return replace(
        report,
        notes=notes,
        matching={**report.matching, "windows": windows, "choice": choice},
    )


def _options_of(function, *shared):
    """The keyword-only parameters of ``function`` that paper_protocol passes on, as a set."""
    parameters = inspect.signature(function).parameters.values()
    return {p.name for p in parameters if p.kind is p.KEYWORD_ONLY} - set(shared)


# What paper_protocol forwards in **options: the options of the two functions it calls.
_SWEEP_OPTIONS = _options_of(
    sequence_sweep, "n_jobs", "progress", "velocities", "enhance", "speed_range"
)
_PROTOCOL_OPTIONS = _options_of(protocol_from_sweep, "target_recall", "n_jobs", "progress")
