"""``rtht run``'s own node on the test's graph: it hears the test start and end, tells every node to abort,
and looks out for another test graph in its namespaces.

The start handshake itself is the numerical node's (it starts the test once every required node is up and
READY; :mod:`rtht_common.handshake`); what the launcher sees of it is the first RUNNING ``test_status``.
The end is the first FINISHED or ABORTED. An abort of the launcher's own (a process died, another graph
shares the namespace) is an ABORTED ``test_status`` from ``rtht_run``: every node ends the test as on any
abort, the rig holds safe, the recorder closes the bag with the reason.
"""

from __future__ import annotations

import subprocess
import time
from collections import Counter
from collections.abc import Callable, Iterable
from typing import IO, Any

#: Names of the nodes a run can start (the rig driver's is added per run): what the foreign-graph check compares.
GRAPH_NODE_NAMES = ('numerical', 'transfer', 'rig_sim', 'passivity', 'recorder', 'link', 'view')
#: Seconds between two looks for another graph in this test's namespaces.
GRAPH_CHECK_INTERVAL = 0.25


class Progress:
    """Progress line on a terminal, every ~10 % otherwise."""

    def __init__(self, stream: IO[str] | None, label: str) -> None:
        self.stream = stream
        self.label = label
        self.tty = bool(stream is not None and stream.isatty())
        self._last_decile = -1

    def update(self, step: int, total: int) -> None:
        if self.stream is None or total <= 0:
            return
        fraction = step / total
        if self.tty:
            self.stream.write(f'\r{self.label}: step {step}/{total} ({100 * fraction:5.1f} %)')
            self.stream.flush()
        elif int(10 * fraction) > self._last_decile:
            self._last_decile = int(10 * fraction)
            self.stream.write(f'{self.label}: step {step}/{total} ({100 * fraction:.0f} %)\n')
            self.stream.flush()

    def done(self) -> None:
        if self.stream is not None and self.tty:
            self.stream.write('\n')
            self.stream.flush()


def duplicate_nodes(graph: Iterable[tuple[str, str]], namespaces: Iterable[str],
                    names: Iterable[str] | None = None) -> list[str]:
    """Fully qualified names that more than one node of ``graph`` ((name, namespace) pairs, as
    ``Node.get_node_names_and_namespaces`` gives them) has, within ``namespaces`` and, if ``names`` is
    given, among those node names (the graph's own: two idle tools that share a name are no test graph).

    ROS lets two nodes share a name; two test graphs in one namespace on one domain then hear each
    other's loop topics (a node joins the other test, a recorder records both), so a launcher that
    sees a duplicate of one of its nodes in its own namespaces ends its test rather than run it mixed.
    """
    ours = {space.rstrip('/') or '/' for space in namespaces}
    wanted = None if names is None else set(names)
    counts = Counter(f"{space.rstrip('/')}/{name}" for name, space in graph
                     if (space.rstrip('/') or '/') in ours and (wanted is None or name in wanted))
    return sorted(name for name, count in counts.items() if count > 1)


class TestWatch:
    """The launcher's node (``rtht_run_<pid>_<n>`` in ``namespace``) and what it heard: :attr:`final` (the
    FINISHED or ABORTED status, None while the test runs), :attr:`last_step`, :attr:`running_seen`."""

    def __init__(self, context: Any, *, name: str, namespace: str, progress: Progress,
                 on_running: Callable[[], None] | None, namespaces: list[str], names: Iterable[str]) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from rtht_common.qos import status_qos
        from rtht_msgs.msg import TestStatus

        self._status_type = TestStatus
        self.node = rclpy.create_node(name, namespace=namespace, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.progress = progress
        self._on_running = on_running
        self._namespaces = namespaces
        self._names = tuple(names)
        self._next_graph_check = 0.0
        self.final: Any = None
        self.last_step = 0
        self.running_seen = False
        self._hearing: Any = self.node.create_subscription(TestStatus, 'test_status', self._on_status, status_qos())
        self._publisher = self.node.create_publisher(TestStatus, 'test_status', status_qos())

    def stop_hearing(self) -> None:
        """The test has ended: leave ``test_status`` as a reader, so that no writer of the graph waits for this
        node's acknowledgement on its way out (the composed loop's publisher waits for every reader's, and a
        reliable reader acknowledges at the writer's next heartbeat: 2.5 s at the end of every composed run)."""
        if self._hearing is not None:
            self.node.destroy_subscription(self._hearing)
            self._hearing = None

    def _on_status(self, msg: Any) -> None:
        states = self._status_type
        self.last_step = max(self.last_step, int(msg.step))
        if msg.state == states.STATE_RUNNING:
            if not self.running_seen and self._on_running is not None:
                self._on_running()
            self.running_seen = True
            self.progress.update(int(msg.step), int(msg.total_steps))
        elif self.final is None and msg.state in (states.STATE_FINISHED, states.STATE_ABORTED):
            self.final = msg
            if msg.total_steps:
                self.progress.update(int(msg.step), int(msg.total_steps))

    def spin(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def foreign_graph(self, *, now: bool = False) -> str | None:
        """Why this test cannot go on, when another graph shares one of its namespaces (None: none does;
        looked at every :data:`GRAPH_CHECK_INTERVAL` unless ``now``)."""
        if not now:
            if time.monotonic() < self._next_graph_check:
                return None
            self._next_graph_check = time.monotonic() + GRAPH_CHECK_INTERVAL
        duplicates = duplicate_nodes(self.node.get_node_names_and_namespaces(), self._namespaces, self._names)
        if not duplicates:
            return None
        domain = self.node.context.get_domain_id()
        return (f'another test graph is running in this namespace on ROS_DOMAIN_ID {domain}: two nodes are named '
                f'{", ".join(duplicates)}; stop it (ros2 node list shows it), or give this test a --namespace '
                'of its own')

    def abort(self, reason: str, *, recorder: subprocess.Popen[bytes] | None) -> None:
        """Tell every node (ABORTED on ``test_status``: they stop, the recorder closes the bag with the
        reason) and wait for ``recorder`` to close it and exit (None: no recorder to wait for)."""
        from rtht_common.status import status_message

        self.node.get_logger().error(f'aborting the test: {reason}')
        self._publisher.publish(status_message(node='rtht_run', state=self._status_type.STATE_ABORTED,
                                               step=self.last_step, reason=reason,
                                               stamp_nanoseconds=self.node.get_clock().now().nanoseconds))
        self.wait_for_exit(recorder)

    def wait_for_exit(self, process: subprocess.Popen[bytes] | None, limit: float = 40.0) -> None:
        """Spin until ``process`` has exited (the recorder does on an ABORTED status, within its
        ``complete_timeout``, 15 s, of it; on a loaded host it may still be starting when the test is aborted)."""
        deadline = time.monotonic() + limit
        while process is not None and process.poll() is None and time.monotonic() < deadline:
            self.spin(0.1)

    def interrupted(self, grace: float = 1.0) -> bool:
        """Whether this process got the SIGINT that made a node exit with 0: rclpy's signal handler shuts
        the context down, possibly a moment after the node (which got the same Ctrl-C) already exited."""
        context = self.node.context
        deadline = time.monotonic() + grace
        while context.ok() and time.monotonic() < deadline:
            self.spin(0.05)
        return not context.ok()

    def close(self) -> None:
        """Leave the graph: a node that outlives its context (a raised LaunchError's traceback holds it) keeps its
        transient-local ABORTED on test_status, and a later test on this domain would start by hearing it (CI:
        two tests after the fault tests aborted at step 0 "by rtht_run: node recorder was killed by SIGKILL", the
        reason of an earlier test's kill -9)."""
        self.executor.shutdown()
        self.node.destroy_node()
