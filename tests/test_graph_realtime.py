"""Integration: the graph against the wall clock (realtime) and in one process (composed).

Behaviour only: a realtime test keeps the wall clock and reports its timing, a stalled rig
is detected, timing modes must agree, degraded timing aborts, and the composed graph equals
the separate processes sample for sample in lockstep. How *well* the timing holds is
measured in ``bench/realtime.py``, never asserted here.
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest
from loops import REALTIME_RATE, tolerant_loop

from rtht_analysis.bag import read_test_bag
from rtht_bringup.config import write_params_file
from rtht_bringup.launcher import run_test
from rtht_common.topics import FIELDS

pytestmark = pytest.mark.graph



def _config(duration: float, *, realtime: bool = False) -> dict[str, dict[str, object]]:
    """The tolerant loop (``loops.py``: stable for any delay, slow; 200 Hz in lenient realtime)."""
    config = tolerant_loop(realtime=realtime, duration=duration)
    config['passivity']['b'] = 25.0
    return config


TIMING_KEYS = ('mode', 'rate_hz', 'overruns', 'overrun_fraction', 'late_samples', 'period_jitter_p99_ms',
               'loop_latency_p50_ms', 'loop_latency_p99_ms', 'test_wall_time_s', 'steps_per_second')


def test_a_realtime_test_keeps_the_wall_clock_and_reports_its_timing(tmp_path: Path) -> None:
    result = run_test(_config(3.0, realtime=True), tmp_path / 'run', progress=None)
    summary = result.summary
    assert summary['outcome'] == 'finished', summary['reason']
    timing = summary['timing']
    assert all(key in timing for key in TIMING_KEYS)
    assert timing['mode'] == 'realtime' and timing['rate_hz'] == REALTIME_RATE
    # 3 s of periods on the wall clock: the schedule catches up after late ticks, so 3 s take ~3 s.
    periods = round(3.0 * REALTIME_RATE)
    assert timing['nodes']['numerical']['periods'] == periods
    assert 2.9 < timing['test_wall_time_s'] < 3.6
    assert timing['loop_latency_p50_ms'] > 0.0 and timing['loop_latency_p99_ms'] >= timing['loop_latency_p50_ms']
    assert set(timing['nodes']) == {'numerical', 'transfer', 'rig_sim', 'passivity'}
    # The start handshake: every node announced READY (its inputs matched) before the test started.
    bag = read_test_bag(result.bag)
    ready = {status['node']: status['stamp'] for status in bag.statuses if status['state'] == 4}
    assert set(ready) == {'/transfer', '/rig_sim', '/passivity', '/recorder'}
    started = next(status['stamp'] for status in bag.statuses if status['state'] == 1)
    assert max(ready.values()) < started
    # The rig ran on its own clock, about one period per numerical period; the loop moved.
    assert abs(bag.counts['physical_feedback'] - periods) < 0.1 * periods
    assert np.max(np.abs(bag.traces['physical_feedback']['x'])) > 1e-3
    # The observer integrated with the damping the numerical substructure applied (echoed).
    state = bag.traces['numerical_state']
    assert np.allclose(state['damper_force'], state['damper_rate'] * state['v'])


def test_lockstep_reports_its_timing_block_too(tmp_path: Path) -> None:
    result = run_test(_config(1.0), tmp_path / 'run', progress=None)
    timing = result.summary['timing']
    assert all(key in timing for key in TIMING_KEYS)
    assert timing['mode'] == 'lockstep' and timing['overruns'] == 0 and timing['late_samples'] == 0
    assert timing['steps_per_second'] > 0 and timing['test_wall_time_s'] > 0
    # Every node reports once at the end and then stays quiet: the recorder closes a complete bag
    # because the graph went quiet, not because its complete_timeout ran out.
    assert 'bag closed' in result.logs['recorder'].read_text()
    assert 'closing an incomplete bag' not in result.logs['recorder'].read_text()


def test_a_stalled_rig_in_realtime_is_detected_and_reported(tmp_path: Path) -> None:
    """SIGSTOP the rig mid-test: the numerical node sees no feedback for timing.max_input_age and aborts."""
    stopped: list[int] = []

    def freeze_the_rig() -> None:
        def freeze() -> None:
            pids = subprocess.run(['pgrep', '-f', f'rig_sim_node.*{tmp_path}'], capture_output=True, text=True)
            for pid in map(int, pids.stdout.split()):
                os.kill(pid, signal.SIGSTOP)
                stopped.append(pid)

        def thaw() -> None:
            for pid in stopped:
                os.kill(pid, signal.SIGCONT)

        threading.Timer(0.5, freeze).start()
        threading.Timer(3.0, thaw).start()  # the abort comes within max_input_age; then let it stop cleanly

    config = _config(20.0, realtime=True)
    config['numerical']['timing.max_input_age'] = 0.3
    result = run_test(config, tmp_path / 'run', progress=None, on_running=freeze_the_rig)
    assert stopped, 'the rig process was not found'
    summary = result.summary
    assert summary['outcome'] == 'aborted'
    assert 'numerical: stalled at step' in summary['reason'] and 'no physical_feedback (from rig_sim)' in \
        summary['reason']


def test_nodes_with_different_timing_modes_abort_at_start(tmp_path: Path) -> None:
    config = _config(2.0)
    config['numerical']['timing.mode'] = 'realtime'
    result = run_test(config, tmp_path / 'run', progress=None)
    assert result.summary['outcome'] == 'aborted'
    assert 'timing mode mismatch: numerical runs timing.mode=realtime' in result.summary['reason']


def test_degraded_timing_ends_the_test_aborted(tmp_path: Path) -> None:
    """Freeze the numerical node for 0.3 s after the first second: the periods it then runs late
    (0.3 s of them, 17 % of those at 1.8 s) are overruns, more than timing.max_overrun_fraction
    (5 %) of the periods, and the test ends ABORTED with the reason."""
    def pause_the_clock() -> None:
        def pause() -> None:
            pids = subprocess.run(['pgrep', '-f', f'numerical_node.*{tmp_path}'], capture_output=True, text=True)
            for pid in map(int, pids.stdout.split()):
                os.kill(pid, signal.SIGSTOP)
                threading.Timer(0.3, os.kill, (pid, signal.SIGCONT)).start()
        threading.Timer(1.5, pause).start()

    config = _config(10.0, realtime=True)
    for node in config.values():
        del node['timing.max_overrun_fraction']  # the default, 5 %, judges this test
    result = run_test(config, tmp_path / 'run', progress=None, on_running=pause_the_clock)
    assert result.summary['outcome'] == 'aborted'
    assert 'numerical: timing degraded:' in result.summary['reason']
    assert 'timing.max_overrun_fraction 5 %' in result.summary['reason']


def test_composed_equals_separate_processes_sample_for_sample_in_lockstep(tmp_path: Path) -> None:
    config = _config(1.5)
    config['rig_sim'].update({'actuator.model': 'servo', 'friction.coulomb': 10.0, 'specimen.model': 'cubic'})
    separate = read_test_bag(run_test(config, tmp_path / 'separate', progress=None).bag)
    composed_run = run_test(config, tmp_path / 'composed', progress=None, composed=True)
    assert composed_run.summary['outcome'] == 'finished'
    composed = read_test_bag(composed_run.bag)
    for topic, columns in FIELDS.items():
        for column in ('step', *columns):
            assert np.array_equal(separate.traces[topic][column], composed.traces[topic][column]), (topic, column)


def test_rtht_run_timing_and_composed_options(tmp_path: Path) -> None:
    params = tmp_path / 'tolerant.yaml'
    loop = tolerant_loop(realtime=True)
    for node in loop.values():
        del node['timing.mode']  # that is what --timing sets
    write_params_file(params, loop)
    completed = subprocess.run(
        ['rtht', 'run', '--quiet', '--timing', 'realtime', '--composed', '--params', str(params),
         '--set', 'numerical.duration=1', '--out', str(tmp_path / 'run')],
        capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, completed.stdout + completed.stderr
    assert 'timing: realtime at 200 Hz' in completed.stdout
    analysed = subprocess.run(['rtht', 'analyze', str(tmp_path / 'run' / 'bag'), '--plots', str(tmp_path / 'plots')],
                              capture_output=True, text=True, timeout=120)
    assert analysed.returncode == 0, analysed.stderr
    assert 'timing: realtime' in analysed.stdout
    assert "stability of this run's loop (b = 0): " in analysed.stdout and 'loop latency' in analysed.stdout
    assert (tmp_path / 'plots' / 'timing.png').stat().st_size > 0
