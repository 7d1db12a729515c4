"""Fuzz the array inputs of the engine: ground truth, chunks and the sweep.

Each test draws arrays of many dtypes, shapes, layouts and values and asserts that the call
either equals the plain reference or refuses the input naming the argument (the strategies and
that rule are in ``fuzzing.py``). The fuzz tests of the other public functions sit beside their
modules' tests.
"""

import math
import warnings

import numpy as np
import pytest
import scipy.sparse as sp
from fuzzing import (
    EXPONENTS,
    FUZZ,
    counts,
    exact_arrays,
    expect,
    is_count,
    laid_out,
    mostly,
    outcome,
)
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from skvprseq import (
    as_ground_truth,
    ground_truth_from_positions,
    ground_truth_from_tolerance,
    make_chunks,
    sequence_sweep,
)

# Ground truth (Definitions: def-ground-truth).


@FUZZ
@given(data=st.data(), n_query=st.integers(1, 6), n_reference=st.integers(1, 6))
def test_fuzz_as_ground_truth_boolean_matrix(oracle, data, n_query, n_reference):
    shape = data.draw(
        st.one_of(
            st.just((n_query, n_reference)),
            hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=6),
        )
    )
    matrix = data.draw(laid_out(data.draw(hnp.arrays(bool, shape))))
    form = data.draw(st.sampled_from(["dense", "csr", "coo float"]))
    gt = matrix
    if form != "dense" and matrix.ndim == 2:
        gt = sp.csr_array(matrix) if form == "csr" else sp.coo_array(matrix.astype(float))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result, error = outcome(lambda: as_ground_truth(gt, n_query, n_reference))
    if not expect(error, {"ground_truth"} if matrix.shape != (n_query, n_reference) else ()):
        return
    np.testing.assert_array_equal(result.toarray(), matrix)
    few = 2 * matrix.any(axis=1).sum() < n_query
    assert few == any("only" in str(w.message) for w in caught)


@FUZZ
@given(data=st.data(), n_query=st.integers(1, 6), n_reference=st.integers(1, 6))
def test_fuzz_as_ground_truth_pairs(oracle, data, n_query, n_reference):
    shape = data.draw(
        st.one_of(
            st.tuples(st.integers(0, 8), st.just(2)),
            hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4),
        )
    )
    pairs, _ = data.draw(exact_arrays(shape, low=-1, high=6, scaled=False))
    if pairs.dtype.kind == "f" and pairs.size and data.draw(st.integers(0, 3)) == 0:
        pairs = pairs.copy()
        info = np.finfo(pairs.dtype)
        pairs.flat[0] = data.draw(st.sampled_from([0.5, info.max, info.smallest_subnormal]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        result, error = outcome(lambda: as_ground_truth(pairs, n_query, n_reference))
    values = pairs.astype(np.float64)
    valid = (
        pairs.ndim == 2
        and pairs.shape[1] == 2
        and np.isfinite(values).all()
        and (values == np.round(values)).all()
        and (values[:, 0] >= 0).all()
        and (values[:, 0] < n_query).all()
        and (values[:, 1] >= 0).all()
        and (values[:, 1] < n_reference).all()
    )
    if not expect(error, () if valid else {"ground_truth"}):
        return
    expected = oracle.dense_ground_truth(values.astype(int), n_query, n_reference)
    np.testing.assert_array_equal(result.toarray(), expected)


def _entries(n_reference):
    """One query's entry: reference indices in some container, or something refused."""
    index = mostly(st.integers(0, n_reference - 1), st.sampled_from([-1, n_reference]), 10)
    indices = st.lists(index, max_size=4)
    good = st.one_of(
        indices,
        indices.map(tuple),
        indices.map(set),
        indices.map(lambda refs: np.array(refs, dtype=np.int64)),
        index,
    )
    return mostly(good, st.sampled_from([None, True, "0", [[0]], [0.5], [np.nan]]), 12)


def per_query_oracle(entries, n_query, n_reference):
    """The documented reading of a list of per-query entries: a dense matrix, or None when
    the list is refused (Definitions: def-ground-truth; the as_ground_truth docstring)."""
    if len(entries) != n_query:
        return None
    lists = []
    for refs in entries:
        if refs is None or isinstance(refs, (bool, str)):
            return None
        refs = [refs] if isinstance(refs, int) else list(refs)
        for ref in refs:
            if isinstance(ref, (bool, str, list)) or ref != ref or int(ref) != ref:
                return None
            if not 0 <= ref < n_reference:
                return None
        lists.append([int(ref) for ref in refs])
    ordered = all(isinstance(refs, (list, tuple, np.ndarray)) for refs in entries)
    widths = {len(refs) for refs in lists}
    if ordered and len(widths) == 1:
        width = widths.pop()
        if width == 2 or (width == n_reference and all(set(r) <= {0, 1} for r in lists)):
            return None  # ambiguous
    dense = np.zeros((n_query, n_reference), dtype=bool)
    for query, refs in enumerate(lists):
        dense[query, refs] = True
    return dense


@FUZZ
@given(data=st.data(), n_query=st.integers(1, 5), n_reference=st.integers(1, 5))
def test_fuzz_as_ground_truth_per_query_lists(data, n_query, n_reference):
    size = data.draw(st.sampled_from([n_query] * 9 + [n_query + 1]))
    entries = data.draw(st.lists(_entries(n_reference), min_size=size, max_size=size))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        result, error = outcome(lambda: as_ground_truth(entries, n_query, n_reference))
    expected = per_query_oracle(entries, n_query, n_reference)
    if not expect(error, {"ground_truth"} if expected is None else ()):
        return
    np.testing.assert_array_equal(result.toarray(), expected)


@FUZZ
@given(
    n_query=counts(maximum=30),
    n_reference=st.one_of(st.none(), counts(maximum=30)),
    tolerance=st.one_of(
        st.integers(0, 8), st.integers(0, 10**12), st.sampled_from([-1, 1.5, True, np.int8(3)])
    ),
)
def test_fuzz_ground_truth_from_tolerance(oracle, n_query, n_reference, tolerance):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        result, error = outcome(
            lambda: ground_truth_from_tolerance(n_query, n_reference, tolerance=tolerance)
        )
    problems = {
        name
        for name, bad in (
            ("n_query", not is_count(n_query)),
            ("n_reference", n_reference is not None and not is_count(n_reference)),
            ("tolerance", not is_count(tolerance, minimum=0)),
        )
        if bad
    }
    if not expect(error, problems):
        return
    n_reference = n_query if n_reference is None else n_reference
    expected = oracle.tolerance_band(n_query, n_reference, min(tolerance, 100))
    np.testing.assert_array_equal(result.toarray(), expected)


# Small worlds often lie within the radius whole: the warning says so, the result is exact.
@pytest.mark.filterwarnings("ignore:radius=.* reaches every reference position:UserWarning")
@FUZZ
@given(
    data=st.data(),
    n_query=mostly(st.integers(1, 6), st.just(0)),
    n_reference=mostly(st.integers(1, 6), st.just(0)),
    n_dims=mostly(st.integers(1, 3), st.just(0)),
    exponent=st.sampled_from([-1000, -300, 0, 300, 1000]),
    radius=mostly(
        st.sampled_from([0.5, 1.5, 2.5, 3.3]), st.sampled_from([0.0, -1, np.nan, np.inf])
    ),
)
def test_fuzz_ground_truth_from_positions(
    oracle, data, n_query, n_reference, n_dims, exponent, radius
):
    query, bad_query = data.draw(exact_arrays((n_query, n_dims), high=4, scaled=False))
    reference_dims = data.draw(mostly(st.just(n_dims), st.just(2)))
    reference, bad_reference = data.draw(
        exact_arrays((n_reference, reference_dims), high=4, scaled=False)
    )
    # One magnitude per example (1e-300 metres up to 1e300): positions and radius scale
    # together, so the reference answer does not change.
    query = np.ldexp(query.astype(np.float64), exponent)
    reference = np.ldexp(reference.astype(np.float64), exponent)
    scaled_radius = math.ldexp(radius, exponent) if math.isfinite(radius) else radius
    result, error = outcome(
        lambda: ground_truth_from_positions(query, reference, radius=scaled_radius)
    )
    problems = set()
    if bad_query is not None or n_query == 0 or n_dims == 0:
        problems.add("query_xy")
    if bad_reference is not None or n_reference == 0 or reference_dims != n_dims:
        problems.add("reference_xy")
    if not (math.isfinite(radius) and radius > 0):
        problems.add("radius")
    if not expect(error, problems):
        return
    unscaled = oracle.within_radius(
        np.ldexp(query, -exponent), np.ldexp(reference, -exponent), radius
    )
    np.testing.assert_array_equal(result.toarray(), unscaled)


# Chunks and the sweep (Definitions: def-chunks to def-recall).


def chunks_oracle(n_query, size, step, n_reference, ref_scale):
    """``(query_start, reference_start, reference_size)`` by the definition, or None."""
    n_reference = n_query if n_reference is None else n_reference
    if size > n_query:
        return None
    query_start = list(range(0, n_query - size + 1, step))
    if not math.isfinite(max(size, query_start[-1]) * ref_scale):
        return None  # windows beyond any traverse
    reference_size = round(size * ref_scale)
    if reference_size < 1:
        return None
    reference_start = [math.floor(s * ref_scale) for s in query_start]
    if reference_start[-1] + reference_size > n_reference:
        return None
    return query_start, reference_start, reference_size


@FUZZ
@given(
    n_query=counts(maximum=40),
    size=counts(maximum=20),
    step=counts(maximum=8),
    n_reference=st.one_of(st.none(), counts(maximum=60)),
    ref_scale=mostly(
        st.one_of(st.sampled_from([1.0, 0.5, 1.5, 2.0]), st.floats(0.05, 3.0)),
        st.sampled_from([0.0, -1.0, np.nan, np.inf, 1e300, 1.7e308, 1e-300, True, "1"]),
    ),
)
def test_fuzz_make_chunks(n_query, size, step, n_reference, ref_scale):
    result, error = outcome(
        lambda: make_chunks(
            n_query, size=size, step=step, n_reference=n_reference, ref_scale=ref_scale
        )
    )
    problems = {
        name
        for name, value in (("n_query", n_query), ("size", size), ("step", step))
        if not is_count(value)
    }
    if n_reference is not None and not is_count(n_reference):
        problems.add("n_reference")
    if not (isinstance(ref_scale, float) and math.isfinite(ref_scale) and ref_scale > 0):
        problems.add("ref_scale")
    expected = None if problems else chunks_oracle(n_query, size, step, n_reference, ref_scale)
    if not problems and expected is None:
        # Valid arguments whose windows do not fit: any of the geometry's arguments.
        problems = {"size", "ref_scale", "n_reference", "n_query"}
    if not expect(error, problems):
        return
    query_start, reference_start, reference_size = expected
    assert result.query_start.tolist() == query_start
    assert result.reference_start.tolist() == reference_start
    assert (result.query_size, result.reference_size) == (size, reference_size)


@st.composite
def sweep_cases(draw):
    """A traverse pair's geometry, its chunks, lengths (some too long) and ground truth."""
    n_query = draw(st.integers(3, 10))
    n_reference = n_query + draw(st.integers(0, 4))
    size = draw(st.integers(1, n_query))
    chunks = make_chunks(n_query, size=size, step=draw(st.integers(1, 4)), n_reference=n_reference)
    longest = n_query + n_reference
    lengths = sorted(draw(st.sets(st.integers(1, longest + 2), min_size=1, max_size=3)))
    truth = draw(hnp.arrays(bool, (n_query, n_reference)))
    form = draw(st.sampled_from(["dense", "csr", "pairs"]))
    ground_truth = {
        "dense": truth,
        "csr": sp.csr_array(truth),
        "pairs": np.argwhere(truth),
    }[form]
    alignment = draw(st.sampled_from(["centered", "trailing"]))
    return chunks, lengths, ground_truth, truth, alignment


def poison(array, chunks, bad, rows_of):
    """Move a drawn non-finite value to a cell every sweep reads (the first chunk's first
    query against its first candidate, or that query's / candidate's descriptor row)."""
    if bad is None:
        return array
    value = array.flat[bad]
    array = np.array(array)
    array[...] = np.where(np.isfinite(array), array, 0)
    array[rows_of(chunks)] = value
    return array


@FUZZ
@given(case=sweep_cases(), data=st.data())
def test_fuzz_sequence_sweep_precomputed_similarity(oracle, case, data):
    chunks, lengths, ground_truth, truth, alignment = case
    shape = (chunks.n_query, chunks.n_reference)
    similarity, bad = data.draw(exact_arrays(shape))
    first = (int(chunks.query_start[0]), int(chunks.reference_start[0]))
    similarity = poison(similarity, chunks, bad, lambda chunks: first)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        result, error = outcome(
            lambda: sequence_sweep(
                None,
                None,
                ground_truth,
                chunks,
                lengths=lengths,
                alignment=alignment,
                similarity=similarity,
                progress=False,
            )
        )
    problems = set()
    if lengths[-1] > chunks.n_query + chunks.n_reference:
        problems.add("lengths")
    if bad is not None:
        problems.add("similarity")
    if not expect(error, problems):
        return
    expected = oracle.sweep(
        similarity.astype(np.float64), sp.csr_array(truth), chunks, lengths, alignment
    )
    np.testing.assert_array_equal(result.recall, expected)


@st.composite
def one_hot_descriptors(draw, n_frames, n_features):
    """Rows ``c * e_k`` (c = +-1 times a power of two): cosine similarities are exactly
    0 or +-1 in float32 and float64 alike, so the sweep must match the reference exactly."""
    dtype = draw(st.sampled_from((np.float16, np.float32, np.float64, np.int8, np.int32)))
    hot = draw(hnp.arrays(np.int64, n_frames, elements=st.integers(0, n_features - 1)))
    sign = draw(hnp.arrays(np.int64, n_frames, elements=st.sampled_from([-1, 1])))
    rows = np.zeros((n_frames, n_features))
    rows[np.arange(n_frames), hot] = sign
    if np.dtype(dtype).kind == "f":
        # Within float32's range even for float64: the sweep works in float32, and float64
        # values that overflow the cast are the cosine's precision to settle.
        rows = np.ldexp(
            rows, draw(st.sampled_from(EXPONENTS[np.float32 if dtype == np.float64 else dtype]))
        )
    else:
        rows *= draw(st.sampled_from([1, 3, 100]))
    return draw(laid_out(rows.astype(dtype)))


@FUZZ
@given(case=sweep_cases(), data=st.data(), n_features=st.integers(1, 4))
def test_fuzz_sequence_sweep_descriptors(oracle, case, data, n_features):
    chunks, lengths, ground_truth, truth, alignment = case
    query = data.draw(one_hot_descriptors(chunks.n_query, n_features))
    reference = data.draw(one_hot_descriptors(chunks.n_reference, n_features))
    bad = data.draw(st.sampled_from([None, None, None, "query", "reference", "features"]))
    if bad == "query" and query.dtype.kind == "f":
        query = np.array(query)
        query[chunks.query_start[0], 0] = np.nan
    elif bad == "reference" and reference.dtype.kind == "f":
        reference = np.array(reference)
        reference[chunks.reference_start[0], 0] = np.inf
    elif bad == "features":
        reference = np.hstack([reference, reference[:, :1]])
    else:
        bad = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        result, error = outcome(
            lambda: sequence_sweep(
                query,
                reference,
                ground_truth,
                chunks,
                lengths=lengths,
                alignment=alignment,
                progress=False,
            )
        )
    problems = set()
    if lengths[-1] > chunks.n_query + chunks.n_reference:
        problems.add("lengths")
    if bad is not None:
        problems.add("query" if bad == "query" else "reference")
    if not expect(error, problems):
        return
    similarity = oracle.cosine(query, reference)
    expected = oracle.sweep(similarity, sp.csr_array(truth), chunks, lengths, alignment)
    np.testing.assert_array_equal(result.recall, expected)


@FUZZ
@given(
    case=sweep_cases(),
    data=st.data(),
    ref_scale=st.sampled_from([0.5, 1.0, 1.5, 2.0]),
    velocities=st.sampled_from(
        [(1.0,), (0.6, 1.0, 1.6), (0.8, 1.25), (), (1.0, 1.0), (0.0,), (-1.0, 1.0), (math.inf,)]
    ),
    enhance=st.sampled_from([None, None, 1, 2, 0, -1, 1.5, True, 10**6]),
)
def test_fuzz_sequence_sweep_velocities_and_enhancement(
    oracle, case, data, ref_scale, velocities, enhance
):
    # Definitions: def-velocities, def-contrast-enhancement. Small integer similarities: the
    # mean of a trajectory is exact enough that the sweep must make the oracle's decisions.
    chunks, lengths, ground_truth, truth, alignment = case
    chunks = along(chunks, ref_scale)
    if chunks is None:
        return
    shape = (chunks.n_query, chunks.n_reference)
    similarity = data.draw(hnp.arrays(np.int8, shape, elements=st.integers(-3, 3)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        result, error = outcome(
            lambda: sequence_sweep(
                None,
                None,
                ground_truth,
                chunks,
                lengths=lengths,
                alignment=alignment,
                similarity=similarity.astype(np.float32),
                velocities=velocities,
                enhance=enhance,
                per_query=True,
                progress=False,
            )
        )
    problems = set()
    if lengths[-1] > chunks.n_query + chunks.n_reference:
        problems.add("lengths")
    valid_velocities = (
        len(velocities) > 0
        and len(set(velocities)) == len(velocities)
        and all(math.isfinite(v) and v > 0 for v in velocities)
    )
    if not valid_velocities:
        problems.add("velocities")
    if enhance is not None and (
        isinstance(enhance, bool)
        or not isinstance(enhance, int)
        or not 1 <= enhance < chunks.n_reference
    ):
        problems.add("enhance")
    if not expect(error, problems):
        return
    if enhance is not None:
        # Enhanced values are not exact in float32: exact decisions are tested beside the
        # definition (test_contrast_enhancement_matches_the_definition); here, the shape.
        assert result.correct.shape == (len(chunks), chunks.query_size, len(lengths))
        return
    correct, confidence = oracle.route_per_query(
        similarity.astype(np.float64),
        sp.csr_array(truth),
        chunks,
        lengths,
        alignment,
        velocities=velocities,
    )
    np.testing.assert_array_equal(result.correct, correct)
    np.testing.assert_allclose(result.confidence, confidence, rtol=1e-6, atol=1e-6)


def along(chunks, ref_scale):
    """The same query windows with reference windows along ``ref_scale``, or None when they
    do not fit the reference traverse."""
    step = int(np.diff(chunks.query_start)[0]) if len(chunks) > 1 else 1
    try:
        return make_chunks(
            chunks.n_query,
            size=chunks.query_size,
            step=step,
            n_reference=chunks.n_reference,
            ref_scale=ref_scale,
        )
    except ValueError:
        return None
