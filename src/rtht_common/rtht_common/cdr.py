"""The loop messages as serialized CDR bytes, packed with ``struct`` (pure, no rclpy).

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
_ENERGY = struct.Struct(_HEADER + 'Q6d')  # step, e_P, e_N, delta_e, c_D, f_D, gain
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
           damper_rate: float, damper_force: float, gain: float) -> bytes:
    """``rtht_msgs/Energy``."""
    return _ENERGY.pack(_ENCAPSULATION, *_stamp(nanoseconds), 1, step, e_physical, e_numerical, delta_e,
                        damper_rate, damper_force, gain)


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
