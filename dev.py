#!/usr/bin/env python3
"""The project's two commands (and a few more), each in its own reusable environment.

    python3 dev.py demo     # the main job: build the FMUs, run the Fig. 6-8 quad-bike scenario
    python3 dev.py test     # lint and run the default test tier (--fast, --slow, --all: other tiers)
    python3 dev.py bench    # run the benchmarks (installs the comparison masters), then validation's
    python3 dev.py ride     # the ten-minute ride, four vehicles (CI runs it once): docs/performance.md
    python3 dev.py exchange # other masters (FMPy, libcosim, ecos) run our FMUs: docs/exchange.md

The environment is ``.venv`` beside this file. It is created on first use and
reinstalled when ``pyproject.toml`` changes. Only Python >= 3.11 with venv and pip and a
C compiler are needed.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PY = BIN / "python"


def _run(*cmd: str | Path, **kw) -> int:
    print("+", " ".join(str(c) for c in cmd), flush=True)
    return subprocess.call([str(c) for c in cmd], cwd=ROOT, **kw)


def ensure_env(extras: str) -> None:
    """Create or refresh .venv with ``pip install -e .[extras]``."""
    if sys.version_info < (3, 11):  # noqa: UP036 - dev.py may be started by an older python3
        sys.exit(f"atvsim needs Python >= 3.11, this is {sys.version.split()[0]}")
    digest = hashlib.sha256((ROOT / "pyproject.toml").read_bytes() + extras.encode()).hexdigest()
    stamp = VENV / f".atvsim-{extras.replace(',', '-')}"
    if stamp.is_file() and stamp.read_text() == digest and PY.is_file():
        return
    if not PY.is_file():
        print(f"creating {VENV.name}/", flush=True)
        try:
            venv.create(VENV, with_pip=True)
        except Exception as err:  # e.g. Debian without python3-venv
            sys.exit(f"cannot create a virtual environment ({err}); install python3-venv")
    print(f"installing atvsim[{extras}] and its dependencies into {VENV.name}/ (pip)", flush=True)
    # pip's and setuptools' own notices (the editable install's "!!" block among them) are
    # shown only when the install fails, where they explain it
    for step in (("--upgrade", "pip"), ("-e", f".[{extras}]")):
        if _quiet(PY, "-m", "pip", "install", "--quiet", *step):
            sys.exit("installing atvsim into .venv failed (pip's output is above)")
    # the master's C macro step, built now rather than at the first run; without a C
    # compiler it says so and the Python algorithm runs (same results, slower)
    _run(PY, "-c", "from cosim.kernel import main; main()")
    stamp.write_text(digest)


def _quiet(*cmd: str | Path) -> int:
    """Run ``cmd``; print its output only if it fails. Returns its exit code."""
    proc = subprocess.run([str(c) for c in cmd], cwd=ROOT, capture_output=True, text=True)
    if proc.returncode:
        print("+", " ".join(str(c) for c in cmd), flush=True)
        sys.stdout.write(proc.stdout)
        sys.stderr.write(proc.stderr)
    return proc.returncode


def demo() -> int:
    ensure_env("test")
    atvsim = BIN / "atvsim"
    return (
        _run(atvsim, "build-fmus")
        or _run(
            atvsim,
            "run",
            "scenarios/paper/fig06_rollover_high_grip.toml",
            "-o",
            "out/fig06",
            "--plot",
            "plant.LLT",
            "--plot",
            "plant.speed",
            "--plot",
            "plant.steering_angle",
            "--pose",
        )
        or _run(atvsim, "replay", "out/fig06")
    )  # out/fig06/replay.html: open it in a browser


#: ``dev.py test`` flag -> the pytest tier it runs (tests/conftest.py)
TIER_FLAGS = {"--fast": "fast", "--slow": "slow", "--all": "all"}


def test(args: list[str]) -> int:
    """Lint, then one tier of the tests on every core (pytest-xdist); other arguments go
    to pytest (``-n 0``: one process)."""
    tiers = [TIER_FLAGS[a] for a in args if a in TIER_FLAGS]
    pytest_args = [a for a in args if a not in TIER_FLAGS]
    if len(tiers) > 1:
        print(f"give one of {', '.join(TIER_FLAGS)}, not {len(tiers)}")
        return 2
    ensure_env("test")
    if _run(BIN / "ruff", "check", "."):
        return 1
    # the FMUs the tests run, built now into the user's cache (keyed by their sources): a
    # cache hit costs nothing, and the tiers' times then measure the tests alone
    if not tiers or tiers[0] != "fast":
        _run(PY, "-m", "fmus.catalog")
    given = any(a.startswith(("-n", "--numprocesses")) for a in pytest_args)
    parallel = [] if given else ["-n", "auto", "--dist", "worksteal"]
    return _run(PY, "-m", "pytest", "--tier", tiers[0] if tiers else "default", *parallel, *pytest_args)


def ensure_libtbb() -> None:
    """ecospy's library links Debian's libtbb.so.12; install it if root and missing."""
    found = subprocess.run(["ldconfig", "-p"], capture_output=True, text=True).stdout
    if "libtbb.so.12" in found:
        return
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        _run("apt-get", "install", "-y", "-q", "libtbb12") and (
            _run("apt-get", "update", "-q") or _run("apt-get", "install", "-y", "-q", "libtbb12")
        )
    else:
        print("note: ecospy needs libtbb12 (apt-get install libtbb12); it is reported n/a without it")


def bench(args: list[str]) -> int:
    ensure_env("test,bench")
    ensure_libtbb()
    master = _run(PY, "benchmarks/bench_master.py", *args)
    return _run(PY, "benchmarks/bench_validation.py") or master  # validation time against N variables


def ride(args: list[str]) -> int:
    ensure_env("test")
    return _run(PY, "benchmarks/long_ride.py", *args)


def exchange(args: list[str]) -> int:
    ensure_env("test,bench")
    ensure_libtbb()
    return _run(PY, "benchmarks/cross_master.py", *args)


def main() -> int:
    if len(sys.argv) < 2 or sys.argv[1] not in ("demo", "test", "bench", "ride", "exchange"):
        print(__doc__)
        return 2
    cmd, rest = sys.argv[1], sys.argv[2:]
    if cmd == "demo":
        return demo()
    if cmd == "test":
        return test(rest)
    if cmd == "ride":
        return ride(rest)
    if cmd == "exchange":
        return exchange(rest)
    return bench(rest)


if __name__ == "__main__":
    sys.exit(main())
