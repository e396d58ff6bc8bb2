"""Which baseline the ``baseline_tracker`` node (and :mod:`hand_lab.compare`) runs: estimator, model, force fitting.

:class:`BaselineConfig`'s fields are the node's own parameters (declared from this dataclass): ``estimator``,
``model`` and the ``force.*`` parameters of :class:`~hand_lab.baselines.force.ForceConfig`.  :func:`build_estimator`
turns it, a profile and the tracker's configuration into the estimator the node drives.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from hand_msgs_py.camera import Rig
from hand_msgs_py.profile import HandProfile
from hand_ukf.config import TrackerConfig
from hand_ukf.estimator import Estimator
from hand_ukf.observation import needs_rig as observation_needs_rig

from .force import ESTIMATORS, ForceConfig, make_estimator
from .generic import generic_profile

MODELS = ("calibrated", "generic")


@dataclass
class BaselineConfig:
    """The baseline to run (the ``baseline_tracker`` node's own parameters)."""

    estimator: str = field(default="force", metadata={"choices": ESTIMATORS})
    """``force`` (virtual-force model fitting, thesis Sec. 3.2) or ``ukf`` (hand_ukf's tracker)."""
    model: str = field(default="calibrated", metadata={"choices": MODELS})
    """``calibrated``: the profile the node was given; ``generic``: the uncalibrated quadric model at average
    dimensions whatever the profile says (sampled on its own quadric surface)."""
    force: ForceConfig = field(default_factory=ForceConfig)
    """The virtual-force fitting's parameters."""


def generic_tracker_config(config: TrackerConfig) -> TrackerConfig:
    """``config`` with the model samples on the profile's own surface (the generic model's quadrics) instead of the
    tracker's capsules: otherwise "generic" would only mean generic link lengths on a capsule skin."""
    if any(f.name == "surface" for f in dataclasses.fields(config)):
        return dataclasses.replace(config, surface="profile")
    return config


def needs_rig(baseline: BaselineConfig, config: TrackerConfig) -> bool:
    """Whether the estimator needs the camera rig (the UKF with its silhouette observation)."""
    return baseline.estimator == "ukf" and observation_needs_rig(config.observation)


def build_estimator(baseline: BaselineConfig, profile: HandProfile, config: TrackerConfig,
                    rig: Rig | None) -> Estimator:
    """The estimator of ``baseline`` for ``profile`` (replaced by the generic model when ``model: generic``)."""
    if baseline.model == "generic":
        profile, config = generic_profile(), generic_tracker_config(config)
    return make_estimator(profile, config, baseline.estimator, baseline.force, rig if needs_rig(baseline, config)
                          else None)
