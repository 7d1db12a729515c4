"""The landing page and the gallery say what the package does and what they show: every
capability the README lists is on the landing page, linked to its user-guide page, and the
real-data example says when a synthetic pair stands in for the data it lacks."""

import contextlib
import io
import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# The README's capabilities beyond the sweep, the model and the experiment, and the label of
# the user-guide page that holds each.
CAPABILITIES = {
    "A query-adaptive length": "adaptive",
    "A coverage promise": "adaptive",
    "On a robot": "online",
    "Real routes": "real-routes",
    "Many pairs at once, on Dask": "benchmark",
    "VPR metrics": "vpr-metrics",
}


def test_the_landing_page_lists_every_capability_with_its_page():
    index = (ROOT / "docs" / "index.rst").read_text(encoding="utf-8")
    guide = "".join(p.read_text(encoding="utf-8") for p in (ROOT / "docs/user_guide").glob("*.rst"))
    bullets = re.findall(
        r"^- \*\*(.+?)\.\*\*(.*?)(?=^- \*\*|^\.\. |^[A-Z]\w+\n=)", index, re.M | re.S
    )
    found = {title: text for title, text in bullets}
    for title, label in CAPABILITIES.items():
        assert title in found, title
        assert f":ref:`{label}`" in found[title], title
        assert f".. _{label}:" in guide, label


@pytest.mark.slow
def test_the_nordland_example_says_when_a_synthetic_pair_stands_in(tmp_path):
    source = (ROOT / "examples" / "plot_10_real_nordland.py").read_text(encoding="utf-8")
    docstring, load = source.split("\n# %%")[:2]
    assert "a **synthetic pair stands in**" in docstring
    printed = io.StringIO()
    # Run the loading cell where no shared data folder is next to the working folder.
    (tmp_path / "examples").mkdir()
    here = os.getcwd()
    os.chdir(tmp_path / "examples")
    try:
        namespace = {}
        with contextlib.redirect_stdout(printed):
            exec(compile(load, "plot_10_real_nordland.py", "exec"), namespace)
    finally:
        os.chdir(here)
    output = printed.getvalue()
    assert output.startswith("SYNTHETIC STAND-IN: the Nordland images were not found")
    assert namespace["name"] == "synthetic stand-in, not Nordland"
    assert "synthetic stand-in, not Nordland: 1788 queries x 512 features" in output
