"""Test FMU: each step logs one message of status OK and one Warning; the step that ends
after ``fail_time`` [s] raises (pythonfmu makes it Fatal). For the log shim's rule: which
messages reach a master that turned debug logging off (tests/test_log_shim.py)."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status


class atvsim_test_log(Fmi2Slave):  # the class name is the model identifier
    description = "y = t; logs an OK and a Warning message per step; fails after fail_time"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.fail_time = 1.0
        self.y = 0.0
        self.register_variable(
            Real("fail_time", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        )
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if current_time + step_size > self.fail_time + 1e-12:
            raise RuntimeError(f"deliberate failure in the step from t = {current_time:.6g} s")
        self.log(f"ok from t = {current_time:.6g} s")  # status OK, category logAll
        self.log(f"warning from t = {current_time:.6g} s", Fmi2Status.warning)  # logStatusWarning
        self.y = current_time + step_size
        return True
