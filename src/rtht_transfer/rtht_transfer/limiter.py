"""The transfer system's last word before the actuator: stroke and speed limits (pure).

Whatever a compensator asks for (an inverse model answers a 2 mm displacement step with
a first command of tens of millimetres), the command sent to the rig stays within the
actuator's stroke (``limits.displacement``, the rig's 50 mm) and moves no faster than its
maximum speed (``limits.velocity``, 4.7 m/s, paper Table 1): ``|x[j] - x[j-1]| <= v_max / rate``,
starting from the rest position ``x = 0``. A clamped command is counted; more than
``limits.max_clamped_steps`` clamped commands within one second -- in a row, or once every
cycle of a limit cycle that the stroke clamps -- mean the test has left the rig's envelope,
and the test aborts with the reason (the rig checks its own limits again). Clamping must
not turn an unstable test into a quietly saturated one.
"""

from __future__ import annotations

import math
from collections import deque

from rtht_common.errors import ConfigError, NonFiniteError, TestAborted


class CommandLimiter:
    """Clamp each command to the stroke and the speed limit; abort on persistent clamping."""

    def __init__(self, *, stroke: float, speed: float, rate: float, max_clamped_steps: int) -> None:
        if not (stroke > 0.0 and speed > 0.0 and rate > 0.0):
            raise ConfigError('limits.displacement, limits.velocity and rate must be > 0')
        if max_clamped_steps < 1:
            raise ConfigError(f'limits.max_clamped_steps must be >= 1, got {max_clamped_steps}')
        self.stroke = stroke
        self.speed = speed
        self.max_move = speed / rate
        self.max_clamped_steps = max_clamped_steps
        self.window = max(1, round(rate))  # one second of steps
        self.previous = 0.0  # the rest position
        self.clamped = 0  # commands clamped so far
        self._recent: deque[int] = deque()  # steps of the clamped commands of the last second

    def limit(self, step: int, x_command: float) -> float:
        """The command of ``step`` within the limits (m); :class:`TestAborted` on persistent clamping."""
        if not math.isfinite(x_command):
            raise NonFiniteError(f'non-finite actuator command at step {step} ({x_command!r}); refused')
        target = min(max(x_command, -self.stroke), self.stroke)
        limited = min(max(target, self.previous - self.max_move), self.previous + self.max_move)
        if limited != x_command:
            self.clamped += 1
            recent = self._recent
            recent.append(step)
            while recent and recent[0] <= step - self.window:
                recent.popleft()
            if len(recent) > self.max_clamped_steps:
                what = 'stroke' if abs(x_command) > self.stroke else 'speed'
                raise TestAborted(
                    f'actuator command clamped {len(recent)} times within 1 s at step {step} '
                    f'(asked x = {x_command:.6g} m, sent {limited:.6g} m; {what} limit: limits.displacement '
                    f'{self.stroke:g} m, limits.velocity {self.speed:g} m/s): the test has left the rig\'s envelope')
        self.previous = limited
        return limited
