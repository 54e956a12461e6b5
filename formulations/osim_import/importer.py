"""Any OpenSim model as a mskbench problem: :func:`import_osim` (issue 41).

The model is read as written, with OpenSim in subprocesses only (it cannot share a process
with casadi):

1. **Skeleton** (:func:`~formulations.opensim.skeleton.skeleton_from_opensim`): every joint
   class of the model worker, CustomJoint axes of the functions it reads, coupler
   constraints eliminated, locked coordinates held. A **floating base** (a joint to ground
   with two or more translations: a FreeJoint, the pelvis of a gait model) is welded at its
   default pose (``weld_floating_base``; a statement in :attr:`OsimImportedProblem.preparation`),
   since no form has contact: it would fall. A single slider to ground (Tug_of_War's block) is
   a degree of freedom like any other. ``hold`` holds further coordinates at their defaults.
2. **Muscles** as the file declares them (:mod:`.muscles`): Millard 2012, De Groote-Fregly
   2016 and Thelen 2003, every property and curve parameter as written; any other class is
   refused with its name.
3. **Paths**: polynomial surrogates fitted to OpenSim's own lengths and moment arms (wrapping,
   conditional and moving points included) over the coordinate ranges (:mod:`.paths`), with
   the MJCF import's error records and jump search, cached per file, held coordinates and
   options (a second import fits nothing).
4. **Other forces** (:mod:`.forces`): CoordinateLimitForce and SpringGeneralizedForce as
   generalised forces on their coordinates (:attr:`OsimImportedProblem.forces`); every other
   class (actuators, contact, ligaments ...) is listed in :attr:`OsimImportedProblem.not_built`
   and in the warnings, so nothing is dropped silently. OpenSim does not enforce coordinate
   ranges in a forward simulation, and neither do these forms (no limit torques beyond the
   file's own CoordinateLimitForces).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..mjcf_import.fit_cache import load_fits, store_fits
from ..mjcf_import.fitting import fit_warnings
from ..mjcf_import.naming import identifier
from ..mjcf_import.options import ImportOptions
from ..model.problem import Actuator, MusclePath, Problem
from ..opensim.files import check_osim_file
from ..opensim.skeleton import (
    OpenSimModelError,
    joint_axes,
    read_opensim_model,
    skeleton_from_opensim,
)
from ..skeletons.coupled import CoupledTree
from .forces import OpenSimForceError, coordinate_forces
from .muscles import muscle_from_opensim
from .paths import fit_opensim_paths

#: The import's format: a change to what it builds changes the cache key of the fits.
OSIM_IMPORT_FORMAT = 1


class OsimImportError(ValueError):
    """An OpenSim model cannot be imported; the message names the file, what and the fix."""


@dataclass(frozen=True)
class OsimImportOptions:
    """How an OpenSim model is imported (module docstring).

    Attributes
    ----------
    weld_floating_base : bool
        Hold a floating base (two or more translations to ground) at its default pose.
    hold : tuple of str
        Further coordinates held at their default values.
    path_degree, fit_postures, test_postures, seed, edge_share
        The path fits' settings (:class:`~formulations.mjcf_import.options.ImportOptions`).
    """

    weld_floating_base: bool = True
    hold: tuple = ()
    path_degree: int = 6
    fit_postures: int = 0
    test_postures: int = 300
    seed: int = 0
    edge_share: float = 0.1

    def __post_init__(self):
        object.__setattr__(self, "hold", tuple(str(c) for c in self.hold))
        self.fitting  # noqa: B018 - checks the fit settings, naming the bad one

    @property
    def fitting(self) -> ImportOptions:
        """The path fits' options."""
        return ImportOptions(muscle="degroote2016", path_degree=self.path_degree, fit_postures=self.fit_postures,
                             test_postures=self.test_postures, seed=self.seed, edge_share=self.edge_share)


@dataclass(frozen=True)
class OsimImportedProblem(Problem):
    """A :class:`Problem` from an OpenSim model, with where it came from and how well it fits.

    Attributes (beyond Problem's)
    ----------
    source : str
        The .osim file.
    options : OsimImportOptions
    model_key : str
        SHA-256 of the file, the held coordinates and the options (the fits' cache key).
    path_fits : tuple of PathFit
    muscle_notes : tuple of str
        OpenSim's own parameter updates of the muscles (as its log says them).
    preparation : tuple of str
        What was held, welded or coupled.
    forces : tuple of str
        The file's other forces built into the forms (:mod:`.forces`), by name.
    not_built : tuple of str
        The file's other forces not in the forms, each "name (class)".
    coupled : CoupledTree
    opensim_coordinates : tuple of str
        The model's coordinates in OpenSim's order (the native variant sets them by name).
    held : tuple of str
        The coordinates held at their defaults (a welded base, ``hold``; the native variant
        locks them).
    import_s : float
        Wall time of the import, s.
    fits_from_cache : bool
    warnings : tuple of str
    """

    source: str = ""
    options: OsimImportOptions = field(default_factory=OsimImportOptions)
    model_key: str = ""
    path_fits: tuple = ()
    muscle_notes: tuple = ()
    preparation: tuple = ()
    forces: tuple = ()
    not_built: tuple = ()
    coupled: CoupledTree | None = None
    opensim_coordinates: tuple = ()
    held: tuple = ()
    import_s: float = math.nan
    fits_from_cache: bool = False
    warnings: tuple = ()


def floating_base(reply: dict) -> list:
    """The coordinates of joints to ground that give their body two or more translations."""
    out = []
    for j in reply["joints"]:
        if j["parent"] != "ground":
            continue
        try:
            axes = joint_axes(j)
        except OpenSimModelError:
            continue  # an unread joint class: skeleton_from_opensim refuses it, naming it
        moving = [a for a in axes if a[0] == "translation" and a[3]]
        if len(moving) >= 2:
            out += [c for c in j.get("coordinates", []) if c not in out]
    return out


def _key(path: str, hold: tuple, options: OsimImportOptions) -> str:
    h = hashlib.sha256(Path(path).read_bytes())
    h.update(json.dumps({"hold": sorted(hold), "options": asdict(options), "format": OSIM_IMPORT_FORMAT},
                        sort_keys=True).encode())
    return h.hexdigest()


def import_osim(path, options: OsimImportOptions | None = None, *, name: str | None = None, cache: bool = True,
                workers: int | None = None) -> OsimImportedProblem:
    """Import the OpenSim model ``path`` (module docstring); ``name`` defaults to the file's stem.

    Raises :class:`OsimImportError` naming the file and what it cannot read (a joint, a
    function, a muscle class), ``FileNotFoundError`` for a missing file, and OpenSim's own load
    error in one line for a file it cannot load."""
    start = time.perf_counter()
    options = options or OsimImportOptions()
    path = str(check_osim_file(os.path.abspath(os.fspath(path))))
    name = name or identifier(Path(path).stem)
    reply = read_opensim_model(path)
    coords = [c["name"] for c in reply["coordinates"]]
    unknown = [c for c in options.hold if c not in coords]
    if unknown:
        raise OsimImportError(f"OpenSim model {path}: hold names {unknown}, which are not coordinates of the model "
                              f"(its coordinates: {', '.join(coords)})")
    notes = []
    hold = list(options.hold)
    base = floating_base(reply) if options.weld_floating_base else []
    if base:
        hold += [c for c in base if c not in hold]
        notes.append(f"floating base welded at its default pose (no form has contact): {', '.join(base)} held")
    try:
        skeleton = skeleton_from_opensim(reply, hold=tuple(hold))
    except OpenSimModelError as exc:
        raise OsimImportError(f"OpenSim model {path}: {exc}") from None
    notes += [n for n in skeleton.notes if not any(n.startswith(f"{c} held") for c in base)]
    muscles, muscle_notes = [], []
    try:
        for entry in reply["muscles"]:
            m, more = muscle_from_opensim(entry, path)
            muscles.append(m)
            muscle_notes += more
    except ValueError as exc:
        raise OsimImportError(str(exc)) from None
    if not muscles:
        raise OsimImportError(f"OpenSim model {path} has no muscles; a musculoskeletal problem needs at least one")
    if skeleton.tree.n_dof == 0:
        raise OsimImportError(f"OpenSim model {path}: every coordinate is held ({', '.join(hold)}); keep at least "
                              f"one (weld_floating_base=False or fewer hold)")
    key = _key(path, tuple(hold), options)
    fits = load_fits(key) if cache else None
    from_cache = fits is not None
    if fits is None:
        fits = fit_opensim_paths(path, skeleton, options.fitting, workers=workers)
        if cache:
            store_fits(key, fits)
    try:
        passive, forces, not_built, force_notes = coordinate_forces(reply, skeleton.tree, tuple(hold), path)
    except OpenSimForceError as exc:
        raise OsimImportError(str(exc)) from None
    notes += force_notes
    warnings = fit_warnings(fits, skeleton.tree, options.fitting, source="OpenSim")
    if not_built:
        warnings.append(f"forces of the file not in the forms (not built yet): {', '.join(not_built)}")
    warnings += [f"OpenSim: {w}" for w in reply.get("warnings", [])]
    coupled = skeleton.tree
    bounds = tuple(j.range if j.range is not None else (-math.pi, math.pi) for j in coupled.independent_joints)
    classes = sorted({e["class"] for e in reply["muscles"]})
    return OsimImportedProblem(
        name=name,
        description=(f"{Path(path).name}: {coupled.n_dof} coordinates, {len(muscles)} muscles "
                     f"({', '.join(classes)}), imported from OpenSim"),
        skeleton=coupled,
        actuators=tuple(Actuator(m, MusclePath.from_polynomial(f.polynomial)) for m, f in zip(muscles, fits)),
        passive_torque=passive, coordinate_bounds=bounds, scenarios={},
        source=path, options=options, model_key=key, path_fits=fits, muscle_notes=tuple(muscle_notes),
        preparation=tuple(notes), forces=forces, not_built=not_built, coupled=coupled, opensim_coordinates=tuple(coords),
        held=tuple(hold),
        import_s=time.perf_counter() - start, fits_from_cache=from_cache, warnings=tuple(warnings))
