"""The protocol's report: Tables II-IV for one traverse pair, as text, Markdown and JSON.

:func:`build_report` turns what the protocol did on the test part (the lengths each method
used there, its fitted models) into the rows, the coverage summary and the notes.
"""

import json
import math
from dataclasses import dataclass, field

import numpy as np

from .._validation import read_only
from ..engine._grid import grid_columns
from ..engine._grid_rules import (
    curve_at,
    margin_above_curve,
    operating_curve,
    required_columns,
    sects_percent,
    snap,
)
from ..model._coverage import RULE, shortfall_of, shortfall_text, stretch_count
from ._forward import FORWARD_TOLERANCE, forward_check
from ._matching import describe
from ._methods import (
    ABLATION,
    ADAPTIVE_CALIBRATED,
    FIXED_CALIBRATED,
    FIXED_MATCH_LEN,
    FIXED_MATCH_SECTS,
    FIXED_TRAIN_LEN,
    NO_SEQ,
    OURS,
    OURS_CALIBRATED,
)
from ._vpr_metrics import DEFAULT_N_VALUES, vpr_metrics

# Per-chunk arrays of a report, frozen read-only.
_ARRAYS = ("lengths", "operating_curve", "query_start", "test_recall")


@dataclass(frozen=True)
class ReportRow:
    """One method's line of the report, on the test chunks.

    Attributes
    ----------
    name : str
    sects : float
        Sects %: the percentage of chunks meeting the target.
    median_length : float
        The median length the method uses (over chunks, or over queries for per-query
        lengths): the paper's "Len".
    mean_length : float
        The mean length, what the sequences cost on average.
    margin : float
        ``sects`` minus the running maximum of the operating curve of fixed lengths (the
        best fixed length no longer), interpolated at ``median_length``, in points: above 0,
        a better trade-off than any fixed length (0 for a fixed length, less where a shorter
        one does better).
    mean_margin : float
        The same at ``mean_length``: the same comparison at equal cost. For per-query
        lengths, which are skewed, it can differ a lot from ``margin``.

    Values are NaN where the method does not exist (no fixed length reaches Ours' Sects %,
    for "Fixed (Match Sects)").
    """

    name: str
    sects: float
    median_length: float
    mean_length: float = math.nan
    margin: float = math.nan
    mean_margin: float = math.nan

    def to_dict(self):
        """The row as plain Python types.

        Returns
        -------
        dict
            The fields by name, None where a value is NaN.
        """
        return {
            name: None if isinstance(value, float) and math.isnan(value) else value
            for name, value in vars(self).items()
        }


class ReportRows(tuple):
    """The rows of a report table: a tuple in the table's order, also looked up by name.

    ``rows["Ours"]`` is the row of that method (a ``KeyError`` names the rows there are),
    ``"Ours" in rows`` says whether there is one, ``rows.names`` lists them in order;
    integer indices and iteration are the tuple's.

    Examples
    --------
    >>> from skvprseq import ReportRow
    >>> from skvprseq.evaluation._report import ReportRows
    >>> rows = ReportRows([ReportRow("No Seq", 10.0, 1), ReportRow("Ours", 60.0, 5)])
    >>> rows["Ours"].sects, "Adaptive (query)" in rows, rows.names
    (60.0, False, ('No Seq', 'Ours'))
    >>> [row.name for row in rows]
    ['No Seq', 'Ours']
    """

    __slots__ = ()

    def __getitem__(self, key):
        if not isinstance(key, str):
            return super().__getitem__(key)
        for row in self:
            if row.name == key:
                return row
        raise KeyError(f"no row named {key!r}; rows are {list(self.names)}")

    def __contains__(self, item):
        if isinstance(item, str):
            return item in self.names
        return super().__contains__(item)

    @property
    def names(self):
        """The method names of the rows, in order."""
        return tuple(row.name for row in self)


def _format(value, spec):
    return "n/a" if math.isnan(value) else format(value, spec)


# Columns of the tables: header, format of the value, ReportRow attribute.
_COLUMNS = (
    ("Sects %", ".1f", "sects"),
    ("Len", "g", "median_length"),
    ("Mean len", ".1f", "mean_length"),
    ("vs curve", "+.1f", "margin"),
    ("at mean", "+.1f", "mean_margin"),
)


def _table(rows, markdown):
    headers = ["Method", *(header for header, _, _ in _COLUMNS)]
    cells = [[r.name, *(_format(getattr(r, key), spec) for _, spec, key in _COLUMNS)] for r in rows]
    if markdown:
        lines = ["| " + " | ".join(headers) + " |", "|---|" + "---:|" * len(_COLUMNS)]
        return lines + ["| " + " | ".join(row) + " |" for row in cells]
    widths = [max(len(text) for text in column) for column in zip(headers, *cells)]

    def line(texts):
        name, *values = texts
        return f"{name:<{widths[0]}}" + "".join(
            f"  {value:>{width}}" for value, width in zip(values, widths[1:])
        )

    header = line(headers)
    return [header, "-" * len(header), *(line(row) for row in cells)]


@dataclass(frozen=True, eq=False)
class ProtocolReport:
    """The paper's results table for one traverse pair, with what its figures need.

    Built by :func:`paper_protocol`, :func:`protocol_from_sweep` and
    :func:`transfer_protocol`. ``str(report)`` is the terminal table, :meth:`to_markdown` the
    Markdown one, :meth:`to_json` the machine-readable report.

    Attributes
    ----------
    rows : ReportRows
        "No Seq", "Ours", "Fixed (Train Len)", "Fixed (Match Len)", "Fixed (Match Sects)",
        then the other fitted methods ("Adaptive (query)", the calibrated rows), in the
        table's order; ``rows["Ours"]`` looks one up by name.
    ablation : ReportRows or None
        "Ours (no feat. sel.)" and the fixed length matching its median (Table III).
    lengths : ndarray of int
        The sequence-length grid.
    operating_curve : ndarray of float
        Sects % of every fixed length of ``lengths`` on the test chunks.
    target_recall : float
    split_sizes : dict
        Number of train, validation and test chunks.
    query_start : ndarray of int, shape (n_test,)
        Window start frame of each test chunk.
    test_recall : ndarray of float, shape (n_test, n_lengths)
        Recall table of the test chunks.
    notes : tuple of str
        What the reader should know (e.g. a target no chunk reaches).
    name : str
        A label for the traverse pair.
    tuning : dict or None
        The hyperparameter search on the calibration chunks: its criterion, ``best_params``
        and every candidate's mean margin, Sects % and median length; None without one.
    sweep : SweepResult or None
        The sweep of the whole route the report was made from (all chunks, not only the
        test ones), for the figures of the sweep.
    models : dict of str to estimator
        Every method of the rows that was fitted, by row name: "Ours", "Fixed (Train Len)",
        and where present the ablation, "Adaptive (query)" and the calibrated methods.
    test_lengths : dict of str to ndarray
        The lengths each fitted method uses on the test chunks, by row name: shape
        ``(n_test,)`` for one length per chunk, ``(n_test, query_size)`` per query.
    test_correct : ndarray of bool, shape (n_test, query_size, n_lengths), or None
        Per-query outcomes of the test chunks, when the sweep kept them.
    method_curves : dict of str to (ndarray, ndarray)
        Each adaptive method's own operating curve on the test chunks, as (median lengths,
        Sects %): "Ours (offset)" over a grid offset added to Ours' lengths, "Adaptive
        (threshold)" over the query-adaptive threshold.
    coverage : dict or None
        With a requested coverage: ``asked`` (the fraction), ``confidence_level``, the
        ``rule``, the number of ``calibration_chunks``, the bootstrap's ``block_size``,
        ``n_windows`` (about as many independent windows) and ``n_stretches``, and per
        calibrated method (``methods``): the Sects % it reached on the ``calibration``
        chunks (out of fold for Ours), its lower ``bound`` there, the Sects % of its
        ``worst_stretch`` (None for a single stretch, which is no check), the smaller of
        the two (``criterion``), whether they ``supported`` the coverage, the ``forward``
        check (steps calibrated on the stretches so far and checked on the next; None on a
        short calibration part, which is not passed), whether it ``promised`` the coverage
        (supported and kept on every forward step) and its Sects % on the ``test`` chunks.
        Where the calibration part is too short for any promise, ``shortfall`` says by how
        much (else None): its ``n_windows`` and ``n_stretches``, the ``min_windows`` and
        ``min_stretches`` a promise needs, the ``chunks_needed`` in the calibration part,
        the ``more_chunks`` it lacks, and ``more_route_chunks`` and ``more_frames``, how
        much longer the whole route would have to be (None where the chunks are not evenly
        spaced).
    matching : dict
        How the sweep matched: ``metric``, ``alignment``, ``ref_scale``, ``velocities`` and
        ``enhance``; from :func:`paper_protocol`, also ``windows`` (how the reference
        windows were placed) and ``choice`` (what each candidate setting gave on the
        calibration chunks where the protocol chose, else None).
    model, fixed_model, ablation_model : estimators
        Ours, the Fixed (Train Len) baseline and the ablation (None without one), fitted on
        the calibration chunks: entries of ``models``.
    predicted_lengths : ndarray of int, shape (n_test,)
        Ours' length on each test chunk: ``test_lengths["Ours"]``.
    required_lengths : ndarray of int, shape (n_test,)
        The length each test chunk requires (:func:`required_lengths` of ``test_recall``).
    calibration_rows : ReportRows or None
        The deployable methods' rows on the calibration part ("Fixed (Train Len)", "Ours",
        "Adaptive (query)" and the calibrated rows), against the calibration part's own
        operating curve: what ``skvprseq evaluate --save-models`` chooses the model to deploy
        from, without the test part. The learned rules were fitted there, so their rows are
        in sample.
    curve_at_ours : float
        The envelope of the operating curve (its running maximum: the best fixed length no
        longer) linearly interpolated at Ours' median length.
    above_curve : bool
        Whether Ours' Sects % exceeds ``curve_at_ours``: Ours' ``margin`` is above 0.

    Notes
    -----
    Frozen: the arrays are read-only.
    """

    rows: ReportRows
    ablation: ReportRows | None
    lengths: np.ndarray
    operating_curve: np.ndarray
    target_recall: float
    split_sizes: dict
    query_start: np.ndarray
    test_recall: np.ndarray
    models: dict = field(repr=False)
    test_lengths: dict = field(repr=False)
    notes: tuple = ()
    name: str = ""
    tuning: dict | None = None
    sweep: object = field(repr=False, default=None)
    test_correct: np.ndarray | None = field(repr=False, default=None)
    method_curves: dict = field(repr=False, default_factory=dict)
    coverage: dict | None = None
    matching: dict = field(default_factory=dict)
    calibration_rows: ReportRows | None = None

    def __post_init__(self):
        for name in _ARRAYS:
            object.__setattr__(self, name, read_only(getattr(self, name)))
        if self.test_correct is not None:
            object.__setattr__(self, "test_correct", read_only(self.test_correct))
        frozen = {
            "rows": ReportRows(self.rows),
            "ablation": None if self.ablation is None else ReportRows(self.ablation),
            "calibration_rows": (
                None if self.calibration_rows is None else ReportRows(self.calibration_rows)
            ),
            "test_lengths": {k: read_only(v) for k, v in self.test_lengths.items()},
            "method_curves": {
                k: tuple(read_only(part) for part in curve)
                for k, curve in self.method_curves.items()
            },
        }
        for name, value in frozen.items():
            object.__setattr__(self, name, value)

    @property
    def model(self):
        """Ours, fitted on the calibration chunks: ``models["Ours"]``."""
        return self.models[OURS]

    @property
    def fixed_model(self):
        """The Fixed (Train Len) baseline, fitted on the calibration chunks."""
        return self.models[FIXED_TRAIN_LEN]

    @property
    def ablation_model(self):
        """The ablation, fitted on the calibration chunks, or None without one."""
        return self.models.get(ABLATION)

    @property
    def predicted_lengths(self):
        """Ours' length on each test chunk: ``test_lengths["Ours"]``."""
        return self.test_lengths[OURS]

    @property
    def required_lengths(self):
        """The length each test chunk requires (:func:`required_lengths`)."""
        columns = required_columns(self.test_recall, self.target_recall)
        return read_only(self.lengths[columns])

    @property
    def curve_at_ours(self):
        """The operating curve's envelope at Ours' median length."""
        return curve_at(self.operating_curve, self.lengths, self.rows[OURS].median_length)

    @property
    def above_curve(self):
        """Whether Ours lies above the operating curve (a positive margin)."""
        return bool(self.rows[OURS].margin > 0)

    def row(self, name):
        """The row called ``name`` (of ``rows`` or ``ablation``).

        Parameters
        ----------
        name : str
            The row's name (``"Ours"``, ``"Fixed (Train Len)"``, ...).

        Returns
        -------
        ReportRow
            The row.

        Raises
        ------
        KeyError
            When no row is called ``name``; the message lists the rows.
        """
        for rows in (self.rows, self.ablation or ReportRows()):
            if name in rows:
                return rows[name]
        raise KeyError(f"no row named {name!r}; rows are {list(self.rows.names)}")

    def _summary(self):
        ours = self.rows[OURS]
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
        folds = f"{self.tuning['n_splits']} blocked folds"
        if len(self.tuning["candidates"]) == 1:
            (candidate,) = self.tuning["candidates"]
            return (
                f"On the calibration chunks ({folds}), {best} has a mean margin of "
                f"{candidate['margin']:+.1f} points above the operating curve.",
            )
        return (
            f"Tuned on the calibration chunks ({folds}, margin above the operating curve): "
            f"{best}. Candidates: {tried}.",
        )

    def _coverage(self):
        """What was promised, at which level, on how many windows, and what the test got."""
        coverage = self.coverage
        if coverage is None:
            return ()
        level = coverage["confidence_level"]
        stretches = (
            "one stretch, so no worst-stretch check"
            if coverage["n_stretches"] == 1
            else f"the worst of {stretch_count(coverage['n_stretches'])}"
        )
        how = (
            "by the calibration Sects % itself (no confidence level)"
            if level is None
            else f"at confidence {level:g} by a moving-block bootstrap lower bound (blocks of "
            f"{coverage['block_size']}) and by {stretches}"
        )
        lines = [
            f"Coverage asked: {100 * coverage['asked']:g} % of chunks, judged {how}, on "
            f"{coverage['calibration_chunks']} calibration chunks (about "
            f"{coverage['n_windows']:.1f} independent windows)."
        ]
        if coverage.get("shortfall") is not None:
            lines.append(
                "  No method can promise it: the calibration part is too short (see the notes)."
            )
        for name, found in coverage["methods"].items():
            forward = found["forward"]
            steps = (
                "no forward check (too few stretches), which counts as not kept"
                if forward is None
                else f"kept on {forward['kept']} of {forward['n_steps']} forward steps"
            )
            verdict = "promised" if found["promised"] else "not promised"
            worst = found["worst_stretch"]
            worst = "no worst stretch" if worst is None else f"worst stretch {worst:.1f} %"
            lines.append(
                f"  {name}: {verdict}; bound {found['bound']:.1f} %, {worst} (calibration "
                f"{found['calibration']:.1f} %), {steps}; test {found['test']:.1f} %."
            )
        return tuple(lines)

    def _matching(self):
        matching = self.matching
        if not matching:
            return ()
        where = {
            "linear": "windows from the frame rates",
            "ground-truth": "windows where the ground truth puts the route",
            "positions": "windows where the positions put the route",
            "tracked": "the windows the localizer's own track searches (simulated)",
            "global": "the whole reference (a global search)",
        }.get(matching.get("windows"), "windows")
        setting = describe(
            matching["velocities"], matching["enhance"], speed_range=matching.get("speed_range")
        )
        line = (
            f"Matching: {matching['metric']} similarity, {matching['alignment']} sequences, "
            f"{where} (ref_scale {matching['ref_scale']:g}); {setting}"
        )
        choice = matching.get("choice")
        if choice:
            tried = ", ".join(
                describe(
                    c["velocities"], c["enhance"], short=True, speed_range=c.get("speed_range")
                )
                + f" {c['mean_sects']:.1f}"
                for c in choice["candidates"]
            )
            line += f"; chosen by the {choice['criterion']} ({tried})"
        return (line + ".",)

    def vpr_metrics(self, *, n_values=DEFAULT_N_VALUES, queries="centered"):
        """Recall@N, AUC-PR and recall at 100 % precision on the test chunks, per length.

        Parameters
        ----------
        n_values : sequence of int, default=(1, 5, 10)
            The ``N`` of Recall@N.
        queries : {"centered", "window"}, default="centered"
            Which outcomes count (see :func:`vpr_metrics`).

        Returns
        -------
        VPRMetrics or None
            :func:`vpr_metrics` of the test chunks; None when the sweep kept no per-query
            outcomes.
        """
        sweep = self.sweep
        if sweep is None or not sweep.per_query:
            return None
        # The test part is the tail of the contiguous split.
        test = np.arange(len(sweep.recall) - len(self.query_start), len(sweep.recall))
        if not np.array_equal(sweep.chunks.query_start[test], self.query_start):
            return None
        return vpr_metrics(sweep, n_values=n_values, queries=queries, chunk_indices=test)

    def _vpr_lines(self, markdown):
        metrics = self.vpr_metrics()
        if metrics is None:
            return []
        return ["", f"{metrics.describe()} Test chunks:", "", *metrics.table(markdown)]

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
        lines += ["", self._curve(), *self._matching(), *self._coverage(), *self._tuning()]
        lines += list(self.notes)
        lines += self._vpr_lines(markdown=False)
        return "\n".join(lines)

    __str__ = to_text

    def to_markdown(self):
        """The report as Markdown tables."""
        title = [f"## {self.name}", ""] if self.name else []
        lines = [*title, *self._summary(), "", *_table(self.rows, markdown=True)]
        if self.ablation:
            lines += ["", "Ablation (Table III):", "", *_table(self.ablation, markdown=True)]
        lines += ["", self._curve(), *self._matching(), *self._coverage(), *self._tuning()]
        lines += [f"> {note}" for note in self.notes]
        lines += self._vpr_lines(markdown=True)
        return "\n".join(lines) + "\n"

    def to_dict(self):
        """The report's numbers as plain Python types (what :meth:`to_json` writes)."""
        metrics = self.vpr_metrics()
        return {
            "name": self.name,
            "target_recall": self.target_recall,
            "lengths": self.lengths.tolist(),
            "split_sizes": dict(self.split_sizes),
            "rows": [row.to_dict() for row in self.rows],
            "ablation": None if self.ablation is None else [r.to_dict() for r in self.ablation],
            "calibration_rows": (
                None
                if self.calibration_rows is None
                else [r.to_dict() for r in self.calibration_rows]
            ),
            "operating_curve": self.operating_curve.tolist(),
            "curve_at_ours": self.curve_at_ours,
            "above_curve": bool(self.above_curve),
            "test_chunks": {
                "query_start": self.query_start.tolist(),
                "predicted_length": self.predicted_lengths.tolist(),
                "required_length": self.required_lengths.tolist(),
                "recall": self.test_recall.tolist(),
                "lengths": {name: v.tolist() for name, v in self.test_lengths.items()},
            },
            "method_curves": {
                name: {"median_length": median.tolist(), "sects": sects.tolist()}
                for name, (median, sects) in self.method_curves.items()
            },
            "coverage": self.coverage,
            "matching": self.matching,
            "tuning": self.tuning,
            "notes": list(self.notes),
            "vpr_metrics": None if metrics is None else metrics.to_dict(),
        }

    def to_json(self, path=None, *, indent=2):
        """The report as JSON text.

        Parameters
        ----------
        path : str or path-like, optional
            Also write the text to this file.
        indent : int, default=2
            Indentation of the JSON text.

        Returns
        -------
        str
            :meth:`to_dict` as JSON.
        """
        text = json.dumps(self.to_dict(), indent=indent)
        if path is not None:
            with open(path, "w", encoding="utf-8") as file:
                file.write(text + "\n")
        return text


def build_report(
    models,
    route,
    target_recall,
    *,
    test_lengths,
    method_curves,
    calibration_lengths=None,
    coverage=None,
    confidence_level=None,
    name="",
    notes=(),
    tuning=None,
):
    """The report of fitted ``models`` on the test part of ``route``.

    Parameters
    ----------
    models : dict of str to estimator
        The fitted methods by row name; "Ours" and "Fixed (Train Len)" at least.
    route : Route
        The sweep and its split.
    target_recall : float
    test_lengths : dict of str to ndarray
        The lengths each method but Fixed (Train Len) uses on the test chunks, per chunk or
        per query, in the order of the report's rows.
    method_curves : dict of str to (ndarray, ndarray)
        Each adaptive method's own operating curve on the test chunks.
    calibration_lengths : dict of str to ndarray or None
        The lengths the deployable methods use on the calibration chunks, for the
        ``calibration_rows`` the recommendation is made from.
    coverage, confidence_level : float or None
        The coverage asked (None: no coverage summary) and the level it was judged at.
    name : str
    notes : sequence of str
        What the protocol has to say, before the notes of the rows and the coverage.
    tuning : dict or None

    Returns
    -------
    report : ProtocolReport
        Its rows, coverage summary and notes follow from the arguments, which are not
        changed.
    """
    lengths, test = route.lengths, route.test
    recall = route.recall_of(test)
    curve = operating_curve(recall, target_recall)
    ours = _row(OURS, test_lengths[OURS], route, test, target_recall, curve)
    rows = _paper_rows(ours, int(models[FIXED_TRAIN_LEN].length_), curve, lengths)
    extra = [m for m in test_lengths if m not in (OURS, ABLATION)]
    rows = ReportRows(
        (*rows, *(_row(m, test_lengths[m], route, test, target_recall, curve) for m in extra))
    )
    ablation = None
    if ABLATION in test_lengths:
        row = _row(ABLATION, test_lengths[ABLATION], route, test, target_recall, curve)
        ablation = ReportRows((row, _match_len(row, curve, lengths)))
    notes = list(notes)
    summary = None
    if coverage is not None:
        summary = _coverage_summary(models, rows, route, coverage, confidence_level)
        notes += _coverage_notes(summary, route, target_recall)
    calibration_rows = None
    if calibration_lengths is not None:
        calibration_rows = _calibration_rows(models, calibration_lengths, route, target_recall)
    if math.isnan(rows[FIXED_MATCH_SECTS].sects):
        notes.append(
            f"No fixed length reaches Ours' {ours.sects:.1f} % of chunks on the test part: "
            "Fixed (Match Sects) does not exist."
        )
    if not (recall >= target_recall).any():
        notes.append(
            f"No test chunk reaches the target {target_recall:g} at any length: every method "
            "scores 0 %. Choose a lower target from the sweep (skvprseq sweep)."
        )
    sweep = route.sweep
    return ProtocolReport(
        rows=rows,
        ablation=ablation,
        lengths=lengths,
        operating_curve=curve,
        target_recall=target_recall,
        split_sizes=route.split_sizes,
        query_start=sweep.chunks.query_start[test],
        test_recall=recall,
        models=models,
        test_lengths=test_lengths,
        notes=tuple(notes),
        name=name,
        tuning=tuning,
        sweep=sweep,
        test_correct=None if not sweep.per_query else sweep.correct[test],
        method_curves=method_curves,
        coverage=summary,
        calibration_rows=calibration_rows,
        matching={
            "metric": sweep.metric,
            "alignment": sweep.alignment,
            "ref_scale": sweep.chunks.ref_scale,
            "velocities": sweep.velocities.tolist(),
            "speed_range": None if sweep.speed_range is None else list(sweep.speed_range),
            "enhance": sweep.enhance,
        },
    )


def _sects_on(lengths, route, part, target_recall):
    """Sects % of per-chunk lengths (on the recall table) or per-query lengths (outcomes)."""
    outcomes = route.sweep.correct[part] if lengths.ndim == 2 else route.recall_of(part)
    return sects_percent(outcomes, grid_columns(lengths, route.lengths), target_recall)


def _row(name, lengths, route, part, target_recall, curve):
    """A method's report row on the chunks ``part`` (against ``curve``, their operating
    curve), from the lengths it uses there."""
    sects = _sects_on(lengths, route, part, target_recall)
    median, mean = float(np.median(lengths)), float(lengths.mean())
    return ReportRow(
        name,
        sects,
        median,
        mean_length=mean,
        margin=margin_above_curve(sects, curve, route.lengths, median),
        mean_margin=margin_above_curve(sects, curve, route.lengths, mean),
    )


def _fixed_row(name, length, curve, lengths):
    """A fixed length's row: on the curve, so its margin is 0 unless a shorter fixed length
    does better (the curve is not monotone)."""
    sects = float(curve[lengths == length][0])
    margin = margin_above_curve(sects, curve, lengths, length)
    return ReportRow(
        name, sects, length, mean_length=float(length), margin=margin, mean_margin=margin
    )


def _paper_rows(ours, fixed_length, curve, lengths):
    """No Seq, Fixed (Train Len), Fixed (Match Len) and Fixed (Match Sects) around ``ours``."""
    reaching = np.flatnonzero(curve >= ours.sects)
    if reaching.size:
        match_sects = _fixed_row(FIXED_MATCH_SECTS, int(lengths[reaching[0]]), curve, lengths)
    else:
        match_sects = ReportRow(FIXED_MATCH_SECTS, math.nan, math.nan)
    return (
        _fixed_row(NO_SEQ, int(lengths[0]), curve, lengths),
        ours,
        _fixed_row(FIXED_TRAIN_LEN, fixed_length, curve, lengths),
        _match_len(ours, curve, lengths),
        match_sects,
    )


def _match_len(row, curve, lengths):
    """The fixed length nearest a learned length's median (ties to the longer)."""
    return _fixed_row(FIXED_MATCH_LEN, int(snap(row.median_length, lengths)), curve, lengths)


def _calibration_rows(models, calibration_lengths, route, target_recall):
    """The deployable methods' rows on the calibration part, against its operating curve."""
    part = route.calibration
    curve = operating_curve(route.recall_of(part), target_recall)
    fixed = int(models[FIXED_TRAIN_LEN].length_)
    rows = [_fixed_row(FIXED_TRAIN_LEN, fixed, curve, route.lengths)]
    rows += [
        _row(name, lengths, route, part, target_recall, curve)
        for name, lengths in calibration_lengths.items()
        if name != FIXED_TRAIN_LEN
    ]
    return ReportRows(rows)


def _route_shortfall(shortfall, route):
    """A coverage record's ``shortfall`` with how much longer the whole route would have to
    be: ``more_route_chunks`` and, where the chunks are evenly spaced, ``more_frames``."""
    if shortfall is None:
        return None
    n_chunks = len(route.sweep.recall)
    # The calibration part keeps its share of a longer route's chunks.
    share = len(route.calibration) / n_chunks
    more_chunks = max(math.ceil(shortfall["chunks_needed"] / share - 1e-9) - n_chunks, 0)
    steps = np.unique(np.diff(route.sweep.chunks.query_start))
    more_frames = int(more_chunks * steps[0]) if len(steps) == 1 else None
    return {**shortfall, "more_route_chunks": int(more_chunks), "more_frames": more_frames}


def _coverage_summary(models, rows, route, coverage, confidence_level):
    """What each calibrated method promised on the calibration chunks, on how many
    independent windows, and how the promise did on the forward steps.

    Per method: the Sects % on the calibration chunks (out of fold for Ours, whose own
    fit saw them), its lower ``bound``, the Sects % of its ``worst_stretch`` and the smaller
    of the two (``criterion``), whether they ``supported`` the coverage, the
    ``forward`` check and whether the method ``promised`` it (supported, and kept on every
    forward step), and its Sects % on the ``test`` chunks (its row of ``rows``).
    """
    summary, record = {}, None
    for name in (FIXED_CALIBRATED, OURS_CALIBRATED, ADAPTIVE_CALIBRATED):
        if name not in models:
            continue
        record = models[name].coverage_
        chosen = record["chosen"]
        forward = forward_check(record, coverage)
        # A forward check that cannot run is not passed.
        kept = forward is not None and forward["kept"] == forward["n_steps"]
        worst = float(record["worst_stretch"][chosen])
        summary[name] = {
            "calibration": float(record["sects"][chosen]),
            "bound": float(record["bound"][chosen]),
            "worst_stretch": None if math.isnan(worst) else worst,
            "criterion": float(record["criterion"][chosen]),
            "supported": record["supported"],
            "forward": forward,
            "promised": bool(record["supported"] and kept),
            "test": rows[name].sects,
        }
    return {
        "asked": coverage,
        "confidence_level": confidence_level,
        "rule": RULE if confidence_level is not None else "point estimate",
        "calibration_chunks": len(route.calibration),
        "block_size": record["block_size"],
        "n_windows": record["n_windows"],
        "n_stretches": record["n_stretches"],
        "shortfall": _route_shortfall(shortfall_of(record), route),
        "methods": summary,
    }


def _coverage_notes(summary, route, target_recall):
    """The notes on how far the coverage promise held, and why not where it did not."""
    asked = 100.0 * summary["asked"]
    notes = []
    level = summary["confidence_level"]
    at = "" if level is None else f" at confidence {level:g}"
    shortfall = summary.get("shortfall")
    if shortfall is not None:
        route_more = f"about {shortfall['more_route_chunks']} more chunks of route"
        if shortfall["more_frames"] is not None:
            route_more += f" ({shortfall['more_frames']} more frames)"
        notes.append(
            f"No coverage promise{at}: the {summary['calibration_chunks']} calibration chunks "
            f"hold {shortfall_text(shortfall)}; {route_more} would give the calibration part "
            "enough. The calibrated methods use their safest setting."
        )
    for name, found in summary["methods"].items():
        forward = found["forward"]
        if shortfall is not None:
            continue
        if not found["supported"]:
            notes.append(
                f"{name}: coverage {summary['asked']:g} cannot be promised{at}: no setting "
                f"has a lower bound and a worst stretch of at least {asked:g} % on the "
                f"calibration chunks (at best {found['criterion']:.1f} %; about "
                f"{summary['n_windows']:.1f} independent windows, "
                f"{stretch_count(summary['n_stretches'])}); it uses its safest setting."
            )
        elif forward is None:
            notes.append(
                f"{name}: coverage {summary['asked']:g} is not promised: the calibration part "
                f"has too few stretches ({summary['n_stretches']}) for a forward check, and a "
                "check that cannot run is not passed."
            )
        elif forward["kept"] < forward["n_steps"]:
            notes.append(
                f"{name}: coverage {summary['asked']:g} is not promised: calibrated on the "
                f"stretches so far, it kept it on only {forward['kept']} of "
                f"{forward['n_steps']} forward steps inside the calibration part."
            )
    best_test = float(operating_curve(route.recall_of(route.test), target_recall).max())
    best_calibration = float(
        operating_curve(route.recall_of(route.calibration), target_recall).max()
    )
    if best_calibration < asked:
        notes.append(
            f"Coverage {summary['asked']:g} asked, but no fixed length meets the target in more "
            f"than {best_calibration:.1f} % of the calibration chunks: the calibrated methods "
            "fall back to their highest Sects % there."
        )
    if best_test < asked:
        notes.append(
            f"On the test part no fixed length meets the target in more than "
            f"{best_test:.1f} % of the chunks (calibration: {best_calibration:.1f} %): the test "
            "part is harder than the calibration part."
        )
    return notes


def recommend(report, methods):
    """The one of ``methods`` to deploy, and why, in a sentence, from the calibration part.

    A robot deploying the rule has no test part, so neither has the choice: it reads the
    report's ``calibration_rows`` (each method on the calibration chunks, against their own
    operating curve) and the coverage summary's ``promised``, which the calibration part
    decided; :func:`how_it_fared` then says how the choice fared on the test part. Where the
    summary says per method whether its coverage was promised, only the methods that
    promised it compete. Among the competitors, the one furthest above the envelope of the
    fixed-length curve wins, ties to the earlier of ``methods``: its margin is the smaller of
    the margins at its median and at its mean length (the same cost), since per-query
    lengths are skewed and their median alone flatters them. A fixed length's margin is 0:
    a learned rule must beat the fixed lengths to be recommended.

    Parameters
    ----------
    report : ProtocolReport
    methods : sequence of str
        Row names of ``report``, in order of preference on ties.

    Returns
    -------
    method : str
    reason : str
    """
    methods = list(methods)
    if not methods:
        raise ValueError("methods must name at least one row of the report")
    rows = report.calibration_rows
    if rows is None:
        raise ValueError(
            "the report has no rows on the calibration part to recommend from; make it with "
            "paper_protocol, protocol_from_sweep or transfer_protocol"
        )
    coverage = report.coverage or {}
    found = coverage.get("methods", {})
    promised = [name for name in methods if found.get(name, {}).get("promised")]
    judged = any("promised" in values for values in found.values())

    def margin(name):
        if name not in rows:
            return -math.inf
        margins = (rows[name].margin, rows[name].mean_margin)
        return -math.inf if any(map(math.isnan, margins)) else min(margins)

    best = max(promised or methods, key=margin)
    if best not in rows:
        raise ValueError(f"no row named {best!r} on the calibration part; rows are {rows.names}")
    row = rows[best]
    where = (
        f"{margin(best):+.1f} points at least, at its median and at its mean length; "
        f"{row.sects:.1f} % of calibration chunks meet the target"
    )
    if promised:
        return best, (
            f"its coverage promise ({100 * coverage['asked']:g} % of chunks) held on the "
            "calibration part, and of the methods whose promise held it lies furthest above "
            f"the fixed-length curve there ({where})"
        )
    prefix = "no method's coverage promise held on the calibration part; " if judged else ""
    if best in (FIXED_TRAIN_LEN, FIXED_CALIBRATED):
        return best, (
            f"{prefix}no learned rule lies above the fixed-length curve on the calibration "
            f"part, so the fixed length chosen there ({row.median_length:g}) is the simplest "
            f"rule that does as well ({row.sects:.1f} % of calibration chunks meet the target)"
        )
    return best, (
        f"{prefix}it lies furthest above the fixed-length curve on the calibration part "
        f"({where}, median length {row.median_length:g}, mean {row.mean_length:.1f})"
    )


def how_it_fared(report, method):
    """How ``method``, chosen by ``recommend`` without the test part, fared there."""
    row = report.rows[method]
    text = (
        f"{row.sects:.1f} % of test chunks meet the target at median length "
        f"{row.median_length:g} ({_format(row.margin, '+.1f')} points against the fixed "
        f"lengths there, {_format(row.mean_margin, '+.1f')} at its mean length)"
    )
    found = (report.coverage or {}).get("methods", {}).get(method)
    if found is not None and found.get("promised"):
        asked = 100 * report.coverage["asked"]
        held = "kept" if found["test"] >= asked - FORWARD_TOLERANCE - 1e-9 else "broken"
        text += f"; its promise of {asked:g} % was {held} (within {FORWARD_TOLERANCE:g} points)"
    return text


def test_frames(report):
    """``(start, stop)``: the query frames of the report's test chunks."""
    starts = report.query_start
    return int(starts.min()), int(starts.max()) + report.sweep.chunks.query_size


def test_part_recall(report, method):
    """The Recall@1 of ``method`` on the query frames of the report's test part, one outcome
    per frame, as the printed localize line scores them: each frame's from the test chunk
    whose window is centered nearest it (localize centers each frame's own window), at the
    length the rule gave that chunk (or that query). Without per-query outcomes, the mean
    recall of the test chunks."""
    if method in report.test_lengths:
        lengths = np.asarray(report.test_lengths[method])
    else:  # a fixed length: the same on every test chunk
        lengths = np.full(len(report.query_start), int(report.rows[method].median_length))
    columns = np.searchsorted(report.lengths, lengths)
    sweep = report.sweep
    if sweep.correct is None:
        return float(report.test_recall[np.arange(len(lengths)), columns].mean())
    test = np.arange(len(sweep.recall) - len(report.query_start), len(sweep.recall))
    size = sweep.chunks.query_size
    starts = np.asarray(report.query_start)
    frames = np.arange(starts.min(), starts.max() + size)
    nearest = np.argmin(np.abs(starts[None, :] + size // 2 - frames[:, None]), axis=1)
    offsets = frames - starts[nearest]
    chosen = columns[nearest] if columns.ndim == 1 else columns[nearest, offsets]
    return float(sweep.correct[test[nearest], offsets, chosen].mean())
