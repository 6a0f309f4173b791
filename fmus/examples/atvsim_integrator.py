"""Example FMU: an integrator, dy/dt = u, exact for an input held over the step.

y depends on the state only (no direct feedthrough), and the FMU can save and restore
its state.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class atvsim_integrator(Fmi2Slave):
    author = "atvsim"
    description = "Integrator dy/dt = u with y(0) = x0"
    atvsim_units = {"x0": "m", "u": "m/s", "y": "m"}
    atvsim_output_dependencies = {"y": []}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.x0 = 0.0
        self.u = 0.0
        self.y = 0.0
        self.register_variable(
            Real("x0", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        )
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.y = self.x0

    def do_step(self, current_time, step_size):
        self.y += self.u * step_size
        return True
