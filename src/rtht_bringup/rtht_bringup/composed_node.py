"""Entry point of ``ros2 run rtht_bringup composed_node`` (:mod:`rtht_bringup.composed`).

It imports only the standard library before it starts the ``loop_publisher`` process: that
process then imports rclpy while this one imports rclpy, numpy and the four nodes, one on each
core, instead of one after the other (it was started once this process's imports were done,
about a second of every composed run's start on this host).
"""

from __future__ import annotations

import os
import subprocess
import sys
from typing import NoReturn


def start_loop_publisher(ros_args: list[str]) -> tuple[subprocess.Popen[bytes], int, int]:
    """Start the ``loop_publisher`` process with ``ros_args``; return it, the write end of the frames' pipe and
    the read end of its report pipe (why the test must end: a second graph's publisher on a loop topic)."""
    read_fd, write_fd = os.pipe()
    report_read, report_write = os.pipe()
    process = subprocess.Popen([sys.executable, '-m', 'rtht_bringup.loop_publisher', '--fd', str(read_fd),
                                '--report-fd', str(report_write), *ros_args], pass_fds=(read_fd, report_write))
    os.close(read_fd)
    os.close(report_write)
    return process, write_fd, report_read


def main(args: list[str] | None = None) -> NoReturn:
    """The composed node's process: its ``loop_publisher`` first, then the nodes."""
    argv = list(sys.argv if args is None else args)
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    publisher, write_fd, report_fd = start_loop_publisher(ros_args)
    from rtht_bringup.composed import run

    run(argv, publisher, write_fd, report_fd)


if __name__ == '__main__':
    main()
