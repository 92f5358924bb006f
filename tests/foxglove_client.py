"""A Foxglove WebSocket protocol client for the tests (``websockets``): what the Foxglove app does.

It speaks the subprotocol ``foxglove.sdk.v1``: reads the server's ``serverInfo``, ``advertise`` and
``advertiseServices``, subscribes to channels, gets and sets parameters, calls services, and keeps
what comes back (samples per topic with their log time, parameter values, status messages, service
answers), waiting on conditions with a timeout -- never sleeping to synchronise.
"""

from __future__ import annotations

import json
import struct
import threading
import time
from collections.abc import Callable
from contextlib import ExitStack
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOL = 'foxglove.sdk.v1'
_MESSAGE = struct.Struct('<BIQ')  # op 1, subscription id, log time (ns)
_TIME = struct.Struct('<BQ')  # op 2, timestamp (ns)
_SERVICE = struct.Struct('<BIII')  # op 3 (response) / 2 (request): service id, call id, encoding length


class ProtocolClient:
    """One client connection; ``reading=False`` connects and subscribes but never reads again."""

    def __init__(self, url: str, *, timeout: float = 20.0, open_timeout: float = 30.0, max_queue: int = 16) -> None:
        deadline = time.monotonic() + open_timeout
        self._stack = ExitStack()
        while True:
            try:
                self.socket = self._stack.enter_context(connect(url, subprotocols=[SUBPROTOCOL], max_size=None,
                                                                max_queue=max_queue, open_timeout=5.0))
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)  # the server is not listening yet: poll for it (not a synchronisation)
        self.timeout = timeout
        self._lock = threading.Condition()
        self.server_info: dict[str, Any] = {}
        self.channels: dict[str, dict[str, Any]] = {}
        self.services: dict[str, dict[str, Any]] = {}
        self.samples: dict[str, list[tuple[int, dict[str, Any]]]] = {}
        self.parameters: dict[str, list[dict[str, Any]]] = {}  # request id -> values answered
        self.parameter_updates: list[dict[str, Any]] = []
        self.statuses: list[dict[str, Any]] = []
        self.service_answers: dict[int, tuple[bool, Any]] = {}
        self.times: list[int] = []
        self._subscriptions: dict[int, str] = {}
        self._next_id = 1
        self.closed = False
        self._reader: threading.Thread | None = None

    def start_reading(self) -> ProtocolClient:
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        return self

    def _read(self) -> None:
        try:
            for frame in self.socket:
                with self._lock:
                    if isinstance(frame, str):
                        self._on_text(json.loads(frame))
                    else:
                        self._on_binary(frame)
                    self._lock.notify_all()
        except ConnectionClosed:
            pass
        with self._lock:
            self.closed = True
            self._lock.notify_all()

    def _on_text(self, message: dict[str, Any]) -> None:
        op = message['op']
        if op == 'serverInfo':
            self.server_info = message
        elif op == 'advertise':
            self.channels.update({channel['topic']: channel for channel in message['channels']})
        elif op == 'advertiseServices':
            self.services.update({service['name']: service for service in message['services']})
        elif op == 'parameterValues':
            if message.get('id'):
                self.parameters[message['id']] = message['parameters']
            else:
                self.parameter_updates.extend(message['parameters'])
        elif op == 'status':
            self.statuses.append(message)
        elif op == 'serviceCallFailure':
            self.service_answers[message['callId']] = (False, message['message'])

    def _on_binary(self, frame: bytes) -> None:
        op = frame[0]
        if op == 1:
            _, subscription, log_time = _MESSAGE.unpack_from(frame)
            topic = self._subscriptions[subscription]
            self.samples.setdefault(topic, []).append((log_time, json.loads(frame[_MESSAGE.size:])))
        elif op == 2:
            self.times.append(_TIME.unpack_from(frame)[1])
        elif op == 3:
            _, _, call, length = _SERVICE.unpack_from(frame)
            self.service_answers[call] = (True, json.loads(frame[_SERVICE.size + length:] or b'null'))

    def wait(self, condition: Callable[[], bool], what: str, timeout: float | None = None) -> None:
        """Wait until ``condition()`` (checked under the lock) holds; fail naming ``what``."""
        deadline = time.monotonic() + (timeout or self.timeout)
        with self._lock:
            while not condition():
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise AssertionError(f'timed out waiting for {what}')
                self._lock.wait(min(remaining, 0.05))  # also a condition on the server's side

    def send(self, message: dict[str, Any]) -> None:
        self.socket.send(json.dumps(message))

    def subscribe(self, topics: list[str]) -> None:
        self.wait(lambda: all(topic in self.channels for topic in topics), f'the channels {topics}')
        subscriptions = []
        with self._lock:
            for topic in topics:
                self._subscriptions[self._next_id] = topic
                subscriptions.append({'id': self._next_id, 'channelId': self.channels[topic]['id']})
                self._next_id += 1
        self.send({'op': 'subscribe', 'subscriptions': subscriptions})

    def unsubscribe(self, topics: list[str]) -> None:
        with self._lock:
            ids = [number for number, topic in self._subscriptions.items() if topic in topics]
        self.send({'op': 'unsubscribe', 'subscriptionIds': ids})

    def get_parameters(self, names: list[str], request: str) -> list[dict[str, Any]]:
        self.send({'op': 'getParameters', 'parameterNames': names, 'id': request})
        self.wait(lambda: request in self.parameters, f'the answer to getParameters {request}')
        return self.parameters[request]

    def set_parameter(self, name: str, value: Any, request: str) -> list[dict[str, Any]]:
        self.send({'op': 'setParameters', 'parameters': [{'name': name, 'value': value}], 'id': request})
        self.wait(lambda: request in self.parameters, f'the answer to setParameters {request}')
        return self.parameters[request]

    def call_service(self, name: str, payload: dict[str, Any]) -> tuple[bool, Any]:
        self.wait(lambda: name in self.services, f'the service {name}')
        with self._lock:
            call = self._next_id
            self._next_id += 1
        encoding = b'json'
        self.socket.send(_SERVICE.pack(2, self.services[name]['id'], call, len(encoding)) + encoding
                         + json.dumps(payload).encode())
        self.wait(lambda: call in self.service_answers, f'the answer of {name}')
        return self.service_answers[call]

    def close(self) -> None:
        self._stack.close()

    def abandon(self) -> None:
        """Drop the connection without the closing handshake (a client that stopped reading cannot do one)."""
        import socket

        self.socket.socket.shutdown(socket.SHUT_RDWR)
        self._stack.close()
