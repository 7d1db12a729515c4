"""Save and load fitted modulators without pickle: network weights as safetensors, the rest as
JSON and ``.npz``."""

import itertools
import json
import numbers
import os
import shutil
import stat
import tempfile
import uuid
import zipfile
from pathlib import Path

import numpy as np
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from ._adaptive import QueryAdaptiveLength
from ._ami import AMIFeatureSelector
from ._modulation import FixedSeqLength, SeqLengthModulator
from ._variation import AppearanceVariation

_FORMAT = "skvprseq-modulator"
_VERSION = 1
_MANIFEST = "modulator.json"
_ARRAYS = "state.npz"
# What a loader reads at most: a manifest, the arrays once decompressed, a training history.
# A save of the paper's model at Nordland size is well under a megabyte of each.
_MAX_MANIFEST_BYTES = 16 * 2**20
_MAX_ARRAY_BYTES = 1 << 30
_MAX_HISTORY_BYTES = 64 * 2**20
# Only these classes are ever instantiated by load_modulator: a manifest cannot make it run
# anything else. The regressor's module (torch) loads only when a file names it.
_CLASSES = {
    cls.__name__: cls
    for cls in (
        AMIFeatureSelector,
        AppearanceVariation,
        FixedSeqLength,
        Pipeline,
        QueryAdaptiveLength,
        SeqLengthModulator,
        StandardScaler,
    )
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
        f"{what} holds a {type(value).__name__}, which save_modulator cannot store without "
        "pickle; use joblib.dump for such models (loading a pickle runs code)"
    )


def _unplain(value):
    return tuple(_unplain(item) for item in value) if isinstance(value, list) else value


class _Writer:
    """Turns a fitted estimator tree into a JSON description, arrays and weight files."""

    def __init__(self, directory):
        self.directory = directory
        self.arrays = {}

    def describe(self, estimator, key):
        name = type(estimator).__name__
        if _class(name) is not type(estimator):
            raise TypeError(
                f"save_modulator stores only {sorted([*_CLASSES, _NEURAL])}, got a {name} at "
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
                [step_name, self._step(step, f"{key}.{step_name}")]
                for step_name, step in params.pop("steps")
            ]
        for param, value in params.items():
            if hasattr(value, "get_params"):
                spec["children"][param] = self.describe(value, f"{key}.{param}")
            else:
                spec["params"][param] = _plain(value, f"parameter {param!r} of {key!r}")
        for attribute, value in vars(estimator).items():
            if not attribute.endswith("_") or attribute.startswith("_"):
                continue
            where = f"{key}.{attribute}"
            if name == _NEURAL and attribute == "net_":
                continue  # nets_[0], saved with nets_
            if name == _NEURAL and attribute == "nets_":
                spec.update(self._nets(value, key))
            elif hasattr(value, "get_params"):
                spec["children"][attribute] = self.describe(value, where)
            elif isinstance(value, np.ndarray):
                spec["arrays"][attribute] = self._array(value, where)
            elif isinstance(value, dict):
                # Diagnostics such as QueryAdaptiveLength.calibration_: arrays and scalars by name.
                spec["mappings"][attribute] = self._mapping(value, where)
            else:
                spec["fitted"][attribute] = _plain(value, where)
        return spec

    def _step(self, step, key):
        return step if step is None or step == "passthrough" else self.describe(step, key)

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

    def _nets(self, nets, key):
        # One network keeps the files and manifest entry of a save from before ensembles.
        if len(nets) == 1:
            return {"net": self._net(nets[0], f"{key}.net_")}
        return {"nets": [self._net(net, f"{key}.nets_.{i}") for i, net in enumerate(nets)]}

    def _net(self, net, key):
        files = {"f_params": f"{key}.safetensors", "f_history": f"{key}.history.json"}
        net.save_params(
            f_params=self.directory / files["f_params"],
            f_history=self.directory / files["f_history"],
            use_safetensors=True,
        )
        return files


class _Reader:
    """Builds an estimator tree from a manifest, trusting nothing in it.

    Every file a manifest names must be a regular file of the directory (no paths, links or
    FIFOs) of bounded size, every field has the type it should, parameters are validated as
    the estimators validate them, and the shapes of a network are checked against its
    weights' header before anything is allocated.
    """

    def __init__(self, directory, arrays):
        self.directory = directory
        self.arrays = arrays

    def build(self, spec):
        spec = _mapping_field(spec, "an estimator description")
        name = spec.get("class")
        cls = _class(name) if isinstance(name, str) else None
        if cls is None:
            raise ValueError(f"unknown estimator class {str(name)[:80]!r}")
        params = {k: _unplain(v) for k, v in _mapping_field(spec.get("params"), "params").items()}
        fitted = dict(_mapping_field(spec.get("fitted"), "fitted"))
        for key, child in _mapping_field(spec.get("children"), "children").items():
            (fitted if key.endswith("_") else params)[key] = self.build(child)
        if "steps" in spec:
            params["steps"] = [self._step(step) for step in _list_field(spec["steps"], "steps")]
        estimator = cls(**params)
        if hasattr(estimator, "_parameter_constraints"):
            estimator._validate_params()  # as fit would: out-of-range values do not load
        for key, entry in _mapping_field(spec.get("arrays"), "arrays").items():
            fitted[key] = self._array(entry)
        for key, entries in _mapping_field(spec.get("mappings", {}), "mappings").items():
            fitted[key] = {
                k: self._array(e["array"]) if "array" in e else e["value"]
                for k, e in _mapping_field(entries, key).items()
            }
        for key, value in fitted.items():
            if not key.endswith("_") or key.startswith("_"):
                raise ValueError(f"{key!r} is not a fitted attribute")
            setattr(estimator, key, value)
        files = spec["nets"] if "nets" in spec else [spec["net"]] if "net" in spec else []
        if files:
            estimator.nets_ = [self._net(estimator, entry) for entry in _list_field(files, "nets")]
            estimator.net_ = estimator.nets_[0]
        return estimator

    def _step(self, step):
        pair = _list_field(step, "a pipeline step")
        if len(pair) != 2 or not isinstance(pair[0], str):
            raise ValueError(f"a pipeline step must be [name, estimator], got {str(step)[:80]}")
        name, child = pair
        return name, child if child is None or child == "passthrough" else self.build(child)

    def _array(self, entry):
        entry = _mapping_field(entry, "an array entry")
        if entry.get("kind") not in ("plain", "str") or entry.get("key") not in self.arrays:
            raise ValueError(f"the array entry {str(entry)[:80]} names no array of {_ARRAYS}")
        array = self.arrays[entry["key"]]
        return array.astype(object) if entry["kind"] == "str" else array

    def _net(self, regressor, files):
        files = _mapping_field(files, "network files")
        weights = _regular_file(self.directory, files.get("f_params"), "network weights")
        history = _regular_file(self.directory, files.get("f_history"), "a training history")
        if history.stat().st_size > _MAX_HISTORY_BYTES:
            raise ValueError(f"{history} is larger than a training history can be")
        _check_weights(weights, regressor)
        net = regressor._make_net(
            regressor.n_features_in_, split=None, init_seed=0, shuffle_seed=0
        ).initialize()
        net.load_params(f_params=weights, f_history=history, use_safetensors=True)
        return net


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


def _check_weights(path, regressor):
    """The tensors of a saved network must be those its layer sizes imply (read from the
    safetensors header only, before the network is built)."""
    from safetensors import safe_open

    sizes = [regressor.n_features_in_, *regressor._hidden_sizes(), 1]
    expected = {}
    for index, (fan_in, fan_out) in enumerate(itertools.pairwise(sizes)):
        expected[f"layers.{2 * index}.weight"] = [fan_out, fan_in]
        expected[f"layers.{2 * index}.bias"] = [fan_out]
    try:
        with safe_open(str(path), framework="numpy") as tensors:
            found = {key: list(tensors.get_slice(key).get_shape()) for key in tensors.keys()}
    except Exception as error:  # safetensors raises its own error types for corrupt files
        raise ValueError(f"{path} is not a safetensors file: {error}") from error
    if found != expected:
        raise ValueError(
            f"{path} holds tensors {found} but the saved layer sizes {sizes} need {expected}"
        )


def _read_arrays(path):
    """The arrays of ``state.npz``, after checking that it is a zip of bounded size."""
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{path} is not an .npz archive")
    with zipfile.ZipFile(path) as archive:
        if sum(info.file_size for info in archive.infolist()) > _MAX_ARRAY_BYTES:
            raise ValueError(f"{path} holds more data than a saved model can")
    with np.load(path, allow_pickle=False) as arrays:
        return {key: arrays[key] for key in arrays.files}


def _self_test(estimator):
    """Predict one input of the saved shape, so that tampered arrays fail at load, not later."""
    if isinstance(estimator, QueryAdaptiveLength):
        estimator.predict(np.zeros((1, 1, len(estimator.lengths_))))
    elif isinstance(estimator, FixedSeqLength):
        estimator.predict(np.zeros((1, 1)))
    elif isinstance(estimator, SeqLengthModulator):
        first = estimator.estimator_
        while isinstance(first, Pipeline):
            first = next(step for _, step in first.steps if step not in (None, "passthrough"))
        n_features = getattr(first, "n_features_in_", None)
        if not isinstance(n_features, numbers.Integral) or n_features < 1:
            raise ValueError("the model does not say how many features it reads")
        windows = isinstance(first, AppearanceVariation)
        estimator.predict(np.zeros((1, 2, n_features) if windows else (1, n_features)))


def save_modulator(modulator, path, *, overwrite=False):
    """Save a fitted modulator to a directory, without pickle.

    The directory receives ``modulator.json`` (classes, parameters and fitted scalars such
    as the target standardization), ``state.npz`` (fitted arrays: the AMI scores that
    define the selected features, the scaler's mean and scale, the grid) and, for every
    :class:`SeqLengthRegressor`, its network weights as safetensors (through skorch's
    ``save_params(use_safetensors=True)``) and its training history as JSON. None of
    these files can run code when loaded, unlike a pickle.

    Supported: :class:`SeqLengthModulator` and :class:`FixedSeqLength` whose estimators are
    made of :class:`AppearanceVariation`, :class:`AMIFeatureSelector`,
    :class:`~sklearn.preprocessing.StandardScaler`, :class:`SeqLengthRegressor` and
    :class:`~sklearn.pipeline.Pipeline`, i.e. :func:`paper_pipeline` and its parts.
    Anything else raises ``TypeError``: use :func:`joblib.dump` for it.

    Parameters
    ----------
    modulator : SeqLengthModulator or FixedSeqLength
        Fitted.
    path : str or path-like
        Directory, created if needed. It must be empty, unless ``overwrite``.
    overwrite : bool, default=False
        Replace the files of an earlier save (and any files of the same names) in ``path``.

    Returns
    -------
    path : pathlib.Path
        The directory.

    See Also
    --------
    load_modulator : The inverse.

    Notes
    -----
    A loaded :class:`SeqLengthRegressor` predicts exactly as the saved one, but its net
    holds no optimizer state: fitting it again trains from scratch, as ``fit`` always does.
    Needs the ``safetensors`` package (the ``io`` extra).

    Examples
    --------
    >>> import tempfile
    >>> import numpy as np
    >>> from skvprseq import FixedSeqLength, load_modulator, save_modulator
    >>> fixed = FixedSeqLength(target_recall=0.5).fit([0, 0], np.full((2, 11), 0.6))
    >>> with tempfile.TemporaryDirectory() as directory:
    ...     _ = save_modulator(fixed, directory)
    ...     load_modulator(directory).length_
    1
    """
    if not isinstance(modulator, (SeqLengthModulator, FixedSeqLength)):
        raise TypeError(
            "modulator must be a SeqLengthModulator or a FixedSeqLength, got "
            f"{type(modulator).__name__}"
        )
    check_is_fitted(modulator)
    if Path(path).exists() and not Path(path).is_dir():
        raise FileExistsError(
            f"{path} is a file: save_modulator writes a directory, and overwrite=True replaces "
            "an earlier save, never a file; choose another path"
        )
    return save_tree(modulator, path, overwrite=overwrite)


def save_tree(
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

    The directory format of :func:`save_modulator`, shared with other savers (such as
    ``save_localizer``), which name their own ``manifest`` file, ``format`` and ``key``.
    """
    directory = Path(path)
    _check_target(directory, overwrite, manifest)
    directory.parent.mkdir(parents=True, exist_ok=True)
    # Written in full next to the target, then renamed into place: an interruption leaves
    # the earlier save or the new one, never a mix of both.
    staging = Path(tempfile.mkdtemp(prefix=f".{directory.name}.saving-", dir=directory.parent))
    try:
        writer = _Writer(staging)
        contents = {
            "format": format,
            "version": _VERSION,
            **extra,
            "estimator": None if estimator is None else writer.describe(estimator, key),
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
    for item in contents:
        if item.is_symlink() or not item.is_file() or not _is_save_file(item.name, manifest):
            raise FileExistsError(
                f"{directory} holds {item.name}, which is not part of an earlier save; "
                "overwrite=True replaces a save only: move it or choose another path"
            )


def _is_save_file(name, manifest):
    return name in (manifest, _ARRAYS) or name.endswith((".safetensors", ".history.json"))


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


def load_modulator(path):
    """Load a modulator saved by :func:`save_modulator`.

    Reads JSON, an ``.npz`` with ``allow_pickle=False`` and safetensors weights, and
    instantiates only the classes :func:`save_modulator` supports, so loading runs no code
    from the files.

    Parameters
    ----------
    path : str or path-like
        The directory given to :func:`save_modulator`.

    Returns
    -------
    modulator : SeqLengthModulator or FixedSeqLength
        Fitted; predicts as the saved one did.
    """
    return load_tree(path)[0]


def load_tree(path, *, manifest=_MANIFEST, format=_FORMAT, saver="save_modulator"):
    """Read a directory of :func:`save_tree`: ``(estimator or None, manifest as a dict)``.

    Every error names the file it comes from.
    """
    directory = Path(path)
    if not (directory / manifest).exists():
        raise FileNotFoundError(f"{directory / manifest} not found: not a directory from {saver}")
    manifest_path = _regular_file(directory, manifest, "the manifest")
    if manifest_path.stat().st_size > _MAX_MANIFEST_BYTES:
        raise ValueError(f"{manifest_path} is larger than a manifest can be")
    try:
        contents = json.loads(manifest_path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{manifest_path} is not a valid manifest: {error}") from None
    if not isinstance(contents, dict):
        raise ValueError(f"{manifest_path} is not a valid manifest: not a JSON object")
    if contents.get("format") != format or contents.get("version") != _VERSION:
        raise ValueError(
            f"{manifest_path} is not a {format} version {_VERSION} manifest "
            f"(format={contents.get('format')!r}, version={contents.get('version')!r})"
        )
    if contents.get("estimator") is None:
        return None, contents
    try:
        arrays = _read_arrays(_regular_file(directory, _ARRAYS, "the arrays"))
        estimator = _Reader(directory, arrays).build(contents["estimator"])
        _self_test(estimator)
    except (KeyError, TypeError, ValueError, AttributeError, IndexError, OSError) as error:
        message = error.args[0] if isinstance(error, KeyError) and error.args else error
        raise ValueError(f"{manifest_path}: cannot load the saved model: {message}") from error
    return estimator, contents
