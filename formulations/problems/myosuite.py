"""MyoSuite's models by short name (MyoSuite's model set, Apache-2.0; they need ``--data``).

The four models of the scaling study, read from ``<data>/myo_sim/`` where ``<data>`` is
``--data`` or ``MSKBENCH_DATA`` (:mod:`formulations.external`); without it
:func:`myosuite_model` raises :class:`~formulations.external.DataUnavailable` and the
suites record the model's cases as skipped. ``myolegs`` has its pelvis welded (the free
base), as the scaling study asks.
"""

from __future__ import annotations

import os
from functools import lru_cache

from ..external import DATA_ENV, DataUnavailable
from ..mjcf_import import import_mjcf
from ..scenarios import with_default_scenarios

#: MyoSuite models by name: file under ``myo_sim/``.
MYOSUITE = {
    "myoelbow": "elbow/myoelbow_2dof6muscles.xml",
    "myohand": "hand/myohand.xml",
    "myoarm": "arm/myoarm.xml",
    "myolegs": "leg/myolegs.xml",
}


def myosuite_path(name: str, data_dir: str | None = None) -> str:
    """The MJCF file of MyoSuite model ``name``; :class:`DataUnavailable` when not present."""
    data_dir = data_dir or os.environ.get(DATA_ENV)
    if not data_dir:
        raise DataUnavailable(f"{name} needs MyoSuite's models: pass --data DIR (or set {DATA_ENV}) "
                              f"with myo_sim/{MYOSUITE[name]}")
    path = os.path.join(data_dir, "myo_sim", MYOSUITE[name])
    if not os.path.isfile(path):
        raise DataUnavailable(f"{name}: {path} does not exist; --data/{DATA_ENV} must hold "
                              f"MyoSuite's myo_sim/ folder")
    return path


@lru_cache(maxsize=None)
def myosuite_model(name: str, data_dir: str | None = None):
    """MyoSuite model ``name`` imported (fits cached) with the default scenarios."""
    return with_default_scenarios(import_mjcf(myosuite_path(name, data_dir), name=name))
