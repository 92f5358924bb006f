"""Integration: the calibrated rig through the node graph, and ``rtht calibrate`` on recorded sweeps."""

from __future__ import annotations

import re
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
    assert not (tmp_path / 'rig.yaml').exists()  # a target unmet: nothing written
    assert 'rig.yaml left as it was' in completed.stderr
    # The level found from 5 s sweeps is the rig's own within a few per cent.
    level = float(re.search(r'friction\.coulomb = ([0-9.]+)', out).group(1))  # type: ignore[union-attr]
    rig = load_config([shared_params('rig_calibrated.yaml')], [])['rig_sim']
    assert level == pytest.approx(rig['friction.coulomb'], rel=0.05)


def test_rtht_calibrate_to_targets_it_cannot_meet_says_which_by_how_much_and_writes_nothing(tmp_path: Path) -> None:
    existing = tmp_path / 'rig.yaml'
    existing.write_text('# the rig before\n')
    targets = tmp_path / 'targets.yaml'
    targets.write_text('boundary:\n  critical_stiffness: 20000.0\n')
    completed = subprocess.run(['rtht', 'calibrate', '--targets', str(targets), '--params-out', str(existing)],
                               capture_output=True, text=True, timeout=120)
    assert completed.returncode == 3, completed.stderr
    assert 'Fig. 10' in completed.stdout and re.search(r'reaches 20\.000 N/mm.*short by [0-9.]+ N/mm',
                                                       completed.stderr)
    assert existing.read_text() == '# the rig before\n'
    targets.write_text('limit_cycle:\n  min_peek: 5.0e-5\n')
    typo = subprocess.run(['rtht', 'calibrate', '--targets', str(targets), '--params-out', str(existing)],
                          capture_output=True, text=True, timeout=60)
    assert typo.returncode == 2
    assert typo.stderr == (f"rtht calibrate: {targets}:2: limit_cycle.min_peek is not a target of limit_cycle "
                           "(did you mean 'min_peak'?)\n")
    assert existing.read_text() == '# the rig before\n'


def test_rtht_calibrate_refuses_to_fit_a_rig_without_a_friction_law(tmp_path: Path) -> None:
    config = merged({'rig_sim': {'actuator.model': 'servo', 'specimen.model': 'cubic'}},
                    cal.sweep_config(0.002, compensated=True, duration=1.0))
    bag = run_test(config, tmp_path / 'frictionless', progress=None).bag
    completed = subprocess.run(['rtht', 'calibrate', str(bag)], capture_output=True, text=True, timeout=120)
    assert completed.returncode == 2
    assert '--friction-law' in completed.stderr and completed.stderr.count('\n') == 1
    checked = subprocess.run(['rtht', 'calibrate', str(bag), '--no-fit'], capture_output=True, text=True,
                             timeout=120)
    assert checked.returncode == 3 and 'G(s) identified on the 2 mm compensated sweep' in checked.stdout
