"""Checks that scikit-learn's parameter constraints cannot express, with messages that name
the argument.

A parameter's type and range are constraints (:mod:`skvprseq._constraints`), checked by
``validate_params`` and ``_parameter_constraints``. What stays here is what a constraint
cannot say: the shape, dtype and finiteness of arrays, the forms of a recall table or of
per-query outcomes, the order of a grid of lengths, and the values inside a sequence or a
loaded file (each layer of ``hidden_layer_sizes``, a saved setting), which
:func:`check_value` checks against the parameters' own constraints.
"""

import numbers

import numpy as np


def check_value(value, constraint, name):
    """Return ``value``, one value inside a sequence or a loaded file, as the Python number
    that ``constraint`` (a :mod:`skvprseq._constraints` interval) takes.

    The same rule, and the same words, as a parameter's: a layer of
    ``hidden_layer_sizes`` is a :data:`~skvprseq._constraints.POSITIVE_INT` as the number of
    networks is. A value of the wrong type (a bool, a string) is a TypeError, one out of the
    range a ValueError, each naming ``name``.

    Examples
    --------
    >>> from skvprseq._constraints import POSITIVE_REAL
    >>> from skvprseq._validation import check_value
    >>> check_value(2, POSITIVE_REAL, "each velocity")
    2.0
    >>> check_value(float("inf"), POSITIVE_REAL, "each velocity")
    Traceback (most recent call last):
    ...
    ValueError: each velocity must be a finite float in the range (0.0, inf), got inf
    """
    if constraint.is_satisfied_by(value):
        return int(value) if constraint.type is numbers.Integral else float(value)
    wrong_type = isinstance(value, (bool, np.bool_)) or not isinstance(value, constraint.type)
    error = TypeError if wrong_type else ValueError
    raise error(f"{name} must be {constraint}, got {shown(value)}")


def shown(values):
    """``values`` for an error message: numpy scalars as plain numbers (``[1, 3]``, not
    ``[np.int64(1), np.int64(3)]``)."""
    try:
        return repr(np.asarray(values).tolist())
    except (TypeError, ValueError):
        return repr(values)


def check_lengths(lengths, name="lengths"):
    """Return sequence lengths as a strictly increasing int64 array of positive integers.

    :data:`skvprseq._constraints.LENGTHS` admits a sequence or one length; this checks the
    values of the sequence.
    """
    if isinstance(lengths, numbers.Integral) and not isinstance(lengths, (bool, np.bool_)):
        lengths = [lengths]
    try:
        array = np.asarray(lengths)
    except (TypeError, ValueError):
        array = np.empty(0)  # ragged: reported below
    if _holds_bools(lengths, array):
        raise TypeError(f"{name} must hold integers, not booleans, got {_as_given(lengths)}")
    if array.ndim != 1 or array.size == 0:
        raise ValueError(
            f"{name} must be a non-empty 1-D sequence of integers, got {shown(lengths)}"
        )
    # A list mixing booleans and integers becomes an integer array: True is not a length.
    if array.dtype.kind == "b" or (
        array.dtype.kind in "iuO" and any(isinstance(v, (bool, np.bool_)) for v in lengths)
    ):
        given = lengths.tolist() if isinstance(lengths, np.ndarray) else list(lengths)
        given = [v.item() if isinstance(v, np.generic) else v for v in given]
        raise TypeError(f"{name} must hold integers, not booleans, got {given!r}")
    if array.dtype.kind not in "iu":
        integral = array.dtype.kind == "f" and np.all(
            np.isfinite(array) & (array == np.round(array))
        )
        if not integral:
            raise TypeError(f"{name} must hold integers, got {shown(lengths)}")
        if np.any(np.abs(array) >= 2.0**62):  # would not convert to int64
            raise ValueError(f"{name} must be below 2**62, got {shown(lengths)}")
    array = array.astype(np.int64)
    if array[0] < 1 or np.any(np.diff(array) <= 0):
        raise ValueError(
            f"{name} must be strictly increasing positive integers, got {array.tolist()}"
        )
    return array


def _as_given(values):
    """``values`` for an error message with their entries' own types (``[True, 3]``, which
    :func:`shown` would show as numpy reads it, ``[1, 3]``)."""
    if isinstance(values, (list, tuple)):
        return repr([value.item() if isinstance(value, np.generic) else value for value in values])
    return shown(values)


def _holds_bools(values, array):
    """Whether ``values`` (as ``array``) hold a bool: ``[True, 3]`` becomes the integers
    ``[1, 3]`` in numpy, so the entries of a sequence are looked at before."""
    if array.dtype == bool:
        return True
    if array.dtype == object:
        return any(isinstance(value, (bool, np.bool_)) for value in array.ravel())
    return isinstance(values, (list, tuple)) and any(
        isinstance(value, (bool, np.bool_)) for value in values
    )


def check_saved_grid(saved, lengths, name="lengths_"):
    """The validated ``lengths`` if the ``saved`` fitted grid (as loaded) is exactly them.

    A loaded estimator's fitted grid must be the one its ``lengths`` parameter gives, as
    after ``fit``.
    """
    lengths = check_lengths(lengths)
    if not (isinstance(saved, np.ndarray) and np.array_equal(saved, lengths)):
        raise ValueError(f"{name}={shown(saved)} is not the grid of lengths {lengths.tolist()}")
    return lengths


def check_numeric_array(array, name, *, ndim=None, finite=True, dtype=None):
    """Return ``array`` as an ndarray of real numbers, without copying when it already is one.

    Memory-mapped arrays stay memory-mapped unless ``finite`` is set, which reads the array
    once (in full) to look for NaN or inf, or unless ``dtype`` asks for a conversion. A masked
    array is refused if anything is masked, and is its data otherwise.
    """
    if array is None:
        raise TypeError(f"{name} must be an array, got None")
    if hasattr(array, "toarray") or hasattr(array, "tocsr"):
        raise TypeError(f"{name} must be a dense array, got a sparse {type(array).__name__}")
    if isinstance(array, np.ma.MaskedArray):
        # np.asarray drops the mask: the masked values would be used as if they were data.
        n_masked = int(np.ma.count_masked(array))
        if n_masked:
            raise TypeError(
                f"{name} is a masked array with {n_masked} masked value"
                f"{'' if n_masked == 1 else 's'}, whose mask would be ignored: fill them "
                "(array.filled(value)) or leave out the frames that hold them"
            )
        array = array.data
    array = np.asarray(array)
    if array.dtype.kind not in "fiu":
        raise TypeError(f"{name} must hold real numbers, got an array of dtype {array.dtype}")
    if ndim is not None and array.ndim != ndim:
        raise ValueError(f"{name} must be a {ndim}-D array, got shape {array.shape}")
    if dtype is not None:
        array = np.asarray(array, dtype=dtype)
    if finite:
        check_finite(array, name)
    return array


def check_finite(array, name, *, row_offset=0):
    """Raise a ValueError naming the first row of ``array`` that holds NaN or inf."""
    if array.dtype.kind != "f":
        return
    # One sum is the fast test; it may overflow (float16, huge values), then look closer.
    with np.errstate(over="ignore", invalid="ignore"):
        if np.isfinite(array.sum()):
            return
    bad = ~np.isfinite(array)
    if bad.ndim > 1:
        bad = bad.reshape(bad.shape[0], -1).any(axis=1)
    if bad.any():
        row = row_offset + int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name} must be finite: row {row} holds NaN or inf")


def check_outcomes(outcomes, lengths, name="Y"):
    """A recall table (2-D, see :func:`check_recall_table`) or per-query outcomes (3-D).

    Per-query outcomes are a boolean array ``(n_chunks, query_size, len(lengths))``: whether
    each query of each chunk is matched correctly at each length.
    """
    array = np.asarray(outcomes) if not hasattr(outcomes, "tocsr") else outcomes
    if getattr(array, "ndim", None) != 3:
        return check_recall_table(outcomes, lengths, name=name)
    if array.dtype != bool:
        raise TypeError(
            f"{name} must be a recall table (n_chunks, n_lengths) or boolean per-query "
            f"outcomes (n_chunks, query_size, n_lengths), got a 3-D array of dtype {array.dtype}"
        )
    if array.shape[2] != len(lengths) or array.shape[1] == 0:
        raise ValueError(
            f"{name} must hold per-query outcomes of shape (n_chunks, query_size, "
            f"{len(lengths)}) whose last axis is the lengths {shown(lengths)}, got shape "
            f"{array.shape}"
        )
    return array


def check_recall_table(recall, lengths, name="Y"):
    """Return a recall table of shape ``(n_chunks, len(lengths))`` with values in [0, 1]."""
    recall = check_numeric_array(recall, name, dtype=np.float64)
    if recall.ndim != 2 or recall.shape[1] != len(lengths):
        raise ValueError(
            f"{name} must be a recall table of shape (n_chunks, {len(lengths)}) whose columns are "
            f"the lengths {shown(lengths)}, got shape {recall.shape}"
        )
    if recall.size and (recall.min() < 0 or recall.max() > 1):
        raise ValueError(f"{name} must hold recall values in [0, 1]")
    return recall


def n_samples(X, name="X"):
    """Number of entries along the first axis of an array, or of a sequence (chunk windows)."""
    shape = getattr(X, "shape", None)
    if shape is not None:
        if len(shape) == 0:
            raise TypeError(f"{name} must be an array or a sequence, got a 0-D array")
        return int(shape[0])
    if isinstance(X, (str, bytes)) or not hasattr(X, "__len__"):
        raise TypeError(f"{name} must be an array or a sequence, got {type(X).__name__}")
    return len(X)


def read_only(values, dtype=None):
    """A read-only copy of ``values``, for the fields of frozen result objects.

    A copy, so that neither the result nor the caller can change the other's array.
    """
    array = np.array(values, dtype=dtype)
    array.setflags(write=False)
    return array
