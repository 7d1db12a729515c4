"""Read the images of a folder, in traverse order, as one uint8 array.

Every error names the file and says what was expected, in one line.
"""

import os
import re
import warnings
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from .._compat import validate_params
from .._constraints import PATH
from .._optional import import_optional

IMAGE_EXTENSIONS = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".ppm", ".pgm")


def _natural_key(name):
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", name)]


def _traverse_order(item):
    # The name breaks ties of the natural key ("1.png" and "01.png", "A.png" and "a.png"),
    # so the order never depends on the order in which the file system lists the folder.
    return _natural_key(item.name), item.name


def _is_frame(item):
    """Whether a folder entry with an image extension is a frame: a regular file (or a link
    to one) is, a sub-folder is skipped, anything else is refused, naming it. Skipping a
    broken entry would silently shift the index of every later frame."""
    if item.is_file():
        return True
    if item.is_dir():
        return False
    if item.is_symlink():
        raise ValueError(
            f"{item} is a link to {os.readlink(item)}, which does not exist (or is a loop of "
            "links): fix or remove it, or every later frame shifts by one"
        )
    raise ValueError(
        f"{item} is not a regular file (a FIFO, socket or device): remove it from the image folder"
    )


def _check_extensions(extensions):
    """The extensions (a string or an iterable, as validated) as a set of ``.lower`` ones."""
    if isinstance(extensions, str):
        extensions = (extensions,)
    extensions = tuple(extensions)
    if not extensions or not all(isinstance(extension, str) for extension in extensions):
        raise TypeError(
            f"extensions must be a string or a non-empty sequence of strings, got {extensions!r}"
        )
    return {
        (extension if extension.startswith(".") else "." + extension).lower()
        for extension in extensions
    }


# Pillow modes decoded to gray, and the largest value of the high-depth ones among them.
_GRAY_MODES = {"1", "L", "LA", "La", "I", "F"}
_SIXTEEN_BIT_MAX = 65535


def _is_gray(mode):
    return mode in _GRAY_MODES or mode.startswith("I;16")


def _open_image(Image, file):
    """Open ``file`` with Pillow, refusing decompression bombs and multi-page files."""
    with warnings.catch_warnings():
        # Pillow only warns between MAX_IMAGE_PIXELS and twice that: refuse those too.
        warnings.simplefilter("error", Image.DecompressionBombWarning)
        try:
            image = Image.open(file)
        except (Image.DecompressionBombWarning, Image.DecompressionBombError) as error:
            raise ValueError(
                f"refusing image {file}: {error} Raise PIL.Image.MAX_IMAGE_PIXELS only for "
                "files you trust"
            ) from error
        except OSError as error:
            raise ValueError(f"cannot read image {file}: {error}") from error
    pages = getattr(image, "n_frames", 1)
    if pages > 1:
        image.close()
        raise ValueError(
            f"{file} holds {pages} pages or frames (a multi-page TIFF or an animation); a "
            "traverse needs one image per file: split it into one file per frame"
        )
    return image


def _high_depth_gray(image, file):
    """A 16-bit, 32-bit integer or float gray image scaled to uint8 over its full range.

    16-bit (``I;16*``) and 32-bit integer (``I``) images are read as 16-bit intensities,
    ``0 .. 65535`` -> ``0 .. 255`` (what 16-bit PNG and TIFF files decode to); float images
    (``F``) as intensities in ``[0, 1]``. Pillow's own conversion would clip them at 255.
    """
    values = np.asarray(image)
    if image.mode == "F":
        high, expected = 1.0, "floats in [0, 1]"
    else:
        high, expected = _SIXTEEN_BIT_MAX, "16-bit intensities in [0, 65535]"
    if not np.isfinite(values).all():
        found = "NaN or inf"
    elif values.min() < 0 or values.max() > high:
        found = f"values from {values.min():g} to {values.max():g}"
    else:
        return np.rint(values.astype(np.float64) * (255.0 / high)).astype(np.uint8)
    raise ValueError(
        f"image {file} of mode {image.mode} must hold {expected}, got {found}; convert it "
        "to 8 or 16 bits"
    )


def _pixels(image, file, gray):
    """The pixels of an open image as uint8, gray ``(H, W)`` or RGB ``(H, W, 3)``."""
    mode = image.mode
    if mode in ("I", "F") or mode.startswith("I;16"):
        values = _high_depth_gray(image, file)
        return values if gray else np.repeat(values[..., None], 3, axis=-1)
    if gray:
        # "1" becomes 0/255, "LA" drops its alpha channel.
        return np.asarray(image.convert("L"))
    if mode in ("P", "PA") and (mode == "PA" or "transparency" in image.info):
        # Through RGBA, as Pillow asks for palettes with transparency; alpha is dropped.
        image = image.convert("RGBA")
    try:
        return np.asarray(image.convert("RGB"))
    except ValueError as error:
        raise ValueError(f"cannot convert image {file} of mode {mode} to RGB: {error}") from error


def image_files(folder, wanted=frozenset(IMAGE_EXTENSIONS)):
    """The frames of ``folder`` (a Path), in traverse order: the files :func:`load_image_folder`
    reads, of the lower-case extensions ``wanted``; callers validate."""
    if not folder.exists():
        raise FileNotFoundError(f"no such folder: {folder}")
    if not folder.is_dir():
        raise NotADirectoryError(f"{folder} is not a folder")
    files = sorted(
        (item for item in folder.iterdir() if item.suffix.lower() in wanted and _is_frame(item)),
        key=_traverse_order,
    )
    if not files:
        raise ValueError(f"{folder} holds no images with extensions {', '.join(sorted(wanted))}")
    return files


@validate_params(
    {"path": PATH, "extensions": [str, Iterable]},
    prefer_skip_nested_validation=True,
)
def load_image_folder(path, *, extensions=IMAGE_EXTENSIONS):
    """Load every image of a folder, in traverse order, as one uint8 array.

    Files are sorted by name in natural order (``2.jpg`` before ``10.jpg``), names with the
    same natural key by the name itself (``01.jpg`` before ``1.jpg``), so the order never
    depends on the file system; sub-folders and files with other extensions are skipped. An
    entry with an image extension that is not a readable file (a dangling link, a FIFO) is an
    error naming it: skipping it would shift every later frame.

    Images are decoded with Pillow. If all are grayscale the result is ``(n, H, W)``,
    otherwise every image is converted to RGB ``(n, H, W, 3)``. Per Pillow mode:

    - ``L`` as is; ``1`` (bilevel) as 0 and 255; ``LA`` without its alpha channel;
    - ``I;16`` (16-bit gray PNG and TIFF) and ``I`` (32-bit integer, read as 16-bit
      intensities 0 to 65535) scaled to the full range, ``round(v * 255 / 65535)``; ``F``
      (float) read as intensities in [0, 1], ``round(v * 255)``. Values outside those ranges
      are an error;
    - ``RGB`` as is; ``RGBA`` and palette images (``P``, ``PA``) as RGB, alpha dropped;
      ``CMYK`` and ``YCbCr`` through Pillow's conversion to RGB.

    Files Pillow would warn about as possible decompression bombs (more than
    ``PIL.Image.MAX_IMAGE_PIXELS`` pixels) are refused, as are files with several pages or
    frames (multi-page TIFF, animated GIF or PNG): a traverse has one image per file.

    Parameters
    ----------
    path : str or path-like
        The folder.
    extensions : str or sequence of str, default=IMAGE_EXTENSIONS
        File extensions to read, case-insensitive; the leading dot may be left out.

    Returns
    -------
    images : ndarray of uint8, shape (n_images, H, W) or (n_images, H, W, 3)

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from PIL import Image
    >>> from skvprseq.datasets import load_image_folder
    >>> folder = tempfile.mkdtemp()
    >>> for i in (10, 2, 1):
    ...     Image.fromarray(np.full((4, 6), i, np.uint8)).save(os.path.join(folder, f"{i}.png"))
    >>> images = load_image_folder(folder)
    >>> images.shape, images[:, 0, 0].tolist()
    ((3, 4, 6), [1, 2, 10])
    """
    folder = Path(os.fspath(path))
    files = image_files(folder, _check_extensions(extensions))
    Image = import_optional("PIL.Image", f"reading the images in {folder}")
    sizes, gray = [], True
    for file in files:
        with _open_image(Image, file) as image:
            sizes.append(image.size)
            gray &= _is_gray(image.mode)
        if sizes[-1] != sizes[0]:
            raise ValueError(
                f"{file} is {sizes[-1][0]}x{sizes[-1][1]} but {files[0].name} is "
                f"{sizes[0][0]}x{sizes[0][1]}: all images must have the same size"
            )
    width, height = sizes[0]
    images = np.empty((len(files), height, width) + (() if gray else (3,)), dtype=np.uint8)
    for index, file in enumerate(files):
        with _open_image(Image, file) as image:
            try:
                images[index] = _pixels(image, file, gray)
            except OSError as error:
                raise ValueError(f"cannot read image {file}: {error}") from error
    return images
