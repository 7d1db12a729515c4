"""A benchmark's pairs from a TOML file (``skvprseq benchmark CONFIG.toml``).

The file holds an optional ``[defaults]`` table, whose keys every pair takes unless it sets
its own, and one ``[[pairs]]`` table per traverse pair::

    [defaults]
    target_recall = 0.7
    chunk_size = 75

    [[pairs]]
    name = "Nordland winter-summer, first stretch"
    query = "nordland/winter"          # an image folder, or a descriptor file
    reference = "nordland/summer"
    tolerance = 2
    query_frames = [0, 900]
    reference_frames = [0, 900]
    descriptor = "thumbnail:size=32x64,patch=4"   # how image folders are described

    [[pairs]]
    name = "hard world"
    synthetic = { n_frames = 6000, n_features = 1024, difficulty = "hard", random_state = 0 }
    target_recall = 0.6

Paths are relative to the file's folder. TOML has no null: ``enhance = "none"`` turns the
contrast enhancement off, and ``tune = false`` keeps the model's own hyperparameters
(``param_grid=None`` of :func:`paper_protocol`).
"""

import tomllib
from pathlib import Path

from ..._compat import validate_params
from ..._constraints import PATH
from ._pairs import BenchmarkPair, check_pairs

# The keys of a pair that say where its data are (paths among them are resolved against the
# file's folder), and the options of the protocol a TOML file can spell.
_DATA_KEYS = {
    "name",
    "target_recall",
    "query",
    "reference",
    "ground_truth",
    "tolerance",
    "radius",
    "query_positions",
    "reference_positions",
    "synthetic",
    "query_key",
    "reference_key",
    "ground_truth_key",
    "allow_pickle",
    "query_frames",
    "reference_frames",
    "descriptor",
}
_PATH_KEYS = {"query", "reference", "ground_truth", "query_positions", "reference_positions"}
_OPTION_KEYS = {
    "chunk_size",
    "step",
    "ref_scale",
    "windows",
    "lengths",
    "metric",
    "alignment",
    "velocities",
    "enhance",
    "exclusion",
    "coverage",
    "random_state",
    "ablation",
    "tune",
    "fractions",
}
_TOP_KEYS = {"defaults", "pairs"}


def _options(where, table):
    options = {key: table[key] for key in _OPTION_KEYS & set(table)}
    if options.get("enhance") == "none":
        options["enhance"] = None
    tune = options.pop("tune", True)
    if not isinstance(tune, bool):
        raise ValueError(f"{where}, tune: must be true or false, got {tune!r}")
    if not tune:
        options["param_grid"] = None
    for key in ("fractions", "velocities"):
        if isinstance(options.get(key), list):
            options[key] = tuple(options[key])
    return options


def _pair(index, table, defaults, folder):
    if not isinstance(table, dict):
        raise ValueError(f"pairs[{index}] must be a table, got {table!r}")
    name = table.get("name")
    where = f"pair {name!r}" if isinstance(name, str) else f"pairs[{index}]"
    unknown = sorted(set(table) - _DATA_KEYS - _OPTION_KEYS)
    if unknown:
        raise ValueError(
            f"{where}, {unknown[0]}: unknown key; a pair takes {sorted(_DATA_KEYS | _OPTION_KEYS)}"
        )
    for key in ("name", "target_recall"):
        if key not in table and key not in defaults:
            raise ValueError(f"{where}, {key}: missing")
    merged = {**defaults, **table}
    data = {key: merged[key] for key in _DATA_KEYS & set(merged)}
    for key in _PATH_KEYS & set(data):
        if not isinstance(data[key], str):
            raise ValueError(f"{where}, {key}: must be a path (a string), got {data[key]!r}")
        data[key] = folder / data[key]
    for key in ("query_frames", "reference_frames"):
        if key in data:
            data[key] = tuple(data[key]) if isinstance(data[key], list) else data[key]
    return BenchmarkPair(**data, options=_options(where, merged))


@validate_params({"path": PATH}, prefer_skip_nested_validation=True)
def load_benchmark_config(path):
    """Read a benchmark's traverse pairs from a TOML file, and check them before any work.

    Parameters
    ----------
    path : str or path-like
        The TOML file: an optional ``[defaults]`` table and ``[[pairs]]`` tables, whose keys
        are the fields of :class:`BenchmarkPair` (paths relative to the file's folder) and
        the protocol options ``chunk_size``, ``step``, ``ref_scale``, ``windows``,
        ``lengths``, ``metric``, ``alignment``, ``velocities``, ``enhance``, ``exclusion``,
        ``coverage``, ``random_state``, ``ablation``, ``fractions`` and ``tune``.

    Returns
    -------
    pairs : tuple of BenchmarkPair

    Raises
    ------
    ValueError
        For a file that is not TOML, an unknown or missing key, two pairs of one name, a
        missing data file, or a ground truth that does not fit its traverses, naming the
        pair and the key.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from skvprseq.evaluation import load_benchmark_config
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (folder / "benchmark.toml").write_text('''
    ... [defaults]
    ... target_recall = 0.7
    ... [[pairs]]
    ... name = "world 0"
    ... synthetic = { n_frames = 1500, random_state = 0 }
    ... [[pairs]]
    ... name = "world 1"
    ... synthetic = { n_frames = 1500, random_state = 1 }
    ... tune = false
    ... ''')
    >>> pairs = load_benchmark_config(folder / "benchmark.toml")
    >>> [(pair.name, dict(pair.options)) for pair in pairs]
    [('world 0', {}), ('world 1', {'param_grid': None})]
    """
    path = Path(path)
    try:
        with path.open("rb") as file:
            document = tomllib.load(file)
    except FileNotFoundError:
        raise ValueError(f"no benchmark file {path}") from None
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path} is not valid TOML: {error}") from None
    unknown = sorted(set(document) - _TOP_KEYS)
    if unknown:
        raise ValueError(
            f"{path}: unknown key {unknown[0]!r}; a benchmark file holds [defaults] and "
            "[[pairs]] tables"
        )
    defaults = document.get("defaults", {})
    if not isinstance(defaults, dict):
        raise ValueError(f"{path}: defaults must be a table")
    unknown = sorted(set(defaults) - _DATA_KEYS - _OPTION_KEYS)
    if unknown or "name" in defaults:
        key = unknown[0] if unknown else "name"
        raise ValueError(f"{path}: defaults.{key} is not a key every pair can share")
    tables = document.get("pairs")
    if not isinstance(tables, list) or not tables:
        raise ValueError(f"{path}: no [[pairs]] tables: a benchmark needs at least one pair")
    folder = path.resolve().parent
    return check_pairs(
        [_pair(index, table, defaults, folder) for index, table in enumerate(tables)]
    )
