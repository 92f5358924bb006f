"""The transfer system: demand -> actuator command through a selectable compensator.

Position compensators (paper sections 2.3 and 1: model inversion, polynomial
extrapolation, adaptive) implement :class:`PositionCompensator`; the Coulomb
friction compensation (section 2.2) adds a feed-forward force and combines with
any of them. :class:`TransferSystem`

* steps only the *selected* compensator each sample (an unselected one costs nothing
  per step) and keeps the last ``warmup`` seconds of demand, feedback and command: what
  bumpless transfer strictly needs. At a switch the new compensator is brought up to
  date by replaying that window (every compensator here forgets its input within it:
  the polynomial's fit window is shorter, the inverse model and the feedback controller
  are stable filters, the adaptive one forgets; one coming back is replayed on top of
  the state it was left in). A re-tuned compensator is warmed the same way;
* switches bumplessly: at the switch the command stays on the old compensator's
  value and the difference to the new one decays with ``switch_time_constant``;
* refuses a non-finite demand or command, so a bad sample never reaches the
  actuator.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

from rtht_common.errors import ConfigError, NonFiniteError
from rtht_transfer.friction import FrictionCompensator
from rtht_transfer.limiter import CommandLimiter

NAMES = ('none', 'polynomial', 'inverse_model', 'adaptive', 'controller')


@dataclass(frozen=True)
class Command:
    """Actuator command: position ``x`` (m) and drive-force feed-forward (N)."""

    x: float
    force_feedforward: float = 0.0


class PositionCompensator(Protocol):
    """Maps the demand (and the previous step's feedback) to a position command."""

    def step(self, *, x_demand: float, v_demand: float, x_feedback: float | None) -> float:
        """One loop step; ``x_feedback`` is the encoder position of the previous step."""
        ...

    def record_command(self, command: float) -> None:
        """The command applied at this step (for compensators that learn from it)."""
        ...


class PassThrough:
    """No compensation: the command is the demand."""

    def step(self, *, x_demand: float, v_demand: float, x_feedback: float | None) -> float:
        return x_demand

    def record_command(self, command: float) -> None:
        """Nothing to learn."""


class TransferSystem:
    """Selection, bumpless switching, friction feed-forward and guards (time enters as ``rate``)."""

    def __init__(self, *, rate: float, compensators: Mapping[str, PositionCompensator] | None = None,
                 selected: str = 'none', friction: FrictionCompensator | None = None,
                 friction_enabled: bool = False, switch_time_constant: float = 0.05,
                 warmup: float = 1.0, limiter: CommandLimiter | None = None) -> None:
        self.rate = rate
        self.limiter = limiter
        self.compensators: dict[str, PositionCompensator] = {'none': PassThrough()}
        self.compensators.update(compensators or {})
        if selected not in self.compensators:
            raise ConfigError(f'compensator must be one of {", ".join(self.compensators)}; got {selected!r}')
        if not switch_time_constant > 0.0:
            raise ConfigError(f'switch_time_constant must be > 0 s, got {switch_time_constant!r}')
        self.selected = selected
        self.friction = friction
        self.friction_enabled = friction_enabled
        self._decay = math.exp(-1.0 / (rate * switch_time_constant))
        self._offset = 0.0
        self._last_outputs: dict[str, float] = {}
        self._history: deque[tuple[float, float, float | None, float]] = deque(
            maxlen=max(1, int(warmup * rate)))

    def select(self, name: str) -> None:
        """Use compensator ``name`` from the next step, bumplessly.

        It is brought up to date on the recent samples (:meth:`_warm`); the offset takes up the
        difference of the two compensators' outputs at the last step, so the command continues
        from where the old one was.
        """
        if name not in self.compensators:
            raise ConfigError(f'compensator must be one of {", ".join(self.compensators)}; got {name!r}')
        if name == self.selected:
            return
        output = self._warm(self.compensators[name])
        if output is not None and self.selected in self._last_outputs:
            self._offset += self._last_outputs[self.selected] - output
        self._last_outputs = {} if output is None else {name: output}
        self.selected = name

    def replace(self, name: str, compensator: PositionCompensator) -> None:
        """Swap in a re-tuned compensator; the selected one is warmed on the recent samples and handed
        over bumplessly (another is warmed when it is selected)."""
        if name == self.selected:
            output = self._warm(compensator)
            if output is not None:
                self._offset += self._last_outputs[name] - output
                self._last_outputs[name] = output
        self.compensators[name] = compensator

    def _warm(self, compensator: PositionCompensator) -> float | None:
        """Replay the recent samples (demand, feedback, the command applied) through ``compensator``;
        its output at the last of them (None before the first step)."""
        output = None
        for x_demand, v_demand, x_feedback, command in self._history:
            output = compensator.step(x_demand=x_demand, v_demand=v_demand, x_feedback=x_feedback)
            compensator.record_command(command)
        return output

    def step(self, *, step: int, x_demand: float, v_demand: float,
             x_feedback: float | None = None) -> Command:
        """Command of ``step`` from its demand and the previous step's feedback."""
        if not (math.isfinite(x_demand) and math.isfinite(v_demand)):
            raise NonFiniteError(
                f'non-finite displacement demand at step {step} (x={x_demand!r}, v={v_demand!r})')
        selected = self.compensators[self.selected]
        output = selected.step(x_demand=x_demand, v_demand=v_demand, x_feedback=x_feedback)
        self._last_outputs[self.selected] = output
        x_command = output + self._offset
        self._offset *= self._decay
        force = 0.0
        if self.friction is not None:
            friction_force = self.friction.step(v_demand=v_demand, x_feedback=x_feedback)
            force = friction_force if self.friction_enabled else 0.0
        if not (math.isfinite(x_command) and math.isfinite(force)):
            raise NonFiniteError(f'compensator {self.selected} produced a non-finite command at step {step}: '
                                 f'x={x_command!r}, force_feedforward={force!r}')
        if self.limiter is not None:
            x_command = self.limiter.limit(step, x_command)
        selected.record_command(x_command)
        self._history.append((x_demand, v_demand, x_feedback, x_command))
        return Command(x=x_command, force_feedforward=force)
