"""The loop messages, ``test_status`` and ``timing`` as serialized CDR bytes, packed with ``struct`` (pure, no rclpy).

A publisher handed a message object converts it to C, field by field, then serializes it;
handed bytes, rclpy publishes them as they are (``Publisher.publish(bytes)``, a
``rcl_publish_serialized_message``). For the loop messages -- a ``std_msgs/Header`` with an
empty ``frame_id``, then fixed fields -- one ``struct.pack`` makes those bytes: the composed
loop's publisher process (:mod:`rtht_bringup.loop_publisher`) sends six a step this way, at
about a third of the cost of a message object each (``bench/realtime.py`` prints both).

Layout (little-endian CDR, what rmw_fastrtps writes): the 4-byte encapsulation ``00 01 00 00``,
then, aligned to each field's size counted from after it: ``stamp.sec`` (int32),
``stamp.nanosec`` (uint32), ``frame_id`` (uint32 length 1, a NUL, padding to 8), then the
message's own fields in the order of its ``.msg`` file. A ``float64[]`` is a uint32 count and,
when not empty, its elements aligned to 8. The tests check every encoder against rclpy's own
deserializer (``tests/test_cdr.py``).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

_ENCAPSULATION = b'\x00\x01\x00\x00'
_HEADER = '<4siII4x'  # encapsulation; sec, nanosec; frame_id: length 1, NUL + 3 bytes of padding to offset 16
_DEMAND = struct.Struct(_HEADER + 'Q2d')  # step, x, v (also actuator_command: step, x, force_feedforward)
_FEEDBACK = struct.Struct(_HEADER + 'Q2dQ')  # step, x, f, command_step
_DAMPING = struct.Struct(_HEADER + 'Qd')  # step, damper_rate
_ENERGY = struct.Struct(_HEADER + 'Q7d')  # step, e_P, e_N, delta_e, c_D, f_D, gain, carried energy
_STATE = struct.Struct(_HEADER + 'Q6d')  # step, x, v, f, f_N, f_D, c_D; then dof_x, dof_v
_EMPTY_DOFS = struct.pack('<II', 0, 0)
_NS = 1_000_000_000


def _stamp(nanoseconds: int) -> tuple[int, int]:
    return nanoseconds // _NS, nanoseconds % _NS


def demand(nanoseconds: int, step: int, x: float, v: float) -> bytes:
    """``rtht_msgs/DisplacementDemand``."""
    return _DEMAND.pack(_ENCAPSULATION, *_stamp(nanoseconds), 1, step, x, v)


def command(nanoseconds: int, step: int, x: float, force_feedforward: float) -> bytes:
    """``rtht_msgs/ActuatorCommand`` (the same layout as the demand)."""
    return _DEMAND.pack(_ENCAPSULATION, *_stamp(nanoseconds), 1, step, x, force_feedforward)


def feedback(nanoseconds: int, step: int, x: float, f: float, command_step: int) -> bytes:
    """``rtht_msgs/PhysicalFeedback``."""
    return _FEEDBACK.pack(_ENCAPSULATION, *_stamp(nanoseconds), 1, step, x, f, command_step)


def damping(nanoseconds: int, step: int, damper_rate: float) -> bytes:
    """``rtht_msgs/PassivityDamping``."""
    return _DAMPING.pack(_ENCAPSULATION, *_stamp(nanoseconds), 1, step, damper_rate)


def energy(nanoseconds: int, step: int, e_physical: float, e_numerical: float, delta_e: float,
           damper_rate: float, damper_force: float, gain: float, carried_energy: float = 0.0) -> bytes:
    """``rtht_msgs/Energy``."""
    return _ENERGY.pack(_ENCAPSULATION, *_stamp(nanoseconds), 1, step, e_physical, e_numerical, delta_e,
                        damper_rate, damper_force, gain, carried_energy)


def numerical_state(nanoseconds: int, sample: Any, dof_x: Sequence[float] = (),
                    dof_v: Sequence[float] = ()) -> bytes:
    """``rtht_msgs/NumericalState`` of a numerical sample (``step``, ``x``, ``v``, ``excitation``,
    ``interface_force``, ``damper_force``, ``damper_rate``), with a linear model's DOFs if any."""
    return numerical_state_fields(nanoseconds, sample.step, sample.x, sample.v, sample.excitation,
                                  sample.interface_force, sample.damper_force, sample.damper_rate, dof_x, dof_v)


def numerical_state_fields(nanoseconds: int, step: int, x: float, v: float, excitation: float,
                           interface_force: float, damper_force: float, damper_rate: float,
                           dof_x: Sequence[float] = (), dof_v: Sequence[float] = ()) -> bytes:
    """``rtht_msgs/NumericalState`` from its fields (what :func:`numerical_state` reads off a sample)."""
    fixed = _STATE.pack(_ENCAPSULATION, *_stamp(nanoseconds), 1, step, x, v, excitation, interface_force,
                        damper_force, damper_rate)
    if not dof_x and not dof_v:
        return fixed + _EMPTY_DOFS
    return fixed + _sequences(_STATE.size - len(_ENCAPSULATION), dof_x, dof_v)


def _sequences(offset: int, *sequences: Sequence[float]) -> bytes:
    """``float64[]`` fields starting at data ``offset``: each a uint32 count (aligned to 4) and, when not
    empty, its doubles (aligned to 8)."""
    parts = []
    for values in sequences:
        pad = -offset % 4
        parts.append(b'\0' * pad + struct.pack('<I', len(values)))
        offset += pad + 4
        if values:
            pad = -offset % 8
            parts.append(b'\0' * pad + struct.pack(f'<{len(values)}d', *values))
            offset += pad + 8 * len(values)
    return b''.join(parts)


# -- Reading: the loop messages a node takes as inputs, from the bytes of a raw subscription ----------
#
# rclpy's typed take converts each sample into a message object whose every field is set through a
# checking Python property: about 29 us a sample here, where ``struct`` reads the same bytes in under
# one. A loop node therefore subscribes raw and reads its inputs with :func:`reader`.


class _Writer:
    """Fields in CDR, each at its own alignment counted from after the encapsulation (the general encoder,
    for the messages with strings and ``int64[]``: ``test_status`` and ``timing``)."""

    def __init__(self, nanoseconds: int) -> None:
        self.parts = [_ENCAPSULATION, struct.pack('<iI', *_stamp(nanoseconds))]
        self.offset = 8
        self.string('')  # frame_id

    def _align(self, width: int) -> None:
        pad = -self.offset % width
        if pad:
            self.parts.append(b'\0' * pad)
            self.offset += pad

    def fixed(self, codes: str, *values: Any) -> None:
        """Fields of one ``struct`` code each (``B``, ``Q``, ``d``, ...), the first aligned to its width; each
        field after it must be aligned where it falls (packed with no padding: a run of 8-byte fields, or
        narrower ones last)."""
        self._append(struct.calcsize(codes[0]), struct.pack('<' + codes, *values))

    def _append(self, width: int, data: bytes) -> None:
        self._align(width)
        self.parts.append(data)
        self.offset += len(data)

    def string(self, text: str) -> None:
        data = text.encode() + b'\0'
        self.fixed('I', len(data))
        self._append(1, data)

    def int64s(self, values: Sequence[int]) -> None:
        self.fixed('I', len(values))
        if values:
            self._append(8, struct.pack(f'<{len(values)}q', *values))

    def data(self) -> bytes:
        return b''.join(self.parts)


def test_status(nanoseconds: int, *, step: int, total_steps: int, state: int, node: str, reason: str = '',
                timing_mode: str = '') -> bytes:
    """``rtht_msgs/TestStatus``. A status (and a timing report) is published on the executor thread, which in the
    composed process shares the GIL with the clock thread: a ``Timing`` message object took 264 us to build here
    and 84 us to publish, its bytes 33 us and 6 us."""
    out = _Writer(nanoseconds)
    out.fixed('QQB', step, total_steps, state)
    for text in (node, reason, timing_mode):
        out.string(text)
    return out.data()


#: The fields of ``rtht_msgs/Timing`` after ``node`` and ``mode``, in the order of its ``.msg`` file, with
#: their struct codes (then ``overrun_steps`` and ``late_steps``, ``int64[]``).
TIMING_CODES = (('rate', 'd'), ('periods', 'Q'), ('overruns', 'Q'), ('period_jitter_mean_ms', 'd'),
                ('period_jitter_p99_ms', 'd'), ('period_jitter_max_ms', 'd'), ('late_samples', 'Q'),
                ('input_age_mean_ms', 'd'), ('input_age_max_ms', 'd'), ('loop_latency_p50_ms', 'd'),
                ('loop_latency_p99_ms', 'd'), ('loop_latency_max_ms', 'd'), ('test_wall_time_s', 'd'),
                ('steps_per_second', 'd'), ('link_samples', 'Q'), ('link_dropped', 'Q'), ('link_retransmitted', 'Q'),
                ('link_delay_p50_ms', 'd'), ('link_delay_p99_ms', 'd'), ('link_delay_max_ms', 'd'),
                ('rejected_samples', 'Q'), ('clamped_commands', 'Q'))
_TIMING_FIXED = ''.join(code for _, code in TIMING_CODES)


def timing(nanoseconds: int, *, node: str, mode: str, values: Sequence[Any], overrun_steps: Sequence[int] = (),
           late_steps: Sequence[int] = ()) -> bytes:
    """``rtht_msgs/Timing``: ``values`` are the fields of :data:`TIMING_CODES`, in its order (every one 8 bytes
    wide, so they follow each other with no padding)."""
    out = _Writer(nanoseconds)
    out.string(node)
    out.string(mode)
    out.fixed(_TIMING_FIXED, *(float(value) if code == 'd' else int(value)
                               for value, (_, code) in zip(values, TIMING_CODES, strict=True)))
    out.int64s(overrun_steps)
    out.int64s(late_steps)
    return out.data()


def link_event(nanoseconds: int, *, topic: str, step: int, fate: int, delay: float) -> bytes:
    """``rtht_msgs/LinkEvent``: the link publishes one for each sample it relays (two a period), on the thread
    that relays the samples."""
    out = _Writer(nanoseconds)
    out.string(topic)
    out.fixed('Q', step)
    out.fixed('B', fate)
    out.fixed('d', delay)
    return out.data()


class Unsupported(ValueError):
    """Bytes this reader does not parse (not little-endian plain CDR): the caller falls back to rclpy."""


class Stamp:
    """``builtin_interfaces/Time`` as read from the bytes."""

    __slots__ = ('sec', 'nanosec')

    def __init__(self, sec: int, nanosec: int) -> None:
        self.sec, self.nanosec = sec, nanosec


class Header:
    """``std_msgs/Header`` as read from the bytes."""

    __slots__ = ('stamp', 'frame_id')

    def __init__(self, stamp: Stamp, frame_id: str) -> None:
        self.stamp, self.frame_id = stamp, frame_id


class Received:
    """A loop message read from its bytes: ``header`` and the fields of its ``.msg`` file as attributes,
    the names rclpy's message has (a ``float64[]`` is a tuple)."""

    __slots__ = ('header',)
    FIELDS: tuple[str, ...] = ()

    def __init__(self, header: Header, values: Sequence[Any]) -> None:
        self.header = header
        for name, value in zip(self.FIELDS, values, strict=True):
            setattr(self, name, value)

    def __repr__(self) -> str:
        fields = ', '.join(f'{name}={getattr(self, name)!r}' for name in self.FIELDS)
        return f'{type(self).__name__}(stamp={self.header.stamp.sec}.{self.header.stamp.nanosec:09d}, {fields})'


def _received(name: str, fields: tuple[str, ...]) -> type[Received]:
    return type(name, (Received,), {'__slots__': fields, 'FIELDS': fields})


#: message name -> (its class of read samples, the struct codes of its fixed fields after the header,
#: how many ``float64[]`` follow them)
_LAYOUTS: dict[str, tuple[type[Received], str, int]] = {
    'DisplacementDemand': (_received('DisplacementDemand', ('step', 'x', 'v')), 'Qdd', 0),
    'ActuatorCommand': (_received('ActuatorCommand', ('step', 'x', 'force_feedforward')), 'Qdd', 0),
    'PhysicalFeedback': (_received('PhysicalFeedback', ('step', 'x', 'f', 'command_step')), 'QddQ', 0),
    'PassivityDamping': (_received('PassivityDamping', ('step', 'damper_rate')), 'Qd', 0),
    'Energy': (_received('Energy', ('step', 'e_physical', 'e_numerical', 'delta_e', 'damper_rate',
                                    'damper_force', 'gain', 'carried_energy')), 'Qddddddd', 0),
    'NumericalState': (_received('NumericalState', ('step', 'x', 'v', 'excitation', 'interface_force',
                                                    'damper_force', 'damper_rate', 'dof_x', 'dof_v')),
                       'Qdddddd', 2),
}


def reads(message: str) -> bool:
    """Whether :func:`reader` reads the message named ``message`` (``rtht_msgs/msg/<message>``)."""
    return message in _LAYOUTS


def reader(message: str) -> Any:
    """A function from the CDR bytes of ``rtht_msgs/<message>`` to its fields (a :class:`Received`).

    Bytes of this module's own encoders (little-endian, empty ``frame_id``) are read with one
    precompiled ``struct``; any other ``frame_id`` with the general reader below; big-endian or
    another encapsulation raises :class:`Unsupported`. A truncated or malformed sample raises
    ``struct.error`` or :class:`Unsupported`, never a wrong value."""
    kind, codes, sequences = _LAYOUTS[message]
    fast = struct.Struct(_HEADER + codes)
    size = fast.size

    def read(raw: bytes) -> Received:
        if raw[:4] == _ENCAPSULATION and raw[12:17] == b'\x01\x00\x00\x00\x00':
            fields = fast.unpack_from(raw)
            header = Header(Stamp(fields[1], fields[2]), '')
            if not sequences:
                return kind(header, fields[4:])
            values, _ = _read_sequences(raw, size - len(_ENCAPSULATION), sequences)
            return kind(header, fields[4:] + tuple(values))
        return _read_general(raw, message, kind, codes, sequences)

    return read


def values_reader(message: str) -> Any:
    """A function from the CDR bytes of ``rtht_msgs/<message>`` to the values of its fields after the header,
    in the ``.msg`` file's order (:func:`field_names`): what :func:`reader` reads, without making a sample
    of them (a bag's reader decodes every sample of a test; the sample objects were a third of its time).
    It refuses what :func:`reader` refuses, the same way."""
    kind, codes, sequences = _LAYOUTS[message]
    fast = struct.Struct(_HEADER + codes)
    size = fast.size

    def read(raw: bytes) -> tuple[Any, ...]:
        if raw[:4] == _ENCAPSULATION and raw[12:17] == b'\x01\x00\x00\x00\x00':
            fields = fast.unpack_from(raw)[4:]
            if not sequences:
                return fields
            return fields + tuple(_read_sequences(raw, size - len(_ENCAPSULATION), sequences)[0])
        sample = _read_general(raw, message, kind, codes, sequences)
        return tuple(getattr(sample, name) for name in kind.FIELDS)

    return read


def field_names(message: str) -> tuple[str, ...]:
    """The fields of ``rtht_msgs/<message>`` after its header, in its ``.msg`` file's order."""
    return _LAYOUTS[message][0].FIELDS


def _read_general(raw: bytes, message: str, kind: type[Received], codes: str, sequences: int) -> Received:
    """Any ``frame_id``: each field at its own alignment, counted from after the encapsulation."""
    if raw[:2] != b'\x00\x01' or len(raw) < 16:
        raise Unsupported(f'{message}: encapsulation {bytes(raw[:4]).hex()} (only little-endian plain CDR is '
                          'read here)')
    sec, nanosec, length = struct.unpack_from('<iII', raw, 4)
    if length < 1 or 16 + length > len(raw) or raw[16 + length - 1] != 0:
        raise Unsupported(f'{message}: malformed frame_id (length {length})')
    frame_id = bytes(raw[16:16 + length - 1]).decode('utf-8')
    offset = 12 + length  # data offset (after the encapsulation)
    values: list[Any] = []
    for code in codes:
        width = struct.calcsize(code)
        offset += -offset % width
        values.append(struct.unpack_from('<' + code, raw, 4 + offset)[0])
        offset += width
    if sequences:
        tails, _ = _read_sequences(raw, offset, sequences)
        values.extend(tails)
    return kind(Header(Stamp(sec, nanosec), frame_id), values)


def _read_sequences(raw: bytes, offset: int, count: int) -> tuple[list[tuple[float, ...]], int]:
    """``count`` ``float64[]`` fields starting at data ``offset`` (the inverse of :func:`_sequences`)."""
    out = []
    for _ in range(count):
        offset += -offset % 4
        (length,) = struct.unpack_from('<I', raw, 4 + offset)
        offset += 4
        if length:
            offset += -offset % 8
            if 4 + offset + 8 * length > len(raw):
                raise Unsupported(f'a float64[] of {length} runs past the sample\'s {len(raw)} bytes')
            out.append(struct.unpack_from(f'<{length}d', raw, 4 + offset))
            offset += 8 * length
        else:
            out.append(())
    return out, offset
