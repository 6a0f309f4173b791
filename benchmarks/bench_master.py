"""Per-macro-step overhead of co-simulation masters.

System: a chain of N first-order blocks (y_i -> u_{i+1}; block 0's input is
unconnected and keeps its start value 1, a unit step), communication step
1 ms.  Each block is either the C FMU ``fmus/c/atvsim_bench_block`` or its
pythonfmu twin ``benchmarks/fmus/atvsim_bench_pyblock.py``; both are built by
this script into a temporary folder.  The blocks have no direct feedthrough, so
every master below exchanges values Jacobi-style (outputs at t_n feed the
inputs of the step t_n -> t_n+1) and all must end at the same y of the last
block; a pure-Python reference of that recursion gives the expected value.

Masters, all run in this one process:

  fmpy       hand-written loop over ``fmpy.fmi2.FMU2Slave`` (BASELINE)
  libcosimpy ``CosimExecution.from_step_size`` + ``CosimLocalSlave`` +
             ``connect_real_variables``; ``step(n)``
  ecospy     ``EcosSimulationStructure`` + ``EcosSimulation``; ``step(n)``
  atvsim     ``run_atvsim`` below (pending: raises NotImplementedError -> n/a)

Supervision (issue 27, item 1): the chain of N = 3 C blocks, every step recorded into
results.csv, its step loop timed in this process without and with a black box installed
(what a supervised ``atvsim run`` child does: a mark per FMI call, each row written to the
OS), on the C kernel and on the Python algorithm, alternately; the ratio is supervised /
in process. The fixed cost of the second process: the wall time of the ``atvsim run``
command, ``--in-process`` and supervised. ``--no-supervision`` skips these rows.

Timed: the n macro steps only, after loading, instantiating and (except for
libcosim, which initializes lazily inside its first step) initialization;
garbage collection is off while timing.  Each (master, kind, N) is run
``--repeat`` times on a fresh system, round-robin over the masters; the best
and the median time are reported, all times are in the JSON.  Ratios are
best master time / best baseline time (below 1 = faster).

    python benchmarks/bench_master.py [--steps 5000] [--repeat 5] [--out PATH] [--cpus 0]
"""

from __future__ import annotations

import argparse
import gc
import itertools
import json
import os
import platform
import statistics
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

DEFAULT_OUT = REPO / "build" / "bench" / "master_overhead.md"
PYBLOCK_SCRIPT = Path(__file__).resolve().parent / "fmus" / "atvsim_bench_pyblock.py"
U, Y = "u", "y"  # input and output variable names of both blocks
U0, K, T = 1.0, 1.0, 1.0  # start value of u, gain, time constant [s] (FMU defaults)
TOLERANCE = 1e-9  # max |y_last - reference| for "same system"


class MasterRun(NamedTuple):
    """Result of one master run: wall time of the n timed steps [s] and the
    final output y of the last block (None if the master cannot report it)."""

    seconds: float
    y_last: float | None


# A master: (FMU paths in chain order, number of macro steps, step [s]) -> run.
Master = Callable[[Sequence[Path], int, float], "MasterRun | float"]


# --------------------------------------------------------------------------
# atvsim's own master -- TO BE FILLED IN by the author of cosim/
# --------------------------------------------------------------------------
def run_atvsim(fmu_paths: Sequence[Path], n_steps: int, step: float, use_kernel: bool = True) -> MasterRun:
    """atvsim's master (``cosim.Execution``) on the chain, Jacobi coupling.

    ``use_kernel=False`` forces the Python macro step (``atvsim-py``), to show what
    the C kernel (``cosim/_kernel.c``) buys.

    Only the last block's ``y`` is recorded, at the start and the end (the record
    interval is the whole run), so the timed loop is the master's own step loop:
    manipulators, algorithm, observers, stop checks.
    """
    from cosim import (
        ComponentSpec,
        Connection,
        Execution,
        RecordSpec,
        SimulationSpec,
        SystemSpec,
        validate_system,
    )
    from cosim.execution import make_algorithm

    n = len(fmu_paths)
    spec = SystemSpec(
        components=[ComponentSpec(f"b{i}", fmu) for i, fmu in enumerate(fmu_paths)],
        connections=[Connection(f"b{i}.{Y}", f"b{i + 1}.{U}") for i in range(n - 1)],
        simulation=SimulationSpec(step=step, stop=n_steps * step),
        record=RecordSpec(variables=(f"b{n - 1}.{Y}",), interval=n_steps * step),
    )
    resolved = validate_system(spec)
    execution = Execution(resolved, algorithm=make_algorithm(resolved, use_kernel=use_kernel))
    execution.initialize()
    try:

        def loop() -> None:
            while not execution.done:
                execution.step()

        seconds = _timed(loop)
        y_last = execution.recorder.rows[-1][1]
    finally:
        execution.close()
    return MasterRun(seconds, y_last)


# --------------------------------------------------------------------------
# Masters
# --------------------------------------------------------------------------
def _value_refs(fmu: Path) -> tuple[int, int]:
    """Value references of (u, y) from the FMU's modelDescription.xml."""
    from fmpy import read_model_description

    vrs = {v.name: v.valueReference for v in read_model_description(str(fmu)).modelVariables}
    return vrs[U], vrs[Y]


_EXTRACTED: dict[Path, str] = {}


def _extracted(fmu: Path) -> str:
    """Unzip ``fmu`` once per process (into a folder that lives beside it)."""
    if fmu not in _EXTRACTED:
        from fmpy import extract

        _EXTRACTED[fmu] = str(extract(str(fmu), fmu.with_suffix(".unzipped")))
    return _EXTRACTED[fmu]


def _timed(fn: Callable[[], object]) -> float:
    """Wall time of ``fn()`` [s], with the garbage collector off."""
    gc.collect()
    gc.disable()
    try:
        start = time.perf_counter()
        fn()
        return time.perf_counter() - start
    finally:
        gc.enable()


def run_fmpy(fmu_paths: Sequence[Path], n_steps: int, step: float) -> MasterRun:
    """BASELINE: the plainest FMPy master.  Per step: getReal all outputs,
    setReal the inputs along the chain, doStep every slave."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    slaves = []
    try:
        for i, fmu in enumerate(fmu_paths):
            md = read_model_description(str(fmu))
            s = FMU2Slave(
                guid=md.guid,
                unzipDirectory=_extracted(fmu),
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName=f"b{i}",
            )
            s.instantiate()
            slaves.append(s)
        refs = [_value_refs(f) for f in fmu_paths]
        y_refs = [[y] for _, y in refs]
        u_refs = [[u] for u, _ in refs]
        for s in slaves:
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            s.exitInitializationMode()
        pairs = list(zip(slaves, y_refs, strict=True))
        links = [(slaves[i + 1], u_refs[i + 1], i) for i in range(len(slaves) - 1)]

        def loop() -> None:
            for k in range(n_steps):
                ys = [s.getReal(vr) for s, vr in pairs]
                for dst, vr, i in links:
                    dst.setReal(vr, ys[i])
                t = k * step
                for s in slaves:
                    s.doStep(t, step)

        seconds = _timed(loop)
        y_last = slaves[-1].getReal(y_refs[-1])[0]
        for s in slaves:
            s.terminate()
        return MasterRun(seconds, y_last)
    finally:
        for s in slaves:
            s.freeInstance()


def run_libcosimpy(fmu_paths: Sequence[Path], n_steps: int, step: float) -> MasterRun:
    """libcosim (OSP) through libcosimpy: fixed-step algorithm; time is in
    integer nanoseconds.  Initialization happens lazily in the first step, so
    it is inside the timed ``step(n)`` (a few FMI calls per slave)."""
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)  # the default (trace) logs every FMI call
    execution = CosimExecution.from_step_size(step_size=round(step * 1e9))
    slaves, index = [], []
    for i, fmu in enumerate(fmu_paths):
        slave = CosimLocalSlave(fmu_path=str(fmu), instance_name=f"b{i}")
        slaves.append(slave)  # keep alive: __del__ destroys the C object
        idx = execution.add_local_slave(local_slave=slave)
        if idx < 0:
            raise RuntimeError(f"add_local_slave({fmu.name}): {get_last_error_message()}")
        index.append(idx)
    refs = [_value_refs(f) for f in fmu_paths]
    for i in range(len(index) - 1):
        if execution.connect_real_variables(index[i], refs[i][1], index[i + 1], refs[i + 1][0]) != 0:
            raise RuntimeError(f"connect_real_variables: {get_last_error_message()}")
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    ok: list[bool] = []
    seconds = _timed(lambda: ok.append(execution.step(step_count=n_steps)))
    if not ok[0]:
        raise RuntimeError(f"CosimExecution.step failed: {get_last_error_message()}")
    y_last = observer.last_real_values(slave_index=index[-1], variable_references=[refs[-1][1]])[0]
    return MasterRun(seconds, y_last)


def run_ecospy(fmu_paths: Sequence[Path], n_steps: int, step: float) -> MasterRun:
    """ecos through ecospy (needs Debian's libtbb12); variables are addressed
    as "instance::variable"."""
    from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure

    EcosLib.set_log_level("warn")
    structure = EcosSimulationStructure()
    names = [f"b{i}" for i in range(len(fmu_paths))]
    for name, fmu in zip(names, fmu_paths, strict=True):
        structure.add_model(name, str(fmu))
    for src, dst in itertools.pairwise(names):
        structure.make_real_connection(f"{src}::{Y}", f"{dst}::{U}")
    sim = EcosSimulation(step_size=step, structure=structure)
    try:
        if not sim.init(start_time=0.0):
            raise RuntimeError(f"EcosSimulation.init failed: {EcosLib.get_last_error()}")
        seconds = _timed(lambda: sim.step(n_steps))
        if abs(sim.get_time() - n_steps * step) > 1e-6 * step * n_steps:
            raise RuntimeError(f"ecos stopped at t={sim.get_time()} s")
        y_last = sim.get_real(f"{names[-1]}::{Y}")
        sim.terminate()
        return MasterRun(seconds, y_last)
    finally:
        sim.free()
        structure.free()


MASTERS: dict[str, Master] = {
    "fmpy": run_fmpy,
    "libcosimpy": run_libcosimpy,
    "ecospy": run_ecospy,
    "atvsim": run_atvsim,
    "atvsim-py": lambda paths, n, h: run_atvsim(paths, n, h, use_kernel=False),
}
BASELINE = "fmpy"


# --------------------------------------------------------------------------
# Harness
# --------------------------------------------------------------------------
def reference_y_last(n_blocks: int, n_steps: int, step: float) -> float:
    """The final y of the last block under Jacobi coupling, in plain Python."""
    y = [0.0] * n_blocks
    for _ in range(n_steps):
        u = [U0, *y[:-1]]
        y = [yi + step * (K * ui - yi) / T for yi, ui in zip(y, u, strict=True)]
    return y[-1]


def build_fmus(dest: Path) -> dict[str, Path]:
    """Build the C and the pythonfmu block into ``dest``; {kind: fmu path}."""
    from pythonfmu.builder import FmuBuilder

    from fmus.native import build_bench_block

    return {
        "C": build_bench_block(dest),
        "pythonfmu": Path(FmuBuilder.build_FMU(PYBLOCK_SCRIPT, dest=dest)),
    }


@dataclass
class Cell:
    """All runs of one master on one system."""

    seconds: list[float] = field(default_factory=list)
    y_last: float | None = None
    error: str | None = None  # set: the master is n/a for this system

    def best_us_per_step(self, n_steps: int) -> float | None:
        return min(self.seconds) / n_steps * 1e6 if self.seconds else None

    def median_us_per_step(self, n_steps: int) -> float | None:
        return statistics.median(self.seconds) / n_steps * 1e6 if self.seconds else None


def run_once(master: Master, fmus: list[Path], n_steps: int, step: float, cell: Cell) -> None:
    """One run of ``master``, recorded in ``cell``; an exception marks the
    master n/a for this system (NotImplementedError: "pending")."""
    try:
        result = master(fmus, n_steps, step)
    except NotImplementedError as exc:
        cell.error = f"pending ({exc})"
        return
    except Exception as exc:  # report the master as n/a, keep benchmarking
        cell.error = f"{type(exc).__name__}: {exc}".splitlines()[0][:200]
        traceback.print_exc(file=sys.stderr)
        return
    run = result if isinstance(result, MasterRun) else MasterRun(float(result), None)
    cell.seconds.append(run.seconds)
    cell.y_last = run.y_last


def machine_info() -> dict[str, str]:
    """CPU, cores and versions, for the report."""
    from importlib.metadata import PackageNotFoundError, version

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info = {
        "cpu": cpu,
        "cores": str(os.cpu_count()),
        "cpus_used": ",".join(map(str, sorted(os.sched_getaffinity(0)))),
        "python": platform.python_version(),
        "os": platform.platform(),
    }
    for pkg in ("fmpy", "pythonfmu", "libcosimpy", "ecospy"):
        try:
            info[pkg] = version(pkg)
        except PackageNotFoundError:
            info[pkg] = "not installed"
    return info


def _ratio_text(cell: Cell, base_us: float | None, n_steps: int) -> str:
    if cell.error is not None:
        return "pending" if cell.error.startswith("pending") else "n/a"
    us = cell.best_us_per_step(n_steps)
    if us is None or not base_us:
        return "n/a"
    return f"{us / base_us:.2f} ({us:.1f} / {cell.median_us_per_step(n_steps):.1f} µs)"


def _check_text(cells: dict[str, Cell], ref: float) -> str:
    bad = [
        f"{name} off by {abs(c.y_last - ref):.1e}"
        for name, c in cells.items()
        if c.y_last is not None and abs(c.y_last - ref) > TOLERANCE
    ]
    unchecked = [name for name, c in cells.items() if c.error is None and c.seconds and c.y_last is None]
    text = "WARNING: " + ", ".join(bad) if bad else "ok"
    return text + (f" (unchecked: {', '.join(unchecked)})" if unchecked else "")


def render_markdown(results: dict, n_steps: int, step: float, repeat: int) -> str:
    """The report: a table with, per kind and N, the baseline µs per macro step
    and each master's ratio against it (its own µs in parentheses)."""
    names = list(MASTERS)
    lines = [
        "# Co-simulation master overhead",
        "",
        f"Chain of N first-order blocks, {n_steps} steps of {step * 1e3:g} ms, {repeat} runs "
        "each. Ratio = best master time / best `fmpy` baseline time (lower is faster); "
        "in parentheses: best / median µs per macro step. "
        f"Check: final y of the last block equal to the reference within {TOLERANCE:g}.",
        "",
        "| FMU kind | N | baseline fmpy µs/step (best / median) | " + " | ".join(names[1:]) + " | check |",
        "|---|---:|---:|" + "---:|" * (len(names) - 1) + "---|",
    ]
    notes = {}
    for row in results["rows"]:
        cells = {name: Cell(**row["masters"][name]) for name in names}
        base_us = cells[BASELINE].best_us_per_step(n_steps)
        base_med = cells[BASELINE].median_us_per_step(n_steps)
        base_text = f"{base_us:.1f} / {base_med:.1f}" if base_us else "n/a"
        ratios = [_ratio_text(cells[name], base_us, n_steps) for name in names[1:]]
        lines.append(
            f"| {row['kind']} | {row['n']} | {base_text} | "
            + " | ".join(ratios)
            + f" | {_check_text(cells, row['reference_y_last'])} |"
        )
        for name, c in cells.items():
            if c.error and not c.error.startswith("pending"):
                notes.setdefault(f"{name}: {c.error}", []).append(f"{row['kind']} N={row['n']}")
    if notes:
        lines += ["", "n/a reasons:", ""]
        lines += [f"- {msg} ({', '.join(where)})" for msg, where in notes.items()]
    m = results["machine"]
    lines += [
        "",
        f"Machine: {m['cpu']}, {m['cores']} cores (used: {m['cpus_used']}); "
        f"Python {m['python']}; "
        f"fmpy {m['fmpy']}, pythonfmu {m['pythonfmu']}, libcosimpy {m['libcosimpy']}, "
        f"ecospy {m['ecospy']}.",
        "",
    ]
    return "\n".join(lines)


def run_benchmark(
    n_steps: int, repeat: int, step: float, sizes: Sequence[int], kinds: Sequence[str], masters: Sequence[str]
) -> dict:
    """Build the FMUs, run every master on every (kind, N); raw results."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="atvsim-bench-") as tmp:
        fmus = build_fmus(Path(tmp))
        for kind in kinds:
            for n in sizes:
                ref = reference_y_last(n, n_steps, step)
                row = {"kind": kind, "n": n, "reference_y_last": ref, "masters": {}}
                cells = {name: Cell() if name in masters else Cell(error="not selected") for name in MASTERS}
                # round-robin over the masters, so machine noise hits all alike
                for _ in range(repeat):
                    for name, cell in cells.items():
                        if cell.error is None:
                            run_once(MASTERS[name], [fmus[kind]] * n, n_steps, step, cell)
                for name, cell in cells.items():
                    row["masters"][name] = cell.__dict__
                    us = cell.best_us_per_step(n_steps)
                    print(
                        f"  {kind:9s} N={n:<2d} {name:10s} "
                        + (f"{us:9.1f} µs/step  y_last={cell.y_last!r}" if us else cell.error),
                        file=sys.stderr,
                        flush=True,
                    )
                rows.append(row)
    return {"n_steps": n_steps, "step": step, "repeat": repeat, "machine": machine_info(), "rows": rows}


SUPERVISED_N = 3  #: blocks in the chain of the supervision rows


def _timed_run(fmu: Path, n_steps: int, step: float, outdir: Path, use_kernel: bool, box) -> float:
    """The step loop [s] of the chain of SUPERVISED_N blocks, every step recorded into
    ``outdir`` (results.csv streamed), with the black box ``box`` installed or None."""
    from cosim import (
        ComponentSpec,
        Connection,
        Execution,
        SimulationSpec,
        SystemSpec,
        blackbox,
        validate_system,
    )
    from cosim.execution import make_algorithm

    n = SUPERVISED_N
    spec = SystemSpec(
        components=[ComponentSpec(f"b{i}", fmu) for i in range(n)],
        connections=[Connection(f"b{i}.{Y}", f"b{i + 1}.{U}") for i in range(n - 1)],
        simulation=SimulationSpec(step=step, stop=n_steps * step),
    )
    resolved = validate_system(spec)
    previous = blackbox.use(box)
    try:
        execution = Execution(resolved, outdir, algorithm=make_algorithm(resolved, use_kernel=use_kernel))
        execution.initialize()
        try:

            def loop() -> None:
                while not execution.done:
                    execution.step()

            seconds = _timed(loop)
        finally:
            execution.close()
    finally:
        blackbox.use(previous)
    return seconds


def _command_wall(fmu: Path, step: float, folder: Path, in_process: bool) -> float:
    """The wall time [s] of the ``atvsim run`` command on the chain for 10 steps."""
    import subprocess

    links = ", ".join(f'"b{i}.{Y} -> b{i + 1}.{U}"' for i in range(SUPERVISED_N - 1))
    blocks = "".join(f'[components.b{i}]\nfmu = "{fmu}"\n' for i in range(SUPERVISED_N))
    system = folder / "chain.toml"
    system.write_text(
        f"connections = [{links}]\n[simulation]\nstep = {step!r}\nstop = {10 * step!r}\n{blocks}"
    )
    cmd = [sys.executable, "-m", "atvsim.cli", "run", str(system), "-o", str(folder / "cmd"), "--no-progress"]
    t0 = time.perf_counter()
    subprocess.run(
        [*cmd, *(["--in-process"] if in_process else [])], cwd=REPO, check=True, capture_output=True
    )
    return time.perf_counter() - t0


def run_supervision(n_steps: int, step: float, repeat: int) -> list[dict]:
    """The supervision rows: per algorithm, µs per step both ways and the command's fixed cost."""
    from cosim import blackbox
    from fmus.native import build_bench_block

    rows = []
    with tempfile.TemporaryDirectory(prefix="atvsim-bench-sup-") as tmp:
        fmu = build_bench_block(Path(tmp))
        path = blackbox.create()
        try:
            box = blackbox.BlackBox(path)
            for label, kernel in (("C kernel", True), ("Python algorithm", False)):
                best = {False: float("inf"), True: float("inf")}
                for _ in range(repeat):  # alternately, so that machine noise hits both alike
                    for supervised in (False, True):
                        seconds = _timed_run(
                            fmu, n_steps, step, Path(tmp) / "run", kernel, box if supervised else None
                        )
                        best[supervised] = min(best[supervised], seconds)
                rows.append(
                    {
                        "algorithm": label,
                        "n_steps": n_steps,
                        "in_process_us_per_step": best[False] / n_steps * 1e6,
                        "supervised_us_per_step": best[True] / n_steps * 1e6,
                        "ratio": best[True] / best[False],
                    }
                )
        finally:
            path.unlink(missing_ok=True)
        walls = {False: float("inf"), True: float("inf")}
        for _ in range(repeat):
            for supervised in (False, True):
                walls[supervised] = min(
                    walls[supervised], _command_wall(fmu, step, Path(tmp), not supervised)
                )
        for row in rows:
            row["command_in_process_s"], row["command_supervised_s"] = walls[False], walls[True]
            print(
                f"  supervision {row['algorithm']:16s} {row['in_process_us_per_step']:7.1f} -> "
                f"{row['supervised_us_per_step']:7.1f} µs/step (x{row['ratio']:.3f}); the command "
                f"{walls[False]:.2f} -> {walls[True]:.2f} s",
                file=sys.stderr,
                flush=True,
            )
    return rows


def render_supervision(rows: list[dict], step: float) -> str:
    r0 = rows[0]
    lines = [
        "",
        f"Supervision of `atvsim run` (issue 27 §1): the chain of {SUPERVISED_N} C blocks, {r0['n_steps']} "
        f"steps of {step:g} s, every step recorded to results.csv; the step loop, best of the repeats, "
        "in process and with the black box a supervised child writes (a mark per FMI call, each row to "
        "the OS). The command: `atvsim run` of 10 steps, wall time, `--in-process` and supervised "
        f"(the second process): {r0['command_in_process_s']:.2f} s and {r0['command_supervised_s']:.2f} s "
        f"({r0['command_supervised_s'] - r0['command_in_process_s']:+.2f} s per run).",
        "",
        "| algorithm | in process [µs/step] | supervised [µs/step] | ratio |",
        "|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['algorithm']} | {r['in_process_us_per_step']:.1f} | {r['supervised_us_per_step']:.1f} "
            f"| {r['ratio']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=5000, help="macro steps per run (5000)")
    parser.add_argument("--repeat", type=int, default=5, help="runs per cell (5)")
    parser.add_argument("--step", type=float, default=1e-3, help="communication step [s] (1e-3)")
    parser.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT,
        help="markdown report; the JSON goes beside it (.json) "
        "(default: build/bench/master_overhead.md in the repository)",
    )
    parser.add_argument("--sizes", default="1,3,10", help="chain lengths N (1,3,10)")
    parser.add_argument("--kinds", default="C,pythonfmu", help="FMU kinds (C,pythonfmu)")
    parser.add_argument(
        "--masters",
        default=",".join(MASTERS),
        help=f"masters to run ({','.join(MASTERS)}); fmpy is the baseline",
    )
    parser.add_argument(
        "--cpus",
        default="",
        help="pin the process to these CPUs first, e.g. 0 (default: all); "
        "TBB (ecos) and libcosim size their thread pools from this",
    )
    parser.add_argument(
        "--no-supervision", action="store_true", help="skip the supervised vs in-process rows"
    )
    parser.add_argument(
        "--only-supervision", action="store_true", help="run the supervised vs in-process rows only"
    )
    args = parser.parse_args(argv)
    if args.cpus:
        os.sched_setaffinity(0, {int(c) for c in args.cpus.split(",")})
    masters = [m for m in args.masters.split(",") if m]
    unknown = set(masters) - set(MASTERS)
    if unknown or BASELINE not in masters:
        parser.error(f"--masters must include {BASELINE} and only {sorted(MASTERS)}")

    start = time.perf_counter()
    if args.only_supervision:
        results = {"rows": [], "machine": machine_info()}
        report = ""
    else:
        results = run_benchmark(
            args.steps,
            args.repeat,
            args.step,
            [int(s) for s in args.sizes.split(",")],
            [k for k in args.kinds.split(",") if k],
            masters,
        )
        report = render_markdown(results, args.steps, args.step, args.repeat)
    if not args.no_supervision:
        results["supervision"] = run_supervision(args.steps, args.step, args.repeat)
        report += render_supervision(results["supervision"], args.step)
    results["wall_seconds"] = time.perf_counter() - start
    print(report)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(report, encoding="utf-8")
    args.out.with_suffix(".json").write_text(json.dumps(results, indent=2), encoding="utf-8")
    print(
        f"wrote {args.out} and {args.out.with_suffix('.json').name} ({results['wall_seconds']:.0f} s)",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
