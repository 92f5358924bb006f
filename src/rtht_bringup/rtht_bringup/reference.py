"""Monolithic reference of the lockstep loop: the same cores, the same order, no ROS.

Order of one loop step ``j`` (exactly what the node graph does over DDS):

1. numerical publishes ``displacement_demand[j]`` and ``numerical_state[j]``
   (``x_N[j]``, ``x_N'[j]``, ``f(t_j)``, ``f_N``, ``f_D = c_D[j-1] x_N'[j]``);
2. transfer turns demand ``j`` (with feedback ``j-1``) into ``actuator_command[j]``;
3. rig_sim holds command ``j`` over ``(t_{j-1}, t_j]`` and publishes
   ``physical_feedback[j]`` (``x_P``, ``f_P`` read at ``t_j``);
4. passivity integrates the energies with feedback ``j`` and state ``j`` and
   publishes ``energy[j]`` and ``passivity_damping[j]`` (``c_D[j]``);
5. numerical steps ``j -> j+1`` with ``f_P[j]`` and ``c_D[j]`` held.

The graph must reproduce this sample for sample (integration test), so any
difference between the two is a bug of the nodes' wiring.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtht_bringup.graph import LOOP_NODES, GraphConfig, resolve_graph
from rtht_common.errors import NonFiniteError, TestAborted
from rtht_numerical import config as numerical_config
from rtht_passivity import config as passivity_config
from rtht_rig_sim import config as rig_config
from rtht_transfer import config as transfer_config

#: Columns recorded per topic, named after the message fields.
COLUMNS: dict[str, tuple[str, ...]] = {
    'displacement_demand': ('x', 'v'),
    'actuator_command': ('x', 'force_feedforward'),
    'physical_feedback': ('x', 'f'),
    'numerical_state': ('x', 'v', 'excitation', 'interface_force', 'damper_force'),
    'passivity_damping': ('damper_rate',),
    'energy': ('e_physical', 'e_numerical', 'delta_e', 'damper_rate', 'damper_force', 'gain'),
}


@dataclass
class ReferenceRun:
    """Outcome and per-topic traces (numpy arrays by field) of a reference run."""

    outcome: str
    reason: str
    steps: int
    total_steps: int
    rate: float
    traces: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)


def run_reference(config: GraphConfig, *, gains: Mapping[int, float] | None = None) -> ReferenceRun:
    """Run the loop of ``config`` without ROS.

    ``gains`` maps a step index to a new ``b`` taking effect at that step (what a
    ``ros2 param set passivity b ...`` between two steps does).
    """
    values = resolve_graph(config, LOOP_NODES)
    numerical = numerical_config.build_core(values['numerical'])
    transfer = transfer_config.build_core(values['transfer'])
    rig = rig_config.build_core(values['rig_sim'])
    passivity = passivity_config.build_core(values['passivity'])
    total = numerical_config.total_steps(values['numerical'])
    rows: dict[str, list[tuple[float, ...]]] = {topic: [] for topic in COLUMNS}
    outcome, reason = 'finished', ''
    x_feedback: float | None = None  # encoder position of the previous step
    step = 0
    for step in range(total):
        if gains and step in gains:
            passivity.set_gain(gains[step])
        sample = numerical.sample()
        rows['displacement_demand'].append((sample.x, sample.v))
        rows['numerical_state'].append((sample.x, sample.v, sample.excitation,
                                        sample.interface_force, sample.damper_force))
        try:
            command = transfer.step(step=step, x_demand=sample.x, v_demand=sample.v,
                                    x_feedback=x_feedback)
        except NonFiniteError as error:
            outcome, reason = 'aborted', f'transfer: {error}'
            break
        rows['actuator_command'].append((command.x, command.force_feedforward))
        try:
            reading = rig.step(step, command.x, command.force_feedforward)
        except TestAborted as error:
            outcome, reason = 'aborted', f'rig_sim: {error}'
            break
        rows['physical_feedback'].append((reading.x, reading.f))
        energy, rate = passivity.update(x_physical=reading.x, f_physical=reading.f,
                                        v_numerical=sample.v, f_damper=sample.damper_force)
        rows['passivity_damping'].append((rate,))
        rows['energy'].append((energy.e_physical, energy.e_numerical, energy.delta_e, rate,
                               sample.damper_force, passivity.gain_in_force))
        try:
            numerical.advance(reading.f, rate)
        except NonFiniteError as error:
            outcome, reason = 'aborted', f'numerical: {error}'
            break
        x_feedback = reading.x
    else:
        step = total
    traces = {}
    for topic, columns in COLUMNS.items():
        table = np.array(rows[topic], dtype=float).reshape(-1, len(columns))
        traces[topic] = {name: table[:, i] for i, name in enumerate(columns)}
    return ReferenceRun(outcome=outcome, reason=reason, steps=step, total_steps=total,
                        rate=float(values['numerical']['rate']), traces=traces)


def peak_figures(traces: dict[str, dict[str, np.ndarray]]) -> dict[str, float]:
    """Peak |x_P| (m) and max delta_e (J) of a run's traces (reference or bag)."""
    x_p = traces['physical_feedback']['x']
    delta_e = traces['energy']['delta_e']
    return {'peak_abs_x_physical': float(np.max(np.abs(x_p))) if x_p.size else 0.0,
            'max_delta_e': float(np.max(delta_e)) if delta_e.size else 0.0}


def summarise(run: ReferenceRun) -> dict[str, Any]:
    """The summary figures ``rtht run`` reports, from a reference run."""
    return {'outcome': run.outcome, 'reason': run.reason, 'steps': run.steps, **peak_figures(run.traces)}
