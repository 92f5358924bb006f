"""Raw readers that no executor spins: a timer takes, in one go, every sample they hold.

A subscription's callback costs the executor's dispatch for each message: at 1 kHz on six loop
topics that was about a third of a core for the view on this project's 2-core host, and at
4096 Hz it kept the recorder 20,000 samples behind the loop. A reader whose node is never added
to an executor still receives: the middleware queues the samples (in C++, up to the QoS depth)
and :meth:`PolledReaders.take` hands each to a Python function in a plain loop.

The readers belong to a helper node (``<owner>_samples``) in the owner's context and namespace,
subscribed to the topic names the *owner* resolves, so its remappings hold; the helper takes no
command-line arguments of its own (no ``__node`` remap renames it to the owner) and has no
parameter services or rosout.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any


class PolledReaders:
    """Raw readers of ``topics`` (key -> message class), keyed as given, taken by :meth:`take`;
    :meth:`add` and :meth:`remove` make and drop one while it runs (the live view reads a topic only
    while a client watches it)."""

    def __init__(self, owner: Any, topics: Mapping[str, Any], qos: Callable[[str], Any]) -> None:
        from rclpy.node import Node

        self.node = Node(f'{owner.get_name()}_samples', namespace=owner.get_namespace(), context=owner.context,
                         use_global_arguments=False, start_parameter_services=False, enable_rosout=False)
        self._owner = owner
        self._qos = qos
        #: key -> subscription (their matched publisher counts: the start handshake).
        self.subscriptions: dict[str, Any] = {}
        self._readers: list[tuple[str, Any, Any]] = []
        for key, message_type in topics.items():
            self.add(key, message_type)

    def add(self, key: str, message_type: Any) -> None:
        """A reader of ``key`` from now on (it receives what is published from its match on)."""
        subscription = self.node.create_subscription(message_type, self._owner.resolve_topic_name(key),
                                                     _never_called, self._qos(key), raw=True)
        self.subscriptions[key] = subscription
        self._readers.append((key, message_type, subscription))

    def remove(self, key: str) -> None:
        """Drop the reader of ``key`` (what it held and was not taken is dropped with it)."""
        subscription = self.subscriptions.pop(key)
        self._readers = [entry for entry in self._readers if entry[0] != key]
        self.node.destroy_subscription(subscription)

    def take(self, handle: Callable[[str, bytes], None]) -> int:
        """Hand every sample held to ``handle(key, serialized)``; how many there were.

        Round robin, one sample of each reader in turn, so the samples of one step reach ``handle``
        together, as they arrived (the view pairs each demand with the feedback of its step), however
        long the batch: topic by topic, a batch of a slow poll split them by thousands of samples.
        """
        count = 0
        active = self._readers
        while active:
            still = []
            for entry in active:
                key, message_type, reader = entry
                with reader.handle:
                    taken = reader.handle.take_message(message_type, True)
                if taken is not None:
                    handle(key, taken[0])
                    count += 1
                    still.append(entry)
            active = still
        return count

    def destroy(self) -> None:
        self.node.destroy_node()


def _never_called(_: Any) -> None:
    """The readers' callback: their node is never spun."""
