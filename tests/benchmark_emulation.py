"""An independent simulation of the RTHS benchmark's Simulink loop, written from its block diagram.

The companion code's ``vRTHS_MDOF_SimRT2014a.slx`` and ``controller_model.slx``, block by block,
at its major steps ``t_k = k / 4096`` (noise left out): the numerical substructure's state space
of ``F1_input_file.m`` (``A_ns``, ``B_ns`` built here from ``M - M_E`` etc.) fed by the ground
acceleration and the Unit Delay's force; the controller's A/D, phase lead, D/A, the error, A/D, PI,
D/A (difference equations of ``scipy.signal.bilinear``); the plant's servo-valve, actuator, CSI
and specimen as one state space; the FEEDBACK FORCE block's derivative differences. Continuous
blocks are stepped by ``scipy.signal.cont2discrete``'s zero-order hold where Simulink runs ode4
(the one difference from the benchmark, and not one from our loop, which holds its inputs too).

``order 'ours'`` replaces the FEEDBACK FORCE block by the actuator force and the Unit Delay by the
force read at the end of the step (what our loop does for any rig).
"""

from __future__ import annotations

import numpy as np
from scipy import io, signal

RATE = 4096.0


class DifferenceEquation:
    def __init__(self, numerator, denominator) -> None:
        self.b, self.a = signal.bilinear(numerator, denominator, fs=RATE)
        self.inputs = [0.0] * len(self.b)
        self.outputs = [0.0] * (len(self.a) - 1)

    def step(self, value: float) -> float:
        self.inputs = [value] + self.inputs[:-1]
        output = (np.dot(self.b, self.inputs) - np.dot(self.a[1:], self.outputs)) / self.a[0]
        self.outputs = [output] + self.outputs[:-1]
        return float(output)


def emulate(case_file: str, record_file: str, *, seconds: float, order: str = 'benchmark') -> dict[str, np.ndarray]:
    """``y_n`` (samples x 3), ``x_m`` and the load cell of a nominal, noiseless run."""
    dt = 1.0 / RATE
    case = io.loadmat(case_file)
    mass, damping, stiffness = (np.asarray(case[name], dtype=float) for name in ('M', 'C', 'K'))
    m_e, k_e, zeta_e = 29.13, 1190e3, 0.0097
    c_e = 2 * zeta_e * m_e * np.sqrt(k_e / m_e)
    n = 3
    m_n, c_n, k_n = mass.copy(), damping.copy(), stiffness.copy()
    m_n[0, 0] -= m_e
    c_n[0, 0] -= c_e
    k_n[0, 0] -= k_e
    inverse = np.linalg.inv(m_n)
    a_ns = np.block([[np.zeros((n, n)), np.eye(n)], [-inverse @ k_n, -inverse @ c_n]])
    b_ns = np.block([[np.zeros((n, 2))], [np.column_stack([-(inverse @ mass) @ np.ones(n), -inverse[:, 0]])]])
    phi_n, gamma_n, *_ = signal.cont2discrete((a_ns, b_ns, np.eye(2 * n), np.zeros((2 * n, 2))), dt, method='zoh')
    gain, a1b0, a2, a3, beta1, beta2 = 1.0261, 2.1283e13, 4.2297e6, 3.3, 425.0, 9.9976e4
    # z = [x, x', F, q, q']: m_e x'' + c_e x' + k_e x = F; F' = q - a3 F - a2 x';
    # q'' + beta1 q' + beta2 q = a1b0 (gain u - x)
    a_p = np.array([[0, 1, 0, 0, 0], [-k_e / m_e, -c_e / m_e, 1 / m_e, 0, 0], [0, -a2, -a3, 1, 0], [0, 0, 0, 0, 1],
                    [-a1b0, 0, 0, -beta2, -beta1]], dtype=float)
    b_p = np.array([[0], [0], [0], [0], [a1b0 * gain]], dtype=float)
    phi_p, gamma_p, *_ = signal.cont2discrete((a_p, b_p, np.eye(5), np.zeros((5, 1))), dt, method='zoh')
    lead = DifferenceEquation([50.83163360273612, 8570.397339444286], [1.0, 8570.397339444286])
    pi = DifferenceEquation([2.0, 95.0], [1.0, 0.0])
    count = 1.0 / 2 ** 18

    def converter(value: float) -> float:
        return float(np.clip(np.round(np.clip(value, -3.8, 3.8) / count) * count, -3.8, 3.8))

    record = io.loadmat(record_file)['ElCentroAccel']
    steps = int(round(seconds * RATE))
    ground = 0.4 * np.interp(np.arange(steps) * dt, record[0], record[1])
    z_n, z_p = np.zeros(2 * n), np.zeros(5)
    y_n, x_m, force = np.zeros((steps, n)), np.zeros(steps), np.zeros(steps)
    x_previous, d1_previous, delayed = 0.0, 0.0, [0.0]
    for k in range(steps):
        y_n[k] = z_n[:n]
        x = z_p[0]
        x_m[k] = x
        if order == 'benchmark':
            d1 = (x - x_previous) / dt if k else 0.0
            d2 = (d1 - d1_previous) / dt if k else 0.0
            force[k] = m_e * d2 + c_e * d1 + k_e * x
            x_previous, d1_previous = x, d1
        else:
            force[k] = z_p[2]
        target = converter(lead.step(converter(y_n[k, 0])))
        command = converter(pi.step(converter(target - x_m[k])))
        z_p = phi_p @ z_p + gamma_p[:, 0] * command
        if order == 'benchmark':
            applied = delayed[-1]  # the Unit Delay's output over (t_k, t_k+1]: f(t_k-1)
            delayed.append(force[k])
        else:
            applied = z_p[2]  # the force at t_k+1, read at the end of the step
        z_n = phi_n @ z_n + gamma_n @ np.array([ground[k], applied])
    return {'y_n': y_n, 'x_m': x_m, 'force': force}
