"""Read real traverse data from files: descriptors, ground truth, positions and image folders.

Every error names the file and says what was expected, in one line.
"""

import csv
import os
import re
from pathlib import Path

import numpy as np

from .._optional import import_optional
from ..engine._ground_truth import as_ground_truth, ground_truth_from_positions

DESCRIPTOR_EXTENSIONS = (".npy", ".npz", ".mat", ".h5", ".hdf5")
GROUND_TRUTH_EXTENSIONS = (".npy", ".npz", ".mat", ".csv", ".txt")
IMAGE_EXTENSIONS = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".ppm", ".pgm")

# WGS84 ellipsoid, for turning latitude and longitude into metric coordinates.
WGS84_A = 6378137.0
WGS84_E2 = 6.69437999014e-3


def _existing_file(path):
    path = Path(os.fspath(path))
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    if not path.is_file():
        raise ValueError(f"{path} is not a file")
    if not os.access(path, os.R_OK):
        raise PermissionError(f"cannot read {path}: permission denied")
    return path


def _extension(path, allowed, what):
    extension = path.suffix.lower()
    if extension not in allowed:
        raise ValueError(
            f"{path}: unknown extension {path.suffix!r} for {what}; expected one of "
            f"{', '.join(allowed)}"
        )
    return extension


def _pickle_error(path):
    return ValueError(
        f"{path} holds a pickled object array; loading a pickle can execute arbitrary code, "
        "so pass allow_pickle=True only for a file you trust"
    )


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
            raise _pickle_error(path) from error
        if mmap and "memory-mapped" in str(error):
            # An object array cannot be memory-mapped: read it instead.
            return _read_npy(path, allow_pickle, mmap=False)
        raise ValueError(f"cannot read {path} as a .npy file: {error}") from error
    except (OSError, EOFError) as error:
        raise ValueError(f"cannot read {path} as a .npy file: {error}") from error


def _read_npz(path, key, allow_pickle):
    try:
        archive = np.load(path, allow_pickle=allow_pickle)
    except (OSError, ValueError, EOFError) as error:
        raise ValueError(f"cannot read {path} as a .npz file: {error}") from error
    with archive:
        name = _choose(path, list(archive.files), key)
        try:
            return archive[name]
        except ValueError as error:
            if "allow_pickle" in str(error):
                raise _pickle_error(path) from error
            raise ValueError(f"cannot read {name!r} from {path}: {error}") from error


def _hdf5_datasets(h5py, group):
    names = []
    group.visititems(
        lambda name, item: names.append(name) if isinstance(item, h5py.Dataset) else None
    )
    return names


def _read_hdf5(path, key, mmap, matlab):
    h5py = import_optional("h5py", f"reading {path}")
    try:
        handle = h5py.File(path, "r")
    except OSError as error:
        raise ValueError(f"cannot read {path} as an HDF5 file: {error}") from error
    with handle:
        names = _hdf5_datasets(h5py, handle)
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
            # Contiguous, unfiltered storage is a plain array at a known place in the file.
            return np.memmap(
                path, dtype=dataset.dtype, mode="r", offset=offset, shape=dataset.shape
            )
        array = dataset[()]
    if matlab:
        # MATLAB stores arrays column-major, so h5py sees every matrix transposed: turn it
        # back, so that a MATLAB n_frames x n_features matrix loads as (n_frames, n_features).
        array = np.ascontiguousarray(array.T)
    return array


def _read_mat(path, key):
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
    return contents[_choose(path, names, key)]


def _read_array(path, extension, *, key, allow_pickle, mmap):
    if key is not None and extension == ".npy":
        raise ValueError(f"{path}: key= selects an array in .npz, .mat or HDF5 files, not .npy")
    if extension == ".npy":
        return _read_npy(path, allow_pickle, mmap)
    if extension == ".npz":
        return _read_npz(path, key, allow_pickle)
    if extension == ".mat":
        return _read_mat(path, key)
    return _read_hdf5(path, key, mmap, matlab=False)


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
    path = _existing_file(path)
    extension = _extension(path, DESCRIPTOR_EXTENSIONS, "descriptors")
    array = _read_array(path, extension, key=key, allow_pickle=allow_pickle, mmap=mmap)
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
    return array


def _sniff_delimiter(line):
    return "," if "," in line else (";" if ";" in line else None)


def _read_table(path):
    """A numeric text table, with an optional header line, as (header, float array)."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            lines = [line for line in handle if line.strip() and not line.startswith("#")]
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"cannot read {path} as a text table: {error}") from error
    if not lines:
        raise ValueError(f"{path} holds no data")
    delimiter = _sniff_delimiter(lines[0])
    rows = list(csv.reader(lines, delimiter=delimiter or " ", skipinitialspace=True))
    rows = [[cell.strip() for cell in row if cell.strip()] for row in rows]
    header = None
    try:
        [float(cell) for cell in rows[0]]
    except ValueError:
        header, rows = [cell.lower() for cell in rows[0]], rows[1:]
    if not rows:
        raise ValueError(f"{path} holds a header but no data")
    widths = {len(row) for row in rows}
    if len(widths) != 1:
        raise ValueError(f"{path}: rows have different numbers of columns ({sorted(widths)})")
    try:
        table = np.array(rows, dtype=np.float64)
    except ValueError as error:
        raise TypeError(f"{path} must hold numbers: {error}") from error
    return header, table


def _ground_truth_array(array, n_query, n_reference):
    """Tell a dense 0/1 matrix from ``(query, reference)`` pairs among numeric arrays."""
    if array.dtype == bool or array.dtype == object or array.ndim != 2:
        return array
    if array.shape == (n_query, n_reference) and np.isin(array, (0, 1)).all():
        return array.astype(bool)
    return array


def load_ground_truth(path, n_query, n_reference, *, allow_pickle=False, key=None):
    """Load ground truth from a file as a boolean ``(n_query, n_reference)`` sparse matrix.

    Accepted contents (DESIGN section 2), in ``.npy``, ``.npz``, ``.mat`` (``key`` selects
    the array in the last two), ``.csv`` or ``.txt`` files:

    - a dense matrix of shape ``(n_query, n_reference)``, boolean or 0/1 numbers
      (MATLAB logical matrices load as 0/1);
    - ``(query, reference)`` index pairs, an integer array of shape ``(n_pairs, 2)``;
      indices are 0-based;
    - the pickled ``(n_query, 2)`` object array ``[query, list_of_references]`` of VPR-Bench
      and the paper's notebooks, or an object array of per-query reference lists, which
      need ``allow_pickle=True``.

    Text files may have a header line and ``#`` comments; columns are separated by commas,
    semicolons or whitespace. A 0/1 table whose shape is ``(n_query, n_reference)`` is read
    as a matrix, any other two-column table as pairs.

    Parameters
    ----------
    path : str or path-like
        The file.
    n_query, n_reference : int
        Frames in the query and reference traverses: the file must fit them.
    allow_pickle : bool, default=False
        Allow pickled object arrays. Loading a pickle can execute arbitrary code: pass True
        only for trusted files.
    key : str, optional
        The array to read from a ``.npz`` or ``.mat`` file that holds several.

    Returns
    -------
    ground_truth : scipy.sparse.csr_array of bool, shape (n_query, n_reference)

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from skvprseq.datasets import load_ground_truth
    >>> path = os.path.join(tempfile.mkdtemp(), "pairs.csv")
    >>> np.savetxt(path, [[0, 0], [1, 1], [1, 2]], fmt="%d", delimiter=",",
    ...            header="query,reference", comments="")
    >>> load_ground_truth(path, 2, 3).toarray().astype(int)
    array([[1, 0, 0],
           [0, 1, 1]])
    """
    path = _existing_file(path)
    extension = _extension(path, GROUND_TRUTH_EXTENSIONS, "ground truth")
    if extension in (".csv", ".txt"):
        if key is not None:
            raise ValueError(f"{path}: key= selects an array in .npz or .mat files, not text")
        array = _read_table(path)[1]
    else:
        array = _read_array(path, extension, key=key, allow_pickle=allow_pickle, mmap=False)
    if array.dtype == object and array.ndim == 1:
        array = list(array)
    else:
        array = _ground_truth_array(np.asarray(array), n_query, n_reference)
    try:
        return as_ground_truth(array, n_query, n_reference)
    except (TypeError, ValueError) as error:
        raise type(error)(f"{path}: {error}") from error


def _geodetic_to_ecef(latitude, longitude):
    """Earth-centred coordinates in metres of points on the WGS84 ellipsoid."""
    lat, lon = np.radians(latitude), np.radians(longitude)
    radius = WGS84_A / np.sqrt(1.0 - WGS84_E2 * np.sin(lat) ** 2)
    return np.column_stack(
        [
            radius * np.cos(lat) * np.cos(lon),
            radius * np.cos(lat) * np.sin(lon),
            radius * (1.0 - WGS84_E2) * np.sin(lat),
        ]
    )


def _find_column(header, candidates):
    for index, name in enumerate(header):
        if name in candidates:
            return index
    return None


def load_positions(path, *, columns=None):
    """Load frame positions from a CSV or text file, in metres.

    The columns are found by the header (case-insensitive):

    - ``x`` and ``y``, or ``easting`` and ``northing`` (also ``utm_easting``/``utm_e``,
      ``utm_northing``/``utm_n``), in any order: returned as ``(x, y)`` =
      ``(easting, northing)``;
    - ``lat``/``latitude`` and ``lon``/``lng``/``long``/``longitude``, in degrees: returned as
      Earth-centred (ECEF, WGS84) coordinates ``(X, Y, Z)`` in metres, whose Euclidean
      distances are metric at any place on Earth and need no common projection.

    Without a header the first two columns are ``x`` and ``y``. Other columns (time stamps,
    altitude) are ignored.

    Parameters
    ----------
    path : str or path-like
        The file: comma-, semicolon- or whitespace-separated, ``#`` starts a comment.
    columns : pair of str or of int, optional
        The x and y columns, by header name or by index, when they have other names.

    Returns
    -------
    positions : ndarray of float64, shape (n_frames, 2) or (n_frames, 3)

    Examples
    --------
    >>> import tempfile, os
    >>> from skvprseq.datasets import load_positions
    >>> path = os.path.join(tempfile.mkdtemp(), "gps.csv")
    >>> with open(path, "w") as f:
    ...     _ = f.write("timestamp,northing,easting\\n0,5.0,1.0\\n1,6.0,2.0\\n")
    >>> load_positions(path)
    array([[1., 5.],
           [2., 6.]])
    """
    path = _existing_file(path)
    _extension(path, (".csv", ".txt"), "positions")
    header, table = _read_table(path)
    if columns is not None:
        if len(columns) != 2:
            raise ValueError(f"columns must name the x and y columns, got {columns!r}")
        indices = []
        for column in columns:
            if isinstance(column, str):
                if header is None or column.lower() not in header:
                    raise ValueError(f"{path}: no column named {column!r}; the header is {header}")
                indices.append(header.index(column.lower()))
            else:
                indices.append(int(column))
        if max(indices) >= table.shape[1]:
            raise ValueError(f"{path} has {table.shape[1]} columns, asked for {columns!r}")
        return table[:, indices]
    if header is None:
        if table.shape[1] < 2:
            raise ValueError(f"{path} must hold at least two columns (x, y)")
        return table[:, :2]
    x = _find_column(header, ("x", "easting", "utm_easting", "utm_e", "east"))
    y = _find_column(header, ("y", "northing", "utm_northing", "utm_n", "north"))
    if x is not None and y is not None:
        return table[:, [x, y]]
    lat = _find_column(header, ("lat", "latitude"))
    lon = _find_column(header, ("lon", "lng", "long", "longitude"))
    if lat is not None and lon is not None:
        return _geodetic_to_ecef(table[:, lat], table[:, lon])
    raise ValueError(
        f"{path}: found no position columns in the header {header}; expected x and y, "
        "easting and northing, or lat and lon (or pass columns=)"
    )


def ground_truth_from_position_files(query_csv, reference_csv, *, radius):
    """Ground truth from two position files: references within ``radius`` metres of each query.

    Reads both files with :func:`load_positions` and calls
    :func:`skvprseq.ground_truth_from_positions`.

    Parameters
    ----------
    query_csv, reference_csv : str or path-like
        Positions of the query and of the reference frames, in traverse order.
    radius : float
        Largest distance, in metres, at which a reference still counts as correct.

    Returns
    -------
    ground_truth : scipy.sparse.csr_array of bool, shape (n_query, n_reference)
    """
    query_xy = load_positions(query_csv)
    reference_xy = load_positions(reference_csv)
    if query_xy.shape[1] != reference_xy.shape[1]:
        raise ValueError(
            f"{query_csv} and {reference_csv} hold different kinds of positions "
            f"({query_xy.shape[1]} and {reference_xy.shape[1]} coordinates): use x/y or "
            "lat/lon in both"
        )
    return ground_truth_from_positions(query_xy, reference_xy, radius=radius)


def _natural_key(name):
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", name)]


def load_image_folder(path, *, extensions=IMAGE_EXTENSIONS):
    """Load every image of a folder, in traverse order, as one uint8 array.

    Files are sorted by name in natural order (``2.jpg`` before ``10.jpg``); sub-folders
    and files with other extensions are skipped. Images are decoded with Pillow: if all
    are grayscale the result is ``(n, H, W)``, otherwise every image is converted to RGB.

    Parameters
    ----------
    path : str or path-like
        The folder.
    extensions : sequence of str, default=IMAGE_EXTENSIONS
        File extensions to read, case-insensitive.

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
    if not folder.exists():
        raise FileNotFoundError(f"no such folder: {folder}")
    if not folder.is_dir():
        raise NotADirectoryError(f"{folder} is not a folder")
    wanted = {extension.lower() for extension in extensions}
    files = sorted(
        (item for item in folder.iterdir() if item.is_file() and item.suffix.lower() in wanted),
        key=lambda item: _natural_key(item.name),
    )
    if not files:
        raise ValueError(f"{folder} holds no images with extensions {', '.join(sorted(wanted))}")
    Image = import_optional("PIL.Image", f"reading the images in {folder}")
    sizes, gray = [], True
    for file in files:
        try:
            with Image.open(file) as image:
                sizes.append(image.size)
                gray &= image.mode in ("1", "L", "LA")
        except OSError as error:
            raise ValueError(f"cannot read image {file}: {error}") from error
        if sizes[-1] != sizes[0]:
            raise ValueError(
                f"{file} is {sizes[-1][0]}x{sizes[-1][1]} but {files[0].name} is "
                f"{sizes[0][0]}x{sizes[0][1]}: all images must have the same size"
            )
    width, height = sizes[0]
    images = np.empty((len(files), height, width) + (() if gray else (3,)), dtype=np.uint8)
    for index, file in enumerate(files):
        try:
            with Image.open(file) as image:
                images[index] = np.asarray(image.convert("L" if gray else "RGB"))
        except OSError as error:
            raise ValueError(f"cannot read image {file}: {error}") from error
    return images
