"""The HTML report of one run: one self-contained file, figures inline as PNG.

The first screen is the verdict (regressions against the baseline, cases failed by an
error, uncertified references: PASS when none) and the headline numbers (per problem the
max stable step per form and the cheapest method at 1 and 0.1 deg RMS; the collocation
convergence matrix; the optimality verdicts), each linking to its section. Then one
section per kind of result the run holds, in the order of :data:`reports.sections.SECTIONS`
(each section's own function reads the store's row kinds); the navigation lists the
sections present. Figures share one encoding (:mod:`reports.style`). Every string from the
store is HTML-escaped. The run is read through a :class:`~reports.context.ReportSource`.
"""

from __future__ import annotations

import os

from . import sections
from .context import ReportContext, ReportSource, png_data_uri
from .format import text
from .style import Legend

_CSS = """
body{font-family:system-ui,sans-serif;margin:2em;max-width:90em;color:#222}
table{border-collapse:collapse;font-size:0.85em;margin:1em 0}
th,td{border:1px solid #ccc;padding:0.25em 0.5em;text-align:right}
tr.paper td,tr.paper th{background:#eee;color:#555}
.skipped,.inconclusive{color:#8a5a00}
.inconclusive{font-weight:bold}
th{background:#f0f0f0} td.l,th.l{text-align:left}
.ok{color:#176b1b}.unstable,.failed,.timeout,.not_converged{color:#a40000;font-weight:bold}
figure{margin:1em 0} figcaption{font-size:0.85em;color:#555}
.m{color:#555;font-size:0.9em} h1{margin-bottom:0.2em} nav p{margin-top:0;font-size:0.85em}
"""


def render_report(source: ReportSource, run_id: str, comparison=None, *, legend=(), png=png_data_uri,
                  verdict=None) -> str:
    """The report of ``run_id`` as an HTML string: every section of
    :data:`~reports.sections.SECTIONS` the run has results for, under its heading, and the
    navigation to them. ``legend``: series names in the order colours are handed out (the
    same order gives a method the same colour in every report); ``png``: how a figure is
    encoded (default: an inline PNG); ``verdict``: the run's verdict
    (``bench.results.verdict.run_verdict``), shown first (without one, no verdict is shown)."""
    ctx = ReportContext.of_run(source, run_id, comparison, png=png, legend=Legend(legend), verdict=verdict)
    body, nav = [], []
    for section in sections.SECTIONS:
        html = section.render(ctx)
        if not html:
            continue
        heading = section.heading(ctx) if section.heading else text(section.title)
        body.append(f"<h2 id='{text(section.id)}'>{heading}</h2>{html}")
        nav.append(f"<a href='#{text(section.id)}'>{text(section.title)}</a>")
    info = ctx.info
    return (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
            f"<title>mskbench report {text(run_id)}</title><style>{_CSS}</style></head><body>"
            f"<h1>mskbench report <span class='m'>{text(info['suite'])} · {text(run_id)}</span></h1>"
            f"<nav><p>{' · '.join(nav)}</p></nav>\n" + "\n".join(body) + "\n</body></html>")


def write_report(source: ReportSource, run_id: str, path: str | os.PathLike, comparison=None, *,
                 legend=(), verdict=None) -> str:
    """Write the report of ``run_id`` to ``path`` (atomically); returns the path. With a
    comparison (``bench.results.compare.Comparison``) the report includes it after the
    headline; ``verdict`` as :func:`render_report`."""
    text_ = render_report(source, run_id, comparison, legend=legend, verdict=verdict)
    tmp = os.fspath(path) + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text_)
    os.replace(tmp, path)
    return os.fspath(path)
