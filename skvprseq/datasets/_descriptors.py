"""Image descriptors that need no downloaded weights and keep the image's spatial layout.

The method reads the variation of each feature across a window of reference frames, which
assumes that feature ``j`` looks at the same part of the view in every frame (paper,
Sect. IV-A). Downsampled, patch-normalized thumbnails (SeqSLAM) and HOG cells do.
"""

import numbers

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin

from .._compat import _fit_context
from .._constraints import POSITIVE_INT
from .._optional import import_optional

__all__ = ["HOGDescriptor", "PatchNormalizedThumbnail"]

# ITU-R 601-2 luma, as Pillow's "L" conversion.
LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)


def _check_shape(shape, name):
    """``(height, width)`` of a shape parameter (a tuple or list, as validated): two positive
    ints, which its constraint cannot say."""
    if (
        not isinstance(shape, (tuple, list))
        or len(shape) != 2
        or not all(isinstance(v, numbers.Integral) and not isinstance(v, bool) for v in shape)
        or min(shape) < 1
    ):
        raise ValueError(
            f"{name} must be a pair of positive integers (height, width), got {shape!r}"
        )
    return int(shape[0]), int(shape[1])


def _gray(image, index):
    image = np.asarray(image)
    if image.dtype.kind not in "biuf":
        raise TypeError(f"X must hold images of numbers, got dtype {image.dtype} for image {index}")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 3 and image.shape[2] in (3, 4):
        # An alpha channel says nothing about the scene.
        image = image[:, :, :3].astype(np.float32) @ LUMA
    if image.ndim != 2:
        raise ValueError(
            "X must hold grayscale (H, W) or colour (H, W, 3) images, got an image of shape "
            f"{image.shape} at index {index}"
        )
    image = image.astype(np.float32, copy=False)
    if not np.isfinite(image).all():
        raise ValueError(f"X must be finite: image {index} holds NaN or inf")
    return image


def _images(X):
    """The images of ``X`` as a list of 2-D arrays: ``(n, H, W[, C])`` array or a sequence."""
    if isinstance(X, np.ndarray):
        if X.ndim not in (3, 4):
            raise ValueError(
                "X must be an array of images of shape (n_images, H, W) or (n_images, H, W, 3), "
                f"or a list of images; got shape {X.shape}"
            )
        images = list(X)
    elif isinstance(X, (list, tuple)):
        images = list(X)
    else:
        raise TypeError(f"X must be an array of images or a list of images, got {type(X).__name__}")
    if not images:
        raise ValueError("X holds no images")
    return images


def _resize(image, shape):
    if image.shape == shape:
        return image
    Image = import_optional("PIL.Image", "resizing images")
    # Box filtering averages the pixels each thumbnail pixel covers (area downsampling).
    thumbnail = Image.fromarray(image).resize((shape[1], shape[0]), Image.Resampling.BOX)
    return np.asarray(thumbnail, dtype=np.float32)


class _ImageDescriptor(TransformerMixin, BaseEstimator):
    """Shared machinery: accept image batches, convert to gray, resize, describe each image.

    A subclass's ``_parameter_constraints`` validate its parameters, ``_shapes()`` checks what
    they cannot say (pairs of positive ints, sizes that must fit together) and returns the
    thumbnail shape; ``_describe(thumbnail)`` returns the descriptor of one image.
    """

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Check the parameters and the images; the transformer learns nothing.

        Parameters
        ----------
        X : ndarray of shape (n_images, H, W) or (n_images, H, W, 3), or list of images
            Images, as uint8 or floats.
        y : None
            Ignored.

        Returns
        -------
        self : object
        """
        self._shapes()
        _images(X)
        return self

    def transform(self, X):
        """Describe each image.

        Parameters
        ----------
        X : ndarray of shape (n_images, H, W) or (n_images, H, W, 3), or list of images
            Images, as uint8 or floats; a list may hold images of different sizes.

        Returns
        -------
        descriptors : ndarray of float32, shape (n_images, n_features)
        """
        self._validate_params()  # stateless: transform needs no fit
        shape = self._shapes()
        images = _images(X)
        return np.stack(
            [self._describe(_resize(_gray(image, i), shape)) for i, image in enumerate(images)]
        )

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.requires_fit = False
        tags.input_tags.two_d_array = False
        tags.input_tags.three_d_array = True
        return tags


class PatchNormalizedThumbnail(_ImageDescriptor):
    """Downsampled, patch-normalized grayscale thumbnails: the SeqSLAM image descriptor.

    Each image is converted to grayscale (ITU-R 601 luma), downsampled to
    ``thumbnail_shape`` by area averaging, and every non-overlapping ``patch_size`` x
    ``patch_size`` patch is normalized to zero mean and unit standard deviation (a flat
    patch becomes zeros). The flattened thumbnail is the descriptor: feature ``j`` is always
    the same pixel of the view, which is what the appearance variation of the method needs.
    Normalizing each patch removes the local brightness and contrast that change between
    traverses (Milford and Wyeth, "SeqSLAM", ICRA 2012).

    Stateless: ``fit`` only checks its input. Resizing needs Pillow
    (``pip install "skvprseq[io]"``).

    Parameters
    ----------
    thumbnail_shape : tuple of int, default=(32, 64)
        ``(height, width)`` of the thumbnail, both multiples of ``patch_size``.
    patch_size : int, default=4
        Side of the square normalization patches, in thumbnail pixels. OpenSeqSLAM uses 8
        on its 32 x 64 thumbnails; 4 localizes better on the real corridor traverses
        (single-image Recall@1 0.48 against 0.36).

    See Also
    --------
    HOGDescriptor : Histograms of oriented gradients, also spatially laid out.
    skvprseq.datasets.load_image_folder : Read the images of a traverse.

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq.datasets import PatchNormalizedThumbnail
    >>> images = np.random.default_rng(0).integers(0, 256, (3, 120, 160), dtype=np.uint8)
    >>> X = PatchNormalizedThumbnail(thumbnail_shape=(16, 32), patch_size=8).fit_transform(images)
    >>> X.shape, X.dtype
    ((3, 512), dtype('float32'))
    >>> bool(abs(X.mean()) < 1e-6)  # every patch has zero mean
    True
    """

    _parameter_constraints: dict = {
        "thumbnail_shape": [tuple, list],
        "patch_size": [POSITIVE_INT],
    }

    def __init__(self, thumbnail_shape=(32, 64), *, patch_size=4):
        self.thumbnail_shape = thumbnail_shape
        self.patch_size = patch_size

    def _shapes(self):
        shape = _check_shape(self.thumbnail_shape, "thumbnail_shape")
        patch = int(self.patch_size)
        if shape[0] % patch or shape[1] % patch:
            raise ValueError(
                f"thumbnail_shape {shape} must be a multiple of patch_size={patch} on both sides"
            )
        return shape

    def _describe(self, thumbnail):
        patch = int(self.patch_size)
        rows, cols = thumbnail.shape
        blocks = thumbnail.reshape(rows // patch, patch, cols // patch, patch)
        mean = blocks.mean(axis=(1, 3), keepdims=True)
        std = blocks.std(axis=(1, 3), keepdims=True)
        normalized = np.divide(blocks - mean, std, out=np.zeros_like(blocks), where=std > 0)
        return normalized.reshape(-1)

    def get_feature_names_out(self, input_features=None):
        """Feature names ``pixel_<row>_<column>`` of the thumbnail, in row-major order.

        Parameters
        ----------
        input_features : ignored
            Present for API consistency (the images have no feature names).

        Returns
        -------
        feature_names_out : ndarray of str objects
            One name per feature.
        """
        self._validate_params()
        rows, cols = self._shapes()
        return np.asarray(
            [f"pixel_{r}_{c}" for r in range(rows) for c in range(cols)], dtype=object
        )


class HOGDescriptor(_ImageDescriptor):
    """Histograms of oriented gradients of a grayscale thumbnail (scikit-image's ``hog``).

    Each image is converted to grayscale, downsampled to ``thumbnail_shape`` by area
    averaging and described by :func:`skimage.feature.hog` with L2-Hys block normalization.
    The histograms are laid out cell by cell, so feature ``j`` always describes the same
    part of the view. Stateless. Needs scikit-image and Pillow (``pip install "skvprseq[io]"``).

    Parameters
    ----------
    thumbnail_shape : tuple of int, default=(64, 128)
        ``(height, width)`` the image is resized to first.
    orientations : int, default=9
        Orientation bins per cell.
    pixels_per_cell : tuple of int, default=(16, 16)
        Cell size, in thumbnail pixels.
    cells_per_block : tuple of int, default=(2, 2)
        Cells per normalization block.

    See Also
    --------
    PatchNormalizedThumbnail : The SeqSLAM descriptor.

    Examples
    --------
    >>> import numpy as np
    >>> from skvprseq.datasets import HOGDescriptor
    >>> images = np.random.default_rng(0).integers(0, 256, (2, 120, 160, 3), dtype=np.uint8)
    >>> HOGDescriptor().fit_transform(images).shape
    (2, 756)
    """

    _parameter_constraints: dict = {
        "thumbnail_shape": [tuple, list],
        "orientations": [POSITIVE_INT],
        "pixels_per_cell": [tuple, list],
        "cells_per_block": [tuple, list],
    }

    def __init__(
        self,
        thumbnail_shape=(64, 128),
        *,
        orientations=9,
        pixels_per_cell=(16, 16),
        cells_per_block=(2, 2),
    ):
        self.thumbnail_shape = thumbnail_shape
        self.orientations = orientations
        self.pixels_per_cell = pixels_per_cell
        self.cells_per_block = cells_per_block

    def _shapes(self):
        shape = _check_shape(self.thumbnail_shape, "thumbnail_shape")
        cell = _check_shape(self.pixels_per_cell, "pixels_per_cell")
        block = _check_shape(self.cells_per_block, "cells_per_block")
        if shape[0] < cell[0] * block[0] or shape[1] < cell[1] * block[1]:
            raise ValueError(
                f"thumbnail_shape {shape} must hold at least one block of cells_per_block "
                f"{block} cells of pixels_per_cell {cell}"
            )
        return shape

    def _describe(self, thumbnail):
        hog = import_optional("skimage.feature", "HOGDescriptor").hog
        return hog(
            thumbnail,
            orientations=int(self.orientations),
            pixels_per_cell=tuple(self.pixels_per_cell),
            cells_per_block=tuple(self.cells_per_block),
            block_norm="L2-Hys",
            feature_vector=True,
        ).astype(np.float32)
