"""Partners' masters run the WSM FMU: libcosim (through libcosimpy) gives the same
outputs as our master, within 1e-9, on the same inputs and step."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description

from cosim import ComponentSpec, InputProfile, Interpolation, RecordSpec, SimulationSpec, SystemSpec, simulate

from .test_wsm_vectors import VECTORS, wsm_fmu  # noqa: F401 - wsm_fmu is a fixture

pytestmark = pytest.mark.compiler

libcosimpy = pytest.importorskip("libcosimpy")
OUTPUTS = ("llt", "llt_predicted", "yaw_rate", "beta", "C")


def ours(fmu, case) -> dict[str, np.ndarray]:
    dt, u = case["dt"], np.array(case["inputs"])
    times = tuple(k * dt for k in range(len(u)))
    inputs = [
        InputProfile(f"wsm.{name}", times, tuple(u[:, i]), Interpolation.PREVIOUS)
        for i, name in enumerate(VECTORS["input_fields"])
    ]
    spec = SystemSpec(
        [ComponentSpec("wsm", fmu, parameters={"sample_period": dt})],  # one sample per step
        SimulationSpec(step=dt, stop=len(u) * dt),
        inputs=inputs,
        record=RecordSpec(tuple(f"wsm.{o}" for o in OUTPUTS)),
    )
    r = simulate(spec)
    return {o: r[f"wsm.{o}"][1:] for o in OUTPUTS}


def libcosim(fmu, case) -> dict[str, np.ndarray]:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    refs = {v.name: v.valueReference for v in read_model_description(str(fmu)).modelVariables}
    execution = CosimExecution.from_step_size(step_size=round(case["dt"] * 1e9))
    slave = CosimLocalSlave(fmu_path=str(fmu), instance_name="wsm")
    index = execution.add_local_slave(local_slave=slave)
    assert index >= 0
    assert execution.real_initial_value(index, refs["sample_period"], case["dt"])  # one sample per step
    manipulator = CosimManipulator.create_override()
    assert execution.add_manipulator(manipulator=manipulator)
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer=observer)
    ins = [refs[name] for name in VECTORS["input_fields"]]
    outs = [refs[o] for o in OUTPUTS]
    rows = []
    for u in case["inputs"]:
        manipulator.slave_real_values(index, ins, list(u))
        assert execution.step(step_count=1)
        rows.append(observer.last_real_values(slave_index=index, variable_references=outs))
    a = np.array(rows)
    return {o: a[:, i] for i, o in enumerate(OUTPUTS)}


@pytest.mark.parametrize("case", VECTORS["indicator"][:2], ids=lambda c: c["name"])
def test_libcosim_and_our_master_agree(wsm_fmu, case):  # noqa: F811 - pytest fixture
    a, b = ours(wsm_fmu, case), libcosim(wsm_fmu, case)
    for o in OUTPUTS:
        np.testing.assert_allclose(b[o], a[o], rtol=1e-9, atol=1e-12, err_msg=o)
    # and both are the shared vectors
    expected = np.array(case["outputs"])[:, VECTORS["output_fields"].index("llt")]
    np.testing.assert_allclose(a["llt"], expected, rtol=1e-9, atol=1e-12)
