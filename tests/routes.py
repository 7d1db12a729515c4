"""Small routes the tests share: a smoothly drifting reference and a noisy second traverse."""

import numpy as np

from skvprseq import ground_truth_from_tolerance, sequence_sweep


def walk(n_frames, n_features, seed=0, noise=1.0):
    """A route whose descriptors drift smoothly, and a noisy second traverse of it."""
    rng = np.random.default_rng(seed)
    reference = np.cumsum(0.3 * rng.standard_normal((n_frames, n_features)), axis=0) + 2.0
    query = reference + noise * rng.standard_normal(reference.shape)
    return query.astype(np.float32), reference.astype(np.float32)


def chunk_windows(chunks):
    """The reference window of each query of non-overlapping chunks, in query order."""
    starts = np.repeat(chunks.reference_start, chunks.query_size)
    return np.c_[starts, starts + chunks.reference_size]


def frame_similarity(oracle, metric, query, reference):
    return (oracle.cosine if metric == "cosine" else oracle.euclidean)(query, reference)


def trailing_sweep_outcomes(query, reference, chunks, lengths):
    """The per-query trailing sweep of a route with a tolerance of 2, and its ground truth."""
    truth = ground_truth_from_tolerance(len(query), tolerance=2)
    sweep = sequence_sweep(
        query,
        reference,
        truth,
        chunks,
        lengths=lengths,
        alignment="trailing",
        per_query=True,
        progress=False,
    )
    return sweep, truth
