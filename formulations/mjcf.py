"""Build a MuJoCo model (MJCF) of a problem's skeleton from the same definition.

The planar chain becomes nested bodies with hinge joints about z; the plane is (x, y)
and gravity acts along -y, as in :mod:`formulations.skeleton`. At q = 0 every segment
hangs along -y, so every body frame is aligned with the world frame there:

- body k sits at its proximal joint: the parent's distal end, or ``joint_locations[k]``
  (along, across) in the parent's frame, which is (across, -along, 0) in MuJoCo's body
  frame (for ground-parented segments the location is in world coordinates);
- its hinge axis is (0, 0, sign_k);
- its inertial frame is at (0, -com_distance, 0) with mass m and inertia about the
  centre of mass I - m com^2 about z (x and y equal to it: they never act in plane);
- joint damping, armature and limits are zero: passive torques stay the problem's own.

Only the rigid-body part is generated here; actuation is added by the MuJoCo form.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

from .skeleton import PlanarChain


def _f(v: float) -> str:
    return repr(float(v))


def skeleton_mjcf(chain: PlanarChain, name: str = "model", timestep: float = 1e-3,
                  integrator: str = "Euler", extra: str = "", sites: dict | None = None) -> str:
    """MJCF text of ``chain``; ``extra`` is inserted inside ``<mujoco>`` (tendons,
    actuators); ``sites`` maps a segment index (-1: world) to MJCF ``<site>`` elements."""
    sites = sites or {}
    children: dict[int, list[int]] = {}
    for k in range(chain.n_dof):
        children.setdefault(chain.parent(k), []).append(k)

    def body(k: int, indent: str) -> str:
        seg = chain.segments[k]
        p = chain.parent(k)
        loc = None if chain.joint_locations is None else chain.joint_locations[k]
        if p < 0:
            pos = (0.0, 0.0) if loc is None else (loc[0], loc[1])
        else:
            along, across = (chain.segments[p].length, 0.0) if loc is None else loc
            pos = (across, -along)
        i_com = max(seg.inertia_about_com, 1e-12)
        lines = [f"{indent}<body name={quoteattr(seg.name)} pos='{_f(pos[0])} {_f(pos[1])} 0'>",
                 f"{indent}  <joint name={quoteattr(chain.joint_names[k])} type='hinge' "
                 f"axis='0 0 {_f(chain.joint_signs[k])}' pos='0 0 0'/>",
                 f"{indent}  <inertial pos='0 {_f(-seg.com_distance)} 0' mass='{_f(seg.mass)}' "
                 f"diaginertia='{_f(i_com)} {_f(i_com)} {_f(i_com)}'/>",
                 f"{indent}  <site name={quoteattr(seg.name + '_origin')} pos='0 0 0' size='0.005'/>"]
        if k in sites:
            lines.append(f"{indent}  {sites[k]}")
        for c in children.get(k, []):
            lines.append(body(c, indent + "  "))
        lines.append(f"{indent}</body>")
        return "\n".join(lines)

    bodies = "\n".join(body(k, "    ") for k in children.get(-1, []))
    if -1 in sites:
        bodies = f"    {sites[-1]}\n" + bodies
    return (f"<mujoco model={quoteattr(name)}>\n"
            f"  <compiler angle='radian' inertiafromgeom='false'/>\n"
            f"  <option timestep='{_f(timestep)}' gravity='0 {_f(-chain.gravity)} 0' "
            f"integrator={quoteattr(integrator)}/>\n"
            f"  <worldbody>\n{bodies}\n  </worldbody>\n{extra}</mujoco>\n")
