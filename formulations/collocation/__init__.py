"""Direct collocation: optimal control problems, transcription schemes, IPOPT solves.

- :mod:`.problem` — :class:`OptimalControlProblem`, the problem as data.
- :mod:`.schemes` — the registry :data:`SCHEMES` (trapezoidal, backward_euler, midpoint,
  hermite_simpson, lgr3) as linear maps on a mesh.
- :mod:`.transcribe` — :func:`transcribe` (NLP and free-vector layout) and :func:`solve`
  (IPOPT with exact sparse derivatives; a :class:`CollocationResult` with multipliers).
- :mod:`.stages` — the same NLP in stage order for FATROP's structure (``fatrop-stages``).
- :mod:`.nlp` — what both share: the transcribed NLP as data, the collocation points' data.
"""

from .problem import OptimalControlProblem
from .schemes import SCHEMES, get_scheme
from .transcribe import CollocationResult, CollocationSolver, InitialGuess, solve, transcribe

__all__ = ["OptimalControlProblem", "SCHEMES", "get_scheme", "CollocationResult", "CollocationSolver",
           "InitialGuess", "solve", "transcribe"]
