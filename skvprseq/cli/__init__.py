"""The ``skvprseq`` command: the paper's protocol from a terminal (demo, evaluate, sweep), on
many traverse pairs of a TOML file over Dask (benchmark), and online localization of a
traverse (localize).

It parses (:mod:`._options`, every option declared once), claims its output folder
(:mod:`._output`), reads its inputs (:mod:`._inputs`), calls the public API
(:mod:`._commands`; :mod:`._benchmark` for benchmark, :mod:`._models` for the saved models)
and turns failures into exit statuses (:mod:`._main`).
"""

from ._commands import FIGURES
from ._main import main
from ._options import build_parser

__all__ = ["FIGURES", "build_parser", "main"]
