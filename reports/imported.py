"""The report's imported-models section: what each MJCF import made of its model."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .format import table as html_table
from .format import text as esc
from .format import value as fmt


def imported_section(ctx) -> str:
    """HTML of the imported-models section ('' when the run imported no model)."""
    imports = ctx.of_kind("import")
    if not len(imports):
        return ""
    parts = ["<p>Each model was imported from MJCF "
             "(<code>formulations.mjcf_import.importer</code>): the skeleton from MuJoCo's kinematic "
             "tree, joint couplings eliminated, MuJoCo's own muscle model (or, where the "
             "options say <code>degroote2016</code>, MuJoCo's muscles mapped onto De Groote "
             "muscles), and smooth polynomial surrogates of MuJoCo's tendon paths fitted to "
             "MuJoCo's lengths and moment arms. <strong>Contact is disabled in every form of "
             "these models</strong> (out of scope for the forms), the native MuJoCo variant "
             "included, and a floating base is welded where the file places it. Surrogate errors "
             "are against MuJoCo's own tendons (with wrapping) on held-out random postures "
             "within the joint ranges and, apart, at the edges and corners of the ranges; the "
             "matched MuJoCo variant uses MuJoCo's exact tendons with the problem's muscles.</p>"]
    rows = []
    for r in imports.itertuples(index=False):
        d = r._asdict()
        rows.append([f"<td class='l'>{esc(d['problem'])}</td>",
                     *[f"<td>{fmt(d.get(k))}</td>" for k in ("n_dof", "n_muscles", "n_states")],
                     *[f"<td>{fmt(d.get(k))}</td>" for k in ("moment_arm_rms_mm_median", "moment_arm_rms_mm_worst",
                                                             "length_rms_mm_median", "length_rms_mm_worst",
                                                             "n_remapped", "n_discontinuous_paths",
                                                             "load_s", "fits_from_cache")]])
    parts.append(html_table(["model", "coordinates", "muscles", "states", "moment arm RMS median (mm)",
                             "moment arm RMS worst (mm)", "length RMS median (mm)", "length RMS worst (mm)",
                             "muscles remapped", "paths that jump", "import (s)",
                             "fits from cache"], rows, left=3))
    for r in imports.itertuples(index=False):
        d = r._asdict()
        p = d["params"]
        fits = pd.DataFrame(p.get("fits", []))
        parts.append(f"<h3>{esc(d['problem'])}</h3><p>{esc(d['message'])}. Source: "
                     f"<code>{esc(p.get('source'))}</code> (options {esc(p.get('options'))}, MuJoCo "
                     f"{esc(p.get('mujoco'))}).</p><ul>"
                     + "".join(f"<li>{esc(n)}</li>" for n in p.get("preparation", []))
                     + "".join(f"<li>scenario <code>{esc(k)}</code>: {esc(v)}</li>"
                               for k, v in p.get("scenarios", {}).items()) + "</ul>")
        if p.get("warnings"):
            parts.append("<p><strong>Warnings of the import</strong>:</p><ul>"
                         + "".join(f"<li>{esc(w)}</li>" for w in p["warnings"]) + "</ul>")
        if p.get("remapped"):
            parts.append(f"<p>Muscles remapped (see the mapping notes): {esc(', '.join(p['remapped']))}.</p>")
        jumps = p.get("discontinuous") or []
        if jumps:
            items = "".join(
                f"<li>{esc(j['muscle'])}: {fmt(j['jump_mm'])} mm"
                + (f" ({fmt(j['jump_mm'] / j['tendon_slack_mm'])}x its tendon slack length "
                   f"{fmt(j['tendon_slack_mm'])} mm)" if j.get("tendon_slack_mm") else "") + " near "
                + esc(", ".join(f"{k} {v:.3f}" for k, v in j["at"].items())) + "</li>" for j in jumps)
            parts.append(
                f"<p><strong>MuJoCo's own path length jumps</strong> (its wrapping switches) for "
                f"{len(jumps)} muscle(s), found from pairs of nearby postures (a length change more "
                f"than 0.1 mm beyond what the moment arms predict):</p><ul>{items}</ul><p>No smooth "
                f"surrogate follows a jump: the fit's length error near it is about half the jump. The "
                f"matched MuJoCo variant, on MuJoCo's exact lengths, meets it as a step in the muscle's "
                f"length: on a compliant tendon a step of several slack lengths is a tendon strain whose "
                f"force overflows, so where a motion crosses such a jump the matched variant diverges "
                f"at that instant whatever the step: that is MuJoCo's path, not the integrator.</p>")
        if len(fits):
            worst = fits.sort_values("rms_moment_arm_mm", ascending=False)
            body = [[f"<td class='l'>{esc(f.muscle)}</td>", f"<td>{fmt(f.coordinates)}</td>",
                     f"<td>{fmt(f.terms)}</td>", f"<td>{fmt(f.rms_length_mm)}</td>",
                     f"<td>{fmt(f.max_length_mm)}</td>", f"<td>{fmt(f.rms_moment_arm_mm)}</td>",
                     f"<td>{fmt(f.max_moment_arm_mm)}</td>",
                     f"<td>{fmt(getattr(f, 'edge_max_length_mm', None))}</td>",
                     f"<td>{fmt(getattr(f, 'edge_max_moment_arm_mm', None))}</td>",
                     f"<td>{fmt(100 * getattr(f, 'edge_moment_arm_share', float('nan')))}</td>",
                     f"<td>{fmt(getattr(f, 'max_jump_mm', None))}</td>"] for f in worst.itertuples(index=False)]
            parts.append(f"<details><summary>Path surrogate errors of all {len(fits)} muscles, worst "
                         f"first (median moment-arm RMS {fmt(float(np.median(fits['rms_moment_arm_mm'])))} "
                         f"mm)</summary>" + html_table(["muscle", "coordinates", "terms", "length RMS (mm)",
                                                       "length max (mm)", "moment arm RMS (mm)",
                                                       "moment arm max (mm)", "edges: length max (mm)",
                                                       "edges: moment arm max (mm)",
                                                       "edges: moment arm max (% of largest)",
                                                       "MuJoCo path jump (mm)"],
                                                      body, left=3) + "</details>")
    notes = imports.iloc[0]["params"].get("muscle_notes", [])
    if notes:
        parts.append("<p>The muscle model of the forms (the first import's; with "
                     "<code>degroote2016</code>, how MuJoCo's muscles map onto De Groote's and what "
                     "does not map):</p><ul>" + "".join(f"<li>{esc(n)}</li>" for n in notes) + "</ul>")
    return "".join(parts)
