"""Write the intersphinx inventories in this folder by introspecting the installed packages.

The documentation links to numpy, scipy, scikit-learn, skorch, matplotlib, PyTorch,
scikit-image, joblib and the Python standard library through intersphinx. Intersphinx normally
downloads each project's ``objects.inv``, which fails on a machine without internet access, and
``sphinx-build -W`` turns the failure into an error. So this script writes small inventories
of the modules the documentation links to, with each project's real documentation layout (the
URL patterns below), and ``docs/conf.py`` reads them locally while the links still point at
the projects' sites.

Run it again after upgrading a package whose objects the documentation references::

    python docs/_inventories/make_inventories.py

Each URL is relative to the base URL given for the project in ``intersphinx_mapping``.
"""

import importlib
import inspect
import sys
import zlib
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _public(names):
    return sorted(name for name in names if not name.startswith("_"))


def _module_names(module):
    """Public names of ``module``: its ``__all__``, or else what it defines itself."""
    if hasattr(module, "__all__"):
        return _public(module.__all__)
    return _public(
        name
        for name, value in vars(module).items()
        if getattr(value, "__module__", None) == module.__name__
    )


def _attribute(module, name):
    """``getattr(module, name)``, or None where a lazy attribute refuses to import."""
    try:
        return getattr(module, name, None)
    except ImportError:  # scikit-learn's experimental estimators need an explicit opt-in
        return None


def _kind(value):
    """The Python-domain role of ``value``, or None for what is not documented as an object."""
    if inspect.isclass(value):
        return "exception" if issubclass(value, BaseException) else "class"
    if inspect.isroutine(value) or callable(value):
        return "function"
    return None


def _methods(cls):
    """Public methods, properties and attributes of ``cls`` (inherited ones included)."""
    members = {}
    for name in _public(dir(cls)):
        try:
            value = inspect.getattr_static(cls, name)
        except AttributeError:
            continue
        if isinstance(value, property):
            members[name] = "property"
        elif inspect.isroutine(value) or isinstance(value, (classmethod, staticmethod)):
            members[name] = "method"
    return members


def _own_methods(cls):
    """Like :func:`_methods`, for members ``cls`` defines itself (``automodule :members:``)."""
    own = vars(cls)
    return {name: role for name, role in _methods(cls).items() if name in own}


class Inventory:
    """Entries ``(name, role, uri)`` of one project, written in Sphinx's inventory format."""

    def __init__(self, project, version):
        self.project, self.version = project, version
        self.entries = {}

    def add(self, name, role, uri):
        self.entries.setdefault((name, role), uri)

    def write(self, path):
        lines = []
        for (name, role), uri in sorted(self.entries.items()):
            priority = 0 if role == "module" else 1
            # "$" at the end of a URI stands for the object's name (Sphinx's shorthand).
            if uri.endswith("#" + name):
                uri = uri[: -len(name)] + "$"
            lines.append(f"{name} py:{role} {priority} {uri} -\n")
        header = (
            "# Sphinx inventory version 2\n"
            f"# Project: {self.project}\n"
            f"# Version: {self.version}\n"
            "# The remainder of this file is compressed using zlib.\n"
        )
        body = zlib.compress("".join(lines).encode("utf-8"), 9)
        path.write_bytes(header.encode("utf-8") + body)
        return len(lines)


def numpy_inventory():
    import numpy

    inventory = Inventory("NumPy", numpy.__version__)
    inventory.add("numpy", "module", "reference/index.html#module-numpy")

    def generated(name):
        return f"reference/generated/{name}.html#{name}"

    for name in _module_names(numpy):
        value = getattr(numpy, name, None)
        role = _kind(value)
        if role is None or inspect.ismodule(value):
            continue
        full = f"numpy.{name}"
        if inspect.isclass(value) and issubclass(value, numpy.generic):
            # Scalar types share one page.
            inventory.add(full, "class", f"reference/arrays.scalars.html#{full}")
            continue
        inventory.add(full, role, generated(full))
    for name, role in _methods(numpy.ndarray).items():
        full = f"numpy.ndarray.{name}"
        inventory.add(full, "attribute" if role == "property" else role, generated(full))

    # numpy.random documents the Generator API on one page and each method on its own.
    random = numpy.random
    inventory.add("numpy.random", "module", "reference/random/index.html#module-numpy.random")
    for name in ("Generator", "default_rng"):
        inventory.add(
            f"numpy.random.{name}",
            _kind(getattr(random, name)),
            f"reference/random/generator.html#numpy.random.{name}",
        )
    for name, role in _methods(random.Generator).items():
        full = f"numpy.random.Generator.{name}"
        inventory.add(full, role, f"reference/random/generated/{full}.html#{full}")
    inventory.add(
        "numpy.random.RandomState",
        "class",
        "reference/random/legacy.html#numpy.random.RandomState",
    )

    stride_tricks = importlib.import_module("numpy.lib.stride_tricks")
    for name in _module_names(stride_tricks):
        full = f"numpy.lib.stride_tricks.{name}"
        inventory.add(full, "function", generated(full))
    return inventory


def scipy_inventory():
    import scipy

    inventory = Inventory("SciPy", scipy.__version__)
    for module_name in ("sparse", "io", "special", "ndimage"):
        module = importlib.import_module(f"scipy.{module_name}")
        inventory.add(
            module.__name__, "module", f"reference/{module_name}.html#module-{module.__name__}"
        )
        for name in _module_names(module):
            value = getattr(module, name, None)
            role = _kind(value)
            if role is None or inspect.ismodule(value):
                continue
            full = f"{module.__name__}.{name}"
            inventory.add(full, role, f"reference/generated/{full}.html#{full}")
            if inspect.isclass(value):
                for member, member_role in _methods(value).items():
                    path = f"{full}.{member}"
                    role = "attribute" if member_role == "property" else member_role
                    inventory.add(path, role, f"reference/generated/{path}.html#{path}")
    return inventory


def sklearn_inventory():
    import sklearn

    inventory = Inventory("scikit-learn", sklearn.__version__)
    modules = [name for name in sklearn.__all__ if "." not in name]
    modules += ["base", "utils", "utils.validation", "utils.estimator_checks"]
    for module_name in modules:
        try:
            module = importlib.import_module(f"sklearn.{module_name}")
        except ImportError:
            continue
        if not inspect.ismodule(module) or module_name in ("externals", "experimental"):
            continue
        inventory.add(
            module.__name__, "module", f"api/{module.__name__}.html#module-{module.__name__}"
        )
        for name in _module_names(module):
            value = _attribute(module, name)
            role = _kind(value)
            if role is None or inspect.ismodule(value):
                continue
            full = f"{module.__name__}.{name}"
            page = f"modules/generated/{full}.html"
            inventory.add(full, role, f"{page}#{full}")
            if inspect.isclass(value):
                # scikit-learn documents every public method on the class's page.
                for member, member_role in _methods(value).items():
                    path = f"{full}.{member}"
                    role = "attribute" if member_role == "property" else member_role
                    inventory.add(path, role, f"{page}#{path}")
    return inventory


def skorch_inventory():
    import skorch

    inventory = Inventory("skorch", skorch.__version__)
    # One API page per module (``automodule :members:``), named after the module.
    for module_name in ("net", "regressor", "classifier", "callbacks", "dataset", "helper"):
        module = importlib.import_module(f"skorch.{module_name}")
        page = f"{module_name}.html"
        inventory.add(module.__name__, "module", f"{page}#module-{module.__name__}")
        for name in _module_names(module):
            value = getattr(module, name)
            role = _kind(value)
            if role is None or getattr(value, "__module__", None) != module.__name__:
                continue
            full = f"{module.__name__}.{name}"
            inventory.add(full, role, f"{page}#{full}")
            if inspect.isclass(value):
                for member, member_role in _own_methods(value).items():
                    path = f"{full}.{member}"
                    inventory.add(path, member_role, f"{page}#{path}")
    # The top-level re-exports (skorch.NeuralNetRegressor) point at the defining module's page.
    for name in skorch.__all__:
        value = getattr(skorch, name)
        if inspect.isclass(value):
            page = value.__module__.removeprefix("skorch.")
            inventory.add(f"skorch.{name}", "class", f"{page}.html#{value.__module__}.{name}")
    return inventory


def matplotlib_inventory():
    import matplotlib
    import matplotlib.pyplot as plt

    inventory = Inventory("Matplotlib", matplotlib.__version__)

    def generated(name):
        return f"api/_as_gen/{name}.html#{name}"

    inventory.add("matplotlib.pyplot", "module", "api/pyplot_summary.html#module-matplotlib.pyplot")
    for name in _public(dir(plt)):
        value = getattr(plt, name)
        if inspect.isfunction(value) and value.__module__ == "matplotlib.pyplot":
            inventory.add(
                f"matplotlib.pyplot.{name}", "function", generated(f"matplotlib.pyplot.{name}")
            )

    # Axes and Figure have a page per method; the other classes document theirs on the class page.
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    for full, cls in (("matplotlib.axes.Axes", Axes), ("matplotlib.figure.Figure", Figure)):
        inventory.add(full, "class", generated(full))
        for member, role in _methods(cls).items():
            inventory.add(f"{full}.{member}", role, generated(f"{full}.{member}"))

    for module_name, style in (
        ("matplotlib.lines", "generated"),
        ("matplotlib.colors", "generated"),
        ("matplotlib.patches", "generated"),
        ("matplotlib.collections", "module page"),
        ("matplotlib.colorbar", "module page"),
    ):
        module = importlib.import_module(module_name)
        short = module_name.removeprefix("matplotlib.")
        module_page = f"api/{short}_api.html"
        inventory.add(module_name, "module", f"{module_page}#module-{module_name}")
        for name in _module_names(module):
            value = getattr(module, name)
            if not inspect.isclass(value) or value.__module__ != module_name:
                continue
            full = f"{module_name}.{name}"
            page = f"api/_as_gen/{full}.html" if style == "generated" else module_page
            inventory.add(full, "class", f"{page}#{full}")
            for member, role in _own_methods(value).items():
                inventory.add(f"{full}.{member}", role, f"{page}#{full}.{member}")
    return inventory


def torch_inventory():
    import torch

    inventory = Inventory("PyTorch", torch.__version__.split("+")[0])
    inventory.add("torch", "module", "torch.html#module-torch")
    inventory.add("torch.Tensor", "class", "tensors.html#torch.Tensor")
    for name in ("Generator", "get_num_threads", "set_num_threads", "manual_seed", "where"):
        full = f"torch.{name}"
        inventory.add(full, _kind(getattr(torch, name)), f"generated/{full}.html#{full}")
    inventory.add("torch.nn", "module", "nn.html#module-torch.nn")
    for name in _public(dir(torch.nn)):
        value = getattr(torch.nn, name)
        if inspect.isclass(value) and issubclass(value, torch.nn.Module):
            full = f"torch.nn.{name}"
            inventory.add(full, "class", f"generated/{full}.html#{full}")
            for member, role in _own_methods(value).items():
                inventory.add(f"{full}.{member}", role, f"generated/{full}.html#{full}.{member}")
    return inventory


def skimage_inventory():
    import skimage

    inventory = Inventory("scikit-image", skimage.__version__)
    # One API page per subpackage.
    for module_name in ("skimage.feature", "skimage.transform"):
        module = importlib.import_module(module_name)
        page = f"api/{module_name}.html"
        inventory.add(module_name, "module", f"{page}#module-{module_name}")
        for name in _module_names(module):
            role = _kind(_attribute(module, name))
            if role is not None:
                inventory.add(f"{module_name}.{name}", role, f"{page}#{module_name}.{name}")
    return inventory


def joblib_inventory():
    import joblib

    inventory = Inventory("joblib", joblib.__version__)
    for name in joblib.__all__:
        role = _kind(getattr(joblib, name))
        if role is not None:
            inventory.add(f"joblib.{name}", role, f"generated/joblib.{name}.html#joblib.{name}")
    return inventory


def python_inventory():
    inventory = Inventory("Python", ".".join(map(str, sys.version_info[:2])))
    for module_name in ("pickle", "json", "pathlib"):
        module = importlib.import_module(module_name)
        page = f"library/{module_name}.html"
        inventory.add(module_name, "module", f"{page}#module-{module_name}")
        for name in _module_names(module):
            role = _kind(getattr(module, name))
            if role is not None:
                inventory.add(f"{module_name}.{name}", role, f"{page}#{module_name}.{name}")
    return inventory


INVENTORIES = {
    "numpy": numpy_inventory,
    "scipy": scipy_inventory,
    "sklearn": sklearn_inventory,
    "skorch": skorch_inventory,
    "matplotlib": matplotlib_inventory,
    "torch": torch_inventory,
    "skimage": skimage_inventory,
    "joblib": joblib_inventory,
    "python": python_inventory,
}


def main():
    for key, build in INVENTORIES.items():
        inventory = build()
        n_entries = inventory.write(HERE / f"{key}.inv")
        print(f"{key}.inv: {inventory.project} {inventory.version}, {n_entries} objects")


if __name__ == "__main__":
    main()
