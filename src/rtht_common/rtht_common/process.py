"""The process around a node: executor choice, spinning, the Jazzy ``main``."""

from __future__ import annotations

import gc
import os
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from rtht_common.errors import ConfigError
from rtht_common.exiting import exit_process


def make_executor(context: Any = None) -> Any:
    """Executor of our nodes.

    The default is ``rclpy.experimental.EventsExecutor``, measured 1.5x faster than
    ``SingleThreadedExecutor`` on a four-process lockstep ring (``bench/executors.py``).
    ``RTHT_EXECUTOR=single`` selects the standard executor.
    """
    if os.environ.get('RTHT_EXECUTOR', 'events') == 'single':
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor

    return EventsExecutor(context=context)


def spin_until_done(nodes: Sequence[Node], done: Callable[[], bool] | None = None) -> None:
    """Spin ``nodes`` on one executor until shutdown (or ``done()``).

    A loop of ``spin_once(timeout)`` rather than ``spin()``: the EventsExecutor of
    this rclpy build hangs in ``spin()`` (ROS-FROM-PYPI.md); the timeout only bounds
    how long a shutdown takes to be noticed, it is not a sleep.
    """
    executor = make_executor()
    for node in nodes:
        executor.add_node(node)
    try:
        while rclpy.ok() and not (done is not None and done()):
            executor.spin_once(timeout_sec=0.1)
    finally:
        for node in nodes:
            executor.remove_node(node)
        executor.shutdown()


def _raise_executor_thread(nodes: Sequence[Node]) -> None:
    """Give the calling thread, which spins the executor, the highest ``executor_privileges()`` its
    nodes ask for (a reacting node's ``timing.priority`` in real time).

    Called once the nodes exist, so the middleware's threads, made with the context and the
    participant, keep the normal scheduler: raised with them (``chrt -a``), a 1 kHz test aborted
    within half a second, twice (docs/real-time.md); a thread started later inherits the priority.
    Of those, only the threads on the loop's path are raised with it, the receive threads and the event
    thread (:func:`rtht_common.scheduler.raise_middleware_threads`): each sample wakes a receive thread
    before the executor, and the event thread takes the writers' locks that a publication waits for.
    """
    from rtht_common.scheduler import raise_middleware_threads

    asked = [(request, node) for node in nodes
             if (request := getattr(node, 'executor_privileges', lambda: None)()) is not None]
    if asked:
        request, node = max(asked, key=lambda pair: pair[0].priority)
        if raise_calling_thread(node, request, thread='the executor thread'):
            raised = raise_middleware_threads(request.priority)
            if raised:
                node.get_logger().info(f'the middleware\'s receive and event threads ({", ".join(raised)}): '
                                       f'SCHED_FIFO {request.priority}')


def raise_calling_thread(node: Node, privileges: Any, *, thread: str) -> bool:
    """Ask the OS for ``privileges`` (:class:`rtht_common.scheduler.Privileges`) for the calling
    thread, named ``thread`` in ``node``'s log: one info line for what was granted, one warning
    line for each refusal. Whether the priority was granted."""
    from rtht_common.scheduler import apply_privileges

    granted = apply_privileges(privileges, warn=node.get_logger().warning, thread=thread)
    if granted:
        node.get_logger().info(f'{thread}: {", ".join(granted)}')
    return any(each.startswith('SCHED_FIFO') for each in granted)


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Standard Jazzy ``main`` of one node: init, build, spin, destroy, shutdown, exit."""
    return run_nodes([factory], args)


def run_nodes(factories: Sequence[Callable[[], Node]], args: list[str] | None = None, *,
              lead: bool = False, leave: bool = True) -> int:
    """Jazzy ``main`` of one or more nodes in one process, on one executor (``rtht run --composed``).

    A node whose start-up parameters are rejected prints the reason and the process exits 2.
    With one node (or ``lead``: the first of them), its ``is_done()`` (if any) ends the spin.
    ``leave``: once the nodes are closed and the context shut down, the process ends
    (:func:`rtht_common.exiting.exit_process`); else the code is returned, for a caller that has more
    to do (the composed node waits for its publisher process).
    """
    from rclpy.signals import SignalHandlerOptions

    # Ctrl-C and SIGTERM end the spin through a flag, polled between spins: the spin returns, the nodes
    # close (the recorder its bag), exit 0. Not rclpy's handler, which leaves a KeyboardInterrupt to be
    # raised wherever Python runs next -- inside the EventsExecutor's C++ that is std::terminate, an
    # abort that left the recorder's bag unclosed (seen in CI: a SIGINT during executor shutdown).
    rclpy.init(args=args if args is not None else sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    terminated: list[int] = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda signum, frame: terminated.append(signum))
    nodes: list[Node] = []
    code = 0
    try:
        for factory in factories:
            nodes.append(factory())
        if any(getattr(node, 'realtime', False) for node in nodes) and os.environ.get('RTHT_GC') != 'on':
            # The cyclic garbage collector pauses for milliseconds at unpredictable ticks; the loop
            # allocates no reference cycles per step, so in real time it is frozen and switched off
            # (reference counting still frees every message).
            gc.freeze()
            gc.disable()
        _raise_executor_thread(nodes)
        is_done = getattr(nodes[0], 'is_done', None) if len(nodes) == 1 or lead else None

        def done() -> bool:
            return bool(terminated) or (is_done is not None and bool(is_done()))

        spin_until_done(nodes, done)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (InvalidParameterValueException, InvalidParameterTypeException, ConfigError) as error:
        print(f'error: {error}', file=sys.stderr, flush=True)
        code = 2
    finally:
        # Shutting down: a second Ctrl-C or SIGTERM (or the launcher's SIGINT after the terminal's) must
        # not interrupt a node's close -- the recorder writes the bag's metadata there.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        for node in nodes:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    if leave:
        exit_process(code)
    return code
