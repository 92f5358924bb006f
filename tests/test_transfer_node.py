"""The transfer node in one process: it forwards demands, and a non-finite one never reaches the actuator."""

from __future__ import annotations

import math

import rclpy
from rclpy.executors import SingleThreadedExecutor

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
        peer.create_subscription(msg.TestStatus, 'test_status', statuses.append, status_qos())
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
