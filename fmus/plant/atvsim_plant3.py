"""The quad-bike plant as an FMI 3.0 co-simulation FMU (pythonfmu3) over ``plant_exudyn``.

The twin of ``atvsim_plant.py`` (FMI 2.0): the same flat variables
(``plant_exudyn.interface``), registered with pythonfmu3's types, and the same
:class:`~plant_exudyn.interface.FlatPlant` behind them, so that an all-FMI-3.0 system
(with the FMI 3.0 WSM and controller) runs. A rollover ends the step with FMI 3.0's
``terminateSimulation`` flag. Value references, names, units and output dependencies
equal the FMI 2.0 FMU's, plus the independent variable ``time`` FMI 3.0 requires.

The module name is unique to this FMU (pythonfmu issue #228).
"""

from __future__ import annotations

from pythonfmu3 import Boolean, Float64, Fmi3Causality, Fmi3Slave, Fmi3Status, Fmi3Variability, Int32, String
from pythonfmu3.default_experiment import DefaultExperiment
from pythonfmu3.fmi3slave import Fmi3StepResult

from plant_exudyn.interface import FlatPlant, read_defaults

TYPES = {"Real": Float64, "Integer": Int32, "Boolean": Boolean, "String": String}


class atvsim_plant3(FlatPlant, Fmi3Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.init_variables()
        for name, value in read_defaults(self.resources).items():  # an SSP export's values
            setattr(self, name, value)
        # what a master uses when told nothing: 10 s at the 10 ms step of atvsim's scenarios
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)
        self.time = 0.0
        self.register_variables(TYPES, Fmi3Causality, Fmi3Variability)
        self.register_variable(
            Float64(
                "time",
                causality=Fmi3Causality.independent,
                variability=Fmi3Variability.continuous,
                description="simulation time [s]",
            )
        )

    def exit_initialization_mode(self):
        self.start_model()

    def do_step(self, current_time, step_size):
        stop = self.step_model(current_time, step_size)
        self.time = current_time + step_size
        if stop:
            self.log(self.rollover_message(current_time, step_size), Fmi3Status.warning)
        return Fmi3StepResult(terminateSimulation=stop)

    def terminate(self):
        self.close_model()

    def _get_fmu_state(self):
        return self.save_model()

    def _set_fmu_state(self, state):
        self.restore_model(state)
