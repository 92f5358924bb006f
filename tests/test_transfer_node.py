"""The transfer node in one process: it forwards demands, a non-finite one never reaches the actuator, and
in real time its executor thread asks for its priority."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from rtht_common.qos import loop_qos, status_qos
from rtht_common.testing import isolated_context, spin_until
from rtht_msgs import msg
from rtht_transfer.node import TransferNode


def test_node_forwards_demands_and_aborts_on_nan() -> None:
    with isolated_context() as context:
        node = TransferNode(context=context)
        peer = rclpy.create_node('peer', context=context)
        demand = peer.create_publisher(msg.DisplacementDemand, 'displacement_demand', loop_qos())
        feedback = peer.create_publisher(msg.PhysicalFeedback, 'physical_feedback', loop_qos())
        commands: list[msg.ActuatorCommand] = []
        statuses: list[msg.TestStatus] = []
        peer.create_subscription(msg.ActuatorCommand, 'actuator_command', commands.append, loop_qos())
        # its READY (the start handshake) is heard or not, as the peer's reader matched in time: not the point here
        peer.create_subscription(msg.TestStatus, 'test_status',
                                 lambda status: statuses.append(status)
                                 if status.state != msg.TestStatus.STATE_READY else None, status_qos())
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.add_node(peer)
        for step, x in enumerate([0.001, 0.002, math.nan, 0.004]):
            sample = msg.DisplacementDemand(step=step, x=x, v=0.0)
            sample.header.stamp.nanosec = step * 1_000_000
            demand.publish(sample)
            if step < 3:
                back = msg.PhysicalFeedback(step=step, x=x, f=0.0)
                back.header.stamp.nanosec = step * 1_000_000
                feedback.publish(back)
        assert spin_until(executor, lambda: bool(statuses) and len(commands) >= 2)
        executor.spin_once(timeout_sec=0.2)
        assert [c.x for c in commands] == [0.001, 0.002]
        assert statuses[0].state == msg.TestStatus.STATE_ABORTED and statuses[0].node == 'transfer'
        assert statuses[0].reason == 'demand: refused non-finite x = nan at step 2'
        executor.shutdown()
        node.destroy_node()
        peer.destroy_node()


def test_a_realtime_node_of_its_own_asks_for_its_executor_threads_priority(monkeypatch: pytest.MonkeyPatch) -> None:
    """``timing.priority`` of a reacting node raises the thread that spins its executor, in real time and
    in a process of its own only (intra-process the numerical node's clock thread runs its phase); a
    refusal is one warning line naming the executor thread, and the node runs on."""
    import os

    from rtht_common import process
    from rtht_common.scheduler import LOOP_PATH_THREADS, Privileges

    asked: list[tuple[int, int, int]] = []
    monkeypatch.setattr(os, 'sched_setscheduler',
                        lambda pid, policy, param: asked.append((pid, policy, param.sched_priority)))
    with isolated_context() as context:
        realtime = TransferNode(context=context, parameter_overrides=[
            Parameter('timing.mode', value='realtime'),
            Parameter('timing.priority', value=30)])
        lockstep = TransferNode(context=context, parameter_overrides=[
            Parameter('timing.priority', value=30)])
        composed = TransferNode(context=context, intra_process=True, parameter_overrides=[
            Parameter('timing.mode', value='realtime'),
            Parameter('timing.priority', value=30)])
        try:
            assert realtime.executor_privileges() == Privileges(priority=30)
            assert lockstep.executor_privileges() is None and composed.executor_privileges() is None
            process._raise_executor_thread([lockstep, realtime, composed])  # noqa: SLF001 - the helper itself
            # the executor thread (the calling one), then the middleware's threads on the loop's path
            assert asked[0] == (0, os.SCHED_FIFO, 30)
            names = {tid: Path(f'/proc/self/task/{tid}/comm').read_text().strip() for tid, _, _ in asked[1:]}
            assert asked[1:] and all(LOOP_PATH_THREADS.fullmatch(name) for name in names.values()), names
            assert {(policy, priority) for _, policy, priority in asked[1:]} == {(os.SCHED_FIFO, 30)}

            def refuse(*_: object) -> None:
                raise PermissionError(1, 'Operation not permitted')

            monkeypatch.setattr(os, 'sched_setscheduler', refuse)
            warnings: list[str] = []
            monkeypatch.setattr(realtime.get_logger(), 'warning', warnings.append)
            process._raise_executor_thread([realtime])  # noqa: SLF001
            assert len(warnings) == 1
            assert 'timing.priority=30 (SCHED_FIFO) refused' in warnings[0]
            assert 'the executor thread runs at normal priority' in warnings[0]
        finally:
            for node in (realtime, lockstep, composed):
                node.destroy_node()
