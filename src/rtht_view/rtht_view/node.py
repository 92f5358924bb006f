"""``view`` node: a live view of the running test in Foxglove, with steering and an operator abort.

A thin node around :mod:`rtht_view.feed` (what is sent), :mod:`rtht_view.steering` (what may be
set) and :mod:`rtht_view.server` (the Foxglove WebSocket protocol):

* it reads a loop topic only while a client is subscribed to a channel that topic feeds (its
  own, or a derived one: ``tracking_error`` from the demand and the feedback): with no client it
  has no loop reader, so no loop writer delivers anything to it (and the on-demand writers --
  ``energy``, the composed loop's -- publish nothing for it: :class:`rtht_common.loop_node.LoopOutput`).
  A reader is raw,
  best effort and volatile (a view can never hold up a writer or receive a backlog of history),
  and it has no Python callback per sample: the readers belong to a helper node,
  ``view_samples``, that no executor spins, and a timer takes what has arrived every
  ``poll_interval`` (the middleware queues it meanwhile, in C++), making and dropping readers as
  clients come and go. Of what it takes it decodes only the samples it sends (``rate``). A
  callback per sample cost the view about a third of a core at 1 kHz on this project's 2-core
  host (six topics); it relays ``test_status`` and ``timing`` (a few messages a second) through
  ordinary subscriptions;
* it offers the run-time parameters of ``nodes`` as ``<node>.<parameter>``, kept current from
  ``/parameter_events``; a set from the view is a ``set_parameters`` request to the owning node;
* the abort -- the protocol service and the ROS service ``~/abort`` (``std_srvs/srv/Trigger``,
  ``ros2 service call /view/abort std_srvs/srv/Trigger``) -- publishes ``test_status`` ABORTED
  with the reason ``operator abort``: every node ends the test as on any abort (the rig holds
  safe, the recorder closes the bag, ``rtht run`` writes ``summary.json``);
* ``read_only`` refuses the sets and the protocol abort, each with the reason. The ROS service
  stays: whoever is on the test's DDS domain can already publish ``test_status``.

It announces READY once it has the parameters of every node it offers (see ``nodes``), so the
operator can steer from step 0. A client that subscribes mid-test sees the samples from then on.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import ParameterEvent, ParameterType
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from rtht_common.parameters import ParameterNode, declare_parameters
from rtht_common.polled import PolledReaders
from rtht_common.process import run_node
from rtht_common.qos import status_qos
from rtht_common.stamps import serialized_stamp_ns
from rtht_common.status import status_message
from rtht_common.topics import (
    DISPLACEMENT_DEMAND,
    ENERGY,
    LOOP_TOPICS,
    PHYSICAL_FEEDBACK,
    STATUS_TYPE,
    TEST_STATUS,
    TIMING,
    TIMING_TYPE,
)
from rtht_msgs import msg as rtht_msg
from rtht_view.feed import DERIVED, ViewFeed
from rtht_view.params import PARAMETERS
from rtht_view.schema import MessageDefinition, parse_msg
from rtht_view.server import ViewServer
from rtht_view.steering import READ_ONLY, ParameterTable, Refused, RemoteParameter, coerce

#: Samples a loop-topic reader holds between two takes (at 1 kHz and a 5 ms poll: about 5).
_READER_DEPTH = 1000
#: How often the timer takes what the readers hold (s).
POLL_INTERVAL = 0.005
#: ROS parameter types (rcl_interfaces/msg/ParameterType) as ``ros2 param describe`` names them.
_KINDS = {ParameterType.PARAMETER_BOOL: 'bool', ParameterType.PARAMETER_INTEGER: 'integer',
          ParameterType.PARAMETER_DOUBLE: 'double', ParameterType.PARAMETER_STRING: 'string',
          ParameterType.PARAMETER_BOOL_ARRAY: 'bool array', ParameterType.PARAMETER_INTEGER_ARRAY: 'integer array',
          ParameterType.PARAMETER_DOUBLE_ARRAY: 'double array', ParameterType.PARAMETER_STRING_ARRAY: 'string array'}
ABORT_REASON = 'operator abort'
#: Seconds between two looks for nodes whose parameters are still to fetch.
DISCOVERY_INTERVAL = 0.1
#: Run-time parameters every rclpy node has that are not the test's to change mid-run.
_NOT_OFFERED = frozenset({'use_sim_time'})


def message_definitions() -> dict[str, MessageDefinition]:
    """The definitions of the view's topics, read from the installed ``rtht_msgs`` ``.msg`` files."""
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory('rtht_msgs')) / 'msg'
    types = {**LOOP_TOPICS, TEST_STATUS: STATUS_TYPE, TIMING: TIMING_TYPE}
    definitions = {}
    for key, type_name in types.items():
        base = type_name.rsplit('/', 1)[-1]
        definitions[key] = parse_msg(type_name, (share / f'{base}.msg').read_text())
    return definitions


def _sample_qos() -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=_READER_DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


class ViewNode(ParameterNode):
    """The live view (see the module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('view', **kwargs)
        self.values = declare_parameters(self, PARAMETERS)
        self.read_only = bool(self.values['read_only'])
        definitions = message_definitions()
        self.feed = ViewFeed(definitions, rate=float(self.values['rate']), demand=DISPLACEMENT_DEMAND,
                             feedback=PHYSICAL_FEEDBACK, energy=ENERGY, unsampled=(TEST_STATUS, TIMING))
        channels = {key: (self.resolve_topic_name(key), definition) for key, definition in definitions.items()}
        channels.update({key: (self.resolve_topic_name(f'~/{key}'), definition) for key, definition in DERIVED.items()})
        self.table = ParameterTable()
        self._parameter_clients: dict[str, AsyncParameterClient] = {}
        self._discovering: set[str] = set()
        #: Nodes whose run-time parameters were fetched (those that offer none included).
        self._discovered: set[str] = set()
        self._status_publisher = self.create_publisher(rtht_msg.TestStatus, TEST_STATUS, status_qos())
        self.server = ViewServer(host=str(self.values['host']), port=int(self.values['port']),
                                 backlog=int(self.values['backlog']), channels=channels, steering=self,
                                 abort_service=self.resolve_service_name('~/abort'),
                                 on_refusal=lambda reason: self.get_logger().warning(reason))
        self._types = {key: getattr(rtht_msg, type_name.rsplit('/', 1)[-1]) for key, type_name in LOOP_TOPICS.items()}
        #: The channels each loop topic feeds: its own, and the derived ones made from it.
        self._feeds = {key: (key, *self.feed.derived_from(key)) for key in LOOP_TOPICS}
        # The loop topics' readers, made while a client watches: on a node of their own that no
        # executor spins (no callback per sample); the timer takes what they hold.
        self._readers = PolledReaders(self, {}, lambda key: _sample_qos())
        self.create_timer(POLL_INTERVAL, self._take_samples)
        self.create_subscription(rtht_msg.TestStatus, TEST_STATUS, lambda msg: self._relay(TEST_STATUS, msg),
                                 status_qos())
        self.create_subscription(rtht_msg.Timing, TIMING, lambda msg: self._relay(TIMING, msg), status_qos())
        self.create_subscription(ParameterEvent, '/parameter_events', self._on_parameter_event, 100)
        from std_srvs.srv import Trigger

        self.create_service(Trigger, '~/abort', self._on_abort_service)
        for name in self.values['nodes']:
            path = self._node_path(str(name))
            self._parameter_clients[path] = AsyncParameterClient(self, path)
        self.create_timer(DISCOVERY_INTERVAL, self._discover)
        from rtht_common.handshake import ReadyAnnouncer

        # READY (the start handshake, when the view is in it) once every node's parameters are known:
        # fetched mid-run instead, from a process busy with the loop, they came too late to steer.
        self.ready = ReadyAnnouncer(self, {}, self._status_publisher, waiting=self.undiscovered)
        mode = 'read-only' if self.read_only else 'steering and abort enabled'
        self.get_logger().info(f'live view on {self.server.url} ({mode}); open it in Foxglove: '
                               'Open connection > Foxglove WebSocket')

    # -- samples ----------------------------------------------------------------
    def _take_samples(self) -> None:
        """Read the loop topics the clients watch (a reader made or dropped as they come and go); take
        every sample the readers hold, and decode and send those the feed wants."""
        readers = self._readers
        for key, channels in self._feeds.items():
            watched = self.server.watched(channels)
            if watched != (key in readers.subscriptions):
                if watched:
                    readers.add(key, self._types[key])
                else:
                    readers.remove(key)
        readers.take(self._on_sample)

    @property
    def reading(self) -> list[str]:
        """The loop topics the view reads now (those a client watches)."""
        return sorted(self._readers.subscriptions)

    def _on_sample(self, key: str, raw: bytes) -> None:
        """One serialized loop sample: decoded and sent if the feed wants it (``rate``) and a client
        is subscribed to a channel it feeds (nobody watching costs a stamp check a sample)."""
        stamp = serialized_stamp_ns(raw)
        if self.feed.wants(key, stamp):
            if self.server.watched(self._feeds[key]):
                self.server.send(self.feed.offer(key, deserialize_message(raw, self._types[key])))
            else:
                self.feed.note(stamp)

    def _relay(self, key: str, msg: Any) -> None:
        self.server.send(self.feed.offer(key, msg))

    # -- parameters ---------------------------------------------------------------
    def _node_path(self, name: str) -> str:
        if name.startswith('/'):
            return name
        namespace = self.get_namespace().rstrip('/')
        return f'{namespace}/{name}'

    def _discover(self) -> None:
        """Fetch the run-time parameters of each node that answers and is not known yet."""
        for path, client in self._parameter_clients.items():
            if path in self._discovered or path in self._discovering or not client.services_are_ready():
                continue
            self._discovering.add(path)
            client.list_parameters().add_done_callback(lambda future, path=path: self._on_list(path, future))

    def _on_list(self, path: str, future: Any) -> None:
        names = list(future.result().result.names) if future.result() is not None else []
        if not names:
            self._discovering.discard(path)
            return
        self._parameter_clients[path].describe_parameters(names).add_done_callback(
            lambda described: self._on_describe(path, described))

    def _on_describe(self, path: str, future: Any) -> None:
        runtime = [d for d in (future.result().descriptors if future.result() is not None else [])
                   if not d.read_only and d.type in _KINDS and d.name not in _NOT_OFFERED]
        if not runtime:
            if future.result() is not None:
                self._discovered.add(path)
            self._discovering.discard(path)
            return
        self._parameter_clients[path].get_parameters([d.name for d in runtime]).add_done_callback(
            lambda values: self._on_values(path, runtime, values))

    def _on_values(self, path: str, descriptors: list[Any], future: Any) -> None:
        if future.result() is None:
            self._discovering.discard(path)
            return
        label = path.rsplit('/', 1)[-1]
        added = []
        for descriptor, value in zip(descriptors, future.result().values, strict=False):
            parameter = RemoteParameter(node=path, label=label, name=descriptor.name, kind=_KINDS[descriptor.type],
                                        value=parameter_value_to_python(value), description=descriptor.description)
            self.table.add(parameter)
            added.append(parameter)
        self._discovered.add(path)
        self._discovering.discard(path)
        self.server.publish_parameters(added)

    def undiscovered(self) -> list[str]:
        """The nodes of ``nodes`` whose parameters the view has not fetched yet (READY waits for them)."""
        return [f'the parameters of {path}' for path in self._parameter_clients if path not in self._discovered]

    def _on_parameter_event(self, event: ParameterEvent) -> None:
        changed = [self.table.update(event.node, p.name, parameter_value_to_python(p.value))
                   for p in event.changed_parameters]
        updates = [p for p in changed if p is not None]
        if updates:
            self.server.publish_parameters(updates)

    # -- steering (called on the server's threads) ----------------------------------
    def parameters(self, names: list[str]) -> list[RemoteParameter]:
        self._await_discovery(names)
        return self.table.get(names)

    def _await_discovery(self, names: list[str]) -> None:
        """Wait (``parameter_timeout`` at most) while a node the request concerns is up but its parameters
        are still being fetched (a view outside the start handshake: a client that asks right after the
        test started gets the values, not nothing). ``names`` empty: every such node; otherwise the
        nodes of the names not known yet."""
        deadline = time.monotonic() + float(self.values['parameter_timeout'])
        while time.monotonic() < deadline:
            pending = {path.rsplit('/', 1)[-1] for path, client in self._parameter_clients.items()
                       if path not in self._discovered
                       and (path in self._discovering or client.services_are_ready())}
            if names:
                present = {parameter.full_name for parameter in self.table.get(names)}
                pending &= {name.split('.', 1)[0] for name in names if name not in present}
            if not pending:
                return
            time.sleep(0.05)

    def set_parameter(self, full_name: str, value: Any) -> RemoteParameter:
        if self.read_only:
            raise Refused(f'{full_name}: ' + READ_ONLY.format(what='setting parameters'))
        self._await_discovery([full_name])
        parameter = self.table.route(full_name)
        sent = coerce(parameter, value)
        try:
            request = Parameter(parameter.name, value=sent)
        except TypeError as error:
            raise Refused(f'{full_name}: {value!r} is not a ROS parameter value ({error})') from error
        done = threading.Event()
        future = self._parameter_clients[parameter.node].set_parameters([request])
        future.add_done_callback(lambda _: done.set())
        timeout = float(self.values['parameter_timeout'])
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            done.wait(0.05)
        if not future.done() or future.result() is None:
            raise Refused(f'{full_name}: {parameter.node} did not answer within {timeout:g} s')
        result = future.result().results[0]
        if not result.successful:
            raise Refused(f'{full_name}: Setting parameter failed: {result.reason}')
        updated = self.table.update(parameter.node, parameter.name, sent)
        return updated if updated is not None else parameter

    def abort(self) -> str:
        if self.read_only:
            raise Refused(READ_ONLY.format(what='the abort'))
        return self._send_abort()

    def _send_abort(self) -> str:
        status = self.feed.status
        ended = (rtht_msg.TestStatus.STATE_FINISHED, rtht_msg.TestStatus.STATE_ABORTED)
        if status is not None and status.state in ended:
            raise Refused(f'nothing to abort: the test has ended ({status.node}: '
                          f'{"finished" if status.state == ended[0] else "aborted"} at step {status.step})')
        step = max(self.feed.step, int(status.step) if status is not None else 0)
        self._status_publisher.publish(status_message(
            node=self.get_name(), state=rtht_msg.TestStatus.STATE_ABORTED, step=step,
            stamp_nanoseconds=self.feed.stamp_ns if self.feed.stamp_ns is not None
            else self.get_clock().now().nanoseconds,
            total_steps=int(status.total_steps) if status is not None else 0, reason=ABORT_REASON,
            timing_mode=str(status.timing_mode) if status is not None else ''))
        self.get_logger().warning(f'{ABORT_REASON} at step {step}: test_status ABORTED sent')
        return f'test_status ABORTED sent at step {step} (reason "{ABORT_REASON}"): every node ends the test'

    def _on_abort_service(self, request: Any, response: Any) -> Any:
        try:
            response.message = self._send_abort()
            response.success = True
        except Refused as refusal:
            response.success, response.message = False, str(refusal)
        return response

    def close(self) -> None:
        """Stop serving (the process is ending)."""
        self.server.stop()
        self._readers.destroy()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run rtht_view view_node``."""
    return run_node(ViewNode, args)
