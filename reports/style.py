"""One visual encoding for every figure of the reports: a colour per method (or
transcription), a marker per form, a line style per MuJoCo variant.

Colours come from a fixed palette in the order of the method registry (then the
transcriptions), so a method has the same colour in every figure of every report, and no
two methods of the registry share one. A figure that would hold more than
:data:`MAX_SERIES` series in one axes is split into facets (one axes per form) by its
section instead.
"""

from __future__ import annotations

#: Most series one axes may hold before its figure is faceted.
MAX_SERIES = 8

#: Twenty-four colours told apart in print (matplotlib's tab10, then black and olive, then
#: dark shades of tab20b and tab20c): one per method of the registry, per transcription
#: and per adaptive solver.
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf", "#000000", "#6b6b00",
           "#393b79", "#637939", "#8c6d31", "#843c39", "#7b4173", "#5254a3",
           "#e6550d", "#31a354", "#756bb1", "#636363", "#3182bd", "#ad494a")

FORM_MARKERS = {"explicit": "o", "implicit": "s", "mujoco": "^", "mujoco-matched": "^",
                "mujoco-native": "v", "collocation": "D"}
VARIANT_LINES = {None: "-", "matched": "-", "native": "--"}


def _order() -> list:
    from bench.adaptive import ADAPTIVE_METHODS
    from bench.methods import METHODS
    from formulations.collocation import SCHEMES

    return list(METHODS) + [s for s in SCHEMES if s not in METHODS] + list(ADAPTIVE_METHODS)


def colour(name: str) -> str:
    """The colour of a method or transcription (the same in every figure)."""
    order = _order()
    if name in order:
        return PALETTE[order.index(name) % len(PALETTE)]
    return PALETTE[sum(map(ord, name)) % len(PALETTE)]  # a name outside the registry: stable


def series_style(method: str, form: str) -> dict:
    """matplotlib keyword arguments of a (method, form label) series, e.g. form
    ``mujoco-native``: its colour, the form's marker, the variant's line style."""
    variant = form.split("-", 1)[1] if form.startswith("mujoco-") else None
    return {"color": colour(method), "marker": FORM_MARKERS.get(form, "o"),
            "linestyle": VARIANT_LINES.get(variant, "-")}
