"""A linear MDOF numerical substructure under a ground motion, through the node graph.

The example of the README's "Your own structure": the three-storey frame of
``config/models/three_storey.yaml`` with its first storey's spring on the rig, shaken by the
synthetic pulse of ``config/records/pulse_0.05g.txt``. The graph's bag equals the in-process
reference loop sample for sample, every DOF included.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from loops import assert_traces_equal

from rtht_analysis.bag import read_test_bag
from rtht_analysis.reference import run_reference
from rtht_bringup.config import shared_params
from rtht_bringup.launcher import run_test

pytestmark = pytest.mark.graph


def frame_config() -> dict:
    return {
        'numerical': {'model': 'linear', 'model_file': str(shared_params('models/three_storey.yaml')),
                      'excitation.type': 'ground_motion',
                      'excitation.record': str(shared_params('records/pulse_0.05g.txt')),
                      'excitation.trailing_zeros': 1.0, 'duration': 1.5},
        'rig_sim': {'specimen.model': 'linear', 'specimen.stiffness': 1000.0, 'friction.coulomb': 1.0},
        'passivity': {'b': 25.0},
    }


@pytest.mark.parametrize('composed', [False, True], ids=['separate', 'composed'])
def test_an_mdof_test_through_the_graph_equals_the_reference_every_dof(tmp_path: Path, composed: bool) -> None:
    """Separate processes, and one process for the four loop nodes (composed: each tick's DOF frame travels to
    the publisher process before it): every loop field and every DOF equal to the reference loop."""
    config = frame_config()
    result = run_test(config, tmp_path / 'run', progress=None, composed=composed)
    assert result.summary['outcome'] == 'finished', result.summary
    reference = run_reference(config)
    bag = read_test_bag(result.bag)
    assert_traces_equal(bag, reference)
    assert bag.dofs['step'].tolist() == list(range(1500))
    assert bag.dofs['x'].shape == (1500, 3)
    assert np.max(np.abs(bag.dofs['x'][:, 2])) > np.max(np.abs(bag.dofs['x'][:, 0])) > 1e-4  # the top moves most
    np.testing.assert_array_equal(bag.dofs['x'][:, 0], bag.traces['numerical_state']['x'])  # the interface DOF


def test_rtht_analyze_of_an_mdof_bag_gives_every_dof_against_the_monolithic_structure(tmp_path: Path) -> None:
    import subprocess

    result = run_test(frame_config(), tmp_path / 'run', progress=None)
    out = subprocess.run(['rtht', 'analyze', str(result.bag), '--json'], capture_output=True, text=True, check=True)
    import json

    dofs = json.loads(out.stdout)['dofs']
    assert [row['name'] for row in dofs['per_dof']] == ['floor 1', 'floor 2', 'floor 3']
    for row in dofs['per_dof']:
        # A stable loop with a well-matched servo: the hybrid test tracks the monolithic structure closely.
        assert 0.0 < row['normalised_error_rms'] < 0.1, row
        assert row['peak_m'] == pytest.approx(row['reference_peak_m'], rel=0.1)
    assert 0.0 < dofs['interface_tracking_error_rms_m'] < 0.2 * dofs['per_dof'][0]['rms_m']
    text = subprocess.run(['rtht', 'analyze', str(result.bag)], capture_output=True, text=True, check=True).stdout
    assert 'per DOF against the monolithic structure' in text and 'floor 3' in text


@pytest.mark.parametrize(('sets', 'message'), [
    (['numerical.model=linear', 'numerical.model_file=/nonexistent/frame.yaml'], 'model file not found'),
    (['numerical.excitation.type=ground_motion', 'numerical.excitation.record=/nonexistent/el_centro.AT2'],
     'record file not found'),
    (['numerical.excitation.type=ground_motion'], 'needs a record file'),
])
def test_rtht_run_refuses_a_bad_model_or_record_before_launching(tmp_path: Path, sets: list[str], message: str) -> None:
    import subprocess

    command = ['rtht', 'run', '--out', str(tmp_path / 'run')] + [a for s in sets for a in ('--set', s)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith('rtht run:') and 'warning' not in line]
    assert len(errors) == 1 and message in errors[0], done.stderr
    assert not (tmp_path / 'run').exists()
