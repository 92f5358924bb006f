"""Parameters of the ``numerical`` node and the core they build (pure, no rclpy)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rtht_common.params import ParamSpec, clock_specs, rate_spec, timing_specs
from rtht_numerical.excitation import KINDS, Excitation
from rtht_numerical.substructure import DisplacementDrive, NumericalSubstructure

PARAMETERS: tuple[ParamSpec, ...] = (
    rate_spec(),
    *timing_specs(),
    *clock_specs(),
    ParamSpec('mode', 'hybrid',
              'hybrid: numerical substructure driven by the excitation force; displacement: the demand is the '
              'excitation itself, amplitude in m (transfer-system characterisation, paper 3.3)',
              choices=('hybrid', 'displacement')),
    ParamSpec('mass', 1.0, 'Numerical substructure mass m (paper Table 2)', 'kg',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('damping', 10.0, 'Numerical substructure damper rate c (Table 2)', 'N s/m', minimum=0.0),
    ParamSpec('stiffness', 1000.0, 'Numerical substructure stiffness k (Table 2)', 'N/m',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('duration', 10.0, 'Test duration; the test runs round(duration * rate) steps', 's',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('excitation.type', 'none', 'Excitation force f on the numerical mass', choices=KINDS),
    ParamSpec('excitation.amplitude', 0.0,
              'Excitation amplitude (step level, pulse height, sine/sweep amplitude); m in displacement mode',
              'N'),
    ParamSpec('excitation.frequency', 1.0, 'Sine frequency', 'Hz', minimum=0.0),
    ParamSpec('excitation.f_start', 0.1, 'Sweep start frequency', 'Hz', minimum=0.0),
    ParamSpec('excitation.f_end', 50.0, 'Sweep end frequency', 'Hz', minimum=0.0),
    ParamSpec('excitation.sweep_duration', 50.0, 'Sweep duration (then f_end holds)', 's',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('excitation.pulse_width', 0.01, 'Impulse (rectangular pulse) width', 's',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('lockstep.timeout', 5.0,
              'Abort when a step waits longer than this for its inputs (wall time)', 's',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('start.timeout', 30.0,
              'Abort when the graph is not complete this long after start-up (wall time)', 's',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('limits.displacement', 0.1, 'Hybrid-test limit: abort when |x_N| of the numerical substructure '
              'exceeds this (twice the rig\'s stroke by default)', 'm', minimum=0.0, exclusive_minimum=True),
    ParamSpec('start.required_nodes', ['transfer', 'rig_sim', 'passivity'],
              'Nodes (names, in this namespace) that must be up before step 0 is sent'),
    ParamSpec('start.handshake', True,
              'Before step 0, also wait for every node of start.required_nodes to announce READY on test_status '
              '(each of its inputs matched a publisher); false for a graph with nodes that do not announce, '
              'such as a third-party rig driver'),
    ParamSpec('start.all_topics', True,
              'Before step 0, also require a publisher and a subscriber on every loop topic (the whole graph)'),
    ParamSpec('status_interval', 1000, 'Publish a RUNNING test_status every this many steps',
              minimum=1, integer=True),
)


def total_steps(values: Mapping[str, Any]) -> int:
    """Number of loop steps of the test."""
    return max(1, round(float(values['duration']) * float(values['rate'])))


def build_excitation(values: Mapping[str, Any]) -> Excitation:
    """The excitation generator of a resolved parameter set."""
    return Excitation(
        kind=str(values['excitation.type']),
        amplitude=float(values['excitation.amplitude']),
        frequency=float(values['excitation.frequency']),
        f_start=float(values['excitation.f_start']),
        f_end=float(values['excitation.f_end']),
        sweep_duration=float(values['excitation.sweep_duration']),
        pulse_width=float(values['excitation.pulse_width']),
    )


def build_core(values: Mapping[str, Any]) -> NumericalSubstructure | DisplacementDrive:
    """The numerical substructure core (or the displacement drive) of a resolved parameter set."""
    if values['mode'] == 'displacement':
        return DisplacementDrive(rate=float(values['rate']), excitation=build_excitation(values))
    return NumericalSubstructure(
        mass=float(values['mass']),
        damping=float(values['damping']),
        stiffness=float(values['stiffness']),
        rate=float(values['rate']),
        excitation=build_excitation(values),
        displacement_limit=float(values['limits.displacement']),
    )
