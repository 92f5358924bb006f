"""The prefix every node starts behind: SIGINT at its default even where ``rtht run``'s own is ignored."""

from __future__ import annotations

import signal
import subprocess
import sys

from rtht_bringup.processes import orphan_guard

SIGINT_BIT = 1 << (signal.SIGINT - 1)


def _ignored_signals(status: str) -> int:
    line = next(line for line in status.splitlines() if line.startswith('SigIgn:'))
    return int(line.split()[1], 16)


def test_a_node_started_by_a_launcher_that_ignores_sigint_starts_with_it_at_its_default() -> None:
    # The launcher as a script's background job: SIGINT ignored, which exec passes on to every child.
    launcher = ('import signal, subprocess, sys\n'
                'from rtht_bringup.processes import orphan_guard\n'
                'signal.signal(signal.SIGINT, signal.SIG_IGN)\n'
                "read = ['cat', '/proc/self/status']\n"
                'print(subprocess.run(read, capture_output=True, text=True).stdout)\n'
                "print('--')\n"
                'print(subprocess.run([*orphan_guard(), *read], capture_output=True, text=True).stdout)\n')
    bare, guarded = subprocess.run([sys.executable, '-c', launcher], capture_output=True, text=True,
                                   check=True, timeout=60.0).stdout.split('--')
    assert _ignored_signals(bare) & SIGINT_BIT  # what the nodes inherited before
    assert not _ignored_signals(guarded) & SIGINT_BIT


def test_the_prefix_still_execs_the_command() -> None:
    done = subprocess.run([*orphan_guard(), sys.executable, '-c', 'print(6 * 7)'], capture_output=True,
                          text=True, check=True, timeout=60.0)
    assert done.stdout.strip() == '42'
