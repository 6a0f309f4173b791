"""atvsim's co-simulation master, built on FMPy's low-level FMU classes.

The parts follow libcosim: a :class:`~cosim.slave.Slave` is one FMU instance; an
:class:`~cosim.algorithm.Algorithm` moves values along connections and steps the slaves
(Jacobi, Gauss-Seidel, or either in C: ``cosim.execution.make_algorithm`` chooses and
logs why), following the coupling scheme a system names
(:class:`~cosim.system.CouplingScheme`, ``[simulation] algorithm`` in a system file);
observers (:mod:`cosim.observers`) only read; manipulators
(:mod:`cosim.manipulators`) only write inputs; the :class:`~cosim.execution.Execution`
owns them all.

Quick use::

    import cosim
    result = cosim.simulate("scenarios/demo/decay.toml", outdir="out/demo")
    print(result.status, result["integrator.y"][-1])
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

#: each public name and the module that defines it: imported on first use (PEP 562), so
#: that a process that needs one light module (``cosim.blackbox``, ``cosim.outputs``: the
#: supervisor of ``atvsim run``) does not pay for FMPy, NumPy and the validator
_WHERE = {
    "Algorithm": "algorithm",
    **dict.fromkeys(
        (
            "ConditionError",
            "CosimError",
            "FmuCallError",
            "InvalidSystemError",
            "Problem",
            "StepFailedError",
            "SystemFileError",
        ),
        "errors",
    ),
    "Execution": "execution",
    "simulate": "execution",
    "RunResult": "result",
    "RunStatus": "result",
    **dict.fromkeys(
        (
            "ComponentSpec",
            "Connection",
            "CouplingScheme",
            "Extrapolation",
            "InputProfile",
            "Interpolation",
            "RecordSpec",
            "SimulationSpec",
            "SystemSpec",
            "load_system",
        ),
        "system",
    ),
    "ResolvedSystem": "validation",
    "validate_system": "validation",
}

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from .algorithm import Algorithm
    from .errors import (
        ConditionError,
        CosimError,
        FmuCallError,
        InvalidSystemError,
        Problem,
        StepFailedError,
        SystemFileError,
    )
    from .execution import Execution, simulate
    from .result import RunResult, RunStatus
    from .system import (
        ComponentSpec,
        Connection,
        CouplingScheme,
        Extrapolation,
        InputProfile,
        Interpolation,
        RecordSpec,
        SimulationSpec,
        SystemSpec,
        load_system,
    )
    from .validation import ResolvedSystem, validate_system


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        value = getattr(import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'cosim' has no attribute {name!r}")


__all__ = [
    "Algorithm",
    "ComponentSpec",
    "ConditionError",
    "Connection",
    "CosimError",
    "CouplingScheme",
    "Execution",
    "Extrapolation",
    "FmuCallError",
    "InputProfile",
    "Interpolation",
    "InvalidSystemError",
    "Problem",
    "RecordSpec",
    "ResolvedSystem",
    "RunResult",
    "RunStatus",
    "SimulationSpec",
    "StepFailedError",
    "SystemFileError",
    "SystemSpec",
    "load_system",
    "simulate",
    "validate_system",
]
