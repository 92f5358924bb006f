"""Timing of the graph, each figure beside its baseline measured in the same run (``make bench``).

1. The DDS ceiling: a bare rclpy ring of as many sequential hops as one lockstep step
   (demand -> transfer -> command -> rig -> feedback -> passivity -> damping -> numerical: 4),
   between processes and within one process (EventsExecutor), on the loop QoS; and the same
   ring with best-effort QoS, for the realtime QoS choice.
2. Lockstep steps/s: the pure-Python reference loop, the composed graph, separate processes,
   as ratios to the ceilings.
3. Realtime at 1 kHz, composed and separate processes: overrun fraction, period jitter p99,
   loop latency p50/p99; and the highest rate (of a doubling ladder) each holds with under
   0.1 % overruns.

Usage (inside the workspace environment)::

    scripts/env.sh python bench/realtime.py [--quick]

Timings are machine- and load-dependent; nothing here is a test.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from executors import ring  # noqa: E402

SINE = {'excitation.type': 'sine', 'excitation.amplitude': 10.0, 'excitation.frequency': 5.0}
#: The link of the target: 1 ms each way.
LINK_DELAY = 0.001
#: The lossy link of the target: 5 % of the samples lost each way.
LINK_LOSS = 0.05


def in_process_ring(hops: int, loops: int) -> float:
    """Loops/s of a ring of ``hops`` nodes in one process on one EventsExecutor."""
    import rclpy
    from rclpy.node import Node

    from rtht_common.process import make_executor
    from rtht_common.qos import loop_qos
    from rtht_msgs.msg import DisplacementDemand

    context = rclpy.Context()
    rclpy.init(args=['--ros-args'], context=context)
    nodes = [Node(f'bench_ring_{i}', context=context) for i in range(hops)]
    publishers = [node.create_publisher(DisplacementDemand, f'bench_ring_{(i + 1) % hops}', loop_qos())
                  for i, node in enumerate(nodes)]
    marks: list[float] = []

    def forwarder(index: int):  # noqa: ANN202
        def forward(msg: DisplacementDemand) -> None:
            if index == 0:
                if msg.step == 0:
                    marks.append(time.perf_counter())
                if msg.step >= loops:
                    marks.append(time.perf_counter())
                    return
                msg.step += 1
            publishers[index].publish(msg)
        return forward

    for index, node in enumerate(nodes):
        node.create_subscription(DisplacementDemand, f'bench_ring_{index}', forwarder(index), loop_qos())
    executor = make_executor(context)
    for node in nodes:
        executor.add_node(node)
    deadline = time.monotonic() + 10
    while any(p.get_subscription_count() < 1 for p in publishers) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    publishers[-1].publish(DisplacementDemand(step=0))
    deadline = time.monotonic() + 120
    while len(marks) < 2 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    executor.shutdown()
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown(context=context)
    return loops / (marks[1] - marks[0]) if len(marks) == 2 else float('nan')


def publication_cost(samples: int = 20000) -> tuple[float, float]:
    """Microseconds per ``displacement_demand`` publication on the loop QoS, built as a message object
    (what the nodes publish) and as CDR bytes (:mod:`rtht_common.cdr`, what the composed loop's
    publisher process sends); no reader is matched, so this is the cost on the publishing side alone."""
    import rclpy

    from rtht_common import cdr
    from rtht_common.qos import loop_qos
    from rtht_common.stamps import to_time_msg
    from rtht_msgs.msg import DisplacementDemand

    class Sample:
        def __init__(self, step: int) -> None:
            self.step, self.x, self.v = step, 1e-3 * step, 0.5
            self.excitation = self.interface_force = self.damper_force = self.damper_rate = 0.0

    context = rclpy.Context()
    rclpy.init(args=['--ros-args'], context=context)
    try:
        node = rclpy.create_node('bench_publication', context=context)
        costs = []
        for form in ('message', 'bytes'):
            publisher = node.create_publisher(DisplacementDemand, f'bench_publication_{form}', loop_qos())
            started = time.perf_counter()
            for step in range(samples):
                nanoseconds = step * 1_000_000
                if form == 'message':
                    sample, message = Sample(step), DisplacementDemand()
                    message.header.stamp = to_time_msg(nanoseconds)
                    message.step, message.x, message.v = sample.step, sample.x, sample.v
                    publisher.publish(message)
                else:
                    sample = Sample(step)
                    publisher.publish(cdr.demand(nanoseconds, step, sample.x, sample.v))
            costs.append((time.perf_counter() - started) / samples * 1e6)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    return costs[0], costs[1]


DELIVERY_TOPIC = 'bench_delivery'


def delivery_reader(seconds: float) -> None:
    """A reader process for :func:`delivery_cost`: a raw subscription on the loop QoS, spun as the nodes
    spin theirs, for ``seconds``."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from rtht_common.process import make_executor
    from rtht_common.qos import loop_qos
    from rtht_msgs.msg import DisplacementDemand

    rclpy.init()
    node = rclpy.create_node(f'bench_delivery_reader_{os.getpid()}')
    node.create_subscription(DisplacementDemand, DELIVERY_TOPIC, lambda raw: None, loop_qos(), raw=True)
    executor = make_executor()
    executor.add_node(node)
    ends = time.monotonic() + seconds
    try:
        while time.monotonic() < ends:
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass  # the writer's terminate(): rclpy's signal handler shut the context down
    rclpy.try_shutdown()


def delivery_cost(readers: int, samples: int = 4000, rate: float = 2000.0) -> float:
    """CPU time of the publishing thread per publication of a loop sample as CDR bytes, with ``readers``
    reader processes matched (paced at ``rate``, so that they keep up): what each further reader in
    another process costs the writer, the budget of the separate-process graph."""
    import rclpy

    from rtht_common import cdr
    from rtht_common.qos import loop_qos
    from rtht_msgs.msg import DisplacementDemand

    seconds = samples / rate + 20.0
    processes = [subprocess.Popen([sys.executable, __file__, '--reader', str(seconds)]) for _ in range(readers)]
    context = rclpy.Context()
    rclpy.init(args=['--ros-args'], context=context)
    try:
        node = rclpy.create_node('bench_delivery_writer', context=context)
        publisher = node.create_publisher(DisplacementDemand, DELIVERY_TOPIC, loop_qos())
        deadline = time.monotonic() + 15.0
        while publisher.get_subscription_count() < readers and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        spent, started = 0.0, time.perf_counter()
        for step in range(samples):
            sample = cdr.demand(step * 1_000_000, step, 0.001, 0.0)
            before = time.thread_time()
            publisher.publish(sample)
            spent += time.thread_time() - before
            while time.perf_counter() - started < (step + 1) / rate:
                pass
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        for process in processes:
            process.terminate()
            process.wait(timeout=30)
    return spent / samples * 1e6


class GraphCpu:
    """CPU of the graph's processes (every process whose command line names ``marker``, the run's own
    directory) over a window of a run, from ``/proc``: the share of the machine's cores it takes."""

    def __init__(self, marker: str, start: float, length: float) -> None:
        import threading

        self.marker, self.start, self.length = marker, start, length
        self.cores_used = float('nan')
        self.per_process: dict[str, float] = {}
        self._thread = threading.Thread(target=self._measure, daemon=True)
        self._thread.start()

    def _ticks(self) -> dict[str, tuple[str, int]]:
        found = {}
        for pid in os.listdir('/proc'):
            if not pid.isdigit():
                continue
            try:
                with open(f'/proc/{pid}/cmdline', 'rb') as handle:
                    command = handle.read().replace(b'\0', b' ').decode(errors='replace')
                with open(f'/proc/{pid}/stat') as handle:
                    fields = handle.read().rsplit(')', 1)[1].split()
            except OSError:
                continue
            if self.marker in command:
                name = next((word.rsplit('/', 1)[-1] for word in command.split()
                             if word.endswith(('_node', 'loop_publisher'))), command.split()[0])
                found[pid] = (name, int(fields[11]) + int(fields[12]))
        return found

    def _measure(self) -> None:
        time.sleep(self.start)
        before, started = self._ticks(), time.monotonic()
        time.sleep(self.length)
        after, elapsed = self._ticks(), time.monotonic() - started
        hertz = os.sysconf('SC_CLK_TCK')
        for pid, (name, ticks) in after.items():
            if pid in before:
                self.per_process[name] = self.per_process.get(name, 0.0) + (ticks - before[pid][1]) / hertz / elapsed
        self.cores_used = sum(self.per_process.values())

    def result(self) -> str:
        self._thread.join()
        shares = ', '.join(f'{name} {100 * share:.0f} %' for name, share in sorted(self.per_process.items()))
        return f'{self.cores_used:.2f} of {os.cpu_count()} cores ({shares})'


def reference_steps_per_second(steps: int, runs: int = 3) -> float:
    """The pure loop's rate, the best of ``runs`` after a warm-up run (the first call imports the cores
    and builds the rig: timed alone it read 4,277 steps/s where the loop itself runs about 12,000)."""
    from rtht_analysis.reference import run_reference

    config = {'numerical': {**SINE, 'duration': steps / 1000.0}, 'passivity': {'b': 25.0}}
    run_reference(config)
    best = 0.0
    for _ in range(runs):
        started = time.perf_counter()
        run_reference(config)
        best = max(best, steps / (time.perf_counter() - started))
    return best


def lockstep_composed(*, rounds: int, duration: float, steps: int) -> tuple[float, float, float]:
    """Lockstep composed steps/s against the reference loop's: ``rounds`` composed runs of ``duration`` s,
    each between two reference timings. Returns the medians of the references, of the composed runs, and of
    each round's composed / (mean of its two references)."""
    import statistics

    references, composed, ratios = [], [], []
    before = reference_steps_per_second(steps)
    for _ in range(rounds):
        rate = graph_run(timing='lockstep', composed=True, duration=duration)['steps_per_second']
        after = reference_steps_per_second(steps)
        references.append(0.5 * (before + after))
        composed.append(rate)
        ratios.append(rate / references[-1])
        before = after
    return statistics.median(references), statistics.median(composed), statistics.median(ratios)


def graph_run(*, timing: str, composed: bool, duration: float, rate: float = 1000.0, priority: int = 0,
              link_delay: float | None = None, react_priority: int | None = None, link_loss: float = 0.0) -> dict:
    """The timing block of one run of the bench's test (``link_delay``: through the link node, that
    one-way delay in s), with ``recorded``, the fewest samples the bag holds of the loop's topics.
    ``priority`` is the clock thread's; ``react_priority`` the executor thread's of each reacting node
    in a process of its own (and the link's sender thread); None: the launcher's default (0, or one below
    the clock for two sites composed: :func:`rtht_bringup.launcher.two_sites_in_real_time`)."""
    from rtht_bringup.launcher import run_test

    nodes = ('numerical', 'transfer', 'rig_sim', 'passivity') + (() if link_delay is None else ('link',))
    config = {node: {'rate': rate, 'timing.mode': timing, 'timing.max_overrun_fraction': 1.0,
                     'timing.max_input_age': 5.0} for node in nodes}
    config['numerical'].update(SINE, duration=duration)
    config['passivity']['b'] = 25.0
    config['rig_sim']['internal_rate'] = max(20000.0, rate)
    config['numerical']['timing.priority'] = priority
    for node in nodes[1:] if react_priority is not None else ():
        config[node]['timing.priority'] = react_priority
    if link_delay is not None:
        config['link'].update(delay=link_delay, loss=link_loss, seed=1)
    with tempfile.TemporaryDirectory() as directory:
        cpu = GraphCpu(directory, start=3.0, length=max(1.0, min(10.0, duration - 2.0)))
        result = run_test(config, Path(directory) / 'run', progress=None, composed=composed,
                          link=link_delay is not None)
        timing = dict(result.summary['timing'])
        timing['cpu'] = cpu.result()
    counts = result.summary['counts']
    timing['recorded'] = min(counts.get(topic, 0) for topic in
                             ('displacement_demand', 'physical_feedback', 'energy'))
    # Every sample each process made is in the bag: each part's count of its topics against its own count.
    held = result.summary.get('parts', {})
    timing['produced_in_bag'] = all(held.get(name, {}).get(topic, 0) == made
                                    for name, part in result.summary.get('produced', {}).items()
                                    for topic, made in part.items())
    return timing


def bare_clock_thread(rate: float, seconds: float, priority: int = 0, numerical: dict | None = None,
                      rig: dict | None = None, config: dict | None = None) -> dict:
    """The baseline: a bare :class:`~rtht_common.scheduler.ClockThread` running this project's own
    step (:class:`rtht_common.step.TickedLoop` over the cores: servo rig, cubic specimen, sine
    excitation) on absolute deadlines, no ROS at all -- what Python itself holds on this machine.
    ``numerical``, ``rig``: overrides of the two nodes' parameters (``bench/mdof_step.py``: a model file);
    ``config``: a whole test's configuration instead (the benchmark's), run at its own rate and duration."""
    from rtht_analysis.graph import LOOP_NODES, resolve_graph
    from rtht_common.scheduler import ClockThread, Privileges
    from rtht_common.step import TickedLoop
    from rtht_common.timing import TimingMonitor
    from rtht_numerical import config as numerical_config
    from rtht_passivity import config as passivity_config
    from rtht_rig_sim import config as rig_config
    from rtht_transfer import config as transfer_config

    if config is None:
        config = {'numerical': {**(SINE if numerical is None else numerical), 'duration': seconds, 'rate': rate},
                  'passivity': {'b': 25.0, 'rate': rate},
                  'rig_sim': {'specimen.model': 'cubic', **(rig or {}), 'rate': rate,
                              'internal_rate': max(20000.0, rate)},
                  'transfer': {'rate': rate}}
    values = resolve_graph(config, LOOP_NODES)
    rate = float(values['numerical']['rate'])
    steps = numerical_config.total_steps(values['numerical'])
    loop = TickedLoop(numerical=numerical_config.build_core(values['numerical']),
                      transfer=transfer_config.build_core(values['transfer']),
                      rig=rig_config.build_core(values['rig_sim']),
                      passivity=passivity_config.build_core(values['passivity']), steps=steps)
    monitor = TimingMonitor(rate=rate, mode='realtime')
    work: list[float] = []

    def record(k: int, nominal: float | None, started: float, finished: float) -> None:
        if nominal is not None:
            monitor.period(nominal=nominal, started=started, finished=finished, step=k)
            work.append(finished - started)

    clock = ClockThread(rate=rate, period=lambda k: loop.tick(k).opened is not None, record=record,
                        privileges=Privileges(priority=priority))
    clock.start()
    clock.join()
    report = monitor.report()
    work.sort()
    return {'overrun_fraction': report.overrun_fraction, 'period_jitter_p99_ms': report.period_jitter_p99_ms,
            'step_p50_ms': 1e3 * work[len(work) // 2]}


def benchmark_rows(seconds: float, priority: int) -> list[str]:
    """The moonshot: ``rtht benchmark --case 1 --timing realtime --composed`` at its 4096 Hz, beside the bare
    clock thread running the benchmark's own step (the same configuration) at the same priority just before,
    and its J2-J9 against the lockstep run's (points apart). ``seconds``: of the record (at least 6: El
    Centro starts at 5 s; at most the whole record)."""
    from rtht_analysis.benchmark import NAMES
    from rtht_bringup.benchmark import DURATION, benchmark_config, run_benchmark, write_model
    from rtht_rig_sim.plant import BenchmarkPlantParameters

    duration = max(6.0, min(DURATION, seconds))
    plant = BenchmarkPlantParameters()
    sets = [f'numerical.timing.priority={priority}', '*.timing.max_overrun_fraction=1.0']
    with tempfile.TemporaryDirectory() as directory:
        out = Path(directory)
        config = benchmark_config(1, write_model(out / 'model.yaml', 1, plant), plant, duration=duration)
        base = bare_clock_thread(0.0, duration, priority, config=config)
        timed = run_benchmark(1, out / 'realtime', timing='realtime', composed=True, duration=duration, sets=sets,
                              progress=None).runs[0]
        lockstep = run_benchmark(1, out / 'lockstep', graph=False, duration=duration, progress=None).runs[0]
    timing = timed['timing']
    over = timing['overrun_fraction']
    apart = max(abs(timed['J'][name] - lockstep['J'][name]) for name in NAMES[1:])
    return [f'BASELINE bare clock thread, the RTHS benchmark\'s step (case 1), 4096 Hz, priority {priority}: overruns '
            f'{100 * base["overrun_fraction"]:.3f} %, jitter p99 {base["period_jitter_p99_ms"]:.3f} ms, step p50 '
            f'{base["step_p50_ms"]:.3f} ms of {1e3 / 4096:.3f}',
            f'  rtht benchmark --case 1 --timing realtime --composed, {duration:g} s, priority {priority}: overruns '
            f'{100 * over:.3f} % ({100 * (over - base["overrun_fraction"]):+.3f} points; target <= +0.1), '
            f'J2-J9 at most {apart:.3f} points from lockstep (target <= 0.5)']


def realtime_row(timing: dict, base: dict, *, rate: float, priority: int, label: str) -> str:
    """One real-time run's figures, each beside the bare clock thread's as a ratio or a difference."""
    over, periods = timing['overrun_fraction'], max(1, timing['nodes']['numerical']['periods'])
    points = 100 * (over - base['overrun_fraction'])
    jitter = timing['period_jitter_p99_ms'] / max(base['period_jitter_p99_ms'], 1e-3)
    return (f'realtime {rate:g} Hz, {label}, priority {priority}: overruns {100 * over:.3f} % '
            f'({points:+.3f} points on the baseline), jitter p99 {timing["period_jitter_p99_ms"]:.3f} ms '
            f'({jitter:.1f}x), loop latency p50/p99 {timing["loop_latency_p50_ms"]:.3f}/'
            f'{timing["loop_latency_p99_ms"]:.3f} ms ({timing["loop_latency_p99_ms"] * rate / 1e3:.2f} periods), '
            f'late samples {timing["late_samples"]} ({timing["late_samples"] / periods:.2f} a step, summed over the '
            f'nodes\' inputs), '
            f'steps in the bag {timing["recorded"]}/{periods}')


def link_row(linked: dict, alone: dict) -> str:
    """The link's cost: its run's overruns against the same test without it (the target: at most
    max(1.5x, + 0.05 points)), and the one-way delay it measured."""
    over, base = linked['overrun_fraction'], alone['overrun_fraction']
    ratio = over / base if base > 0 else float('inf') if over > 0 else 1.0
    return (f'the link: overruns {100 * over:.3f} % against {100 * base:.3f} % without it ({ratio:.2f}x, '
            f'{100 * (over - base):+.3f} points), its one-way delay p50/p99 {linked.get("link_delay_p50_ms", 0.0):.3f}/'
            f'{linked.get("link_delay_p99_ms", 0.0):.3f} ms')


def highest_rate(composed: bool, duration: float, ladder: tuple[float, ...]) -> float:
    """The highest rate of ``ladder`` held in real time with under 0.1 %% overruns (0 if none)."""
    best = 0.0
    for rate in ladder:
        timing = graph_run(timing='realtime', composed=composed, duration=duration, rate=rate)
        if timing['overrun_fraction'] >= 0.001:
            break
        best = rate
    return best


class Rows(list):
    """The printed figures: each row is printed as it is measured (a 60 s bench runs for a quarter of an hour)."""

    def append(self, row: str) -> None:
        print(row, flush=True)
        super().append(row)


def main() -> None:
    from rtht_bringup.launcher import LaunchError

    parser = argparse.ArgumentParser()
    parser.add_argument('--quick', action='store_true', help='shorter runs (a smoke test of the bench)')
    parser.add_argument('--ladder', action='store_true', help='also the highest rate under 0.1 %% overruns')
    parser.add_argument('--benchmark-only', action='store_true',
                        help='only the RTHS benchmark in real time beside its bare step (the moonshot rows)')
    parser.add_argument('--seconds', type=float, default=60.0, help='length of each timed run (s)')
    parser.add_argument('--reader', type=float, help=argparse.SUPPRESS)  # a reader process of delivery_cost
    args = parser.parse_args()
    if args.reader is not None:
        delivery_reader(args.reader)
        return
    loops = 2000 if args.quick else 5000
    duration = 2.0 if args.quick else args.seconds
    rows: list[str] = Rows()
    if args.benchmark_only:
        for row in benchmark_rows(duration, 50):
            rows.append(row)
        return

    ceiling_separate = ring('events', 4, loops)
    ceiling_best_effort = ring('events', 4, loops, qos='best_effort')
    ceiling_process = in_process_ring(4, loops)
    rows.append(f'DDS ceiling, 4 hops, separate processes (loop QoS, reliable): {ceiling_separate:8.0f} loops/s '
                '(baseline)')
    rows.append(f'DDS ceiling, 4 hops, separate processes, best effort:         {ceiling_best_effort:8.0f} loops/s '
                f'({ceiling_best_effort / ceiling_separate:.2f}x reliable)')
    rows.append(f'DDS ceiling, 4 hops, one process (EventsExecutor):            {ceiling_process:8.0f} loops/s '
                '(baseline of composed)')

    as_message, as_bytes = publication_cost()
    rows.append(f'one loop publication, message object: {as_message:6.1f} us (baseline); CDR bytes: {as_bytes:6.1f} us '
                f'({as_bytes / as_message:.2f}x)')
    alone = delivery_cost(0)
    rows.append(f'one publication with no reader matched: {alone:.1f} us of the writer\'s CPU (baseline); with '
                + ', '.join(f'{n} reader process{"es" if n > 1 else ""}: {delivery_cost(n):.1f} us' for n in (1, 2, 3)))
    # Long enough that the pipe and the backlog (about 9,000 steps) fill: the steady state. This host's speed
    # drifts by tens of % within minutes, so each composed run is timed between two reference runs and the
    # figure is the median over the rounds of composed / the mean of its two references.
    reference, composed, ratio = lockstep_composed(rounds=1 if args.quick else 3, duration=max(duration, 30.0),
                                                   steps=loops)
    separate = graph_run(timing='lockstep', composed=False, duration=duration)['steps_per_second']
    rows.append(f'lockstep, reference loop (pure Python, no DDS): {reference:8.0f} steps/s (median of the rounds)')
    rows.append(f'lockstep, composed (one process):               {composed:8.0f} steps/s '
                f'({composed / ceiling_process:.2f}x its ceiling, {ratio:.2f}x the pure step: the median of '
                f'{1 if args.quick else 3} rounds, each against the reference loop run just before and after)')
    rows.append(f'lockstep, separate processes:                   {separate:8.0f} steps/s '
                f'({separate / ceiling_separate:.2f}x its ceiling)')

    # (rate, priority, runs): the targets' configurations, each beside the bare clock thread at that
    # rate and priority, measured just before it; a run is (composed, the link's one-way delay or None).
    # a run: (composed, the link's one-way delay or None, the link's loss each way); composed with a link is a
    # process a site
    both = ((True, None, 0.0), (False, None, 0.0), (False, LINK_DELAY, 0.0), (True, LINK_DELAY, 0.0),
            (True, LINK_DELAY, LINK_LOSS))
    plan = ((1000.0, 0, both), (1000.0, 50, both), (4096.0, 50, ((True, None, 0.0),)),
            (10000.0, 50, ((True, None, 0.0),)))
    for rate, priority, runs in plan:
        base = bare_clock_thread(rate, duration, priority)
        rows.append(f'BASELINE bare clock thread {rate:g} Hz, priority {priority}: overruns '
                    f'{100 * base["overrun_fraction"]:.3f} %, jitter p99 {base["period_jitter_p99_ms"]:.3f} ms, '
                    f'step p50 {base["step_p50_ms"]:.3f} ms')
        without_link: dict[bool, dict] = {}
        for is_composed, link_delay, loss in runs:
            label = 'composed' if is_composed else 'separate processes'
            if link_delay is not None:
                label = ('two sites, a process each' if is_composed else label) + \
                    f', link {1e3 * link_delay:g} ms each way' + (f', {100 * loss:g} % lost each way' if loss else '')
            try:
                timing = graph_run(timing='realtime', composed=is_composed, duration=duration, rate=rate,
                                   priority=priority, link_delay=link_delay, link_loss=loss)
            except LaunchError as error:  # the moonshot's recorder can fall behind for good: say so, go on
                rows.append(f'  realtime {rate:g} Hz, {label}, priority {priority}: the run failed: '
                            f'{str(error).splitlines()[0]}')
                continue
            rows.append('  ' + realtime_row(timing, base, rate=rate, priority=priority, label=label))
            rows.append(f'    CPU of the graph: {timing["cpu"]}')
            if link_delay is None:
                without_link[is_composed] = timing
            else:
                if is_composed in without_link:
                    rows.append('    ' + link_row(timing, without_link[is_composed]))
                bound = 2 * link_delay * 1e3 + 1e3 / rate + 0.2
                rows.append(f'    loop latency p99 {timing["loop_latency_p99_ms"]:.2f} ms against 2 x the delay + 1 '
                            f'period + 0.2 ms = {bound:.2f} ms; every sample each process made in the bag: '
                            f'{"yes" if timing["produced_in_bag"] else "no"}')
    for row in benchmark_rows(duration, 50):
        rows.append(row)
    if not args.ladder:
        return
    ladder = (250.0, 500.0, 1000.0, 2000.0, 4000.0)
    for label, is_composed in (('composed', True), ('separate processes', False)):
        rows.append(f'realtime, highest rate with < 0.1 % overruns, {label}: '
                    f'{highest_rate(is_composed, 2.0, ladder):g} Hz (of {", ".join(f"{r:g}" for r in ladder)})')


if __name__ == '__main__':
    main()
