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
* **DDS off the critical path, and out of the process**: each tick's samples are packed
  (:data:`rtht_common.messages.TICK`) and written to a pipe without blocking; the
  ``loop_publisher`` process (:mod:`rtht_bringup.loop_publisher`) publishes every loop topic
  with the content and stamps the separate nodes publish, for the readers outside (the
  recorder, ``ros2 topic echo``). No reader can delay a step, and no DDS call holds this
  process's GIL. In real time a backlog (the publisher slower than the clock, as at 4096 Hz)
  waits in memory and goes out after the test; in lockstep, where nothing else paces the
  loop, the clock waits while more than :data:`LOCKSTEP_BACKLOG` ticks are unsent, so the
  bag keeps every step;
* **parameters at a step boundary**: a node's run-time change (``b``, ``enabled``, the
  compensator's gains) is queued by the executor thread and applied by the clock thread
  before its next tick, so no core is changed in the middle of a step;
* **the end**: FINISHED, or ABORTED with the name of the node whose core refused (as that
  node would report it), goes out on ``test_status`` after the samples before it; every node
  then ends as in the separate graph (the rig holds safe).
"""

from __future__ import annotations

import fcntl
import json
import os
import select
import subprocess
import threading
import time
from collections import deque
from collections.abc import Callable
from itertools import islice
from typing import Any, NoReturn

from rtht_bringup.loop_publisher import LENGTH, RELAY, RELAYED, START
from rtht_bringup.loop_publisher import NODE_NAME as LOOP_PUBLISHER
from rtht_common.exiting import exit_process
from rtht_common.messages import pack_dofs, pack_tick
from rtht_common.process import run_nodes
from rtht_common.status import unexpected
from rtht_common.step import LoopFault, TickedLoop
from rtht_msgs.msg import TestStatus
from rtht_numerical.node import NumericalNode
from rtht_passivity.node import PassivityNode
from rtht_rig_sim.node import RigSimNode
from rtht_transfer.node import TransferNode

#: Lockstep: most ticks waiting to be sent before the clock waits for the publisher process.
LOCKSTEP_BACKLOG = 2000
#: Lockstep: ticks a write to the publisher process carries.
LOCKSTEP_BATCH = 64
#: Real time: test time (s) a write to the publisher process carries (10 ticks at 1 kHz, 41 at 4096 Hz).
REALTIME_BATCH = 0.01
_F_SETPIPE_SZ = 1031


class FrameWriter:
    """Frames to a pipe without blocking the clock: what the pipe does not take now waits here,
    in order, and is sent by a later call (or by :meth:`flush` with ``block``).

    ``batch``: frames are written once that many wait (one ``write`` a batch, not a system call a
    tick: writing each 155-byte tick cost the lockstep clock thread about a tenth of its step);
    :meth:`flush` writes at once (the control frames, the end).
    """

    def __init__(self, fd: int, *, batch: int = 1, reader_pid: int | None = None) -> None:
        if batch < 1:
            raise ValueError(f'batch must be >= 1 frame, got {batch!r}')
        self.fd = fd
        self.batch = batch  # set again by the loop once its rate and mode are known
        os.set_blocking(fd, False)
        try:
            fcntl.fcntl(fd, _F_SETPIPE_SZ, 1 << 20)  # about 7,000 ticks in the pipe itself
        except OSError:
            pass
        self._waiting: deque[bytes] = deque()
        #: The reader is gone (a write found the pipe broken): nothing sent from now on reaches it.
        self.broken = False
        self._next_try = batch  # frames waiting at which send() writes next
        #: The process that reads the pipe, if known: the first blocking flush makes it normal (a real-time
        #: loop's publisher process is slack work under SCHED_IDLE; once this writer waits for it, it is not).
        self.reader_pid = reader_pid

    @property
    def backlog(self) -> int:
        """Frames not yet taken by the pipe."""
        return len(self._waiting)

    def send(self, frame: bytes) -> None:
        """Queue ``frame``; write what waits once a batch of frames does (after the pipe was found full, once a
        batch more does: each try joins up to 400 frames for nothing while the publisher process is behind)."""
        waiting = self._waiting
        waiting.append(frame)
        if len(waiting) >= self._next_try:
            self.flush()
            self._next_try = len(waiting) + self.batch

    def send_now(self, frame: bytes) -> None:
        """Queue ``frame`` and write what waits at once (a control frame: the publisher acts on it before a tick)."""
        self._waiting.append(frame)
        self.flush()

    def flush(self, *, block: bool = False, timeout: float = 60.0) -> None:
        """Write what waits, up to 64 KiB a call, until the pipe is full (then, with ``block``, wait).

        A blocking flush first puts the reader process back to the normal policy: idle beside two busy cores
        it got no core at all, not even to make itself normal, and the test's end waited for it until the
        launcher took its part as it was (a third of a 4096 Hz benchmark run's steps)."""
        deadline = time.monotonic() + timeout
        if block and self.reader_pid is not None:
            from rtht_common.scheduler import make_normal

            make_normal(process=self.reader_pid)
            self.reader_pid = None
        while self._waiting:
            count = min(len(self._waiting), 400)  # 400 ticks: about 59 KiB
            data = self._waiting[0] if count == 1 else b''.join(islice(self._waiting, count))
            try:
                written = os.write(self.fd, data)
            except BlockingIOError:
                written = 0
            except BrokenPipeError:
                self._waiting.clear()  # the publisher process is gone: nothing can take them
                self.broken = True
                return
            remaining = written
            while remaining:
                first = self._waiting[0]
                if len(first) <= remaining:
                    remaining -= len(first)
                    self._waiting.popleft()
                else:
                    self._waiting[0] = first[remaining:]
                    remaining = 0
            if written < len(data):  # the pipe is full
                if not block or time.monotonic() > deadline:
                    return
                select.select([], [self.fd], [], 0.1)

    def close(self) -> None:
        self.flush(block=True)
        os.close(self.fd)


def hear_reports(fd: int, numerical: Callable[[], NumericalNode | None]) -> threading.Thread:
    """A thread that reads the publisher process's reports from ``fd`` (blocked in ``read``, the GIL
    released: it costs the clock nothing) and hands each to the numerical node, whose executor ends the test
    with it (``crowded_reason``)."""
    def hear() -> None:
        with os.fdopen(fd, 'rb') as reports:
            for line in reports:
                node = numerical()
                if node is not None and not node.crowded_reason:
                    node.crowded_reason = line.decode(errors='replace').strip()

    thread = threading.Thread(target=hear, name='loop publisher reports', daemon=True)
    thread.start()
    return thread


class ComposedLoop:
    """Drives the cores of the four in-process nodes on the numerical node's clock thread."""

    def __init__(self, numerical: NumericalNode, transfer: TransferNode, rig: RigSimNode,
                 passivity: PassivityNode, writer: FrameWriter) -> None:
        self.numerical = numerical
        self.transfer = transfer
        self.rig = rig
        self.passivity = passivity
        self.writer = writer
        self._boundary: deque[Callable[[], None]] = deque()  # changes for the next step boundary
        self._boundary_lock = threading.Lock()
        self._relayed: deque[tuple[str, bytes]] = deque()  # the numerical node's messages for the next tick's frames
        self._made_at: dict[int, float] = {}  # step -> monotonic time its command was made
        self._ticks: TickedLoop | None = None
        self._dofs = False  # a linear model's DOF frame goes with each tick
        self._running = False
        for node in (transfer, rig, passivity):
            node.defer = self.at_step_boundary
            numerical.status_listeners.append(node.on_status)
        numerical.driver = self
        numerical.relay = self.relay
        settings = {'mode': numerical.mode, 'reliability': str(numerical.values['qos.reliability']),
                    'part': str(numerical.values['record.part']), 'rate': numerical.rate}
        text = json.dumps(settings).encode()
        writer.send_now(b'Q' + LENGTH.pack(len(text)) + text)
        # Lockstep: a write every LOCKSTEP_BATCH ticks; real time: every REALTIME_BATCH of test time, so a reader
        # outside (the view, ``ros2 topic echo``) sees a sample at most that much later than the clock made it.
        lockstep = numerical.mode == 'lockstep'
        writer.batch = LOCKSTEP_BATCH if lockstep else max(1, round(numerical.rate * REALTIME_BATCH))

    def _send_tick(self, closed: Any, opened: Any, gain: float) -> None:
        """A tick to the publisher process, its opened sample's DOF frame first (a linear model's every DOF)."""
        if opened is not None and self._dofs:
            self.writer.send(b'D' + pack_dofs(opened.sample))
        self.writer.send(b'T' + pack_tick(closed, opened, gain))

    # -- executor thread ----------------------------------------------------------
    def at_step_boundary(self, change: Callable[[], None]) -> None:
        """Apply ``change`` to a core before the next tick (at once when the clock is not running)."""
        with self._boundary_lock:
            if self._running:
                self._boundary.append(change)
                return
        change()

    def relay(self, topic: str, data: bytes) -> bool:
        """Take the numerical node's ``test_status`` or ``timing`` message ``data`` (CDR bytes) for the publisher
        process, which publishes it after the samples before it; False (publish it yourself) while the clock is
        not running or once that process is gone.

        While the clock runs, no DDS publication of this process's holds its GIL: each took 0.5-1 ms of the
        executor thread (a status every 0.5 s, a timing report every 1 s), and at 4096 Hz most bursts of late
        periods began within 10 ms of one. Either thread may call this; the clock thread writes the frames
        (:meth:`_period`, :meth:`_end_boundary`), so the writer keeps one user and the pipe its order."""
        with self._boundary_lock:
            if not self._running or self.writer.broken:
                return False
            self._relayed.append((topic, data))
        return True

    def _send_relayed(self, relayed: Any) -> None:
        for topic, data in relayed:
            self.writer.send(b'M' + RELAY.pack(RELAYED.index(topic), len(data)) + data)

    def start(self, numerical: NumericalNode) -> None:
        """The start gate opened (the numerical node's ``_start``): start the clock."""
        self._ticks = TickedLoop(numerical=numerical.core, transfer=self.transfer.core, rig=self.rig.core,
                                 passivity=self.passivity.core, steps=numerical.total_steps)
        self._running = True
        self._dofs = bool(numerical.core.sample().dof_x)
        self.writer.send_now(b'S' + START.pack(numerical._epoch_ns, numerical.rate))  # noqa: SLF001
        numerical.clock = numerical.make_clock(self._period, self._record)
        numerical.clock.start()

    def close(self) -> None:
        """Stop the clock thread and send what it left (shutdown: Ctrl-C, SIGTERM, the end)."""
        clock = self.numerical.clock
        if clock is not None:
            clock.stop()
        self._end_boundary()

    # -- clock thread -------------------------------------------------------------
    def _period(self, index: int) -> bool:
        try:
            return self._run_tick(index)
        except BaseException:
            self._end_boundary()  # the clock thread ends here: nothing may wait for it any more
            raise

    def _run_tick(self, index: int) -> bool:
        numerical = self.numerical
        ticks = self._ticks
        if numerical.state != numerical.RUNNING or ticks is None:
            return self._end_boundary()
        while self._boundary:
            self._boundary.popleft()()
        if self._relayed:
            with self._boundary_lock:
                relayed = list(self._relayed)
                self._relayed.clear()
            self._send_relayed(relayed)
        if not numerical.realtime and self.writer.backlog > LOCKSTEP_BACKLOG:
            self.writer.flush(block=True)
        try:
            tick = ticks.tick(index)
        except LoopFault as fault:
            gain = self.passivity.core.gain_in_force
            if fault.node == 'transfer' and ticks.closed is not None:  # step k-1 was completed first
                self.writer.send(b'T' + pack_tick(ticks.closed, None, gain))
            refused = fault.record
            if refused.reading is None and refused.command is None:  # its sample still counts
                self._send_tick(None, refused, gain)
            else:
                self.writer.send(b'T' + pack_tick(refused, None, gain))
            self.writer.flush()  # the samples before the ABORTED status
            numerical._abort(f'step {refused.step}: {fault.error}', node=fault.node)  # noqa: SLF001
            return self._end_boundary()
        except Exception as error:  # noqa: BLE001 - any bug must end the test, named, not stall it
            numerical._abort(unexpected(index, error))  # noqa: SLF001
            return self._end_boundary()
        self._send_tick(tick.closed, tick.opened, self.passivity.core.gain_in_force)
        if self.writer.broken:  # no part, no DDS: a test nobody records must end (its statuses go out from here)
            numerical._abort(f'step {index}: the composed loop\'s publisher process is gone (its pipe broke): '  # noqa: SLF001
                             'the loop\'s part of the bag ends here', node=LOOP_PUBLISHER)
            return self._end_boundary()
        now = time.monotonic()
        if tick.closed is not None:
            made = self._made_at.pop(tick.closed.step, None)
            if made is not None:
                numerical.timing.latency(now - made)
        if tick.opened is not None:
            self._made_at[tick.opened.step] = now
            return True
        numerical.state = numerical.FINISHED  # FINISHED after every sample: relayed, and the backlog handed over
        numerical._publish_status(TestStatus.STATE_FINISHED, numerical.core.step_index)  # noqa: SLF001
        numerical._publish_timing()  # noqa: SLF001
        numerical.get_logger().info(f'test finished after {numerical.core.step_index} steps')
        return self._end_boundary()

    def _record(self, index: int, nominal: float | None, started: float, finished: float) -> None:
        try:
            self.numerical._record_period(index, nominal, started, finished)  # noqa: SLF001 - the node's own figures
        except BaseException:
            self._end_boundary()
            raise

    def _end_boundary(self) -> bool:
        """The clock stops: changes queued from now on apply at once; those pending apply now; the messages it
        was to relay go to the publisher process with the rest of the samples (the backlog handed over: the
        end's status comes after them), or, that process gone, out of the numerical node's own publishers."""
        with self._boundary_lock:
            self._running = False
            pending = list(self._boundary)
            self._boundary.clear()
            relayed = list(self._relayed)
            self._relayed.clear()
        for change in pending:
            change()
        if relayed:
            self._send_relayed(relayed)
            self.writer.flush(block=True)
            if self.writer.broken:
                for topic, data in relayed:
                    self.numerical.publish_here(topic, data)
        return False


def _composed_nodes(writer: FrameWriter, made: dict[str, Any]) -> list[Callable[[], Any]]:
    """The four nodes, intra-process (into ``made``, by name), and the loop that drives them (made when the
    last is)."""

    def factory(name: str, cls: type) -> Callable[[], Any]:
        def build() -> Any:
            node = cls(intra_process=True)
            made[name] = node
            if len(made) == 4:
                loop = ComposedLoop(made['numerical'], made['transfer'], made['rig_sim'], made['passivity'], writer)
                node.close = loop.close  # run_nodes closes the nodes on shutdown: the clock first
            return node
        return build

    return [factory('rig_sim', RigSimNode), factory('passivity', PassivityNode), factory('transfer', TransferNode),
            factory('numerical', NumericalNode)]


def run(argv: list[str], publisher: subprocess.Popen[bytes], write_fd: int, report_fd: int) -> NoReturn:
    """The composed node's process, its ``loop_publisher`` already started (:mod:`rtht_bringup.composed_node`):
    the four nodes until shutdown, then the publisher's end (it publishes the rest, waits for its readers,
    exits), then this process's (:func:`rtht_common.exiting.exit_process`)."""
    writer = FrameWriter(write_fd, reader_pid=publisher.pid)
    made: dict[str, Any] = {}
    hear_reports(report_fd, lambda: made.get('numerical'))
    try:
        code = run_nodes(_composed_nodes(writer, made), argv, leave=False)
    finally:
        writer.close()
        try:
            publisher.wait(timeout=120.0)
        except subprocess.TimeoutExpired:
            publisher.kill()
    exit_process(code)
