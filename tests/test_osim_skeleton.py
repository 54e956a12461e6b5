"""OpenSim skeletons as written (issue 41, part 1): every joint class and transform-axis
function the reader takes, against OpenSim's own mass matrix, inverse dynamics and body
poses at random states, on a model written here to hold one of each and on the shared
models; OpenSim's functions against ours at points in and beyond their ranges."""

from __future__ import annotations

import importlib.util
import textwrap

import numpy as np
import pytest
from conftest import DATA

pytestmark = pytest.mark.skipif(importlib.util.find_spec("opensim") is None, reason="opensim not installed")


def _body(name, mass, com, inertia):
    return (f"<Body name='{name}'><mass>{mass}</mass><mass_center>{' '.join(map(str, com))}</mass_center>"
            f"<inertia>{' '.join(map(str, inertia))}</inertia></Body>")


def _frames(parent, child, pt=(0, 0, 0), po=(0, 0, 0), ct=(0, 0, 0), co=(0, 0, 0)):
    pp = "/ground" if parent == "ground" else f"/bodyset/{parent}"
    return (f"<socket_parent_frame>{parent}_offset</socket_parent_frame><socket_child_frame>{child}_offset"
            f"</socket_child_frame><frames>"
            f"<PhysicalOffsetFrame name='{parent}_offset'><socket_parent>{pp}</socket_parent>"
            f"<translation>{' '.join(map(str, pt))}</translation><orientation>{' '.join(map(str, po))}</orientation>"
            f"</PhysicalOffsetFrame><PhysicalOffsetFrame name='{child}_offset'><socket_parent>/bodyset/{child}"
            f"</socket_parent><translation>{' '.join(map(str, ct))}</translation><orientation>"
            f"{' '.join(map(str, co))}</orientation></PhysicalOffsetFrame></frames>")


def _coords(*names, rng=(-1.2, 1.2)):
    return "<coordinates>" + "".join(f"<Coordinate name='{n}'><range>{rng[0]} {rng[1]}</range></Coordinate>"
                                     for n in names) + "</coordinates>"


def _axis(name, coords, axis, function):
    return (f"<TransformAxis name='{name}'><coordinates>{coords}</coordinates><axis>{axis}</axis>"
            f"{function}</TransformAxis>")


SPLINE = "<SimmSpline><x>-1.5 -0.8 -0.2 0.4 1.1 1.6</x><y>0.01 -0.02 0.015 0.03 -0.01 0.02</y></SimmSpline>"


def joints_model(path, coupler=True, free=True):
    """A chain of every joint class the reader takes (Pin, Slider, Universal, Gimbal, Planar,
    and a CustomJoint whose axes are a LinearFunction, a SimmSpline, a PolynomialFunction, a
    scaled spline and constants), (``free``) a floating body on a FreeJoint, and (``coupler``) a pin
    whose coordinate a CoordinateCouplerConstraint ties to the first pin's by a spline."""
    rng = np.random.default_rng(4)
    bodies = [_body(f"b{k}", round(rng.uniform(0.5, 3), 3), np.round(rng.uniform(-0.1, 0.1, 3), 3),
                    np.r_[np.round(rng.uniform(0.01, 0.05, 3), 4), np.round(rng.uniform(-0.002, 0.002, 3), 4)])
              for k in range(1, 9)]
    o = lambda: tuple(np.round(rng.uniform(-0.4, 0.4, 3), 3))
    t = lambda: tuple(np.round(rng.uniform(-0.2, 0.2, 3), 3))
    custom = "".join([
        _axis("rotation1", "q_c", "0 0 1", "<LinearFunction><coefficients>1 0</coefficients></LinearFunction>"),
        _axis("rotation2", "q_c", "1 0 0", f"<MultiplierFunction><function>{SPLINE}</function><scale>2.5</scale>"
                                           f"</MultiplierFunction>"),
        _axis("rotation3", "", "0 1 0", "<Constant><value>0</value></Constant>"),
        _axis("translation1", "q_c", "1 0 0", SPLINE),
        _axis("translation2", "q_c", "0 1 0", "<PolynomialFunction><coefficients>0.01 -0.02 0.03 0.2"
                                              "</coefficients></PolynomialFunction>"),
        _axis("translation3", "", "0 0 1", "<Constant><value>0.05</value></Constant>")])
    def joint(cls, name, parent, child, coords=None, inner=""):
        return (f"<{cls} name='{name}'>{_frames(parent, child, t(), o(), t(), o())}"
                f"{coords or ''}{inner}</{cls}>")

    joints = [joint("PinJoint", "pin", "ground", "b1", _coords("q_pin")),
              joint("SliderJoint", "slider", "b1", "b2", _coords("q_slide", rng=(-0.3, 0.3))),
              joint("UniversalJoint", "universal", "b2", "b3", _coords("q_u1", "q_u2")),
              joint("GimbalJoint", "gimbal", "b3", "b4", _coords("q_g1", "q_g2", "q_g3")),
              joint("PlanarJoint", "planar", "b4", "b5", _coords("q_rz", "q_tx", "q_ty")),
              joint("CustomJoint", "custom", "b5", "b6", _coords("q_c", rng=(-1.5, 1.6)),
                    f"<SpatialTransform>{custom}</SpatialTransform>"),
              joint("FreeJoint", "free", "ground", "b7", _coords("f_rx", "f_ry", "f_rz", "f_tx", "f_ty", "f_tz"))
              if free else joint("WeldJoint", "weld", "ground", "b7"),
              joint("PinJoint", "follower", "b1", "b8", _coords("q_follow"))]
    constraints = ("<ConstraintSet name='constraintset'><objects><CoordinateCouplerConstraint name='follow'>"
                   f"<coupled_coordinates_function>{SPLINE}</coupled_coordinates_function>"
                   "<independent_coordinate_names>q_pin</independent_coordinate_names>"
                   "<dependent_coordinate_name>q_follow</dependent_coordinate_name>"
                   "</CoordinateCouplerConstraint></objects></ConstraintSet>") if coupler else ""
    path.write_text(textwrap.dedent(f"""\
        <?xml version="1.0" encoding="UTF-8" ?>
        <OpenSimDocument Version="40000"><Model name="joints"><gravity>0 -9.80665 0</gravity>
        <BodySet name="bodyset"><objects>{''.join(bodies)}</objects></BodySet>
        <JointSet name="jointset"><objects>{''.join(joints)}</objects></JointSet>{constraints}
        </Model></OpenSimDocument>
        """))
    return path


def _read(path, samples=8):
    from mskbench.formulations.opensim.skeleton import read_opensim_model

    return read_opensim_model(path, samples=samples, seed=3, spread=0.4)


def test_every_joint_class_and_function_equals_opensim(tmp_path):
    """The written model (its floating body welded): mass matrix, inverse dynamics (gravity,
    random speeds and accelerations) and every body's pose within 1e-9 of OpenSim's at 8
    random states; the spline, polynomial and scaled functions equal OpenSim's within and
    beyond their ranges."""
    from mskbench.formulations.opensim.functions import value
    from mskbench.formulations.opensim.skeleton import (
        skeleton_checks,
        skeleton_from_opensim,
    )

    reply = _read(joints_model(tmp_path / "joints.osim", coupler=False, free=False))
    sk = skeleton_from_opensim(reply)
    assert set(sk.tree.joint_names) == {c["name"] for c in reply["coordinates"]}
    assert {c.dependent for c in sk.tree.couplings} == {"custom_rotation2", "custom_translation1",
                                                      "custom_translation2"}
    for j in reply["joints"]:
        for ax in j.get("transform_axes", []):
            if "samples" in ax:
                s = ax["samples"]
                assert np.max(np.abs(value(ax["function"], s["x"]) - s["value"])) < 1e-12, (j["name"], ax)
    c = skeleton_checks(sk, reply)
    print(c)
    assert c["mass_matrix_rel"] < 1e-9 and c["inverse_dynamics_rel"] < 1e-9 and c["body_pose"] < 1e-12


def test_a_coupler_constraint_and_a_free_joint_equal_opensim(tmp_path):
    """q_follow = spline(q_pin) by a CoordinateCouplerConstraint: one coordinate fewer, and at
    OpenSim's assembled states the mass matrix projected onto the independent coordinates
    (J' M J) and every body's pose are OpenSim's; so are the FreeJoint's, whose speeds in
    OpenSim are angular velocities (its mass matrix mapped by OpenSim's own qdot = N u)."""
    from mskbench.formulations.opensim.skeleton import (
        skeleton_checks,
        skeleton_from_opensim,
    )

    reply = _read(joints_model(tmp_path / "joints.osim"))
    sk = skeleton_from_opensim(reply)
    assert "q_follow" not in sk.tree.joint_names and len(sk.tree.joint_names) == len(reply["coordinates"]) - 1
    assert any("q_follow follows q_pin" in n for n in sk.notes)
    c = skeleton_checks(sk, reply)
    print(c)
    assert c["mass_matrix_rel"] < 1e-9 and c["body_pose"] < 1e-12


@pytest.mark.parametrize("model", [
    pytest.param(("opensim-models", "gait10dof18musc", "gait10dof18musc.osim"), id="gait10dof18musc"),
    pytest.param(("opensim-models", "gait2392", "subject01.osim"), id="gait2392"),
    pytest.param(("opensim-models", "tug_of_war", "Tug_of_War_Millard.osim"), id="tug_of_war"),
    pytest.param(("opensim-core-moco-tests", "subject_walk_armless_18musc.osim"), id="armless"),
    pytest.param(("das3", "das3.osim"), id="das3"),
])
def test_the_shared_models_skeletons_equal_opensim(model):
    """The five models of issue 41 as written (splines of the knee angle, scaled functions,
    a slider, coupler constraints and locked coordinates, DAS3's CustomJoints)."""
    path = DATA.joinpath(*model)
    if not path.exists():
        pytest.skip(f"needs {path}")
    from mskbench.formulations.opensim.skeleton import (
        skeleton_checks,
        skeleton_from_opensim,
    )

    reply = _read(path, samples=5)
    sk = skeleton_from_opensim(reply)
    c = skeleton_checks(sk, reply)
    print(path.name, c, sk.notes)
    assert c["mass_matrix_rel"] < 1e-9 and c["body_pose"] < 1e-10
    if c["inverse_dynamics_rel"] == c["inverse_dynamics_rel"]:  # not with constraints (OpenSim's speeds unprojected)
        assert c["inverse_dynamics_rel"] < 1e-9


def test_unread_joints_and_functions_are_refused_naming_them(tmp_path):
    from mskbench.formulations.opensim.skeleton import (
        OpenSimModelError,
        skeleton_from_opensim,
    )

    reply = _read(joints_model(tmp_path / "joints.osim", coupler=False), samples=0)
    bad = dict(reply, joints=[dict(j, **{"class": "BallJoint"}) if j["name"] == "universal" else j
                              for j in reply["joints"]])
    with pytest.raises(OpenSimModelError, match="joint 'universal' is a BallJoint; the joints read are"):
        skeleton_from_opensim(bad)
    custom = next(j for j in reply["joints"] if j["name"] == "custom")
    axes = [dict(a) for a in custom["transform_axes"]]
    axes[3] = dict(axes[3], function={"class": "GCVSpline"})
    bad = dict(reply, joints=[dict(j, transform_axes=axes) if j is custom else j for j in reply["joints"]])
    with pytest.raises(OpenSimModelError, match="joint 'custom' translation1: a GCVSpline .only Constant"):
        skeleton_from_opensim(bad)


@pytest.mark.parametrize("doctype", [
    ('<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">'
     '<!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">]>'),
    '<!DOCTYPE r [<!ENTITY xxe SYSTEM "file:///etc/passwd">]>',
    '<!-- <Model> in a comment is no root --><!DOCTYPE OpenSimDocument SYSTEM "http://example.invalid/osim.dtd">',
], ids=["billion-laughs", "external-entity", "external-dtd"])
def test_an_entity_declaring_file_is_refused_unexpanded(tmp_path, doctype):
    """A DOCTYPE that declares entities or names an external document is refused naming the
    file, before OpenSim (or any parser) reads it."""
    from mskbench.formulations.opensim.files import OpenSimFileError
    from mskbench.formulations.opensim.skeleton import read_opensim_model

    good = joints_model(tmp_path / "good.osim").read_text()
    head, rest = good.split("\n", 1)
    bad = tmp_path / "bad.osim"
    bad.write_text(f"{head}\n{doctype}\n{rest}")
    with pytest.raises(OpenSimFileError, match=r"bad\.osim.*DOCTYPE declares entities or an external document"):
        read_opensim_model(bad)


def test_a_file_opensim_cannot_load_is_one_line_naming_it(tmp_path):
    """A truncated model: OpenSim's own message, in one line, with the file named; a
    directory or a missing file is refused before OpenSim is started."""
    from mskbench.formulations.opensim.files import OpenSimFileError
    from mskbench.formulations.opensim.skeleton import read_opensim_model

    text = joints_model(tmp_path / "good.osim").read_text()
    broken = tmp_path / "broken.osim"
    broken.write_text(text[: len(text) // 2])
    with pytest.raises(ValueError) as err:
        read_opensim_model(broken)
    msg = str(err.value)
    assert "OpenSim could not load" in msg and str(broken) in msg and "\n" not in msg, msg
    with pytest.raises(OpenSimFileError, match="is not a file"):
        read_opensim_model(tmp_path)
    with pytest.raises(FileNotFoundError, match="nosuch.osim.*does not exist"):
        read_opensim_model(tmp_path / "nosuch.osim")


def test_a_missing_geometry_file_is_a_warning():
    """Tug_of_War names meshes that are not beside it: the skeleton is read, and OpenSim's
    complaint is among the reply's warnings (once each), not an error."""
    path = DATA / "opensim-models" / "tug_of_war" / "Tug_of_War_Millard.osim"
    if not path.exists():
        pytest.skip(f"needs {path}")
    from mskbench.formulations.opensim.skeleton import (
        read_opensim_model,
        skeleton_from_opensim,
    )

    reply = read_opensim_model(path)
    assert any("Couldn't find file" in w and ".vtp" in w for w in reply["warnings"]), reply["warnings"]
    assert len(reply["warnings"]) == len(set(reply["warnings"]))
    assert skeleton_from_opensim(reply).tree.n_dof == 1
