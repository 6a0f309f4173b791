"""libcosim's own demo archive, run by atvsim and by libcosim (libcosimpy).

The archive (``tests/data/ssp/libcosim_demo/``, MPL-2.0, README there) holds a
knuckle-boom crane and its controller, two 20-sim FMUs that feed each other through
outputs that depend on every input (an algebraic loop), and libcosim's OSP annotation
giving the step, 1e-4 s. atvsim runs it the way libcosim does (Jacobi: every connection
read at the previous communication point), refuses it under Gauss-Seidel naming the
loop, and its outputs equal libcosim's within ``PEAK_RTOL`` of each output's peak
magnitude. On libcosim's own time grid (integer nanoseconds) the two are equal bit for
bit, which shows the whole difference is where each tool puts the communication points.
ecos (ecospy, the bench extra) runs it too when it is installed.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from cosim import Execution, RecordSpec, validate_system
from cosim.algorithm import Jacobi
from cosim.ssp import load_ssp

libcosimpy = pytest.importorskip("libcosimpy", reason="libcosimpy (the test extra) is not installed")

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "tests" / "data" / "ssp" / "libcosim_demo" / "demo.ssp"
H_NS = 100_000  #: the archive's baseStepSize, 1e-4 s, in libcosim's integer nanoseconds
STOP = 0.2  #: [s] 2000 steps: a few seconds of wall time; docs/exchange.md gives the full 1 s
#: |atvsim - libcosim| <= PEAK_RTOL * max |libcosim| per output over the run (measured:
#: 4.2e-9 to 0.2 s, 1.4e-8 to 1 s, from the FMUs' sensitivity to the last bits of t and h)
PEAK_RTOL = 1e-6
#: the same against ecos, which accumulates t += h (measured: 3.1e-7 to 1 s)
ECOS_PEAK_RTOL = 1e-5
OUTPUTS = {
    "CraneController": ("p_Crane.e[1]", "p_Crane.e[2]", "p_Crane.e[3]"),
    "KnuckleBoomCrane": (
        "p_Crane.f[1]", "p_Crane.f[2]", "p_Crane.f[3]", "Act_Limits[1]", "Act_Limits[2]", "Act_Limits[3]",
    ),
}  # fmt: skip
NAMES = [f"{comp}.{var}" for comp, variables in OUTPUTS.items() for var in variables]


def libcosim_run(stop: float) -> dict[str, np.ndarray]:
    """libcosim's own SSP loader and fixed-step algorithm, plainly: the outputs after each
    step, at t = h, 2h, ... stop (its last-value observer has nothing before the first)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(str(DEMO))  # the step from its OSP annotation
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer=observer)
    reads = []
    for info in execution.slave_infos():
        comp = info.name.decode()
        refs = {v.name.decode(): v.reference for v in execution.slave_variables(info.index)}
        reads.append((info.index, [refs[v] for v in OUTPUTS[comp]]))
    rows = []
    for _ in range(round(stop * 1e9 / H_NS)):
        assert execution.step(step_count=1)
        rows.append([x for index, refs in reads for x in observer.last_real_values(index, refs)])
    assert execution.status().current_time == round(stop * 1e9)
    names = [f"{i.name.decode()}.{v}" for i in execution.slave_infos() for v in OUTPUTS[i.name.decode()]]
    return dict(zip(names, np.array(rows).T, strict=True))


@pytest.fixture(scope="module")
def libcosim() -> dict[str, np.ndarray]:
    return libcosim_run(STOP)


@pytest.mark.heavy
def test_atvsim_run_equals_libcosim_within_the_tolerance(libcosim, tmp_path):
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "run", str(DEMO), "--stop", str(STOP), "--algorithm", "jacobi",
         "-o", str(out), "--no-progress"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    # the run says which coupling it chose and why, and names the loop it steps
    assert "note: demo.ssp: coupling jacobi (algorithm= / --algorithm)" in done.stderr
    assert "step 0.0001 s from the OSP FixedStepAlgorithm annotation's baseStepSize" in done.stderr
    assert "algebraic loop CraneController." in done.stderr and "Jacobi steps it" in done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["steps"] == 2000
    assert any("algebraic loop" in n for n in summary["notes"])
    table = pq.read_table(out / "results.parquet").to_pydict()
    np.testing.assert_allclose(table["time"][1:], np.arange(1, 2001) * 1e-4, rtol=0, atol=1e-15)
    worst = 0.0
    for name in NAMES:
        ours, theirs = np.array(table[name][1:]), libcosim[name]  # both at t = h ... STOP
        peak = np.abs(theirs).max()
        assert peak > 0, name  # every compared output moves
        diff = np.abs(ours - theirs).max()
        assert diff <= PEAK_RTOL * peak, f"{name}: max |atvsim - libcosim| {diff:.3g}, peak {peak:.3g}"
        worst = max(worst, diff / peak)
    print(f"worst max |atvsim - libcosim| / peak over {STOP} s: {worst:.2g}")


class LibcosimClock(Jacobi):
    """atvsim's Jacobi on libcosim's time grid: t_k = (k * 100000 ns) / 1e9 and
    h_k = t_(k+1) - t_k, as libcosim's ``to_double_time_point``/``to_double_duration``
    hand them to ``fmi2DoStep``, instead of atvsim's t0 + k*h and h."""

    def setup(self, coupling):
        super().setup(coupling)
        for node in self.nodes:
            step = node.slave.do_step

            def on_nanoseconds(t: float, h: float, step=step) -> bool:
                k = round(t * 1e9 / H_NS)
                start = k * H_NS / 1e9
                return step(start, (k + 1) * H_NS / 1e9 - start)

            node.slave.do_step = on_nanoseconds


def test_on_libcosims_time_grid_atvsim_equals_libcosim_bit_for_bit(libcosim):
    spec = load_ssp(DEMO, stop=STOP)
    spec = type(spec)(spec.components, spec.simulation, spec.connections, record=RecordSpec(tuple(NAMES)))
    resolved = validate_system(spec)
    assert resolved.recorded == NAMES  # exact names, though '[1]' would be a wildcard's class
    r = Execution(resolved, algorithm=LibcosimClock()).run()
    for name in NAMES:
        np.testing.assert_array_equal(r[name][1:], libcosim[name], err_msg=name)


@pytest.mark.heavy
def test_gauss_seidel_is_refused_naming_the_loop_and_the_remedy(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "run", str(DEMO), "--stop", "0.01", "--algorithm",
         "gauss-seidel", "-o", str(tmp_path / "out"), "--no-progress"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 3, done.stderr
    assert "demo.ssp: connections: algebraic loop: CraneController.Act_Limits[1] -> " in done.stderr
    assert "Gauss-Seidel cannot order it" in done.stderr and "--algorithm jacobi" in done.stderr


def test_ecos_runs_the_archive_within_its_tolerance(libcosim):
    """ecos (ecospy, the bench extra: ``python3 dev.py exchange`` installs it) on the same
    archive. ecos applies an SSD's inline parameter set only when it is named at init."""
    ecos = pytest.importorskip("ecospy.EcosSimulation", reason="ecospy (the bench extra) is not installed")
    sim = ecos.EcosSimulation(step_size=H_NS / 1e9, ssp_path=str(DEMO))
    try:
        assert sim.init(parameter_set="initialValues")  # the archive's Spring_Joint.k, mt0_init
        ids = [name.replace(".", "::", 1) for name in NAMES]
        rows = []
        for _ in range(round(STOP * 1e9 / H_NS)):
            sim.step(1)
            rows.append([sim.get_real(i) for i in ids])
    finally:
        sim.terminate()
    theirs = dict(zip(NAMES, np.array(rows).T, strict=True))
    for name in NAMES:
        peak = np.abs(libcosim[name]).max()
        diff = np.abs(theirs[name] - libcosim[name]).max()
        assert diff <= ECOS_PEAK_RTOL * peak, f"{name}: max |ecos - libcosim| {diff:.3g}, peak {peak:.3g}"
