"""Fixtures of the online tests."""

import pytest
from routes import walk


@pytest.fixture(scope="package")
def small():
    """A 40-frame reference of 6 features."""
    _, reference = walk(40, 6, seed=16)
    return reference
