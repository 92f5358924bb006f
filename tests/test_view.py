"""Integration: the live view beside a running test, through a Foxglove protocol client.

The client (``tests/foxglove_client.py``, the ``websockets`` package) does what the Foxglove app
does: it reads the advertised channels, subscribes, gets and sets parameters and calls the abort.
Every test judges the view against the bag the recorder wrote of the same run.
"""

from __future__ import annotations

import json
import socket
import subprocess
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from foxglove_client import ProtocolClient
from loops import LENIENT

from rtht_analysis.bag import read_test_bag
from rtht_bringup.launcher import run_test
from rtht_common.topics import FIELDS, LOOP_TOPICS
from rtht_passivity.config import PARAMETERS as PASSIVITY
from rtht_view.steering import READ_ONLY

pytestmark = pytest.mark.graph

B = next(spec for spec in PASSIVITY if spec.name == 'b')
SINE = {'excitation.type': 'sine', 'excitation.amplitude': 10.0, 'excitation.frequency': 2.0, 'status_interval': 100}


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return int(probe.getsockname()[1])


class Run:
    """``run_test`` in a thread (the test is the operator meanwhile)."""

    def __init__(self, config: dict[str, dict[str, Any]], out: Path, **options: Any) -> None:
        self.result: Any = None
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, args=(config, out), kwargs=options, daemon=True)
        self._thread.start()

    def _run(self, config: dict[str, dict[str, Any]], out: Path, **options: Any) -> None:
        try:
            self.result = run_test(config, out, progress=None, view=True, timeout=300.0, **options)
        except BaseException as error:  # noqa: BLE001 - re-raised in the test's thread
            self.error = error

    def join(self) -> Any:
        self._thread.join(timeout=320.0)
        if self.error is not None:
            raise self.error
        assert self.result is not None, 'the run did not end'
        return self.result


def _newest_step(client: ProtocolClient, topic: str) -> int:
    samples = client.samples.get(topic, [])
    return samples[-1][1]['step'] if samples else -1


def test_the_view_shows_the_bags_samples_and_steers_b_at_one_step_boundary(tmp_path: Path) -> None:
    port = _free_port()
    # Real time, as a live view is used: in lockstep the test could end before the operator's sets, and
    # a test that ran faster than the client read lost the client's oldest messages (view.backlog).
    config = {'numerical': {**SINE, **LENIENT, 'duration': 12.0},
              'rig_sim': {'actuator.model': 'delay', 'specimen.model': 'linear', **LENIENT},
              'transfer': dict(LENIENT), 'passivity': {'b': 1.0, **LENIENT},
              # a fully loaded 2-core host can keep a node's answer past the 2 s default; a refusal is wanted here
              'view': {'port': port, 'parameter_timeout': 10.0}}
    run = Run(config, tmp_path / 'run', composed=True, namespace='/rig1')
    client = ProtocolClient(f'ws://127.0.0.1:{port}').start_reading()
    try:
        loop = [f'/rig1/{topic}' for topic in LOOP_TOPICS]
        derived = ['/rig1/view/tracking_error', '/rig1/view/delta_e']
        client.wait(lambda: set(loop + derived + ['/rig1/test_status', '/rig1/timing']) <= set(client.channels),
                    'every channel')
        client.subscribe(loop + derived + ['/rig1/test_status'])
        client.wait(lambda: _newest_step(client, '/rig1/energy') >= 1000, 'step 1000 in the view')
        assert client.get_parameters(['passivity.b'], 'before') == [{'name': 'passivity.b', 'type': 'float64',
                                                                       'value': 1.0}]
        assert client.set_parameter('passivity.b', 25, 'set')[0]['value'] == 25.0  # a whole number: sent as 25.0
        refusals = []
        for count, (request, value) in enumerate((('negative', -1.0), ('text', 'abc'))):
            assert client.set_parameter('passivity.b', value, request)[0]['value'] == 25.0
            client.wait(lambda count=count: len(client.statuses) > count, f'the refusal of {value!r}')
            refusals.append(client.statuses[-1])
        everything = client.get_parameters([], 'all')
    finally:
        result = run.join()
        client.close()
    assert result.summary['outcome'] == 'finished'  # the refused values did not stop it
    expected = [f'passivity.b: Setting parameter failed: {B.validate(-1.0)}',
                f'passivity.b: Setting parameter failed: {B.type_hint("abc")}']
    assert [status['message'] for status in refusals] == expected and all(s['level'] == 2 for s in refusals)
    names = {parameter['name'] for parameter in everything}
    assert {'passivity.b', 'passivity.enabled', 'transfer.compensator'} <= names
    assert not any(name.endswith(('.rate', '.timing.mode', '.use_sim_time')) for name in names)  # structural

    bag = read_test_bag(result.bag)
    gain = bag.traces['energy']['gain']
    switch = int(np.argmax(gain == 25.0))
    assert switch > 1000 and np.all(gain[:switch] == 1.0) and np.all(gain[switch:] == 25.0)
    for topic, fields in FIELDS.items():
        samples = client.samples[f'/rig1/{topic}']
        steps = np.array([data['step'] for _, data in samples])
        assert steps.size > 100, topic
        # 100 Hz of 1 kHz: one sample per 10 steps, the first of each (its successor where the view, best
        # effort, missed it: a view never holds up a writer)
        assert np.all(np.diff(steps // 10) >= 1) and np.mean(steps % 10 == 0) > 0.9, f'{topic}: not 100 Hz'
        trace = bag.traces[topic]
        for log_time, data in samples:
            assert trace['step'][data['step']] == data['step']
            assert log_time == trace['stamp'][data['step']], f'{topic}: not on the test timeline'
            for name in fields:
                assert data[name] == trace[name][data['step']], f'{topic}.{name} at step {data["step"]}'
    demand, feedback = bag.traces['displacement_demand'], bag.traces['physical_feedback']
    pairs = client.samples['/rig1/view/tracking_error']
    assert len(pairs) > 100
    for _, pair in pairs:
        step = pair['step']
        assert pair['error'] == demand['x'][step] - feedback['x'][step]
    energy = bag.traces['energy']
    for _, data in client.samples['/rig1/view/delta_e']:
        assert data['delta_e'] == energy['delta_e'][data['step']]
        assert data['damper_rate'] == energy['damper_rate'][data['step']]


def test_the_view_is_ready_only_once_it_has_the_parameters_of_every_node_it_offers() -> None:
    """READY (the start handshake) waits for each node of ``view.nodes``, one with no run-time parameter
    included: a test that starts then has every parameter offered from step 0."""
    import rclpy
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from rtht_common.testing import isolated_context, spin_until
    from rtht_view.node import ViewNode

    with isolated_context() as context:
        view = ViewNode(context=context, namespace='/viewready', parameter_overrides=[
            Parameter('port', value=0), Parameter('nodes', value=['passivity', 'rig_sim'])])
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(view)
        try:
            assert not spin_until(executor, lambda: view.ready.announced, timeout=1.0)
            assert view.ready.unmatched() == ['the parameters of /viewready/passivity',
                                              'the parameters of /viewready/rig_sim']
            passivity = rclpy.create_node('passivity', namespace='/viewready', context=context)
            passivity.declare_parameter('b', 3.0, ParameterDescriptor(description='gain'))
            executor.add_node(passivity)
            assert not spin_until(executor, lambda: view.ready.announced, timeout=1.0)  # rig_sim is not up
            rig = rclpy.create_node('rig_sim', namespace='/viewready', context=context)  # nothing run-time
            executor.add_node(rig)
            assert spin_until(executor, lambda: view.ready.announced, timeout=20.0), view.ready.unmatched()
            assert [(p.full_name, p.value) for p in view.parameters([])] == [('passivity.b', 3.0)]
        finally:
            executor.shutdown()
            view.close()


def test_the_view_reads_a_loop_topic_only_while_a_client_watches_a_channel_it_feeds() -> None:
    """No client: no loop reader, so a loop writer (which publishes only while an outside reader is
    matched) pays nothing for the view. A client on tracking_error makes the demand's and the feedback's
    readers, one on energy adds energy's; unsubscribing or leaving drops them. Asserted on the graph as
    the writers see it (the publishers' matched readers), not only on the view's own bookkeeping."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from rtht_common.qos import loop_qos
    from rtht_common.testing import isolated_context, spin_until
    from rtht_msgs import msg
    from rtht_view.node import ViewNode

    with isolated_context() as context:
        view = ViewNode(context=context, namespace='/viewdemand', parameter_overrides=[
            Parameter('port', value=0), Parameter('nodes', value=['passivity'])])
        writer = rclpy.create_node('writers', namespace='/viewdemand', context=context)
        publishers = {topic: writer.create_publisher(getattr(msg, kind.rsplit('/', 1)[-1]), topic, loop_qos())
                      for topic, kind in LOOP_TOPICS.items()}
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(view)

        def matched() -> list[str]:
            return sorted(topic for topic, publisher in publishers.items() if publisher.get_subscription_count())

        client = ProtocolClient(f'ws://127.0.0.1:{view.server.port}').start_reading()
        try:
            assert not spin_until(executor, lambda: matched() != [], timeout=1.0)
            assert view.reading == [] and matched() == []
            client.subscribe(['/viewdemand/view/tracking_error'])
            both = ['displacement_demand', 'physical_feedback']
            assert spin_until(executor, lambda: matched() == both, timeout=10.0), matched()
            assert view.reading == both
            client.subscribe(['/viewdemand/energy'])
            assert spin_until(executor, lambda: matched() == sorted([*both, 'energy']), timeout=10.0), matched()
            client.unsubscribe(['/viewdemand/view/tracking_error'])
            assert spin_until(executor, lambda: matched() == ['energy'], timeout=10.0), matched()
        finally:
            client.close()
        assert spin_until(executor, lambda: matched() == [], timeout=10.0), matched()  # the client left
        assert view.reading == []
        executor.shutdown()
        view.close()
        writer.destroy_node()


def test_the_operator_abort_from_the_view_ends_the_test_with_a_closed_bag_and_a_summary(tmp_path: Path) -> None:
    port = _free_port()
    config = {'numerical': {**SINE, 'duration': 120.0}, 'view': {'port': port}}
    run = Run(config, tmp_path / 'run')  # separate processes
    client = ProtocolClient(f'ws://127.0.0.1:{port}').start_reading()
    try:
        client.subscribe(['/energy'])
        client.wait(lambda: _newest_step(client, '/energy') >= 300, 'step 300 in the view')
        ok, answer = client.call_service('/view/abort', {})
        assert ok and answer['success'] and 'operator abort' in answer['message']
    finally:
        result = run.join()
        client.close()
    summary = json.loads((result.out / 'summary.json').read_text())
    assert summary['outcome'] == 'aborted' and summary['reason'] == 'view: operator abort'
    bag = read_test_bag(result.bag)  # closed: metadata.yaml written
    final = bag.final_status()
    assert final is not None and final['node'] == 'view' and final['reason'] == 'operator abort'
    steps = bag.traces['energy']['step']
    assert 300 <= steps[-1] < 120_000 and np.array_equal(steps, np.arange(steps.size))


def test_a_read_only_view_refuses_the_set_and_the_abort_and_the_test_runs_on(tmp_path: Path) -> None:
    port = _free_port()
    config = {'numerical': {**SINE, 'duration': 6.0}, 'view': {'port': port, 'read_only': True}}
    run = Run(config, tmp_path / 'run', composed=True)
    client = ProtocolClient(f'ws://127.0.0.1:{port}').start_reading()
    try:
        client.subscribe(['/energy'])
        client.wait(lambda: _newest_step(client, '/energy') >= 200, 'step 200 in the view')
        client.wait(lambda: client.get_parameters(['passivity.b'], f'get{len(client.parameters)}') != [],
                    'the parameters to be known')
        assert client.set_parameter('passivity.b', 25.0, 'set')[0]['value'] == 1.0
        client.wait(lambda: client.statuses, 'the refusal')
        assert client.statuses[-1]['message'] == 'passivity.b: ' + READ_ONLY.format(what='setting parameters')
        ok, message = client.call_service('/view/abort', {})
        assert not ok and READ_ONLY.format(what='the abort') in message
    finally:
        result = run.join()
        client.close()
    assert result.summary['outcome'] == 'finished'
    assert np.all(read_test_bag(result.bag).traces['energy']['gain'] == 1.0)


def test_rtht_run_view_on_a_port_in_use_is_one_line_and_exit_2(tmp_path: Path) -> None:
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = subprocess.run(['rtht', 'run', '--out', str(tmp_path / 'run'), '--view', '--view-port', str(port),
                               '--set', 'numerical.duration=1.0', '--set', 'numerical.excitation.type=sine',
                               '--set', 'numerical.excitation.amplitude=5.0'],
                              capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip() == (f'rtht run: --view: port {port} on 127.0.0.1 is in use (another view or '
                                   'program); choose another with --view-port')
    assert not (tmp_path / 'run').exists()  # nothing started


def test_a_bag_written_as_mcap_decodes_the_way_foxglove_decodes_it(tmp_path: Path) -> None:
    """Foxglove reads an MCAP bag through its ``ros2msg`` schemas alone; ``mcap-ros2-support`` does the
    same, independently of the rosbags library the recorder writes with."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    config = {'numerical': {**SINE, 'duration': 0.5}, 'rig_sim': {'actuator.model': 'servo'}}
    result = run_test(config, tmp_path / 'run', progress=None, storage='mcap')
    bag = read_test_bag(result.bag)
    decoded: dict[str, list[Any]] = {}
    (path,) = result.bag.glob('*.mcap')
    with path.open('rb') as stream:
        for schema, channel, _, message in make_reader(stream, decoder_factories=[DecoderFactory()]) \
                .iter_decoded_messages():
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            decoded.setdefault(channel.topic.lstrip('/'), []).append(message)
    assert {'test_status', 'timing', *LOOP_TOPICS} <= set(decoded)
    for topic, fields in FIELDS.items():
        trace = bag.traces[topic]
        assert [m.step for m in decoded[topic]] == trace['step'].tolist()
        for name in fields:
            assert np.array_equal([getattr(m, name) for m in decoded[topic]], trace[name]), f'{topic}.{name}'
