"""The loop edges inside one process: a site of ``rtht run --composed --link`` (its loop nodes in one process).

A site's nodes keep everything a node has -- parameters, topics, services, the start handshake, the safe
state, their part of the bag -- and their own scheduling: the numerical clock thread, the reacting nodes'
input callbacks. Only the edges between two nodes of the process leave DDS: site A's ``numerical_state``
(numerical -> passivity) and ``passivity_damping`` (passivity -> numerical), site B's ``actuator_command``
(transfer -> rig_sim) and ``physical_feedback`` (rig_sim -> transfer). A writer hands the sample's CDR bytes
to :meth:`LocalBus.deliver`; the reader's callback gets the same bytes, read by the same raw reader as a DDS
sample, so the numbers are the separate graph's. Each node still runs one input at a time: every input of
the site's nodes -- a delivery, and a DDS sample (:meth:`LocalBus.guarded`) -- runs under the bus's lock,
and a delivery made while one runs (a step that publishes to the next node) waits in a queue until it
returns, on the same thread. So a sample the numerical clock thread writes is read at once, on the clock
thread, unless the executor thread is inside a callback of the site (then it waits that long). On DDS the
writer publishes such a topic only while a reader outside the process is matched
(``ros2 topic echo``, the live view), unless a loop node outside reads it too (:attr:`LocalBus.outside`:
site B's feedback, which the link carries to site A).

Pure Python: no rclpy.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable, Iterable
from typing import Any


class LocalBus:
    """In-process delivery of the topics ``local`` (relative names, as the nodes name them); ``outside``:
    those of them a loop node of another process reads as well (their writers publish them always)."""

    def __init__(self, local: Iterable[str], *, outside: Iterable[str] = ()) -> None:
        self.local = frozenset(local)
        self.outside = frozenset(outside)
        self._readers: dict[str, list[Callable[[bytes], None]]] = {}
        self._lock = threading.RLock()
        self._busy = False
        self._queue: deque[Callable[[], None]] = deque()

    def carries(self, topic: str) -> bool:
        """Whether ``topic``'s reader in this process reads it here, not from DDS."""
        return topic in self.local

    def on_demand(self, topic: str) -> bool:
        """Whether ``topic``'s writer publishes it on DDS only while a reader is matched: every loop reader of
        it is in this process."""
        return topic in self.local and topic not in self.outside

    def read(self, topic: str, callback: Callable[[bytes], None]) -> None:
        """``callback(raw)`` gets each sample of ``topic`` written in this process."""
        self._readers.setdefault(topic, []).append(callback)

    def readers(self, topic: str) -> int:
        """How many nodes of this process read ``topic``."""
        return len(self._readers.get(topic, ()))

    def deliver(self, topic: str, raw: bytes) -> None:
        """Hand one serialized sample of ``topic`` to its readers in this process (from any thread)."""
        readers = self._readers.get(topic, ())
        if readers:
            self._enter(lambda: [callback(raw) for callback in readers])

    def guarded(self, callback: Callable[[Any], None]) -> Callable[[Any], None]:
        """``callback`` (a DDS input of a node of this process) run under the bus's lock, as a delivery is."""
        return lambda message: self._enter(lambda: callback(message))

    def _enter(self, action: Callable[[], Any]) -> None:
        with self._lock:
            if self._busy:  # called from inside an input of this process, on this thread: after it
                self._queue.append(action)
                return
            self._busy = True
            try:
                action()
                while self._queue:
                    self._queue.popleft()()
            finally:
                self._busy = False
