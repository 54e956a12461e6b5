"""Studies: units of work whose cases depend on each other, one module per kind of study.

The protocol is :mod:`bench.studies.base` (:class:`Study`). The studies:

- ``adaptive.py`` — the adaptive solvers over a tolerance sweep (work-precision);
- ``stiffness.py`` — the Jacobian spectrum along the certified reference;
- ``scaling.py`` — structure and kernel costs against model size;
- ``redundancy.py`` — paper 001's muscle redundancy formulations (Tables 1-4);
- ``optimality.py`` — costates and finite-difference sensitivities (paper 001 Table 5),
  the static-vs-dynamic limit, and paper 002's time-optimal kick;
- ``solvers.py`` — the NLP solvers and evaluation modes on the same NLPs;
- ``moco.py`` — OpenSim Moco side by side, and OpenSim's activation dynamics checked;
- ``das3.py`` — paper 000's own model against OpenSim, and its experiment the paper's way;
- ``gait.py`` — paper 000's gait optimal control: gait2d tracking Winter's gait, able-bodied
  and with the prosthesis, per transcription, form, mesh and start;
- ``opensim_native.py`` — imported OpenSim models against OpenSim's own forward simulation
  (model-form error), and OpenSim's integrators.

A study's rows have the store kind ``study:<kind>``; its report section
(:data:`reports.sections.SECTIONS`) reads them.
"""

from .adaptive import AdaptiveStudy
from .das3 import Das3Study
from .gait import GaitTrackingStudy
from .base import MultiProblemStudy, Study
from .moco import ActivationCheckStudy, MocoComparisonStudy, MocoPeerTestStudy
from .opensim_native import OpenSimNativeStudy
from .optimality import CostateStudy, KickStudy, LimitStudy, PostOptimalityStudy
from .redundancy import RedundancyConfig, RedundancyStudy, paper_configs
from .scaling import ScalingStudy
from .solvers import SolverStudy
from .stiffness import StiffnessStudy

__all__ = ["Study", "MultiProblemStudy", "AdaptiveStudy", "Das3Study", "GaitTrackingStudy", "ActivationCheckStudy", "MocoComparisonStudy",
           "MocoPeerTestStudy", "OpenSimNativeStudy", "CostateStudy", "KickStudy", "LimitStudy", "PostOptimalityStudy",
           "RedundancyConfig", "RedundancyStudy", "paper_configs", "ScalingStudy", "SolverStudy",
           "StiffnessStudy"]
