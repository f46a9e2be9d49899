"""A ROS domain id Fast DDS refuses (above 232) is refused at start with one line, by every
node's entry point and by the in-process context (issue 26)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from stewart_emulator.errors import ConfigError
from stewart_emulator.ros.executors import ros_context


def test_a_node_refuses_domain_233_in_one_line():
    env = {**os.environ, "ROS_DOMAIN_ID": "233"}
    proc = subprocess.run([sys.executable, "-m", "stewart_emulator.ros.emulator_node"],
                          env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "0..232" in lines[0], proc.stderr


def test_the_in_process_context_refuses_it_before_any_participant():
    with pytest.raises(ConfigError, match="0..232"):
        with ros_context(domain_id=233):
            pass
