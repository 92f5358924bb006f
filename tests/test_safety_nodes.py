"""Safety of single nodes in one process: watchdog, safe state and reset, one publisher per loop
topic, bad input on the wire, no silent rejoin. Each test fails when its protection is removed."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from rtht_common.qos import loop_qos, status_qos
from rtht_common.status import status_message
from rtht_common.testing import isolated_context, spin_until
from rtht_msgs import msg
from rtht_rig_sim.node import RigSimNode
from rtht_transfer.node import TransferNode


@pytest.fixture
def context() -> Iterator[Any]:
    with isolated_context() as ctx:
        yield ctx


class Peer:
    """The rest of the graph, faked: publishes commands or demands and status, collects the answers."""

    def __init__(self, context: Any, node: Any) -> None:
        self.peer = rclpy.create_node('peer', context=context)
        self.node = node
        self.statuses: list[Any] = []
        self.outputs: list[Any] = []
        self.status = self.peer.create_publisher(msg.TestStatus, 'test_status', status_qos())
        self.peer.create_subscription(msg.TestStatus, 'test_status', self.statuses.append, status_qos())
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(node)
        self.executor.add_node(self.peer)

    def running(self, step: int = 0) -> None:
        self.status.publish(status_message(node='numerical', state=msg.TestStatus.STATE_RUNNING, step=step,
                                           stamp_nanoseconds=None, total_steps=100000, timing_mode=self.node.mode))

    def aborted(self) -> Any:
        return next((s for s in self.statuses if s.state == msg.TestStatus.STATE_ABORTED and s.node != 'numerical'),
                    None)

    def wait_aborted(self, timeout: float = 10.0) -> Any:
        assert spin_until(self.executor, lambda: self.aborted() is not None, timeout=timeout)
        return self.aborted()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.peer.destroy_node()


def _command(step: int, x: float = 0.001) -> Any:
    sample = msg.ActuatorCommand(step=step, x=x, force_feedforward=0.0)
    sample.header.stamp.nanosec = step * 1_000_000
    return sample


def test_rig_watchdog_holds_safe_by_itself_when_the_commands_stop(context: Any) -> None:
    rig = RigSimNode(context=context, parameter_overrides=[Parameter('watchdog.periods', value=200)])
    peer = Peer(context, rig)
    command = peer.peer.create_publisher(msg.ActuatorCommand, 'actuator_command', loop_qos())
    peer.running()
    for step in range(5):
        command.publish(_command(step))
    aborted = peer.wait_aborted()
    assert aborted.node == 'rig_sim'
    assert aborted.reason.startswith('watchdog: no input (command) for 0.2')
    assert 'watchdog.periods 200 at 1000 Hz = 0.2 s' in aborted.reason
    assert rig.core.safe_state and rig.core.safe_command == pytest.approx(0.001)
    peer.close()


def test_rig_leaves_the_safe_state_only_on_an_explicit_reset(context: Any) -> None:
    from std_srvs.srv import Trigger

    # A feed-forward ramp longer than the test: the reset comes while the safe state's hold still runs, and the
    # re-armed rig must leave it for good (the hold's timer once went on holding the new core safe).
    rig = RigSimNode(context=context, parameter_overrides=[Parameter('watchdog.periods', value=100),
                                                           Parameter('safety.ramp_time', value=5.0)])
    peer = Peer(context, rig)
    client = peer.peer.create_client(Trigger, '/rig_sim/reset')
    assert client.wait_for_service(timeout_sec=5.0)
    future = client.call_async(Trigger.Request())
    assert spin_until(peer.executor, future.done)
    assert not future.result().success and 'running' in future.result().message  # nothing to reset yet
    command = peer.peer.create_publisher(msg.ActuatorCommand, 'actuator_command', loop_qos())
    peer.running()
    command.publish(_command(0))
    peer.wait_aborted()
    assert rig.stopped and rig.core.safe_state
    future = client.call_async(Trigger.Request())
    assert spin_until(peer.executor, future.done)
    assert future.result().success
    assert not rig.stopped and not rig.core.safe_state and rig.last_step == -1
    assert not spin_until(peer.executor, lambda: rig.core.safe_state, timeout=0.3)
    peer.close()


def test_a_second_publisher_on_a_loop_topic_aborts_before_its_input_is_used(context: Any) -> None:
    rig = RigSimNode(context=context)
    peer = Peer(context, rig)
    command = peer.peer.create_publisher(msg.ActuatorCommand, 'actuator_command', loop_qos())
    intruder = rclpy.create_node('intruder', context=context)
    intruder.create_publisher(msg.ActuatorCommand, 'actuator_command', loop_qos())
    peer.running()
    command.publish(_command(0))
    aborted = peer.wait_aborted()
    assert aborted.reason.startswith('2 publishers on actuator_command (command): a loop topic has exactly one')
    intruder.destroy_node()
    peer.close()


def test_a_node_started_mid_test_does_not_rejoin_it(context: Any) -> None:
    transfer = TransferNode(context=context)
    peer = Peer(context, transfer)
    peer.running(step=1000)  # the test was already at step 1000 when this node came up
    aborted = peer.wait_aborted()
    assert aborted.node == 'transfer'
    assert aborted.reason.startswith('joined a running test at step 1000')
    peer.close()


def test_a_node_whose_first_input_is_another_tests_present_says_it_joined_a_running_test(context: Any) -> None:
    """A graph started in a running test's namespace hears that test's samples: its rig, at step 0, is handed
    step 132 first. That is no lost sample of its own test but a test already running, and the reason says so
    (the second graph's abort is heard on the shared test_status, so the running test is told why too)."""
    rig = RigSimNode(context=context)
    peer = Peer(context, rig)
    command = peer.peer.create_publisher(msg.ActuatorCommand, 'actuator_command', loop_qos())
    peer.running()
    command.publish(_command(132))
    aborted = peer.wait_aborted()
    assert aborted.node == 'rig_sim'
    assert aborted.reason.startswith('joined a running test at step 132'), aborted.reason
    peer.close()


def _realtime_transfer(context: Any, **overrides: Any) -> tuple[TransferNode, Peer, Any]:
    parameters = [Parameter('timing.mode', value='realtime'), Parameter('qos.reliability', value='reliable'),
                  *(Parameter(name, value=value) for name, value in overrides.items())]
    transfer = TransferNode(context=context, parameter_overrides=parameters)
    peer = Peer(context, transfer)
    peer.peer.create_subscription(msg.ActuatorCommand, 'actuator_command', peer.outputs.append,
                                  loop_qos('realtime'))
    demand = peer.peer.create_publisher(msg.DisplacementDemand, 'displacement_demand', loop_qos('realtime'))
    return transfer, peer, demand


def _demand(step: int, x: float) -> Any:
    sample = msg.DisplacementDemand(step=step, x=x, v=0.0)
    sample.header.stamp.nanosec = step * 1_000_000
    return sample


def test_realtime_bad_input_is_refused_counted_and_never_reaches_the_actuator(context: Any) -> None:
    transfer, peer, demand = _realtime_transfer(context)
    for step, x in [(0, 0.001), (1, math.nan), (1, 0.002), (1, 0.003), (0, 0.004), (3, math.inf), (4, 0.005)]:
        demand.publish(_demand(step, x))
    assert spin_until(peer.executor, lambda: len(peer.outputs) >= 3)
    peer.executor.spin_once(timeout_sec=0.2)
    # Accepted: step 0, the first step 1 that is finite, step 4. Refused: NaN, the repeat of step 1,
    # the late step 0, the infinite step 3.
    assert [(c.step, c.x) for c in peer.outputs] == [(0, 0.001), (1, 0.002), (4, 0.005)]
    assert transfer.timing.rejected_samples == 4 and transfer.guard.rejected == 4
    assert peer.aborted() is None
    peer.close()


def test_realtime_persistent_bad_input_aborts(context: Any) -> None:
    _, peer, demand = _realtime_transfer(context, **{'bad_input.max_consecutive': 3})
    demand.publish(_demand(0, 0.001))
    for step in range(1, 6):
        demand.publish(_demand(step, math.nan))
    aborted = peer.wait_aborted()
    assert aborted.reason.startswith('persistent bad input on demand: 4 samples in a row refused, the last: '
                                     'non-finite x = nan at step 4')
    assert all(math.isfinite(c.x) for c in peer.outputs)
    peer.close()


def test_the_transfer_node_clamps_an_inverse_model_spike_and_counts_it(context: Any) -> None:
    """The issue's case: inverse model, 2 mm demand step -> a first command far past 4.7 mm a period."""
    transfer = TransferNode(context=context, parameter_overrides=[Parameter('compensator', value='inverse_model')])
    peer = Peer(context, transfer)
    peer.peer.create_subscription(msg.ActuatorCommand, 'actuator_command', peer.outputs.append, loop_qos())
    demand = peer.peer.create_publisher(msg.DisplacementDemand, 'displacement_demand', loop_qos())
    feedback = peer.peer.create_publisher(msg.PhysicalFeedback, 'physical_feedback', loop_qos())
    for step in range(20):
        demand.publish(_demand(step, 0.0 if step < 5 else 0.002))
        back = msg.PhysicalFeedback(step=step, x=0.0, f=0.0)
        back.header.stamp.nanosec = step * 1_000_000
        feedback.publish(back)
    assert spin_until(peer.executor, lambda: len(peer.outputs) >= 20)
    moves = [abs(b.x - a.x) for a, b in zip(peer.outputs, peer.outputs[1:], strict=False)]
    assert max(moves) <= 0.0047 + 1e-12 and transfer.timing.clamped_commands >= 1
    assert max(abs(c.x) for c in peer.outputs) <= 0.05
    peer.close()
