"""``chain``: a scalable family of musculoskeletal chains (no data needed).

``chain_model(n_segments, muscles_per_joint)`` writes an MJCF model and imports it
through :func:`formulations.mjcf_import.import_mjcf`, like any user's model, so the
family exercises the whole import pipeline (3D skeleton, polynomial path surrogates of
MuJoCo's tendons, De Groote muscles mapped from MuJoCo's) and scales its size by two
numbers:

- ``n_segments`` bodies hanging from a fixed base tilted 30 deg about the y axis (so that
  gravity bends the chain at rest), each joined to its parent by a hinge about y (range
  +-60 deg, damping 0.05 N m s/rad, armature 1e-3 kg m^2); segment i is 0.3 / (1 + 0.15 i)
  m long with 1.5 / (1 + 0.3 i) kg as a uniform rod (a limb that tapers: thigh to foot,
  upper arm to fingers);
- ``muscles_per_joint`` muscles per hinge, alternately flexors (in front, +x) and
  extensors, each on a straight spatial tendon from the parent segment to the child
  segment (attachments 30-45 % of the way along, 2-3 cm off the axis, so tendons of the
  same joint differ), with MuJoCo's default muscle parameters (range 0.75-1.05,
  lengthrange computed by MuJoCo) and a force that scales with the weight the joint
  carries (flexors 40 times it, extensors 0.6 times as strong: co-contraction flexes).

States: 2 n (coordinates and rates) + 2 n m (activation and fiber length per muscle):
``chain_model(4, 2)`` has 24, ``chain_model(32, 4)`` 320. The straight tendons' lengths
are smooth, so the surrogates are nearly exact; the study of cost against size is in
:mod:`bench.studies.scaling`.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

from ..support.cache import cache_directory
from ..mjcf_import.options import ImportOptions
from ..mjcf_import.importer import import_mjcf
from ..forms.default_scenarios import with_default_scenarios


def chain_mjcf(n_segments: int, muscles_per_joint: int) -> str:
    """The MJCF text of a chain (see module docstring)."""
    if not (isinstance(n_segments, int) and 1 <= n_segments <= 200):
        raise ValueError(f"chain: n_segments must be a whole number in 1..200, got {n_segments!r}")
    if not (isinstance(muscles_per_joint, int) and 1 <= muscles_per_joint <= 16):
        raise ValueError(f"chain: muscles_per_joint must be a whole number in 1..16, got "
                         f"{muscles_per_joint!r}")
    lengths = [0.3 / (1 + 0.15 * i) for i in range(n_segments)]
    masses = [1.5 / (1 + 0.3 * i) for i in range(n_segments)]
    body, close, sites, tendons, acts = "", "", {}, [], []
    for i, (L, m) in enumerate(zip(lengths, masses)):
        pos = "0 0 0' quat='0.9659258 0 0.2588190 0" if i == 0 else f"0 0 {-lengths[i - 1]:.6g}"
        inertia = m * L * L / 12
        body += (f"<body name='seg{i}' pos='{pos}'>"
                 f"<joint name='hinge{i}' type='hinge' axis='0 1 0' range='-60 60' "
                 f"damping='0.05' armature='0.001'/>"
                 f"<inertial pos='0 0 {-L / 2:.6g}' mass='{m:.6g}' "
                 f"diaginertia='{inertia:.6g} {inertia:.6g} {m * 1e-4:.6g}'/>"
                 f"<geom type='capsule' fromto='0 0 0 0 0 {-L:.6g}' size='0.01' contype='0' conaffinity='0'/>"
                 f"@SITES{i}@")
        close += "</body>"
        if i == 0:
            continue
        Lp = lengths[i - 1]
        for k in range(muscles_per_joint):
            side = 1 if k % 2 == 0 else -1
            f = 0.3 + 0.15 * (k // 2) / max(1, (muscles_per_joint - 1) // 2)
            off = 0.02 + 0.01 * (k // 2) / max(1, (muscles_per_joint - 1) // 2)
            name = f"m{i}_{k}"
            sites.setdefault(i - 1, []).append(
                f"<site name='{name}_o' pos='{side * off:.6g} 0 {-Lp * (1 - f):.6g}' size='0.003'/>")
            sites.setdefault(i, []).append(
                f"<site name='{name}_i' pos='{side * off:.6g} 0 {-lengths[i] * f:.6g}' size='0.003'/>")
            tendons.append(f"<spatial name='{name}_t'><site site='{name}_o'/><site site='{name}_i'/></spatial>")
            weight = 9.81 * sum(masses[i:])
            strength = 40 * weight * (1.0 if side > 0 else 0.6)
            acts.append(f"<muscle name='{name}' tendon='{name}_t' force='{strength:.6g}'/>")
    for i in range(n_segments):
        body = body.replace(f"@SITES{i}@", "".join(sites.get(i, [])))
    return ("<mujoco model='chain'><option timestep='0.002'/>"
            f"<worldbody>{body}{close}</worldbody>"
            f"<tendon>{''.join(tendons)}</tendon><actuator>{''.join(acts)}</actuator></mujoco>")


def chain_path(n_segments: int, muscles_per_joint: int) -> Path:
    """Where the chain's MJCF is written (the kernel cache's sibling ``models``)."""
    text = chain_mjcf(n_segments, muscles_per_joint)
    path = cache_directory("models") / f"chain_n{n_segments}_m{muscles_per_joint}.xml"
    if not path.exists() or path.read_text() != text:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
    return path


def chain_summary(n_segments: int, muscles_per_joint: int, tendon: str = "compliant") -> dict:
    """What the chain is, without building it (nothing is written): its sizes, scenarios and
    description, as :func:`chain_model` makes them."""
    n, m = n_segments, (n_segments - 1) * muscles_per_joint
    states = 2 * n + m * (2 if tendon == "compliant" else 1)
    return {"n_dof": n, "n_muscles": m, "n_states": states, "scenarios": ("ramp", "ramp_short"),
            "description": f"chain_n{n_segments}_m{muscles_per_joint}.xml: {n} coordinates, {m} muscles "
                           f"(De Groote muscles, {tendon} tendons), imported from MJCF"}


@lru_cache(maxsize=None)
def chain_model(n_segments: int, muscles_per_joint: int, tendon: str = "compliant"):
    """The chain as an imported problem, with the scenarios every imported model gets."""
    name = f"chain_n{n_segments}_m{muscles_per_joint}" + ("" if tendon == "compliant" else f"_{tendon}")
    p = import_mjcf(str(chain_path(n_segments, muscles_per_joint)), ImportOptions(muscle="degroote2016", tendon=tendon),
                    name=name)
    return with_default_scenarios(p)
