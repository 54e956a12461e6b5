"""Any MJCF musculoskeletal model as a mskbench problem.

:func:`import_mjcf` turns a MuJoCo model (hinge and slide joints; a free base is welded;
``<muscle>`` actuators on tendons) into a :class:`ImportedProblem`, from which the
explicit, implicit and MuJoCo forms are built like any built-in problem's:

1. **Model preparation** (``mujoco.MjSpec``): free joints are welded where the file puts
   the body (``weld_free_joints``), keyframes dropped, and contact disabled: contact is
   out of scope for the forms, and every form of an imported model runs without it.
2. **Skeleton**: the kinematic tree with MuJoCo's conventions
   (:mod:`formulations.skeletons.tree`), joint couplings (``mjEQ_JOINT``) eliminated into
   independent coordinates (:mod:`formulations.skeletons.coupled`), joint damping, stiffness and
   armature as MuJoCo has them. Joint limits, which MuJoCo enforces as soft constraints,
   become smooth limit torques on the independent coordinates (stiffness M_jj / T^2 and
   damping 2 M_jj / T beyond the range, T = ``limit_time_constant``, MuJoCo's default
   solref time constant; M_jj the coordinate's inertia in the reference posture).
3. **Muscle paths**: MuJoCo's tendons (with wrapping) are the ground truth; the forms use
   smooth surrogates, polynomials of total degree ``path_degree`` in the independent
   coordinates each tendon spans (|dL/dq| > 0.1 mm anywhere), fitted by least squares to
   MuJoCo's lengths and moment arms (``ten_J``, mapped through the couplings) at random
   postures within the joint ranges. Their errors on held-out random postures are in
   :attr:`ImportedProblem.path_fits` (per muscle, mm). MuJoCo's own path may jump where
   its wrapping switches (MyoSuite's hand and arm have such tendons: myohand's RI2 by 10
   mm, myoarm's SUP by 27 mm): :func:`~formulations.mjcf_import.fitting.path_jumps` finds them from pairs of nearby postures
   and each fit records its largest jump. No smooth surrogate follows a jump (the fit's
   length error there is about half of it), and the matched MuJoCo variant, which uses
   MuJoCo's exact length, meets it as a step in the muscle's length.
4. **Muscles**: by default each MuJoCo muscle is MuJoCo's own muscle model, exactly
   (:mod:`formulations.muscles.mujoco_muscle`): the forms integrate the user's model, and
   differ from MuJoCo's by the path surrogates alone. With ``muscle="degroote2016"`` each
   becomes a De Groote 2016 muscle instead (:func:`~formulations.mjcf_import.muscles.map_muscle`; what does and does not
   map is listed there), with a rigid or a compliant tendon (``tendon``), for the papers'
   reformulations.

The package is split by concern: ``options.py`` (:class:`ImportOptions`), ``spec.py`` (model
preparation), ``errors.py`` (MuJoCo's messages), ``muscles.py`` (the muscles),
``fitting.py`` (path surrogates), ``fit_cache.py`` (their cache: a second import fits
nothing), ``limits.py`` (limit torques), ``naming.py`` (problem names), ``registry.py``
(the models a user imported) and this module, which puts them together.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..model.problem import Actuator, MusclePath, Problem
from ..muscles.mujoco_muscle import muscle_from_mujoco
from ..skeletons.coupled import CoupledTree, couplings_from_mujoco
from ..skeletons.tree import tree_from_mujoco
from .fit_cache import load_fits, model_key, store_fits
from .fitting import fit_paths, fit_warnings
from .limits import limit_torques
from .muscles import MUJOCO_MUSCLE_NOTES, MUSCLE_NOTES, is_remapped, map_muscle, muscle_label
from .naming import identifier
from .options import ImportOptions, MJCFImportError
from .spec import prepare_model


@dataclass(frozen=True)
class ImportedProblem(Problem):
    """A :class:`Problem` from an MJCF model, with where it came from and how well it fits.

    Attributes (beyond Problem's)
    ----------
    source : str
        The MJCF file.
    options : ImportOptions
    model_key : str
        SHA-256 of the prepared compiled model (MuJoCo's binary format).
    path_fits : tuple of PathFit
    muscle_notes : tuple of str
        What of MuJoCo's muscle model does not map onto the De Groote muscles.
    preparation : tuple of str
        What was changed in the model (welded joints, contact disabled, couplings).
    tendon_ids : tuple of int
        MuJoCo tendon of each muscle (the matched MuJoCo variant uses its exact length).
    actuator_ids : tuple of int
        MuJoCo actuator of each muscle.
    qpos_index, qvel_index : tuple of int
        Where each independent coordinate sits in MuJoCo's qpos and qvel.
    import_s : float
        Wall time :func:`import_mjcf` took (model preparation, path fits or their cache,
        muscles), s.
    fits_from_cache : bool
        The path fits were read from the cache rather than fitted.
    warnings : tuple of str
        What the import found that may make the numbers describe something other than the
        user meant: coordinates resting on their limits, path fits over the thresholds,
        paths MuJoCo itself makes jump (printed by ``mskbench import``, in ``mskbench list``).
    """

    source: str = ""
    options: ImportOptions = field(default_factory=ImportOptions)
    model_key: str = ""
    path_fits: tuple = ()
    muscle_notes: tuple = ()
    preparation: tuple = ()
    tendon_ids: tuple = ()
    actuator_ids: tuple = ()
    qpos_index: tuple = ()
    qvel_index: tuple = ()
    coupled: CoupledTree | None = None
    import_s: float = math.nan
    fits_from_cache: bool = False
    warnings: tuple = ()

    def mujoco_model(self):
        """The prepared MuJoCo model (welded, contact off), compiled anew."""
        return prepare_model(self.source, self.options)[1]


def import_mjcf(path: str, options: ImportOptions | None = None, *, name: str | None = None,
                cache: bool = True) -> ImportedProblem:
    """Import an MJCF model (see module docstring). ``name`` defaults to the file's stem."""
    import mujoco

    start = time.perf_counter()
    options = options or ImportOptions()
    path = os.path.abspath(os.fspath(path))
    spec, model, notes = prepare_model(path, options)
    name = name or identifier(Path(path).stem)
    muscles, tendons = [], []
    for a in range(model.nu):
        if mujoco.mjtDyn(model.actuator_dyntype[a]) != mujoco.mjtDyn.mjDYN_MUSCLE:
            continue
        if mujoco.mjtTrn(model.actuator_trntype[a]) != mujoco.mjtTrn.mjTRN_TENDON:
            an = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
            raise MJCFImportError(f"MJCF file {path!r}: muscle {an!r} acts on a "
                                  f"{mujoco.mjtTrn(model.actuator_trntype[a]).name}; the import "
                                  f"needs muscles on tendons (<muscle tendon=...>)")
        muscles.append(a)
        tendons.append(int(model.actuator_trnid[a, 0]))
    if not muscles:
        raise MJCFImportError(f"MJCF file {path!r} has no <muscle> actuators on tendons; a "
                              f"musculoskeletal problem needs at least one")
    try:
        couplings = couplings_from_mujoco(model)
    except ValueError as exc:
        raise MJCFImportError(f"MJCF file {path!r}: {exc}") from None
    coupled = CoupledTree(tree_from_mujoco(model, name), couplings)
    if couplings:
        notes.append(f"{len(couplings)} joint couplings eliminated: {coupled.n_dof} independent "
                     f"coordinates of {coupled.tree.nv}")
    key = model_key(model, options)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"muscle{a}" for a in muscles]
    fits = load_fits(key) if cache else None
    from_cache = fits is not None
    if fits is None:
        fits = fit_paths(model, coupled, tendons, names, options)
        if cache:
            store_fits(key, fits)
    if options.muscle == "mujoco":
        mus = [muscle_from_mujoco(model, a, n) for a, n in zip(muscles, names)]
        early = [n for a, n in zip(muscles, names) if model.actuator_actearly[a]]
        if early:
            notes.append(f"actearly on {', '.join(early)}: MuJoCo computes their force from the "
                         f"activation at the end of each step, which no ODE has; the forms use the "
                         f"activation itself, so the native variant differs from them by that")
        muscle_notes = MUJOCO_MUSCLE_NOTES
    else:
        mus = [map_muscle(model, a, options, (f.min_length_m, f.max_length_m)) for a, f in zip(muscles, fits)]
        muscle_notes = MUSCLE_NOTES
    warnings = fit_warnings(fits, coupled, options)
    if options.muscle != "mujoco":
        remapped = [m.name for a, m in zip(muscles, mus) if is_remapped(model, a, m)]
        if remapped:
            warnings.append(f"muscles remapped (MuJoCo's length range does not give a De Groote muscle as "
                            f"it stands; see the muscle notes): {', '.join(remapped)}")
    limits = limit_torques(coupled, options.limit_time_constant)

    def passive(q, qd):
        damp = coupled.passive_joint_forces(q, qd)
        lim = limits(q, qd)
        return [damp[i] + lim[i] for i in range(coupled.n_dof)]

    jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in coupled.joint_names]
    bounds = tuple(j.range if j.range is not None else (-math.pi, math.pi)
                   for j in coupled.independent_joints)
    problem = ImportedProblem(
        name=name,
        description=(f"{Path(path).name}: {coupled.n_dof} coordinates, {len(mus)} muscles "
                     f"({muscle_label(options)}), imported from MJCF"),
        skeleton=coupled,
        actuators=tuple(Actuator(m, MusclePath.from_polynomial(f.polynomial)) for m, f in zip(mus, fits)),
        passive_torque=passive, coordinate_bounds=bounds, scenarios={},
        source=path, options=options, model_key=key, path_fits=fits, muscle_notes=muscle_notes,
        preparation=tuple(notes), tendon_ids=tuple(tendons), actuator_ids=tuple(muscles),
        qpos_index=tuple(int(model.jnt_qposadr[j]) for j in jid),
        qvel_index=tuple(int(model.jnt_dofadr[j]) for j in jid), coupled=coupled,
        import_s=time.perf_counter() - start, fits_from_cache=from_cache, warnings=tuple(warnings))
    return problem
