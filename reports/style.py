"""One visual encoding for every figure of the reports: a colour per method (or
transcription, or adaptive solver), a marker per form, a line style per MuJoCo variant.

Colours are handed out by a :class:`Legend` in the order of the names it is given (the
caller passes the registries' order: the methods, then the transcriptions, then the
adaptive solvers, so a method has the same colour in every figure of every report) from
:func:`palette`, which generates as many distinct colours as there are names: a new method
needs no new colour. A name the legend was not given takes the next free colour. A figure
that would hold more than :data:`MAX_SERIES` series in one axes is split into facets (one
axes per form) by its section instead.
"""

from __future__ import annotations

import colorsys

#: Most series one axes may hold before its figure is faceted.
MAX_SERIES = 8

#: The first colours handed out, told apart in print: matplotlib's tab10, black and olive,
#: then dark shades of tab20b and tab20c. :func:`palette` continues with generated hues.
BASE_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
                "#7f7f7f", "#bcbd22", "#17becf", "#000000", "#6b6b00",
                "#393b79", "#637939", "#8c6d31", "#843c39", "#7b4173", "#5254a3",
                "#e6550d", "#31a354", "#756bb1", "#636363", "#3182bd", "#ad494a")

FORM_MARKERS = {"explicit": "o", "implicit": "s", "mujoco": "^", "mujoco-matched": "^",
                "mujoco-native": "v", "collocation": "D"}
VARIANT_LINES = {None: "-", "matched": "-", "native": "--"}

#: The golden angle as a fraction of the colour circle: successive generated hues are as
#: far from all earlier ones as they can be.
_GOLDEN = 0.381966


def palette(n: int) -> list[str]:
    """``n`` distinct colours: :data:`BASE_COLOURS`, then hues a golden angle apart at
    alternating lightness and saturation (dark enough to read on white)."""
    out = list(BASE_COLOURS[:n])
    k = 0
    while len(out) < n:
        hue = (0.07 + k * _GOLDEN) % 1.0
        light, sat = ((0.35, 0.85), (0.5, 0.65), (0.28, 0.55))[k % 3]
        r, g, b = colorsys.hls_to_rgb(hue, light, sat)
        colour = f"#{round(255 * r):02x}{round(255 * g):02x}{round(255 * b):02x}"
        if colour not in out:
            out.append(colour)
        k += 1
    return out


class Legend:
    """Colours for series names, in the order of ``names`` (see the module docstring)."""

    def __init__(self, names=()):
        self._index = {name: i for i, name in enumerate(dict.fromkeys(names))}
        self._colours = palette(len(self._index))

    @property
    def names(self) -> list[str]:
        return list(self._index)

    def colour(self, name: str) -> str:
        """The colour of a method, transcription or solver (the next free one for a new name)."""
        if name not in self._index:
            self._index[name] = len(self._index)
        i = self._index[name]
        if i >= len(self._colours):
            self._colours = palette(i + 1)
        return self._colours[i]

    def series(self, method: str, form: str) -> dict:
        """matplotlib keyword arguments of a (method, form label) series, e.g. form
        ``mujoco-native``: its colour, the form's marker, the variant's line style."""
        variant = form.split("-", 1)[1] if form.startswith("mujoco-") else None
        return {"color": self.colour(method), "marker": FORM_MARKERS.get(form, "o"),
                "linestyle": VARIANT_LINES.get(variant, "-")}
