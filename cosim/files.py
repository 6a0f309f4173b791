"""Input files are regular files of bounded size: what a loader may open and read.

Every file the master and the application read as input (a scenario, a system file, a
campaign, an SSP, an FMU, a measured profile) is checked here first. A path that is a
device (``/dev/zero``), a FIFO or a socket, or a symlink to one, is refused at once,
saying what it is: opening a FIFO would block until a writer comes, and reading
``/dev/zero`` would never end. A file past its size limit is refused before it is read.

Call order::

    why = file_problem(path, "scenario", MAX_TEXT_BYTES)   # None, or why it cannot be read
    text = read_text(path, "scenario")                     # the text, or SystemFileError

The check opens the path without blocking (``O_NONBLOCK``) and looks at what it opened
(``fstat``), so a path swapped between the check and the read is still seen as it is.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import SystemFileError

#: the largest text input (a scenario, a system or campaign file): 64 MiB, some 3e6
#: points of an inline table, more than :data:`atvsim.profiles.MAX_SAMPLES` allows
MAX_TEXT_BYTES = 64 << 20

_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
)


def _size(n: float) -> str:
    for unit, scale in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{int(n)} B"


def what_it_is(mode: int) -> str:
    """What a file of ``st_mode`` ``mode`` is, when not a regular file ("a FIFO (named pipe)")."""
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def _describe(path: Path, mode: int) -> str:
    target = f" ({os.path.realpath(path)})" if path.is_symlink() else ""
    return f"is {what_it_is(mode)}{target}, not a regular file"


def _open(path: Path, kind: str, limit: int | None) -> tuple[int | None, str | None]:
    """(descriptor, None) of the regular file ``path``, or (None, why not)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        dangling = " (a symlink to a missing file)" if path.is_symlink() else ""
        return None, f"no such {kind} file{dangling}"
    except OSError as err:
        return None, f"cannot be opened: {err.strerror or err}"
    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode):
        os.close(fd)
        return None, f"{_describe(path, info.st_mode)}; nothing was read"
    if limit is not None and info.st_size > limit:
        os.close(fd)
        return None, (
            f"is {_size(info.st_size)}, more than the limit of {_size(limit)} for a {kind} file; "
            "nothing was read"
        )
    return fd, None


def file_problem(path: Path | str, kind: str, limit: int | None = None) -> str | None:
    """Why ``path`` cannot be read as a ``kind`` file (missing, a folder, a device, a FIFO,
    a socket, past ``limit`` bytes), or None when it is a regular file within the limit.
    The text follows the path: ``f"{path}: {why}"``."""
    fd, why = _open(Path(path), kind, limit)
    if fd is not None:
        os.close(fd)
    return why


def check_file(path: Path | str, kind: str, limit: int | None = None) -> None:
    """Raise :class:`~cosim.errors.SystemFileError` when :func:`file_problem` finds one."""
    why = file_problem(path, kind, limit)
    if why is not None:
        raise SystemFileError(f"{path}: {why}")


def read_text(path: Path | str, kind: str, limit: int = MAX_TEXT_BYTES) -> str:
    """The UTF-8 text of the regular file ``path`` of at most ``limit`` bytes.

    Raises SystemFileError: missing, not a regular file, too large, unreadable, not UTF-8.
    """
    path = Path(path)
    fd, why = _open(path, kind, limit)
    if fd is None:
        raise SystemFileError(f"{path}: {why}")
    try:
        with os.fdopen(fd, "rb") as f:
            data = f.read(limit + 1)  # a file grown since the check is cut, and refused
    except OSError as err:
        raise SystemFileError(f"{path}: cannot be read: {err}") from err
    if len(data) > limit:
        raise SystemFileError(f"{path}: more than the limit of {_size(limit)} for a {kind} file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise SystemFileError(f"{path}: cannot be read: {err}") from err
