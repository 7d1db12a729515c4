"""The traverse pairs of a benchmark: what each one is, where its data are, and the checks that
refuse a bad pair before any work.

A :class:`BenchmarkPair` names its data (files, image folders, arrays, or a synthetic world)
rather than holding them: it is small to send to a Dask worker, which loads the pair itself,
so that a worker holds one pair at a time.
"""

import inspect
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ..._compat import InvalidParameterError, validate_parameter_constraints
from ..._constraints import NON_NEGATIVE_INT, POSITIVE_INT, POSITIVE_REAL, TARGET_RECALL
from ..._validation import check_lengths, check_value
from ...engine._chunks import make_chunks
from ...engine._ground_truth import as_ground_truth
from ...engine._sweep import sequence_sweep
from .._chunk_sizing import chunk_geometry, short_route_chunks
from .._matching import check_enhance_setting, check_velocities_setting
from .._protocol import _PROTOCOL_OPTIONS, _SWEEP_OPTIONS, paper_protocol, protocol_from_sweep
from .._route import check_starts_at_one
from .._splits import PAPER_FRACTIONS, check_fractions

# What a pair's ``options`` may hold: the keywords of paper_protocol, less those the pair
# sets itself (its data, its name) and those of the run (threads, progress bars).
PROTOCOL_OPTIONS = frozenset(
    {
        p.name
        for p in inspect.signature(paper_protocol).parameters.values()
        if p.kind is p.KEYWORD_ONLY
    }
    | _SWEEP_OPTIONS
    | _PROTOCOL_OPTIONS
) - {"target_recall", "query_xy", "reference_xy", "similarity", "name", "n_jobs", "progress"}
# The functions whose constraints check a pair's options, in the order paper_protocol takes
# them: its own parameters, then those it forwards to the sweep and to protocol_from_sweep.
_CHECKED_BY = (paper_protocol, sequence_sweep, protocol_from_sweep)
# The start of scikit-learn's message for a parameter out of its constraints.
_PARAMETER_OF = re.compile(r"^The '\w+' parameter of [\w.]+ must be")
# Pair names become folder names of the output: letters, digits and a few separators.
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9 _.,+()\-]*")


def _synthetic_keywords():
    from ...datasets import make_traverse_pair

    return frozenset(inspect.signature(make_traverse_pair).parameters)


@dataclass(frozen=True)
class Traverses:
    """A pair's data, loaded: what :func:`paper_protocol` takes."""

    query: object
    reference: object
    ground_truth: object
    query_xy: object = None
    reference_xy: object = None
    # How image folders were described ("thumbnail:size=32x64,patch=4, 2048 features"), or
    # None when no traverse was a folder.
    described: str | None = None


@dataclass(frozen=True)
class BenchmarkPair:
    """One traverse pair of a benchmark, and how to run the paper's protocol on it.

    The traverses are descriptor files (``.npy``, ``.npz``, ``.mat``, ``.h5``), folders of
    images (described as ``descriptor`` says), arrays, or a synthetic world
    (``synthetic``, the keyword arguments of
    :func:`~skvprseq.datasets.make_traverse_pair`). The ground truth is one of
    ``ground_truth`` (a file of :func:`~skvprseq.datasets.load_ground_truth`, or any form of
    :func:`as_ground_truth`), ``tolerance`` (frame-aligned traverses) or ``radius`` (with
    the position files); a synthetic world brings its own.

    Parameters
    ----------
    name : str
        The pair's label in the table, and its folder's name in the output: letters, digits,
        spaces and ``_ . , + ( ) -``.
    target_recall : float
        Target Recall@1 of the pair, in (0, 1].
    query, reference : path or array-like, optional
        The traverses: a descriptor file, a folder of images, or an array.
    ground_truth : path or ground truth, optional
        A file of :func:`~skvprseq.datasets.load_ground_truth`, or any form of
        :func:`as_ground_truth`.
    tolerance : int, optional
        Query ``i`` matches the references ``|i - j| <= tolerance``.
    radius : float, optional
        With ``query_positions`` and ``reference_positions``: a reference within ``radius``
        of a query matches it.
    query_positions, reference_positions : path or array-like, optional
        Positions of the frames (a CSV of :func:`~skvprseq.datasets.load_positions`, or an
        ``(n, 2)`` array), for ``radius`` and for ``windows="positions"``.
    synthetic : dict, optional
        Keyword arguments of :func:`~skvprseq.datasets.make_traverse_pair`, instead of
        ``query``, ``reference`` and a ground truth.
    query_key, reference_key, ground_truth_key : str, optional
        Array names in ``.npz``, ``.mat`` and ``.h5`` files.
    allow_pickle : bool, default=False
        Allow a pickled ground-truth file (the VPR-Bench object array): only for trusted
        files.
    query_frames, reference_frames : (int, int), optional
        Keep only the frames ``start:stop`` of a traverse (a stretch of a longer route); the
        ground truth and positions are cut alike.
    descriptor : str, optional
        How image folders are described, as the command line's ``--descriptor``:
        ``thumbnail[:size=HxW,patch=P]`` (the default, :class:`PatchNormalizedThumbnail`),
        ``raw`` (the pixels as they are) or ``hog[:size=HxW,cell=C,block=B,orientations=N]``
        (:class:`HOGDescriptor`).
    options : dict, optional
        More keyword arguments of :func:`paper_protocol` (such as ``chunk_size``,
        ``windows``, ``lengths``, ``coverage``, ``random_state``, ``param_grid``).

    Examples
    --------
    >>> from skvprseq.evaluation import BenchmarkPair
    >>> pair = BenchmarkPair("easy world", target_recall=0.8,
    ...                      synthetic={"n_frames": 1200, "difficulty": "easy"},
    ...                      options={"chunk_size": 50})
    >>> pair.check()
    >>> pair.load().query.shape
    (1200, 1024)
    """

    name: str
    target_recall: float
    query: object = None
    reference: object = None
    ground_truth: object = None
    tolerance: int | None = None
    radius: float | None = None
    query_positions: object = None
    reference_positions: object = None
    synthetic: Mapping | None = None
    query_key: str | None = None
    reference_key: str | None = None
    ground_truth_key: str | None = None
    allow_pickle: bool = False
    query_frames: tuple | None = None
    reference_frames: tuple | None = None
    descriptor: str | None = None
    options: Mapping = field(default_factory=dict)

    def _error(self, key, message):
        return ValueError(f"pair {self.name!r}, {key}: {message}")

    def check(self):
        """Refuse, before any work, what would fail later: a missing file, an unknown option,
        a ground truth or positions that do not fit the traverses.

        Raises
        ------
        ValueError or TypeError
            Naming the pair and the key.
        """
        self._check_name()
        try:
            check_value(self.target_recall, TARGET_RECALL, "target_recall")
        except (TypeError, ValueError) as error:
            raise type(error)(f"pair {self.name!r}, {error}") from None
        self._check_options()
        self._descriptor_spec()
        n_query, n_reference = self._frame_counts()
        cut = {
            "query_frames": self._frames("query_frames", n_query),
            "reference_frames": self._frames("reference_frames", n_reference),
        }
        if self.synthetic is None:
            self._check_ground_truth(n_query, n_reference)
        xy = self._positions(n_query, n_reference)
        if self._option("windows") == "positions" and xy is None:
            raise self._error(
                "windows", "'positions' needs query_positions and reference_positions"
            )
        start, stop = cut["query_frames"]
        key = "query_frames" if self.query_frames is not None else "query"
        if "chunk_size" in self.options or "step" in self.options:
            size, _, _ = self._chunk_geometry(stop - start)
            if stop - start < size:
                raise self._error(
                    f"{key} and chunk_size",
                    f"{stop - start} query frames, fewer than one chunk of {size}",
                )
        else:
            # The protocol chooses the chunks of a short route: refuse one too short for any.
            try:
                short_route_chunks(stop - start, self.options.get("fractions", PAPER_FRACTIONS))
            except (TypeError, ValueError) as error:
                raise self._error(key, error) from None
        reference_start, reference_stop = cut["reference_frames"]
        self._check_geometry(stop - start, reference_stop - reference_start)

    def _chunk_geometry(self, n_query):
        """``(size, step, note)`` of the pair's chunks: its options, or the protocol's choice
        for a short route when it gives neither."""
        return chunk_geometry(
            n_query,
            self._option("chunk_size"),
            self._option("step"),
            self.options.get("fractions", PAPER_FRACTIONS),
        )

    def _option(self, key):
        """The pair's option ``key``, else paper_protocol's default."""
        if key in self.options:
            return self.options[key]
        return inspect.signature(paper_protocol).parameters[key].default

    def _check_options(self):
        """The options' types and ranges by the constraints of the functions that take them
        (scikit-learn's validator, as when the protocol runs on a Dask worker), then the
        values inside them by those functions' own checks."""
        unknown = sorted(set(self.options) - PROTOCOL_OPTIONS)
        if unknown:
            raise self._error(
                unknown[0], f"unknown option; paper_protocol takes {sorted(PROTOCOL_OPTIONS)}"
            )
        for key, value in self.options.items():
            function = next(f for f in _CHECKED_BY if key in f._skl_parameter_constraints)
            constraints = function._skl_parameter_constraints[key]
            # scikit-learn's integers admit True and False (random_state=True is seed 1): in a
            # file, true where a number is asked is a mistake, not a seed.
            if isinstance(value, (bool, np.bool_)) and "boolean" not in constraints:
                raise InvalidParameterError(
                    f"pair {self.name!r}, {key}: true or false is not a value of {key} (only "
                    f"of switches such as ablation), got {value!r}"
                )
            try:
                validate_parameter_constraints(
                    function._skl_parameter_constraints, {key: value}, function.__qualname__
                )
            except InvalidParameterError as error:
                # "must be ...", without "The 'key' parameter of <function>", which a
                # caller's validate_params would rename to itself (load_benchmark_config):
                # the pair and the key say where, in every mode alike.
                rule = _PARAMETER_OF.sub("must be", str(error), count=1)
                raise InvalidParameterError(f"pair {self.name!r}, {key}: {rule}") from None
        checks = {
            "lengths": lambda lengths: check_starts_at_one(check_lengths(lengths)),
            "velocities": check_velocities_setting,
            "fractions": check_fractions,
        }
        for key in checks.keys() & set(self.options):
            self._checked(key, checks[key], self.options[key])

    def _checked(self, key, check, *args):
        try:
            return check(*args)
        except (TypeError, ValueError) as error:
            raise type(error)(f"pair {self.name!r}, {key}: {error}") from None

    def _check_geometry(self, n_query, n_reference):
        """What the options say about the traverses: the contrast window fits the reference
        traverse, and the chunks from the frame rates lie inside both."""
        if "enhance" in self.options:
            self._checked("enhance", check_enhance_setting, self.options["enhance"], n_reference)
        if "lengths" in self.options:
            self._checked("lengths", _check_longest, self.options["lengths"], n_query + n_reference)
        if self._option("windows") != "linear":
            return  # placed by the ground truth or positions: the protocol checks them
        size, step, _ = self._chunk_geometry(n_query)
        self._checked(
            "chunk_size, step and ref_scale",
            lambda: make_chunks(
                n_query,
                size=size,
                step=step,
                n_reference=n_reference,
                ref_scale=self._option("ref_scale"),
            ),
        )

    def _descriptor_spec(self):
        """The parsed ``descriptor`` (the default thumbnail without one); it describes image
        folders only, so a pair of other traverses that sets it is refused."""
        from ...datasets._descriptor_spec import parse_descriptor

        if self.descriptor is None:
            return parse_descriptor("thumbnail")
        try:
            spec = parse_descriptor(self.descriptor)
        except (TypeError, ValueError) as error:
            raise type(error)(f"pair {self.name!r}, descriptor: {error}") from None
        if not any(self._is_folder(key) for key in ("query", "reference")):
            raise self._error(
                "descriptor", "describes folders of images, but the pair's traverses are not"
            )
        return spec

    def _check_name(self):
        if not isinstance(self.name, str) or not _NAME.fullmatch(self.name):
            raise ValueError(
                f"pair name {self.name!r}: use letters, digits, spaces and _ . , + ( ) -, "
                "starting with a letter, digit or _ (it names the pair's output folder)"
            )

    def _path(self, key):
        """The value of ``key`` as an existing path, or None when it is not a path."""
        value = getattr(self, key)
        if not isinstance(value, (str, os.PathLike)):
            return None
        path = Path(value)
        if not path.exists():
            raise self._error(key, f"no file or folder {path}")
        return path

    def _frame_counts(self):
        if self.synthetic is not None:
            given = [
                key
                for key in ("query", "reference", "ground_truth", "tolerance", "radius")
                if getattr(self, key) is not None
            ]
            if given:
                raise self._error(
                    given[0],
                    "a synthetic pair brings its own traverses and ground truth: leave it out",
                )
            if not isinstance(self.synthetic, Mapping):
                raise self._error(
                    "synthetic",
                    f"must be a table of make_traverse_pair's arguments, got {self.synthetic!r}",
                )
            unknown = sorted(set(self.synthetic) - _synthetic_keywords())
            if unknown:
                raise self._error(
                    f"synthetic.{unknown[0]}",
                    "unknown argument of "
                    f"make_traverse_pair; it takes {sorted(_synthetic_keywords())}",
                )
            self._check_synthetic()
            n_frames = check_value(
                self.synthetic.get("n_frames", 3000),
                POSITIVE_INT,
                f"pair {self.name!r}, synthetic.n_frames",
            )
            return n_frames, n_frames
        return self._frame_count("query"), self._frame_count("reference")

    def _check_synthetic(self):
        """The world's arguments by the constraints of make_traverse_pair, which builds it
        only where the pair runs."""
        from ...datasets import make_traverse_pair

        constraints = make_traverse_pair._skl_parameter_constraints
        for key, value in self.synthetic.items():
            try:
                validate_parameter_constraints(
                    {key: constraints[key]}, {key: value}, "make_traverse_pair"
                )
            except InvalidParameterError as error:
                rule = _PARAMETER_OF.sub("must be", str(error), count=1)
                raise InvalidParameterError(
                    f"pair {self.name!r}, synthetic.{key}: {rule}"
                ) from None

    def _frame_count(self, key):
        value = getattr(self, key)
        if value is None:
            raise self._error(
                key,
                "missing: give a descriptor file, an image folder or an "
                "array (or a synthetic world)",
            )
        path = self._path(key)
        if path is None:
            shape = np.shape(value)
        elif path.is_dir():
            return _count_images(path)
        else:
            from ...datasets import load_descriptors

            try:
                shape = load_descriptors(path, key=getattr(self, f"{key}_key")).shape
            except (ValueError, TypeError, KeyError, OSError) as error:
                raise self._error(key, error) from None
        if len(shape) != 2:
            raise self._error(
                key, f"descriptors must be 2-D (n_frames, n_features), got shape {tuple(shape)}"
            )
        return shape[0]

    def _frames(self, key, n_frames):
        value = getattr(self, key)
        if value is None:
            return 0, n_frames
        try:
            start, stop = (check_value(part, NON_NEGATIVE_INT, key) for part in value)
        except (TypeError, ValueError):
            raise self._error(key, f"must be [start, stop], got {value!r}") from None
        if not start < stop <= n_frames:
            raise self._error(
                key,
                f"[{start}, {stop}] must satisfy start < stop <= the traverse's {n_frames} frames",
            )
        return start, stop

    def _check_ground_truth(self, n_query, n_reference):
        given = [
            key for key in ("ground_truth", "tolerance", "radius") if getattr(self, key) is not None
        ]
        if len(given) != 1:
            raise self._error(
                "ground_truth" if not given else given[1],
                "give exactly one ground truth: ground_truth (a file), tolerance, or radius "
                "with the position files",
            )
        if self.tolerance is not None:
            check_value(self.tolerance, NON_NEGATIVE_INT, f"pair {self.name!r}, tolerance")
        elif self.radius is not None:
            check_value(self.radius, POSITIVE_REAL, f"pair {self.name!r}, radius")
        else:
            try:
                self._read_ground_truth(n_query, n_reference)
            except (ValueError, TypeError, KeyError) as error:
                raise self._error("ground_truth", error) from None

    def _read_ground_truth(self, n_query, n_reference):
        path = self._path("ground_truth")
        if path is None:
            return as_ground_truth(self.ground_truth, n_query, n_reference)
        from ...datasets import load_ground_truth

        return load_ground_truth(
            path, n_query, n_reference, key=self.ground_truth_key, allow_pickle=self.allow_pickle
        )

    def _positions(self, n_query, n_reference):
        given = [self.query_positions is not None, self.reference_positions is not None]
        if not any(given):
            if self.radius is not None:
                raise self._error("radius", "needs query_positions and reference_positions")
            return None
        if not all(given):
            missing = "reference_positions" if given[0] else "query_positions"
            raise self._error(missing, "missing: positions need both traverses'")
        xy = []
        for key, n_frames in (("query_positions", n_query), ("reference_positions", n_reference)):
            path = self._path(key)
            if path is None:
                positions = np.asarray(getattr(self, key), dtype=np.float64)
            else:
                from ...datasets import load_positions

                try:
                    positions = load_positions(path)
                except (ValueError, TypeError, OSError) as error:
                    raise self._error(key, error) from None
            if positions.ndim != 2 or len(positions) != n_frames:
                raise self._error(
                    key, f"{len(positions)} positions for a traverse of {n_frames} frames"
                )
            xy.append(positions)
        return xy

    def load(self):
        """The pair's traverses, ground truth and positions, cut to the frames asked.

        Returns
        -------
        traverses : Traverses
        """
        query_cut = slice(*self._frames("query_frames", _LARGE))
        reference_cut = slice(*self._frames("reference_frames", _LARGE))
        if self.synthetic is not None:
            from ...datasets import make_traverse_pair

            pair = make_traverse_pair(**self.synthetic)
            query, reference, truth = pair.query, pair.reference, pair.ground_truth
        else:
            query, reference = self._descriptors("query"), self._descriptors("reference")
            truth = (
                None
                if self.radius is not None or self.tolerance is not None
                else (self._read_ground_truth(len(query), len(reference)))
            )
        xy = self._positions(len(query), len(reference)) or (None, None)
        query, query_xy = (None if a is None else a[query_cut] for a in (query, xy[0]))
        reference, reference_xy = (
            None if a is None else a[reference_cut] for a in (reference, xy[1])
        )
        if truth is not None:
            truth = truth[query_cut][:, reference_cut]
        elif self.tolerance is not None:
            from ...engine import ground_truth_from_tolerance

            truth = ground_truth_from_tolerance(
                len(query), len(reference), tolerance=self.tolerance
            )
        else:
            from ...engine import ground_truth_from_positions

            truth = ground_truth_from_positions(query_xy, reference_xy, radius=self.radius)
        described = None
        folders = [key for key in ("query", "reference") if self._is_folder(key)]
        if folders:
            n_features = (query if folders[0] == "query" else reference).shape[1]
            described = f"{self._descriptor_spec().label}, {n_features} features"
        return Traverses(query, reference, truth, query_xy, reference_xy, described)

    def _is_folder(self, key):
        value = getattr(self, key)
        return isinstance(value, (str, os.PathLike)) and Path(value).is_dir()

    def _descriptors(self, key):
        path = self._path(key)
        if path is None:
            return getattr(self, key)
        if path.is_dir():
            from ...datasets import load_image_folder

            return self._descriptor_spec().describe(load_image_folder(path))
        from ...datasets import load_descriptors

        return load_descriptors(path, key=getattr(self, f"{key}_key"))

    def stamps(self):
        """Size and modification time of each file the pair reads: a resumed run redoes a
        pair whose files changed."""
        stamps = {}
        for spec in fields(self):
            value = getattr(self, spec.name)
            if isinstance(value, (str, os.PathLike)) and Path(value).exists():
                path = Path(value)
                files = sorted(path.iterdir()) if path.is_dir() else [path]
                stamps[spec.name] = [
                    (f.name, f.stat().st_size, f.stat().st_mtime_ns) for f in files
                ]
        return stamps


def _check_longest(lengths, longest):
    """The sweep's bound on its lengths: a sequence longer than both traverses together adds
    no frame of either."""
    if check_lengths(lengths)[-1] > longest:
        raise ValueError(
            f"lengths must be at most n_query + n_reference = {longest} frames of the pair's "
            f"traverses (a longer sequence adds no frame of either), got {max(lengths)}"
        )


# A stop beyond any traverse: slicing clips it.
_LARGE = 2**62


def _count_images(folder):
    from ...datasets._images import IMAGE_EXTENSIONS, _is_frame

    return sum(
        1
        for item in folder.iterdir()
        if item.suffix.lower() in IMAGE_EXTENSIONS and _is_frame(item)
    )


def check_pairs(pairs):
    """The pairs as a tuple, each checked (:meth:`BenchmarkPair.check`), names distinct."""
    if isinstance(pairs, (BenchmarkPair, str, bytes, Mapping)) or not hasattr(pairs, "__iter__"):
        raise TypeError(f"pairs must be a sequence of BenchmarkPair, got {type(pairs).__name__}")
    pairs = tuple(pairs)
    if not pairs:
        raise ValueError("pairs must hold at least one BenchmarkPair")
    seen = {}
    for index, pair in enumerate(pairs):
        if not isinstance(pair, BenchmarkPair):
            raise TypeError(f"pairs must hold BenchmarkPair objects, got {type(pair).__name__}")
        pair.check()
        # Names that differ only in case are one folder on macOS and Windows file systems.
        first = seen.setdefault(pair.name.casefold(), index)
        if first != index:
            other = pairs[first].name
            problem = (
                "two pairs have this name"
                if other == pair.name
                else f"pair {other!r} differs only in case, and their output folders would be "
                "one on a case-insensitive file system (macOS, Windows)"
            )
            raise ValueError(f"pair {pair.name!r}, name: {problem}")
    return pairs
