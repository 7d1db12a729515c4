"""Sphinx configuration of the skvprseq documentation.

Build (from the repository root, after ``pip install -e ".[docs]"``)::

    sphinx-build -W --keep-going -b html docs docs/_build/html
"""

import re
from pathlib import Path

from sphinx.util import logging

import skvprseq
import skvprseq.datasets
import skvprseq.plotting

DOCS = Path(__file__).resolve().parent

project = "skvprseq"
author = "The skvprseq developers"
copyright = "2024-2026, The skvprseq developers"
release = skvprseq.__version__
version = re.match(r"\d+\.\d+", release).group(0)

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.intersphinx",
    # Equations are typeset by MathJax, loaded from its CDN when a page is viewed (offline,
    # they show as TeX source).
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
]

templates_path = ["_templates"]
exclude_patterns = ["_build", "_inventories"]
# Every cross-reference must resolve, to this build or to the inventories below.
nitpicky = True

# -- API pages --------------------------------------------------------------------------------
autosummary_generate = True
autodoc_default_options = {"members": True, "inherited-members": True}
autodoc_typehints = "none"
# The class template lists the methods through autodoc; numpydoc's own member tables would
# document them a second time.
numpydoc_show_class_members = False
# An override without a docstring (SeqLengthMLP.forward) would show torch's text instead.
autodoc_inherit_docstrings = False

# -- Docstring validation ---------------------------------------------------------------------
# numpydoc checks every docstring autodoc renders; under -W a failed check fails the build.
# tests/test_docstrings.py runs the same checks (read from here) over every public name.
numpydoc_validation_checks = {
    "GL08",  # a public object without a docstring
    "PR01",  # a parameter the signature has and the docstring does not document
    "PR02",  # a documented parameter the signature does not have
    "PR03",  # parameters documented out of the signature's order
    "PR04",  # a parameter without a type
    "PR05",  # a parameter type ending with a period
    "PR06",  # "integer"/"boolean"/"string" where "int"/"bool"/"str" is meant
    "PR07",  # a parameter without a description (share one as `a, b : type`)
    "PR08",  # a parameter description that does not start with a capital letter
    "PR09",  # a parameter description that does not end with a period
    "PR10",  # "a: type" where numpydoc needs "a : type"
    "RT04",  # a return description that does not start with a capital letter
    "SS05",  # a summary in the third person ("Returns") instead of the imperative
}
# The result objects the library builds (users read their fields, never construct them)
# list their fields under Attributes, where a reader of a result looks for them, so PR01
# (constructor parameters missing from a Parameters section) does not apply. A class whose
# docstring has no Parameters section has nothing else for numpydoc to check but its summary;
# tests/test_docstrings.py runs the other checks on these docstrings and checks that their
# Attributes name every dataclass field.
RESULT_OBJECTS = [
    "skvprseq.BenchmarkResult",
    "skvprseq.Chunks",
    "skvprseq.LocalizationResult",
    "skvprseq.OnlineMatch",
    "skvprseq.PairFailure",
    "skvprseq.PairResult",
    "skvprseq.ProtocolReport",
    "skvprseq.ReportRow",
    "skvprseq.SweepResult",
    "skvprseq.VPRMetrics",
    "skvprseq.datasets.TraversePair",
]
# OnlineLocalizer's read-only attributes are properties made from lambdas: numpydoc 1.11 finds
# an object's source line by looking for "def" or "class" and raises StopIteration on a
# lambda, which aborts the build. Their docstrings are one-line descriptions with no
# parameters, which the checks above have nothing to say about.
LAMBDA_PROPERTIES = [
    f"skvprseq.OnlineLocalizer.{name}"
    for name, value in vars(skvprseq.OnlineLocalizer).items()
    if isinstance(value, property) and value.fget.__name__ == "<lambda>"
]
numpydoc_validation_exclude = {
    *(rf"^{re.escape(name)}$" for name in RESULT_OBJECTS),
    *(rf"^{re.escape(name)}$" for name in LAMBDA_PROPERTIES),
}

# -- Links to other projects ------------------------------------------------------------------
# Intersphinx normally downloads each project's objects.inv; the machines this project is
# built on (developers' and CI's) have no internet access except package registries, and
# `sphinx-build -W` turns a failed download into an error. So the inventories are read from
# small files in _inventories/, written by _inventories/make_inventories.py by introspecting
# the installed packages with each project's documentation layout. The links still point at
# the projects' real documentation: the first element of each pair is the base URL.
intersphinx_mapping = {
    "python": ("https://docs.python.org/3/", "_inventories/python.inv"),
    "numpy": ("https://numpy.org/doc/stable/", "_inventories/numpy.inv"),
    "scipy": ("https://docs.scipy.org/doc/scipy/", "_inventories/scipy.inv"),
    "sklearn": ("https://scikit-learn.org/stable/", "_inventories/sklearn.inv"),
    "skorch": ("https://skorch.readthedocs.io/en/stable/", "_inventories/skorch.inv"),
    "matplotlib": ("https://matplotlib.org/stable/", "_inventories/matplotlib.inv"),
    "torch": ("https://docs.pytorch.org/docs/stable/", "_inventories/torch.inv"),
    "joblib": ("https://joblib.readthedocs.io/en/stable/", "_inventories/joblib.inv"),
    "skimage": ("https://scikit-image.org/docs/stable/", "_inventories/skimage.inv"),
}

# -- Gallery ----------------------------------------------------------------------------------
# Code links in the examples come from this build (skvprseq's own pages) and from the
# intersphinx inventories above; sphinx-gallery >= 0.22 no longer reads "reference_url".
sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    # Files are numbered in reading order: plot_01_quickstart.py, plot_02_..., ...
    "within_subsection_order": "sphinx_gallery.sorting.FileNameSortKey",
    "doc_module": ("skvprseq",),
    "backreferences_dir": "gen_modules/backreferences",
    "remove_config_comments": True,
    # The displays and matplotlib objects a cell ends with draw figures; their repr is noise.
    "ignore_repr_types": r"matplotlib\.|skvprseq\.plotting\.",
    "show_memory": False,
    "min_reported_time": 1,
    # Examples in as many processes as sphinx-build -j gives (make docs: -j auto); those
    # that start Dask workers (processes of their own, which a worker process cannot have)
    # say `# sphinx_gallery_parallel = False` and run in the main process.
    "parallel": True,
}

# -- HTML ---------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"skvprseq {release}"
html_theme_options = {
    "navbar_align": "left",
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version", "theme-version"],
}
html_sidebars = {"index": [], "changelog": []}
html_show_sourcelink = False

# -- Drift check: every public name has an API page ---------------------------------------------
PUBLIC = {
    "skvprseq": skvprseq.__all__,
    "skvprseq.datasets": skvprseq.datasets.__all__,
    "skvprseq.plotting": skvprseq.plotting.__all__,
}


def _check_api_lists_every_public_name(app):
    """Warn (an error under -W) for a public name that api.rst does not list, and vice versa."""
    logger = logging.getLogger(__name__)
    listed, module = set(), None
    for line in (DOCS / "api.rst").read_text(encoding="utf-8").splitlines():
        current = re.match(r"\.\. currentmodule:: (\S+)", line)
        if current:
            module = current.group(1)
        entry = re.fullmatch(r"   ([A-Za-z_][A-Za-z0-9_]*)", line)
        if entry and module in PUBLIC:
            listed.add(f"{module}.{entry.group(1)}")
    public = {f"{module}.{name}" for module, names in PUBLIC.items() for name in names}
    for name in sorted(public - listed):
        logger.warning(f"api.rst does not list the public name {name}")
    for name in sorted(listed - public):
        logger.warning(f"api.rst lists {name}, which is not in its module's __all__")


# Methods a class inherits from scikit-learn that its users call; everything else inherited
# from scikit-learn or torch (set_output, get_metadata_routing, set_*_request, the methods of
# torch.nn.Module) is documented by those projects, whose docstrings refer to labels of their
# own user guides.
INHERITED_API = {
    "fit_transform",
    "get_feature_names_out",
    "get_params",
    "get_support",
    "inverse_transform",
    "set_params",
    "transform",
}


def _skip_third_party_members(app, what, name, obj, skip, options):
    if what != "class" or skip:
        return None
    defined_in = getattr(getattr(obj, "fget", obj), "__module__", None) or ""
    if defined_in.split(".")[0] != "skvprseq" and name not in INHERITED_API:
        return True
    return None


def setup(app):
    app.connect("builder-inited", _check_api_lists_every_public_name)
    app.connect("autodoc-skip-member", _skip_third_party_members)
