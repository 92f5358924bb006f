"""``rtht margins``: delay margin of the linearised hybrid loop against physical stiffness.

Paper section 5.1 and Fig. 10, for the actuator model of a configuration: ``servo``
(its closed-loop position response, which depends on the specimen stiffness),
``tf2`` (the identified G(s)), ``delay`` (a pure delay) or ``ideal``. The sampled
loop adds half a loop period of hold lag by default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rtht_bringup.graph import LOOP_NODES, resolve_graph
from rtht_bringup.linear import (
    Transfer,
    critical_stiffness,
    cubic_displacement_at,
    delay_margin,
    fixed_transfer,
    servo_transfer,
)


@dataclass
class MarginsTable:
    """Delay margin (s) against stiffness (N/m) and the stiffness where it turns negative."""

    model: str
    lag: float
    stiffness: np.ndarray
    margin: np.ndarray
    critical: float | None
    critical_displacement: float | None
    k1: float

    def describe(self) -> str:
        lines = [f'actuator model {self.model}, hold lag {1e3 * self.lag:g} ms',
                 f'{"k_P (N/mm)":>11} | {"delay margin (ms)":>17}']
        step = max(1, self.stiffness.size // 15)
        for k, margin in list(zip(self.stiffness, self.margin, strict=True))[::step]:
            text = 'no crossover' if math.isinf(margin) else f'{1e3 * margin:17.3f}'
            lines.append(f'{k / 1e3:11.3f} | {text:>17}')
        if self.critical is None:
            lines.append('the delay margin stays positive over the range')
        else:
            line = f'delay margin negative above k_P = {self.critical / 1e3:.3f} N/mm'
            if self.critical_displacement is not None and self.critical > self.k1:
                line += (f'; on the cubic specimen (k_P = 0.0042 x^2 + 2.13 N/mm) that is |x_P| > '
                         f'{1e3 * self.critical_displacement:.1f} mm')
            elif self.critical_displacement is not None:
                line += f'; below the cubic specimen at rest ({self.k1 / 1e3:g} N/mm): unstable at any amplitude'
            lines.append(line + ' (paper: 2.4 N/mm, 8 mm)')
        return '\n'.join(lines)


def actuator_transfer(rig: dict[str, Any]) -> Transfer:
    """Linear transfer function of the configured actuator model (Pade for a pure delay)."""
    model = rig['actuator.model']
    if model == 'servo':
        return servo_transfer(mass=rig['actuator.mass'], kp=rig['actuator.kp'], ki=rig['actuator.ki'],
                              kv=rig['actuator.kv'])
    if model == 'tf2':
        return fixed_transfer([rig['actuator.tf2.numerator']], [1.0, rig['actuator.tf2.a1'], rig['actuator.tf2.a0']])
    if model == 'delay':
        tau = float(rig['actuator.delay'])
        return fixed_transfer([-tau / 2.0, 1.0], [tau / 2.0, 1.0])
    return fixed_transfer([1.0], [1.0])


def margins_table(config: dict[str, dict[str, Any]], *, low: float, high: float, points: int,
                  lag: float | None = None) -> MarginsTable:
    """Delay margins over ``[low, high]`` N/m for the configuration's actuator and numerical substructure."""
    values = resolve_graph(config, LOOP_NODES)
    rig, numerical = values['rig_sim'], values['numerical']
    hold = 0.5 / float(numerical['rate']) if lag is None else lag
    transfer = actuator_transfer(rig)
    if rig['actuator.model'] == 'delay':
        # The pure delay is exact in the frequency domain: fold it into the lag.
        hold += float(rig['actuator.delay'])
        transfer = fixed_transfer([1.0], [1.0])
    stiffness = np.linspace(low, high, points)
    kwargs = dict(mass=float(numerical['mass']), damping=float(numerical['damping']),
                  stiffness=float(numerical['stiffness']))
    margin = np.array([delay_margin(transfer, k, lag=hold, **kwargs) for k in stiffness])
    negative = np.nonzero(margin < 0)[0]
    critical = None
    if negative.size:
        # Refine the first sign change of the grid.
        first = int(negative[0])
        critical = critical_stiffness(transfer, lag=hold, low=float(stiffness[first - 1]) if first > 0 else 1.0,
                                      high=float(stiffness[first]), **kwargs)
    displacement = None
    if critical is not None and rig['specimen.model'] == 'cubic':
        displacement = cubic_displacement_at(critical, k1=float(rig['specimen.stiffness']),
                                             k3=float(rig['specimen.cubic_stiffness']))
    return MarginsTable(model=str(rig['actuator.model']), lag=hold, stiffness=stiffness, margin=margin,
                        critical=critical, critical_displacement=displacement, k1=float(rig['specimen.stiffness']))


def plot_margins(table: MarginsTable, path: Any, *, others: list[MarginsTable] | None = None) -> None:
    """Delay margin (ms) against stiffness (N/mm), like the paper's Fig. 10."""
    from rtht_bringup.plotting import pyplot, save

    figure, axis = pyplot().subplots(figsize=(8, 4.5))
    for each in [table, *(others or [])]:
        finite = np.where(np.isinf(each.margin), np.nan, each.margin)
        label = f'{each.model} (+{1e3 * each.lag:g} ms hold)'
        if each.critical is not None:
            label += f': 0 at {each.critical / 1e3:.2f} N/mm'
        axis.plot(each.stiffness / 1e3, 1e3 * finite, label=label)
    axis.axhline(0.0, color='k', lw=0.8)
    axis.axvline(2.4, color='grey', ls='--', lw=0.8, label='paper: 2.4 N/mm')
    axis.set_xlabel('physical substructure stiffness k_P (N/mm)')
    axis.set_ylabel('delay margin (ms)')
    axis.set_title('Linearised hybrid loop (paper Fig. 10)')
    axis.legend(fontsize=8)
    save(figure, [axis], path, dpi=120)
