"""Integration: a node killed mid-test (``kill -9``) ends the test aborted, named, with what was recorded.

Each loop node in turn, lockstep and realtime: ``rtht run`` sees the process die within its
poll period, tells every other node (ABORTED on ``test_status``, so they stop and the
recorder closes the bag with the reason), exits 1, and leaves ``summary.json`` saying
``aborted`` with a reason naming the node and the signal, and a readable bag up to the fault.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from loops import LENIENT, REALTIME_RATE, tolerant_loop
from recording import committed

from rtht_analysis.bag import read_test_bag
from rtht_bringup.launcher import LaunchError, run_test

pytestmark = pytest.mark.graph

SINE = {'excitation.type': 'sine', 'excitation.amplitude': 10.0, 'excitation.frequency': 5.0, 'duration': 30.0}


def _pid_of(executable: str, params: Path) -> int | None:
    """The pid of the process running ``executable`` with this run's params file."""
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            command = (entry / 'cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        if any(part.endswith(executable.encode()) for part in command) and str(params).encode() in command:
            return int(entry.name)
    return None


def _killer(out: Path, executable: str, killed: list[float], *, settle: float = 0.0) -> Callable[[], None]:
    """An ``on_running`` callback: ``settle`` s into the test, and once its bag has committed some energy, ``kill
    -9`` of the process that runs ``executable`` with this run's params file (its time into ``killed``)."""
    params = (out / 'params.yaml').resolve()

    def kill_soon() -> None:
        time.sleep(settle)
        # The recorder can match a publisher seconds late on a loaded host (its first samples then come
        # late); the bag up to the fault must hold something of the loop before the kill.
        deadline = time.monotonic() + 60.0
        while committed(out / 'bag', 'energy') == 0 and time.monotonic() < deadline:
            time.sleep(0.1)
        pid = _pid_of(executable, params)
        assert pid is not None
        os.kill(pid, signal.SIGKILL)
        killed.append(time.monotonic())

    return lambda: threading.Thread(target=kill_soon, daemon=True).start()


def _assert_aborted_with_a_gapless_prefix(path: Path) -> None:
    bag = read_test_bag(path)
    assert bag.final_status() is not None and bag.final_status()['state'] == 3
    energy = bag.traces['energy']['step']
    assert energy.size > 0 and energy.tolist() == list(range(energy.size))  # a gapless prefix of the test


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
@pytest.mark.parametrize(('victim', 'executable'), [('rig_sim', 'rig_sim_node'), ('transfer', 'transfer_node'),
                                                    ('passivity', 'passivity_node'),
                                                    ('numerical', 'numerical_node')])
def test_kill_9_of_a_node_ends_the_test_aborted_with_a_summary_and_a_readable_bag(
        tmp_path: Path, victim: str, executable: str, mode: str) -> None:
    # The tolerant loop (loops.py): on 2 loaded cores no scheduling hiccup can make it diverge or trip
    # the rig interlock, so only the kill may end the test.
    config = tolerant_loop(realtime=mode == 'realtime', duration=30.0)
    if mode == 'realtime':
        for node in ('transfer', 'rig_sim', 'passivity'):  # a run of late samples is not the fault here
            config[node]['bad_input.max_consecutive'] = 1_000_000
    out = tmp_path / 'run'
    killed: list[float] = []
    with pytest.raises(LaunchError, match=rf'node {victim} was killed by SIGKILL before the test ended'):
        try:
            run_test(config, out, progress=None, on_running=_killer(out, executable, killed, settle=1.5))
        finally:
            if not killed and (out / 'summary.json').exists():  # it ended before the kill: say why
                print('ended before the kill:', json.loads((out / 'summary.json').read_text())['reason'])
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['outcome'] == 'aborted'
    assert f'node {victim} was killed by SIGKILL' in summary['reason']
    assert 'bag_error' not in summary, summary['bag_error']
    assert 0 < summary['steps'] < 30000
    bag = read_test_bag(out / 'bag')
    assert bag.final_status() is not None and bag.final_status()['state'] == 3
    assert bag.traces['energy']['delta_e'].size == summary['steps']
    # the killed process's part of the bag is taken up to its last commit, and the summary names it; the
    # others are whole
    assert list(summary['short_parts']) == [victim] and summary['short_parts'][victim]['recovered'] is True
    assert not summary['bag_complete']
    assert set(summary['parts']) == {'numerical', 'transfer', 'rig_sim', 'passivity', 'recorder'}


@pytest.mark.parametrize(('victim', 'executable', 'link', 'short'), [
    ('graph', 'composed_node', False, set()),  # the loop's part is its publisher process's: written to the end
    ('site_a', 'site_a_node', True, {'numerical', 'passivity'}),
    ('site_b', 'site_b_node', True, {'transfer', 'rig_sim'}),
    ('link', 'link_node', True, {'link'})])
def test_kill_9_of_a_composed_or_a_site_process_ends_the_test_aborted_with_a_readable_bag(
        tmp_path: Path, victim: str, executable: str, link: bool, short: set[str]) -> None:
    """The composed loop's process, either site's process and the link, each killed mid-test in real time: the test
    ends aborted naming it, the parts its threads wrote are taken up to their last commit and named short, the
    others are whole, and the bag reads back with the abort and a gapless prefix of the loop."""
    config = tolerant_loop(realtime=True, duration=30.0)
    if link:
        config['link'] = {**LENIENT, 'rate': REALTIME_RATE, 'delay': 0.001}
    out = tmp_path / 'run'
    killed: list[float] = []
    with pytest.raises(LaunchError, match=rf'node {victim} was killed by SIGKILL before the test ended'):
        run_test(config, out, progress=None, composed=True, link=link, on_running=_killer(out, executable, killed))
    assert killed, 'the test ended before the kill'
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['outcome'] == 'aborted' and f'node {victim} was killed by SIGKILL' in summary['reason']
    assert 'bag_error' not in summary, summary['bag_error']
    assert 0 < summary['steps'] < 6000  # 30 s at 200 Hz
    assert set(summary['short_parts']) == short, summary['short_parts']
    assert all(part['recovered'] for part in summary['short_parts'].values()), summary['short_parts']
    _assert_aborted_with_a_gapless_prefix(out / 'bag')


def test_kill_9_of_the_composed_loops_publisher_process_ends_the_test_saying_so(tmp_path: Path) -> None:
    """The composed loop's publisher process writes the loop's part of the bag, publishes the loop topics and,
    while the clock runs, the numerical node's status and timing. Killed, it is no node of the launcher's: the
    composed process finds its pipe broken, ends the test ABORTED from its own publishers (nothing else would
    tell the graph), and the loop's part is taken up to its last commit, named short."""
    config = tolerant_loop(realtime=True, duration=30.0)
    out = tmp_path / 'run'
    killed: list[float] = []
    with pytest.raises(LaunchError, match='incomplete'):
        run_test(config, out, progress=None, composed=True,
                 on_running=_killer(out, 'rtht_bringup.loop_publisher', killed))
    assert killed, 'the test ended before the kill'
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['outcome'] == 'aborted'
    assert "the composed loop's publisher process is gone" in summary['reason'], summary['reason']
    assert 0 < summary['steps'] < 6000  # 30 s at 200 Hz
    assert not summary['bag_complete']
    (short, part), = summary['short_parts'].items()
    assert part['recovered'] is True, summary['short_parts']
    _assert_aborted_with_a_gapless_prefix(out / 'bag')


def test_kill_9_of_the_recorder_leaves_what_it_committed_readable(tmp_path: Path) -> None:
    """The recorder commits every flush_interval (1 s): killed at ~2.5 s, the bag reads back up to ~1.5 s."""
    config = {'numerical': dict(SINE), 'rig_sim': {'actuator.model': 'delay', 'specimen.model': 'linear'}}
    out = tmp_path / 'run'
    params = (out / 'params.yaml').resolve()

    def kill_soon() -> None:
        time.sleep(2.5)
        pid = _pid_of('recorder_node', params)
        assert pid is not None
        os.kill(pid, signal.SIGKILL)

    with pytest.raises(LaunchError, match=r'node recorder was killed by SIGKILL before the test ended'):
        run_test(config, out, progress=None,
                 on_running=lambda: threading.Thread(target=kill_soon, daemon=True).start())
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['outcome'] == 'aborted' and 'node recorder was killed by SIGKILL' in summary['reason']
    bag = read_test_bag(out / 'bag')
    energy = bag.traces['energy']['step']
    assert energy.size > 100 and energy.tolist() == list(range(energy.size))  # a gapless prefix of the test


def test_kill_9_of_rtht_run_stops_its_nodes_and_the_bag_reads_back(tmp_path: Path) -> None:
    """The launcher itself killed (a harness's timeout does this): no node outlives it to publish into
    the next test; each gets SIGINT (parent-death signal), so the recorder closes its bag."""
    import re
    import subprocess

    out = tmp_path / 'run'
    params = (out / 'params.yaml').resolve()
    process = subprocess.Popen(
        ['rtht', 'run', '--set', 'numerical.duration=60.0', '--set', 'numerical.excitation.type=sine',
         '--set', 'numerical.excitation.amplitude=5.0', '--set', 'numerical.status_interval=100',
         '--out', str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    executables = ('numerical_node', 'transfer_node', 'rig_sim_node', 'passivity_node', 'recorder_node')
    try:
        deadline = time.monotonic() + 60.0
        progress = ''
        while not re.search(r'step [1-9]', progress) and time.monotonic() < deadline:  # the test is running
            line = process.stderr.readline() if process.stderr else ''
            if not line and process.poll() is not None:
                break
            progress += line
        assert all(_pid_of(name, params) is not None for name in executables), progress
        os.kill(process.pid, signal.SIGKILL)
        process.wait(timeout=10)
    finally:
        if process.poll() is None:  # failed before the kill: no 60 s test may outlive this one
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=10)
    deadline = time.monotonic() + 30.0
    while any(_pid_of(name, params) is not None for name in executables) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = [name for name in executables if _pid_of(name, params) is not None]
    assert not left, f'orphans of the killed rtht run: {left}'
    bag = read_test_bag(out / 'bag')
    assert 0 < bag.counts['energy'] < 60000


#: What a test that met another graph in its namespace may say: rtht run's check (two nodes of one name),
#: or one of the nodes' own interlocks, which can see the other graph first (a second publisher on a loop
#: topic; a status of a test already past step 0).
MET_ANOTHER_GRAPH = ('another test graph is running in this namespace', 'publishers on', 'joined a running test')


def test_a_node_of_another_graph_in_the_namespace_ends_the_test_saying_so(tmp_path: Path) -> None:
    """rtht run's own check, alone: an idle node named like one of the graph's (it publishes nothing, so no
    node's interlock can see it) is found, and the test ends aborted naming it, with a readable bag. (A namespace
    of its own: the stranger's entry can outlast it in this process's graph, and no other test may meet it.)"""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    stranger = rclpy.create_node('recorder', namespace='/stranger', context=context)
    try:
        with pytest.raises(LaunchError, match=r'another test graph is running in this namespace on ROS_DOMAIN_ID '
                                              r'\d+: two nodes are named /stranger/recorder;'):
            run_test(tolerant_loop(realtime=False, duration=120.0), tmp_path / 'run', namespace='/stranger',
                     progress=None)
    finally:
        stranger.destroy_node()
        rclpy.try_shutdown(context=context)
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['outcome'] == 'aborted' and summary['reason'].startswith('another test graph is running')
    assert summary['steps'] < 120_000
    read_test_bag(tmp_path / 'run' / 'bag')


def test_a_second_test_in_the_namespace_of_a_running_one_ends_both_saying_why(tmp_path: Path) -> None:
    """Two graphs in one namespace on one domain hear each other's loop topics (a forgotten ``rtht run``,
    an orphan of a harness): both tests end aborted, each with a readable bag, rather than run mixed, and
    the running one says why."""
    from typing import Any

    config = tolerant_loop(realtime=False, duration=120.0)
    running = threading.Event()
    first: dict[str, Any] = {}

    def first_test() -> None:
        try:
            first['result'] = run_test(config, tmp_path / 'first', namespace='/twice', progress=None,
                                       on_running=running.set)
        except LaunchError as error:
            first['error'] = str(error)

    thread = threading.Thread(target=first_test)
    thread.start()
    try:
        assert running.wait(timeout=120.0), 'the first test did not start'
        try:
            second = run_test(config, tmp_path / 'second', namespace='/twice', progress=None)
        except LaunchError as error:
            second_error = str(error)  # the summary says why, when there is one
        else:
            # or it ends on the running test's ABORTED, heard on the shared test_status, once that graph
            # has gone: then its summary is aborted with that reason (seen in a full run)
            second_error = second.summary['reason'] if second.summary['outcome'] == 'aborted' else ''
    finally:
        thread.join(timeout=120.0)
    assert not thread.is_alive(), 'the first test went on beside the second'
    first_summary = json.loads((tmp_path / 'first' / 'summary.json').read_text())
    assert first_summary['outcome'] == 'aborted' and first_summary['steps'] < 120_000, first_summary['reason']
    read_test_bag(tmp_path / 'first' / 'bag')
    # The newcomer ends too, aborted (an error or an aborted summary). Its recorder, matched to both
    # graphs, may be left with a bag that cannot be summarised, or (seen twice in full CI runs, never
    # alone) none closed: the error says which.
    assert second_error, 'the second test ran beside the first'
    if (tmp_path / 'second' / 'summary.json').exists():
        second_summary = json.loads((tmp_path / 'second' / 'summary.json').read_text())
        assert second_summary['outcome'] == 'aborted', second_summary
    summaries = {'first': first_summary}
    # The running test says why. The newcomer's nodes can stop on the running test's ABORTED before its own
    # rtht run has discovered the other graph (a new participant learns of a running one at that one's next
    # announcement), so its reason can be a consequence: a stall at step 0, a watchdog.
    assert any(words in summaries['first']['reason'] for words in MET_ANOTHER_GRAPH), summaries['first']['reason']


def test_two_tests_at_once_in_different_namespaces_do_not_interfere(tmp_path: Path) -> None:
    """Two graphs on one domain, started together: each equals its own reference sample for sample."""
    from concurrent.futures import ThreadPoolExecutor

    import numpy as np

    from rtht_analysis.reference import run_reference
    from rtht_common.topics import FIELDS

    configs = {
        '/bench_a': {'numerical': {**SINE, 'duration': 1.5}, 'rig_sim': {'actuator.model': 'delay',
                                                                          'specimen.model': 'linear'}},
        '/bench_b': {'numerical': {**SINE, 'duration': 1.5, 'excitation.frequency': 2.0},
                     'rig_sim': {'actuator.model': 'tf2', 'specimen.model': 'cubic'}, 'passivity': {'b': 25.0}},
    }
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {name: pool.submit(run_test, config, tmp_path / name.strip('/'), namespace=name, progress=None)
                   for name, config in configs.items()}
        results = {name: future.result(timeout=300) for name, future in futures.items()}
    for name, result in results.items():
        assert result.summary['outcome'] == 'finished' and result.summary['steps'] == 1500
        reference = run_reference(configs[name])
        bag = read_test_bag(result.bag)
        for topic, columns in FIELDS.items():
            for column in columns:
                assert np.array_equal(bag.traces[topic][column], reference.traces[topic][column]), \
                    f'{name} {topic}.{column}'


def test_the_launcher_sees_each_node_process_exit_as_that_process_exited() -> None:
    """``NodeProcess`` (pidfd): running is None, a SIGKILL is -9, a clean exit 0, and ``wait`` times out
    on a running process; a process reaped by a pid-based wait elsewhere still gets its code."""
    import subprocess

    from rtht_bringup.processes import NodeProcess

    running = NodeProcess(['sleep', '30'])
    assert running.poll() is None
    with pytest.raises(subprocess.TimeoutExpired):
        running.wait(timeout=0.2)
    os.kill(running.pid, signal.SIGKILL)
    assert running.wait(timeout=10.0) == -9 and running.poll() == -9
    clean = NodeProcess(['true'])
    assert clean.wait(timeout=10.0) == 0
    elsewhere = NodeProcess(['sh', '-c', 'exit 3'])
    os.waitpid(elsewhere.pid, 0)  # someone else's wait took the status first
    assert elsewhere.wait(timeout=10.0) == 0  # as Popen reports a child it cannot wait for any more


def test_the_launcher_sees_a_process_exit_once_its_main_thread_is_gone_before_its_last_thread() -> None:
    """A process whose main thread has ended (a node spins there) while another of its threads is yet to end
    is seen as exited, with the code ``/proc`` gives (``exit_code``), and reaped once that thread has gone:
    after a kill -9 on a busy host, a thread at the lowest scheduling weight waited seconds for a core to end,
    and the run blamed the node that noticed the silence instead of the killed one."""
    import subprocess
    import sys

    from rtht_bringup.processes import NodeProcess

    # The main thread leaves by pthread_exit (ctypes lets the GIL go first); the other thread lives on.
    script = ('import ctypes, sys, threading, time\n'
              'threading.Thread(target=time.sleep, args=(30,)).start()\n'
              'print("up", flush=True)\n'
              'ctypes.CDLL(None).pthread_exit(None)\n')
    process = NodeProcess([sys.executable, '-c', script], stdout=subprocess.PIPE, text=True)
    try:
        assert process.stdout is not None and process.stdout.readline().strip() == 'up'
        deadline = time.monotonic() + 30.0
        while process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert process.poll() == 0 and process.returncode is None  # seen as exited, not reaped yet
        assert os.path.exists(f'/proc/{process.pid}/task')  # its other thread still runs
        os.kill(process.pid, signal.SIGKILL)  # that thread too now: the process is whole gone and reaped
        assert process.wait(timeout=10.0) == -9
    finally:
        if process.returncode is None:
            process.kill()
            process.wait()
        if process.stdout is not None:
            process.stdout.close()


def test_the_launcher_believes_an_exit_only_if_the_process_is_gone() -> None:
    """A watch that reports an exit while ``/proc`` shows the same process (its start time) running
    is noted and ignored, and the process watched on; so is a pidfd closed behind the watch's back
    whose number now names another file. A real exit is then seen as before."""
    import subprocess

    from rtht_bringup.processes import NodeProcess

    notes: list[str] = []
    process = NodeProcess(['sleep', '30'], on_anomaly=notes.append)
    try:
        real_reap = process._reap  # noqa: SLF001 - the watch itself is what is tested
        process._reap = lambda timeout: -9  # type: ignore[method-assign]  # a false report of SIGKILL
        assert process.poll() is None and process.returncode is None
        assert len(notes) == 1 and 'while still running' in notes[0]
        process._reap = real_reap  # type: ignore[method-assign]
        assert process._pidfd is not None  # noqa: SLF001
        os.close(process._pidfd)  # noqa: SLF001 - someone else's close ...
        stranger = os.open('/dev/null', os.O_RDONLY)  # ... and that number reused
        try:
            assert process.poll() is None
            assert 'no longer names this process' in notes[-1]
            with pytest.raises(subprocess.TimeoutExpired):
                process.wait(timeout=0.2)
        finally:
            os.close(stranger)
        os.kill(process.pid, signal.SIGKILL)
        assert process.wait(timeout=10.0) == -9 and process.poll() == -9
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def test_a_run_that_raises_leaves_no_node_of_its_own_in_the_graph(tmp_path: Path) -> None:
    """The launcher's own node leaves the graph whatever the run's end, even while the LaunchError's
    traceback is still held: a node that outlived its run kept its transient-local ABORTED on
    ``test_status`` and a later test on the same domain aborted at step 0 on it (seen in CI)."""
    from rclpy import create_node
    from rclpy.executors import SingleThreadedExecutor

    from rtht_common.testing import isolated_context

    with pytest.raises(LaunchError, match='did not end within') as caught:
        run_test({'numerical': dict(SINE)}, tmp_path / 'run', progress=None, timeout=0.5)
    assert caught.value is not None  # the traceback (and whatever its frames hold) is alive here
    with isolated_context() as context:
        observer = create_node('observer', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(observer)
        launcher = f'rtht_run_{os.getpid()}_'
        deadline = time.monotonic() + 3.0  # several of the discovery profile's 0.2 s announcements
        names: list[str] = []
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
            names = [name for name, _ in observer.get_node_names_and_namespaces()]
        assert not [name for name in names if name.startswith(launcher)], names
        observer.destroy_node()
