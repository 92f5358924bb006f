"""rclpy helpers shared by the nodes: QoS, parameter declaration, stamps, spinning.

Everything here is thin glue; the maths is in the pure cores.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rtht_common.errors import ConfigError, RthtError
from rtht_common.params import ParamSpec

#: History depth of the loop topics. Reliable delivery with transient-local
#: durability: a reader that matches late (start-up discovery races) still gets the
#: samples it missed, and a slow reader (the recorder) can lag this many samples
#: behind the loop before the writer would overwrite one.
LOOP_DEPTH = 20000


def loop_qos(depth: int = LOOP_DEPTH) -> QoSProfile:
    """QoS of every lockstep topic: reliable, transient local, keep last ``depth``.

    Reliable because lockstep must not lose samples (a loss stalls the loop, which
    then aborts with a reason); on a lossy link each lost packet costs a Fast DDS
    heartbeat period (~3 s, see ROS-FROM-PYPI.md), which the stall timeout must
    exceed.
    """
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def status_qos() -> QoSProfile:
    """QoS of ``test_status``: reliable and transient local, so late joiners see the state."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1000,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ROS descriptor of a spec: description with unit, range, choices, read-only.

    A ROS range is closed on both ends, so it is set only for such bounds; every
    constraint (one-sided or open bounds like ``b >= 0`` or ``rate > 0`` included) is
    also spelled out in ``additional_constraints``, which ``ros2 param describe`` shows.
    """
    descriptor = ParameterDescriptor(
        name=spec.name,
        description=spec.full_description(),
        read_only=spec.read_only,
    )
    constraint = spec.constraint_text()
    if constraint:
        descriptor.additional_constraints = f'{spec.name} {constraint}' if not spec.choices else constraint
        if spec.unit and not spec.choices:
            descriptor.additional_constraints += f' {spec.unit}'
    bounded = (spec.minimum is not None and spec.maximum is not None
               and not spec.exclusive_minimum and not isinstance(spec.default, (bool, str, list)))
    if bounded:
        assert spec.minimum is not None and spec.maximum is not None
        if spec.integer:
            descriptor.integer_range = [IntegerRange(
                from_value=int(spec.minimum), to_value=int(spec.maximum), step=1)]
        else:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(spec.minimum), to_value=float(spec.maximum), step=0.0)]
    return descriptor


class ParameterNode(Node):
    """A node whose parameters come from specs; a wrongly typed value is refused with a hint.

    rclpy checks the type against the descriptor before any callback runs and answers
    ``Wrong parameter type, expected 'Type.DOUBLE' got 'Type.INTEGER'``; ROS stays
    type-strict here, but the reason says how to write the value (``25.0``).
    """

    parameter_specs: dict[str, ParamSpec]

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> SetParametersResult:
        result = super().set_parameters_atomically(parameter_list)
        specs = getattr(self, 'parameter_specs', {})
        if not result.successful and result.reason.startswith('Wrong parameter type'):
            for parameter in parameter_list:
                spec = specs.get(parameter.name)
                declared = self._descriptors.get(parameter.name)
                if spec is not None and declared is not None and parameter.type_.value != declared.type:
                    result.reason = spec.type_hint(parameter.value)
                    break
        return result


def declare_parameters(
    node: Node,
    specs: Sequence[ParamSpec],
    *,
    on_change: Callable[[dict[str, Any]], None] | None = None,
    check_all: Callable[[dict[str, Any]], str | None] | None = None,
) -> dict[str, Any]:
    """Declare ``specs`` on ``node`` with descriptors and validation; return the values.

    The validating callback is registered before declaring, so an invalid override
    given at start-up is rejected with the spec's reason (the node then fails to
    start and says why). It answers ``successful=True`` for parameters it does not
    own. ``on_change`` runs in the post-set callback (registered after the declarations) with ``{name: value}`` of the
    accepted changes of owned parameters.
    """
    by_name = {spec.name: spec for spec in specs}
    if isinstance(node, ParameterNode):
        node.parameter_specs = by_name

    current: dict[str, Any] = {}

    def validate(parameters: list[Parameter]) -> SetParametersResult:
        proposed = dict(current)
        for parameter in parameters:
            spec = by_name.get(parameter.name)
            if spec is None:
                continue
            reason = spec.validate(parameter.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
            proposed[spec.name] = spec.coerce(parameter.value)
        if check_all is not None and len(proposed) == len(by_name):
            reason = check_all(proposed)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        current.update(proposed)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(validate)
    values: dict[str, Any] = {}
    for spec in specs:
        try:
            parameter = node.declare_parameter(spec.name, spec.default, _descriptor(spec))
        except InvalidParameterTypeException as error:
            override = node._parameter_overrides.get(spec.name)  # what -p or the params file gave
            value = override.value if override is not None else error
            raise ConfigError(f'{node.get_name()}: {spec.type_hint(value)}') from error
        except InvalidParameterValueException as error:
            raise ConfigError(f'{node.get_name()}: {error}') from error
        values[spec.name] = spec.coerce(parameter.value)
    if check_all is not None:
        reason = check_all(values)
        if reason is not None:
            raise ConfigError(reason)
    # Registered after declaring: rclpy also calls post-set callbacks for the
    # declarations, before the node has built its core from ``values``.
    if on_change is not None:
        def post_set(parameters: list[Parameter]) -> None:
            changed = {p.name: p.value for p in parameters if p.name in by_name}
            if changed:
                on_change(changed)
        node.add_post_set_parameters_callback(post_set)
    return values


def stamp_ns(epoch_ns: int, step: int, rate: float) -> int:
    """Header time of ``step``: test start plus ``step / rate`` (integer ns)."""
    return epoch_ns + round(step * 1e9 / rate)


def to_time_msg(nanoseconds: int) -> Any:
    """``builtin_interfaces/Time`` of an integer ns count."""
    from builtin_interfaces.msg import Time

    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def from_time_msg(stamp: Any) -> int:
    """Integer ns of a ``builtin_interfaces/Time``."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def test_status(*, node: str, state: int, step: int, stamp_nanoseconds: int | None, total_steps: int = 0,
                reason: str = '') -> Any:
    """A ``rtht_msgs/TestStatus`` message (stamp in ns; None leaves it zero)."""
    from rtht_msgs.msg import TestStatus

    status = TestStatus(step=step, total_steps=total_steps, state=state, node=node, reason=reason)
    if stamp_nanoseconds is not None:
        status.header.stamp = to_time_msg(stamp_nanoseconds)
    return status


def unexpected(step: int, error: BaseException) -> str:
    """Abort reason for an exception no core anticipated: the step, its type and message."""
    return f'unexpected {type(error).__name__} at step {step}: {error}'


def make_executor() -> Any:
    """Executor of our nodes.

    The default is ``rclpy.experimental.EventsExecutor``, measured 1.5x faster than
    ``SingleThreadedExecutor`` on a four-process lockstep ring (``bench/executors.py``).
    ``RTHT_EXECUTOR=single`` selects the standard executor.
    """
    if os.environ.get('RTHT_EXECUTOR', 'events') == 'single':
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


def spin_until_done(node: Node, done: Callable[[], bool] | None = None) -> None:
    """Spin ``node`` until shutdown (or ``done()``).

    A loop of ``spin_once(timeout)`` rather than ``spin()``: the EventsExecutor of
    this rclpy build hangs in ``spin()`` (ROS-FROM-PYPI.md); the timeout only bounds
    how long a shutdown takes to be noticed, it is not a sleep.
    """
    executor = make_executor()
    executor.add_node(node)
    try:
        while rclpy.ok() and not (done is not None and done()):
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.remove_node(node)
        executor.shutdown()


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Standard Jazzy ``main``: init, build, spin, destroy, shutdown.

    A node whose start-up parameters are rejected prints the reason and exits 2.
    """
    rclpy.init(args=args if args is not None else sys.argv)
    node: Node | None = None
    code = 0
    try:
        node = factory()
        done = getattr(node, 'is_done', None)
        spin_until_done(node, done)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (InvalidParameterValueException, InvalidParameterTypeException, ConfigError) as error:
        print(f'error: {error}', file=sys.stderr, flush=True)
        code = 2
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


class LockstepNode(ParameterNode):
    """Base of the loop nodes that react to their inputs (transfer, rig_sim, passivity).

    Subclasses declare their streams (topic -> offset, see
    :class:`rtht_common.lockstep.LockstepJoin`) and implement :meth:`on_step`, which
    runs once per complete step, in step order. A fault -- a lost or repeated
    sample, a rate mismatch, or an :class:`~rtht_common.errors.RthtError` from the
    core -- publishes ``test_status`` ABORTED with this node's name and the reason,
    and the node stops processing. The node also stops when any node reports the
    end of the test.
    """

    def __init__(self, node_name: str, specs: Sequence[ParamSpec], streams: dict[str, int],
                 **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        from rtht_common.lockstep import LockstepJoin
        from rtht_common.topics import TEST_STATUS
        from rtht_msgs.msg import TestStatus

        self._test_status_type = TestStatus
        self.values = declare_parameters(self, specs, on_change=self._on_change, check_all=self.check_parameters)
        self.rate = float(self.values['rate'])
        self.join = LockstepJoin(streams)
        self.qos = loop_qos()
        self.stopped = False
        self.last_step = -1
        self._epoch_ns: int | None = None
        self._status_publisher = self.create_publisher(TestStatus, TEST_STATUS, status_qos())
        self.create_subscription(TestStatus, TEST_STATUS, self._on_status, status_qos())

    def _on_change(self, changed: dict[str, Any]) -> None:
        self.values.update(changed)
        self.on_parameters_changed(changed)

    def check_parameters(self, values: dict[str, Any]) -> str | None:
        """Reason to reject a combination of parameter values (override where needed)."""
        return None

    def on_parameters_changed(self, changed: dict[str, Any]) -> None:
        """Apply accepted run-time parameter changes; ``self.values`` is up to date (override)."""

    def on_step(self, step: int, inputs: dict[str, Any]) -> None:
        """Process one complete step (override)."""
        raise NotImplementedError

    def subscribe_stream(self, msg_type: Any, topic: str, stream: str) -> None:
        """Subscribe ``topic`` as lockstep stream ``stream``."""
        self.create_subscription(msg_type, topic, lambda msg: self._offer(stream, msg), self.qos)

    def _offer(self, stream: str, msg: Any) -> None:
        from rtht_common.lockstep import LockstepError

        if self.stopped:
            return
        try:
            self.join.offer(stream, int(msg.step), msg)
        except LockstepError as error:
            self.fault(str(error))
            return
        while not self.stopped:
            ready = self.join.pop_ready()
            if ready is None:
                return
            step, inputs = ready
            if not self._clock_agrees(step, inputs):
                return
            try:
                self.on_step(step, inputs)
            except RthtError as error:
                self.fault(str(error))
                return
            except Exception as error:  # noqa: BLE001 - any bug must end the test, named, not stall it
                self.fault(unexpected(step, error))
                return
            self.last_step = step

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
        self.get_logger().error(f'aborting the test: {reason}')
        stamp = None if self._epoch_ns is None else stamp_ns(self._epoch_ns, max(self.last_step, 0), self.rate)
        self._status_publisher.publish(test_status(
            node=self.get_name(), state=self._test_status_type.STATE_ABORTED, step=max(self.last_step + 1, 0),
            stamp_nanoseconds=stamp, reason=reason))

    def _on_status(self, msg: Any) -> None:
        if msg.state in (self._test_status_type.STATE_FINISHED, self._test_status_type.STATE_ABORTED):
            self.stopped = True
