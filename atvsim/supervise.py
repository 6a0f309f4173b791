"""``atvsim run`` under a supervisor: an FMU cannot take the run down with it.

The command (``atvsim.cli.entry``) runs the simulation in a child process, itself
``atvsim run`` with the same arguments, and waits for it. The child writes what the
parent needs into a black box before each FMI call (:mod:`cosim.blackbox`: the
component, the function, the time), streams each recorded row and each event to the
OS as it happens, and says in the black box when it ends by itself. When it ends so,
its exit code is the command's. When an FMU ends it (``exit()`` with any code,
``abort()``, a segmentation fault), the parent completes what the child could not:

- ``results.csv`` cut back to its last whole row;
- ``events.jsonl`` with an ``error`` event naming the component, the call and the time;
- ``summary.json`` ``"failed"``, its reason that sentence;

then prints the sentence on stderr and exits 4, as any failed run.

The parent forwards SIGINT and SIGTERM to the child, which stops after its step as
before (exit 130, 143). The child is in its own process group, so a terminal's Ctrl-C
reaches it once, through the parent; it dies with its parent (``PR_SET_PDEATHSIG``), so
a killed ``atvsim`` leaves no run behind. ``--step-timeout`` is the child's own
watchdog, which writes the outputs and ends the child with exit 4: the parent passes it on.

Why a supervisor and not FMUs in child processes (libcosim's proxy FMUs): the
supervisor adds a few stores per FMI call and one ``write`` per recorded row, and
nothing changes in how the FMUs are called, so results stay identical bit for bit;
proxies would cost a round trip between processes per call, and copies of every value.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cosim import blackbox
from cosim.errors import OutputWriteError
from cosim.outputs import take_over

EXIT_FAILED = 4

#: the child's program: ``atvsim.cli.entry`` with the parent's ``argv[0]``, so that it
#: names itself as the command the user typed (in the output folder's lock)
_CHILD = "import sys; sys.argv = sys.argv[1:]; from atvsim.cli import entry; entry()"

#: what a signal that ends a process means, in words
_SIGNALS = {
    signal.SIGSEGV: "a segmentation fault (SIGSEGV)",
    signal.SIGABRT: "abort() (SIGABRT)",
    signal.SIGBUS: "a bus error (SIGBUS)",
    signal.SIGFPE: "an arithmetic fault (SIGFPE)",
    signal.SIGILL: "an illegal instruction (SIGILL)",
    signal.SIGKILL: "SIGKILL",
}

_PR_SET_PDEATHSIG = 1


def available() -> bool:
    """Whether runs can be supervised here (POSIX: fork, signals, shared mappings)."""
    return os.name == "posix"


def _die_with_parent(parent: int) -> None:
    """In the child before it runs: SIGKILL when the parent dies (Linux), so that a killed
    ``atvsim`` leaves no run behind holding its folder."""
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent:  # the parent died before prctl
        os._exit(128 + signal.SIGKILL)


def supervise(argv: Sequence[str], outdir: Path, step_timeout: float | None = None) -> int:
    """Run ``atvsim <argv>`` (a ``run`` command writing into ``outdir``) in a child
    process; its exit code, or 4 with the outputs completed when an FMU ended it.

    ``step_timeout`` (``--step-timeout``): the child's watchdog ends a step past it. When
    the watchdog cannot run (an FMU hangs holding the Python interpreter, as a C
    extension may), the parent ends the child once the step has lasted
    :func:`backstop` seconds, and reports it as the watchdog would."""
    box = blackbox.create()
    parent = os.getpid()
    env = {**os.environ, blackbox.ENV: str(box), blackbox.SUPERVISOR_ENV: str(parent)}
    package_root = str(Path(__file__).resolve().parents[1])  # the same atvsim as this one
    env["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, env.get("PYTHONPATH")) if p)
    received: list[int] = []
    child: subprocess.Popen | None = None

    def forward(signum: int, frame: Any) -> None:
        received.append(signum)
        if child is not None and child.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(child.pid, signum)

    # a signal the process ignores (a background job's SIGINT, nohup) stays ignored, and
    # the child inherits that
    wanted = [s for s in (signal.SIGINT, signal.SIGTERM) if signal.getsignal(s) is not signal.SIG_IGN]
    previous = {s: signal.signal(s, forward) for s in wanted}
    try:
        child = subprocess.Popen(
            [sys.executable, "-c", _CHILD, sys.argv[0] if sys.argv else "atvsim", *argv],
            env=env,
            process_group=0,  # Ctrl-C reaches the child once, forwarded
            preexec_fn=lambda: _die_with_parent(parent),
        )
        for signum in received:  # a signal before the child existed
            with contextlib.suppress(ProcessLookupError):
                os.kill(child.pid, signum)
        stuck = _wait(child, box, step_timeout)
        returncode = child.returncode
    finally:
        if child is not None and child.poll() is None:  # the parent fails: no orphan
            child.kill()
            child.wait()
        for s, h in previous.items():
            signal.signal(s, h)
    try:
        record = blackbox.read(box)
    finally:
        box.unlink(missing_ok=True)
    if record.ended:
        return record.code
    if stuck is not None:
        return _report_death(record, returncode, outdir, stuck)
    if received and returncode in (-received[0], 128 + received[0]):
        # stopped by the signal forwarded before the child could take it (it was starting)
        name = signal.Signals(received[0]).name
        print(f"atvsim: interrupted ({name}) before the run started", file=sys.stderr)
        return 128 + received[0]
    return _report_death(record, returncode, outdir)


def backstop(step_timeout: float) -> float:
    """How long [s] a step may last before the parent ends the child: past the child's
    own watchdog, with time for it to write the outputs."""
    return 2 * step_timeout + 2.0


def _wait(child: subprocess.Popen, box: Path, step_timeout: float | None) -> str | None:
    """Wait for the child; with ``step_timeout``, end it (SIGKILL) if one step lasts past
    :func:`backstop`. The reason then, as the watchdog says it; else None."""
    if step_timeout is None:
        child.wait()
        return None
    seen, since = None, time.monotonic()
    while True:
        try:
            child.wait(timeout=0.1)
            return None
        except subprocess.TimeoutExpired:
            pass
        record = blackbox.read(box)
        now = (record.steps, record.stepping)
        if now != seen:
            seen, since = now, time.monotonic()
        elif record.stepping and time.monotonic() - since > backstop(step_timeout):
            child.kill()
            child.wait()
            where = f" of '{record.component}'" if record.component else ""
            call = (
                f" (in {record.function}: the FMU held the Python interpreter, so that no watchdog could run)"
            )
            return (
                f"the step from t = {record.time:.6g} s{where} has run {time.monotonic() - since:.1f} s of "
                f"wall time, past --step-timeout {step_timeout:g} s{call if record.in_call else ''}: "
                "the process was stopped"
            )


def _cause(returncode: int) -> str:
    if returncode < 0:
        sig = -returncode
        try:
            return _SIGNALS.get(signal.Signals(sig), f"signal {signal.Signals(sig).name}")
        except ValueError:
            return f"signal {sig}"
    return f"exit({returncode})"


def _report_death(record: blackbox.Record, returncode: int, outdir: Path, stuck: str | None = None) -> int:
    """The child died without ending by itself (or was ended, ``stuck``: why): say where,
    complete its outputs, exit 4."""
    cause = _cause(returncode)
    t = record.time
    started = _started(outdir)
    if stuck is not None:
        what, component = stuck, record.component if record.in_call else None
    elif record.in_call and record.component is not None:
        fmus = (started.get("provenance") or {}).get("fmus") or []
        fmu = next((Path(f["path"]).name for f in fmus if f.get("component") == record.component), None)
        what = (
            f"component '{record.component}'{f' ({fmu})' if fmu else ''} ended the process in "
            f"{record.function} at t = {t:.6g} s with {cause}"
        )
        component = record.component
    elif record.any_call:
        what = (
            f"the run's process ended with {cause} outside any FMU call (the last: "
            f"'{record.component}' {record.function} at t = {t:.6g} s)"
        )
        component = None
    else:
        what = f"the run's process ended with {cause} before any FMU call"
        component = None
    kept, written = "", []
    with take_over(outdir) as held:
        if held:
            kept, written = _complete(outdir, record, what, component, started)
        else:
            kept = f"'{outdir}' was taken by another run meanwhile: its files were not touched"
    print(f"atvsim: run failed at t = {t:.6g} s after {record.steps} steps: {what}", file=sys.stderr)
    if kept:
        print(f"atvsim: {kept}", file=sys.stderr)
    print(f"partial results written to {outdir}/: {', '.join(written) or 'none'}", file=sys.stderr)
    return EXIT_FAILED


def _whole_lines(path: Path) -> tuple[int, bool]:
    """Cut ``path`` back to its last whole line; (the lines it keeps, whether it exists)."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return 0, False
    end = data.rfind(b"\n") + 1
    if end != len(data):
        with open(path, "r+b") as f:
            f.truncate(end)
    return data.count(b"\n", 0, end), True


def _started(outdir: Path) -> dict[str, Any]:
    """The summary the child wrote when it started ({} if none)."""
    try:
        started = json.loads((outdir / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return started if isinstance(started, dict) else {}


def _complete(
    outdir: Path, record: blackbox.Record, what: str, component: str | None, started: dict[str, Any]
) -> tuple[str, list[str]]:
    """Complete the outputs the child left: (a sentence on results.csv, the files written)."""
    from cosim.observers import atomic_write  # pyarrow and numpy: only when needed

    written: list[str] = []
    lines, have_csv = _whole_lines(outdir / "results.csv")
    rows = max(lines - 1, 0)
    kept = (
        f"results.csv keeps its header and {rows} whole row(s)" if have_csv else "results.csv was not begun"
    )
    if have_csv:
        written.append("results.csv")
    if (outdir / "results.units.json").is_file():
        written.append("results.units.json")
    events_path = outdir / "events.jsonl"
    n_events, _ = _whole_lines(events_path)
    old = events_path.read_text(encoding="utf-8").splitlines()[:n_events] if n_events else []
    event = {"time": round(record.time, 12), "kind": "error", "component": component, "message": what}
    try:
        with atomic_write(events_path) as f:
            f.writelines(line + "\n" for line in old)
            f.write(json.dumps(event) + "\n")
        written.append("events.jsonl")
    except OutputWriteError as err:
        kept += f"; {err}"
    summary_path = outdir / "summary.json"
    files = {"csv": "results.csv", "units": "results.units.json", "events": "events.jsonl"}
    summary = {
        "system": started.get("system"),
        "status": "failed",
        "reason": what,
        "end_time": round(record.time, 12),
        "steps": record.steps,
        "algorithm": started.get("algorithm"),
        "wall_time_s": None,
        "rows": rows,
        "files": {
            k: v for k, v in {**files, "summary": "summary.json"}.items() if v in (*written, "summary.json")
        },
        "notes": [
            f"the run's process died ({what}); its supervisor wrote this summary and the last event, "
            "and cut results.csv to its whole rows; results.parquet is written only by a run that "
            "ends by itself",
        ],
        "watch": {},
        "started": started.get("started"),
        "ended": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "provenance": started.get("provenance"),
    }
    try:
        with atomic_write(summary_path) as f:
            json.dump(summary, f, indent=2)
        written.append("summary.json")
    except OutputWriteError as err:
        kept += f"; {err}"
    return kept, written
