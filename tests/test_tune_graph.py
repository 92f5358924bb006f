"""``rtht tune`` as a user types it, its params through the node graph, and PO/PC in the graph."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from loops import assert_traces_equal

from rtht_analysis.bag import read_test_bag
from rtht_analysis.reference import run_reference
from rtht_bringup.config import load_config, shared_params
from rtht_bringup.launcher import run_test

pytestmark = pytest.mark.graph

DELAY = ['--params', str(shared_params('delay_linear_20k.yaml')), '--set', 'numerical.duration=1.0']


def _rtht(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(['rtht', *args], capture_output=True, text=True, timeout=timeout)


def test_the_tuned_params_through_the_graph_equal_the_reference(tmp_path: Path) -> None:
    """``--json`` is the JSON alone on stdout; ``--write-params`` a file ``rtht run --params`` takes, whose
    test through the five processes equals the in-process reference sample for sample."""
    params, plot = tmp_path / 'tuned.yaml', tmp_path / 'pareto.png'
    tuned = _rtht('tune', *DELAY, '--no-corners', '--json', '--write-params', str(params), '--plot', str(plot))
    assert tuned.returncode == 0, tuned.stderr
    result = json.loads(tuned.stdout)
    assert result['b'] > 0 and result['smallest_stable_b'] <= result['b']
    assert any(row['b'] == result['b'] for row in result['candidates'])
    assert 'coarse grid' in tuned.stderr and plot.stat().st_size > 0
    config = load_config([params], [])
    assert config['passivity']['b'] == result['b']
    run = run_test(config, tmp_path / 'run', progress=None)
    assert run.summary['outcome'] == 'finished'
    assert_traces_equal(read_test_bag(run.bag), run_reference(config))


def test_po_pc_through_the_graph_equals_the_reference_and_records_the_carried_energy(tmp_path: Path) -> None:
    config = load_config([shared_params('delay_linear_20k.yaml')],
                         ['numerical.duration=1.0', 'passivity.method=po_pc', 'passivity.po_pc.max_rate=3000'])
    run = run_test(config, tmp_path / 'run', progress=None)
    assert run.summary['outcome'] == 'finished'
    bag = read_test_bag(run.bag)
    reference = run_reference(config)
    assert_traces_equal(bag, reference)
    assert bag.traces['energy']['carried_energy'].max() > 0.0  # the clip acted and the bag says how much


@pytest.mark.parametrize(('args', 'message'), [
    (['--weights', 'abc', '1'], "--weights takes numbers; 'abc' is not one"),
    (['--weights', '0', '0'], 'the weights are both zero'),
    (['--weights', '-1', '1'], 'weight stability must be >= 0'),
    (['--range', '100', '10'], '--range needs 0 < LOW < HIGH'),
    (['--range', '-1', '10'], '--range needs 0 < LOW < HIGH'),
    (['--range', '1', 'inf'], '--range takes finite numbers'),
    (['--set', 'numerical.excitation.type=none'], 'the test has no excitation'),
    (['--set', 'numerical.mode=displacement'], 'numerical.mode is displacement'),
    (['--set', 'rig_sim.actuator.model=servo', '--set', 'rig_sim.actuator.kv=-1'], 'actuator.kv must be'),
    (['--corners', '/nonexistent/corners.yaml'], 'No such file or directory'),
])
def test_bad_input_is_one_line_and_exit_2(args: list[str], message: str) -> None:
    refused = _rtht('tune', *DELAY, *args, timeout=60)
    assert refused.returncode == 2, refused.stderr
    assert refused.stdout == '' and len(refused.stderr.splitlines()) == 1, refused.stderr
    assert refused.stderr.startswith('rtht tune: ') and message in refused.stderr
