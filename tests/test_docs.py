"""The documentation holds: its links resolve, the README stays a page to start from, and the
stability figures the pages quote are what the loop model computes for the configuration named."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from rtht_analysis.margins import margins_table

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]
SERVO = {'rig_sim': {'actuator.model': 'servo'}}


def test_the_readme_is_a_page_to_start_from() -> None:
    lines = (ROOT / 'README.md').read_text().splitlines()
    assert len(lines) <= 200
    for command in ('make demo', 'make test', 'examples/first_test.yaml', 'ros2 param set /passivity b'):
        assert any(command in line for line in lines), command
    for page in ('running-tests', 'real-time', 'distributed', 'safety', 'identification-and-calibration', 'analysis',
                 'your-own-structure', 'rig-driver', 'benchmarks', 'tests', 'troubleshooting', 'parameters',
                 'live-view'):
        assert f'(docs/{page}.md)' in '\n'.join(lines), page


@pytest.mark.parametrize('page', PAGES, ids=lambda path: path.name)
def test_every_relative_link_resolves(page: Path) -> None:
    for target in re.findall(r'\]\(([^)#\s]+)(?:#[^)]*)?\)', page.read_text()):
        if target.startswith(('http://', 'https://', 'mailto:')):
            continue
        assert (page.parent / target).exists(), f'{page.name}: {target} does not exist'


def _critical(config: dict, **options: object) -> float:
    table = margins_table(config, low=1000.0, high=2000.0, points=2, **options)  # type: ignore[arg-type]
    assert table.critical is not None
    return table.critical / 1e3


def test_the_boundaries_the_pages_quote_are_the_models() -> None:
    real_time = (ROOT / 'docs' / 'real-time.md').read_text()
    one_period = _critical(SERVO, timing='realtime', latency=0.0011)
    two_more = _critical(SERVO, timing='realtime', latency=0.0025)
    assert f'{one_period:.2f} N/mm for L ≤ 1.1 ms' in real_time
    assert f'{two_more:.2f} N/mm with two periods of' in real_time
    assert one_period == pytest.approx(_critical(SERVO))  # one period of latency is the lockstep loop
    distributed = (ROOT / 'docs' / 'distributed.md').read_text()
    linked = _critical({**SERVO, 'link': {'delay': 0.002}}, link=True)
    assert f'at {linked:.3f} N/mm' in distributed and f'against {_critical(SERVO):.3f} N/mm without the link' \
        in distributed


def _decimals(quoted: str) -> int:
    return len(quoted.split('.')[1]) if '.' in quoted else 0


def test_the_margins_table_of_the_analysis_page_is_the_models() -> None:
    """Every row of the analysis page's table, both columns, at the precision it is quoted, and the
    10 kHz figure beside it."""
    from rtht_bringup.config import load_config, shared_params

    text = (ROOT / 'docs' / 'analysis.md').read_text()
    rows = {'`servo` (node defaults)': SERVO, '`tf2` (paper\'s G(s))': {'rig_sim': {'actuator.model': 'tf2'}},
            '`tf2` at unit static gain (b0 = a0)': {'rig_sim': {'actuator.model': 'tf2',
                                                                 'actuator.tf2.numerator': 61660.0}},
            '`delay` 3 ms': {'rig_sim': {'actuator.model': 'delay'}},
            '`ideal`': {'rig_sim': {'actuator.model': 'ideal'}},
            # the linear model has no friction: the params file as it is
            'calibrated rig (`rig_calibrated.yaml`, friction left out)': load_config(
                [shared_params('rig_calibrated.yaml')], [])}
    for label, config in rows.items():
        cells = re.split(r'(?<!\\)\|', next(row for row in text.splitlines() if row.startswith(f'| {label} |')))
        stiffness, amplitude = cells[2].split()[0], cells[3].split()[-2]
        table = margins_table(config, low=1000.0, high=2000.0, points=2)
        assert table.critical is not None and table.critical_displacement is not None
        assert f'{table.critical / 1e3:.{_decimals(stiffness)}f}' == stiffness, label
        assert f'{table.critical_displacement * 1e3:.{_decimals(amplitude)}f}' == amplitude, label
    fast = _critical({node: {'rate': 10000.0} for node in ('numerical', 'transfer', 'passivity')}
                     | {'rig_sim': {'actuator.model': 'tf2', 'rate': 10000.0}})
    assert f'at 10 kHz ({fast:.3f} N/mm)' in text


def test_the_comparison_page_is_the_reports_comparison() -> None:
    """docs/passivity-comparison.md is report/REPORT.md's comparison of the controllers, as generated."""
    from rtht_bringup.report_page import comparison_page

    report = (ROOT / 'report' / 'REPORT.md').read_text()
    page = (ROOT / 'docs' / 'passivity-comparison.md').read_text()
    assert page == comparison_page(report)
    for experiment in ('Fig. 11 sweep', 'Fig. 13 step', 'Fig. 14 impulse', 'Fig. 16a limit cycle', 'benchmark case 4'):
        assert f'## {experiment}' in page, experiment
    assert '| PO/PC | finished |' in page and '| b = 25 |' in page and '| tuned b = ' in page


def test_the_paper_results_page_is_the_reports_table() -> None:
    """docs/paper-results.md is report/REPORT.md's table and discussion, as generated (not typed)."""
    from rtht_bringup.report_page import results_page

    report = (ROOT / 'report' / 'REPORT.md').read_text()
    assert (ROOT / 'docs' / 'paper-results.md').read_text() == results_page(report)
    for row in ('| Fig. 10 |', '| Fig. 13 | step to 10 mm without passivity control (b = 0) |',
                '| Fig. 16a | limit-cycle reduction at 0.1 Hz, friction |', '| Fig. 16b |', '| Fig. 17c |'):
        assert row in report, row
