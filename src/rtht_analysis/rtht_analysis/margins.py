"""``rtht margins``: stability boundary of the loop the graph runs, against physical stiffness.

Paper section 5.1 and Fig. 10, computed from the exact sampled loop of
:mod:`rtht_analysis.linear` for the configuration's actuator model (``ideal``,
``delay``, ``tf2``, ``servo``), loop rate, internal rate and numerical substructure:
the critical stiffness where the spectral radius of the closed loop reaches one, and
the delay margin of the open loop against stiffness. ``latency`` adds a command
latency (the command reaches the actuator that much later than in lockstep).

Real time. Lockstep already models one period between demand ``j`` and the feedback that
answers it: the rig holds command ``j`` over one period. In the composed loop the clock
thread reads that feedback one period after it made the demand and uses it in the same tick
(:class:`rtht_common.step.TickedLoop`): a loop latency ``L`` (demand made -> the feedback that
answers it read, the timing block's) of one period plus the computing time is the lockstep
loop. With separate processes the numerical node publishes demand ``j`` at its deadline and
uses the newest feedback at its next deadline: a feedback that arrived within the period is
lockstep's, and each whole period of latency beyond adds one period of delay. So
:func:`realtime_latency` = ``max(0, ceil((L - m) rate) - 1)`` whole periods of extra delay,
``m`` = :data:`COMPUTE_MARGIN` for the computing time after the deadline. (With the rig on its
own clock, ``timing.hold`` clock, its periods are not aligned with the numerical node's,
which this leaves out.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rtht_analysis.graph import LOOP_NODES, resolve_graph
from rtht_analysis.linear import (
    ActuatorStep,
    SampledLoop,
    cubic_displacement_at,
    delay_step,
    ideal_step,
    servo_step,
    tf2_step,
)
from rtht_common.errors import ConfigError
from rtht_rig_sim.rig import substeps_for

#: The paper's boundary (section 5.1): 2.4 N/mm, reached at 8 mm on the cubic specimen.
PAPER_CRITICAL_STIFFNESS = 2400.0
PAPER_CRITICAL_DISPLACEMENT = 0.008


def actuator_step(rig: dict[str, Any], h: float) -> ActuatorStep:
    """The linear internal step of the configured actuator model (friction and limits left out)."""
    model = rig['actuator.model']
    if model == 'servo':
        return servo_step(mass=float(rig['actuator.mass']), kp=float(rig['actuator.kp']),
                          ki=float(rig['actuator.ki']), kv=float(rig['actuator.kv']), h=h,
                          command_gain=float(rig['actuator.command_gain']))
    if model == 'tf2':
        return tf2_step(numerator=float(rig['actuator.tf2.numerator']), a1=float(rig['actuator.tf2.a1']),
                        a0=float(rig['actuator.tf2.a0']), h=h)
    if model == 'delay':
        return delay_step(delay=float(rig['actuator.delay']), h=h)
    if model == 'ideal':
        return ideal_step()
    # A model the linear loop does not describe yet is refused, not replaced by another one's boundary.
    raise ConfigError(f'rtht margins describes the ideal, delay, tf2 and servo actuators; actuator.model {model} '
                      f'(a linear plant of its own) is not modelled here: run the test and read rtht analyze')


#: Computing time (s) after a deadline that a loop latency may include and still be one period.
COMPUTE_MARGIN = 1e-4


def realtime_latency(loop_latency: float, rate: float) -> float:
    """Extra delay (s) of a realtime loop over lockstep, from its measured loop latency (s): none up
    to one period plus :data:`COMPUTE_MARGIN` (the rig's hold, which lockstep models), then one
    period for each whole period beyond."""
    return max(0, math.ceil((loop_latency - COMPUTE_MARGIN) * rate - 1e-9) - 1) / rate


def sampled_loop(config: dict[str, dict[str, Any]], *, latency: float = 0.0) -> SampledLoop:
    """The linearised sampled loop of a graph configuration (b = 0).

    Raises :class:`ConfigError` for a configuration the linear model does not describe
    (a compensator, the displacement mode), rather than give a boundary of another loop.
    """
    values = resolve_graph(config, LOOP_NODES)
    rig, numerical, transfer = values['rig_sim'], values['numerical'], values['transfer']
    if numerical['mode'] != 'hybrid':
        raise ConfigError('numerical.mode is displacement: there is no hybrid loop to analyse')
    if transfer['compensator'] != 'none' or transfer['friction_compensation.enabled']:
        raise ConfigError('the linearised loop is derived for transfer.compensator=none without '
                          'friction compensation (the loop of the paper\'s Fig. 10); set those to analyse it')
    if not (math.isfinite(latency) and latency >= 0.0):
        raise ConfigError(f'latency must be >= 0 s, got {latency!r}')
    rate = float(numerical['rate'])
    substeps = substeps_for(rate, max(float(rig['internal_rate']), rate))
    h = 1.0 / rate / substeps
    structure, interface = None, 0
    if numerical['model'] == 'linear':  # the model file's numerical substructure, at its interface DOF
        from rtht_numerical.config import build_model
        from rtht_numerical.excitation import Excitation
        from rtht_numerical.mdof import LinearSubstructure

        model = build_model(numerical)
        structure = LinearSubstructure(model=model, rate=rate, excitation=Excitation(),
                                       closed_form=False).interface_zoh()
        interface = model.interface
    return SampledLoop(actuator=actuator_step(rig, h), mass=float(numerical['mass']),
                       damping=float(numerical['damping']), stiffness=float(numerical['stiffness']),
                       rate=rate, substeps=substeps, latency_steps=round(latency / h), structure=structure,
                       interface=interface)


@dataclass
class MarginsTable:
    """Delay margin (s) against stiffness (N/m) and the critical stiffness of one configuration."""

    model: str
    timing: str
    rate: float
    latency: float
    extra_delay: float
    stiffness: np.ndarray
    margin: np.ndarray
    critical: float | None
    critical_displacement: float | None
    specimen: str
    k1: float

    def label(self) -> str:
        """Actuator model and timing, e.g. ``servo, lockstep 1000 Hz``."""
        text = f'{self.model}, {self.timing} {self.rate:g} Hz'
        if self.timing == 'realtime':
            return text + f', loop latency {1e3 * self.latency:g} ms (+{1e3 * self.extra_delay:g} ms delay)'
        return text + (f', +{1e3 * self.extra_delay:g} ms latency' if self.extra_delay else '')

    def as_dict(self) -> dict[str, Any]:
        """The figures for programs (``rtht margins --json``), SI units."""
        return {
            'actuator_model': self.model, 'timing': self.timing, 'rate_hz': self.rate, 'latency_s': self.latency,
            'extra_delay_s': self.extra_delay,
            'critical_stiffness_N_per_m': self.critical,
            'specimen_model': self.specimen,
            'critical_displacement_m': self.critical_displacement,
            'paper_critical_stiffness_N_per_m': PAPER_CRITICAL_STIFFNESS,
            'delay_margin_s': [None if math.isinf(m) else float(m) for m in self.margin],
            'stiffness_N_per_m': [float(k) for k in self.stiffness],
        }

    def boundary_sentence(self) -> str:
        """One line: where the loop loses stability, and the cubic amplitude that reaches it."""
        if self.critical is None:
            return f'{self.label()}: stable over the whole stiffness range'
        line = f'{self.label()}: unstable above k_P = {self.critical / 1e3:.3f} N/mm'
        if self.critical_displacement is not None:
            if self.critical > self.k1:
                line += f', i.e. |x_P| > {1e3 * self.critical_displacement:.1f} mm on the cubic specimen'
            else:
                line += f'; below the cubic specimen at rest ({self.k1 / 1e3:g} N/mm): unstable at any amplitude'
        return line + ' (paper: 2.4 N/mm, 8 mm)'

    def describe(self) -> str:
        """The table ``rtht margins`` prints."""
        lines = [f'actuator model {self.label()} (exact sampled loop, b = 0)',
                 f'{"k_P (N/mm)":>11} | {"delay margin (ms)":>17}']
        step = max(1, self.stiffness.size // 15)
        for k, margin in list(zip(self.stiffness, self.margin, strict=True))[::step]:
            text = 'no crossover' if math.isinf(margin) else f'{1e3 * margin:17.3f}'
            lines.append(f'{k / 1e3:11.3f} | {text:>17}')
        lines.append(self.boundary_sentence())
        return '\n'.join(lines)


def link_latency(config: dict[str, dict[str, Any]]) -> float:
    """Extra loop delay (s) of the ``link`` node in lockstep: ``2 link.delay`` (demand and feedback).

    At b = 0 with no compensator the loop is single-input single-output and linear, so a
    delay of the demand on its way out and one of the feedback on its way back add up to
    a command latency of their sum (the transfer node's own feedback, the only undelayed
    path, is read only by the compensators).
    """
    values = resolve_graph(config, LOOP_NODES, link=True)
    link = values['link']
    if float(link['jitter']) or float(link['loss']):
        raise ConfigError('the linearised loop has a fixed delay: set link.jitter and link.loss to 0 to analyse it')
    return 2.0 * float(link['delay'])


def margins_table(config: dict[str, dict[str, Any]], *, low: float, high: float, points: int,
                  latency: float = 0.0, timing: str = 'lockstep', link: bool = False) -> MarginsTable:
    """Delay margins over ``[low, high]`` N/m and the critical stiffness of the configuration's loop.

    ``timing`` lockstep: ``latency`` is extra command delay (s); realtime: ``latency`` is the
    measured loop latency, turned into whole periods by :func:`realtime_latency`. ``link``
    (lockstep): the sites coupled by the link emulator, which adds :func:`link_latency`.
    """
    if not (math.isfinite(latency) and latency >= 0.0):
        raise ConfigError(f'latency must be >= 0 s, got {latency!r}')
    values = resolve_graph(config, LOOP_NODES)
    rig = values['rig_sim']
    rate = float(values['numerical']['rate'])
    extra = realtime_latency(latency, rate) if timing == 'realtime' else latency
    if link:
        if timing == 'realtime':
            raise ConfigError('in realtime the link delay is part of the measured loop latency: pass that as '
                              '--latency without --link')
        extra += link_latency(config)
    loop = sampled_loop(config, latency=extra)
    stiffness = np.linspace(low, high, points)
    margin = np.array([loop.delay_margin(float(k)) for k in stiffness])
    critical = loop.critical_stiffness()
    displacement = None
    if critical is not None and rig['specimen.model'] == 'cubic':
        displacement = cubic_displacement_at(critical, k1=float(rig['specimen.stiffness']),
                                             k3=float(rig['specimen.cubic_stiffness']))
    return MarginsTable(model=str(rig['actuator.model']), timing=timing, rate=loop.rate, latency=latency,
                        extra_delay=extra,
                        stiffness=stiffness, margin=margin, critical=critical,
                        critical_displacement=displacement, specimen=str(rig['specimen.model']),
                        k1=float(rig['specimen.stiffness']))


def plot_margins(table: MarginsTable, path: Any, *, others: list[MarginsTable] | None = None) -> None:
    """Delay margin (ms) against stiffness (N/mm), like the paper's Fig. 10."""
    from rtht_analysis.plotting import pyplot, save

    figure, axis = pyplot().subplots(figsize=(8, 4.5))
    for each in [table, *(others or [])]:
        finite = np.where(np.isinf(each.margin), np.nan, each.margin)
        label = each.label()
        if each.critical is not None:
            label += f': 0 at {each.critical / 1e3:.2f} N/mm'
        axis.plot(each.stiffness / 1e3, 1e3 * finite, label=label)
    axis.axhline(0.0, color='k', lw=0.8)
    axis.axvline(PAPER_CRITICAL_STIFFNESS / 1e3, color='grey', ls='--', lw=0.8, label='paper: 2.4 N/mm')
    axis.set_xlabel('physical substructure stiffness k_P (N/mm)')
    axis.set_ylabel('delay margin (ms)')
    axis.set_title('Sampled hybrid loop, b = 0 (paper Fig. 10)')
    axis.legend(fontsize=8)
    save(figure, [axis], path, dpi=120)
