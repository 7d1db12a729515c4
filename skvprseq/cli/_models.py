"""The models of ``evaluate --save-models``: a localizer per method with a length rule, saved
for ``skvprseq localize --model``, and the command line of the one the report recommends."""

import copy
import re
import shlex
import warnings

from ..evaluation._methods import (
    ADAPTIVE,
    ADAPTIVE_CALIBRATED,
    FIXED_CALIBRATED,
    FIXED_TRAIN_LEN,
    OURS,
    OURS_CALIBRATED,
)

MODELS_FOLDER = "models"
# The methods whose rule was fitted on the calibration chunks alone: the others (No Seq, and
# the fixed lengths matched to Ours on the test part) are comparisons, not rules to deploy.
# The simplest comes first: the recommendation breaks ties by this order.
DEPLOYABLE = (
    FIXED_TRAIN_LEN,
    OURS,
    ADAPTIVE,
    FIXED_CALIBRATED,
    OURS_CALIBRATED,
    ADAPTIVE_CALIBRATED,
)


def folder_name(method):
    """The folder of a method's model: ``"Fixed (Train Len)"`` -> ``"fixed-train-len"``."""
    return re.sub(r"[^a-z0-9]+", "-", method.lower()).strip("-")


def save_models(report, reference, folder):
    """Save each deployable method of ``report`` as a localizer in ``folder/<method>/``.

    Each localizer has the settings its rule was calibrated under (the report's lengths,
    metric, velocities, ``ref_scale``, enhancement and the confidence's exclusion), and its
    save records the alignment of the sweep. Returns ``{method: folder}`` in
    :data:`DEPLOYABLE` order.
    """
    from ..online import OnlineLocalizer, save_localizer

    matching = report.matching
    alignment = matching["alignment"]
    if alignment != "trailing":
        warnings.warn(
            f"the saved models' lengths were measured with {alignment} sequences, which look "
            "at future frames; online, localize matches trailing ones, which may need longer "
            "sequences to reach the target: to deploy, calibrate with evaluate --alignment "
            "trailing",
            UserWarning,
            stacklevel=2,
        )
    settings = {
        "lengths": report.lengths,
        "metric": matching["metric"],
        "ref_scale": matching["ref_scale"],
        "enhance": matching["enhance"],
    }
    if matching.get("speed_range") is not None:
        settings["speed_range"] = tuple(matching["speed_range"])
    else:
        settings["velocities"] = matching["velocities"]
    if report.sweep.exclusion is not None:  # the confidence's, where the sweep had one
        settings["exclusion"] = report.sweep.exclusion
    saved = {}
    for method in DEPLOYABLE:
        if method in report.models:
            selector = _storable(report.models[method])
            localizer = OnlineLocalizer(reference, selector=selector, **settings)
            path = folder / folder_name(method)
            saved[method] = save_localizer(localizer, path, alignment=alignment)
    return saved


def _storable(rule):
    """``rule``, or a shallow copy without the splitter it was calibrated with.

    "Ours (calibrated)" has a :class:`BlockedKFold` as its ``cv``, which served its fit only
    (the out-of-fold offset) and which a save cannot hold: the copy has that many plain
    contiguous folds instead (what a refit of the loaded model would use, without the gap)
    and predicts as ``rule`` does, sharing its fitted state.
    """
    if getattr(rule, "cv", None) is None or isinstance(rule.cv, int):
        return rule
    rule = copy.copy(rule)
    rule.cv = rule.cv.get_n_splits()
    return rule


def localize_command(args, model, report):
    """The ``skvprseq localize`` command line that runs ``model`` on evaluate's traverses,
    with the prior of its windows: the positions (with ``--radius``) where they placed the
    windows, else a window of the chunks' reference size around each query."""
    words = ["skvprseq", "localize", "--model", model]
    for which in ("query", "reference"):
        for option in (which, f"{which}_key", f"{which}_images"):
            if getattr(args, option) is not None:
                words += [f"--{option.replace('_', '-')}", getattr(args, option)]
    if args.query_positions is not None:
        words += ["--query-positions", args.query_positions]
        words += ["--reference-positions", args.reference_positions]
    if args.resample is not None:
        words += ["--resample", f"{args.resample:g}"]
    if report.matching.get("windows") == "positions" and args.radius is not None:
        words += ["--radius", f"{args.radius:g}"]
    else:
        size = report.sweep.chunks.reference_size
        if args.query_positions is not None:
            words += ["--windows", "linear"]  # localize's default with positions is theirs
        words += ["--window", str(size)]
        if args.ref_scale != 1:
            words += ["--ref-scale", f"{args.ref_scale:g}"]
    return shlex.join(str(word) for word in words)
