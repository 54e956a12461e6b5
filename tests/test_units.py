"""Units (issue 43): rotations in deg and translations (slide joints) in mm wherever a number
is shown — the export's tables, the report's references, the native reference's message,
validate's budget — and the console's model-form error is the model-form error alone."""

import numpy as np
import pytest

from mskbench.bench.commands.simulate import case_line
from mskbench.bench.results.store import ResultRow, ResultsStore
from mskbench.reports.core import agreement
from mskbench.reports.export import run_tables


def _slide_run(store):
    """A run of one fixed-step case of a model with slide joints only (errors in mm)."""
    run = store.begin_run("s", git_commit=None, machine={"hostname": "h"}, versions={})
    common = dict(case_id="tug/ramp/explicit/rk4/h=0.001", problem="tug", form="explicit", method="rk4",
                  params={"step_s": 0.001, "scenario": "ramp"}, status="ok", version="v", kind="case")
    store.add_case(run, [ResultRow(metric="stable", value=1.0, unit="1", **common),
                         ResultRow(metric="rms_translation_error_mm", value=0.25, unit="mm", **common),
                         ResultRow(metric="max_translation_error_mm", value=0.5, unit="mm", **common),
                         ResultRow(metric="cpu_s_per_step", value=1e-6, unit="s", **common)])
    store.finish_run(run)
    return run


def test_the_export_shows_translation_errors_and_no_empty_degree_columns(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as store:
        table = run_tables(store, _slide_run(store))["step_size_stability"]
    assert list(table["rms_translation_error_mm"]) == [0.25] and list(table["max_translation_error_mm"]) == [0.5]
    assert "rms_error_deg" not in table and "max_abs_error_deg" not in table, list(table)


def test_a_references_agreement_names_its_units():
    assert agreement({"ref_agreement_deg": 1e-3}) .endswith(" deg")
    shown = agreement({"ref_agreement_mm": 1.5e-4, "ref_agreement_deg": float("nan")})
    assert shown.endswith(" mm") and "deg" not in shown


def test_the_console_shows_the_native_model_form_error_alone():
    """Issue 43's example: the stored model-form value 7.5e-5 mm, the error against our
    reference (model form and integration) 0.00283 mm."""
    line = case_line("tug/ramp/mujoco-native/mujoco_rk4/h=0.001",
                     {"stable": 1.0, "rms_translation_error_mm": 0.00283,
                      "rms_model_form_translation_error_mm": 7.5e-5,
                      "rms_integration_translation_error_mm": 0.00282}, "ok", "")
    assert "model-form translation error 7.5e-05 mm RMS" in line, line
    assert "error against our reference (both) 0.00283 mm" in line, line


def test_the_reference_messages_give_translations_in_mm():
    """The message both references use (the native one's since issue 43: it printed
    8.74e-06 deg for 1.5e-4 mm)."""
    from types import SimpleNamespace

    from mskbench.reference.certified import _shown

    form = SimpleNamespace(problem=SimpleNamespace(coordinate_kinds=("translation", "rotation")))
    diff = np.array([[1.5e-7, np.radians(2e-4)]])
    assert _shown(diff, form, [0, 1]) == "0.0002 deg and 0.00015 mm"


@pytest.mark.parametrize("angles, slides, units", [((0,), (), "deg"), ((), (0,), "mm"), ((0,), (1,), "deg or mm")])
def test_validate_states_its_budget_in_the_models_units(angles, slides, units):
    from types import SimpleNamespace

    from mskbench.bench.validate.mjcf import units_of

    assert units_of(SimpleNamespace(angle_indices=angles, translation_indices=slides)) == units
