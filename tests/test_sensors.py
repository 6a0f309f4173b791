"""The sensor models (issue 25 §1): the Python reference (controllers/sensors.py) and the
C FMU (fmus/sensors) on shared vectors (tests/data/sensor_vectors.json), bit for bit in
one process; each channel's model against its definition (quantisation, saturation,
scale factor and turn-on bias, rate and latency, the wheel pickups' counting); the
generator; the Allan deviation of a simulated gyro at rest, which must give back its
noise density and its bias instability; and the plant's truth signals the sensors read.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from controllers import sensors as s

DATA = Path(__file__).parent / "data"
VECTORS = json.loads((DATA / "sensor_vectors.json").read_text())
RTOL, ATOL = 1e-9, 1e-12
REST = [0.0, 0.0, 0.0, 0.0, 0.0, s.G0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # the truth at rest


def case_params(case: dict) -> s.SensorParams:
    return s.with_values(s.PRESETS[case["preset"]], **case.get("values", {}))


def run_python(case: dict) -> np.ndarray:
    params, t0, dt = case_params(case), case.get("t0", 0.0), case["dt"]
    truth = case["inputs"]
    state = s.initial_state(params, case["seed"], truth[0], t0)
    rows = [state.readings]
    for k in range(1, len(truth)):
        state, readings = s.step(state, truth[k], t0 + (k - 1) * dt, dt, params)
        rows.append(readings)
    return np.array(rows)


def only(params: s.SensorParams, group: str, **values: float) -> s.SensorParams:
    """``params`` with one group's parameters replaced (by their ChannelParams names)."""
    return replace(params, **{group: replace(getattr(params, group), **values)})


def readings_over(params: s.SensorParams, truths, dt: float, seed: int = 0) -> np.ndarray:
    """The readings after each step of ``dt`` [s], the truth of step k held over it."""
    state = s.initial_state(params, seed, truths[0])
    rows = []
    for k, truth in enumerate(truths):
        state, readings = s.step(state, truth, k * dt, dt, params)
        rows.append(readings)
    return np.array(rows)


# ------------------------------------------------------------------ the Python reference


@pytest.mark.parametrize("case", VECTORS["cases"], ids=lambda c: c["name"])
def test_python_reference_reproduces_the_vectors(case):
    assert VECTORS["truths"] == list(s.TRUTHS) and VECTORS["readings"] == list(s.READINGS)
    np.testing.assert_allclose(run_python(case), case["outputs"], rtol=RTOL, atol=ATOL, err_msg=case["name"])


def test_the_ideal_preset_reads_the_truth_exactly():
    case = next(c for c in VECTORS["cases"] if c["preset"] == "ideal")
    assert np.array_equal(run_python(case), np.array(case["inputs"]))


def test_every_preset_is_valid_and_the_default_is_a_real_grade():
    for name, params in s.PRESETS.items():
        assert params.problems() == [], name
        assert s.from_flat(s.flat_values(params)) == params, name
    assert s.DEFAULT_PRESET in ("consumer", "automotive")


def test_the_generator_is_splitmix64_and_counter_based():
    # SplitMix64 from state 0 gives 0xE220A8397B1DCDAF first (Vigna's reference splitmix64.c)
    assert s.mix64(0) == 0xE220A8397B1DCDAF
    key = s.stream_key(7, 3, 0)
    pair = s.gaussian_pair(key, 12345)
    assert pair == s.gaussian_pair(key, 12345)  # a function of the counter, nothing else
    assert pair != s.gaussian_pair(key, 12346) and pair != s.gaussian_pair(s.stream_key(8, 3, 0), 12345)
    z0, z1 = s.gaussian_pairs(key, np.arange(200_000))
    assert (z0[12345], z1[12345]) == pytest.approx(pair, rel=1e-15)
    for z in (z0, z1):  # standard normal: 200 000 draws
        assert abs(z.mean()) < 0.01 and abs(z.std() - 1.0) < 0.01
        assert abs(np.mean(z**4) - 3.0) < 0.05
    assert abs(np.corrcoef(z0, z1)[0, 1]) < 0.01 and abs(np.corrcoef(z0[1:], z0[:-1])[0, 1]) < 0.01


def test_the_same_seed_gives_the_same_readings_and_another_seed_others():
    case = VECTORS["cases"][0]
    a, b = run_python(case), run_python(case)
    assert np.array_equal(a, b)
    other = run_python({**case, "seed": case["seed"] + 1})
    noisy = [i for i, (_, group, _) in enumerate(s.CHANNELS) if group in ("gyro", "accel", "gnss")]
    assert np.all(np.any(a[:, noisy] != other[:, noisy], axis=0))


def test_a_draw_depends_on_the_sample_not_on_the_step():
    """The same seed gives the same samples whatever the communication step: the draws
    are indexed by the sample (a gyro at 100 Hz, stepped at 10 ms and at 50 ms)."""
    params = only(s.AUTOMOTIVE, "gyro", rate=100.0, latency=0.0)
    fine = readings_over(params, [REST] * 100, 0.01)
    coarse = readings_over(params, [REST] * 20, 0.05)
    assert np.array_equal(fine[4::5, :3], coarse[:, :3])


def test_quantisation_and_saturation_follow_their_definitions():
    """reading = r floor(x / r + 1/2), then clipped to [-full_scale, full_scale]."""
    r, fs = 0.01, 0.5
    params = only(s.IDEAL, "steering", resolution=r, full_scale=fs)
    xs = np.concatenate((np.linspace(-0.7, 0.7, 351), [0.005, -0.005, 0.015, 0.4949, 0.4951]))
    readings = readings_over(params, [[*REST[:10], x, 0.0] for x in xs], 0.01)[:, 10]
    expected = np.clip(r * np.floor(xs / r + 0.5), -fs, fs)
    assert np.array_equal(readings, expected)
    assert readings.max() == fs and readings.min() == -fs
    steps = np.unique(np.round(np.diff(np.unique(readings)) / r, 9))
    assert steps.tolist() == [1.0]  # one LSB apart


def test_scale_factor_error_and_turn_on_bias_are_the_seeds_draws():
    """With noise off, a reading is (1 + s) x + offset + b0, s and b0 drawn from the seed
    (stream 4, draw 0, scaled by their standard deviations)."""
    sigma_s, sigma_b, offset = 0.02, 0.1, -0.03
    params = only(s.IDEAL, "gyro", scale_error=sigma_s, bias_turn_on=sigma_b, offset=offset)
    seed = 11
    for axis in range(3):
        z_b, z_s = s.gaussian_pair(s.stream_key(seed, axis, 4), 0)
        for x in (0.0, 0.7, -2.0):
            truth = [*REST]
            truth[axis] = x
            reading = readings_over(params, [truth], 0.01, seed)[0, axis]
            assert reading == pytest.approx(
                (1.0 + sigma_s * z_s) * x + offset + sigma_b * z_b, rel=1e-15, abs=1e-15
            )


def test_sample_rate_and_latency():
    """A GNSS speed at 10 Hz with 0.1 s latency, stepped at 10 ms: its reading changes
    only at multiples of 0.1 s, and is the truth sampled 0.1 s before (a sample at a
    step's end reads that step's truth; the one at 0 the initial truth)."""
    params = only(s.IDEAL, "gnss", rate=10.0, latency=0.1)
    t = np.arange(1, 101) * 0.01  # the end of each step
    truths = [[*REST[:11], 3.0 + ti] for ti in t]
    readings = readings_over(params, truths, 0.01)[:, 11]
    changes = t[1:][np.diff(readings) != 0]
    assert np.allclose(changes, np.arange(2, 11) / 10)
    sampled = np.floor(t * 10 + 1e-6) / 10 - 0.1  # the last sample at or before t - latency
    expected = np.where(sampled > 0.05, 3.0 + sampled, truths[0][11])
    assert np.allclose(readings, expected, atol=1e-12)


def test_a_latency_of_too_many_samples_is_refused():
    params = only(s.AUTOMOTIVE, "gnss", latency=5.0, rate=100.0)  # each in range, 500 samples
    assert params.problems() == ["gnss_latency = 5.0: at most 254 samples (gnss_latency * gnss_rate = 500)"]
    with pytest.raises(ValueError, match="gnss_latency"):
        s.initial_state(params, 0)
    assert replace(params, gate=3.0).problems()[-1].startswith("wheel_gate = 3.0: at most 255 samples")


# ------------------------------------------------------------------ the wheel pickups


def spin_readings(params: s.SensorParams, spins: np.ndarray, dt: float = 0.01) -> np.ndarray:
    truths = [[*REST[:6], *spins[k], 0.0, 0.0] for k in range(len(spins))]
    return readings_over(params, truths, dt)[:, 6:10]


def test_the_wheel_speed_is_quantised_by_the_pulses_per_revolution():
    """Counting a 48-tooth tone wheel's edges over a 0.1 s gate: every reading is a whole
    number of counts times 2 pi / (48 x 0.1 s) = 1.309 rad/s, the two nearest the spin
    (0.43 m/s on a 0.33 m wheel), their mean the spin; below one count per gate the
    reading is mostly 0."""
    params = only(s.AUTOMOTIVE, "wheel", latency=0.0)
    quantum = 2 * math.pi / (48 * 0.1)
    assert (params.pulses_per_rev, params.gate) == (48, 0.1)
    for omega in (0.5, 3.0, 20.0):
        readings = spin_readings(params, np.full((400, 4), omega))[20:]
        counts = readings / quantum
        assert np.allclose(counts, np.round(counts), atol=1e-9)
        assert set(np.round(counts).astype(int).ravel()) <= {
            math.floor(omega / quantum),
            math.ceil(omega / quantum),
        }
        assert np.mean(readings) == pytest.approx(omega, rel=0.03)
    slow = spin_readings(params, np.full((400, 4), 0.5))[20:]  # 0.38 counts per gate
    assert np.mean(slow == 0.0) == pytest.approx(1 - 0.5 / quantum, abs=0.05)


def test_a_spinning_driven_wheel_reads_its_slip():
    """Free rolling at 5 m/s on 0.33 m wheels, the rear (driven) wheels 30 % faster: the
    rear pickups read the spin, not the ground speed, to one count of the gate."""
    params = only(s.AUTOMOTIVE, "wheel", latency=0.0)
    v, radius, slip = 5.0, 0.33, 0.3
    spins = np.tile([v / radius, v / radius, (1 + slip) * v / radius, (1 + slip) * v / radius], (300, 1))
    mean = spin_readings(params, spins)[50:].mean(axis=0)
    quantum = 2 * math.pi / (48 * 0.1)
    assert np.allclose(mean[:2] * radius, v, atol=quantum * radius / 4)
    assert np.allclose(mean[2:] / mean[:2] - 1.0, slip, atol=0.02)


# ------------------------------------------------------------------ the Allan deviation


def gyro_allan(g: s.ChannelParams, hours: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The Allan deviation of the three axes of a gyro at rest (their Allan variances
    averaged) over ``hours`` of samples."""
    taus_wanted = np.logspace(-2, 4, 61)
    avars = []
    for axis in range(3):
        y = s.channel_samples(g, seed, axis, np.zeros(int(hours * 3600 * g.rate)))
        taus, adev = s.allan_deviation(y, g.rate, taus_wanted)
        avars.append(adev**2)
    return taus, np.sqrt(np.mean(avars, axis=0))


def flat_minimum(taus: np.ndarray, adev: np.ndarray, hours: float) -> float:
    """The minimum of the Allan deviation over the cluster times with 100 clusters or more."""
    return float(adev[taus <= hours * 3600 / 100].min())


def arw_line(taus: np.ndarray, adev: np.ndarray) -> float:
    """The -1/2 slope line through the short cluster times (10 to 100 ms), at 1 s."""
    short = (taus >= 0.01) & (taus <= 0.1)
    return float(np.exp(np.mean(np.log(adev[short] * np.sqrt(taus[short])))))


def without_deterministic_errors(g: s.ChannelParams) -> s.ChannelParams:
    return replace(g, resolution=0.0, bias_turn_on=0.0, scale_error=0.0)


@pytest.mark.parametrize("preset", ["consumer", "automotive"])
def test_a_presets_gyro_at_rest_gives_back_its_noise_density_at_1_s(preset):
    """Two hours at the preset's rate: the Allan deviation at 1 s is N, within 10 % (the
    LSB's quantisation noise included; docs/sensors.md has the measured numbers)."""
    g = s.PRESETS[preset].gyro
    y = s.channel_samples(g, 5, 2, np.zeros(int(2 * 3600 * g.rate)))
    taus, adev = s.allan_deviation(y, g.rate, np.array([1.0]))
    assert taus[0] == pytest.approx(1.0, abs=0.01)
    print(f"{preset} gyro, 2 h at {g.rate:g} Hz: ADEV(1 s) = N x{adev[0] / g.noise_density:.3f}")
    assert adev[0] / g.noise_density == pytest.approx(1.0, abs=0.1)


@pytest.mark.heavy
def test_a_gyro_at_rest_gives_back_its_noise_density_and_bias_instability():
    """A gyro of the automotive preset's noise density whose bias instability, 30 deg/h,
    reaches its flat minimum within two hours at 100 Hz (the presets' own lie beyond:
    their white noise crosses 0.664 B at 82 s and 1440 s, see the slow test): the -1/2
    line at 1 s gives back N and the flat minimum / 0.664 gives back B, within 10 %."""
    g = replace(
        without_deterministic_errors(s.AUTOMOTIVE.gyro), rate=100.0, bias_instability=30.0 * s.DEG / 3600
    )
    taus, adev = gyro_allan(g, 2.0)
    n = arw_line(taus, adev) / g.noise_density
    b = flat_minimum(taus, adev, 2.0) / 0.664 / g.bias_instability
    print(f"30 deg/h gyro, 2 h at 100 Hz, 3 axes: N back x{n:.3f}, B back x{b:.3f}")
    assert n == pytest.approx(1.0, abs=0.1) and b == pytest.approx(1.0, abs=0.1)


def test_a_bias_random_walk_gives_back_its_k_at_3_s():
    """A pure rate random walk K: its Allan deviation is K sqrt(tau / 3), K at 3 s."""
    g = s.ChannelParams(rate=100.0, bias_random_walk=1e-4)
    taus, adev = gyro_allan(g, 1.0)
    at3 = adev[np.argmin(np.abs(taus - 3.0))] / np.sqrt(taus[np.argmin(np.abs(taus - 3.0))] / 3.0)
    print(f"bias random walk, 1 h at 100 Hz, 3 axes: K back x{at3 / g.bias_random_walk:.3f}")
    assert at3 / g.bias_random_walk == pytest.approx(1.0, abs=0.1)


@pytest.mark.slow
def test_the_automotive_gyro_gives_back_its_bias_instability_over_two_days():
    """The automotive preset's gyro (3 deg/h), sampled at 10 Hz for 48 hours: the flat
    minimum / 0.664 gives back B within 10 % (the white noise still adds some)."""
    g = replace(without_deterministic_errors(s.AUTOMOTIVE.gyro), rate=10.0)
    taus, adev = gyro_allan(g, 48.0)
    b = flat_minimum(taus, adev, 48.0) / 0.664 / g.bias_instability
    print(f"automotive gyro, 48 h at 10 Hz, 3 axes: B back x{b:.3f}")
    assert b == pytest.approx(1.0, abs=0.1)


@pytest.mark.heavy
def test_the_vectorised_record_equals_the_steps():
    """channel_samples (for the long records) against step, sample by sample."""
    params = only(s.AUTOMOTIVE, "gyro", rate=100.0, latency=0.0, bias_random_walk=1e-5)
    steps = readings_over(params, [REST] * 2000, 0.01, seed=9)[:, 1]
    record = s.channel_samples(params.gyro, 9, 1, np.zeros(2001))[1:]
    np.testing.assert_allclose(steps, record, rtol=1e-12, atol=1e-15)


# ------------------------------------------------------------------ the C FMU


class SensorSlave:
    """The sensor FMU in this process (FMPy's FMU2Slave): parameters, initialisation
    with the first truth, then steps."""

    def __init__(self, fmu: Path, values: dict | None = None) -> None:
        md = read_model_description(str(fmu))
        self.refs = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        self.slave = FMU2Slave(
            guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier="atvsim_sensors", instanceName="s"
        )
        self.slave.instantiate()
        self.values = values or {}
        self.ins = [self.refs[n] for n in s.TRUTHS]
        self.outs = [self.refs[n] for n in s.READINGS]

    def start(self, truth, t0: float = 0.0) -> list[float]:
        self.slave.setupExperiment(startTime=t0)
        for name, value in self.values.items():
            setter = self.slave.setInteger if self.types[name] == "Integer" else self.slave.setReal
            setter([self.refs[name]], [value])
        self.slave.enterInitializationMode()
        self.slave.setReal(self.ins, list(truth))
        self.slave.exitInitializationMode()
        return self.slave.getReal(self.outs)

    def step(self, truth, t: float, dt: float) -> list[float]:
        self.slave.setReal(self.ins, list(truth))
        self.slave.doStep(t, dt)
        return self.slave.getReal(self.outs)

    def close(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


@pytest.fixture(scope="module")
def sensors_fmu(tmp_path_factory):
    from fmus.sensors.build import build_sensors_fmu

    return build_sensors_fmu(tmp_path_factory.mktemp("sensors"))


def run_fmu(fmu: Path, case: dict) -> np.ndarray:
    from fmus.sensors.build import start_values

    slave = SensorSlave(fmu, start_values(case_params(case), case["seed"]))
    t0, dt, truth = case.get("t0", 0.0), case["dt"], case["inputs"]
    try:
        rows = [slave.start(truth[0], t0)]
        rows += [slave.step(truth[k], t0 + (k - 1) * dt, dt) for k in range(1, len(truth))]
    finally:
        slave.close()
    return np.array(rows)


@pytest.mark.compiler
def test_fmu_validates(sensors_fmu):
    assert validate_fmu(str(sensors_fmu)) == []


@pytest.mark.compiler
@pytest.mark.parametrize("case", VECTORS["cases"], ids=lambda c: c["name"])
def test_c_fmu_reproduces_the_vectors_and_the_python_reference_bit_for_bit(sensors_fmu, case):
    c = run_fmu(sensors_fmu, case)
    np.testing.assert_allclose(c, case["outputs"], rtol=RTOL, atol=ATOL, err_msg=f"FMU: {case['name']}")
    assert np.array_equal(c, run_python(case)), "C and Python differ in the last bits"


@pytest.mark.compiler
def test_fmu_seed_parameter_and_default_preset(sensors_fmu):
    """The FMU's start values are the automotive preset with seed 0; setting ``seed``
    gives the Python reference's readings of that seed, bit for bit."""
    from fmus.sensors.build import preset_values

    md = read_model_description(str(sensors_fmu))
    starts = {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}
    for name, value in preset_values("automotive").items():
        assert float(starts[name]) == value, name
    truths = [REST] * 50
    for seed in (0, 123456789):
        slave = SensorSlave(sensors_fmu, {"seed": seed})
        c = [slave.start(REST)] + [slave.step(truths[k], (k - 1) * 0.01, 0.01) for k in range(1, 50)]
        slave.close()
        state = s.initial_state(s.AUTOMOTIVE, seed, REST)
        py = [state.readings]
        for k in range(1, 50):
            state, readings = s.step(state, truths[k], (k - 1) * 0.01, 0.01, s.AUTOMOTIVE)
            py.append(readings)
        assert np.array_equal(np.array(c), np.array(py)), seed


@pytest.mark.compiler
def test_fmu_refuses_a_rule_between_parameters_at_initialisation(sensors_fmu):
    from cosim import ComponentSpec, FmuCallError, SimulationSpec, SystemSpec, simulate

    spec = SystemSpec(
        [ComponentSpec("sensors", sensors_fmu, parameters={"gnss_latency": 5.0, "gnss_rate": 100.0})],
        SimulationSpec(step=0.01, stop=0.1),
    )
    with pytest.raises(FmuCallError) as info:
        simulate(spec)
    assert info.value.function == "fmi2ExitInitializationMode"
    assert any("gnss_latency = 5: at most 254 samples" in line for line in info.value.log), info.value.log


@pytest.mark.compiler
def test_fmu_state_restores_the_readings(sensors_fmu):
    """An FMU state taken mid-run and set again replays the same readings (the data block,
    the generator's position included, is plain old data)."""
    slave = SensorSlave(sensors_fmu)
    slave.start(REST)
    for k in range(30):
        slave.step(REST, k * 0.01, 0.01)
    saved = slave.slave.getFMUstate()
    first = [slave.step(REST, (30 + k) * 0.01, 0.01) for k in range(20)]
    slave.slave.setFMUstate(saved)
    again = [slave.step(REST, (30 + k) * 0.01, 0.01) for k in range(20)]
    slave.slave.freeFMUstate(saved)
    slave.close()
    assert first == again and len({tuple(r) for r in first}) > 1


@pytest.mark.compiler
def test_fmi3_variant_reads_as_the_fmi2_fmu(tmp_path):
    from fmpy.fmi3 import FMU3Slave

    from fmus.sensors.build import build_sensors_fmu

    fmu = build_sensors_fmu(tmp_path, fmi_version="3.0")
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU3Slave(
        guid=md.instantiationToken, unzipDirectory=extract(str(fmu)), modelIdentifier="atvsim_sensors"
    )
    slave.instantiate()
    slave.enterInitializationMode(startTime=0.0)
    slave.setFloat64([refs[n] for n in s.TRUTHS], REST)
    slave.exitInitializationMode()
    rows = []
    for k in range(20):
        slave.setFloat64([refs[n] for n in s.TRUTHS], REST)
        slave.doStep(k * 0.01, 0.01)
        rows.append(slave.getFloat64([refs[n] for n in s.READINGS]))
    slave.terminate()
    slave.freeInstance()
    expected = readings_over(s.AUTOMOTIVE, [REST] * 20, 0.01)
    assert np.array_equal(np.array(rows), expected)


# ------------------------------------------------------------------ the plant's truth


@pytest.mark.exudyn
def test_the_plant_gives_the_imu_its_truth():
    """At rest the specific force is +g up (the static pitch aside), the angular velocity
    0; in a steady left turn the z rate is the yaw rate, and an IMU 1 m further ahead
    reads the centripetal -r^2 x 1 m more along x."""
    from plant_exudyn.assembly import GRAVITY
    from plant_exudyn.model import build_quad_bike
    from plant_exudyn.outputs import PlantInputs
    from plant_exudyn.params import ImuMount, default_params

    def turn(mount: ImuMount):
        model = build_quad_bike(replace(default_params(), imu=mount))
        model.initialize()
        rest = model.outputs()
        model.set_inputs(PlantInputs(speed_ref=5.0, steering=0.1))
        for k in range(400):
            out = model.step(k * 0.01, 0.01)
        model.close()
        return rest, out

    rest, a = turn(ImuMount())
    assert rest.angular_velocity == (0.0, 0.0, 0.0)
    assert np.allclose(rest.specific_force, (0.0, 0.0, GRAVITY), atol=1e-3)
    assert a.angular_velocity[2] == a.yaw_rate and a.yaw_rate > 0.3
    assert a.specific_force[1] > 1.5  # the turn's centripetal acceleration, to the left
    _, b = turn(ImuMount(x=1.45))
    r = a.yaw_rate
    assert b.specific_force[0] - a.specific_force[0] == pytest.approx(-(r**2) * 1.0, rel=0.1)
    front = np.mean(a.wheel_spins[:2]) * 0.33
    assert front == pytest.approx(a.forward_speed, rel=0.05)  # the undriven wheels roll


@pytest.mark.exudyn
def test_a_plant_wheel_spinning_up_on_ice_shows_its_slip_in_the_pickup():
    """Full drive torque on mu = 0.1: the rear wheels spin; the pickups, fed the plant's
    spins, read them as the plant's slip ratios say."""
    from plant_exudyn.model import build_quad_bike
    from plant_exudyn.outputs import PlantInputs
    from plant_exudyn.params import default_params

    p = default_params()
    model = build_quad_bike(replace(p, tire=replace(p.tire, mu=0.1)))
    model.initialize()
    model.set_inputs(PlantInputs(speed_control=False, drive_torque=200.0))
    params = only(s.AUTOMOTIVE, "wheel", latency=0.0)
    truth = list(REST)
    state = s.initial_state(params, 0, truth)
    for k in range(150):
        out = model.step(k * 0.01, 0.01)
        truth[6:10] = out.wheel_spins
        state, readings = s.step(state, truth, k * 0.01, 0.01, params)
    model.close()
    radius = p.geometry.wheel_radius_rear
    assert min(out.slip_ratios[2:]) > 0.3  # the rear wheels spin
    measured = np.array(readings[8:10]) * radius
    quantum = 2 * math.pi / (48 * 0.1) * radius
    assert np.all(measured > out.forward_speed + 3 * quantum)
    assert np.allclose(measured, np.array(out.wheel_spins[2:]) * radius, atol=2 * quantum)


@pytest.mark.exudyn
@pytest.mark.compiler
def test_the_ideal_sensors_on_the_plant_read_its_outputs_bit_for_bit():
    """The plant and the ideal sensor FMU through the master, Gauss-Seidel: every reading
    equals the plant output it reads at every step (at t0 the readings are those of the
    inputs the master set at initialisation, the plant's before it had initialised)."""
    from cosim import (
        ComponentSpec,
        Connection,
        CouplingScheme,
        InputProfile,
        RecordSpec,
        SimulationSpec,
        SystemSpec,
        simulate,
    )
    from fmus.catalog import standard_fmu
    from fmus.sensors.build import preset_values

    plant_names = {"steering": "steering_angle"}
    connections = [Connection(f"plant.{plant_names.get(t, t)}", f"sensors.{t}") for t in s.TRUTHS]
    spec = SystemSpec(
        [
            ComponentSpec("plant", standard_fmu("plant")),
            ComponentSpec("sensors", standard_fmu("sensors"), parameters=preset_values("ideal")),
        ],
        SimulationSpec(step=0.01, stop=2.0, algorithm=CouplingScheme.GAUSS_SEIDEL),
        connections,
        inputs=[
            InputProfile("plant.speed_ref", (0.0, 1.0), (0.0, 5.0)),
            InputProfile("plant.steering", (0.0, 1.0, 2.0), (0.0, 0.0, 0.1)),
        ],
        record=RecordSpec(("plant.*", "sensors.*")),
    )
    result = simulate(spec)
    for truth, reading in zip(s.TRUTHS, s.READINGS, strict=True):
        source = f"plant.{plant_names.get(truth, truth)}"
        assert np.array_equal(result[f"sensors.{reading}"][1:], result[source][1:]), reading
    assert np.ptp(result["sensors.gyro_z"]) > 0.05 and np.ptp(result["sensors.wheel_speed_RL"]) > 5.0


def test_a_scenario_takes_a_sensors_section():
    """The catalog gives scenarios a [sensors] section (its own keys, the preset, the seed
    and the mount: tests/test_scenario_sensors.py)."""
    from atvsim.scenario import DEVICES, parse_scenario

    assert "sensors" in DEVICES
    doc = {"stop": 1.0, "sensors": {"parameters": {"seed": 3}}, "__source__": "s.toml"}
    assert parse_scenario(doc).settings["sensors"].parameters == {"seed": 3}
