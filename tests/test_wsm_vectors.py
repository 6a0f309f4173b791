"""Shared test vectors (tests/data/wsm_vectors.json): one set of equations, two
implementations. The Python reference, the C core (through ctypes) and the C FMU
(through FMPy) must all reproduce them to 1e-9 relative."""

from __future__ import annotations

import ctypes
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from controllers import indicator as ind
from controllers import wsm
from fmus.native import compile_shared_library
from fmus.wsm.build import HERE as WSM_DIR
from fmus.wsm.build import build_wsm_fmu

DATA = Path(__file__).parent / "data"
VECTORS = json.loads((DATA / "wsm_vectors.json").read_text())
PARAMS_FILE = DATA / VECTORS["parameters"]
PARAMS = ind.load_params(PARAMS_FILE)
RTOL, ATOL = 1e-9, 1e-12


def assert_close(actual, expected, what: str) -> None:
    np.testing.assert_allclose(
        np.asarray(actual, float), np.asarray(expected, float), rtol=RTOL, atol=ATOL, err_msg=what
    )


def case_params(case: dict) -> ind.IndicatorParams:
    """The vectors' parameters, with the case's own vehicle values (the tipping cases' softer roll)."""
    return replace(PARAMS, vehicle=replace(PARAMS.vehicle, **case.get("vehicle", {})))


@pytest.mark.parametrize("case", VECTORS["indicator"], ids=lambda c: c["name"])
def test_python_reference_reproduces_the_vectors(case):
    params = case_params(case)
    state, rows = ind.initial_state(params), []
    for v, d, r, bank in case["inputs"]:
        state, out = ind.step(state, v, d, r, case["dt"], params, bank)
        rows.append([float(getattr(out, f)) for f in VECTORS["output_fields"]])
    assert_close(rows, case["outputs"], case["name"])


TIPPED_VEHICLE = replace(PARAMS.vehicle, **VECTORS["tipped_vehicle"])
STEADY_SETS = (("steady_state", PARAMS.vehicle), ("steady_state_tipped", TIPPED_VEHICLE))


@pytest.mark.parametrize(("key", "vehicle"), STEADY_SETS, ids=[k for k, _ in STEADY_SETS])
def test_python_steady_states_reproduce_the_vectors(key, vehicle):
    for v, d, k, bank, *expected in VECTORS[key]:
        ss = ind.class_steady_state(vehicle, PARAMS.classes[int(k)], v, d, bank=bank)
        assert_close(
            [ss.beta, ss.yaw_rate, ss.roll, ss.a_y, ss.LLT, int(ss.converged)], expected, f"{v} {d} {k}"
        )


def test_a_prediction_that_tips_over_keeps_the_turns_sign():
    """Past tipping (the roll at PHI_MAX: no equilibrium) the LLT is +1 in a left turn and
    -1 in a right one; the vectors hold both, for the steady state and the indicator."""
    rows = VECTORS["steady_state_tipped"]
    assert rows and all(abs(row[6]) >= wsm.PHI_MAX for row in rows)
    assert all(row[8] == np.sign(row[1]) for row in rows)  # llt has the sign of the steering
    for case in VECTORS["indicator"]:
        if "tips over" in case["name"]:
            turn = np.sign(case["inputs"][-1][1])
            predicted = np.array([row[1] for row in case["outputs"]])
            assert predicted[-1] == turn and np.all(predicted * turn >= 0), case["name"]


class CWsmParams(ctypes.Structure):
    _fields_ = [
        (n, ctypes.c_double)
        for n in (
            "m",
            "I_x",
            "I_y",
            "I_z",
            "m_yaw",
            "I_z_yaw",
            "a",
            "b",
            "c",
            "h",
            "k_r",
            "b_r",
            "C",
            "S",
            "u_min",
            "h_rc",
            "phi_lift",
            "k_lift",
        )
    ]


class CWsmClass(ctypes.Structure):
    _fields_ = [
        ("C", ctypes.c_double),
        ("S", ctypes.c_double),
        ("n_load", ctypes.c_int),
        *[(n, ctypes.c_double * ind.MAX_LOAD_POINTS) for n in ("load_llt", "load_C", "load_S")],
    ]

    @classmethod
    def of(cls, ground: ind.GroundClass) -> CWsmClass:
        out = cls(C=ground.C, S=ground.S, n_load=len(ground.network))
        for j, (llt, C, S) in enumerate(ground.network):
            out.load_llt[j], out.load_C[j], out.load_S[j] = llt, C, S
        return out


class CSteady(ctypes.Structure):
    _fields_ = [
        *[(n, ctypes.c_double) for n in ("beta", "yaw_rate", "roll", "a_y", "llt")],
        ("converged", ctypes.c_int),
    ]


@pytest.mark.compiler
def test_c_core_steady_states_reproduce_the_vectors(tmp_path):
    lib = ctypes.CDLL(
        str(
            compile_shared_library(
                [WSM_DIR / "wsm_core.c"], tmp_path / "core.so", [WSM_DIR], ["-std=c99", "-ffp-contract=off"]
            )
        )
    )
    lib.wsm_class_steady_state.restype = CSteady
    lib.wsm_class_steady_state.argtypes = [
        ctypes.c_double,
        ctypes.c_double,
        ctypes.POINTER(CWsmParams),
        ctypes.POINTER(CWsmClass),
        ctypes.c_void_p,
        ctypes.c_double,
    ]
    for key, params in STEADY_SETS:
        vehicle = CWsmParams(**{n: getattr(params, n) for n, _ in CWsmParams._fields_})
        for v, d, k, bank, *expected in VECTORS[key]:
            ground = CWsmClass.of(PARAMS.classes[int(k)])
            ss = lib.wsm_class_steady_state(v, d, ctypes.byref(vehicle), ctypes.byref(ground), None, bank)
            assert_close(
                [ss.beta, ss.yaw_rate, ss.roll, ss.a_y, ss.llt, ss.converged],
                expected,
                f"C {key} {v} {d} {k}",
            )


@pytest.fixture(scope="module")
def wsm_fmu(tmp_path_factory):
    return build_wsm_fmu(tmp_path_factory.mktemp("wsm"), PARAMS_FILE)


def run_fmu(fmu: Path, case: dict, start: dict | None = None) -> list[list[float]]:
    """The FMU's outputs after each of the case's steps, sampled at the case's step (its
    ``sample_period``: one sample per step, as the vectors are)."""
    start = {"sample_period": case["dt"], **(start or {})}
    md = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    s = FMU2Slave(
        guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier="atvsim_wsm", instanceName="wsm"
    )
    s.instantiate()
    try:
        s.setupExperiment(startTime=0.0)
        for name, value in start.items():
            (s.setInteger if types[name] == "Integer" else s.setReal)([refs[name]], [value])
        s.enterInitializationMode()
        s.exitInitializationMode()
        ins = [refs[n] for n in VECTORS["input_fields"]]
        names = {"selected": "selected_class"}
        rows, dt = [], case["dt"]
        for k, u in enumerate(case["inputs"]):
            s.setReal(ins, u)
            s.doStep(k * dt, dt)
            row = []
            for f in VECTORS["output_fields"]:
                n = names.get(f, f)
                getter = {"Real": s.getReal, "Integer": s.getInteger, "Boolean": s.getBoolean}[types[n]]
                row.append(float(getter([refs[n]])[0]))
            rows.append(row)
        s.terminate()
        return rows
    finally:
        s.freeInstance()


@pytest.mark.compiler
def test_fmu_validates(wsm_fmu):
    assert validate_fmu(str(wsm_fmu)) == []


@pytest.mark.compiler
@pytest.mark.parametrize("case", VECTORS["indicator"], ids=lambda c: c["name"])
def test_c_fmu_reproduces_the_vectors(wsm_fmu, case):
    assert_close(run_fmu(wsm_fmu, case, case.get("vehicle")), case["outputs"], f"FMU: {case['name']}")


@pytest.mark.compiler
@pytest.mark.parametrize(
    ("start", "needle"),
    [
        ({"m": -250.0}, "parameters.m: -250.0 is outside the variable's range [1, 10000]"),
        ({"n_classes": 0}, "parameters.n_classes: 0 is outside the variable's range [1, 8]"),
        ({"class_S_1": 0.0}, "parameters.class_S_1: 0.0 is outside the variable's range [1e-06, 1.6]"),
        ({"class_n_load_1": 5}, "parameters.class_n_load_1: 5 is outside the variable's range [0, 3]"),
        (
            {"substeps": 2_000_000_000},
            "parameters.substeps: 2000000000 is outside the variable's range [1, 1000]",
        ),
        ({"m_yaw": 1e-300}, "parameters.m_yaw: 1e-300 is outside the variable's range [1, 10000]"),
    ],
)
def test_parameters_outside_their_range_are_refused_before_the_run(wsm_fmu, start, needle):
    """The ranges of the model table (fmus/ctable.py) are the description's min and max,
    which the master's validation checks, naming the parameter."""
    from cosim import ComponentSpec, InvalidSystemError, SimulationSpec, SystemSpec, simulate

    spec = SystemSpec([ComponentSpec("wsm", wsm_fmu, parameters=start)], SimulationSpec(step=0.01, stop=0.1))
    with pytest.raises(InvalidSystemError) as info:
        simulate(spec)
    assert needle in str(info.value)


@pytest.mark.compiler
@pytest.mark.parametrize(
    ("start", "needle"),
    [
        ({"class_load_llt_0_1": 0.2}, "class load_llt = 0.2: must be ascending in (0, 1]"),
    ],
)
def test_invalid_parameters_fail_initialisation_with_a_logged_reason(wsm_fmu, start, needle):
    from cosim import ComponentSpec, FmuCallError, SimulationSpec, SystemSpec, simulate

    spec = SystemSpec([ComponentSpec("wsm", wsm_fmu, parameters=start)], SimulationSpec(step=0.01, stop=0.1))
    with pytest.raises(FmuCallError) as info:
        simulate(spec)
    assert info.value.function == "fmi2ExitInitializationMode" and info.value.status == 3
    assert any(needle in line for line in info.value.log), info.value.log


@pytest.mark.compiler
def test_fmu_runs_in_a_process_with_only_fmpy(wsm_fmu, tmp_path):
    """No atvsim, no pythonfmu, no site packages but FMPy and its own dependencies."""
    import subprocess
    import sys

    import fmpy

    # A site folder holding FMPy and the packages it imports, and nothing else.
    site_packages = Path(fmpy.__file__).resolve().parents[1]
    site = tmp_path / "site"
    site.mkdir()
    for name in ("fmpy", "numpy", "numpy.libs", "lxml", "attr", "attrs", "msgpack", "jinja2", "markupsafe"):
        if (site_packages / name).exists():
            (site / name).symlink_to(site_packages / name)
    case = VECTORS["indicator"][0]
    script = f"""
import sys
sys.path.insert(0, {str(site)!r})
import numpy as np
from fmpy import simulate_fmu
for name in ("cosim", "controllers", "pythonfmu"):
    try:
        __import__(name)
    except ImportError:
        pass
    else:
        raise SystemExit(name + " is importable: the test environment is not clean")
u = np.array({case["inputs"][:50]!r})
t = np.arange(50) * {case["dt"]!r}
signals = np.array([tuple([ti, *ui]) for ti, ui in zip(t, u)],
                   dtype=[("time", float), *[(n, float) for n in {VECTORS["input_fields"]!r}]])
r = simulate_fmu({str(wsm_fmu)!r}, start_time=0.0, stop_time=float(t[-1]), output_interval={case["dt"]!r},
                 input=signals, output=["llt", "llt_predicted", "alarm", "selected_class"],
                 start_values={{"sample_period": {case["dt"]!r}}})
print(repr(float(r["llt"][-1])), repr(float(r["llt_predicted"][-1])), int(r["selected_class"][-1]))
"""
    proc = subprocess.run(
        [sys.executable, "-I", "-S", "-c", script],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={"PATH": "/usr/bin:/bin"},
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    llt, predicted, selected = proc.stdout.split()
    # 49 steps to t = 0.49 s, the last with the inputs of row 48
    assert_close(
        [float(llt), float(predicted), int(selected)],
        [case["outputs"][48][0], case["outputs"][48][1], case["outputs"][48][3]],
        "FMPy only",
    )
