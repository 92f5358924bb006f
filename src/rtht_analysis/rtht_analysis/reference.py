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
from rtht_common.topics import DISPLACEMENT_DEMAND, FIELDS, PHYSICAL_FEEDBACK
from rtht_link import config as link_config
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
    #: With a link: what site B saw (``displacement_demand`` through the link, its own
    #: ``physical_feedback``); ``traces`` is site A's view, as the recorder at site A keeps it.
    far_traces: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    #: A linear model's every DOF: ``x`` and ``v``, one row per numerical sample (empty for the single DOF).
    dofs: dict[str, np.ndarray] = field(default_factory=dict)


def run_reference(config: GraphConfig, *, gains: Mapping[int, float] | None = None,
                  link: bool = False) -> ReferenceRun:
    """Run the loop of ``config`` without ROS.

    ``gains`` maps a step index to a new ``b`` taking effect at that step (what a
    ``ros2 param set passivity b ...`` between two steps does). ``link``: the sites are
    coupled through the ``link`` node's lockstep relays (``config['link']``), as
    ``rtht run --link`` runs them.
    """
    values = resolve_graph(config, LOOP_NODES, link=link)
    numerical = numerical_config.build_core(values['numerical'])
    transfer = transfer_config.build_core(values['transfer'])
    rig = rig_config.build_core(values['rig_sim'])
    passivity = passivity_config.build_core(values['passivity'])
    total = numerical_config.total_steps(values['numerical'])
    rows: dict[str, list[tuple[float, ...]]] = {topic: [] for topic in FIELDS}
    far_rows: dict[str, list[tuple[float, ...]]] = {DISPLACEMENT_DEMAND: [], PHYSICAL_FEEDBACK: []}
    outcome, reason = 'finished', ''
    links = link_config.build_relays(values['link']) if link else None
    loop = Loop(numerical=numerical, transfer=transfer, rig=rig, passivity=passivity, links=links)
    dof_rows: list[tuple[tuple[float, ...], tuple[float, ...]]] = []
    step = 0
    for step in range(total):
        if gains and step in gains:
            passivity.set_gain(gains[step])
        try:
            record = loop.step()
        except LoopFault as fault:
            record = fault.record
            outcome, reason = 'aborted', str(fault)
        _record(rows, record, passivity.gain_in_force, far_rows if link else None)
        if record.sample.dof_x:
            dof_rows.append((record.sample.dof_x, record.sample.dof_v))
        if outcome != 'finished':
            break
    else:
        step = total
    traces = {}
    for topic, columns in FIELDS.items():
        table = np.array(rows[topic], dtype=float).reshape(-1, len(columns))
        traces[topic] = {name: table[:, i] for i, name in enumerate(columns)}
    far_traces = {}
    for topic, far in far_rows.items() if link else ():
        table = np.array(far, dtype=float).reshape(-1, len(FIELDS[topic]))
        far_traces[topic] = {name: table[:, i] for i, name in enumerate(FIELDS[topic])}
    dofs = {'x': np.array([x for x, _ in dof_rows]), 'v': np.array([v for _, v in dof_rows])} if dof_rows else {}
    return ReferenceRun(outcome=outcome, reason=reason, steps=step, total_steps=total,
                        rate=float(values['numerical']['rate']), traces=traces, far_traces=far_traces, dofs=dofs)


def _fields(sample: Any, topic: str) -> tuple[float, ...]:
    """The loop fields of ``topic`` in ``sample`` (zeros for None: the loop at rest)."""
    return tuple(0.0 if sample is None else float(getattr(sample, name)) for name in FIELDS[topic])


def _record(rows: dict[str, list[tuple[float, ...]]], record: StepRecord, gain: float,
            far_rows: dict[str, list[tuple[float, ...]]] | None = None) -> None:
    """Append what a step produced to the per-topic rows (the phases it reached); with a link,
    site A's view to ``rows`` and site B's to ``far_rows``."""
    sample = record.sample
    rows['displacement_demand'].append((sample.x, sample.v))
    rows['numerical_state'].append(tuple(float(getattr(sample, name)) for name in FIELDS['numerical_state']))
    if far_rows is not None and record.command is not None:
        far_rows[DISPLACEMENT_DEMAND].append(_fields(record.demand_far, DISPLACEMENT_DEMAND))
    if record.command is not None:
        rows['actuator_command'].append((record.command.x, record.command.force_feedforward))
    if record.reading is not None:
        if far_rows is not None:
            far_rows[PHYSICAL_FEEDBACK].append(_fields(record.reading, PHYSICAL_FEEDBACK))
            rows['physical_feedback'].append(_fields(record.feedback_near, PHYSICAL_FEEDBACK))
        else:
            rows['physical_feedback'].append((record.reading.x, record.reading.f))
    if record.energy is not None and record.damper_rate is not None:
        energy, damper_rate = record.energy, record.damper_rate
        rows['passivity_damping'].append((damper_rate,))
        rows['energy'].append((energy.e_physical, energy.e_numerical, energy.delta_e, damper_rate,
                               sample.damper_force, gain, energy.carried_energy))


def summarise(run: ReferenceRun) -> dict[str, Any]:
    """The summary figures ``rtht run`` reports, from a reference run."""
    return {'outcome': run.outcome, 'reason': run.reason, 'steps': run.steps,
            **peak_figures(run.traces, run.reason)}
