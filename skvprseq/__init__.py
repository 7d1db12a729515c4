"""skvprseq: learn, per place, how long a visual place recognition sequence must be.

An implementation of Malone, Vora, Peynot and Milford, "Dynamically Modulating Visual
Place Recognition Sequence Length For Minimum Acceptable Performance Scenarios"
(IROS 2024), as scikit-learn estimators. Data flows one way: descriptors -> chunks ->
sweep -> (windows, recall table) -> estimators -> metrics and report, through the
subpackages ``engine``, ``model`` and ``evaluation``; ``plotting`` draws, ``datasets``
provides, and ``online`` localizes a robot frame by frame.

The public names of those subpackages (their ``__all__``) are importable from here; each
loads its subpackage on first use, so ``import skvprseq`` is quick and imports neither
scikit-learn nor torch, and the names that need torch (the loss, the network, the regressor)
load it only when used.
"""

import importlib

__version__ = "0.1.0.dev0"

# The modules whose public names (their ``__all__``) are importable from here, in the order
# they are searched; each is imported only when one of its names is first asked for.
_API_MODULES = ("engine", "model", "evaluation", "online", "datasets._descriptors")
_SUBPACKAGES = ("cli", "datasets", "engine", "evaluation", "model", "online", "plotting")


def _api_module(name):
    return importlib.import_module(f".{name}", __name__)


def __getattr__(name):
    if name == "__all__":
        return sorted(n for module in _API_MODULES for n in _api_module(module).__all__)
    for module in _API_MODULES:
        home = _api_module(module)
        if name in home.__all__:
            value = getattr(home, name)
            globals()[name] = value  # later look-ups skip this function
            return value
    if name in _SUBPACKAGES:
        return _api_module(name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted({*globals(), *__getattr__("__all__"), *_SUBPACKAGES})
