import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.base import clone

from skvprseq.datasets import (
    HOGDescriptor,
    PatchNormalizedThumbnail,
    load_ground_truth,
    load_image_folder,
)


def plain_patch_normalize(thumbnail, patch):
    """Each non-overlapping patch to zero mean, unit std, looping over the patches."""
    out = np.zeros(thumbnail.shape, dtype=np.float64)
    for top in range(0, thumbnail.shape[0], patch):
        for left in range(0, thumbnail.shape[1], patch):
            block = thumbnail[top : top + patch, left : left + patch].astype(np.float64)
            std = block.std()
            if std > 0:
                out[top : top + patch, left : left + patch] = (block - block.mean()) / std
    return out.ravel()


def plain_gray(image):
    gray = np.zeros(image.shape[:2])
    for row in range(image.shape[0]):
        for col in range(image.shape[1]):
            r, g, b = image[row, col, :3].astype(float)
            gray[row, col] = 0.299 * r + 0.587 * g + 0.114 * b
    return gray


def block_mean(image, factor):
    rows, cols = image.shape[0] // factor, image.shape[1] // factor
    out = np.zeros((rows, cols))
    for row in range(rows):
        for col in range(cols):
            out[row, col] = image[
                row * factor : (row + 1) * factor, col * factor : (col + 1) * factor
            ].mean()
    return out


@pytest.fixture
def images():
    return np.random.default_rng(0).integers(0, 256, (3, 16, 24), dtype=np.uint8)


def test_patch_normalization_matches_a_loop_when_no_resizing_is_needed(images):
    X = PatchNormalizedThumbnail(thumbnail_shape=(16, 24), patch_size=8).fit_transform(images)
    assert X.shape == (3, 16 * 24) and X.dtype == np.float32
    for i in range(3):
        np.testing.assert_allclose(X[i], plain_patch_normalize(images[i], 8), atol=1e-5)


def test_downsampling_averages_areas():
    image = np.random.default_rng(1).uniform(0, 255, (32, 48)).astype(np.float32)
    X = PatchNormalizedThumbnail(thumbnail_shape=(8, 12), patch_size=4).transform(image[None])
    expected = plain_patch_normalize(block_mean(image, 4), 4)
    np.testing.assert_allclose(X[0], expected, atol=1e-4)


def test_colour_is_converted_with_itu_601_luma():
    rgb = np.random.default_rng(2).integers(0, 256, (2, 8, 8, 3), dtype=np.uint8)
    transformer = PatchNormalizedThumbnail(thumbnail_shape=(8, 8), patch_size=4)
    X = transformer.transform(rgb)
    for i in range(2):
        np.testing.assert_allclose(X[i], plain_patch_normalize(plain_gray(rgb[i]), 4), atol=1e-4)
    rgba = np.concatenate([rgb, np.full((2, 8, 8, 1), 255, np.uint8)], axis=3)
    np.testing.assert_allclose(transformer.transform(rgba), X)
    np.testing.assert_allclose(
        transformer.transform(rgb[..., :1]), transformer.transform(rgb[..., 0])
    )


def test_list_of_images_of_different_sizes():
    rng = np.random.default_rng(3)
    images = [rng.integers(0, 256, (60, 80), dtype=np.uint8), rng.uniform(0, 1, (90, 120, 3))]
    X = PatchNormalizedThumbnail().fit_transform(images)
    assert X.shape == (2, 32 * 64)
    assert np.isfinite(X).all()


def test_flat_patches_become_zeros():
    image = np.zeros((1, 8, 8), dtype=np.uint8)
    image[0, :4, :4] = 200
    X = PatchNormalizedThumbnail(thumbnail_shape=(8, 8), patch_size=4).transform(image)
    np.testing.assert_array_equal(X, np.zeros((1, 64)))


@settings(max_examples=25, deadline=None)
@given(
    gain=st.floats(0.1, 10.0),
    offset=st.floats(-50.0, 50.0),
    seed=st.integers(0, 1000),
)
def test_descriptor_ignores_brightness_and_contrast(gain, offset, seed):
    image = np.random.default_rng(seed).uniform(0, 255, (1, 16, 16))
    transformer = PatchNormalizedThumbnail(thumbnail_shape=(16, 16), patch_size=8)
    np.testing.assert_allclose(
        transformer.transform(gain * image + offset), transformer.transform(image), atol=2e-3
    )


def test_inputs_are_not_modified(images):
    original = images.copy()
    PatchNormalizedThumbnail(thumbnail_shape=(8, 12), patch_size=4).transform(images)
    np.testing.assert_array_equal(images, original)


def test_scikit_learn_conventions(images):
    transformer = PatchNormalizedThumbnail(thumbnail_shape=(16, 24), patch_size=4)
    assert transformer.fit(images) is transformer
    assert clone(transformer).get_params() == {"thumbnail_shape": (16, 24), "patch_size": 4}
    assert transformer.__sklearn_tags__().requires_fit is False
    names = transformer.get_feature_names_out()
    assert names.shape == (16 * 24,) and names[0] == "pixel_0_0" and names[25] == "pixel_1_1"
    # Stateless: transform needs no fit.
    np.testing.assert_array_equal(
        PatchNormalizedThumbnail(thumbnail_shape=(16, 24), patch_size=4).transform(images),
        transformer.transform(images),
    )


PATCH_SIZE = (
    r"The 'patch_size' parameter of PatchNormalizedThumbnail must be an int in the range "
    r"\[1, inf\)\. Got {} instead\."
)


@pytest.mark.parametrize(
    ("params", "X", "error", "match"),
    [
        ({"thumbnail_shape": (30, 64)}, None, ValueError, r"must be a multiple of patch_size=4"),
        ({"thumbnail_shape": (32,)}, None, ValueError, "thumbnail_shape must be a pair"),
        ({"thumbnail_shape": (0, 8)}, None, ValueError, "thumbnail_shape must be a pair"),
        ({"patch_size": 0}, None, ValueError, PATCH_SIZE.format("0")),
        ({"patch_size": 2.0}, None, TypeError, PATCH_SIZE.format("2.0")),
        ({"patch_size": True}, None, TypeError, PATCH_SIZE.format("True")),
        ({}, np.zeros((4, 4)), ValueError, r"shape \(n_images, H, W\).* got shape \(4, 4\)"),
        ({}, np.zeros((2, 4, 4, 2)), ValueError, r"got an image of shape \(4, 4, 2\)"),
        ({}, [], ValueError, "X holds no images"),
        ({}, "images", TypeError, "X must be an array of images or a list"),
        ({}, np.full((1, 4, 4), "a"), TypeError, "X must hold images of numbers"),
        ({}, np.full((1, 4, 4), np.nan), ValueError, "image 0 holds NaN or inf"),
    ],
)
def test_bad_input(params, X, error, match):
    X = np.zeros((2, 32, 64)) if X is None else X
    with pytest.raises(error, match=match):
        PatchNormalizedThumbnail(**params).fit_transform(X)


def test_hog_matches_scikit_image():
    from skimage.feature import hog

    rgb = np.random.default_rng(4).integers(0, 256, (2, 64, 128, 3), dtype=np.uint8)
    X = HOGDescriptor().fit_transform(rgb)
    assert X.shape == (2, 756) and X.dtype == np.float32
    for i in range(2):
        expected = hog(
            plain_gray(rgb[i]),
            orientations=9,
            pixels_per_cell=(16, 16),
            cells_per_block=(2, 2),
            block_norm="L2-Hys",
        )
        np.testing.assert_allclose(X[i], expected, atol=1e-4)
    with pytest.raises(ValueError, match="must hold at least one block"):
        HOGDescriptor(thumbnail_shape=(16, 16)).transform(rgb)


def recall_at_1(query, reference, ground_truth):
    """Single-image Recall@1 with cosine similarity, one query at a time."""
    correct = 0
    for i, q in enumerate(query):
        scores = [q @ r / (np.linalg.norm(q) * np.linalg.norm(r)) for r in reference]
        correct += bool(ground_truth[i, int(np.argmax(scores))])
    return correct / len(query)


@pytest.mark.parametrize(
    ("transformer", "floor"),
    [(PatchNormalizedThumbnail(), 0.4), (HOGDescriptor(), 0.35)],
)
def test_corridor_images_localize_well_above_chance(corridor, transformer, floor):
    query = transformer.fit_transform(load_image_folder(corridor / "query"))
    reference = transformer.transform(load_image_folder(corridor / "ref"))
    ground_truth = load_ground_truth(corridor / "ground_truth_pairs.npy", 111, 111).toarray()
    chance = ground_truth.sum() / ground_truth.size
    recall = recall_at_1(query.astype(np.float64), reference.astype(np.float64), ground_truth)
    # Measured: 0.477 with the thumbnails, 0.414 with HOG; VPR-Bench's HOG has 0.477.
    assert recall > floor
    assert floor > 7 * chance
    assert sp.issparse(load_ground_truth(corridor / "ground_truth_pairs.npy", 111, 111))
