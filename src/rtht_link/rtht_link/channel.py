"""One direction of an emulated network link: delay, jitter, loss, in-order delivery (pure).

In a distributed hybrid test the network is part of the transfer system: it delays the
displacement demand on its way to the rig and the measured feedback on its way back, and
the loop cannot tell that delay from actuator lag (the paper's energy observer sees both,
section 2.1). :class:`LinkChannel` decides what the network does to each sample;
:class:`LockstepRelay` turns those decisions into what the far side sees at each step of a
lockstep test. Time is passed in and the random draws come from ``seed``, so the same
configuration gives the same link on every run.

Model, per sample sent at time ``t`` (the units are the caller's: seconds in real time,
steps in lockstep, where every delay is a whole number of samples):

* one-way delay ``delay + u``, ``u`` uniform in ``[-jitter, +jitter]`` (the default
  distribution of Linux netem), never below zero;
* lost with probability ``loss``. Policy ``hold``: the sample never arrives and the far side
  keeps the previous one (what a best-effort reader sees). Policy ``retransmit``: it arrives
  ``retransmit_delay`` late (what a reliable reader sees: a retransmission after a
  heartbeat);
* delivered in order: a sample never arrives before the one sent ahead of it, as a DDS
  reader delivers one writer's samples in sequence order. With ``retransmit`` the samples
  behind a lost one queue behind it (head-of-line blocking, the stall of reliable QoS).
"""

from __future__ import annotations

import random
from collections import deque
from dataclasses import dataclass
from typing import Any

from rtht_common.errors import ConfigError

DELIVERED, DROPPED, RETRANSMITTED = 0, 1, 2
LOSS_POLICIES = ('hold', 'retransmit')


@dataclass(frozen=True)
class Transit:
    """What the link did to one sample: its fate and, unless dropped, when it arrives."""

    fate: int
    sent: float
    arrival: float | None

    @property
    def delay(self) -> float | None:
        """One-way delay (the caller's time unit), None for a dropped sample."""
        return None if self.arrival is None else self.arrival - self.sent


class LinkChannel:
    """The network's decision for each sample of one direction (see the module docstring).

    ``whole``: delays are whole numbers of time units (lockstep steps): the jitter is drawn as
    an integer and ``delay``, ``jitter`` and ``retransmit_delay`` must be integers.
    """

    def __init__(self, *, delay: float, jitter: float = 0.0, loss: float = 0.0, loss_policy: str = 'hold',
                 retransmit_delay: float = 0.0, seed: int = 0, whole: bool = False) -> None:
        if min(delay, jitter, retransmit_delay) < 0.0:
            raise ConfigError('link delay, jitter and retransmit_delay must be >= 0')
        if not 0.0 <= loss <= 1.0:
            raise ConfigError(f'link loss must be a fraction in [0, 1]; got {loss:g}')
        if loss_policy not in LOSS_POLICIES:
            raise ConfigError(f'link loss_policy must be one of {", ".join(LOSS_POLICIES)}; got {loss_policy!r}')
        if whole and any(value != int(value) for value in (delay, jitter, retransmit_delay)):
            raise ConfigError('in lockstep the link delays are whole numbers of samples')
        self.delay = delay
        self.jitter = jitter
        self.loss = loss
        self.loss_policy = loss_policy
        self.retransmit_delay = retransmit_delay
        self.whole = whole
        self._random = random.Random(seed)
        self._last_arrival = float('-inf')

    def send(self, now: float) -> Transit:
        """Decide the fate of a sample sent at ``now``."""
        # Two draws per sample whatever the settings: the sequence of fates of a seed does not
        # depend on which of loss and jitter are set.
        lost = self._random.random() < self.loss
        spread = self._random.random()
        delay = self.delay
        if self.jitter:
            if self.whole:
                delay += min(int(spread * (2 * self.jitter + 1)), 2 * int(self.jitter)) - self.jitter
            else:
                delay += (2.0 * spread - 1.0) * self.jitter
        delay = max(0.0, delay)
        fate = DELIVERED
        if lost:
            if self.loss_policy == 'hold':
                return Transit(DROPPED, now, None)
            fate = RETRANSMITTED
            delay += self.retransmit_delay
        arrival = max(now + delay, self._last_arrival)
        self._last_arrival = arrival
        return Transit(fate, now, arrival)


class LockstepRelay:
    """What the far side sees at each step of a lockstep test through one :class:`LinkChannel`.

    Step ``j``'s sample is sent at time ``j`` (steps); at step ``j`` the far side receives
    the newest sample that has arrived by ``j`` under the step number ``j`` -- with a delay
    of ``d`` samples, the sample of step ``j - d``. Before the first sample arrives it
    receives None (the caller's at-rest value); when no new sample arrived (a loss, or
    jitter) it receives the previous one again. So the loop never waits for the network
    and a lockstep test with a link is as deterministic as one without.
    """

    def __init__(self, channel: LinkChannel) -> None:
        if not channel.whole:
            raise ConfigError('a lockstep relay needs a channel of whole-sample delays')
        self.channel = channel
        self._in_flight: deque[tuple[float, int, Any]] = deque()
        self._delivered: Any = None
        self.delivered_step: int | None = None  # step of the sample the far side holds
        self.held = 0  # far-side steps that received no new sample

    def relay(self, step: int, payload: Any) -> tuple[Any, Transit]:
        """Send step ``step``'s ``payload``; return what the far side gets at ``step`` and the transit."""
        transit = self.channel.send(float(step))
        if transit.arrival is not None:
            self._in_flight.append((transit.arrival, step, payload))
        fresh = False
        while self._in_flight and self._in_flight[0][0] <= step:
            _, self.delivered_step, self._delivered = self._in_flight.popleft()
            fresh = True
        if not fresh:
            self.held += 1
        return self._delivered, transit
