"""``transfer`` node: displacement demand -> actuator command through the selected compensator.

Subscribes ``displacement_demand`` (step j) and ``physical_feedback`` (step j-1),
publishes ``actuator_command`` (step j). Every command is held within the rig's stroke and
speed (``limits.*``, :mod:`rtht_transfer.limiter`; clamped commands are counted in
``timing``, persistent clamping aborts). A non-finite demand or command is never
published: the node reports the test aborted with the reason instead.
"""

from __future__ import annotations

from typing import Any

from rtht_common import cdr
from rtht_common.errors import ConfigError
from rtht_common.loop_node import LoopNode, LoopOutput, open_part
from rtht_common.process import run_node
from rtht_common.stamps import from_time_msg
from rtht_common.step import TRANSFER_INPUTS, transfer_update
from rtht_common.topics import ACTUATOR_COMMAND
from rtht_transfer.config import PARAMETERS, apply_changes, build_core, check_model


class TransferNode(LoopNode):
    """Thin node around :class:`rtht_transfer.compensator.TransferSystem`."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('transfer', PARAMETERS, TRANSFER_INPUTS, trigger='demand', **kwargs)
        self.core = build_core(self.values)
        # Composed: the loop's publisher process is the one publisher of the loop topics.
        self.part = None if self.intra_process else open_part(self, str(self.values['record.part']),
                                                              (ACTUATOR_COMMAND,), realtime=self.realtime)
        self._publisher = (None if self.intra_process
                           else LoopOutput(self, ACTUATOR_COMMAND, self.writer_qos, self.part))

    def check_parameters(self, values: dict[str, Any]) -> str | None:
        try:
            check_model(values)
        except ConfigError as error:
            return str(error)
        return None

    def on_parameters_changed(self, changed: dict[str, Any]) -> None:
        apply_changes(self.core, self.values, changed)
        self.get_logger().info('changed: ' + ', '.join(f'{k}={v}' for k, v in changed.items()))

    def on_step(self, step: int, inputs: dict[str, Any]) -> None:
        demand = inputs['demand']
        command = transfer_update(self.core, step, demand, inputs['feedback'])
        self.publish_command(step, demand.header.stamp, command)

    def publish_command(self, step: int, stamp: Any, command: Any) -> None:
        """``actuator_command[step]`` of the core's ``command``."""
        if self.core.limiter is not None:
            self.timing.clamped_commands = self.core.limiter.clamped
        self._publisher.publish(cdr.command(from_time_msg(stamp), step, command.x, command.force_feedforward))

def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run rtht_transfer transfer_node``."""
    return run_node(TransferNode, args)
