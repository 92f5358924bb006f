"""Linearised stability of the loop the graph runs, exactly in discrete time (paper section 5.1).

The paper's Fig. 10 judges stability from a continuous model of the loop
``x_N -> actuator -> k_P -> N(s)``. Our graph is a sampled loop with its own timing
conventions, and a continuous model with an assumed "hold lag" gave a boundary the
simulator itself contradicts. This module therefore writes the *sampled* loop exactly,
with the same conventions as the cores (``rtht_analysis.reference`` documents the step
order):

* numerical substructure: ``z_N[j+1] = Phi z_N[j] + Gamma (f(t_j) - f_P[j])``, the
  exact zero-order hold of ``m s^2 + c s + k`` over ``T = 1/rate``
  (:mod:`rtht_common.second_order`, the same closed form the node uses);
* transfer system: compensator ``none``, command ``j`` = ``x_N[j]``;
* rig: command ``j`` held over ``(t_{j-1}, t_j]`` and integrated in ``n`` internal
  steps ``h = T/n`` with the actuator model's own internal update (ideal, delay with
  its interpolated history, tf2 by exact ZOH, servo by its semi-implicit Euler step,
  friction and limits left out); optionally the command reaches the actuator a
  ``latency`` later (whole internal steps), as in a real-time loop;
* load cell ``f_P[j] = k_P x_P[j]`` read at ``t_j`` and held by the numerical
  substructure over the next period.

With ``b = 0`` this is one linear map ``s[j+1] = A(k_P) s[j]`` of the loop state
``s[j] = (z_N[j], z_R[j-1])``; the loop is stable when the spectral radius of ``A``
is below one, and :func:`critical_stiffness` bisects for the ``k_P`` where it reaches
one. Broken at the load-cell force, the open loop ``L(z)`` gives the delay margin
(phase margin over crossover frequency, the paper's Fig. 10 quantity), which turns
negative at the same stiffness. Both are checked against time-domain runs of the
reference loop in the tests.

Holding command ``j`` from ``t_{j-1}`` is half a sample of lead, which cancels the
half-sample lag of holding ``f_P``: with a smooth actuator the lockstep loop has no
net hold lag, and for the paper's G(s) the boundary equals the continuous root locus
(2.19 N/mm).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rtht_common.second_order import transition

#: A linear actuator at the internal step: ``(A_h, B_h)`` for the stiffness ``k_P``;
#: the first state is the position ``x_P``.
ActuatorStep = Callable[[float], tuple[np.ndarray, np.ndarray]]


def ideal_step() -> ActuatorStep:
    """``ideal``: ``x_P = command`` after every internal step."""
    return lambda k_p: (np.zeros((1, 1)), np.ones(1))


def delay_step(*, delay: float, h: float) -> ActuatorStep:
    """``delay``: the history of :class:`rtht_rig_sim.actuator.DelayActuator` as states.

    State ``(x, H_0 .. H_{L-1})`` with ``L = W + 2`` commands of the internal history,
    ``W = floor(delay/h)``, newest last; one step shifts the history, appends the
    command and outputs ``x = (1 - a) H_1 + a H_0`` with the fraction ``a``.
    """
    samples = delay / h
    whole = int(math.floor(samples + 1e-9))
    fraction = max(0.0, samples - whole)
    if fraction < 1e-9:
        fraction = 0.0
    length = whole + 2
    size = 1 + length
    a = np.zeros((size, size))
    b = np.zeros(size)
    for k in range(length - 1):
        a[1 + k, 2 + k] = 1.0  # H'_k = H_{k+1}
    b[size - 1] = 1.0  # H'_{L-1} = command

    # x' = (1 - fraction) H'[L-1-W] + fraction H'[L-2-W], H' written in terms of (H, command).
    def add_output(index: int, weight: float) -> None:
        if weight == 0.0:
            return
        if index == length - 1:
            b[0] += weight
        else:
            a[0, 2 + index] += weight

    add_output(length - 1 - whole, 1.0 - fraction)
    add_output(length - 2 - whole, fraction)
    return lambda k_p: (a, b)


def tf2_step(*, numerator: float, a1: float, a0: float, h: float) -> ActuatorStep:
    """``tf2``: exact ZOH of ``G(s) = b0/(s^2 + a1 s + a0)``, as :class:`SecondOrderActuator` steps it."""
    phi = transition(mass=1.0, damping=a1, stiffness=a0, h=h)
    a = np.array([[phi.p11, phi.p12], [phi.p21, phi.p22]])
    b = numerator * np.array([(1.0 - phi.p11) / a0, -phi.p21 / a0])
    return lambda k_p: (a, b)


def servo_step(*, mass: float, kp: float, ki: float, kv: float, h: float, command_gain: float = 1.0,
               damping: float = 0.0) -> ActuatorStep:
    """``servo`` without friction or limits: the update of :class:`ServoActuator`, linear.

    State ``(x, v, I)``: ``e = g c - x`` (``g`` the command gain), ``v_d = Kp e + Ki I``, ``I' = I + e h``,
    ``v' = v + h (Kv (v_d - v) - c v - k_P x) / M``, ``x' = x + h v'``; the specimen spring
    acts on the armature, so the map depends on ``k_P``. ``damping`` ``c``: a viscous force on the
    armature (N s/m; 0 in the rig, which has none: the equivalent damping of a friction law's
    describing function, :mod:`rtht_analysis.describing`).
    """
    def step(k_p: float) -> tuple[np.ndarray, np.ndarray]:
        g = h / mass
        # v' = v + g (kv kp (c - x) + kv ki I - (kv + c) v - k_P x)
        dv = np.array([-g * (kv * kp + k_p), 1.0 - g * (kv + damping), g * kv * ki])
        dv_c = g * kv * kp
        a = np.array([[1.0 + h * dv[0], h * dv[1], h * dv[2]], dv, [-h, 0.0, 1.0]])
        b = command_gain * np.array([h * dv_c, dv_c, h])
        return a, b

    return step


def with_latency(actuator: ActuatorStep, steps: int) -> ActuatorStep:
    """The actuator fed through a delay line of ``steps`` internal samples (command latency)."""
    if steps <= 0:
        return actuator

    def step(k_p: float) -> tuple[np.ndarray, np.ndarray]:
        a_act, b_act = actuator(k_p)
        n = a_act.shape[0]
        size = n + steps
        a = np.zeros((size, size))
        b = np.zeros(size)
        # The actuator is driven by the oldest sample of the line (state n), then the line shifts.
        a[:n, :n] = a_act
        a[:n, n] = b_act
        for k in range(steps - 1):
            a[n + k, n + k + 1] = 1.0
        b[size - 1] = 1.0
        return a, b

    return step


def numerical_zoh(*, mass: float, damping: float, stiffness: float, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi, Gamma)`` of the numerical substructure over ``1/rate``: ``z[j+1] = Phi z[j] + Gamma u[j]``
    with the force ``u`` held, the exact ZOH the node steps (:mod:`rtht_common.second_order`)."""
    phi = transition(mass=mass, damping=damping, stiffness=stiffness, h=1.0 / rate)
    a = np.array([[phi.p11, phi.p12], [phi.p21, phi.p22]])
    gamma = np.array([(1.0 - phi.p11) / stiffness, -phi.p21 / stiffness])
    return a, gamma


@dataclass(frozen=True)
class SampledLoop:
    """The linearised lockstep loop of one configuration (b = 0, compensator none).

    ``substeps`` internal steps per period ``1/rate``; ``latency_steps`` internal steps
    between the command and the actuator (0 in lockstep).
    """

    actuator: ActuatorStep
    mass: float
    damping: float
    stiffness: float
    rate: float
    substeps: int
    latency_steps: int = 0
    #: A linear MDOF numerical substructure instead of ``mass, damping, stiffness``: its ``(Phi, Gamma)``
    #: (:meth:`rtht_numerical.mdof.LinearSubstructure.interface_zoh`) and the index of the interface DOF's
    #: displacement in its state.
    structure: tuple[np.ndarray, np.ndarray] | None = None
    interface: int = 0

    def _period(self, k_p: float) -> tuple[np.ndarray, np.ndarray]:
        """Rig map over one period with the command held: ``z_R[j] = M z_R[j-1] + B c[j]``.

        Only the part of the latency shorter than a period is a delay line of internal
        steps here; the whole periods are a shift register of held commands in
        :meth:`open_loop` (the same loop, since a command is held for a whole period).
        """
        a_h, b_h = with_latency(self.actuator, self.latency_steps % self.substeps)(k_p)
        m = np.eye(a_h.shape[0])
        b = np.zeros(a_h.shape[0])
        for _ in range(self.substeps):
            m = a_h @ m
            b = a_h @ b + b_h
        return m, b

    def _numerical(self) -> tuple[np.ndarray, np.ndarray]:
        if self.structure is not None:
            return self.structure
        return numerical_zoh(mass=self.mass, damping=self.damping, stiffness=self.stiffness, rate=self.rate)

    def rig_response(self, k_p: float, frequencies: np.ndarray) -> np.ndarray:
        """The rig's sampled response ``X_P / C`` at ``frequencies`` (Hz): ``e1 z (zI - M)^-1 B`` of
        :meth:`_period` (command ``j`` held over the period that ends at ``x_P[j]``)."""
        m, b = self._period(k_p)
        out = np.empty(len(frequencies), dtype=complex)
        for i, f in enumerate(frequencies):
            z = np.exp(2j * np.pi * f / self.rate)
            out[i] = z * np.linalg.solve(z * np.eye(m.shape[0]) - m, b.astype(complex))[0]
        return out

    def open_loop(self, k_p: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C)`` from the load-cell force fed to the numerical substructure to the one read.

        State ``s[j] = (z_N[j], z_R[j-1], q[j])`` with ``q[j] = (x_N[j-1], ..., x_N[j-P])`` the
        commands still in flight, ``P`` the whole periods of the latency:
        ``s[j+1] = A s[j] + B u[j]``, ``y[j] = C s[j]``, ``L(z) = C (zI - A)^-1 B``; the loop
        closes with ``u = y`` through the ``-Gamma`` of the numerical substructure (negative
        feedback).
        """
        phi, gamma = self._numerical()
        m, b_r = self._period(k_p)
        n_r = m.shape[0]
        n_n = phi.shape[0]  # 2 for the single DOF, 2n for a linear model
        out = self.interface  # x_N[j]: the interface DOF's displacement in z_N
        periods = self.latency_steps // self.substeps
        size = n_n + n_r + periods
        a = np.zeros((size, size))
        a[:n_n, :n_n] = phi
        a[n_n:n_n + n_r, n_n:n_n + n_r] = m
        if periods == 0:
            a[n_n:n_n + n_r, out] = b_r  # z_R[j] = M z_R[j-1] + B x_N[j]
        else:
            a[n_n:n_n + n_r, size - 1] = b_r  # z_R[j] = M z_R[j-1] + B x_N[j-P]
            a[n_n + n_r, out] = 1.0  # q_1[j+1] = x_N[j]
            for k in range(1, periods):
                a[n_n + n_r + k, n_n + n_r + k - 1] = 1.0  # q_k+1[j+1] = q_k[j]
        b = np.zeros(size)
        b[:n_n] = gamma
        c = k_p * a[n_n, :]  # y[j] = k_P x_P[j] = k_P (first row of the rig update)
        return a, b, c

    def closed_loop(self, k_p: float) -> np.ndarray:
        """State matrix of the closed loop at physical stiffness ``k_p`` (N/m)."""
        a, b, c = self.open_loop(k_p)
        return a - np.outer(b, c)

    def spectral_radius(self, k_p: float) -> float:
        """Largest eigenvalue modulus of :meth:`closed_loop`: < 1 stable, > 1 growing."""
        return float(np.max(np.abs(np.linalg.eigvals(self.closed_loop(k_p)))))

    def frequency_response(self, k_p: float, frequencies: np.ndarray) -> np.ndarray:
        """``L(exp(j 2 pi f T))`` at ``frequencies`` (Hz, below the Nyquist frequency)."""
        a, b, c = self.open_loop(k_p)
        z = np.exp(2j * np.pi * np.asarray(frequencies) / self.rate)
        size = a.shape[0]
        matrices = z[:, None, None] * np.eye(size)[None, :, :] - a[None, :, :]
        x = np.linalg.solve(matrices, np.broadcast_to(b.astype(complex), (z.size, size))[..., None])[..., 0]
        return x @ c

    def delay_margin(self, k_p: float, frequencies: np.ndarray | None = None) -> float:
        """Delay margin (s): phase margin over crossover frequency of ``L``, the least over crossovers.

        ``inf`` when ``|L| < 1`` up to the Nyquist frequency. The phase is unwrapped from
        the static end (``L(1) = k_P/k > 0``), so a lag beyond a full turn cannot wrap
        back into a positive margin. It turns negative where the closed loop loses
        stability through a crossover (the usual case, checked against
        :meth:`spectral_radius` in the tests).
        """
        if frequencies is None:
            frequencies = np.geomspace(0.01, 0.4999 * self.rate, 600)
        loop = self.frequency_response(k_p, frequencies)
        magnitude = np.abs(loop)
        phase = np.unwrap(np.angle(loop))
        crossings = np.nonzero(np.diff(np.sign(magnitude - 1.0)) != 0)[0]
        if crossings.size == 0:
            return math.inf
        margins = []
        for index in crossings:
            # Refine the crossover by bisection in log frequency; the phase there continues
            # the unwrapped phase of the grid point below it.
            lo, hi = math.log(frequencies[index]), math.log(frequencies[index + 1])
            above_at_lo = magnitude[index] > 1.0
            for _ in range(40):
                middle = 0.5 * (lo + hi)
                value = abs(self.frequency_response(k_p, np.array([math.exp(middle)]))[0])
                if (value > 1.0) == above_at_lo:
                    lo = middle
                else:
                    hi = middle
            f_cross = math.exp(0.5 * (lo + hi))
            at_cross = self.frequency_response(k_p, np.array([f_cross]))[0]
            crossing_phase = phase[index] + float(np.angle(at_cross / loop[index]))
            margins.append((math.pi + crossing_phase) / (2.0 * math.pi * f_cross))
        return min(margins)

    def critical_stiffness(self, *, low: float = 1.0, high: float = 1.0e6, points: int = 200,
                           tolerance: float = 1e-6) -> float | None:
        """Smallest physical stiffness (N/m) in ``[low, high]`` where the spectral radius reaches one.

        A geometric grid finds the first unstable stiffness, then bisection refines it to
        ``tolerance`` (relative). None when the loop is stable over the whole range.
        """
        grid = np.geomspace(low, high, points)
        previous = low
        for k_p in grid:
            if self.spectral_radius(float(k_p)) > 1.0:
                if k_p == grid[0]:
                    return float(k_p)
                lo, hi = previous, float(k_p)
                while hi / lo - 1.0 > tolerance:
                    middle = math.sqrt(lo * hi)
                    if self.spectral_radius(middle) > 1.0:
                        hi = middle
                    else:
                        lo = middle
                return hi
            previous = float(k_p)
        return None


def cubic_displacement_at(stiffness: float, *, k1: float, k3: float) -> float:
    """Displacement (m) where the cubic specimen's tangent stiffness 3 k3 x^2 + k1 reaches ``stiffness``."""
    return math.sqrt(max(0.0, (stiffness - k1) / (3.0 * k3)))
