"""The ``atvsim`` command line.

Commands::

    atvsim run SYSTEM.toml|SCENARIO.toml|X.ssp [-o OUTDIR] [--step H] [--no-progress] [--plot VAR ...]
               [--pose] [--log-fmi] [--log-categories CAT[,CAT]]
    atvsim replay RUN_DIR [-o FILE.html] [--fps N] [--screenshot T ...] [--video F.mp4] [--exudyn]
    atvsim info FMU
    atvsim validate FMU|SYSTEM.toml|SCENARIO.toml|X.ssp ...
    atvsim check SCENARIO_OR_DIR ... [-o OUTDIR] [--junit FILE]
    atvsim export-ssp SYSTEM.toml|SCENARIO.toml [-o X.ssp]
    atvsim build-fmus [-o DIR] [--fmi-version 3.0]
    atvsim evaluate [FOLDER] [-o OUTDIR] [--only NAME ...] [--subset FILE]   (atvsim.evaluation)
        [--sensors PRESET [--seeds N|a,b,c] [--against DIR]]
    atvsim campaign run|plan CAMPAIGN.toml ...   (atvsim.campaign.cli)

Exit codes (also in the README):

==  =====================================================================
0   success: the run completed, stopped on a condition, or was terminated
    cleanly by a component; or everything validated
1   internal error (a bug in atvsim: please report it with ``--debug``)
2   usage error (bad command line)
3   invalid input: a missing or malformed system file or FMU, an invalid system
    (``cosim.errors.InvalidInputError``), a broken WSM parameter file
    (``controllers.indicator.ParameterFileError``)
4   the simulation failed (an FMU call failed); results up to the last
    completed step are written (any other ``cosim.errors.CosimError``, or the
    plant's own ``plant_exudyn.errors.PlantError``)
5   ``atvsim check``: an expectation failed
6   an output could not be written: the disk is full, a file too large, a name
    too long, a read-only folder (``cosim.errors.OutputWriteError``); the message
    names the file, and what was written before is kept (``results.csv`` to its
    last whole row)
==  =====================================================================

Each error class carries its exit code (``exit_code``), so the codes follow from the one
hierarchy in ``cosim/errors.py``. Errors go to stderr as one message, without a Python
traceback unless ``--debug``.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from controllers.errors import ParameterFileError
from cosim.errors import CosimError, InvalidInputError, OutputWriteError
from plant_exudyn.errors import PlantError

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_INVALID, EXIT_FAILED, EXIT_EXPECTATIONS = 0, 1, 2, 3, 4, 5
EXIT_OUTPUT = 6  # an output could not be written (cosim.errors.OutputWriteError.exit_code)
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143  # 128 + SIGINT, 128 + SIGTERM, as shells report them
DEFAULT_FMU_DIR = Path("build") / "fmus"


#: the files of a run's folder besides the master's (``cosim.outputs.RESULT_FILES``), which
#: an earlier run's are moved aside with
RUN_FILES = ("plot.png", "exudyn_solution.txt", "replay.html", "exudyn_view.py")


def _cmd_run(args: argparse.Namespace) -> int:
    from cosim.outputs import RESULT_FILES, hold_folder

    system = Path(args.system)
    outdir = run_outdir(args)
    if args.step_timeout is not None and not args.step_timeout > 0:
        print(
            f"atvsim: --step-timeout {args.step_timeout} must be > 0 (seconds of wall time)", file=sys.stderr
        )
        return EXIT_USAGE
    ssp = system.suffix.lower() in (".ssp", ".ssd")
    if args.pose and (ssp or not is_scenario_file(system)):
        print(
            f"atvsim: --pose needs a scenario file; {system} is a system or SSP file: record the "
            "plant's pose_* variables by name under [record] instead",
            file=sys.stderr,
        )
        return EXIT_USAGE
    scenario, inputs = None, [system]
    if not ssp and is_scenario_file(system):  # read first: its files must not be in outdir
        from .scenario import load_scenario, scenario_inputs

        scenario = load_scenario(system)
        inputs = scenario_inputs(scenario)
    # held from here to the plot: a second run into it is refused (exit 3, naming this process)
    with hold_folder(outdir, results=(*RESULT_FILES, *RUN_FILES), inputs=inputs) as held:
        if held.note:
            print(f"atvsim: note: {held.note}", file=sys.stderr)
        return _run_into(args, system, outdir, scenario)


def run_outdir(args: argparse.Namespace) -> Path:
    """The output folder of ``atvsim run``: ``-o``, else ``out/<system name>``."""
    return Path(args.output) if args.output else Path("out") / Path(args.system).stem


def _run_into(args: argparse.Namespace, system: Path, outdir: Path, scenario) -> int:
    """Run ``system`` (``scenario``: its record, when it is a scenario file) into ``outdir``."""
    from cosim.execution import simulate

    logging_options = {
        "trace_fmi": (lambda line: print(line, file=sys.stderr)) if args.log_fmi else None,
        "log_categories": tuple(c.strip() for c in (args.log_categories or "").split(",") if c.strip()),
        "step_timeout": args.step_timeout,
    }
    angle_unit = None  # plots show angles in the unit the scenario was written in
    try:
        if system.suffix.lower() in (".ssp", ".ssd"):
            from cosim.ssp import load_ssp

            spec = load_ssp(system, step=args.step, stop=args.stop, algorithm=args.algorithm)
            for note in spec.notes:  # what was chosen where another tool's archive says nothing
                print(f"atvsim: note: {note}", file=sys.stderr)
            result = simulate(spec, outdir, progress=not args.no_progress, **logging_options)
            for note in result.notes:
                if note not in spec.notes:  # the algebraic loops Jacobi steps
                    print(f"atvsim: note: {note}", file=sys.stderr)
        elif scenario is not None:
            from .scenario import run_scenario

            for note in scenario.notes:
                print(f"atvsim: note: {note}", file=sys.stderr)
            if args.pose:
                import dataclasses

                scenario = dataclasses.replace(
                    scenario, outputs=dataclasses.replace(scenario.outputs, pose=True)
                )
            angle_unit = scenario.angle_unit
            result = run_scenario(scenario, outdir, progress=not args.no_progress, **logging_options)
        else:
            result = simulate(system, outdir, progress=not args.no_progress, **logging_options)
    except CosimError as err:
        partial = getattr(err, "result", None)
        if partial is None:
            raise
        if isinstance(err, OutputWriteError):  # "failed: disk full at t = ...: cannot write ..."
            print(f"atvsim: failed: {err} (after {partial.steps} steps)", file=sys.stderr)
        else:
            print(
                f"atvsim: run failed at t = {partial.end_time:.6g} s after {partial.steps} steps: {err}",
                file=sys.stderr,
            )
        if scenario is not None:
            from .scenario import outcome, outcome_line

            print(outcome_line(outcome(partial)), file=sys.stderr)
        written = ", ".join(p.name for p in partial.files.values())
        print(f"partial results written to {outdir}/: {written or 'none'}", file=sys.stderr)
        return err.exit_code
    print(
        f"{result.status.value}: {result.reason} at t = {result.end_time:.6g} s "
        f"({result.steps} steps, {result.wall_time:.2f} s wall)"
    )
    said = ""
    if scenario is not None:
        from .scenario import outcome, outcome_line

        said = outcome_line(outcome(result))  # the last line: what happened
    if result.signal is not None:  # everything recorded is written; the exit code says why it stopped
        for kind, path in result.files.items():
            print(f"  {kind:8s} {path}")
        if said:
            print(said)
        return 128 + result.signal
    if args.plot:
        from .plotting import plot_results

        try:
            result.files["plot"] = plot_results(
                result.data, args.plot, outdir / "plot.png", system.stem, result.units, angle_unit
            )
        except KeyError as err:
            print(f"atvsim: cannot plot: {err.args[0]}", file=sys.stderr)
            return EXIT_INVALID
        except OSError as err:
            raise OutputWriteError(outdir / "plot.png", err) from err
    for kind, path in result.files.items():
        print(f"  {kind:8s} {path}")
    if said:
        print(said)
    return EXIT_OK


def _cmd_replay(args: argparse.Namespace) -> int:
    from .replay import ReplayError, load_run, screenshots, write_exudyn_viewer, write_html, write_video

    try:
        run = load_run(args.run_dir)
        if not args.fps > 0:
            raise ReplayError(f"--fps {args.fps} must be > 0")
        dest = write_html(run, args.output, fps=args.fps)
        print(f"wrote {dest} ({dest.stat().st_size / 1e6:.1f} MB)")
        for shot in screenshots(dest, args.screenshot, run.directory) if args.screenshot else []:
            print(f"wrote {shot}")
        if args.video:
            video = write_video(dest, args.video, fps=min(args.fps, 30.0), start=args.start, end=args.end)
            print(f"wrote {video} ({video.stat().st_size / 1e6:.1f} MB)")
        if args.exudyn:
            solution, script = write_exudyn_viewer(run)
            print(f"Exudyn solution {solution}; view it with: {sys.executable} {script}")
    except ReplayError as err:
        print(f"atvsim: {err}", file=sys.stderr)
        return EXIT_INVALID
    return EXIT_OK


def load_any(path: Path):
    """The :class:`SystemSpec` of a system TOML, a scenario TOML or an SSP file."""
    if path.suffix.lower() in (".ssp", ".ssd"):
        from cosim.ssp import load_ssp

        return load_ssp(path)
    if is_scenario_file(path):
        from .scenario import load_scenario, scenario_system

        return scenario_system(load_scenario(path))
    from cosim.system import load_system

    return load_system(path)


def _cmd_export_ssp(args: argparse.Namespace) -> int:
    from cosim.ssp import export_ssp
    from fmus.catalog import specialized_fmu
    from fmus.signals import build_signals_fmu

    system = Path(args.system)
    dest = Path(args.output) if args.output else Path(system.stem + ".ssp")
    export_ssp(load_any(system), dest, signals=build_signals_fmu, specialize=specialized_fmu)
    print(f"wrote {dest}")
    return EXIT_OK


def is_scenario_file(path: Path) -> bool:
    """A scenario file has no [components] table (a system file must have one)."""
    import tomllib

    from cosim.files import read_text

    try:  # a regular file of bounded size: /dev/zero or a FIFO is not read here (cosim.files)
        return "components" not in tomllib.loads(read_text(path, "scenario"))
    except (CosimError, OSError, tomllib.TOMLDecodeError, UnicodeDecodeError, RecursionError):
        return False  # let the system loader report the problem


def _cmd_info(args: argparse.Namespace) -> int:
    from cosim.fmu import open_fmu

    pkg = open_fmu(args.fmu)
    md = pkg.model_description
    cs = pkg.interface
    kind = "model exchange" if pkg.model_exchange else "co-simulation"
    print(f"{md.modelName}  (FMI {md.fmiVersion}, {kind}, model identifier {cs.modelIdentifier})")
    print(f"  generated by {md.generationTool or '?'}; {md.description or ''}".rstrip("; "))
    caps = [
        "canGetAndSetFMUstate",
        "canSerializeFMUstate",
        "canHandleVariableCommunicationStepSize",
        "canBeInstantiatedOnlyOncePerProcess",
        "needsExecutionTool",
    ]
    print("  capabilities: " + ", ".join(f"{c}={getattr(cs, c, None)}" for c in caps))
    if md.defaultExperiment is not None:
        de = md.defaultExperiment
        print(f"  default experiment: start={de.startTime} stop={de.stopTime} step={de.stepSize}")
    print(f"\n  {'name':28s} {'causality':11s} {'variability':11s} {'type':8s} {'unit':8s} start")
    for v in pkg.variables.values():
        print(
            f"  {v.name:28s} {v.causality:11s} {v.variability:11s} {v.type:8s} "
            f"{v.unit or '':8s} {'' if v.start is None else v.start}"
        )
    if pkg.feedthrough:
        print("\n  direct feedthrough (output <- inputs):")
        for out, ins in pkg.feedthrough.items():
            print(f"    {out} <- {', '.join(sorted(ins)) or '(none)'}")
    return EXIT_OK


def _cmd_validate(args: argparse.Namespace) -> int:
    from cosim.fmu import check_fmu
    from cosim.validation import validate_system

    bad = 0
    for target in args.targets:
        path = Path(target)
        if path.suffix.lower() == ".fmu":
            from fmpy.validation import validate_fmu

            package, problems = check_fmu(path)
            if package is not None:
                problems = [f"{path}: {p}" for p in validate_fmu(str(path))]
            problems = [str(p) for p in problems]
        else:
            try:
                validate_system(load_any(path))
                problems = []
            except InvalidInputError as err:
                problems = [str(p) for p in getattr(err, "problems", [])] or [str(err)]
        if problems:
            bad += 1
            print(f"{path}: {len(problems)} problem(s)", file=sys.stderr)
            for p in problems:
                print(f"  - {p}", file=sys.stderr)
        else:
            print(f"{path}: OK")
    return EXIT_INVALID if bad else EXIT_OK


def scenario_files(targets: Sequence[str]) -> list[Path]:
    """The scenario files named, and those with expectations in the folders named."""
    out: list[Path] = []
    for target in map(Path, targets):
        if target.is_dir():
            from cosim.system import read_toml

            for f in sorted(target.rglob("*.toml")):
                if is_scenario_file(f) and "expect" in read_toml(f, "scenario"):
                    out.append(f)
        else:
            out.append(target)
    return out


def _cmd_check(args: argparse.Namespace) -> int:
    from .expectations import evaluate, to_junit
    from .scenario import load_scenario, run_scenario

    files = scenario_files(args.targets)
    if not files:
        print("atvsim: no scenario with expectations found", file=sys.stderr)
        return EXIT_INVALID
    suites: dict = {}
    failures = 0
    for f in files:
        try:
            scenario = load_scenario(f)
            result = run_scenario(scenario, Path(args.output) / f.stem)
        except CosimError as err:
            suites[str(f)] = str(err)
            failures += 1
            print(f"ERROR {f}: {str(err).splitlines()[0]}")
            continue
        outcomes = evaluate(scenario.expect, result.data)
        suites[str(f)] = outcomes
        for o in outcomes:
            failures += not o.passed
            print(f"{'PASS' if o.passed else 'FAIL'} {f.name}: {o.name}: {o.message}")
    junit = to_junit(suites, Path(args.junit) if args.junit else Path(args.output) / "junit.xml")
    total = sum(len(v) if not isinstance(v, str) else 1 for v in suites.values())
    print(f"{total - failures} passed, {failures} failed")
    print(f"JUnit XML: {junit}")
    return EXIT_OK if failures == 0 else EXIT_EXPECTATIONS


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import damaged_runs, read_campaign, write_report

    runs = read_campaign(Path(args.campaign))
    path = write_report(Path(args.campaign), args.output, metric=args.metric, runs=runs)
    print(f"report: {path}")
    if damaged := damaged_runs(runs):
        names = ", ".join(f"runs/{r.id}.parquet" for r in damaged[:3]) + (" ..." if len(damaged) > 3 else "")
        print(
            f"atvsim report: {len(damaged)} run(s) of {args.campaign} are damaged (the index says done, "
            f"the results file cannot be read: {names}); the report leaves them out; "
            "`atvsim campaign run` on the same store redoes them",
            file=sys.stderr,
        )
        return EXIT_INVALID
    return EXIT_OK


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from .evaluation import Grade, evaluate, parse_seeds, read_subset

    if args.sensors is None and (args.seeds is not None or args.against is not None):
        print("atvsim evaluate: --seeds and --against go with --sensors PRESET", file=sys.stderr)
        return EXIT_USAGE
    grade = None
    if args.sensors is not None:
        try:
            grade = Grade(args.sensors, parse_seeds(args.seeds or "5"))
        except ValueError as err:
            print(f"atvsim evaluate: {err}", file=sys.stderr)
            return EXIT_USAGE
    only = [*args.only, *(read_subset(args.subset) if args.subset else [])]
    ev = evaluate(
        args.folder,
        args.output,
        only,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=not args.no_progress,
        grade=grade,
        against=args.against,
    )
    width = max(len(g.name) for g in ev.goals)
    for g in ev.goals:
        print(f"{'MET ' if g.met else 'NOT '} {g.name:{width}s}  {g.measured}")
    for failure in ev.failed_runs:
        print(f"FAILED RUN {failure}")
    print(f"tables: {ev.outdir / 'evaluation.md'}")
    if args.docs:
        from .evaluation import update_docs

        for path in update_docs(ev):
            print(f"updated {path}")
    if ev.failed_runs:
        return EXIT_FAILED
    return EXIT_EXPECTATIONS if args.check and not all(g.met for g in ev.goals) else EXIT_OK


def _cmd_build_fmus(args: argparse.Namespace) -> int:
    from fmus.build import build_examples
    from fmus.controller.build import build_controller_fmu
    from fmus.plant import build_plant_fmu
    from fmus.wsm.build import build_wsm_fmu

    dest = Path(args.output)
    if args.fmi_version == "3.0":  # the examples are pythonfmu (FMI 2.0) only
        built = [
            build_wsm_fmu(dest, fmi_version="3.0"),
            build_controller_fmu(dest, fmi_version="3.0"),
            build_plant_fmu(dest, "3.0"),
        ]
    else:
        native = [build_wsm_fmu(dest), build_controller_fmu(dest)]
        built = [*build_examples(dest), *native, build_plant_fmu(dest)]
    for path in built:
        print(f"built {path}")
    return EXIT_OK


def sensor_presets() -> tuple[str, ...]:
    """The sensor presets (``controllers.sensors.PRESETS``), for ``--sensors``."""
    from controllers.sensors import PRESETS

    return tuple(PRESETS)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="atvsim", description="Co-simulation of ATV rollover studies.")
    p.add_argument("--debug", action="store_true", help="show Python tracebacks and debug logs")
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scenario or system file")
    run.add_argument("system", help="the scenario or system TOML file, or an SSP archive (.ssp, .ssd)")
    run.add_argument("--step", type=float, help="communication step of an SSP file that does not give one")
    run.add_argument(
        "--stop", type=float, help="stop time [s] of an SSP file (default: its DefaultExperiment's)"
    )
    run.add_argument(
        "--algorithm",
        choices=("jacobi", "gauss-seidel"),
        help="coupling of an SSP file (default: atvsim's annotation's, else jacobi, libcosim's)",
    )
    run.add_argument("-o", "--output", help="output folder (default: out/<system name>)")
    run.add_argument("--no-progress", action="store_true", help="never show the progress bar")
    run.add_argument(
        "--log-fmi",
        action="store_true",
        help="trace every FMI call on stderr, FMPy's way (the Python algorithm then runs)",
    )
    run.add_argument(
        "--log-categories",
        metavar="CAT[,CAT]",
        help="turn on only these FMU log categories (each declared by some component)",
    )
    run.add_argument(
        "--plot",
        action="append",
        metavar="VAR",
        help="plot a recorded variable against time into OUTDIR/plot.png (repeatable)",
    )
    run.add_argument(
        "--step-timeout",
        type=float,
        metavar="S",
        help="fail the run (exit 4, results kept) when one step takes more than S seconds of wall time",
    )
    run.add_argument(
        "--in-process",
        action="store_true",
        help="run the FMUs in this process, unsupervised: an FMU's exit() or crash then ends "
        "atvsim with no message and its own exit code (for a debugger; see docs/reliability.md)",
    )
    run.add_argument(
        "--pose",
        action="store_true",
        help="also record the plant's poses (pose_* variables), for `atvsim replay`",
    )
    run.set_defaults(func=_cmd_run)
    rep = sub.add_parser("replay", help="a 3D replay of a run (recorded with --pose): an offline HTML file")
    rep.add_argument("run_dir", metavar="RUN_DIR", help="the output folder of `atvsim run --pose`")
    rep.add_argument("-o", "--output", help="the HTML file (default: RUN_DIR/replay.html)")
    rep.add_argument("--fps", type=float, default=25.0, help="frames per second of the replay (default 25)")
    rep.add_argument(
        "--screenshot",
        type=float,
        action="append",
        metavar="T",
        help="also write RUN_DIR/replay_<T>s.png, the view at T s (repeatable; needs Chromium)",
    )
    rep.add_argument("--video", metavar="FILE.mp4", help="also render an MP4 of the replay (needs Chromium)")
    rep.add_argument(
        "--exudyn",
        action="store_true",
        help="also write RUN_DIR/exudyn_view.py, which opens the run in Exudyn's SolutionViewer",
    )
    rep.add_argument("--start", type=float, default=0.0, help="the video's first time [s] (default 0)")
    rep.add_argument("--end", type=float, help="the video's last time [s] (default: the run's end)")
    rep.set_defaults(func=_cmd_replay)
    exp = sub.add_parser("export-ssp", help="write a system or scenario as an SSP 1.0 archive with its FMUs")
    exp.add_argument("system", help="the scenario or system TOML file")
    exp.add_argument("-o", "--output", help="the .ssp file (default: <system name>.ssp)")
    exp.set_defaults(func=_cmd_export_ssp)
    info = sub.add_parser("info", help="describe an FMU: variables, causality, units, capabilities")
    info.add_argument("fmu")
    info.set_defaults(func=_cmd_info)
    val = sub.add_parser("validate", help="validate FMUs or system files")
    val.add_argument("targets", nargs="+", metavar="FMU|SYSTEM.toml|SCENARIO.toml|X.ssp")
    val.set_defaults(func=_cmd_validate)
    check = sub.add_parser("check", help="run scenarios and check their expectations (a test suite)")
    check.add_argument("targets", nargs="+", metavar="SCENARIO_OR_DIR")
    check.add_argument("-o", "--output", default=str(Path("out") / "check"), help="results folder")
    check.add_argument("--junit", help="JUnit XML file (default: OUTPUT/junit.xml)")
    check.set_defaults(func=_cmd_check)
    report = sub.add_parser("report", help="plots and a Markdown report of a campaign directory")
    report.add_argument("campaign", metavar="CAMPAIGN_DIR")
    report.add_argument("-o", "--output", help="report folder (default: CAMPAIGN_DIR/report)")
    report.add_argument(
        "--metric", help="the metric mapped: one of the campaign's (default: its first declared one)"
    )
    report.set_defaults(func=_cmd_report)
    ev = sub.add_parser(
        "evaluate",
        help="the evaluation set: indicator and controller, open and closed loop (docs/indicator.md)",
    )
    ev.add_argument(
        "folder", nargs="?", default=str(Path("scenarios") / "evaluation"), help="the set's folder"
    )
    ev.add_argument(
        "-o", "--output", default=str(Path("out") / "evaluation"), help="results folder (resumable)"
    )
    ev.add_argument("--only", nargs="+", default=[], metavar="NAME", help="run only these scenarios")
    ev.add_argument("--subset", metavar="FILE", help="run only the scenarios this file names, one per line")
    ev.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    ev.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="an existing Dask scheduler")
    ev.add_argument("--no-progress", action="store_true", help="never show the progress bar")
    ev.add_argument(
        "--docs", action="store_true", help="also put the tables into docs/indicator.md, controller.md"
    )
    ev.add_argument("--check", action="store_true", help="exit 5 if a goal is not met (as atvsim check)")
    ev.add_argument(
        "--sensors",
        choices=sensor_presets(),
        help="run every case on this sensor preset, once per seed (the files state ideal)",
    )
    ev.add_argument(
        "--seeds",
        metavar="N|a,b,c",
        help="with --sensors: N seeds 0..N-1 (default 5), or the seeds listed",
    )
    ev.add_argument(
        "--against",
        metavar="DIR",
        help="with --sensors: the ideal evaluation whose median lead is the reference "
        "(default: the ideal runs, made into OUTDIR too)",
    )
    ev.set_defaults(func=_cmd_evaluate)
    build = sub.add_parser("build-fmus", help="build atvsim's FMUs")
    build.add_argument("-o", "--output", default=str(DEFAULT_FMU_DIR), help="destination folder")
    build.add_argument(
        "--fmi-version",
        choices=("2.0", "3.0"),
        default="2.0",
        help="3.0: the WSM, controller and plant FMUs in FMI 3.0 (default 2.0: every FMU and the examples)",
    )
    build.set_defaults(func=_cmd_build_fmus)
    from .campaign.cli import add_parser as add_campaign_parser

    add_campaign_parser(sub)
    return p


def _sigterm_as_interrupt(signum: int, frame: object) -> None:
    raise _Terminated


class _Terminated(KeyboardInterrupt):
    """SIGTERM outside a run: unwinds as SIGINT does, so that nothing is left half written."""


def main(argv: Sequence[str] | None = None, supervise: bool = False) -> int:
    """The command line ``argv`` (default ``sys.argv[1:]``); its exit code. ``supervise``
    (the ``atvsim`` command's): ``run`` goes to a child process that a crashing FMU
    cannot take this one down with (``atvsim.supervise``; not with ``--in-process``)."""
    import signal

    from cosim import blackbox

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = _parser()
    args = parser.parse_args(argv)
    supervised = blackbox.install() is not None  # this process is a supervised run
    if supervise and not supervised and args.command == "run" and not args.in_process:
        from . import supervise as supervisor

        if supervisor.available():
            timeout = args.step_timeout if args.step_timeout and args.step_timeout > 0 else None
            return supervisor.supervise(argv, run_outdir(args), timeout)
    signal.signal(signal.SIGTERM, _sigterm_as_interrupt)  # a run installs its own for its steps
    logging.basicConfig(
        level=logging.DEBUG if args.debug else logging.WARNING,
        format="atvsim: %(message)s",
        stream=sys.stderr,
    )
    try:
        return args.func(args)
    except CosimError as err:
        if args.debug:
            raise
        print(f"atvsim: {err}", file=sys.stderr)
        return err.exit_code
    except ParameterFileError as err:  # e.g. build-fmus with a broken parameter file
        if args.debug:
            raise
        print(f"atvsim: {err}", file=sys.stderr)
        return EXIT_INVALID
    except PlantError as err:  # the plant run in this process (the offline tools)
        if args.debug:
            raise
        print(f"atvsim: {err}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt as err:  # SIGINT/SIGTERM outside a run (a campaign, a build): no traceback
        name, code = (
            ("SIGTERM", EXIT_TERMINATED) if isinstance(err, _Terminated) else ("SIGINT", EXIT_INTERRUPTED)
        )
        print(
            f"atvsim: interrupted ({name}); a campaign resumes where it stopped with the same command",
            file=sys.stderr,
        )
        return code
    except BrokenPipeError:  # `atvsim info X.fmu | head`: the reader left, not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except Exception as err:
        if args.debug:
            raise
        print(
            f"atvsim: internal error: {type(err).__name__}: {err} (rerun with --debug for the traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


def entry() -> None:
    """The ``atvsim`` command: :func:`main` (``run`` supervised), then an exit that skips
    the shared libraries' destructors (``atvsim.exit``: pythonfmu's FMU wrapper reads freed
    memory in one)."""
    from cosim.blackbox import mark_ended

    from .exit import exit_without_destructors

    try:
        code = main(supervise=True)
    except SystemExit as err:  # argparse's usage error, a library's sys.exit
        code = err.code if isinstance(err.code, int) else 0 if err.code is None else 1
        if not isinstance(err.code, int | None):
            print(err.code, file=sys.stderr)
    mark_ended(code)  # under a supervisor: this process ends by itself
    exit_without_destructors(code)


if __name__ == "__main__":
    entry()
