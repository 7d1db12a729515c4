"""What the fuzz tests of the public functions share.

Every fuzz test draws arrays of many dtypes, shapes, memory layouts and values (NaN, inf,
huge, tiny, empty) and asserts one of two outcomes: the result equals the plain reference (the
conftest oracles, or a plain loop beside the test), or the call raises a ValueError or
TypeError whose message names the offending argument. Inputs the contract accepts must give
the reference result; inputs it refuses must raise. Values are drawn so that the reference is
exact (small integers times a power of two), so that "equal" can mean equal.
"""

import numpy as np
from hypothesis import HealthCheck, event, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

# Small examples, few of them: each fuzz test runs in a second or two.
FUZZ = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])

FLOATS = (np.float16, np.float32, np.float64)
INTEGERS = (np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint16, np.uint64)
# Powers of two whose products with small integers, and sums of 21 of those, are exact (and
# whose squares stay normal) in each float type: the "huge" and "tiny" values of the draws.
EXPONENTS = {np.float16: (-6, 0, 8), np.float32: (-60, 0, 60), np.float64: (-400, 0, 400)}
SPECIAL = (np.nan, np.inf, -np.inf)


def outcome(call):
    """``(result, None)``, or ``(None, error)`` for a ValueError or TypeError."""
    try:
        return call(), None
    except (ValueError, TypeError) as error:
        return None, error


def expect(error, problems):
    """No error for an input the contract accepts; else one naming a faulty argument."""
    event("accepted: compared with the reference" if not problems else "refused")
    if not problems:
        assert error is None, f"refused an input the contract accepts: {error!r}"
        return True
    assert error is not None, f"accepted an input the contract refuses ({sorted(problems)})"
    assert any(name in str(error) for name in problems), f"{error!r} names none of {problems}"
    return False


@st.composite
def laid_out(draw, array):
    """The same values in another memory layout: C, Fortran, strided, reversed, read-only."""
    layout = draw(st.sampled_from(["C", "F", "strided", "reversed", "read-only"]))
    if layout == "F":
        return np.asfortranarray(array)
    if array.ndim == 0:
        return array.copy()
    if layout == "strided":
        return np.repeat(array, 2, axis=0)[::2]
    if layout == "reversed":
        return np.flip(np.flip(array, axis=0).copy(), axis=0)
    if layout == "read-only":
        copy = array.copy()
        copy.setflags(write=False)
        return copy
    return np.ascontiguousarray(array)


@st.composite
def exact_arrays(draw, shape, dtypes=FLOATS + INTEGERS, low=0, high=3, special=True, scaled=True):
    """Small integers times a power of two, in any dtype; maybe a NaN or inf at one cell.

    Returns ``(array, bad)``: ``bad`` is the flat index of the non-finite cell, or None.
    """
    dtype = draw(st.sampled_from(dtypes))
    if np.dtype(dtype).kind == "u":
        low = max(low, 0)
    values = draw(hnp.arrays(np.int64, shape, elements=st.integers(low, high)))
    if np.dtype(dtype).kind == "f":
        exponent = draw(st.sampled_from(EXPONENTS[dtype])) if scaled else 0
        array = np.ldexp(values.astype(dtype), exponent)
    else:
        array = values.astype(dtype)
    bad = None
    if special and array.size and np.dtype(dtype).kind == "f" and draw(st.integers(0, 4)) == 0:
        bad = draw(st.integers(0, array.size - 1))
        array.flat[bad] = draw(st.sampled_from(SPECIAL))
    return draw(laid_out(array)), bad


def mostly(good, bad, odds=4):
    """``good`` ``odds`` times as often as ``bad`` (``one_of`` would merge the copies)."""
    return st.sampled_from([good] * odds + [bad]).flatmap(lambda strategy: strategy)


def counts(minimum=1, maximum=12):
    """Frame counts: mostly valid integers, sometimes bools, floats, numpy ints, negatives."""
    good = st.one_of(st.integers(minimum, maximum), st.integers(minimum, maximum).map(np.int64))
    return mostly(good, st.sampled_from([0, -1, True, 2.0, 1.5, "3", None]))


def is_count(value, minimum=1):
    integral = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    return integral and value >= minimum


# The length grid and recall tables: the grid rules and the metrics draw them alike.

GRIDS = st.sets(st.integers(1, 25), min_size=1, max_size=5).map(sorted)
RECALLS = st.sampled_from([0.0, 0.25, 0.5, 0.75, 1.0])
TARGETS = mostly(st.sampled_from([0.25, 0.5, 0.75, 1.0]), st.sampled_from([0.0, 1.5, np.nan, True]))


def is_target(value):
    return isinstance(value, float) and 0 < value <= 1


@st.composite
def recall_tables(draw, n_lengths):
    """A recall table ``(n_chunks, n_lengths)``, sometimes of another shape, dtype or range.

    Returns ``(table, bad)``: ``bad`` says whether the contract refuses the table.
    """
    n_chunks = draw(mostly(st.integers(1, 6), st.just(0)))
    columns = draw(mostly(st.just(n_lengths), st.just(n_lengths + 1)))
    table = draw(hnp.arrays(np.float64, (n_chunks, columns), elements=RECALLS))
    kind = draw(
        mostly(
            st.sampled_from(["float64", "float32", "float16", "int"]),
            st.sampled_from(["bool", "bad value"]),
        )
    )
    bad = kind == "bool" or columns != n_lengths
    if kind == "int":
        table = np.round(table).astype(np.int32)
    elif kind == "bool":
        table = table > 0.5
    elif kind == "bad value":
        if table.size:
            table.flat[draw(st.integers(0, table.size - 1))] = draw(
                st.sampled_from([np.nan, np.inf, -0.5, 1.5])
            )
            bad = True
    else:
        table = table.astype(kind)
    return draw(laid_out(table)), bad
