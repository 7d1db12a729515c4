"""Read numeric text tables, and ground truth from table or array files.

Every error names the file and says what was expected, in one line.
"""

import csv

import numpy as np
from scipy.sparse import issparse

from .._compat import validate_params
from .._constraints import PATH, POSITIVE_INT
from ..engine._ground_truth import as_ground_truth
from ._arrays import read_array
from ._files import existing_file, extension

GROUND_TRUTH_EXTENSIONS = (".npy", ".npz", ".mat", ".csv", ".txt")


def _sniff_delimiter(line):
    return "," if "," in line else (";" if ";" in line else None)


def read_table(path):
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


def find_column(header, candidates):
    """The index of the first column of ``header`` named one of ``candidates``, or None."""
    for index, name in enumerate(header):
        if name in candidates:
            return index
    return None


# Header names of the columns of (query, reference) pairs, lower case.
QUERY_COLUMNS = ("query", "q", "query_index", "query_id", "query_idx")
REFERENCE_COLUMNS = (
    "reference",
    "ref",
    "r",
    "reference_index",
    "reference_id",
    "reference_idx",
    "database",
    "db",
)


def _table_by_header(path, header, table, n_query, n_reference):
    """The ``(query, reference)`` columns a header names, in that order; or the table itself,
    when it is a matrix whose header labels its ``n_reference`` columns."""
    query, reference = find_column(header, QUERY_COLUMNS), find_column(header, REFERENCE_COLUMNS)
    if query is not None and reference is not None:
        return table[:, [query, reference]]
    if table.shape == (n_query, n_reference):
        return table
    raise ValueError(
        f"{path}: the header {header} names no query and reference columns; name them "
        "query and reference (in either order), or remove the header line"
    )


def _ground_truth_array(array, n_query, n_reference):
    """Tell a dense 0/1 matrix from ``(query, reference)`` pairs among numeric arrays."""
    if array.dtype == bool or array.dtype == object or array.ndim != 2:
        return array
    if array.shape == (n_query, n_reference) and np.isin(array, (0, 1)).all():
        return array.astype(bool)
    return array


@validate_params(
    {
        "path": PATH,
        "n_query": [POSITIVE_INT],
        "n_reference": [POSITIVE_INT],
        "allow_pickle": ["boolean"],
        "key": [str, None],
    },
    prefer_skip_nested_validation=True,
)
def load_ground_truth(path, n_query, n_reference, *, allow_pickle=False, key=None):
    """Load ground truth from a file as a boolean ``(n_query, n_reference)`` sparse matrix.

    Accepted contents (the ground-truth forms of the Definitions page of the user guide), in
    ``.npy``, ``.npz``, ``.mat`` (``key`` selects the array in the last two), ``.csv`` or
    ``.txt`` files:

    - a dense matrix of shape ``(n_query, n_reference)``, boolean or 0/1 numbers
      (MATLAB logical matrices load as 0/1);
    - ``(query, reference)`` index pairs, an integer array of shape ``(n_pairs, 2)``;
      indices are 0-based;
    - the pickled ``(n_query, 2)`` object array ``[query, list_of_references]`` of VPR-Bench
      and the paper's notebooks, or an object array of per-query reference lists, which
      need ``allow_pickle=True``.

    Text files may have a header line and ``#`` comments; columns are separated by commas,
    semicolons or whitespace. A header names the columns of pairs, case-insensitive:
    ``query`` (or ``q``, ``query_index``, ``query_id``) and ``reference`` (or ``ref``, ``r``,
    ``reference_index``, ``database``, ``db``), in any order; other columns are ignored. A
    header that names neither is refused, unless the table is a matrix. A 0/1 table whose
    shape is ``(n_query, n_reference)`` is read as a matrix, any other two-column table as
    pairs. A sparse matrix of a ``.mat`` file is a matrix.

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
    n_query, n_reference = int(n_query), int(n_reference)
    path = existing_file(path)
    suffix = extension(path, GROUND_TRUTH_EXTENSIONS, "ground truth")
    if suffix in (".csv", ".txt"):
        if key is not None:
            raise ValueError(f"{path}: key= selects an array in .npz or .mat files, not text")
        header, array = read_table(path)
        if header is not None:
            array = _table_by_header(path, header, array, n_query, n_reference)
    else:
        array = read_array(
            path, suffix, key=key, allow_pickle=allow_pickle, mmap=False, sparse=True
        )
    # A 1-D object array is per-query reference lists, whatever their lengths: as_ground_truth
    # takes it as such, never as pairs or matrix rows.
    if not issparse(array) and not (array.dtype == object and array.ndim == 1):
        array = _ground_truth_array(np.asarray(array), n_query, n_reference)
    try:
        return as_ground_truth(array, n_query, n_reference)
    except (TypeError, ValueError) as error:
        raise type(error)(f"{path}: {error}") from error
