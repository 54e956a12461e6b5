"""The release-validation pages of both batteries (``validate --osim`` and ``--mjcf``).

One layout: the verdict in the title, the headline as printed on the console, the
model's description, the thresholds with their sources, the wall time per check group,
then one table per group (failures first) and any extra sections (figures, tables) a
battery adds. :func:`osim_page` and :func:`mjcf_page` write each battery's page from its
result (``bench.validate.osim.validate_osim``, ``bench.validate.mjcf.validate_mjcf``).
"""

from __future__ import annotations

import html
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .context import png_data_uri  # noqa: E402
from .format import at_least as _edge  # noqa: E402
from .format import significant as fmt  # noqa: E402
from .style import Legend  # noqa: E402

_STYLE = ("body{font-family:sans-serif;margin:2em;max-width:80em} table{border-collapse:collapse}"
          "td,th{border:1px solid #ccc;padding:3px 6px;font-size:90%;vertical-align:top}"
          ".pass{color:#060} .fail{color:#b00;font-weight:bold} .skip{color:#a60}"
          "figure{margin:1em 0} figcaption{font-size:0.85em;color:#555}")


def validation_page(*, title: str, name: str, passed: bool, headline: list[str], intro_html: str,
                    thresholds: dict, groups, checks, wall_s: dict | None = None,
                    sections_html: str = "") -> str:
    """A standalone pass/fail report; ``thresholds``: name -> (value, unit, source)."""
    e = html.escape
    parts = ["<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
             f"<title>mskbench validate {e(name)}</title><style>{_STYLE}</style></head><body>",
             f"<h1>{e(title)} — <span class='{'pass' if passed else 'fail'}'>"
             f"{'PASS' if passed else 'FAIL'}</span></h1>",
             "<pre>" + e("\n".join(headline)) + "</pre>", intro_html,
             "<h2>Thresholds and their sources</h2><table><tr><th>threshold</th><th>value</th>"
             "<th>source</th></tr>"]
    for k, (v, unit, src) in thresholds.items():
        parts.append(f"<tr><td>{e(k)}</td><td>{e(str(v))} {e(unit if unit != '1' else '')}</td>"
                     f"<td>{e(src)}</td></tr>")
    parts.append("</table>")
    if wall_s:
        parts.append("<h2>Wall time per check group</h2><table><tr><th>group</th><th>wall time (s)</th></tr>"
                     + "".join(f"<tr><td>{e(g)}</td><td>{s:.2f}</td></tr>" for g, s in wall_s.items())
                     + "</table>")
    for g in groups:
        cs = [c for c in checks if c.group == g]
        if not cs:
            continue
        n_ok = sum(c.passed for c in cs)
        parts.append(f"<h2 id='{e(g)}'>{e(g)}: {n_ok}/{len(cs)} pass</h2><table><tr><th>subject</th>"
                     "<th>check</th><th>value</th><th>threshold</th><th>verdict</th><th>detail</th></tr>")
        for c in sorted(cs, key=lambda c: c.passed):
            verdict = ("<td class='skip'>skipped</td>" if c.skipped else
                       f"<td class='{'pass' if c.passed else 'fail'}'>{c.verdict}</td>")
            parts.append(f"<tr><td>{e(c.subject)}</td><td>{e(c.check)}</td><td>{fmt(c.value)} "
                         f"{e(c.unit if c.unit != '1' else '')}</td><td>{e(c.threshold)}</td>{verdict}"
                         f"<td>{e(c.detail[:400])}</td></tr>")
        parts.append("</table>")
    parts.append(sections_html)
    parts.append("</body></html>")
    return "\n".join(parts)


def _figures(result, legend: Legend) -> str:
    colour = legend.colour
    out = []
    budget = result["budget_deg"]
    units = result.get("units", "deg")  # deg on hinges, mm on slides (the same number)
    shipped = result["shipped"]
    for sc, outcomes in result["sweeps"].items():
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
        for method, outs in outcomes.items():
            # the larger of the rotations' (deg) and translations' (mm) RMS errors, as the budget judges
            pts = [(o["step_s"], max(v for v in (o.get("rms_deg"), o.get("rms_mm")) if v is not None),
                    o["cpu_s_per_sim_s"]) for o in outs if o.get("rms_deg") or o.get("rms_mm")]
            if not pts:
                continue
            h, e, c = (np.array(v, float) for v in zip(*pts))
            ax1.loglog(h, e, "o-", color=colour(method), label=method, ms=4)
            ax2.loglog(e, c, "o-", color=colour(method), label=method, ms=4)
            if method == shipped["method"]:
                k = np.flatnonzero(np.isclose(h, shipped["timestep_s"]))
                if k.size:
                    ax1.plot(h[k], e[k], "*", color="k", ms=12, label="shipped", zorder=5)
        for ax in (ax1, ax2):
            ax.grid(True, which="both", alpha=0.3)
        ax1.axhline(budget, color="#a40000", ls="--", lw=1, label=f"budget {budget:g} {units}")
        ax2.axvline(budget, color="#a40000", ls="--", lw=1)
        ax1.set(xlabel="timestep (s)", ylabel=f"RMS error ({units})", title=f"{sc}: error vs step")
        ax2.set(xlabel=f"RMS error ({units})", ylabel="CPU s per simulated s", title=f"{sc}: cost vs error")
        ax1.legend(fontsize=7)
        fig.tight_layout()
        src = png_data_uri(fig)
        if src:
            out.append(f"<figure><img src='{src}' alt='error and cost of {html.escape(sc)}'><figcaption>"
                       f"{html.escape(sc)}: RMS error of the hinge/slide coordinates against the RK4 reference "
                       f"at each swept step (unstable steps are absent), and the CPU cost per simulated "
                       f"second against that error; the star is the shipped integrator and timestep."
                       f"</figcaption></figure>")
    return "".join(out)


def mjcf_page(result: dict, legend=()) -> str:
    """The page of ``mskbench validate --mjcf`` (``legend``: the methods in colour order)."""
    e = html.escape

    def cell(v, at_edge, none):
        return f"<td>{_edge(v, at_edge, '&ge; ') if v else none}</td>"

    rows = "".join(
        f"<tr><td>{e(s['scenario'])}</td><td>{e(s['method'])}</td>"
        + cell(s["max_stable_step_s"], s["max_stable_at_edge"], "none stable")
        + cell(s["recommended_timestep_s"], s["recommended_at_edge"], "none within budget")
        + f"<td>{fmt(s['rms_at_recommended_deg'])}</td><td>{fmt(s['cpu_s_per_sim_s_at_recommended'])}</td></tr>"
        for s in result["summary"])
    scen = "".join(f"<li><b>{e(n)}</b>: {e(d)}</li>" for n, d in result["scenarios"])
    sh = result["shipped"]
    intro = (f"<p>File: {e(result['path'])}; {result['nq']} position coordinates, {result['nu']} actuators; "
             f"shipped integrator {e(str(sh['method']))} at {sh['timestep_s']:g} s. Errors are RMS over the "
             f"hinge/slide coordinates against MuJoCo RK4 at {result['reference_step_s']:g} s (checked against twice "
             f"that step). Scenarios:</p><ul>{scen}</ul>")
    sections = ""
    if result["summary"]:
        sections = ("<h2>Recommendation per integrator</h2><p>&ge; marks the largest swept step: the true "
                    "value may be larger.</p><table><tr><th>scenario</th><th>integrator</th>"
                    "<th>max stable step (s)</th><th>recommended timestep (s)</th><th>RMS error there (deg)</th>"
                    f"<th>CPU s per simulated s there</th></tr>{rows}</table>" + _figures(result, Legend(legend)))
    return validation_page(title=f"MuJoCo model validation: {result['model']}", name=result["model"],
                           passed=result["passed"], headline=result["headline"], intro_html=intro,
                           thresholds=result["thresholds"], groups=result["groups"], checks=result["checks"],
                           wall_s=result["wall_s"], sections_html=sections)


def osim_page(result: dict) -> str:
    """The page of ``mskbench validate --osim``: headline, every check, every threshold with its source."""
    e = html.escape
    intro = (f"<p>Muscles ({len(result['muscles'])}): {e(', '.join(result['muscles']))}. Coordinates: "
             f"{e(', '.join(result['coordinates']))}. Window {result['window'][0]:g}-"
             f"{result['window'][1]:g} s, checks over {result['cycle'][0]:.4g}-{result['cycle'][1]:.4g} s. "
             f"Redundancy problem: paper 001 formulations 3 and 4, {e(result['scheme'])}, "
             f"{result['n_intervals']} and {2 * result['n_intervals']} intervals, activations "
             f"&ge; 0.01. OpenSim {e(str(result['opensim_version']))}.</p>")
    return validation_page(title=f"Model validation: {os.path.basename(result['model'])}",
                           name=result["name"], passed=result["passed"], headline=result["headline"],
                           intro_html=intro, thresholds=result["thresholds"], groups=result["groups"],
                           checks=result["checks"], wall_s=result.get("wall_s"))
