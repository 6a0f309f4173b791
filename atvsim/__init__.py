r"""atvsim's quad-bike application, on top of the generic master :mod:`cosim`.

The layers point one way (``docs/ARCHITECTURE.md``, kept by ``tests/test_layers.py``)::

    atvsim                       scenarios, campaigns, reports, the CLI;
      |          \               the offline tools learn, design, proof
    cosim         fmus           the FMI master (imports nothing of the project: no FMU,
                   |             no quad bike, no Exudyn, no SciPy) | the FMUs' packaging
           plant_exudyn, controllers     physics and pure models

A scenario (:mod:`atvsim.scenario`) is the user's description of a quad-bike run; it
becomes a :class:`cosim.SystemSpec`, which the master runs.
"""
