"""The launcher's wait for the recorder after the test: as long as the bag grows, never for a hung one."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

from rtht_bringup.processes import wait_while_recording


def test_a_recorder_still_writing_its_backlog_is_waited_for_beyond_the_quiet_time(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    bag.mkdir()
    # writes for 3 s, more than the 1 s of quiet allowed, but never 1 s without writing
    writer = subprocess.Popen(['sh', '-c', f'for i in 1 2 3 4 5 6 7 8 9 10; do echo x >> {bag}/f.db3; '
                                           'sleep 0.3; done'])
    started = time.monotonic()
    assert wait_while_recording(writer, bag, quiet=1.0)
    assert writer.returncode == 0 and time.monotonic() - started > 2.0


def test_a_recorder_that_writes_nothing_is_given_up_after_the_quiet_time(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    bag.mkdir()
    hung = subprocess.Popen(['sleep', '60'])
    try:
        started = time.monotonic()
        assert not wait_while_recording(hung, bag, quiet=1.0)
        assert hung.poll() is None and time.monotonic() - started < 30.0
    finally:
        hung.kill()
        hung.wait()
