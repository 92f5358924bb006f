"""``isolated_context`` leaves nothing in the graph: a node a failed test still holds is destroyed."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import pytest
import rclpy

from rtht_common.testing import isolated_context

SPACE = '/isolated_context_test'


@pytest.fixture
def witness() -> Iterator[None]:
    """A node of another context that stays up: once a probe sees it, discovery has run its course."""
    context = rclpy.Context()
    rclpy.init(args=['--ros-args'], context=context)
    node = rclpy.create_node('witness', namespace=SPACE, context=context)
    try:
        yield
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _graph_once_the_witness_is_seen() -> list[tuple[str, str]]:
    with isolated_context() as context:
        probe = rclpy.create_node('probe', context=context)
        deadline = time.monotonic() + 20.0
        while ('witness', SPACE) not in probe.get_node_names_and_namespaces():
            assert time.monotonic() < deadline, 'the witness was never discovered'
            time.sleep(0.1)
        time.sleep(0.5)  # the witness and the node under test announced themselves at the same time
        return probe.get_node_names_and_namespaces()


def test_a_node_still_referenced_after_the_context_leaves_the_graph(witness: None) -> None:
    held: list[Any] = []  # what a traceback does to a failed test's nodes
    with isolated_context() as context:
        held.append(rclpy.create_node('leftover', namespace=SPACE, context=context))
    assert ('leftover', SPACE) not in _graph_once_the_witness_is_seen()


def test_without_it_the_node_would_stay(witness: None) -> None:
    """The control: a context only shut down keeps a held node's participant in the graph."""
    context = rclpy.Context()
    rclpy.init(args=['--ros-args'], context=context)
    node = rclpy.create_node('kept', namespace=SPACE, context=context)
    rclpy.try_shutdown(context=context)
    try:
        assert ('kept', SPACE) in _graph_once_the_witness_is_seen()
    finally:
        node.destroy_node()


def test_a_dead_weak_proxy_in_the_process_does_not_break_it() -> None:
    """gc lists weakref proxies too; asking a dead one its class raises ReferenceError (seen in CI)."""
    import weakref

    class Thing:
        pass

    thing = Thing()
    proxy = weakref.proxy(thing)
    del thing
    with isolated_context() as context:
        rclpy.create_node('with_a_dead_proxy', namespace=SPACE, context=context)
    assert proxy is not None
