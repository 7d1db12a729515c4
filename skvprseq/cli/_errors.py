"""The error of the ``skvprseq`` command that is the user's to fix."""


class CommandError(Exception):
    """A problem with the user's input, reported as one line."""
