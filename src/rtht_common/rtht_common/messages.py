"""The loop topics' messages built from core samples, and a step's samples packed for a pipe.

One place builds each loop message from what the cores return (the nodes publish them; the
composed loop's DDS publisher process publishes the same content, :mod:`rtht_bringup.loop_publisher`),
so a reader cannot tell which scheduler ran the step. :data:`TICK` packs what one tick of
:class:`rtht_common.step.TickedLoop` made into 147 bytes (``struct``: about a microsecond, no
pickling on the clock thread).
"""

from __future__ import annotations

import struct
from typing import Any

from rtht_common.stamps import stamp_ns, to_time_msg

#: One tick: the step it closed (-1: none) with the rig's reading (x, f), the passivity phase's
#: energies (e_P, e_N, delta_e), c_D, the damper force of its state and the gain in force; then the
#: step it opened (-1: none) with its sample (x, v, f, f_N, f_D, c_D applied) and command (x, f_ff),
#: each part flagged present or not.
TICK = struct.Struct('<q?2d?6dq6d?2d')
#: The step field of a tick's absent part (no step closed, or none opened).
NO_STEP = -1


def stamp(epoch_ns: int, step: int, rate: float) -> Any:
    """The header stamp of ``step`` (test start + step / rate)."""
    return to_time_msg(stamp_ns(epoch_ns, step, rate))


def demand_and_state(sample: Any, header_stamp: Any) -> tuple[Any, Any]:
    """``displacement_demand`` and ``numerical_state`` of a numerical sample."""
    from rtht_msgs.msg import DisplacementDemand, NumericalState

    demand = DisplacementDemand()
    demand.header.stamp = header_stamp
    demand.step = sample.step
    demand.x = sample.x
    demand.v = sample.v
    state = NumericalState()
    state.header.stamp = header_stamp
    state.step = sample.step
    state.x = sample.x
    state.v = sample.v
    state.excitation = sample.excitation
    state.interface_force = sample.interface_force
    state.damper_force = sample.damper_force
    state.damper_rate = sample.damper_rate
    dof_x = getattr(sample, 'dof_x', ())  # a linear model: every DOF (empty for the single DOF and the composed loop)
    if dof_x:
        state.dof_x = list(dof_x)
        state.dof_v = list(sample.dof_v)
    return demand, state


def command_message(step: int, header_stamp: Any, command: Any) -> Any:
    """``actuator_command`` of the transfer core's command."""
    from rtht_msgs.msg import ActuatorCommand

    msg = ActuatorCommand()
    msg.header.stamp = header_stamp
    msg.step = step
    msg.x = command.x
    msg.force_feedforward = command.force_feedforward
    return msg


def feedback_message(step: int, command_step: int, header_stamp: Any, reading: Any) -> Any:
    """``physical_feedback`` of the rig core's reading (``command_step``: the command it held)."""
    from rtht_msgs.msg import PhysicalFeedback

    msg = PhysicalFeedback()
    msg.header.stamp = header_stamp
    msg.step = step
    msg.command_step = command_step
    msg.x = reading.x
    msg.f = reading.f
    return msg


def energy_messages(step: int, header_stamp: Any, energy: Any, damper_rate: float, damper_force: float,
                    gain: float) -> tuple[Any, Any]:
    """``passivity_damping`` and ``energy`` of the passivity core's output, with the gain in force."""
    from rtht_msgs.msg import Energy, PassivityDamping

    damping = PassivityDamping()
    damping.header.stamp = header_stamp
    damping.step = step
    damping.damper_rate = damper_rate
    msg = Energy()
    msg.header.stamp = header_stamp
    msg.step = step
    msg.e_physical = energy.e_physical
    msg.e_numerical = energy.e_numerical
    msg.delta_e = energy.delta_e
    msg.damper_rate = damper_rate
    msg.damper_force = damper_force
    msg.gain = gain
    return damping, msg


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
           closed.sample.damper_force, gain) if energy is not None else (0.0,) * 6),
        NO_STEP if opened is None else opened.step,
        *((sample.x, sample.v, sample.excitation, sample.interface_force, sample.damper_force, sample.damper_rate)
          if sample is not None else (0.0,) * 6),
        command is not None, *((command.x, command.force_feedforward) if command is not None else (0.0, 0.0)))


class _Fields:
    """Attribute access to unpacked numbers (what the message builders read)."""

    def __init__(self, **values: float) -> None:
        self.__dict__.update(values)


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


def unpack_tick(data: bytes | memoryview, offset: int = 0) -> dict[str, Any]:
    """The parts of a packed tick: ``closed``/``opened`` step numbers (None: absent) and their fields."""
    (closed_step, has_reading, x, f, has_energy, e_p, e_n, delta_e, c_d, f_d, gain, opened_step,
     sx, sv, sf, sf_n, sf_d, sc_d, has_command, cx, cff) = TICK.unpack_from(data, offset)
    return {
        'closed': None if closed_step == NO_STEP else int(closed_step),
        'reading': _Fields(x=x, f=f) if has_reading else None,
        'energy': _Fields(e_physical=e_p, e_numerical=e_n, delta_e=delta_e) if has_energy else None,
        'damper_rate': c_d, 'damper_force': f_d, 'gain': gain,
        'opened': None if opened_step == NO_STEP else int(opened_step),
        'sample': _Fields(step=int(opened_step), x=sx, v=sv, excitation=sf, interface_force=sf_n,
                          damper_force=sf_d, damper_rate=sc_d),
        'command': _Fields(x=cx, force_feedforward=cff) if has_command else None,
    }
