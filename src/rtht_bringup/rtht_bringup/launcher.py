"""Start a hybrid test as separate processes, without ``launch``, and wait for it.

:func:`run_test` writes one ROS params file for the five nodes, starts the
installed executables (found through the ament index, as ``ros2 run`` finds
them), follows ``test_status`` for progress, and stops the nodes when the test
has ended and the recorder has closed the bag. It then reads the bag back and
writes ``summary.json``.

A distributed test has two **sites**: A (recorder, passivity, numerical) and B
(rig_sim, transfer). ``link`` puts each site in a ROS namespace of its own
(``<namespace>/site_a``, ``<namespace>/site_b``) with the ``link`` node at site A
relaying what crosses; ``sites`` runs each site on a host of its own (a network
namespace, :mod:`rtht_bringup.netns`); ``site`` starts one site only, for a lab's
two machines (each runs ``rtht run --site A`` or ``--site B`` with the same params).
"""

from __future__ import annotations

import contextlib
import functools
import itertools
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from rtht_analysis.bag import RECORDER as RECORDER_PART
from rtht_analysis.bag import merge_parts
from rtht_analysis.graph import with_link_defaults
from rtht_bringup.bag_parts import PRODUCED, plan_parts
from rtht_bringup.config import GraphConfig, write_params_file
from rtht_bringup.processes import (
    RECORDER_QUIET,
    NodeProcess,
    exit_text,
    note_anomaly,
    orphan_guard,
    stop_writing,
    tail,
    wait_while_recording,
)
from rtht_bringup.summary import LaunchError, RunResult, site_result, write_summary
from rtht_bringup.watch import GRAPH_NODE_NAMES, Progress, TestWatch
from rtht_common.bagfile import parts_directory
from rtht_common.discovery import fast_discovery_environment

#: Executables of the graph, in start order (the clock, numerical, last).
NODES: tuple[tuple[str, str, str], ...] = (
    ('recorder', 'rtht_bringup', 'recorder_node'),
    ('rig_sim', 'rtht_rig_sim', 'rig_sim_node'),
    ('passivity', 'rtht_passivity', 'passivity_node'),
    ('transfer', 'rtht_transfer', 'transfer_node'),
    ('numerical', 'rtht_numerical', 'numerical_node'),
)
#: The site of each node in a distributed test (``site_a``: the numerical side).
SITE_OF = {'recorder': 'a', 'passivity': 'a', 'numerical': 'a', 'link': 'a', 'rig_sim': 'b', 'transfer': 'b',
           'view': 'a', 'site_a': 'a', 'site_b': 'b'}
LINK = ('link', 'rtht_link', 'link_node')
#: ``--view``: the recorder's process also serves the live view (node ``view``, which reads a loop topic only
#: while a client watches it), which the test waits for (READY).
RECORDER_WITH_VIEW = ('recorder', 'rtht_bringup', 'recorder_view_node')
#: ``--composed``: the recorder, and the four loop nodes in one process.
COMPOSED: tuple[tuple[str, str, str], ...] = (
    ('recorder', 'rtht_bringup', 'recorder_node'),
    ('graph', 'rtht_bringup', 'composed_node'),
)
#: ``--composed --link``: each site one process (:mod:`rtht_bringup.site`), the link between them.
SITES: tuple[tuple[str, str, str], ...] = (
    ('recorder', 'rtht_bringup', 'recorder_node'),
    ('site_b', 'rtht_bringup', 'site_b_node'),
    LINK,
    ('site_a', 'rtht_bringup', 'site_a_node'),
)
#: The loop nodes each process of a run holds (a process not named here is the node of its name).
PROCESS_NODES = {'graph': ('numerical',), 'site_a': ('numerical', 'passivity'), 'site_b': ('transfer', 'rig_sim')}
#: The nodes that react to their inputs, each spun by an executor thread of its process's (and the link's sender).
REACTING = ('passivity', 'transfer', 'rig_sim', 'link')


#: Two sites composed in real time: the clock thread's spin before each deadline (``numerical.timing.spin``).
TWO_SITE_SPIN = 0.0


def two_sites_in_real_time(config: GraphConfig) -> GraphConfig:
    """``config`` for two sites composed in real time (``rtht run --link --composed``) with the clock thread
    under SCHED_FIFO (``numerical.timing.priority`` >= 2), each default below unless the user set it:

    * **each reacting node's** ``timing.priority`` **one below the clock thread's**. Around the link, a
      sample crosses four processes a period: site A's clock thread publishes the demand, the link's
      threads relay it, site B's executor thread answers, the link relays the feedback, site A's executor
      thread takes it. At the normal priority each of those wakes can wait for a core behind any other
      thread; just below the clock, none waits but for the clock and the other threads of the loop. On
      this project's 2-core host the loop latency p99 went from 3.18-3.75 ms (0 each, or the link alone
      at 49) to 3.00-3.10 ms, with site A's overruns unchanged;
    * **the clock thread does not spin** (``numerical.timing.spin`` = ``TWO_SITE_SPIN``): it sleeps to each
      deadline. Its 0.2 ms spin holds a fifth of a core for a period jitter that two sites have no bound
      on (a sleep overshoots 0.05-0.2 ms, less than the link's own jitter), and the link and site B need
      that core: on a slow hour site A went from 62-67 % of a core to 42-48 %.

    Measured in docs/real-time.md.
    """
    numerical = config.get('numerical', {})
    clock = int(numerical.get('timing.priority', 0))
    if numerical.get('timing.mode') != 'realtime' or clock < 2:
        return config
    return {**config, 'numerical': {'timing.spin': TWO_SITE_SPIN, **numerical},
            **{node: {'timing.priority': clock - 1, **config.get(node, {})} for node in REACTING}}


def executable(package: str, name: str) -> Path:
    """``<prefix>/lib/<package>/<name>`` of an installed package (what ``ros2 run`` runs)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = Path(get_package_prefix(package))
    except PackageNotFoundError as error:
        raise LaunchError(f'package {package} is not installed (is the workspace built and sourced?)') from error
    path = prefix / 'lib' / package / name
    if not os.access(path, os.X_OK):
        raise LaunchError(f'{path} is missing or not executable')
    return path


_RUNS = itertools.count()


def site_namespaces(namespace: str, link: bool) -> dict[str, str]:
    """ROS namespace of each site: its own under ``namespace`` with a link, else ``namespace``."""
    base = namespace.rstrip('/')
    if not link:
        return {'a': base or '/', 'b': base or '/'}
    return {'a': f'{base}/site_a', 'b': f'{base}/site_b'}


def run_test(config: GraphConfig, out: Path, *, namespace: str = '', progress: IO[str] | None = sys.stderr,
             label: str = 'test', storage: str = 'sqlite3', timeout: float | None = None,
             on_running: Callable[[], None] | None = None, composed: bool = False, link: bool = False,
             sites: bool = False, site: str | None = None, view: bool = False,
             rig: tuple[str, str, str] | None = None) -> RunResult:
    """Run the graph of ``config`` as five processes (or, ``composed``, the recorder and one process
    with the four loop nodes); leave ``out/bag`` and ``out/summary.json``.

    ``link``: the sites in namespaces of their own, coupled by the ``link`` node
    (``config['link']``); with ``composed``, each site's loop nodes in one process
    (:mod:`rtht_bringup.site`); ``sites``: each site on a host of its own (network namespaces);
    ``site`` ('a' or 'b'): start that site's nodes only (site B leaves no bag: the recorder
    is at site A; its ``summary.json`` has the outcome). ``on_running`` (tests) is called
    once the test runs. ``view``: start the live view too (``config['view']``: host, port,
    read_only...), at site A, and start the test only once it is READY. Raises
    :class:`LaunchError` when a node fails to start or dies before the end, naming it and
    quoting its log. ``rig`` (node name, package, executable): a rig driver in place of ``rig_sim``
    (``rtht_rig_driver``'s skeleton in the tests; its parameters are ``config[node name]``).
    """
    from rtht_bringup.netns import NetworkError, TestNetwork

    if composed and (sites or site) and not link:
        raise LaunchError('--composed with --sites or --site needs --link: each site is then one process')
    if site is not None and site not in ('a', 'b'):
        raise LaunchError(f'site must be A or B; got {site!r}')
    if not sites:
        return _run(config, out, namespace=namespace, progress=progress, label=label, storage=storage,
                    timeout=timeout, on_running=on_running, composed=composed, link=link, site=site, network=None,
                    view=view, rig=rig)
    try:
        with TestNetwork() as network:
            return _run(config, out, namespace=namespace, progress=progress, label=label, storage=storage,
                        timeout=timeout, on_running=on_running, composed=composed, link=link, site=site,
                        network=network, view=view, rig=rig)
    except NetworkError as error:
        raise LaunchError(f'cannot make the test network: {error}') from error


@dataclass(frozen=True)
class Plan:
    """What a run starts, where each process runs and writes: the outcome of :func:`_plan`."""

    spaces: dict[str, str]  # site -> ROS namespace
    site_of: dict[str, str]  # process -> site
    processes: tuple[tuple[str, str, str], ...]  # (name, package, executable), in start order
    recorder_bag: Path  # the recorder's part of the bag
    params: Path  # the params file every process reads


def _plan(config: GraphConfig, out: Path, *, namespace: str, composed: bool, link: bool, site: str | None,
          view: bool, rig: tuple[str, str, str] | None) -> Plan:
    """The processes of the run and the params file they read: each node's parameters, the start
    handshake's required nodes (each announces READY once its inputs are matched; the numerical
    node starts the clock when every one has), each loop process's part of the bag and what the
    recorder leaves to the parts (written to ``out/params.yaml``)."""
    bag = out / 'bag'
    for taken in (bag, parts_directory(bag)):
        if taken.exists():
            raise LaunchError(f'{taken} exists already: choose another --out or remove it')
    recorder_bag = parts_directory(bag) / RECORDER_PART  # the recorder's part; the others are the loop processes'
    out.mkdir(parents=True, exist_ok=True)
    spaces = site_namespaces(namespace, link)
    if composed and link:
        config = two_sites_in_real_time(config)
    full: GraphConfig = {node: dict(values) for node, values in with_link_defaults(config).items()}
    full.setdefault('recorder', {}).update({'output': str(recorder_bag.resolve()), 'storage': 'sqlite3'})
    required = ['transfer', 'rig_sim', 'passivity', 'recorder']
    if link:
        required = ['passivity', 'recorder', 'link', f'{spaces["b"]}/transfer', f'{spaces["b"]}/rig_sim']
        full['recorder']['far_namespaces'] = [spaces['b']]
        full.setdefault('link', {})['far_namespace'] = spaces['b']
    else:
        full.pop('link', None)
    if rig is not None:
        if composed:
            raise LaunchError('--composed runs rig_sim in the loop process (with --link, in site B\'s): a rig '
                              'driver runs as a node of its own')
        required = [rig[0] if name == 'rig_sim' else name for name in required]
    if view:
        # the nodes of this test, whose parameters the view has before it is READY (so before step 0);
        # not a rig driver's: a third party's may offer no parameter services, and READY would never come
        owners = ['numerical', *(name for name in required
                                 if name not in ('recorder', 'view') and (rig is None or name != rig[0]))]
        full.setdefault('view', {}).setdefault('nodes', owners)
        required.append('view')
    else:
        full.pop('view', None)
    full.setdefault('numerical', {}).setdefault('start.required_nodes', required)

    site_of = {**SITE_OF, **({rig[0]: 'b'} if rig is not None else {})}
    processes_to_start = COMPOSED if composed else NODES
    if link:
        processes_to_start = SITES if composed else (*NODES[:-1], LINK, NODES[-1])
    if rig is not None:
        processes_to_start = tuple(rig if name == 'rig_sim' else (name, package, exe)
                                   for name, package, exe in processes_to_start)
    if view:
        processes_to_start = tuple(RECORDER_WITH_VIEW if name == 'recorder' else (name, package, exe)
                                   for name, package, exe in processes_to_start)
    if site is not None:
        processes_to_start = tuple(each for each in processes_to_start if site_of[each[0]] == site)
    # Each loop node writes what it publishes into a part of the bag; the recorder the rest.
    # (Composed, the one loop process -- 'graph' -- runs the numerical node, whose part is the whole loop's;
    # a site's process, each of its nodes its own.)
    loop_nodes = {node: site_of.get(name, 'a') for name, _, _ in processes_to_start
                  for node in PROCESS_NODES.get(name, (name,))}
    producers = {name: spaces[node_site] for name, node_site in loop_nodes.items()
                 if name in PRODUCED and (rig is None or name != rig[0])}
    parts, held = plan_parts(bag, producers, composed=composed and not link, far=spaces.get('b') if link else None)
    for name, part in parts.items():
        full.setdefault(name, {})['record.part'] = str(part.resolve())
    if held:
        full['recorder']['skip'] = held
    params = out / 'params.yaml'
    write_params_file(params, full)
    return Plan(spaces=spaces, site_of=site_of, processes=processes_to_start, recorder_bag=recorder_bag,
                params=params)


def _run(config: GraphConfig, out: Path, *, namespace: str, progress: IO[str] | None, label: str, storage: str,
         timeout: float | None, on_running: Callable[[], None] | None, composed: bool, link: bool,
         site: str | None, network: Any, view: bool = False, rig: tuple[str, str, str] | None = None) -> RunResult:
    import rclpy
    from rclpy.executors import ExternalShutdownException

    out = Path(out)
    bag = out / 'bag'
    plan = _plan(config, out, namespace=namespace, composed=composed, link=link, site=site, view=view, rig=rig)
    context = rclpy.Context()
    watch: TestWatch | None = None
    processes: dict[str, NodeProcess] = {}
    logs: dict[str, Path] = {}
    started = time.monotonic()
    has_recorder = any(name == 'recorder' for name, _, _ in plan.processes)
    try:
        with _test_environment(network) as env:
            rclpy.init(args=['--ros-args'], context=context)
            processes, logs = _start_processes(plan, out / 'logs', env, network)
            # One name per run, even for runs in threads of one process (tests): a duplicate is another graph.
            watch = TestWatch(context, name=f'rtht_run_{os.getpid()}_{next(_RUNS)}', namespace=plan.spaces[site or 'a'],
                              progress=Progress(progress, label), on_running=on_running,
                              namespaces=[plan.spaces[site or 'a']] if site is not None else list(plan.spaces.values()),
                              names=(*GRAPH_NODE_NAMES, *((rig[0],) if rig is not None else ())))
            fault = _supervise(watch, processes, started=started, timeout=timeout)
            watch.stop_hearing()
            if fault is not None:
                _end_on_fault(fault, out, bag, processes, logs, storage=storage, has_recorder=has_recorder,
                              started=started)
            if has_recorder:
                _await_recorder(processes['recorder'], plan.recorder_bag, logs['recorder'], progress=progress,
                                label=label)
    except (KeyboardInterrupt, ExternalShutdownException) as interrupt:
        # SIGINT: each process closes its part on its way out (the recorder marks its own interrupted); a part
        # its process could not close (still starting, or killed at the grace's end) is taken up to its last commit
        stop_writing(processes, parts_directory(bag))
        if not (has_recorder and _merge(bag, storage=storage, interrupted=True)):
            raise LaunchError('interrupted before the bag was written') from interrupt
        # The bag says what it holds (interrupted: its recorder marked it so), as rtht analyze will read it.
        write_summary(out, bag, time.monotonic() - started)
        raise LaunchError(f'interrupted; the bag recorded so far is {bag}') from interrupt
    finally:
        if watch is not None:
            watch.stop_hearing()
        stop_writing(processes, parts_directory(bag))
        if watch is not None:
            watch.close()  # this run's node leaves the graph however the run ended
        rclpy.try_shutdown(context=context)
    wall = time.monotonic() - started
    if has_recorder:  # it closed its bag; the others were stopped while it exited
        _check_recorder(processes['recorder'], logs['recorder'])
    if not has_recorder:
        _merge(bag, storage=storage, site_only=True)  # this site's own parts (site B)
        return site_result(out, watch.final, wall, logs)
    if not _merge(bag, storage=storage):
        raise LaunchError(f'the recorder left no bag ({plan.recorder_bag}); its log:\n{tail(logs["recorder"])}')
    summary = write_summary(out, bag, wall)
    if not summary['bag_complete']:
        raise LaunchError(f'the bag {bag} is incomplete ({summary["counts"]}); see {logs["recorder"]}')
    return RunResult(summary=summary, out=out, bag=bag, wall_time=wall, logs=logs)


@contextlib.contextmanager
def _test_environment(network: Any) -> Iterator[dict[str, str]]:
    """The environment of the test's processes (the emulated network's, fast discovery); this process's own
    participant joins the same (restored afterwards). Yields the processes' environment."""
    env = dict(os.environ)
    if network is not None:
        env.update(network.environment())
    discovery = fast_discovery_environment(os.environ)  # a running graph seen in ms (rtht_common.discovery)
    env.update(discovery)
    saved = {key: os.environ.get(key) for key in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_STATIC_PEERS',
                                                  *discovery)}
    try:
        if network is not None:
            os.environ.update(network.environment())  # this process's participant joins the test network
        os.environ.update(discovery)
        yield env
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _start_processes(plan: Plan, logs_dir: Path, env: dict[str, str],
                     network: Any) -> tuple[dict[str, NodeProcess], dict[str, Path]]:
    """Start every process of ``plan`` (in its site's namespace and network), each logging to
    ``logs_dir/<name>.log`` and ending with this one (:func:`orphan_guard`); the processes and their logs."""
    logs_dir.mkdir(parents=True, exist_ok=True)
    base_args = ['--ros-args', '--params-file', str(plan.params.resolve())]
    guard = orphan_guard()
    processes: dict[str, NodeProcess] = {}
    logs: dict[str, Path] = {}
    for name, package, exe in plan.processes:
        logs[name] = logs_dir / f'{name}.log'
        site = plan.site_of.get(name, 'a')
        node_space = plan.spaces[site]
        ros_args = base_args + (['-r', f'__ns:={node_space}'] if node_space != '/' else [])
        prefix = [*(network.prefix(site) if network is not None else []), *guard]
        with open(logs[name], 'wb') as log:
            processes[name] = NodeProcess([*prefix, str(executable(package, exe)), *ros_args], stdout=log, env=env,
                                          on_anomaly=functools.partial(note_anomaly, logs_dir, name),
                                          stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    return processes, logs


def _supervise(watch: TestWatch, processes: dict[str, NodeProcess], *, started: float,
               timeout: float | None) -> tuple[str | None, str] | None:
    """Spin until the test ends; the fault that ended it, (the process whose log explains it, or None; the
    reason), told to every node, or None when it ended as a test ends (FINISHED, ABORTED by a node of its
    own, the recorder done). A Ctrl-C raises ``ExternalShutdownException``; ``timeout`` a LaunchError."""
    from rclpy.executors import ExternalShutdownException

    fault: tuple[str | None, str] | None = None
    while watch.final is None and fault is None:
        watch.spin(0.1)
        if watch.final is not None:
            break
        foreign = watch.foreign_graph()
        if foreign is not None:
            fault = (None, foreign)
            break
        exited = next(((name, code) for name, process in processes.items()
                       if (code := process.poll()) is not None), None)
        if exited is not None:
            name, code = exited
            if code == 0 and watch.interrupted():
                # A node stops with 0 on SIGINT: a Ctrl-C reached the whole process group, this
                # process too, and the run is interrupted, not aborted by a dying node. Asked first:
                # the recorder, too, exits 0 on SIGINT (it closes its bag), and may be the first seen.
                raise ExternalShutdownException()
            if name == 'recorder' and code == 0:
                # Not interrupted: the recorder exits cleanly only after it saw the end of the test
                # (it can beat this process to the final status under load).
                return None
            fault = (name, f'node {name} {exit_text(code)} before the test ended')
        if timeout is not None and time.monotonic() - started > timeout:
            raise LaunchError(f'the test did not end within {timeout:g} s')
    watch.progress.done()
    if fault is None:
        # A foreign graph found only as the test ended (its status may be what ended this one).
        foreign = watch.foreign_graph(now=True)
        return None if foreign is None else (None, foreign)
    culprit, reason = fault
    watch.abort(reason, recorder=processes.get('recorder') if culprit != 'recorder' else None)
    return fault


def _end_on_fault(fault: tuple[str | None, str], out: Path, bag: Path, processes: dict[str, NodeProcess],
                  logs: dict[str, Path], *, storage: str, has_recorder: bool, started: float) -> None:
    """The test ended on ``fault``: every part whole (a killed process's up to its last commit), then the one
    bag and an aborted summary; raise the LaunchError that says why, where the bag is and what the culprit's
    log says."""
    name, reason = fault
    stop_writing(processes, parts_directory(bag))
    where = ''
    try:
        if has_recorder and _merge(bag, storage=storage):
            write_summary(out, bag, time.monotonic() - started, outcome='aborted', reason=reason)
            where = f'the bag up to the fault is {bag}, the summary {out / "summary.json"}'
    except LaunchError as error:  # the abort's reason must not be lost behind the bag's
        (out / 'summary.json').write_text(json.dumps(
            {'outcome': 'aborted', 'reason': reason, 'bag': str(bag), 'bag_error': str(error),
             'wall_time_s': round(time.monotonic() - started, 3)}, indent=2) + '\n')
        where = f'{error}; the summary {out / "summary.json"}'
    if not where:
        where = ((f'no bag was closed (the recorder died or never started); its log ({logs["recorder"]}):\n'
                  f'{tail(logs["recorder"])}') if has_recorder else 'this site records no bag')
    if name is None:
        raise LaunchError(f'{reason}; {where}')
    raise LaunchError(f'{reason}; {where}; its log ({logs[name]}):\n{tail(logs[name])}')


def _await_recorder(recorder: NodeProcess, recorder_bag: Path, log: Path, *, progress: IO[str] | None,
                    label: str) -> None:
    """The test ended: wait while the recorder writes its backlog and closes its bag; a LaunchError if it
    stops writing without closing it, or exits with an error (:func:`_check_recorder`)."""
    if not wait_while_recording(recorder, recorder_bag, quiet=RECORDER_QUIET, progress=progress, label=label):
        raise LaunchError(f'the recorder did not close the bag and wrote nothing to it for '
                          f'{RECORDER_QUIET:g} s; its log:\n{tail(log)}')
    _check_recorder(recorder, log)


def _check_recorder(recorder: NodeProcess, log: Path) -> None:
    """A LaunchError if the recorder exited with an error code of its own. Killed by a signal once its bag
    was closed (the launcher's, a process that hung on its way out) it lost nothing."""
    if recorder.returncode is not None and recorder.returncode > 0:
        raise LaunchError(f'the recorder exited with code {recorder.returncode}; its log:\n{tail(log)}')


def _merge(bag: Path, **options: Any) -> bool:
    """:func:`rtht_analysis.bag.merge_parts`, its refusal a :class:`LaunchError` (one line, the parts kept)."""
    from rtht_analysis.bag import BagError

    try:
        return merge_parts(bag, **options)
    except BagError as error:
        raise LaunchError(str(error)) from error
