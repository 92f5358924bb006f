"""The Foxglove WebSocket server of the live view (``foxglove-sdk``; no ROS here).

Subprotocol ``foxglove.sdk.v1`` (what the SDK's server speaks; the same messages as the older
``foxglove.websocket.v1``). One JSON channel per entry of ``channels`` with the JSON schema of
its message (:mod:`rtht_view.schema`); capabilities: parameters (get, set, subscribe), services
(the abort) and time (the test's timeline, broadcast as the samples go out).

The SDK serves on threads of its own: the parameter and service callbacks below run there, not
on the ROS executor, and may block on a node's answer without stalling the samples. Each client
has a queue of ``backlog`` messages: a client that does not read loses the oldest samples, so
the view's memory is bounded whoever connects.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any, Protocol

import foxglove
from foxglove import Channel, Parameter, ParameterType, Schema, Service, ServiceSchema, StatusLevel
from foxglove.websocket import Capability, MessageSchema, ServerListener

from rtht_common.errors import ConfigError
from rtht_view.feed import Outgoing
from rtht_view.schema import MessageDefinition, json_schema
from rtht_view.steering import Refused, RemoteParameter

SUBPROTOCOL = 'foxglove.sdk.v1'
#: The test time is broadcast at most this often (ns of test time).
_TIME_INTERVAL_NS = 10_000_000
_TRIGGER_REQUEST = {'title': 'std_srvs/srv/Trigger_Request', 'type': 'object', 'properties': {}}
_TRIGGER_RESPONSE = {'title': 'std_srvs/srv/Trigger_Response', 'type': 'object', 'properties': {
    'success': {'type': 'boolean', 'description': 'whether the abort was sent'},
    'message': {'type': 'string', 'description': 'what happened'}}}


class Steering(Protocol):
    """What the server asks of the node behind it (called on the server's threads)."""

    def parameters(self, names: list[str]) -> list[RemoteParameter]: ...

    def set_parameter(self, full_name: str, value: Any) -> RemoteParameter: ...

    def abort(self) -> str: ...


def protocol_parameter(parameter: RemoteParameter) -> Parameter:
    """A parameter as the protocol carries it (a double stays a double: ``1.0``, not ``1``)."""
    if parameter.kind == 'double':
        return Parameter(parameter.full_name, value=float(parameter.value), type=ParameterType.Float64)
    if parameter.kind == 'double array':
        return Parameter(parameter.full_name, value=[float(v) for v in parameter.value],
                         type=ParameterType.Float64Array)
    return Parameter(parameter.full_name, value=parameter.value)


class _Listener(ServerListener):
    def __init__(self, view: ViewServer) -> None:
        self.view = view

    def on_get_parameters(self, client: Any, param_names: list[str], request_id: str | None = None) -> list[Parameter]:
        return [protocol_parameter(p) for p in self.view.steering.parameters(list(param_names))]

    def on_set_parameters(self, client: Any, parameters: list[Parameter],
                          request_id: str | None = None) -> list[Parameter]:
        answer = []
        for requested in parameters:
            try:
                answer.append(protocol_parameter(self.view.steering.set_parameter(requested.name,
                                                                                 requested.get_value())))
            except Refused as refusal:
                self.view.refused(str(refusal))
                answer.extend(protocol_parameter(p) for p in self.view.steering.parameters([requested.name]))
        return answer


class ViewServer:
    """The WebSocket server with the channels of ``channels`` (key -> (topic name, definition))."""

    def __init__(self, *, host: str, port: int, backlog: int, channels: dict[str, tuple[str, MessageDefinition]],
                 steering: Steering, abort_service: str, name: str = 'rtht live view',
                 on_refusal: Callable[[str], None] | None = None) -> None:
        self.steering = steering
        self._on_refusal = on_refusal
        self.context = foxglove.Context()
        self.channels = {key: Channel(topic, schema=json_schema(definition), context=self.context)
                         for key, (topic, definition) in channels.items()}
        abort = Service(abort_service, handler=self._abort, schema=ServiceSchema(
            'std_srvs/srv/Trigger', request=_json_schema(_TRIGGER_REQUEST), response=_json_schema(_TRIGGER_RESPONSE)))
        try:
            self.server = foxglove.start_server(
                name=name, host=host, port=port, context=self.context, message_backlog_size=backlog,
                capabilities=[Capability.Parameters, Capability.Services, Capability.Time],
                supported_encodings=['json'], services=[abort], server_listener=_Listener(self))
        except RuntimeError as error:
            text = str(error)
            if 'in use' in text:
                raise ConfigError(f'view: cannot serve on {host}:{port}: the port is in use (another view or '
                                  'program); choose another with --view-port or the view port parameter') from error
            raise ConfigError(f'view: cannot serve on {host}:{port}: {text}') from error
        self.host = host
        self._time_sent = -_TIME_INTERVAL_NS

    @property
    def port(self) -> int:
        return int(self.server.port)

    @property
    def url(self) -> str:
        return f'ws://{self.host}:{self.port}'

    def watched(self, keys: tuple[str, ...]) -> bool:
        """Whether a client is subscribed to any of the channels ``keys``."""
        return any(self.channels[key].has_sinks() for key in keys)

    def send(self, outgoing: list[Outgoing]) -> None:
        """Log each message on its channel at its stamp (those nobody is subscribed to are skipped), and
        the test time now and then."""
        for each in outgoing:
            channel = self.channels[each.channel]
            if channel.has_sinks():
                channel.log(each.data, log_time=each.log_time)
        if outgoing and outgoing[-1].log_time - self._time_sent >= _TIME_INTERVAL_NS:
            self._time_sent = outgoing[-1].log_time
            self.server.broadcast_time(self._time_sent)

    def publish_parameters(self, parameters: list[RemoteParameter]) -> None:
        """Send new values to the clients subscribed to them."""
        self.server.publish_parameter_values([protocol_parameter(p) for p in parameters])

    def refused(self, reason: str) -> None:
        """Tell every client why a request was refused (a status message, level error)."""
        self.server.publish_status(reason, StatusLevel.Error)
        if self._on_refusal is not None:
            self._on_refusal(reason)

    def _abort(self, request: Any) -> bytes:
        try:
            message = self.steering.abort()
        except Refused as refusal:
            self.refused(str(refusal))
            raise
        return json.dumps({'success': True, 'message': message}).encode()

    def stop(self) -> None:
        self.server.stop()


def _json_schema(schema: dict[str, Any]) -> MessageSchema:
    return MessageSchema(encoding='json', schema=Schema(name=str(schema['title']), encoding='jsonschema',
                                                        data=json.dumps(schema).encode()))
