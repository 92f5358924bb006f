"""The Python stacks of a hung child process (pure: no rclpy).

A child started with ``PYTHONFAULTHANDLER=1`` prints every thread's Python stack on SIGABRT, even while
one of its threads holds the GIL in C++ (faulthandler reads the frames itself). The ros2cli test tier
and ``bench/teardown_livelock.py`` use this to tell where a process that never returned was.
"""

from __future__ import annotations

import signal
import subprocess


def abort_for_stacks(process: subprocess.Popen[str], *, timeout: float = 10.0) -> tuple[str, str]:
    """SIGABRT ``process`` (its text pipes open) and return its ``(stdout, stderr)``, the stacks in stderr;
    killed if it has not died ``timeout`` s later."""
    process.send_signal(signal.SIGABRT)
    try:
        return process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        return process.communicate()


def innermost_frame(stacks: str) -> str | None:
    """The first ``File ...`` line faulthandler printed for the current (main) thread, or None."""
    current = stacks.split('Current thread', 1)
    if len(current) < 2:
        return None
    frames = [line.strip() for line in current[1].splitlines()[1:] if line.strip().startswith('File ')]
    return frames[0] if frames else None
