"""``docs/paper-results.md``: the table of our figures beside the paper's, from ``report/REPORT.md`` (pure).

``rtht report`` writes ``report/REPORT.md`` from the runs it makes (about half an hour); this
page is its table and discussion, cut out as they are: ``python -m rtht_bringup.report_page
report/REPORT.md > docs/paper-results.md``. A test fails when the page is not what this prints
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


if __name__ == '__main__':
    sys.stdout.write(results_page(Path(sys.argv[1] if len(sys.argv) > 1 else 'report/REPORT.md').read_text()))
