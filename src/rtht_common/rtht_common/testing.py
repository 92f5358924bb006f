"""Helpers for single-node tests: an isolated rclpy context and condition waits."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor


@contextmanager
def isolated_context() -> Iterator[Any]:
    """An rclpy context of its own (domain and discovery come from the environment).

    On exit the nodes still alive in it are destroyed before it is shut down: a node a failed test
    could not destroy (its assertion's traceback holds it) would otherwise keep its DDS participant
    in the graph for the rest of the process, where a later test on the same domain would meet it.
    """
    context = rclpy.Context()
    rclpy.init(args=['--ros-args'], context=context)
    try:
        yield context
    finally:
        _destroy_nodes_of(context)
        rclpy.try_shutdown(context=context)


def _destroy_nodes_of(context: Any) -> None:
    import gc

    from rclpy.node import Node

    # type(), not isinstance(): gc also lists weakref proxies, and isinstance() of a dead one raises ReferenceError
    for node in [each for each in gc.get_objects() if issubclass(type(each), Node) and each.context is context]:
        try:
            node.destroy_node()
        except Exception:  # noqa: BLE001 - already destroyed, or its executor still holds it: nothing to free
            pass


def spin_until(executor: SingleThreadedExecutor, condition: Callable[[], bool], timeout: float = 10.0) -> bool:
    """Spin ``executor`` until ``condition()`` holds or ``timeout`` (s) passes; return the condition."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True


class ParameterChanger:
    """Sets one parameter of a running graph through the standard service, mid-test.

    A node named ``tuner`` in a thread of its own: it waits until the test reports
    RUNNING at step ``at_step`` or later (``test_status``; make it publish often
    enough with the numerical ``status_interval``), then calls
    ``/<node>/set_parameters``. List ``tuner`` in the numerical node's
    ``start.required_nodes`` so the test cannot start before the tuner listens.
    """

    def __init__(self, *, node: str, name: str, value: Any, at_step: int) -> None:
        import threading

        self.node_name, self.name, self.value, self.at_step = node, name, value, at_step
        self.result: Any = None
        self.error: BaseException | None = None
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout=20.0):
            raise RuntimeError('the tuner node did not start')

    def _run(self) -> None:
        from rcl_interfaces.msg import Parameter as ParameterMsg
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        from rtht_common.qos import status_qos
        from rtht_msgs.msg import TestStatus

        with isolated_context() as context:
            node = rclpy.create_node('tuner', context=context)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            started: list[bool] = []

            def on_status(msg: TestStatus) -> None:
                if msg.state == TestStatus.STATE_RUNNING and msg.step >= self.at_step:
                    started.append(True)

            node.create_subscription(TestStatus, 'test_status', on_status, status_qos())
            from rtht_common.handshake import ReadyAnnouncer

            # No loop inputs: it announces READY (the start handshake) at once.
            ReadyAnnouncer(node, {}, node.create_publisher(TestStatus, 'test_status', status_qos()))
            client = node.create_client(SetParameters, f'/{self.node_name}/set_parameters')
            self._ready.set()
            try:
                if not client.wait_for_service(timeout_sec=30.0):
                    raise RuntimeError(f'/{self.node_name}/set_parameters not available')
                if not spin_until(executor, lambda: bool(started), timeout=60.0):
                    raise RuntimeError(f'the test never reached step {self.at_step}')
                message = Parameter(self.name, value=self.value).to_parameter_msg()
                future = client.call_async(SetParameters.Request(parameters=[ParameterMsg(
                    name=message.name, value=message.value)]))
                if not spin_until(executor, future.done, timeout=20.0):
                    raise RuntimeError('set_parameters did not answer')
                self.result = future.result().results[0]
            except BaseException as error:  # reported to the test thread by join()
                self.error = error
            finally:
                executor.shutdown()
                node.destroy_node()

    def join(self) -> Any:
        """Wait for the change; return its ``SetParametersResult`` (raise what went wrong)."""
        self._thread.join(timeout=90.0)
        if self.error is not None:
            raise self.error
        return self.result
