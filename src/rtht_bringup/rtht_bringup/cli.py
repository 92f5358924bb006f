"""The ``rtht`` command: ``rtht run`` starts and records one hybrid test, ``rtht demo``
runs the paper's stability experiment (section 5.1) with three gains, ``rtht identify``
fits the actuator model to a recorded sweep, ``rtht calibrate`` calibrates the simulated
rig on the paper's Fig. 7 sweeps.

Exit codes: 0 test finished, 3 test aborted (for instance unstable), 2 bad
configuration, 1 a node failed to start or died.
"""

from __future__ import annotations

import argparse
import errno
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np

from rtht_bringup.config import load_config
from rtht_common.errors import ConfigError, RthtError

if TYPE_CHECKING:
    from rtht_analysis.calibration_targets import Targets

EXIT_FINISHED, EXIT_FAILURE, EXIT_CONFIG, EXIT_ABORTED = 0, 1, 2, 3


def _print_summary(summary: dict[str, Any]) -> None:
    print(f"outcome: {summary['outcome']}" + (f" ({summary['reason']})" if summary['reason'] else ''))
    if summary.get('site') == 'b':
        print(f"steps: {summary['steps']}  wall time: {summary['wall_time_s']} s  ({summary['note']})")
        return
    print(f"steps: {summary['steps']}  peak |x_P|: {1e3 * float(summary['peak_abs_x_physical']):.3f} mm  "
          f"max delta_e: {float(summary['max_delta_e']):.4g} J  wall time: {summary['wall_time_s']} s")
    from rtht_analysis.analyze import timing_line

    print(timing_line(summary.get('timing') or {}))


def _check_numerical(config: Any) -> None:
    """Build the numerical core before launching, so that a bad model file or ground-motion record is one
    line here rather than a node that exits (the files are read again by the node)."""
    numerical = config.get('numerical', {})
    if numerical.get('model') == 'linear' or numerical.get('excitation.type') == 'ground_motion':
        from rtht_analysis.graph import LOOP_NODES, resolve_graph
        from rtht_numerical.config import build_core

        build_core(resolve_graph({'numerical': dict(numerical)}, LOOP_NODES)['numerical'])


def cmd_run(args: argparse.Namespace) -> int:
    from rtht_bringup.launcher import LaunchError, run_test

    sets = list(args.set or [])
    if args.timing is not None:
        sets.append(f'*.timing.mode={args.timing}')
    try:
        config = load_config(args.params, sets, link=args.link)
        _check_numerical(config)
    except ConfigError as error:
        print(f'rtht run: {error}', file=sys.stderr)
        return EXIT_CONFIG
    if args.composed and (args.sites or args.site) and not args.link:
        print('rtht run: --composed with --sites or --site needs --link (each site is then one process: numerical '
              'and passivity at site A, transfer and rig_sim at site B)', file=sys.stderr)
        return EXIT_CONFIG
    numerical = config.get('numerical', {})
    ground_motion = numerical.get('excitation.type') == 'ground_motion'
    if numerical.get('excitation.type', 'none') == 'none' or (
            not ground_motion and numerical.get('excitation.amplitude', 0.0) == 0.0) or (
            ground_motion and numerical.get('excitation.scale', 1.0) == 0.0):
        print('rtht run: warning: no excitation (numerical.excitation.type none, amplitude 0 or a ground motion '
              'scaled by 0): nothing will '
              'move and every figure will be zero; set one, e.g. --set numerical.excitation.type=sine '
              '--set numerical.excitation.amplitude=10.0 --set numerical.excitation.frequency=5.0',
              file=sys.stderr)
    previous = [path for path in (args.out / 'bag', args.out / 'summary.json') if path.exists()]
    if previous and not args.overwrite:
        print(f'rtht run: {args.out} holds a test already ({previous[0]}): choose another --out, or add '
              '--overwrite to replace it', file=sys.stderr)
        return EXIT_CONFIG
    if previous:
        import shutil

        print(f'rtht run: --overwrite: replacing the test in {args.out}', file=sys.stderr)
        for path in (args.out / 'bag', args.out / 'logs'):
            shutil.rmtree(path, ignore_errors=True)
        for path in (args.out / 'summary.json', args.out / 'params.yaml'):
            path.unlink(missing_ok=True)
    args.view = args.view or any(option is not None for option in (args.view_port, args.view_host,
                                                                    args.view_read_only))
    if args.view:
        reason = _view_options(config, args)
        if reason:
            print(f'rtht run: {reason}', file=sys.stderr)
            return EXIT_CONFIG
    try:
        result = run_test(config, args.out, namespace=args.namespace, storage=args.storage,
                          progress=None if args.quiet else sys.stderr, label=str(args.out),
                          composed=args.composed, link=args.link, sites=args.sites,
                          site=None if args.site is None else args.site.lower(), view=args.view)
    except LaunchError as error:
        print(f'rtht run: {error}', file=sys.stderr)
        return EXIT_FAILURE
    _print_summary(result.summary)
    if result.bag is not None:
        print(f'bag: {result.bag}')
    print(f'summary: {result.out / "summary.json"}')
    return EXIT_FINISHED if result.summary['outcome'] == 'finished' else EXIT_ABORTED


def _view_options(config: dict[str, dict[str, Any]], args: argparse.Namespace) -> str:
    """Put ``--view-host/--view-port/--view-read-only`` into ``config['view']``, check that the port is
    free and print the address to open; the reason it cannot serve, else ''."""
    import socket

    from rtht_view.params import PARAMETERS

    if args.site is not None and args.site.lower() == 'b':
        return '--view serves at site A (with the recorder): start it there'
    values = config.setdefault('view', {})
    specs = {spec.name: spec for spec in PARAMETERS}
    for name, given in (('host', args.view_host), ('port', args.view_port), ('read_only', args.view_read_only)):
        if given is not None:
            try:
                values[name] = specs[name].accept(given)
            except ConfigError as error:
                return f'--view-{name.replace("_", "-")}: {error}'
    host = str(values.get('host', specs['host'].default))
    port = int(values.get('port', specs['port'].default))
    if port == 0:
        return '--view-port 0 (any port) is for ros2 run; give rtht run a port to open, e.g. 8765'
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind((host, port))
        except OSError as error:
            if error.errno == errno.EADDRINUSE:
                return (f'--view: port {port} on {host} is in use (another view or program); '
                        'choose another with --view-port')
            return f'--view: cannot serve on {host}:{port}: {error.strerror}'
    from ament_index_python.packages import get_package_share_directory

    mode = ' (read-only)' if values.get('read_only') else ''
    layout = Path(get_package_share_directory('rtht_view')).absolute() / 'layouts' / 'rtht_live.json'
    print(f'live view{mode}: ws://{host}:{port} -- in Foxglove: Open connection > Foxglove WebSocket > this URL; '
          f'layout (Layouts > Import from file): {layout}', file=sys.stderr, flush=True)
    return ''


def cmd_demo(args: argparse.Namespace) -> int:
    from rtht_bringup.config import shared_params
    from rtht_bringup.demo import run_demo
    from rtht_bringup.launcher import LaunchError

    # The paper's rig (calibrated) under the paper's section 5.1 sweep, unless --params says otherwise.
    params = args.params or [shared_params('rig_calibrated.yaml'), shared_params('stability_sweep.yaml')]
    try:
        return run_demo(params=params, out=Path(args.out), gains=args.gains, sets=args.set or [],
                        clean=True, link=args.link, sites=args.sites)
    except ConfigError as error:
        print(f'rtht demo: {error}', file=sys.stderr)
        return EXIT_CONFIG
    except LaunchError as error:
        print(f'rtht demo: {error}', file=sys.stderr)
        return EXIT_FAILURE


def cmd_identify(args: argparse.Namespace) -> int:
    from rtht_analysis.bag import bag_path, read_test_bag
    from rtht_analysis.identify import identify, inverse_model_parameters
    from rtht_bringup.config import write_params_file

    args.bag = bag_path(args.bag)
    try:
        bag = read_test_bag(args.bag)
    except RthtError as error:
        print(f'rtht identify: {error}', file=sys.stderr)
        return EXIT_CONFIG
    command = bag.traces['actuator_command']
    feedback = bag.traces['physical_feedback']
    steps = min(command['x'].size, feedback['x'].size)
    if steps < 100:
        print(f'rtht identify: {args.bag} has only {steps} loop samples', file=sys.stderr)
        return EXIT_FAILURE
    period_ns = int(np.median(np.diff(feedback['stamp'][:steps])))
    rate = 1e9 / period_ns
    result = identify(command['x'][:steps], feedback['x'][:steps], rate, with_delay=args.delay,
                      band=(args.band[0], args.band[1]))
    print(f'{args.bag}: {steps} samples at {rate:g} Hz, command -> measured position')
    print(result.model.describe())
    print(f'fit over {args.band[0]:g}-{args.band[1]:g} Hz: max amplitude error {result.max_amplitude_error_db:.2f} dB, '
          f'max phase error {result.max_phase_error_deg:.2f} deg; time-domain NRMSE {100 * result.nrmse:.2f} %')
    if args.params_out is not None:
        write_params_file(args.params_out, {'transfer': inverse_model_parameters(result.model)})
        print(f'inverse-model parameters for the transfer node: {args.params_out}')
    if args.plot is not None:
        _plot_identification(result, args.plot)
        print(f'figure: {args.plot}')
    return EXIT_FINISHED


def cmd_calibrate(args: argparse.Namespace) -> int:
    from rtht_analysis.bag import bag_path
    from rtht_bringup.calibrate import calibrate, describe, read_targets, record_sweeps
    from rtht_bringup.config import shared_params

    try:
        targets = read_targets(args.targets or shared_params('calibration_targets.yaml'))
    except RthtError as error:
        print(f'rtht calibrate: {error}', file=sys.stderr)
        return EXIT_CONFIG
    if not args.bags and args.record is None:
        if args.targets is None:
            print('rtht calibrate: give --targets FILE to fit the rig to targets, or the bags of recorded sweeps '
                  '(--record DIR runs them)', file=sys.stderr)
            return EXIT_CONFIG
        return _fit_to_targets(args, targets)
    from rtht_bringup.config import write_params_file
    from rtht_bringup.launcher import LaunchError

    try:
        bags = [bag_path(bag) for bag in args.bags]
        if args.record is not None:
            bags += record_sweeps(args.params or [], args.set or [], args.record, duration=args.duration)
        shape = load_config([args.friction_law], [])['rig_sim'] if args.friction_law else None
        result = calibrate(bags, fit=not args.no_fit, shape=shape, targets=targets, progress=sys.stderr)
    except (RthtError, ValueError) as error:
        print(f'rtht calibrate: {error}', file=sys.stderr)
        return EXIT_CONFIG
    except LaunchError as error:
        print(f'rtht calibrate: {error}', file=sys.stderr)
        return EXIT_FAILURE
    print(describe(result))
    met = all(target.met for target in result.targets)
    if args.params_out is not None and met:
        write_params_file(args.params_out, result.params())
        print(f'calibrated rig: {args.params_out}')
    elif args.params_out is not None:
        print(f'rtht calibrate: a target is not met: {args.params_out} left as it was', file=sys.stderr)
    return EXIT_FINISHED if met else EXIT_ABORTED


def _fit_to_targets(args: argparse.Namespace, targets: Targets) -> int:
    """``rtht calibrate --targets FILE``: fit the rig; write the params only when every target is met."""
    from rtht_analysis.calibration import describe_targets
    from rtht_analysis.rig_fit import TargetsUnmet
    from rtht_bringup.calibrate import fit_header, fit_to_targets
    from rtht_bringup.config import write_params_file

    try:
        result = fit_to_targets(targets, workers=args.workers)
    except TargetsUnmet as error:
        print(describe_targets(error.targets))
        print(f'rtht calibrate: {error}', file=sys.stderr)
        if args.params_out is not None:
            print(f'rtht calibrate: {args.params_out} left as it was', file=sys.stderr)
        return EXIT_ABORTED
    except RthtError as error:
        print(f'rtht calibrate: {error}', file=sys.stderr)
        return EXIT_CONFIG
    print(f'fitted: {result.chosen.candidate.describe()}; servo '
          + ', '.join(f'{key} = {value:.6g}' for key, value in result.servo.items()))
    print(describe_targets(result.chosen.targets))
    if args.params_out is not None:
        write_params_file(args.params_out, result.params(), header=fit_header(result, args.targets))
        print(f'calibrated rig: {args.params_out}')
    return EXIT_FINISHED


def _plot_identification(result: object, path: Path) -> None:
    from rtht_analysis.plotting import bode, pyplot, save

    f = result.frequencies  # type: ignore[attr-defined]
    figure, (top, bottom) = pyplot().subplots(2, 1, figsize=(8, 6), sharex=True)
    for label, values in (('measured', result.measured), ('fitted model', result.fitted)):  # type: ignore[attr-defined]
        bode(top, bottom, f, values, label=label)
    top.set_ylabel('amplitude ratio (dB)')
    bottom.set_ylabel('phase (deg)')
    bottom.set_xlabel('frequency (Hz)')
    top.set_title(result.model.describe().split('   ')[0])  # type: ignore[attr-defined]
    top.legend()
    save(figure, [top, bottom], path, dpi=120)


def cmd_analyze(args: argparse.Namespace) -> int:
    import json

    from rtht_analysis.analyze import analyse, format_summary, plot
    from rtht_analysis.bag import bag_path, read_test_bag
    from rtht_bringup.config import run_values

    args.bag = bag_path(args.bag)  # a run folder (rtht run --out) names its bag
    try:
        read_test_bag(args.bag)  # a missing or corrupt bag is the first thing to say
        result, signals = analyse(args.bag, run_values(args.bag, args.params))
    except RthtError as error:
        print(f'rtht analyze: {error}', file=sys.stderr)
        return EXIT_CONFIG
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(format_summary(result))
    if args.plots is not None:
        for path in plot(result, signals, args.plots):
            print(f'figure: {path}', file=sys.stderr if args.json else sys.stdout)
    return EXIT_FINISHED


def cmd_margins(args: argparse.Namespace) -> int:
    from rtht_analysis.margins import margins_table, plot_margins

    if args.describing_function:
        return _describing_function(args)
    try:
        config = load_config(args.params, args.set or [], link=args.link)
        table = margins_table(config, low=args.range[0] * 1e3, high=args.range[1] * 1e3, points=args.points,
                              latency=args.latency, timing=args.timing, link=args.link)
    except ConfigError as error:
        print(f'rtht margins: {error}', file=sys.stderr)
        return EXIT_CONFIG
    return _print_analysis(args, table, plot_margins)


def _print_analysis(args: argparse.Namespace, analysis: Any, plot: Any) -> int:
    """Print an analysis (``--json`` or its table) and draw it to ``--plot`` if given."""
    import json

    print(json.dumps(analysis.as_dict(), indent=2) if args.json else analysis.describe())
    if args.plot is not None:
        plot(analysis, args.plot)
        print(f'figure: {args.plot}', file=sys.stderr if args.json else sys.stdout)
    return EXIT_FINISHED


def _describing_function(args: argparse.Namespace) -> int:
    from rtht_analysis.describing import SWEEP_AMPLITUDES, describing_analysis, plot_describing
    from rtht_analysis.graph import LOOP_NODES, resolve_graph

    try:
        values = resolve_graph(load_config(args.params, args.set or []), LOOP_NODES)
        low, high, count = args.amplitudes
        if not (0.0 < low < high and count >= 2):
            raise ConfigError(f'--amplitudes needs 0 < LOW < HIGH (mm) and at least 2 points; got {low:g} {high:g} '
                              f'{count:g}')
        amplitudes = tuple(float(a) for a in np.geomspace(low * 1e-3, high * 1e-3, int(count)))
        sweep = None if args.no_sweep_boundary else SWEEP_AMPLITUDES
        analysis = describing_analysis(values, amplitudes=amplitudes, sweep_amplitudes=sweep)
    except ConfigError as error:
        print(f'rtht margins: {error}', file=sys.stderr)
        return EXIT_CONFIG
    return _print_analysis(args, analysis, plot_describing)


def _numbers(option: str, texts: list[str]) -> list[float]:
    """The numbers of an option given as text (one line naming the option when one is not a number)."""
    import math

    numbers = []
    for text in texts:
        try:
            value = float(text)
        except ValueError:
            raise ConfigError(f'{option} takes numbers; {text!r} is not one') from None
        if not math.isfinite(value):
            raise ConfigError(f'{option} takes finite numbers, got {text!r}')
        numbers.append(value)
    return numbers


def cmd_tune(args: argparse.Namespace) -> int:
    import json

    from rtht_analysis import tune
    from rtht_bringup.config import write_params_file

    def progress(text: str) -> None:
        print(f'rtht tune: {text}', file=sys.stderr, flush=True)

    try:
        w_s, w_d = _numbers('--weights', args.weights)
        low, high = _numbers('--range', args.range)
        weights = tune.Weights(w_s, w_d)
        tune.check_range(low, high)
        if args.workers < 1:
            raise ConfigError(f'--workers must be >= 1, got {args.workers}')
        groups: tuple[tune.Group, ...] | list[tune.Group] = tune.DEFAULT_GROUPS
        if args.no_corners:
            groups = []
        elif args.corners is not None:
            groups = tune.read_groups(args.corners.read_text(), source=str(args.corners))
        config = load_config(args.params, args.set or [])
        _check_numerical(config)
        tuning = tune.tune(config, weights=weights, low=low, high=high, groups=groups, workers=args.workers,
                           progress=progress)
    except OSError as error:
        print(f'rtht tune: {error.filename}: {error.strerror}', file=sys.stderr)
        return EXIT_CONFIG
    except RthtError as error:
        print(f'rtht tune: {error}', file=sys.stderr)
        return EXIT_CONFIG
    out = sys.stderr if args.json else sys.stdout
    print(json.dumps(tuning.as_dict(), indent=2) if args.json else tune.describe(tuning))
    if args.plot is not None:
        tune.plot_pareto(tuning, args.plot)
        print(f'figure: {args.plot}', file=out)
    if tuning.gain is None:
        print('rtht tune: no gain of the range finishes the test at every corner', file=sys.stderr)
        if args.write_params is not None:
            print(f'rtht tune: {args.write_params} not written', file=sys.stderr)
        return EXIT_ABORTED
    if args.write_params is not None:
        tuned = {node: dict(values) for node, values in config.items()}
        tuned.setdefault('passivity', {}).update({'b': tuning.gain, 'method': 'paper'})
        header = (f'Tuned by rtht tune: b = {tuning.gain:.6g} N s/(J m) minimises w_s S + w_d D with '
                  f'w_s = {weights.stability:g}, w_d = {weights.distortion:g}\nover b in [{low:g}, {high:g}], '
                  f'worst of {len(tuning.corners)} corners ({tuning.runs} reference runs); the test it was '
                  'tuned on follows.')
        write_params_file(args.write_params, tuned, header=header)
        print(f'params: {args.write_params}', file=out)
    return EXIT_FINISHED


def cmd_benchmark(args: argparse.Namespace) -> int:
    import json

    from rtht_bringup.benchmark import run_benchmark
    from rtht_bringup.launcher import LaunchError

    try:
        result = run_benchmark(args.case, Path(args.out), perturbed=args.perturbed, seed=args.seed, order=args.order,
                               noise=not args.no_noise, gain=args.gain, duration=args.duration,
                               graph=not args.in_process, composed=args.composed, timing=args.timing,
                               sets=args.set or [],
                               progress=None if args.quiet else sys.stderr)
    except ConfigError as error:
        print(f'rtht benchmark: {error}', file=sys.stderr)
        return EXIT_CONFIG
    except LaunchError as error:
        print(f'rtht benchmark: {error}', file=sys.stderr)
        return EXIT_FAILURE
    print(json.dumps(result.as_dict(), indent=2) if args.json else result.describe())
    return EXIT_FINISHED


def cmd_report(args: argparse.Namespace) -> int:
    from rtht_bringup.launcher import LaunchError
    from rtht_bringup.report import write_report

    try:
        if args.comparison_only:
            from rtht_bringup.report import rewrite_comparison

            rewrite_comparison(args.out, quick=args.quick)
        else:
            write_report(args.out, quick=args.quick, reanalyse=args.reanalyse)
    except LaunchError as error:
        print(f'rtht report: {error}', file=sys.stderr)
        return EXIT_FAILURE
    return EXIT_FINISHED


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='rtht', description='Real-time hybrid tests with passivity control.')
    sub = parser.add_subparsers(dest='command', required=True)
    run = sub.add_parser('run', help='start the five nodes, run and record one test')
    run.add_argument('--params', type=Path, action='append',
                     help='ROS params file (the same YAML --params-file takes); repeat to merge, later wins')
    run.add_argument('--set', action='append', metavar='NODE.PARAM=VALUE',
                     help='override one parameter, e.g. rig_sim.actuator.model=delay (NODE * = every node)')
    run.add_argument('--out', type=Path, required=True, help='output directory (bag/, summary.json, logs/)')
    run.add_argument('--overwrite', action='store_true', help='replace the test an existing --out holds')
    run.add_argument('--namespace', default='', help='run the graph in this ROS namespace, e.g. /rig1')
    run.add_argument('--storage', default='sqlite3', choices=('sqlite3', 'mcap'), help='bag storage')
    run.add_argument('--quiet', action='store_true', help='no progress output')
    run.add_argument('--timing', choices=('lockstep', 'realtime'),
                     help='timing.mode of every node (default: the params, else lockstep)')
    run.add_argument('--composed', action='store_true',
                     help='run the four loop nodes in one process (the recorder stays separate); with --link, each '
                          "site's nodes in one process")
    run.add_argument('--link', action='store_true',
                     help='a distributed test: site A (numerical, passivity, recorder) and site B (transfer, '
                          'rig_sim) in namespaces of their own, coupled by the link emulator (link.delay, ...)')
    run.add_argument('--sites', action='store_true',
                     help='run each site on a host of its own: a network namespace per site (needs root)')
    run.add_argument('--site', choices=('A', 'B', 'a', 'b'),
                     help='start one site only, for two machines: each host runs its site with the same params')
    run.add_argument('--view', action='store_true',
                     help='serve a live view of the test for Foxglove (WebSocket; gain and abort from it)')
    run.add_argument('--view-port', type=int, metavar='P', help='port of the live view (default 8765)')
    run.add_argument('--view-host', metavar='H',
                     help='address the live view binds to (default 127.0.0.1; 0.0.0.0 exposes it)')
    run.add_argument('--view-read-only', action='store_const', const=True,
                     help='the live view refuses parameter sets and the abort')
    run.set_defaults(func=cmd_run)
    demo = sub.add_parser('demo', help="the paper's stability experiment (section 5.1) with b = 0, 1, 25")
    demo.add_argument('--out', type=Path, default='runs/demo',
                      help='output directory (its previous demo is replaced once every run has ended)')
    demo.add_argument('--params', type=Path, action='append',
                      help='params file; repeat to merge (default: rig_calibrated.yaml + stability_sweep.yaml)')
    demo.add_argument('--gains', type=float, nargs='+', default=[0.0, 1.0, 25.0], help='passivity gains b')
    demo.add_argument('--set', action='append', metavar='NODE.PARAM=VALUE', help='extra override')
    demo.add_argument('--link', action='store_true',
                      help='the two sites coupled by the link emulator (e.g. --set link.delay=0.002)')
    demo.add_argument('--sites', action='store_true', help='each site on a host of its own (network namespaces)')
    demo.set_defaults(func=cmd_demo)
    bench = sub.add_parser('benchmark', help='the RTHS benchmark (Silva et al. 2020): a partitioning case through the '
                                             'graph, J1-J9 beside the published table')
    bench.add_argument('--case', type=int, default=1, help='partitioning case 1-4 (Table 1; default 1)')
    bench.add_argument('--perturbed', type=int, default=0, metavar='K',
                       help='K runs of the uncertain plant (Table 2) instead of the nominal one; J = their mean')
    bench.add_argument('--seed', type=int, default=0, help='seed of the plant draws and the sensor noise')
    bench.add_argument('--order', choices=('benchmark', 'ours'), default='benchmark',
                       help="step order: the benchmark's Simulink (default) or our loop's (see docs/benchmarks.md)")
    bench.add_argument('--gain', type=float, default=0.0, help='passivity gain b (default 0: the benchmark has none)')
    bench.add_argument('--no-noise', action='store_true', help='leave out the sensor noise')
    bench.add_argument('--duration', type=float, default=41.18, help='seconds of the record to run (default all)')
    bench.add_argument('--set', action='append', metavar='NODE.PARAM=VALUE',
                       help='override the benchmark configuration, e.g. transfer.controller.lead_time=0.004')
    bench.add_argument('--composed', action='store_true', help='the four loop nodes in one process')
    bench.add_argument('--timing', choices=('lockstep', 'realtime'), default='lockstep',
                       help='lockstep (default: the reference numbers, as fast as they go) or realtime (the '
                            "benchmark's 4096 Hz on the wall clock; with --composed, each run's timing printed)")
    bench.add_argument('--in-process', action='store_true',
                       help='the in-process reference loop instead of the graph (same numbers, no ROS)')
    bench.add_argument('--out', type=Path, default='runs/benchmark', help='output directory (replaced)')
    bench.add_argument('--json', action='store_true', help='one JSON object: J1..J9, std, runs, published')
    bench.add_argument('--quiet', action='store_true', help='no progress output')
    bench.set_defaults(func=cmd_benchmark)
    report = sub.add_parser('report', help="re-run the paper's experiments and write REPORT.md")
    report.add_argument('--out', type=Path, default=Path('report'), help='output directory (default report/)')
    report.add_argument('--quick', action='store_true',
                        help='a smoke test of the pipeline: 1-2 s composed runs, three gains, coarse grids')
    report.add_argument('--reanalyse', action='store_true',
                        help="analyse the runs already in OUT/runs (each run's bag and params.yaml) instead of "
                             'running them again: the runs are deterministic, the analyses and the text are redone')
    report.add_argument('--comparison-only', action='store_true',
                        help='redo only the comparison of the passivity controllers (tuned b, PO/PC; reference '
                             'loop, about 10 minutes) in the OUT/REPORT.md a full run wrote')
    report.set_defaults(func=cmd_report)
    ident = sub.add_parser('identify', help='fit G(s) = b0/(s^2 + a1 s + a0) to a recorded sweep')
    ident.add_argument('bag', type=Path, help='bag of the sweep (e.g. rtht run --params identify_sweep.yaml)')
    ident.add_argument('--delay', action='store_true', help='fit a pure delay too')
    ident.add_argument('--band', type=float, nargs=2, default=[0.1, 50.0], metavar=('LOW', 'HIGH'),
                       help='band of the fit-error report (Hz)')
    ident.add_argument('--params-out', type=Path, help='write the inverse-model parameters as a params file')
    ident.add_argument('--plot', type=Path, help='PNG of measured and fitted frequency responses')
    ident.set_defaults(func=cmd_identify)
    calib = sub.add_parser('calibrate', help="fit the rig to the paper's figures (--targets), or calibrate it on "
                                             'recorded Fig. 7 sweeps (exit 3: a target is not met)')
    calib.add_argument('--targets', type=Path, metavar='FILE',
                       help='targets file (calibration_targets.yaml); alone: fit the rig to it in the reference loop; '
                            'with bags: the Fig. 7, 10 and 15 targets they are checked on (default: the paper\'s)')
    calib.add_argument('--workers', type=int, default=2, help='processes of the fit (default 2)')
    calib.add_argument('bags', type=Path, nargs='*', help='bags of recorded sweeps (params.yaml beside each)')
    calib.add_argument('--record', type=Path, metavar='DIR',
                       help='first run the eight sweeps (0.5-2 mm, with and without compensation) into DIR')
    calib.add_argument('--params', type=Path, action='append', help='with --record: the rig to sweep')
    calib.add_argument('--set', action='append', metavar='NODE.PARAM=VALUE', help='with --record: an override')
    calib.add_argument('--duration', type=float, default=50.0, help='sweep duration, 0.1 -> 50 Hz (s)')
    calib.add_argument('--no-fit', action='store_true', help='check the targets only; do not fit the friction')
    calib.add_argument('--friction-law', type=Path, metavar='PARAMS',
                       help="params file whose rig_sim friction law (model, F_S/F_C, v_S, bristles) is fitted "
                            "(default: the recorded rig's own)")
    calib.add_argument('--params-out', type=Path, help='write the calibrated rig as a params file')
    calib.set_defaults(func=cmd_calibrate)
    analyze = sub.add_parser('analyze', help='figures of merit of a recorded test')
    analyze.add_argument('bag', type=Path)
    analyze.add_argument('--params', type=Path, action='append',
                         help='params of the run (default: params.yaml beside the bag)')
    analyze.add_argument('--json', action='store_true', help='machine-readable summary')
    analyze.add_argument('--plots', type=Path, metavar='DIR', help='write PNG figures to DIR')
    analyze.set_defaults(func=cmd_analyze)
    tune_parser = sub.add_parser('tune', help='choose the passivity gain b from weights on stability and distortion '
                                 '(reference runs over the rig\'s uncertainty corners)')
    tune_parser.add_argument('--params', type=Path, action='append', help='params files of the test (rig, specimen, '
                             'excitation)')
    tune_parser.add_argument('--set', action='append', metavar='NODE.PARAM=VALUE')
    tune_parser.add_argument('--weights', nargs=2, default=['1', '1'], metavar=('W_S', 'W_D'),
                             help='weights of stability (max delta_e) and distortion (tracking of the emulated '
                                  'system) (default 1 1)')
    tune_parser.add_argument('--range', nargs=2, default=['0.1', '10000'], metavar=('LOW', 'HIGH'),
                             help='gains searched, N s/(J m) (default 0.1 10000)')
    tune_parser.add_argument('--corners', type=Path, metavar='FILE',
                             help='uncertainty groups (YAML; default: friction, servo kp and kv, specimen k1 and k3, '
                                  'each +-10 %%, 8 corners)')
    tune_parser.add_argument('--no-corners', action='store_true', help='the nominal rig only')
    tune_parser.add_argument('--workers', type=int, default=2, help='processes running the loop (default 2)')
    tune_parser.add_argument('--json', action='store_true',
                             help='the result as JSON on stdout (progress on stderr): b and every candidate')
    tune_parser.add_argument('--plot', type=Path, metavar='PNG', help='Pareto plot: stability against distortion')
    tune_parser.add_argument('--write-params', type=Path, metavar='FILE',
                             help='write the test with the tuned b as a params file for rtht run --params')
    tune_parser.set_defaults(func=cmd_tune)
    margins = sub.add_parser('margins', help='stability boundary of the sampled loop against physical stiffness')
    margins.add_argument('--params', type=Path, action='append', help='params files (actuator model, numerical)')
    margins.add_argument('--set', action='append', metavar='NODE.PARAM=VALUE')
    margins.add_argument('--range', type=float, nargs=2, default=[0.5, 5.0], metavar=('LOW', 'HIGH'),
                         help='physical stiffness range (N/mm)')
    margins.add_argument('--points', type=int, default=91, help='stiffness points of the delay-margin table')
    margins.add_argument('--timing', choices=('lockstep', 'realtime'), default='lockstep',
                         help='the timing mode of the loop (default lockstep)')
    margins.add_argument('--latency', type=float, default=0.0,
                         help='lockstep: extra command latency (s); realtime: the loop latency measured in a run '
                              '(s; rtht analyze and summary.json give it), whole periods of it delay the loop')
    margins.add_argument('--describing-function', action='store_true',
                         help='friction included: the limit cycle an oscillation at the hybrid resonance reaches along '
                              'the drive (the excitation of the params; none: the Fig. 16a drive) and the '
                              'amplitude-dependent boundary of the b = 0 sweep (harmonic balance on the rig core)')
    margins.add_argument('--amplitudes', type=float, nargs=3, default=[0.02, 20.0, 13], metavar=('LOW', 'HIGH', 'N'),
                         help='--describing-function: N oscillation amplitudes, log-spaced over LOW-HIGH (mm)')
    margins.add_argument('--no-sweep-boundary', action='store_true',
                         help='--describing-function: leave out the b = 0 sweep boundary (the slower half)')
    margins.add_argument('--link', action='store_true',
                         help='lockstep: the sites coupled by the link emulator (adds 2 link.delay of loop delay)')
    margins.add_argument('--json', action='store_true', help='machine-readable output (SI units)')
    margins.add_argument('--plot', type=Path, help='PNG of delay margin against stiffness')
    margins.set_defaults(func=cmd_margins)
    from rtht_bringup import param

    param.add_parser(sub)
    return parser


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """The subcommands of ``parser`` by name (empty for a parser without)."""
    for action in parser._actions:  # noqa: SLF001 - argparse keeps them nowhere public
        if isinstance(action, argparse._SubParsersAction):  # noqa: SLF001
            return dict(action.choices)
    return {}


def unknown_option(parser: argparse.ArgumentParser, argv: list[str]) -> tuple[argparse.ArgumentParser, str] | None:
    """The first ``--option`` of ``argv`` that the (sub)command it belongs to does not take, with a
    did-you-mean (argparse's own message names only the option, and only after every other error):
    the parser to report it and the message; None when every option is known. An abbreviation
    argparse accepts (a prefix of an option) is known."""
    import difflib

    current = parser
    for token in argv:
        if token == '--':
            break
        commands = _subparsers(current)
        if not token.startswith('-') and token in commands:
            current = commands[token]
            continue
        if not token.startswith('--'):
            continue
        name = token.split('=', 1)[0]
        options = [option for action in current._actions for option in action.option_strings  # noqa: SLF001
                   if option.startswith('--')]
        if not any(option.startswith(name) for option in options):
            close = difflib.get_close_matches(name, options, n=1, cutoff=0.6)
            return current, f'unrecognized option {name}' + (f' (did you mean {close[0]}?)' if close else '')
    return None


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``rtht``."""
    parser = build_parser()
    unknown = unknown_option(parser, list(sys.argv[1:] if argv is None else argv))
    if unknown is not None:
        unknown[0].error(unknown[1])  # usage and the message on stderr, exit 2
    args = parser.parse_args(argv)
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        # Started as a shell script's background job (``cmd &`` without job control ignores SIGINT): the
        # nodes handle SIGINT all the same (``rtht_common.process.run_nodes``), so this process must too, or
        # a SIGINT to the group stops them while it takes their exit for a fault (seen in a CI-like run).
        signal.signal(signal.SIGINT, signal.default_int_handler)
    for key, value in vars(args).items():  # every path printed (and in summary.json) is absolute
        if isinstance(value, Path):
            setattr(args, key, value.absolute())
        elif isinstance(value, list) and value and all(isinstance(item, Path) for item in value):
            setattr(args, key, [item.absolute() for item in value])
    return int(args.func(args))


def run() -> NoReturn:
    """``rtht`` as a process (``<prefix>/bin/rtht``, ``ros2 run rtht_bringup rtht``): :func:`main`, then the
    process ends at once (:func:`rtht_common.exiting.exit_process`: not the middleware's teardown)."""
    from rtht_common.exiting import exit_process

    exit_process(main())


if __name__ == '__main__':
    run()
