"""``test_status`` messages and abort reasons shared by every node."""

from __future__ import annotations

from rtht_common import cdr
from rtht_common.timing import TimingReport


def status_message(*, node: str, state: int, step: int, stamp_nanoseconds: int | None, total_steps: int = 0,
                   reason: str = '', timing_mode: str = '') -> bytes:
    """A ``rtht_msgs/TestStatus`` message as its CDR bytes, which a ``TestStatus`` publisher publishes as they
    are (stamp in ns; None leaves it zero)."""
    return cdr.test_status(stamp_nanoseconds or 0, step=step, total_steps=total_steps, state=state, node=node,
                           reason=reason, timing_mode=timing_mode)


def unexpected(step: int, error: BaseException) -> str:
    """Abort reason for an exception no core anticipated: the step, its type and message."""
    return f'unexpected {type(error).__name__} at step {step}: {error}'


def timing_message(node: str, report: TimingReport, stamp_nanoseconds: int | None,
                   steps: tuple[list[int], list[int]] = ([], [])) -> bytes:
    """A ``rtht_msgs/Timing`` message of a node's :class:`~rtht_common.timing.TimingReport` as its CDR bytes,
    with ``steps``: the steps that overran and that were late since the previous report
    (:meth:`~rtht_common.timing.TimingMonitor.take_steps`)."""
    return cdr.timing(stamp_nanoseconds or 0, node=node, mode=report.mode,
                      values=[getattr(report, name) for name, _ in cdr.TIMING_CODES],
                      overrun_steps=steps[0], late_steps=steps[1])
