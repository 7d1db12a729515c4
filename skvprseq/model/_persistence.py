"""Save and load the length rules (:class:`SeqLengthModulator`, :class:`FixedSeqLength`,
:class:`QueryAdaptiveLength`) without pickle: JSON, ``.npz`` arrays and safetensors weights.

This module writes and reads the folder and instantiates only the classes it lists. What a
fitted estimator holds is its class's business: the estimators of this package export their
fitted state with ``_save_state(storage)`` and restore it, checking every field, with
``_load_state(state, storage)``; the scikit-learn parts of the paper's pipeline
(:class:`~sklearn.pipeline.Pipeline`, :class:`~sklearn.preprocessing.StandardScaler`) and
the stateless or plain ones are stored by their public fitted attributes.
"""

import json
import numbers
import os
import shutil
import stat
import tempfile
import uuid
from pathlib import Path

import numpy as np
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from .._compat import validate_params
from .._constraints import PATH
from ..datasets._arrays import NpzArchive
from ._adaptive import QueryAdaptiveLength
from ._ami import AMIFeatureSelector
from ._modulation import FixedSeqLength, SeqLengthModulator
from ._variation import AppearanceVariation

__all__ = ["load_length_rule", "load_modulator", "save_length_rule", "save_modulator"]

_FORMAT = "skvprseq-modulator"
# Version 2: every estimator's fitted state as its class exports it (a regressor's networks
# under "nets_"), and the list of the save's files. Version 1 saves still load.
_VERSION = 2
_MANIFEST = "modulator.json"
_ARRAYS = "state.npz"
# What a loader reads at most: a manifest, the arrays once decompressed (all of them, each
# read only if the manifest names it). A save of the paper's model at Nordland size is well
# under a megabyte of each.
_MAX_MANIFEST_BYTES = 16 * 2**20
_MAX_ARRAY_BYTES = 1 << 30
# Estimators inside estimators: the paper's model is three deep (modulator, pipeline, step).
_MAX_DEPTH = 16
LENGTH_RULES = (SeqLengthModulator, FixedSeqLength, QueryAdaptiveLength)
# Only these classes are ever instantiated by a load: a manifest cannot make it run anything
# else. The regressor's module (torch) loads only when a file names it.
_CLASSES = {
    cls.__name__: cls
    for cls in (AMIFeatureSelector, AppearanceVariation, Pipeline, StandardScaler, *LENGTH_RULES)
}
_NEURAL = "SeqLengthRegressor"


def _class(name):
    """The allowed class called ``name``, or None."""
    if name == _NEURAL:
        from ._neural import SeqLengthRegressor

        return SeqLengthRegressor
    return _CLASSES.get(name)


def _plain(value, what):
    """``value`` as JSON (tuples and 1-D arrays become lists), or TypeError."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.ndarray) and value.ndim == 1 and value.dtype.kind in "biuf":
        return value.tolist()
    if isinstance(value, (numbers.Integral, numbers.Real, np.bool_)):
        return value.item() if isinstance(value, np.generic) else value
    if isinstance(value, (list, tuple)):
        return [_plain(item, what) for item in value]
    raise TypeError(
        f"{what} holds a {type(value).__name__}, which save_length_rule cannot store without "
        "pickle; use joblib.dump for such models (loading a pickle runs code)"
    )


def _unplain(value):
    return tuple(_unplain(item) for item in value) if isinstance(value, list) else value


def _public_fitted_attributes(estimator):
    return {
        name: value
        for name, value in vars(estimator).items()
        if name.endswith("_") and not name.startswith("_")
    }


class _SaveStorage:
    """The files of a save that an estimator writes itself (network weights), named after
    the estimator's place in the model (``key``)."""

    def __init__(self, directory, key, files):
        self._directory, self._key, self._files = directory, key, files

    def new_file(self, suffix):
        """The path of a new file of the save, ``<key>.<suffix>``."""
        name = f"{self._key}.{suffix}"
        self._files.append(name)
        return self._directory / name


class _LoadStorage:
    """The files of a save that an estimator reads itself, and the ``device`` to load
    networks onto."""

    def __init__(self, directory, files, device):
        self._directory, self._files, self.device = directory, files, device

    def file(self, name, what, *, max_bytes=None):
        """The regular file ``name`` of the save, or a ValueError naming it."""
        path = _regular_file(self._directory, name, what)
        if self._files is not None and name not in self._files:
            raise ValueError(f"{what} {name!r} is not one of the files the manifest lists")
        if max_bytes is not None and path.stat().st_size > max_bytes:
            raise ValueError(f"{path} is larger than {what} can be")
        return path


class _SavedState(dict):
    """The fitted state of one estimator as read: a missing entry is a ValueError naming it."""

    def __init__(self, owner):
        super().__init__()
        self.owner = owner

    def __missing__(self, key):
        raise ValueError(f"the saved {self.owner} has no {key!r}")


class _Writer:
    """Turns a fitted estimator tree into a JSON description, arrays and files of its own."""

    def __init__(self, directory):
        self.directory = directory
        self.arrays = {}
        self.files = []

    def describe(self, estimator, key, *, fitted=True):
        """The JSON description of ``estimator``; its fitted state too, if ``fitted`` (a
        parameter such as a modulator's ``estimator`` is a template: ``fit`` clones it)."""
        name = type(estimator).__name__
        if _class(name) is not type(estimator):
            raise TypeError(
                f"save_length_rule stores only {sorted([*_CLASSES, _NEURAL])}, got a {name} at "
                f"{key!r}; use joblib.dump for other models (loading a pickle runs code)"
            )
        params = estimator.get_params(deep=False)
        spec = {
            "class": name,
            "params": {},
            "children": {},
            "fitted": {},
            "arrays": {},
            "mappings": {},
        }
        if isinstance(estimator, Pipeline):
            spec["steps"] = [
                [step_name, self._step(step, f"{key}.{step_name}", fitted)]
                for step_name, step in params.pop("steps")
            ]
        for param, value in params.items():
            if hasattr(value, "get_params"):
                spec["children"][param] = self.describe(value, f"{key}.{param}", fitted=False)
            else:
                spec["params"][param] = _plain(value, f"parameter {param!r} of {key!r}")
        if not fitted:
            return spec
        if hasattr(estimator, "_save_state"):
            state = estimator._save_state(_SaveStorage(self.directory, key, self.files))
        else:
            state = _public_fitted_attributes(estimator)
        for attribute, value in state.items():
            where = f"{key}.{attribute}"
            if hasattr(value, "get_params"):
                spec["children"][attribute] = self.describe(value, where)
            elif isinstance(value, np.ndarray):
                spec["arrays"][attribute] = self._array(value, where)
            elif isinstance(value, dict):
                # Diagnostics such as QueryAdaptiveLength.calibration_: arrays and scalars by name.
                spec["mappings"][attribute] = self._mapping(value, where)
            else:
                spec["fitted"][attribute] = _plain(value, where)
        return spec

    def _step(self, step, key, fitted):
        if step is None or step == "passthrough":
            return step
        return self.describe(step, key, fitted=fitted)

    def _mapping(self, mapping, key):
        entries = {}
        for name, value in mapping.items():
            if not isinstance(name, str):
                raise TypeError(f"{key} has a key {name!r} that is not a string")
            where = f"{key}.{name}"
            if isinstance(value, np.ndarray):
                entries[name] = {"array": self._array(value, where)}
            else:
                entries[name] = {"value": _plain(value, where)}
        return entries

    def _array(self, array, key):
        kind = "str" if array.dtype == object else "plain"
        if kind == "str":
            if not all(isinstance(item, str) for item in array.ravel()):
                raise TypeError(f"{key} is an object array that does not hold only strings")
            array = array.astype(str)
        self.arrays[key] = array
        return {"key": key, "kind": kind}


class _Reader:
    """Builds an estimator tree from a manifest, trusting nothing in it.

    Every file a manifest names must be a regular file of the directory (no paths, links or
    FIFOs) of bounded size, every field has the type it should, parameters are validated as
    the estimators validate them, and each class checks the fitted state it restores.
    """

    def __init__(self, archive, storage, version):
        self.archive = archive
        self.storage = storage
        self.version = version
        self.budget = _MAX_ARRAY_BYTES

    def build(self, spec, *, fitted=True, depth=1):
        """The estimator ``spec`` describes; with its fitted state, if ``fitted``."""
        if depth > _MAX_DEPTH:
            raise ValueError(f"the model is nested more than {_MAX_DEPTH} estimators deep")
        spec = _mapping_field(spec, "an estimator description")
        name = spec.get("class")
        cls = _class(name) if isinstance(name, str) else None
        if cls is None:
            raise ValueError(f"unknown estimator class {str(name)[:80]!r}")
        params = {k: _unplain(v) for k, v in _mapping_field(spec.get("params"), "params").items()}
        state = _SavedState(name)
        for key, child in _mapping_field(spec.get("children"), "children").items():
            if not key.endswith("_"):
                params[key] = self.build(child, fitted=False, depth=depth + 1)
            elif fitted:
                state[key] = self.build(child, depth=depth + 1)
        if "steps" in spec:
            steps = _list_field(spec["steps"], "steps")
            params["steps"] = [self._step(step, fitted, depth + 1) for step in steps]
        estimator = cls(**params)
        if hasattr(estimator, "_parameter_constraints"):
            estimator._validate_params()  # as fit would: out-of-range values do not load
        if fitted:
            self._restore(estimator, spec, state)
        return estimator

    def _restore(self, estimator, spec, state):
        """Give ``estimator`` the fitted state of ``spec`` (``state`` holds its children)."""
        name = spec["class"]
        state.update(_mapping_field(spec.get("fitted"), "fitted"))
        for key, entry in _mapping_field(spec.get("arrays"), "arrays").items():
            state[key] = self._array(entry)
        for key, entries in _mapping_field(spec.get("mappings", {}), "mappings").items():
            state[key] = {
                k: self._array(e["array"]) if "array" in e else e["value"]
                for k, e in _mapping_field(entries, key).items()
            }
        if self.version == 1 and name == _NEURAL:
            state["nets_"] = _version_1_networks(spec)
        if hasattr(estimator, "_load_state"):
            estimator._load_state(state, self.storage)
        else:
            for key, value in state.items():
                if not key.endswith("_") or key.startswith("_"):
                    raise ValueError(f"{key!r} is not a fitted attribute")
                setattr(estimator, key, value)

    def _step(self, step, fitted, depth):
        pair = _list_field(step, "a pipeline step")
        if len(pair) != 2 or not isinstance(pair[0], str):
            raise ValueError(f"a pipeline step must be [name, estimator], got {str(step)[:80]}")
        name, child = pair
        if child is None or child == "passthrough":
            return name, child
        return name, self.build(child, fitted=fitted, depth=depth)

    def _array(self, entry):
        """The array an entry names, read now: members no entry names are never read."""
        entry = _mapping_field(entry, "an array entry")
        if entry.get("kind") not in ("plain", "str") or entry.get("key") not in self.archive.names:
            raise ValueError(f"the array entry {str(entry)[:80]} names no array of {_ARRAYS}")
        array = self.archive.read(entry["key"], max_bytes=self.budget)
        self.budget -= array.nbytes
        return array.astype(object) if entry["kind"] == "str" else array


def _version_1_networks(spec):
    """A version 1 regressor's network files (``"net"`` or ``"nets"`` beside its fitted
    state) as ``nets_`` of version 2: ``[[weights, history], ...]``."""
    if "nets" in spec:
        entries = _list_field(spec["nets"], "nets")
    elif "net" in spec:
        entries = [spec["net"]]
    else:
        raise ValueError("the saved SeqLengthRegressor names no network files")
    files = [_mapping_field(entry, "network files") for entry in entries]
    return [[entry.get("f_params"), entry.get("f_history")] for entry in files]


def _mapping_field(value, what):
    if not isinstance(value, dict) or not all(isinstance(key, str) for key in value):
        raise ValueError(f"{what} must be a JSON object, got {str(value)[:80]}")
    return value


def _list_field(value, what):
    if not isinstance(value, list):
        raise ValueError(f"{what} must be a JSON list, got {str(value)[:80]}")
    return value


def _regular_file(directory, name, what):
    """``directory / name`` for a plain file name of a regular file (no link, FIFO, folder)."""
    if not isinstance(name, str) or name in ("", ".", "..") or Path(name).name != name:
        raise ValueError(f"{what} must be a file name inside the folder, got {str(name)[:80]!r}")
    path = directory / name
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        raise ValueError(f"{path} ({what}) is missing") from None
    if not stat.S_ISREG(mode):
        raise ValueError(f"{path} ({what}) is not a regular file: a link, a FIFO or a folder")
    return path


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
    return write_save(rule, path, overwrite=overwrite)


def write_save(
    estimator,
    path,
    *,
    overwrite=False,
    manifest=_MANIFEST,
    format=_FORMAT,
    key="modulator",
    **extra,
):
    """Write ``estimator`` (fitted, or None) and the JSON fields ``extra`` to ``path``.

    The directory format of :func:`save_length_rule`, shared with :func:`save_localizer`,
    which names its own ``manifest`` file, ``format`` and ``key``.
    """
    directory = Path(path)
    _check_target(directory, overwrite, manifest)
    directory.parent.mkdir(parents=True, exist_ok=True)
    # Written in full next to the target, then renamed into place: an interruption leaves
    # the earlier save or the new one, never a mix of both.
    staging = Path(tempfile.mkdtemp(prefix=f".{directory.name}.saving-", dir=directory.parent))
    try:
        writer = _Writer(staging)
        description = None if estimator is None else writer.describe(estimator, key)
        contents = {
            "format": format,
            "version": _VERSION,
            **extra,
            "files": [_ARRAYS, *writer.files],
            "estimator": description,
        }
        np.savez(staging / _ARRAYS, **writer.arrays)
        (staging / manifest).write_text(json.dumps(contents, indent=1))
        _move_into_place(staging, directory)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return directory


def _check_target(directory, overwrite, manifest):
    """Refuse links, files and folders that hold anything but an earlier save."""
    if directory.is_symlink():
        raise FileExistsError(
            f"{directory} is a symbolic link; saves never follow links: choose another path"
        )
    if not directory.exists():
        return
    if not directory.is_dir():
        raise FileExistsError(f"{directory} exists and is a file, not a folder to save into")
    contents = list(directory.iterdir())
    if not contents:
        return
    if not overwrite:
        raise FileExistsError(
            f"{directory} exists and is not an empty directory; choose another path, or pass "
            "overwrite=True to replace an earlier save"
        )
    earlier = directory / manifest
    if not earlier.is_file() or earlier.is_symlink():
        raise FileExistsError(
            f"{directory} holds files but no earlier save ({manifest}); overwrite=True replaces "
            "an earlier save only: choose another path"
        )
    files = {manifest, *_files_of_save(earlier)}
    for item in contents:
        if item.is_symlink() or not item.is_file() or item.name not in files:
            raise FileExistsError(
                f"{directory} holds {item.name}, which is not part of an earlier save; "
                "overwrite=True replaces a save only: move it or choose another path"
            )


def _files_of_save(manifest_path):
    """The files an earlier save wrote beside its manifest, as the manifest lists them."""
    try:
        contents = _read_manifest(manifest_path)
    except ValueError as error:
        raise FileExistsError(
            f"{error}; overwrite=True replaces a readable earlier save only: move the folder "
            "or choose another path"
        ) from None
    if contents.get("version") == 1:
        # Version 1 listed no files: those it wrote are the arrays and the network files
        # its regressors name.
        try:
            return {_ARRAYS, *_version_1_file_names(contents)}
        except RecursionError:
            raise FileExistsError(f"{manifest_path} is nested too deeply to be a save") from None
    files = contents.get("files")
    if not isinstance(files, list) or not all(isinstance(name, str) for name in files):
        raise FileExistsError(
            f"{manifest_path} lists no files of its save; overwrite=True replaces a readable "
            "earlier save only: move the folder or choose another path"
        )
    return set(files)


def _version_1_file_names(value):
    """The strings under the keys ``f_params`` and ``f_history`` anywhere in ``value``."""
    if isinstance(value, list):
        return {name for item in value for name in _version_1_file_names(item)}
    if not isinstance(value, dict):
        return set()
    names = {value[key] for key in ("f_params", "f_history") if isinstance(value.get(key), str)}
    return names.union(*(_version_1_file_names(item) for item in value.values()))


def _move_into_place(staging, directory):
    if not directory.exists():
        os.rename(staging, directory)
        return
    old = directory.with_name(f".{directory.name}.replaced-{uuid.uuid4().hex}")
    os.rename(directory, old)
    try:
        os.rename(staging, directory)
    except BaseException:
        os.rename(old, directory)
        raise
    shutil.rmtree(old, ignore_errors=True)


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
    return _load_rule(path, saver="save_length_rule", device=device)


def _load_rule(path, *, saver, device):
    rule, _ = read_save(path, saver=saver, device=device)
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


@validate_params(
    {"modulator": list(LENGTH_RULES), "path": PATH, "overwrite": ["boolean"]},
    prefer_skip_nested_validation=True,
)
def save_modulator(modulator, path, *, overwrite=False):
    """Save a fitted length rule: :func:`save_length_rule` under its former name.

    Parameters
    ----------
    modulator : SeqLengthModulator, FixedSeqLength or QueryAdaptiveLength
        Fitted.
    path : str or path-like
        Directory, created if needed. It must be empty, unless ``overwrite``.
    overwrite : bool, default=False
        Replace an earlier save in ``path``: the folder must hold nothing else.

    Returns
    -------
    path : pathlib.Path
        The directory.
    """
    return save_length_rule(modulator, path, overwrite=overwrite)


@validate_params({"path": PATH, "device": [str]}, prefer_skip_nested_validation=True)
def load_modulator(path, *, device="cpu"):
    """Load a length rule: :func:`load_length_rule` under its former name.

    Parameters
    ----------
    path : str or path-like
        The directory given to :func:`save_length_rule` or :func:`save_modulator`.
    device : str, default="cpu"
        The torch device to load networks onto.

    Returns
    -------
    modulator : SeqLengthModulator, FixedSeqLength or QueryAdaptiveLength
        Fitted; predicts as the saved one did.
    """
    return _load_rule(path, saver="save_modulator", device=device)


def read_save(path, *, manifest=_MANIFEST, format=_FORMAT, saver="save_length_rule", device="cpu"):
    """Read a directory of :func:`write_save`: ``(estimator or None, manifest as a dict)``.

    Networks load onto ``device``. Every error names the manifest.
    """
    if not isinstance(device, str):
        raise TypeError(f"device must be a string such as 'cpu', got {type(device).__name__}")
    directory = Path(path)
    if not (directory / manifest).exists():
        raise FileNotFoundError(f"{directory / manifest} not found: not a directory from {saver}")
    manifest_path = _regular_file(directory, manifest, "the manifest")
    contents = _read_manifest(manifest_path)
    version = contents.get("version")
    if contents.get("format") != format or version not in (1, _VERSION):
        raise ValueError(
            f"{manifest_path} is not a {format} version 1 or {_VERSION} manifest "
            f"(format={contents.get('format')!r}, version={version!r})"
        )
    if contents.get("estimator") is None:
        return None, contents
    try:
        files = None if version == 1 else set(_list_field(contents.get("files"), "files"))
        storage = _LoadStorage(directory, files, device)
        with NpzArchive(storage.file(_ARRAYS, "the arrays")) as archive:
            estimator = _Reader(archive, storage, version).build(contents["estimator"])
    except (
        KeyError,
        TypeError,
        ValueError,
        AttributeError,
        IndexError,
        OSError,
        OverflowError,
        RecursionError,
    ) as error:
        message = error.args[0] if isinstance(error, KeyError) and error.args else error
        if isinstance(error, RecursionError):
            message = "the model is nested too deeply"
        raise ValueError(f"{manifest_path}: cannot load the saved model: {message}") from error
    return estimator, contents


def _read_manifest(manifest_path):
    """The JSON object of a manifest of bounded size, or a ValueError naming it."""
    if manifest_path.stat().st_size > _MAX_MANIFEST_BYTES:
        raise ValueError(f"{manifest_path} is larger than a manifest can be")
    try:
        contents = json.loads(manifest_path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{manifest_path} is not a valid manifest: {error}") from None
    except RecursionError:
        raise ValueError(f"{manifest_path} is not a valid manifest: nested too deeply") from None
    if not isinstance(contents, dict):
        raise ValueError(f"{manifest_path} is not a valid manifest: not a JSON object")
    return contents
