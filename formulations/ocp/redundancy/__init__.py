"""The muscle redundancy problem of paper 001 (De Groote et al. 2016).

- :mod:`.data` — :class:`RedundancyData` (inverse-dynamics torques, muscle-tendon
  kinematics, moment arms, muscle parameters) and OpenSim table readers.
- :mod:`.problem` — the four formulations as optimal control problems, static
  optimisation, hot and arbitrary starts.
- :mod:`.opensim_inputs` / ``formulations/opensim/id_worker.py`` — the OpenSim inverse-dynamics
  pipeline, run in its own process.
- :mod:`.kick` — ``kick_redundancy``, synthesised from ``kick_compliant`` (no files).
- :mod:`.problems` — the built-in redundancy problems and their data directory.
"""

from .data import RedundancyData
from .problem import FORMULATIONS, arbitrary_guess, hot_start_guess, redundancy_problem
from .problems import REDUNDANCY_PROBLEMS, DataUnavailable, load_redundancy_data

__all__ = ["RedundancyData", "FORMULATIONS", "arbitrary_guess", "hot_start_guess",
           "redundancy_problem", "REDUNDANCY_PROBLEMS", "DataUnavailable", "load_redundancy_data"]
