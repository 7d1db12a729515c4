"""The one module that imports scikit-learn's private helpers.

scikit-learn does not document these as public API. They exist with these names and
signatures in every version the package supports (CI tests the oldest one, see
``.ci/run``); if one moves, this is the only place to adapt.
"""

from sklearn.base import _fit_context
from sklearn.utils._param_validation import (
    HasMethods,
    Interval,
    InvalidParameterError,
    StrOptions,
    generate_invalid_param_val,
    generate_valid_param,
    make_constraint,
    validate_parameter_constraints,
    validate_params,
)
from sklearn.utils._plotting import _validate_style_kwargs

__all__ = [
    "HasMethods",
    "Interval",
    "InvalidParameterError",
    "StrOptions",
    "_fit_context",
    "_validate_style_kwargs",
    "generate_invalid_param_val",
    "generate_valid_param",
    "make_constraint",
    "validate_parameter_constraints",
    "validate_params",
]
