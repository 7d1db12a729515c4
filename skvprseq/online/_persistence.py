"""Persistence of an online localizer's settings and length rule, without pickle: the folder of
:func:`save_length_rule`, with the settings in its manifest."""

import json
from pathlib import Path

from .._compat import StrOptions, validate_params
from .._constraints import PATH, POSITIVE_INT
from .._store import read_save, write_save
from .._validation import check_lengths, check_numeric_array, check_value
from ..engine._sequences import ALIGNMENTS
from ..model._persistence import RULE_CLASSES, check_loaded_rule
from ._localizer import OnlineLocalizer

__all__ = ["load_localizer", "save_localizer"]


_FORMAT = "skvprseq-localizer"
_MANIFEST = "localizer.json"
# The longest sequence a loaded localizer may use: its history holds that many frames.
# SeqSLAM's sequences are tens to a few hundred frames long; a manifest that asks for more
# was not written by a localizer anyone fitted.
MAX_SEQUENCE_LENGTH = 10_000


@validate_params(
    {
        "localizer": [OnlineLocalizer],
        "path": PATH,
        "overwrite": ["boolean"],
        "alignment": [StrOptions(set(ALIGNMENTS)), None],
    },
    prefer_skip_nested_validation=True,
)
def save_localizer(localizer, path, *, overwrite=False, alignment=None):
    """Save a localizer's selector and settings to a directory, without pickle.

    The directory holds ``localizer.json`` (the settings: ``length``, ``lengths``, ``metric``,
    ``exclusion``, ``velocities``, ``ref_scale``, ``enhance``, ``prior``, ``track_window``,
    the candidate search's ``candidates``, ``index`` and ``index_params`` when set, the
    number of features, and the
    selector's description), ``state.npz``
    and, for a neural modulator, its weights as safetensors: the format of
    :func:`save_length_rule`, with the same checks at load. The reference descriptors are not
    stored; give them to :func:`load_localizer`. With ``alignment``, the manifest also
    records how the selector was calibrated (``"calibration": {"alignment": ...}``), which
    ``skvprseq localize`` prints when it loads the save.

    Parameters
    ----------
    localizer : OnlineLocalizer
        With a fixed ``length``, or a selector that :func:`save_length_rule` can store (a
        :class:`SeqLengthModulator` of the paper's pipeline, a :class:`FixedSeqLength` or a
        :class:`QueryAdaptiveLength`).
    path : str or path-like
        Directory, created if needed. It must be empty, unless ``overwrite``.
    overwrite : bool, default=False
        Replace the files of an earlier save in ``path``.
    alignment : {"centered", "trailing"} or None, default=None
        The sequence alignment of the sweep the selector was calibrated on. The localizer
        always matches trailing sequences; lengths measured with centered ones (which look
        at future frames) may fall short online, and whoever deploys the save should be
        told. None records nothing.

    Returns
    -------
    path : pathlib.Path
        The directory.

    Examples
    --------
    >>> import tempfile
    >>> import numpy as np
    >>> from skvprseq import OnlineLocalizer, QueryAdaptiveLength, load_localizer, save_localizer
    >>> reference = np.random.default_rng(0).random((50, 8))
    >>> adaptive = QueryAdaptiveLength(0.05).fit(np.ones((1, 2, 11)), np.ones((1, 2, 11), bool))
    >>> localizer = OnlineLocalizer(reference, selector=adaptive, metric="euclidean")
    >>> with tempfile.TemporaryDirectory() as directory:
    ...     _ = save_localizer(localizer, directory)
    ...     load_localizer(directory, reference)
    OnlineLocalizer(n_reference=50, selector=QueryAdaptiveLength, metric='euclidean', exclusion=2)
    """
    calibration = {} if alignment is None else {"calibration": {"alignment": alignment}}
    settings = {
        "length": localizer.length,
        "lengths": localizer.lengths.tolist(),
        "metric": localizer.metric,
        "exclusion": localizer.exclusion,
        "velocities": None if localizer.speed_range else localizer.velocities.tolist(),
        "speed_range": None if localizer.speed_range is None else list(localizer.speed_range),
        "ref_scale": localizer.ref_scale,
        "enhance": localizer.enhance,
        "prior": localizer.prior,
        "track_window": localizer.track_window,
        "n_features": int(localizer.reference.shape[1]),
    }
    if localizer.candidates is not None:
        # The index itself is rebuilt from the reference on loading.
        settings.update(
            candidates=localizer.candidates,
            index=localizer.index,
            index_params=localizer.index_params or None,
        )
    return write_save(
        localizer.selector,
        path,
        classes=RULE_CLASSES,
        manifest=_MANIFEST,
        format=_FORMAT,
        key="selector",
        saver="save_localizer",
        overwrite=overwrite,
        localizer=settings,
        **calibration,
    )


@validate_params(
    {"path": PATH, "reference": ["array-like"], "device": [str]},
    prefer_skip_nested_validation=True,
)
def load_localizer(path, reference, *, device="cpu"):
    """Load a localizer saved by :func:`save_localizer`, for these reference descriptors.

    Reads the selector as :func:`load_length_rule` does (JSON, an ``.npz`` with
    ``allow_pickle=False`` and safetensors weights, only the classes it supports, every
    field checked): loading runs no code from the files.

    Parameters
    ----------
    path : str or path-like
        The directory given to :func:`save_localizer`.
    reference : array-like of shape (n_reference, n_features)
        The reference descriptors to localize against (not stored by the save), with the
        number of features of the saved localizer.
    device : str, default="cpu"
        The torch device to load a modulator's networks onto (see :func:`load_length_rule`).

    Returns
    -------
    localizer : OnlineLocalizer
        With the saved selector (fitted) and settings, and an empty history.
    """
    manifest_path = Path(path) / _MANIFEST
    selector, contents = read_save(
        path,
        classes=RULE_CLASSES,
        manifest=_MANIFEST,
        format=_FORMAT,
        saver="save_localizer",
        device=device,
    )
    if selector is not None:
        check_loaded_rule(selector, manifest_path)
    _check_calibration(contents, manifest_path)
    settings = contents.get("localizer")
    required = {"length", "lengths", "metric", "exclusion", "n_features"}
    # Saves from before the real-routes settings match straight sequences, without
    # enhancement; saves from before the localizer's own prior are given a window each step.
    # Saves without candidate steps score every candidate.
    optional = {
        "velocities": [1.0],
        "ref_scale": 1.0,
        "enhance": None,
        "prior": None,
        "track_window": 75,
        "candidates": None,
        "index": "exact",
        "index_params": None,
        "speed_range": None,
    }
    if not isinstance(settings, dict) or not required <= set(settings) <= required | set(optional):
        raise ValueError(
            f"{manifest_path}: the localizer settings must have the keys {sorted(required)}, "
            f"and may have {sorted(optional)}"
        )
    settings = {**optional, **settings}
    n_features = settings["n_features"]
    # JSON keeps the type it was written with: a count written as "64" or 64.0 was not
    # written by save_localizer, and comparing it with the reference would mislead.
    if isinstance(n_features, bool) or not isinstance(n_features, int):
        raise ValueError(
            f"{manifest_path}: the localizer setting n_features must be an integer, got "
            f"{n_features!r} ({type(n_features).__name__})"
        )
    reference = check_numeric_array(reference, "reference", ndim=2, finite=False)
    if reference.shape[1] != n_features:
        raise ValueError(
            f"reference has {reference.shape[1]} features but the localizer was saved for "
            f"{settings['n_features']}"
        )
    try:
        # The history holds the longest sequence: bound it before anything is allocated.
        longest = check_lengths(settings["lengths"])[-1]
        if settings["length"] is not None:
            longest = max(longest, check_value(settings["length"], POSITIVE_INT, "length"))
        if longest > MAX_SEQUENCE_LENGTH:
            raise ValueError(
                f"a sequence of {longest} frames is longer than a localizer's can be "
                f"({MAX_SEQUENCE_LENGTH} frames)"
            )
        return OnlineLocalizer(
            reference,
            length=settings["length"],
            selector=selector,
            lengths=settings["lengths"],
            metric=settings["metric"],
            exclusion=settings["exclusion"],
            velocities=settings["velocities"],
            ref_scale=settings["ref_scale"],
            enhance=settings["enhance"],
            prior=settings["prior"],
            track_window=settings["track_window"],
            candidates=settings["candidates"],
            index=settings["index"],
            index_params=settings["index_params"],
            speed_range=settings["speed_range"],
        )
    except (TypeError, ValueError) as error:
        raise ValueError(f"{manifest_path}: {error}") from None


def _check_calibration(contents, manifest_path):
    """The calibration alignment of a manifest, or None for saves that record none."""
    if "calibration" not in contents:
        return None
    calibration = contents["calibration"]
    if (
        not isinstance(calibration, dict)
        or set(calibration) != {"alignment"}
        or calibration["alignment"] not in ALIGNMENTS
    ):
        raise ValueError(
            f'{manifest_path}: the calibration must be {{"alignment": one of '
            f"{list(ALIGNMENTS)}}}, got {calibration!r}"
        )
    return calibration["alignment"]


def saved_alignment(path):
    """The sequence alignment a saved localizer's selector was calibrated with.

    Parameters
    ----------
    path : str or path-like
        A directory of :func:`save_localizer`, already loaded by :func:`load_localizer`
        (which checked its manifest).

    Returns
    -------
    alignment : {"centered", "trailing"} or None
        None for saves made without ``alignment``, as every save before the calibration
        was recorded: how their lengths were measured is not known.
    """
    manifest_path = Path(path) / _MANIFEST
    contents = json.loads(manifest_path.read_text(encoding="utf-8"))
    return _check_calibration(contents, manifest_path)
