"""Bad input: Python argument checks (ValueError naming the argument) and model errors
(chaindyn.ModelError, also a ValueError, naming the offending element). Nothing panics:
pyo3's PanicException derives from BaseException, so a panic fails these tests."""

import functools
import math

import numpy as np
import pytest

import chaindyn
import robots

PANDA_LOCKED = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}


@functools.lru_cache(maxsize=None)
def panda():
    return chaindyn.Arm.from_urdf(str(robots.urdf_path(robots.PANDA)), "panda_hand",
                                  locked=PANDA_LOCKED)


# --- a small URDF to break in controlled ways ------------------------------------------

GOOD_INERTIAL = """
    <inertial>
      <origin xyz="0.01 0.02 0.1" rpy="0.1 0.2 0.3"/>
      <mass value="1.5"/>
      <inertia ixx="0.02" ixy="0.001" ixz="0.0" iyy="0.025" iyz="0.0" izz="0.015"/>
    </inertial>"""


def inertial(mass, ixx, iyy, izz, ixy=0.0, ixz=0.0, iyz=0.0):
    return f"""
    <inertial>
      <mass value="{mass}"/>
      <inertia ixx="{ixx}" ixy="{ixy}" ixz="{ixz}" iyy="{iyy}" iyz="{iyz}" izz="{izz}"/>
    </inertial>"""


def arm_urdf(link1=GOOD_INERTIAL, link2=GOOD_INERTIAL, tool=GOOD_INERTIAL, joint2_type="revolute",
             extra=""):
    def link(name, body):
        return f'  <link name="{name}">{body}\n  </link>\n' if body else f'  <link name="{name}"/>\n'

    limit = '<limit lower="-2" upper="2" effort="10" velocity="1"/>'
    return f"""<?xml version="1.0"?>
<robot name="test_arm">
  <link name="base"/>
{link("link1", link1)}{link("link2", link2)}{link("tool", tool)}
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>{limit}
  </joint>
  <joint name="joint2" type="{joint2_type}">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0.1 0.2" rpy="0.3 0 0"/><axis xyz="0 1 0"/>{limit}
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/><child link="tool"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
  </joint>
{extra}</robot>
"""


def test_exception_hierarchy():
    assert issubclass(chaindyn.ChaindynError, Exception)
    assert issubclass(chaindyn.ModelError, chaindyn.ChaindynError)
    assert issubclass(chaindyn.ModelError, ValueError)
    assert issubclass(chaindyn.DynamicsError, chaindyn.ChaindynError)


def test_good_test_arm_loads():
    arm = chaindyn.Arm.from_urdf_string(arm_urdf(), "tool")
    assert arm.dof == 2 and list(arm.joint_names) == ["joint1", "joint2"]
    assert np.all(np.isfinite(arm.forward_dynamics([0.1, 0.2], [0, 0], [0, 0])))


# --- model errors --------------------------------------------------------------------

def _model_error(match, *args, **kwargs):
    with pytest.raises(chaindyn.ModelError, match=match) as info:
        chaindyn.Arm.from_urdf_string(*args, **kwargs)
    assert isinstance(info.value, ValueError)
    return info.value


def test_unknown_tip_link():
    _model_error("no_such_link", arm_urdf(), "no_such_link")


def test_unknown_base_link():
    _model_error("no_such_base", arm_urdf(), "tool", base_link="no_such_base")


def test_unknown_locked_joint():
    _model_error("no_such_joint", arm_urdf(), "tool", locked={"no_such_joint": 0.1})


def test_tip_not_below_base():
    _model_error("link1|link2", arm_urdf(), "link1", base_link="link2")


def test_tip_in_another_branch():
    extra = """  <link name="side"/>
  <joint name="side_joint" type="fixed"><parent link="link1"/><child link="side"/></joint>
"""
    _model_error("side|tool", arm_urdf(extra=extra), "side", base_link="link2")


def test_unlocked_panda_fingers():
    with pytest.raises(chaindyn.ModelError, match="panda_finger_joint[12]"):
        chaindyn.Arm.from_urdf(str(robots.urdf_path(robots.PANDA)), "panda_hand")
    with pytest.raises(chaindyn.ModelError, match="panda_finger_joint2"):
        chaindyn.Arm.from_urdf(str(robots.urdf_path(robots.PANDA)), "panda_hand",
                               locked={"panda_finger_joint1": 0.01})


def test_unlocked_joint_below_chain():
    extra = """  <link name="flap">""" + GOOD_INERTIAL + """</link>
  <joint name="flap_joint" type="revolute">
    <parent link="link2"/><child link="flap"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
"""
    _model_error("flap_joint", arm_urdf(extra=extra), "tool")
    arm = chaindyn.Arm.from_urdf_string(arm_urdf(extra=extra), "tool", locked={"flap_joint": 0.3})
    assert arm.dof == 2


def test_negative_mass():
    _model_error("link2", arm_urdf(link2=inertial(-1.0, 0.1, 0.1, 0.1)), "tool")


def test_inertia_not_psd():
    # eigenvalues 0.3, 0.1, -0.1
    _model_error("link1", arm_urdf(link1=inertial(1.0, 0.1, 0.1, 0.1, ixy=0.2)), "tool")


def test_inertia_triangle_inequality():
    _model_error("tool", arm_urdf(tool=inertial(1.0, 0.1, 0.1, 0.5)), "tool")


@pytest.mark.parametrize("jtype", ["floating", "planar"])
def test_floating_or_planar_joint_in_chain(jtype):
    _model_error("joint2", arm_urdf(joint2_type=jtype), "tool")


def test_nonexistent_file(tmp_path):
    path = tmp_path / "does_not_exist.urdf"
    with pytest.raises(chaindyn.ModelError, match="does_not_exist.urdf"):
        chaindyn.Arm.from_urdf(str(path), "tool")


def test_malformed_xml():
    with pytest.raises(chaindyn.ModelError):
        chaindyn.Arm.from_urdf_string("<robot name='x'><link name='a'></robot", "a")


def test_not_urdf():
    with pytest.raises(chaindyn.ModelError):
        chaindyn.Arm.from_urdf_string("this is not xml at all", "tool")


def _singular_error(xml):
    """A massless chain: ModelError on load or DynamicsError from the solves."""
    try:
        arm = chaindyn.Arm.from_urdf_string(xml, "tool")
    except chaindyn.ModelError as e:
        return e
    q = np.array([0.1, 0.2])
    M = arm.mass_matrix(q)  # computing M itself is fine
    assert M.shape == (2, 2)
    with pytest.raises(chaindyn.DynamicsError) as info:
        arm.forward_dynamics(q, [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(chaindyn.DynamicsError):
        arm.op_space(q, [0.0, 0.0])
    return info.value


def test_massless_chain():
    err = _singular_error(arm_urdf(link1=None, link2=None, tool=None))
    assert str(err)


def test_massless_distal_joint():
    # joint2 moves nothing with mass: the mass matrix is singular.
    err = _singular_error(arm_urdf(link2=None, tool=None))
    assert str(err)


# --- Python argument checks -----------------------------------------------------------

METHODS = {
    "fk": ["q"],
    "jacobian": ["q"],
    "jdot_qdot": ["q", "qd"],
    "jdot_qdot_spatial": ["q", "qd"],
    "rnea": ["q", "qd", "qdd"],
    "mass_matrix": ["q"],
    "nonlinear_effects": ["q", "qd"],
    "gravity_torques": ["q"],
    "forward_dynamics": ["q", "qd", "tau"],
    "op_space": ["q", "qd"],
    "kinetic_energy": ["q", "qd"],
    "potential_energy": ["q"],
    "link_poses": ["q"],
}
CALLS = [(m, i) for m, args in METHODS.items() for i in range(len(args))]


def _args(method, n=7):
    return [np.full(n, 0.1) for _ in METHODS[method]]


@pytest.mark.parametrize("method,i", CALLS)
@pytest.mark.parametrize("bad_len", [6, 8, 0])
def test_wrong_length(method, i, bad_len):
    args = _args(method)
    args[i] = np.zeros(bad_len)
    name = METHODS[method][i]
    with pytest.raises(ValueError, match=rf"^{name}: expected length 7, got {bad_len}$"):
        getattr(panda(), method)(*args)


@pytest.mark.parametrize("method,i", CALLS)
def test_wrong_ndim(method, i):
    args = _args(method)
    args[i] = np.zeros((7, 1))
    name = METHODS[method][i]
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        getattr(panda(), method)(*args)


@pytest.mark.parametrize("method,i", CALLS)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite(method, i, bad):
    args = _args(method)
    args[i][3] = bad
    name = METHODS[method][i]
    with pytest.raises(ValueError, match=rf"^{name} contains a non-finite value"):
        getattr(panda(), method)(*args)


def test_not_a_number_array():
    with pytest.raises((TypeError, ValueError)):
        panda().fk(["a"] * 7)
    with pytest.raises((TypeError, ValueError)):
        panda().fk(None)


def test_link_pose_unknown_link():
    with pytest.raises(ValueError, match="no_such_link"):
        panda().link_pose(np.zeros(7), "no_such_link")
    with pytest.raises(ValueError, match="^q: expected length 7, got 3$"):
        panda().link_pose(np.zeros(3), "panda_hand")


def _reflect():
    T = np.eye(4)
    T[0, 0] = -1.0
    return T


def _scaled():
    T = np.eye(4)
    T[:3, :3] *= 1.001
    return T


def _sheared():
    T = np.eye(4)
    T[0, 1] = 1e-6
    return T


def _last_row():
    T = np.eye(4)
    T[3, 0] = 0.1
    return T


def _last_row_scale():
    T = np.eye(4)
    T[3, 3] = 2.0
    return T


def _nan():
    T = np.eye(4)
    T[1, 3] = math.nan
    return T


BAD_POSES = {
    "reflection": _reflect(),
    "scaled": _scaled(),
    "sheared": _sheared(),
    "last_row": _last_row(),
    "last_row_scale": _last_row_scale(),
    "nan": _nan(),
    "shape_3x3": np.eye(3),
    "shape_16": np.eye(4).ravel(),
    "shape_4x3": np.eye(4)[:, :3],
}


@pytest.mark.parametrize("which", ["base_pose", "tool_pose"])
@pytest.mark.parametrize("bad", list(BAD_POSES))
def test_bad_pose(which, bad):
    with pytest.raises(ValueError, match=rf"^{which}\b") as info:
        chaindyn.Arm.from_urdf_string(arm_urdf(), "tool", **{which: BAD_POSES[bad]})
    assert not isinstance(info.value, chaindyn.ModelError) or which in str(info.value)


def test_nearly_rigid_pose_accepted():
    T = np.eye(4)
    c, s = math.cos(0.3), math.sin(0.3)
    T[:2, :2] = [[c, -s], [s, c]]
    T[0, 0] += 1e-13
    chaindyn.Arm.from_urdf_string(arm_urdf(), "tool", base_pose=T)


@pytest.mark.parametrize("g", [(0.0, -9.81), (0, 0, 0, 1), (0.0, math.nan, -9.81), [[0, 0, -9.81]]])
def test_bad_gravity(g):
    with pytest.raises(ValueError, match=r"^gravity\b"):
        chaindyn.Arm.from_urdf_string(arm_urdf(), "tool", gravity=g)


@pytest.mark.parametrize("v", [math.nan, math.inf])
def test_non_finite_locked_value(v):
    extra = """  <link name="flap"/>
  <joint name="flap_joint" type="revolute">
    <parent link="link2"/><child link="flap"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
"""
    with pytest.raises(ValueError, match="flap_joint"):
        chaindyn.Arm.from_urdf_string(arm_urdf(extra=extra), "tool", locked={"flap_joint": v})


def test_locked_must_be_a_mapping():
    with pytest.raises(TypeError):
        chaindyn.Arm.from_urdf_string(arm_urdf(), "tool", locked=[("joint1", 0.1)])


@pytest.mark.parametrize("value", [1e200, -1e300, 1e-320])
def test_extreme_values_never_panic(value):
    """Finite but absurd inputs give a result (possibly inf/nan) or a chaindyn error, never
    a panic."""
    arm = panda()
    for method, names in METHODS.items():
        args = [np.full(7, value) for _ in names]
        try:
            getattr(arm, method)(*args)
        except chaindyn.ChaindynError:
            pass


@pytest.mark.parametrize("bad", ["nan", "inf"])
def test_non_finite_inertial(bad):
    _model_error("link2", arm_urdf(link2=inertial(bad, 0.1, 0.1, 0.1)), "tool")
    _model_error("link1", arm_urdf(link1=inertial(1.0, 0.1, bad, 0.1)), "tool")
