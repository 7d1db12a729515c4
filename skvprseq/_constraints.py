"""The rules of the public parameters, each written once, as scikit-learn constraints.

Public functions declare them with ``@validate_params({...},
prefer_skip_nested_validation=True)`` and estimators in ``_parameter_constraints``; both
raise scikit-learn's ``InvalidParameterError`` (a ``ValueError`` and a ``TypeError``),
which names the function or estimator, the parameter, the rule and the value::

    The 'n_query' parameter of make_chunks must be an int in the range [1, inf). Got 0 instead.

The classes that are not estimators declare them too: :class:`Chunks`, :class:`BlockedKFold`
and :class:`OnlineLocalizer` in a ``_parameter_constraints`` dict checked by scikit-learn's
``validate_parameter_constraints``, the Displays' ``from_*`` and ``plot`` methods with
``validate_params``; the command line builds its number types from them
(``skvprseq.cli._options``), and the values inside a sequence or a file are checked against
them by :func:`skvprseq._validation.check_value`. So each range is written once.

Checks that a constraint cannot express (shapes, dtypes, finiteness of arrays, the forms of
a ground truth, the order of a grid of lengths, a parameter that depends on another) stay in
:mod:`skvprseq._validation` and in the functions themselves.

Never wrap one of these shared objects in scikit-learn's ``Hidden``: ``make_constraint``
marks the wrapped object itself hidden, so it would vanish from every message that uses it.
"""

import math
import os
from numbers import Integral, Real

import numpy as np

from ._compat import HasMethods, Interval

__all__ = [
    "CONFIDENCE_LEVEL",
    "FRACTION",
    "HOLDOUT_FRACTION",
    "LENGTHS",
    "NON_NEGATIVE_INT",
    "NON_NEGATIVE_REAL",
    "N_JOBS",
    "PATH",
    "POSITIVE_INT",
    "POSITIVE_REAL",
    "TARGET_RECALL",
    "HasAttributes",
    "StrictInterval",
]


class StrictInterval(Interval):
    """scikit-learn's ``Interval``, refusing the two values it lets through that this package
    never means.

    - A bool where an int is asked for: ``True`` is an ``Integral``, so
      ``Interval(Integral, 1, None, closed="left")`` takes it for 1
      (``FixedSeqLength(length=True)`` would be a length-1 baseline).
    - An infinite real: an unbounded side takes ``inf`` (``Interval(Real, 0, None,
      closed="neither")`` takes a radius of ``inf``). Every real here must be finite; NaN
      is refused by ``Interval`` already. Its description says so: "a finite float in the
      range (0.0, inf)", so that "Got inf instead." does not read as a contradiction.

    Being an ``Interval``, it is accepted wherever scikit-learn takes constraints, and
    scikit-learn's ``generate_invalid_param_val`` and ``generate_valid_param`` (the tests of
    the public functions) treat it as the interval it is.

    Examples
    --------
    >>> from numbers import Integral, Real
    >>> from skvprseq._constraints import StrictInterval
    >>> count = StrictInterval(Integral, 1, None, closed="left")
    >>> count.is_satisfied_by(3), count.is_satisfied_by(True), str(count)
    (True, False, 'an int in the range [1, inf)')
    >>> radius = StrictInterval(Real, 0, None, closed="neither")
    >>> radius.is_satisfied_by(float("inf")), str(radius)
    (False, 'a finite float in the range (0.0, inf)')
    """

    def is_satisfied_by(self, val):
        if isinstance(val, (bool, np.bool_)) or not super().is_satisfied_by(val):
            return False
        # Integers are finite; math.isfinite would overflow on a huge Python int.
        return isinstance(val, Integral) or math.isfinite(val)

    def __str__(self):
        text = super().__str__()
        if self.type is not Integral and (self.left is None or self.right is None):
            return text.replace("a float", "a finite float", 1)
        return text


class HasAttributes(HasMethods):
    """An object with these attributes, described as what it stands for.

    The Displays' ``from_*`` constructors read a result (a sweep, a report) by its
    attributes, so that stand-ins work; anything else is refused before it fails with an
    AttributeError that names neither the parameter nor what it should be. A
    ``HasMethods``, so that scikit-learn's validator and test helpers take it.

    Examples
    --------
    >>> from skvprseq._constraints import HasAttributes
    >>> sweep = HasAttributes("a SweepResult", ["recall", "lengths"])
    >>> sweep.is_satisfied_by("x"), str(sweep)
    (False, 'a SweepResult (an object with recall and lengths)')
    """

    def __init__(self, name, attributes):
        super().__init__(list(attributes))
        self.name = name

    def is_satisfied_by(self, val):
        return all(hasattr(val, attribute) for attribute in self.methods)

    def __str__(self):
        *first, last = self.methods
        listed = f"{', '.join(first)} and {last}" if first else last
        return f"{self.name} (an object with {listed})"


# Counts: frames, windows, layers, seeds.
POSITIVE_INT = StrictInterval(Integral, 1, None, closed="left")
NON_NEGATIVE_INT = StrictInterval(Integral, 0, None, closed="left")
# Distances, scales, slopes of the loss.
POSITIVE_REAL = StrictInterval(Real, 0, None, closed="neither")
NON_NEGATIVE_REAL = StrictInterval(Real, 0, None, closed="left")
# (0, 1]: a positive share of a whole. A target Recall@1 is the share of a window's queries
# matched correctly; a coverage the share of windows that reach it.
FRACTION = StrictInterval(Real, 0, 1, closed="right")
TARGET_RECALL = FRACTION
# (0, 1): the level of a confidence bound.
CONFIDENCE_LEVEL = StrictInterval(Real, 0, 1, closed="neither")
# [0, 1): the share of rows held out, which may be none and must leave some.
HOLDOUT_FRACTION = StrictInterval(Real, 0, 1, closed="left")
# The grid of sequence lengths, a whole parameter's constraints: a sequence (whose values
# :func:`skvprseq._validation.check_lengths` checks: 1-D, integers, positive, strictly
# increasing) or one length. Spread it to add more: ``[*LENGTHS, None]``.
LENGTHS = ("array-like", POSITIVE_INT)
# A file or folder.
PATH = (str, os.PathLike)
# joblib's number of workers: a positive count, or -1 for every core, -2 for all but one, ...
N_JOBS = (StrictInterval(Integral, None, -1, closed="right"), POSITIVE_INT, None)
