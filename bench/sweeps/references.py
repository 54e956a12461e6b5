"""The references a fixed-step case is measured against, shared by a run's cases.

Our forms' certified reference (:func:`reference.certified_reference`: two stiff solvers
agreeing), and for the native MuJoCo variant its own converged solution
(:mod:`bench.sweeps.native_reference`). A :class:`RunContext` keeps them in memory for the
cases of one process and on disk (:class:`reference.ReferenceCache`) for the others; each
is recorded once per run as a ``.../reference`` or ``.../native_reference`` case.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

from mskbench.formulations.catalog import cached_form, get_problem
from mskbench.formulations.model.problem import COORDINATE_UNITS
from mskbench.reference import ReferenceCache, ReferenceSettings, certified_reference

from ..results.store import ResultRow
from .native_reference import NATIVE_REFERENCE_METHOD, native_reference

#: Method name of the reference "case" recorded with every run that needs one.
REFERENCE_METHOD = "certified_reference"


@dataclass
class RunContext:
    """What cases of one run share: certified references (in memory and on disk)."""

    cache: ReferenceCache | None = None
    settings: ReferenceSettings = field(default_factory=ReferenceSettings)
    references: dict = field(default_factory=dict)


def reference_rows(problem: str, scenario: str, ref) -> list[ResultRow]:
    status = "ok" if ref.success else "failed"
    base = dict(case_id=f"{problem}/{scenario}/reference", problem=problem, form="explicit+implicit",
                method=REFERENCE_METHOD,
                params={"scenario": scenario, "primary": ref.primary, "secondary": ref.secondary,
                        "rtol": ref.settings.rtol, "atol": ref.settings.atol,
                        "grid_step_s": ref.settings.grid_step,
                        "tolerance_deg": math.degrees(ref.settings.tolerance_rad),
                        "tolerance_rel": ref.settings.tolerance_rel,
                        "from_cache": ref.from_cache, "key": ref.key[:16]},
                status=status, message=ref.message, kind="reference")
    by_kind = getattr(ref, "agreement_by_kind", None) or {}
    if by_kind:  # rotations in deg, translations in mm
        rows = [ResultRow(metric=f"ref_agreement_{unit}", value=scale * by_kind[kind], unit=unit, **base)
                for kind, (unit, scale) in COORDINATE_UNITS.items() if kind in by_kind]
    else:
        rows = [ResultRow(metric="ref_agreement_deg",
                          value=ref.agreement_deg if math.isfinite(ref.agreement_deg) else None,
                          unit="deg", **base)]
    rows.append(ResultRow(metric="certified", value=float(ref.certified), unit="1", **base))
    for solver, cpu in ref.cpu_s.items():
        rows.append(ResultRow(metric=f"cpu_s_{solver}", value=cpu, unit="s", **base))
    return rows


def study_context(cache_dir: str | None) -> RunContext:
    """The run's references for a study: the disk cache beside the studies' input cache
    (``DIR/references`` next to ``DIR/redundancy_inputs``, as :mod:`bench.harness.engine` lays a run out)."""
    return RunContext(cache=ReferenceCache(os.path.join(os.path.dirname(cache_dir), "references"))
                      if cache_dir else None)


def reference_for(problem: str, scenario: str, ctx: RunContext) -> tuple[object, list[ResultRow]]:
    """The run's certified reference for (problem, scenario); rows the first time."""
    key = (problem, scenario)
    if key in ctx.references:
        return ctx.references[key], []
    p = get_problem(problem)
    ref = certified_reference(p.scenario(scenario), explicit=cached_form(problem, "explicit"),
                              implicit=cached_form(problem, "implicit"), settings=ctx.settings,
                              cache=ctx.cache)
    ctx.references[key] = ref
    return ref, reference_rows(problem, scenario, ref)


def warm_reference(kind: str, problem: str, scenario: str, refs_dir: str, backend=None) -> bool:
    """Compute (problem, scenario)'s certified reference (``kind`` ``certified``) or the
    native variant's own (``native``) into the disk cache ``refs_dir``: what
    :func:`bench.harness.engine.references_in_parallel` runs in each process. True if certified."""
    ctx = RunContext(cache=ReferenceCache(refs_dir))
    if kind == "native":
        ref, _ = native_reference_for(problem, scenario, ctx, backend)
    else:
        ref, _ = reference_for(problem, scenario, ctx)
    return bool(ref.certified)


def native_reference_for(problem: str, scenario: str, ctx: RunContext, backend=None):
    """The native MuJoCo variant's own converged solution (:mod:`bench.sweeps.native_reference`);
    rows the first time."""
    key = ("native", problem, scenario)
    if key in ctx.references:
        return ctx.references[key], []
    ref = native_reference(problem, scenario, ctx.settings, ctx.cache, backend=backend)
    ctx.references[key] = ref
    rows = reference_rows(problem, scenario, ref)
    for r in rows:
        r.case_id = f"{problem}/{scenario}/native_reference"
        r.form, r.method, r.kind = "mujoco-native", NATIVE_REFERENCE_METHOD, "native_reference"
        r.params = dict(r.params, tolerance_deg=math.degrees(ref.settings.tolerance_rad))
        r.params.pop("rtol", None)
        r.params.pop("atol", None)
    give = getattr(ref, "coupling_give", None) or {}
    for kind, (unit, scale) in COORDINATE_UNITS.items():
        if kind in give:
            v, joint, t = give[kind]
            rows.append(ResultRow(metric=f"max_coupling_violation_{unit}", value=scale * float(v), unit=unit,
                                  case_id=f"{problem}/{scenario}/native_reference", problem=problem,
                                  form="mujoco-native", method=NATIVE_REFERENCE_METHOD, params=rows[0].params,
                                  status=rows[0].status, kind="native_reference",
                                  message=f"MuJoCo's soft coupling of {joint} gives way most at t = {float(t):.3f} s "
                                          f"(the forms hold it exactly): part of the model-form error"))
    return ref, rows
