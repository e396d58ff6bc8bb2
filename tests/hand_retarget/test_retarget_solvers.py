"""Solvers: the joint map by name, couplings; vector mode round trip, warm start, scipy/LM agreement."""

from __future__ import annotations

import numpy as np
import pytest

from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.skeleton import JOINT_INDEX, N_JOINTS
from hand_retarget.config import config_dirs, config_from_dict, load_config
from hand_retarget.errors import SolverError
from hand_retarget.solvers import JointMapSolver, VectorSolver, make_solver
from hand_sim.motions import motion_b

CONFIG = config_dirs()[0]
PROFILE = builtin_profile("user1")


def test_joint_map_sums_scaled_joints_and_couplings() -> None:
    d = {"name": "t", "urdf": "five_finger.urdf", "mode": "joint_map",
         "joint_map": {"index_mcp_flex": {"human": {"index_mcp_flex": 0.5, "index_cmc_flex": 2.0}, "offset": 0.1},
                       "index_pip": {"human": {"index_pip": 1.0}}},
         "couplings": {"middle_pip": {"joint": "index_pip", "multiplier": 0.5, "offset": 0.2}},
         "safety": {"safe_pose": {"ring_pip": 0.3}}}
    cfg = config_from_dict(d, CONFIG)
    s = JointMapSolver(cfg)
    assert s.required_human == ("index_cmc_flex", "index_mcp_flex", "index_pip")
    q = np.zeros(N_JOINTS)
    q[JOINT_INDEX["index_mcp_flex"]], q[JOINT_INDEX["index_cmc_flex"]] = 0.4, 0.05
    q[JOINT_INDEX["index_pip"]] = 1.0
    out = dict(zip(cfg.joints, s.solve(q)))
    assert out["index_mcp_flex"] == pytest.approx(0.5 * 0.4 + 2.0 * 0.05 + 0.1)
    assert out["index_pip"] == pytest.approx(1.0)
    assert out["middle_pip"] == pytest.approx(0.5 * 1.0 + 0.2)
    assert out["ring_pip"] == pytest.approx(0.3)             # unmapped: safe pose
    q[JOINT_INDEX["index_pip"]] = 50.0
    out = dict(zip(cfg.joints, s.solve(q)))
    assert out["index_pip"] == pytest.approx(cfg.upper[cfg.joints.index("index_pip")])


@pytest.mark.parametrize("hand", ["allegro_like", "five_finger"])
def test_round_trip_recovers_robot_vectors_within_1mm(hand: str) -> None:
    """A robot pose's own vectors, fed as targets, are matched within 1 mm (warm start near, and after frames)."""
    cfg = load_config(hand)
    vs = VectorSolver(cfg, PROFILE)
    rng = np.random.default_rng(7)
    span = cfg.upper - cfg.lower
    worst = 0.0
    for _ in range(25):
        q_true = rng.uniform(cfg.lower + 0.05 * span, cfg.upper - 0.05 * span)
        tgt = vs.robot_vectors(q_true)[0]
        vs.last = np.clip(q_true + rng.normal(0.0, 0.15, q_true.shape), cfg.lower, cfg.upper)
        for _ in range(3):                       # the same target for three frames, as from a still hand
            q = vs.solve_vectors(tgt)
        worst = max(worst, float(vs.vector_errors(q, tgt[None]).max()))
    assert worst < 1e-3, f"worst vector error {worst * 1e3:.3f} mm"


def test_round_trip_without_smoothness_single_solve() -> None:
    cfg = load_config("five_finger")
    vs = VectorSolver(cfg, PROFILE, smoothness=0.0, max_nfev=100)
    rng = np.random.default_rng(1)
    for _ in range(10):
        q_true = rng.uniform(cfg.lower, cfg.upper)
        tgt = vs.robot_vectors(q_true)[0]
        q = vs.solve_vectors(tgt, q_start=np.clip(q_true + rng.normal(0, 0.2, q_true.shape), cfg.lower, cfg.upper))
        assert vs.vector_errors(q, tgt[None]).max() < 1e-3
        assert np.all(q >= cfg.lower) and np.all(q <= cfg.upper)


def test_vector_mode_follows_a_motion_and_backends_agree() -> None:
    cfg = load_config("five_finger")
    m = motion_b(fps=15.0, duration=2.0)
    lm = VectorSolver(cfg, PROFILE, backend="lm")
    sp = VectorSolver(cfg, PROFILE, backend="scipy")
    err_lm, err_sp, flex = [], [], []
    i_flex = cfg.joints.index("index_mcp_flex")
    for q in m.q:
        a, b = lm.solve(q), sp.solve(q)
        flex.append(a[i_flex])
        tgt = lm.human_targets(q)
        err_lm.append(lm.vector_errors(a, tgt).mean())
        err_sp.append(sp.vector_errors(b, tgt).mean())
        assert np.all(a >= cfg.lower) and np.all(a <= cfg.upper)
    assert np.mean(err_lm) < 0.006                        # mean vector error below 6 mm on this motion
    assert abs(np.mean(err_lm) - np.mean(err_sp)) < 0.5e-3
    # motion B closes the index and reopens it: the robot index MCP flexes and comes back
    assert max(flex) > 0.5 and flex[-1] < 0.2


def test_warm_start_needs_fewer_evaluations() -> None:
    cfg = load_config("allegro_like")
    m = motion_b(fps=30.0, duration=2.0)
    warm = VectorSolver(cfg, PROFILE)
    cold = VectorSolver(cfg, PROFILE)
    n_warm, n_cold = [], []
    for q in m.q[5:]:
        warm.solve(q)
        n_warm.append(warm.last_nfev)
        cold.reset()
        cold.solve(q)
        n_cold.append(cold.last_nfev)
    assert np.mean(n_warm) < np.mean(n_cold)


def test_solver_input_errors() -> None:
    cfg = load_config("five_finger")
    with pytest.raises(SolverError, match="needs a human profile"):
        make_solver(cfg, None, "vector")
    with pytest.raises(SolverError, match="unknown mode"):
        make_solver(cfg, PROFILE, "dexpilot")
    vs = VectorSolver(cfg, PROFILE)
    with pytest.raises(SolverError, match="shape"):
        vs.solve(np.zeros(16))
    with pytest.raises(SolverError, match="finite"):
        vs.solve_vectors(np.full((len(cfg.pairs), 3), np.nan))
    with pytest.raises(SolverError, match="backend"):
        VectorSolver(cfg, PROFILE, backend="ipopt")
