"""Lockstep joining of per-step input streams (pure, no ROS).

In lockstep mode each node advances one loop sample when every input of that
sample has arrived. :class:`LockstepJoin` holds the inputs of each stream keyed
by the ``step`` index the messages carry and releases complete steps in order.
A stream may be *lagged*: the transfer node needs ``physical_feedback`` of the
previous step (offset -1) together with ``displacement_demand`` of the current
one.

Loss is never skipped over: streams are delivered in order over reliable QoS, so
a step index that jumps ahead of the expected one means samples were lost, and
:class:`LockstepError` is raised with the stream, the expected and the received
step. A step that stalls is detected by the node's watchdog (time is the node's
business, not this class's).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rtht_common.errors import RthtError


class LockstepError(RthtError):
    """A stream delivered a step out of order (lost, repeated or late sample).

    ``first`` is true when the stream had delivered nothing before: a first sample past the
    expected one is no loss inside this test but the present of a test already running.
    """

    def __init__(self, message: str, *, first: bool = False) -> None:
        super().__init__(message)
        self.first = first


class LockstepJoin:
    """Join streams ``{name: offset}``: step ``j`` needs stream step ``j + offset``.

    Steps with ``j + offset < 0`` do not need that stream (there is no sample
    before the first).
    """

    def __init__(self, offsets: Mapping[str, int], *, first_step: int = 0) -> None:
        if any(offset > 0 for offset in offsets.values()):
            raise ValueError('offsets must be <= 0 (a step cannot wait for the future)')
        self._offsets = dict(offsets)
        self._pending: dict[str, dict[int, Any]] = {name: {} for name in offsets}
        self._next_expected: dict[str, int] = {name: first_step + off if first_step + off > 0 else 0
                                               for name, off in offsets.items()}
        self.next_step = first_step
        self._heard: set[str] = set()

    def offer(self, stream: str, step: int, payload: Any) -> None:
        """Store the message of ``stream`` for ``step``; raise on a gap or repeat."""
        expected = self._next_expected[stream]
        if step != expected:
            kind = 'lost' if step > expected else 'repeated or late'
            raise LockstepError(
                f'{stream}: expected step {expected}, received step {step} ({kind} sample)',
                first=stream not in self._heard)
        self._heard.add(stream)
        self._pending[stream][step] = payload
        self._next_expected[stream] = step + 1

    def pop_ready(self) -> tuple[int, dict[str, Any]] | None:
        """Return ``(step, {stream: payload})`` for the next complete step, else None."""
        step = self.next_step
        needed: dict[str, Any] = {}
        for name, offset in self._offsets.items():
            source_step = step + offset
            if source_step < 0:
                needed[name] = None
                continue
            pending = self._pending[name]
            if source_step not in pending:
                return None
            needed[name] = pending[source_step]
        for name, offset in self._offsets.items():
            self._pending[name].pop(step + offset, None)
        self.next_step = step + 1
        return step, needed

    def waiting_for(self) -> list[str]:
        """Streams whose sample for the next step has not arrived (for stall reasons)."""
        missing = []
        for name, offset in self._offsets.items():
            source_step = self.next_step + offset
            if source_step >= 0 and source_step not in self._pending[name]:
                missing.append(name)
        return missing
