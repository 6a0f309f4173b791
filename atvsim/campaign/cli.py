"""``atvsim campaign``: run a campaign, or show its plan, from the command line.

Commands::

    atvsim campaign run CAMPAIGN.toml [-o DIR] [--scheduler tcp://HOST:PORT] [--workers N]
                                      [--retries K] [--no-progress]
    atvsim campaign plan CAMPAIGN.toml            # list the runs (id, overrides); run nothing

``run`` exits 0 when every run is done (or skipped as already done), 4 when any run
failed (the others are stored), 3 for an invalid campaign or base scenario.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

EXIT_OK, EXIT_FAILED = 0, 4


def _cmd_run(args: argparse.Namespace) -> int:
    from .runner import run_campaign

    summary = run_campaign(
        Path(args.campaign),
        Path(args.output) if args.output else None,
        scheduler=args.scheduler,
        workers=args.workers,
        retries=args.retries,
        progress=not args.no_progress,
    )
    print(summary)
    index = summary.outdir / "index.sqlite"
    for n, (rid, error) in enumerate(summary.failures.items()):
        lines = (error or "").splitlines() or [""]
        # the first failure in full (its reason is often on the lines after the first)
        print(f"  failed {rid[:16]}: " + ("\n    ".join(lines) if n == 0 else lines[0]), file=sys.stderr)
    if summary.failures:
        print(
            f"  every failed run's reason: sqlite3 {index} "
            "\"select id, error from runs where status = 'failed'\"",
            file=sys.stderr,
        )
    print(f"  index    {index}")
    return EXIT_FAILED if summary.failed else EXIT_OK


def _cmd_plan(args: argparse.Namespace) -> int:
    from .runner import _model_identity, _scenario_load, _scenario_parse
    from .spec import check_runs, load_campaign, resolve_runs

    spec = load_campaign(Path(args.campaign))
    runs = resolve_runs(spec, _scenario_load(spec.base), _model_identity())
    check_runs(spec, runs, _scenario_parse)
    print(f"campaign {spec.name}: base {spec.base}, {len(runs)} run(s)")
    for run in runs:
        print(f"  {run.id[:16]}  {json.dumps(run.parameters, sort_keys=True)}")
    return EXIT_OK


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``campaign run|plan`` to the ``atvsim`` sub-command parsers ``sub``."""
    camp = sub.add_parser("campaign", help="parameter sweeps over a scenario, on Dask")
    csub = camp.add_subparsers(dest="campaign_command", required=True)
    run = csub.add_parser("run", help="run or resume a campaign")
    run.add_argument("campaign", help="the campaign TOML file")
    run.add_argument("-o", "--output", help="campaign directory (default: out/<campaign file stem>)")
    run.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="an existing Dask scheduler")
    run.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    run.add_argument(
        "--retries", type=int, default=2, help="extra attempts for a run whose worker dies (default 2)"
    )
    run.add_argument("--no-progress", action="store_true", help="never show the progress bar")
    run.set_defaults(func=_cmd_run)
    plan = csub.add_parser("plan", help="list a campaign's runs without running them")
    plan.add_argument("campaign", help="the campaign TOML file")
    plan.set_defaults(func=_cmd_plan)
