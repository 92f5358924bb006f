"""The RTHS benchmark (Silva et al. 2020) through our loop: against an independent simulation of its
Simulink model, against its published table, through the graph, and from the command line."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from benchmark_emulation import emulate
from loops import assert_traces_equal

from rtht_analysis.bag import read_test_bag
from rtht_analysis.benchmark import NAMES, bag_criteria, published
from rtht_analysis.graph import LOOP_NODES, resolve_graph
from rtht_analysis.reference import run_reference
from rtht_bringup.benchmark import benchmark_config, data_path, run_benchmark, write_model
from rtht_bringup.config import shared_params
from rtht_bringup.launcher import run_test
from rtht_rig_sim.plant import BenchmarkPlantParameters

BENCHMARKS_PAGE = Path(__file__).resolve().parents[1] / 'docs' / 'benchmarks.md'


def assert_page_row(label: str, criteria: dict[str, float]) -> None:
    """docs/benchmarks.md quotes ``criteria`` in the row that starts with ``label`` (J1 to 0.1 ms, the
    rest to 0.01 points): the page shows what this test computed."""
    row = next(line for line in BENCHMARKS_PAGE.read_text().splitlines() if line.startswith(label))
    quoted = [cell.strip() for cell in row.strip('|').split('|')][2:]
    assert quoted == [f'{criteria["J1"]:.1f}'] + [f'{criteria[name]:.2f}' for name in NAMES[1:]], row


def config_of(tmp_path: Path, case: int, *, order: str = 'benchmark', noise: bool = False, duration: float = 6.0):
    plant = BenchmarkPlantParameters()
    model = write_model(tmp_path / 'model.yaml', case, plant)
    return benchmark_config(case, model, plant, order=order, noise=noise, duration=duration)


@pytest.mark.parametrize('order', ['benchmark', 'ours'])
def test_our_loop_equals_an_independent_simulation_of_the_benchmarks_simulink_model(tmp_path: Path, order) -> None:
    """Case 3, the first 6 s (El Centro starts at 5 s): every floor and the measured displacement of the
    in-process loop (the graph's own phases) equal the block-by-block emulation of the benchmark's model
    (tests/benchmark_emulation.py) to rounding, in the benchmark's step order and in ours."""
    run = run_reference(config_of(tmp_path, 3, order=order))
    assert run.outcome == 'finished', run.reason
    truth = emulate(str(data_path('Case_3.mat')), str(data_path('ElCentroAccelNoScaling.mat')), seconds=6.0,
                    order=order)
    y_n = run.dofs['x']
    scale = np.max(np.abs(truth['y_n']))
    assert scale > 1e-4  # it moves
    np.testing.assert_allclose(y_n, truth['y_n'][:y_n.shape[0]], rtol=0, atol=1e-9 * scale)
    x_m = np.concatenate([[0.0], run.traces['physical_feedback']['x'][:-1]])  # x_m(t_j) is feedback j-1
    np.testing.assert_allclose(x_m, truth['x_m'][:x_m.size], rtol=0, atol=1e-9 * scale)


@pytest.mark.benchmark
def test_case_1_lands_on_the_published_table() -> None:
    """The whole record, nominal plant, with the benchmark's sensor noise: J1-J9 within 0.5 points of the
    preprint's Table 3 (J1, a whole number of samples, exactly)."""
    result = run_benchmark(1, Path('/tmp') / 'rtht-benchmark-case1', graph=False, progress=None)
    ours, table = result.runs[0]['J'], published(1)
    assert ours['J1'] == table['J1']
    for name in NAMES[1:]:
        assert abs(ours[name] - table[name]) <= 0.5, (name, ours[name], table[name])
    assert_page_row('| 1 | ours, `--order benchmark` |', ours)


@pytest.mark.benchmark
def test_a_lead_time_beats_the_sample_controller_on_case_4() -> None:
    """The moonshot's controller (the sample controller with the target predicted 5 ms ahead) against the
    sample controller's published J2-J9 on the most sensitive case, nominal plant: every one lower."""
    result = run_benchmark(4, Path('/tmp') / 'rtht-benchmark-case4-lead', graph=False, progress=None,
                           sets=['transfer.controller.lead_time=0.005'])
    ours, table = result.runs[0]['J'], published(4)
    for name in NAMES[1:]:
        assert ours[name] < table[name], (name, ours[name], table[name])
    assert_page_row('| 4 | lead 5 ms, nominal |', ours)


@pytest.mark.graph
def test_the_benchmark_through_the_graph_equals_the_reference_loop(tmp_path: Path) -> None:
    """The benchmark's plant, controller and case 2 structure in separate processes, shaken by the short
    synthetic pulse (so that a second of test moves): the bag equals the in-process loop sample for sample."""
    config = config_of(tmp_path, 2, noise=True, duration=1.0)
    config['numerical']['excitation.record'] = str(shared_params('records/pulse_0.05g.txt'))
    config['numerical']['excitation.record_units'] = 'g'
    config['numerical']['excitation.trailing_zeros'] = 1.0
    result = run_test(config, tmp_path / 'run', progress=None)
    assert result.summary['outcome'] == 'finished', result.summary
    reference = run_reference(config)
    bag = read_test_bag(result.bag)
    assert_traces_equal(bag, reference)
    assert np.max(np.abs(bag.dofs['x'][:, 0])) > 1e-4
    analysis = subprocess.run(['rtht', 'analyze', str(result.bag), '--json'], capture_output=True, text=True,
                              check=True)
    criteria = json.loads(analysis.stdout)['benchmark']
    assert criteria == bag_criteria(reference, resolve_graph(config, LOOP_NODES))


def test_rtht_benchmark_json_of_perturbed_runs_and_rtht_analyze_of_their_bags(tmp_path: Path) -> None:
    out = tmp_path / 'bench'
    completed = subprocess.run(['rtht', 'benchmark', '--case', '2', '--perturbed', '2', '--seed', '4',
                                '--duration', '6', '--in-process', '--json', '--quiet', '--out', str(out)],
                               capture_output=True, text=True, check=True)
    result = json.loads(completed.stdout)
    assert [run['label'] for run in result['runs']] == ['perturbed 1', 'perturbed 2']
    for name in NAMES:
        values = [run['J'][name] for run in result['runs']]
        assert result[name] == pytest.approx(np.mean(values))
        assert result['std'][name] == pytest.approx(np.std(values, ddof=1))
    assert result['published'] == published(2)
    plants = [run['plant'] for run in result['runs']]
    assert plants[0]['stiffness'] != plants[1]['stiffness'] != 1190e3
    assert json.loads((out / 'perturbed_1' / 'criteria.json').read_text()) == result['runs'][0]['J']


def test_rtht_benchmark_in_real_time_composed_gives_the_reference_loops_criteria_and_its_timing(tmp_path: Path) -> None:
    """``--timing realtime --composed``: case 1 on the wall clock at 4096 Hz. The composed loop runs the
    reference loop's calls in its order whatever the clock does (a late tick is late, never skipped), so
    J1-J9 are the in-process loop's, exactly; the run's timing block is kept and printed beside them.
    (The overrun limit is lifted: this asserts the numbers, not how a loaded host kept time.)"""
    arguments = ['--case', '1', '--duration', '6', '--quiet', '--set', '*.timing.max_overrun_fraction=1.0']
    timed = subprocess.run(['rtht', 'benchmark', *arguments, '--timing', 'realtime', '--composed', '--json',
                            '--out', str(tmp_path / 'realtime')], capture_output=True, text=True)
    assert timed.returncode == 0, timed.stderr
    reference = subprocess.run(['rtht', 'benchmark', *arguments, '--in-process', '--json',
                                '--out', str(tmp_path / 'reference')], capture_output=True, text=True, check=True)
    realtime, lockstep = json.loads(timed.stdout), json.loads(reference.stdout)
    assert {name: realtime[name] for name in NAMES} == {name: lockstep[name] for name in NAMES}
    timing = realtime['runs'][0]['timing']
    assert timing['mode'] == 'realtime' and timing['rate_hz'] == 4096.0 and timing['periods'] >= 6 * 4096
    from rtht_bringup.benchmark import BenchmarkResult

    text = BenchmarkResult(case=1, order=realtime['order'], runs=realtime['runs'],
                           published=realtime['published']).describe()
    assert text.splitlines()[-1].startswith('nominal: timing: realtime at 4096 Hz'), text


@pytest.mark.parametrize(('arguments', 'message'), [
    (['--case', '5'], '--case must be 1, 2, 3 or 4'),
    (['--duration', '0'], '--duration must be in'),
    (['--perturbed', '-1'], '--perturbed must be >= 0'),
    (['--duration', '3'], 'El Centro starts at 5 s'),
    (['--gain', '-1'], '--gain (passivity b) must be >= 0'),
    (['--timing', 'realtime'], '--timing realtime runs the graph on the wall clock; --in-process has no clock'),
])
def test_rtht_benchmark_refuses_bad_options_in_one_line(tmp_path: Path, arguments, message) -> None:
    completed = subprocess.run(['rtht', 'benchmark', '--in-process', '--out', str(tmp_path / 'b'), *arguments],
                               capture_output=True, text=True)
    assert completed.returncode == 2, completed
    assert completed.stderr.strip().count('\n') == 0 and message in completed.stderr, completed.stderr
