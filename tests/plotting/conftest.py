"""What the display tests share: data to draw, a stand-in for a protocol report, and readers of
the drawn artists."""

from types import SimpleNamespace

import numpy as np
import pytest
from sklearn.linear_model import Ridge
from sklearn.pipeline import Pipeline

from skvprseq import (
    AppearanceVariation,
    ProtocolReport,
    ReportRow,
    SweepResult,
    ground_truth_from_tolerance,
    make_chunks,
    protocol_from_sweep,
    sequence_sweep,
)


def heights(bars):
    # PolyCollection rectangles run (left, 0), (left, h), (right, h), (right, 0).
    return np.array([path.vertices[1, 1] for path in bars.get_paths()])


def centres(bars):
    return np.array([path.vertices[:4, 0].mean() for path in bars.get_paths()])


def legend_texts(ax):
    return [text.get_text() for text in ax.get_legend().get_texts()]


@pytest.fixture(scope="session")
def artists():
    """``heights`` and ``centres`` of the bars of a PolyCollection, ``legend_texts`` of axes."""
    return SimpleNamespace(heights=heights, centres=centres, legend_texts=legend_texts)


@pytest.fixture
def recall(paper_lengths):
    rng = np.random.default_rng(0)
    return np.sort(rng.random((30, len(paper_lengths))), axis=1)


@pytest.fixture
def sweep(recall, paper_lengths):
    chunks = make_chunks(30 * 5 + 70, size=75, step=5)
    return SweepResult(recall, paper_lengths, chunks)


@pytest.fixture
def windows_and_table(paper_lengths):
    """Chunk windows whose spread drives the recall, so that a selector finds signal."""
    rng = np.random.default_rng(1)
    scale = rng.uniform(0.2, 2.0, size=60)
    windows = rng.standard_normal((60, 12, 5)) * scale[:, None, None]
    windows[:, :, 3:] = rng.standard_normal((60, 12, 2))
    Y = np.sort(rng.random((60, len(paper_lengths))), axis=1)
    return windows, np.clip(Y * (1.2 - scale[:, None] / 2), 0, 1)


@pytest.fixture
def report_stand_in(oracle, paper_lengths):
    """``report_stand_in(ablation)``: what the displays read of a report, with the ablation
    rows "nested" (a report of its own), "flat" (among the rows) or None."""

    def make(ablation="nested"):
        rows = {
            "Ours": SimpleNamespace(sects=72.5, median_length=7.0),
            "No Seq": SimpleNamespace(sects=20.0, median_length=1.0),
            "Fixed (Train Len)": SimpleNamespace(sects=55.0, median_length=5.0),
            "Fixed (Match Len)": SimpleNamespace(sects=60.0, median_length=7.0),
            "Fixed (Match Sects)": SimpleNamespace(sects=np.nan, median_length=np.nan),
        }
        ablation_rows = {"Ours (no feat. sel.)": SimpleNamespace(sects=61.0, median_length=9.0)}
        if ablation == "nested":
            ablation = SimpleNamespace(row=ablation_rows.__getitem__)
        elif ablation == "flat":
            rows.update(ablation_rows)
            ablation = (ablation_rows["Ours (no feat. sel.)"],)
        rng = np.random.default_rng(2)
        test_recall = np.sort(rng.random((12, len(paper_lengths))), axis=1)
        return SimpleNamespace(
            lengths=paper_lengths,
            operating_curve=np.linspace(10.0, 80.0, len(paper_lengths)),
            row=rows.__getitem__,
            ablation=ablation,
            predicted_lengths=rng.choice(paper_lengths, 12),
            test_recall=test_recall,
            target_recall=0.5,
            query_start=np.arange(100, 160, 5),
            required_lengths=oracle.required_lengths(test_recall, paper_lengths, 0.5),
        )

    return make


@pytest.fixture
def real_report(report_stand_in):
    """A ProtocolReport holding the stand-in's numbers."""
    stand_in = report_stand_in("flat")
    names = ("No Seq", "Ours", "Fixed (Train Len)", "Fixed (Match Len)", "Fixed (Match Sects)")
    return ProtocolReport(
        rows=tuple(
            ReportRow(name, stand_in.row(name).sects, stand_in.row(name).median_length)
            for name in names
        ),
        ablation=(ReportRow("Ours (no feat. sel.)", 61.0, 9.0),),
        lengths=stand_in.lengths,
        operating_curve=stand_in.operating_curve,
        target_recall=stand_in.target_recall,
        split_sizes={"train": 7, "valid": 5, "test": 12},
        query_start=stand_in.query_start,
        test_recall=stand_in.test_recall,
        models={},
        test_lengths={"Ours": stand_in.predicted_lengths},
        name="stand-in pair",
    )


@pytest.fixture(scope="session")
def per_query_report():
    """A protocol report with per-query outcomes, hence the query-adaptive rows (quick model)."""
    rng = np.random.default_rng(3)
    reference = np.maximum(np.cumsum(rng.normal(size=(700, 16)), axis=0), 0) + 0.05
    query = reference + rng.normal(scale=1.0, size=reference.shape)
    chunks = make_chunks(700, size=30, step=5)
    sweep = sequence_sweep(
        query, reference, ground_truth_from_tolerance(700), chunks, per_query=True, progress=False
    )
    estimator = Pipeline([("variation", AppearanceVariation()), ("regress", Ridge())])
    return protocol_from_sweep(
        sweep,
        chunks.reference_windows(reference),
        target_recall=0.6,
        estimator=estimator,
        param_grid=None,
        coverage=0.7,
    )
