"""Read descriptor matrices, and the arrays of other files, from ``.npy``, ``.npz``, ``.mat`` and
HDF5 files.

Every error names the file and says what was expected, in one line.
"""

import numpy as np
from scipy.sparse import issparse

from .._compat import validate_params
from .._constraints import PATH
from .._optional import import_optional
from .._store import NpzArchive, pickle_error
from ._files import existing_file, extension

DESCRIPTOR_EXTENSIONS = (".npy", ".npz", ".mat", ".h5", ".hdf5")


def _choose(path, names, key):
    """The array name to read: ``key``, or the only one there is."""
    if key is not None:
        if key not in names:
            listing = ", ".join(names) if names else "nothing"
            raise ValueError(f"{path}: no array named {key!r}; the file holds: {listing}")
        return key
    if len(names) == 1:
        return names[0]
    if not names:
        raise ValueError(f"{path} holds no array")
    raise ValueError(f"{path} holds several arrays ({', '.join(names)}); pass key= to choose one")


def _read_npy(path, allow_pickle, mmap):
    with open(path, "rb") as handle:
        magic = handle.read(6)
    if magic != b"\x93NUMPY":
        # np.load would take anything else for a pickle.
        raise ValueError(
            f"cannot read {path} as a .npy file: it does not start with the .npy magic"
        )
    try:
        return np.load(path, mmap_mode="r" if mmap else None, allow_pickle=allow_pickle)
    except ValueError as error:
        if "allow_pickle" in str(error):
            raise pickle_error(path) from error
        if mmap and "memory-mapped" in str(error):
            # An object array cannot be memory-mapped: read it instead.
            return _read_npy(path, allow_pickle, mmap=False)
        raise ValueError(f"cannot read {path} as a .npy file: {error}") from error
    except (OSError, EOFError) as error:
        raise ValueError(f"cannot read {path} as a .npy file: {error}") from error


def _read_npz(path, key, allow_pickle):
    with open(path, "rb") as handle:
        magic = handle.read(4)
    if magic not in (b"PK\x03\x04", b"PK\x05\x06"):
        # np.load would unpickle anything that is neither a zip nor a .npy file, running
        # its code when allow_pickle is set: only the arrays inside an archive may be pickles.
        raise ValueError(
            f"cannot read {path} as a .npz file: it does not start with the zip magic of an "
            ".npz archive"
        )
    with NpzArchive(path) as archive:
        return archive.read(_choose(path, archive.names, key), allow_pickle=allow_pickle)


def _hdf5_datasets(h5py, group, path, prefix="", seen=None):
    """Paths of the datasets under ``group``, through hard and external links.

    Soft links are aliases of objects listed under their own path; a group reached twice
    (hard links, link cycles) is listed once.
    """
    seen = set() if seen is None else seen
    names = []
    for name in group:
        link = group.get(name, getlink=True)
        if isinstance(link, h5py.SoftLink):
            continue
        try:
            item = group[name]
        except (KeyError, OSError) as error:
            if isinstance(link, h5py.ExternalLink):
                raise ValueError(
                    f"{path}: {prefix + name!r} is an external link to {link.path!r} in "
                    f"{link.filename}, which cannot be opened: {error}"
                ) from error
            raise ValueError(f"{path}: cannot read {prefix + name!r}: {error}") from error
        if isinstance(item, h5py.Dataset):
            names.append(prefix + name)
        elif isinstance(item, h5py.Group):
            identity = (item.file.filename, h5py.h5o.get_info(item.id).addr)
            if identity not in seen:
                seen.add(identity)
                names.extend(_hdf5_datasets(h5py, item, path, f"{prefix}{name}/", seen))
    return names


def _read_hdf5(path, key, mmap, matlab):
    h5py = import_optional("h5py", f"reading {path}")
    try:
        handle = h5py.File(path, "r")
    except OSError as error:
        raise ValueError(f"cannot read {path} as an HDF5 file: {error}") from error
    with handle:
        names = _hdf5_datasets(h5py, handle, path)
        if matlab:
            # MATLAB keeps cell and struct contents under #refs#: not variables.
            names = [name for name in names if not name.startswith("#")]
        dataset = handle[_choose(path, names, key)]
        if dataset.dtype.kind not in "biuf":
            raise TypeError(
                f"{path}: {dataset.name!r} must hold numbers, got HDF5 type {dataset.dtype}"
            )
        offset = dataset.id.get_offset()
        if mmap and not matlab and offset is not None and dataset.size:
            # Contiguous, unfiltered storage is a plain array at a known place in the file
            # that holds it (another file, behind an external link).
            return np.memmap(
                dataset.file.filename,
                dtype=dataset.dtype,
                mode="r",
                offset=offset,
                shape=dataset.shape,
            )
        array = dataset[()]
    if matlab:
        # MATLAB stores arrays column-major, so h5py sees every matrix transposed: turn it
        # back, so that a MATLAB n_frames x n_features matrix loads as (n_frames, n_features).
        array = np.ascontiguousarray(array.T)
    return array


def _read_mat(path, key, sparse):
    h5py_signature = b"\x89HDF\r\n\x1a\n"
    with open(path, "rb") as handle:
        header = handle.read(520)
    if header[512:520] == h5py_signature or header[:8] == h5py_signature:
        return _read_hdf5(path, key, mmap=False, matlab=True)
    from scipy.io import loadmat

    try:
        contents = loadmat(path)
    except Exception as error:  # scipy's parser fails on corrupt files in many ways
        raise ValueError(f"cannot read {path} as a .mat file: {error}") from error
    names = [name for name in contents if not name.startswith("__")]
    name = _choose(path, names, key)
    if issparse(contents[name]) and not sparse:
        raise TypeError(
            f"{path}: {name!r} is a sparse matrix, which is not read here: save it as a full "
            "matrix (full() in MATLAB)"
        )
    return contents[name]


def read_array(path, suffix, *, key, allow_pickle, mmap, sparse=False):
    """The array ``key`` (or the only one) of the file at ``path``, read by its ``suffix``;
    a sparse matrix of a ``.mat`` file only with ``sparse``."""
    if key is not None and suffix == ".npy":
        raise ValueError(f"{path}: key= selects an array in .npz, .mat or HDF5 files, not .npy")
    if suffix == ".npy":
        return _read_npy(path, allow_pickle, mmap)
    if suffix == ".npz":
        return _read_npz(path, key, allow_pickle)
    if suffix == ".mat":
        return _read_mat(path, key, sparse)
    return _read_hdf5(path, key, mmap, matlab=False)


@validate_params(
    {"path": PATH, "key": [str, None], "allow_pickle": ["boolean"], "mmap": ["boolean"]},
    prefer_skip_nested_validation=True,
)
def load_descriptors(path, *, key=None, allow_pickle=False, mmap=True):
    """Load a descriptor matrix ``(n_frames, n_features)`` from a file.

    Supported formats, chosen by extension:

    - ``.npy``: memory-mapped by default, so a large file is read only where it is used.
    - ``.npz``: ``key`` names the array; by default the archive's only one. Arrays in an
      archive are read whole.
    - ``.mat``: MATLAB files up to v7 through :func:`scipy.io.loadmat`; v7.3 files are
      HDF5 and are read with h5py. ``key`` names the variable. MATLAB stores arrays
      column-major, so h5py sees a v7.3 matrix transposed; it is transposed back, so both
      kinds of file give the matrix in the shape MATLAB shows (a matrix saved as
      ``n_frames x n_features`` loads as ``(n_frames, n_features)``).
    - ``.h5`` / ``.hdf5``: ``key`` is the dataset's path (``"group/name"``); by default the
      file's only dataset. With ``mmap=True`` a contiguous, uncompressed dataset is
      memory-mapped; chunked or compressed datasets are read whole.

    Parameters
    ----------
    path : str or path-like
        The file.
    key : str, optional
        The array to read from a file that holds several.
    allow_pickle : bool, default=False
        Allow pickled object arrays of per-frame vectors in ``.npy`` and ``.npz`` files.
        Loading a pickle can execute arbitrary code: pass True only for trusted files.
    mmap : bool, default=True
        Memory-map ``.npy`` files and contiguous HDF5 datasets instead of reading them.

    Returns
    -------
    descriptors : ndarray of shape (n_frames, n_features)
        In the file's own dtype (possibly a read-only ``numpy.memmap``); rows are frames.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from skvprseq.datasets import load_descriptors
    >>> folder = tempfile.mkdtemp()
    >>> np.save(os.path.join(folder, "query.npy"), np.ones((5, 3), dtype=np.float32))
    >>> load_descriptors(os.path.join(folder, "query.npy")).shape
    (5, 3)
    """
    path = existing_file(path)
    suffix = extension(path, DESCRIPTOR_EXTENSIONS, "descriptors")
    array = read_array(path, suffix, key=key, allow_pickle=allow_pickle, mmap=mmap)
    if array.dtype == object:
        try:
            if array.ndim == 1:
                array = np.stack([np.asarray(row, dtype=np.float64) for row in array])
            else:
                array = array.astype(np.float64)
        except (TypeError, ValueError) as error:
            raise TypeError(
                f"{path}: an object array must hold one numeric vector per frame, all of the "
                "same length"
            ) from error
    if array.dtype.kind not in "iuf":
        raise TypeError(f"{path}: descriptors must be numbers, got dtype {array.dtype}")
    if array.ndim != 2:
        raise ValueError(
            f"{path}: descriptors must be a 2-D (n_frames, n_features) array, got shape "
            f"{array.shape}"
        )
    if suffix == ".mat" and 1 in array.shape:
        # MATLAB has no 1-D arrays: a vector, saved from numpy or MATLAB, loads as a 1 x n
        # row (or an n x 1 column), which is not a traverse of frames.
        raise ValueError(
            f"{path}: descriptors must be an (n_frames, n_features) matrix, got a MATLAB "
            f"vector of shape {array.shape} (a 1-D vector is stored as a 1 x n row)"
        )
    return array
