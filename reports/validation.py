"""The release-validation page both batteries write (``validate --osim`` and ``--mjcf``).

One layout: the verdict in the title, the headline as printed on the console, the
model's description, the thresholds with their sources, the wall time per check group,
then one table per group (failures first) and any extra sections (figures, tables) a
battery adds.
"""

from __future__ import annotations

import html

from bench.checks import fmt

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
                       f"<td class='{'pass' if c.passed else 'fail'}'>{'pass' if c.passed else 'FAIL'}</td>")
            parts.append(f"<tr><td>{e(c.subject)}</td><td>{e(c.check)}</td><td>{fmt(c.value)} "
                         f"{e(c.unit if c.unit != '1' else '')}</td><td>{e(c.threshold)}</td>{verdict}"
                         f"<td>{e(c.detail[:400])}</td></tr>")
        parts.append("</table>")
    parts.append(sections_html)
    parts.append("</body></html>")
    return "\n".join(parts)
