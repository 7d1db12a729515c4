"""A folder store without pickle: a fitted estimator tree as JSON, ``.npz`` arrays and the
files its estimators write themselves (safetensors weights).

What a folder may hold, and how it is written and read, is this module's business; which
classes a save may instantiate and what a loaded model must be is its caller's: the length
rules' API (:mod:`skvprseq.model._persistence`) and the online localizer's
(:mod:`skvprseq.online._persistence`) give their :class:`Classes` to :func:`write_save` and
:func:`read_save`. Writes are atomic (a staging folder renamed into place) and never follow
links; reads are confined to regular files of the folder, of bounded size, and trust no
field of a manifest.

The estimators of this package export their fitted state with ``_save_state(storage)`` and
restore it, checking every field, with ``_load_state(state, storage)``; other allowed
classes (scikit-learn's :class:`~sklearn.pipeline.Pipeline` and
:class:`~sklearn.preprocessing.StandardScaler`, stateless or plain ones) are stored by their
public fitted attributes.
"""

import json
import math
import numbers
import os
import shutil
import stat
import tempfile
import uuid
import zipfile
import zlib
from pathlib import Path

import numpy as np
from sklearn.pipeline import Pipeline

# Version 2: every estimator's fitted state as its class exports it (a regressor's networks
# under "nets_"), and the list of the save's files. Version 1 saves still load.
_VERSION = 2
_ARRAYS = "state.npz"
# What a loader reads at most: a manifest, the arrays once decompressed (all of them, each
# read only if the manifest names it). A save of the paper's model at Nordland size is well
# under a megabyte of each.
_MAX_MANIFEST_BYTES = 16 * 2**20
_MAX_ARRAY_BYTES = 1 << 30
# Estimators inside estimators: the paper's model is three deep (modulator, pipeline, step).
_MAX_DEPTH = 16
# Version 1 saves named a regressor's network files in its description, under this class.
_VERSION_1_NETWORKS = "SeqLengthRegressor"


class Classes:
    """The classes a save may hold: a load instantiates these and nothing else.

    Parameters
    ----------
    classes : iterable of type
        Allowed, by their ``__name__``.
    lazy : dict of str to callable, default=None
        Allowed classes imported only when a file names them (a regressor's torch): the
        name and a function without arguments that returns the class.
    """

    def __init__(self, classes, lazy=None):
        self._classes = {cls.__name__: cls for cls in classes}
        self._lazy = dict(lazy or {})

    def get(self, name):
        """The allowed class called ``name``, or None."""
        if name in self._lazy:
            return self._lazy[name]()
        return self._classes.get(name)

    @property
    def names(self):
        return sorted([*self._classes, *self._lazy])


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
        f"{what} holds a {type(value).__name__}, which a save cannot store without pickle; "
        "use joblib.dump for such models (loading a pickle runs code)"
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

    def __init__(self, directory, classes, saver):
        self.directory = directory
        self.classes, self.saver = classes, saver
        self.arrays = {}
        self.files = []

    def describe(self, estimator, key, *, fitted=True):
        """The JSON description of ``estimator``; its fitted state too, if ``fitted`` (a
        parameter such as a modulator's ``estimator`` is a template: ``fit`` clones it)."""
        name = type(estimator).__name__
        if self.classes.get(name) is not type(estimator):
            raise TypeError(
                f"{self.saver} stores only {self.classes.names}, got a {name} at "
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

    def __init__(self, archive, storage, version, classes):
        self.archive = archive
        self.classes = classes
        self.storage = storage
        self.version = version
        self.budget = _MAX_ARRAY_BYTES

    def build(self, spec, *, fitted=True, depth=1):
        """The estimator ``spec`` describes; with its fitted state, if ``fitted``."""
        if depth > _MAX_DEPTH:
            raise ValueError(f"the model is nested more than {_MAX_DEPTH} estimators deep")
        spec = _mapping_field(spec, "an estimator description")
        name = spec.get("class")
        cls = self.classes.get(name) if isinstance(name, str) else None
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
        if self.version == 1 and name == _VERSION_1_NETWORKS:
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


def write_save(estimator, path, *, classes, manifest, format, key, saver, overwrite=False, **extra):
    """Write ``estimator`` (fitted, or None) and the JSON fields ``extra`` to ``path``.

    ``classes`` (:class:`Classes`) are those the save may hold; ``manifest`` names the JSON
    file, ``format`` its format, ``key`` the estimator's place in it, and ``saver`` the
    public function the errors name. ``overwrite`` replaces an earlier save (of the same
    ``manifest``) and nothing else.
    """
    directory = Path(path)
    _check_target(directory, overwrite, manifest)
    directory.parent.mkdir(parents=True, exist_ok=True)
    # Written in full next to the target, then renamed into place: an interruption leaves
    # the earlier save or the new one, never a mix of both.
    staging = Path(tempfile.mkdtemp(prefix=f".{directory.name}.saving-", dir=directory.parent))
    try:
        writer = _Writer(staging, classes, saver)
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


def read_save(path, *, classes, manifest, format, saver, device="cpu"):
    """Read a directory of :func:`write_save`: ``(estimator or None, manifest as a dict)``.

    Only ``classes`` are instantiated; networks load onto ``device``. Every error names the
    manifest, and a missing one says the folder is not from ``saver``.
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
            reader = _Reader(archive, storage, version, classes)
            estimator = reader.build(contents["estimator"])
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


def pickle_error(path):
    return ValueError(
        f"{path} holds a pickled object array; loading a pickle can execute arbitrary code, "
        "so pass allow_pickle=True only for a file you trust"
    )


# What reading a member of an .npz archive can raise for a corrupt or foreign file: a failed
# checksum or a truncated stream (BadZipFile, zlib.error, EOFError), a compression method
# Python lacks (NotImplementedError), a bad .npy header (ValueError).
_ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, ValueError, OSError)


class NpzArchive:
    """The arrays of an ``.npz`` archive, each read only when asked for, in bounded memory.

    Unlike :func:`numpy.load`, every member must be an array (an ``.npy`` member), an
    array's header is checked against the member's size before anything is allocated, and
    every failure is a ``ValueError`` naming the file. Use as a context manager.

    Parameters
    ----------
    path : pathlib.Path
        The archive.
    """

    def __init__(self, path):
        self.path = path
        try:
            self._zip = zipfile.ZipFile(path)
        except _ZIP_ERRORS as error:
            raise ValueError(f"cannot read {path} as a .npz file: {error}") from error
        self.names = []
        for info in self._zip.infolist():
            if info.is_dir() or not info.filename.endswith(".npy"):
                self._zip.close()
                raise ValueError(
                    f"{path} holds {info.filename!r}, which is not an array (an .npy member): "
                    "not an .npz archive of arrays"
                )
            self.names.append(info.filename.removesuffix(".npy"))

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self._zip.close()

    def read(self, name, *, allow_pickle=False, max_bytes=None):
        """The array ``name``, refused unread if it holds more than ``max_bytes`` bytes."""
        info = self._zip.getinfo(f"{name}.npy")
        if max_bytes is not None and info.file_size > max_bytes:
            raise ValueError(
                f"{self.path}: {name!r} holds {info.file_size} bytes, larger than the "
                f"{max_bytes} an array here can be"
            )
        try:
            with self._zip.open(info) as member:
                version = np.lib.format.read_magic(member)
                if version == (1, 0):
                    shape, _, dtype = np.lib.format.read_array_header_1_0(member)
                else:
                    shape, _, dtype = np.lib.format.read_array_header_2_0(member)
            if dtype.hasobject and not allow_pickle:
                raise pickle_error(self.path)
            # The header may claim any shape: the data must be in the member.
            claimed = math.prod(shape) * dtype.itemsize
            if not dtype.hasobject and claimed > info.file_size:
                raise ValueError(
                    f"its header claims {claimed} bytes of data, but the member holds "
                    f"{info.file_size} bytes"
                )
            with self._zip.open(info) as member:
                return np.lib.format.read_array(member, allow_pickle=allow_pickle)
        except _ZIP_ERRORS as error:
            if "pickled object array" in str(error):
                raise
            raise ValueError(f"{self.path}: {name!r} cannot be read: {error}") from error
