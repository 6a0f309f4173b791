"""Example FMU: a static gain, y = k * u (direct feedthrough)."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class atvsim_gain(Fmi2Slave):
    author = "atvsim"
    description = "Static gain y = k*u; the output is computed on every read"
    atvsim_output_dependencies = {"y": ["u"]}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 1.0
        self.u = 0.0
        self.register_variable(
            Real("k", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
        )
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output, getter=lambda: self.k * self.u))

    def do_step(self, current_time, step_size):
        return True
