"""URDF loading is total: every input that used to loop, crash the interpreter or be accepted
as nonsense gives a chaindyn.ModelError naming the element and the cause. The reproducers
that used to kill the process (deep nesting, a 100,000-link branch, cycles) run in a child
interpreter, so that a regression fails the test instead of ending pytest."""

import os
import subprocess
import sys
import textwrap

import pytest

import chaindyn

GOOD = ('<inertial><mass value="1"/><origin xyz="0 0 0.1"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>')


def link(name, inertial=GOOD):
    return f'<link name="{name}">{inertial}</link>\n'


def joint(name, kind, parent, child, origin='xyz="0 0 0.2" rpy="0 0 0"', extra=""):
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin {origin}/><axis xyz="0 1 0"/>'
            f'<limit lower="-2" upper="2" effort="10" velocity="2"/>{extra}</joint>\n')


def arm(extra="", l1=GOOD, head='<robot name="t">', j1_extra="", tool_origin='xyz="0 0 0.2"'):
    """base — j1 — l1 — tool (fixed), plus `extra` inside the robot."""
    return (head + link("base", "") + link("l1", l1) + link("tool", "")
            + joint("j1", "revolute", "base", "l1", extra=j1_extra)
            + joint("tool_joint", "fixed", "l1", "tool", origin=tool_origin)
            + extra + "</robot>")


def model_error(xml, tip="tool", **kw):
    with pytest.raises(chaindyn.ModelError) as info:
        chaindyn.Arm.from_urdf_string(xml, tip, **kw)
    return str(info.value)


def in_child(code, timeout=120):
    """Run `code` in a fresh interpreter; return (exit code, stdout + stderr)."""
    r = subprocess.run([sys.executable, "-"], input=textwrap.dedent(code), capture_output=True,
                       text=True, timeout=timeout, env={**os.environ, "PYTHONFAULTHANDLER": "1"})
    return r.returncode, r.stdout + r.stderr


def test_the_reference_arm_loads():
    a = chaindyn.Arm.from_urdf_string(arm(), "tool")
    assert a.dof == 1


def test_cycle_on_the_path_is_an_error_not_a_runaway_loop():
    code = f"""
    import chaindyn
    xml = {arm(link("b") + joint("loop", "fixed", "b", "b"))!r}
    try:
        chaindyn.Arm.from_urdf_string(xml, "b")
    except chaindyn.ModelError as e:
        print("MODEL_ERROR", e)
    """
    rc, out = in_child(code, timeout=60)
    assert rc == 0, out
    assert "MODEL_ERROR link 'b' is its own ancestor: b → b" in out, out


def test_cycle_off_the_chain_and_deep_nesting_and_a_100k_branch_in_a_child():
    branch = "".join(
        f'<link name="s{k}"/><joint name="f{k}" type="fixed"><parent link="{"l1" if k == 0 else f"s{k - 1}"}"/>'
        f'<child link="s{k}"/></joint>\n' for k in range(100_000))
    cycle = link("x") + link("y") + joint("xy", "fixed", "x", "y") + joint("yx", "fixed", "y", "x")
    deep = '<robot name="r">' + "<a>" * 15000 + "</a>" * 15000 + "</robot>"
    code = f"""
    import chaindyn
    for label, xml, tip in [("cycle", {arm(cycle)!r}, "tool"), ("deep", {deep!r}, "tool")]:
        try:
            chaindyn.Arm.from_urdf_string(xml, tip)
            print(label, "LOADED")
        except chaindyn.ModelError as e:
            print(label, "MODEL_ERROR", e)
    a = chaindyn.Arm.from_urdf_string({arm(branch)!r}, "tool")
    print("branch", a.dof)
    """
    rc, out = in_child(code, timeout=300)
    assert rc == 0, out
    assert "cycle MODEL_ERROR link '" in out and "is its own ancestor" in out, out
    assert "deep MODEL_ERROR URDF elements nest deeper than" in out, out
    assert "branch 1" in out, out


@pytest.mark.parametrize("inertial, what", [
    ('<inertial><mass value="1e308"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>',
     "mass = 1e308 exceeds 1e12 in magnitude"),
    ('<inertial><mass value="1"/><inertia ixx="1e308" ixy="1e308" ixz="1e308" iyy="1e308" iyz="1e308" izz="1e308"/></inertial>',
     "inertia ixx = 1e308 exceeds 1e12 in magnitude"),
    ('<inertial><mass value="nan"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>',
     "mass = NaN is not finite"),
])
def test_absurd_inertials(inertial, what):
    msg = model_error(arm(l1=inertial))
    assert msg == f"link 'l1': {what}"


@pytest.mark.parametrize("dyn, what", [
    ('damping="nan"', "dynamics damping = NaN is not finite"),
    ('damping="-5"', "dynamics damping = -5.0 is negative"),
    ('friction="inf"', "dynamics friction = inf is not finite"),
])
def test_bad_dynamics(dyn, what):
    assert model_error(arm(j1_extra=f"<dynamics {dyn}/>")) == f"joint 'j1': {what}"


def test_duplicate_joint_names_and_two_root_elements():
    xml = arm().replace('name="tool_joint"', 'name="j1"')
    assert model_error(xml) == "joint 'j1' appears more than once"
    first = arm()
    msg = model_error(first + '\n<robot name="second"/>')
    assert "second root element <robot" in msg and f"line {first.count(chr(10)) + 2}," in msg, msg


@pytest.mark.parametrize("quat", ["nan 0 0 1", "0 0 0 0", "1e200 0 0 1", "0 0 inf 1"])
def test_a_bad_quaternion_is_not_the_identity(quat):
    xml = arm(head='<robot name="t" version="1.1">', tool_origin=f'xyz="0 0 0.2" quat_xyzw="{quat}"')
    msg = model_error(xml)
    assert msg.startswith("joint 'tool_joint': origin quat_xyzw"), msg
    chaindyn.Arm.from_urdf_string(arm(head='<robot name="t" version="1.1">',
                                      tool_origin='xyz="0 0 0.2" quat_xyzw="0 0 0 1"'), "tool")


@pytest.mark.parametrize("value", ["nan", "inf", "1e200"])
def test_a_bad_fixed_origin_is_not_a_massless_chain(value):
    msg = model_error(arm(tool_origin=f'xyz="0 {value} 0.2"'))
    assert msg.startswith("joint 'tool_joint': origin xyz[1] = "), msg
    assert "massless" not in msg


@pytest.mark.parametrize("pose", [
    [[1, 0, 0, float("nan")], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
    [[1, 0, 0, 1e200], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
])
def test_a_bad_base_pose_is_not_a_massless_chain(pose):
    import numpy as np
    with pytest.raises(ValueError) as info:
        chaindyn.Arm.from_urdf_string(arm(), "tool", base_pose=np.array(pose, dtype=float))
    assert "massless" not in str(info.value)
    assert "base_pose" in str(info.value)


def test_special_files_and_missing_files(tmp_path):
    for path, word in [("/dev/zero", "character device"), (str(tmp_path), "directory")]:
        with pytest.raises(chaindyn.ModelError, match=word):
            chaindyn.Arm.from_urdf(path, "tool")
    fifo = tmp_path / "pipe.urdf"
    os.mkfifo(fifo)
    with pytest.raises(chaindyn.ModelError, match="FIFO"):
        chaindyn.Arm.from_urdf(str(fifo), "tool")
    f = tmp_path / "arm.urdf"
    f.write_text(arm())
    assert chaindyn.Arm.from_urdf(str(f), "tool").dof == 1
