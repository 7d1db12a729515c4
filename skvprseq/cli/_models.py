"""The models of ``evaluate --save-models``: a localizer per method with a length rule, saved
for ``skvprseq localize --model``, and the command line of the one the report recommends."""

import copy
import math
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
from ._errors import CommandError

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


def longest_savable(n_reference, velocities, ref_scale):
    """The longest sequence an :class:`OnlineLocalizer` takes on a reference of
    ``n_reference`` frames: the oldest frame of a longer one, at the smallest slope
    ``ref_scale x min(velocities)``, lies behind the reference for every candidate."""
    slope = ref_scale * min(velocities)
    return math.floor((n_reference - 0.5) / slope) + 1


def check_savable(args, n_reference):
    """Refuse, before the protocol runs, ``--lengths`` the saved localizers would refuse at
    the save, after the whole protocol: each setting ``--velocities`` may choose must hold
    the longest length."""
    from ..engine._speed_range import speed_range_velocities
    from ..evaluation._matching import AUTO, candidates

    velocities = args.velocities or AUTO  # the protocol's commands choose unless told
    longest = max(args.lengths)
    for option, speed_range, _ in candidates(velocities, None, args.speed_range):
        if speed_range is not None:
            # The velocities of every length of the grid, as the localizer's plan holds them.
            option = [
                v for length in args.lengths for v in speed_range_velocities(length, speed_range)
            ]
        limit = longest_savable(n_reference, option, args.ref_scale)
        if longest > limit:
            chosen = ", of the straight sequences --velocities auto may choose" * (
                velocities == AUTO
            )
            slope = args.ref_scale * min(option)
            raise CommandError(
                f"--save-models: the saved localizers would match sequences of up to "
                f"{longest} frames (--lengths), longer than the {limit} a reference of "
                f"{n_reference} frames holds at a slope of {slope:g} reference frame per "
                f"query frame (--ref-scale x the slowest velocity{chosen}): give --lengths "
                f"up to {limit}, or leave out --save-models"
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
    """The ``skvprseq localize`` command line that runs ``model`` on evaluate's test part, with
    a prior a robot has, and a note (or None) on how it differs from the calibration's.

    The prior is the calibration's: the positions (``--prior-radius`` half the windows'
    reference frames, in the positions' spacing, so that the windows hold as many frames as
    the calibrated ones), the robot's own track or a global search, or, for windows from the
    frame rates, a window of the chunks' reference size around each index-aligned frame. A
    calibration inside ground-truth windows, which a robot does not have, is deployed with its
    own track. The ground truth of the evaluation comes along, for Recall@1."""
    words = ["skvprseq", "localize", "--model", model]
    for which in ("query", "reference"):
        for option in (which, f"{which}_key", f"{which}_images"):
            if getattr(args, option) is not None:
                words += [f"--{option.replace('_', '-')}", getattr(args, option)]
    # The images described as the model was calibrated on, and from the same cache.
    if getattr(args, "descriptor", None) is not None:
        words += ["--descriptor", args.descriptor.label]
    if getattr(args, "cache", None) is not None:
        words += ["--cache", args.cache]
    if args.query_positions is not None:
        words += ["--query-positions", args.query_positions]
        words += ["--reference-positions", args.reference_positions]
    if args.resample is not None:
        words += ["--resample", f"{args.resample:g}"]
    kind = report.matching.get("windows", "linear")
    size = report.sweep.chunks.reference_size
    note = None
    if kind == "positions":
        words += ["--prior-radius", f"{_prior_radius(args, size):.6g}"]
    elif kind == "global":
        words += ["--windows", "global"]
    elif kind in ("tracked", "ground-truth"):
        words += ["--windows", "tracked", "--window", str(size)]
        if kind == "ground-truth":
            note = (
                "the rules were calibrated in windows centered on the ground truth, which a "
                "robot does not have: it localizes with its own track (--windows tracked), "
                "whose windows follow the route less closely (it searches the whole reference "
                "until it finds itself, and when it is lost), so its Recall@1 may fall short "
                "of the calibration's; evaluate --windows tracked calibrates inside them"
            )
    else:
        if args.query_positions is not None:
            words += ["--windows", "linear"]  # localize's default with positions is theirs
        words += ["--window", str(size)]
    if args.ref_scale != 1:
        words += ["--ref-scale", f"{args.ref_scale:g}"]
    if args.ground_truth is not None:
        words += ["--ground-truth", args.ground_truth]
        if args.ground_truth_key is not None:
            words += ["--ground-truth-key", args.ground_truth_key]
        if args.allow_pickle:
            words.append("--allow-pickle")
    elif args.tolerance is not None:
        words += ["--tolerance", str(args.tolerance)]
    elif args.radius is not None:
        # The ground truth's radius: the prior has its own (or is not the positions').
        words += ["--radius", f"{args.radius:g}"]
    from ..evaluation._report import test_frames

    start, stop = test_frames(report)
    words += ["--query-frames", f"{start}:{stop}"]
    return shlex.join(str(word) for word in words), note


def _prior_radius(args, size):
    """The radius whose position windows hold about ``size`` reference frames: half of them,
    in the median spacing of the (resampled) reference positions."""
    import numpy as np

    from ..datasets import load_positions
    from ..engine import resample_by_distance

    xy = load_positions(args.reference_positions)
    if args.resample is not None:
        xy = xy[resample_by_distance(xy, args.resample)]
    spacing = float(np.median(np.linalg.norm(np.diff(xy, axis=0), axis=1)))
    return max(spacing, 1e-12) * size / 2
