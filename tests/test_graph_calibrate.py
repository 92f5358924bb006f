"""Integration: the calibrated rig through the node graph, and ``rtht calibrate`` on recorded sweeps."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from rtht_analysis import calibration as cal
from rtht_analysis.bag import read_test_bag
from rtht_analysis.reference import run_reference
from rtht_bringup.calibrate import merged, sweep_name
from rtht_bringup.config import load_config, shared_params
from rtht_bringup.launcher import run_test
from rtht_common.topics import FIELDS

pytestmark = pytest.mark.graph


def _record(tmp_path: Path, amplitude: float, compensated: bool, duration: float) -> tuple[Path, dict]:
    config = merged(load_config([shared_params('rig_calibrated.yaml')], []),
                    cal.sweep_config(amplitude, compensated=compensated, duration=duration))
    result = run_test(config, tmp_path / sweep_name(amplitude, compensated), progress=None)
    return result.bag, config


def test_a_fig7_sweep_of_the_calibrated_rig_through_the_graph_equals_the_reference(tmp_path: Path) -> None:
    """LuGre friction, the two-degree-of-freedom servo and the friction compensator, bit for bit."""
    bag_path, config = _record(tmp_path, 0.0005, True, 3.0)
    bag = read_test_bag(bag_path)
    reference = run_reference(config)
    assert reference.outcome == 'finished'
    for topic, columns in FIELDS.items():
        for name in columns:
            assert np.array_equal(bag.traces[topic][name], reference.traces[topic][name]), f'{topic}.{name}'
    assert np.any(bag.traces['actuator_command']['force_feedforward'] != 0.0)  # the compensator acted


def test_rtht_calibrate_on_recorded_sweeps(tmp_path: Path) -> None:
    bags = [_record(tmp_path, amplitude, True, 5.0)[0] for amplitude in (0.0005, 0.002)]
    completed = subprocess.run(['rtht', 'calibrate', *map(str, bags), '--params-out', str(tmp_path / 'rig.yaml')],
                               capture_output=True, text=True, timeout=600)
    # Two of the eight sweeps: the uncompensated targets cannot be met, so exit 3 (a target unmet).
    assert completed.returncode == 3, completed.stderr
    out = completed.stdout
    assert 'identified on the 2 mm compensated sweep: G(s) =' in out
    assert 'friction level of the lugre law fitted' in out
    assert 'compensated lag at 0.5 mm markedly higher than at 2 mm' in out
    written = load_config([tmp_path / 'rig.yaml'], [])
    assert written['rig_sim']['friction.model'] == 'lugre'
    # The level found from 5 s sweeps is the rig's 10 N within a few per cent.
    assert written['rig_sim']['friction.coulomb'] == pytest.approx(10.0, rel=0.05)
    assert written['transfer']['friction_compensation.coulomb'] == written['rig_sim']['friction.coulomb']


def test_rtht_calibrate_refuses_to_fit_a_rig_without_a_friction_law(tmp_path: Path) -> None:
    config = merged({'rig_sim': {'actuator.model': 'servo', 'specimen.model': 'cubic'}},
                    cal.sweep_config(0.002, compensated=True, duration=1.0))
    bag = run_test(config, tmp_path / 'frictionless', progress=None).bag
    completed = subprocess.run(['rtht', 'calibrate', str(bag)], capture_output=True, text=True, timeout=120)
    assert completed.returncode == 2
    assert '--friction-law' in completed.stderr and completed.stderr.count('\n') == 1
    checked = subprocess.run(['rtht', 'calibrate', str(bag), '--no-fit'], capture_output=True, text=True,
                             timeout=120)
    assert checked.returncode == 3 and 'identified G(s)' in checked.stdout
