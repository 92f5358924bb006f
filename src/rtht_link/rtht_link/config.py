"""Parameters of the ``link`` node and the channels they build (pure, no rclpy).

The link sits between site A (numerical, passivity, recorder) and site B (transfer,
rig_sim): ``displacement_demand`` goes A -> B, ``physical_feedback`` B -> A, each through a
:class:`~rtht_link.channel.LinkChannel` of the same settings and its own random stream.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rtht_common.errors import ConfigError
from rtht_common.params import ParamSpec, rate_spec, reaction_specs, record_spec, timing_specs
from rtht_common.topics import DISPLACEMENT_DEMAND, PHYSICAL_FEEDBACK
from rtht_link.channel import LOSS_POLICIES, LinkChannel, LockstepRelay

#: The relayed loop topics and their direction: 'out' from the link's own site to the far one.
CHANNELS: dict[str, str] = {DISPLACEMENT_DEMAND: 'out', PHYSICAL_FEEDBACK: 'in'}

PARAMETERS: tuple[ParamSpec, ...] = (
    rate_spec(),
    *timing_specs(),
    *reaction_specs(),  # the executor thread's; the sender thread asks for the same
    record_spec(),  # its link_events
    ParamSpec('timing.spin', 0.00005, 'Realtime: the sender thread sleeps until this long before each sample is '
              'due, then spins to it (a sleep overshoots by 50-100 us; a spin holds a core and the GIL, twice a '
              'period: the default 0.2 ms of the clock thread took 40 % of a core at 1 kHz and delayed the '
              'samples the executor thread was taking)', 's', minimum=0.0, maximum=0.001),
    ParamSpec('delay', 0.0, 'One-way network delay of each relayed sample (lockstep: a whole number of samples)',
              's', minimum=0.0, maximum=10.0),
    ParamSpec('jitter', 0.0, 'Delay spread: uniform in [delay - jitter, delay + jitter], never below 0 '
              '(lockstep: whole samples)', 's', minimum=0.0, maximum=10.0),
    ParamSpec('loss', 0.0, 'Fraction of the samples lost on the link, each direction', minimum=0.0, maximum=1.0),
    ParamSpec('loss_policy', 'hold', 'A lost sample: hold (never arrives, the far side keeps the previous one) '
              'or retransmit (arrives retransmit_delay late; the samples behind it queue)', choices=LOSS_POLICIES),
    ParamSpec('retransmit_delay', 0.003, 'Extra delay of a retransmitted sample (loss_policy retransmit; '
              'lockstep: whole samples)', 's', minimum=0.0, maximum=10.0),
    ParamSpec('seed', 0, 'Seed of the loss and jitter draws (the same seed, the same link)', minimum=0,
              integer=True),
    ParamSpec('far_namespace', 'site_b', 'Namespace of the far site: absolute (/rig1/site_b), or relative to the '
              'parent of this node\'s namespace (the sites are siblings)'),
)


def samples(seconds: float, rate: float, name: str) -> int:
    """``seconds`` as a whole number of samples at ``rate``; ConfigError when it is not one."""
    count = round(seconds * rate)
    if abs(count - seconds * rate) > 1e-6:
        raise ConfigError(f'link.{name} {seconds:g} s is {seconds * rate:g} samples at {rate:g} Hz: in lockstep '
                          f'the link delays by whole samples (use a multiple of {1.0 / rate:g} s)')
    return count


def check(values: Mapping[str, Any]) -> str | None:
    """Why a combination of link parameters is refused, or None."""
    if values['timing.mode'] != 'lockstep':
        return None
    try:
        for name in ('delay', 'jitter', 'retransmit_delay'):
            samples(float(values[name]), float(values['rate']), name)
    except ConfigError as error:
        return str(error)
    return None


def build_channels(values: Mapping[str, Any]) -> dict[str, LinkChannel]:
    """One channel per relayed topic (seeds ``seed`` and ``seed + 1``), in the timing mode's units."""
    reason = check(values)
    if reason is not None:
        raise ConfigError(reason)
    rate = float(values['rate'])
    lockstep = values['timing.mode'] == 'lockstep'

    def unit(name: str) -> float:
        seconds = float(values[name])
        return float(samples(seconds, rate, name)) if lockstep else seconds

    return {topic: LinkChannel(delay=unit('delay'), jitter=unit('jitter'), loss=float(values['loss']),
                               loss_policy=str(values['loss_policy']), retransmit_delay=unit('retransmit_delay'),
                               seed=int(values['seed']) + index, whole=lockstep)
            for index, topic in enumerate(CHANNELS)}


def build_relays(values: Mapping[str, Any]) -> dict[str, LockstepRelay]:
    """Lockstep relays of the relayed topics (what the reference loop and the node use)."""
    return {topic: LockstepRelay(channel) for topic, channel in build_channels(values).items()}


def far_namespace(own: str, far: str) -> str:
    """The far site's absolute namespace: ``far`` if absolute, else a sibling of ``own``."""
    if far.startswith('/'):
        return far.rstrip('/') or '/'
    parent = own.rstrip('/').rsplit('/', 1)[0]
    return f'{parent}/{far}'
