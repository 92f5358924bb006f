"""The CDR encoders (``rtht_common.cdr``) against rclpy's own deserializer: what a reader gets from the
bytes is, field for field, the message built from the same values with the ``rtht_msgs`` classes."""

from __future__ import annotations

from typing import Any

from builtin_interfaces.msg import Time
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Header

from rtht_common import cdr
from rtht_msgs import msg

NANOSECONDS = st.integers(min_value=0, max_value=2**31 * 1_000_000_000 - 1)
STEPS = st.integers(min_value=0, max_value=2**63 - 1)
REALS = st.floats(allow_nan=False)
DOFS = st.lists(REALS, max_size=5)


def _header(nanoseconds: int) -> Header:
    return Header(stamp=Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000))


def _same(raw: bytes, expected: Any) -> None:
    assert deserialize_message(raw, type(expected)) == expected
    # rclpy's own bytes of the message begin the same (its tail may carry spare bytes, its padding is not zeroed)
    own = serialize_message(expected)
    assert own[:16] == raw[:16]  # encapsulation, stamp, frame_id's length


class Sample:
    def __init__(self, **values: Any) -> None:
        self.__dict__.update(values)


@settings(max_examples=200, deadline=None)
@given(NANOSECONDS, STEPS, REALS, REALS)
def test_demand_and_command(nanoseconds: int, step: int, x: float, v: float) -> None:
    _same(cdr.demand(nanoseconds, step, x, v), msg.DisplacementDemand(header=_header(nanoseconds), step=step, x=x, v=v))
    _same(cdr.command(nanoseconds, step, x, v),
          msg.ActuatorCommand(header=_header(nanoseconds), step=step, x=x, force_feedforward=v))


@settings(max_examples=200, deadline=None)
@given(NANOSECONDS, STEPS, STEPS, REALS, REALS)
def test_feedback(nanoseconds: int, step: int, command_step: int, x: float, f: float) -> None:
    _same(cdr.feedback(nanoseconds, step, x, f, command_step),
          msg.PhysicalFeedback(header=_header(nanoseconds), step=step, x=x, f=f, command_step=command_step))


@settings(max_examples=200, deadline=None)
@given(NANOSECONDS, STEPS, st.lists(REALS, min_size=6, max_size=6))
def test_damping_and_energy(nanoseconds: int, step: int, values: list[float]) -> None:
    e_p, e_n, delta_e, c_d, f_d, gain = values
    _same(cdr.damping(nanoseconds, step, c_d),
          msg.PassivityDamping(header=_header(nanoseconds), step=step, damper_rate=c_d))
    _same(cdr.energy(nanoseconds, step, e_p, e_n, delta_e, c_d, f_d, gain),
          msg.Energy(header=_header(nanoseconds), step=step, e_physical=e_p, e_numerical=e_n, delta_e=delta_e,
                     damper_rate=c_d, damper_force=f_d, gain=gain))


@settings(max_examples=300, deadline=None)
@given(NANOSECONDS, STEPS, st.lists(REALS, min_size=6, max_size=6), DOFS, DOFS)
def test_numerical_state_with_and_without_dofs(nanoseconds: int, step: int, values: list[float],
                                               dof_x: list[float], dof_v: list[float]) -> None:
    """Any pair of DOF counts, the empty ones included (the single DOF sends both empty)."""
    x, v, f, f_n, f_d, c_d = values
    expected = msg.NumericalState(header=_header(nanoseconds), step=step, x=x, v=v, excitation=f, interface_force=f_n,
                                  damper_force=f_d, damper_rate=c_d, dof_x=dof_x, dof_v=dof_v)
    sample = Sample(step=step, x=x, v=v, excitation=f, interface_force=f_n, damper_force=f_d, damper_rate=c_d)
    _same(cdr.numerical_state(nanoseconds, sample, dof_x, dof_v), expected)
    _same(cdr.numerical_state_fields(nanoseconds, step, x, v, f, f_n, f_d, c_d, dof_x, dof_v), expected)


def test_the_stamp_is_where_the_recorder_reads_it() -> None:
    from rtht_common.stamps import serialized_stamp_ns

    assert serialized_stamp_ns(cdr.demand(12_345_678_901, 3, 0.0, 0.0)) == 12_345_678_901


# -- Reading (cdr.reader, what the loop nodes' raw subscriptions use) ------------------------------------

FRAME_IDS = st.text(max_size=12).filter(lambda text: '\x00' not in text)
MESSAGES = ('DisplacementDemand', 'ActuatorCommand', 'PhysicalFeedback', 'PassivityDamping', 'Energy',
            'NumericalState')


def _fields(message: Any) -> dict[str, Any]:
    return {name: getattr(message, name) for name in message.get_fields_and_field_types() if name != 'header'}


def _read_equals(raw: bytes, expected: Any) -> None:
    """What ``cdr.reader`` reads from ``raw`` is, field for field, the message rclpy reads from it."""
    got = cdr.reader(type(expected).__name__)(raw)
    rclpy_reads = deserialize_message(raw, type(expected))
    assert (got.header.stamp.sec, got.header.stamp.nanosec, got.header.frame_id) == (
        rclpy_reads.header.stamp.sec, rclpy_reads.header.stamp.nanosec, rclpy_reads.header.frame_id)
    ours = {name: tuple(value) if isinstance(value, tuple) else value for name, value in
            ((name, getattr(got, name)) for name in type(got).FIELDS)}
    theirs = {name: tuple(value) if name.startswith('dof_') else value for name, value in _fields(rclpy_reads).items()}
    assert ours == theirs
    # the bag's reader takes the values alone, in the .msg order
    assert cdr.values_reader(type(expected).__name__)(raw) == tuple(getattr(got, name) for name in type(got).FIELDS)
    assert cdr.field_names(type(expected).__name__) == type(got).FIELDS


@st.composite
def messages(draw: Any) -> Any:
    """Any loop message, with any ``frame_id`` (another publisher's: a rig driver, ``ros2 topic pub``)."""
    name = draw(st.sampled_from(MESSAGES))
    kind = getattr(msg, name)
    stamp = draw(NANOSECONDS)
    message = kind(header=Header(stamp=Time(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000),
                                 frame_id=draw(FRAME_IDS)))
    for field, type_name in kind.get_fields_and_field_types().items():
        if field == 'header':
            continue
        if type_name == 'uint64':
            setattr(message, field, draw(STEPS))
        elif type_name == 'double':
            setattr(message, field, draw(REALS))
        else:
            setattr(message, field, draw(DOFS))
    return message


@settings(max_examples=400, deadline=None)
@given(messages())
def test_the_reader_reads_what_rclpy_reads_from_rclpy_bytes(message: Any) -> None:
    _read_equals(serialize_message(message), message)


@settings(max_examples=200, deadline=None)
@given(NANOSECONDS, STEPS, st.lists(REALS, min_size=6, max_size=6), DOFS, DOFS)
def test_the_reader_reads_our_own_bytes(nanoseconds: int, step: int, values: list[float], dof_x: list[float],
                                        dof_v: list[float]) -> None:
    x, v, f, f_n, f_d, c_d = values
    _read_equals(cdr.demand(nanoseconds, step, x, v), msg.DisplacementDemand())
    _read_equals(cdr.feedback(nanoseconds, step, x, f, step // 2), msg.PhysicalFeedback())
    _read_equals(cdr.damping(nanoseconds, step, c_d), msg.PassivityDamping())
    _read_equals(cdr.numerical_state_fields(nanoseconds, step, x, v, f, f_n, f_d, c_d, dof_x, dof_v),
                 msg.NumericalState())


def test_bytes_the_reader_does_not_read_are_refused_or_handed_to_rclpy() -> None:
    """Big-endian CDR is refused with the reason, a truncated sample raises, and the nodes' reader
    (``sample_reader``) hands such bytes to rclpy's deserializer, so a sample is never misread."""
    import struct

    import pytest

    from rtht_common.loop_node import sample_reader

    raw = cdr.feedback(5_000_000_001, 5, 0.25, -3.0, 4)
    # the same sample in big-endian CDR (encapsulation 00 00), which rclpy reads
    big_endian = struct.pack('>4siII4xQddQ', b'\x00\x00\x00\x00', 5, 1, 1, 5, 0.25, -3.0, 4)
    with pytest.raises(cdr.Unsupported, match='little-endian'):
        cdr.reader('PhysicalFeedback')(big_endian)
    with pytest.raises(struct.error):
        cdr.reader('PhysicalFeedback')(raw[:30])
    with pytest.raises(cdr.Unsupported, match='little-endian'):
        cdr.values_reader('PhysicalFeedback')(big_endian)
    with pytest.raises(struct.error):
        cdr.values_reader('PhysicalFeedback')(raw[:30])
    taken = sample_reader(msg.PhysicalFeedback)(big_endian)
    assert isinstance(taken, msg.PhysicalFeedback)
    assert (taken.header.stamp.sec, taken.step, taken.x, taken.f, taken.command_step) == (5, 5, 0.25, -3.0, 4)
    assert isinstance(sample_reader(msg.PhysicalFeedback)(raw), cdr.Received)


TEXTS = st.text(st.characters(exclude_characters='\x00'), max_size=40)  # a C string ends at a NUL
INT64S = st.lists(st.integers(min_value=-2**63, max_value=2**63 - 1), max_size=6)


@settings(max_examples=60, deadline=None)
@given(NANOSECONDS, STEPS, STEPS, st.integers(min_value=0, max_value=255), TEXTS, TEXTS, TEXTS)
def test_test_status(nanoseconds: int, step: int, total_steps: int, state: int, node: str, reason: str,
                     timing_mode: str) -> None:
    _same(cdr.test_status(nanoseconds, step=step, total_steps=total_steps, state=state, node=node, reason=reason,
                          timing_mode=timing_mode),
          msg.TestStatus(header=_header(nanoseconds), step=step, total_steps=total_steps, state=state, node=node,
                         reason=reason, timing_mode=timing_mode))


@settings(max_examples=40, deadline=None)
@given(NANOSECONDS, TEXTS, TEXTS, st.lists(REALS, min_size=len(cdr.TIMING_CODES), max_size=len(cdr.TIMING_CODES)),
       st.lists(STEPS, min_size=len(cdr.TIMING_CODES), max_size=len(cdr.TIMING_CODES)), INT64S, INT64S)
def test_timing(nanoseconds: int, node: str, mode: str, reals: list[float], counts: list[int],
                overrun_steps: list[int], late_steps: list[int]) -> None:
    from rtht_common.timing import TIMING_FIELDS

    assert ('mode', *(name for name, _ in cdr.TIMING_CODES)) == TIMING_FIELDS  # every field, in the .msg's order
    values = [real if code == 'd' else count
              for (_, code), real, count in zip(cdr.TIMING_CODES, reals, counts, strict=True)]
    expected = msg.Timing(header=_header(nanoseconds), node=node, mode=mode,
                          **{name: value for (name, _), value in zip(cdr.TIMING_CODES, values, strict=True)})
    expected.overrun_steps, expected.late_steps = overrun_steps, late_steps
    _same(cdr.timing(nanoseconds, node=node, mode=mode, values=values, overrun_steps=overrun_steps,
                     late_steps=late_steps), expected)


@settings(max_examples=60, deadline=None)
@given(NANOSECONDS, TEXTS, STEPS, st.integers(min_value=0, max_value=255), REALS)
def test_link_event(nanoseconds: int, topic: str, step: int, fate: int, delay: float) -> None:
    _same(cdr.link_event(nanoseconds, topic=topic, step=step, fate=fate, delay=delay),
          msg.LinkEvent(header=_header(nanoseconds), topic=topic, step=step, fate=fate, delay=delay))
