"""``rig_driver``: a skeleton of the node that connects a real actuator to the hybrid-test graph.

Copy this package to drive your rig: keep the node, replace :mod:`rtht_rig_driver.plant` with
your hardware's I/O. It uses only ``rclpy``, ``rtht_msgs`` and ``std_srvs``, and spells out every
part of the contract ``rig_sim`` keeps (``docs/rig-driver.md``); the integration tests run it in
place of ``rig_sim`` (``tests/test_rig_driver.py``), so the contract cannot drift from the code.

The contract, in the order a test meets it:

1. **Topics and QoS.** Subscribe ``actuator_command`` (``rtht_msgs/ActuatorCommand``: ``step``,
   ``x`` (m), ``force_feedforward`` (N)); publish ``physical_feedback`` (``PhysicalFeedback``:
   ``step``, ``command_step``, ``x`` (m), ``f`` (N)). Both reliable, transient local, keep last
   20000 (:func:`loop_qos`). ``test_status`` (``TestStatus``) reliable, transient local, keep last
   1000, both ways.
2. **The start handshake.** Once the command subscription has matched a publisher, publish
   ``test_status`` READY once, with ``node`` = this node's fully qualified name. The numerical
   node starts the test only when every node of its ``start.required_nodes`` has (add yours).
3. **Each step.** For the command of step ``j``: hold it over one loop period, sample the
   sensors at the period's end and publish feedback ``step = j``, ``command_step = j`` (the
   command that was held), ``header.stamp`` = the command's stamp (test start + j / rate). One
   feedback per command, in order. A non-finite command never reaches the actuator.
4. **Faults.** An interlock of yours (here: the stroke ``limits.displacement``) or a bad command
   ends the test: publish ``test_status`` ABORTED with your node name and the reason, and go safe.
5. **The end.** On any FINISHED or ABORTED ``test_status`` (any node's), stop acting on commands
   and go to the safe state: hold the last position (a real rig also ramps its force to zero).
   Leave it only on an explicit ``~/reset`` (``std_srvs/srv/Trigger``), never by itself.
6. **Timing.** In lockstep the loop waits for your feedback (no deadline); in real time the
   numerical node sends each demand at its deadline and expects the feedback within the period.
"""

from __future__ import annotations

import math
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rtht_msgs.msg import ActuatorCommand, PhysicalFeedback, TestStatus
from rtht_rig_driver.plant import LagPlant


def loop_qos() -> QoSProfile:
    """QoS of the loop topics (``actuator_command``, ``physical_feedback``)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def status_qos() -> QoSProfile:
    """QoS of ``test_status``."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _positive(description: str, unit: str) -> ParameterDescriptor:
    return ParameterDescriptor(description=f'{description} [{unit}] (> 0)', read_only=True,
                               floating_point_range=[FloatingPointRange(from_value=1e-9, to_value=1e9)])


class RigDriverNode(Node):
    """The skeleton driver (see the module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('rig_driver', **kwargs)
        self.rate = float(self.declare_parameter('rate', 1000.0, _positive('Loop rate', 'Hz')).value)
        tau = float(self.declare_parameter('plant.time_constant', 0.002,
                                           _positive('Actuator time constant', 's')).value)
        stiffness = float(self.declare_parameter('plant.stiffness', 20000.0,
                                                 _positive('Specimen stiffness', 'N/m')).value)
        self.limit = float(self.declare_parameter('limits.displacement', 0.05,
                                                  _positive('Interlock: stroke', 'm')).value)
        self.plant = LagPlant(tau=tau, stiffness=stiffness, period=1.0 / self.rate)
        self.ended = False  # the test ended: the safe state holds until ~/reset
        self.expected_step = 0
        self.feedback = self.create_publisher(PhysicalFeedback, 'physical_feedback', loop_qos())
        self.status = self.create_publisher(TestStatus, 'test_status', status_qos())
        self.commands = self.create_subscription(ActuatorCommand, 'actuator_command', self.on_command, loop_qos())
        self.create_subscription(TestStatus, 'test_status', self.on_status, status_qos())
        from std_srvs.srv import Trigger

        self.create_service(Trigger, '~/reset', self.on_reset)
        self.announced = False
        self.ready_timer = self.create_timer(0.05, self.announce_ready)

    def announce_ready(self) -> None:
        """The handshake: READY once the command subscription has matched its publisher."""
        if self.announced or self.commands.get_publisher_count() < 1:
            return
        self.announced = True
        self.ready_timer.cancel()
        self.publish_status(TestStatus.STATE_READY, 0, '')

    def on_command(self, command: ActuatorCommand) -> None:
        """One step: hold the command over the period, publish the reading at its end."""
        if self.ended:
            return  # safe state: commands are not acted on
        step = int(command.step)
        if step != self.expected_step:
            self.abort(step, f'command of step {step} where step {self.expected_step} was due (lost or repeated)')
            return
        if not (math.isfinite(command.x) and math.isfinite(command.force_feedforward)):
            self.abort(step, f'non-finite actuator command at step {step} (x={command.x!r}); refused, actuator held')
            return
        reading = self.plant.apply(command.x)
        if abs(reading.x) > self.limit:
            self.abort(step, f'displacement limit {self.limit:g} m exceeded at step {step}: x_P = {reading.x:.6g} m')
            return
        feedback = PhysicalFeedback(step=step, command_step=step, x=reading.x, f=reading.f)
        feedback.header.stamp = command.header.stamp
        self.feedback.publish(feedback)
        self.expected_step = step + 1

    def on_status(self, status: TestStatus) -> None:
        if status.state in (TestStatus.STATE_FINISHED, TestStatus.STATE_ABORTED) and not self.ended:
            self.go_safe(f'the test ended ({status.node}: {status.reason or "finished"})')

    def abort(self, step: int, reason: str) -> None:
        """A fault of this rig: ABORTED with the reason, for every node; then the safe state."""
        self.publish_status(TestStatus.STATE_ABORTED, step, reason)
        self.go_safe(reason)

    def go_safe(self, why: str) -> None:
        """Hold the last position; a real rig also ramps its drive force to zero here."""
        self.ended = True
        self.get_logger().warning(f'safe state, holding x = {self.plant.x:.6g} m: {why}')

    def on_reset(self, request: Any, response: Any) -> Any:
        """``~/reset``: re-arm for a new test (only after the end of one)."""
        response.success = self.ended
        if self.ended:
            self.ended, self.expected_step = False, 0
            self.plant.x = 0.0
            self.announced = False
            self.ready_timer.reset()
            response.message = 're-armed at rest'
        else:
            response.message = 'the test is running: nothing to reset'
        return response

    def publish_status(self, state: int, step: int, reason: str) -> None:
        status = TestStatus(state=state, step=step, node=self.get_fully_qualified_name() if state ==
                            TestStatus.STATE_READY else self.get_name(), reason=reason)
        status.header.stamp = self.get_clock().now().to_msg()
        self.status.publish(status)


def main(args: list[str] | None = None) -> None:
    """``ros2 run rtht_rig_driver rig_driver_node`` (the Jazzy main)."""
    rclpy.init(args=args)
    node = RigDriverNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
