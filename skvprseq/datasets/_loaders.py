"""Read real traverse data from files: descriptors, ground truth, positions and image folders.

Every error names the file and says what was expected, in one line.
"""

import csv
import os
import re
import warnings
from pathlib import Path

import numpy as np

from .._optional import import_optional
from .._validation import check_finite, check_int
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
    with open(path, "rb") as handle:
        magic = handle.read(4)
    if magic not in (b"PK\x03\x04", b"PK\x05\x06"):
        # np.load would unpickle anything that is neither a zip nor a .npy file, running
        # its code when allow_pickle is set: only the arrays inside an archive may be pickles.
        raise ValueError(
            f"cannot read {path} as a .npz file: it does not start with the zip magic of an "
            ".npz archive"
        )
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
    if extension == ".mat" and 1 in array.shape:
        # MATLAB has no 1-D arrays: a vector, saved from numpy or MATLAB, loads as a 1 x n
        # row (or an n x 1 column), which is not a traverse of frames.
        raise ValueError(
            f"{path}: descriptors must be an (n_frames, n_features) matrix, got a MATLAB "
            f"vector of shape {array.shape} (a 1-D vector is stored as a 1 x n row)"
        )
    return array


def _sniff_delimiter(line):
    return "," if "," in line else (";" if ";" in line else None)


def _read_table(path):
    """A numeric text table, with an optional header line, as (header, float array).

    Columns are separated by commas, by semicolons, or by any run of whitespace (spaces,
    tabs), whichever the first line uses.
    """
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            lines = [line for line in handle if line.strip() and not line.startswith("#")]
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"cannot read {path} as a text table: {error}") from error
    if not lines:
        raise ValueError(f"{path} holds no data")
    delimiter = _sniff_delimiter(lines[0])
    if delimiter is None:
        rows = [line.split() for line in lines]
    else:
        rows = list(csv.reader(lines, delimiter=delimiter, skipinitialspace=True))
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
    # A 1-D object array is per-query reference lists, whatever their lengths: as_ground_truth
    # takes it as such, never as pairs or matrix rows.
    if not (array.dtype == object and array.ndim == 1):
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
      distances are metric at any place on Earth and need no common projection. Latitudes
      must lie in [-90, 90], longitudes in [-180, 360] (both conventions).

    Without a header the first two columns are ``x`` and ``y``. Other columns (time stamps,
    altitude) are ignored. Every position must be finite: a NaN or inf (a GPS dropout) is
    an error naming the file and the data row.

    Parameters
    ----------
    path : str or path-like
        The file: comma-, semicolon- or whitespace-separated (spaces or tabs), ``#`` starts
        a comment.
    columns : pair of str or of int, optional
        The x and y columns, by header name or by 0-based index, when they have other names.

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
    positions = _positions(path, header, table, columns)
    check_finite(positions, f"{path}: positions")
    return positions


def _check_columns(columns):
    if isinstance(columns, (str, bytes)) or not hasattr(columns, "__len__") or len(columns) != 2:
        raise ValueError(f"columns must be a pair (x column, y column), got {columns!r}")
    return [
        column if isinstance(column, str) else check_int(column, "columns", minimum=0)
        for column in columns
    ]


def _positions(path, header, table, columns):
    """The position columns of a table: as given by ``columns``, or found by the header."""
    if columns is not None:
        indices = []
        for column in _check_columns(columns):
            if isinstance(column, str):
                if header is None or column.lower() not in header:
                    raise ValueError(f"{path}: no column named {column!r}; the header is {header}")
                column = header.index(column.lower())
            indices.append(column)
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
        latitude, longitude = table[:, lat], table[:, lon]
        for name, values, low, high in (
            ("latitude", latitude, -90.0, 90.0),
            ("longitude", longitude, -180.0, 360.0),
        ):
            check_finite(values, f"{path}: {name}")
            outside = (values < low) | (values > high)
            if outside.any():
                row = int(np.flatnonzero(outside)[0])
                raise ValueError(
                    f"{path}: {name} must be in degrees in [{low:g}, {high:g}], got "
                    f"{values[row]:g} in data row {row}"
                )
        return _geodetic_to_ecef(latitude, longitude)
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


def _traverse_order(item):
    # The name breaks ties of the natural key ("1.png" and "01.png", "A.png" and "a.png"),
    # so the order never depends on the order in which the file system lists the folder.
    return _natural_key(item.name), item.name


def _check_extensions(extensions):
    if isinstance(extensions, str):
        extensions = (extensions,)
    if not hasattr(extensions, "__iter__"):
        raise TypeError(f"extensions must be a string or a sequence of strings, got {extensions!r}")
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


def load_image_folder(path, *, extensions=IMAGE_EXTENSIONS):
    """Load every image of a folder, in traverse order, as one uint8 array.

    Files are sorted by name in natural order (``2.jpg`` before ``10.jpg``), names with the
    same natural key by the name itself (``01.jpg`` before ``1.jpg``), so the order never
    depends on the file system; sub-folders and files with other extensions are skipped.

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
    if not folder.exists():
        raise FileNotFoundError(f"no such folder: {folder}")
    if not folder.is_dir():
        raise NotADirectoryError(f"{folder} is not a folder")
    wanted = _check_extensions(extensions)
    files = sorted(
        (item for item in folder.iterdir() if item.is_file() and item.suffix.lower() in wanted),
        key=_traverse_order,
    )
    if not files:
        raise ValueError(f"{folder} holds no images with extensions {', '.join(sorted(wanted))}")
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
