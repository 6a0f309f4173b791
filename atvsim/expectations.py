"""Expectations declared in scenarios, checked on a run's results (``atvsim check``).

A scenario's ``[[expect]]`` entries, each with a ``kind``:

====================  ==========================================================
``max_abs_below``     max |variable| < ``below`` over [start, end]
``max_abs_above``     max |variable| > ``above`` over [start, end]
``band``              ``min`` <= variable <= ``max`` over [start, end]
``final_below``       the final value < ``below`` (``final_above``: > ``above``)
``no_rollover``       the plant never reports a rollover
``rollover``          the plant rolls over, within [start, end] if given
``alarm_before``      the Boolean ``variable`` is true at or before ``time``
``no_alarm``          the Boolean ``variable`` is never true
====================  ==========================================================

Each failure says the value and the time at which it failed. ``to_junit`` writes the
results as JUnit XML for CI systems.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import numpy as np

from cosim.errors import Problems

ROLLOVER = "plant.rollover"
#: kind -> the keys it requires (besides ``kind``)
KINDS: dict[str, tuple[str, ...]] = {
    "max_abs_below": ("variable", "below"),
    "max_abs_above": ("variable", "above"),
    "no_rollover": (),
    "rollover": (),
    "alarm_before": ("variable", "time"),
    "no_alarm": ("variable",),
    "band": ("variable",),
    "final_below": ("variable", "below"),
    "final_above": ("variable", "above"),
}


@dataclass(frozen=True)
class Expectation:
    """One ``[[expect]]`` entry. The window is [``start``, ``end``] [s] (unbounded by
    default); ``below``/``above``/``min``/``max`` are limits in the variable's unit,
    ``time`` [s] the deadline of ``alarm_before``; ``name`` labels it in reports."""

    kind: str
    variable: str | None = None
    below: float | None = None
    above: float | None = None
    min: float = -math.inf
    max: float = math.inf
    start: float = -math.inf
    end: float = math.inf
    time: float | None = None
    name: str | None = None

    @property
    def reads(self) -> str | None:
        """The recorded variable the check reads."""
        return ROLLOVER if self.kind in ("rollover", "no_rollover") else self.variable


def parse_expectations(p: Problems, items: Any) -> tuple[Expectation, ...]:
    """The records of a scenario's ``expect`` array; problems go to ``p``."""
    if not isinstance(items, list):
        p.add("expect", "must be an array of tables ([[expect]])")
        return ()
    out = []
    numbers = [f.name for f in fields(Expectation) if f.name not in ("kind", "variable", "name")]
    for i, ex in enumerate(items):
        key = f"expect[{i}]"
        if not isinstance(ex, dict):
            p.add(key, "must be a table with 'kind'")
            continue
        before = len(p)
        p.keys(ex, {f.name for f in fields(Expectation)}, key)
        kind = ex.get("kind")
        if kind is None:
            p.add(f"{key}.kind", f"missing; valid: {', '.join(KINDS)}")
        elif kind not in KINDS:
            p.add(f"{key}.kind", f"{kind!r} is not valid; valid values: {', '.join(map(repr, KINDS))}")
        else:
            for k in KINDS[kind]:
                if k not in ex:
                    p.add(f"{key}.{k}", f"missing; a {kind} expectation needs {', '.join(KINDS[kind])}")
        for k in ("variable", "name"):
            if k in ex and not isinstance(ex[k], str):
                p.add(f"{key}.{k}", f"must be a string, got {ex[k]!r}")
        values = {k: p.number(ex, k, key) for k in numbers if k in ex}
        if len(p) == before:
            out.append(Expectation(kind, ex.get("variable"), name=ex.get("name"), **values))
    return tuple(out)


@dataclass(frozen=True)
class Outcome:
    """The result of one expectation."""

    name: str
    kind: str
    passed: bool
    message: str
    value: float | None = None
    time: float | None = None


def variables_needed(expects: Sequence[Expectation]) -> list[str]:
    """The recorded variables the expectations read."""
    out = []
    for ex in expects:
        if ex.reads and ex.reads not in out:
            out.append(ex.reads)
    return out


def _window(t: np.ndarray, ex: Expectation) -> np.ndarray:
    return (t >= ex.start) & (t <= ex.end)


def _uncovered(t: np.ndarray, w: np.ndarray, ex: Expectation) -> str | None:
    """Why a window check cannot pass: no sample in it, or a run that ended inside it (a
    window the run did not reach would otherwise pass vacuously)."""
    if not w.any():
        end = f", the run ended at t = {t[-1]:.3f} s" if len(t) else ""
        return f"the window [{ex.start:g}, {ex.end:g}] s holds no sample{end}"
    end = ex.end
    step = float(t[-1] - t[-2]) if len(t) > 1 else 0.0
    if math.isfinite(end) and t[-1] < end - step - 1e-9:
        return f"the run ended at t = {t[-1]:.3f} s, inside the window (it ends at {end:g} s)"
    return None


def _check(ex: Expectation, data: Mapping[str, np.ndarray]) -> tuple[bool, str, float | None, float | None]:
    kind, t = ex.kind, np.asarray(data["time"], dtype=float)
    name = ex.reads
    if name not in data:
        return False, f"'{name}' was not recorded", None, None
    x = np.asarray(data[name], dtype=float)
    w = _window(t, ex)
    if kind in ("max_abs_below", "max_abs_above", "band") and (why := _uncovered(t, w, ex)):
        return False, why, None, None
    if kind in ("max_abs_below", "max_abs_above"):
        i = int(np.argmax(np.where(w, np.abs(x), -np.inf)))
        limit = ex.below if kind == "max_abs_below" else ex.above
        ok = abs(x[i]) < limit if kind == "max_abs_below" else abs(x[i]) > limit
        return ok, f"max |{name}| = {abs(x[i]):.6g} at t = {t[i]:.3f} s (limit {limit:g})", abs(x[i]), t[i]
    if kind == "band":
        bad = w & ((x < ex.min) | (x > ex.max))
        if bad.any():
            i = int(np.argmax(bad))
            return (
                False,
                f"{name} = {x[i]:.6g} at t = {t[i]:.3f} s, outside [{ex.min:g}, {ex.max:g}]",
                x[i],
                t[i],
            )
        return True, f"{name} inside the band over the window", None, None
    if kind in ("final_below", "final_above"):
        limit = ex.below if kind == "final_below" else ex.above
        ok = x[-1] < limit if kind == "final_below" else x[-1] > limit
        return ok, f"final {name} = {x[-1]:.6g} at t = {t[-1]:.3f} s (limit {limit:g})", x[-1], t[-1]
    true = x > 0.5
    first = float(t[np.argmax(true)]) if true.any() else None
    if kind == "no_rollover":
        return (
            first is None,
            "no rollover" if first is None else f"rollover at t = {first:.3f} s",
            None,
            first,
        )
    if kind == "rollover":
        ok = first is not None and ex.start <= first <= ex.end
        return ok, "no rollover" if first is None else f"rollover at t = {first:.3f} s", None, first
    if kind == "no_alarm":
        return (
            first is None,
            "no alarm" if first is None else f"{name} true at t = {first:.3f} s",
            None,
            first,
        )
    if kind == "alarm_before":
        ok = first is not None and first <= ex.time
        when = "never" if first is None else f"at t = {first:.3f} s"
        return ok, f"{name} first true {when} (required by {ex.time:g} s)", None, first
    return False, f"unknown expectation kind {kind!r}", None, None


def evaluate(expects: Sequence[Expectation], data: Mapping[str, np.ndarray]) -> list[Outcome]:
    """Check every expectation on recorded ``data`` (``time`` and the variables)."""
    out = []
    for i, ex in enumerate(expects):
        ok, msg, value, time = _check(ex, data)
        name = ex.name or f"expect[{i}] {ex.kind} {ex.variable or ''}".strip()
        out.append(Outcome(name, ex.kind, bool(ok), msg, value, time))
    return out


def to_junit(suites: Mapping[str, Sequence[Outcome] | str], path: Path) -> Path:
    """Write JUnit XML: one testsuite per scenario (a string = the run's error)."""
    root = ET.Element("testsuites")
    for suite, outcomes in suites.items():
        s = ET.SubElement(root, "testsuite", name=suite)
        if isinstance(outcomes, str):
            case = ET.SubElement(s, "testcase", name="run", classname=suite)
            ET.SubElement(case, "error", message=outcomes.splitlines()[0]).text = outcomes
            s.set("tests", "1")
            s.set("errors", "1")
            s.set("failures", "0")
            continue
        s.set("tests", str(len(outcomes)))
        s.set("failures", str(sum(not o.passed for o in outcomes)))
        s.set("errors", "0")
        for o in outcomes:
            case = ET.SubElement(s, "testcase", name=o.name, classname=suite)
            if not o.passed:
                ET.SubElement(case, "failure", message=o.message, type=o.kind).text = o.message
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path
