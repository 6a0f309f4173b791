"""Hand check of the C FMU builder and of the benchmark block.

Builds ``fmus/c/atvsim_bench_block`` into a temporary folder, validates it with
``fmpy.validation.validate_fmu``, simulates step responses with
``fmpy.simulate_fmu`` and compares them with the exact explicit-Euler solution
``y_n = y0 + (k*u - y0) * (1 - (1 - h/T)**n)``, then exercises FMU state
save/restore, parameter checks and a compile error.

    python benchmarks/check_native.py        # exit 0 and "all checks passed"

The two "[ERROR] fmi2SetReal ..." lines it prints are the FMU refusing bad
calls on purpose (FMPy's logger prints them).
"""

from __future__ import annotations

import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fmpy import read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from fmus.native import C_DIR, NativeBuildError, build_bench_block, build_c_fmu  # noqa: E402


def euler_step_response(n, h: float, k: float, T: float, u: float, y0: float):
    """Exact explicit-Euler solution of dy/dt = (k*u - y)/T after n steps of h [s]."""
    return y0 + (k * u - y0) * (1.0 - (1.0 - h / T) ** n)


def check_step_response(fmu: Path, h: float, k: float, T: float, u: float, y0: float) -> None:
    """Simulate 2 s with fmpy.simulate_fmu and compare y with the Euler solution."""
    res = simulate_fmu(
        str(fmu),
        stop_time=2.0,
        step_size=h,
        output_interval=h,
        start_values={"k": k, "T": T, "u": u, "y0": y0},
        output=["y"],
    )
    n = np.rint(res["time"] / h)
    expected = euler_step_response(n, h, k, T, u, y0)
    err = float(np.max(np.abs(res["y"] - expected)))
    assert err < 1e-12, f"Euler mismatch {err:g}"
    # and close to the continuous solution (explicit Euler error ~ h/T)
    cont = y0 + (k * u - y0) * (1.0 - np.exp(-res["time"] / T))
    assert np.max(np.abs(res["y"] - cont)) < h / T * abs(k * u - y0)
    print(
        f"  step response k={k} T={T} u={u} y0={y0}: {len(n)} samples, "
        f"y(2 s)={res['y'][-1]:.6f}, max |err| vs Euler {err:.1e}"
    )


def check_fmu_state(fmu: Path) -> None:
    """Save state, step, restore, step again: the same output both times."""
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with tempfile.TemporaryDirectory() as unzip:
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(unzip)
        s = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzip,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="s",
        )
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.doStep(0.0, 0.1)
        state = s.getFMUstate()
        blob = s.serializeFMUstate(state)
        s.doStep(0.1, 0.1)
        y_a = s.getReal([vr["y"]])[0]
        restored = s.deSerializeFMUstate(blob)
        s.setFMUstate(restored)
        s.doStep(0.1, 0.1)
        y_b = s.getReal([vr["y"]])[0]
        assert y_a == y_b, (y_a, y_b)
        assert abs(y_a - euler_step_response(2, 0.1, 1.0, 1.0, 1.0, 0.0)) < 1e-15, y_a
        s.freeFMUstate(state)
        s.freeFMUstate(restored)
        try:  # a fixed parameter cannot be changed after initialization
            s.setReal([vr["T"]], [2.0])
        except Exception:
            pass
        else:
            raise AssertionError("setting T after initialization must fail")
        s.terminate()
        s.freeInstance()
    print(f"  FMU state get/set/serialize ({len(blob)} bytes), fixed-parameter guard: ok")


def check_bad_parameter(fmu: Path) -> None:
    """T <= 0 must be refused."""
    try:
        simulate_fmu(str(fmu), stop_time=0.01, step_size=1e-3, start_values={"T": 0.0})
    except Exception as exc:
        print(f"  T=0 refused: {type(exc).__name__}")
    else:
        raise AssertionError("T=0 must fail")


def check_compile_error(tmp: Path) -> None:
    """A syntax error raises NativeBuildError carrying the compiler's stderr."""
    bad = tmp / "bad.c"
    bad.write_text("int f(void) { return }\n")
    md = C_DIR / "atvsim_bench_block" / "modelDescription.xml"
    try:
        build_c_fmu("atvsim_bench_block", [bad], md, tmp / "bad")
    except NativeBuildError as exc:
        assert "error" in exc.stderr, exc.stderr
        print("  compile error -> NativeBuildError with the compiler's stderr: ok")
    else:
        raise AssertionError("a compile error must raise NativeBuildError")
    assert not (tmp / "bad" / "atvsim_bench_block.fmu").exists()


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="atvsim-check-native-") as tmp_name:
        tmp = Path(tmp_name)
        fmu = build_bench_block(tmp)
        print(f"built {fmu.name} ({fmu.stat().st_size} bytes)")
        problems = validate_fmu(str(fmu))
        assert not problems, problems
        print("  validate_fmu: no problems")
        check_step_response(fmu, h=1e-3, k=1.0, T=1.0, u=1.0, y0=0.0)
        check_step_response(fmu, h=1e-2, k=2.0, T=0.25, u=0.5, y0=-1.0)
        check_fmu_state(fmu)
        check_bad_parameter(fmu)
        check_compile_error(tmp)
    print("all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
