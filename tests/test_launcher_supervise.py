"""The launcher's supervision of a running test: what a process that exits tells it (no ROS, fakes)."""

from __future__ import annotations

from typing import Any

import pytest
from rclpy.executors import ExternalShutdownException

from rtht_bringup.launcher import _supervise


class _Exited:
    def __init__(self, code: int | None) -> None:
        self.code = code

    def poll(self) -> int | None:
        return self.code


class _Progress:
    def done(self) -> None:
        pass


class _Watch:
    """A test still running (no final status) whose process did or did not get the Ctrl-C."""

    def __init__(self, *, interrupted: bool) -> None:
        self.final = None
        self.progress = _Progress()
        self._interrupted = interrupted
        self.aborted: list[str] = []

    def spin(self, timeout: float) -> None:
        pass

    def foreign_graph(self, now: bool = False) -> None:
        return None

    def interrupted(self) -> bool:
        return self._interrupted

    def abort(self, reason: str, recorder: Any = None) -> None:
        self.aborted.append(reason)


def _processes(first: str) -> dict[str, Any]:
    """Every node and the recorder, ``first`` listed first; all exited with 0 (as on SIGINT)."""
    names = [first, *(name for name in ('numerical', 'transfer', 'rig_sim', 'passivity', 'recorder') if name != first)]
    return {name: _Exited(0) for name in names}


@pytest.mark.parametrize('first', ['recorder', 'numerical'])
def test_a_ctrl_c_is_an_interruption_whichever_process_is_seen_exiting_first(first: str) -> None:
    """CI: the recorder, which also exits 0 on SIGINT, was seen first and the run was taken for finished
    (its bag then 'incomplete'), not interrupted."""
    with pytest.raises(ExternalShutdownException):
        _supervise(_Watch(interrupted=True), _processes(first), started=0.0, timeout=None)  # type: ignore[arg-type]


def test_a_recorder_that_exits_0_without_a_ctrl_c_saw_the_end_of_the_test() -> None:
    assert _supervise(_Watch(interrupted=False), _processes('recorder'), started=0.0,  # type: ignore[arg-type]
                      timeout=None) is None


def test_a_node_that_exits_0_without_a_ctrl_c_is_the_fault() -> None:
    watch = _Watch(interrupted=False)
    fault = _supervise(watch, _processes('transfer'), started=0.0, timeout=None)  # type: ignore[arg-type]
    assert fault == ('transfer', 'node transfer exited with code 0 before the test ended')
    assert watch.aborted == [fault[1]]
