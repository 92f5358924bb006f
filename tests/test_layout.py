"""The layout keeps the design: which package may import which, pure cores, no import cycles.

Read from the sources (every ``import``, including those inside functions, which is where
cycles used to hide), not from what happens to be importable.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / 'src'
NODE_PACKAGES = ('rtht_numerical', 'rtht_transfer', 'rtht_rig_sim', 'rtht_passivity', 'rtht_link', 'rtht_view',
                 'rtht_rig_driver')
ROS = ('rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'rtht_msgs')
#: The modules of rtht_common that are pure maths or declarations (no ROS at all).
PURE_COMMON = ('errors', 'params', 'second_order', 'lockstep', 'step', 'topics', 'discovery', 'cdr')
#: What each package may import among ours (besides itself).
ALLOWED = {
    'rtht_common': {'rtht_msgs'},
    **{package: {'rtht_common', 'rtht_msgs'} for package in NODE_PACKAGES},
    'rtht_analysis': {'rtht_common', 'rtht_msgs', *NODE_PACKAGES},
    'rtht_bringup': {'rtht_common', 'rtht_msgs', 'rtht_analysis', *NODE_PACKAGES},
}


def _modules(package: str) -> Iterator[tuple[str, Path]]:
    root = SRC / package / package
    for path in sorted(root.rglob('*.py')):
        relative = path.relative_to(root).with_suffix('')
        parts = [p for p in relative.parts if p != '__init__']
        yield '.'.join([package, *parts]), path


def _imports(path: Path) -> set[str]:
    """Every module a file imports (absolute names), at module level or inside functions."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f'{node.module}.{alias.name}' for alias in node.names)
    return found


def _top(name: str) -> str:
    return name.split('.', 1)[0]


@pytest.mark.parametrize('package', sorted(ALLOWED))
def test_packages_import_only_the_layers_below_them(package: str) -> None:
    ours = set(ALLOWED) | {'rtht_msgs'}
    for module, path in _modules(package):
        for name in _imports(path):
            top = _top(name)
            if top in ours and top != package:
                assert top in ALLOWED[package], f'{module} imports {name}: {package} may not import {top}'


def test_the_analysis_package_imports_no_rclpy() -> None:
    for module, path in _modules('rtht_analysis'):
        ros = sorted(name for name in _imports(path) if _top(name) in ('rclpy', 'rcl_interfaces'))
        assert not ros, f'{module} imports {ros}'


def test_cores_are_pure_only_the_nodes_touch_ros() -> None:
    for package in NODE_PACKAGES:
        for module, path in _modules(package):
            if module.endswith('.node'):
                continue
            ros = sorted(name for name in _imports(path) if _top(name) in ROS)
            assert not ros, f'{module} is a core and imports {ros}'
    for name in PURE_COMMON:
        path = SRC / 'rtht_common' / 'rtht_common' / f'{name}.py'
        ros = sorted(each for each in _imports(path) if _top(each) in ROS)
        assert not ros, f'rtht_common.{name} is pure and imports {ros}'


def test_no_node_imports_another_nodes_package() -> None:
    for package in NODE_PACKAGES:
        for module, path in _modules(package):
            others = sorted({_top(name) for name in _imports(path)} & (set(NODE_PACKAGES) - {package}))
            assert not others, f'{module} imports {others}'


def test_no_import_cycles_between_our_modules() -> None:
    graph: dict[str, set[str]] = {}
    for package in ALLOWED:
        for module, path in _modules(package):
            graph[module] = set()
            for name in _imports(path):
                # `from a.b import c` names module a.b (and a.b.c when c is a module).
                candidates = [name, name.rsplit('.', 1)[0]]
                graph[module].update(c for c in candidates if c != module)
    graph = {module: {d for d in deps if d in graph and d != module} for module, deps in graph.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(module: str) -> None:
        state[module] = 1
        stack.append(module)
        for dependency in sorted(graph[module]):
            if state.get(dependency) == 1:
                cycle = stack[stack.index(dependency):] + [dependency]
                raise AssertionError('import cycle: ' + ' -> '.join(cycle))
            if dependency not in state:
                visit(dependency)
        stack.pop()
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module)


def test_unit_tests_next_to_the_packages_need_no_ros() -> None:
    """The unit tier (src/<pkg>/test) runs without rclpy; node and graph tests live in tests/."""
    for path in sorted(SRC.glob('*/test/*.py')):
        ros = sorted(name for name in _imports(path) if _top(name) in ROS)
        assert not ros, f'{path.relative_to(SRC)} imports {ros}: it belongs in tests/'
