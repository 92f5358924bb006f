"""Base of the loop nodes that react to their inputs, in lockstep or real time (transfer, rig_sim, passivity)."""

from __future__ import annotations

import struct
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from rtht_common.errors import RthtError
from rtht_common.parameters import ParameterNode, declare_parameters
from rtht_common.params import ParamSpec
from rtht_common.qos import loop_qos, status_qos
from rtht_common.stamps import from_time_msg, stamp_ns
from rtht_common.status import status_message, timing_message, unexpected
from rtht_common.step import Input, offsets
from rtht_common.timing import TimingMonitor
from rtht_common.topics import RECORDED_TOPICS


class LoopNode(ParameterNode):
    """Base of the loop nodes that react to their inputs (transfer, rig_sim, passivity).

    Subclasses pass their phase's inputs (:mod:`rtht_common.step`, e.g.
    ``TRANSFER_INPUTS``: stream -> topic and step offset) and, for ``timing.mode``
    realtime, the stream that triggers a step; the base subscribes each input and calls
    :meth:`on_step`:

    * **lockstep**: it joins the inputs by step (:class:`rtht_common.lockstep.LockstepJoin`)
      and calls :meth:`on_step` once per complete step, in step order;
    * **realtime**: it holds the newest sample of each input. When the trigger stream delivers
      step ``j``, step ``j`` runs at once with the newest samples of the other inputs -- except
      that it waits for the inputs of ``wait_for`` (the passivity node's feedback, which comes
      after the state of its step) to hold the sample lockstep would use, or for the trigger's
      next step, whichever comes first. A run whose samples arrive in the causal order therefore
      equals lockstep; every input that is not lockstep's sample is counted *late* with the step
      number (and its age, in steps, goes to the timing figures). A trigger of ``None`` means
      the subclass drives its own steps from a wall-clock timer, with :attr:`latest`;
    * **intra-process** (``intra_process=True``, the composed loop of ``rtht run --composed``):
      no input subscription at all; the composed loop calls the cores on its clock thread and
      publishes this node's topics, and run-time parameter changes and the end of the test reach
      the core through :attr:`defer`, at a step boundary.

    A fault -- a lost or repeated sample (lockstep), a rate or timing-mode mismatch, or an
    exception from the core -- publishes ``test_status`` ABORTED with this node's name and
    the reason, and the node stops processing. The node also stops when any node reports
    the end of the test. Every ``timing.report_interval`` and at the end it publishes its
    ``timing`` figures. Before the test it announces READY on ``test_status`` once each input
    has matched a publisher (the start handshake, :mod:`rtht_common.handshake`).
    """

    def __init__(self, node_name: str, specs: Sequence[ParamSpec], inputs: dict[str, Input],
                 trigger: str | None = None, *, wait_for: tuple[str, ...] = (), intra_process: bool = False,
                 bus: Any = None, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.intra_process = intra_process
        #: A site's in-process edges (:class:`rtht_common.local.LocalBus`), or None: every input over DDS.
        self.bus = bus
        self.wait_for = wait_for
        #: How a change of the core reaches it: at once here, at the next step boundary in the composed loop.
        self.defer: Callable[[Callable[[], None]], None] = _now
        from rtht_common.lockstep import LockstepJoin
        from rtht_common.topics import TEST_STATUS, TIMING
        from rtht_msgs.msg import TestStatus, Timing

        self._test_status_type = TestStatus
        self.values = declare_parameters(self, specs, on_change=self._on_change, check_all=self.check_parameters)
        self.rate = float(self.values['rate'])
        self.mode = str(self.values['timing.mode'])
        self.realtime = self.mode == 'realtime'
        self.inputs = inputs
        self.trigger = trigger
        self.join = LockstepJoin(offsets(inputs))
        self.latest: dict[str, Any] = {}
        self._pending: int | None = None  # realtime: the trigger's step waiting for its other inputs
        self.qos = loop_qos(self.mode, str(self.values['qos.reliability']))
        #: The writers' QoS: a history of :func:`rtht_common.qos.writer_depth` samples (late joiners see now).
        self.writer_qos = loop_qos(self.mode, str(self.values['qos.reliability']), rate=self.rate)
        self.timing = TimingMonitor(rate=self.rate, mode=self.mode)
        self.stopped = False
        #: The loop outputs this node publishes (:class:`LoopOutput` adds itself), and its part of the bag.
        self.outputs: list[LoopOutput] = []
        self.part: Any = None
        self._readers_since: float | None = None  # when READY first waited for its on-demand writers
        self.last_step = -1
        self._epoch_ns: int | None = None
        self._status_publisher = self.create_publisher(TestStatus, TEST_STATUS, status_qos())
        self._timing_publisher = self.create_publisher(Timing, TIMING, status_qos())
        if not intra_process:  # intra-process the numerical node hands on what it hears (``on_status``)
            self.create_subscription(TestStatus, TEST_STATUS,
                                     self._on_status if bus is None else bus.guarded(self._on_status), status_qos())
        local = bus is not None and any(bus.carries(each.topic) for each in inputs.values())
        subscriptions = {} if intra_process else subscribe_inputs(self, inputs, self.qos, self._offer, bus)
        self.ready: Any = None
        # A node with subscriptions of its own (the link) announces once it made them; intra-process, or with
        # every input in this process, its inputs are direct: it is ready at once.
        if subscriptions or intra_process or local:
            self.announce_ready(subscriptions)
        if not intra_process:  # intra-process it measures nothing of its own (``_report_while_running``)
            self.create_timer(float(self.values['timing.report_interval']), self._report_while_running)
        from rtht_common.guard import InputGuard
        from rtht_common.topics import FIELDS

        self.guard = InputGuard({stream: FIELDS[each.topic] for stream, each in inputs.items()},
                                max_consecutive=int(self.values.get('bad_input.max_consecutive', 10)),
                                ordered=self.realtime)
        self.watchdog_periods = int(self.values.get('watchdog.periods', 0))
        self._last_input: float | None = None  # monotonic time of the last accepted input, once running
        if self.watchdog_periods and inputs and not intra_process:
            self.create_timer(0.05, self._watch)

    def executor_privileges(self) -> Any:
        """What the thread that spins this node asks of the OS (``timing.priority``): only in real time
        and in a process of its own; intra-process, the composed loop runs on the numerical node's
        clock thread, whose ``timing.priority`` is the one that counts. None: nothing to ask."""
        from rtht_common.scheduler import Privileges

        priority = int(self.values.get('timing.priority', 0))
        if not self.realtime or self.intra_process or priority <= 0:
            return None
        return Privileges(priority=priority)

    def _on_change(self, changed: dict[str, Any]) -> None:
        def apply() -> None:
            self.values.update(changed)
            self.on_parameters_changed(changed)

        self.defer(apply)

    def check_parameters(self, values: dict[str, Any]) -> str | None:
        """Reason to reject a combination of parameter values (override where needed)."""
        return None

    def on_parameters_changed(self, changed: dict[str, Any]) -> None:
        """Apply accepted run-time parameter changes; ``self.values`` is up to date (override)."""

    def on_step(self, step: int, inputs: dict[str, Any]) -> None:
        """Process one complete step (override)."""
        raise NotImplementedError

    def announce_ready(self, subscriptions: dict[str, Any]) -> None:
        """Announce READY once every one of ``subscriptions`` (topic -> subscription) is matched
        (the start handshake, :mod:`rtht_common.handshake`)."""
        from rtht_common.handshake import ReadyAnnouncer

        self.ready = ReadyAnnouncer(self, subscriptions, self._status_publisher, timing_mode=self.mode,
                                    waiting=self._unmatched_readers)

    def _unmatched_readers(self) -> list[str]:
        """The on-demand outputs (``energy``) whose writer has not matched every reader this node's graph
        shows: a reader there before the start gets the first step too. For at most
        :data:`OUTSIDE_READER_WAIT` s (a reader whose QoS cannot match would hold the start for ever)."""
        outputs = [output for output in self.outputs if output.on_demand]
        if not outputs:
            return []
        now = time.monotonic()
        if self._readers_since is None:
            self._readers_since = now
        if now - self._readers_since > OUTSIDE_READER_WAIT:
            return []
        return [f'{output.topic} to match its readers' for output in outputs if output.unmatched(self)]

    def _offer(self, stream: str, msg: Any) -> None:
        from rtht_common.lockstep import LockstepError

        if self.stopped:
            return
        accepted, abort = screen(self.guard, self.timing, stream, msg, realtime=self.realtime)
        if abort is not None:
            self.fault(abort)
        if not accepted:
            return
        self._last_input = time.monotonic()
        if self.realtime:
            self.latest[stream] = msg
            if self.trigger is None:
                return
            if stream == self.trigger:
                if self._pending is not None:  # its other inputs did not come in time: run it with what is held
                    self._run_pending()
                self._pending = int(msg.step)
            if self._pending is not None and self._complete(self._pending):
                self._run_pending()
            return
        try:
            self.join.offer(stream, int(msg.step), msg)
        except LockstepError as error:
            if error.first and self.last_step < 0 and not self.intra_process:
                self._joined_late(msg)  # another graph's present, or this node (re)started mid-test
            else:
                self.fault(str(error))
            return
        while not self.stopped:
            ready = self.join.pop_ready()
            if ready is None:
                return
            step, inputs = ready
            if not self._clock_agrees(step, inputs):
                return
            if self._run_step(step, inputs):
                self.timing.step_done(time.monotonic())

    def _complete(self, step: int) -> bool:
        """Realtime: whether the inputs of ``wait_for`` hold the samples lockstep would use for ``step``."""
        return all(self._expected(name, step) for name in self.wait_for)

    def _expected(self, name: str, step: int) -> bool:
        source = step + self.inputs[name].offset
        held = self.latest.get(name)
        return source < 0 or (held is not None and answered_step(held) == source)

    def _run_pending(self) -> None:
        step, self._pending = self._pending, None
        if step is not None and not self.stopped and self._run_step(step, self._held_inputs(step)):
            self.timing.step_done(time.monotonic())

    def _held_inputs(self, step: int) -> dict[str, Any]:
        """Realtime: the newest sample of every input for ``step`` (at rest before the first step
        an input comes from), with the timing figures: an input that is not the sample lockstep
        would use is counted late, with the step, and the age of the one used (in steps) goes
        to the input ages."""
        inputs = {}
        for name, each in self.inputs.items():
            source = step + each.offset
            held = None if source < 0 else self.latest.get(name)
            inputs[name] = held
            if name == self.trigger or source < 0:
                continue
            if not self._expected(name, step):
                self.timing.late(step=step)
            if held is not None:
                self.timing.input_age(max(0, source - answered_step(held)))
        return inputs

    def _run_step(self, step: int, inputs: dict[str, Any]) -> bool:
        """Call :meth:`on_step`; a fault ends the test. Return whether the step ran."""
        try:
            self.on_step(step, inputs)
        except RthtError as error:
            self.fault(str(error))
            return False
        except Exception as error:  # noqa: BLE001 - any bug must end the test, named, not stall it
            self.fault(unexpected(step, error))
            return False
        self.last_step = step
        return True

    def _report_while_running(self) -> None:
        """The periodic report: none once the test has ended (its last report went out at the end, and
        the recorder closes the bag once the graph is quiet). Intra-process there is no timer for it: the
        composed loop runs this node's core on the numerical node's clock, this node measures nothing of its
        own, and a timer wakes the executor thread, which then holds the GIL that the clock thread waits for
        (at 4096 Hz the three nodes' reports showed as overruns twice a second)."""
        if not self.stopped:
            self.publish_timing()

    def publish_timing(self) -> None:
        """Publish this node's timing figures (``timing`` topic; the recorder keeps them)."""
        stamp = None if self._epoch_ns is None else stamp_ns(self._epoch_ns, max(self.last_step, 0), self.rate)
        self._timing_publisher.publish(timing_message(self.get_name(), self.timing.report(), stamp,
                                                          self.timing.take_steps()))

    def _clock_agrees(self, step: int, inputs: dict[str, Any]) -> bool:
        """Check the inputs' stamps against this node's ``rate`` (they must agree)."""
        msg = next(m for m in inputs.values() if m is not None)
        stamp = from_time_msg(msg.header.stamp)
        if self._epoch_ns is None:
            self._epoch_ns = stamp - round(step * 1e9 / self.rate)
            return True
        expected = stamp_ns(self._epoch_ns, step, self.rate)
        if abs(stamp - expected) > 1000:
            elapsed = (stamp - self._epoch_ns) * 1e-9
            spacing = (f'the samples are {step / elapsed:g} Hz apart' if elapsed > 0.0 and step
                       else f'the stamps do not advance (step {step} stamped {stamp} ns, like step 0)')
            self.fault(f'rate mismatch at step {step}: {spacing}, '
                       f'this node runs at rate={self.rate:g} Hz (set the same rate on every node)')
            return False
        return True

    def fault(self, reason: str) -> None:
        """Report ``reason`` as an aborted test and stop processing."""
        if self.stopped:
            return
        self.stopped = True
        self.on_end()
        self.get_logger().error(f'aborting the test: {reason}')
        stamp = None if self._epoch_ns is None else stamp_ns(self._epoch_ns, max(self.last_step, 0), self.rate)
        self._status_publisher.publish(status_message(
            node=self.get_name(), state=self._test_status_type.STATE_ABORTED, step=max(self.last_step + 1, 0),
            stamp_nanoseconds=stamp, reason=reason, timing_mode=self.mode))
        self.publish_timing()

    def _watch(self) -> None:
        """Watchdog (both timing modes) and the one-publisher rule of the loop topics."""
        if self.stopped or self._last_input is None:
            return
        reason = crowded_input(self, self.inputs)
        if reason:
            self.fault(reason)
            return
        silent = time.monotonic() - self._last_input
        limit = self.watchdog_periods / self.rate
        if silent > limit:
            self.fault(f'watchdog: no input ({", ".join(self.inputs)}) for {silent:.3g} s '
                       f'(watchdog.periods {self.watchdog_periods} at {self.rate:g} Hz = {limit:.3g} s)')

    def on_status(self, msg: Any) -> None:
        """A ``test_status`` message heard (by this node's subscription, or intra-process by the numerical
        node's, which hands each on: one subscription a process, one take of each status, not four)."""
        self._on_status(msg)

    def _on_status(self, msg: Any) -> None:
        if msg.state == self._test_status_type.STATE_RUNNING and not self.stopped:
            if self._last_input is None:
                self._last_input = time.monotonic()  # the test runs: the watchdog starts
            if int(msg.step) > 0 and self.last_step < 0 and self.inputs and not self.intra_process \
                    and self._joined_late(msg):
                return
        if msg.state == self._test_status_type.STATE_RUNNING and msg.timing_mode and msg.timing_mode != self.mode:
            self.fault(f'timing mode mismatch: {msg.node} runs timing.mode={msg.timing_mode}, this node '
                       f'timing.mode={self.mode} (set the same timing.mode on every node)')
        elif msg.state in (self._test_status_type.STATE_FINISHED, self._test_status_type.STATE_ABORTED):
            if not self.stopped:
                self.stopped = True
                self.on_end()
                self.publish_timing()

    def _reset_loop(self) -> None:
        """Forget the ended test: a fresh join, guard and timing, ready for a new test (an explicit reset)."""
        from rtht_common.guard import InputGuard
        from rtht_common.lockstep import LockstepJoin

        self.join = LockstepJoin(offsets(self.inputs))
        self.guard = InputGuard(self.guard.fields, max_consecutive=self.guard.max_consecutive, ordered=self.realtime)
        self.timing = TimingMonitor(rate=self.rate, mode=self.mode)
        self.latest = {}
        self._pending = None
        self._epoch_ns = None
        self._last_input = None
        self.last_step = -1
        self.stopped = False

    def _joined_late(self, msg: Any) -> bool:
        """A test already past step 0 before this node took part: (re)started mid-test, it does not rejoin."""
        self.fault(f'joined a running test at step {msg.step} (this node has taken part in no step): a node '
                   '(re)started mid-test does not rejoin it, and a graph started in a running test\'s namespace '
                   'meets that test; end the test and start a new one, or give each test a --namespace of its own')
        return True

    def on_end(self) -> None:
        """The test ended (override to stop timers and hold safe)."""

    def close(self) -> None:
        """Shutdown (:func:`rtht_common.process.run_nodes`): close this node's part of the bag, if it writes one."""
        if self.part is not None:
            self.part.close()


def _now(change: Callable[[], None]) -> None:
    change()


def screen(guard: Any, timing: TimingMonitor, stream: str, msg: Any, *, realtime: bool) -> tuple[bool, str | None]:
    """Pass ``msg`` through the wire guard (:class:`~rtht_common.guard.InputGuard`): whether it is
    accepted, and the reason to abort the test (None: go on). A refusal is counted in ``timing``;
    in lockstep it aborts (the step it belonged to can never complete), in realtime only
    persistent refusals do."""
    from rtht_common.errors import TestAborted

    try:
        refused = guard.admit(stream, msg)
    except TestAborted as error:
        timing.rejected_samples = guard.rejected
        return False, str(error)
    if refused is None:
        return True, None
    timing.rejected_samples = guard.rejected
    return False, None if realtime else f'{stream}: refused {refused}'


def crowded_input(node: Any, inputs: dict[str, Input]) -> str:
    """The reason to abort when an input topic has more than its one publisher, else ''."""
    for stream, each in inputs.items():
        publishers = node.count_publishers(each.topic)
        if publishers > 1:
            return (f'{publishers} publishers on {each.topic} ({stream}): a loop topic has exactly one '
                    'publisher; refusing to act on inputs of unknown origin')
    return ''


def subscribe_inputs(node: Any, inputs: Mapping[str, Input], qos: Any, offer: Callable[[str, Any], None],
                     bus: Any) -> dict[str, Any]:
    """Read each of ``inputs`` raw (:func:`sample_reader`) and hand it to ``offer(stream, sample)``: over DDS,
    or, when ``bus`` (a site's :class:`rtht_common.local.LocalBus`) carries its topic, from the node of this
    process that writes it; with a bus, a DDS input runs under its lock too. The DDS subscriptions, by topic
    (what the node's READY waits to match)."""
    subscriptions: dict[str, Any] = {}
    for stream, each in inputs.items():
        msg_type = message_type(each.topic)
        take = sample_reader(msg_type)

        def callback(raw: bytes, stream: str = stream, take: Callable[[bytes], Any] = take) -> None:
            offer(stream, take(raw))

        if bus is not None and bus.carries(each.topic):
            bus.read(each.topic, callback)
        else:
            subscriptions[each.topic] = node.create_subscription(
                msg_type, each.topic, callback if bus is None else bus.guarded(callback), qos, raw=True)
    return subscriptions


def answered_step(sample: Any) -> int:
    """The numerical step a sample belongs to: a feedback answers the command it held
    (``command_step``), every other loop message carries its step."""
    return int(getattr(sample, 'command_step', sample.step))


def sample_reader(msg_type: Any) -> Callable[[bytes], Any]:
    """Bytes of a raw subscription to ``msg_type`` -> the sample's fields: :func:`rtht_common.cdr.reader`
    (a ``struct`` read, about 30x cheaper than rclpy's typed take), falling back to rclpy's own
    deserializer for bytes it does not read (another endianness or encapsulation)."""
    from rclpy.serialization import deserialize_message

    from rtht_common import cdr

    read = cdr.reader(msg_type.__name__)

    def take(raw: bytes) -> Any:
        try:
            return read(raw)
        except (cdr.Unsupported, struct.error):
            return deserialize_message(raw, msg_type)

    return take


def message_type(topic: str) -> Any:
    """The ``rtht_msgs`` message class of a loop topic, or of ``link_events`` (``RECORDED_TOPICS`` names it)."""
    from rtht_msgs import msg

    return getattr(msg, RECORDED_TOPICS[topic].rsplit('/', 1)[-1])


#: How long a node's READY waits for its on-demand writers to match the readers its graph shows.
OUTSIDE_READER_WAIT = 2.0


def open_part(node: Any, part: str, topics: Sequence[str], *, realtime: bool,
              kinds: Mapping[str, str] | None = None) -> Any:
    """This node's part of the test's bag (``record.part``; :class:`rtht_common.bagfile.BagPart`) for the
    ``topics`` it publishes (of ``RECORDED_TOPICS``, or named otherwise with their topic of it in ``kinds``: the
    link's far-side names), by their fully qualified names; None when ``part`` is empty. In
    ``realtime`` its inserts are background work (:func:`rtht_common.scheduler.make_background`: never on the clock's
    core when it wants it)."""
    if not part:
        return None
    from pathlib import Path

    from rtht_common.bagfile import BagPart

    kinds = kinds or {}
    return BagPart(Path(part), {node.resolve_topic_name(topic): RECORDED_TOPICS[kinds.get(topic, topic)]
                                for topic in topics},
                   name=node.get_name(), idle=realtime)


class LoopOutput:
    """A loop topic's publisher whose samples also go into this process's part of the bag.

    :attr:`publish` takes the serialized message. With a ``part`` each sample is recorded there as it is
    made; ``on_demand``: it is published only while a reader is matched (a topic no node of the loop
    reads -- ``energy`` -- or the composed loop's, whose readers are all outside the process: ``ros2 topic
    echo``, the live view, another host), so DDS carries only what someone reads; otherwise always
    (the next node of the loop reads it, and a sample published before the writer matched that reader
    waits in the transient-local history). When the node's ``bus`` (a site: its loop nodes in one process)
    carries the topic, each sample is also handed to its reader in the process
    (:class:`rtht_common.local.LocalBus`), and on DDS it is on demand unless a loop node outside reads it.
    """

    def __init__(self, node: Any, topic: str, qos: Any, part: Any, *, on_demand: bool = False,
                 polled: bool = False, kind: str | None = None) -> None:
        """``kind``: the topic of ``RECORDED_TOPICS`` whose message ``topic`` carries, when ``topic`` is not one
        (the link's far-side names)."""
        self.topic = topic
        #: ``polled``: whether a reader was matched at the last :meth:`poll` (an on-demand output then asks the
        #: writer only when its owner polls, not at every sample: the composed loop's publisher, six a tick).
        self.matched = False
        bus = getattr(node, 'bus', None)
        local = bus is not None and bus.carries(topic)
        if local:  # its loop reader is in this process (a site): DDS only for the readers outside, if no loop node
            on_demand = on_demand or bus.on_demand(topic)
        self.on_demand = on_demand
        self.publisher = node.create_publisher(message_type(kind or topic), topic, qos)
        if hasattr(node, 'outputs'):
            node.outputs.append(self)
        record = part.writer(node.resolve_topic_name(topic)) if part is not None else None
        publish = self.publisher.publish
        readers: Callable[[], Any] = (lambda: self.matched) if polled else self.publisher.get_subscription_count
        self.publish: Callable[[bytes], None]
        if record is None and not on_demand:
            self.publish = publish
        elif record is None:
            def publish_on_demand(raw: bytes) -> None:
                if readers():
                    publish(raw)

            self.publish = publish_on_demand
        elif on_demand:
            def record_and_publish_on_demand(raw: bytes) -> None:
                record(raw)
                if readers():
                    publish(raw)

            self.publish = record_and_publish_on_demand
        else:
            def record_and_publish(raw: bytes) -> None:
                record(raw)
                publish(raw)

            self.publish = record_and_publish
        if local:
            outward, deliver = self.publish, bus.deliver

            def publish_and_deliver(raw: bytes) -> None:
                outward(raw)
                deliver(topic, raw)

            self.publish = publish_and_deliver

    def poll(self) -> None:
        """Ask the writer whether a reader is matched (what a ``polled`` on-demand output publishes by)."""
        self.matched = self.publisher.get_subscription_count() > 0

    def unmatched(self, node: Any) -> bool:
        """Whether the graph (as ``node`` sees it) shows a reader of this topic that the writer has not
        matched yet (discovery: an on-demand sample published meanwhile would not reach it)."""
        return self.publisher.get_subscription_count() < node.count_subscribers(self.topic)
