"""The CDR encoders (``rtht_common.cdr``) against rclpy's own deserializer: what a reader gets from the
bytes is field for field the message the nodes build (``rtht_common.messages``) for the same values."""

from __future__ import annotations

from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message

from rtht_common import cdr
from rtht_common.messages import command_message, demand_and_state, energy_messages, feedback_message
from rtht_common.stamps import to_time_msg

NANOSECONDS = st.integers(min_value=0, max_value=2**31 * 1_000_000_000 - 1)
STEPS = st.integers(min_value=0, max_value=2**63 - 1)
REALS = st.floats(allow_nan=False)
DOFS = st.lists(REALS, max_size=5)


class Fields:
    def __init__(self, **values: Any) -> None:
        self.__dict__.update(values)


def _same(raw: bytes, expected: Any) -> None:
    assert deserialize_message(raw, type(expected)) == expected
    # rclpy's own bytes of the message begin the same (its tail may carry spare bytes, its padding is not zeroed)
    own = serialize_message(expected)
    assert own[:4] == raw[:4] and own[4:16] == raw[4:16]  # encapsulation, stamp, frame_id's length


@settings(max_examples=200, deadline=None)
@given(NANOSECONDS, STEPS, REALS, REALS)
def test_demand_and_command(nanoseconds: int, step: int, x: float, v: float) -> None:
    header = to_time_msg(nanoseconds)
    sample = Fields(step=step, x=x, v=v, excitation=0.0, interface_force=0.0, damper_force=0.0, damper_rate=0.0)
    demand, _ = demand_and_state(sample, header)
    _same(cdr.demand(nanoseconds, step, x, v), demand)
    _same(cdr.command(nanoseconds, step, x, v), command_message(step, header, Fields(x=x, force_feedforward=v)))


@settings(max_examples=200, deadline=None)
@given(NANOSECONDS, STEPS, STEPS, REALS, REALS)
def test_feedback(nanoseconds: int, step: int, command_step: int, x: float, f: float) -> None:
    expected = feedback_message(step, command_step, to_time_msg(nanoseconds), Fields(x=x, f=f))
    _same(cdr.feedback(nanoseconds, step, x, f, command_step), expected)


@settings(max_examples=200, deadline=None)
@given(NANOSECONDS, STEPS, st.lists(REALS, min_size=6, max_size=6))
def test_damping_and_energy(nanoseconds: int, step: int, values: list[float]) -> None:
    e_p, e_n, delta_e, c_d, f_d, gain = values
    damping, energy = energy_messages(step, to_time_msg(nanoseconds),
                                      Fields(e_physical=e_p, e_numerical=e_n, delta_e=delta_e), c_d, f_d, gain)
    _same(cdr.damping(nanoseconds, step, c_d), damping)
    _same(cdr.energy(nanoseconds, step, e_p, e_n, delta_e, c_d, f_d, gain), energy)


@settings(max_examples=300, deadline=None)
@given(NANOSECONDS, STEPS, st.lists(REALS, min_size=6, max_size=6), DOFS, DOFS)
def test_numerical_state_with_and_without_dofs(nanoseconds: int, step: int, values: list[float],
                                               dof_x: list[float], dof_v: list[float]) -> None:
    x, v, f, f_n, f_d, c_d = values
    sample = Fields(step=step, x=x, v=v, excitation=f, interface_force=f_n, damper_force=f_d, damper_rate=c_d)
    _, state = demand_and_state(sample, to_time_msg(nanoseconds))
    state.dof_x, state.dof_v = list(dof_x), list(dof_v)  # any pair of lengths, the empty ones included
    _same(cdr.numerical_state(nanoseconds, sample, dof_x, dof_v), state)


def test_the_stamp_is_where_the_recorder_reads_it() -> None:
    from rtht_common.stamps import serialized_stamp_ns

    assert serialized_stamp_ns(cdr.demand(12_345_678_901, 3, 0.0, 0.0)) == 12_345_678_901
