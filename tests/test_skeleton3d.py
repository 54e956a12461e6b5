"""3D rigid-body trees against MuJoCo: mass matrix, bias forces and inverse dynamics at
random states, on a synthetic model with every joint type (no data needed) and on
MyoSuite's models (../shared/data/myo_sim)."""

import casadi as ca
import mujoco
import numpy as np
import pytest

from conftest import DATA, data_marks
from mskbench.formulations.skeletons.tree import RigidBodyTree, tree_from_mujoco

#: Free base, a body with three joints (hinge with a ref, slide, hinge), a ball joint,
#: armature, an offset and rotated inertia everywhere, and tilted gravity.
SYNTHETIC = """<mujoco><option gravity="0.3 -0.2 -9.81"/><worldbody>
<body name="base" pos="0.1 0.2 1.0" quat="0.9 0.1 0.3 0.2"><freejoint name="root"/>
  <inertial pos="0.01 0.02 -0.03" quat="0.8 0.2 0.1 0.4" mass="3" diaginertia="0.05 0.04 0.03"/>
  <body name="b1" pos="0.3 0 0.1" quat="0.7 0.3 0.5 0.1">
    <joint name="h1" type="hinge" axis="0.2 1 0.3" pos="0.05 0.01 0" ref="0.3"/>
    <joint name="s1" type="slide" axis="1 0.2 0" pos="0 0 0.02" armature="0.1"/>
    <joint name="h2" type="hinge" axis="0 0 1" pos="0.01 0.02 0.03"/>
    <inertial pos="0.1 0 0.01" quat="1 0 0.2 0" mass="1.2" diaginertia="0.01 0.02 0.015"/>
    <body name="b2" pos="0.2 0.1 0"><joint name="ball" type="ball" pos="0.03 -0.01 0.02"/>
      <inertial pos="0.05 0.05 0" mass="0.7" diaginertia="0.003 0.004 0.005"/>
      <body name="b3" pos="0.1 0 0"><joint name="h3" type="hinge" axis="1 1 0" pos="0 0.01 0" armature="0.02"/>
        <inertial pos="0.02 0 0" mass="0.3" diaginertia="0.001 0.001 0.002"/></body>
    </body>
  </body>
  <body name="b4" pos="0 0 -0.2"><inertial pos="0 0 -0.1" mass="0.5" diaginertia="0.01 0.01 0.01"/></body>
</body></worldbody></mujoco>"""

RELATIVE = 1e-9


def random_state(m, rng):
    q = rng.uniform(-1, 1, m.nq)
    for j in range(m.njnt):
        a, t = m.jnt_qposadr[j], m.jnt_type[j]
        if t == mujoco.mjtJoint.mjJNT_FREE:
            q[a + 3:a + 7] /= np.linalg.norm(q[a + 3:a + 7])
        elif t == mujoco.mjtJoint.mjJNT_BALL:
            q[a:a + 4] /= np.linalg.norm(q[a:a + 4])
        elif m.jnt_limited[j]:
            q[a] = rng.uniform(*m.jnt_range[j])
    return q, rng.uniform(-2, 2, m.nv), rng.uniform(-3, 3, m.nv)


def compare(m, n=4):
    tree = tree_from_mujoco(m)
    q, qd, qdd = ca.SX.sym("q", tree.nq), ca.SX.sym("qd", tree.nv), ca.SX.sym("qdd", tree.nv)
    M = ca.Function("M", [q], [tree.mass_matrix(q)])
    b = ca.Function("b", [q, qd], [tree.bias(q, qd)])
    ID = ca.Function("ID", [q, qd, qdd], [tree.inverse_dynamics(q, qd, qdd)])
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    for _ in range(n):
        qq, v, a = random_state(m, rng)
        d.qpos[:], d.qvel[:] = qq, v
        mujoco.mj_forward(m, d)
        Mm = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, Mm)
        d.qacc[:] = a
        rne = np.zeros(m.nv)
        mujoco.mj_rne(m, d, 1, rne)
        np.testing.assert_allclose(np.asarray(M(qq)), Mm, rtol=RELATIVE, atol=RELATIVE * np.abs(Mm).max())
        np.testing.assert_allclose(np.asarray(b(qq, v)).ravel(), d.qfrc_bias, rtol=RELATIVE,
                                   atol=RELATIVE * max(1.0, np.abs(d.qfrc_bias).max()))
        ref = rne + m.dof_armature * a  # mj_rne leaves armature to qM
        np.testing.assert_allclose(np.asarray(ID(qq, v, a)).ravel(), ref, rtol=RELATIVE,
                                   atol=RELATIVE * max(1.0, np.abs(ref).max()))
    return tree


def test_every_joint_type_matches_mujoco():
    tree = compare(mujoco.MjModel.from_xml_string(SYNTHETIC))
    assert tree.nq == 15 and tree.nv == 13
    assert [j.kind for j in tree.joints] == ["free", "hinge", "slide", "hinge", "ball", "hinge"]


MYO = ["elbow/myoelbow_2dof6muscles.xml", "hand/myohand.xml", "arm/myoarm.xml", "leg/myolegs.xml",
       "body/myobody.xml"]


@pytest.mark.parametrize("model", [pytest.param(m, marks=data_marks("myo_sim", m)) for m in MYO])
def test_myosuite_skeletons_match_mujoco(model):
    path = DATA / "myo_sim" / model
    compare(mujoco.MjModel.from_xml_path(str(path)), n=2)


def test_bad_trees_are_refused():
    from mskbench.formulations.skeletons.tree import Body, Joint

    with pytest.raises(ValueError, match="kind 'screw'"):
        Joint("j", "screw")
    b = Body("b", 0, (0, 0, 0), (1, 0, 0, 0), 1.0, (0, 0, 0), (1, 0, 0, 0), (1, 1, 1))
    with pytest.raises(ValueError, match="parent 0 must come before it"):
        RigidBodyTree((b,))
    f = Body("f", -1, (0, 0, 0), (1, 0, 0, 0), 1.0, (0, 0, 0), (1, 0, 0, 0), (1, 1, 1),
             (Joint("a", "free"), Joint("h", "hinge")))
    with pytest.raises(ValueError, match="free joint must be the body's only joint"):
        RigidBodyTree((f,))
