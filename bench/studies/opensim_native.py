"""OpenSim's own forward simulation as the native variant of an imported OpenSim model (issue
41, part 5): :class:`OpenSimNativeStudy`.

For each model (a file under ``--data``, imported by
:func:`~formulations.osim_import.importer.import_osim` with its default scenarios; a model
without the data is recorded as skipped) on its scenario:

1. **model-form error** (case ``<model>/<scenario>/opensim_native``): OpenSim's Manager
   (RungeKuttaMerson) at accuracy ``accuracy`` and at 100 times looser. The two runs must agree to
   :data:`AGREE_DEG` deg (``native_certified``), so the native solution carries no
   integration error a sweep resolves. It is compared with the forms' certified reference
   (:func:`~bench.sweeps.references.reference_for`): ``rms_model_form_error_deg`` and
   ``max_model_form_error_deg`` over the rotations, ``..._mm`` over the translations, the
   coordinate where it is largest (``worst_coordinate`` in the params, with every
   coordinate's RMS), ``native_cpu_s``, and where the error comes from, per muscle along
   OpenSim's trajectory (:func:`~formulations.osim_import.native.muscle_profile`, in the
   params; rows ``muscle_model_max_N``: our muscle with OpenSim's path length against OpenSim's
   tendon force, ``path_along_trajectory_max_mm``, ``force_max_share``: the largest tendon
   force difference with the surrogate's length, of F_max). This is our forms against the user's model as
   OpenSim runs it. It is kept apart from the integration error of the sweeps, as the MuJoCo
   native variant's is;
2. **OpenSim's integrators** (case ``<model>/<scenario>/opensim_native/<integrator>/acc=<a>``):
   every integrator of :data:`INTEGRATORS` at each of ``accuracies``, the integrators users
   know, each integrating once to the end at its own steps: ``rms_error_deg`` (``_mm``) at
   those steps against the tight native run (a cubic spline through it): its integration
   error; ``n_steps``, ``mean_step_s``, ``cpu_s``.
   A run OpenSim stops (a failure, the CPU limit) is a row with its status.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from mskbench.formulations.forms.builders import build_explicit, build_implicit
from mskbench.formulations.forms.default_scenarios import with_default_scenarios
from mskbench.formulations.osim_import.importer import import_osim
from mskbench.formulations.osim_import.native import model_form_error, muscle_profile, on_times, opensim_forward
from mskbench.formulations.support.external import DATA_ENV
from mskbench.reference.cache import ReferenceCache
from mskbench.reference.certified import certified_reference

from ..results.store import ResultRow
from .base import Study

#: The native runs at ``accuracy`` and 100 times looser must agree to this, deg.
AGREE_DEG = 1e-3
#: OpenSim's integrators on the adaptive axis (their Manager names).
INTEGRATORS = ("RungeKuttaMerson", "RungeKutta3", "SemiExplicitEuler2", "CPodes")
#: Models the nightly suite runs (name, file under --data).
MODELS = (("Tug_of_War_Millard", "opensim-models/tug_of_war/Tug_of_War_Millard.osim"),
          ("gait10dof18musc", "opensim-models/gait10dof18musc/gait10dof18musc.osim"))


@dataclass(frozen=True)
class NativeComparison:
    """The forms against OpenSim's own simulation of one scenario (:func:`compare_with_opensim`):
    the forms' certified ``reference``, OpenSim's ``tight`` and ``loose`` runs, whether OpenSim's
    solution is ``certified`` (the two agree, ``agreement``), and — when the tight run finished —
    the model-form ``error`` (:func:`~formulations.osim_import.native.model_form_error`) and the
    per-muscle ``profile`` (:func:`~formulations.osim_import.native.muscle_profile`)."""

    reference: object
    tight: object
    loose: object
    certified: bool
    agreement: dict
    error: dict | None
    profile: dict | None


def compare_with_opensim(problem, scenario, accuracy: float = 1e-8, max_cpu_s: float = 900.0,
                         cache=None) -> NativeComparison:
    """The forms' certified reference of ``scenario`` against OpenSim's Manager at ``accuracy``,
    certified by a run at 100 times looser agreeing to :data:`AGREE_DEG` (the study's model-form
    case and ``validate --osim``'s ``forward`` group)."""
    ref = certified_reference(scenario, explicit=build_explicit(problem), implicit=build_implicit(problem),
                              cache=cache)
    tight = opensim_forward(problem, scenario, accuracy=accuracy, max_cpu_s=max_cpu_s)
    if tight.status != "ok":
        return NativeComparison(ref, tight, None, False, {}, None, None)
    loose = opensim_forward(problem, scenario, accuracy=100 * accuracy, max_cpu_s=max_cpu_s)
    agree = model_form_error(problem, tight.t, tight.q, loose)
    certified = loose.status == "ok" and float(np.nanmax([agree["max_deg"], agree["max_mm"] / 10.0])) <= AGREE_DEG
    return NativeComparison(ref, tight, loose, certified, agree, model_form_error(problem, ref.t, ref.x, tight),
                            muscle_profile(problem, tight))


@dataclass(frozen=True)
class OpenSimNativeStudy(Study):
    """Our forms against OpenSim's own simulation of the file, and OpenSim's integrators (module
    docstring)."""

    kind = "opensim_native"
    models: tuple = MODELS
    scenario: str = "ramp"
    accuracy: float = 1e-8
    accuracies: tuple = (1e-3, 1e-5)
    integrators: tuple = INTEGRATORS
    time_limit: float = 900.0

    @property
    def problem(self) -> str:
        return "opensim_native"

    @property
    def solves(self) -> tuple:
        return tuple(name for name, _ in self.models)

    def select(self, names):
        kept = tuple(m for m in self.models if m[0] in names)
        return replace(self, models=kept) if kept else None

    def on_scenario(self, scenario):
        return replace(self, scenario=scenario)

    @property
    def n_cases(self) -> int:
        return len(self.models) * (1 + len(self.integrators) * len(self.accuracies))

    @property
    def title(self) -> str:
        return (f"OpenSim native: {', '.join(n for n, _ in self.models)} on {self.scenario} against OpenSim's "
                f"Manager, and {len(self.integrators)} of OpenSim's integrators")

    def run(self, data_dir=None, cache_dir=None, log=print):
        data_dir = data_dir or os.environ.get(DATA_ENV)
        for name, rel in self.models:
            base = f"{name}/{self.scenario}/opensim_native"
            common = dict(problem=name, form="opensim", method="opensim_manager",
                          params={"scenario": self.scenario, "model": rel, "accuracy": self.accuracy})
            path = Path(data_dir or "") / rel
            if not data_dir or not path.is_file():
                yield [ResultRow(case_id=base, metric="rms_model_form_error_deg", value=None, unit="deg",
                                 status="skipped", message=f"skipped: needs {rel} under --data (MSKBENCH_DATA)",
                                 **common)], {}
                continue
            try:
                problem = with_default_scenarios(import_osim(path, name=name))
                scenario = problem.scenario(self.scenario)
                cmp = compare_with_opensim(problem, scenario, self.accuracy, self.time_limit,
                                           ReferenceCache(cache_dir) if cache_dir else None)
            except Exception as exc:  # noqa: BLE001 - a model that cannot be imported or run is a result
                yield [ResultRow(case_id=base, metric="rms_model_form_error_deg", value=None, unit="deg",
                                 status="failed", message=f"{type(exc).__name__}: {exc}", **common)], {}
                continue
            yield self._model_form(base, common, cmp, log)
            for integrator in self.integrators:
                for acc in self.accuracies:
                    yield self._integrator(base, common, problem, scenario, cmp.tight, integrator, acc, log)

    def _model_form(self, cid, common, cmp, log):
        ref, tight, agree, certified = cmp.reference, cmp.tight, cmp.agreement, cmp.certified
        if cmp.error is None:
            return [ResultRow(case_id=cid, metric="rms_model_form_error_deg", value=None, unit="deg",
                              status=tight.status, message=f"OpenSim: {tight.message}", **common)], {}
        e, prof = cmp.error, cmp.profile   # where it comes from: the paths or the muscles
        worst_force = max(prof, key=lambda m: prof[m]["force_max_share"])
        params = dict(common["params"], worst_coordinate=e["worst"], profile=prof, worst_force_muscle=worst_force,
                      per_coordinate={k: v["rms"] for k, v in e["per_coordinate"].items()},
                      reference_certified=bool(ref.certified),
                      native_agreement_deg=agree["max_deg"], native_agreement_mm=agree["max_mm"])
        c = dict(common, params=params)
        values = [("rms_model_form_error_deg", e["rms_deg"], "deg"), ("max_model_form_error_deg", e["max_deg"], "deg"),
                  ("rms_model_form_error_mm", e["rms_mm"], "mm"), ("max_model_form_error_mm", e["max_mm"], "mm"),
                  ("native_certified", float(certified), "1"), ("native_cpu_s", tight.cpu_s, "s"),
                  ("muscle_model_max_N", max(v["muscle_max_N"] for v in prof.values()), "N"),
                  ("path_along_trajectory_max_mm", max(v["path_max_mm"] for v in prof.values()), "mm"),
                  ("force_max_share", prof[worst_force]["force_max_share"], "1")]
        log(f"  {cid}: model-form error {e['rms_deg']:.3g} deg RMS ({e['worst']} worst), {e['rms_mm']:.3g} mm; "
            f"OpenSim {tight.cpu_s:.1f} s, {'certified' if certified else 'NOT certified'}; along OpenSim's "
            f"trajectory our muscles within {max(v['muscle_max_N'] for v in prof.values()):.2g} N of OpenSim's with its "
            f"path lengths, {worst_force}'s force off by {100 * prof[worst_force]['force_max_share']:.2g} % of F_max "
            f"with the surrogate's")
        msg = ("" if certified else f"OpenSim at accuracy {self.accuracy:g} and {100 * self.accuracy:g} differ by "
               f"{agree['max_deg']:.3g} deg, {agree['max_mm']:.3g} mm")
        return [ResultRow(case_id=cid, metric=m, value=None if not math.isfinite(v) else float(v), unit=u,
                          status="ok", message=msg, **c) for m, v, u in values], {}

    def _integrator(self, base, common, problem, scenario, tight, integrator, acc, log):
        cid = f"{base}/{integrator}/acc={acc:g}"
        c = dict(common, method=f"opensim_{integrator}", params=dict(common["params"], integrator=integrator,
                                                                    accuracy=acc))
        try:
            run = opensim_forward(problem, scenario, integrator=integrator, accuracy=acc, max_cpu_s=self.time_limit,
                                  own_steps=True)
        except Exception as exc:  # noqa: BLE001 - OpenSim refusing a setting is a result
            return [ResultRow(case_id=cid, metric="rms_error_deg", value=None, unit="deg", status="failed",
                              message=f"{type(exc).__name__}: {exc}", **c)], {}
        if run.status != "ok" or tight.status != "ok":
            return [ResultRow(case_id=cid, metric="rms_error_deg", value=None, unit="deg", status=run.status,
                              message=run.message or tight.message, **c),
                    ResultRow(case_id=cid, metric="cpu_s", value=run.cpu_s, unit="s", status=run.status, **c)], {}
        # at the integrator's own steps, against the tight run there (a cubic spline through it)
        e = model_form_error(problem, run.t, on_times(tight, run.t).q, run)
        steps = max(len(run.t) - 1, 1)
        log(f"  {cid}: {e['rms_deg']:.3g} deg, {e['rms_mm']:.3g} mm RMS against accuracy {self.accuracy:g}; "
            f"{steps} steps, {run.cpu_s:.2f} s")
        return [ResultRow(case_id=cid, metric=m, value=None if not math.isfinite(v) else float(v), unit=u,
                          status="ok", **c)
                for m, v, u in (("rms_error_deg", e["rms_deg"], "deg"), ("rms_error_mm", e["rms_mm"], "mm"),
                                ("n_steps", float(steps), "1"), ("mean_step_s", scenario.duration / steps, "s"),
                                ("cpu_s", run.cpu_s, "s"))], {}
