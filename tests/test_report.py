"""``atvsim report`` on a real (small) campaign of the plant: heat maps, time plots, Table 3."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_report_of_a_small_morphology_campaign(tmp_path):
    campaign = tmp_path / "mini.toml"
    campaign.write_text(f"""
name = "mini"
base = "{(ROOT / "scenarios" / "paper" / "fig16_morphology.toml").as_posix()}"
[[sweep]]
kind = "grid"
"vehicle.morphology" = ["ISM", "SISM"]
"inputs.speed.to" = [3.0, 5.0]
"inputs.steering.to" = [6.0, 8.0]
"stop" = [7.0]
[[metric]]
name = "llt_ss"
kind = "mean_last"
variable = "plant.LLT"
seconds = 1.0
""")
    out = tmp_path / "camp"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "atvsim.cli",
            "campaign",
            "run",
            str(campaign),
            "-o",
            str(out),
            "--workers",
            "2",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    rep = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "report", str(out)], capture_output=True, text=True, timeout=120
    )
    assert rep.returncode == 0, rep.stderr
    md = (out / "report" / "report.md").read_text()
    assert "8 runs: 8 done, 0 failed" in md
    assert "| morphology=ISM |" in md and "| morphology=SISM |" in md
    for png in ("camp_llt_ss.png", "camp_time.png"):
        assert (out / "report" / png).read_bytes()[:4] == b"\x89PNG"
