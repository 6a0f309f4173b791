"""What a run says happened (summary.json's ``outcome``, the last console line, the
alarm's and the controller's changes in events.jsonl): Fig. 14 on the real plant, the
WSM and the sensors, against its own recorded rows."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.exudyn

ROOT = Path(__file__).resolve().parents[1]


def test_fig14_says_when_it_first_alarmed_how_often_and_its_peak_llt(tmp_path):
    out = tmp_path / "fig14"
    done = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "run", "scenarios/paper/fig14_indicator_slippery.toml",
         "-o", str(out), "--no-progress"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    last = done.stdout.strip().splitlines()[-1]
    summary = json.loads((out / "summary.json").read_text())
    o = summary["outcome"]
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    rises = [e["time"] for e in events if e["kind"] == "change" and e["message"] == "alarm: false -> true"]
    falls = [e["time"] for e in events if e["kind"] == "change" and e["message"] == "alarm: true -> false"]
    assert rises and o["first_alarm"] == rises[0] and o["alarm_episodes"] == len(rises)
    assert len(falls) in (len(rises) - 1, len(rises)) and all(
        f > r for r, f in zip(rises, falls, strict=False)
    )
    assert o["rollover"] is False and o["rollover_time"] is None and o["interventions"] is None
    # against the recorded rows (every 2 steps): the alarm is on from the first row at or past
    # the event, off before; the peak |LLT| is at least the rows' and within a step of their time
    import pyarrow.parquet as pq

    rows = pq.read_table(out / "results.parquet").to_pydict()
    t, alarm, llt = np.array(rows["time"]), np.array(rows["wsm.alarm"]), np.array(rows["plant.LLT"])
    assert not alarm[t < rises[0] - 1e-9].any() and alarm[np.searchsorted(t, rises[0] - 1e-9)]
    assert o["peak_abs_llt"] >= np.abs(llt).max() - 1e-12
    assert abs(t[np.argmax(np.abs(llt))] - o["peak_abs_llt_time"]) <= 0.02 + 1e-9
    assert last == (
        f"outcome: no rollover; first alarm at {rises[0]:.6g} s ({len(rises)} alarm episodes); "
        f"peak |LLT| {o['peak_abs_llt']:.3f} at {o['peak_abs_llt_time']:.6g} s"
    )
