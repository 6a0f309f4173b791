"""Test FMU: a step that never ends once t reaches ``hang_at`` [s] (a stuck solver)."""

import ctypes
import time

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class atvsim_test_hang(Fmi2Slave):  # the class name is the model identifier
    description = "y = t; the step from t >= hang_at never returns"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.hang_at = 0.5
        self.y = 0.0
        self.hold_gil = False  # hang in C with the Python interpreter held (no thread runs)
        self.register_variable(
            Real("hang_at", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        )
        self.register_variable(
            Boolean("hold_gil", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        )
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if current_time >= self.hang_at:
            if self.hold_gil:  # libc's sleep through PyDLL: the GIL stays held
                ctypes.PyDLL(None).sleep(3600)
            while True:
                time.sleep(0.05)
        self.y = current_time + step_size
        return True
