"""What the protocol and report tests share: a random-walk route, its sweep, a quick model."""

import numpy as np
import pytest
from sklearn.linear_model import Ridge
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler

from skvprseq import (
    AMIFeatureSelector,
    AppearanceVariation,
    ground_truth_from_tolerance,
    make_chunks,
    sequence_sweep,
)


def random_walk(n_frames, seed, n_features=48):
    """A random-walk route whose rate of change varies; the query is a noisy copy."""
    rng = np.random.default_rng(seed)
    rate = np.repeat(rng.uniform(0.05, 1.0, size=n_frames // 100 + 1), 100)[:n_frames]
    steps = rng.normal(size=(n_frames, n_features)) * rate[:, None]
    reference = np.maximum(np.cumsum(steps, axis=0), 0).astype(np.float32) + 0.05
    query = reference + rng.normal(scale=1.0, size=reference.shape).astype(np.float32)
    return query.astype(np.float32), reference


def make_ridge_pipeline():
    return Pipeline(
        [
            ("variation", AppearanceVariation()),
            ("select", AMIFeatureSelector(alpha=0.02)),
            ("scale", StandardScaler()),
            ("regress", Ridge()),
        ]
    )


@pytest.fixture(scope="session")
def route():
    """``route(n_frames, seed)``: the (query, reference) descriptors of a random walk."""
    return random_walk


@pytest.fixture(scope="session")
def ridge_pipeline():
    """``ridge_pipeline()``: the paper's pipeline with a ridge regressor, quick to fit."""
    return make_ridge_pipeline


@pytest.fixture(scope="session")
def case():
    """A 1300-frame random walk: query, reference, ground truth, sweep, reference windows."""
    query, reference = random_walk(1300, seed=0)
    chunks = make_chunks(1300, size=40, step=5)
    ground_truth = ground_truth_from_tolerance(1300, tolerance=2)
    sweep = sequence_sweep(query, reference, ground_truth, chunks, progress=False)
    return query, reference, ground_truth, sweep, chunks.reference_windows(reference)


@pytest.fixture(scope="session")
def per_query_case(case):
    """The sweep of ``case`` with its per-query outcomes, and its reference windows."""
    query, reference, ground_truth, sweep, windows = case
    detailed = sequence_sweep(
        query, reference, ground_truth, sweep.chunks, per_query=True, progress=False
    )
    return detailed, windows
