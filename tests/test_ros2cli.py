"""The README's ``ros2 run`` recipe with the real ``ros2`` command line (ros2cli, upstream jazzy).

Every node is started with ``ros2 run``; ``ros2 node list``, ``ros2 param describe/get/set`` and
``ros2 topic echo --once`` are what a ROS user types. ``b`` is changed mid-test and the change is
read back from the energy trace of the bag. Skips where ``ros2`` is not on PATH (``.ci/run``
installs it from ``../shared/ros2cli`` when that folder exists).
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from recording import committed

from rtht_analysis.bag import read_test_bag
from rtht_common.stacks import abort_for_stacks, innermost_frame

pytestmark = [pytest.mark.graph, pytest.mark.ros2cli,
              pytest.mark.skipif(shutil.which('ros2') is None,
                                 reason='the ros2 command line is not on PATH (install it with '
                                        '../shared/ros2cli/install.sh .venv, or source a ROS 2 Jazzy install)')]

NODES = {
    'rig_sim': ['rtht_rig_sim', 'rig_sim_node', '-p', 'actuator.model:=delay', '-p', 'specimen.model:=linear'],
    'passivity': ['rtht_passivity', 'passivity_node', '-p', 'b:=1.0'],
    'transfer': ['rtht_transfer', 'transfer_node'],
    'numerical': ['rtht_numerical', 'numerical_node', '-p', 'excitation.type:=sine', '-p',
                  'excitation.amplitude:=10.0', '-p', 'excitation.frequency:=5.0', '-p', 'duration:=20.0',
                  '-p', 'start.required_nodes:=[transfer, rig_sim, passivity, recorder]'],
}


#: How long a ``ros2`` call may take before it counts as hung: a query answers in 1.5-4 s on this 2-core
#: host, loaded or not; ``topic echo --once`` waits for the first sample, which a slow host's start delays.
HUNG_AFTER = 60.0


def ros2(*args: str, timeout: float = HUNG_AFTER) -> subprocess.CompletedProcess[str]:
    """One ``ros2`` command as a user types it (no daemon: each call discovers the graph itself).

    A call that has not answered in ``timeout`` is hung, not slow: its Python stacks are taken
    (faulthandler prints every thread's on SIGABRT). One hung in rclpy's ``destroy_node`` is the
    middleware's teardown livelock (:func:`hung_in_teardown`): what a user does then, it is run again,
    once, with a warning in the test's report. Any other hang, or a second one, fails the test with the
    stacks and what the host was running beside it.
    """
    for attempt in (1, 2):
        process = subprocess.Popen(['ros2', *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                   stdin=subprocess.DEVNULL, env={**os.environ, 'PYTHONFAULTHANDLER': '1'})
        try:
            stdout, stderr = process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            host = subprocess.run(['ps', '-eo', 'pid,cls,rtprio,pcpu,etimes,args', '--sort=-pcpu'],
                                  capture_output=True, text=True).stdout.splitlines()[:15]
            stdout, stderr = abort_for_stacks(process)
            if attempt == 1 and hung_in_teardown(stderr):
                warnings.warn(f'ros2 {" ".join(args)} hung in destroy_node (Fast DDS teardown livelock, '
                              'docs/troubleshooting.md); run again', RuntimeWarning, stacklevel=2)
                continue
            raise AssertionError(f'ros2 {" ".join(args)} did not answer in {timeout:.0f} s (load {os.getloadavg()});'
                                 f'\nits threads:\n{stderr[-6000:]}\nthe busiest processes:\n'
                                 + '\n'.join(line[:160] for line in host)) from None
        return subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)
    raise AssertionError('unreachable')  # the second attempt returns or raises


def hung_in_teardown(stacks: str) -> bool:
    """Whether faulthandler's ``stacks`` show the main thread inside rclpy's ``Node.destroy_node``.

    That is where Fast DDS 2.14.5 (the ROS wheels') livelocks, seen here twice in about 1,100 participants
    destroyed while others joined or left (gdb: the destroying thread spins in
    ``DomainParticipant::set_listener`` waiting for a discovery callback to end, and the callback waits
    for the mutex that loop keeps taking). The call's answer is printed only after the teardown, so it is
    lost with it.
    """
    frame = innermost_frame(stacks)
    return frame is not None and frame.endswith('in destroy_node') and '/rclpy/node.py' in frame


def test_only_a_hang_in_rclpys_destroy_node_is_taken_for_the_teardown_livelock() -> None:
    """The two stacks faulthandler printed here: a livelocked teardown, and a call spinning for discovery."""
    teardown = ('Fatal Python error: Aborted\n\nCurrent thread 0x00007f7a90fc04c0 (most recent call first):\n'
                '  File "/v/lib/python3.11/site-packages/rclpy/node.py", line 1965 in destroy_node\n'
                '  File "/v/lib/python3.11/site-packages/ros2cli/node/direct.py", line 95 in __exit__\n')
    spinning = ('Fatal Python error: Aborted\n\nCurrent thread 0x00007f6afa9fb4c0 (most recent call first):\n'
                '  File "/v/lib/python3.11/site-packages/rclpy/executors.py", line 697 in _wait_for_ready_callbacks\n'
                '  File "/v/lib/python3.11/site-packages/ros2cli/node/direct.py", line 60 in __init__\n')
    assert hung_in_teardown(teardown)
    assert not hung_in_teardown(spinning)
    assert not hung_in_teardown('')  # killed before faulthandler wrote anything
    assert not hung_in_teardown(teardown.replace('rclpy/node.py', 'mypackage/node.py'))


class Graph:
    """Nodes started by ``ros2 run``, each in a process group of its own, logs in ``directory``."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self.bag = directory / 'bag'
        self.processes: dict[str, subprocess.Popen[bytes]] = {}

    def start(self, name: str, package: str, executable: str, *parameters: str) -> None:
        with open(self.directory / f'{name}.log', 'wb') as log:
            self.processes[name] = subprocess.Popen(['ros2', 'run', package, executable, '--ros-args', *parameters],
                                                    stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                                    start_new_session=True)

    def stop(self) -> None:
        for process in self.processes.values():
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGINT)  # ros2 run wraps the node: signal the whole group
        for process in self.processes.values():
            try:
                process.wait(timeout=15.0)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()


@pytest.fixture
def graph(tmp_path: Path) -> Iterator[Graph]:
    graph = Graph(tmp_path)
    try:
        yield graph
    finally:
        graph.stop()


def until_ok(*args: str, contains: str, timeout: float = 60.0) -> str:
    """Repeat a ``ros2`` command until its output contains ``contains`` (discovery without a daemon
    can miss a node on the first try, as a user who re-runs the command knows); return the output."""
    deadline = time.monotonic() + timeout
    output = ''
    while time.monotonic() < deadline:
        answer = ros2(*args)
        output = answer.stdout + answer.stderr
        if contains in output:
            return output
    raise AssertionError(f'ros2 {" ".join(args)} never answered {contains!r}; last answer: {output}')


def _wait_for(condition: object, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():  # type: ignore[operator]
            return
        time.sleep(0.2)  # polling a command-line answer, not synchronising threads
    raise AssertionError(f'timed out waiting for {what}')


@pytest.mark.timeout(600)  # each ros2 call starts a Python process; on a slow host they take seconds each
def test_the_readme_recipe_with_the_real_ros2_command_line(graph: Graph) -> None:
    graph.start('recorder', 'rtht_bringup', 'recorder_node', '-p', f'output:={graph.bag}')
    for name, (package, executable, *parameters) in NODES.items():
        if name != 'numerical':
            graph.start(name, package, executable, *parameters)
    expected = {'/transfer', '/rig_sim', '/passivity', '/recorder'}
    _wait_for(lambda: expected <= set(ros2('node', 'list', '--no-daemon').stdout.split()), 60.0,
              'ros2 node list to show the nodes')

    describe = until_ok('param', 'describe', '/passivity', 'b', '--no-daemon', contains='Type: double')
    assert 'N s/(J m)' in describe and 'Additional constraints: b >= 0 N s/(J m)' in describe
    until_ok('param', 'get', '/passivity', 'b', '--no-daemon', contains='Double value is: 1.0')

    package, executable, *parameters = NODES['numerical']
    graph.start('numerical', package, executable, *parameters)  # the clock: the test starts
    echoed = until_ok('topic', 'echo', '/energy', '--once', '--no-daemon', contains='delta_e:')
    assert 'gain: 1.0' in echoed
    # A late joiner sees now: the writers keep a quarter of a second of history, so the first sample echoed
    # is within a second of the present (at least what the recorder has committed by then), not step 0.
    _wait_for(lambda: committed(graph.bag, 'physical_feedback') >= 3000, 120.0, 'step 3000 in the bag')
    present = committed(graph.bag, 'physical_feedback')
    late = until_ok('topic', 'echo', '/physical_feedback', '--once', '--no-daemon', contains='command_step:')
    first = int(re.search(r'^step: (\d+)$', late, re.MULTILINE).group(1))  # type: ignore[union-attr]
    assert first >= present - 1000, (first, present)

    integer = until_ok('param', 'set', '/passivity', 'b', '25', '--no-daemon', contains='parameter')
    assert 'b is a double parameter in N s/(J m); got 25: write it as 25.0' in integer
    until_ok('param', 'set', '/passivity', 'b', '25.0', '--no-daemon', contains='Set parameter successful')

    recorder = graph.processes['recorder']
    # stop_on_end: it exits once the bag is closed after the test (20 s of lockstep: measured 124 s of wall
    # time on a host running 4.5 times slower than usual, with the ros2 calls beside it)
    recorder.wait(timeout=400.0)
    assert recorder.returncode == 0, (graph.directory / 'recorder.log').read_text()
    energy = read_test_bag(graph.bag).traces['energy']
    gain = energy['gain']
    assert gain.size == 20000, 'the b change must land while the test runs'
    switch = int(np.argmax(gain == 25.0))
    assert gain[0] == 1.0 and 0 < switch < gain.size and gain[-1] == 25.0
    assert np.all(gain[:switch] == 1.0) and np.all(gain[switch:] == 25.0)
    # The new gain acts on the damper at once: c_D = b delta_e from the switch on.
    late = slice(switch, None)
    positive = energy['delta_e'][late] > 0
    assert np.allclose(energy['damper_rate'][late][positive], 25.0 * energy['delta_e'][late][positive])


@pytest.mark.parametrize('signal_number', [signal.SIGTERM, signal.SIGINT], ids=['SIGTERM', 'Ctrl-C'])
def test_a_node_started_by_ros2_run_stops_cleanly_on_sigterm_and_ctrl_c(graph: Graph, signal_number: int) -> None:
    """The recorder mid-test: the signal closes its bag (readable, with what it had), the process exits."""
    graph.start('rig_sim', *NODES['rig_sim'])
    graph.start('passivity', *NODES['passivity'])
    graph.start('transfer', *NODES['transfer'])
    graph.start('recorder', 'rtht_bringup', 'recorder_node', '-p', f'output:={graph.bag}')
    graph.start('numerical', *NODES['numerical'])
    until_ok('topic', 'echo', '--once', '--no-daemon', '/energy', 'rtht_msgs/msg/Energy', contains='delta_e')
    # The recorder has something of its own to keep: on a slow host it can lag the loop by seconds, and a
    # recorder stopped before its first energy sample rightly closes an empty trace.
    _wait_for(lambda: committed(graph.bag, 'energy') > 0, 120.0, 'the recorder to commit energy samples')
    recorder = graph.processes['recorder']
    os.killpg(recorder.pid, signal_number)
    recorder.wait(timeout=20.0)  # ros2 run's own wrapper dies of SIGTERM at once; the node inside closes
    deadline = time.monotonic() + 20.0
    while not (graph.bag / 'metadata.yaml').exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    bag = read_test_bag(graph.bag)
    assert bag.traces['energy']['step'].size > 0
    assert bag.traces['energy']['step'].tolist() == list(range(bag.traces['energy']['step'].size))


@pytest.mark.timeout(600)
def test_the_view_started_by_ros2_run_aborts_the_test_on_ros2_service_call(graph: Graph) -> None:
    import socket

    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        port = probe.getsockname()[1]
    graph.start('recorder', 'rtht_bringup', 'recorder_node', '-p', f'output:={graph.bag}')
    graph.start('view', 'rtht_view', 'view_node', '-p', f'port:={port}')
    for name, (package, executable, *parameters) in NODES.items():
        if name != 'numerical':
            graph.start(name, package, executable, *parameters)
    package, executable, *parameters = NODES['numerical']
    parameters = [p.replace('duration:=20.0', 'duration:=600.0').replace('recorder]', 'recorder, view]')
                  for p in parameters]
    graph.start('numerical', package, executable, *parameters)
    from foxglove_client import ProtocolClient

    client = ProtocolClient(f'ws://127.0.0.1:{port}').start_reading()
    try:  # the standalone view reads the topics itself (unspun readers, taken on a timer)
        client.subscribe(['/energy', '/view/tracking_error'])
        client.wait(lambda: len(client.samples.get('/view/tracking_error', [])) >= 3, 'the view\'s samples',
                    timeout=120.0)
    finally:
        client.close()
    answer = until_ok('service', 'call', '/view/abort', 'std_srvs/srv/Trigger', contains='response:')
    assert 'success=True' in answer and 'operator abort' in answer
    recorder = graph.processes['recorder']
    recorder.wait(timeout=120.0)  # the recorder closes the bag on the ABORTED status and exits
    assert recorder.returncode == 0, (graph.directory / 'recorder.log').read_text()
    bag = read_test_bag(graph.bag)
    final = bag.final_status()
    assert final is not None and final['node'] == 'view' and final['reason'] == 'operator abort'
    energy = bag.traces['energy']
    assert energy['step'].size < 600_000
    for _, sample in client.samples['/energy']:  # what the view showed is what was recorded
        assert sample['delta_e'] == energy['delta_e'][sample['step']] and sample['gain'] == 1.0
    demand, feedback = bag.traces['displacement_demand'], bag.traces['physical_feedback']
    for _, pair in client.samples['/view/tracking_error']:
        assert pair['error'] == demand['x'][pair['step']] - feedback['x'][pair['step']]
    assert f'live view on ws://127.0.0.1:{port}' in (graph.directory / 'view.log').read_text()


def _daemon_processes() -> list[int]:
    """Process ids of ros2 daemons of this session's domain (their command line carries it)."""
    domain = os.environ.get('ROS_DOMAIN_ID', '0')
    found = []
    for entry in Path('/proc').iterdir():
        try:
            argv = (entry / 'cmdline').read_bytes().split(b'\0')
        except OSError:  # not a process, or it ended while listed
            continue
        if b'ros2-daemon' in argv and domain.encode() in argv:
            found.append(int(entry.name))
    return found


def _stop_the_daemon() -> None:
    """``ros2 daemon stop``, then wait until the daemon process has exited.

    ``ros2 daemon stop`` returns when the daemon stops answering, but the process still holds the
    daemon's port while it tears its node down (seconds on a busy host). A ``ros2 daemon start`` in
    that window says "already running", and every command then falls back to discovering the graph
    itself, which on a busy host misses nodes ("Node not found")."""
    ros2('daemon', 'stop')
    _wait_for(lambda: not _daemon_processes(), 120.0, 'the stopped ros2 daemon to exit')


def _start_a_fresh_daemon() -> None:
    """``ros2 daemon start`` after any daemon left from an earlier test has exited."""
    _stop_the_daemon()
    answer = ros2('daemon', 'start')
    assert 'The daemon has been started' in answer.stdout, answer.stdout + answer.stderr


def _end_the_test(done: object) -> None:
    """Publish ``test_status`` ABORTED (as any node may) until the run has ended."""
    from rclpy.node import Node

    from rtht_common.qos import status_qos
    from rtht_common.status import status_message
    from rtht_common.testing import isolated_context
    from rtht_msgs.msg import TestStatus

    with isolated_context() as context:
        node = Node('probe_end', context=context)
        publisher = node.create_publisher(TestStatus, 'test_status', status_qos())
        deadline = time.monotonic() + 120.0
        # Again every second: one sample is enough once matched (transient local), but a loaded host
        # may not have matched this writer with every node of the test before the wait ran out.
        while not done.wait(timeout=1.0) and time.monotonic() < deadline:  # type: ignore[attr-defined]
            publisher.publish(status_message(node='probe_end', state=TestStatus.STATE_ABORTED, step=0,
                                             stamp_nanoseconds=None, reason='end of the probe'))
        node.destroy_node()


@pytest.mark.timeout(900)
@pytest.mark.parametrize('timing', ['lockstep', 'realtime'])
def test_ros2_param_get_through_the_daemon_answers_during_a_busy_test(tmp_path: Path, timing: str) -> None:
    """What ``ros2`` does by itself (the daemon, which keeps the graph discovered): ``ros2 param get``
    on a running test answers at least 9 of 10 calls, in lockstep (both cores busy) and in real time
    (the tolerant loop, which a loaded host does not abort on timing). Each call is a ``ros2`` process
    of its own, 2-4 s on this host: 10 a mode, not 20, for the suite's time."""
    import threading

    from loops import tolerant_loop

    from rtht_bringup.launcher import run_test

    started = threading.Event()
    result: dict[str, object] = {}
    config = tolerant_loop(realtime=timing == 'realtime', duration=600.0)
    config.setdefault('passivity', {})['b'] = 1.0
    done = threading.Event()

    def run() -> None:
        try:
            result['run'] = run_test(config, tmp_path / 'run', progress=None, on_running=started.set,
                                     timeout=900.0)
        except BaseException as error:  # noqa: BLE001 - the abort below ends it; anything else is reported
            result['error'] = error
        done.set()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    assert started.wait(timeout=120.0), 'the test did not start'
    _start_a_fresh_daemon()
    try:
        # the user's "ros2 daemon start once": a daemon that has discovered the running graph
        until_ok('node', 'list', contains='/passivity', timeout=120.0)
        answers = [ros2('param', 'get', '/passivity', 'b', timeout=30.0) for _ in range(10)]
        good = sum('Double value is: 1.0' in answer.stdout for answer in answers)
        status = ros2('daemon', 'status').stdout  # the answers came through the daemon, not around it
    finally:
        _end_the_test(done)
        _stop_the_daemon()
    assert good >= 9, [answer.stdout + answer.stderr for answer in answers if 'Double value' not in answer.stdout]
    assert 'The daemon is running' in status, status
    summary = result['run'].summary  # type: ignore[attr-defined]
    assert summary['reason'] == 'probe_end: end of the probe', 'the test must run until the probe ended it'
