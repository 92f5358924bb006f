"""Parameters of the ``numerical`` node and the core they build (pure, no rclpy)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rtht_common.errors import ConfigError
from rtht_common.params import ParamSpec, clock_specs, rate_spec, record_spec, timing_specs
from rtht_numerical.excitation import KINDS, Excitation
from rtht_numerical.ground import record_of
from rtht_numerical.mdof import LinearSubstructure
from rtht_numerical.structure import StructureModel, load_model, single_dof
from rtht_numerical.substructure import DisplacementDrive, NumericalSubstructure

PARAMETERS: tuple[ParamSpec, ...] = (
    rate_spec(),
    *timing_specs(),
    record_spec(),
    *clock_specs(),
    ParamSpec('mode', 'hybrid',
              'hybrid: numerical substructure driven by the excitation force; displacement: the demand is the '
              'excitation itself, amplitude in m (transfer-system characterisation, paper 3.3)',
              choices=('hybrid', 'displacement')),
    ParamSpec('model', 'sdof',
              'sdof: one mass-spring-damper (mass, damping, stiffness below; the paper\'s Table 2); linear: the '
              'structure of model_file (M, C, K, interface DOF, physical share; see rtht_numerical.structure)',
              choices=('sdof', 'linear')),
    ParamSpec('model_file', '', 'Model file of a linear numerical substructure (.yaml, .npz or .mat) '
              'for model linear'),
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
    ParamSpec('excitation.record', '', 'Ground-motion record file for excitation.type ground_motion (PEER .AT2, '
              'MATLAB .mat, or two-column text: time in s, acceleration)'),
    ParamSpec('excitation.record_units', 'g', 'Unit of the record\'s acceleration', choices=('g', 'm/s^2')),
    ParamSpec('excitation.scale', 1.0, 'Scale factor on the ground-motion record'),
    ParamSpec('excitation.trailing_zeros', 0.0, 'Rest appended after the ground-motion record', 's', minimum=0.0),
    ParamSpec('excitation.pulse_width', 0.01, 'Impulse (rectangular pulse) width', 's',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('lockstep.timeout', 5.0,
              'Abort when a step waits longer than this for its inputs (wall time)', 's',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('start.timeout', 30.0,
              'Abort when the graph is not complete this long after start-up (wall time)', 's',
              minimum=0.0, exclusive_minimum=True),
    ParamSpec('feedback_delay', 0, 'Steps by which the numerical substructure applies the load-cell force late: '
              'f_P[j - d] over (t_j, t_j+1] (0: f_P[j], read at t_j+1; 2: the RTHS benchmark\'s Simulink order). '
              'Linear models only', 'steps', minimum=0, maximum=1000, integer=True),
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


def build_model(values: Mapping[str, Any]) -> StructureModel:
    """The structure of a resolved parameter set: the model file's, or the single DOF of mass, damping, stiffness."""
    if values['model'] == 'linear':
        if not str(values['model_file']):
            raise ConfigError('numerical.model_file: model linear needs a model file (.yaml, .npz or .mat)')
        return load_model(str(values['model_file']))
    return single_dof(mass=float(values['mass']), damping=float(values['damping']),
                      stiffness=float(values['stiffness']))


def build_core(values: Mapping[str, Any]) -> NumericalSubstructure | LinearSubstructure | DisplacementDrive:
    """The numerical substructure core (or the displacement drive) of a resolved parameter set.

    ``model sdof`` without a ground motion is today's core; a model file, or a ground motion
    (which needs the influence of the base on the mass), takes :class:`LinearSubstructure`.
    """
    ground_motion = values['excitation.type'] == 'ground_motion'
    if values['mode'] == 'displacement':
        if ground_motion:
            raise ConfigError('numerical.excitation.type ground_motion drives a structure: it needs mode hybrid')
        return DisplacementDrive(rate=float(values['rate']), excitation=build_excitation(values))
    if values['model'] == 'linear' or ground_motion:
        return LinearSubstructure(model=build_model(values), rate=float(values['rate']),
                                  excitation=build_excitation(values),
                                  ground=record_of(values) if ground_motion else None,
                                  displacement_limit=float(values['limits.displacement']),
                                  feedback_delay=int(values['feedback_delay']))
    if int(values['feedback_delay']):
        raise ConfigError('numerical.feedback_delay needs numerical.model linear (a model file) or a ground motion')
    return NumericalSubstructure(
        mass=float(values['mass']),
        damping=float(values['damping']),
        stiffness=float(values['stiffness']),
        rate=float(values['rate']),
        excitation=build_excitation(values),
        displacement_limit=float(values['limits.displacement']),
    )
