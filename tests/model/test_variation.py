import math
import pickle
import statistics

import numpy as np
import pytest
from fuzzing import FUZZ, exact_arrays, expect, mostly, outcome
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.base import clone
from sklearn.utils import get_tags
from sklearn.utils._param_validation import InvalidParameterError

import skvprseq.model._variation
from skvprseq import AppearanceVariation, make_chunks


def literal_variation(window, ddof=1):
    """Eq. 1-2 of the paper, term by term: mean differences, then their std."""
    m, n = window.shape
    r = [[float(value) for value in row] for row in window]
    v = np.empty(n)
    for j in range(n):
        delta = [sum(r[i][j] - r[k][j] for k in range(m)) / m for i in range(m)]
        mean_delta = sum(delta) / m
        v[j] = math.sqrt(sum((d - mean_delta) ** 2 for d in delta) / (m - ddof))
    return v


def literal_all(windows, ddof=1):
    return np.stack([literal_variation(np.asarray(w), ddof) for w in windows])


@pytest.mark.parametrize("ddof", [0, 1, 2])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_equals_equations_1_2_on_3d_array(ddof, dtype):
    rng = np.random.default_rng(0)
    windows = rng.normal(size=(5, 12, 7)).astype(dtype)
    out = AppearanceVariation(ddof=ddof).fit_transform(windows)
    assert out.shape == (5, 7)
    assert out.dtype == dtype
    rtol = 1e-6 if dtype == np.float32 else 1e-12
    np.testing.assert_allclose(out, literal_all(windows, ddof), rtol=rtol)


def test_strided_view_from_reference_windows():
    rng = np.random.default_rng(1)
    reference = rng.normal(size=(60, 6)).astype(np.float32)
    chunks = make_chunks(60, size=15, step=5)
    windows = chunks.reference_windows(reference)
    assert not windows.flags.writeable and windows.base is not None
    out = AppearanceVariation().fit_transform(windows)
    expected = literal_all(
        [reference[s : s + chunks.reference_size] for s in chunks.reference_start]
    )
    np.testing.assert_allclose(out, expected, rtol=1e-6)


def test_uneven_reference_windows_tuple():
    rng = np.random.default_rng(2)
    chunks = make_chunks(40, size=7, step=3, n_reference=70, ref_scale=1.7)
    reference = rng.normal(size=(70, 4)).astype(np.float32)
    windows = chunks.reference_windows(reference)
    assert isinstance(windows, tuple)
    out = AppearanceVariation().fit_transform(windows)
    np.testing.assert_allclose(out, literal_all(windows), rtol=1e-6)


def test_list_of_varying_length_windows():
    rng = np.random.default_rng(3)
    windows = [rng.normal(size=(m, 5)) for m in (2, 9, 4, 30)]
    out = AppearanceVariation().fit_transform(windows)
    assert out.dtype == np.float64
    np.testing.assert_allclose(out, literal_all(windows), rtol=1e-12)
    mixed = [windows[0].astype(np.float32), *windows[1:]]
    assert AppearanceVariation().fit_transform(mixed).dtype == np.float32


def test_integer_windows_give_float32():
    windows = np.arange(2 * 4 * 3).reshape(2, 4, 3) ** 2
    out = AppearanceVariation().fit_transform(windows)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, literal_all(windows), rtol=1e-6)


def test_memory_mapped_npy_in_blocks(tmp_path, monkeypatch):
    rng = np.random.default_rng(4)
    reference = (rng.normal(size=(200, 8)) + 1e4).astype(np.float32)
    np.save(tmp_path / "reference.npy", reference)
    mapped = np.load(tmp_path / "reference.npy", mmap_mode="r")
    chunks = make_chunks(200, size=20, step=5)
    windows = chunks.reference_windows(mapped)
    # A block of 3 windows at a time: many blocks, and a short last one.
    monkeypatch.setattr(skvprseq.model._variation, "_BLOCK_ELEMENTS", 3 * 20 * 8)
    out = AppearanceVariation().fit_transform(windows)
    expected = literal_all([reference[s : s + 20] for s in chunks.reference_start])
    np.testing.assert_allclose(out, expected, rtol=1e-6)


def test_large_offsets_keep_precision():
    # One-pass sums of squares in float32 lose everything here; two passes in float64 do not.
    rng = np.random.default_rng(5)
    windows = (1e6 + rng.normal(size=(3, 50, 4)) * np.array([1e-1, 1.0, 10.0, 0.0])).astype(
        np.float32
    )
    out = AppearanceVariation().fit_transform(windows)
    np.testing.assert_allclose(out, literal_all(windows), rtol=1e-6, atol=0)
    assert np.all(out[:, 3] == 0)


def test_input_is_not_modified():
    rng = np.random.default_rng(6)
    windows = rng.normal(size=(4, 6, 3))
    before = windows.copy()
    AppearanceVariation().fit_transform(windows)
    np.testing.assert_array_equal(windows, before)


@settings(max_examples=60, deadline=None)
@given(
    n_chunks=st.integers(1, 4),
    m=st.integers(1, 12),
    n_features=st.integers(1, 5),
    ddof=st.integers(0, 3),
    offset=st.sampled_from([0.0, 1e3, -1e5]),
    scale=st.sampled_from([1e-3, 1.0, 1e3]),
    as_list=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
)
def test_property_matches_equations(n_chunks, m, n_features, ddof, offset, scale, as_list, seed):
    rng = np.random.default_rng(seed)
    if as_list:
        sizes = rng.integers(ddof + 1, ddof + 1 + m, size=n_chunks)
        windows = [offset + scale * rng.normal(size=(s, n_features)) for s in sizes]
    else:
        m = max(m, ddof + 1)
        windows = offset + scale * rng.normal(size=(n_chunks, m, n_features))
    out = AppearanceVariation(ddof=ddof).fit_transform(windows)
    expected = literal_all(windows, ddof)
    np.testing.assert_allclose(out, expected, rtol=1e-9, atol=1e-12 * max(abs(offset), 1))


@settings(max_examples=30, deadline=None)
@given(shift=st.floats(-1e4, 1e4), factor=st.floats(-100, 100), seed=st.integers(0, 2**32 - 1))
def test_property_shift_invariant_and_scale_equivariant(shift, factor, seed):
    windows = np.random.default_rng(seed).normal(size=(3, 10, 4))
    base = AppearanceVariation().fit_transform(windows)
    moved = AppearanceVariation().fit_transform(factor * windows + shift)
    np.testing.assert_allclose(moved, abs(factor) * base, rtol=1e-8, atol=1e-9)


def test_stateless_transform_without_fit_and_feature_names():
    windows = np.random.default_rng(7).normal(size=(2, 5, 3))
    unfitted = AppearanceVariation()
    np.testing.assert_allclose(unfitted.transform(windows), literal_all(windows))
    assert not hasattr(unfitted, "n_features_in_")
    fitted = AppearanceVariation().fit(windows)
    assert fitted.n_features_in_ == 3
    assert fitted.get_feature_names_out().tolist() == ["x0", "x1", "x2"]
    assert fitted.get_feature_names_out(["a", "b", "c"]).tolist() == ["a", "b", "c"]
    with pytest.raises(ValueError, match="input_features should have length"):
        fitted.get_feature_names_out(["a"])


def test_tags_declare_3d_stateless():
    tags = get_tags(AppearanceVariation())
    assert tags.input_tags.three_d_array
    assert not tags.input_tags.two_d_array
    assert not tags.requires_fit
    assert tags.transformer_tags.preserves_dtype == ["float64", "float32"]


def test_clone_and_pickle_give_identical_output():
    windows = np.random.default_rng(8).normal(size=(3, 6, 2)).astype(np.float32)
    est = AppearanceVariation(ddof=0).fit(windows)
    for copy in (clone(est).fit(windows), pickle.loads(pickle.dumps(est))):
        np.testing.assert_array_equal(copy.transform(windows), est.transform(windows))


def test_2d_input_is_rejected_with_hint():
    with pytest.raises(ValueError, match=r"3-D array of windows.*reference_windows.*got a 2-D"):
        AppearanceVariation().fit(np.zeros((10, 4)))
    with pytest.raises(ValueError, match=r"3-D array of windows.*got a 2-D input"):
        AppearanceVariation().fit_transform([[0.0, 1.0], [2.0, 3.0]])
    with pytest.raises(ValueError, match=r"3-D array of windows.*got a 4-D"):
        AppearanceVariation().fit(np.zeros((2, 3, 4, 5)))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_values_are_rejected(bad):
    windows = np.zeros((4, 5, 3), dtype=np.float32)
    windows[2, 1, 0] = bad
    with pytest.raises(ValueError, match="X must be finite: row 2 holds NaN or inf"):
        AppearanceVariation().fit_transform(windows)
    listed = [np.zeros((3, 2)), np.array([[0.0, 1.0], [bad, 0.0]])]
    with pytest.raises(ValueError, match="X must be finite: row 1 holds NaN or inf"):
        AppearanceVariation().fit_transform(listed)


def test_too_few_frames_are_rejected():
    with pytest.raises(ValueError, match=r"every window must have at least ddof \+ 1 = 2 frames"):
        AppearanceVariation().fit(np.zeros((3, 1, 4)))
    with pytest.raises(ValueError, match=r"X\[1\] must have at least ddof \+ 1 = 3 frames"):
        AppearanceVariation(ddof=2).transform([np.zeros((3, 2)), np.zeros((2, 2))])


def test_inconsistent_features_are_rejected():
    with pytest.raises(ValueError, match="same number of features: X\\[0\\] has 3, X\\[1\\] has 4"):
        AppearanceVariation().fit([np.zeros((5, 3)), np.zeros((5, 4))])
    est = AppearanceVariation().fit(np.zeros((2, 5, 4)))
    with pytest.raises(
        ValueError, match="X has 3 features, but AppearanceVariation is expecting 4"
    ):
        est.transform(np.zeros((2, 5, 3)))


def test_other_bad_input():
    with pytest.raises(ValueError, match="got an empty sequence"):
        AppearanceVariation().fit([])
    with pytest.raises(ValueError, match="got no windows"):
        AppearanceVariation().fit(np.zeros((0, 5, 3)))
    with pytest.raises(ValueError, match=r"X\[1\] must be a 2-D window"):
        AppearanceVariation().fit([np.zeros((5, 3)), np.zeros((2, 5, 3))])
    with pytest.raises(TypeError, match="X must hold real numbers"):
        AppearanceVariation().fit(np.full((2, 3, 4), "a"))
    with pytest.raises(TypeError, match="X must be an array, got None"):
        AppearanceVariation().fit(None)


@pytest.mark.parametrize("ddof", [-1, 1.5, "1"])
def test_bad_ddof(ddof):
    windows = np.zeros((2, 5, 3))
    with pytest.raises(InvalidParameterError, match="'ddof' parameter"):
        AppearanceVariation(ddof=ddof).fit(windows)
    with pytest.raises(InvalidParameterError, match="'ddof' parameter"):
        AppearanceVariation(ddof=ddof).transform(windows)


# Fuzzing: any dtype, shape, layout or value; the exact std or a named error.


def variation_oracle(windows, ddof=1):
    """Per window and feature, the sample standard deviation (exact arithmetic)."""
    assert ddof == 1
    return np.array(
        [
            [statistics.stdev([float(v) for v in window[:, j]]) for j in range(window.shape[1])]
            for window in windows
        ]
    ).reshape(len(windows), windows.shape[2])


@FUZZ
@given(
    data=st.data(),
    shape=st.tuples(
        mostly(st.integers(1, 4), st.just(0)),
        mostly(st.integers(2, 5), st.integers(0, 1)),
        st.integers(0, 4),
    ),
    ndim=mostly(st.just(3), st.just(2), 9),
)
def test_fuzz_appearance_variation(data, shape, ndim):
    X, bad = data.draw(exact_arrays(shape if ndim == 3 else shape[:2], high=7))
    if X.dtype.kind == "f" and data.draw(st.booleans()):
        X = X + X.dtype.type(1.5)  # an offset: variation is invariant to it
    result, error = outcome(lambda: AppearanceVariation().fit_transform(X))
    problems = {"X"} if ndim != 3 or shape[0] == 0 or bad is not None else set()
    if shape[1] < 2:
        problems.add("ddof")
    if not expect(error, problems):
        return
    expected = variation_oracle(X)
    assert result.dtype == (np.float64 if X.dtype == np.float64 else np.float32)
    scale = float(np.abs(X.astype(np.float64)).max()) if X.size else 1.0
    rtol = 1e-12 if result.dtype == np.float64 else 1e-6
    np.testing.assert_allclose(result, expected, rtol=rtol, atol=rtol * scale)
