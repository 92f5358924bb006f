"""``recorder`` node: writes ``test_status``, ``timing`` and the loop topics no part holds to a rosbag2 bag.

The loop nodes write what they publish into parts of the test's bag themselves
(:mod:`rtht_common.bagfile`, ``record.part``); ``skip`` names the topics the parts hold, which the
recorder then neither subscribes to nor writes. What it writes is its own part: ``rtht run`` merges it with the others.

In a distributed test (``far_namespaces``) it records the other sites' loop topics too, in
their own namespaces, and the link's ``link_events``, those no part holds (``rtht run`` gives the
link a part: the samples it relays and its events): the bag holds what each side saw and what
the link did. The bag's metadata names the recorder's namespace (custom data
``rtht.namespace``): the analysis reads the loop from that site's point of view.

Messages are stored as the serialized CDR they arrived in (raw readers: no deserialisation on the
hot path), timestamped with their header stamp. The loop topics' readers are taken every
``poll_interval`` with no callback per sample (:mod:`rtht_common.polled`): at 4096 Hz a callback per
sample kept the recorder so far behind that its readers' history overflowed and a 60 s bag lost up
to 8,196 of 245,760 steps. The bag is closed -- ``metadata.yaml`` written, readable by ``ros2 bag
info`` -- when the test ends (a FINISHED or ABORTED ``test_status``, then ``drain_timeout`` without
a new message, or less once every node that publishes ``timing`` has sent its last report) and on
shutdown (Ctrl-C, SIGTERM), so an aborted test leaves a readable bag. With ``stop_on_end`` the node
then exits. It announces READY on ``test_status`` once it has matched a publisher of every loop
topic it records (the start handshake, :mod:`rtht_common.handshake`): the test does not start before
the bag can hold all of it. With sqlite3 storage what was recorded is committed every
``flush_interval`` (1 s), so a recorder killed mid-test (``kill -9``, power loss) loses at most that
much: :func:`rtht_common.bagfile.write_metadata` writes the missing ``metadata.yaml`` from the
database (``rtht run`` does it for you)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import StoragePlugin, Writer

from rtht_bringup.loop_publisher import NODE_NAME as LOOP_PUBLISHER
from rtht_bringup.recorder_params import PARAMETERS
from rtht_common.bagfile import typestore
from rtht_common.parameters import ParameterNode, declare_parameters
from rtht_common.polled import PolledReaders
from rtht_common.process import run_node
from rtht_common.qos import loop_qos, status_qos
from rtht_common.stamps import serialized_stamp_ns
from rtht_common.topics import (
    ACTUATOR_COMMAND,
    DISPLACEMENT_DEMAND,
    LINK_EVENT_TYPE,
    LINK_EVENTS,
    LOOP_TOPICS,
    NUMERICAL_STATE,
    PHYSICAL_FEEDBACK,
    STATUS_TYPE,
    TEST_STATUS,
    TIMING,
    TIMING_TYPE,
)
from rtht_msgs import msg as rtht_msg

#: The numerical node's topics: one message a step in both timing modes (the loop clock's own).
CLOCK_TOPICS = (DISPLACEMENT_DEMAND, NUMERICAL_STATE)

#: After the end, once every node's last timing report is in: how long the bag waits for a straggler (s).
REPORTED_QUIET = 0.05

#: The loop topics of site B (transfer, rig_sim) in a distributed test.
FAR_SITE_TOPICS = (DISPLACEMENT_DEMAND, ACTUATOR_COMMAND, PHYSICAL_FEEDBACK)
_STORAGE = {'sqlite3': StoragePlugin.SQLITE3, 'mcap': StoragePlugin.MCAP}


class RecorderNode(ParameterNode):
    """Raw readers of the loop topics, written to a bag with rosbags."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        self.values = declare_parameters(self, PARAMETERS)
        output = str(self.values['output'])
        if not output:
            from rtht_common.errors import ConfigError

            raise ConfigError('recorder: parameter output (bag directory) is required')
        self.path = Path(output)
        self._writer: Writer | None = Writer(self.path, version=9,
                                             storage_plugin=_STORAGE[str(self.values['storage'])])
        self._writer.open()
        self._writer.set_custom_data('rtht.namespace', self.get_namespace())
        store = typestore()
        self.counts: dict[str, int] = {}
        self._ended_at: float | None = None
        self._final_step = 0
        self._finished = False
        self._reporters: set[str] = set()  # the timing publishers when the test ended
        self._reported: set[str] = set()  # the nodes whose timing report came since
        self._last_message = time.monotonic()
        self.closed = False
        reliability = str(self.values['qos.reliability'])
        qos = loop_qos('realtime' if reliability == 'best_effort' else 'lockstep', reliability)
        topics = dict(LOOP_TOPICS)
        topics[TEST_STATUS] = STATUS_TYPE
        topics[TIMING] = TIMING_TYPE
        far = [namespace.rstrip('/') for namespace in self.values['far_namespaces'] if namespace]
        self._far = bool(far)
        if far:
            # Site A carries no actuator_command; each far site (B) its own demand, command and feedback.
            del topics[ACTUATOR_COMMAND]
            topics[LINK_EVENTS] = LINK_EVENT_TYPE
            for namespace in far:
                topics.update({f'{namespace}/{topic}': LOOP_TOPICS[topic] for topic in FAR_SITE_TOPICS})
        self._realtime = False
        self._connections: dict[str, Any] = {}
        polled: dict[str, Any] = {}
        timing_subscription: dict[str, Any] = {}
        skip = {name for name in self.values['skip'] if name}
        topics = {topic: msgtype for topic, msgtype in topics.items() if self.resolve_topic_name(topic) not in skip}
        for topic, msgtype in topics.items():
            msg_class = getattr(rtht_msg, msgtype.rsplit('/', 1)[-1])
            self._connections[topic] = self._writer.add_connection(self.resolve_topic_name(topic), msgtype,
                                                                   typestore=store)
            self.counts[topic] = 0
            if msgtype in LOOP_TOPICS.values() or topic == LINK_EVENTS:
                polled[topic] = msg_class
                continue
            subscription = self.create_subscription(msg_class, topic, self._make_callback(topic), status_qos(),
                                                    raw=True)
            if topic == TIMING:
                timing_subscription = {topic: subscription}
        # The loop topics (thousands of samples a second): no callback per sample, a timer takes them
        # (rtht_common.polled); test_status and timing (a few a second) through ordinary callbacks.
        self._readers = PolledReaders(self, polled, lambda topic: qos)
        self._loop_topics = [topic for topic, msgtype in topics.items() if msgtype in LOOP_TOPICS.values()]
        if polled:  # a site whose parts hold every loop topic and the link's events: nothing to take, no wake-ups
            self.create_timer(float(self.values['poll_interval']), self.take_samples)
        self.create_timer(0.1, self._tick)
        self.create_timer(float(self.values['flush_interval']), self.flush)
        # The test starts only once this recorder has matched a publisher of every loop topic it records,
        # and every timing publisher it sees (each node's last report must reach the bag).
        from rtht_common.handshake import ReadyAnnouncer

        self.ready = ReadyAnnouncer(self, self._readers.subscriptions,
                                    self.create_publisher(rtht_msg.TestStatus, TEST_STATUS, status_qos()),
                                    seen=timing_subscription)
        self.get_logger().info(f'recording to {self.path}')

    def take_samples(self) -> None:
        """Write every loop sample the readers hold."""
        if self._writer is not None and self._readers.take(self._write):
            self._last_message = time.monotonic()

    def _write(self, topic: str, raw: bytes) -> None:
        """Write one serialized message of ``topic`` to the open bag, stamped with its header's time."""
        assert self._writer is not None
        self._writer.write(self._connections[topic], serialized_stamp_ns(raw), raw)
        self.counts[topic] += 1

    def _make_callback(self, topic: str) -> Any:
        is_status, is_timing = topic == TEST_STATUS, topic == TIMING

        def callback(raw: bytes) -> None:
            if self._writer is None:
                return
            self._write(topic, raw)
            self._last_message = time.monotonic()
            if is_status and self._ended_at is None:
                status = deserialize_message(raw, rtht_msg.TestStatus)
                if status.state in (rtht_msg.TestStatus.STATE_FINISHED, rtht_msg.TestStatus.STATE_ABORTED):
                    self._ended_at = self._last_message
                    self._final_step = int(status.step)
                    self._realtime = status.timing_mode == 'realtime'
                    self._finished = status.state == rtht_msg.TestStatus.STATE_FINISHED
                    # A distributed test's far nodes report through the link, which publishes them as its
                    # own: there the bag closes on drain_timeout alone.
                    self._reporters = self._timing_publishers() if not self._far else set()
            elif is_timing and self._ended_at is not None:
                self._reported.add(str(deserialize_message(raw, rtht_msg.Timing).node))
        return callback

    def _timing_publishers(self) -> set[str]:
        """The nodes that publish ``timing`` here now (each sends its last report once the test ends), but the
        composed loop's publisher process: it publishes the numerical node's reports, which name that node."""
        return {info.node_name for info in self.get_publishers_info_by_topic(self.resolve_topic_name(TIMING))
                if info.node_name != LOOP_PUBLISHER}

    def reported(self) -> bool:
        """Whether every node that published ``timing`` when the test ended has sent a report since (its
        last: a node reports once it sees the end). A report that came before this recorder saw the end
        does not count, nor does a node that never reports: the bag then closes on ``drain_timeout``."""
        return bool(self._reporters) and self._reporters <= self._reported

    def missing(self) -> dict[str, int]:
        """Loop topics with fewer messages than the steps the test completed, and how many short.

        Lockstep: every loop topic. In real time the rig samples on its own clock and only the
        numerical node's own topics carry exactly one message a step (its clock's), so a finished
        real-time test waits for those: the composed process hands its samples to a publisher
        process that may still be sending them when the test's end is announced. An aborted
        real-time test closes once the graph is quiet.
        """
        if self._realtime:
            wanted = [topic for topic in CLOCK_TOPICS if topic in self._loop_topics] if self._finished else []
        else:
            wanted = self._loop_topics
        return {topic: self._final_step - self.counts[topic] for topic in wanted
                if self.counts[topic] < self._final_step}

    def _tick(self) -> None:
        if self._ended_at is None or self._writer is None:
            return
        self.take_samples()  # what arrived since the last take counts before the bag is judged complete
        now = time.monotonic()
        # Quiet for drain_timeout; or, every node's last timing report in, quiet for a tick of this timer.
        quiet = now - self._last_message > (REPORTED_QUIET if self.reported() else float(self.values['drain_timeout']))
        # Late-matched readers get the samples they missed (transient-local history), so wait
        # for every loop topic to be complete; give up after complete_timeout and say so.
        if quiet and not self.missing():
            self.close()
        elif now - self._ended_at > float(self.values['complete_timeout']):
            self.get_logger().error('closing an incomplete bag: missing ' + ', '.join(
                f'{count} {topic}' for topic, count in self.missing().items()))
            self.close()

    def flush(self) -> None:
        """Commit what was written so far (sqlite3): a kill -9 then loses at most ``flush_interval``."""
        storage = getattr(self._writer, 'storage', None) if self._writer is not None else None
        connection = getattr(storage, 'conn', None)
        if connection is not None:
            connection.commit()

    def close(self) -> None:
        """Close the bag (idempotent); the bag is complete and readable afterwards."""
        if self._writer is None:
            return
        self.take_samples()
        writer, self._writer = self._writer, None
        if self._ended_at is None:  # Ctrl-C or SIGTERM mid-test: the bag holds part of it, and says so
            from rtht_analysis.bag import CLOSED_BEFORE_END

            writer.set_custom_data('rtht.closed', CLOSED_BEFORE_END)
        writer.close()
        self.closed = True
        counts = ', '.join(f'{topic} {count}' for topic, count in self.counts.items())
        self.get_logger().info(f'bag closed: {self.path} ({counts})')

    def destroy_node(self) -> None:
        self._readers.destroy()
        super().destroy_node()

    def is_done(self) -> bool:
        """True once the bag is closed and ``stop_on_end`` asks the node to exit."""
        return self.closed and bool(self.values['stop_on_end'])


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run rtht_bringup recorder_node``."""
    return run_node(RecorderNode, args)


def main_with_view(args: list[str] | None = None) -> int:
    """Entry point of ``recorder_view_node`` (``rtht run --view``): the recorder and the live view in one
    process (one process less on a 2-core host). The view reads a loop topic only while a client watches
    a channel it feeds (:class:`rtht_view.node.ViewNode`), so with no client it costs the loop nothing.
    """
    from rtht_common.process import run_nodes
    from rtht_view.node import ViewNode

    return run_nodes([RecorderNode, ViewNode], args, lead=True)
