"""The parameter reference, ``docs/parameters.md``, generated from the nodes' declarations (pure).

One source: the :class:`~rtht_common.params.ParamSpec` tuples every node declares its ROS
parameters from. ``python -m rtht_bringup.docs > docs/parameters.md`` writes the page; a test
fails when the page in the repository is not what this prints.
"""

from __future__ import annotations

import sys

from rtht_bringup.config import ALL_NODES
from rtht_common.params import ParamSpec

#: What each node's table is about, where that needs saying.
NODE_NOTES = {
    'numerical': 'the numerical substructure and the loop clock',
    'transfer': 'the transfer system: compensators and the feedback controller',
    'rig_sim': 'the simulated actuator, specimen, sensors and interlocks',
    'passivity': 'the energy observer and the variable damper',
    'recorder': 'the rosbag2 recorder',
    'link': 'distributed tests, `rtht run --link`; `rate`, `timing.*` and `qos.reliability` are taken from the '
            'numerical node\'s unless set for the link',
    'view': 'the live view, `rtht run --view`; a wildcard `*` or `/**` does not reach it, and its `rate` is not '
            'the loop rate',
}

HEADER = """# Parameters

Generated from the nodes' declarations by `python -m rtht_bringup.docs` (a test checks this page
is current). Every parameter is declared with a descriptor (description, unit, range, choices;
structural ones read-only) and validated with the reason shown here: at start-up (the node exits
with code 2 and one line), through `ros2 param set`, in a params file and in `rtht run --set`.
`ros2 param describe /NODE NAME` shows the same text; every constraint (open and one-sided bounds
included) is in its *additional constraints*. **run-time** parameters may change while a test runs
(`ros2 param set`, or the live view); the others are fixed for a test. SI units throughout.
"""


def _constraint(spec: ParamSpec) -> str:
    """The spec's constraint text (what ``ros2 param describe`` shows), typeset for the page."""
    if spec.choices:
        return ' / '.join(spec.choices)
    return spec.constraint_text().replace('>=', '≥').replace('<=', '≤')


def _cell(text: str) -> str:
    return text.replace('|', '\\|').replace('\n', ' ')


def parameter_table(specs: tuple[ParamSpec, ...]) -> list[str]:
    """The Markdown rows of one node's parameters."""
    rows = ['| parameter | default | unit | constraint | run-time | meaning |', '|---|---|---|---|---|---|']
    for spec in specs:
        default = spec.default if isinstance(spec.default, str) else repr(spec.default)
        rows.append(f'| `{spec.name}` | `{default}` | {_cell(spec.unit)} | {_cell(_constraint(spec))} | '
                    f'{"no" if spec.read_only else "yes"} | {_cell(spec.description)} |')
    return rows


def parameter_reference() -> str:
    """The whole page."""
    lines = [HEADER.rstrip('\n')]
    for node, specs in ALL_NODES.items():
        note = NODE_NOTES.get(node)
        lines += ['', f'## `{node}`' + (f' ({note})' if note else ''), '', *parameter_table(specs)]
    return '\n'.join(lines) + '\n'


if __name__ == '__main__':
    sys.stdout.write(parameter_reference())
