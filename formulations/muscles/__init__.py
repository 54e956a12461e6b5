"""Muscle models: one module per model family, each a frozen parameter set plus
CasADi-differentiable functions (see :mod:`formulations.muscles.base` for the contract).

- :mod:`~formulations.muscles.degroote2016` — De Groote et al. 2016, published curves.
- :mod:`~formulations.muscles.opensim_dgf2016` — the same family with OpenSim 4.6's constants.
- :mod:`~formulations.muscles.spagele` — Spägele's model as in Stelzer & von Stryk (paper 002).
- :mod:`~formulations.muscles.das3_muscle` — DAS3's muscle (paper 000's shoulder model).
- :mod:`~formulations.muscles.gait2dc_muscle` — gait2dc's muscle (paper 000's gait model).
- :mod:`~formulations.muscles.millard2012` — OpenSim's Millard2012EquilibriumMuscle (its Bézier
  curves in :mod:`~formulations.muscles.bezier`).
- :mod:`~formulations.muscles.thelen2003` — OpenSim's Thelen2003Muscle.
- :mod:`~formulations.muscles.opensim_parts` — the activation and pennation models those two share.

The OpenSim classes are read from a model file by :mod:`formulations.osim_import.muscles`.
"""

from .base import MuscleModel
from .degroote2016 import DEGROOTE2016_CURVES, DeGrooteCurves, DeGrooteMuscle
from .opensim_dgf2016 import OPENSIM_DGF2016_CURVES, opensim_muscle, opensim_tendon_stiffness
from .spagele import SpageleMuscle

#: Muscle model families by name: what a problem definition can use.
MUSCLE_MODELS = {
    "degroote2016": "De Groote et al. 2016 Hill-type MTU, published curves (compliant or rigid tendon)",
    "opensim_dgf2016": "De Groote 2016 family with OpenSim 4.6 DeGrooteFregly2016Muscle constants",
    "spagele": "Spägele 1998 muscle of Stelzer & von Stryk (rigid tendon, calcium dynamics)",
    "das3": "DAS3's muscle as paper 000 ran it (das3_mex_template.c): projected CE state, Hill/Katz "
            "force-velocity, first-order activation",
    "gait2dc": "gait2dc's muscle as paper 000's gait model runs it (gait2dc.c): CE length state, per-muscle "
               "force-length width, Hill/eccentric force-velocity, first-order activation",
}

__all__ = [
    "MuscleModel", "DeGrooteCurves", "DeGrooteMuscle",
    "DEGROOTE2016_CURVES", "OPENSIM_DGF2016_CURVES", "opensim_muscle",
    "opensim_tendon_stiffness", "SpageleMuscle", "MUSCLE_MODELS",
]
