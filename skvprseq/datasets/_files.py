"""Checks of the paths the loaders are given: an existing, readable file of a known extension."""

import os
from pathlib import Path


def existing_file(path):
    """``path`` as a :class:`~pathlib.Path` of a readable file, or an error naming it."""
    path = Path(os.fspath(path))
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    if not path.is_file():
        raise ValueError(f"{path} is not a file")
    if not os.access(path, os.R_OK):
        raise PermissionError(f"cannot read {path}: permission denied")
    return path


def extension(path, allowed, what):
    """The lower-case extension of ``path``, one of ``allowed``, or an error naming both."""
    suffix = path.suffix.lower()
    if suffix not in allowed:
        raise ValueError(
            f"{path}: unknown extension {path.suffix!r} for {what}; expected one of "
            f"{', '.join(allowed)}"
        )
    return suffix
