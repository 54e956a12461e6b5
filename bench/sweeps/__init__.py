"""Step-size sweeps: the fixed-step cases, their references, execution and summaries.

A :class:`Case` is one fixed-step simulation (problem, form, method, step); a
:class:`Sweep` is the same (problem, form, method) over a list of steps, followed by a
summary case (``max_stable_step_s``, the step needed for 0.1 deg RMS). Nothing here
raises for a numerical outcome: divergence, Newton failure, an uncertified or failed
reference and even an unexpected exception become rows with a status and a message.

Definitions (also in the README)
--------------------------------
- Errors are coordinate errors against the run's certified reference, over the whole
  scenario, at the method's own output times t_k = k h, by kind: rotations (hinges) in
  deg (``rms_error_deg``, ``max_abs_error_deg``: the joint-angle errors), translations
  (slide joints) in mm (``rms_translation_error_mm``, ``max_translation_error_mm``), never
  mixed. Where h divides the reference
  grid step (or is a multiple of it) only the coinciding points are used (the stored
  values are exact there); otherwise the reference is interpolated (cubic Hermite).
- ``stable`` = 1 when the run stayed bounded (no divergence) *and* its largest error
  stayed below :data:`ERROR_CEILING_DEG` (rotations) and :data:`ERROR_CEILING_MM`
  (translations); a run that stays bounded but wanders off the solution by more than
  that is not a usable simulation. Every variant is judged on its own integration
  error: the native MuJoCo variant (the user's model as MuJoCo runs it) against its own
  converged solution (``rms_integration_error_deg``; where that solution is not
  available, stable means bounded, said in the message). Its distance to our reference
  is model-form error, recorded as ``rms_error_deg`` of the case and, without any
  integration error in it, as ``rms_model_form_error_deg`` (the native solution against
  our reference).
- ``max_stable_step_s`` = the largest swept step such that it and every smaller swept
  step are stable.
- ``step_for_0p1deg_s`` (``step_for_1deg_s``) = the step at which RMS error reaches
  0.1 deg (1 deg), interpolated log-log between the last stable step below it and the
  first above it, counting up from the smallest step (every step up to it is as
  accurate; a larger step back below the target is named in the message, not counted);
  ``cpu_per_sim_s_at_0p1deg`` (``..._1deg``) = CPU seconds per simulated second there
  (cpu_s_per_step interpolated log-log alike, over the step): below 0.1 is ten times
  faster than real time. For the native MuJoCo variant these use its *integration* error
  (``rms_integration_error_deg``, against the native model's own converged solution,
  :mod:`bench.sweeps.native_reference`), so every form is compared at the same integration error.
- ``cpu_s_per_step`` = median of at least :data:`MIN_SAMPLES` samples of process time
  per step, each lasting at least :data:`SAMPLE_CPU_S` (the full run, if that long, then
  the scenario's first steps, as many as last that long, repeated within a sample while
  the scenario is shorter); the raw
  samples are stored with it; ``realtime_factor`` = h / that. The stepping loop
  alone: initialisation and kernel compilation are not in it.
- ``kernel_s_per_step`` = the kernels a step called (model evaluations, LU
  factorisations, solves, ``mj_step``), each costed alone (:mod:`bench.methods.overhead`);
  ``harness_overhead`` = cpu_s_per_step / kernel_s_per_step - 1.
- Every case records the ``backend`` it ran on (``compiled`` or ``vm``) in its params;
  each (problem, form) run on the compiled backend has a ``.../kernels`` case with the
  compile time of its kernels, apart from any run time.

Layout: ``case.py`` (:class:`Case`, :class:`Sweep` and the definitions' constants),
``references.py`` and ``native_reference.py`` (the references a case is measured
against), ``execute.py`` (one case run and timed: :func:`execute_case`), ``summary.py``
(a finished sweep's summary), ``records.py`` (the rows of a run's kernels, imports and
unavailable problems).
"""

from .case import ERROR_CEILING_DEG, ERROR_CEILING_MM, MAX_STEPS, Case, Sweep
from .execute import angle_errors_deg, execute_case
from .records import import_rows, kernel_rows, kernels_case_id, unavailable_rows
from .references import RunContext, native_reference_for, reference_for, study_context, warm_reference
from .summary import outcome_from_rows, sweep_summary

__all__ = ["Case", "Sweep", "MAX_STEPS", "ERROR_CEILING_DEG", "ERROR_CEILING_MM", "execute_case", "angle_errors_deg",
           "kernel_rows", "kernels_case_id", "import_rows", "unavailable_rows", "RunContext", "reference_for",
           "native_reference_for", "study_context", "warm_reference", "sweep_summary", "outcome_from_rows"]
