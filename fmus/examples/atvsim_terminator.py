"""Example FMU: a step counter that warns, then requests termination at stop_time.

Outputs of three types (Real, Integer, Boolean) let tests check type rules.
"""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status


class atvsim_terminator(Fmi2Slave):
    author = "atvsim"
    description = "Counts steps; logs a warning at warn_time; requests termination at stop_time"
    atvsim_units = {"time": "s", "stop_time": "s", "warn_time": "s"}
    atvsim_output_dependencies = {"time": [], "count": [], "done": []}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.stop_time = 1.0
        self.warn_time = 0.5
        self.time = 0.0
        self.count = 0
        self.done = False
        self._warned = False
        for name in ("stop_time", "warn_time"):
            self.register_variable(
                Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
            )
        self.register_variable(Real("time", causality=Fmi2Causality.output))
        self.register_variable(
            Integer("count", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete)
        )
        self.register_variable(
            Boolean("done", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete)
        )

    def do_step(self, current_time, step_size):
        self.time = current_time + step_size
        self.count += 1
        if not self._warned and self.time >= self.warn_time - 1e-12:
            self._warned = True
            self.log(f"warning: passed warn_time at t = {self.time:.6g} s", Fmi2Status.warning)
        if self.time >= self.stop_time - 1e-12:
            self.done = True
            self.log(f"requesting termination at t = {self.time:.6g} s", Fmi2Status.warning)
            return False
        return True
