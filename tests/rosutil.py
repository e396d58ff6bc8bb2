"""Small helpers for node tests: spin until a condition holds, wait for DDS matching."""

from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.executors import Executor


def spin_until(executor: Executor, cond: Callable[[], bool], timeout: float = 10.0, step: float = 0.02) -> bool:
    """Spin ``executor`` until ``cond()`` is true or ``timeout`` seconds pass; returns ``cond()``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        executor.spin_once(timeout_sec=step)
    return cond()


def wait_matched(executor: Executor, endpoint, count: int = 1, timeout: float = 10.0) -> None:
    """Wait until a publisher has ``count`` subscriptions (or a subscription has ``count`` publishers)."""
    getter = getattr(endpoint, "get_subscription_count", None) or endpoint.get_publisher_count
    if not spin_until(executor, lambda: getter() >= count, timeout):
        raise TimeoutError(f"endpoint {endpoint.topic_name} matched {getter()} < {count} within {timeout}s")
