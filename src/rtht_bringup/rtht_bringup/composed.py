"""``composed_node``: the four loop nodes in one process, with intra-process delivery (``rtht run --composed``).

rclcpp gives C++ nodes in one process intra-process communication; rclpy has none, and
every edge of the loop through DDS cost the composed graph most of its time (0.08x the pure
step in lockstep, several periods of latency in real time). Here the nodes keep what is
theirs -- parameters (``ros2 param set /passivity b`` works as before), topics, services,
the start handshake, the safe state -- and :class:`ComposedLoop` runs the step:

* **on one clock thread** (:class:`rtht_common.scheduler.ClockThread`, the numerical node's
  ``timing.*``): each tick is :class:`rtht_common.step.TickedLoop`'s -- the rig's reading of
  step ``k-1``, the passivity phase, the numerical step ``k-1 -> k``, then sample ``k`` and
  command ``k`` -- with the samples handed over directly. In real time the ticks are due on
  absolute deadlines, so the rig's hold is phase-aligned with the clock (as on the paper's
  single real-time target) and the loop latency is one period; in lockstep they run as fast
  as they go. The calls to the cores are the lockstep loop's, in its order: the same numbers;
* **DDS off the critical path**: each tick's samples go into a queue that a publisher thread
  drains right after the tick (woken by :class:`~rtht_common.scheduler.TickSignal`), publishing
  every loop topic with the content and stamps the separate nodes publish, for the readers
  outside the process (the recorder, ``ros2 topic echo``). A slow reader delays no step; in
  lockstep, where nothing else paces the loop, the clock waits while the queue holds more
  than :data:`LOCKSTEP_BACKLOG` steps (so a run cannot outgrow memory or the readers' history);
* **parameters at a step boundary**: a node's run-time change (``b``, ``enabled``, the
  compensator's gains) is queued by the executor thread and applied by the clock thread
  before its next tick, so no core is changed in the middle of a step;
* **the end**: FINISHED, or ABORTED with the name of the node whose core refused (as that
  node would report it), goes out on ``test_status`` after the samples before it; every node
  then ends as in the separate graph (the rig holds safe).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from rtht_common.process import run_nodes
from rtht_common.scheduler import Privileges, TickSignal, apply_privileges
from rtht_common.stamps import stamp_ns, to_time_msg
from rtht_common.status import unexpected
from rtht_common.step import LoopFault, Tick, TickedLoop
from rtht_msgs.msg import TestStatus
from rtht_numerical.node import NumericalNode
from rtht_passivity.node import PassivityNode
from rtht_rig_sim.node import RigSimNode
from rtht_transfer.node import TransferNode

#: Lockstep: most ticks queued for the publisher thread before the clock waits for it.
LOCKSTEP_BACKLOG = 2000


class ComposedLoop:
    """Drives the cores of the four in-process nodes on the numerical node's clock thread."""

    def __init__(self, numerical: NumericalNode, transfer: TransferNode, rig: RigSimNode,
                 passivity: PassivityNode) -> None:
        self.numerical = numerical
        self.transfer = transfer
        self.rig = rig
        self.passivity = passivity
        self._boundary: deque[Callable[[], None]] = deque()  # changes for the next step boundary
        self._boundary_lock = threading.Lock()
        self._outbox: deque[tuple[Any, ...]] = deque()
        self._signal = TickSignal()
        self._published = threading.Event()  # the publisher thread made room (lockstep backlog)
        self._made_at: dict[int, float] = {}  # step -> monotonic time its command was made
        self._ticks: TickedLoop | None = None
        self._running = False
        self._closing = False
        self._publisher = threading.Thread(target=self._publish_loop, name='rtht-publisher', daemon=True)
        for node in (transfer, rig, passivity):
            node.defer = self.at_step_boundary
        numerical.driver = self

    # -- executor thread ----------------------------------------------------------
    def at_step_boundary(self, change: Callable[[], None]) -> None:
        """Apply ``change`` to a core before the next tick (at once when the clock is not running)."""
        with self._boundary_lock:
            if self._running:
                self._boundary.append(change)
                return
        change()

    def start(self, numerical: NumericalNode) -> None:
        """The start gate opened (the numerical node's ``_start``): start the clock and the publisher."""
        self._ticks = TickedLoop(numerical=numerical.core, transfer=self.transfer.core, rig=self.rig.core,
                                 passivity=self.passivity.core, steps=numerical.total_steps)
        self._running = True
        numerical.clock = numerical.make_clock(self._period, self._record)
        self._publisher.start()
        numerical.clock.start()

    def close(self) -> None:
        """Stop the clock thread and publish what it left (shutdown: Ctrl-C, SIGTERM)."""
        clock = self.numerical.clock
        if clock is not None:
            clock.stop()
        self._end_boundary()
        self._closing = True
        self._signal.set()
        if self._publisher.is_alive():
            self._publisher.join(5.0)

    # -- clock thread -------------------------------------------------------------
    def _period(self, index: int) -> bool:
        numerical = self.numerical
        ticks = self._ticks
        if numerical.state != numerical.RUNNING or ticks is None:
            return self._end_boundary()
        while self._boundary:
            self._boundary.popleft()()
        if not numerical.realtime:
            while len(self._outbox) > LOCKSTEP_BACKLOG and not self._closing:
                self._published.wait(0.1)
                self._published.clear()
        try:
            tick = ticks.tick(index)
        except LoopFault as fault:
            gain = self.passivity.core.gain_in_force
            if fault.node == 'transfer' and ticks.closed is not None:  # step k-1 was completed first
                self._outbox.append(('tick', Tick(index, ticks.closed, None), gain))
            self._outbox.append(('tick', Tick(index, fault.record, None), gain))
            self._end(TestStatus.STATE_ABORTED, fault.record.step, f'step {fault.record.step}: {fault.error}',
                      node=fault.node)
            return self._end_boundary()
        except Exception as error:  # noqa: BLE001 - any bug must end the test, named, not stall it
            self._end(TestStatus.STATE_ABORTED, index, unexpected(index, error), node=None)
            return self._end_boundary()
        now = time.monotonic()
        if tick.closed is not None:
            made = self._made_at.pop(tick.closed.step, None)
            if made is not None:
                numerical.timing.latency(now - made)
        if tick.opened is not None:
            self._made_at[tick.opened.step] = now
        self._outbox.append(('tick', tick, self.passivity.core.gain_in_force))
        self._signal.set()
        if tick.opened is None:
            numerical.state = numerical.FINISHED
            self._end(TestStatus.STATE_FINISHED, numerical.core.step_index, '', node=None)
            return self._end_boundary()
        return True

    def _record(self, index: int, nominal: float | None, started: float, finished: float) -> None:
        self.numerical._record_period(index, nominal, started, finished)  # noqa: SLF001 - the node's own figures

    def _end(self, state: int, step: int, reason: str, *, node: str | None) -> None:
        """Queue the final status after the samples (the publisher thread sends it in order)."""
        self._outbox.append(('end', state, step, reason, node))
        self._signal.set()

    def _end_boundary(self) -> bool:
        """The clock stops: changes queued from now on apply at once; those pending apply now."""
        with self._boundary_lock:
            self._running = False
            pending = list(self._boundary)
            self._boundary.clear()
        for change in pending:
            change()
        return False

    # -- publisher thread ---------------------------------------------------------
    def _publish_loop(self) -> None:
        clock = self.numerical.clock
        if clock is not None and clock.privileges.priority > 1:
            # Just below the clock: a publisher thread preempted by another process while it holds the
            # GIL would hold the clock thread off for a scheduler time slice (milliseconds).
            apply_privileges(Privileges(priority=clock.privileges.priority - 1), self.numerical.get_logger().warning)
        while True:
            self._signal.wait(0.05)
            while self._outbox:
                self._publish(self._outbox.popleft())
                self._published.set()
            clock = self.numerical.clock
            if self._closing or (clock is not None and not clock.running and not self._outbox
                                 and self.numerical.state != self.numerical.RUNNING):
                return

    def _publish(self, item: tuple[Any, ...]) -> None:
        numerical = self.numerical
        if item[0] == 'end':
            _, state, step, reason, node = item
            if state == TestStatus.STATE_FINISHED:
                numerical._publish_status(state, step)  # noqa: SLF001
                numerical._publish_timing()  # noqa: SLF001
                numerical.get_logger().info(f'test finished after {step} steps')
            else:
                numerical._abort(reason, node=node)  # noqa: SLF001
            return
        _, tick, gain = item
        now = time.monotonic()
        closed, opened = tick.closed, tick.opened
        if closed is not None and closed.reading is not None:
            stamp = self._stamp(closed.step)
            self.rig.publish_feedback(closed.step, closed.step, stamp, closed.reading)
            self.rig.timing.step_done(now)
            if closed.energy is not None and closed.damper_rate is not None:
                self.passivity.publish_energy(closed.step, stamp, closed.energy, closed.damper_rate,
                                              closed.sample.damper_force, gain)
                self.passivity.timing.step_done(now)
        if opened is not None:
            numerical.publish_sample(opened.sample)
            if opened.command is not None:
                self.transfer.publish_command(opened.step, self._stamp(opened.step), opened.command)
                self.transfer.timing.step_done(now)
        elif closed is not None and closed.reading is None and closed.command is None:
            numerical.publish_sample(closed.sample)  # a step refused before its command: its sample still counts

    def _stamp(self, step: int) -> Any:
        return to_time_msg(stamp_ns(self.numerical._epoch_ns, step, self.numerical.rate))  # noqa: SLF001


def _composed_nodes() -> list[Callable[[], Any]]:
    """The four nodes, intra-process, and the loop that drives them (made when the last is)."""
    made: dict[str, Any] = {}

    def factory(name: str, cls: type) -> Callable[[], Any]:
        def build() -> Any:
            node = cls(intra_process=True)
            made[name] = node
            if len(made) == 4:
                loop = ComposedLoop(made['numerical'], made['transfer'], made['rig_sim'], made['passivity'])
                node.close = loop.close  # run_nodes closes the nodes on shutdown: the clock first
            return node
        return build

    return [factory('rig_sim', RigSimNode), factory('passivity', PassivityNode), factory('transfer', TransferNode),
            factory('numerical', NumericalNode)]


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run rtht_bringup composed_node``."""
    return run_nodes(_composed_nodes(), args)
