"""Save and load fitted modulators without pickle: network weights as safetensors, the rest as
JSON and ``.npz``."""

import json
import numbers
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
    def __init__(self, directory, arrays):
        self.directory = directory
        self.arrays = arrays

    def build(self, spec):
        cls = _class(spec.get("class")) if isinstance(spec, dict) else None
        if cls is None:
            raise ValueError(f"unknown estimator description {str(spec)[:80]!r}")
        params = {name: _unplain(value) for name, value in spec["params"].items()}
        fitted = dict(spec["fitted"])
        for name, child in spec["children"].items():
            target = fitted if name.endswith("_") else params
            target[name] = self.build(child)
        if "steps" in spec:
            params["steps"] = [
                (name, step if step is None or step == "passthrough" else self.build(step))
                for name, step in spec["steps"]
            ]
        estimator = cls(**params)
        for name, entry in spec["arrays"].items():
            fitted[name] = self._array(entry)
        for name, entries in spec.get("mappings", {}).items():
            fitted[name] = {
                key: self._array(entry["array"]) if "array" in entry else entry["value"]
                for key, entry in entries.items()
            }
        for name, value in fitted.items():
            setattr(estimator, name, value)
        files = spec["nets"] if "nets" in spec else [spec["net"]] if "net" in spec else []
        if files:
            estimator.nets_ = [self._net(estimator, entry) for entry in files]
            estimator.net_ = estimator.nets_[0]
        return estimator

    def _array(self, entry):
        array = self.arrays[entry["key"]]
        return array.astype(object) if entry["kind"] == "str" else array

    def _net(self, regressor, files):
        net = regressor._make_net(
            regressor.n_features_in_, split=None, init_seed=0, shuffle_seed=0
        ).initialize()
        net.load_params(
            f_params=self.directory / files["f_params"],
            f_history=self.directory / files["f_history"],
            use_safetensors=True,
        )
        return net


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
    if (
        directory.exists()
        and not overwrite
        and (not directory.is_dir() or any(directory.iterdir()))
    ):
        raise FileExistsError(
            f"{directory} exists and is not an empty directory; choose another path, or pass "
            "overwrite=True to replace an earlier save"
        )
    directory.mkdir(parents=True, exist_ok=True)
    writer = _Writer(directory)
    contents = {
        "format": format,
        "version": _VERSION,
        **extra,
        "estimator": None if estimator is None else writer.describe(estimator, key),
    }
    np.savez(directory / _ARRAYS, **writer.arrays)
    (directory / manifest).write_text(json.dumps(contents, indent=1))
    return directory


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
    """Read a directory of :func:`save_tree`: ``(estimator or None, manifest as a dict)``."""
    directory = Path(path)
    manifest_path = directory / manifest
    if not manifest_path.is_file():
        raise FileNotFoundError(f"{manifest_path} not found: not a directory from {saver}")
    contents = json.loads(manifest_path.read_text())
    if contents.get("format") != format or contents.get("version") != _VERSION:
        raise ValueError(
            f"{manifest_path} is not a {format} version {_VERSION} manifest "
            f"(format={contents.get('format')!r}, version={contents.get('version')!r})"
        )
    if contents.get("estimator") is None:
        return None, contents
    with np.load(directory / _ARRAYS, allow_pickle=False) as arrays:
        reader = _Reader(directory, {key: arrays[key] for key in arrays.files})
        return reader.build(contents["estimator"]), contents
