"""The compensator slot of the transfer node (pure, no rclpy).

The transfer system turns the numerical substructure's displacement demand into
the actuator command. Compensators (friction feed-forward, model inversion,
delay extrapolation, adaptive; paper sections 2.2-2.3) implement
:class:`Compensator`; this issue provides the pass-through. Whatever the
compensator, :class:`TransferSystem` refuses a non-finite demand or command, so a
bad sample never reaches the actuator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from rtht_common.errors import NonFiniteError


@dataclass(frozen=True)
class Command:
    """Actuator command: position ``x`` (m) and drive-force feed-forward (N)."""

    x: float
    force_feedforward: float = 0.0


class Compensator(Protocol):
    """Maps the demand (and the previous feedback) to an actuator command."""

    def step(self, *, x_demand: float, v_demand: float, x_feedback: float | None,
             f_feedback: float | None) -> Command:
        """One loop step; feedback is of the previous step (None at step 0)."""
        ...


class PassThrough:
    """No compensation: the command is the demand, no feed-forward force."""

    def step(self, *, x_demand: float, v_demand: float, x_feedback: float | None,
             f_feedback: float | None) -> Command:
        return Command(x=x_demand)


class TransferSystem:
    """Guards a compensator: non-finite inputs or outputs raise :class:`NonFiniteError`."""

    def __init__(self, compensator: Compensator | None = None) -> None:
        self.compensator: Compensator = compensator if compensator is not None else PassThrough()

    def step(self, *, step: int, x_demand: float, v_demand: float,
             x_feedback: float | None = None, f_feedback: float | None = None) -> Command:
        """Compute the command of ``step``; raise rather than output a non-finite value."""
        if not (math.isfinite(x_demand) and math.isfinite(v_demand)):
            raise NonFiniteError(
                f'non-finite displacement demand at step {step} (x={x_demand!r}, v={v_demand!r})')
        command = self.compensator.step(x_demand=x_demand, v_demand=v_demand,
                                        x_feedback=x_feedback, f_feedback=f_feedback)
        if not (math.isfinite(command.x) and math.isfinite(command.force_feedforward)):
            raise NonFiniteError(f'compensator produced a non-finite command at step {step}: {command}')
        return command
