"""A step's samples packed for a pipe: the composed loop's ticks and a linear model's DOFs.

:data:`TICK` packs what one tick of :class:`rtht_common.step.TickedLoop` made into 155 bytes
(``struct``: about a microsecond, no pickling on the clock thread); the composed loop's DDS
publisher process (:mod:`rtht_bringup.loop_publisher`) unpacks it and publishes the loop
messages as the separate nodes do, as CDR bytes (:mod:`rtht_common.cdr`), so a reader cannot
tell which scheduler ran the step.
"""

from __future__ import annotations

import struct
from typing import Any

#: One tick: the step it closed (-1: none) with the rig's reading (x, f), the passivity phase's
#: energies (e_P, e_N, delta_e), c_D, the damper force of its state, the gain in force and PO/PC's carried
#: energy; then the
#: step it opened (-1: none) with its sample (x, v, f, f_N, f_D, c_D applied) and command (x, f_ff),
#: each part flagged present or not.
TICK = struct.Struct('<q?2d?7dq6d?2d')
#: The step field of a tick's absent part (no step closed, or none opened).
NO_STEP = -1


def pack_tick(closed: Any, opened: Any, gain: float) -> bytes:
    """:data:`TICK` of a tick's closed and opened records (:class:`rtht_common.step.StepRecord` or None)."""
    reading = None if closed is None else closed.reading
    energy = None if closed is None or closed.damper_rate is None else closed.energy
    command = None if opened is None else opened.command
    sample = None if opened is None else opened.sample
    return TICK.pack(
        NO_STEP if closed is None else closed.step,
        reading is not None, *((reading.x, reading.f) if reading is not None else (0.0, 0.0)),
        energy is not None,
        *((energy.e_physical, energy.e_numerical, energy.delta_e, closed.damper_rate,
           closed.sample.damper_force, gain, energy.carried_energy) if energy is not None else (0.0,) * 7),
        NO_STEP if opened is None else opened.step,
        *((sample.x, sample.v, sample.excitation, sample.interface_force, sample.damper_force, sample.damper_rate)
          if sample is not None else (0.0,) * 6),
        command is not None, *((command.x, command.force_feedforward) if command is not None else (0.0, 0.0)))


#: The DOF frame of a linear model: the count ``n``, then ``n`` displacements and ``n`` velocities.
DOF_COUNT = struct.Struct('<I')


def pack_dofs(sample: Any) -> bytes:
    """The DOF frame of a sample of a linear model (empty bytes for the single DOF)."""
    dof_x = getattr(sample, 'dof_x', ())
    if not dof_x:
        return b''
    count = len(dof_x)
    return DOF_COUNT.pack(count) + struct.pack(f'<{2 * count}d', *dof_x, *sample.dof_v)


def unpack_dofs(data: bytes | memoryview, offset: int = 0) -> tuple[tuple[float, ...], tuple[float, ...], int] | None:
    """``(dof_x, dof_v, bytes taken)`` of a DOF frame at ``offset``; None when it is not all there yet."""
    if offset + DOF_COUNT.size > len(data):
        return None
    (count,) = DOF_COUNT.unpack_from(data, offset)
    size = DOF_COUNT.size + 16 * count
    if offset + size > len(data):
        return None
    values = struct.unpack_from(f'<{2 * count}d', data, offset + DOF_COUNT.size)
    return tuple(values[:count]), tuple(values[count:]), size
