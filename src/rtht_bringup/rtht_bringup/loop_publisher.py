"""The composed loop's DDS mouthpiece: a process of its own that publishes the loop topics.

The composed loop (:mod:`rtht_bringup.composed`) runs every step on one clock thread. A DDS
publication of a loop message to a reader in another process costs 60-100 us here, and does
not appear to release the GIL (a pure-Python thread beside a publishing loop ran at 30-44 % of
its solo rate), six a step: a publisher *thread* beside the
clock thread would hold the GIL for about half of every 1 ms period, and whenever the OS
preempted it there, the clock thread would wait a time slice. So the samples leave the
clock's process through a pipe (one non-blocking ``os.write`` a batch of ticks -- 64 in lockstep, 10 ms of
them in real time -- the GIL released) and this process -- node ``loop_publisher``, started by the composed process
with the same ROS arguments, so in the same namespace and domain -- publishes them, with
the content and stamps the separate nodes publish, as the same CDR bytes
(:mod:`rtht_common.cdr`: no message objects, about a quarter of the cost), for the
readers outside the process (``ros2 topic echo``, the live view, another host) -- only while
one is matched -- and writes every sample into the composed loop's part of the test's bag
(:mod:`rtht_common.bagfile`; the numerical node's ``record.part``). It is the one publisher of
each loop topic of the composed graph.

Frames on the pipe: ``Q`` + JSON (timing mode and reliability: the publishers are made),
``S`` + start (epoch ns, rate), ``T`` + :data:`rtht_common.messages.TICK`, ``D`` + a linear
model's every DOF (:func:`rtht_common.messages.pack_dofs`) before the tick whose sample it
belongs to, ``M`` + :data:`RELAY` (a topic of :data:`RELAYED` and a length) + that many CDR bytes: a
``test_status`` or ``timing`` message of the numerical node's, published here as it is, after the samples
before it (while the clock runs, the composed process publishes neither itself: a DDS publication holds its
GIL for 0.5-1 ms, and at 4096 Hz the clock thread's bursts of overruns began beside them). At the end of the
pipe (the composed process closed it, or died) it publishes what it has, waits for every
reader to acknowledge (reliable QoS, up to ``ACK_TIMEOUT``) and exits. It ignores SIGINT and
SIGTERM: the composed process ends it by closing the pipe, after its last sample.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import struct
import sys
import time
from collections.abc import Callable
from typing import Any

from rtht_common import cdr
from rtht_common.messages import NO_STEP, TICK, unpack_dofs
from rtht_common.stamps import stamp_ns
from rtht_common.topics import TEST_STATUS, TIMING

#: Seconds to wait at the end for the readers to acknowledge every sample: for all the publishers together, and
#: below the launcher's grace once every part is closed (:func:`rtht_bringup.processes.stop_writing`, 10 s), so
#: that a reader that never acknowledges cannot keep this process alive past the launcher. A matched reader
#: that is gone without a word (killed: it stays matched until its lease ends) held each publisher for this long
#: in turn, 30 s each: in a full-suite CI run a lockstep ``rtht report`` test's publisher outlived the launcher,
#: which had killed the composed process waiting for it.
ACK_TIMEOUT = 5.0
#: Seconds between two looks for a second publisher of the numerical node's input topics while the test runs.
CHECK_INTERVAL = 0.5
START = struct.Struct('<qd')
LENGTH = struct.Struct('<I')
#: An ``M`` frame's head: the index of its topic in :data:`RELAYED`, and the length of its CDR bytes.
RELAY = struct.Struct('<BI')
#: The topics whose messages the composed process hands over to be published here (``M`` frames).
RELAYED = (TEST_STATUS, TIMING)
#: This process's node name (the recorder knows it publishes the numerical node's timing reports, not its own).
NODE_NAME = 'loop_publisher'


class LoopPublisher:
    """The six loop-topic publishers of the composed graph, fed by frames."""

    def __init__(self, node: Any, report: Callable[[str], None] | None = None) -> None:
        self.node = node
        self.report = report  # tells the composed process why its test must end (a second graph's publisher)
        self._next_check: float | None = None  # the test runs: when to look for a second publisher next
        self.publishers: dict[str, Any] = {}
        self.relayed: list[Any] = []  # the publishers of RELAYED, in its order
        self.outputs: list[Any] = []  # the loop topics' outputs (rtht_common.loop_node.LoopOutput)
        self.part: Any = None  # the composed loop's part of the bag (the numerical node's record.part)
        self.epoch_ns = 0
        self.rate = 1.0
        self._dofs: tuple[tuple[float, ...], tuple[float, ...]] | None = None  # the next tick's DOF frame
        self._idle_once_started = False  # real time: SCHED_IDLE from the start frame on

    def configure(self, settings: dict[str, str]) -> None:
        from rtht_common.loop_node import LoopOutput, open_part
        from rtht_common.qos import loop_qos
        from rtht_common.topics import (
            ACTUATOR_COMMAND,
            DISPLACEMENT_DEMAND,
            ENERGY,
            LOOP_TOPICS,
            NUMERICAL_STATE,
            PASSIVITY_DAMPING,
            PHYSICAL_FEEDBACK,
        )

        # Lockstep composed runs many times faster than real time, and no reader outside can hold it back: its
        # writers keep a reader's depth of history (a reliable reader that lags that far loses nothing; they
        # publish only while a reader is matched, so a reader that joins an unread test still gets the present).
        # In real time a quarter of a second, as every loop writer.
        lockstep = settings['mode'] != 'realtime'
        qos = loop_qos(settings['mode'], settings['reliability'], rate=None if lockstep else float(settings['rate']))
        self._idle_once_started = not lockstep
        self.part = open_part(self.node, settings.get('part', ''), tuple(LOOP_TOPICS), realtime=not lockstep)
        # Every reader of these topics is outside the process (the loop runs in the composed one): each sample
        # goes into the part, and on DDS only while a reader is matched.
        # Whether a reader is matched is asked once a read of the pipe (a batch of ticks), not six times a tick.
        outputs = {topic: LoopOutput(self.node, topic, qos, self.part, on_demand=True, polled=True)
                   for topic in LOOP_TOPICS}
        self.outputs = list(outputs.values())
        self.publishers = {topic: output.publisher for topic, output in outputs.items()}
        publish = {topic: output.publish for topic, output in outputs.items()}
        from rtht_common.qos import status_qos
        from rtht_msgs.msg import TestStatus, Timing

        self.relayed = [self.node.create_publisher(kind, topic, status_qos())
                        for kind, topic in zip((TestStatus, Timing), RELAYED, strict=True)]
        self._await_readers(self.outputs)
        self.poll_readers()
        self._feedback, self._damping, self._energy = (publish[PHYSICAL_FEEDBACK], publish[PASSIVITY_DAMPING],
                                                       publish[ENERGY])
        self._state, self._demand, self._command = (publish[NUMERICAL_STATE], publish[DISPLACEMENT_DEMAND],
                                                    publish[ACTUATOR_COMMAND])

    def _await_readers(self, outputs: list[Any], *, settle: float = 0.3, limit: float = 2.0) -> None:
        """Before the first tick: wait (``settle`` s at least, ``limit`` at most) until each writer has matched
        every reader the graph shows, so that a reader outside that was there before the start gets the first
        step (the ticks wait in the pipe meanwhile: none is lost, the clock waits for none)."""
        started = time.monotonic()
        while time.monotonic() - started < limit:
            if time.monotonic() - started >= settle and not any(output.unmatched(self.node) for output in outputs):
                return
            time.sleep(0.02)

    def poll_readers(self) -> None:
        """Whether each loop topic has a reader now: its samples go on DDS until the next poll if so."""
        for output in self.outputs:
            output.poll()

    def start(self, epoch_ns: int, rate: float) -> None:
        self.epoch_ns, self.rate = epoch_ns, rate
        self._next_check = 0.0
        if self._idle_once_started:
            # Beside the real-time clock thread this whole process is slack work (a part, and DDS for the readers
            # outside): under SCHED_IDLE, it never holds the core the clock thread wakes up on. Only from the
            # start: idle while it made its writers, it got no core at all on a busy host, and the test never
            # started ("graph incomplete after 30 s: missing a publisher of displacement_demand (loop_publisher)",
            # with two CPU-bound processes beside the test).
            from rtht_common.scheduler import make_background

            make_background(process=True)

    def watch(self, now: float) -> None:
        """Every :data:`CHECK_INTERVAL` s of the test, look for a second publisher of the numerical node's
        inputs (another graph in this namespace) and report the reason to end the test, once. Done here and
        not by the composed numerical node: each look is two graph queries that hold the GIL for 40-150 us,
        and in the composed process that GIL is the clock thread's."""
        if self.report is None or self._next_check is None or now < self._next_check:
            return
        from rtht_common.loop_node import crowded_input
        from rtht_common.step import NUMERICAL_INPUTS

        self._next_check = now + CHECK_INTERVAL
        reason = crowded_input(self.node, NUMERICAL_INPUTS)
        if reason:
            self.report(reason)
            self._next_check = None

    def dofs(self, dof_x: tuple[float, ...], dof_v: tuple[float, ...]) -> None:
        """The DOF frame of the next tick's opened sample (a linear model)."""
        self._dofs = (dof_x, dof_v)

    def tick(self, data: memoryview, offset: int) -> None:
        """Publish one tick's samples (:data:`rtht_common.messages.TICK`) as CDR bytes
        (:mod:`rtht_common.cdr`: no message objects), unpacked in place (no dict, no field objects:
        this runs six publications a step, and at 25 us a tick the unpacking cost as much as they did)."""
        (closed, has_reading, x, f, has_energy, e_p, e_n, delta_e, c_d, f_d, gain, carried, opened,
         sx, sv, sf, sf_n, sf_d, sc_d, has_command, cx, cff) = TICK.unpack_from(data, offset)
        if closed != NO_STEP and has_reading:
            nanoseconds = stamp_ns(self.epoch_ns, closed, self.rate)
            self._feedback(cdr.feedback(nanoseconds, closed, x, f, closed))
            if has_energy:
                self._damping(cdr.damping(nanoseconds, closed, c_d))
                self._energy(cdr.energy(nanoseconds, closed, e_p, e_n, delta_e, c_d, f_d, gain, carried))
        if opened != NO_STEP:
            nanoseconds = stamp_ns(self.epoch_ns, opened, self.rate)
            if self._dofs is not None:
                (dof_x, dof_v), self._dofs = self._dofs, None
                self._state(cdr.numerical_state_fields(nanoseconds, opened, sx, sv, sf, sf_n, sf_d, sc_d, dof_x, dof_v))
            else:
                self._state(cdr.numerical_state_fields(nanoseconds, opened, sx, sv, sf, sf_n, sf_d, sc_d))
            self._demand(cdr.demand(nanoseconds, opened, sx, sv))
            if has_command:
                self._command(cdr.command(nanoseconds, opened, cx, cff))

    def relay(self, index: int, data: bytes) -> None:
        """Publish the numerical node's message ``data`` (CDR bytes) on topic ``RELAYED[index]``."""
        self.relayed[index].publish(data)

    def wait_for_readers(self, timeout: float) -> None:
        """Until every reader acknowledged every sample of every publisher, or ``timeout`` s for all of them."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + timeout
        for publisher in [*self.publishers.values(), *self.relayed]:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return
            publisher.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9)))


def serve(fd: int, publisher: LoopPublisher) -> None:
    """Read frames from ``fd`` until its end, publishing each (and watching for another graph)."""
    buffer = bytearray()
    while True:
        chunk = os.read(fd, 1 << 16)
        if not chunk:
            return
        buffer += chunk
        offset = _frames(memoryview(buffer), publisher)
        del buffer[:offset]
        publisher.poll_readers()
        publisher.watch(time.monotonic())


def _frames(view: memoryview, publisher: LoopPublisher) -> int:
    """Handle every complete frame of ``view``; return how many bytes they took."""
    offset = 0
    size = len(view)
    while offset < size:
        kind = view[offset:offset + 1].tobytes()
        if kind == b'T':
            if offset + 1 + TICK.size > size:
                break
            publisher.tick(view, offset + 1)
            offset += 1 + TICK.size
        elif kind == b'D':
            dofs = unpack_dofs(view, offset + 1)
            if dofs is None:
                break
            publisher.dofs(dofs[0], dofs[1])
            offset += 1 + dofs[2]
        elif kind == b'M':
            if offset + 1 + RELAY.size > size:
                break
            index, length = RELAY.unpack_from(view, offset + 1)
            end = offset + 1 + RELAY.size + length
            if end > size:
                break
            publisher.relay(index, view[offset + 1 + RELAY.size:end].tobytes())
            offset = end
        elif kind == b'S':
            if offset + 1 + START.size > size:
                break
            publisher.start(*START.unpack_from(view, offset + 1))
            offset += 1 + START.size
        elif kind == b'Q':
            if offset + 1 + LENGTH.size > size:
                break
            (length,) = LENGTH.unpack_from(view, offset + 1)
            end = offset + 1 + LENGTH.size + length
            if end > size:
                break
            publisher.configure(json.loads(view[offset + 1 + LENGTH.size:end].tobytes()))
            offset = end
        else:
            raise ValueError(f'loop_publisher: unknown frame {kind!r} at byte {offset}')
    return offset


def _reporter(fd: int) -> Callable[[str], None]:
    """A line of text to the composed process on ``fd`` (gone already: it has ended its test anyway)."""
    def report(reason: str) -> None:
        try:
            os.write(fd, reason.encode() + b'\n')
        except OSError:
            pass

    return report


def main(args: list[str] | None = None) -> int:
    """``python -m rtht_bringup.loop_publisher --fd N [--ros-args ...]`` (started by the composed node)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    argv = list(sys.argv[1:] if args is None else args)
    parser = argparse.ArgumentParser(prog='loop_publisher')
    parser.add_argument('--fd', type=int, required=True)
    parser.add_argument('--report-fd', type=int, help='where to write the reason the test must end (one line)')
    own, ros_args = parser.parse_known_args(argv)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)  # the composed process ends us by closing the pipe
    rclpy.init(args=['loop_publisher', *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(NODE_NAME)
    publisher = LoopPublisher(node, None if own.report_fd is None else _reporter(own.report_fd))
    try:
        serve(own.fd, publisher)
        from rtht_common.scheduler import make_normal

        make_normal()  # the loop has ended: what this process still has to write and send must not wait for a core
        if publisher.part is not None:  # whole now: closed before the readers' acknowledgements are awaited
            publisher.part.close()
        publisher.wait_for_readers(ACK_TIMEOUT)
    finally:
        if publisher.part is not None:
            publisher.part.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    from rtht_common.exiting import exit_process

    exit_process(main())
