"""What every display does: draw on given axes or on one new figure of its own, take a name for
its title, leave its inputs alone, and say how to install matplotlib when it is missing."""

import re
import sys

import numpy as np
import pytest

plt = pytest.importorskip("matplotlib.pyplot")

from skvprseq.plotting import (  # noqa: E402
    AMIScoresDisplay,
    LengthProfileDisplay,
    OperatingCurveDisplay,
    RecallSweepDisplay,
    RequiredLengthDisplay,
)
from skvprseq.plotting._base import Display  # noqa: E402

DISPLAYS = ["sweep", "required", "ami", "curve", "profile"]


@pytest.fixture
def draw(sweep, report_stand_in):
    """``draw[name](**kwargs)``: each display drawn from data (the report ones from a report)."""
    report = report_stand_in()
    return {
        "sweep": lambda **kwargs: RecallSweepDisplay.from_sweep(sweep, target_recall=0.5, **kwargs),
        "required": lambda **kwargs: RequiredLengthDisplay.from_sweep(
            sweep, target_recall=0.5, **kwargs
        ),
        "ami": lambda **kwargs: AMIScoresDisplay.from_predictions(
            [0.3, 0.1, 0.2], alpha=0.15, **kwargs
        ),
        "curve": lambda **kwargs: OperatingCurveDisplay.from_report(report, **kwargs),
        "profile": lambda **kwargs: LengthProfileDisplay.from_report(report, **kwargs),
    }


@pytest.mark.parametrize("name", DISPLAYS)
def test_each_display_draws_on_the_given_axes_or_one_new_figure(draw, name, tmp_path):
    display = draw[name]()
    assert isinstance(display, Display)
    assert plt.get_fignums() == [display.figure_.number]
    assert display.ax_.figure is display.figure_
    path = tmp_path / f"{name}.png"
    display.figure_.savefig(path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    plt.close("all")

    figure, (left, right) = plt.subplots(1, 2)
    display = draw[name](ax=right)
    assert display.ax_ is right and display.figure_ is figure
    assert plt.get_fignums() == [figure.number]
    assert not left.has_data()
    # plot() draws again on other axes and returns the display.
    _, other = plt.subplots()
    assert display.plot(ax=other) is display and display.ax_ is other


@pytest.mark.parametrize("name", DISPLAYS)
def test_each_display_is_titled_with_its_name(draw, name):
    display = draw[name](name="Nordland summer -> winter")
    assert display.name == "Nordland summer -> winter"
    assert display.ax_.get_title() == "Nordland summer -> winter"
    _, other = plt.subplots()
    assert display.plot(ax=other).ax_.get_title() == "Nordland summer -> winter"
    # No name, no title (the stand-in report has no name either).
    unnamed = draw[name]()
    assert unnamed.name is None and unnamed.ax_.get_title() == ""


@pytest.mark.parametrize("display", [OperatingCurveDisplay, LengthProfileDisplay])
def test_from_report_names_the_display_after_the_report(real_report, display):
    assert real_report.name == "stand-in pair"
    drawn = display.from_report(real_report)
    assert drawn.name == "stand-in pair" and drawn.ax_.get_title() == "stand-in pair"
    renamed = display.from_report(real_report, name="corridor")
    assert renamed.name == "corridor" and renamed.ax_.get_title() == "corridor"


def test_display_base_holds_the_name_and_the_axes_drawn_on():
    assert Display.name is None
    display = Display()
    display.name = "corridor"
    _, ax = plt.subplots()
    assert display._axes(ax) is ax
    assert display._finish(ax) is display
    assert (display.ax_, display.figure_) == (ax, ax.figure)
    assert ax.get_title() == "corridor"
    new = Display()._axes(None)
    assert plt.get_fignums() == [ax.figure.number, new.figure.number]


@pytest.mark.parametrize("name", DISPLAYS)
def test_each_display_says_how_to_install_matplotlib(draw, name, monkeypatch):
    for module in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.setitem(sys.modules, module, None)
    with pytest.raises(ImportError, match=r'pip install "skvprseq\[plot\]"'):
        draw[name]()


def test_inputs_are_not_modified(paper_lengths, recall):
    before = recall.copy()
    RecallSweepDisplay.from_predictions(recall, paper_lengths, target_recall=0.5)
    predicted = np.array([3, 5, 5])
    LengthProfileDisplay.from_predictions(predicted, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(recall, before)
    np.testing.assert_array_equal(predicted, [3, 5, 5])


# A wrong object is named, with the parameter and what it should be (scikit-learn's validator,
# as for every function of the package), not an AttributeError.


def wrong(parameter, method, expected):
    return f"The '{parameter}' parameter of {method} must be {expected}"


WRONG_OBJECTS = [
    (
        lambda: RecallSweepDisplay.from_sweep("x"),
        wrong("sweep", "RecallSweepDisplay.from_sweep", "a SweepResult"),
    ),
    (
        lambda: RequiredLengthDisplay.from_sweep("x", target_recall=0.5),
        wrong("sweep", "RequiredLengthDisplay.from_sweep", "a SweepResult"),
    ),
    (
        lambda: OperatingCurveDisplay.from_report("x"),
        wrong("report", "OperatingCurveDisplay.from_report", "a ProtocolReport"),
    ),
    (
        lambda: LengthProfileDisplay.from_report("x"),
        wrong("report", "LengthProfileDisplay.from_report", "a ProtocolReport"),
    ),
    (
        lambda: LengthProfileDisplay.from_estimator("x", None, None),
        wrong(
            "modulator",
            "LengthProfileDisplay.from_estimator",
            "a fitted SeqLengthModulator, FixedSeqLength or QueryAdaptiveLength",
        ),
    ),
    (
        lambda: AMIScoresDisplay.from_estimator("x"),
        "estimator must be a fitted AMIFeatureSelector",
    ),
    (
        lambda: RecallSweepDisplay.from_predictions("x", [1, 3]),
        wrong("recall", "RecallSweepDisplay.from_predictions", "an array-like"),
    ),
    (
        lambda: RequiredLengthDisplay.from_predictions("x"),
        wrong("required_lengths", "RequiredLengthDisplay.from_predictions", "an array-like"),
    ),
    (
        lambda: AMIScoresDisplay.from_predictions("x", alpha=0.1),
        wrong("scores", "AMIScoresDisplay.from_predictions", "an array-like"),
    ),
    (
        lambda: OperatingCurveDisplay.from_predictions("x", [1.0], ours=(1, 2)),
        wrong("lengths", "OperatingCurveDisplay.from_predictions", "an array-like"),
    ),
    (
        lambda: LengthProfileDisplay.from_predictions("x", [[0.5]], lengths=[1], target_recall=0.5),
        wrong("predicted_lengths", "LengthProfileDisplay.from_predictions", "an array-like"),
    ),
    # The values of an array are still checked inside, after the constraint.
    (
        lambda: RecallSweepDisplay.from_predictions(["a", "b"], [1, 3]),
        "recall must hold real numbers",
    ),
]


@pytest.mark.parametrize("construct, message", WRONG_OBJECTS)
def test_every_from_constructor_names_what_it_expected(construct, message):
    with pytest.raises((TypeError, ValueError), match=re.escape(message)):
        construct()


def _display_methods():
    import inspect

    import skvprseq.plotting

    for name in sorted(skvprseq.plotting.__all__):
        display = getattr(skvprseq.plotting, name)
        if inspect.isclass(display) and issubclass(display, Display):
            for method in sorted(vars(display)):
                if method == "plot" or method.startswith("from_"):
                    yield pytest.param(getattr(display, method), id=f"{name}.{method}")


DISPLAY_METHODS = list(_display_methods())


def test_every_display_is_found():
    assert len(DISPLAY_METHODS) >= 21


@pytest.mark.parametrize("method", DISPLAY_METHODS)
def test_every_display_method_declares_a_constraint_for_each_parameter(method):
    # The Displays' parameters are checked by scikit-learn's validator, as the functions' are:
    # each named parameter has a constraint (the style keywords go on to matplotlib).
    import inspect

    constraints = getattr(method, "_skl_parameter_constraints", None)
    assert constraints is not None, "not decorated with validated(...)"
    named = [
        parameter.name
        for parameter in inspect.signature(method).parameters.values()
        if parameter.kind not in (parameter.VAR_KEYWORD, parameter.VAR_POSITIONAL)
        and parameter.name not in ("self", "cls")
    ]
    assert sorted(constraints) == sorted(named)
