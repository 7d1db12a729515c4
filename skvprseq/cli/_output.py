"""The output folder of a command: claimed before any work, kept only if the command succeeds."""

import os
import shutil
import signal
import socket
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from ._errors import CommandError

MARKER = ".skvprseq-running"
# Signals held back while a failed run removes what it wrote, so that a second Ctrl-C or
# SIGTERM cannot leave half of it behind.
_CLEANUP_SIGNALS = {
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
}


@contextmanager
def _signals_held():
    if not hasattr(signal, "pthread_sigmask"):  # Windows
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _CLEANUP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _owner_text():
    return f"{os.getpid()}\n{socket.gethostname()}\n"


def _owner_gone(text):
    """Whether the run that wrote the marker ``text`` has ended (False when unsure)."""
    try:
        pid, host = text.split()
        pid = int(pid)
    except ValueError:
        return False  # not a marker this version wrote: nothing to tell
    # A process of another machine (a shared file system) cannot be checked; on Windows,
    # os.kill(pid, 0) would end the process instead of probing it.
    if host != socket.gethostname() or os.name == "nt":
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False  # alive, another user's
    return False


def _owner_pid(text):
    return text.split()[0] if text.split() else None


class _Taken(Exception):
    """The folder cannot be claimed; the message says why."""


class OutputFolder:
    """Claim a command's output folder; on failure or interruption, leave nothing behind.

    Claiming creates the folder, with its missing parents (``mkdir`` fails if another run
    made it first), or, for an existing empty folder, a marker file in it, created
    exclusively: of two runs given the same ``--out``, one stops at once, before any work.
    The marker holds the process id and host of the run, so that a marker left by a run
    that was killed (SIGKILL, a power cut) is recognized once that process is gone, and the
    folder taken over: its partial output is removed. If the command fails or is
    interrupted, everything written in the folder goes, and so do the folder and the
    parents it created, so that a run leaves a complete result or nothing.

    A command whose folder keeps more (the benchmark's finished pairs) subclasses it and
    says which folders it claims (:meth:`_claim_unmarked`) and what a failed or killed run
    leaves (:meth:`_remove_output`, :meth:`_remove_partial_output`).

    Parameters
    ----------
    requested : path or None
        ``--out``; None makes ``skvprseq-<command>-<date-time>`` (``-2``, ``-3``, ... when
        taken) in the working folder.
    command : str
    """

    # What taking over a killed run's folder does with what it wrote, as the run says it.
    TAKE_OVER = "removing its partial output"

    def __init__(self, requested, command):
        self.requested, self.command = requested, command
        self.folder, self._created = None, []

    def __enter__(self):
        if self.requested is not None:
            try:
                self._claim(Path(self.requested))
            except _Taken as taken:
                message = f"{taken}; choose another --out (nothing is overwritten)"
                raise CommandError(message) from None
            return self.folder
        stamp = f"skvprseq-{self.command}-{time.strftime('%Y%m%d-%H%M%S')}"
        for suffix in ("", *(f"-{n}" for n in range(2, 100))):
            try:
                self._claim(Path(stamp + suffix))
            except _Taken:
                continue
            return self.folder
        raise CommandError(f"could not create an output folder {stamp}-N; pass --out")

    def __exit__(self, kind, error, traceback):
        with _signals_held():
            if kind is not None:
                self._remove_output()
            else:
                (self.folder / MARKER).unlink(missing_ok=True)
        return False

    def _claim(self, folder):
        missing = [path for path in (folder, *folder.parents) if not path.exists()]
        try:
            folder.mkdir(parents=True)
        except FileExistsError:
            self.folder = folder
            self._claim_existing(folder)
            return
        except OSError as error:
            raise CommandError(f"cannot create the output folder {folder}: {error}") from None
        self.folder, self._created = folder, missing  # the folder, then the parents it needed
        self._mark()

    def _mark(self):
        try:
            descriptor = os.open(self.folder / MARKER, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            raise _Taken(f"another run claimed output folder {self.folder} first") from None
        except OSError as error:
            if self._created:
                self._remove_output()
            raise CommandError(
                f"cannot write in the output folder {self.folder}: {error}"
            ) from None
        with os.fdopen(descriptor, "w", encoding="utf-8") as file:
            file.write(_owner_text())

    def _claim_existing(self, folder):
        if not folder.is_dir():
            raise _Taken(f"--out {folder} is a file, not a folder")
        marker = folder / MARKER
        try:
            owner = marker.read_text(encoding="utf-8")
        except FileNotFoundError:
            self._claim_unmarked(folder)
            return
        if not _owner_gone(owner):
            process = f" (process {_owner_pid(owner)})" if _owner_pid(owner) else ""
            raise _Taken(
                f"output folder {folder} is in use: another run{process} is writing it (if "
                f"no run is, remove {marker})"
            )
        self._take_over(folder, marker, owner)

    def _claim_unmarked(self, folder):
        """Claim an existing folder that no run marked: only an empty one."""
        if any(folder.iterdir()):
            raise _Taken(f"output folder {folder} already exists and is not empty")
        self._mark()

    def _take_over(self, folder, marker, owner):
        """Move the stale marker aside, atomically: of two runs taking over, one wins."""
        aside = folder / f"{MARKER}-stale-{os.getpid()}"
        try:
            os.rename(marker, aside)
        except FileNotFoundError:
            raise _Taken(f"another run is taking over output folder {folder}") from None
        if aside.read_text(encoding="utf-8") != owner:
            # Another run took it over between our reading and moving the marker: give its
            # marker back.
            os.rename(aside, marker)
            raise _Taken(f"output folder {folder} is in use: another run is writing it")
        try:
            # While no marker is there, a run may claim the folder as unmarked: then this
            # one is second.
            self._mark()
        finally:
            aside.unlink()
        print(
            f"skvprseq {self.command}: taking over {folder} from process {_owner_pid(owner)}, "
            f"which is gone; {self.TAKE_OVER}",
            file=sys.stderr,
        )
        self._remove_partial_output()

    def _remove_partial_output(self):
        """What a killed run wrote in the folder this run took over: all of it."""
        self._remove_contents(keep=MARKER)

    def _remove_contents(self, keep=None):
        for item in self.folder.iterdir():
            if item.name == keep:
                continue
            shutil.rmtree(item) if item.is_dir() and not item.is_symlink() else item.unlink()

    def _remove_output(self):
        """What a failed run leaves: nothing, not even the folder and parents it created."""
        if not self._created:
            self._remove_contents()
            return
        shutil.rmtree(self.folder, ignore_errors=True)
        for parent in self._created[1:]:
            try:
                parent.rmdir()  # only while empty: another run may have written there since
            except OSError:
                break
