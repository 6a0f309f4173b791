"""The quad-bike plant as an FMI 2.0 co-simulation FMU (pythonfmu) over ``plant_exudyn``.

This file only registers the plant's flat variables (``plant_exudyn.interface``) with
pythonfmu's types; :class:`~plant_exudyn.interface.FlatPlant` maps them onto the stepping
API, as it does for the FMI 3.0 FMU (``atvsim_plant3.py``). The model is built when
initialization ends, from the parameters then in force; each ``do_step`` is one
``QuadBikeModel.step``. A rollover makes ``do_step`` return False, which pythonfmu
reports as Discard with a termination request: the master stops cleanly. FMU states hold
the full Exudyn state (``QuadBikeModel.save_state``).

The module name is unique to this FMU (pythonfmu issue #228). The ``plant_exudyn``
package travels inside the FMU's resources; the host needs Python 3.11 with exudyn and
numpy (see docs/plant.md).
"""

from __future__ import annotations

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from plant_exudyn.interface import FlatPlant, read_defaults

TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}


class atvsim_plant(FlatPlant, Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.init_variables()
        for name, value in read_defaults(self.resources).items():  # an SSP export's values
            setattr(self, name, value)
        # what a master uses when told nothing: 10 s at the 10 ms step of atvsim's scenarios
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)
        self.register_variables(TYPES, Fmi2Causality, Fmi2Variability)

    def exit_initialization_mode(self):
        self.start_model()

    def do_step(self, current_time, step_size):
        if self.step_model(current_time, step_size):
            self.log(self.rollover_message(current_time, step_size), Fmi2Status.warning)
            return False
        return True

    def terminate(self):
        self.close_model()

    def _get_fmu_state(self):
        return self.save_model()

    def _set_fmu_state(self, state):
        self.restore_model(state)
