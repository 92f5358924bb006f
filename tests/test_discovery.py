"""Fast DDS takes the toolkit's discovery profile as the tests (and ``rtht run``) give it.

The profile is read when a process creates its first participant; a file Fast DDS cannot parse
is reported (an ``XMLPARSER Error`` line, which Fast DDS logs on stdout) and ignored, so the check
is that a node started with it prints no such line, and that a broken profile does (the check can
fail).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rtht_common.discovery import PROFILE, PROFILES_VARIABLE

pytestmark = pytest.mark.graph

NODE = '''
import rclpy
rclpy.init()
node = rclpy.create_node("profile_probe")
node.create_publisher(__import__("std_msgs.msg", fromlist=["String"]).String, "probe", 10)
rclpy.spin_once(node, timeout_sec=0.2)
node.destroy_node()
rclpy.try_shutdown()
print("created")
'''


def _start_a_node(profile: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, PROFILES_VARIABLE: str(profile)}
    return subprocess.run([sys.executable, '-c', NODE], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, timeout=60)


def test_the_tests_run_with_the_toolkit_profile() -> None:
    assert os.environ.get(PROFILES_VARIABLE) == str(PROFILE)


def test_fast_dds_reads_the_profile_without_an_error() -> None:
    result = _start_a_node(PROFILE)
    assert result.returncode == 0 and 'created' in result.stdout, result.stdout
    assert 'XMLPARSER' not in result.stdout and 'Error' not in result.stdout, result.stdout


def test_a_profile_fast_dds_cannot_parse_is_reported(tmp_path: Path) -> None:
    broken = tmp_path / 'broken.xml'
    broken.write_text(PROFILE.read_text().replace('<nanosec>200000000</nanosec>', '<nanosec>soon</nanosec>'))
    result = _start_a_node(broken)
    assert 'XMLPARSER' in result.stdout and 'broken.xml' in result.stdout, (result.returncode, result.stdout)
