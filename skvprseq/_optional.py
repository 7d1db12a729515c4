"""Optional dependencies, imported when first needed, with the install command when missing."""

import importlib

# Top-level module -> (the package that provides it, the extra of skvprseq that installs it).
PACKAGES = {
    "PIL": ("Pillow", "io"),
    "h5py": ("h5py", "io"),
    "safetensors": ("safetensors", "io"),
    "skimage": ("scikit-image", "io"),
    "matplotlib": ("matplotlib", "plot"),
    "faiss": ("faiss-cpu", "ann"),
    "distributed": ("dask[distributed]", "distributed"),
}


def import_optional(module, purpose):
    """Import ``module`` or raise an ImportError that says what needs it and how to install it.

    >>> import_optional("numpy", "arrays").__name__
    'numpy'
    """
    try:
        return importlib.import_module(module)
    except ImportError as error:
        top = module.split(".")[0]
        package, extra = PACKAGES.get(top, (top, None))
        hint = f': pip install "skvprseq[{extra}]"' if extra else ""
        raise ImportError(f"{purpose} needs {package}{hint}") from error
