"""Save and load the length rules (:class:`SeqLengthModulator`, :class:`FixedSeqLength`,
:class:`QueryAdaptiveLength`) without pickle: JSON, ``.npz`` arrays and safetensors weights.

The folder is written and read by the store (:mod:`skvprseq._store`); this module says which
classes a length rule's save may hold (:data:`RULE_CLASSES`: the rules and the parts of the
paper's pipeline) and checks that what a save holds is a length rule.
"""

from pathlib import Path

from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from .._compat import validate_params
from .._constraints import PATH
from .._store import Classes, read_save, write_save
from ._adaptive import QueryAdaptiveLength
from ._ami import AMIFeatureSelector
from ._modulation import FixedSeqLength, SeqLengthModulator
from ._variation import AppearanceVariation

__all__ = ["load_length_rule", "save_length_rule"]

_FORMAT = "skvprseq-modulator"
_MANIFEST = "modulator.json"
LENGTH_RULES = (SeqLengthModulator, FixedSeqLength, QueryAdaptiveLength)


def _neural_regressor():
    # torch loads only when a save names a regressor.
    from ._neural import SeqLengthRegressor

    return SeqLengthRegressor


# Only these classes are ever instantiated by a load: a manifest cannot make it run anything
# else.
RULE_CLASSES = Classes(
    (AMIFeatureSelector, AppearanceVariation, Pipeline, StandardScaler, *LENGTH_RULES),
    lazy={"SeqLengthRegressor": _neural_regressor},
)


@validate_params(
    {"rule": list(LENGTH_RULES), "path": PATH, "overwrite": ["boolean"]},
    prefer_skip_nested_validation=True,
)
def save_length_rule(rule, path, *, overwrite=False):
    """Save a fitted length rule to a directory, without pickle.

    A length rule chooses the sequence length: :class:`SeqLengthModulator` (the paper's
    method, per window), :class:`FixedSeqLength` (one length) or
    :class:`QueryAdaptiveLength` (per query). The directory receives ``modulator.json``
    (the classes, their parameters and fitted scalars, such as the target standardization
    of the regressor, and the list of the save's files), ``state.npz`` (fitted arrays: the
    AMI scores that define the selected features, the scaler's mean and scale, the grid, a
    threshold's calibration) and, for every :class:`SeqLengthRegressor`, the weights of each
    of its networks as safetensors (through skorch's ``save_params(use_safetensors=True)``)
    and their training histories as JSON. None of these files can run code when loaded,
    unlike a pickle.

    Supported: the three rules, with a :class:`SeqLengthModulator` whose estimator is made
    of :class:`AppearanceVariation`, :class:`AMIFeatureSelector`,
    :class:`~sklearn.preprocessing.StandardScaler`, :class:`SeqLengthRegressor` and
    :class:`~sklearn.pipeline.Pipeline`, i.e. :func:`paper_pipeline` and its parts.
    Anything else raises ``TypeError``: use :func:`joblib.dump` for it.

    Parameters
    ----------
    rule : SeqLengthModulator, FixedSeqLength or QueryAdaptiveLength
        Fitted.
    path : str or path-like
        Directory, created if needed. It must be empty, unless ``overwrite``.
    overwrite : bool, default=False
        Replace an earlier save in ``path``: the folder must hold nothing else.

    Returns
    -------
    path : pathlib.Path
        The directory.

    See Also
    --------
    load_length_rule : The inverse.
    save_localizer : Save an online localizer with its length rule.

    Notes
    -----
    A loaded :class:`SeqLengthRegressor` predicts exactly as the saved one, but its nets
    hold no optimizer state: fitting it again trains from scratch, as ``fit`` always does.
    Saving a model with networks needs the ``safetensors`` package (the ``io`` extra).

    Examples
    --------
    >>> import tempfile
    >>> import numpy as np
    >>> from skvprseq import FixedSeqLength, QueryAdaptiveLength, load_length_rule, save_length_rule
    >>> fixed = FixedSeqLength(target_recall=0.5).fit([0, 0], np.full((2, 11), 0.6))
    >>> confidence = np.array([[[0.01, 0.2, 0.3], [0.3, 0.4, 0.5]]])
    >>> adaptive = QueryAdaptiveLength(0.1, lengths=[1, 3, 5]).fit(confidence, confidence > 0.1)
    >>> with tempfile.TemporaryDirectory() as directory:
    ...     _ = save_length_rule(fixed, f"{directory}/fixed")
    ...     _ = save_length_rule(adaptive, f"{directory}/adaptive")
    ...     load_length_rule(f"{directory}/fixed").length_, load_length_rule(
    ...         f"{directory}/adaptive").predict(confidence)
    (1, array([[3, 1]]))
    """
    check_is_fitted(rule)
    if Path(path).exists() and not Path(path).is_dir():
        raise FileExistsError(
            f"{path} is a file: save_length_rule writes a directory, and overwrite=True "
            "replaces an earlier save, never a file; choose another path"
        )
    return write_save(
        rule,
        path,
        classes=RULE_CLASSES,
        manifest=_MANIFEST,
        format=_FORMAT,
        key="modulator",
        saver="save_length_rule",
        overwrite=overwrite,
    )


@validate_params({"path": PATH, "device": [str]}, prefer_skip_nested_validation=True)
def load_length_rule(path, *, device="cpu"):
    """Load a length rule saved by :func:`save_length_rule`.

    Reads JSON, an ``.npz`` with ``allow_pickle=False`` and safetensors weights, and
    instantiates only the classes :func:`save_length_rule` supports, so loading runs no code
    from the files. Each class checks the fitted state it restores (a fixed length is one of
    the grid's, a threshold a number), and a modulator predicts once on zeros of the saved
    input shape, so that a tampered or inconsistent save fails here, naming the manifest.

    Only the arrays the manifest names are read from ``state.npz``, each checked against
    its size before it is decompressed. Networks load onto ``device``, the CPU by default,
    whatever device they were fitted on (a model fitted on a GPU loads on a machine without
    one); the ``device`` parameter of each loaded :class:`SeqLengthRegressor` becomes it.

    Parameters
    ----------
    path : str or path-like
        The directory given to :func:`save_length_rule`.
    device : str, default="cpu"
        The torch device to load networks onto, such as ``"cpu"`` or ``"cuda"``; one that
        cannot hold them here (``"meta"``, or ``"cuda"`` without a usable GPU) is refused.

    Returns
    -------
    rule : SeqLengthModulator, FixedSeqLength or QueryAdaptiveLength
        Fitted; predicts as the saved one did.

    See Also
    --------
    save_length_rule : The inverse.
    load_localizer : Load an online localizer with its length rule.
    """
    rule, _ = read_save(
        path,
        classes=RULE_CLASSES,
        manifest=_MANIFEST,
        format=_FORMAT,
        saver="save_length_rule",
        device=device,
    )
    check_loaded_rule(rule, Path(path) / _MANIFEST)
    return rule


def check_loaded_rule(rule, manifest_path):
    """A ValueError naming the manifest unless ``rule`` (as loaded) is a length rule."""
    if rule is None:
        raise ValueError(f"{manifest_path} holds no model (its estimator is null)")
    if not isinstance(rule, LENGTH_RULES):
        raise ValueError(
            f"{manifest_path} holds a model of class {type(rule).__name__}, not a length rule (a "
            "SeqLengthModulator, FixedSeqLength or QueryAdaptiveLength)"
        )
