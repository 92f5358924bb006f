"""The start handshake: each node announces READY on ``test_status`` once its inputs are matched.

The numerical node (the clock) sees the graph through its own DDS participant: that it sees a
publisher and a subscriber on every loop topic does not mean that the *other* nodes' readers
have matched the writers they read. Only the reader's own participant knows that (its matched
count, ``rcl_subscription_get_publisher_count``), and on a loaded host the match can come
seconds after the numerical node sees every endpoint. A test started then runs its first
periods with part of the loop open: in real time the rig's clock starts late and the loop
runs on held samples, and a recorder that matched a loop publisher late has missed the
samples that fell out of that writer's history (or, killed meanwhile, never had them).

So every node of the test announces, once, ``TestStatus`` READY with its fully qualified
name when each of its input subscriptions has matched at least one publisher; the numerical
node sends step 0 only after every node of ``start.required_nodes`` has announced
(``start.handshake``). READY is published on the reliable, transient-local status topic, so a
numerical node that comes up after the announcement still receives it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any


def ready_name(required: str, namespace: str) -> str:
    """Fully qualified name of a ``start.required_nodes`` entry: relative to ``namespace`` or absolute."""
    return required if required.startswith('/') else f'{namespace.rstrip("/")}/{required}'


class ReadyAnnouncer:
    """Publishes READY for ``node`` once every subscription of ``inputs`` (topic -> subscription) is matched.

    ``seen`` (topic -> subscription): topics with publishers in several nodes (``timing``), whose
    subscription must also have matched every publisher this node's graph shows, so that none
    of them is matched after the announcement. It checks on a timer of its own (every
    ``period`` s) until the announcement is made, then stops; :attr:`announced` says whether it
    has been. A node with no inputs announces at once. ``waiting``: what else the node still waits
    for, in words (the view: the parameters of the nodes it offers); nothing left, it may announce.
    """

    def __init__(self, node: Any, inputs: Mapping[str, Any], publisher: Any, *, timing_mode: str = '',
                 seen: Mapping[str, Any] | None = None, period: float = 0.05,
                 waiting: Callable[[], list[str]] | None = None) -> None:
        self._node = node
        self._inputs = dict(inputs)
        self._seen = dict(seen or {})
        self._waiting = waiting
        self._publisher = publisher
        self._timing_mode = timing_mode
        self.announced = False
        self._timer: Any = None
        if not self._check():
            self._timer = node.create_timer(period, self._on_timer)

    def unmatched(self) -> list[str]:
        """Input topics whose subscription has not matched a publisher yet (and what ``waiting`` names)."""
        return [topic for topic, subscription in self._inputs.items() if subscription.get_publisher_count() < 1] + [
            topic for topic, subscription in self._seen.items()
            if subscription.get_publisher_count() < self._node.count_publishers(topic)] + (
            self._waiting() if self._waiting is not None else [])

    def _check(self) -> bool:
        if self.announced or self.unmatched():
            return self.announced
        from rtht_common.status import status_message
        from rtht_msgs.msg import TestStatus

        self._publisher.publish(status_message(node=self._node.get_fully_qualified_name(),
                                               state=TestStatus.STATE_READY, step=0,
                                               stamp_nanoseconds=self._node.get_clock().now().nanoseconds,
                                               timing_mode=self._timing_mode))
        self.announced = True
        return True

    def _on_timer(self) -> None:
        if self._check() and self._timer is not None:
            self._timer.cancel()
            self._node.destroy_timer(self._timer)
            self._timer = None
