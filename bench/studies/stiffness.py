"""Stiffness diagnostics: the spectrum of the Jacobian dF/dx along the reference trajectory.

For each problem and scenario, the eigenvalues of the explicit form's exact Jacobian at
``n_points`` times of the certified reference give (over the trajectory):

- ``eig_max_abs``: the largest |lambda| (1/s), what an explicit method's step must resolve;
- ``eig_min_real``: the most negative real part, ``eig_max_real``: the largest (positive
  means locally growing modes);
- ``stiffness_ratio``: max |Re lambda| / min |Re lambda| over the decaying modes;
- ``euler_step_bound_s``: the largest step for which explicit Euler is linearly stable at
  every point, min over eigenvalues with Re lambda < 0 of -2 Re lambda / |lambda|^2 (the
  disc |1 + h lambda| <= 1), shown beside the measured max stable steps it explains.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from mskbench.formulations.catalog import cached_form, default_scenario, get_problem

from ..results.store import ResultRow
from ..sweeps.references import reference_for, study_context
from .base import MultiProblemStudy


def jacobian_spectrum(form, scenario, times, states) -> dict:
    """Spectrum statistics of dF/dx at (times, states) (see module docstring)."""
    sched = scenario.excitation
    max_abs, min_re, max_re, bound = 0.0, math.inf, -math.inf, math.inf
    slow, fast = math.inf, 0.0
    for t, x in zip(times, states):
        lam = np.linalg.eigvals(np.asarray(form.state_jacobian(np.asarray(x, float), sched(t))[1], float))
        if not np.all(np.isfinite(lam)):
            continue
        max_abs = max(max_abs, float(np.max(np.abs(lam))))
        min_re, max_re = min(min_re, float(np.min(lam.real))), max(max_re, float(np.max(lam.real)))
        decaying = lam[lam.real < -1e-9]
        if decaying.size:
            bound = min(bound, float(np.min(-2.0 * decaying.real / np.abs(decaying) ** 2)))
            slow, fast = min(slow, float(np.min(-decaying.real))), max(fast, float(np.max(-decaying.real)))
    return {"eig_max_abs": max_abs, "eig_min_real": min_re, "eig_max_real": max_re,
            "stiffness_ratio": fast / slow if slow < math.inf and slow > 0 else math.nan,
            "euler_step_bound_s": bound}


@dataclass(frozen=True)
class StiffnessStudy(MultiProblemStudy):
    """The Jacobian spectrum of ``problems`` along their certified references (case
    ``<problem>/<scenario>/stiffness``)."""

    kind = "stiffness"  # its rows are of kind study:stiffness
    problems: tuple = ("kick", "kick_compliant", "single_mtu", "stiff_arm")
    scenario: str | None = None
    n_points: int = 50

    @property
    def n_cases(self) -> int:
        return len(self.problems)

    @property
    def title(self) -> str:
        return f"stiffness: Jacobian spectrum along the reference of {', '.join(self.problems)}"

    def run(self, data_dir=None, cache_dir=None, log=print):
        ctx = study_context(cache_dir)
        for name in self.problems:
            sc_name = self.scenario or default_scenario(name)
            base = dict(case_id=f"{name}/{sc_name}/stiffness", problem=name, form="explicit", method="stiffness",
                        params={"scenario": sc_name, "n_points": self.n_points})
            start = time.process_time()
            try:
                scenario = get_problem(name).scenario(sc_name)
                explicit = cached_form(name, "explicit")
                ref, _ = reference_for(name, sc_name, ctx)
                idx = np.unique(np.linspace(0, ref.t.size - 1, self.n_points).round().astype(int))
                spec = jacobian_spectrum(explicit, scenario, ref.t[idx], ref.x[idx])
            except Exception as exc:
                yield [ResultRow(metric="eig_max_abs", value=None, unit="1/s", status="failed",
                                 message=f"{type(exc).__name__}: {exc}", **base)], {}
                continue
            units = {"euler_step_bound_s": "s", "stiffness_ratio": "1"}
            yield [ResultRow(metric=k, value=v if math.isfinite(v) else None, unit=units.get(k, "1/s"),
                             status="ok", **base) for k, v in spec.items()], {}
            log(f"  {name}/{sc_name}: |lambda| <= {spec['eig_max_abs']:.3g} 1/s, stiffness ratio "
                f"{spec['stiffness_ratio']:.3g}, explicit Euler stable below {spec['euler_step_bound_s']:.3g} s "
                f"[{time.process_time() - start:.1f} s]")
