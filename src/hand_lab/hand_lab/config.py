"""The ``baseline_tracker`` node's parameters, stated once: hand_ukf's tracker node's, then the baseline's own.

``config/baseline_tracker.params.yaml`` is generated from :func:`node_params` (``make params``).
"""

from __future__ import annotations

from hand_msgs_py.params import ParamSpec, describe
from hand_ukf.config import node_params as tracker_node_params

from .baselines.config import BaselineConfig

NODE_NAME = "hand_lab_baseline_tracker"
"""The baseline tracker node's name (its section in ``config/baseline_tracker.params.yaml``)."""


def node_params() -> list[ParamSpec]:
    """Every parameter the baseline tracker node declares, in declaration order (the tracker node's, then
    ``estimator``, ``model`` and ``force.*``)."""
    return tracker_node_params() + describe(BaselineConfig)
