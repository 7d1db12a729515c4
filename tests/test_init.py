"""What ``import skvprseq`` loads: the engine, the estimators and the evaluation need numpy,
scipy and scikit-learn only; torch and skorch load with the first name that needs them, and
matplotlib with the first figure. Each check runs in a fresh interpreter."""

import subprocess
import sys
import textwrap

import pytest


def run(code):
    result = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    return result.stdout.split()


def test_importing_skvprseq_does_not_import_matplotlib():
    assert run("import sys, skvprseq; print('matplotlib' in sys.modules)") == ["False"]


@pytest.mark.slow
def test_importing_skvprseq_and_a_sweep_do_not_import_torch_or_skorch():
    printed = run(
        """
        import sys

        import numpy as np

        import skvprseq
        import skvprseq.datasets, skvprseq.engine, skvprseq.evaluation, skvprseq.model


        def heavy():
            return sorted({name.split(".")[0] for name in sys.modules} & {"torch", "skorch"})


        assert "torch" not in sys.modules
        print(heavy())
        rng = np.random.default_rng(0)
        reference = rng.random((60, 8))
        query = reference + 0.05 * rng.random((60, 8))
        sweep = skvprseq.sequence_sweep(
            query,
            reference,
            skvprseq.ground_truth_from_tolerance(60),
            skvprseq.make_chunks(60, size=20, step=10),
            lengths=[1, 3],
            progress=False,
        )
        print(sweep.recall.shape, heavy())
        # The neural names load torch on first use.
        skvprseq.SeqLengthRegressor
        print(heavy())
        """
    )
    assert printed == ["[]", "(5,", "2)", "[]", "['skorch',", "'torch']"]


@pytest.mark.parametrize("name", ["LeakyReLUMSELoss", "SeqLengthMLP", "SeqLengthRegressor"])
def test_the_lazy_names_are_listed_and_found(name):
    import skvprseq
    import skvprseq.model

    assert name in skvprseq.__all__ and name in dir(skvprseq) and name in dir(skvprseq.model)
    assert getattr(skvprseq, name) is getattr(skvprseq.model, name)
    assert getattr(skvprseq, name).__module__ == "skvprseq.model._neural"


def test_public_names_are_sorted_and_unknown_names_raise():
    import skvprseq

    assert skvprseq.__all__ == sorted(skvprseq.__all__)
    with pytest.raises(AttributeError, match="module 'skvprseq' has no attribute 'Nope'"):
        _ = skvprseq.Nope


def test_every_public_name_of_the_core_subpackages_is_importable_from_skvprseq():
    """README: the engine's, model's, evaluation's and online localizer's public names are
    importable from ``skvprseq``; the datasets' and the Displays' keep their namespaces."""
    import skvprseq
    import skvprseq.datasets
    import skvprseq.plotting

    for subpackage in ("engine", "model", "evaluation", "online"):
        module = getattr(skvprseq, subpackage)
        for name in module.__all__:
            assert name in skvprseq.__all__, (subpackage, name)
            assert getattr(skvprseq, name) is getattr(module, name)
    for module in (skvprseq.datasets, skvprseq.plotting):
        kept_apart = set(module.__all__) - set(skvprseq.__all__)
        assert kept_apart, module.__name__
        for name in kept_apart:
            assert not hasattr(skvprseq, name), name


def test_the_version_is_written_once():
    # pyproject.toml reads the version from skvprseq.__version__, a literal setuptools reads
    # without importing the package: the metadata of a build and the package say the same.
    import ast
    import tomllib
    from pathlib import Path

    from packaging.version import Version

    import skvprseq

    root = Path(__file__).resolve().parent.parent
    pyproject = tomllib.loads((root / "pyproject.toml").read_text())
    assert "version" not in pyproject["project"] and "version" in pyproject["project"]["dynamic"]
    assert pyproject["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "skvprseq.__version__"}
    literals = [
        node.value.value
        for node in ast.parse((root / "skvprseq" / "__init__.py").read_text()).body
        if isinstance(node, ast.Assign)
        and [getattr(target, "id", None) for target in node.targets] == ["__version__"]
        and isinstance(node.value, ast.Constant)
    ]
    assert literals == [skvprseq.__version__]
    assert str(Version(skvprseq.__version__)) == skvprseq.__version__
    # And setuptools, where installed (it builds the package), expands it to that.
    pyprojecttoml = pytest.importorskip("setuptools.config.pyprojecttoml")
    expanded = pyprojecttoml.read_configuration(root / "pyproject.toml", expand=True)
    assert expanded["project"]["version"] == skvprseq.__version__
