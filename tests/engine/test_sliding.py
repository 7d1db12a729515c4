"""The best candidate of sliding windows from block maxima, against the window-by-window
rule it replaces for wide windows: the same candidate, strength and rank, ties included."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import skvprseq.engine._sweep_blocks as blocks_module
from skvprseq import as_ground_truth, make_chunks, sequence_sweep
from skvprseq.engine._matching import window_best
from skvprseq.engine._sliding import sliding_window_best


@settings(max_examples=80, deadline=None)
@given(
    n_chunks=st.integers(2, 6),
    query_size=st.integers(1, 12),
    reference_size=st.integers(1, 30),
    chunk_step=st.integers(1, 7),
    reference_step=st.integers(1, 9),
    exclusion=st.integers(0, 4),
    skew=st.sampled_from([0, 1]),
    ties=st.booleans(),
    seed=st.integers(0, 2**31 - 1),
)
def test_block_maxima_give_the_window_by_window_answers(
    n_chunks, query_size, reference_size, chunk_step, reference_step, exclusion, skew, ties, seed
):
    rng = np.random.default_rng(seed)
    row_offset = chunk_step * np.arange(n_chunks)
    # Columns of each chunk's first window (its query 0): reference windows reference_step
    # apart, in band coordinates of the given skew.
    start_col = reference_step * np.arange(n_chunks) - skew * row_offset
    col_offset = start_col - start_col.min() + skew * (query_size - 1)
    n_rows = row_offset[-1] + query_size
    width = int(col_offset.max()) + reference_size + 1
    shape = (3, n_rows, width)
    scores = (
        rng.integers(0, 3, size=shape).astype(np.float32)
        if ties
        else rng.standard_normal(shape).astype(np.float32)
    )
    truth = rng.random((n_rows, width)) < 0.15
    direct = window_best(
        scores, row_offset, col_offset, query_size, reference_size, exclusion, truth, skew
    )
    blocks = sliding_window_best(
        scores, row_offset, col_offset, query_size, reference_size, exclusion, truth, skew
    )
    for found, expected in zip(blocks, direct):
        np.testing.assert_array_equal(found, expected)
    best_only = sliding_window_best(
        scores, row_offset, col_offset, query_size, reference_size, None, None, skew
    )
    np.testing.assert_array_equal(best_only[0], direct[0])


@pytest.mark.parametrize("alignment", ["centered", "trailing"])
@pytest.mark.parametrize(
    ("ref_scale", "velocities"), [(1.0, (1.0,)), (2.0, (1.0,)), (1.0, (0.8, 1.0, 1.25))]
)
@pytest.mark.parametrize("block_size", [3, None])  # bands of reference frames, of diagonals
def test_a_sweep_by_block_maxima_matches_the_definition(
    oracle, monkeypatch, alignment, ref_scale, velocities, block_size
):
    # Forced onto the block maxima (which wide windows take), a sweep keeps the definition.
    monkeypatch.setattr(blocks_module, "_slides", lambda chunks: 4)
    rng = np.random.default_rng(3)
    n_query = 70
    n_reference = int(np.ceil(n_query * ref_scale)) + 2
    reference = np.logaddexp(np.cumsum(rng.normal(size=(n_reference, 6)), axis=0), 0) + 0.1
    places = np.minimum(np.round(np.arange(n_query) * ref_scale).astype(int), n_reference - 1)
    query = reference[places] + rng.normal(scale=0.8, size=(n_query, 6))
    pairs = np.c_[np.repeat(np.arange(n_query), 3), (places[:, None] + [-1, 0, 1]).ravel()]
    pairs = pairs[(pairs[:, 1] >= 0) & (pairs[:, 1] < n_reference)]
    truth = as_ground_truth(pairs, n_query, n_reference)
    chunks = make_chunks(n_query, size=16, step=4, n_reference=n_reference, ref_scale=ref_scale)
    lengths = [1, 3, 6]
    sweep = sequence_sweep(
        query.astype(np.float32),
        reference.astype(np.float32),
        truth,
        chunks,
        lengths=lengths,
        alignment=alignment,
        velocities=velocities,
        per_query=True,
        block_size=block_size,
    )
    similarity = oracle.cosine(query.astype(np.float32), reference.astype(np.float32))
    correct, confidence = oracle.route_per_query(
        similarity, truth, chunks, lengths, alignment, velocities
    )
    np.testing.assert_array_equal(sweep.correct, correct)
    finite = np.isfinite(confidence)
    np.testing.assert_allclose(sweep.confidence[finite], confidence[finite], rtol=1e-4, atol=1e-5)
    if ref_scale == 1.0 and velocities == (1.0,):  # the oracle's ranks: straight sequences
        expected_rank = oracle.ranks(similarity, truth, chunks, lengths, alignment)
        np.testing.assert_array_equal(sweep.rank, expected_rank)


def test_wide_windows_slide_even_when_one_chunk_fills_the_block_budget(oracle, monkeypatch):
    # Windows of several hundred frames: one chunk alone exceeded the block's budget of
    # scores, so every block held one chunk and none slid (29.6 s for windows of 675 at
    # n = 6000, against 0.7 s for 225). Blocks now hold two windows' worth of chunks.
    monkeypatch.setattr(blocks_module, "BLOCK_BYTES", 4096)
    calls = []
    sliding_best = blocks_module.sliding_window_best
    monkeypatch.setattr(
        blocks_module,
        "sliding_window_best",
        lambda scores, row_offset, *args: (
            calls.append(len(row_offset)) or sliding_best(scores, row_offset, *args)
        ),
    )
    rng = np.random.default_rng(4)
    n_frames = 160
    reference = np.logaddexp(np.cumsum(rng.normal(size=(n_frames, 5)), axis=0), 0) + 0.1
    query = reference + rng.normal(scale=0.8, size=reference.shape)
    truth = as_ground_truth(np.c_[np.arange(n_frames), np.arange(n_frames)], n_frames, n_frames)
    chunks = make_chunks(n_frames, size=60, step=2)
    sweep = sequence_sweep(query, reference, truth, chunks, lengths=[1, 4], per_query=True)
    assert calls and min(calls) >= 2
    similarity = oracle.cosine(query, reference)
    correct, _ = oracle.route_per_query(similarity, truth, chunks, [1, 4])
    np.testing.assert_array_equal(sweep.correct, correct)
