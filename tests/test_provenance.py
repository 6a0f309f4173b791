"""summary.json records what made a run: the atvsim version, the source commit, Python
and the key packages' versions, each FMU's path, SHA-256 and parameters, and the
scenario as resolved (issue 14 §8). Checked against values computed independently."""

from __future__ import annotations

import hashlib
import json
import platform
import subprocess
from importlib.metadata import version
from pathlib import Path

from cosim import ComponentSpec, SimulationSpec, SystemSpec, simulate

ROOT = Path(__file__).resolve().parents[1]


def test_a_runs_summary_names_everything_that_made_it(tmp_path, fmus):
    spec = SystemSpec(
        [ComponentSpec("t", fmus["terminator"], parameters={"stop_time": 5.0, "warn_time": 0.3})],
        SimulationSpec(step=0.1, stop=1.0),
        [],
    )
    simulate_with = {"scenario": {"source": "made-up.toml", "document": {"stop": 1.0, "__source__": "x"}}}
    from cosim.execution import Execution
    from cosim.validation import validate_system

    Execution(validate_system(spec), tmp_path, metadata=simulate_with).run()
    prov = json.loads((tmp_path / "summary.json").read_text())["provenance"]
    assert prov["atvsim"] == version("atvsim")
    assert prov["python"] == platform.python_version()
    assert prov["packages"]["fmpy"] == version("fmpy") and prov["packages"]["numpy"] == version("numpy")
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode == 0:  # a git checkout (CI's clean clone is one)
        assert prov["commit"].split("+")[0] == head.stdout.strip()
    (fmu,) = prov["fmus"]
    assert fmu["component"] == "t" and Path(fmu["path"]) == Path(fmus["terminator"]).resolve()
    assert fmu["sha256"] == hashlib.sha256(Path(fmus["terminator"]).read_bytes()).hexdigest()
    assert fmu["parameters"] == {"stop_time": 5.0, "warn_time": 0.3}
    assert prov["scenario"] == {"source": "made-up.toml", "document": {"stop": 1.0}}


def test_simulate_passes_the_callers_metadata(tmp_path, fmus):
    spec = SystemSpec([ComponentSpec("t", fmus["terminator"])], SimulationSpec(step=0.1, stop=0.5), [])
    simulate(spec, tmp_path, metadata={"scenario": {"document": {"a": [1, 2]}}})
    prov = json.loads((tmp_path / "summary.json").read_text())["provenance"]
    assert prov["scenario"] == {"document": {"a": [1, 2]}}
