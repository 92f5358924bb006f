"""The end of one of the project's processes, without the interpreter's teardown (standard library only)."""

from __future__ import annotations

import atexit
import ctypes
import os
import sys
from typing import NoReturn


def exit_process(code: int) -> NoReturn:
    """End this process with ``code`` once its work is done: its nodes closed, its context shut down,
    every file it wrote closed.

    A process that had a DDS participant spent 0.2-0.5 s after its last line in the middleware's
    static teardown and the interpreter's (measured on this host: a process that made one node and
    shut it down exited 0.24 s after its exit handlers had run, 0.01 s with this), and every graph
    run waited for that at its end, in each of its processes and in ``rtht`` itself. What a normal
    exit does that matters still happens: Python's exit handlers run (``logging``, a coverage
    collector), and Python's and C's output buffers are flushed."""
    try:
        atexit._run_exitfuncs()  # noqa: SLF001 - what a normal exit runs, in its order
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                if stream is not None:
                    stream.flush()
            except (OSError, ValueError):  # a closed or broken pipe: nothing more can be said on it
                pass
        try:
            ctypes.CDLL(None).fflush(None)  # C's stdio (rcutils' console logging)
        except (OSError, AttributeError):
            pass
        os._exit(code)
