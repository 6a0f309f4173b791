"""Shared fixtures and the test tiers.

Tiers (``pytest --tier NAME``; ``python3 dev.py test`` runs ``default``, ``--fast`` and
``--slow`` the others; an explicit ``-m`` wins over the tier):

- ``fast``: what needs neither Exudyn nor a C compiler nor a Dask cluster (markers
  ``exudyn``, ``compiler``, ``cluster``) and takes less than half a second of CPU (marker
  ``heavy`` otherwise: most start the ``atvsim`` command in a subprocess, which the
  supervisor makes two interpreters).
  Exudyn and the compiler are made unavailable (``tests/tiers/``), so a test that needs
  one and lacks its marker fails at once, saying which marker it lacks.
- ``default``: everything but the ``slow`` tests.
- ``slow``: the ``slow`` tests only (campaigns, valgrind, the browser, long runs); CI runs
  them after the default tier.
- ``all``: every test.

Scenarios build atvsim's FMUs on demand into the user's cache (``fmus/catalog.py``), keyed
by their sources and the compiler: a test run reuses what an earlier run, or the demo, built.
"""

from __future__ import annotations

import ctypes
import os
import re
import sys
from pathlib import Path

import pytest

from fmus.build import build_examples

HERE = Path(__file__).resolve().parent
FAST_BLOCKERS = HERE / "tiers" / "fast"
TIERS = {
    "fast": "not slow and not exudyn and not compiler and not cluster and not heavy",
    "default": "not slow",
    "slow": "slow",
    "all": "",
}


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--tier",
        choices=tuple(TIERS),
        default="default",
        help="which tests to run: " + "; ".join(f"{k}: {v or 'every test'}" for k, v in TIERS.items()),
    )


def pytest_configure(config: pytest.Config) -> None:
    tier = config.getoption("--tier")
    if not config.option.markexpr:
        config.option.markexpr = TIERS[tier]
    if tier == "fast":
        _without_exudyn_and_compiler()


#: a module-level mark: ``pytestmark = pytest.mark.exudyn`` (or a list holding one)
_MODULE_MARK = re.compile(r"^pytestmark\s*=.*\bpytest\.mark\.(exudyn|compiler)\b", re.MULTILINE)


def pytest_ignore_collect(collection_path: Path, config: pytest.Config) -> bool | None:
    """In the fast tier, a module marked ``exudyn`` or ``compiler`` as a whole is not even
    imported (its imports may need what the tier lacks)."""
    if config.getoption("--tier") != "fast" or collection_path.suffix != ".py":
        return None
    return True if _MODULE_MARK.search(collection_path.read_text(encoding="utf-8")) else None


def _without_exudyn_and_compiler() -> None:
    """Exudyn and the C compiler, unavailable to this process and its children."""
    sys.path.insert(0, str(FAST_BLOCKERS))
    path = [str(FAST_BLOCKERS), *filter(None, [os.environ.get("PYTHONPATH")])]
    os.environ["PYTHONPATH"] = os.pathsep.join(path)
    os.environ["CC"] = str(FAST_BLOCKERS / "cc")
    os.environ["ATVSIM_KERNEL"] = "0"  # the master's C step: the Python algorithm runs (same results)


@pytest.fixture(scope="session")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """name -> path of each example FMU (gain, integrator, fail, terminator)."""
    dest = tmp_path_factory.mktemp("fmus")
    return {p.stem.removeprefix("atvsim_"): p for p in build_examples(dest)}


#: (callbacks, logger) that live as long as the process, for _fmpy_logger_proxy_stays_live
_LIVE_FMPY_LOGGER: list = []


@pytest.fixture(autouse=True)
def _fmpy_logger_proxy_stays_live():
    """FMPy's FMI 2.0 logger proxy (``fmpy/logging``, which formats the message) holds one
    process-wide pointer: the logger of the last ``addLoggerProxy``, which
    ``simulate_fmu(logger=...)`` makes its own and frees when it returns. An FMU
    instantiated later with FMPy's default callbacks that logs then calls freed memory and
    the whole test process dies (seen with the plant's log shim, which passes warnings and
    errors with debug logging off). After each test, the proxy points at a logger that lives
    as long as the process (FMPy's printer)."""
    yield
    proxy = sys.modules.get("fmpy.logging")
    if proxy is None:
        return
    if not _LIVE_FMPY_LOGGER:
        from fmpy.fmi1 import printLogMessage
        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

        _LIVE_FMPY_LOGGER[:] = [fmi2CallbackFunctions(), fmi2CallbackLoggerTYPE(printLogMessage)]
    callbacks, printer = _LIVE_FMPY_LOGGER
    callbacks.logger = printer  # addLoggerProxy keeps the struct's logger, puts itself there
    proxy.addLoggerProxy(ctypes.byref(callbacks))
