"""pythonfmu twin of the C FMU ``fmus/c/atvsim_bench_block``.

First-order lag dy/dt = (k*u - y)/T, y(0) = y0, one explicit Euler step per
communication step h:  y <- y + h*(k*u - y)/T.  y has no direct feedthrough.
Units: t, h, T in s; k dimensionless.  Value references match the C block
(u=0, y=1, k=2, T=3, y0=4) and so do the start values (u=1: an unconnected
input sees a unit step).

Build:  pythonfmu build -f benchmarks/fmus/atvsim_bench_pyblock.py -d DEST
"""

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class atvsim_bench_pyblock(Fmi2Slave):
    """First-order lag block for the co-simulation master benchmark."""

    description = "First-order lag dy/dt = (k*u - y)/T, explicit Euler over the communication step"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 1.0
        self.y = 0.0
        self.k = 1.0
        self.T = 1.0
        self.y0 = 0.0
        # registration order = value references 0..4, as in the C block
        self.register_variable(
            Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous)
        )
        self.register_variable(
            Real(
                "y",
                causality=Fmi2Causality.output,
                variability=Fmi2Variability.continuous,
                initial=Fmi2Initial.calculated,
            )
        )
        for name in ("k", "T", "y0"):
            self.register_variable(
                Real(
                    name,
                    causality=Fmi2Causality.parameter,
                    variability=Fmi2Variability.fixed,
                    initial=Fmi2Initial.exact,
                )
            )

    def exit_initialization_mode(self):
        if not self.T > 0.0:
            raise ValueError("time constant T must be > 0")
        self.y = self.y0

    def do_step(self, current_time: float, step_size: float) -> bool:
        self.y += step_size * (self.k * self.u - self.y) / self.T
        return True
