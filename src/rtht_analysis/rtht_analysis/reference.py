"""Monolithic reference of the lockstep loop: the same cores, the same step, no ROS.

The step order is written once, in :mod:`rtht_common.step`; this module builds the
cores from a graph configuration and runs :class:`rtht_common.step.Loop` over them,
recording every topic's fields. The node graph calls the same phase functions on
messages, so it reproduces this sample for sample (integration test): a difference
between the two is a bug of the nodes' wiring.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtht_analysis.graph import LOOP_NODES, GraphConfig, resolve_graph
from rtht_analysis.metrics import peak_figures
from rtht_common.step import Loop, LoopFault, StepRecord
from rtht_common.topics import FIELDS
from rtht_numerical import config as numerical_config
from rtht_passivity import config as passivity_config
from rtht_rig_sim import config as rig_config
from rtht_transfer import config as transfer_config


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
    rows: dict[str, list[tuple[float, ...]]] = {topic: [] for topic in FIELDS}
    outcome, reason = 'finished', ''
    loop = Loop(numerical=numerical, transfer=transfer, rig=rig, passivity=passivity)
    step = 0
    for step in range(total):
        if gains and step in gains:
            passivity.set_gain(gains[step])
        try:
            record = loop.step()
        except LoopFault as fault:
            record = fault.record
            outcome, reason = 'aborted', str(fault)
        _record(rows, record, passivity.gain_in_force)
        if outcome != 'finished':
            break
    else:
        step = total
    traces = {}
    for topic, columns in FIELDS.items():
        table = np.array(rows[topic], dtype=float).reshape(-1, len(columns))
        traces[topic] = {name: table[:, i] for i, name in enumerate(columns)}
    return ReferenceRun(outcome=outcome, reason=reason, steps=step, total_steps=total,
                        rate=float(values['numerical']['rate']), traces=traces)


def _record(rows: dict[str, list[tuple[float, ...]]], record: StepRecord, gain: float) -> None:
    """Append what a step produced to the per-topic rows (the phases it reached)."""
    sample = record.sample
    rows['displacement_demand'].append((sample.x, sample.v))
    rows['numerical_state'].append(tuple(float(getattr(sample, name)) for name in FIELDS['numerical_state']))
    if record.command is not None:
        rows['actuator_command'].append((record.command.x, record.command.force_feedforward))
    if record.reading is not None:
        rows['physical_feedback'].append((record.reading.x, record.reading.f))
    if record.energy is not None and record.damper_rate is not None:
        energy, damper_rate = record.energy, record.damper_rate
        rows['passivity_damping'].append((damper_rate,))
        rows['energy'].append((energy.e_physical, energy.e_numerical, energy.delta_e, damper_rate,
                               sample.damper_force, gain))


def summarise(run: ReferenceRun) -> dict[str, Any]:
    """The summary figures ``rtht run`` reports, from a reference run."""
    return {'outcome': run.outcome, 'reason': run.reason, 'steps': run.steps, **peak_figures(run.traces)}
