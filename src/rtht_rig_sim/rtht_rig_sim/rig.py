"""The simulated rig: actuator + specimen + sensors, stepped once per loop sample.

One call of :meth:`Rig.step` is one loop period ``1/rate``: the command of step
``j`` is held over ``(t_{j-1}, t_j]`` and the rig is integrated over that period in
``n = ceil(internal_rate / rate)`` internal steps (>= 10 kHz whatever the loop
rate). It returns what the sensors read at ``t_j``: the encoder position
(plus Gaussian noise of ``encoder_noise`` m when > 0, then quantised to
``encoder_resolution`` when > 0) and the load-cell force ``f_P`` (plus Gaussian noise of
``load_cell_noise`` N when > 0). The noise comes from seeded generators, one per sensor, so
runs stay deterministic. The load cell reads the specimen law ``f_P(x_P)``, or what an actuator
model that senses the force itself gives (:class:`~rtht_rig_sim.plant.ForceSensing`: the RTHS
benchmark's plant, whose specimen has mass and damping).

Interlocks protect the (simulated) hardware, checked at every loop sample on the true
motion: the stroke (``|x_P| > displacement_limit``), the speed and the acceleration of
the armature over the loop period (paper Table 1: 4.7 m/s, 542 m/s^2) and the peak
load-cell force (625 N). Crossing one raises :class:`TestAborted` with the limit, the
value and the step; a non-finite command is refused the same way, so it never moves the
actuator. After an abort the rig goes to its **safe state** (:meth:`Rig.enter_safe_state`,
:meth:`Rig.hold`): it holds the last safe position and ramps its feed-forward force to
zero over ``ramp_time`` instead of stepping it.
"""

from __future__ import annotations

import math
import random
import re
from dataclasses import dataclass

from rtht_common.errors import ConfigError, TestAborted
from rtht_rig_sim.actuator import Actuator, Advancing
from rtht_rig_sim.plant import ForceSensing
from rtht_rig_sim.specimen import Specimen


@dataclass(frozen=True)
class RigReading:
    """Sensor readings of one loop sample: encoder ``x`` (m) and load cell ``f`` (N)."""

    x: float
    f: float


#: The reason of a displacement-limit abort; the crossing position is never published as feedback, so
#: a run's peak |x_P| includes it (:func:`abort_displacement`) and agrees with the reason.
DISPLACEMENT_ABORT = 'displacement limit {limit:g} m exceeded at step {step}: x_P = {x:.6g} m'
_DISPLACEMENT_ABORT = re.compile(r'displacement limit \S+ m exceeded at step \d+: x_P = (\S+) m')


def abort_displacement(reason: str) -> float | None:
    """The position (m) a displacement-limit abort reason names, else None."""
    match = _DISPLACEMENT_ABORT.search(reason or '')
    if match is None:
        return None
    try:
        return float(match.group(1))
    except ValueError:
        return None


def substeps_for(rate: float, internal_rate: float) -> int:
    """Internal steps per loop period: ``ceil(internal_rate / rate)``, at least 1."""
    return max(1, math.ceil(internal_rate / rate - 1e-9))


class Rig:
    """Stepping core of the simulated rig (no ROS, time enters as ``dt``)."""

    def __init__(self, *, rate: float, internal_rate: float, actuator: Actuator, specimen: Specimen,
                 displacement_limit: float, encoder_resolution: float = 0.0,
                 load_cell_noise: float = 0.0, seed: int = 0, encoder_noise: float = 0.0,
                 velocity_limit: float = math.inf,
                 acceleration_limit: float = math.inf, force_limit: float = math.inf,
                 ramp_time: float = 0.1) -> None:
        if not (rate > 0.0 and internal_rate > 0.0):
            raise ConfigError('rate and internal_rate must be > 0 Hz')
        if not displacement_limit > 0.0:
            raise ConfigError(f'limits.displacement must be > 0 m, got {displacement_limit!r}')
        self.dt = 1.0 / rate
        self.substeps = substeps_for(rate, internal_rate)
        self.h = self.dt / self.substeps
        self.actuator = actuator
        self._force_sensor: ForceSensing | None = actuator if isinstance(actuator, ForceSensing) else None
        self._advancing: Advancing | None = actuator if isinstance(actuator, Advancing) else None
        self.specimen = specimen
        self.displacement_limit = displacement_limit
        self.encoder_resolution = encoder_resolution
        self.load_cell_noise = load_cell_noise
        self._random = random.Random(seed)
        self.encoder_noise = encoder_noise
        self._encoder_random = random.Random(seed + 1_000_003)  # a stream of its own: f_P's noise unchanged
        self.peak_displacement = 0.0
        self.velocity_limit = velocity_limit
        self.acceleration_limit = acceleration_limit
        self.force_limit = force_limit
        self.ramp_time = ramp_time
        self._x_previous = 0.0  # true position and velocity at the previous loop sample
        self._v_previous = 0.0
        self._safe_command = 0.0  # the last command whose motion passed every check
        self._safe_force = 0.0
        self.safe_state = False
        self._hold_time = 0.0

    def step(self, step: int, command: float, force_feedforward: float = 0.0) -> RigReading:
        """Integrate one loop period with ``command`` (m) held; return the readings.

        Raises :class:`TestAborted` on a non-finite command or when the displacement
        limit is exceeded; the actuator state is then left as it was before the
        offending motion was reported.
        """
        if not (math.isfinite(command) and math.isfinite(force_feedforward)):
            raise TestAborted(
                f'non-finite actuator command at step {step} (x={command!r}, '
                f'force_feedforward={force_feedforward!r}); refused, actuator held')
        actuator, specimen, h = self.actuator, self.specimen, self.h
        advancing = self._advancing
        if advancing is not None:
            x = advancing.advance(command, force_feedforward, h, self.substeps, specimen)
        else:
            x = actuator.x
            for _ in range(self.substeps):
                x = actuator.step(command, force_feedforward, h, specimen)
        magnitude = abs(x)
        if magnitude > self.peak_displacement:
            self.peak_displacement = magnitude
        if not math.isfinite(x) or magnitude > self.displacement_limit:
            raise TestAborted(DISPLACEMENT_ABORT.format(limit=self.displacement_limit, step=step, x=x))
        velocity = (x - self._x_previous) / self.dt
        acceleration = (velocity - self._v_previous) / self.dt
        sensor = self._force_sensor
        force = sensor.load_cell(x, self.dt) if sensor is not None else specimen.force(x)
        for name, value, limit, unit in (('velocity', velocity, self.velocity_limit, 'm/s'),
                                         ('acceleration', acceleration, self.acceleration_limit, 'm/s^2'),
                                         ('force', force, self.force_limit, 'N')):
            if abs(value) > limit:
                raise TestAborted(f'{name} limit {limit:g} {unit} exceeded at step {step}: {value:.6g} {unit}')
        self._x_previous, self._v_previous = x, velocity
        self._safe_command, self._safe_force = command, force_feedforward
        resolution = self.encoder_resolution
        x_read = x + self._encoder_random.gauss(0.0, self.encoder_noise) if self.encoder_noise > 0.0 else x
        x_read = round(x_read / resolution) * resolution if resolution > 0.0 else x_read
        if self.load_cell_noise > 0.0:
            force += self._random.gauss(0.0, self.load_cell_noise)
        return RigReading(x=x_read, f=force)

    @property
    def safe_command(self) -> float:
        """The last command whose motion passed every interlock (m): what the safe state holds."""
        return self._safe_command

    def enter_safe_state(self) -> None:
        """Stop following commands: hold the last safe position, ramp the feed-forward to zero."""
        if not self.safe_state:
            self.safe_state = True
            self._hold_time = 0.0

    def hold(self, dt: float) -> tuple[float, float]:
        """Advance the safe state by ``dt`` (s); return the held command (m) and the feed-forward (N).

        The command is the last one whose motion passed every interlock; the feed-forward
        force falls linearly from its last value to zero over ``ramp_time`` (a step would jolt
        the specimen). The actuator is integrated as in :meth:`step`.
        """
        self.enter_safe_state()
        self._hold_time += dt
        fraction = max(0.0, 1.0 - self._hold_time / self.ramp_time) if self.ramp_time > 0.0 else 0.0
        force = self._safe_force * fraction
        steps = max(1, round(dt / self.h))
        for _ in range(steps):
            self.actuator.step(self._safe_command, force, dt / steps, self.specimen)
        return self._safe_command, force
