"""exit_process: the code, the exit handlers and every buffered line survive the skipped teardown."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

PROGRAM = '''
import atexit, ctypes, sys
from rtht_common.exiting import exit_process
atexit.register(lambda: open(sys.argv[1], 'w').write('handler ran'))
sys.stdout.write('python, unflushed')  # no newline: a pipe holds it in Python's buffer
libc = ctypes.CDLL(None)
libc.setvbuf(ctypes.c_void_p.in_dll(libc, 'stdout'), None, 0, 1 << 16)  # C's stdout fully buffered
libc.printf(b' | c, unflushed')
exit_process(int(sys.argv[2]))
'''


@pytest.mark.parametrize('code', [0, 3])
def test_exit_process_keeps_the_code_the_exit_handlers_and_both_buffers(tmp_path: Path, code: int) -> None:
    marker = tmp_path / 'marker'
    environment = {key: value for key, value in os.environ.items() if key != 'PYTHONUNBUFFERED'}  # buffered
    done = subprocess.run([sys.executable, '-c', PROGRAM, str(marker), str(code)], capture_output=True, text=True,
                          timeout=60, env=environment)
    assert done.returncode == code, done.stderr
    assert marker.read_text() == 'handler ran'
    assert 'python, unflushed' in done.stdout and 'c, unflushed' in done.stdout, done.stdout
