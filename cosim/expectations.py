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
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

ROLLOVER = "plant.rollover"


@dataclass(frozen=True)
class Outcome:
    """The result of one expectation."""

    name: str
    kind: str
    passed: bool
    message: str
    value: float | None = None
    time: float | None = None


def variables_needed(expects: Sequence[Mapping]) -> list[str]:
    """The recorded variables the expectations read."""
    out = []
    for ex in expects:
        name = ROLLOVER if ex.get("kind") in ("rollover", "no_rollover") else ex.get("variable")
        if name and name not in out:
            out.append(name)
    return out


def _window(t: np.ndarray, ex: Mapping) -> np.ndarray:
    return (t >= ex.get("start", -math.inf)) & (t <= ex.get("end", math.inf))


def _uncovered(t: np.ndarray, w: np.ndarray, ex: Mapping) -> str | None:
    """Why a window check cannot pass: no sample in it, or a run that ended inside it (a
    window the run did not reach would otherwise pass vacuously)."""
    if not w.any():
        end = f", the run ended at t = {t[-1]:.3f} s" if len(t) else ""
        return (
            f"the window [{ex.get('start', -math.inf):g}, {ex.get('end', math.inf):g}] s holds no sample{end}"
        )
    end = ex.get("end", math.inf)
    step = float(t[-1] - t[-2]) if len(t) > 1 else 0.0
    if math.isfinite(end) and t[-1] < end - step - 1e-9:
        return f"the run ended at t = {t[-1]:.3f} s, inside the window (it ends at {end:g} s)"
    return None


def _check(ex: Mapping, data: Mapping[str, np.ndarray]) -> tuple[bool, str, float | None, float | None]:
    kind, t = ex["kind"], np.asarray(data["time"], dtype=float)
    name = ROLLOVER if kind in ("rollover", "no_rollover") else ex.get("variable")
    if name not in data:
        return False, f"'{name}' was not recorded", None, None
    x = np.asarray(data[name], dtype=float)
    w = _window(t, ex)
    if kind in ("max_abs_below", "max_abs_above", "band") and (why := _uncovered(t, w, ex)):
        return False, why, None, None
    if kind in ("max_abs_below", "max_abs_above"):
        i = int(np.argmax(np.where(w, np.abs(x), -np.inf)))
        limit = ex["below"] if kind == "max_abs_below" else ex["above"]
        ok = abs(x[i]) < limit if kind == "max_abs_below" else abs(x[i]) > limit
        return ok, f"max |{name}| = {abs(x[i]):.6g} at t = {t[i]:.3f} s (limit {limit:g})", abs(x[i]), t[i]
    if kind == "band":
        bad = w & ((x < ex.get("min", -math.inf)) | (x > ex.get("max", math.inf)))
        if bad.any():
            i = int(np.argmax(bad))
            return (
                False,
                f"{name} = {x[i]:.6g} at t = {t[i]:.3f} s, outside [{ex.get('min', -math.inf):g}, "
                f"{ex.get('max', math.inf):g}]",
                x[i],
                t[i],
            )
        return True, f"{name} inside the band over the window", None, None
    if kind in ("final_below", "final_above"):
        limit = ex["below"] if kind == "final_below" else ex["above"]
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
        ok = first is not None and ex.get("start", -math.inf) <= first <= ex.get("end", math.inf)
        return ok, "no rollover" if first is None else f"rollover at t = {first:.3f} s", None, first
    if kind == "no_alarm":
        return (
            first is None,
            "no alarm" if first is None else f"{name} true at t = {first:.3f} s",
            None,
            first,
        )
    if kind == "alarm_before":
        ok = first is not None and first <= ex["time"]
        when = "never" if first is None else f"at t = {first:.3f} s"
        return ok, f"{name} first true {when} (required by {ex['time']:g} s)", None, first
    return False, f"unknown expectation kind {kind!r}", None, None


def evaluate(expects: Sequence[Mapping], data: Mapping[str, np.ndarray]) -> list[Outcome]:
    """Check every expectation on recorded ``data`` (``time`` and the variables)."""
    out = []
    for i, ex in enumerate(expects):
        ok, msg, value, time = _check(ex, data)
        name = ex.get("name") or f"expect[{i}] {ex['kind']} {ex.get('variable', '')}".strip()
        out.append(Outcome(name, ex["kind"], bool(ok), msg, value, time))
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
