"""The rows a run records beside its cases: each (problem, form)'s compiled kernels, an
imported model's import, and the cases of a problem that could not be loaded."""

from __future__ import annotations

from dataclasses import asdict

import mujoco
import numpy as np

from mskbench.formulations.catalog import cached_form, default_scenario, get_problem
from mskbench.formulations.kernels.library import KernelUnavailable, form_kernels
from mskbench.formulations.mjcf_import.muscles import muscle_mapping
from mskbench.formulations.osim_import.importer import OsimImportedProblem

from ..methods import overhead
from ..methods.linear_solver import MEASURED_SOLVERS, measured_linear_solver
from ..results.store import ResultRow
from .case import Sweep

#: Method name of the kernels record of a (problem, form).
KERNELS_METHOD = "compiled_kernels"


def kernels_case_id(problem: str, form_label: str) -> str:
    return f"{problem}/{form_label}/kernels"


def kernel_rows(problem: str, form: str, variant: str | None = None) -> list[ResultRow]:
    """Compile (or find in the cache) the kernels of one (problem, form) for the compiled
    backend: rows of its ``.../kernels`` case (``compile_s``, ``generate_s``,
    ``from_cache`` and, for the explicit and implicit forms, each kernel's cost per call
    measured alone). A form that cannot be compiled is recorded ``skipped`` with the
    reason; its cases then run on the VM and say so."""
    label = form if variant is None else f"{form}-{variant}"
    params = {"backend": "compiled", **({"variant": variant} if variant else {})}
    base = dict(case_id=kernels_case_id(problem, label), problem=problem, form=form,
                method=KERNELS_METHOD, kind="kernels")
    try:
        f = cached_form(problem, form, variant)
        kl = f.kernels() if form == "mujoco" else form_kernels(f)
    except KernelUnavailable as exc:
        return [ResultRow(metric="compile_s", value=None, unit="s", status="skipped",
                          message=f"its cases ran on the VM: {exc}", params=params, **base)]
    if kl.library is None:
        return [ResultRow(metric="compile_s", value=0.0, unit="s", status="ok",
                          message="nothing to compile (MuJoCo's own model)", params=params, **base)]
    params = dict(params, library=kl.library.path.name)
    msg = kl.library.note or ("from the kernel cache" if kl.from_cache else "compiled")
    rows = [ResultRow(metric=m, value=v, unit=u, status="ok", message=msg, params=params, **base)
            for m, v, u in (("compile_s", kl.compile_s, "s"), ("generate_s", kl.generate_s, "s"),
                            ("from_cache", float(kl.from_cache), "1"))]
    if form != "mujoco":
        scenario = get_problem(problem).scenario()
        solver = None
        if form == "implicit":  # the linear solver ``auto`` picks, measured once here for every worker
            choice = measured_linear_solver(f, scenario, "compiled")
            solver = choice["choice"]
            params = dict(params, linear_solver=choice["choice"])
            rows += [ResultRow(metric=f"linear_solver_{k}_s", value=choice[f"{k}_s"], unit="s", status="ok",
                               message=f"one factorisation and solve; auto uses {choice['choice']}",
                               params=params, **base) for k in MEASURED_SOLVERS]
        for kind, cost in overhead.kernel_costs(f, scenario, "compiled", linear_solver=solver).items():
            rows.append(ResultRow(metric=f"kernel_s_{kind}", value=cost, unit="s", status="ok",
                                  message="one call, measured alone", params=params, **base))
    return rows


IMPORT_METHOD = "mjcf_import"


def import_rows(name: str) -> list[ResultRow]:
    """What the import of an imported problem made of it: sizes, preparation, muscle
    mapping, the path surrogates' held-out errors per muscle and the default scenarios
    (case ``<problem>/import``; the report's imported-models section reads it)."""
    p = get_problem(name)
    osim = isinstance(p, OsimImportedProblem)  # an OpenSim model: its muscles as written, nothing mapped
    mapping = ([muscle_mapping(p.mujoco_model(), a, (f.min_length_m, f.max_length_m))
                for a, f in zip(p.actuator_ids, p.path_fits)] if not osim and p.options.muscle != "mujoco" else [])
    fits = [{"muscle": f.muscle, "coordinates": len(f.coordinates), "terms": len(f.exponents),
             "rms_length_mm": f.rms_length_mm, "max_length_mm": f.max_length_mm,
             "rms_moment_arm_mm": f.rms_moment_arm_mm, "max_moment_arm_mm": f.max_moment_arm_mm,
             "max_jump_mm": f.max_jump_mm, "edge_max_length_mm": f.edge_max_length_mm,
             "edge_max_moment_arm_mm": f.edge_max_moment_arm_mm, "edge_moment_arm_share": f.edge_moment_arm_share}
            for f in p.path_fits]
    jumps = [{"muscle": f.muscle, "jump_mm": f.max_jump_mm,
              "tendon_slack_mm": 1e3 * a.muscle.tendon_slack_length,
              "at": {p.coupled.independent_joints[c].name: v for c, v in zip(f.coordinates, f.jump_at)}}
             for f, a in zip(p.path_fits, p.actuators) if f.discontinuous]
    options = (asdict(p.options) if osim else
               {k: getattr(p.options, k) for k in ("muscle", "tendon", "weld_free_joints", "path_degree",
                                                   "test_postures")})
    params = {"source": p.source, "options": options, "forces": list(getattr(p, "forces", ())),
              "not_built": list(getattr(p, "not_built", ())),
              "warnings": list(p.warnings),
              "preparation": list(p.preparation), "muscle_notes": list(p.muscle_notes),
              "remapped": [m["muscle"] for m in mapping if m["remapped"]],
              "scenarios": {k: p.scenario(k).description for k in p.scenarios},
              "fits": fits, "discontinuous": jumps, "mujoco": mujoco.__version__}
    base = dict(case_id=f"{name}/import", problem=name, form="osim" if osim else "mjcf", method=IMPORT_METHOD,
                params=params,
                status="ok", message=p.description, kind="import")
    ma = np.array([f.rms_moment_arm_mm for f in p.path_fits])
    ln = np.array([f.rms_length_mm for f in p.path_fits])
    values = [("n_states", p.n_states, "1"), ("n_dof", p.n_dof, "1"), ("n_muscles", p.n_muscles, "1"),
              ("moment_arm_rms_mm_median", float(np.median(ma)), "mm"),
              ("moment_arm_rms_mm_worst", float(ma.max()), "mm"),
              ("length_rms_mm_median", float(np.median(ln)), "mm"), ("length_rms_mm_worst", float(ln.max()), "mm"),
              ("n_remapped", float(len(params["remapped"])), "1"),
              ("n_discontinuous_paths", float(len(jumps)), "1")]
    # the import's own time (its first load in this process; a later get_problem is cached)
    values += [("load_s", p.import_s, "s"), ("fits_from_cache", float(p.fits_from_cache), "1")]
    return [ResultRow(metric=m, value=float(v), unit=u, **base) for m, v, u in values]


def unavailable_rows(sweep: Sweep, status: str, reason: str) -> list[ResultRow]:
    """Rows of a sweep whose problem cannot be loaded: one per case and its summary.

    ``status`` is ``skipped`` (external data not available) or ``failed`` (the model
    could not be imported); ``reason`` says why and what to do.
    """
    rows = [ResultRow(case_id=c.case_id, problem=c.problem, form=c.form, method=c.method,
                      params=c.params, metric="stable", value=None, unit="1", status=status,
                      message=reason, kind="case") for c in sweep.cases()]
    params = {"steps_s": list(sweep.steps), "scenario": sweep.scenario or default_scenario(sweep.problem)}
    if sweep.variant is not None:
        params["variant"] = sweep.variant
    rows.append(ResultRow(case_id=sweep.summary_id, problem=sweep.problem, form=sweep.form,
                          method=sweep.method, params=params, metric="max_stable_step_s",
                          value=None, unit="s", status=status, message=reason, kind="summary"))
    return rows
