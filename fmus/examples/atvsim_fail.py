"""Example FMU: a pass-through, y = u, that raises a Python exception once t >= fail_time."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class atvsim_fail(Fmi2Slave):
    author = "atvsim"
    description = "y = u until fail_time, then every step raises an exception"
    atvsim_output_dependencies = {"y": ["u"]}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.fail_time = 1.0
        self.u = 0.0
        self.y = 0.0
        self.register_variable(
            Real("fail_time", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        )
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if current_time + step_size > self.fail_time + 1e-12:
            raise RuntimeError(f"deliberate failure in the step from t = {current_time:.6g} s")
        self.y = self.u
        return True
