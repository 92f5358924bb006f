"""Transfer system: pass-through core and node; a non-finite sample never reaches the actuator."""

from __future__ import annotations

import math

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from rtht_common.errors import NonFiniteError
from rtht_common.ros import loop_qos, status_qos
from rtht_common.testing import isolated_context, spin_until
from rtht_msgs import msg
from rtht_transfer.compensator import Command, TransferSystem
from rtht_transfer.node import TransferNode


def test_pass_through_commands_the_demand() -> None:
    transfer = TransferSystem(rate=1000.0)
    assert transfer.step(step=0, x_demand=0.004, v_demand=0.1) == Command(x=0.004, force_feedforward=0.0)


@pytest.mark.parametrize('x, v', [(math.nan, 0.0), (0.0, math.inf)])
def test_non_finite_demand_is_refused(x: float, v: float) -> None:
    with pytest.raises(NonFiniteError, match='non-finite displacement demand at step 7'):
        TransferSystem(rate=1000.0).step(step=7, x_demand=x, v_demand=v)


def test_a_broken_compensator_cannot_emit_nan() -> None:
    class Broken:
        def step(self, **_: object) -> float:
            return math.nan

        def record_command(self, command: float) -> None:
            pass

    with pytest.raises(NonFiniteError, match='compensator broken produced a non-finite command'):
        TransferSystem(rate=1000.0, compensators={'broken': Broken()}, selected='broken').step(
            step=0, x_demand=0.0, v_demand=0.0)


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
        assert 'non-finite displacement demand at step 2' in statuses[0].reason
        executor.shutdown()
        node.destroy_node()
        peer.destroy_node()
