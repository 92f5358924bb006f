"""The targets of ``rtht tune`` (issue "Passivity control without trial and error"), measured in one run.

On the calibrated rig:

1. the time of one reference run of the 50 s Fig. 11 sweep (b = 1, nominal), the baseline: the
   fastest of two runs before the tunings and two after (this host's speed drifts by tens of %);
2. ``rtht tune`` on that sweep for the weights (1, 1), (10, 1), (1, 10), each with its wall time
   against 60 baseline runs and how many runs it made, and the tuned b stable at every corner;
3. the exhaustive truth: 50 log-spaced gains over 0.1..10000 at every corner (400 runs); each
   tuned b's cost against the grid's minimum for the same weights (target: within 2 %);
4. the Fig. 13 step (10 mm, friction compensation): b tuned with the weights (1, 1) and (0, 1), and
   its 2 % settling time against the best settling time of the 50-gain grid (target: within 5 %).

``--step-only``: item 4 alone; ``--weights W_S W_D``: items 1-3 for those weights only.

Usage: scripts/env.sh python bench/tune_targets.py [--json OUT] [--tunes-only]   (about 45 minutes; the
tunings alone, items 1-2, about 20)
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from rtht_analysis import tune
from rtht_analysis.metrics import step_metrics
from rtht_analysis.reference import run_reference
from rtht_bringup.calibrate import merged
from rtht_bringup.config import load_config, shared_params

WEIGHTS = ((1.0, 1.0), (10.0, 1.0), (1.0, 10.0))
GRID = [float(g) for g in np.geomspace(0.1, 10000.0, 50)]


def progress(text: str) -> None:
    print(f'  {text}', file=sys.stderr, flush=True)


def sweep_test() -> dict:
    return load_config([shared_params('rig_calibrated.yaml'), shared_params('stability_sweep.yaml')], [])


def step_test() -> dict:
    rig = load_config([shared_params('rig_calibrated.yaml')], [])
    force = (1000.0 + 2130.0) * 0.01 + 1.4e6 * 0.01 ** 3  # 10 mm on the emulated system (Fig. 13)
    return merged(rig, {'numerical': {'excitation.type': 'step', 'excitation.amplitude': force, 'duration': 3.0},
                        'rig_sim': {'specimen.model': 'cubic'},
                        'transfer': {'friction_compensation.enabled': True}})


def baseline(sweep: dict) -> float:
    """The time of one reference run of the sweep (b = 1, nominal): the faster of two."""
    times = []
    for _ in range(2):
        started = time.perf_counter()
        run = run_reference(merged(sweep, {'passivity': {'b': 1.0}}))
        times.append(time.perf_counter() - started)
        assert run.outcome == 'finished', run.reason
    return min(times)


def step_target(out: dict) -> None:
    """Item 4: the Fig. 13 step tuned with the weights (1, 1) and (0, 1), each b's 2 % settling time against
    the best of the 50-gain grid (nominal rig)."""
    step = step_test()
    rate = 1000.0

    def settling(gain: float) -> float:
        run = run_reference(merged(step, {'passivity': {'b': gain}}))
        if run.outcome != 'finished':
            return float('inf')
        return step_metrics(run.traces['physical_feedback']['x'], rate).settling_time

    settlings = [(settling(g), g) for g in GRID]
    best_settling, best_gain = min(settlings)
    for w_s, w_d in ((1.0, 1.0), (0.0, 1.0)):
        tuning = tune.tune(step, weights=tune.Weights(w_s, w_d), workers=2, progress=progress)
        tuned_settling = settling(float(tuning.gain))  # type: ignore[arg-type]
        excess = tuned_settling / best_settling - 1.0
        print(f'Fig. 13 step, weights {w_s:g} {w_d:g}: tuned b = {tuning.gain:.4g} ({tuning.runs} runs) settles in '
              f'{tuned_settling:.3f} s; the best of the grid {best_settling:.3f} s at b = {best_gain:.4g}; '
              f'{100 * excess:+.1f} % (target <= 5 %)')
        out[f'step_{w_s:g}_{w_d:g}'] = {'b': tuning.gain, 'settling_s': tuned_settling,
                                        'best_settling_s': best_settling, 'best_b': best_gain, 'excess': excess,
                                        'runs': tuning.runs}


def arguments() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--step-only', action='store_true', help='only the Fig. 13 step target (4)')
    parser.add_argument('--tunes-only', action='store_true', help='only the tunings and their wall time (1, 2)')
    parser.add_argument('--weights', type=float, nargs=2, metavar=('W_S', 'W_D'),
                        help='tune for these weights only, instead of (1, 1), (10, 1), (1, 10)')
    parser.add_argument('--json', metavar='PATH', help='also write the figures to PATH')
    return parser.parse_args()


def main() -> None:
    args = arguments()
    out: dict = {}
    if args.step_only:
        step_target(out)
        _write(out, args.json)
        return
    sweep = sweep_test()
    reference_time = baseline(sweep)
    print(f'one reference run of the 50 s sweep: {reference_time:.2f} s; 60 of them: {60 * reference_time:.1f} s')
    tuned = {}
    chosen_weights = WEIGHTS
    if args.weights is not None:
        chosen_weights = (tuple(args.weights),)
    for w_s, w_d in chosen_weights:
        weights = tune.Weights(w_s, w_d)
        tuning = tune.tune(sweep, weights=weights, workers=2, progress=progress)
        chosen = tuning.chosen()
        assert chosen is not None
        tuned[(w_s, w_d)] = tuning
        print(f'weights {w_s:g} {w_d:g}: b = {tuning.gain:.4g}, cost {chosen.cost(weights):.4f}, stable at all '
              f'{len(chosen.terms)} corners: {chosen.stable()}; {tuning.runs} runs in {tuning.wall:.1f} s = '
              f'{tuning.wall / reference_time:.1f} reference runs (target <= 60)')
        out[f'tune_{w_s:g}_{w_d:g}'] = {'b': tuning.gain, 'cost': chosen.cost(weights), 'runs': tuning.runs,
                                        'wall_s': tuning.wall, 'reference_runs': tuning.wall / reference_time,
                                        'stable_every_corner': chosen.stable(),
                                        'smallest_stable_b': tuning.smallest_stable}
    after = baseline(sweep)
    print(f'one reference run of the 50 s sweep, timed again after the tunings: {after:.2f} s')
    if after < reference_time:
        reference_time = after
        print('  (the faster of the two is the baseline: the ratios below are against it)')
    for (w_s, w_d), tuning in tuned.items():
        print(f'weights {w_s:g} {w_d:g}: {tuning.wall / reference_time:.1f} reference runs')
        out[f'tune_{w_s:g}_{w_d:g}']['reference_runs'] = tuning.wall / reference_time
    out['reference_run_s'] = reference_time
    if args.tunes_only:
        _write(out, args.json)
        return
    started = time.perf_counter()
    grid = tune.grid_costs(sweep, GRID, workers=2, progress=progress)
    print(f'50-gain grid at every corner: {len(grid) * 8} runs in {time.perf_counter() - started:.1f} s')
    for (w_s, w_d), tuning in tuned.items():
        weights = tune.Weights(w_s, w_d)
        best = min(grid, key=lambda c: c.cost(weights))
        cost = tuning.chosen().cost(weights)  # type: ignore[union-attr]
        excess = cost / best.cost(weights) - 1.0
        print(f'weights {w_s:g} {w_d:g}: tuned b = {tuning.gain:.4g} cost {cost:.4f}; grid minimum at b = '
              f'{best.gain:.4g} cost {best.cost(weights):.4f}; tuned is {100 * excess:+.2f} % (target <= 2 %)')
        out[f'grid_{w_s:g}_{w_d:g}'] = {'b': best.gain, 'cost': best.cost(weights), 'excess': excess}
    step_target(out)
    _write(out, args.json)


def _write(out: dict, path: str | None) -> None:
    if path is not None:
        with open(path, 'w') as handle:
            json.dump(out, handle, indent=2)


if __name__ == '__main__':
    main()
