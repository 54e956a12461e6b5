"""Built-in muscle redundancy problems and where their data come from.

- ``kick_redundancy`` — synthesised from ``kick_compliant`` (:mod:`.kick`); no files.
- ``gait10dof18musc_redundancy`` — paper 001's simple model: right leg, hip/knee/ankle
  flexion, 9 muscles, ``subject01_2015.osim`` (the OpenSim-3.x-era parameters the paper
  used), one gait cycle between right heel strikes plus five IK samples at each end.
- ``gait2392_redundancy`` — the complex model: 5 DOF (hip flexion, adduction, rotation,
  knee, ankle), the 43 right-leg muscles of gait2392 (its 46 right-side muscles without
  the three trunk muscles ercspn, intobl, extobl).

The OpenSim problems read ``<data>/opensim-models/<model folder>/`` where ``<data>`` is
the ``--data`` argument or the ``MSKBENCH_DATA`` environment variable; without it they
raise :class:`DataUnavailable`, which the suites record as a skipped case with the
reason.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass

from ...support.external import DATA_ENV, DataUnavailable, data_directory
from .data import RedundancyData, cycle_window, heel_strikes, read_opensim_table
from .kick import build as build_kick
from .opensim_inputs import opensim_redundancy_data

__all__ = ["DATA_ENV", "DataUnavailable", "data_directory", "OpenSimTrial", "GAIT10DOF18MUSC", "GAIT2392",
           "REDUNDANCY_PROBLEMS", "load_redundancy_data"]


@dataclass(frozen=True)
class OpenSimTrial:
    """An OpenSim model and walking trial set up as a redundancy problem."""

    name: str
    folder: str
    model: str
    ik: str
    grf_xml: str
    coordinates: tuple
    muscles: tuple | None  # None: from the model (see ``exclude``)
    exclude: tuple = ()
    vertical_force: str = "ground_force_vy"  # the right foot's vertical GRF column
    description: str = ""

    def paths(self, data_dir: str) -> dict:
        base = os.path.join(data_dir, "opensim-models", self.folder)
        return {k: os.path.join(base, getattr(self, k)) for k in ("model", "ik", "grf_xml")}

    def muscle_names(self, model_path: str) -> tuple:
        if self.muscles is not None:
            return self.muscles
        root = ET.parse(model_path).getroot()
        names = [el.get("name") for el in root.iter() if el.tag.endswith("Muscle") and el.get("name")]
        return tuple(n for n in names if n.endswith("_r") and n not in self.exclude)


GAIT10DOF18MUSC = OpenSimTrial(
    name="gait10dof18musc_redundancy", folder="gait10dof18musc", model="subject01_2015.osim",
    ik="subject01_walk_IK.mot", grf_xml="subject01_walk_grf.xml",
    coordinates=("hip_flexion_r", "knee_angle_r", "ankle_angle_r"),
    muscles=("hamstrings_r", "bifemsh_r", "glut_max_r", "iliopsoas_r", "rect_fem_r", "vasti_r",
             "gastroc_r", "soleus_r", "tib_ant_r"),
    description="paper 001's simple model: right leg, 3 DOF, 9 muscles, subject01_2015.osim")

GAIT2392 = OpenSimTrial(
    name="gait2392_redundancy", folder="gait2392", model="subject01.osim",
    ik="subject01_walk1_ik.mot", grf_xml="subject01_walk1_grf.xml",
    coordinates=("hip_flexion_r", "hip_adduction_r", "hip_rotation_r", "knee_angle_r",
                 "ankle_angle_r"),
    muscles=None, exclude=("ercspn_r", "intobl_r", "extobl_r"),
    description="paper 001's complex model: right leg, 5 DOF, 43 muscles, gait2392")

#: Redundancy problems by name (an OpenSimTrial, or None for the built-in kick).
REDUNDANCY_PROBLEMS = {"kick_redundancy": None, GAIT10DOF18MUSC.name: GAIT10DOF18MUSC,
                       GAIT2392.name: GAIT2392}


def load_redundancy_data(name: str, data_dir: str | None = None, cache_dir: str | None = None,
                         python: str | None = None) -> RedundancyData:
    """The inputs of redundancy problem ``name`` (OpenSim ones through the subprocess pipeline)."""
    if name not in REDUNDANCY_PROBLEMS:
        raise ValueError(f"unknown redundancy problem {name!r}; valid: {', '.join(REDUNDANCY_PROBLEMS)}")
    trial = REDUNDANCY_PROBLEMS[name]
    if trial is None:
        return build_kick()
    data_dir = data_directory(data_dir)
    if data_dir is None:
        raise DataUnavailable(f"{name} needs the OpenSim models and walking data: pass --data DIR "
                              f"or set {DATA_ENV} to a directory holding "
                              f"opensim-models/{trial.folder}/")
    paths = trial.paths(data_dir)
    missing = [p for p in paths.values() if not os.path.isfile(p)]
    if missing:
        raise DataUnavailable(f"{name}: data files missing: {missing}")
    root = ET.parse(paths["grf_xml"]).getroot()
    datafile = (root.findtext(".//datafile") or "").strip()
    grf_mot = datafile if os.path.isabs(datafile) else os.path.join(os.path.dirname(paths["grf_xml"]), datafile)
    strikes = heel_strikes(grf_mot, trial.vertical_force)
    labels, table, _ = read_opensim_table(paths["ik"])
    cycle, window = cycle_window(strikes, table[:, labels.index("time")])
    return opensim_redundancy_data(name, paths["model"], paths["ik"], paths["grf_xml"],
                                   trial.coordinates, trial.muscle_names(paths["model"]), window,
                                   cycle, cache_dir=cache_dir, python=python)
