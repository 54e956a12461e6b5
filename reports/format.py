"""The reports' formatters: escaped text, numbers, table cells and the one table builder.

Every section and page formats through these (so a missing value looks the same
everywhere): :func:`text` escapes, :func:`number` formats with "—" for a value that is
missing or not finite, :func:`value` is a results-table cell (whole numbers as integers,
else four significant digits, "" when missing), :func:`magnitude` keeps small and large
values readable, :func:`latex_number` is a LaTeX cell; :func:`table` builds every HTML table.
"""

from __future__ import annotations

import html
import math

import numpy as np


def text(x) -> str:
    """``x`` as escaped HTML text ("" for None)."""
    return html.escape("" if x is None else str(x))


def _missing(v) -> bool:
    return v is None or (isinstance(v, (float, np.floating)) and not np.isfinite(v))


def number(v, fmt="{:.4g}") -> str:
    """``v`` formatted with ``fmt``; "—" for None, NaN or infinity."""
    if _missing(v):
        return "—"
    return fmt.format(float(v))


def significant(v, digits: int = 3) -> str:
    """``v`` to ``digits`` significant digits; "—" when missing."""
    return number(v, f"{{:.{digits}g}}")


def value(v) -> str:
    """A results-table cell: text escaped, whole numbers below 1e6 as integers, other numbers
    to four significant digits, "" when missing or not finite."""
    if v is None or isinstance(v, str):
        return text(v)
    try:
        f = float(v)
    except (TypeError, ValueError):
        return text(v)
    if not np.isfinite(f):
        return ""
    if f.is_integer() and abs(f) < 1e6:
        return f"{int(f)}"
    return f"{f:.4g}"


def at_least(v, at_edge: bool, sign: str = ">= ") -> str:
    """A swept value, with ``sign`` ("≥") where it is the sweep's edge (the true value may be
    larger); "none" for None."""
    return "none" if v is None else (sign if at_edge else "") + format(v, "g")


def magnitude(v, digits: int = 4) -> str:
    """``v`` to ``digits`` significant digits, three where it is below 1e-3 or from 1e5; text
    escaped; "—" when missing."""
    if _missing(v):
        return "—"
    if isinstance(v, str):
        return text(v)
    v = float(v)
    if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
        return f"{v:.3g}"
    return f"{v:.{digits}g}"


def latex_text(x) -> str:
    """``x`` with LaTeX's special characters escaped ("" for None)."""
    s = "" if x is None else str(x)
    return "".join({"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
                    "_": r"\_", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}",
                    "^": r"\^{}"}.get(ch, ch) for ch in s)


def latex_number(v, digits: int = 4) -> str:
    """A LaTeX table cell: "--" when missing, whole numbers as integers, else ``digits``
    significant digits, text escaped."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "--"
    if isinstance(v, (int, np.integer)) or (isinstance(v, float) and v.is_integer() and abs(v) < 1e6):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{v:.{digits}g}"
    return latex_text(v)


def td(content: str, cls: str = "", title: str = "") -> str:
    """A table cell whose ``content`` is already HTML (escape text with :func:`text` first)."""
    attrs = (f" class='{cls}'" if cls else "") + (f" title='{text(title)}'" if title else "")
    return f"<td{attrs}>{content}</td>"


def table(head, rows, left=2, row_attrs=None) -> str:
    """An HTML table. ``head``: the column headers (text); ``rows``: lists of cells, each a
    finished ``<td>`` (from :func:`td`) or HTML content put in one. ``left``: the number
    of leading columns aligned left (their headers too), or a set of column indices
    (negative ones count from the end). ``row_attrs``: per row, attributes of its ``<tr>``
    (e.g. ``" style='font-weight:bold'"``) or ""."""
    n = len(head)
    lefts = set(range(left)) if isinstance(left, int) else {i % n if n else i for i in left}
    header = "".join(f"<th class='l'>{text(h)}</th>" if i in lefts else f"<th>{text(h)}</th>"
                     for i, h in enumerate(head))
    body = []
    for k, r in enumerate(rows):
        cells = []
        for i, c in enumerate(r):
            c = str(c)
            cells.append(c if c.startswith("<td") else (f"<td class='l'>{c}</td>" if i in lefts else f"<td>{c}</td>"))
        body.append(f"<tr{row_attrs[k] if row_attrs else ''}>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{header}</tr></thead><tbody>{''.join(body)}</tbody></table>"
