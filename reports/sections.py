"""The report's sections, in order: :data:`SECTIONS` (the page and its navigation are built
from it).

A :class:`Section` is an anchor, a title and a ``render(ctx)`` function of a
:class:`~reports.context.ReportContext` returning the section's HTML below its heading, or
"" when the run has nothing for it (the section and its navigation entry are then left
out). A section that reads a study's rows (kind ``study:<kind>``) lives in its own module
beside the others; adding one is its module and one line here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from . import adaptive, core, gait, imported, opensim_native, optimality, paper000, redundancy, scaling, solvers, stiffness


@dataclass(frozen=True)
class Section:
    """One section of the report.

    Attributes
    ----------
    id : str
        Its anchor (``#id``), unique in the report.
    title : str
        Its navigation entry and, without ``heading``, its heading (text).
    render : callable ReportContext -> str
        The HTML below the heading; "" when the run has nothing for this section.
    heading : callable ReportContext -> str, optional
        A heading (HTML) that says more than the title (the verdict, the baseline).
    """

    id: str
    title: str
    render: Callable
    heading: Callable | None = None


SECTIONS = (
    Section("verdict", "Verdict", core.verdict_section, core.verdict_heading),
    Section("headline", "Headline numbers", core.headline_section),
    Section("comparison", "Comparison", core.comparison_section, core.comparison_heading),
    Section("summary", "Summary", core.summary_section),
    Section("references", "References", core.references_section),
    Section("stability", "Step-size stability and work-precision", core.stability_section),
    Section("work-precision-adaptive", "Work-precision: fixed-step and adaptive methods",
            adaptive.work_precision_section),
    Section("max-stable", "Max stable step per method and form", core.max_stable_section),
    Section("stiffness", "Stiffness", stiffness.stiffness_section),
    Section("mujoco", "MuJoCo: integrator error (matched) and model-form error (native)", core.mujoco_section),
    Section("cost", "Cost: kernels and harness overhead", core.cost_section),
    Section("scaling", "Scaling with model size", scaling.scaling_section),
    Section("paper000", "Paper 000's test at its own scale", paper000.paper000_section),
    Section("imported", "Imported models", imported.imported_section),
    Section("opensim-native", "OpenSim models against OpenSim's own simulation", opensim_native.opensim_native_section),
    Section("micro", "Micro-benchmarks (pytest-benchmark)", core.micro_section),
    Section("redundancy", "Muscle redundancy problem (paper 001)", redundancy.redundancy_section),
    Section("optimality", "Optimality verification", optimality.optimality_section),
    Section("kick", "Time-optimal kick (paper 002)", optimality.kick_section),
    Section("gait", "Gait optimal control (paper 000, Fig. 6)", gait.gait_section),
    Section("solvers", "Collocation solvers", solvers.solver_section),
    Section("moco", "OpenSim and Moco cross-checks", optimality.moco_section),
    Section("results", "All results", core.results_section),
    Section("history", "History", core.history_section, core.history_heading),
    Section("environment", "Machine and versions", core.environment_section),
)
