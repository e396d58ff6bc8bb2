"""MJCF loading: the real Shadow and ADROIT hands (joints, ranges, tendon couplings, FK against MuJoCo's own
``mj_kinematics``), the MJCF features one by one against hand-computed frames, and clear errors for bad inputs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hand_retarget.errors import LocatorError, MjcfError, MjcfIncludeError
from hand_retarget.mjcf import load_mjcf, parse_mjcf
from hand_retarget.models import load_model, resolve_model_path
from hand_retarget.urdf import KinematicTree

SHADOW = "package://gymnasium_robotics/envs/assets/hand/reach.xml"
ADROIT = "package://gymnasium_robotics/envs/assets/adroit_hand/adroit_hammer.xml"
FINGERS = ("FF", "MF", "RF", "LF")


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


@pytest.mark.parametrize("locator, root, prefix, ff_abd", [(SHADOW, "robot0:palm", "robot0:", 0.349),
                                                           (ADROIT, "palm", "", 0.436)])
def test_real_hand_joints_ranges_and_tendon_couplings(locator: str, root: str, prefix: str, ff_abd: float) -> None:
    _, m = load_model(locator, ".", root)
    assert m.root == root
    assert len(m.actuated) == 18                           # 4 x 3 finger + little metacarpal + 5 thumb
    assert f"{prefix}WRJ0" not in m.joints and f"{prefix}WRJ1" not in m.joints   # above the palm
    assert set(m.mimic_joints) == {f"{prefix}{f}J0" for f in FINGERS}
    for f in FINGERS:
        j0 = m.joint(f"{prefix}{f}J0")
        assert j0.mimic is not None and j0.mimic.joint == f"{prefix}{f}J1"
        assert j0.mimic.multiplier == pytest.approx(0.00805 / 0.00705) and j0.mimic.offset == pytest.approx(0.0)
        # the leader is narrowed so that the follower stays within its own range [0, 1.571]
        lead = m.joint(f"{prefix}{f}J1")
        assert lead.upper * j0.mimic.multiplier == pytest.approx(1.571)
    lo, hi = m.limits([f"{prefix}FFJ3", f"{prefix}THJ0"])
    np.testing.assert_allclose(lo, [-ff_abd, -1.571])
    np.testing.assert_allclose(hi, [ff_abd, 0.0])
    assert all(m.joints[n].velocity is None for n in m.actuated)    # MJCF has no velocity limits
    assert f"{prefix}S_fftip" in m.links and f"{prefix}S_thtip" in m.links


@pytest.mark.parametrize("locator, root", [(SHADOW, "robot0:palm"), (ADROIT, "palm")])
def test_real_hand_fk_matches_mujoco(locator: str, root: str) -> None:
    mujoco = pytest.importorskip("mujoco")
    path, m = load_model(locator, ".", root)
    tree = KinematicTree(m)
    mm = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(mm)
    sites = [n for n in m.links if n in {mm.site(i).name for i in range(mm.nsite)}]
    assert len(sites) >= 5
    rng = np.random.default_rng(3)
    for q in rng.uniform(tree.lower, tree.upper, size=(5, len(tree.actuated))):
        full = tree.full_joints(q[None])[0]
        d.qpos[:] = mm.qpos0
        for name, v in zip(tree.joint_names, full):
            if m.joints[name].moving:
                d.qpos[mm.jnt_qposadr[mm.joint(name).id]] = v
        mujoco.mj_kinematics(mm, d)
        r0, p0 = d.body(root).xmat.reshape(3, 3), d.body(root).xpos
        rot, pos = tree.fk(q)
        for s in sites:
            i = tree.link_index[s]
            np.testing.assert_allclose(pos[0, i], r0.T @ (d.site(s).xpos - p0), atol=1e-9)
            np.testing.assert_allclose(rot[0, i], r0.T @ d.site(s).xmat.reshape(3, 3), atol=1e-9)
        for name in m.links:
            if name in {mm.body(i).name for i in range(mm.nbody)}:
                i = tree.link_index[name]
                np.testing.assert_allclose(pos[0, i], r0.T @ (d.body(name).xpos - p0), atol=1e-9)


SMALL = """<mujoco model="small">
  <compiler angle="degree" eulerseq="zyx"/>
  <default>
    <joint axis="0 1 0" range="-90 90"/>
    <default class="wide"><joint range="-180 180"/></default>
  </default>
  <worldbody>
    <body name="base" pos="0 0 0.1" euler="90 0 0">
      <body name="l1" pos="0.1 0 0" childclass="wide">
        <joint name="j1" type="hinge" pos="0.02 0 0"/>
        <joint name="j2" type="slide" axis="1 0 0" range="0 0.05" class="main"/>
        <body name="l2" pos="0.05 0 0">
          <joint name="j3" axis="0 0 1" limited="false"/>
          <site name="tip" pos="0.03 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <equality><joint joint1="j3" joint2="j1" polycoef="0.1 0.5 0 0 0"/></equality>
</mujoco>
"""


def test_mjcf_features_against_hand_computed_frames() -> None:
    m = parse_mjcf(SMALL, "small.xml")
    assert m.root == "world" and m.actuated == ("j1", "j2") and m.mimic_joints == ("j3",)
    lo, hi = m.limits(["j1", "j2", "j3"])
    np.testing.assert_allclose(lo, [-math.pi, 0.0, -math.pi])   # class wide (childclass), main (class=), unlimited
    np.testing.assert_allclose(hi, [math.pi, 0.05, math.pi])
    assert m.joint("j3").type == "continuous" and m.joint("j1").type == "revolute"
    q1, q2 = 0.7, 0.03
    tree = KinematicTree(m)
    rot, pos = tree.fk([q1, q2])
    # eulerseq zyx, intrinsic: R = Rz(90) Ry(0) Rx(0)
    r_base, p_base = _rz(math.pi / 2), np.array([0, 0, 0.1])
    anchor = np.array([0.02, 0, 0])
    # body l1 at pos (0.1,0,0); j1 rotates about y through its anchor; then j2 slides along x
    r1 = r_base @ _ry(q1)
    p1 = p_base + r_base @ (np.array([0.1, 0, 0]) + anchor) - r1 @ anchor + r1 @ np.array([q2, 0, 0])
    q3 = 0.1 + 0.5 * q1
    r2 = r1 @ _rz(q3)
    p2 = p1 + r1 @ np.array([0.05, 0, 0])
    tip = p2 + r2 @ np.array([0.03, 0, 0])
    np.testing.assert_allclose(pos[0, tree.link_index["l1"]], p1, atol=1e-12)
    np.testing.assert_allclose(rot[0, tree.link_index["l2"]], r2, atol=1e-12)
    np.testing.assert_allclose(pos[0, tree.link_index["tip"]], tip, atol=1e-12)
    mujoco = pytest.importorskip("mujoco")
    mm = mujoco.MjModel.from_xml_string(SMALL.replace("<compiler ", '<compiler inertiafromgeom="false" ').replace(
        "<default>", "<default><geom size='0.01'/>").replace('<site name="tip"', '<geom size="0.01"/><site name="tip"')
        .replace('<joint name="j1"', '<inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/><joint name="j1"')
        .replace('<joint name="j3"', '<inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/><joint name="j3"'))
    d = mujoco.MjData(mm)
    d.qpos[:] = [q1, q2, q3]
    mujoco.mj_kinematics(mm, d)
    np.testing.assert_allclose(d.site("tip").xpos, tip, atol=1e-12)
    np.testing.assert_allclose(d.body("l2").xmat.reshape(3, 3), r2, atol=1e-12)
    # rooted at l1, j1 (in body l1) lies above the root, so the coupling of j3 to it cannot be kept
    with pytest.raises(MjcfError, match="joint2 is not a joint of the model"):
        parse_mjcf(SMALL, "small.xml", root="l1")


def test_mjcf_radian_quat_and_root_body() -> None:
    text = """<mujoco><compiler angle="radian"/><worldbody>
      <body name="arm"><joint name="shoulder" range="-1 1"/>
        <body name="palm" pos="0 0 0.2" quat="0.7071068 0 0 0.7071068">
          <body name="f" pos="0.05 0 0"><joint name="flex" axis="0 1 0" range="0 1.5"/>
            <site name="ftip" pos="0.04 0 0"/></body></body></body></worldbody></mujoco>"""
    m = parse_mjcf(text, "arm.xml", root="palm")
    assert m.root == "palm" and m.actuated == ("flex",)
    np.testing.assert_allclose(m.limits()[1], [1.5])
    tree = KinematicTree(m)
    _, pos = tree.fk([0.5])
    np.testing.assert_allclose(pos[0, tree.link_index["ftip"]],
                               np.array([0.05, 0, 0]) + _ry(0.5) @ np.array([0.04, 0, 0]), atol=1e-12)


def test_includes_resolve_relative_to_the_main_file(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "finger.xml").write_text(
        "<mujocoinclude><body name='f' pos='0.1 0 0'><joint name='j' range='0 1'/>"
        "<site name='tip' pos='0.02 0 0'/></body></mujocoinclude>")
    (tmp_path / "defaults.xml").write_text("<mujoco><compiler angle='radian'/></mujoco>")
    main = tmp_path / "hand.xml"
    main.write_text("<mujoco><include file='defaults.xml'/><worldbody><body name='palm'>"
                    "<include file='sub/finger.xml'/></body></worldbody></mujoco>")
    m = load_mjcf(main, root="palm")
    assert m.actuated == ("j",) and "tip" in m.links
    np.testing.assert_allclose(m.limits()[1], [1.0])                 # radian, from the included compiler


def _write(tmp_path: Path, body: str, extra: str = "") -> Path:
    p = tmp_path / "bad.xml"
    p.write_text(f"<mujoco><compiler angle='radian'/>{extra}<worldbody><body name='b'>{body}"
                 "</body></worldbody></mujoco>")
    return p


@pytest.mark.parametrize("body, extra, error, match", [
    ("<include file='missing.xml'/>", "", MjcfIncludeError, "missing.xml.*does not exist"),
    ("<joint name='j' type='screw'/>", "", MjcfError, "joint 'j'.*type 'screw'"),
    ("<joint name='j' range='1 0'/>", "", MjcfError, "joint 'j'.*range lower 1 must be < upper 0"),
    ("<joint name='j' range='0'/>", "", MjcfError, "joint 'j'.*range.*2 finite numbers"),
    ("<joint name='j' limited='true'/>", "", MjcfError, "joint 'j'.*limited joint has no range"),
    ("<joint name='j' type='slide'/>", "", MjcfError, "joint 'j'.*unlimited slide"),
    ("<joint name='j' type='ball'/>", "", MjcfError, "joint 'j'.*ball joints"),
    ("<body name='c'><freejoint name='j'/></body>", "", MjcfError, "free joints.*model_root: c"),
    ("<joint name='j' class='nope' range='0 1'/>", "", MjcfError, "unknown default class 'nope'"),
    ("<joint name='j' range='0 1' ref='0.2'/>", "", MjcfError, "non-zero ref"),
    ("<joint name='j' range='0 1'/><body name='c'><joint name='k' range='0 1'/></body>",
     "<equality><joint joint1='k' joint2='j' polycoef='0 1 0.5 0 0'/></equality>", MjcfError, "nonlinear polycoef"),
    ("<joint name='j' range='0 1'/>", "<equality><joint joint1='j'/></equality>", MjcfError, "locking a joint"),
    ("<site name='b'/>", "", MjcfError, "site 'b' has the name of another body"),
    ("<body name='c' quat='0 0 0 0'/>", "", MjcfError, "quat must be non-zero"),
    ("<body name='c' pos='1 2'/>", "", MjcfError, "body 'c' pos"),
    ("", "", MjcfError, "no hinge or slide joints"),
])
def test_bad_mjcf_gives_a_clear_error(tmp_path: Path, body: str, extra: str, error: type, match: str) -> None:
    p = _write(tmp_path, body, extra)
    with pytest.raises(error, match=match):
        load_mjcf(p)


def test_unsafe_or_malformed_mjcf(tmp_path: Path) -> None:
    with pytest.raises(MjcfError, match="DTD"):
        parse_mjcf('<!DOCTYPE x [<!ENTITY a "b">]><mujoco/>')
    with pytest.raises(MjcfError, match="malformed"):
        parse_mjcf("<mujoco><worldbody>")
    with pytest.raises(MjcfError, match="expected <mujoco>"):
        parse_mjcf("<robot/>")
    with pytest.raises(MjcfError, match="does not exist"):
        load_mjcf(tmp_path / "nothing.xml")
    loop = tmp_path / "loop.xml"
    loop.write_text("<mujoco><include file='loop.xml'/></mujoco>")
    with pytest.raises(MjcfIncludeError, match="includes itself"):
        load_mjcf(loop)
    with pytest.raises(MjcfError, match="no body 'nope'"):
        parse_mjcf(SMALL, "small.xml", root="nope")


def test_package_locator(tmp_path: Path) -> None:
    p = resolve_model_path(SHADOW)
    assert p.is_file() and p.name == "reach.xml"
    (tmp_path / "hand.xml").write_text("<mujoco/>")
    assert resolve_model_path("hand.xml", tmp_path) == tmp_path / "hand.xml"
    with pytest.raises(LocatorError, match="not installed"):
        resolve_model_path("package://no_such_package_xyz/robot.urdf")
    with pytest.raises(LocatorError, match="no file"):
        resolve_model_path("package://gymnasium_robotics/envs/assets/hand/none.xml")
    with pytest.raises(LocatorError, match="leaves package"):
        resolve_model_path("package://gymnasium_robotics/../../../etc/passwd")
    with pytest.raises(LocatorError, match="does not exist"):
        resolve_model_path("missing.urdf", tmp_path)
