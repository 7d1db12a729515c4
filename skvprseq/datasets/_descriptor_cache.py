"""Describe a folder of images once: a cache of the descriptors, keyed by the files and the
descriptor, that a second run on the same folder reads instead of describing again.

An entry's key is the names, sizes and modification times of the folder's frames and the
descriptor's every parameter, so that a changed, added or removed frame, or another
descriptor, misses the cache. An entry is written under a temporary name and renamed into
place (a reader sees a whole entry or none), and holds its key and a checksum of its
descriptors: an entry that does not read back exactly is described again, with a warning,
and never used. The command line imports :func:`describe_folder`; its callers validate.
"""

import hashlib
import json
import os
import tempfile
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._images import image_files, load_image_folder

# The layout of an entry; another layout is another key.
FORMAT = 1
CACHE_FOLDER = "skvprseq-cache"


@dataclass(frozen=True)
class Described:
    """The descriptors of a folder and where they came from.

    ``source`` is "described" (no cache), "cached" (read from ``entry``), "stored" (described
    and written to ``entry``) or "replaced" (an unusable entry described again).
    """

    descriptors: np.ndarray
    n_images: int
    image_shape: tuple
    source: str
    entry: Path | None


def _key(files, spec):
    stamps = []
    for file in files:
        stat = file.stat()
        stamps.append([file.name, stat.st_size, stat.st_mtime_ns])
    return json.dumps({"format": FORMAT, "descriptor": spec.label, "files": stamps})


def _checksum(descriptors):
    return hashlib.sha256(np.ascontiguousarray(descriptors).tobytes()).hexdigest()


def _read(entry, key, n_images):
    """``(descriptors, image_shape, None)`` of a usable entry, or ``(None, None, why not)``."""
    try:
        with np.load(entry, allow_pickle=False) as data:
            stored_key = str(data["key"])
            checksum = str(data["checksum"])
            descriptors = data["descriptors"]
            image_shape = tuple(int(v) for v in data["image_shape"])
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
        return None, None, f"it cannot be read: {error}"
    if stored_key != key:
        return None, None, "it holds another folder's or descriptor's key"
    if descriptors.dtype != np.float32 or descriptors.ndim != 2 or len(descriptors) != n_images:
        return None, None, f"it holds {descriptors.dtype} {descriptors.shape}, not {n_images} rows"
    if _checksum(descriptors) != checksum:
        return None, None, "its descriptors do not match their checksum"
    return descriptors, image_shape, None


def _write(entry, key, descriptors, image_shape):
    """Write ``entry`` atomically; False (and a warning) when the folder is not writable."""
    partial = None
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        handle, partial = tempfile.mkstemp(dir=entry.parent, prefix=".", suffix=".partial")
        with os.fdopen(handle, "wb") as file:
            np.savez(
                file,
                key=np.asarray(key),
                checksum=np.asarray(_checksum(descriptors)),
                descriptors=descriptors,
                image_shape=np.asarray(image_shape, dtype=np.int64),
            )
            file.flush()
            os.fsync(file.fileno())
        os.replace(partial, entry)
        partial = None
    except OSError as error:
        warnings.warn(
            f"cannot write the descriptor cache {entry.parent}: {error}; the descriptors are "
            "used but not kept",
            UserWarning,
            stacklevel=3,
        )
        return False
    finally:
        if partial is not None:
            Path(partial).unlink(missing_ok=True)
    return True


def describe_folder(folder, spec, *, cache=None):
    """The :class:`Described` descriptors of the images of ``folder`` by ``spec`` (a
    :class:`DescriptorSpec`), read from or kept in the folder ``cache`` when given."""
    folder = Path(folder)
    files = image_files(folder)
    key = _key(files, spec)
    entry = None
    if cache is not None:
        entry = Path(cache) / f"{hashlib.sha256(key.encode()).hexdigest()[:32]}.npz"
    source = "described" if entry is None else "stored"
    if entry is not None and entry.exists():
        descriptors, image_shape, problem = _read(entry, key, len(files))
        if problem is None:
            return Described(descriptors, len(files), image_shape, "cached", entry)
        warnings.warn(
            f"the descriptor cache entry {entry} is not used, {problem}: the images of "
            f"{folder} are described again and the entry replaced",
            UserWarning,
            stacklevel=2,
        )
        source = "replaced"
    images = load_image_folder(folder)
    descriptors = np.ascontiguousarray(spec.describe(images), dtype=np.float32)
    image_shape = images.shape[1:]
    if entry is not None and not _write(entry, key, descriptors, image_shape):
        source, entry = "described", None
    return Described(descriptors, len(files), image_shape, source, entry)
