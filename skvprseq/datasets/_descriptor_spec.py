"""A descriptor of images named by a short text, as the command line and benchmark files give it.

``thumbnail[:size=HxW,patch=P]`` is :class:`PatchNormalizedThumbnail`, ``raw`` the pixels as
they are (for frames already small, such as an event camera's), and
``hog[:size=HxW,cell=C,block=B,orientations=N]`` is :class:`HOGDescriptor`. The command line
and the benchmark's configuration import :func:`parse_descriptor`; its errors name the part of
the text that is wrong.
"""

import re
from dataclasses import dataclass

import numpy as np

from ._descriptors import HOGDescriptor, PatchNormalizedThumbnail

SPEC_FORMS = "thumbnail[:size=HxW,patch=P], raw or hog[:size=HxW,cell=C,block=B,orientations=N]"
# Each kind's parameters: the text's name, the estimator's keyword and how the value reads.
_SHAPE, _INT, _SQUARE = "shape", "int", "square"
_PARAMETERS = {
    "thumbnail": {"size": ("thumbnail_shape", _SHAPE), "patch": ("patch_size", _INT)},
    "raw": {},
    "hog": {
        "size": ("thumbnail_shape", _SHAPE),
        "cell": ("pixels_per_cell", _SQUARE),
        "block": ("cells_per_block", _SQUARE),
        "orientations": ("orientations", _INT),
    },
}
_DEFAULTS = {
    "thumbnail": {"size": (32, 64), "patch": 4},
    "raw": {},
    "hog": {"size": (64, 128), "cell": 16, "block": 2, "orientations": 9},
}
_ESTIMATORS = {"thumbnail": PatchNormalizedThumbnail, "hog": HOGDescriptor}


def _error(text, message):
    return ValueError(f"descriptor {text!r}: {message}; expected {SPEC_FORMS}")


def _value(text, name, kind, value):
    if kind == _SHAPE:
        match = re.fullmatch(r"\s*(\d+)\s*x\s*(\d+)\s*", value)
        if match is None or min(int(match[1]), int(match[2])) < 1:
            raise _error(text, f"{name}={value!r} is not HxW, such as 32x64")
        return int(match[1]), int(match[2])
    # An integer, or the side of a square.
    if not re.fullmatch(r"\s*\d+\s*", value) or int(value) < 1:
        raise _error(text, f"{name}={value!r} is not a positive integer")
    return int(value)


@dataclass(frozen=True)
class DescriptorSpec:
    """A parsed descriptor text: its kind and every parameter (defaults filled in)."""

    kind: str
    params: tuple

    @property
    def label(self):
        """The canonical text, with every parameter: ``thumbnail:size=32x64,patch=4``."""
        if not self.params:
            return self.kind
        parts = (
            f"{name}={value[0]}x{value[1]}" if isinstance(value, tuple) else f"{name}={value}"
            for name, value in self.params
        )
        return f"{self.kind}:{','.join(parts)}"

    def estimator(self):
        """The scikit-learn transformer of the kind, or None for ``raw``."""
        if self.kind == "raw":
            return None
        keywords = {}
        for name, value in self.params:
            keyword, form = _PARAMETERS[self.kind][name]
            # HOG's cells and blocks are square: the text gives one side.
            keywords[keyword] = (value, value) if form == _SQUARE else value
        return _ESTIMATORS[self.kind](**keywords)

    def thumbnail_shape(self):
        """The ``(height, width)`` images are resized to, or None for ``raw``."""
        return dict(self.params).get("size")

    def describe(self, images):
        """The descriptors of ``images`` (``(n, H, W[, 3])``), float32 ``(n, n_features)``."""
        estimator = self.estimator()
        if estimator is None:
            images = np.asarray(images)
            return np.ascontiguousarray(images.reshape(len(images), -1), dtype=np.float32)
        return estimator.fit_transform(images)


def parse_descriptor(text):
    """The :class:`DescriptorSpec` of ``text``; a ValueError names the part that is wrong.

    The text's parameters are checked here, and so are the estimators' rules between them (a
    thumbnail a multiple of its patch, a HOG block inside the thumbnail), in the text's names.
    """
    if not isinstance(text, str):
        raise TypeError(f"descriptor must be a string such as 'thumbnail', got {text!r}")
    kind, _, rest = text.strip().partition(":")
    kind = kind.strip()
    if kind not in _PARAMETERS:
        raise _error(text, f"unknown kind {kind!r}")
    known = _PARAMETERS[kind]
    given = {}
    if rest.strip() or _:
        if not known:
            raise _error(text, f"{kind} takes no parameters, got {rest!r}")
        for part in rest.split(","):
            name, equals, value = part.partition("=")
            name = name.strip()
            if not equals or not name:
                raise _error(text, f"{part.strip()!r} is not NAME=VALUE")
            if name not in known:
                raise _error(
                    text, f"unknown parameter {name!r} of {kind}; it takes {', '.join(known)}"
                )
            if name in given:
                raise _error(text, f"{name} is given twice")
            given[name] = _value(text, name, known[name][1], value)
    params = {**_DEFAULTS[kind], **given}
    spec = DescriptorSpec(kind, tuple((name, params[name]) for name in known))
    (height, width) = params.get("size", (1, 1))
    if kind == "thumbnail" and (height % params["patch"] or width % params["patch"]):
        raise _error(
            text,
            f"size={height}x{width} must be a multiple of patch={params['patch']} on both sides",
        )
    if kind == "hog" and min(height, width) < params["cell"] * params["block"]:
        raise _error(
            text,
            f"size={height}x{width} must hold at least one block of block={params['block']} "
            f"cells of cell={params['cell']} pixels on both sides",
        )
    return spec
