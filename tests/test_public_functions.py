"""Every public function validates its parameters with scikit-learn's ``validate_params``.

In the style of imbalanced-learn's ``test_public_functions.py`` (and scikit-learn's
``_check_function_param_validation``): each function of ``skvprseq.__all__`` and
``skvprseq.datasets.__all__`` declares a constraint for each of its parameters, and each
parameter refuses a value of no valid type and the invalid values its constraints generate,
with an error that names the function and the parameter.
"""

import inspect
from numbers import Integral

import numpy as np
import pytest

import skvprseq
import skvprseq.datasets
from skvprseq import OnlineLocalizer, make_chunks
from skvprseq._compat import (
    InvalidParameterError,
    generate_invalid_param_val,
    generate_valid_param,
    make_constraint,
)
from skvprseq._constraints import StrictInterval

# Public functions that still check their parameters by hand (none left): a new one goes
# here until it is converted to validate_params.
PENDING = set()

# Valid values of the required parameters whose constraints scikit-learn cannot generate a
# value for (a class it cannot build without arguments). Validation fails before the body
# runs, so these need to pass the constraints only, not to make sense together.
VALID_VALUES = {
    "chunks": make_chunks(10, size=5),
    "localizer": OnlineLocalizer(np.ones((5, 2)), length=1),
    "cv_results": {},
    "sweep": skvprseq.SweepResult(np.zeros((2, 1)), [1], make_chunks(10, size=5)),
    # An instance without fields: the constraint checks the type only.
    "report": object.__new__(skvprseq.ProtocolReport),
}


def _public_functions():
    for module in (skvprseq, skvprseq.datasets):
        for name in sorted(module.__all__):
            if inspect.isfunction(getattr(module, name)):
                yield name, getattr(module, name)


PUBLIC_FUNCTIONS = list(_public_functions())


VALIDATED = [
    pytest.param(function, id=name) for name, function in PUBLIC_FUNCTIONS if name not in PENDING
]


def _parameters(function):
    return [
        parameter
        for parameter in inspect.signature(function).parameters.values()
        if parameter.kind not in (parameter.VAR_POSITIONAL, parameter.VAR_KEYWORD)
    ]


def _valid_required(function):
    constraints = function._skl_parameter_constraints
    values = {}
    for parameter in _parameters(function):
        if parameter.default is not parameter.empty:
            continue
        name = parameter.name
        if name in VALID_VALUES:
            values[name] = VALID_VALUES[name]
        elif constraints[name] == "no_validation":
            values[name] = 1
        else:
            values[name] = generate_valid_param(make_constraint(constraints[name][0]))
    return values


def _invalid_values(constraints):
    """The values that break every one of ``constraints``: the ones scikit-learn generates
    from each constraint, and the bools and infinities this package's intervals refuse."""
    candidates = []
    for constraint in constraints:
        try:
            candidates.append(generate_invalid_param_val(constraint))
        except NotImplementedError:
            pass
        if isinstance(constraint, StrictInterval):
            candidates.append(True if constraint.type is Integral else np.inf)
    # A value one constraint generates may satisfy another (a None for an optional int):
    # it is no invalid value of the parameter.
    return [
        value
        for value in candidates
        if not any(constraint.is_satisfied_by(value) for constraint in constraints)
    ]


def test_pending_functions_are_public_and_not_validated():
    public = dict(PUBLIC_FUNCTIONS)
    assert PENDING <= public.keys()
    converted = {name for name in PENDING if hasattr(public[name], "_skl_parameter_constraints")}
    assert not converted, f"validated now, remove them from PENDING: {sorted(converted)}"


@pytest.mark.parametrize("function", VALIDATED)
def test_every_parameter_has_a_constraint(function):
    constraints = getattr(function, "_skl_parameter_constraints", None)
    assert constraints is not None, f"{function.__name__} is not decorated with validate_params"
    assert set(constraints) == {parameter.name for parameter in _parameters(function)}


@pytest.mark.parametrize("function", VALIDATED)
def test_invalid_parameters_are_refused_naming_function_and_parameter(function):
    constraints = function._skl_parameter_constraints
    valid_required = _valid_required(function)
    bad_type = type("BadType", (), {})()
    for name, parameter_constraints in constraints.items():
        if parameter_constraints == "no_validation":
            continue
        match = rf"The '{name}' parameter of {function.__qualname__} must be .* Got .* instead\."
        with pytest.raises(InvalidParameterError, match=match):
            function(**{**valid_required, name: bad_type})
        for value in _invalid_values([make_constraint(c) for c in parameter_constraints]):
            with pytest.raises(InvalidParameterError, match=match):
                function(**{**valid_required, name: value})


def test_the_error_is_a_value_and_a_type_error_with_scikit_learns_message():
    message = (
        r"^The 'n_query' parameter of make_chunks must be an int in the range \[1, inf\)\. "
        r"Got 0 instead\.$"
    )
    for error in (ValueError, TypeError):
        with pytest.raises(error, match=message):
            make_chunks(0)


def _spelled(where):
    """Call ``where`` with the British spelling of "centered"; the message it raises."""
    descriptors = np.random.default_rng(0).random((12, 4), dtype=np.float32)
    sweep = skvprseq.sequence_sweep(
        descriptors,
        descriptors,
        np.eye(12, dtype=bool),
        make_chunks(12, size=6, step=3),
        lengths=[1, 3],
        per_query=True,
    )
    calls = {
        "vpr_metrics": lambda: skvprseq.vpr_metrics(sweep, queries="centred"),
        "sequence_sweep": lambda: skvprseq.sequence_sweep(
            np.ones((12, 4)),
            np.ones((12, 4)),
            np.eye(12, dtype=bool),
            make_chunks(12, size=6),
            alignment="centred",
        ),
        "save_localizer": lambda: skvprseq.save_localizer(
            OnlineLocalizer(np.ones((5, 2)), length=1), "unused", alignment="centred"
        ),
        "LengthPrecisionRecallDisplay.from_sweep": lambda: pytest.importorskip(
            "skvprseq.plotting"
        ).LengthPrecisionRecallDisplay.from_sweep(sweep, queries="centred"),
    }
    with pytest.raises(InvalidParameterError) as error:
        calls[where]()
    return str(error.value)


@pytest.mark.parametrize(
    "where",
    ["vpr_metrics", "sequence_sweep", "save_localizer", "LengthPrecisionRecallDisplay.from_sweep"],
)
def test_one_spelling_centered_is_scikit_learns_and_centred_is_refused_naming_it(where):
    message = _spelled(where)
    assert f"parameter of {where} must be a str among" in message
    assert "'centered'" in message and message.endswith("Got 'centred' instead.")
