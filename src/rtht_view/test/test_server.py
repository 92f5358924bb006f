"""The Foxglove WebSocket server of the view, through a protocol client (no ROS: a fake node behind it)."""

from __future__ import annotations

import json
import socket
from typing import Any

import pytest
from foxglove_client import ProtocolClient

from rtht_common.errors import ConfigError
from rtht_view.feed import Outgoing
from rtht_view.schema import Field, MessageDefinition, json_schema
from rtht_view.server import ViewServer
from rtht_view.steering import ParameterTable, Refused, RemoteParameter

ENERGY = MessageDefinition('rtht_msgs/msg/Energy', (Field('header', 'std_msgs/Header'), Field('step', 'uint64'),
                                                     Field('delta_e', 'float64', 'delta_e (J)', 'J')))
BACKLOG = 64
CHANNELS = {'energy': ('/rig1/energy', ENERGY), 'blob': ('/rig1/blob', MessageDefinition('B', (
    Field('step', 'uint64'), Field('text', 'string'))))}


class FakeNode:
    """Steering as the node does it: b >= 0 is accepted, anything else refused with a reason."""

    def __init__(self) -> None:
        self.table = ParameterTable()
        self.table.add(RemoteParameter(node='/rig1/passivity', label='passivity', name='b', kind='double', value=1.0))
        self.aborts = 0
        self.refuse_abort = False

    def parameters(self, names: list[str]) -> list[RemoteParameter]:
        return self.table.get(names)

    def set_parameter(self, full_name: str, value: Any) -> RemoteParameter:
        parameter = self.table.route(full_name)
        if not isinstance(value, (int, float)) or value < 0:
            raise Refused(f'{full_name}: Setting parameter failed: b must be >= 0, got {value!r}')
        updated = self.table.update(parameter.node, parameter.name, float(value))
        assert updated is not None
        return updated

    def abort(self) -> str:
        if self.refuse_abort:
            raise Refused('read-only view: the abort from the view is refused')
        self.aborts += 1
        return 'aborted'


@pytest.fixture
def served() -> Any:
    node = FakeNode()
    server = ViewServer(host='127.0.0.1', port=0, backlog=BACKLOG, channels=CHANNELS, steering=node,
                        abort_service='/rig1/view/abort')
    yield server, node
    server.stop()


def _sample(step: int) -> Outgoing:
    stamp = 1_000_000_000 + step * 1_000_000
    return Outgoing('energy', {'header': {'stamp': {'sec': 1, 'nsec': step * 1_000_000}, 'frame_id': ''},
                               'step': step, 'delta_e': 0.5 * step}, stamp)


def test_channels_are_advertised_by_topic_with_the_message_schemas_and_samples_keep_their_stamps(served: Any) -> None:
    server, _ = served
    client = ProtocolClient(server.url).start_reading()
    try:
        client.wait(lambda: len(client.channels) == 2, 'the advertisement')
        assert client.server_info['capabilities'] == ['parameters', 'parametersSubscribe', 'services', 'time']
        channel = client.channels['/rig1/energy']
        assert channel['encoding'] == 'json' and channel['schemaEncoding'] == 'jsonschema'
        assert json.loads(channel['schema']) == json_schema(ENERGY)
        assert client.services['/rig1/view/abort']['type'] == 'std_srvs/srv/Trigger'
        client.subscribe(['/rig1/energy'])
        client.wait(lambda: server.channels['energy'].has_sinks(), 'the subscription to reach the server')
        server.send([_sample(step) for step in range(5)])
        client.wait(lambda: len(client.samples.get('/rig1/energy', [])) == 5, 'five samples')
        assert [(t, d['step'], d['delta_e']) for t, d in client.samples['/rig1/energy']] == [
            (1_000_000_000 + s * 1_000_000, s, 0.5 * s) for s in range(5)]
        client.wait(lambda: client.times, 'the test time')
        assert client.times[0] == 1_000_000_000 + 4 * 1_000_000
    finally:
        client.close()


def test_parameters_get_all_set_one_and_a_refusal_comes_back_with_its_reason(served: Any) -> None:
    server, _ = served
    client = ProtocolClient(server.url).start_reading()
    try:
        assert client.get_parameters([], 'all') == [{'name': 'passivity.b', 'type': 'float64', 'value': 1.0}]
        assert client.set_parameter('passivity.b', 25, 'set') == [{'name': 'passivity.b', 'type': 'float64',
                                                                    'value': 25.0}]
        assert client.set_parameter('passivity.b', -1.0, 'bad')[0]['value'] == 25.0
        client.wait(lambda: client.statuses, 'the refusal')
        assert client.statuses[-1]['level'] == 2
        assert client.statuses[-1]['message'] == 'passivity.b: Setting parameter failed: b must be >= 0, got -1.0'
        assert client.set_parameter('passivity.bb', 1.0, 'unknown') == []
        client.wait(lambda: len(client.statuses) == 2, 'the second refusal')
        assert "did you mean 'passivity.b'" in client.statuses[-1]['message']
    finally:
        client.close()


def test_the_abort_service_answers_or_fails_with_the_reason(served: Any) -> None:
    server, node = served
    client = ProtocolClient(server.url).start_reading()
    try:
        assert client.call_service('/rig1/view/abort', {}) == (True, {'success': True, 'message': 'aborted'})
        node.refuse_abort = True
        ok, message = client.call_service('/rig1/view/abort', {})
        assert not ok and 'read-only view: the abort from the view is refused' in message
        assert node.aborts == 1
    finally:
        client.close()


def test_a_port_in_use_is_one_clear_line() -> None:
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(ConfigError) as error:
            ViewServer(host='127.0.0.1', port=port, backlog=64, channels=CHANNELS, steering=FakeNode(),
                       abort_service='/view/abort')
    text = str(error.value)
    assert '\n' not in text and f'127.0.0.1:{port}' in text and 'in use' in text and '--view-port' in text


def _rss_bytes() -> int:
    with open('/proc/self/statm') as statm:
        return int(statm.read().split()[1]) * 4096


def test_a_client_that_never_reads_costs_bounded_memory_and_does_not_hold_up_the_others(served: Any) -> None:
    server, _ = served
    stuck = ProtocolClient(server.url, max_queue=1)
    reader = ProtocolClient(server.url).start_reading()
    try:
        while '/rig1/blob' not in stuck.channels:  # the handshake, then this client never reads again
            frame = stuck.socket.recv(timeout=10.0)
            if isinstance(frame, str):
                stuck._on_text(json.loads(frame))  # noqa: SLF001
        stuck.subscribe(['/rig1/blob'])
        reader.subscribe(['/rig1/blob'])
        reader.wait(lambda: server.channels['blob'].has_sinks(), 'the subscriptions')
        text = 'x' * 2000
        for step in range(5000):  # fill the socket buffers and the backlog first
            server.channels['blob'].log({'step': step, 'text': text})
        before = _rss_bytes()
        steps = 20_000  # 40 MB of messages the stuck client never takes
        for step in range(5000, 5000 + steps):
            server.channels['blob'].log({'step': step, 'text': text})
        grown = _rss_bytes() - before
        assert grown < 15_000_000, f'memory grew by {grown / 1e6:.1f} MB for a client that never reads'
        last = 5000 + steps - 1
        reader.wait(lambda: any(d['step'] == last for _, d in reader.samples.get('/rig1/blob', [])),
                    'the reading client to get the newest sample')
    finally:
        stuck.abandon()
        reader.close()
