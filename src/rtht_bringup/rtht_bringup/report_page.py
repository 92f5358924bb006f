"""``docs/paper-results.md``: the table of our figures beside the paper's, from ``report/REPORT.md`` (pure).

``rtht report`` writes ``report/REPORT.md`` from the runs it makes (about half an hour); this
page is its table and discussion, cut out as they are: ``python -m rtht_bringup.report_page
report/REPORT.md > docs/paper-results.md``; ``--comparison`` cuts the comparison of the passivity
controllers instead (``docs/passivity-comparison.md``). A test fails when the page is not what this prints
from the report in the repository, so neither is typed by hand.
"""

from __future__ import annotations

import sys
from pathlib import Path

HEADER = """# The paper's experiments re-run: our figures beside the paper's

Generated from [report/REPORT.md](../report/REPORT.md) (`rtht report`, every figure measured on
runs through the node graph) by `python -m rtht_bringup.report_page report/REPORT.md`; a test
checks this page is current. The rig is `rig_calibrated.yaml`
([calibration](identification-and-calibration.md)); the report has the figures, the runs and the
describing-function tables behind each row.
"""

#: The report's sections this page carries: the table and the discussion under it.
FIRST, LAST = "## Our figures beside the paper's", '## Fig. 7: actuator with the specimen'


def results_page(report: str) -> str:
    """The page: :data:`HEADER` and the report's text from :data:`FIRST` up to :data:`LAST`."""
    start, end = report.find(FIRST), report.find(LAST)
    if start < 0 or end < start:
        raise ValueError(f'not a report written by rtht report: no "{FIRST}" section before "{LAST}"')
    body = report[start:end].rstrip('\n').replace('](figures/', '](../report/figures/')
    return HEADER + '\n' + body.replace(FIRST, '## The table', 1) + '\n'


COMPARISON_HEADER = """# Passivity control without trial and error: the controllers compared

Generated from [report/REPORT.md](../report/REPORT.md) (`rtht report`) by
`python -m rtht_bringup.report_page --comparison report/REPORT.md`; a test checks this page is
current. How to tune b for your own test and how PO/PC works: [passivity-tuning.md](passivity-tuning.md).
"""

#: The report's comparison section (to the end of the report, or the next section).
COMPARISON = '## Passivity control without trial and error'


def comparison_page(report: str) -> str:
    """The page: :data:`COMPARISON_HEADER` and the report's comparison section as it is."""
    start = report.find(COMPARISON)
    if start < 0:
        raise ValueError(f'not a report written by rtht report: no "{COMPARISON}" section')
    end = report.find('\n## ', start + len(COMPARISON))
    body = report[start:end if end >= 0 else len(report)].rstrip('\n').replace('](figures/', '](../report/figures/')
    body = body.split('\n', 1)[1].replace('\n### ', '\n## ')
    return COMPARISON_HEADER + body + '\n'


if __name__ == '__main__':
    arguments = sys.argv[1:]
    page = comparison_page if arguments[:1] == ['--comparison'] else results_page
    arguments = arguments[1:] if page is comparison_page else arguments
    sys.stdout.write(page(Path(arguments[0] if arguments else 'report/REPORT.md').read_text()))
