"""Integration: the five installed executables as separate processes, launch-free.

Each test starts the graph with :func:`rtht_bringup.launcher.run_test` (what
``rtht run`` does) and judges it by its bag.
"""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from rtht_analysis.bag import read_test_bag
from rtht_analysis.reference import run_reference, summarise
from rtht_bringup.launcher import LaunchError, run_test
from rtht_common.topics import FIELDS

pytestmark = pytest.mark.graph

SWEEP = {'excitation.type': 'sweep', 'excitation.amplitude': 15.0, 'excitation.f_start': 5.0,
         'excitation.f_end': 15.0, 'excitation.sweep_duration': 1.5, 'duration': 1.5}


def _assert_bag_equals_reference(bag_path: Path, config: dict) -> None:
    reference = run_reference(config)
    bag = read_test_bag(bag_path)
    for topic, columns in FIELDS.items():
        recorded = bag.traces[topic]
        expected = reference.traces[topic]
        assert recorded['step'].tolist() == list(range(len(expected[columns[0]]))), topic
        for name in columns:
            assert np.array_equal(recorded[name], expected[name]), f'{topic}.{name} differs from the reference'
    summary = summarise(reference)
    assert bag.final_status() is not None
    assert summary['outcome'] == ('finished' if bag.final_status()['state'] == 2 else 'aborted')


def test_graph_reproduces_the_monolithic_reference_sample_for_sample(tmp_path: Path) -> None:
    """Servo with stick-slip friction, cubic specimen, noisy sensors, passivity on: bit-identical."""
    config = {
        'numerical': SWEEP,
        'rig_sim': {'actuator.model': 'servo', 'friction.coulomb': 3.0, 'encoder.resolution': 1e-6,
                    'load_cell.noise': 0.05, 'seed': 11},
        'passivity': {'b': 25.0, 'velocity_cutoff': 200.0},
    }
    result = run_test(config, tmp_path / 'run', progress=None)
    assert result.summary['outcome'] == 'finished'
    assert result.summary['steps'] == 1500
    assert all(result.summary['counts'][topic] == 1500 for topic in FIELDS)
    _assert_bag_equals_reference(result.bag, config)
    assert (tmp_path / 'run' / 'summary.json').exists()


def test_graph_runs_at_10_khz(tmp_path: Path) -> None:
    config = {'numerical': {'excitation.type': 'impulse', 'excitation.amplitude': 50.0, 'duration': 0.4},
              'rig_sim': {'actuator.model': 'tf2'}, 'passivity': {'b': 1.0}}
    for node in ('numerical', 'transfer', 'rig_sim', 'passivity'):
        config.setdefault(node, {})['rate'] = 10000.0
    result = run_test(config, tmp_path / 'run', progress=None)
    assert result.summary['outcome'] == 'finished' and result.summary['steps'] == 4000
    _assert_bag_equals_reference(result.bag, config)


def test_paper_section_4_unstable_without_passivity_stable_with_it(tmp_path: Path) -> None:
    base = {'numerical': {'excitation.type': 'step', 'excitation.amplitude': 10.0, 'duration': 2.0},
            'rig_sim': {'actuator.model': 'delay', 'actuator.delay': 0.003, 'specimen.model': 'linear',
                        'specimen.stiffness': 20000.0}}
    unstable = run_test({**base, 'passivity': {'b': 0.0}}, tmp_path / 'b0', progress=None)
    assert unstable.summary['outcome'] == 'aborted'
    assert unstable.summary['reason'].startswith('rig_sim: force limit 625 N exceeded at step')
    # The bag of the aborted test is closed and readable, up to the abort.
    bag = read_test_bag(unstable.bag)
    assert bag.counts['energy'] == unstable.summary['steps'] > 0
    stable = run_test({**base, 'passivity': {'b': 100.0}}, tmp_path / 'b100', progress=None)
    assert stable.summary['outcome'] == 'finished'
    assert stable.summary['peak_abs_x_physical'] < 0.03


def test_bag_metadata_is_rosbag2_and_mcap_and_namespace_work(tmp_path: Path) -> None:
    config = {'numerical': {'excitation.type': 'sine', 'excitation.amplitude': 5.0, 'duration': 0.5},
              'rig_sim': {'actuator.model': 'ideal'}}
    result = run_test(config, tmp_path / 'run', progress=None, storage='mcap', namespace='/rig1')
    info = yaml.safe_load((result.bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    topics = {entry['topic_metadata']['name']: entry['message_count'] for entry in info['topics_with_message_count']}
    assert topics['/rig1/energy'] == 500 and topics['/rig1/physical_feedback'] == 500
    assert info['message_count'] == sum(topics.values())
    assert read_test_bag(result.bag).traces['energy']['step'].size == 500


def test_b_changes_through_the_parameter_service_while_the_test_runs(tmp_path: Path) -> None:
    from rtht_common.testing import ParameterChanger

    tuner = ParameterChanger(node='passivity', name='b', value=25.0, at_step=1000)
    config = {'numerical': {'excitation.type': 'sine', 'excitation.amplitude': 10.0, 'duration': 6.0,
                            'status_interval': 100,
                            'start.required_nodes': ['transfer', 'rig_sim', 'passivity', 'recorder', 'tuner']},
              'rig_sim': {'actuator.model': 'delay', 'specimen.model': 'linear'}, 'passivity': {'b': 1.0}}
    result = run_test(config, tmp_path / 'run', progress=None)
    assert tuner.join().successful
    gain = read_test_bag(result.bag).traces['energy']['gain']
    switch = int(np.argmax(gain == 25.0))
    assert gain[0] == 1.0 and 1000 <= switch < gain.size
    assert np.all(gain[:switch] == 1.0) and np.all(gain[switch:] == 25.0)


def test_a_node_that_fails_to_start_is_named_with_its_reason(tmp_path: Path) -> None:
    with pytest.raises(LaunchError, match=r'node passivity exited with code 2[\s\S]*b must be >= 0'):
        run_test({'passivity': {'b': -1.0}, 'numerical': {'duration': 1.0}}, tmp_path / 'run', progress=None)


def test_rtht_command_line_exit_codes_and_summary(tmp_path: Path) -> None:
    rtht = ['rtht']
    env = dict(os.environ)
    bad = subprocess.run([*rtht, 'run', '--set', 'passivity.b=-1', '--out', str(tmp_path / 'bad')],
                         capture_output=True, text=True, env=env, timeout=60)
    assert bad.returncode == 2 and bad.stderr == ('rtht run: --set passivity.b=-1: passivity.b must be >= 0 '
                                                  'N s/(J m), got -1.0\n')
    # Integers as anyone types them, for double parameters: coerced before any node sees them.
    aborted = subprocess.run(
        [*rtht, 'run', '--quiet', '--set', 'rig_sim.actuator.model=delay', '--set', 'rig_sim.specimen.model=linear',
         '--set', 'rig_sim.specimen.stiffness=20000', '--set', 'passivity.b=0', '--set', '*.rate=1000',
         '--set', 'numerical.excitation.type=step', '--set', 'numerical.excitation.amplitude=10',
         '--set', 'numerical.duration=1', '--out', str(tmp_path / 'run')],
        capture_output=True, text=True, env=env, timeout=120)
    assert aborted.returncode == 3, aborted.stderr
    assert 'outcome: aborted (rig_sim: force limit' in aborted.stdout
    summary = yaml.safe_load((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['outcome'] == 'aborted' and summary['max_delta_e'] > 0.0
    # The defaults excite nothing: the run says so, and how to set an excitation.
    still = subprocess.run([*rtht, 'run', '--quiet', '--set', 'numerical.duration=0.2',
                            '--out', str(tmp_path / 'still')], capture_output=True, text=True, env=env, timeout=120)
    assert still.returncode == 0 and 'nothing will move' in still.stderr
    assert '--set numerical.excitation.type=sine' in still.stderr
    # An --out that holds a test is a configuration error (exit 2, nothing started); --overwrite replaces it.
    again = [*rtht, 'run', '--quiet', '--set', 'numerical.duration=0.2', '--out', str(tmp_path / 'still')]
    refused = subprocess.run(again, capture_output=True, text=True, env=env, timeout=120)
    assert refused.returncode == 2
    assert refused.stderr.splitlines()[-1] == (f'rtht run: {tmp_path / "still"} holds a test already '
                                               f'({tmp_path / "still" / "bag"}): choose another --out, or add '
                                               '--overwrite to replace it')
    replaced = subprocess.run([*again, '--overwrite'], capture_output=True, text=True, env=env, timeout=120)
    assert replaced.returncode == 0 and f'replacing the test in {tmp_path / "still"}' in replaced.stderr
    # rtht analyze of the run folder finds its bag.
    analysed = subprocess.run([*rtht, 'analyze', str(tmp_path / 'run')], capture_output=True, text=True, env=env,
                              timeout=120)
    assert analysed.returncode == 0 and 'aborted' in analysed.stdout, analysed.stderr


def test_the_readme_first_own_test_runs_and_analyses_from_its_run_folder(tmp_path: Path) -> None:
    root = Path(__file__).resolve().parents[1]
    out = tmp_path / 'first'
    run = subprocess.run(['rtht', 'run', '--quiet', '--params', str(root / 'examples' / 'first_test.yaml'),
                          '--set', 'numerical.duration=2.0', '--out', str(out)], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0 and 'outcome: finished' in run.stdout, run.stderr
    analysed = subprocess.run(['rtht', 'analyze', str(out), '--plots', str(out / 'plots')], capture_output=True,
                              text=True, timeout=300)
    assert analysed.returncode == 0, analysed.stderr
    assert "stability of this run's loop (b = 0): servo, lockstep 1000 Hz: unstable above k_P" in analysed.stdout


def _start(command: list[str], *, background: bool = False) -> subprocess.Popen[str]:
    """A command in a process group of its own (a terminal's Ctrl-C reaches the group), stdout and stderr piped.

    ``background``: SIGINT ignored from the start, as a shell script's ``cmd &`` (no job control) starts it.
    """
    import signal

    def ignore_sigint() -> None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)

    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=ignore_sigint if background else None)


def _read_until(stream: object, pattern: str, timeout: float) -> str:
    """Lines of ``stream`` until one matches ``pattern`` (or ``timeout`` s pass); what was read."""
    import time

    deadline, text = time.monotonic() + timeout, ''
    while not re.search(pattern, text) and time.monotonic() < deadline:
        line = stream.readline()  # type: ignore[attr-defined]
        if not line:
            break
        text += line
    return text


def test_the_demo_prints_each_runs_outcome_as_it_ends_and_says_what_it_replaces(tmp_path: Path) -> None:
    """As each run ends its outcome is printed; a second demo replaces the first only once all its runs
    have ended, and one interrupted by Ctrl-C leaves the previous demo whole and says so."""
    import signal

    command = ['rtht', 'demo', '--gains', '0', '25', '--set', 'numerical.duration=0.3', '--out', str(tmp_path)]
    first = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    lines = first.stdout.splitlines()
    ends = [index for index, line in enumerate(lines) if line.startswith(('b = 0 N s/(J m): ', 'b = 25 N s/(J m): '))]
    table = next(index for index, line in enumerate(lines) if line.lstrip().startswith('b (N s/(J m))'))
    assert len(ends) == 2 and ends[0] < lines.index(f'running b = 25 N s/(J m) -> {tmp_path}.new/b_25') < ends[1]
    assert ends[1] < table and 'finished after 300 steps' in lines[ends[1]]
    assert f'bags and summaries under {tmp_path}/, figure {tmp_path}/stability.png' in lines
    summary = json_of(tmp_path / 'b_0' / 'summary.json')
    assert summary['bag'] == str(tmp_path / 'b_0' / 'bag') and read_test_bag(tmp_path / 'b_0' / 'bag').counts
    second = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert f'replacing the previous demo in {tmp_path} (b_0, b_25, stability.png)' in second.stdout
    whole = {path: path.read_bytes() for path in (tmp_path / 'b_0' / 'summary.json', tmp_path / 'stability.png')}
    third = _start(['rtht', 'demo', '--gains', '0', '25', '--set', 'numerical.duration=60', '--set',
                    'numerical.status_interval=100', '--out', str(tmp_path)])
    assert re.search(r'step [1-9]', _read_until(third.stderr, r'step [1-9]', 120))  # its first run is running
    os.killpg(third.pid, signal.SIGINT)
    stdout, _ = third.communicate(timeout=120)
    assert third.returncode == 1
    assert f'demo interrupted: {tmp_path} still holds the previous demo, whole' in stdout
    assert {path: path.read_bytes() for path in whole} == whole
    assert sorted(path.name for path in tmp_path.iterdir()) == ['b_0', 'b_25', 'stability.png']


def json_of(path: Path) -> dict:
    import json

    return json.loads(path.read_text())


def test_a_users_session_tunes_a_running_test_with_rtht_param_then_interrupts_it(tmp_path: Path) -> None:
    """The README's first own test, as typed: ``rtht param`` on the running test (a set taken, refused,
    misspelled: exit 0, 1, 2), then Ctrl-C: the nodes stop, the recorder closes the bag, and
    ``summary.json`` and ``rtht analyze`` tell the interrupted run one way. Started as a script's background
    job (SIGINT ignored from the start: a CI-like harness did so, and the launcher then took its nodes' clean
    exit for a fault, while they stopped on the SIGINT all the same)."""
    import signal

    process = _start(['rtht', 'run', '--set', 'numerical.duration=120.0', '--set', 'numerical.excitation.type=sine',
                      '--set', 'numerical.excitation.amplitude=5.0', '--set', 'numerical.status_interval=100',
                      '--out', str(tmp_path / 'run')], background=True)
    assert re.search(r'step [1-9]', _read_until(process.stderr, r'step [1-9]', 120))  # the test is running

    def param(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(['rtht', 'param', *args], capture_output=True, text=True, timeout=60)

    taken = param('set', '/passivity', 'b', '25')  # an integer for a double: taken as 25.0
    assert (taken.returncode, taken.stdout) == (0, 'Set parameter successful\n'), taken.stderr
    assert param('get', 'passivity', 'b').stdout == 'Double value is: 25.0\n'
    refused = param('set', '/passivity', 'b', '-1e3')
    assert refused.returncode == 1
    assert refused.stdout == 'Setting parameter failed: b must be >= 0 N s/(J m), got -1000.0\n'
    node = param('set', '/pasivity', 'b', '1.0')
    assert node.returncode == 2 and "no node /pasivity in the graph (did you mean '/passivity'?)" in node.stderr
    name = param('set', '/passivity', 'bb', '1.0')
    assert name.returncode == 2 and "/passivity has no parameter 'bb' (did you mean 'b'?)" in name.stderr
    described = param('describe', '/passivity', 'b')
    assert described.returncode == 0 and described.stdout.startswith('Parameter name: b\n  Type: double\n')
    listed = param('list', '/passivity')
    assert listed.returncode == 0 and '\n  b\n' in listed.stdout
    os.killpg(process.pid, signal.SIGINT)  # like Ctrl-C in a terminal: the whole process group
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 1
    assert 'interrupted; the bag recorded so far is' in stderr
    bag = read_test_bag(tmp_path / 'run' / 'bag')
    gains = bag.traces['energy']['gain']
    assert gains[0] == 1.0 and gains[-1] == 25.0 and set(np.unique(gains)) == {1.0, 25.0}  # never -1000
    summary = json_of(tmp_path / 'run' / 'summary.json')
    analysed = subprocess.run(['rtht', 'analyze', '--json', str(tmp_path / 'run')], capture_output=True, text=True,
                              timeout=300)
    assert analysed.returncode == 0, analysed.stderr
    result = yaml.safe_load(analysed.stdout)
    assert summary['outcome'] == result['outcome'] == 'interrupted'
    assert summary['bag_complete'] is result['bag_complete'] is False
    assert summary['steps'] == result['recorded_steps'] == bag.counts['energy'] and 0 < summary['steps'] < 120000
    assert summary['total_steps'] == result['total_steps'] == 120000
    assert result['stable'] is True and result['stable_over'] == f"the {summary['steps']} steps recorded of 120000"
    text = subprocess.run(['rtht', 'analyze', str(tmp_path / 'run')], capture_output=True, text=True, timeout=300)
    assert f"{summary['steps']} of 120000 steps" in text.stdout and 'stable: yes (over the' in text.stdout
