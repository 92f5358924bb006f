"""``link`` node: the network between the two sites of a distributed hybrid test, emulated.

Site A (numerical, passivity, recorder, and this node) and site B (transfer, rig_sim) run
in namespaces of their own; the link is the one publisher of what crosses between them:

* ``displacement_demand``: own namespace -> far namespace (``far_namespace``);
* ``physical_feedback``: far -> own;

each through a :class:`~rtht_link.channel.LinkChannel` (``delay``, ``jitter``, ``loss``,
``loss_policy``, ``seed``). ``test_status`` is relayed both ways and the far site's
``timing`` to this site, unchanged and at once (the control plane is not emulated: an
abort must reach every node). Each relayed sample gives a ``link_events`` message (its
fate and delay), written into the link's part of the test's bag (``record.part``) and on DDS
only while a reader is matched (``ros2 topic echo``; the recorder, for a link with no part), and
the link's ``timing`` report carries the measured one-way delays.

* **lockstep**: the far side receives, at step ``j`` and stamped as step ``j``, the newest
  sample that has arrived by step ``j`` (the sample of step ``j - d`` for a delay of ``d``
  samples; held after a loss; at rest before the first): deterministic, and the loop never
  waits for the network (:class:`~rtht_link.channel.LockstepRelay`).
* **realtime**: each sample is published unchanged when its wall-clock delay has passed,
  from a sender thread; a lost one is not published, so the far side holds the previous. The
  samples stay CDR bytes from the subscription to the far side's publisher (the link reads only
  their step and stamp), and each ``link_events`` message is CDR bytes too: two of each a period,
  and as message objects they took a third of a core here.
"""

from __future__ import annotations

import functools
import heapq
import itertools
import threading
import time
from typing import Any

from rclpy.serialization import serialize_message

from rtht_common import cdr
from rtht_common.errors import RthtError
from rtht_common.loop_node import LoopNode, LoopOutput, message_type, open_part, sample_reader
from rtht_common.process import raise_calling_thread, run_node
from rtht_common.stamps import from_time_msg
from rtht_common.topics import LINK_EVENTS, TEST_STATUS, TIMING
from rtht_link.channel import DROPPED, RETRANSMITTED, LinkChannel, Transit
from rtht_link.config import CHANNELS, PARAMETERS, build_channels, build_relays, check, far_namespace


def _copy(message: Any, msg_type: Any) -> Any:
    out = msg_type()
    for name in _field_names(msg_type):
        setattr(out, name, getattr(message, name))
    return out


@functools.cache
def _field_names(msg_type: Any) -> tuple[str, ...]:
    return tuple(msg_type.get_fields_and_field_types())


class LinkNode(LoopNode):
    """Relays the topics that cross between the sites through emulated channels."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('link', PARAMETERS, {}, **kwargs)
        from rtht_msgs.msg import TestStatus, Timing

        self.far = far_namespace(self.get_namespace(), str(self.values['far_namespace']))
        if self.far == self.get_namespace():
            raise RthtError(f'link: far_namespace resolves to this node\'s own namespace {self.far}: '
                            'the two sites need namespaces of their own')
        # Its part holds what it publishes: each relayed sample as the far side gets it, and the link_events.
        targets = {topic: self._far(topic) if direction == 'out' else topic for topic, direction in CHANNELS.items()}
        self.part = open_part(self, str(self.values['record.part']), (LINK_EVENTS, *targets.values()),
                              realtime=self.realtime, kinds={target: topic for topic, target in targets.items()})
        self._events = LoopOutput(self, LINK_EVENTS, self.writer_qos, self.part, on_demand=True)
        self._lock = threading.Lock()  # the timing monitor, shared with the realtime sender thread
        self._expected: dict[str, int] = {}
        self._relays = build_relays(self.values) if not self.realtime else {}
        self._channels: dict[str, LinkChannel] = build_channels(self.values) if self.realtime else {}
        self._outputs: dict[str, Any] = {}
        sources: dict[str, Any] = {}
        for topic, direction in CHANNELS.items():
            msg_type = message_type(topic)
            source = topic if direction == 'out' else self._far(topic)
            self._outputs[topic] = LoopOutput(self, targets[topic], self.writer_qos, self.part, kind=topic)
            if self.realtime:  # bytes in, the same bytes out
                take = sample_reader(msg_type)
                sources[source] = self.create_subscription(
                    msg_type, source, lambda raw, topic=topic, take=take: self._schedule(topic, raw, take(raw)),
                    self.qos, raw=True)
            else:
                sources[source] = self.create_subscription(
                    msg_type, source, lambda msg, topic=topic: self._relay(topic, msg), self.qos)
        # Control plane, relayed at once: status both ways (our own relays come back on the
        # topic we published them to and are not sent back), the far site's timing reports here.
        from rtht_common.qos import status_qos

        self._echoes: dict[str, set[tuple[Any, ...]]] = {'own': set(), 'far': set()}
        self._status_out = {'own': self._status_publisher,
                            'far': self.create_publisher(TestStatus, self._far(TEST_STATUS), status_qos())}
        self.create_subscription(TestStatus, self._far(TEST_STATUS), lambda msg: self._relay_status('far', msg),
                                 status_qos())
        self.create_subscription(Timing, self._far(TIMING), self._timing_publisher.publish, status_qos())
        self._queue: list[tuple[float, int, str, bytes, Any, float, Transit]] = []
        self._order = itertools.count()
        self._wake = threading.Condition()
        self._sender: threading.Thread | None = None
        if self.realtime:
            self._sender = threading.Thread(target=self._send_due, name='link-sender', daemon=True)
            self._sender.start()
        self.announce_ready(sources)  # the demand from this site, the feedback from the far one
        self.get_logger().info(
            f'relaying {", ".join(CHANNELS)} between {self.get_namespace()} and {self.far}: delay '
            f'{self.values["delay"]:g} s, jitter {self.values["jitter"]:g} s, loss {self.values["loss"]:g} '
            f'({self.values["loss_policy"]}), {self.mode}')

    def _far(self, topic: str) -> str:
        return f'{self.far}/{topic}'

    def check_parameters(self, values: dict[str, Any]) -> str | None:
        return check(values)

    # -- loop topics ----------------------------------------------------------------
    def _fresh(self, topic: str, step: int) -> bool:
        """Whether sample ``step`` of ``topic`` is to be relayed: not after the end, nor a repeat of one already
        relayed (transient-local history on re-match)."""
        if self.stopped or step < self._expected.get(topic, 0):
            return False
        self._expected[topic] = step + 1
        return True

    def _relay(self, topic: str, msg: Any) -> None:
        """Lockstep: the sample the far side gets at this step (:class:`~rtht_link.channel.LockstepRelay`)."""
        step = int(msg.step)
        expected = self._expected.get(topic, 0)
        if not self._fresh(topic, step):
            return
        try:
            if step != expected:
                raise RthtError(f'{topic}: expected step {expected}, received step {step} (lost sample)')
            delivered, transit = self._relays[topic].relay(step, msg)
        except RthtError as error:
            self.fault(str(error))
            return
        msg_type = message_type(topic)
        out = msg_type() if delivered is None else _copy(delivered, msg_type)
        out.header.stamp = msg.header.stamp
        out.step = step
        self._outputs[topic].publish(serialize_message(out))
        rate = self.rate
        self._record(topic, step, from_time_msg(msg.header.stamp), transit,
                     None if transit.delay is None else transit.delay / rate)
        if CHANNELS[topic] == 'out':
            self.last_step = max(self.last_step, step)
            self.timing.step_done(time.monotonic())

    def _record(self, topic: str, step: int, stamp: int, transit: Transit, delay: float | None) -> None:
        """A ``link_events`` message (stamped ``stamp``, ns: the sample's own) and the timing figures for one
        sample."""
        event = cdr.link_event(stamp, topic=topic, step=step, fate=transit.fate,
                               delay=float('nan') if delay is None else delay)
        with self._lock:  # the executor thread records a lost sample, the sender thread one it delivered
            self._events.publish(event)
            self.timing.link_sample(delay=None if transit.fate == DROPPED else delay,
                                    retransmitted=transit.fate == RETRANSMITTED)

    def _schedule(self, topic: str, raw: bytes, sample: Any) -> None:
        """Realtime: queue the bytes ``raw`` of ``sample`` for their arrival time, or count them dropped."""
        now = time.monotonic()
        if not self._fresh(topic, int(sample.step)):
            return
        transit = self._channels[topic].send(now)
        if transit.arrival is None:
            self._record(topic, int(sample.step), from_time_msg(sample.header.stamp), transit, None)
            return
        with self._wake:
            heapq.heappush(self._queue, (transit.arrival, next(self._order), topic, raw, sample, now, transit))
            self._wake.notify()

    def _send_due(self) -> None:
        """Sender thread: publish each queued sample at its arrival time, on deadlines like the clock
        thread (:mod:`rtht_common.scheduler`): it waits until ``timing.spin`` before the arrival, then spins
        to it, so the link adds the configured delay and not a whole wake-up's 50-100 us on top. It asks for
        the node's ``timing.priority`` (SCHED_FIFO) as the executor thread does."""
        privileges = self.executor_privileges()
        if privileges is not None:
            raise_calling_thread(self, privileges, thread='the link sender thread')
        spin = float(self.values['timing.spin'])
        while True:
            with self._wake:
                while True:
                    if self.stopped:
                        return
                    wait = self._queue[0][0] - time.monotonic() - spin if self._queue else 0.05
                    if wait <= 0.0:
                        break
                    self._wake.wait(timeout=min(wait, 0.05))
                arrival = self._queue[0][0]
            while time.monotonic() < arrival:
                pass
            with self._wake:
                _, _, topic, raw, sample, received, transit = heapq.heappop(self._queue)
            if self.stopped:
                return
            self._outputs[topic].publish(raw)
            step = int(sample.step)
            self._record(topic, step, from_time_msg(sample.header.stamp), transit, time.monotonic() - received)
            if CHANNELS[topic] == 'out':
                with self._lock:
                    self.last_step = max(self.last_step, step)
                    self.timing.step_done(time.monotonic())

    # -- control plane ----------------------------------------------------------------
    def _on_status(self, msg: Any) -> None:
        self._relay_status('own', msg)
        super()._on_status(msg)

    def _relay_status(self, side: str, msg: Any) -> None:
        key = (msg.node, msg.state, msg.step, msg.reason, msg.header.stamp.sec, msg.header.stamp.nanosec)
        if key in self._echoes[side]:
            self._echoes[side].discard(key)  # our own relay, come back
            return
        other = 'far' if side == 'own' else 'own'
        self._echoes[other].add(key)
        self._status_out[other].publish(msg)

    def publish_timing(self) -> None:
        with self._lock:
            super().publish_timing()

    def on_end(self) -> None:
        with self._wake:
            self._wake.notify_all()

    def destroy_node(self) -> None:
        self.stopped = True
        self.on_end()
        if self._sender is not None:
            self._sender.join(timeout=1.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run rtht_link link_node``."""
    return run_node(LinkNode, args)
