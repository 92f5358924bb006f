"""The composed process's nodes in one process: one ``test_status`` subscription for the four of them, and no
publication of their own while the clock runs.

Each subscription of the composed process took each status on the executor thread, holding the GIL that the
clock thread waits for; the numerical node's subscription now hands each status on to the other three nodes.
Each DDS publication held that GIL too (0.5-1 ms a status or timing report): while the clock runs they go to
the publisher process, in the pipe after the samples before them, and from the node itself when that process is
gone.
"""

from __future__ import annotations

import os
import threading
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message

from rtht_bringup.composed import ComposedLoop, FrameWriter
from rtht_bringup.loop_publisher import RELAYED, _frames
from rtht_common.qos import status_qos
from rtht_common.testing import isolated_context, spin_until
from rtht_msgs.msg import TestStatus, Timing
from rtht_numerical.node import NumericalNode
from rtht_passivity.node import PassivityNode
from rtht_rig_sim.node import RigSimNode
from rtht_transfer.node import TransferNode


def test_an_abort_heard_by_the_numerical_node_ends_the_test_for_every_node_of_the_process() -> None:
    read_fd, write_fd = os.pipe()
    with isolated_context() as context:
        rig, passivity, transfer = (RigSimNode(context=context, intra_process=True),
                                    PassivityNode(context=context, intra_process=True),
                                    TransferNode(context=context, intra_process=True))
        numerical = NumericalNode(context=context, intra_process=True)
        ComposedLoop(numerical, transfer, rig, passivity, FrameWriter(write_fd))
        operator = rclpy.create_node('operator', context=context)
        statuses = operator.create_publisher(TestStatus, 'test_status', status_qos())
        executor = SingleThreadedExecutor(context=context)
        for node in (rig, passivity, transfer, numerical, operator):
            executor.add_node(node)
        try:
            # one reader of test_status in the composed process (the numerical node's), beside the operator's none
            assert spin_until(executor, lambda: operator.count_subscribers('test_status') == 1)
            executor.spin_once(timeout_sec=0.2)
            assert operator.count_subscribers('test_status') == 1
            statuses.publish(TestStatus(state=TestStatus.STATE_ABORTED, node='operator', reason='emergency stop'))
            assert spin_until(executor, lambda: rig.stopped and passivity.stopped and transfer.stopped)
            assert numerical.state == numerical.ABORTED and numerical.reason == 'operator: emergency stop'
            assert rig.core.safe_state  # the rig heard it too: it holds its safe state
        finally:
            executor.shutdown()
            for node in (rig, passivity, transfer, numerical, operator):
                node.destroy_node()
            os.close(read_fd)
            os.close(write_fd)


class _Frames:
    """What the publisher process would do with each frame, in order (``loop_publisher._frames``' callbacks)."""

    def __init__(self) -> None:
        self.seen: list[tuple[str, Any]] = []

    def configure(self, settings: dict) -> None:
        self.seen.append(('configure', settings))

    def start(self, epoch_ns: int, rate: float) -> None:
        self.seen.append(('start', rate))

    def tick(self, data: memoryview, offset: int) -> None:
        self.seen.append(('tick', None))

    def dofs(self, dof_x: tuple, dof_v: tuple) -> None:
        self.seen.append(('dofs', None))

    def relay(self, index: int, data: bytes) -> None:
        kind = TestStatus if RELAYED[index] == 'test_status' else Timing
        self.seen.append((RELAYED[index], deserialize_message(data, kind)))


def _composed(context: Any, writer: FrameWriter, steps: int) -> tuple[NumericalNode, list[Any]]:
    rig, passivity, transfer = (RigSimNode(context=context, intra_process=True),
                                PassivityNode(context=context, intra_process=True),
                                TransferNode(context=context, intra_process=True))
    numerical = NumericalNode(context=context, intra_process=True,
                              parameter_overrides=[Parameter('duration', value=steps / 1000.0)])
    ComposedLoop(numerical, transfer, rig, passivity, writer)
    return numerical, [rig, passivity, transfer, numerical]


def _heard(context: Any, nodes: list[Any]) -> tuple[Any, SingleThreadedExecutor, list[TestStatus]]:
    """An operator's node that keeps every ``test_status`` it hears, and an executor of it and ``nodes``."""
    operator = rclpy.create_node('operator', context=context)
    heard: list[TestStatus] = []
    operator.create_subscription(TestStatus, 'test_status', heard.append, status_qos())
    executor = SingleThreadedExecutor(context=context)
    for node in [*nodes, operator]:
        executor.add_node(node)
    assert spin_until(executor, lambda: operator.count_publishers('test_status') >= 2)
    return operator, executor, heard


def test_the_end_of_a_composed_test_follows_its_last_sample_through_the_publisher_process() -> None:
    """The numerical node's FINISHED status and last timing report go into the pipe after the last tick, for the
    publisher process to publish; none goes out of the composed process itself but the RUNNING of step 0,
    published before the clock starts."""
    read_fd, write_fd = os.pipe()
    chunks: list[bytes] = []
    reader = threading.Thread(target=lambda: chunks.extend(iter(lambda: os.read(read_fd, 1 << 16), b'')))
    reader.start()
    writer = FrameWriter(write_fd)
    with isolated_context() as context:
        numerical, nodes = _composed(context, writer, steps=300)
        operator, executor, heard = _heard(context, nodes)
        try:
            numerical._start()  # the start gate opened  # noqa: SLF001
            assert numerical.clock is not None
            numerical.clock.join(timeout=30.0)
            assert numerical.state == numerical.FINISHED
            writer.close()
            reader.join(timeout=30.0)
            spin_until(executor, lambda: False, timeout=0.5)  # whatever the composed process published arrives
        finally:
            executor.shutdown()
            for node in [*nodes, operator]:
                node.destroy_node()
            os.close(read_fd)
    frames = _Frames()
    data = b''.join(chunks)
    assert _frames(memoryview(data), frames) == len(data)  # type: ignore[arg-type]
    kinds = [kind for kind, _ in frames.seen]
    assert kinds.count('tick') == 301  # step 0's, and one a step after it
    last_tick = len(kinds) - 1 - kinds[::-1].index('tick')
    assert kinds[last_tick + 1:] == ['test_status', 'timing']
    status, timing = frames.seen[last_tick + 1][1], frames.seen[last_tick + 2][1]
    assert (status.state, status.step, status.node) == (TestStatus.STATE_FINISHED, 300, 'numerical')
    assert timing.node == 'numerical' and timing.periods == 300
    assert [(each.state, each.step) for each in heard if each.state != TestStatus.STATE_READY] == \
        [(TestStatus.STATE_RUNNING, 0)]


def test_with_its_publisher_process_gone_the_composed_loop_ends_the_test_and_says_so_itself() -> None:
    """The pipe broke (the publisher process died): nothing records or publishes the loop any more, so the
    clock ends the test ABORTED, and its status goes out of the numerical node's own publisher."""
    read_fd, write_fd = os.pipe()
    writer = FrameWriter(write_fd)
    with isolated_context() as context:
        numerical, nodes = _composed(context, writer, steps=5000)
        operator, executor, heard = _heard(context, nodes)
        os.close(read_fd)  # the publisher process is gone
        try:
            numerical._start()  # noqa: SLF001
            assert numerical.clock is not None
            numerical.clock.join(timeout=30.0)
            assert spin_until(executor, lambda: any(each.state == TestStatus.STATE_ABORTED for each in heard))
        finally:
            executor.shutdown()
            for node in [*nodes, operator]:
                node.destroy_node()
            os.close(write_fd)
    aborted = next(each for each in heard if each.state == TestStatus.STATE_ABORTED)
    assert aborted.node == 'loop_publisher' and aborted.step < 100
    assert "the composed loop's publisher process is gone" in aborted.reason
    assert numerical.state == numerical.ABORTED
