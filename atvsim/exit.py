"""Leaving a process without the shared libraries' destructors.

pythonfmu 0.7.0's prebuilt FMU wrapper frees part of the embedded interpreter's state in
a static destructor, after which its own ``finalizePythonInterpreter`` (run by
``_dl_fini`` at exit) reads it: a use-after-free at the exit of every process that loaded
the plant FMU (valgrind: "Invalid read ... finalizePythonInterpreter"). The way around is
to leave with ``os._exit`` once Python's own exit handlers have run:

- the ``atvsim`` command: :func:`exit_without_destructors` after ``main`` (``atvsim.cli.entry``);
- a process that exits by itself, such as a Dask worker: :func:`at_exit_skip_destructors`
  once, and its normal exit then ends the same way (exit status 0).

``tests/test_clean_exit.py`` runs both under valgrind.
"""

from __future__ import annotations

import atexit
import os
import sys
from typing import NoReturn

_INSTALLED = False


def exit_without_destructors(code: int) -> NoReturn:
    """Run Python's exit handlers, flush stdout and stderr, and end the process with ``code``."""
    try:
        atexit._run_exitfuncs()  # what the interpreter's shutdown would run first
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(code)


def _at_exit() -> None:
    atexit.unregister(_at_exit)  # the others run now, then this process ends
    exit_without_destructors(0)


def at_exit_skip_destructors() -> None:
    """Make this process's normal exit skip the libraries' destructors (idempotent).

    Registered last, the handler runs first at exit: it runs every other handler itself,
    then leaves with ``os._exit(0)``. Only for processes whose exit status says nothing
    (a worker): a script's own ``sys.exit(code)`` would end with 0."""
    global _INSTALLED
    if not _INSTALLED:
        atexit.register(_at_exit)
        _INSTALLED = True
