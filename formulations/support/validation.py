"""Parameter validation shared by every parameter set (muscles, skeletons)."""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Sequence


def check_finite_fields(obj, *, positive: Sequence[str] = (), nonnegative: Sequence[str] = ()) -> None:
    """Raise ``ValueError`` naming the field if any numeric field of a dataclass is NaN/inf.

    Parameters
    ----------
    obj : dataclass instance
        The parameter set to check. Tuple fields are checked element by element.
    positive, nonnegative : sequence of str
        Field names that must additionally be > 0 or >= 0.
    """
    owner = type(obj).__name__
    label = getattr(obj, "name", None)
    where = f"{owner}({label!r})" if label else owner
    for f in fields(obj):
        value = getattr(obj, f.name)
        values = value if isinstance(value, tuple) else (value,)
        for v in values:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                continue
            if not math.isfinite(v):
                raise ValueError(
                    f"{where}: parameter {f.name!r} is {v!r}; expected a finite number. "
                    f"Fix the value where the parameter set is defined.")
        if f.name in positive and not all(v > 0 for v in values):
            raise ValueError(f"{where}: parameter {f.name!r} must be > 0, got {value!r}.")
        if f.name in nonnegative and not all(v >= 0 for v in values):
            raise ValueError(f"{where}: parameter {f.name!r} must be >= 0, got {value!r}.")
