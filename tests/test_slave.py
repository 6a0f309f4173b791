"""The slave protocol on a real FMU: call order, accessors, and save/restore of state."""

from __future__ import annotations

import pytest

from cosim.errors import FmuCallError
from cosim.fmu import open_fmu
from cosim.slave import Fmi2Slave
from fmus.build import EXAMPLES_DIR, build_python_fmu


@pytest.fixture(scope="module")
def stateful_integrator(tmp_path_factory):
    return build_python_fmu(
        EXAMPLES_DIR / "atvsim_integrator.py", tmp_path_factory.mktemp("st"), handle_state=True
    )


def started(path, name="s") -> Fmi2Slave:
    slave = Fmi2Slave(name, open_fmu(path))
    slave.instantiate()
    slave.setup(0.0, None)
    slave.accessor(["x0"]).set([2.0])
    slave.enter_initialization()
    slave.exit_initialization()
    return slave


def test_state_save_and_restore_reproduces_the_trajectory(stateful_integrator):
    slave = started(stateful_integrator)
    u, y = slave.accessor(["u"]), slave.accessor(["y"])
    try:
        u.set([0.5])
        for k in range(3):
            slave.do_step(k * 0.1, 0.1)
        state = slave.get_state()
        first = []
        for k in range(3, 6):
            u.set([float(k)])
            slave.do_step(k * 0.1, 0.1)
            first.append(y.get()[0])
        slave.set_state(state)
        again = []
        for k in range(3, 6):
            u.set([float(k)])
            slave.do_step(k * 0.1, 0.1)
            again.append(y.get()[0])
        assert again == first
        assert first[0] == pytest.approx(2.0 + 3 * 0.05 + 0.3)
    finally:
        slave.terminate()
        slave.free()


def test_two_instances_of_one_fmu_are_independent(stateful_integrator):
    a, b = started(stateful_integrator, "a"), started(stateful_integrator, "b")
    try:
        a.accessor(["u"]).set([1.0])
        b.accessor(["u"]).set([-1.0])
        a.do_step(0.0, 1.0)
        b.do_step(0.0, 1.0)
        assert a.accessor(["y"]).get() == [3.0] and b.accessor(["y"]).get() == [1.0]
    finally:
        for s in (a, b):
            s.terminate()
            s.free()


def test_state_calls_fail_clearly_without_the_capability(fmus):
    slave = started(fmus["integrator"])
    try:
        with pytest.raises(FmuCallError, match="component 's': GetFMUstate failed"):
            slave.get_state()
    finally:
        slave.free()
