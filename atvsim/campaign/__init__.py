"""Campaigns: parameter sweeps over a base scenario, run on Dask, stored for resume.

Call order::

    from atvsim.campaign import run_campaign
    summary = run_campaign("scenarios/campaigns/fig16.toml", "out/fig16")
    print(summary)      # done, failed, skipped, wall time

Parts: :mod:`.spec` (the campaign file, sweeps, metrics, run ids), :mod:`.store` (the
SQLite index and Parquet files), :mod:`.runner` (Dask execution, retries, progress),
:mod:`.cli` (``atvsim campaign``). The format and semantics are in ``docs/campaigns.md``.
"""

from .runner import CampaignSummary, RunTask, execute_run, run_campaign
from .spec import (
    CampaignSpec,
    MetricKind,
    MetricSpec,
    Range,
    RunSpec,
    Sweep,
    SweepKind,
    apply_override,
    canonical_json,
    load_campaign,
    resolve_runs,
    run_id,
)
from .store import CampaignStore, RunOutcome, Status

__all__ = [
    "CampaignSpec",
    "CampaignStore",
    "CampaignSummary",
    "MetricKind",
    "MetricSpec",
    "Range",
    "RunOutcome",
    "RunSpec",
    "RunTask",
    "Status",
    "Sweep",
    "SweepKind",
    "apply_override",
    "canonical_json",
    "execute_run",
    "load_campaign",
    "resolve_runs",
    "run_campaign",
    "run_id",
]
