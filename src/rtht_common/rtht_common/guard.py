"""What a loop node lets through from the wire (pure): finite fields, steps that move forward.

A sample arriving on a loop topic is refused when a field the loop computes is not finite,
or (real time: every node acts on the newest sample) when its ``step`` does not move past
the newest accepted one -- a repeat, an out-of-order or a very late sample. A refused sample
never reaches a core, so never the actuator; it is counted. In lockstep any refusal ends
the test at once (the step it belonged to can never complete); in real time the node holds
the newest good sample, and more than ``max_consecutive`` refusals in a row on one input end
the test (the input is persistently bad, not unlucky).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from rtht_common.errors import TestAborted


class InputGuard:
    """Checks the samples of a node's inputs; :meth:`check` gives the reason to refuse one."""

    def __init__(self, fields: dict[str, tuple[str, ...]], *, max_consecutive: int, ordered: bool) -> None:
        self.fields = fields
        self.max_consecutive = max_consecutive
        self.ordered = ordered
        self.newest: dict[str, int] = {}
        self.rejected = 0
        self._consecutive: dict[str, int] = dict.fromkeys(fields, 0)

    def admit(self, stream: str, msg: Any) -> str | None:
        """:meth:`check` of a loop message: its ``step`` and the fields the loop computes."""
        return self.check(stream, int(msg.step), ((name, getattr(msg, name)) for name in self.fields[stream]))

    def check(self, stream: str, step: int, values: Iterable[tuple[str, Any]]) -> str | None:
        """Why the sample of ``stream`` at ``step`` is refused (it is then counted), or None.

        Raises :class:`TestAborted` when ``stream`` has been refused more than
        ``max_consecutive`` times in a row.
        """
        reason = None
        for name, value in values:
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                reason = f'non-finite {name} = {value!r} at step {step}'
                break
        if reason is None and self.ordered and stream in self.newest and step <= self.newest[stream]:
            kind = 'repeated' if step == self.newest[stream] else 'out-of-order or late'
            reason = f'{kind} step {step} (newest accepted {self.newest[stream]})'
        if reason is None:
            self.newest[stream] = step
            self._consecutive[stream] = 0
            return None
        self.rejected += 1
        self._consecutive[stream] += 1
        if self._consecutive[stream] > self.max_consecutive:
            raise TestAborted(f'persistent bad input on {stream}: {self._consecutive[stream]} samples in a row '
                              f'refused, the last: {reason}')
        return reason
