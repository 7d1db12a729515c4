"""``python -m skvprseq`` and the ``skvprseq`` command: the command line, with Ctrl-C during
its start-up (the imports of numpy, scikit-learn, ...) ending in one line, not a traceback."""

import sys


def main(argv=None):
    """Import the command line and run it; returns the exit status."""
    try:
        from .cli import main as run
    except KeyboardInterrupt:
        print("skvprseq: interrupted while starting; nothing written", file=sys.stderr)
        return 130
    return run(argv)


if __name__ == "__main__":
    sys.exit(main())
