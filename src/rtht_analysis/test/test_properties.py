"""Property-based tests (hypothesis) of every core and of the wire guard, with random and hostile input.

The properties a test engineer relies on: whatever arrives, a core either returns finite
numbers or refuses with one of our errors (:class:`~rtht_common.errors.RthtError`, whose
message says why) -- no other exception escapes, and no NaN or infinity leaves a core
towards the actuator. And the safety limits hold for every input: no command beyond the
stroke or faster than the speed limit, no lockstep join that skips a step.
"""

from __future__ import annotations

import math
import os
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rtht_common.errors import RthtError
from rtht_common.guard import InputGuard
from rtht_common.lockstep import LockstepJoin
from rtht_common.params import resolve
from rtht_link.channel import LinkChannel, LockstepRelay
from rtht_numerical import config as numerical_config
from rtht_passivity import config as passivity_config
from rtht_rig_sim import config as rig_config
from rtht_transfer import config as transfer_config
from rtht_transfer.limiter import CommandLimiter

#: Any float a wire can carry: NaN, infinities, huge and tiny values included.
HOSTILE = st.floats(allow_nan=True, allow_infinity=True, width=64)
#: Plausible loop values (m, m/s, N), to reach the cores' deeper states.
PLAUSIBLE = st.floats(min_value=-0.2, max_value=0.2, allow_nan=False)
VALUE = st.one_of(HOSTILE, PLAUSIBLE, PLAUSIBLE, PLAUSIBLE)
#: ``RTHT_EXAMPLES=2000`` for a longer search than the 150 examples per property of ``make test``.
FAST = settings(max_examples=int(os.environ.get('RTHT_EXAMPLES', '150')), deadline=None,
                suppress_health_check=[HealthCheck.too_slow])


def _finite(*values: float) -> bool:
    return all(math.isfinite(value) for value in values)


@FAST
@given(st.lists(st.tuples(VALUE, VALUE), min_size=1, max_size=40))
def test_numerical_core_never_emits_a_non_finite_demand(inputs: list[tuple[float, float]]) -> None:
    core = numerical_config.build_core(resolve(numerical_config.PARAMETERS, {
        'excitation.type': 'sine', 'excitation.amplitude': 10.0}))
    for f_physical, damper_rate in inputs:
        try:
            core.advance(f_physical, abs(damper_rate) if math.isfinite(damper_rate) else damper_rate)
        except RthtError:
            pass
        sample = core.sample()
        assert _finite(sample.x, sample.v, sample.interface_force, sample.damper_force)
        assert abs(sample.x) <= 0.1  # the hybrid-test limit on |x_N|


@pytest.mark.parametrize('compensator', ['none', 'polynomial', 'inverse_model', 'adaptive'])
@FAST
@given(st.lists(st.tuples(VALUE, VALUE, st.one_of(st.none(), VALUE)), min_size=1, max_size=40))
def test_transfer_never_sends_a_non_finite_or_out_of_envelope_command(
        compensator: str, inputs: list[tuple[float, float, float | None]]) -> None:
    values = resolve(transfer_config.PARAMETERS, {'compensator': compensator, 'friction_compensation.enabled': True,
                                                  'friction_compensation.coulomb': 5.0})
    core = transfer_config.build_core(values)
    previous = 0.0
    for step, (x_demand, v_demand, x_feedback) in enumerate(inputs):
        try:
            command = core.step(step=step, x_demand=x_demand, v_demand=v_demand, x_feedback=x_feedback)
        except RthtError:
            continue
        assert _finite(command.x, command.force_feedforward)
        assert abs(command.x) <= 0.05 and abs(command.x - previous) <= 0.0047 + 1e-15
        previous = command.x


@pytest.mark.parametrize('model', ['ideal', 'delay', 'tf2', 'servo'])
@FAST
@given(st.lists(st.tuples(VALUE, VALUE), min_size=1, max_size=30))
def test_rig_reads_finite_sensors_or_refuses(model: str, inputs: list[tuple[float, float]]) -> None:
    rig = rig_config.build_core(resolve(rig_config.PARAMETERS, {'actuator.model': model, 'specimen.model': 'cubic',
                                                                'friction.coulomb': 2.0}))
    for step, (command, force) in enumerate(inputs):
        try:
            reading = rig.step(step, command, force)
        except RthtError:
            break  # an interlock: the test ends here
        assert _finite(reading.x, reading.f) and abs(reading.x) <= 0.05


@FAST
@given(st.lists(st.tuples(VALUE, VALUE, VALUE, VALUE), min_size=1, max_size=40),
       st.floats(min_value=0.0, max_value=1000.0))
def test_passivity_never_commands_a_non_finite_or_negative_damper(inputs: list[tuple[float, ...]], gain: float) -> None:
    core = passivity_config.build_core(resolve(passivity_config.PARAMETERS, {'b': gain}))
    for x_physical, f_physical, v_numerical, f_damper in inputs:
        try:
            energy, damper_rate = core.update(x_physical=x_physical, f_physical=f_physical, v_numerical=v_numerical,
                                              f_damper=f_damper)
        except RthtError:
            continue
        assert _finite(energy.e_physical, energy.e_numerical, energy.delta_e, damper_rate)
        assert 0.0 <= damper_rate <= 100000.0


@FAST
@given(st.lists(st.tuples(st.sampled_from(['demand', 'feedback']), st.integers(-3, 40), VALUE), max_size=60),
       st.booleans())
def test_the_wire_guard_lets_through_only_finite_forward_moving_samples(
        samples: list[tuple[str, int, float]], ordered: bool) -> None:
    guard = InputGuard({'demand': ('x',), 'feedback': ('x',)}, max_consecutive=5, ordered=ordered)
    newest: dict[str, int] = {}
    for stream, step, value in samples:
        try:
            refused = guard.check(stream, step, [('x', value)])
        except RthtError:
            return  # persistent bad input ends the test
        if refused is None:
            assert math.isfinite(value)
            assert not ordered or step > newest.get(stream, -10**9)
            newest[stream] = step
        else:
            assert not math.isfinite(value) or (ordered and step <= newest[stream])


@FAST
@given(st.lists(st.tuples(st.sampled_from(['a', 'b']), st.integers(0, 30)), max_size=60))
def test_the_lockstep_join_never_releases_an_incomplete_or_skipped_step(offers: list[tuple[str, int]]) -> None:
    join = LockstepJoin({'a': 0, 'b': -1})
    released: list[int] = []
    for stream, step in offers:
        try:
            join.offer(stream, step, (stream, step))
        except RthtError:
            return
        while (ready := join.pop_ready()) is not None:
            step_index, inputs = ready
            assert inputs['a'] == ('a', step_index)
            assert inputs['b'] == (None if step_index == 0 else ('b', step_index - 1))
            released.append(step_index)
    assert released == list(range(len(released)))


@FAST
@given(st.integers(0, 5), st.integers(0, 3), st.floats(0.0, 1.0), st.sampled_from(['hold', 'retransmit']),
       st.integers(0, 2**31))
def test_a_lockstep_relay_delivers_only_samples_already_sent_and_never_goes_back(
        delay: int, jitter: int, loss: float, policy: str, seed: int) -> None:
    relay = LockstepRelay(LinkChannel(delay=delay, jitter=jitter, loss=loss, loss_policy=policy,
                                      retransmit_delay=2, seed=seed, whole=True))
    newest = -1
    for step in range(60):
        delivered, _ = relay.relay(step, step)
        if delivered is not None:
            assert newest <= delivered <= step
            newest = delivered


@FAST
@given(st.lists(HOSTILE, max_size=50))
def test_the_limiter_holds_the_envelope_for_any_command(commands: list[Any]) -> None:
    limiter = CommandLimiter(stroke=0.05, speed=4.7, rate=1000.0, max_clamped_steps=1000)
    previous = 0.0
    for step, command in enumerate(commands):
        try:
            sent = limiter.limit(step, command)
        except RthtError:
            continue
        assert abs(sent) <= 0.05 and abs(sent - previous) <= 0.0047 + 1e-15
        previous = sent
