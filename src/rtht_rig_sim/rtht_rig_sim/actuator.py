"""Actuator models of the transfer system, stepped at the rig's internal rate.

Every model takes the position command (held over the loop period, as a sampled
controller holds it), a feed-forward drive force, and the specimen, and returns
the actuator (= specimen) position after one internal step ``h``.

* ``ideal``: the position follows the command exactly.
* ``delay``: a pure delay ``tau`` (paper section 4: 3 ms). The command is sampled
  at the internal rate; fractional delays interpolate linearly between internal
  samples.
* ``tf2``: the paper's identified model (section 2.3)
  ``G(s) = b0 / (s^2 + a1 s + a0)`` = 72590 / (s^2 + 223.8 s + 61660), stepped
  exactly (ZOH) with :class:`rtht_common.second_order.SecondOrderZOH`.
* ``servo``: a physical model of the Copley STA2508S rig (section 3.1, Fig. 1,
  Table 1): a 2 kg armature driven by a force, a cascade position/velocity
  servo with an integral term (unity static gain), Coulomb friction with
  stick-slip, the peak force (625 N) and speed (4.7 m/s) limits, plus the
  command's feed-forward force added to the drive force.

Two linear plants live in :mod:`rtht_rig_sim.plant`: ``transfer_function`` (a lab's own
identified ``N(s)/D(s)``) and ``benchmark`` (the RTHS benchmark's servo-valve, actuator,
control-structure interaction and specimen).

The kinematic models (ideal, delay, tf2, transfer_function, benchmark) impose the position: a force
feed-forward has nothing to act on there and is ignored (the node warns once).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from rtht_common.errors import ConfigError
from rtht_common.second_order import SecondOrderZOH
from rtht_rig_sim.friction import LuGre, Stribeck
from rtht_rig_sim.specimen import Specimen

MODELS = ('ideal', 'delay', 'tf2', 'servo', 'transfer_function', 'benchmark')


class Actuator(Protocol):
    """One internal step of an actuator model."""

    x: float
    v: float

    def step(self, command: float, force_feedforward: float, h: float, specimen: Specimen) -> float:
        """Advance by ``h`` with the command held; return the new position (m)."""
        ...


@runtime_checkable
class Advancing(Protocol):
    """An actuator model that advances a whole loop period at once (:meth:`ServoActuator.advance`,
    :meth:`rtht_rig_sim.plant.LinearPlant.advance`): the rig calls it in place of ``substeps`` calls of
    ``step``."""

    def advance(self, command: float, force_feedforward: float, h: float, substeps: int, specimen: Specimen) -> float:
        """``substeps`` internal steps of ``h`` with the command held; return the new position (m)."""
        ...


class IdealActuator:
    """Perfect transfer system: ``x_P = command``."""

    def __init__(self) -> None:
        self.x = 0.0
        self.v = 0.0

    def step(self, command: float, force_feedforward: float, h: float, specimen: Specimen) -> float:
        self.v = (command - self.x) / h
        self.x = command
        return command


class DelayActuator:
    """Pure delay ``x_P(t) = command(t - tau)``, sampled at the internal step ``h``."""

    def __init__(self, *, delay: float, h: float) -> None:
        if not delay >= 0.0:
            raise ConfigError(f'actuator.delay must be >= 0 s, got {delay!r}')
        samples = delay / h
        self._whole = int(math.floor(samples + 1e-9))
        self._fraction = max(0.0, samples - self._whole)
        if self._fraction < 1e-9:
            self._fraction = 0.0
        # History of the command at internal samples, newest last; starts at rest.
        self._history: deque[float] = deque([0.0] * (self._whole + 2), maxlen=self._whole + 2)
        self.x = 0.0
        self.v = 0.0

    def step(self, command: float, force_feedforward: float, h: float, specimen: Specimen) -> float:
        self._history.append(command)
        newest = len(self._history) - 1
        late = self._history[newest - self._whole]
        if self._fraction:
            older = self._history[newest - self._whole - 1]
            late = late + (older - late) * self._fraction
        self.v = (late - self.x) / h
        self.x = late
        return late


class SecondOrderActuator:
    """``x_P = G(s) command`` with ``G(s) = b0 / (s^2 + a1 s + a0)``, exact ZOH per step."""

    def __init__(self, *, numerator: float, a1: float, a0: float, h: float) -> None:
        if not (a0 > 0.0 and a1 >= 0.0 and math.isfinite(numerator)):
            raise ConfigError(
                f'actuator.tf2 needs a stable denominator s^2 + a1 s + a0 (a1 >= 0, a0 > 0); '
                f'got a1={a1!r}, a0={a0!r}')
        self._zoh = SecondOrderZOH(mass=1.0, damping=a1, stiffness=a0, h=h)
        self._gain = numerator
        self.x = 0.0
        self.v = 0.0

    def step(self, command: float, force_feedforward: float, h: float, specimen: Specimen) -> float:
        self.x, self.v = self._zoh.step(self.x, self.v, self._gain * command)
        return self.x


@dataclass(frozen=True)
class ServoGains:
    """Cascade servo of the ``servo`` model: velocity demand ``Kp e + Ki int(e)``,
    drive force ``Kv (v_demand - v)``.

    Defaults tuned (Nelder-Mead over the three gains) so that the second-order
    model identified from the paper's characterisation sweep (2 mm, 0.1-50 Hz over
    50 s, cubic specimen; ``rtht identify``) is close to the paper's
    ``G(s) = 72590 / (s^2 + 223.8 s + 61660)``: the linear servo identifies as
    ``69129 / (s^2 + 219.8 s + 63196)`` (b0 -4.8 %, a1 -1.8 %, a0 +2.5 %), fit error
    0.78 dB / 3.8 degrees over 0.1-50 Hz. The integral term gives unity static gain
    against the specimen spring and friction; the servo is third order, which is
    why the identified second-order model's static gain exceeds one (1.09; the
    paper's rig identified 1.18).
    """

    kp: float = 255.0
    ki: float = 11000.0
    kv: float = 572.0


class ServoActuator:
    """Armature with cascade servo, Coulomb stick-slip friction and Table 1 limits.

    Equation of motion of the armature (mass ``M``)::

        M x'' = F_drive - F_friction - f_P(x)
        F_drive = clamp(Kv (v_dem - v) + F_ff, +-F_peak)
        v_dem = clamp(Kp e + Ki int(e), +-v_max),  e = command - x

    Friction is Coulomb with a genuine stick phase (Karnopp's zero-velocity band): an
    armature slower than ``f_C h / M`` -- the speed friction alone removes in one
    internal step -- stays at rest as long as ``|F_drive - f_P| <= f_C`` (the static
    friction takes whatever value in ``[-f_C, f_C]`` balances it, paper section 2.2);
    when the velocity would change sign within a step the armature stops, and the
    stick test decides on the next step. The band replaces a test for an exact zero
    velocity, which a float reaches only by luck. Without the stick phase a Coulomb
    model chatters and cannot produce the friction limit cycles of paper Fig. 16a.

    Limits: the drive force is clamped to ``F_peak`` and the armature speed to
    ``v_max`` (Table 1: 625 N, 4.7 m/s), the velocity demand too. The integral term
    is frozen while the drive force saturates or the velocity demand is clamped
    (anti-windup: neither can act on the error, so integrating it only winds up an
    overshoot). Integration is semi-implicit Euler at the internal step (>= 10 kHz).

    The velocity loop uses the model's velocity; a real drive estimates it from
    the encoder (this is a simplification of the simulation).
    """

    def __init__(self, *, mass: float, gains: ServoGains, coulomb: float,
                 force_limit: float, speed_limit: float, friction: Stribeck | LuGre | None = None,
                 command_gain: float = 1.0) -> None:
        if not mass > 0.0:
            raise ConfigError(f'actuator.mass must be > 0 kg, got {mass!r}')
        if not coulomb >= 0.0:
            raise ConfigError(f'friction.coulomb must be >= 0 N, got {coulomb!r}')
        self.mass = mass
        self.gains = gains
        self.coulomb = coulomb
        self.force_limit = force_limit
        self.speed_limit = speed_limit
        self.x = 0.0
        self.v = 0.0
        self._integral = 0.0
        self.drive_force = 0.0
        self.friction = friction  # None: the Coulomb law below; else Stribeck or LuGre (rtht_rig_sim.friction)
        self.command_gain = command_gain  # the servo follows command_gain * command (a two-degree-of-freedom loop)
        self.stuck = coulomb > 0.0 or isinstance(friction, Stribeck)

    def step(self, command: float, force_feedforward: float, h: float, specimen: Specimen) -> float:
        gains = self.gains
        error = self.command_gain * command - self.x
        v_demand = gains.kp * error + gains.ki * self._integral
        clamped = abs(v_demand) > self.speed_limit
        if clamped:
            v_demand = math.copysign(self.speed_limit, v_demand)
        drive = gains.kv * (v_demand - self.v) + force_feedforward
        saturated = abs(drive) > self.force_limit
        if saturated:
            drive = math.copysign(self.force_limit, drive)
        if not (saturated or clamped):
            self._integral += error * h
        self.drive_force = drive
        net = drive - specimen.force(self.x)
        if self.friction is not None:
            return self._step_friction(net, h)
        coulomb = self.coulomb
        v = self.v
        resting = coulomb > 0.0 and abs(v) <= coulomb * h / self.mass
        if resting:
            if abs(net) <= coulomb:
                self.stuck = True
                self.v = 0.0
                return self.x  # static friction balances the net force
            acceleration = (net - math.copysign(coulomb, net)) / self.mass
        elif coulomb > 0.0:
            acceleration = (net - math.copysign(coulomb, v)) / self.mass
        else:
            acceleration = net / self.mass
        self.stuck = False
        v_new = v + acceleration * h
        if coulomb > 0.0 and not resting and (v_new > 0.0) != (v > 0.0):
            v_new = 0.0  # velocity reversal: stop; the stick test runs next step
        if abs(v_new) > self.speed_limit:
            v_new = math.copysign(self.speed_limit, v_new)
        self.v = v_new
        self.x += v_new * h
        return self.x

    def advance(self, command: float, force_feedforward: float, h: float, substeps: int, specimen: Specimen) -> float:
        """``substeps`` internal steps of ``h`` with the command held: the same numbers as :meth:`step` called
        ``substeps`` times. With the Coulomb law (the default rig's) or LuGre (the calibrated rig's) on a
        :class:`Specimen`, the loop is written out with the state in locals, the same operations in the same
        order, so equal to the last bit and about 0.6 of the cost (20 substeps a period, measured); with
        Stribeck's law it calls :meth:`step`."""
        friction = self.friction
        lugre = isinstance(friction, LuGre)
        if not (lugre or friction is None) or type(specimen) is not Specimen:
            x = self.x
            for _ in range(substeps):
                x = self.step(command, force_feedforward, h, specimen)
            return x
        gains = self.gains
        kp, ki, kv = gains.kp, gains.ki, gains.kv
        target = self.command_gain * command
        speed_limit, force_limit, mass = self.speed_limit, self.force_limit, self.mass
        copysign, exp, magnitude = math.copysign, math.exp, abs
        linear, k1, k3 = specimen.model == 'linear', specimen.stiffness, specimen.cubic_stiffness
        if isinstance(friction, LuGre):  # its constants; the Coulomb law's below
            coulomb, static, stribeck_velocity = friction.coulomb, friction.static, friction.stribeck_velocity
            sigma0, sigma1, viscous, z = friction.sigma0, friction.sigma1, friction.viscous, friction.z
            drop = static - coulomb
        else:
            coulomb = self.coulomb
            sticky, band = coulomb > 0.0, coulomb * h / mass  # the stick test of step
        x, v, integral, stuck = self.x, self.v, self._integral, self.stuck
        drive = self.drive_force
        for _ in range(substeps):
            error = target - x  # step: the servo
            v_demand = kp * error + ki * integral
            clamped = magnitude(v_demand) > speed_limit
            if clamped:
                v_demand = copysign(speed_limit, v_demand)
            drive = kv * (v_demand - v) + force_feedforward
            saturated = magnitude(drive) > force_limit
            if saturated:
                drive = copysign(force_limit, drive)
            if not (saturated or clamped):
                integral += error * h
            net = drive - (k1 * x if linear else (k3 * x * x + k1) * x)  # Specimen.force
            if lugre:  # LuGre.step: the bristles, then _step_friction: the armature
                z0 = z
                if v != 0.0:
                    rate = sigma0 * magnitude(v) / (coulomb + drop * exp(-(v / stribeck_velocity) ** 2))  # g(v)
                    steady = v / rate
                    z = steady + (z0 - steady) * exp(-rate * h)
                v_new = v + (net - (sigma0 * z + sigma1 * (z - z0) / h + viscous * v)) / mass * h
            else:  # step's Coulomb law with its stick phase
                resting = sticky and magnitude(v) <= band
                if resting:
                    if magnitude(net) <= coulomb:
                        stuck, v = True, 0.0
                        continue
                    acceleration = (net - copysign(coulomb, net)) / mass
                elif sticky:
                    acceleration = (net - copysign(coulomb, v)) / mass
                else:
                    acceleration = net / mass
                v_new = v + acceleration * h
                if sticky and not resting and (v_new > 0.0) != (v > 0.0):
                    v_new = 0.0
            stuck = False
            if magnitude(v_new) > speed_limit:
                v_new = copysign(speed_limit, v_new)
            v = v_new
            x += v_new * h
        self.x, self.v, self._integral, self.stuck = x, v, integral, stuck
        self.drive_force = drive
        if isinstance(friction, LuGre):
            friction.z = z
        return x

    def _step_friction(self, net: float, h: float) -> float:
        """The armature under the Stribeck or LuGre law (``net``: drive minus specimen force, N)."""
        friction, v = self.friction, self.v
        if isinstance(friction, LuGre):
            acceleration = (net - friction.step(v, h)) / self.mass
            self.stuck = False
            v_new = v + acceleration * h
        else:
            assert isinstance(friction, Stribeck)
            static = friction.static
            resting = static > 0.0 and abs(v) <= static * h / self.mass
            if resting:
                if abs(net) <= static:  # below break-away: static friction balances the net force
                    self.stuck = True
                    self.v = 0.0
                    return self.x
                acceleration = (net - math.copysign(static, net)) / self.mass
            else:
                acceleration = (net - friction.sliding(v)) / self.mass
            self.stuck = False
            v_new = v + acceleration * h
            if not resting and v != 0.0 and (v_new > 0.0) != (v > 0.0):
                v_new = 0.0  # velocity reversal: stop; the break-away test runs next step
        if abs(v_new) > self.speed_limit:
            v_new = math.copysign(self.speed_limit, v_new)
        self.v = v_new
        self.x += v_new * h
        return self.x
