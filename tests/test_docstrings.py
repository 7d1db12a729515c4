"""Every public object's docstring passes numpydoc's validation, with the checks the docs
build runs (docs/conf.py: numpydoc_validation_checks), so `make test` catches a docstring that
would break `make docs` without building the documentation."""

import dataclasses
import importlib
import inspect
import re
import sys
from pathlib import Path

import pytest

numpydoc_validate = pytest.importorskip("numpydoc.validate")
from numpydoc.docscrape import ClassDoc  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MODULES = ["skvprseq", "skvprseq.datasets", "skvprseq.plotting"]


def _docs_conf():
    """docs/conf.py, read rather than copied, so that the test and the build cannot drift."""
    sys.path.insert(0, str(ROOT / "docs"))
    try:
        return importlib.import_module("conf")
    finally:
        sys.path.pop(0)


def _public_names():
    names, seen = [], set()
    for module_name in MODULES:
        module = importlib.import_module(module_name)
        for name in module.__all__:
            obj = getattr(module, name)
            if id(obj) in seen:
                continue
            seen.add(id(obj))
            names.append(f"{module_name}.{name}")
            if inspect.isclass(obj):
                # The members skvprseq defines, in the class or in a private base class;
                # those inherited from scikit-learn or torch are documented by those projects.
                members = {}
                for klass in reversed(obj.__mro__):
                    if klass.__module__.split(".")[0] == "skvprseq":
                        members.update(vars(klass))
                for attribute, value in members.items():
                    if attribute.startswith("_"):
                        continue
                    if inspect.isfunction(value) or isinstance(
                        value, (classmethod, staticmethod, property)
                    ):
                        names.append(f"{module_name}.{name}.{attribute}")
    return names


def _load(name):
    module_name, _, attribute = name.rpartition(".")
    module = importlib.import_module(module_name) if module_name in MODULES else None
    if module is None:
        return getattr(_load(module_name), attribute)
    return getattr(module, attribute)


CONF = _docs_conf()
CHECKS = set(CONF.numpydoc_validation_checks)
EXCLUDE = [re.compile(pattern) for pattern in CONF.numpydoc_validation_exclude]
NAMES = _public_names()


def _errors(name, checks):
    result = numpydoc_validate.validate(name)
    return [f"{code}: {message}" for code, message in result["errors"] if code in checks]


def test_the_public_api_is_found():
    # A broken walk (an empty __all__, a renamed module) would make the tests below vacuous.
    assert len(NAMES) > 150
    for name in [
        "skvprseq.SeqLengthRegressor.fit",
        "skvprseq.plotting.RecallSweepDisplay.from_sweep",
        "skvprseq.datasets.make_traverse_pair",
    ]:
        assert name in NAMES
    assert set(CONF.RESULT_OBJECTS) <= set(NAMES)
    assert CONF.LAMBDA_PROPERTIES and set(CONF.LAMBDA_PROPERTIES) <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_docstring_passes_numpydoc_validation(name):
    if any(pattern.search(name) for pattern in EXCLUDE):
        pytest.skip("excluded from validation in docs/conf.py, checked below")
    errors = _errors(name, CHECKS)
    assert not errors, "\n".join([name, *errors])


@pytest.mark.parametrize("name", CONF.RESULT_OBJECTS)
def test_result_object_documents_every_field_as_an_attribute(name):
    # What PR01 checks for a class documenting its constructor, here for the fields.
    errors = _errors(name, CHECKS - {"PR01"})
    assert not errors, "\n".join([name, *errors])
    cls = _load(name)
    documented = {
        part.strip()
        for attribute in ClassDoc(cls, config={"show_class_members": False})["Attributes"]
        for part in attribute.name.split(",")
    }
    fields = {field.name for field in dataclasses.fields(cls)}
    assert fields - documented == set()


@pytest.mark.parametrize("name", CONF.LAMBDA_PROPERTIES)
def test_lambda_property_has_a_one_line_docstring(name):
    # numpydoc cannot validate a lambda's docstring; these are one sentence each.
    doc = _load(name).__doc__
    assert doc and "\n" not in doc.strip() and doc[0].isupper() and doc.endswith(".")
