"""The numerical node in one process: lockstep clock, stall and loss abort with a reason."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from rtht_common.handshake import ReadyAnnouncer
from rtht_common.qos import loop_qos, status_qos
from rtht_common.testing import isolated_context, spin_until
from rtht_msgs.msg import DisplacementDemand, NumericalState, PassivityDamping, PhysicalFeedback, TestStatus
from rtht_numerical.node import NumericalNode


class FakeLoop:
    """Answers demands with feedback and damping like rig_sim and passivity would."""

    def __init__(self, context: Any, *, answer_until: int, skip_step: int | None = None,
                 nan_step: int | None = None, announce: bool = True) -> None:
        self.node = rclpy.create_node('fake_loop', context=context)
        self.feedback = self.node.create_publisher(PhysicalFeedback, 'physical_feedback', loop_qos())
        self.damping = self.node.create_publisher(PassivityDamping, 'passivity_damping', loop_qos())
        self.statuses: list[TestStatus] = []
        self.demands: list[DisplacementDemand] = []
        self.node.create_subscription(TestStatus, 'test_status', self.statuses.append, status_qos())
        inputs = {'displacement_demand': self.node.create_subscription(
            DisplacementDemand, 'displacement_demand', self._on_demand, loop_qos()),
            'numerical_state': self.node.create_subscription(NumericalState, 'numerical_state', lambda m: None,
                                                             loop_qos())}
        if announce:  # like every loop node: READY once its inputs are matched (the start handshake)
            self.ready = ReadyAnnouncer(self.node, inputs,
                                        self.node.create_publisher(TestStatus, 'test_status', status_qos()))
        self.answer_until = answer_until
        self.skip_step = skip_step
        self.nan_step = nan_step

    def _on_demand(self, demand: DisplacementDemand) -> None:
        self.demands.append(demand)
        step = demand.step
        if step >= self.answer_until:
            return
        sent = step + 1 if step == self.skip_step else step
        force = float('nan') if step == self.nan_step else 1000.0 * demand.x
        self.feedback.publish(PhysicalFeedback(header=demand.header, step=sent, x=demand.x, f=force))
        self.damping.publish(PassivityDamping(header=demand.header, step=step, damper_rate=0.0))

    def final(self) -> TestStatus | None:
        # Only this test's statuses: 20 steps (a late-joining reader also sees transient-local history).
        return next((s for s in self.statuses if s.state in (TestStatus.STATE_FINISHED, TestStatus.STATE_ABORTED)
                     and s.total_steps == 20), None)


@pytest.fixture
def context() -> Iterator[Any]:
    with isolated_context() as ctx:
        yield ctx


def _run(context: Any, fake: FakeLoop, **overrides: Any) -> NumericalNode:
    parameters = {'start.required_nodes': ['fake_loop'], 'start.all_topics': False, 'lockstep.timeout': 0.5,
                  'duration': 0.02,
                  'excitation.type': 'step', 'excitation.amplitude': 5.0} | overrides
    node = NumericalNode(context=context,
                         parameter_overrides=[Parameter(k, value=v) for k, v in parameters.items()])
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(fake.node)
    try:
        assert spin_until(executor, lambda: fake.final() is not None, timeout=15.0)
    finally:
        executor.shutdown()
        fake.node.destroy_node()
    return node


def test_runs_every_step_and_finishes(context: Any) -> None:
    fake = FakeLoop(context, answer_until=10**9)
    node = _run(context, fake)
    final = fake.final()
    assert final is not None and final.state == TestStatus.STATE_FINISHED and final.step == 20
    assert [d.step for d in fake.demands] == list(range(20))
    # Header stamps advance by exactly 1/rate.
    stamps = [d.header.stamp.sec * 10**9 + d.header.stamp.nanosec for d in fake.demands]
    assert {b - a for a, b in zip(stamps, stamps[1:], strict=False)} == {1_000_000}
    node.destroy_node()


def test_a_stalled_step_aborts_with_the_missing_inputs(context: Any) -> None:
    fake = FakeLoop(context, answer_until=5)
    node = _run(context, fake)
    final = fake.final()
    assert final is not None and final.state == TestStatus.STATE_ABORTED
    assert final.reason == ('stalled at step 5: no physical_feedback (from rig_sim), '
                            'passivity_damping (from passivity) for 0.5 s')
    node.destroy_node()


def test_a_lost_sample_aborts_instead_of_skipping(context: Any) -> None:
    fake = FakeLoop(context, answer_until=10**9, skip_step=3)
    node = _run(context, fake)
    final = fake.final()
    assert final is not None and final.state == TestStatus.STATE_ABORTED
    assert final.reason == 'feedback: expected step 3, received step 4 (lost sample)'
    assert max(d.step for d in fake.demands) == 3
    node.destroy_node()


def test_a_non_finite_load_cell_force_never_becomes_a_demand(context: Any) -> None:
    fake = FakeLoop(context, answer_until=10**9, nan_step=2)
    node = _run(context, fake)
    final = fake.final()
    assert final is not None and final.state == TestStatus.STATE_ABORTED
    assert final.reason == 'feedback: refused non-finite f = nan at step 2'
    assert max(d.step for d in fake.demands) == 2
    node.destroy_node()


def test_incomplete_graph_aborts_at_start_up(context: Any) -> None:
    fake = FakeLoop(context, answer_until=10**9)
    node = _run(context, fake, **{'start.required_nodes': ['fake_loop', 'rig_sim'], 'start.timeout': 0.5})
    final = fake.final()
    assert final is not None and final.state == TestStatus.STATE_ABORTED
    assert final.reason == 'graph incomplete after 0.5 s: missing node rig_sim'
    node.destroy_node()


def test_a_node_that_has_not_announced_ready_holds_step_0(context: Any) -> None:
    """The start handshake: a required node that is up but never announces READY keeps the test from starting."""
    fake = FakeLoop(context, answer_until=10**9, announce=False)
    node = _run(context, fake, **{'start.timeout': 0.5})
    final = fake.final()
    assert final is not None and final.state == TestStatus.STATE_ABORTED
    assert final.reason == 'graph incomplete after 0.5 s: missing READY from fake_loop (its inputs matched)'
    assert fake.demands == []  # step 0 was never sent
    node.destroy_node()


def test_without_the_handshake_a_silent_node_is_enough(context: Any) -> None:
    """``start.handshake`` false: for a graph with a node that does not announce (a third-party rig driver)."""
    fake = FakeLoop(context, answer_until=10**9, announce=False)
    node = _run(context, fake, **{'start.handshake': False})
    final = fake.final()
    assert final is not None and final.state == TestStatus.STATE_FINISHED and final.step == 20
    node.destroy_node()


def test_ready_waits_for_every_input_to_match(context: Any) -> None:
    """A node announces READY only once each of its input subscriptions has matched a publisher."""
    fake = FakeLoop(context, answer_until=10**9)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(fake.node)
    try:
        assert not spin_until(executor, lambda: fake.ready.announced, timeout=0.5)
        assert sorted(fake.ready.unmatched()) == ['displacement_demand', 'numerical_state']
        demand = fake.node.create_publisher(DisplacementDemand, 'displacement_demand', loop_qos())
        assert not spin_until(executor, lambda: fake.ready.announced, timeout=0.5)
        assert fake.ready.unmatched() == ['numerical_state']
        state = fake.node.create_publisher(NumericalState, 'numerical_state', loop_qos())
        assert spin_until(executor, lambda: fake.ready.announced, timeout=10.0)
        assert spin_until(executor, lambda: any(s.state == TestStatus.STATE_READY for s in fake.statuses),
                          timeout=10.0)
        ready = next(s for s in fake.statuses if s.state == TestStatus.STATE_READY)
        assert ready.node == '/fake_loop'
        fake.node.destroy_publisher(demand)
        fake.node.destroy_publisher(state)
    finally:
        executor.shutdown()
        fake.node.destroy_node()
