"""Reference solutions against which every integrator's accuracy is measured.

- :func:`certified_reference` — two independent stiff solvers, certified by agreement.
- :class:`ReferenceCache` — references on disk, keyed by model, scenario, settings, versions.
- :func:`stiff_reference` — one tight-tolerance scipy solve (Radau/BDF, exact Jacobian).
- :func:`replay` — a collocation solution's controls replayed by certified simulation
  (dynamic consistency; :mod:`.consistency`).
"""

from .cache import ReferenceCache
from .certified import CertifiedReference, ReferenceSettings, certified_reference
from .consistency import Replay, replay
from .stiff import ReferenceSolution, stiff_reference

__all__ = ["certified_reference", "CertifiedReference", "ReferenceSettings", "ReferenceCache",
           "ReferenceSolution", "stiff_reference", "Replay", "replay"]
