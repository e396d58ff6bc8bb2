"""``ros2 run hand_lab baseline_tracker``: the tracker node driving a thesis baseline instead of the UKF.

The node is hand_ukf's :class:`~hand_ukf.node.TrackerNode` (same topics, QoS, profile sources, diagnostics and
parameters) with its estimator seam filled by :func:`hand_lab.baselines.config.build_estimator`.  Its own parameters
come from :class:`hand_lab.baselines.config.BaselineConfig`: ``estimator`` (``force``: the virtual-force model
fitting; ``ukf``: hand_ukf's filter), ``model`` (``calibrated``: the profile given; ``generic``: the uncalibrated
quadric model, which needs no profile source) and the fitting's ``force.*`` parameters (``force.mode``,
``force.delta_alpha``, ...).  The camera rig is waited for only when the estimator needs it (the UKF with the
silhouette observation).  In a replay it takes the tracker's place, e.g.::

    hand-eval BAG --nodes carver,retargeter \
        --exec "tracker=python -m hand_lab.baseline_node --ros-args -p use_sim_time:=true -p model:=generic"

(an ``--exec`` named ``tracker`` gets the tracker's replay parameters: the bag's rig, its camera count, the
watchdog held off, ``--profile``).
"""

from __future__ import annotations

from typing import Any

from hand_msgs_py.camera import Rig
from hand_msgs_py.profile import HandProfile
from hand_msgs_py.rosnode import declare_config, main_of
from hand_ukf.config import TrackerConfig
from hand_ukf.errors import ConfigError, ProfileSourceError
from hand_ukf.estimator import Estimator
from hand_ukf.node import TrackerNode

from .baselines.config import BaselineConfig, build_estimator, needs_rig
from .baselines.generic import generic_profile
from .config import NODE_NAME
from .errors import LabError


class BaselineTrackerNode(TrackerNode):
    """The tracker node with a baseline estimator (see the module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        self.baseline = BaselineConfig()
        super().__init__(node_name=NODE_NAME, estimator_factory=self._estimator, **kwargs)
        if self.baseline.model == "generic" and self.tracker is None:
            self._set_profile(generic_profile(), "parameter model=generic")

    def declare_estimator_parameters(self) -> None:
        """Declare ``estimator``, ``model`` and ``force.*`` (from :class:`BaselineConfig`)."""
        self.baseline = declare_config(self, BaselineConfig)

    @property
    def needs_rig(self) -> bool:
        """Whether the estimator needs the cameras: the UKF with an observation that needs them."""
        return needs_rig(self.baseline, self.config)

    @needs_rig.setter
    def needs_rig(self, _value: bool) -> None:
        """The base class's default (from the observation alone) is replaced by the getter."""

    def _estimator(self, profile: HandProfile, config: TrackerConfig, rig: Rig | None) -> Estimator:
        return build_estimator(self.baseline, profile, config, rig)


main = main_of(BaselineTrackerNode, "baseline_tracker", start=BaselineTrackerNode.wait_for_profile,
               fatal=(ProfileSourceError, ConfigError, LabError))

if __name__ == "__main__":
    main(None)
