"""Nothing downstream of the plant reads a state that no sensor measures (issue 25 §3).

Every standard system's connections (atvsim/scenario.py SYSTEMS), read as data: an input
of a device (any component but the plant and the sensors) is fed by the sensors, the
estimator or another device, never by a plant output (the rider's named inputs are
profiles, not connections); the plant's outputs that feed the sensors are quantities a
sensor measures. A synthetic system that wires the ground's exact bank into the WSM, as
the standard systems did before, fails the check.
"""

from __future__ import annotations

import pytest

from atvsim import scenario as sc

#: what the sensors measure of the plant: its angular velocity (the gyro), the specific
#: force at the IMU's mount (the accelerometer), each wheel's spin (the pickups), the
#: steering angle (its sensor) and its speed over ground (the GNSS)
MEASURED = {
    *(f"omega_{a}" for a in "xyz"),
    *(f"specific_force_{a}" for a in "xyz"),
    *(f"wheel_spin_{w}" for w in ("FL", "FR", "RL", "RR")),
    "steering_angle",
    "speed",
}
#: the components that read the plant itself
READS_THE_PLANT = ("plant", "sensors")


def device_input_problems(system: sc.StandardSystem) -> list[str]:
    """Each connection that breaks the rule, as ``source -> target: why``."""
    out = []
    for source, target, _ in system.connections:
        src, name = source.split(".", 1)
        dst = target.split(".", 1)[0]
        if dst == "sensors" and not (src == "plant" and name in MEASURED):
            out.append(f"{source} -> {target}: the sensors read only what they measure of the plant")
        elif dst not in READS_THE_PLANT and src == "plant":
            out.append(f"{source} -> {target}: a device reads a plant state (no sensor measures it)")
    return out


@pytest.mark.parametrize("name", sorted(sc.SYSTEMS))
def test_no_device_reads_a_plant_state(name):
    system = sc.SYSTEMS[name]
    assert device_input_problems(system) == []
    devices = [c for c in system.components if c not in READS_THE_PLANT]
    if devices:  # the WSM and the controller read the estimator, which reads every reading
        assert {"sensors", "estimator"} <= set(system.components)
        fed = {t.split(".", 1)[1] for _, t, _ in system.connections if t.startswith("sensors.")}
        assert fed == {"omega_x", "omega_y", "omega_z", "specific_force_x", "specific_force_y",
                       "specific_force_z", "wheel_spin_FL", "wheel_spin_FR", "wheel_spin_RL",
                       "wheel_spin_RR", "steering", "speed"}  # fmt: skip
        assert {"estimator.speed", "estimator.yaw_rate", "estimator.bank_angle"} <= {
            s for s, _, _ in system.connections
        }
    # the rider's named inputs go to a device's or the plant's inputs, never to the sensors
    assert not any(t.startswith(("sensors.", "estimator.")) for t in system.inputs.values())


def test_the_ground_bank_wired_into_the_wsm_is_refused():
    """The connection the standard systems had before (the inclinometer that no sensor
    is: the ground's exact bank), and a plant state fed to the sensors, each found."""
    base = sc.SYSTEMS["plant+wsm+controller"]
    bank = ("plant.cross_slope", "wsm.bank_angle", False)
    wired = sc.StandardSystem(
        base.components, (*[c for c in base.connections if c[1] != "wsm.bank_angle"], bank), base.inputs
    )
    assert device_input_problems(wired) == [
        "plant.cross_slope -> wsm.bank_angle: a device reads a plant state (no sensor measures it)"
    ]
    llt = sc.StandardSystem(base.components, (*base.connections, ("plant.LLT", "sensors.speed", False)))
    assert device_input_problems(llt) == [
        "plant.LLT -> sensors.speed: the sensors read only what they measure of the plant"
    ]
    before = sc.StandardSystem(("plant", "wsm"), (("plant.yaw_rate", "wsm.yaw_rate_measured", False),))
    assert len(device_input_problems(before)) == 1


@pytest.mark.compiler
@pytest.mark.exudyn
@pytest.mark.parametrize("name", ["plant+wsm", "plant+wsm+controller"])
def test_the_standard_systems_have_no_algebraic_loop_and_step_in_data_flow_order(name):
    """The master's validation finds no algebraic loop (the sensors declare each reading
    on its own truth, the estimator nothing on the steering) and orders Gauss-Seidel as
    the data flows: the plant, the sensors, the estimator, then the devices. (Declared with
    no dependencies at all, the sensors and the estimator would have had no place in the
    order, and the closed loop stepped them before the plant, a step late.)"""
    from cosim import validate_system

    spec = sc.scenario_system(sc.parse_scenario({"system": name, "stop": 0.1, "__source__": "o.toml"}))
    assert validate_system(spec).order == list(sc.SYSTEMS[name].components)
