"""The paper's protocol on a traverse pair, and the report it produces (Tables II-IV).

Calibrate on the start of the route (contiguous 30 % train, 20 % validation), report on the
rest (50 % test): No Seq, Ours, the fixed-length baselines, the operating curve of every fixed
length, and the ablation without feature selection.
"""

import json
import math
import warnings
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from sklearn.base import clone
from sklearn.model_selection import GridSearchCV
from sklearn.pipeline import Pipeline

from ._chunks import make_chunks
from ._metrics import (
    neg_median_length_scorer,
    operating_margin_scorer,
    sects_score,
    sects_scorer,
)
from ._model_selection import BlockedKFold, chunk_gap, paper_split
from ._modulation import FixedSeqLength, SeqLengthModulator, paper_pipeline
from ._sweep import SweepResult, required_lengths, sequence_sweep
from ._validation import DEFAULT_LENGTHS, check_numeric_array, check_target_recall
from ._variation import AppearanceVariation

ABLATION_NAME = "Ours (no feat. sel.)"
# Blocked folds of the calibration chunks for tuning: on synthetic routes, 5 folds chose
# gamma better than 3 (benchmarks/bench_protocol.py); fewer training chunks per fold than
# MIN_TUNING_CHUNKS make a search meaningless.
TUNING_FOLDS = 5
MIN_TUNING_CHUNKS = 20
# The loss asymmetry decides where on the length/recall trade-off Ours lands.
DEFAULT_PARAM_GRID = MappingProxyType({"estimator__regress__gamma": (0.01, 0.03, 0.1, 0.3, 1.0)})


@dataclass(frozen=True)
class ReportRow:
    """One method's line of the report: Sects % and median sequence length on the test chunks.

    ``sects`` and ``median_length`` are NaN where the method does not exist (no fixed length
    reaches Ours' Sects %, for "Fixed (Match Sects)").
    """

    name: str
    sects: float
    median_length: float

    def to_dict(self):
        return {
            "name": self.name,
            "sects": None if math.isnan(self.sects) else self.sects,
            "median_length": None if math.isnan(self.median_length) else self.median_length,
        }


def _format(value, spec):
    return "n/a" if math.isnan(value) else format(value, spec)


def _table(rows, markdown):
    if markdown:
        lines = ["| Method | Sects % | Len |", "|---|---:|---:|"]
        lines += [
            f"| {r.name} | {_format(r.sects, '.1f')} | {_format(r.median_length, 'g')} |"
            for r in rows
        ]
        return lines
    width = max(len(r.name) for r in rows)
    lines = [f"{'Method':<{width}}  Sects %    Len", "-" * (width + 16)]
    lines += [
        f"{r.name:<{width}}  {_format(r.sects, '7.1f')}  {_format(r.median_length, '5g')}"
        for r in rows
    ]
    return lines


@dataclass(frozen=True, eq=False)
class ProtocolReport:
    """The paper's results table for one traverse pair, with what its figures need.

    Build it with :func:`paper_protocol`, :func:`protocol_from_sweep` or
    :func:`transfer_protocol`. ``str(report)`` is the terminal table, :meth:`to_markdown` the
    Markdown one, :meth:`to_json` the machine-readable report.

    Attributes
    ----------
    rows : tuple of ReportRow
        "No Seq", "Ours", "Fixed (Train Len)", "Fixed (Match Len)", "Fixed (Match Sects)".
    ablation : tuple of ReportRow or None
        "Ours (no feat. sel.)" and the fixed length matching its median (Table III).
    lengths : ndarray of int
        The sequence-length grid.
    operating_curve : ndarray of float
        Sects % of every fixed length of ``lengths`` on the test chunks.
    curve_at_ours : float
        The operating curve linearly interpolated at Ours' median length.
    above_curve : bool
        Whether Ours' Sects % exceeds ``curve_at_ours``.
    target_recall : float
    split_sizes : dict
        Number of train, validation and test chunks.
    query_start, predicted_lengths, required_lengths : ndarray of int, shape (n_test,)
        Window start frame, Ours' length and the required length of each test chunk.
    test_recall : ndarray of float, shape (n_test, n_lengths)
        Recall table of the test chunks.
    model, fixed_model, ablation_model : estimators
        Ours, the Fixed (Train Len) baseline and the ablation, fitted on the calibration chunks.
    notes : tuple of str
        What the reader should know (e.g. a target no chunk reaches).
    name : str
        A label for the traverse pair.
    tuning : dict or None
        The hyperparameter search on the calibration chunks: its criterion, ``best_params``
        and every candidate's mean margin, Sects % and median length; None without one.
    """

    rows: tuple
    ablation: tuple | None
    lengths: np.ndarray
    operating_curve: np.ndarray
    curve_at_ours: float
    above_curve: bool
    target_recall: float
    split_sizes: dict
    query_start: np.ndarray
    predicted_lengths: np.ndarray
    required_lengths: np.ndarray
    test_recall: np.ndarray
    model: object = field(repr=False)
    fixed_model: object = field(repr=False)
    ablation_model: object = field(repr=False, default=None)
    notes: tuple = ()
    name: str = ""
    tuning: dict | None = None

    def row(self, name):
        """The row called ``name`` (of ``rows`` or ``ablation``)."""
        for row in (*self.rows, *(self.ablation or ())):
            if row.name == name:
                return row
        raise KeyError(f"no row named {name!r}; rows are {[r.name for r in self.rows]}")

    def _summary(self):
        ours = self.row("Ours")
        sizes = self.split_sizes
        where = "above" if self.above_curve else "not above"
        return (
            f"Target Recall@1 {self.target_recall:g}; chunks: {sizes['train']} train, "
            f"{sizes['valid']} validation, {sizes['test']} test.",
            f"Ours is {where} the operating curve: {ours.sects:.1f} % of chunks at median "
            f"length {ours.median_length:g}, against {self.curve_at_ours:.1f} % for fixed "
            f"lengths there.",
        )

    def _tuning(self):
        if self.tuning is None:
            return ()
        best = ", ".join(
            f"{k.rsplit('__', 1)[-1]}={v:g}" for k, v in self.tuning["best_params"].items()
        )
        tried = "; ".join(
            ", ".join(f"{k.rsplit('__', 1)[-1]}={v:g}" for k, v in c["params"].items())
            + f": {c['margin']:+.1f}"
            for c in self.tuning["candidates"]
        )
        return (
            f"Tuned on the calibration chunks ({self.tuning['n_splits']} blocked folds, "
            f"margin above the operating curve): {best}. Candidates: {tried}.",
        )

    def _curve(self):
        pairs = ", ".join(
            f"{length}: {sects:.1f}"
            for length, sects in zip(self.lengths.tolist(), self.operating_curve)
        )
        return f"Operating curve (Sects % of each fixed length): {pairs}"

    def to_text(self):
        """The report as a plain-text table for a terminal."""
        title = [f"skvprseq report: {self.name}"] if self.name else []
        lines = [*title, *self._summary(), "", *_table(self.rows, markdown=False)]
        if self.ablation:
            lines += ["", "Ablation (Table III)", *_table(self.ablation, markdown=False)]
        lines += ["", self._curve(), *self._tuning(), *self.notes]
        return "\n".join(lines)

    __str__ = to_text

    def to_markdown(self):
        """The report as Markdown tables."""
        title = [f"## {self.name}", ""] if self.name else []
        lines = [*title, *self._summary(), "", *_table(self.rows, markdown=True)]
        if self.ablation:
            lines += ["", "Ablation (Table III):", "", *_table(self.ablation, markdown=True)]
        lines += ["", self._curve(), *self._tuning(), *[f"> {note}" for note in self.notes]]
        return "\n".join(lines) + "\n"

    def to_dict(self):
        """The report's numbers as plain Python types (what :meth:`to_json` writes)."""
        return {
            "name": self.name,
            "target_recall": self.target_recall,
            "lengths": self.lengths.tolist(),
            "split_sizes": dict(self.split_sizes),
            "rows": [row.to_dict() for row in self.rows],
            "ablation": None if self.ablation is None else [r.to_dict() for r in self.ablation],
            "operating_curve": self.operating_curve.tolist(),
            "curve_at_ours": self.curve_at_ours,
            "above_curve": bool(self.above_curve),
            "test_chunks": {
                "query_start": self.query_start.tolist(),
                "predicted_length": self.predicted_lengths.tolist(),
                "required_length": self.required_lengths.tolist(),
                "recall": self.test_recall.tolist(),
            },
            "tuning": self.tuning,
            "notes": list(self.notes),
        }

    def to_json(self, path=None, *, indent=2):
        """The report as JSON text; also written to ``path`` when given."""
        text = json.dumps(self.to_dict(), indent=indent)
        if path is not None:
            with open(path, "w", encoding="utf-8") as file:
                file.write(text + "\n")
        return text


def _fixed_sects(test_recall, target_recall):
    return 100.0 * (test_recall >= target_recall).mean(axis=0)


def _match_length(lengths, median_length):
    """The grid length nearest ``median_length``; ties go to the longer length."""
    distance = np.abs(lengths - median_length)
    return int(lengths[np.flatnonzero(distance == distance.min())[-1]])


def _ours_rows(name, predicted, test_recall, lengths, target_recall, curve):
    sects = sects_score(test_recall, predicted, lengths=lengths, target_recall=target_recall)
    median = float(np.median(predicted))
    matched = _match_length(lengths, median)
    ours = ReportRow(name, sects, median)
    match_len = ReportRow("Fixed (Match Len)", float(curve[lengths == matched][0]), matched)
    return ours, match_len


def _report(
    models,
    windows,
    recall,
    lengths,
    target_recall,
    query_start,
    split_sizes,
    name,
    notes=(),
    tuning=None,
):
    model, fixed_model, ablation_model = models
    curve = _fixed_sects(recall, target_recall)
    predicted = np.asarray(model.predict(windows))
    ours, match_len = _ours_rows("Ours", predicted, recall, lengths, target_recall, curve)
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
        ablation = _ours_rows(
            ABLATION_NAME,
            np.asarray(ablation_model.predict(windows)),
            recall,
            lengths,
            target_recall,
            curve,
        )
    curve_at_ours = float(np.interp(ours.median_length, lengths, curve))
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
        split_sizes=split_sizes,
        query_start=np.asarray(query_start),
        predicted_lengths=predicted,
        required_lengths=required_lengths(recall, lengths, target_recall=target_recall),
        test_recall=recall,
        model=model,
        fixed_model=fixed_model,
        ablation_model=ablation_model,
        notes=tuple(notes),
        name=name,
        tuning=tuning,
    )


def _take(windows, part):
    """Contiguous chunk range of ``windows`` (a slice keeps a strided view a view)."""
    return windows[part[0] : part[-1] + 1]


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


def _split(n_chunks, fractions):
    parts = paper_split(n_chunks, fractions)
    if min(len(part) for part in parts) == 0 or len(parts[0]) < 2:
        sizes = "/".join(str(len(part)) for part in parts)
        raise ValueError(
            f"{n_chunks} chunks are too few for the train/validation/test split (got {sizes}); "
            "use a longer route, or smaller chunks or step"
        )
    return parts


def _tune(model, windows, recall, param_grid, cv, n_jobs):
    """Grid search on the calibration chunks for the largest margin above the operating curve.

    The paper's pipeline starts with the stateless :class:`AppearanceVariation`: it is
    computed once here, not once per candidate and fold.
    """
    estimator, X = model.estimator, windows
    if isinstance(estimator, Pipeline) and isinstance(estimator.steps[0][1], AppearanceVariation):
        X = estimator.steps[0][1].fit_transform(windows)
        estimator = estimator[1:]
    search = GridSearchCV(
        clone(model).set_params(estimator=estimator),
        dict(param_grid) if isinstance(param_grid, MappingProxyType) else param_grid,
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
    search.fit(X, recall)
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
        Also fit the model without its feature-selection step (Table III).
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
    _check_sweep_and_windows(sweep, windows)
    target_recall = check_target_recall(target_recall)
    lengths = sweep.lengths
    train, valid, test = _split(len(sweep.recall), fractions)
    calibration = np.concatenate([train, valid])
    calib_windows, calib_recall = _take(windows, calibration), sweep.recall[calibration]
    notes = []
    if not (calib_recall >= target_recall).any():
        message = (
            f"no calibration chunk reaches target_recall={target_recall:g} at any length; "
            "each chunk's required length falls back to its best length"
        )
        warnings.warn(message, UserWarning, stacklevel=2)
        notes.append(message[0].upper() + message[1:] + ".")
    if estimator is None:
        estimator = paper_pipeline(
            regress__validation_fraction=len(valid) / len(calibration),
            regress__random_state=random_state,
            regress__verbose=0 if progress is False else 1,
        )
    model = SeqLengthModulator(clone(estimator), target_recall=target_recall, lengths=lengths)
    tuning = None
    if param_grid is not None and cv is None:
        cv = BlockedKFold(TUNING_FOLDS, gap=chunk_gap(sweep.chunks))
        test_size = math.ceil(len(calibration) / TUNING_FOLDS)
        if len(calibration) - test_size - 2 * cv.gap < MIN_TUNING_CHUNKS:
            notes.append(
                f"Not tuned: {len(calibration)} calibration chunks leave fewer than "
                f"{MIN_TUNING_CHUNKS} training chunks in {TUNING_FOLDS} blocked folds (gap "
                f"{cv.gap}); the model keeps its own hyperparameters."
            )
            param_grid = None
    if param_grid is not None:
        quiet = model.estimator.get_params().get("regress__verbose") == 1
        search_model = clone(model).set_params(estimator__regress__verbose=0) if quiet else model
        tuning = _tune(search_model, calib_windows, calib_recall, param_grid, cv, n_jobs)
        model.set_params(**tuning["best_params"])
    model.fit(calib_windows, calib_recall)
    fixed = FixedSeqLength(target_recall=target_recall, lengths=lengths)
    fixed.fit(calib_windows, calib_recall)
    ablation_model = None
    if ablation and "select" in getattr(model.estimator, "named_steps", {}):
        ablation_model = clone(model).set_params(estimator__select="passthrough")
        ablation_model.fit(calib_windows, calib_recall)
    return _report(
        (model, fixed, ablation_model),
        _take(windows, test),
        sweep.recall[test],
        lengths,
        target_recall,
        sweep.chunks.query_start[test],
        {"train": len(train), "valid": len(valid), "test": len(test)},
        name,
        notes,
        tuning,
    )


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
    _check_sweep_and_windows(sweep, windows)
    if not np.array_equal(sweep.lengths, report.lengths):
        raise ValueError(
            f"the sweep's lengths {sweep.lengths.tolist()} differ from the report's "
            f"{report.lengths.tolist()}"
        )
    train, valid, test = _split(len(sweep.recall), fractions)
    return _report(
        (report.model, report.fixed_model, report.ablation_model),
        _take(windows, test),
        sweep.recall[test],
        report.lengths,
        report.target_recall,
        sweep.chunks.query_start[test],
        {"train": len(train), "valid": len(valid), "test": len(test)},
        name,
    )


def paper_protocol(
    query,
    reference,
    ground_truth,
    *,
    target_recall,
    chunk_size=75,
    step=5,
    ref_scale=1.0,
    lengths=DEFAULT_LENGTHS,
    metric="cosine",
    alignment="centered",
    similarity=None,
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
        Window geometry, see :func:`make_chunks`.
    lengths, metric, alignment, similarity
        Sweep settings, see :func:`sequence_sweep`.
    estimator, param_grid, cv, fractions, ablation, random_state, name
        See :func:`protocol_from_sweep`.
    n_jobs : int, optional
        Parallel threads for the sweep and parallel fits for the tuning.
    progress : bool, optional
        Progress bars for the sweep and training; by default only on a terminal.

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
    reference = check_numeric_array(reference, "reference", ndim=2, finite=False)
    n_query = len(similarity) if query is None and similarity is not None else None
    if n_query is None:
        query = check_numeric_array(query, "query", ndim=2, finite=False)
        n_query = len(query)
    chunks = make_chunks(
        n_query, size=chunk_size, step=step, n_reference=len(reference), ref_scale=ref_scale
    )
    sweep = sequence_sweep(
        query,
        reference,
        ground_truth,
        chunks,
        lengths=lengths,
        metric=metric,
        alignment=alignment,
        similarity=similarity,
        n_jobs=n_jobs,
        progress=progress,
    )
    return protocol_from_sweep(
        sweep,
        chunks.reference_windows(reference),
        target_recall=target_recall,
        estimator=estimator,
        param_grid=param_grid,
        cv=cv,
        fractions=fractions,
        ablation=ablation,
        random_state=random_state,
        n_jobs=n_jobs,
        progress=progress,
        name=name,
    )
