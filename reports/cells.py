"""Table cells shared by the report sections: escaped text and numbers, with "—" for a
value that is missing or not finite."""

from __future__ import annotations

import html

import numpy as np


def text(x) -> str:
    """``x`` as escaped HTML text ("" for None)."""
    return html.escape("" if x is None else str(x))


def number(v, fmt="{:.4g}") -> str:
    """``v`` formatted with ``fmt``; "—" for None, NaN or infinity."""
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "—"
    return fmt.format(float(v))
