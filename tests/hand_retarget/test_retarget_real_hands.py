"""Real robot hands from the pinned description packages: every shipped config loads and retargets a human motion
within its joint limits (commanded and coupled joints) and rate bound; the vector solver starts mid-range."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.skeleton import JOINT_NAMES
from hand_retarget.config import RobotHandConfig, builtin_names, config_from_dict, load_config
from hand_retarget.retarget import Retargeter
from hand_retarget.solvers import VectorSolver
from hand_retarget.urdf import KinematicTree, parse_urdf
from hand_sim.motions import motion_c, random_motion

PROFILE = builtin_profile("user1")
REAL_HANDS = ("shadow_hand", "adroit_hand", "f5d6_right", "f5d6_left", "allegro_hand", "leap_hand", "ability_hand",
              "inspire_hand", "schunk_svh_hand", "fourier_hand", "fourier_hand_6dof", "allegro_hand_left",
              "fourier_hand_left")
#: mean fingertip-vector error bound (m) per hand on motion C; the F5D6, Ability, Inspire and Fourier 6-DoF hands have
#: one flexion per finger (the Schunk SVH one or two), so a human fingertip is mostly off its reachable curve; the
#: three-fingered Allegro and LEAP spread their fingers wider than a human hand
MAX_ERR = {"shadow_hand": 0.008, "adroit_hand": 0.008, "f5d6_right": 0.03, "f5d6_left": 0.03, "allegro_hand": 0.022,
           "leap_hand": 0.013, "ability_hand": 0.016, "inspire_hand": 0.025, "schunk_svh_hand": 0.027,
           "fourier_hand": 0.014, "fourier_hand_6dof": 0.02, "allegro_hand_left": 0.022, "fourier_hand_left": 0.014}


def test_real_hands_are_builtin() -> None:
    assert set(REAL_HANDS) <= set(builtin_names())


@pytest.mark.parametrize("hand", REAL_HANDS)
def test_real_hand_retargets_a_motion_within_limits(hand: str) -> None:
    cfg = load_config(hand)
    assert np.all(np.isfinite(cfg.v_max)) and np.all(cfg.v_max > 0)
    t = [0.0]
    rt = Retargeter(cfg, lambda: t[0], "vector", PROFILE)
    assert isinstance(rt.solver, VectorSolver)
    tree = KinematicTree(cfg.model)
    moving = [i for i, n in enumerate(tree.joint_names) if cfg.model.joints[n].moving]
    full_lo = np.array([cfg.model.joints[tree.joint_names[i]].lower for i in moving])
    full_hi = np.array([cfg.model.joints[tree.joint_names[i]].upper for i in moving])
    errs, prev = [], None
    motions = (motion_c(fps=30.0, duration=2.0), random_motion(seed=4, fps=30.0, duration=2.0))
    for m in motions:
        for k in range(len(m.t)):
            t[0] += 1.0 / 30.0
            cmd = rt.process(JOINT_NAMES, m.q[k], t[0])
            assert cmd is not None
            assert np.all(cmd >= cfg.lower) and np.all(cmd <= cfg.upper)
            full = tree.full_joints(cmd[None])[0][moving]
            assert np.all(full >= full_lo - 1e-9) and np.all(full <= full_hi + 1e-9)   # followers too
            if prev is not None:
                assert np.all(np.abs(cmd - prev) <= cfg.v_max / 30.0 + 1e-9)
            prev = cmd
            if m.name == "motion_c":
                tgt = rt.solver.human_targets(m.q[k])
                errs.append(float(rt.solver.vector_errors(rt.last_target, tgt).mean()))
    assert rt.filter.counts["valid"] == sum(len(m.t) for m in motions)
    assert np.mean(errs) < MAX_ERR[hand]


def test_left_hand_mirrors_the_right() -> None:
    right, left = load_config("f5d6_right"), load_config("f5d6_left")
    assert left.human_mirror and not right.human_mirror
    m = motion_c(fps=30.0, duration=1.0)
    sr, sl = VectorSolver(right, PROFILE), VectorSolver(left, PROFILE)
    for q in m.q[::5]:
        # the two hands are mirror images, so they take the same joint values for the same human pose
        np.testing.assert_allclose(sr.solve(q), sl.solve(q), atol=0.02)


FINGER = """<robot name="finger"><link name="base"/><link name="p"/><link name="tip"/>
  <joint name="mcp" type="revolute"><parent link="base"/><child link="p"/><axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="1.6" velocity="0"/></joint>
  <joint name="pip" type="revolute"><parent link="p"/><child link="tip"/><origin xyz="0.05 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="1.6" velocity="0"/></joint>
  <link name="end"/><joint name="e" type="fixed"><parent link="tip"/><child link="end"/><origin xyz="0.05 0 0"/>
  </joint></robot>"""


def _finger_config(tmp_path: Path, start: str | dict) -> RobotHandConfig:
    (tmp_path / "finger.urdf").write_text(FINGER)
    d = {"name": "finger", "model": "finger.urdf", "mode": "vector",
         "vector": {"start": start, "smoothness": 0.0, "max_nfev": 100,
                    "pairs": [{"origin": "base", "task": "end", "human": ["wrist", "index_tip"]}]},
         "safety": {"v_max_default": 3.0}}
    return config_from_dict(d, tmp_path)


def test_velocity_zero_means_not_given_and_v_max_default_applies(tmp_path: Path) -> None:
    m = parse_urdf(FINGER)
    assert m.joint("mcp").velocity is None and np.all(np.isnan(m.velocity_limits()))
    cfg = _finger_config(tmp_path, "mid")
    np.testing.assert_allclose(cfg.v_max, [3.0, 3.0])


def test_mid_range_start_leaves_the_straight_finger_basin(tmp_path: Path) -> None:
    """A LEAP-like trap: a straight finger (PIP at its lower limit) and a target on the finger's own line.  At the
    straight pose the gradient of the radial error is zero (the finger is singular there), so the solver cannot move;
    from mid-range it bends the finger and reaches the target."""
    target = np.array([[0.08, 0.0, 0.0]])                  # 8 cm out along the straight finger (length 10 cm)
    straight = VectorSolver(_finger_config(tmp_path, {"mcp": 0.0, "pip": 0.0}), PROFILE)
    mid = VectorSolver(_finger_config(tmp_path, "mid"), PROFILE)
    np.testing.assert_allclose(mid.q_init, [0.4, 0.8], atol=1e-6)
    q_s = straight.solve_vectors(target)
    q_m = mid.solve_vectors(target)
    assert straight.vector_errors(q_s, target[None])[0, 0] > 0.019     # still straight: 10 cm against 8 cm
    assert mid.vector_errors(q_m, target[None])[0, 0] < 1e-3
    # warm start: the next solve starts from the last solution, and reset() goes back to the start pose
    assert mid.last is not None and np.allclose(mid.last, q_m)
    mid.reset()
    assert mid.last is None
