"""Output folders that cannot be mixed up: one writer at a time, no earlier results left
beside new ones, no input read from where the results go.

Call order::

    with hold_folder(outdir, "a run", results=RESULT_FILES, inputs=paths) as held:
        ...                     # held.moved: the earlier run's files moved to previous/
    # the lock is released (and by the OS, if the process dies)

A folder is held through an exclusive ``flock`` on ``FOLDER/.atvsim.lock``, which holds
the holder's PID and command. A second process asking for it is refused at once with
:class:`~cosim.errors.OutputFolderInUseError` naming that process. Within one process a
folder may be held again (the CLI holds a run's folder around the run and its plot, and
the execution holds it too): the holds nest, and only the outermost moves files aside.

Without ``fcntl`` (Windows) no lock is taken; the rest applies.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import sys
import tempfile
import time
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from .blackbox import supervisor_pid
from .errors import OutputFolderError, OutputFolderInUseError, OutputWriteError

try:
    import fcntl
except ImportError:  # Windows: no advisory locks of this kind
    fcntl = None  # type: ignore[assignment]

#: the lock file of a held folder (kept after release: removing it would race a waiter)
LOCK_NAME = ".atvsim.lock"
#: where an earlier run's files are moved, inside the folder (one run back)
PREVIOUS = "previous"
#: the files a run of the master writes into its folder
RESULT_FILES = ("results.csv", "results.parquet", "results.units.json", "events.jsonl", "summary.json")


@dataclass
class Held:
    """This process's hold on a folder: the open lock file, how many holds nest, and the
    earlier files the outermost hold moved to :data:`PREVIOUS`."""

    folder: Path
    fd: int | None
    depth: int = 1
    moved: list[str] = field(default_factory=list)

    @property
    def note(self) -> str:
        """The summary's sentence about the files moved aside ("" when none)."""
        if not self.moved:
            return ""
        moved = ", ".join(self.moved)
        return f"the results of an earlier run in this folder ({moved}) were moved to {PREVIOUS}/"


_HELD: dict[Path, Held] = {}


def _command() -> str:
    return " ".join([Path(sys.argv[0]).name if sys.argv and sys.argv[0] else "python", *sys.argv[1:]])


def _holder(lock: Path) -> str:
    """Who holds ``lock``, in words, from what it wrote there."""
    try:
        info = json.loads(lock.read_text(encoding="utf-8"))
        return f"process {info['pid']} ({info['command']}, since {info['since']})"
    except (OSError, ValueError, KeyError, TypeError):
        return "another process (it has not written its PID yet)"


def _lock(folder: Path, what: str) -> int | None:
    """Open and lock ``folder``'s lock file; the fd, or None without ``fcntl``."""
    if fcntl is None:
        return None
    lock = folder / LOCK_NAME
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as err:
        raise OutputWriteError(lock, err) from err
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise OutputFolderInUseError(
            f"{what} '{folder}' is in use by {_holder(lock)}: wait for it to end, or give another folder"
        ) from None
    except OSError as err:
        os.close(fd)
        raise OutputWriteError(lock, err) from err
    # under a supervisor (atvsim run), the process the user started is the one to name
    pid = supervisor_pid() or os.getpid()
    info = {"pid": pid, "command": _command(), "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    with contextlib.suppress(OSError):  # a full disk: the lock holds, only its holder's name is missing
        os.ftruncate(fd, 0)
        os.write(fd, json.dumps(info).encode())
    return fd


def _check_inputs(folder: Path, inputs: Iterable[Path | str], what: str) -> None:
    """Refuse an input file that lies inside ``folder``: the run would overwrite it, or move
    it aside, while it is still the input."""
    inside = []
    root = folder.resolve()
    for path in inputs:
        full = Path(path).resolve()
        if full == root or root in full.parents:
            inside.append(str(path))
    if inside:
        raise OutputFolderError(
            f"{what} '{folder}' holds this run's input {', '.join(repr(p) for p in inside)}: the run "
            "would overwrite or move it while reading it; give another output folder, or copy the input out"
        )


def _move_aside(folder: Path, names: Sequence[str]) -> list[str]:
    """Move ``names`` present in ``folder`` into ``folder/previous/`` (after removing those
    names there: ``previous/`` holds one earlier run, never a mix); the names moved."""
    present = [n for n in names if (folder / n).is_file() or (folder / n).is_symlink()]
    if not present:
        return []
    previous = folder / PREVIOUS
    try:
        previous.mkdir(exist_ok=True)
        for name in names:
            old = previous / name
            if old.is_file() or old.is_symlink():
                old.unlink()
        for name in present:
            os.replace(folder / name, previous / name)
    except OSError as err:
        raise OutputWriteError(getattr(err, "filename", None) or previous, err) from err
    return present


def make_folder(folder: Path, what: str = "output folder") -> None:
    """Make ``folder`` (and its parents) and write a file in it, so that a folder that
    cannot take the results is refused before anything runs: :class:`OutputFolderError`
    (exit 3) saying what the path is; :class:`OutputWriteError` (exit 6) for a name too
    long or a full disk."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".atvsim-probe-") as probe:
            probe.write(b"atvsim")
            probe.flush()
    except OSError as err:
        if err.errno in (errno.ENAMETOOLONG, errno.ENOSPC, errno.EDQUOT, errno.EIO):
            raise OutputWriteError(folder, err) from err
        raise OutputFolderError(f"{what} '{folder}': {_why_not_a_folder(folder, err)}") from err


def _why_not_a_folder(path: Path, err: OSError) -> str:
    """What is wrong with ``path`` as an output folder, in words."""
    if path.exists() and not path.is_dir():
        return "it is a file, not a folder; give -o a folder (it is made if missing)"
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                return f"'{parent}' is a file, so no folder can be made under it"
            break
    if isinstance(err, PermissionError):
        return "it cannot be written here (permission denied); give -o a folder you can write"
    return f"it cannot be made or written ({err.strerror or err}); give -o a folder on a writable disk"


@contextmanager
def hold_folder(
    folder: Path | str,
    what: str = "output folder",
    results: Sequence[str] = (),
    inputs: Iterable[Path | str] = (),
) -> Iterator[Held]:
    """Hold ``folder`` (made if missing) for this process, as a context manager: refuse it
    if another process holds it, refuse ``inputs`` inside it, and move the files of
    ``results`` an earlier run left there to ``previous/``. ``what`` names the folder in
    messages ("output folder", "campaign store").

    Raises:
        OutputFolderInUseError: another process holds the folder (exit 3).
        OutputFolderError: an input lies inside it (exit 3).
        OutputWriteError: the lock file cannot be made, or a file moved (exit 6).
    """
    folder = Path(folder)
    make_folder(folder, what)
    key = folder.resolve()
    held = _HELD.get(key)
    if held is not None:  # this process holds it already: nest
        _check_inputs(folder, inputs, what)
        held.depth += 1
        try:
            yield held
        finally:
            held.depth -= 1
        return
    _check_inputs(folder, inputs, what)
    fd = _lock(folder, what)
    held = Held(folder, fd)
    _HELD[key] = held
    try:
        held.moved = _move_aside(folder, results)
        yield held
    finally:
        del _HELD[key]
        if fd is not None:
            os.close(fd)  # releases the lock


@contextmanager
def take_over(folder: Path | str) -> Iterator[bool]:
    """Hold ``folder``'s lock (not moving anything) while a supervisor completes the
    outputs of its child, which the child's death released: True if held, False if
    another process took the folder meanwhile (its files are then not touched)."""
    folder = Path(folder)
    try:
        fd = _lock(folder, "output folder") if folder.is_dir() else None
    except (OutputFolderInUseError, OutputWriteError):
        yield False
        return
    try:
        yield True
    finally:
        if fd is not None:
            os.close(fd)


def held_note(folder: Path | str) -> str:
    """:attr:`Held.note` of this process's hold on ``folder`` ("" when not held)."""
    held = _HELD.get(Path(folder).resolve())
    return held.note if held is not None else ""
