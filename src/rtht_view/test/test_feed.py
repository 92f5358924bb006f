"""What the view sends: decimation on the test timeline, the derived channels, bounded state."""

from __future__ import annotations

from types import SimpleNamespace

from hypothesis import given
from hypothesis import strategies as st

from rtht_view.feed import DELTA_E, TRACKING_ERROR, Decimator, ViewFeed
from rtht_view.schema import Field, MessageDefinition

EPOCH = 1_800_000_000_000_000_000
HEADER = Field('header', 'std_msgs/Header')
DEFINITIONS = {
    'demand': MessageDefinition('D', (HEADER, Field('step', 'uint64'), Field('x', 'float64'))),
    'feedback': MessageDefinition('F', (HEADER, Field('step', 'uint64'), Field('x', 'float64'))),
    'energy': MessageDefinition('E', (HEADER, Field('step', 'uint64'), Field('e_physical', 'float64'),
                                      Field('e_numerical', 'float64'), Field('delta_e', 'float64'),
                                      Field('damper_rate', 'float64'))),
    'status': MessageDefinition('S', (HEADER, Field('step', 'uint64'), Field('state', 'uint8'))),
}


def _feed(rate: float) -> ViewFeed:
    return ViewFeed(DEFINITIONS, rate=rate, demand='demand', feedback='feedback', energy='energy',
                    unsampled=('status',))


def _message(step: int, rate: float = 1000.0, **fields: float) -> SimpleNamespace:
    stamp = EPOCH + round(step * 1e9 / rate)
    header = SimpleNamespace(stamp=SimpleNamespace(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000),
                             frame_id='')
    return SimpleNamespace(header=header, step=step, **fields)


def _stamp(step: int, rate: float = 1000.0) -> int:
    return EPOCH + round(step * 1e9 / rate)


def test_every_channel_sends_the_same_steps_at_the_view_rate() -> None:
    feed = _feed(100.0)
    sent = {key: [step for step in range(1000) if feed.wants(key, _stamp(step))]
            for key in ('demand', 'feedback', 'energy')}
    assert sent['demand'] == sent['feedback'] == sent['energy']
    assert sent['demand'] == list(range(0, 1000, 10))  # from the first stamp seen: step 0


def test_rate_zero_sends_every_sample_and_status_is_never_decimated() -> None:
    feed = _feed(0.0)
    assert all(feed.wants('energy', _stamp(step)) for step in range(50))
    feed = _feed(1.0)
    assert all(feed.wants('status', _stamp(0)) for _ in range(5))


@given(st.lists(st.integers(min_value=0, max_value=10_000_000_000), max_size=200),
       st.floats(min_value=0.5, max_value=5000.0))
def test_decimation_sends_at_most_one_sample_per_period_and_never_goes_back(stamps: list[int], rate: float) -> None:
    decimator = Decimator(rate)
    kept = [stamp for stamp in stamps if decimator.keep('x', stamp)]
    origin = stamps[0] if stamps else 0
    buckets = [(stamp - origin) // decimator.period_ns for stamp in kept]
    assert buckets == sorted(set(buckets))
    # every bucket with a sample that arrived after all earlier buckets is sent
    high: int | None = None
    for stamp in stamps:
        bucket = (stamp - origin) // decimator.period_ns
        if high is None or bucket > high:
            assert bucket in buckets
            high = bucket


def test_tracking_error_pairs_the_demand_and_feedback_of_a_step_in_either_order() -> None:
    feed = _feed(0.0)
    assert [o.channel for o in feed.offer('demand', _message(3, x=0.010))] == ['demand']
    out = feed.offer('feedback', _message(3, x=0.004))
    assert [o.channel for o in out] == ['feedback', TRACKING_ERROR]
    pair = out[1].data
    assert pair['step'] == 3 and pair['x_numerical'] == 0.010 and pair['x_physical'] == 0.004
    assert abs(pair['error'] - 0.006) < 1e-15 and out[1].log_time == _stamp(3)
    feed.offer('feedback', _message(4, x=0.002))
    out = feed.offer('demand', _message(4, x=0.001))
    assert out[1].data['error'] == 0.001 - 0.002
    # a half whose other half never comes is forgotten in bounded memory
    for step in range(10, 1010):
        feed.offer('demand', _message(step, x=0.0))
    assert len(feed._halves) <= 64  # noqa: SLF001


def test_delta_e_channel_carries_the_observer_figures_and_the_feed_follows_the_test() -> None:
    feed = _feed(0.0)
    out = feed.offer('energy', _message(9, e_physical=2.0, e_numerical=0.5, delta_e=1.5, damper_rate=37.5))
    assert out[1].channel == DELTA_E
    assert out[1].data == {'header': out[0].data['header'], 'step': 9, 'delta_e': 1.5, 'e_physical': 2.0,
                           'e_numerical': 0.5, 'damper_rate': 37.5}
    assert feed.step == 9 and feed.stamp_ns == _stamp(9)
    feed.offer('status', _message(9, state=3))
    assert feed.status.state == 3
