"""The matching kernel the sweep and the localizer share: the batched form (a band of many
query frames) against the single-row form (one frame's stacked terms), the contrast
enhancement against its definition, frame similarities of identical rows, and the best
candidate's rule."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skvprseq.engine._contrast import enhance_rows
from skvprseq.engine._matching import best_and_strength
from skvprseq.engine._sequences import SequencePlan, band_scores, stacked_scores
from skvprseq.engine._similarity import first_copies, prepare_pair


@settings(max_examples=60, deadline=None)
@given(
    lengths=st.lists(st.integers(1, 9), min_size=1, max_size=4, unique=True).map(sorted),
    alignment=st.sampled_from(["centered", "trailing"]),
    velocities=st.lists(
        st.sampled_from([0.5, 0.8, 1.0, 1.25, 2.0]), min_size=1, max_size=3, unique=True
    ),
    ref_scale=st.sampled_from([0.7, 1.0, 1.5]),
    seed=st.integers(0, 2**31 - 1),
)
def test_the_batched_form_equals_the_single_row_form(
    lengths, alignment, velocities, ref_scale, seed
):
    # A band of frame similarities (diagonal coordinates, with traverse ends inside it), its
    # sequence scores for every row at once, and the same scores one row at a time from that
    # row's terms stacked in plan order: equal to the last bit.
    rng = np.random.default_rng(seed)
    plan = SequencePlan.build(lengths, alignment, velocities, ref_scale)
    behind, ahead = plan.query_reach
    left, right = plan.diagonal_reach
    n_rows, width = 12, 6
    band = rng.standard_normal((behind + n_rows + ahead, left + width + right)).astype(np.float32)
    valid = rng.random(band.shape) > 0.2
    band[~valid] = 0
    first_row = behind
    batched = band_scores(band, valid, first_row, n_rows, plan, (left, right))
    for a in range(n_rows):
        values, valids = [], []
        for _, offset, steps in plan.terms():
            row = first_row + a + offset
            cells = left + steps[:, None] - offset + np.arange(width)
            inside = 0 <= row < band.shape[0]
            values.append(band[row, cells] if inside else np.zeros(cells.shape, np.float32))
            valids.append(valid[row, cells] if inside else np.zeros(cells.shape, bool))
        single = stacked_scores(np.stack(values), np.stack(valids), plan)
        np.testing.assert_array_equal(batched[:, a], single)


def test_a_length_one_score_is_the_frame_similarity_bit_for_bit():
    rng = np.random.default_rng(1)
    plan = SequencePlan.build([1, 5], "centered", (0.8, 1.0, 1.25))
    left, right = plan.diagonal_reach
    band = rng.standard_normal((20, left + 7 + right)).astype(np.float32)
    scores = band_scores(band, np.ones(band.shape, bool), 4, 10, plan, (left, right))
    np.testing.assert_array_equal(scores[0], band[4:14, left : left + 7])


def test_the_plan_lists_the_definition_terms():
    # floor(slope * k + 0.5) for each offset of each length, each offset once, nested.
    plan = SequencePlan.build([1, 3, 4], "centered", (0.75, 1.0), ref_scale=2.0)
    offsets = [int(k) for increment in plan.increments for k in increment]
    assert offsets == [0, -1, 1, -2]
    for _, offset, steps in plan.terms():
        assert steps.tolist() == [math.floor(s * offset + 0.5) for s in (1.5, 2.0)]
    assert plan.query_reach == (2, 1)
    assert plan.diagonal_reach == (2, 1)  # 2 * -2 - (-2) = -2; 2 * 1 - 1 = 1


def plain_enhanced(row, first, n_reference, radius):
    out = []
    for t in range(len(row) - 2 * radius):
        j = first + radius + t
        if not 0 <= j < n_reference:
            out.append(0.0)
            continue
        window = [
            float(row[u]) for u in range(t, t + 2 * radius + 1) if 0 <= first + u < n_reference
        ]
        mean = sum(window) / len(window)
        spread = math.sqrt(sum((x - mean) ** 2 for x in window) / len(window))
        out.append((float(row[t + radius]) - mean) / spread if spread > 0 else 0.0)
    return np.array(out)


@settings(max_examples=60, deadline=None)
@given(
    width=st.integers(1, 12),
    radius=st.integers(1, 5),
    first=st.integers(-8, 8),
    n_reference=st.integers(1, 25),
    constant=st.booleans(),
    seed=st.integers(0, 2**31 - 1),
)
def test_contrast_enhancement_matches_its_definition(
    width, radius, first, n_reference, constant, seed
):
    rng = np.random.default_rng(seed)
    row = rng.random(width + 2 * radius).astype(np.float32)
    if constant:
        row[:] = 0.5  # no spread: 0
    got = enhance_rows(row[None], first, n_reference, radius)[0]
    np.testing.assert_allclose(got, plain_enhanced(row, first, n_reference, radius), atol=2e-3)


def test_contrast_enhancement_does_not_depend_on_how_rows_are_cut():
    # The same similarities cut into different segments enhance to the same values, to the
    # last bit: the sweep's bands and the localizer's rows agree.
    rng = np.random.default_rng(3)
    row = rng.random(80).astype(np.float32)
    whole = enhance_rows(row[None], 0, 80, 4)[0]  # references 4 .. 75
    part = enhance_rows(row[None, 20:50], 20, 80, 4)[0]  # references 24 .. 45
    np.testing.assert_array_equal(part, whole[20:42])


def test_identical_reference_rows_score_identically():
    # BLAS rounds identical rows differently by their position in a product; the first copy
    # of each row gives its value to the others, so exact ties go to the smallest index.
    rng = np.random.default_rng(4)
    reference = rng.random((300, 257)).astype(np.float32)
    reference[200:260] = reference[10:70]
    query = rng.random((40, 257)).astype(np.float32)
    for metric in ("cosine", "euclidean"):
        values = prepare_pair(query, reference, metric).similarity()
        np.testing.assert_array_equal(values[:, 200:260], values[:, 10:70])
        part = prepare_pair(query, reference, metric).similarity(slice(0, 7), slice(5, 230))
        np.testing.assert_array_equal(part[:, 195:225], part[:, 5:35])


def test_first_copies_find_every_repeat():
    rng = np.random.default_rng(5)
    for _ in range(100):
        rows = rng.integers(0, 2, size=(int(rng.integers(1, 30)), int(rng.integers(1, 40))))
        rows = rows.astype(np.float32)
        expected = [next(k for k in range(len(rows)) if (rows[k] == row).all()) for row in rows]
        found = first_copies(rows)
        assert (list(range(len(rows))) if found is None else found.tolist()) == expected


def test_memory_layout_changes_no_similarity():
    # A Fortran-ordered copy of the descriptors is read C-contiguous: the same products.
    rng = np.random.default_rng(6)
    query, reference = rng.random((30, 64)), rng.random((50, 64))
    for metric in ("cosine", "euclidean"):
        from skvprseq.engine._similarity import read_rows

        c_order = prepare_pair(read_rows(query, 0, 30), read_rows(reference, 0, 50), metric)
        f_order = prepare_pair(
            read_rows(np.asfortranarray(query), 0, 30),
            read_rows(np.asfortranarray(reference), 0, 50),
            metric,
        )
        np.testing.assert_array_equal(c_order.similarity(), f_order.similarity())


# Zones narrow (masked cell by cell) and wide (masked by comparing columns), up to wider
# than the row, which leaves no rival.
@pytest.mark.parametrize("exclusion", [0, 1, 3, 4, 5, 20, 39, 40, 10**12])
def test_best_and_strength_follow_their_definition(exclusion):
    rng = np.random.default_rng(7)
    scores = rng.integers(0, 4, size=(50, 40)).astype(np.float32)  # exact ties
    expected = []
    for row in scores:
        best = int(np.flatnonzero(row == row.max())[0])  # ties to the smallest
        far = [row[t] for t in range(len(row)) if abs(t - best) > exclusion]
        expected.append((best, row[best], row[best] - max(far) if far else np.inf))
    chosen, score, strength = best_and_strength(scores.copy(), exclusion)
    assert chosen.tolist() == [e[0] for e in expected]
    np.testing.assert_array_equal(score, [e[1] for e in expected])
    np.testing.assert_array_equal(strength, np.array([e[2] for e in expected], np.float32))
