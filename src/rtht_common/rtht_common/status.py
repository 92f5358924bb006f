"""``test_status`` messages and abort reasons shared by every node."""

from __future__ import annotations

from typing import Any

from rtht_common.stamps import to_time_msg
from rtht_common.timing import TIMING_FIELDS, TimingReport


def status_message(*, node: str, state: int, step: int, stamp_nanoseconds: int | None, total_steps: int = 0,
                   reason: str = '', timing_mode: str = '') -> Any:
    """A ``rtht_msgs/TestStatus`` message (stamp in ns; None leaves it zero)."""
    from rtht_msgs.msg import TestStatus

    status = TestStatus(step=step, total_steps=total_steps, state=state, node=node, reason=reason,
                        timing_mode=timing_mode)
    if stamp_nanoseconds is not None:
        status.header.stamp = to_time_msg(stamp_nanoseconds)
    return status


def unexpected(step: int, error: BaseException) -> str:
    """Abort reason for an exception no core anticipated: the step, its type and message."""
    return f'unexpected {type(error).__name__} at step {step}: {error}'


def timing_message(node: str, report: TimingReport, stamp_nanoseconds: int | None,
                   steps: tuple[list[int], list[int]] = ([], [])) -> Any:
    """A ``rtht_msgs/Timing`` message of a node's :class:`~rtht_common.timing.TimingReport`, with
    ``steps``: the steps that overran and that were late since the previous report
    (:meth:`~rtht_common.timing.TimingMonitor.take_steps`)."""
    from rtht_msgs.msg import Timing

    fields = {name: getattr(report, name) for name in TIMING_FIELDS}
    message = Timing(node=node, **fields)
    message.overrun_steps, message.late_steps = list(steps[0]), list(steps[1])
    if stamp_nanoseconds is not None:
        message.header.stamp = to_time_msg(stamp_nanoseconds)
    return message
