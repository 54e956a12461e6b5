"""What both transcriptions share: the NLP on one mesh as data, and the collocation points'
data and expanded functions.

- :class:`TranscribedNlp` — the NLP (``nlp``: CasADi's ``x``, ``f``, ``g``), its bounds and
  how to read it: :meth:`~TranscribedNlp.index` gives a named block's positions in ``w`` or
  ``g`` (each layout its own), from which :meth:`~TranscribedNlp.unpack` splits a vector.
  :class:`~.transcribe.Transcription` orders ``w`` by kind, :class:`~.stages.StageTranscription`
  stage by stage.
- :func:`point_data`, :func:`expanded` — the known data at a scheme's collocation points, and
  a Function in scalar (SX) form.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .problem import OptimalControlProblem
from .schemes import SchemeMatrices


@dataclass(frozen=True, eq=False)
class TranscribedNlp:
    """A problem transcribed on one mesh: the NLP, its bounds and its layout's blocks."""

    problem: OptimalControlProblem
    scheme: str
    n_intervals: int
    mats: SchemeMatrices
    nlp: dict
    lbw: np.ndarray
    ubw: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray

    #: How ``w`` and ``g`` are ordered (``by_kind`` or ``stages``).
    layout = ""

    def blocks(self, which: str = "w") -> tuple:
        """The names of the blocks of ``w`` (or ``g``), in this layout."""
        raise NotImplementedError

    def index(self, name: str, which: str = "w") -> np.ndarray:
        """The positions of block ``name`` in ``w`` (or ``g``), in the block's shape."""
        raise NotImplementedError

    def unpack(self, vec: np.ndarray, which: str = "w") -> dict:
        """Split a vector laid out like ``w`` (or ``g`` with ``which="g"``) into named blocks."""
        vec = np.asarray(vec)
        return {name: vec[self.index(name, which)] for name in self.blocks(which)}

    @property
    def equality(self) -> list:
        """Per constraint row: an equality (lower bound = upper bound; FATROP's ``equality`` option)."""
        return [bool(v) for v in self.lbg == self.ubg]


def point_data(problem: OptimalControlProblem, n_intervals: int, m: SchemeMatrices) -> ca.DM:
    """The known data at the collocation points (n_data x n_eval) of a mesh of ``n_intervals``
    equal intervals (at their fractions of the window, so a free final time's mesh takes the
    same data when they are in phase); zeros of the data input's size when the problem has none."""
    if problem.n_data == 0:
        n_p = problem.dynamics.size1_in(problem.dynamics.n_in() - 1)
        return ca.DM.zeros(n_p, m.n_eval)
    return ca.DM(problem.data_at_fraction(np.asarray(m.teval, float) / n_intervals))


def expanded(f: ca.Function) -> ca.Function:
    """``f`` as an SX Function (CasADi's ``expand``) so it can be called on SX arguments."""
    return f if f.is_a("SXFunction") else f.expand()
