"""``rig_sim`` node: the simulated actuator, specimen and sensors.

Lockstep: subscribes ``actuator_command`` (step j), integrates the rig over one loop
period and publishes ``physical_feedback`` (step j: encoder ``x``, load-cell ``f``).
Realtime, ``timing.hold`` arrival (the default): it integrates one period as each command
arrives and publishes the reading at once -- the lockstep loop run in time, the rig's hold
being the clock's period (the numerical node publishes each demand at its deadline).
``timing.hold`` clock: it behaves like hardware on its own clock -- from the first command
on, a wall-clock timer integrates the physics over each period with the newest command
held (catching up after a late tick) and samples the sensors on its own clock;
``command_step`` says which command was held. In the composed loop (``intra_process``) the
clock thread calls the core at each deadline, phase-aligned with the numerical clock, and
this node only owns the parameters, the topic and the safe state. A real rig's driver node
would publish the same topic. The interlocks
(stroke, speed, acceleration, peak force) and a non-finite command end the test with
``test_status`` ABORTED and the reason.

Whenever the test ends -- an interlock here, an abort anywhere, the watchdog (no command for
``watchdog.periods``, even with every other node gone), or the end of the test -- the rig
goes to its safe state: it holds the last safe position and ramps its feed-forward force to
zero over ``safety.ramp_time``. It leaves the safe state only on an explicit reset
(``ros2 service call /rig_sim/reset std_srvs/srv/Trigger``), which re-arms it for a new test.
"""

from __future__ import annotations

import time
from typing import Any

from rtht_common import cdr
from rtht_common.loop_node import LoopNode, LoopOutput, open_part
from rtht_common.process import run_node
from rtht_common.stamps import from_time_msg, stamp_ns
from rtht_common.step import RIG_INPUTS, rig_update
from rtht_common.timing import PeriodSchedule
from rtht_common.topics import PHYSICAL_FEEDBACK
from rtht_rig_sim.config import PARAMETERS, build_core


class RigSimNode(LoopNode):
    """Thin node around :class:`rtht_rig_sim.rig.Rig`."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('rig_sim', PARAMETERS, RIG_INPUTS, trigger=None, **kwargs)
        self.hold = str(self.values['timing.hold'])
        self._own_clock = self.realtime and self.hold == 'clock' and not self.intra_process
        if self.realtime and not self._own_clock:
            self.trigger = 'command'  # act on each command as it arrives
        self.core = build_core(self.values)
        self._kinematic = self.values['actuator.model'] != 'servo'
        self._warned_feedforward = False
        # Composed: the loop's publisher process is the one publisher of the loop topics.
        self.part = None if self.intra_process else open_part(self, str(self.values['record.part']),
                                                              (PHYSICAL_FEEDBACK,), realtime=self.realtime)
        self._publisher = (None if self.intra_process
                           else LoopOutput(self, PHYSICAL_FEEDBACK, self.writer_qos, self.part))
        self.get_logger().info(
            f'actuator {self.values["actuator.model"]}, specimen {self.values["specimen.model"]}, '
            f'{self.core.substeps} internal steps per sample')
        self._schedule: PeriodSchedule | None = None
        self._applied: Any = None  # realtime: the command held over the current period
        if self._own_clock:
            self._period_timer = self.create_timer(1.0 / self.rate, self._realtime_tick)
        self._hold_timer: Any = None
        from std_srvs.srv import Trigger

        self.create_service(Trigger, '~/reset', self._reset)

    def _realtime_tick(self) -> None:
        """Integrate every period that is due, each with the command held over it.

        Like a servo controller sampling its command input: a command that arrives during a
        period acts from the next period on (zero-order hold at the rig's own rate), and the
        sensors are read at the end of each period.
        """
        if self.stopped or self.latest.get('command') is None:
            return
        if self._schedule is None:  # the first command starts the rig's clock
            first = self.latest['command']
            self._schedule = PeriodSchedule(rate=self.rate, start=time.monotonic())
            self._epoch_ns = from_time_msg(first.header.stamp) - round(int(first.step) * 1e9 / self.rate)
            self._applied = first
        schedule = self._schedule
        for _ in range(schedule.due(time.monotonic())):
            period = schedule.next_period
            started = time.monotonic()
            if not self._run_step(period, {'command': self._applied}):
                return
            schedule.next_period += 1
            newest = self.latest['command']
            if int(newest.step) != period + 1:
                self.timing.late(step=period + 1)  # the next period holds another command than lockstep's
            self._applied = newest
            self.timing.period(nominal=schedule.nominal(period), started=started, finished=time.monotonic())

    def on_end(self) -> None:
        timer = getattr(self, '_period_timer', None)
        if timer is not None:
            timer.cancel()
        self.defer(self.core.enter_safe_state)  # composed: at the step boundary, the clock thread stopped
        self.get_logger().warning(
            f'safe state: holding x = {self.core.safe_command:.6g} m, feed-forward ramped to zero over '
            f'{self.values["safety.ramp_time"]:g} s; reset with ros2 service call {self.get_fully_qualified_name()}'
            '/reset std_srvs/srv/Trigger')
        if self._hold_timer is None and float(self.values['safety.ramp_time']) > 0.0:
            self._hold_timer = self.create_timer(1.0 / self.rate, self._hold)

    def _hold(self) -> None:
        """Safe state: hold the position while the feed-forward ramps down (then the hold is passive)."""
        _, force = self.core.hold(1.0 / self.rate)
        if force == 0.0 and self._hold_timer is not None:
            self._hold_timer.cancel()
            self.destroy_timer(self._hold_timer)
            self._hold_timer = None

    def _reset(self, request: Any, response: Any) -> Any:
        """``~/reset``: leave the safe state and re-arm for a new test (never automatic)."""
        if not self.stopped:
            response.success = False
            response.message = 'the test is running: nothing to reset'
            return response
        if self._hold_timer is not None:  # the ended test's feed-forward ramp: it would hold the new core safe
            self._hold_timer.cancel()
            self.destroy_timer(self._hold_timer)
            self._hold_timer = None
        self.core = build_core(self.values)
        self._reset_loop()
        self._schedule = None
        self._applied = None
        if self._own_clock:
            self._period_timer = self.create_timer(1.0 / self.rate, self._realtime_tick)
        response.success = True
        response.message = 'rig re-armed at rest: it takes part in the next test'
        self.get_logger().info(response.message)
        return response

    def on_step(self, step: int, inputs: dict[str, Any]) -> None:
        command = inputs['command']
        if self._kinematic and command.force_feedforward != 0.0 and not self._warned_feedforward:
            self._warned_feedforward = True
            self.get_logger().warning(
                'force feed-forward ignored: the actuator model imposes position (use actuator.model=servo)')
        reading = rig_update(self.core, step, command)
        nanoseconds = (stamp_ns(self._epoch_ns, step, self.rate) if self._own_clock
                       else from_time_msg(command.header.stamp))
        self.publish_feedback(step, int(command.step), nanoseconds, reading)

    def publish_feedback(self, step: int, command_step: int, nanoseconds: int, reading: Any) -> None:
        """``physical_feedback[step]``, stamped ``nanoseconds``, of the core's ``reading``."""
        self._publisher.publish(cdr.feedback(nanoseconds, step, reading.x, reading.f, command_step))

def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run rtht_rig_sim rig_sim_node``."""
    return run_node(RigSimNode, args)
