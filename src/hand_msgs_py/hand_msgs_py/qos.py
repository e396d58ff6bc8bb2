"""QoS presets of the contract (:data:`hand_msgs_py.contract.QOS_PRESET_NAMES`) as rclpy profiles."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def sensor_qos(depth: int = 5) -> QoSProfile:
    """Best-effort, volatile, keep-last ``depth``: for live cameras, where a late frame is worth less than a new one."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def reliable_qos(depth: int = 10) -> QoSProfile:
    """Reliable, volatile, keep-last ``depth``: the default for every streaming topic, so a replay loses no frame."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def latched_qos() -> QoSProfile:
    """Reliable, transient-local, keep-last 1: camera poses, profiles, /tf_static (late joiners get the last value)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


QOS_PRESETS = {"sensor": sensor_qos, "reliable": reliable_qos, "latched": latched_qos}


def qos_by_name(name: str) -> QoSProfile:
    """A preset by name (``sensor``, ``reliable`` or ``latched``), for QoS chosen by a node parameter."""
    try:
        return QOS_PRESETS[name]()
    except KeyError:
        raise ValueError(f"unknown QoS preset {name!r}; expected one of {sorted(QOS_PRESETS)}") from None
