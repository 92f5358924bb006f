"""Integration: the skeleton rig driver (``rtht_rig_driver``) in place of ``rig_sim``.

The driver keeps the contract of ``docs/rig-driver.md`` with its own code (rclpy, ``rtht_msgs``,
``std_srvs`` only); the graph around it must run as with ``rig_sim``. The independent truth is
the in-process reference loop with ``rig_sim``'s transfer-function plant set to the driver's
plant, 1 / (tau s + 1) on a spring: the same physics from other code.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rtht_analysis.bag import read_test_bag
from rtht_analysis.reference import run_reference
from rtht_bringup.launcher import run_test
from rtht_common.topics import FIELDS

pytestmark = pytest.mark.graph

DRIVER = ('rig_driver', 'rtht_rig_driver', 'rig_driver_node')
TAU, STIFFNESS = 0.002, 1000.0
SINE = {'excitation.type': 'sine', 'excitation.amplitude': 10.0, 'excitation.frequency': 5.0, 'duration': 1.0}


def _configs(**driver: Any) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Any]]]:
    """The graph's configuration with the driver, and the reference's with the equivalent rig_sim."""
    limit = driver.get('limits.displacement', 0.05)
    common = {'numerical': dict(SINE), 'passivity': {'b': 25.0}}
    graph = {**common, 'rig_driver': {'plant.time_constant': TAU, 'plant.stiffness': STIFFNESS, **driver}}
    reference = {**common, 'rig_sim': {
        'actuator.model': 'transfer_function', 'actuator.transfer_function.numerator': [1.0],
        'actuator.transfer_function.denominator': [TAU, 1.0], 'specimen.model': 'linear',
        'specimen.stiffness': STIFFNESS, 'limits.displacement': limit,
        'limits.force': 1e9, 'limits.velocity': 1e9, 'limits.acceleration': 1e9}}
    return graph, reference


def test_the_graph_runs_with_the_skeleton_driver_as_with_the_simulated_rig(tmp_path: Path) -> None:
    graph, reference_config = _configs()
    result = run_test(graph, tmp_path / 'run', progress=None, rig=DRIVER)
    assert result.summary['outcome'] == 'finished' and result.summary['steps'] == 1000, result.summary['reason']
    bag = read_test_bag(result.bag)
    reference = run_reference(reference_config)
    for topic, columns in FIELDS.items():
        assert bag.traces[topic]['step'].tolist() == list(range(1000)), topic
        for name in columns:
            assert np.allclose(bag.traces[topic][name], reference.traces[topic][name], rtol=1e-9, atol=1e-12), \
                f'{topic}.{name}'
    assert np.max(np.abs(bag.traces['physical_feedback']['x'])) > 1e-4  # it moved


def test_the_drivers_interlock_ends_the_test_for_every_node_and_it_holds_safe(tmp_path: Path) -> None:
    graph, reference_config = _configs(**{'limits.displacement': 0.0004})
    result = run_test(graph, tmp_path / 'run', progress=None, rig=DRIVER)
    reference = run_reference(reference_config)
    assert result.summary['outcome'] == reference.outcome == 'aborted', (result.summary['reason'], reference.reason)
    # the same physics crosses the same stroke at the same step, and says so in the same words
    assert result.summary['reason'] == reference.reason.replace('rig_sim: ', 'rig_driver: ')
    assert result.summary['steps'] == reference.steps
    log = (result.out / 'logs' / 'rig_driver.log').read_text()
    assert 'safe state, holding x =' in log
