"""Build a MuJoCo model (MJCF) of a problem's skeleton from the same definition.

The planar chain becomes nested bodies with hinge joints about z; the plane is (x, y)
and gravity acts along -y, as in :mod:`formulations.skeletons.planar`. At q = 0 every segment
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

from ..skeletons.planar import PlanarChain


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


def _merged(tree):
    """The tree's bodies with massless, joint-only links merged into their one child
    (MuJoCo refuses moving bodies without mass; a CustomJoint's intermediate frames, e.g.
    DAS3's clavicle_1 and clavicle_2, are such links): (body, joints, children) entries."""
    kids: dict[int, list[int]] = {}
    for i, b in enumerate(tree.bodies):
        kids.setdefault(b.parent, []).append(i)

    def massless_link(i):
        b, c = tree.bodies[i], kids.get(i, [])
        if b.mass != 0 or any(b.inertia) or len(c) != 1:
            return False
        child = tree.bodies[c[0]]
        return all(v == 0 for v in child.pos) and tuple(child.quat) in ((1.0, 0.0, 0.0, 0.0),)

    def entry(i):
        joints, start = list(tree.bodies[i].joints), i
        while massless_link(i):
            i = kids[i][0]
            joints += list(tree.bodies[i].joints)
        return (tree.bodies[start], tree.bodies[i], joints, [entry(c) for c in kids.get(i, [])])

    return [entry(i) for i in kids.get(-1, [])]


def unphysical_inertia(tree) -> list:
    """Bodies whose principal moments break the triangle inequality (A + B < C): no rigid
    body has them; OpenSim accepts them, MuJoCo refuses them."""
    out = []
    for b in tree.bodies:
        m = sorted(b.inertia)
        if b.mass > 0 and m[0] + m[1] < m[2] * (1 - 1e-9):
            out.append(b)
    return out


def tree_mjcf(tree, name: str = "model", timestep: float = 1e-3, integrator: str = "Euler",
              extra: str = "", balance: bool = False, geoms: dict | None = None, world: str = "") -> str:
    """MJCF text of a :class:`~formulations.skeletons.tree.RigidBodyTree`: each body at its
    offset (pos, quat), its hinges and slides in order (MuJoCo composes a body's joints in
    order, each axis in the frame reached so far, as the tree does), its inertia in its
    principal frame; massless links merged (:func:`_merged`). No damping, armature or
    limits: passive forces stay the problem's own. ``balance`` turns on MuJoCo's
    ``balanceinertia`` (needed where :func:`unphysical_inertia` finds a body). ``geoms`` maps
    a body's name to MJCF geoms placed in it, ``world`` is placed in the worldbody (the
    native MuJoCo form's ground contact); without them the model has no geoms and so no
    contacts."""
    geoms = geoms or {}
    def v3(v):
        return " ".join(_f(x) for x in v)

    def body(e, indent):
        top, last, joints, children = e
        lines = [f"{indent}<body name={quoteattr(last.name)} pos='{v3(top.pos)}' quat='{v3(top.quat)}'>"]
        for j in joints:
            if j.kind not in ("hinge", "slide"):
                raise ValueError(f"tree_mjcf: joint {j.name!r} is a {j.kind}; only hinges and slides are written")
            lines.append(f"{indent}  <joint name={quoteattr(j.name)} type='{j.kind}' axis='{v3(j.axis)}' "
                         f"pos='{v3(j.pos)}' ref='{_f(j.ref)}'/>")
        if last.mass > 0:
            lines.append(f"{indent}  <inertial pos='{v3(last.ipos)}' quat='{v3(last.iquat)}' "
                         f"mass='{_f(last.mass)}' diaginertia='{v3(max(v, 1e-12) for v in last.inertia)}'/>")
        if last.name in geoms:
            lines.append(f"{indent}  {geoms[last.name]}")
        lines += [body(c, indent + "  ") for c in children]
        lines.append(f"{indent}</body>")
        return "\n".join(lines)

    bodies = "\n".join(body(e, "    ") for e in _merged(tree))
    if world:
        bodies = f"    {world}\n" + bodies
    balanced = " balanceinertia='true'" if balance else ""
    return (f"<mujoco model={quoteattr(name)}>\n"
            f"  <compiler angle='radian' inertiafromgeom='false' autolimits='true'{balanced}/>\n"
            f"  <option timestep='{_f(timestep)}' gravity='{v3(tree.gravity)}' "
            f"integrator={quoteattr(integrator)}/>\n"
            f"  <worldbody>\n{bodies}\n  </worldbody>\n{extra}</mujoco>\n")
