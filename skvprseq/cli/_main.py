"""The entry point: parse, run the command, and turn what went wrong into an exit status.

A problem with the user's input (a missing file, a bad option, a check of the library that
names its argument) ends in one line on stderr and status 1, with the hint that ``--debug``
or ``SKVPRSEQ_DEBUG=1`` shows its traceback. Anything else is a bug and is not dressed up
as a user error: it ends in its traceback. Ctrl-C, SIGTERM and SIGHUP (``timeout``,
``kill``, ``docker stop``, a closed terminal) end in one line and status 128 + the signal's
number (130, 143, 129), after the output folder was removed: a run leaves a complete result
or nothing.
"""

import os
import signal
import sys
import threading
import traceback
import warnings
from contextlib import contextmanager
from pathlib import Path

import sklearn

from .._compat import InvalidParameterError
from ._benchmark import PAIRS
from ._commands import RUNS
from ._errors import CommandError
from ._options import build_parser

# The package's own source: a ValueError, TypeError or KeyError raised there is one of its
# checks, written for the user; the same types raised inside numpy or Python are bugs.
_PACKAGE = Path(__file__).resolve().parent.parent
_SKLEARN = Path(sklearn.__file__).resolve().parent
_DEBUG_HINT = "--debug or SKVPRSEQ_DEBUG=1 shows the traceback"


class Terminated(BaseException):
    """A termination signal, raised in the main thread as Ctrl-C raises KeyboardInterrupt.

    A ``BaseException``, so that no ``except Exception`` on the way swallows it.
    """

    def __init__(self, signum):
        super().__init__(signum)
        self.signum = signum


def _left_behind(args):
    """What an interrupted command leaves: nothing, but the finished pairs of a benchmark
    (whose folder it notes in ``args.kept_in``)."""
    kept = getattr(args, "kept_in", None)
    if kept is None or not (kept / PAIRS).is_dir():
        return "nothing written"
    return f"finished pairs kept: run it again with --resume --out {kept}"


def _terminate(signum, frame):
    raise Terminated(signum)


@contextmanager
def _signals_as_exceptions():
    """SIGTERM and SIGHUP raise :class:`Terminated` while the command runs."""
    names = ("SIGTERM", "SIGHUP")
    signums = [getattr(signal, name) for name in names if hasattr(signal, name)]
    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread may set handlers (a test runner's worker thread)
        return
    previous = {signum: signal.signal(signum, _terminate) for signum in signums}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def debugging(args=None):
    """Whether errors show their traceback: ``--debug``, or SKVPRSEQ_DEBUG set (not to 0)."""
    if getattr(args, "debug", False):
        return True
    return os.environ.get("SKVPRSEQ_DEBUG", "") not in ("", "0")


def _raised_by_the_package(error):
    frames = traceback.extract_tb(error.__traceback__)
    if isinstance(error, InvalidParameterError):
        # scikit-learn's validate_params raises it from its own frames, on behalf of the
        # function it guards: the caller is the last frame outside scikit-learn.
        while frames and Path(frames[-1].filename).resolve().is_relative_to(_SKLEARN):
            frames.pop()
    return bool(frames) and Path(frames[-1].filename).resolve().is_relative_to(_PACKAGE)


def is_input_error(error):
    """Whether ``error`` reports a problem with the user's input, rather than a bug."""
    if isinstance(error, (CommandError, OSError)):
        return True  # files, folders, permissions, a full disk
    if isinstance(error, ImportError):
        return error.name is None  # a missing optional dependency, named by _optional
    if isinstance(error, (ValueError, TypeError, KeyError)):
        return _raised_by_the_package(error)
    return False


class _OneLineWarnings:
    """``warnings.showwarning`` for the command: each warning on one line, and each distinct
    message once, however many places of the package raise it."""

    def __init__(self):
        self.shown = set()

    def __call__(self, message, category, filename, lineno, file=None, line=None):
        text = str(message)
        if text not in self.shown:
            self.shown.add(text)
            print(f"skvprseq: warning: {text}", file=sys.stderr)


def main(argv=None):
    """Entry point of the ``skvprseq`` command; returns the exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program name; by default ``sys.argv[1:]``.

    Returns
    -------
    status : int
        0 on success; 1 for an error in the input; 2 for a usage error (also the status of
        ``--help``: 0); 128 + the signal's number when interrupted.
    """
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exit:  # --help, or a usage error already printed
        return exit.code
    command = f"skvprseq {args.command}"
    with warnings.catch_warnings(), _signals_as_exceptions():
        warnings.showwarning = _OneLineWarnings()
        try:
            return RUNS[args.command](args)
        except KeyboardInterrupt:
            print(f"{command}: interrupted; {_left_behind(args)}", file=sys.stderr)
            return 128 + signal.SIGINT
        except Terminated as terminated:
            name = signal.Signals(terminated.signum).name
            print(f"{command}: terminated ({name}); {_left_behind(args)}", file=sys.stderr)
            return 128 + terminated.signum
        except MemoryError:
            if debugging(args):
                raise
            print(
                f"{command}: error: out of memory; try smaller inputs, fewer lengths or a "
                f"smaller --chunk-size ({_DEBUG_HINT})",
                file=sys.stderr,
            )
            return 1
        except Exception as error:
            if debugging(args) or not is_input_error(error):
                if not debugging(args):
                    print(
                        f"{command}: unexpected {type(error).__name__}, a bug in skvprseq: "
                        "please report it with the traceback below",
                        file=sys.stderr,
                    )
                raise
            message = error.args[0] if isinstance(error, KeyError) and error.args else error
            print(f"{command}: error: {message} ({_DEBUG_HINT})", file=sys.stderr)
            return 1
