"""``atvsim report CAMPAIGN_DIR``: plots and a Markdown report of a finished campaign.

From the campaign store (``index.sqlite`` and ``runs/<id>.parquet``):

- for a sweep over two numeric keys or more, a heat map of a metric (one of the
  campaign's ``[[metric]]``, by default its first; another is refused naming them) over
  two of them (speed and steering first, else the first two by name) for each
  configuration (every other swept key), on one colour scale, and the
  difference of each configuration against the first (the paper's Fig. 16–19 style);
  over one numeric key, the metric against it, one curve per configuration; every axis
  with its unit (:func:`axis_label`);
- LLT-versus-time plots of the most loaded run of each configuration (Fig. 8, 20 style);
- a table like the paper's Table 3: the metric of each configuration where the nominal
  one (the first value declared in the campaign file) reaches 0.7, and its improvement,
  when the campaign has configurations to compare;
- ``runs.csv``: every run's id, status, outcome (rollover), parameters and metrics.

The heat maps' cells are centred on the swept values (the ticks), each with its value and
"R" where the plant ended the run by rollover; the colour bar names the metric, its kind,
its variable and the variable's unit.

A run the plant ended by rollover has no steady state: its LLT metrics count as 1.

Call order: ``write_report(campaign_dir, outdir=None) -> Path`` of ``report.md``.
"""

from __future__ import annotations

import json
import math
import sqlite3
from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from cosim.errors import SystemFileError
from cosim.observers import atomic_write

from .campaign.store import parquet_readable
from .plotting import pyplot, save_png


@dataclass(frozen=True)
class CampaignRun:
    id: str
    parameters: dict
    status: str
    sim_status: str | None
    metrics: dict[str, float]


def read_campaign(root: Path) -> list[CampaignRun]:
    """Every run of the campaign directory ``root`` with its parameters and metrics."""
    index = root / "index.sqlite"
    if not index.is_file():
        raise SystemFileError(f"{root}: not a campaign directory (no index.sqlite)")
    db = sqlite3.connect(index)
    try:
        metrics: dict[str, dict[str, float]] = defaultdict(dict)
        for rid, name, value in db.execute("SELECT id, name, value FROM metrics"):
            metrics[rid][name] = value
        rows = db.execute("SELECT id, parameters, status, sim_status FROM runs").fetchall()
    except sqlite3.DatabaseError as err:
        raise SystemFileError(f"{index}: the campaign index cannot be read ({err})") from err
    finally:
        db.close()
    runs = [CampaignRun(rid, json.loads(p), st, sim, metrics.get(rid, {})) for rid, p, st, sim in rows]
    # a run the index calls done, whose results file is gone or cut short
    return [
        replace(r, status=DAMAGED)
        if r.status == "done" and not parquet_readable(root / "runs" / f"{r.id}.parquet")
        else r
        for r in runs
    ]


#: the report's status of a run the index calls done but whose Parquet file cannot be read
#: (a truncated or missing file): counted apart, left out of the plots, redone by a resume
DAMAGED = "damaged"


def damaged_runs(runs: list[CampaignRun]) -> list[CampaignRun]:
    """The runs :func:`read_campaign` found damaged."""
    return [r for r in runs if r.status == DAMAGED]


def _numeric(runs: list[CampaignRun], key: str) -> bool:
    return all(
        isinstance(r.parameters.get(key), int | float) and not isinstance(r.parameters.get(key), bool)
        for r in runs
    )


def _axes(runs: list[CampaignRun]) -> tuple[str | None, str | None, list[str]]:
    """(x, y, configuration keys) of a sweep. The axes are numeric swept keys, speed and
    steering first (the paper's plane), then the others in name order: none, one (line
    plots) or two (heat maps). Every other swept key (and every non-numeric one, a
    morphology) is a configuration: one curve, or one map, per value."""
    keys = sorted({k for r in runs for k in r.parameters})
    varying = [k for k in keys if len({json.dumps(r.parameters.get(k)) for r in runs}) > 1]
    numeric = [k for k in varying if _numeric(runs, k)]
    preferred = sorted(numeric, key=lambda k: (0 if "speed" in k else 1 if "steering" in k else 2, k))
    x = preferred[0] if preferred else None
    y = preferred[1] if len(preferred) > 1 else None
    return x, y, [k for k in varying if k not in (x, y)]


def axis_label(key: str, base: Mapping[str, Any] | None = None) -> str:
    """A swept key as an axis label with its unit: ``inputs.speed.to`` -> ``speed to
    [m/s]``; a steering profile's unit is its own (``unit = "deg"`` in the base scenario)."""
    parts = key.split(".")
    unit = None
    if parts[0] == "inputs" and len(parts) >= 3:
        name, field_ = parts[1], parts[-1]
        profile = ((base or {}).get("inputs") or {}).get(name)
        angle = "deg" if isinstance(profile, Mapping) and profile.get("unit") == "deg" else "rad"
        if field_ in ("start", "end", "time"):
            unit = "s"
        elif field_ == "frequency":
            unit = "Hz"
        elif name == "speed":
            unit = "m/s"
        elif name in ("steering", "lean"):
            unit = angle
        label = f"{name} {field_}"
    elif parts[-1] == "mu":
        label, unit = ("μ" if len(parts) == 2 else f"μ ({'.'.join(parts[1:-1])})"), "1"
    elif parts[-1] == "bank_angle":
        label, unit = "bank angle", "rad"
    elif key in ("stop", "step"):
        label, unit = key, "s"
    else:
        label = key
    return f"{label} [{unit}]" if unit else label


class ReportError(SystemFileError):
    """A report that cannot be made as asked (an unknown metric), saying what is valid."""


def declared_metrics(root: Path) -> list[dict[str, Any]]:
    """The campaign's ``[[metric]]`` tables (its copy of the campaign file), in its order."""
    return [m for m in _read_toml(root / "campaign.toml").get("metric", []) if isinstance(m, dict)]


def choose_metric(root: Path, runs: list[CampaignRun], metric: str | None) -> str:
    """``metric``, or the campaign's first declared metric (else the first any run has);
    :class:`ReportError` naming the campaign's metrics when it has no such one."""
    have = [m["name"] for m in declared_metrics(root) if "name" in m]
    have += [k for r in runs for k in r.metrics if k not in have]
    if metric is None:
        if not have:
            raise ReportError(f"{root}: the campaign defines no metric ([[metric]]) and no run has one")
        return have[0]
    if metric not in have:
        listing = ", ".join(have) or "none"
        raise ReportError(f"{root}: the campaign has no metric {metric!r}; its metrics: {listing}")
    return metric


def metric_label(root: Path, metric: str) -> str:
    """``metric`` with what it measures and its unit, for an axis or a colour bar:
    ``llt_ss (mean_last of plant.LLT) [1]``. The unit is the variable's as the plant
    declares it (``plant_exudyn.outputs.OUTPUT_UNITS``), or for another component's the
    unit its runs' Parquet files carry (:func:`column_unit`); none if neither says."""
    for m in declared_metrics(root):
        if m.get("name") == metric and isinstance(m.get("variable"), str):
            var = m["variable"]
            comp, _, name = var.partition(".")
            unit = None
            if comp == "plant":
                from plant_exudyn.outputs import OUTPUT_UNITS

                unit = OUTPUT_UNITS.get(name) or None
            unit = unit or _stored_unit(root, var)
            kind = m.get("kind", "")
            return f"{metric} ({kind} of {var})" + (f" [{unit}]" if unit else "")
    return metric


def _stored_unit(root: Path, variable: str) -> str | None:
    """The unit of ``variable`` in the first of the store's run files that records it."""
    for path in sorted((root / "runs").glob("*.parquet"))[:20]:
        try:
            schema = pq.read_schema(path)
        except (OSError, pa.ArrowException):
            continue
        if variable in schema.names:
            unit = column_unit(schema, variable)
            return unit if unit and unit != "1" else None
    return None


def value(run: CampaignRun, metric: str) -> float:
    """The run's metric; a run the plant ended by rollover counts as LLT-type value 1."""
    if run.sim_status == "terminated" and metric.startswith("llt"):
        return 1.0
    return run.metrics.get(metric, math.nan)


def _read_toml(path: Path) -> dict[str, Any]:
    """A TOML file of the store (its copies of the campaign file and the base scenario),
    or {} when it is missing or unreadable (a store written before the copy existed)."""
    import tomllib

    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return {}


def _declared_order(root: Path) -> dict[str, list]:
    """Each swept key's values in the campaign file's order (its copy in the store): the
    first declared value is the nominal configuration."""
    order: dict[str, list] = {}
    for sweep in _read_toml(root / "campaign.toml").get("sweep", []):
        for key, values in sweep.items():
            if key not in ("kind", "samples", "seed") and isinstance(values, list):
                order.setdefault(key, []).extend(v for v in values if v not in order.get(key, []))
    return order


def _label(run: CampaignRun, config_keys: list[str]) -> str:
    return ", ".join(f"{k.split('.')[-1]}={run.parameters.get(k)}" for k in config_keys) or "all"


def _heatmaps(
    groups, x, y, metric, path: Path, base: Mapping[str, Any] | None = None, label: str | None = None
) -> Path:
    """One map per configuration, and each one's difference against the first: a cell per
    swept pair, centred on its values (the swept values are the ticks, whatever their
    spacing), its value written in it, and a rollover run marked "R"."""
    plt = pyplot()

    labels = list(groups)
    xs = sorted({r.parameters[x] for g in groups.values() for r in g})
    ys = sorted({r.parameters[y] for g in groups.values() for r in g})
    grids, rolled = {}, {}
    for name, runs in groups.items():
        z = np.full((len(ys), len(xs)), np.nan)
        mark = np.zeros((len(ys), len(xs)), dtype=bool)
        for r in runs:
            i, j = ys.index(r.parameters[y]), xs.index(r.parameters[x])
            z[i, j] = value(r, metric)
            mark[i, j] = r.sim_status == "terminated"
        grids[name], rolled[name] = z, mark
    n = len(labels) + (len(labels) - 1)
    fig, axes = plt.subplots(1, n, figsize=(max(3.6, 0.55 * len(xs) + 2.2) * n, 3.6), squeeze=False)
    finite = [np.nanmax(np.abs(g)) for g in grids.values() if np.isfinite(g).any()]
    vmax = max(finite) if finite else 1.0

    def draw(ax, z, mark, vmin, vmax_, cmap, title, bar_label, ink="w"):
        im = ax.imshow(z, origin="lower", aspect="auto", vmin=vmin, vmax=vmax_, cmap=cmap)
        ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs], fontsize=7)
        ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys], fontsize=7)
        for (i, j), v in np.ndenumerate(z):
            if np.isfinite(v):
                text = f"{v:.2f}" + ("\nR" if mark is not None and mark[i, j] else "")
                ax.text(j, i, text, ha="center", va="center", fontsize=5.5, color=ink)
        ax.set_title(title, fontsize=8)
        ax.set_xlabel(axis_label(x, base))
        ax.set_ylabel(axis_label(y, base))
        fig.colorbar(im, ax=ax, label=bar_label)

    for ax, name in zip(axes[0], labels, strict=False):
        draw(ax, grids[name], rolled[name], 0.0, vmax, "viridis", f"{name} (R: rollover)", label or metric)
    for ax, name in zip(axes[0][len(labels) :], labels[1:], strict=False):
        diff = grids[name] - grids[labels[0]]
        lim = np.nanmax(np.abs(diff)) if np.isfinite(diff).any() else 1.0
        draw(
            ax,
            diff,
            None,
            -(lim or 1.0),
            lim or 1.0,
            "RdBu_r",
            f"{name}\nminus {labels[0]}",
            f"difference of {label or metric}",
            ink="k",
        )
    fig.tight_layout()
    return save_png(fig, path, dpi=100)


def _lines(
    groups, x, metric, path: Path, base: Mapping[str, Any] | None = None, label: str | None = None
) -> Path:
    """The metric against the one swept numeric key, one curve per configuration."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for label, runs in groups.items():
        pts = sorted((r.parameters[x], value(r, metric)) for r in runs)
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", lw=1.2, label=label)
    ax.set_xlabel(axis_label(x, base))
    ax.set_ylabel(label or metric)
    ax.grid(alpha=0.3)
    if len(groups) > 1:
        ax.legend(fontsize=7)
    fig.tight_layout()
    return save_png(fig, path, dpi=100)


def _runs_csv(runs: list[CampaignRun], metric: str, path: Path) -> Path:
    """One row per run: its id, status, outcome (``rollover``: the plant ended it), every
    swept parameter and every metric."""
    import csv
    import io

    keys = sorted({k for r in runs for k in r.parameters})
    metrics = sorted({k for r in runs for k in r.metrics}, key=lambda k: (k != metric, k))
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["id", "status", "sim_status", "rollover", *keys, *metrics])
    for r in runs:
        w.writerow(
            [r.id, r.status, r.sim_status or "", int(r.sim_status == "terminated")]
            + [
                json.dumps(r.parameters[k])
                if isinstance(r.parameters.get(k), list | dict)
                else r.parameters.get(k, "")
                for k in keys
            ]
            + [repr(r.metrics[k]) if k in r.metrics else "" for k in metrics]
        )
    with atomic_write(path) as f:
        f.write(buf.getvalue())
    return path


def column_unit(schema: pa.Schema, name: str) -> str:
    """The unit of column ``name`` of a run's Parquet file (its field's ``unit``, which
    the campaign store and the master write from the FMU's declaration), or ''."""
    meta = schema.field(name).metadata or {}
    return meta.get(b"unit", b"").decode()


def _time_plot(root: Path, picks: dict[str, CampaignRun], variable: str, path: Path) -> Path | None:
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(8, 3.6))
    drawn, unit = 0, ""
    for label, run in picks.items():
        f = root / "runs" / f"{run.id}.parquet"
        if not f.is_file():
            continue
        table = pq.read_table(f)
        if variable not in table.column_names:
            continue
        ax.plot(table.column("time").to_numpy(), table.column(variable).to_numpy(), lw=1.2, label=label)
        unit = unit or column_unit(table.schema, variable)
        drawn += 1
    if not drawn:
        plt.close(fig)
        return None
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{variable} [{unit if unit and unit != '1' else '-'}]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return save_png(fig, path, dpi=100)


NOMINAL = 0.7  #: the paper's Table 3 compares configurations where the nominal LLT is 0.7


def improvement_table(
    groups: dict[str, list[CampaignRun]], metric: str, x: str | None, y: str | None
) -> tuple[str, list[tuple[str, float, float, int]]]:
    """The paper's Table 3: at the inputs where the first (nominal) configuration's metric
    is closest to 0.7, each configuration's value, its improvement (nominal − value) /
    nominal, and its number of runs ended by rollover. Returns (where, rows)."""
    labels = list(groups)
    if not labels:
        return "", []

    def key(r: CampaignRun) -> tuple:
        return (r.parameters.get(x), r.parameters.get(y))

    nominal = {key(r): value(r, metric) for r in groups[labels[0]]}
    finite = {k: v for k, v in nominal.items() if math.isfinite(v) and v < 1.0}
    if not finite:
        return "no inputs where the nominal configuration stays below rollover", []
    at = min(finite, key=lambda k: abs(finite[k] - NOMINAL))
    point = ", ".join(f"{k} = {v}" for k, v in ((x, at[0]), (y, at[1])) if k is not None) or "the base inputs"
    where = f"{point} (nominal {metric} {finite[at]:.3f})"
    rows = []
    for label in labels:
        v = next((value(r, metric) for r in groups[label] if key(r) == at), math.nan)
        rolled = sum(r.sim_status == "terminated" for r in groups[label])
        rows.append((label, v, (finite[at] - v) / finite[at], rolled))
    return where, rows


def write_report(
    root: Path | str,
    outdir: Path | str | None = None,
    metric: str | None = None,
    variable: str = "plant.LLT",
    runs: list[CampaignRun] | None = None,
) -> Path:
    """Write ``report.md``, its PNGs and ``runs.csv`` for the campaign directory ``root``.
    ``metric``: one of the campaign's (default its first declared one; another is refused,
    :class:`ReportError`, naming them). ``runs``: :func:`read_campaign`'s, if the caller
    has read them already."""
    root = Path(root)
    runs = read_campaign(root) if runs is None else runs
    metric = choose_metric(root, runs, metric)
    label = metric_label(root, metric)
    out = Path(outdir) if outdir else root / "report"
    out.mkdir(parents=True, exist_ok=True)
    done = [r for r in runs if r.status == "done"]
    x, y, config = _axes(done)
    groups: dict[str, list[CampaignRun]] = {}
    order = _declared_order(root)

    def rank(r: CampaignRun) -> tuple:
        """Declared order of each configuration key's value (undeclared values last)."""
        positions = []
        for k in config:
            declared = order.get(k, [])
            v = r.parameters.get(k)
            positions.append(declared.index(v) if v in declared else len(declared))
        return (*positions, json.dumps([r.parameters.get(k) for k in config]))

    for r in sorted(done, key=rank):
        groups.setdefault(_label(r, config), []).append(r)
    lines = [
        f"# Campaign report: {root.name}",
        "",
        f"{len(runs)} runs: {len(done)} done, {sum(r.status == 'failed' for r in runs)} failed; "
        f"{sum(r.sim_status == 'terminated' for r in done)} ended by the plant (rollover).",
        "",
    ]
    if damaged := damaged_runs(runs):
        lines += [
            f"**{len(damaged)} run(s) damaged**: the index says done, but the results file cannot be "
            "read (cut short or missing), so they are left out below; `atvsim campaign run` on the "
            "same store redoes them: "
            + ", ".join(f"`runs/{r.id}.parquet`" for r in damaged[:10])
            + (f" and {len(damaged) - 10} more" if len(damaged) > 10 else ""),
            "",
        ]
    base = _read_toml(root / "base.toml")  # the base scenario as run: its profiles' units
    if x and y:
        png = _heatmaps(groups, x, y, metric, out / f"{root.name}_{metric}.png", base, label)
        lines += [
            f"## {metric} over {axis_label(x, base)} × {axis_label(y, base)}",
            "",
            f"![{metric}]({png.name})",
            "",
        ]
    elif x:
        png = _lines(groups, x, metric, out / f"{root.name}_{metric}.png", base, label)
        lines += [f"## {metric} against {axis_label(x, base)}", "", f"![{metric}]({png.name})", ""]
    picks = {
        label: max(g, key=lambda r: r.metrics.get("llt_max", r.metrics.get(metric, -math.inf)))
        for label, g in groups.items()
    }
    png = _time_plot(root, picks, variable, out / f"{root.name}_time.png")
    if png:
        lines += [
            f"## {variable} against time, the most loaded run of each configuration",
            "",
            f"![time]({png.name})",
            "",
        ]
    csv_path = _runs_csv(runs, metric, out / "runs.csv")
    lines += [f"Every run, its parameters, metrics and outcome: [{csv_path.name}]({csv_path.name}).", ""]
    if len(groups) < 2:  # one configuration: nothing to compare
        report = out / "report.md"
        with atomic_write(report) as f:
            f.write("\n".join(lines) + "\n")
        return report
    where, rows = improvement_table(groups, metric, x, y)
    lines += [
        "## Improvement against the nominal configuration (the paper's Table 3)",
        "",
        f"At {where}.",
        "",
        f"| configuration | {metric} | improvement against the first | runs ended by rollover |",
        "|---|---:|---:|---:|",
    ]
    for label, v, gain, rolled in rows:
        lines.append(f"| {label} | {v:.3f} | {100 * gain:+.1f} % | {rolled} |")
    report = out / "report.md"
    with atomic_write(report) as f:
        f.write("\n".join(lines) + "\n")
    return report
