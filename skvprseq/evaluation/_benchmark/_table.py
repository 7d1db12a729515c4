"""A benchmark's results: each pair's report, and the table over the pairs in the layout of
the paper's Table II (a row per pair, Sects % and Len per method), as text, Markdown, CSV
and JSON."""

import csv
import io
import json
import math
from dataclasses import dataclass

from .._methods import (
    ADAPTIVE,
    ADAPTIVE_CALIBRATED,
    FIXED_CALIBRATED,
    FIXED_MATCH_LEN,
    FIXED_MATCH_SECTS,
    FIXED_TRAIN_LEN,
    NO_SEQ,
    OURS,
    OURS_CALIBRATED,
)

# The table's columns, in the paper's order; a method no pair has is left out.
TABLE_METHODS = (
    NO_SEQ,
    OURS,
    FIXED_TRAIN_LEN,
    FIXED_MATCH_LEN,
    FIXED_MATCH_SECTS,
    ADAPTIVE,
    FIXED_CALIBRATED,
    OURS_CALIBRATED,
    ADAPTIVE_CALIBRATED,
)
# The columns of the CSV, one line per pair and method.
CSV_COLUMNS = (
    "pair",
    "target_recall",
    "method",
    "sects",
    "median_length",
    "mean_length",
    "margin",
    "mean_margin",
)


@dataclass(frozen=True)
class PairResult:
    """What a benchmark keeps of one pair: its report, as plain data.

    Attributes
    ----------
    name : str
        The pair's label.
    fingerprint : str
        A hash of the pair's definition and the stamps of its files: a resumed run keeps
        the result only while they are unchanged.
    seconds : float
        Wall time of the pair (loading, protocol and metrics).
    report : dict
        :meth:`ProtocolReport.to_dict` of the pair's report, VPR metrics included.
    text, markdown : str
        The report as a terminal table and as Markdown.
    warnings : tuple of str
        The warnings the pair raised (degenerate frames, a target no chunk reaches, ...).
    """

    name: str
    fingerprint: str
    seconds: float
    report: dict
    text: str
    markdown: str
    warnings: tuple = ()

    def row(self, method):
        """The report row of ``method`` as a dict, or None when the pair has no such row.

        Parameters
        ----------
        method : str
            The row's name (``"Ours"``, ``"Fixed"``, ...).

        Returns
        -------
        dict or None
            The row of :meth:`ProtocolReport.to_dict`.
        """
        for row in self.report["rows"]:
            if row["name"] == method:
                return row
        return None

    def to_dict(self):
        """The result as plain Python types (what a benchmark's JSON cache keeps).

        Returns
        -------
        dict
            The fields by name, ``warnings`` as a list.
        """
        return {
            "name": self.name,
            "fingerprint": self.fingerprint,
            "seconds": self.seconds,
            "warnings": list(self.warnings),
            "report": self.report,
            "text": self.text,
            "markdown": self.markdown,
        }

    @classmethod
    def from_dict(cls, record):
        """The result :meth:`to_dict` describes.

        Parameters
        ----------
        record : dict
            What :meth:`to_dict` returned.

        Returns
        -------
        PairResult
            The result, ``warnings`` as a tuple.
        """
        return cls(**{**record, "warnings": tuple(record["warnings"])})


@dataclass(frozen=True)
class PairFailure:
    """A pair that failed: what was raised, and where (the traceback).

    Attributes
    ----------
    name : str
        The pair's label.
    error : str
        The exception's type and message.
    traceback : str, default=""
        Where it was raised.
    """

    name: str
    error: str
    traceback: str = ""

    def to_dict(self):
        """The failure as plain Python types.

        Returns
        -------
        dict
            The fields by name.
        """
        return {"name": self.name, "error": self.error, "traceback": self.traceback}


def _value(row, key):
    value = None if row is None else row[key]
    return math.nan if value is None else value


def _cell(row):
    sects, length = _value(row, "sects"), _value(row, "median_length")
    if math.isnan(sects):
        return "n/a"
    return f"{sects:.1f} % at {length:g}"


def _count(n, noun):
    return f"{n} {noun}" + ("" if n == 1 else "s")


@dataclass(frozen=True)
class BenchmarkResult:
    """The paper's protocol over many traverse pairs: Table II and what it was made of.

    Made by :func:`paper_benchmark`. ``str(result)`` is the table for a terminal,
    :meth:`to_markdown`, :meth:`to_csv` and :meth:`to_json` write it for a paper or a
    spreadsheet.

    Attributes
    ----------
    pairs : tuple of PairResult
        The pairs that finished, in the order they were given.
    failures : tuple of PairFailure
        The pairs that failed, with their error.
    resumed : tuple of str
        The names of the pairs whose results came from an earlier run's output folder.
    """

    pairs: tuple
    failures: tuple = ()
    resumed: tuple = ()

    def __getitem__(self, name):
        for pair in self.pairs:
            if pair.name == name:
                return pair
        raise KeyError(f"no finished pair named {name!r}; pairs are {self.names}")

    @property
    def names(self):
        """The names of the finished pairs, in order."""
        return [pair.name for pair in self.pairs]

    @property
    def methods(self):
        """The table's methods: those of ``TABLE_METHODS`` some pair reports."""
        return [m for m in TABLE_METHODS if any(p.row(m) is not None for p in self.pairs)]

    def deltas(self):
        """The paper's Fig. 4, per pair: Ours' Sects % minus that of the fixed length
        matching its median length (``"sects"``, points), and the length of the shortest
        fixed length matching its Sects % minus Ours' median length (``"length"``, frames;
        NaN where no fixed length matches it)."""
        return {
            "sects": [
                _value(p.row(OURS), "sects") - _value(p.row(FIXED_MATCH_LEN), "sects")
                for p in self.pairs
            ],
            "length": [
                _value(p.row(FIXED_MATCH_SECTS), "median_length")
                - _value(p.row(OURS), "median_length")
                for p in self.pairs
            ],
        }

    def _table(self, markdown):
        if not self.pairs:
            return []
        header, rows = self._cells()
        return [_CELLS, "", *_lines(header, rows, markdown)]

    def _cells(self):
        header = ["Pair (target)", *self.methods]
        rows = [
            [
                f"{p.name} ({100 * p.report['target_recall']:g} %)",
                *(_cell(p.row(m)) for m in self.methods),
            ]
            for p in self.pairs
        ]
        return header, rows

    def _summary(self):
        if not self.pairs:
            return ["No pair finished."]
        above = sum(bool(p.report["above_curve"]) for p in self.pairs)
        deltas = [d for d in self.deltas()["sects"] if not math.isnan(d)]
        line = (
            f"{_count(len(self.pairs), 'pair')}; Ours is above the operating curve of fixed "
            f"lengths on {above} of them"
        )
        if deltas:
            line += (
                f"; Ours minus Fixed (Match Len): {sum(deltas) / len(deltas):+.1f} points on "
                "average"
            )
        return [line + "."]

    def _metrics(self, markdown):
        """Recall@1, Recall@5, AUC-PR and recall at 100 % precision of every pair, at the
        shortest and the longest length (the whole grid is in each pair's report)."""
        header = ["Pair", "Len", "R@1", "R@5", "AUC-PR", "R@100%P"]
        rows = []
        for pair in self.pairs:
            metrics = pair.report.get("vpr_metrics")
            if not metrics:
                continue
            recall = metrics["recall_at_n"]
            for column in (0, len(metrics["lengths"]) - 1):
                values = [
                    recall["1"][column],
                    recall["5"][column],
                    metrics["auc_pr"][column],
                    metrics["recall_at_full_precision"][column],
                ]
                rows.append(
                    [
                        pair.name,
                        str(metrics["lengths"][column]),
                        *("n/a" if v is None else f"{v:.3f}" for v in values),
                    ]
                )
        if not rows:
            return []
        title = "VPR metrics on the test chunks (each query once, in its centered window):"
        return ["", title, "", *_lines(header, rows, markdown)]

    def _failures(self):
        if not self.failures:
            return []
        return ["", f"{_count(len(self.failures), 'pair')} failed:"] + [
            f"- {failure.name}: {failure.error}" for failure in self.failures
        ]

    def to_text(self):
        """Table II as a plain-text table for a terminal."""
        lines = [*self._summary(), *self._table(markdown=False)]
        return "\n".join(lines + self._metrics(False) + self._failures())

    __str__ = to_text

    def to_markdown(self):
        """Table II, and the VPR metrics, as Markdown."""
        lines = ["# Benchmark", "", *self._summary(), "", *self._table(markdown=True)]
        return "\n".join(lines + self._metrics(True) + self._failures()) + "\n"

    def to_csv(self, path=None):
        """One line per pair and method (the columns of ``CSV_COLUMNS``).

        Empty cells where a method does not exist.

        Parameters
        ----------
        path : str or path-like, optional
            Also write the text to this file.

        Returns
        -------
        str
            The CSV text.
        """
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(CSV_COLUMNS)
        for pair in self.pairs:
            for row in pair.report["rows"]:
                values = [row["name"], *(row[key] for key in CSV_COLUMNS[3:])]
                writer.writerow(
                    [pair.name, pair.report["target_recall"]]
                    + ["" if value is None else value for value in values]
                )
        text = buffer.getvalue()
        if path is not None:
            with open(path, "w", encoding="utf-8", newline="") as file:
                file.write(text)
        return text

    def to_dict(self):
        """The results as plain Python types (what :meth:`to_json` writes)."""

        def plain(values):
            return [None if math.isnan(v) else v for v in values]

        return {
            "pairs": [
                {"name": p.name, "seconds": p.seconds, "warnings": list(p.warnings), **p.report}
                for p in self.pairs
            ],
            "deltas": {kind: plain(values) for kind, values in self.deltas().items()},
            "failures": [failure.to_dict() for failure in self.failures],
            "resumed": list(self.resumed),
        }

    def to_json(self, path=None, *, indent=2):
        """The results as JSON text.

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


_CELLS = (
    "Cells: Sects % (test chunks meeting the target) at the median sequence length (the "
    "paper's Len), as in its Table II."
)


def _lines(header, rows, markdown):
    if markdown:
        return [
            "| " + " | ".join(header) + " |",
            "|---|" + "---:|" * (len(header) - 1),
            *("| " + " | ".join(row) + " |" for row in rows),
        ]
    widths = [max(len(text) for text in column) for column in zip(header, *rows)]

    def line(texts):
        first, *rest = texts
        return f"{first:<{widths[0]}}" + "".join(
            f"  {text:>{width}}" for text, width in zip(rest, widths[1:])
        )

    return [line(header), "-" * len(line(header)), *(line(row) for row in rows)]
