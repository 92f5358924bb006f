"""What a short ``rtht run`` costs from the command to its summary, against an earlier commit's, back to back.

A 1 s test (the default sine, lockstep) is mostly start and end: the processes' imports and DDS
participants, the handshake, each process's exit, the merge of the bag's parts and the summary's read
of the bag. The suite runs a few hundred such tests. This times ``rtht run`` (wall seconds, the
command's whole life) of this tree and of a worktree of ``BASELINE`` (818977c, before the composed
node started its publisher process first, before each process exited without the middleware's
teardown, and before the summary read the bag with ``rtht_common.cdr``), alternately, composed and a
process a node; it prints the median of each and their ratio. The baseline's workspace is built
once, with this tree's ``.venv``.

Usage: scripts/env.sh python bench/run_cost.py [--rounds K] [--baseline COMMIT]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from step_cost import worktree

ROOT = Path(__file__).resolve().parents[1]
BASELINE = '818977c'
TEST = ['--set', 'numerical.duration=1', '--set', 'numerical.excitation.type=sine',
        '--set', 'numerical.excitation.amplitude=10.0', '--set', 'numerical.excitation.frequency=5.0']
MODES = {'composed': ['--composed'], 'a process a node': []}


def built(tree: Path) -> Path:
    """``tree`` with its workspace built (colcon, once), on this tree's ``.venv``. The build writes the ``rtht``
    wrapper of the venv it uses (``.venv/bin/rtht``, scripts/build.sh): this tree's is put back after it."""
    if tree != ROOT and not (tree / 'install' / '.built').is_file():
        venv = tree / '.venv'
        if not venv.exists():
            venv.symlink_to(ROOT / '.venv')
        wrapper = ROOT / '.venv' / 'bin' / 'rtht'
        own = wrapper.read_bytes() if wrapper.is_file() else None
        print(f'building {tree} (once)', flush=True)
        try:
            subprocess.run(['make', '-C', str(tree), 'build'], check=True, capture_output=True)
        finally:
            if own is not None:
                wrapper.write_bytes(own)
    return tree


def run_seconds(tree: Path, options: list[str]) -> float:
    """Wall seconds of one ``rtht run`` of ``tree``'s workspace (its whole life, through its exit)."""
    with tempfile.TemporaryDirectory(prefix='rtht-run-cost-') as out:
        started = time.monotonic()
        # The tree's own ``rtht`` by its path: inside an environment already sourced, ``rtht`` on the PATH is the
        # venv's wrapper, which runs one tree's whatever tree sourced it.
        rtht = tree / 'install' / 'rtht_bringup' / 'bin' / 'rtht'
        done = subprocess.run([str(tree / 'scripts' / 'env.sh'), str(rtht), 'run', *TEST, *options, '--out',
                               str(Path(out) / 'run')], capture_output=True, text=True, check=False)
        seconds = time.monotonic() - started
    if done.returncode != 0:
        raise SystemExit(f'{tree}: rtht run {" ".join(options)} failed: {done.stderr.strip()[-500:]}')
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rounds', type=int, default=5)
    parser.add_argument('--baseline', default=BASELINE)
    args = parser.parse_args()
    trees = {'baseline': built(worktree(args.baseline)), 'this tree': ROOT}
    times: dict[tuple[str, str], list[float]] = {(mode, name): [] for mode in MODES for name in trees}
    for _ in range(args.rounds):  # alternately, so that a busy minute weighs on both
        for mode, options in MODES.items():
            for name, tree in trees.items():
                times[mode, name].append(run_seconds(tree, options))
    print(f'rtht run of a 1 s lockstep test, command to exit, median of {args.rounds} runs each, alternately:')
    for mode in MODES:
        medians = {name: statistics.median(times[mode, name]) for name in trees}
        for name in trees:
            spread = ', '.join(f'{value:.2f}' for value in sorted(times[mode, name]))
            print(f'  {mode:16} {name:9}: {medians[name]:.2f} s (runs: {spread})')
        print(f'  {mode:16} this tree / baseline {args.baseline}: {medians["this tree"] / medians["baseline"]:.2f}x')


if __name__ == '__main__':
    main()
