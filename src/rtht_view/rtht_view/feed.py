"""What the live view sends, sample by sample (pure): decimation, the derived channels, the test's state.

**Decimation** (``view.rate``): a loop sample is sent when its stamp falls in a newer bucket of
``1 / view.rate`` on the test timeline than the last one sent on its channel; the buckets start at
the first stamp the view saw (step 0 when it watched from the start). Every loop message
of step ``j`` carries the stamp of step ``j`` (test start + j / rate), so all channels send the same
steps (at 1 kHz and 100 Hz: every tenth), and the derived channels can pair them. ``view.rate`` 0
sends every sample. ``test_status`` and ``timing`` (a few messages a second) are never decimated.

**Derived channels** a person plots:

* ``tracking_error``: x_N - x_P at the same step (demand ``x`` and feedback ``x``, both at t_j);
  the transfer system's tracking error, whose lag is what injects energy (paper Section 2);
* ``delta_e``: the energy observer's Delta e = e_P - e_N (paper Eq. 4-6) beside e_P, e_N and
  the damper rate c_D = b Delta e it drives (Eq. 7).

Every message is logged at its header stamp (ns), so a lockstep run plots in test time.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

from rtht_view.schema import HEADER, Field, MessageDefinition, to_json

TRACKING_ERROR = 'tracking_error'
DELTA_E = 'delta_e'
_HEADER = Field('header', HEADER, 'stamp of the step (test start + step / rate)')
_STEP = Field('step', 'uint64', 'loop sample index, 0-based')
#: The derived channels' definitions, in the same form as our messages'.
DERIVED: dict[str, MessageDefinition] = {
    TRACKING_ERROR: MessageDefinition('rtht_view/TrackingError', (
        _HEADER, _STEP,
        Field('x_numerical', 'float64', 'x_N, numerical substructure displacement (m)', 'm'),
        Field('x_physical', 'float64', 'x_P, encoder position of the actuator / specimen (m)', 'm'),
        Field('error', 'float64', 'x_N - x_P, the transfer system\'s tracking error (m)', 'm'))),
    DELTA_E: MessageDefinition('rtht_view/DeltaE', (
        _HEADER, _STEP,
        Field('delta_e', 'float64', 'delta_e = e_P - e_N, energy added by the transfer system (J)', 'J'),
        Field('e_physical', 'float64', 'e_P (J)', 'J'),
        Field('e_numerical', 'float64', 'e_N (J)', 'J'),
        Field('damper_rate', 'float64', 'c_D computed at this sample (N s/m)', 'N s/m'))),
}
#: Pending halves of a tracking-error pair kept at most (a lost sample's half is dropped, oldest first).
_PENDING = 64


@dataclass(frozen=True)
class Outgoing:
    """One message for a channel: the channel's key (a topic name or a derived key), its JSON, its log time."""

    channel: str
    data: dict[str, Any]
    log_time: int


def stamp_of(header: Any) -> int:
    """A ``std_msgs/Header``'s stamp in ns."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


class Decimator:
    """Which samples to send at ``rate`` (Hz; 0: all), judged per channel from the stamps alone."""

    def __init__(self, rate: float) -> None:
        if rate < 0:
            raise ValueError(f'view rate must be >= 0 Hz, got {rate!r}')
        self.period_ns = round(1e9 / rate) if rate > 0 else 0
        self.origin: int | None = None  # the first stamp seen, on any channel: where the buckets start
        self._last: dict[str, int] = {}

    def keep(self, channel: str, stamp_ns: int) -> bool:
        """Whether the sample of ``channel`` stamped ``stamp_ns`` is sent (and note it if so)."""
        if not self.period_ns:
            return True
        if self.origin is None:
            self.origin = stamp_ns
        bucket = (stamp_ns - self.origin) // self.period_ns
        if channel in self._last and bucket <= self._last[channel]:
            return False
        self._last[channel] = bucket
        return True


class ViewFeed:
    """Turns the messages the view receives into what it sends, and follows the test's state.

    ``definitions`` maps each topic key (``displacement_demand``, ``energy``, ``test_status``...)
    to its message definition; ``demand``, ``feedback`` and ``energy`` name the topic keys the
    derived channels are made from; ``unsampled`` the keys never decimated.
    """

    def __init__(self, definitions: dict[str, MessageDefinition], *, rate: float, demand: str, feedback: str,
                 energy: str, unsampled: tuple[str, ...]) -> None:
        self.definitions = dict(definitions)
        self.decimator = Decimator(rate)
        self.demand, self.feedback, self.energy = demand, feedback, energy
        self.unsampled = unsampled
        self._halves: OrderedDict[tuple[str, int], tuple[float, Any]] = OrderedDict()
        #: The newest step and stamp seen, and the newest ``test_status`` (state, step, total, mode).
        self.step = 0
        self.stamp_ns: int | None = None
        self.status: Any = None

    def derived_from(self, key: str) -> tuple[str, ...]:
        """The derived channels a loop topic feeds."""
        if key == self.energy:
            return (DELTA_E,)
        return (TRACKING_ERROR,) if key in (self.demand, self.feedback) else ()

    def note(self, stamp_ns: int) -> None:
        """A sample that was not decoded (nobody watches its channels): only its stamp is kept."""
        self.stamp_ns = stamp_ns if self.stamp_ns is None else max(self.stamp_ns, stamp_ns)

    def wants(self, key: str, stamp_ns: int) -> bool:
        """Whether a sample of ``key`` stamped ``stamp_ns`` is to be sent (decoded at all)."""
        return key in self.unsampled or self.decimator.keep(key, stamp_ns)

    def offer(self, key: str, message: Any) -> list[Outgoing]:
        """The messages to send for ``message`` received on ``key`` (one that :meth:`wants`)."""
        stamp = stamp_of(message.header)
        out = [Outgoing(key, to_json(message, self.definitions[key]), stamp)]
        if key in self.unsampled:
            if hasattr(message, 'state'):
                self.status = message
            return out
        self.step = max(self.step, int(message.step))
        self.stamp_ns = stamp if self.stamp_ns is None else max(self.stamp_ns, stamp)
        if key == self.energy:
            out.append(Outgoing(DELTA_E, {
                'header': out[0].data['header'], 'step': int(message.step), 'delta_e': out[0].data['delta_e'],
                'e_physical': out[0].data['e_physical'], 'e_numerical': out[0].data['e_numerical'],
                'damper_rate': out[0].data['damper_rate']}, stamp))
        elif key in (self.demand, self.feedback):
            pair = self._pair(key, int(message.step), float(message.x), out[0].data['header'])
            if pair is not None:
                out.append(Outgoing(TRACKING_ERROR, pair, stamp))
        return out

    def _pair(self, key: str, step: int, x: float, header: dict[str, Any]) -> dict[str, Any] | None:
        other = self.feedback if key == self.demand else self.demand
        half = self._halves.pop((other, step), None)
        if half is None:
            self._halves[(key, step)] = (x, header)
            while len(self._halves) > _PENDING:
                self._halves.popitem(last=False)
            return None
        x_numerical, x_physical = (x, half[0]) if key == self.demand else (half[0], x)
        error = x_numerical - x_physical
        return {'header': header, 'step': step, 'x_numerical': x_numerical, 'x_physical': x_physical,
                'error': error if math.isfinite(error) else None}
