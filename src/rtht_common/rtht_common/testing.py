"""Helpers for single-node tests: an isolated rclpy context and condition waits."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor


@contextmanager
def isolated_context() -> Iterator[Any]:
    """An rclpy context of its own (domain and discovery come from the environment)."""
    context = rclpy.Context()
    rclpy.init(args=['--ros-args'], context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


def spin_until(executor: SingleThreadedExecutor, condition: Callable[[], bool], timeout: float = 10.0) -> bool:
    """Spin ``executor`` until ``condition()`` holds or ``timeout`` (s) passes; return the condition."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True
