"""MyoSuite's models by short name (MyoSuite's model set, Apache-2.0; they need ``--data``
or the ``myo-sim`` package).

The four models of the scaling study, read from ``<data>/myo_sim/`` where ``<data>`` is
``--data`` or ``MSKBENCH_DATA`` (:mod:`formulations.support.external`), or else from an installed
``myo-sim`` package (MyoSuite's models as shipped since 2026, 0.2.x: the elbow as its
static XML, the hand, arm and legs composed with MjSpec by ``myo_sim.load_spec`` and
written once into the cache as MJCF, keyed by myo-sim's version). myo-sim pins
``mujoco<4``; with mujoco 4 install it with ``pip install --no-deps myo-sim`` (its
models compile with mujoco 4.2). Without either, :func:`myosuite_model` raises
:class:`~formulations.support.external.DataUnavailable` and the suites record the model's cases
as skipped. ``myolegs`` has its pelvis welded (the free base), as the scaling study asks.
"""

from __future__ import annotations

import os
import warnings
from functools import lru_cache

from ..support.cache import cache_directory, check_cache_root
from ..support.external import DATA_ENV, DataUnavailable
from ..mjcf_import.importer import import_mjcf
from ..forms.default_scenarios import with_default_scenarios

#: MyoSuite models by name: file under ``myo_sim/``.
MYOSUITE = {
    "myoelbow": "elbow/myoelbow_2dof6muscles.xml",
    "myohand": "hand/myohand.xml",
    "myoarm": "arm/myoarm.xml",
    "myolegs": "leg/myolegs.xml",
}


#: The same models in the ``myo-sim`` package: name -> ("static" XML or "composed" with
#: MjSpec, myo-sim's name for it).
MYO_SIM = {
    "myoelbow": ("static", "myoelbow_2dof"),
    "myohand": ("composed", "myohand_r"),
    "myoarm": ("composed", "myoarm_r"),
    "myolegs": ("composed", "myolegs"),
}


def myo_sim_path(name: str) -> str | None:
    """The MJCF file of MyoSuite model ``name`` from an installed ``myo-sim`` (a composed
    model written into the cache once); None when myo-sim is not installed."""
    try:
        import myo_sim  # optional: MyoSuite's packaged models
    except ImportError:
        return None
    kind, key = MYO_SIM[name]
    if kind == "static":
        return str(myo_sim.get_xml_path(key))
    out = cache_directory("myo_sim") / str(myo_sim.__version__) / f"{key}.xml"
    if not out.is_file():
        check_cache_root()
        with warnings.catch_warnings():  # myo-sim's own "empty prefix" notes while composing
            warnings.simplefilter("ignore")
            xml = myo_sim.load_spec(key).to_xml()
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(xml)
        os.replace(tmp, out)
    return str(out)


def myosuite_path(name: str, data_dir: str | None = None) -> str:
    """The MJCF file of MyoSuite model ``name``: from ``--data`` (or ``MSKBENCH_DATA``),
    else from an installed myo-sim; :class:`DataUnavailable` when neither has it."""
    data_dir = data_dir or os.environ.get(DATA_ENV)
    if not data_dir:
        found = myo_sim_path(name)
        if found:
            return found
        raise DataUnavailable(f"{name} needs MyoSuite's models: pass --data DIR (or set {DATA_ENV}) "
                              f"with myo_sim/{MYOSUITE[name]}, or install the myo-sim package "
                              f"(`pip install --no-deps myo-sim`: it pins mujoco<4)")
    path = os.path.join(data_dir, "myo_sim", MYOSUITE[name])
    if not os.path.isfile(path):
        raise DataUnavailable(f"{name}: {path} does not exist; --data/{DATA_ENV} must hold "
                              f"MyoSuite's myo_sim/ folder")
    return path


@lru_cache(maxsize=None)
def myosuite_model(name: str, data_dir: str | None = None):
    """MyoSuite model ``name`` imported (fits cached) with the default scenarios."""
    return with_default_scenarios(import_mjcf(myosuite_path(name, data_dir), name=name))
