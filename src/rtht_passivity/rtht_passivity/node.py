"""``passivity`` node: energy observer and variable virtual damper (paper section 2.1).

Subscribes ``physical_feedback`` and ``numerical_state`` (step j), publishes
``passivity_damping`` (``c_D[j]``) and ``energy`` (step j). ``b`` and ``enabled``
can be changed while a test runs (``ros2 param set passivity b 25.0``); the change
takes effect at the next step and the ``energy`` messages carry the gain in force.
"""

from __future__ import annotations

from typing import Any

from rtht_common import cdr
from rtht_common.loop_node import LoopNode, LoopOutput, open_part
from rtht_common.process import run_node
from rtht_common.stamps import from_time_msg
from rtht_common.step import AT_REST, PASSIVITY_INPUTS, passivity_update
from rtht_common.topics import ENERGY, PASSIVITY_DAMPING
from rtht_passivity.config import PARAMETERS, build_core


class PassivityNode(LoopNode):
    """Thin node around :class:`rtht_passivity.observer.PassivityController` (``method: paper``) or
    :class:`rtht_passivity.observer.TimeDomainPassivity` (``method: po_pc``)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('passivity', PARAMETERS, PASSIVITY_INPUTS, trigger='state', wait_for=('feedback',), **kwargs)
        self.core = build_core(self.values)
        if self.values['method'] == 'po_pc':
            self.get_logger().info(f'method po_pc (time-domain passivity): no gain acts, b = {self.values["b"]:g} '
                                   'is ignored')
        if not self.intra_process:  # composed: the loop's publisher process publishes them
            self.part = open_part(self, str(self.values['record.part']), (PASSIVITY_DAMPING, ENERGY),
                                  realtime=self.realtime)
            self._damping_publisher = LoopOutput(self, PASSIVITY_DAMPING, self.writer_qos, self.part)
            # no node of the loop reads the energy: on DDS only for a reader (the recorder without a part, a view)
            self._energy_publisher = LoopOutput(self, ENERGY, self.writer_qos, self.part, on_demand=True)

    def on_parameters_changed(self, changed: dict[str, Any]) -> None:
        if 'b' in changed:
            self.core.set_gain(float(changed['b']))
            if self.values['method'] == 'po_pc':
                self.get_logger().info(f'b = {changed["b"]:g} is ignored under method po_pc')
            else:
                self.get_logger().info(f'gain b = {changed["b"]:g} N s/(J m) from the next step')
        if 'enabled' in changed:
            self.core.enabled = bool(changed['enabled'])
            self.get_logger().info(f'passivity control {"enabled" if changed["enabled"] else "disabled"}')

    def on_step(self, step: int, inputs: dict[str, Any]) -> None:
        state = inputs['state']
        energy, damper_rate = passivity_update(self.core, inputs['feedback'] or AT_REST, state)
        self.publish_energy(step, state.header.stamp, energy, damper_rate, state.damper_force, self.core.gain_in_force)

    def publish_energy(self, step: int, stamp: Any, energy: Any, damper_rate: float, damper_force: float,
                       gain: float) -> None:
        """``passivity_damping[step]`` and ``energy[step]`` with the ``gain`` in force at that step."""
        nanoseconds = from_time_msg(stamp)
        self._damping_publisher.publish(cdr.damping(nanoseconds, step, damper_rate))
        self._energy_publisher.publish(cdr.energy(nanoseconds, step, energy.e_physical, energy.e_numerical,
                                                  energy.delta_e, damper_rate, damper_force, gain,
                                                  energy.carried_energy))

def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run rtht_passivity passivity_node``."""
    return run_node(PassivityNode, args)
