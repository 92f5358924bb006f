"""What ``rtht run`` leaves: ``summary.json`` from the bag, and the :class:`RunResult` it returns."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rtht_analysis.bag import read_test_bag, summarise_bag


class LaunchError(RuntimeError):
    """A node could not be started or died; the message names it and says why."""


@dataclass
class RunResult:
    """What :func:`run_test` leaves: the summary (also in ``summary.json``) and paths."""

    summary: dict[str, Any]
    out: Path
    bag: Path | None
    wall_time: float
    logs: dict[str, Path] = field(default_factory=dict)


def write_summary(out: Path, bag: Path, wall: float, **overrides: Any) -> dict[str, Any]:
    """Summarise ``bag`` into ``out/summary.json`` (``overrides`` replace computed fields)."""
    from rtht_analysis.bag import BagError

    try:
        summary = summarise_bag(read_test_bag(bag))
    except BagError as error:
        raise LaunchError(f'the test ran but its bag cannot be summarised: {error}') from error
    summary.update(overrides, wall_time_s=round(wall, 3), bag=str(bag))
    (out / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    return summary


def site_result(out: Path, final: Any, wall: float, logs: dict[str, Path]) -> RunResult:
    """``summary.json`` of a site without the recorder: the outcome its nodes were told."""
    outcome = 'finished' if final is not None and final.state == 2 else 'aborted'
    reason = '' if outcome == 'finished' else (f'{final.node}: {final.reason}' if final is not None else '')
    summary = {'outcome': outcome, 'reason': reason, 'steps': int(final.step) if final is not None else 0,
               'site': 'b', 'bag': None, 'wall_time_s': round(wall, 3),
               'note': 'the bag is recorded at site A (rtht run --site A)'}
    (out / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    return RunResult(summary=summary, out=out, bag=None, wall_time=wall, logs=logs)
