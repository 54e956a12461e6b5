"""Reference solutions against which every integrator's accuracy is measured."""

from .stiff import ReferenceSolution, stiff_reference

__all__ = ["ReferenceSolution", "stiff_reference"]
