"""The loop step's cost against an earlier commit's, measured back to back in this run.

The step of the default test (sine excitation, the servo rig with the cubic specimen, b = 25) as the
in-process reference loop runs it -- the cores in the loop's step order, no ROS -- once from this
tree's sources and once from a worktree of ``BASELINE`` (0f5af65, before every compensator was
stepped each sample), alternately, each in a process of its own; the best of each is kept and the
ratio printed (time per step, this tree / baseline). A ratio needs nothing else from the machine:
both run here, now, on the same host.

``--test benchmark`` times the RTHS benchmark's step instead (case 1, nominal plant, with its sensor
noise, at 4096 Hz: the three-storey frame, the 5th-order plant and the sample controller), the step
the moonshot of issue 33 has to fit into a 244 us period; compare it with ``--baseline`` a commit of
your choice (the benchmark came after 0f5af65).

Usage: scripts/env.sh python bench/step_cost.py [--test default|benchmark] [--steps N] [--rounds K]
[--baseline COMMIT]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASELINE = '0f5af65'
#: Timed in the child: the best of three runs of the reference loop after a warm-up run.
CODE = '''
import sys, time
from rtht_analysis.reference import run_reference
steps, test = int(sys.argv[1]), sys.argv[2]
if test == "benchmark":
    import tempfile
    from pathlib import Path
    from rtht_bringup.benchmark import benchmark_config, write_model
    from rtht_rig_sim.plant import BenchmarkPlantParameters
    plant = BenchmarkPlantParameters()
    model = write_model(Path(tempfile.mkdtemp()) / "model.yaml", 1, plant)
    config = benchmark_config(1, model, plant, duration=steps / 4096.0)
else:
    config = {"numerical": {"excitation.type": "sine", "excitation.amplitude": 10.0, "excitation.frequency": 2.0,
                            "duration": steps / 1000.0},
              "passivity": {"b": 25.0}, "rig_sim": {"specimen.model": "cubic"}}
run_reference(config)
best = float("inf")
for _ in range(3):
    started = time.perf_counter()
    run = run_reference(config)
    best = min(best, (time.perf_counter() - started) / run.steps)
assert run.outcome == "finished", run.reason
print(best)
'''
TESTS = {'default': 'default test (sine, servo rig, cubic specimen, b = 25)',
         'benchmark': 'RTHS benchmark (case 1, nominal, with noise, 4096 Hz)'}


def worktree(commit: str) -> Path:
    """A checkout of ``commit`` beside the system's temporary files (made once a commit, then reused: a name
    such as ``HEAD`` is resolved first, so it never reuses another commit's)."""
    commit = subprocess.run(['git', '-C', str(ROOT), 'rev-parse', '--short=12', f'{commit}^{{commit}}'], check=True,
                            capture_output=True, text=True).stdout.strip()
    path = Path('/tmp') / f'rtht-bench-{commit}'
    if not (path / 'src').is_dir():
        subprocess.run(['git', '-C', str(ROOT), 'worktree', 'add', '--detach', '--force', str(path), commit],
                       check=True, capture_output=True)
    return path


def seconds_per_step(tree: Path, steps: int, test: str = 'default') -> float:
    """The best time per step of the reference loop from the pure sources of ``tree``."""
    sources = [str(package) for package in sorted((tree / 'src').iterdir()) if package.is_dir()]
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([*sources, env.get('PYTHONPATH', '')])
    done = subprocess.run([sys.executable, '-c', CODE, str(steps), test], env=env, capture_output=True, text=True,
                          check=False)
    if done.returncode != 0:
        raise SystemExit(f'{tree}: {done.stderr.strip().splitlines()[-1] if done.stderr else done.returncode}')
    return float(done.stdout.split()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--test', choices=sorted(TESTS), default='default')
    parser.add_argument('--steps', type=int, default=10000,
                        help='steps a run (the benchmark at 4096 Hz: its first 5 s are at rest, the same work a step)')
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--baseline', default=BASELINE)
    args = parser.parse_args()
    old = worktree(args.baseline)
    times: dict[str, list[float]] = {'baseline': [], 'this tree': []}
    for _ in range(args.rounds):  # alternately, so that a busy minute weighs on both
        times['baseline'].append(seconds_per_step(old, args.steps, args.test))
        times['this tree'].append(seconds_per_step(ROOT, args.steps, args.test))
    best = {name: min(values) for name, values in times.items()}
    print(f'reference-loop step, {TESTS[args.test]}, {args.steps} steps, best of {args.rounds} rounds x 3 runs:')
    for name, value in best.items():
        spread = ', '.join(f'{1e6 * v:.1f}' for v in times[name])
        print(f'  {name:9}: {1e6 * value:.1f} us a step (rounds: {spread})')
    target = ' (target: at most 1.1x)' if args.test == 'default' else ''
    print(f'  this tree / baseline {args.baseline}: {best["this tree"] / best["baseline"]:.3f}x{target}')


if __name__ == '__main__':
    main()
