"""Lockstep joining: complete steps in order, lagged streams, loss never skipped."""

from __future__ import annotations

import pytest

from rtht_common.lockstep import LockstepError, LockstepJoin


def test_releases_a_step_only_when_every_input_is_there() -> None:
    join = LockstepJoin({'feedback': 0, 'damping': 0})
    join.offer('feedback', 0, 'f0')
    assert join.pop_ready() is None
    assert join.waiting_for() == ['damping']
    join.offer('damping', 0, 'd0')
    assert join.pop_ready() == (0, {'feedback': 'f0', 'damping': 'd0'})
    assert join.pop_ready() is None


def test_lagged_stream_is_not_needed_at_step_zero() -> None:
    join = LockstepJoin({'demand': 0, 'feedback': -1})
    join.offer('demand', 0, 'x0')
    assert join.pop_ready() == (0, {'demand': 'x0', 'feedback': None})
    join.offer('demand', 1, 'x1')
    assert join.pop_ready() is None
    join.offer('feedback', 0, 'f0')
    assert join.pop_ready() == (1, {'demand': 'x1', 'feedback': 'f0'})


def test_inputs_may_run_ahead() -> None:
    join = LockstepJoin({'a': 0, 'b': 0})
    for step in range(3):
        join.offer('a', step, step)
    for step in range(3):
        join.offer('b', step, -step)
        assert join.pop_ready() == (step, {'a': step, 'b': -step})


def test_a_lost_sample_raises_with_the_stream_and_steps() -> None:
    join = LockstepJoin({'feedback': 0})
    join.offer('feedback', 0, None)
    with pytest.raises(LockstepError, match=r'feedback: expected step 1, received step 2 \(lost sample\)'):
        join.offer('feedback', 2, None)


def test_a_repeated_sample_raises() -> None:
    join = LockstepJoin({'feedback': 0})
    join.offer('feedback', 0, None)
    with pytest.raises(LockstepError, match='repeated or late'):
        join.offer('feedback', 0, None)


def test_a_first_sample_past_the_expected_one_is_told_apart_from_a_loss() -> None:
    """A stream's first sample at step 132 is another test's present (first=True); a gap after a sample
    is a loss inside this test (first=False)."""
    join = LockstepJoin({'demand': 0, 'feedback': -1})
    with pytest.raises(LockstepError, match=r'demand: expected step 0, received step 132') as first:
        join.offer('demand', 132, None)
    assert first.value.first
    join.offer('demand', 0, None)
    with pytest.raises(LockstepError) as lost:
        join.offer('demand', 2, None)
    assert not lost.value.first
