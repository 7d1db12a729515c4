"""Read frame positions (metric or GPS) from text tables, and ground truth from two of them.

Every error names the file and says what was expected, in one line.
"""

import numpy as np

from .._compat import validate_params
from .._constraints import NON_NEGATIVE_INT, PATH, POSITIVE_REAL
from .._validation import check_finite, check_value
from ..engine._ground_truth import ground_truth_from_positions
from ._files import existing_file, extension
from ._tables import find_column, read_table

# WGS84 ellipsoid, for turning latitude and longitude into metric coordinates.
WGS84_A = 6378137.0
WGS84_E2 = 6.69437999014e-3


def _geodetic_to_ecef(latitude, longitude):
    """Earth-centered coordinates in metres of points on the WGS84 ellipsoid."""
    lat, lon = np.radians(latitude), np.radians(longitude)
    radius = WGS84_A / np.sqrt(1.0 - WGS84_E2 * np.sin(lat) ** 2)
    return np.column_stack(
        [
            radius * np.cos(lat) * np.cos(lon),
            radius * np.cos(lat) * np.sin(lon),
            radius * (1.0 - WGS84_E2) * np.sin(lat),
        ]
    )


@validate_params(
    {"path": PATH, "columns": ["array-like", None]},
    prefer_skip_nested_validation=True,
)
def load_positions(path, *, columns=None):
    """Load frame positions from a CSV or text file, in metres.

    The columns are found by the header (case-insensitive):

    - ``x`` and ``y``, or ``easting`` and ``northing`` (also ``utm_easting``/``utm_e``,
      ``utm_northing``/``utm_n``), in any order: returned as ``(x, y)`` =
      ``(easting, northing)``;
    - ``lat``/``latitude`` and ``lon``/``lng``/``long``/``longitude``, in degrees: returned as
      Earth-centered (ECEF, WGS84) coordinates ``(X, Y, Z)`` in metres, whose Euclidean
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
    path = existing_file(path)
    extension(path, (".csv", ".txt"), "positions")
    header, table = read_table(path)
    positions = _positions(path, header, table, columns)
    check_finite(positions, f"{path}: positions")
    return positions


def _check_columns(columns):
    if isinstance(columns, (str, bytes)) or not hasattr(columns, "__len__") or len(columns) != 2:
        raise ValueError(f"columns must be a pair (x column, y column), got {columns!r}")
    return [
        column if isinstance(column, str) else check_value(column, NON_NEGATIVE_INT, "columns")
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
    x = find_column(header, ("x", "easting", "utm_easting", "utm_e", "east"))
    y = find_column(header, ("y", "northing", "utm_northing", "utm_n", "north"))
    if x is not None and y is not None:
        return table[:, [x, y]]
    lat = find_column(header, ("lat", "latitude"))
    lon = find_column(header, ("lon", "lng", "long", "longitude"))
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


@validate_params(
    {"query_csv": PATH, "reference_csv": PATH, "radius": [POSITIVE_REAL]},
    prefer_skip_nested_validation=True,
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
