"""The report's OpenSim-native section: imported OpenSim models against OpenSim's own forward
simulation of the file (model-form error), and OpenSim's integrators (rows of kind
``study:opensim_native``)."""

from __future__ import annotations

from .format import table as html_table
from .format import text as esc
from .format import value as fmt


def opensim_native_section(ctx) -> str:
    """HTML of the section ('' when the run has no such rows)."""
    t = ctx.of_kind("study:opensim_native")
    if t.empty:
        return ""
    forms, rows, family = t[t["method"] == "opensim_manager"], [], []
    for r in forms.itertuples(index=False):
        d = r._asdict()
        p = d["params"]
        rows.append([f"<td class='l'>{esc(d['problem'])}</td>", f"<td class='l'>{esc(p.get('scenario'))}</td>",
                     f"<td class='l'>{esc(d['status'])}</td>",
                     *[f"<td>{fmt(d.get(k))}</td>" for k in ("rms_model_form_error_deg", "max_model_form_error_deg",
                                                             "rms_model_form_error_mm", "max_model_form_error_mm")],
                     f"<td class='l'>{esc(p.get('worst_coordinate', ''))}</td>",
                     f"<td>{fmt(d.get('native_certified'))}</td>", f"<td>{fmt(d.get('native_cpu_s'))}</td>",
                     f"<td class='l'>{esc(d['message'])}</td>"])
    for r in t[t["method"] != "opensim_manager"].itertuples(index=False):
        d = r._asdict()
        p = d["params"]
        family.append([f"<td class='l'>{esc(d['problem'])}</td>", f"<td class='l'>{esc(p.get('integrator'))}</td>",
                       f"<td>{fmt(p.get('accuracy'))}</td>", f"<td class='l'>{esc(d['status'])}</td>",
                       *[f"<td>{fmt(d.get(k))}</td>" for k in ("rms_error_deg", "rms_error_mm", "mean_step_s",
                                                               "cpu_s")]])
    parts = ["<p>Each OpenSim model is imported as written (<code>mskbench import MODEL.osim</code>) and its "
             "forms' certified reference compared with OpenSim's own forward simulation of the file "
             "(its Manager, RungeKuttaMerson, on the same scenario and excitations, the welded coordinates "
             "locked): the <strong>model-form error</strong> of our forms (path surrogates, and anything "
             "the import does not build), apart from any integration error. The native solution is "
             "certified when OpenSim at the study's accuracy and at 100 times looser agree.</p>",
             html_table(["model", "scenario", "status", "RMS (deg)", "max (deg)", "RMS (mm)", "max (mm)",
                         "worst coordinate", "native certified", "OpenSim CPU (s)", "message"], rows, left=3)]
    if family:
        parts += ["<p>OpenSim's integrators at their accuracy settings, against its tight run "
                  "(integration error only):</p>",
                  html_table(["model", "integrator", "accuracy", "status", "RMS error (deg)", "RMS error (mm)",
                              "mean step (s)", "CPU (s)"], family, left=4)]
    return "".join(parts)
