"""``rig_sim`` node: the simulated actuator, specimen and sensors.

Subscribes ``actuator_command`` (step j), integrates the rig over one loop period
and publishes ``physical_feedback`` (step j: encoder ``x``, load-cell ``f``). A real
rig's driver node would publish the same topic. The displacement interlock and a
non-finite command end the test with ``test_status`` ABORTED and the reason.
"""

from __future__ import annotations

from typing import Any

from rtht_common.lockstep_node import LockstepNode
from rtht_common.process import run_node
from rtht_common.step import RIG_INPUTS, rig_update
from rtht_common.topics import PHYSICAL_FEEDBACK
from rtht_msgs.msg import PhysicalFeedback
from rtht_rig_sim.config import PARAMETERS, build_core


class RigSimNode(LockstepNode):
    """Thin node around :class:`rtht_rig_sim.rig.Rig`."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('rig_sim', PARAMETERS, RIG_INPUTS, **kwargs)
        self.core = build_core(self.values)
        self._kinematic = self.values['actuator.model'] != 'servo'
        self._warned_feedforward = False
        self._publisher = self.create_publisher(PhysicalFeedback, PHYSICAL_FEEDBACK, self.qos)
        self.get_logger().info(
            f'actuator {self.values["actuator.model"]}, specimen {self.values["specimen.model"]}, '
            f'{self.core.substeps} internal steps per sample')

    def on_step(self, step: int, inputs: dict[str, Any]) -> None:
        command = inputs['command']
        if self._kinematic and command.force_feedforward != 0.0 and not self._warned_feedforward:
            self._warned_feedforward = True
            self.get_logger().warning(
                'force feed-forward ignored: the actuator model imposes position (use actuator.model=servo)')
        reading = rig_update(self.core, step, command)
        msg = PhysicalFeedback()
        msg.header.stamp = command.header.stamp
        msg.step = step
        msg.x = reading.x
        msg.f = reading.f
        self._publisher.publish(msg)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run rtht_rig_sim rig_sim_node``."""
    return run_node(RigSimNode, args)
