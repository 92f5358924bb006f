"""The link emulator's channel and lockstep relay (pure, no ROS)."""

from __future__ import annotations

import pytest

from rtht_common.errors import ConfigError
from rtht_common.params import resolve
from rtht_link.channel import DELIVERED, DROPPED, RETRANSMITTED, LinkChannel, LockstepRelay
from rtht_link.config import PARAMETERS, build_channels, check, far_namespace


def _relay(**settings: float | str) -> LockstepRelay:
    return LockstepRelay(LinkChannel(whole=True, **settings))  # type: ignore[arg-type]


def test_a_delay_of_d_samples_delivers_step_j_minus_d_and_nothing_before() -> None:
    relay = _relay(delay=3)
    seen = [relay.relay(step, f's{step}')[0] for step in range(8)]
    assert seen == [None, None, None, 's0', 's1', 's2', 's3', 's4']
    assert relay.held == 3


def test_no_delay_is_transparent() -> None:
    relay = _relay(delay=0)
    assert [relay.relay(step, step)[0] for step in range(5)] == [0, 1, 2, 3, 4]


def test_hold_loses_samples_at_the_set_rate_and_the_far_side_keeps_the_previous() -> None:
    relay = _relay(delay=0, loss=0.2, seed=4)
    delivered, fates = [], []
    for step in range(20000):
        payload, transit = relay.relay(step, step)
        delivered.append(payload)
        fates.append(transit.fate)
    dropped = fates.count(DROPPED)
    assert 0.19 < dropped / 20000 < 0.21  # binomial: sd 0.0028
    for step, (payload, fate) in enumerate(zip(delivered, fates, strict=True)):
        if fate == DELIVERED:
            assert payload == step
        else:  # held: the newest sample that did arrive
            assert payload is None or payload < step
    assert relay.held == dropped


def test_retransmit_delivers_every_sample_late_and_in_order() -> None:
    relay = _relay(delay=1, loss=0.1, loss_policy='retransmit', retransmit_delay=5, seed=2)
    arrivals, last = [], -1
    for step in range(3000):
        payload, transit = relay.relay(step, step)
        assert transit.fate in (DELIVERED, RETRANSMITTED)
        arrivals.append(transit.arrival)
        if payload is not None:
            assert payload >= last  # never an older sample after a newer one
            last = payload
    assert arrivals == sorted(arrivals)
    # Head-of-line blocking: a sample sent right after a retransmitted one waits behind it.
    channel = LinkChannel(delay=1, loss=1.0, loss_policy='retransmit', retransmit_delay=5, whole=True)
    first = channel.send(0.0)
    channel.loss = 0.0
    second = channel.send(1.0)
    assert (first.fate, first.delay) == (RETRANSMITTED, 6.0)
    assert second.arrival == first.arrival  # delayed 5 samples although it was not lost


def test_jitter_stays_within_its_bounds_and_keeps_order() -> None:
    channel = LinkChannel(delay=0.002, jitter=0.0005, seed=9)
    transits = [channel.send(k * 1e-3) for k in range(5000)]
    delays = [t.delay for t in transits]
    assert all(d is not None and 0.0015 - 1e-12 <= d <= 0.0025 + 1e-12 for d in delays)
    assert [t.arrival for t in transits] == sorted(t.arrival for t in transits)
    whole = LinkChannel(delay=3, jitter=2, seed=1, whole=True)
    spread = {whole.send(float(k * 100)).delay for k in range(2000)}
    assert spread == {1.0, 2.0, 3.0, 4.0, 5.0}


def test_the_same_seed_gives_the_same_link() -> None:
    def fates(seed: int) -> list[tuple[int, float | None]]:
        channel = LinkChannel(delay=0.001, jitter=0.001, loss=0.3, seed=seed)
        return [(t.fate, t.arrival) for t in (channel.send(k * 1e-3) for k in range(500))]

    assert fates(5) == fates(5)
    assert fates(5) != fates(6)


def test_lockstep_delays_must_be_whole_samples_and_the_reason_says_so() -> None:
    values = resolve(PARAMETERS, {'delay': 0.0025})
    reason = check(values)
    assert reason is not None and 'link.delay 0.0025 s is 2.5 samples at 1000 Hz' in reason
    assert check(resolve(PARAMETERS, {'delay': 0.0025, 'timing.mode': 'realtime'})) is None
    with pytest.raises(ConfigError, match='whole samples'):
        build_channels(values)
    channels = build_channels(resolve(PARAMETERS, {'delay': 0.002, 'jitter': 0.001}))
    assert {(c.delay, c.jitter, c.whole) for c in channels.values()} == {(2.0, 1.0, True)}


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ConfigError, match='fraction'):
        LinkChannel(delay=0.0, loss=1.5)
    with pytest.raises(ConfigError, match='loss_policy'):
        LinkChannel(delay=0.0, loss_policy='ignore')
    with pytest.raises(ConfigError, match='>= 0'):
        LinkChannel(delay=-1.0)
    with pytest.raises(ConfigError, match='whole'):
        LockstepRelay(LinkChannel(delay=0.001))


def test_the_far_namespace_is_a_sibling_unless_absolute() -> None:
    assert far_namespace('/site_a', 'site_b') == '/site_b'
    assert far_namespace('/rig1/site_a', 'site_b') == '/rig1/site_b'
    assert far_namespace('/rig1/site_a', '/lab/b') == '/lab/b'
