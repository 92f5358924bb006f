"""``numerical`` node: the numerical substructure and the clock of the loop.

Lockstep (``timing.mode`` lockstep, the default): publishes ``displacement_demand`` and
``numerical_state`` for step j, waits for ``physical_feedback`` and ``passivity_damping``
of step j, advances to j+1, and so on for ``round(duration * rate)`` steps. Realtime:
a clock thread (:class:`rtht_common.scheduler.ClockThread`, absolute deadlines, not an
rclpy timer) runs period k at ``start + k / rate`` -- it advances with the newest ``f_P`` and
``c_D`` it holds and publishes step k at its deadline -- running late periods back to back,
so the test keeps the wall clock; an input that is not the sample lockstep would use
(feedback and damping of step k-1) is counted late with its step, and the loop latency
(demand published -> the feedback that answers it received) is measured. In the composed
loop (``intra_process``) this node owns the parameters, topics and start gate, and
:class:`rtht_bringup.composed.ComposedLoop` drives all four cores on that clock thread.
It publishes ``test_status``: RUNNING at the start and every ``status_interval`` steps, then FINISHED, or ABORTED with a
reason when a step stalls longer than ``lockstep.timeout``, an input is not
finite, or the graph is incomplete at start-up. Step 0 is sent once the nodes of
``start.required_nodes`` are up, have announced READY (each of their inputs matched:
``start.handshake``, :mod:`rtht_common.handshake`) and every loop topic of this node is matched.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from rtht_common import cdr
from rtht_common.errors import RthtError
from rtht_common.guard import InputGuard
from rtht_common.handshake import ready_name
from rtht_common.lockstep import LockstepError, LockstepJoin
from rtht_common.loop_node import (
    LoopOutput,
    answered_step,
    crowded_input,
    open_part,
    screen,
    subscribe_inputs,
)
from rtht_common.parameters import ParameterNode, declare_parameters
from rtht_common.process import run_node
from rtht_common.qos import loop_qos, status_qos
from rtht_common.scheduler import ClockThread, Privileges
from rtht_common.stamps import stamp_ns
from rtht_common.status import status_message, timing_message, unexpected
from rtht_common.step import AT_REST, NUMERICAL_INPUTS, numerical_update, offsets
from rtht_common.timing import TimingMonitor
from rtht_common.topics import (
    ACTUATOR_COMMAND,
    DISPLACEMENT_DEMAND,
    ENERGY,
    FIELDS,
    LOOP_TOPICS,
    NUMERICAL_STATE,
    PASSIVITY_DAMPING,
    PHYSICAL_FEEDBACK,
    TEST_STATUS,
    TIMING,
)
from rtht_msgs.msg import TestStatus, Timing
from rtht_numerical.config import PARAMETERS, build_core, total_steps

_SOURCES = {'feedback': f'{PHYSICAL_FEEDBACK} (from rig_sim)',
            'damping': f'{PASSIVITY_DAMPING} (from passivity)'}
#: How often (s) the node's executor looks at the test: the start gate, a stall, the clock thread's error.
LOOK = 0.05
#: How often (s) it looks while a composed real-time test runs: its progress status, a second graph, the clock
#: thread's error. There every look wakes the executor thread, which then holds the GIL the clock thread needs
#: at its next deadline: at 4096 Hz (priority 50) the looks every 50 ms showed as bursts of late periods
#: every 50 ms (20 s runs beside the bare clock thread, alternately: +5.97, +6.08, +2.13 points of overruns
#: with :data:`LOOK` and the idle nodes' timers and subscriptions, +1.57, +1.18, +6.03 without; docs/real-time.md).
COMPOSED_LOOK = 0.5


class NumericalNode(ParameterNode):
    """Thin node around :class:`rtht_numerical.substructure.NumericalSubstructure`."""

    WAITING, RUNNING, FINISHED, ABORTED = 'waiting', 'running', 'finished', 'aborted'

    def __init__(self, *, intra_process: bool = False, bus: Any = None, **kwargs: Any) -> None:
        super().__init__('numerical', **kwargs)
        self.intra_process = intra_process
        #: A site's in-process edges (:class:`rtht_common.local.LocalBus`: site A's state and damping), or None.
        self.bus = bus
        #: Composed: the loop that drives the cores once the start gate opens (it sets itself here).
        self.driver: Any = None
        self.clock: ClockThread | None = None
        self.values = declare_parameters(self, PARAMETERS)
        self.rate = float(self.values['rate'])
        self.mode = str(self.values['timing.mode'])
        self.realtime = self.mode == 'realtime'
        self.timing = TimingMonitor(rate=self.rate, mode=self.mode)
        self.core = build_core(self.values)
        self.total_steps = total_steps(self.values)
        self.join = LockstepJoin(offsets(NUMERICAL_INPUTS))
        self.guard = InputGuard({stream: FIELDS[each.topic] for stream, each in NUMERICAL_INPUTS.items()},
                                max_consecutive=10, ordered=self.realtime)
        self.state = self.WAITING
        self.reason = ''
        qos = loop_qos(self.mode, str(self.values['qos.reliability']))
        self.part = None
        if not intra_process:  # composed: the loop's publisher process is the one publisher of the loop topics
            self.part = open_part(self, str(self.values['record.part']), (DISPLACEMENT_DEMAND, NUMERICAL_STATE),
                                  realtime=self.realtime)
            writer_qos = loop_qos(self.mode, str(self.values['qos.reliability']), rate=self.rate)
            self._demand_publisher = LoopOutput(self, DISPLACEMENT_DEMAND, writer_qos, self.part)
            self._state_publisher = LoopOutput(self, NUMERICAL_STATE, writer_qos, self.part)
        self._status_step = 0  # composed: the last step a RUNNING status was published for
        self._status_publisher = self.create_publisher(TestStatus, TEST_STATUS, status_qos())
        self._timing_publisher = self.create_publisher(Timing, TIMING, status_qos())
        #: Composed: ``relay(topic, data)`` takes this node's ``test_status`` and ``timing`` messages (CDR bytes)
        #: to be published by the loop's publisher process, and returns False when it cannot (the clock is not
        #: running, or that process is gone): this node's own publisher then publishes them.
        self.relay: Callable[[str, bytes], bool] | None = None
        self._latest: dict[str, Any] = {}  # realtime: newest sample of each input
        self._sent: dict[int, float] = {}  # demand step -> monotonic time it was published
        self._answered = -1  # newest demand step a feedback has answered
        self._last_feedback = 0.0
        self.create_timer(float(self.values['timing.report_interval']), self._report_while_running)
        self._inputs = {} if intra_process else subscribe_inputs(self, NUMERICAL_INPUTS, qos, self._offer, bus)
        self._ready: set[str] = set()  # fully qualified names of the nodes that announced READY
        self.create_subscription(TestStatus, TEST_STATUS, self._on_status, status_qos())
        self._epoch_ns = 0
        self._created = time.monotonic()
        self._last_progress = self._created
        # Composed: a second publisher of an input topic, as the loop's publisher process found it. It looks in its
        # own process: each look is two graph queries that hold the GIL for 40-150 us here, and in this process
        # the GIL is the clock thread's. Set from the thread that hears that process.
        self.crowded_reason = ''
        #: Composed: the other nodes of this process, each handed every ``test_status`` this node hears (they
        #: subscribe to none: each subscription of the process took each status, on the executor thread, holding
        #: the GIL that the clock thread waits for).
        self.status_listeners: list[Callable[[TestStatus], None]] = []
        self._timer = self.create_timer(LOOK, self._tick)
        model = getattr(self.core, 'model', None)
        if model is not None:  # a linear model (or a ground motion): its modes, and the record
            for line in model.describe().splitlines():
                self.get_logger().info(line.strip())
            ground = getattr(self.core, 'ground', None)
            if ground is not None:
                self.get_logger().info(f'ground motion {ground.describe()}')
                if ground.undersampled:
                    self.get_logger().warning('the record is sampled faster than 1 kHz: the loop samples it '
                                              'by linear interpolation, without an anti-alias filter')
        self.get_logger().info(
            f'{self.total_steps} steps at {self.rate:g} Hz, excitation {self.values["excitation.type"]}; '
            f'waiting for {", ".join(self.values["start.required_nodes"]) or "no node"}')

    # -- start-up ---------------------------------------------------------------
    def _missing_for_start(self) -> list[str]:
        namespace = self.get_namespace()
        present = {f'{ns.rstrip("/")}/{name}' for name, ns in self.get_node_names_and_namespaces()}
        # A required node is named relative to this node's namespace, or in full (another site's).
        required = {name: ready_name(name, namespace) for name in self.values['start.required_nodes']}
        missing = [f'node {name}' for name, qualified in required.items() if qualified not in present]
        if self.intra_process:
            # The composed loop's own edges are direct; its publisher process must be up, and the recorder's
            # READY says that its readers matched.
            missing += [f'a publisher of {topic} (loop_publisher)' for topic in LOOP_TOPICS
                        if self.count_publishers(topic) < 1]
        else:
            for output in (self._demand_publisher, self._state_publisher):
                local = self.bus is not None and self.bus.carries(output.topic)
                if (self.bus.readers(output.topic) if local else output.publisher.get_subscription_count()) < 1:
                    missing.append(f'a subscriber of {output.topic}')
        for topic, subscription in self._inputs.items():  # none in the composed loop: its inputs are direct
            if subscription.get_publisher_count() < 1:  # matched by this node's own reader
                missing.append(f'a publisher of {topic}')
        if self.values['start.handshake']:
            # Only each node knows whether its own readers have matched (rtht_common.handshake).
            missing += [f'READY from {name} (its inputs matched)' for name, qualified in required.items()
                        if qualified in present and qualified not in self._ready]
        # Every loop topic known to the graph must have a reader and a writer, the recorder's
        # included, before step 0: discovery on a loaded machine can take seconds.
        # (A topic with no endpoint at all belongs to another site: with a link, actuator_command.)
        # (The composed loop's own edges are direct: only its outside readers matter, and the recorder's
        # READY covers them.)
        # (energy has no reader in the loop: its publisher's part records it, so a publisher is enough.)
        for topic in LOOP_TOPICS if self.values['start.all_topics'] and not self.intra_process else ():
            publishers, subscribers = self.count_publishers(topic), self.count_subscribers(topic)
            if topic == ENERGY or (self.bus is not None and self.bus.on_demand(topic)):  # no loop reader on DDS
                if publishers < 1:
                    missing.append(f'a publisher of {topic}')
            elif (publishers or subscribers or topic != ACTUATOR_COMMAND) and (publishers < 1 or subscribers < 1):
                missing.append(f'a publisher and a subscriber of {topic}')
        return missing

    def _tick(self) -> None:
        now = time.monotonic()
        if self.state == self.WAITING:
            missing = self._missing_for_start()
            if not missing:
                self._start()
            elif now - self._created > float(self.values['start.timeout']):
                self._abort(f'graph incomplete after {self.values["start.timeout"]:g} s: missing '
                            + ', '.join(missing))
        elif self.state == self.RUNNING and (crowded := self.crowded_reason if self.intra_process
                                             else crowded_input(self, NUMERICAL_INPUTS)):
            self._abort(crowded)
        elif self.state == self.RUNNING and self.clock is not None and self.clock.error is not None:
            self._abort(unexpected(self.core.step_index, self.clock.error))
        elif self.state == self.RUNNING and self.intra_process:
            # The clock thread has no input to wait for (it cannot stall on one); progress is told from here,
            # off its critical path.
            interval = int(self.values['status_interval'])
            reached = self.core.step_index // interval * interval
            if reached > self._status_step:
                self._status_step = reached
                self._publish_status(TestStatus.STATE_RUNNING, reached)
        elif self.state == self.RUNNING and self.realtime:
            limit = float(self.values['timing.max_input_age'])
            if now - self._last_feedback > limit:
                self._abort(f'stalled at step {self.core.step_index}: no {_SOURCES["feedback"]} for '
                            f'{now - self._last_feedback:.3g} s (timing.max_input_age {limit:g} s)')
        elif self.state == self.RUNNING:
            timeout = float(self.values['lockstep.timeout'])
            if now - self._last_progress > timeout:
                waiting = ', '.join(_SOURCES[name] for name in self.join.waiting_for())
                self._abort(f'stalled at step {self.join.next_step}: no {waiting} for {timeout:g} s')

    def _start(self) -> None:
        self._epoch_ns = self.get_clock().now().nanoseconds
        self.state = self.RUNNING
        self._last_progress = time.monotonic()
        self.get_logger().info('graph complete: test running')
        self._publish_status(TestStatus.STATE_RUNNING, 0)
        if self.driver is not None:
            if self.realtime:  # composed: the executor thread looks less often (nothing waits on its looks)
                self._timer.cancel()
                self.destroy_timer(self._timer)
                self._timer = self.create_timer(COMPOSED_LOOK, self._tick)
            self.driver.start(self)
        elif self.realtime:
            self._last_feedback = time.monotonic()
            self.clock = self.make_clock(self._clock_period, self._record_period)
            self.clock.start()
        else:
            self._publish_step()  # lockstep: each step follows when its inputs have arrived

    def make_clock(self, period: Any, record: Any) -> ClockThread:
        """The clock thread of this node's ``timing.*`` (``rate=None`` in lockstep: no schedule)."""
        privileges = Privileges(priority=int(self.values['timing.priority']), cpu=int(self.values['timing.cpu']),
                                lock_memory=bool(self.values['timing.lock_memory']))
        return ClockThread(rate=self.rate if self.realtime else None, period=period, record=record,
                           privileges=privileges, warn=self.get_logger().warning,
                           spin=float(self.values['timing.spin']))

    def _clock_period(self, period: int) -> bool:
        """Period ``k`` on the clock thread: publish step 0 (``k = 0``), or advance ``k-1 -> k``."""
        if self.state != self.RUNNING:
            return False
        if period == 0:
            self._publish_step()
            return True
        return self._realtime_period(period)

    def _record_period(self, period: int, nominal: float | None, started: float, finished: float) -> None:
        """The timing of period ``k``; abort when too many periods overran (judged after the first second).
        The period that ends the test (it only closes the last step) is not one of the test's periods."""
        if self.state == self.FINISHED:
            return
        if nominal is None:
            self.timing.step_done(finished)
            return
        overran = self.timing.period(nominal=nominal, started=started, finished=finished, step=period)
        if overran and self.timing.periods >= self.rate and self.state == self.RUNNING:
            limit = float(self.values['timing.max_overrun_fraction'])
            if self.timing.overrun_fraction > limit:
                self._abort(f'timing degraded: {self.timing.overruns} of {self.timing.periods} periods '
                            f'overran ({100 * self.timing.overrun_fraction:.1f} % > '
                            f'timing.max_overrun_fraction {100 * limit:g} %)')

    def _realtime_period(self, period: int) -> bool:
        """Period ``k``: step ``k-1 -> k`` with the newest inputs held, then publish step ``k``."""
        step = period - 1
        feedback, damping = self._latest.get('feedback'), self._latest.get('damping')
        for held in (feedback, damping):
            if held is None or answered_step(held) != step:
                self.timing.late(step=step)  # not lockstep's sample of step k-1: the newest one holds
            if held is not None:
                self.timing.input_age(max(0, step - answered_step(held)))
        try:
            numerical_update(self.core, feedback or AT_REST, damping or AT_REST)
            return self._after_advance()
        except RthtError as error:
            self._abort(f'step {step}: {error}')
        except Exception as error:  # noqa: BLE001 - any bug must end the test, named, not stall it
            self._abort(unexpected(step, error))
        return False

    def _after_advance(self) -> bool:
        """Finish the test, or publish the next step; return whether the test goes on."""
        self._last_progress = time.monotonic()
        if self.core.step_index >= self.total_steps:
            self.state = self.FINISHED
            self._publish_status(TestStatus.STATE_FINISHED, self.core.step_index)
            self._publish_timing()
            self.get_logger().info(f'test finished after {self.core.step_index} steps')
            return False
        self._publish_step()
        return True

    # -- loop -------------------------------------------------------------------
    def _publish_step(self) -> None:
        self.publish_sample(self.core.sample())
        self._sent[self.core.step_index] = time.monotonic()

    def publish_sample(self, sample: Any) -> None:
        """``displacement_demand`` and ``numerical_state`` of ``sample``, and a RUNNING ``test_status``
        every ``status_interval`` steps. The demand goes first: it starts the loop's critical path
        (transfer, rig, passivity), and a publication costs the writer 15-30 us for each reader
        process (``bench/realtime.py``); the state's readers (passivity, the recorder) need it only
        once the rig's feedback of the same step has come."""
        nanoseconds = stamp_ns(self._epoch_ns, sample.step, self.rate)  # CDR bytes: rtht_common.cdr
        self._demand_publisher.publish(cdr.demand(nanoseconds, sample.step, sample.x, sample.v))
        self._state_publisher.publish(cdr.numerical_state(nanoseconds, sample, sample.dof_x, sample.dof_v))
        if sample.step and sample.step % int(self.values['status_interval']) == 0:
            self._publish_status(TestStatus.STATE_RUNNING, sample.step)

    def _offer(self, stream: str, msg: Any) -> None:
        if self.state != self.RUNNING:
            return
        accepted, abort = screen(self.guard, self.timing, stream, msg, realtime=self.realtime)
        if abort is not None:
            self._abort(abort)
        if not accepted:
            return
        if stream == 'feedback':
            self._feedback_arrived(msg)
        if self.realtime:
            self._latest[stream] = msg
            return
        try:
            self.join.offer(stream, int(msg.step), msg)
        except LockstepError as error:
            self._abort(str(error))
            return
        ready = self.join.pop_ready()
        if ready is None:
            return
        step, inputs = ready
        try:
            numerical_update(self.core, inputs['feedback'], inputs['damping'])
            self.timing.step_done(time.monotonic())
            self._after_advance()
        except RthtError as error:
            self._abort(f'step {step}: {error}')
        except Exception as error:  # noqa: BLE001 - any bug must end the test, named, not stall it
            self._abort(unexpected(step, error))

    def _feedback_arrived(self, msg: Any) -> None:
        """Loop latency: the first feedback that answers demand ``c`` closes its round trip."""
        now = time.monotonic()
        self._last_feedback = now
        answered = int(msg.command_step)
        if answered > self._answered:
            for step in range(self._answered + 1, answered):
                self._sent.pop(step, None)  # answered by none: skipped
            sent = self._sent.pop(answered, None)
            if sent is not None:
                self.timing.latency(now - sent)
            self._answered = answered

    def close(self) -> None:
        """Shutdown: stop the clock thread (after its current period), then close this node's part of the bag."""
        if self.clock is not None:
            self.clock.stop()
        if self.part is not None:
            self.part.close()

    # -- status -----------------------------------------------------------------
    def _report_while_running(self) -> None:
        """The periodic report: none once the test has ended (the last one went out at the end, and the
        recorder closes the bag once the graph is quiet)."""
        if self.state not in (self.FINISHED, self.ABORTED):
            self._publish_timing()

    def _publish_timing(self) -> None:
        stamp = stamp_ns(self._epoch_ns, self.core.step_index, self.rate) if self._epoch_ns else None
        self._send(TIMING, timing_message(self.get_name(), self.timing.report(), stamp, self.timing.take_steps()))

    def _publish_status(self, state: int, step: int, reason: str = '', *, node: str | None = None) -> None:
        stamp = stamp_ns(self._epoch_ns, step, self.rate) if self._epoch_ns else self.get_clock().now().nanoseconds
        self._send(TEST_STATUS, status_message(node=node or self.get_name(), state=state, step=step,
                                               stamp_nanoseconds=stamp, total_steps=self.total_steps,
                                               reason=reason, timing_mode=self.mode))

    def _send(self, topic: str, data: bytes) -> None:
        """``data`` (CDR bytes) on ``topic`` (``test_status`` or ``timing``): through :attr:`relay` while it takes
        them, else from this node's own publisher."""
        if self.relay is None or not self.relay(topic, data):
            self.publish_here(topic, data)

    def publish_here(self, topic: str, data: bytes) -> None:
        """``data`` from this node's own publisher of ``topic`` (``test_status`` or ``timing``)."""
        (self._status_publisher if topic == TEST_STATUS else self._timing_publisher).publish(data)

    def _abort(self, reason: str, *, node: str | None = None) -> None:
        """End the test as ABORTED with ``reason``, reported as ``node``'s (default: this node's)."""
        if self.state == self.ABORTED:
            return
        self.state = self.ABORTED
        self.reason = reason
        self.get_logger().error(f'test aborted: {reason}')
        self._publish_status(TestStatus.STATE_ABORTED, self.core.step_index, reason, node=node)
        self._publish_timing()

    def _on_status(self, msg: TestStatus) -> None:
        for listener in self.status_listeners:
            listener(msg)
        if msg.state == TestStatus.STATE_READY:
            self._ready.add(msg.node)
        if msg.node != self.get_name() and msg.state == TestStatus.STATE_ABORTED \
                and self.state in (self.WAITING, self.RUNNING):
            self.state = self.ABORTED
            self.reason = f'{msg.node}: {msg.reason}'
            self.get_logger().error(f'test aborted by {self.reason}')


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run rtht_numerical numerical_node``."""
    return run_node(NumericalNode, args)
