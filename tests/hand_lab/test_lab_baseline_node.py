"""The baseline tracker node: hand_ukf's tracker node with a baseline estimator, its own parameters declared from
BaselineConfig (``estimator``, ``model``, ``force.*``), the generic model without a profile source."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from hand_lab.baselines.config import BaselineConfig
from hand_lab.baselines.force import ForceTracker
from hand_lab.config import node_params
from hand_msgs_py.params import describe
from hand_msgs_py.skeleton import JOINT_INDEX, N_JOINTS, apply_dip_coupling
from hand_sim.primitives import voxelize
from hand_ukf.tracker import Tracker

pytestmark = pytest.mark.node
WRIST = np.array([-0.10, -0.025, 0.0, 0.0, 0.0, 0.0])


def _cloud_msg(stamp_ns: int):  # type: ignore[no-untyped-def]
    from hand_msgs_py import contract
    from hand_msgs_py.convert import voxels_to_pointcloud2
    from hand_msgs_py.profile import builtin_profile

    q = np.zeros(N_JOINTS)
    q[JOINT_INDEX["index_pip"]] = math.radians(40.0)
    vox = voxelize(builtin_profile("user1"), apply_dip_coupling(q), WRIST, 0.002)
    return voxels_to_pointcloud2(vox, 0.002, contract.WORLD_FRAME, stamp_ns)


def test_force_on_the_generic_model_needs_no_profile_or_rig(rclpy_context) -> None:
    from rclpy.parameter import Parameter

    from hand_lab.baseline_node import BaselineTrackerNode

    node = BaselineTrackerNode(context=rclpy_context, parameter_overrides=[
        Parameter("model", value="generic"), Parameter("force.delta_alpha", value=0.02)])
    try:
        assert isinstance(node.tracker, ForceTracker)
        assert node.tracker.profile.name == "generic" and node.tracker.force_cfg.delta_alpha == 0.02
        assert node.tracker.cfg.surface == "profile"                 # sampled on its own quadrics
        assert not node.needs_rig and node.rig_assembler is None
        names = {p.name for p in describe(BaselineConfig)}
        assert {"estimator", "model", "force.mode", "force.rounds"} <= names
        assert all(node.has_parameter(n) for n in names)
        assert all(node.has_parameter(p.name) for p in node_params())     # what the params file documents
        assert "(0, 0.2]" in node.describe_parameter("force.delta_alpha").description
        node._on_voxels(_cloud_msg(1_000_000_000))
        end = time.monotonic() + 20.0                               # the node's worker thread steps it
        while node.tracker.last is None and time.monotonic() < end:
            time.sleep(0.01)
        assert node.tracker.last is not None and node.tracker.last.ok
    finally:
        node.destroy_node()


def test_ukf_baseline_and_bad_parameters(rclpy_context) -> None:
    """``estimator: ukf`` with a voxels-only observation is hand_ukf's filter on the given profile; a bad value is
    refused naming the parameter."""
    from rclpy.parameter import Parameter

    from hand_lab.baseline_node import BaselineTrackerNode
    from hand_msgs_py.params import ParamError

    node = BaselineTrackerNode(context=rclpy_context, parameter_overrides=[
        Parameter("estimator", value="ukf"), Parameter("observation", value="ours"),
        Parameter("profile", value="user1")])
    try:
        assert isinstance(node.tracker, Tracker) and node.tracker.profile.name == "user1"
        assert node.get_name() == "hand_lab_baseline_tracker"
    finally:
        node.destroy_node()
    with pytest.raises(ParamError, match="estimator"):
        BaselineTrackerNode(context=rclpy_context, parameter_overrides=[Parameter("estimator", value="kalman"),
                                                                       Parameter("profile", value="user1")])
    with pytest.raises(ParamError, match=r"force\.mode"):
        BaselineTrackerNode(context=rclpy_context, parameter_overrides=[Parameter("force.mode", value="both"),
                                                                       Parameter("profile", value="user1")])
