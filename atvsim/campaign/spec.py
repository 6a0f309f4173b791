"""Campaign files: load and validate them, expand their sweeps into runs, identify each run.

Call order::

    spec = load_campaign("scenarios/campaigns/fig16.toml")   # parse + validate the file
    base = load_scenario(spec.base)                          # the base scenario (a dict)
    runs = resolve_runs(spec, base)                          # one RunSpec per run, ids unique

A campaign file (TOML)::

    name = "fig16_morphology"        # optional; default: the file's stem
    base = "../paper/fig16.toml"     # the base scenario, relative to this file

    [[sweep]]                        # grid: the cartesian product of the lists
    kind = "grid"
    "vehicle.morphology" = ["ISM", "SISM"]
    "inputs.speed.value" = [1.0, 2.0, 3.0]

    [[sweep]]                        # list: the lists zipped (all the same length)
    kind = "list"
    "ground.mu" = [0.3, 0.6]
    "ground.bank" = [0.0, 0.1]

    [[sweep]]                        # lhs: a Latin hypercube over ranges
    kind = "lhs"
    samples = 8
    seed = 1
    "inputs.steering.value" = { min = 0.03, max = 0.17 }

    [[metric]]                       # extractors, computed on each run's time series
    name = "llt_ss"
    kind = "mean_last"               # or "max_abs", "final", "max", "min", "mean"
    variable = "plant.LLT"
    seconds = 2.0                    # mean_last only: the last N seconds [s]

Several sweeps combine as a product. Keys are dotted paths into the scenario dict
(integer segments index lists; a segment holding a dot is double-quoted, as in
``'inputs."integ.u".value'``); quoted keys and nested tables are equivalent. A run's id
is the SHA-256 of the canonical JSON (sorted keys) of its resolved scenario, without the
loader's metadata keys (``"__source__"`` and any other key starting with ``"__"``).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import InvalidInputError, InvalidSystemError, Problems
from cosim.system import read_toml

RESERVED_SWEEP_KEYS = ("kind", "samples", "seed")


class OverrideError(InvalidInputError, KeyError):
    """A campaign key that does not fit the base scenario (:func:`apply_override`)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class MetricError(InvalidInputError, KeyError):
    """A metric reads a variable the run did not record."""

    def __str__(self) -> str:
        return str(self.args[0])


TOP_LEVEL_KEYS = ("name", "description", "base", "sweep", "metric")


class SweepKind(StrEnum):
    GRID = "grid"  #: the cartesian product of every key's list
    LIST = "list"  #: the lists zipped: run i takes element i of every list
    LHS = "lhs"  #: a Latin hypercube of ``samples`` points over ``{min, max}`` ranges


class MetricKind(StrEnum):
    MEAN_LAST = "mean_last"  #: mean over the last ``seconds`` of the run (a steady state)
    MAX_ABS = "max_abs"  #: max |x| over the run
    FINAL = "final"  #: the last recorded value
    MAX = "max"
    MIN = "min"
    MEAN = "mean"  #: the plain mean of the recorded samples


@dataclass(frozen=True)
class Range:
    """A continuous range of an LHS sweep, ``min <= x <= max`` (the key's own unit)."""

    min: float
    max: float


@dataclass(frozen=True)
class Sweep:
    """One ``[[sweep]]`` table.

    ``values`` maps each dotted key to its list of values (grid, list) or to its
    :class:`Range` (lhs). ``samples`` and ``seed`` are used by lhs only.
    """

    kind: SweepKind
    values: dict[str, list[Any] | Range]
    samples: int = 0
    seed: int = 0

    def points(self) -> list[dict[str, Any]]:
        """The sweep's points, each a dict dotted key -> value, in a deterministic order.

        Grid: the last key varies fastest. List: element i of every list. LHS: SciPy's
        ``scipy.stats.qmc.LatinHypercube`` over the keys in declaration order, with
        ``numpy.random.default_rng(seed)``: one uniform draw in each of ``samples`` equal
        strata per key, the strata of each key in independent random order.
        """
        keys = list(self.values)
        if self.kind is SweepKind.GRID:
            return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*self.values.values())]
        if self.kind is SweepKind.LIST:
            return [dict(zip(keys, combo, strict=True)) for combo in zip(*self.values.values(), strict=True)]
        from scipy.stats import qmc

        unit = qmc.LatinHypercube(d=len(keys), rng=np.random.default_rng(self.seed)).random(self.samples)
        ranges = [self.values[key] for key in keys]
        return [
            {key: float(r.min + (r.max - r.min) * x) for key, r, x in zip(keys, ranges, row, strict=True)}
            for row in unit
        ]


@dataclass(frozen=True)
class MetricSpec:
    """One ``[[metric]]`` extractor: ``kind`` applied to the recorded ``variable``.

    ``seconds`` [s] is the window of ``mean_last``: samples with
    ``time >= time[-1] - seconds`` (all of them when the run is shorter).
    """

    name: str
    kind: MetricKind
    variable: str
    seconds: float = 0.0

    def evaluate(self, data: Mapping[str, np.ndarray]) -> float:
        """The metric on one run's ``data`` (name -> array, with ``"time"`` [s]).

        Raises:
            MetricError: ``variable`` (or ``time``) was not recorded; the message lists
                what was.
        """
        if self.variable not in data:
            recorded = ", ".join(k for k in data if k != "time") or "nothing"
            raise MetricError(
                f"metric '{self.name}': variable '{self.variable}' was not recorded (recorded: {recorded})"
            )
        x = np.asarray(data[self.variable], dtype=float)
        if x.size == 0:
            return math.nan
        if self.kind is MetricKind.MEAN_LAST:
            t = np.asarray(data["time"], dtype=float)
            return float(np.mean(x[t >= t[-1] - self.seconds - 1e-12]))
        if self.kind is MetricKind.MAX_ABS:
            return float(np.max(np.abs(x)))
        if self.kind is MetricKind.FINAL:
            return float(x[-1])
        if self.kind is MetricKind.MAX:
            return float(np.max(x))
        if self.kind is MetricKind.MIN:
            return float(np.min(x))
        return float(np.mean(x))


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign file. ``base`` is the base scenario's path (resolved)."""

    name: str
    source: Path
    base: Path
    sweeps: tuple[Sweep, ...] = ()
    metrics: tuple[MetricSpec, ...] = ()
    description: str = ""
    raw: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: its id, its overrides (dotted key -> value), its scenario."""

    id: str
    parameters: dict[str, Any]
    scenario: dict[str, Any] = field(repr=False)


# --------------------------------------------------------------------------- loading


def load_campaign(path: Path | str) -> CampaignSpec:
    """Read and validate a campaign file; report every problem at once.

    Raises:
        SystemFileError: the file is missing or not valid TOML.
        InvalidSystemError: the campaign is malformed; each problem names the file, the
            key and what would be valid.
    """
    path = Path(path)
    raw = read_toml(path, "campaign")
    p = Problems(str(path))
    for key in raw:
        if key not in TOP_LEVEL_KEYS:
            p.add(f"key '{key}'", f"unknown key; valid: {', '.join(TOP_LEVEL_KEYS)}")
    name = raw.get("name", path.stem)
    if not isinstance(name, str) or not name:
        p.add("key 'name'", "must be a non-empty string")
        name = path.stem
    base = raw.get("base")
    base_path = path.parent
    if not isinstance(base, str) or not base:
        p.add("key 'base'", "required: the base scenario file, relative to this file")
    else:
        base_path = (path.parent / base).resolve()
        if not base_path.is_file():
            p.add("key 'base'", f"base scenario '{base}' not found ({base_path})")
    sweeps = _parse_sweeps(raw.get("sweep", []), p)
    metrics = _parse_metrics(raw.get("metric", []), p)
    p.raise_if_any()
    return CampaignSpec(
        name=name,
        source=path.resolve(),
        base=base_path,
        sweeps=tuple(sweeps),
        metrics=tuple(metrics),
        description=str(raw.get("description", "")),
        raw=raw,
    )


def parse_key(text: str) -> tuple[str, ...]:
    """Split a dotted key into its segments; a double-quoted segment may hold dots.

    ``'inputs."integ.u".value'`` -> ``("inputs", "integ.u", "value")``.

    Raises:
        ValueError: an empty segment or an unclosed quote.
    """
    segments, buf, quoted = [], "", False
    for ch in text:
        if ch == '"':
            quoted = not quoted
        elif ch == "." and not quoted:
            segments.append(buf)
            buf = ""
        else:
            buf += ch
    segments.append(buf)
    if quoted or any(not seg for seg in segments):
        raise ValueError(f"'{text}' is not a dotted key (empty segment or unclosed quote)")
    return tuple(segments)


def format_key(path: tuple[str, ...]) -> str:
    """The dotted form of a key path, quoting segments that hold a dot."""
    return ".".join(f'"{seg}"' if "." in seg else seg for seg in path)


def _flatten(table: Mapping[str, Any], prefix: tuple[str, ...] = ()) -> dict[str, Any]:
    """Dotted keys of a sweep table; a ``{min, max}`` table is a leaf.

    At the sweep's top level a key is a dotted path (:func:`parse_key`); inside a nested
    table (``[sweep.inputs."integ.u"]``) each key is one literal segment, as in TOML.
    """
    out: dict[str, Any] = {}
    for key, value in table.items():
        path = prefix + ((key,) if prefix else parse_key(key))
        if isinstance(value, dict) and not ({"min", "max"} & set(value)):
            out.update(_flatten(value, path))
        else:
            out[format_key(path)] = value
    return out


def _parse_sweeps(items: Any, problems: Problems) -> list[Sweep]:
    if not isinstance(items, list) or not all(isinstance(s, dict) for s in items):
        problems.add("key 'sweep'", "must be an array of tables ([[sweep]])")
        return []
    sweeps, seen = [], {}
    for i, table in enumerate(items):
        here = f"sweep[{i}]"
        kind_text = table.get("kind")
        try:
            kind = SweepKind(kind_text)
        except ValueError:
            valid = ", ".join(k.value for k in SweepKind)
            problems.add(f"{here} key 'kind'", f"{kind_text!r} is not one of {valid}")
            continue
        try:
            values = _flatten({k: v for k, v in table.items() if k not in RESERVED_SWEEP_KEYS})
        except ValueError as err:
            problems.add(here, str(err))
            continue
        if not values:
            problems.add(here, "sweeps no key: give at least one dotted key with its values")
        for key in values:
            if key in seen:
                problems.add(f"{here} key '{key}'", f"already swept by sweep[{seen[key]}]")
            seen[key] = i
        sweep = _parse_sweep_values(kind, table, values, here, problems)
        if sweep is not None:
            sweeps.append(sweep)
    return sweeps


def _parse_sweep_values(
    kind: SweepKind, table: dict[str, Any], values: dict[str, Any], here: str, problems: Problems
) -> Sweep | None:
    n_before = len(problems)
    if kind is SweepKind.LHS:
        samples, seed = table.get("samples"), table.get("seed", 0)
        if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
            problems.add(f"{here} key 'samples'", f"{samples!r}: required, an integer >= 1")
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            problems.add(f"{here} key 'seed'", f"{seed!r}: an integer >= 0")
        ranges: dict[str, list[Any] | Range] = {}
        for key, spec in values.items():
            lo, hi = (spec.get("min"), spec.get("max")) if isinstance(spec, dict) else (None, None)
            extra = set(spec) - {"min", "max"} if isinstance(spec, dict) else set()
            numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in (lo, hi))
            if not numeric or extra or not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                problems.add(
                    f"{here} key '{key}'",
                    f"{spec!r}: an lhs key takes {{min = a, max = b}}, a <= b finite",
                )
                continue
            ranges[key] = Range(float(lo), float(hi))
        if len(problems) > n_before:
            return None
        return Sweep(kind, ranges, samples=samples, seed=seed)
    for extra in ("samples", "seed"):
        if extra in table:
            problems.add(f"{here} key '{extra}'", f"only lhs sweeps take '{extra}'")
    for key, vals in values.items():
        if not isinstance(vals, list) or not vals:
            problems.add(f"{here} key '{key}'", f"{vals!r}: a {kind.value} key takes a non-empty list")
    if kind is SweepKind.LIST and len(problems) == n_before:
        lengths = {k: len(v) for k, v in values.items()}
        if len(set(lengths.values())) > 1:
            text = ", ".join(f"'{k}': {n}" for k, n in lengths.items())
            problems.add(here, f"the lists of a list sweep must have one length; got {text}")
    if len(problems) > n_before:
        return None
    return Sweep(kind, dict(values))


def _parse_metrics(items: Any, problems: Problems) -> list[MetricSpec]:
    if not isinstance(items, list) or not all(isinstance(m, dict) for m in items):
        problems.add("key 'metric'", "must be an array of tables ([[metric]])")
        return []
    metrics, names = [], set()
    valid_keys = {"name", "kind", "variable", "seconds"}
    for i, table in enumerate(items):
        here = f"metric[{i}]"
        n_before = len(problems)
        for key in set(table) - valid_keys:
            problems.add(f"{here} key '{key}'", f"unknown key; valid: {', '.join(sorted(valid_keys))}")
        name, variable = table.get("name"), table.get("variable")
        if not isinstance(name, str) or not name.isidentifier():
            problems.add(f"{here} key 'name'", f"{name!r}: required, an identifier")
        elif name in names:
            problems.add(f"{here} key 'name'", f"'{name}' is already defined")
        names.add(name)
        if not isinstance(variable, str) or not variable:
            problems.add(f"{here} key 'variable'", "required: a recorded variable, e.g. 'plant.LLT'")
        try:
            kind = MetricKind(table.get("kind"))
        except ValueError:
            valid = ", ".join(k.value for k in MetricKind)
            problems.add(f"{here} key 'kind'", f"{table.get('kind')!r} is not one of {valid}")
            continue
        seconds = table.get("seconds", 0.0)
        if kind is MetricKind.MEAN_LAST:
            if isinstance(seconds, bool) or not isinstance(seconds, int | float) or not seconds > 0:
                problems.add(f"{here} key 'seconds'", f"{seconds!r}: mean_last needs seconds > 0 [s]")
        elif "seconds" in table:
            problems.add(f"{here} key 'seconds'", "only mean_last takes 'seconds'")
        if len(problems) == n_before:
            metrics.append(MetricSpec(name, kind, variable, float(seconds)))
    return metrics


# --------------------------------------------------------------------------- resolution


def canonical_json(doc: Any) -> str:
    """The canonical JSON of a scenario: sorted keys, no whitespace, no ``__`` keys.

    Paths and other non-JSON values are written as their ``str``; floats as Python's
    shortest round-trip repr, so 1 and 1.0 differ (as they do in TOML).
    """
    return json.dumps(_strip_meta(doc), sort_keys=True, separators=(",", ":"), default=str, allow_nan=True)


def _strip_meta(doc: Any) -> Any:
    if isinstance(doc, Mapping):
        return {str(k): _strip_meta(v) for k, v in doc.items() if not str(k).startswith("__")}
    if isinstance(doc, list | tuple):
        return [_strip_meta(v) for v in doc]
    return doc


def run_id(scenario: Mapping[str, Any], models: Mapping[str, str] | None = None) -> str:
    """The run's identity: SHA-256 (hex, 64 characters) of :func:`canonical_json`.

    ``models`` names what the run's models are beyond the document (hashes of the FMUs'
    sources or files, and of learnt parameter files: ``atvsim.scenario.model_identity``),
    so that a resume never trusts a run made with other models.
    """
    doc = scenario if not models else {"models": dict(models), "scenario": _strip_meta(scenario)}
    return hashlib.sha256(canonical_json(doc).encode("utf-8")).hexdigest()


def apply_override(doc: dict[str, Any], key: str, value: Any) -> None:
    """Set the dotted ``key`` of ``doc`` to ``value`` in place.

    ``key`` is parsed by :func:`parse_key`. Every segment but the last must exist (a
    table, or a list indexed by an integer segment); the last may be new in a table.

    Raises:
        OverrideError: a segment is missing or does not hold a table or list; the
            message says which.
    """
    parts = parse_key(key)
    node: Any = doc
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        here = format_key(parts[: depth + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise OverrideError(f"'{here}': '{part}' is not an index of the list (length {len(node)})")
            if last:
                node[int(part)] = copy.deepcopy(value)
                return
            node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = copy.deepcopy(value)
                return
            if part not in node:
                have = ", ".join(sorted(str(k) for k in node if not str(k).startswith("__"))) or "nothing"
                raise OverrideError(f"'{here}' is not in the base scenario (that level has: {have})")
            node = node[part]
        else:
            raise OverrideError(f"'{format_key(parts[:depth])}' is a value, not a table: cannot set '{key}'")


def check_runs(
    spec: CampaignSpec, runs: Sequence[RunSpec], parse: Callable[[Mapping[str, Any]], Any]
) -> None:
    """Parse every run's scenario with ``parse`` (``atvsim.scenario.parse_scenario``)
    before anything runs; raise one :class:`InvalidSystemError` naming the campaign file
    with every problem found. A problem that many runs share (a misspelt swept key) is
    listed once, with the parameters of the first run that shows it and the count.
    """
    first: dict[str, tuple[dict[str, Any], int]] = {}
    for run in runs:
        try:
            parse(run.scenario)
        except InvalidSystemError as err:
            for problem in err.problems:
                params, n = first.get(str(problem), (run.parameters, 0))
                first[str(problem)] = (params, n + 1)
    problems = Problems(str(spec.source))
    for what, (params, n) in first.items():
        point = ", ".join(f"{k} = {v!r}" for k, v in params.items()) or "the base scenario"
        problems.add(f"run {point}" + (f" (and {n - 1} more)" if n > 1 else ""), what)
    problems.raise_if_any()


def resolve_runs(spec: CampaignSpec, base: Mapping[str, Any], identity: Any = None) -> list[RunSpec]:
    """Expand the sweeps (their product, in file order) into runs over ``base``.

    Each run is a deep copy of ``base`` with its overrides applied. Runs whose resolved
    scenarios are identical (same id) are merged, the first kept. ``identity``, if
    given, maps a run's document to its models' identity (:func:`run_id`'s ``models``).

    Raises:
        InvalidSystemError: a key does not fit the base scenario (every such key listed,
            naming the campaign file and the sweep).
    """
    per_sweep = [s.points() for s in spec.sweeps]
    problems = Problems(str(spec.source))
    for i, sweep in enumerate(spec.sweeps):
        probe = copy.deepcopy(dict(base))
        for key in sweep.values:
            try:
                apply_override(probe, key, None)
            except OverrideError as err:
                problems.add(f"sweep[{i}] key '{key}'", str(err))
    problems.raise_if_any()
    runs: dict[str, RunSpec] = {}
    for combo in itertools.product(*per_sweep):
        params: dict[str, Any] = {}
        for point in combo:
            params.update(point)
        doc = copy.deepcopy(dict(base))
        for key, value in params.items():
            apply_override(doc, key, value)
        rid = run_id(doc, identity(doc) if identity else None)
        runs.setdefault(rid, RunSpec(rid, params, doc))
    return list(runs.values())
