"""The passivity node in one process: descriptors, the standard parameter service, run-time b."""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from rtht_common.errors import ConfigError
from rtht_common.qos import loop_qos, status_qos
from rtht_common.testing import isolated_context, spin_until
from rtht_msgs.msg import Energy, NumericalState, PhysicalFeedback, TestStatus
from rtht_passivity.node import PassivityNode


@contextmanager
def _graph(*overrides: Parameter) -> Iterator[dict[str, Any]]:
    with isolated_context() as context:
        node = PassivityNode(context=context, parameter_overrides=[Parameter('b', value=2.0), *overrides])
        import rclpy

        peer = rclpy.create_node('peer', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.add_node(peer)
        energies: list[Energy] = []
        peer.create_subscription(Energy, 'energy', energies.append, loop_qos())
        yield {'node': node, 'peer': peer, 'executor': executor, 'energies': energies,
               'feedback': peer.create_publisher(PhysicalFeedback, 'physical_feedback', loop_qos()),
               'state': peer.create_publisher(NumericalState, 'numerical_state', loop_qos()),
               'client': peer.create_client(SetParameters, '/passivity/set_parameters')}
        executor.shutdown()
        node.destroy_node()
        peer.destroy_node()


@pytest.fixture
def graph() -> Iterator[dict[str, Any]]:
    with _graph() as made:
        yield made


@pytest.fixture
def po_pc_graph() -> Iterator[dict[str, Any]]:
    with _graph(Parameter('method', value='po_pc'), Parameter('po_pc.dead_band', value=0.0)) as made:
        yield made


def _set(graph: dict[str, Any], name: str, value: ParameterValue) -> Any:
    client = graph['client']
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(SetParameters.Request(parameters=[ParameterMsg(name=name, value=value)]))
    assert spin_until(graph['executor'], future.done)
    return future.result().results[0]


def _double(value: float) -> ParameterValue:
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)


def _send_step(graph: dict[str, Any], step: int, x: float, f: float, v: float) -> None:
    feedback = PhysicalFeedback(step=step, x=x, f=f)
    feedback.header.stamp.nanosec = step * 1_000_000
    state = NumericalState(step=step, v=v)
    state.header.stamp.nanosec = step * 1_000_000
    graph['feedback'].publish(feedback)
    graph['state'].publish(state)
    assert spin_until(graph['executor'], lambda: len(graph['energies']) > step)


def test_descriptors_document_units_ranges_and_read_only(graph: dict[str, Any]) -> None:
    node = graph['node']
    gain = node.describe_parameter('b')
    assert 'N s/(J m)' in gain.description and not gain.read_only
    assert node.describe_parameter('rate').read_only
    assert node.get_parameter('b').value == 2.0


@pytest.mark.parametrize('value, reason', [(-1.0, 'b must be >= 0'), (math.nan, 'b must be finite'),
                                           (math.inf, 'b must be finite')])
def test_bad_gain_is_rejected_through_the_parameter_service(graph: dict[str, Any], value: float,
                                                            reason: str) -> None:
    result = _set(graph, 'b', _double(value))
    assert not result.successful and reason in result.reason
    assert graph['node'].get_parameter('b').value == 2.0


def test_read_only_parameter_is_rejected(graph: dict[str, Any]) -> None:
    result = _set(graph, 'rate', _double(2000.0))
    assert not result.successful and 'read-only' in result.reason


def test_gain_change_takes_effect_at_the_next_step(graph: dict[str, Any]) -> None:
    # A 3-sample lag of x_P behind x_N on a spring: positive delta_e builds up.
    for step in range(3):
        _send_step(graph, step, x=0.0, f=0.0, v=0.1)
    _send_step(graph, 3, x=0.001, f=2.13, v=0.0)
    energies = graph['energies']
    assert energies[3].gain == 2.0 and energies[3].damper_rate == pytest.approx(2.0 * energies[3].delta_e)
    assert _set(graph, 'b', _double(25.0)).successful
    _send_step(graph, 4, x=0.002, f=4.26, v=0.0)
    assert energies[4].gain == 25.0
    assert energies[4].damper_rate == pytest.approx(25.0 * energies[4].delta_e)
    assert _set(graph, 'enabled', ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=False)).successful
    _send_step(graph, 5, x=0.003, f=6.39, v=0.0)
    assert energies[5].gain == 0.0 and energies[5].damper_rate == 0.0 and energies[5].delta_e > 0.0


def test_invalid_start_up_override_fails_with_the_reason() -> None:
    with isolated_context() as context:
        with pytest.raises(ConfigError, match='b must be >= 0'):
            PassivityNode(context=context, parameter_overrides=[Parameter('b', value=-3.0)])


def test_an_integer_start_up_override_says_how_to_write_a_double() -> None:
    """ROS is type-strict (``-p b:=25`` is an integer); the refusal shows the accepted spelling."""
    with isolated_context() as context:
        with pytest.raises(ConfigError, match=r'b is a double parameter in N s/\(J m\); got 25: write it as 25.0'):
            PassivityNode(context=context, parameter_overrides=[Parameter('b', value=25)])


def test_an_integer_through_the_parameter_service_is_refused_with_the_spelling(graph: dict[str, Any]) -> None:
    """``ros2 param set /passivity b 25`` sends an integer: refused, and the reason says ``25.0``."""
    result = _set(graph, 'b', ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=25))
    assert not result.successful
    assert result.reason == 'b is a double parameter in N s/(J m); got 25: write it as 25.0'
    assert graph['node'].get_parameter('b').value == 2.0


def test_one_sided_and_open_bounds_are_published_in_the_descriptor(graph: dict[str, Any]) -> None:
    """A ROS range is closed on both ends; b >= 0 and rate > 0 go in additional_constraints."""
    node = graph['node']
    gain, rate = node.describe_parameter('b'), node.describe_parameter('rate')
    assert gain.additional_constraints == 'b >= 0 N s/(J m)' and not gain.floating_point_range
    assert rate.additional_constraints == 'rate > 0, <= 100000 Hz'
    assert '(>= 0)' in gain.description


def _statuses(graph: dict[str, Any]) -> list[TestStatus]:
    statuses: list[TestStatus] = []
    graph['peer'].create_subscription(TestStatus, 'test_status', statuses.append, status_qos())
    return statuses


def test_constant_header_stamps_abort_with_a_rate_mismatch_not_an_exception(graph: dict[str, Any]) -> None:
    statuses = _statuses(graph)
    for step in range(2):
        graph['feedback'].publish(PhysicalFeedback(step=step))  # every stamp zero
        graph['state'].publish(NumericalState(step=step))
    assert spin_until(graph['executor'], lambda: any(s.state == TestStatus.STATE_ABORTED for s in statuses))
    aborted = next(s for s in statuses if s.state == TestStatus.STATE_ABORTED)
    assert aborted.node == 'passivity' and 'rate mismatch at step 1: the stamps do not advance' in aborted.reason


def test_an_unexpected_exception_in_a_step_aborts_the_test_naming_the_node(graph: dict[str, Any]) -> None:
    """A bug in a core must end the test ABORTED, named, not look like a stall of another node."""
    statuses = _statuses(graph)

    def broken(**kwargs: Any) -> Any:
        raise ZeroDivisionError('float division by zero')

    graph['node'].core.update = broken
    feedback = PhysicalFeedback(step=0)
    state = NumericalState(step=0)
    graph['feedback'].publish(feedback)
    graph['state'].publish(state)
    assert spin_until(graph['executor'], lambda: any(s.state == TestStatus.STATE_ABORTED for s in statuses))
    aborted = next(s for s in statuses if s.state == TestStatus.STATE_ABORTED)
    assert aborted.node == 'passivity'
    assert aborted.reason == 'unexpected ZeroDivisionError at step 0: float division by zero'


@pytest.mark.parametrize(('argument', 'line'), [
    ('bb:=1.0', "error: passivity: unknown parameter 'bb' (did you mean 'b'?) given with -p "
                '(ros2 param list /passivity lists them)'),
    ('passivity:bb:=1.0', "error: passivity: unknown parameter 'bb' (did you mean 'b'?) given with -p "
                          '(ros2 param list /passivity lists them)'),
    ('b:=-1.0', 'error: passivity: b must be >= 0 N s/(J m), got -1.0'),
    ('b:=abc', "error: passivity: b is a double parameter in N s/(J m); got 'abc', which is text, not a number: "
               'write a number such as 1.0'),
])
def test_a_refused_command_line_parameter_is_one_line_and_exit_2_before_the_node_runs(argument: str,
                                                                                     line: str) -> None:
    """What ``ros2 run rtht_passivity passivity_node --ros-args -p ...`` prints when it refuses a value
    or a misspelled name (the node alone, no graph): one line, exit 2."""
    import subprocess

    from rtht_bringup.launcher import executable

    done = subprocess.run([str(executable('rtht_passivity', 'passivity_node')), '--ros-args', '-p', argument],
                          capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert done.returncode == 2
    assert [text for text in (done.stdout + done.stderr).splitlines() if text.strip()] == [line]


def test_a_parameter_for_another_node_is_not_this_nodes_business() -> None:
    from rtht_common.parameters import command_line_parameters

    class Named:
        def get_name(self) -> str:
            return 'passivity'

    argv = ['x', '--ros-args', '-p', 'b:=1.0', '-p', 'transfer:order:=2', '--param', '/rig1/passivity:enabled:=true',
            '--', '-p', 'ignored:=1']
    assert command_line_parameters(Named(), argv) == ['b', 'enabled']  # type: ignore[arg-type]


def test_po_pc_ignores_b_and_its_method_cannot_change_mid_test(po_pc_graph: dict[str, Any]) -> None:
    """``method`` is read-only (a set while the test runs is refused); under po_pc a set of b is accepted
    and changes nothing: the damper is delta_e / (dT v_N^2), the energy messages carry gain 0."""
    graph = po_pc_graph
    refused = _set(graph, 'method', ParameterValue(type=ParameterType.PARAMETER_STRING, string_value='paper'))
    assert not refused.successful and 'read-only' in refused.reason
    for step in range(3):
        _send_step(graph, step, x=0.0, f=0.0, v=0.1)
    _send_step(graph, 3, x=0.001, f=2.13, v=0.05)
    assert _set(graph, 'b', _double(25.0)).successful
    _send_step(graph, 4, x=0.002, f=4.26, v=0.05)
    energies = graph['energies']
    for sample in energies[3:5]:
        assert sample.gain == 0.0 and sample.delta_e > 0.0
        assert sample.damper_rate == pytest.approx(sample.delta_e / (1e-3 * 0.05 ** 2))
