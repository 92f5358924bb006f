"""``rtht demo``: the stability experiment of paper section 5.1 through the node graph.

Cubic specimen, the calibrated rig (``rig_calibrated.yaml``: a servo and LuGre friction fitted to
the paper's figures by ``rtht calibrate --targets``), 15 N sweep 0.1 -> 50 Hz over 50 s, run once per
passivity gain (default b = 0, 1, 25 N s/(J m)). Prints a table (outcome and
reason, peak |x_P|, max delta_e, wall time) and writes the bags, the summaries and
``stability.png`` (x_P and delta_e against time for each run) under ``--out``.

The runs are written beside ``--out`` (``<out>.new``) and replace the previous demo's runs and figure
only once every run has ended, so a demo interrupted by Ctrl-C leaves the previous one whole (and
says so); the next demo starts its own ``<out>.new`` afresh.
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from pathlib import Path

from rtht_analysis.bag import read_test_bag
from rtht_bringup.config import load_config
from rtht_bringup.launcher import LaunchError, RunResult, run_test


def _label(gain: float) -> str:
    return f'b_{gain:g}'.replace('.', 'p')


def run_outcome(gain: float, summary: dict, wall_time: float) -> str:
    """The line the demo prints as a run ends: its outcome, where and why, and how long it took."""
    steps = summary.get('steps', 0)
    reason = f': {summary["reason"]}' if summary.get('reason') else ''
    return (f'b = {gain:g} N s/(J m): {summary["outcome"]} after {steps} steps{reason} '
            f'(peak |x_P| {1e3 * summary["peak_abs_x_physical"]:.2f} mm; {wall_time:.1f} s)')


def plot_runs(runs: list[tuple[float, RunResult]], path: Path) -> None:
    """x_P and delta_e against time, one line per gain."""
    from rtht_analysis.plotting import pyplot, save

    figure, (top, bottom) = pyplot().subplots(2, 1, figsize=(10, 7), sharex=True)
    for gain, result in runs:
        bag = read_test_bag(result.bag)
        feedback, energy = bag.traces['physical_feedback'], bag.traces['energy']
        t0 = int(feedback['stamp'][0]) if feedback['stamp'].size else 0
        outcome = result.summary['outcome']
        label = f'b = {gain:g} N s/(J m) ({outcome})'
        top.plot((feedback['stamp'] - t0) * 1e-9, feedback['x'] * 1e3, lw=0.6, label=label)
        bottom.plot((energy['stamp'] - t0) * 1e-9, energy['delta_e'], lw=0.8, label=label)
    top.set_ylabel('x_P (mm)')
    top.set_title('Cubic specimen, calibrated rig, 15 N sweep 0.1-50 Hz over 50 s (paper section 5.1)')
    top.legend(loc='upper left', fontsize=8)
    bottom.set_ylabel('delta_e = e_P - e_N (J)')
    bottom.set_xlabel('time (s)')
    bottom.legend(loc='upper left', fontsize=8)
    save(figure, [top, bottom], path, dpi=120)


def run_demo(*, params: Sequence[Path], out: Path, gains: list[float], sets: list[str], clean: bool = True,
             link: bool = False, sites: bool = False) -> int:
    """Run the demo; return 0 when every run produced a bag and a summary."""

    runs: list[tuple[float, RunResult]] = []
    out = Path(out).absolute()
    staging = out.with_name(f'{out.name}.new')
    if staging.exists():
        print(f'removing {staging} (an unfinished demo)', flush=True)
        shutil.rmtree(staging)
    staging.mkdir(parents=True)
    try:
        for gain in gains:
            config = load_config(params, [*sets, f'passivity.b={gain!r}'], link=link)
            run_dir = staging / _label(gain)
            print(f'running b = {gain:g} N s/(J m) -> {run_dir}', flush=True)
            result = run_test(config, run_dir, label=f'b = {gain:g}', link=link, sites=sites)
            runs.append((gain, result))
            print(run_outcome(gain, result.summary, result.wall_time), flush=True)
    except (LaunchError, KeyboardInterrupt):
        kept = f'{out} still holds the previous demo, whole' if _demo_entries(out) else f'{out} is unchanged'
        print(f'demo interrupted: {kept}; the runs of this one are in {staging}', flush=True)
        raise
    plot_runs(runs, staging / 'stability.png')
    runs = [(gain, _moved(result, staging, out)) for gain, result in runs]
    _replace(staging, out, clean=clean)
    figure = out / 'stability.png'
    print()
    print(f'{"b (N s/(J m))":>14} | {"outcome":8} | {"peak |x_P| (mm)":>15} | {"max delta_e (J)":>15} | '
          f'{"wall (s)":>8} | reason')
    print('-' * 100)
    for gain, result in runs:
        s = result.summary
        print(f'{gain:>14g} | {s["outcome"]:8} | {1e3 * s["peak_abs_x_physical"]:>15.2f} | '
              f'{s["max_delta_e"]:>15.4g} | {result.wall_time:>8.1f} | {s["reason"] or "-"}')
    _print_linear_boundary(params, sets, link=link)
    print(f'\nbags and summaries under {out}/, figure {figure}')
    return 0


def _demo_entries(folder: Path) -> list[Path]:
    """What a demo writes in ``folder``: its runs (``b_*`` folders) and its figure."""
    if not folder.is_dir():
        return []
    return sorted(path for path in folder.iterdir() if (path.is_dir() and path.name.startswith('b_'))
                  or path.name == 'stability.png')


def _replace(staging: Path, out: Path, *, clean: bool) -> None:
    """Put the finished demo of ``staging`` in ``out``: the previous demo's runs and figure go (``clean``)
    or stay where the new one has none; anything else in ``out`` stays."""
    out.mkdir(parents=True, exist_ok=True)
    previous = _demo_entries(out)
    if previous and clean:
        print(f'replacing the previous demo in {out} ({", ".join(path.name for path in previous)})', flush=True)
    for entry in previous:
        if clean or (staging / entry.name).exists():
            shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
    for entry in _demo_entries(staging):
        entry.rename(out / entry.name)
    shutil.rmtree(staging)


def _moved(result: RunResult, staging: Path, out: Path) -> RunResult:
    """``result`` as it will be in ``out``: its paths, and those its summary and params file name."""
    import dataclasses

    run_dir = result.out
    for name in ('summary.json', 'params.yaml'):
        path = run_dir / name
        if path.exists():
            path.write_text(path.read_text().replace(str(staging), str(out)))
    moved = out / run_dir.relative_to(staging)
    summary = {**result.summary, **({'bag': str(result.summary['bag']).replace(str(staging), str(out))}
                                    if result.summary.get('bag') else {})}
    return dataclasses.replace(result, summary=summary, out=moved,
                               bag=None if result.bag is None else moved / Path(result.bag).relative_to(run_dir),
                               logs={name: moved / Path(log).relative_to(run_dir) for name, log in result.logs.items()})


def _print_linear_boundary(params: Sequence[Path], sets: list[str], *, link: bool = False) -> None:
    """Where the sampled loop of this configuration loses stability (``rtht margins``; paper: 2.4 N/mm, 8 mm)."""
    from rtht_analysis.margins import margins_table

    table = margins_table(load_config(params, sets), low=100.0, high=20000.0, points=2, link=link)
    print(f'\nstability boundary of the sampled loop (b = 0, rtht margins): {table.boundary_sentence()}')
