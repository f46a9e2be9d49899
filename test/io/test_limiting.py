"""``io/limiting.py`` without the pipeline: whose counters it reads, and a bag without the
emulator's diagnostics (the pipeline case: test/analysis/test_limiting_pipeline.py)."""

from __future__ import annotations

import numpy as np

from stewart_emulator.io.bag import BagWriter
from stewart_emulator.io.limiting import Limiting, emulator_status, recording_limiting


def test_the_emulator_of_the_setpoints_namespace_is_read():
    series = {"stewart_emulator: a/emulator_node": "a", "stewart_emulator: b/emulator_node": "b",
              "stewart_emulator: a/imu_node": "imu"}
    assert emulator_status(series, "/a/stewart/setpoint") == "a"
    assert emulator_status(series, "/b/stewart/setpoint") == "b"
    assert emulator_status(series, "/other/topic") is None  # two emulators, neither named
    one = {"stewart_emulator: emulator_node": "x", "stewart_emulator: command_node": "c"}
    assert emulator_status(one, "/stewart/setpoint") == "x"
    assert emulator_status(one, "/my/setpoints") == "x"  # the bag's one emulator
    assert emulator_status({"stewart_emulator: imu_node": "i"}) is None


def test_an_imported_log_without_diagnostics_says_nothing(tmp_path):
    """No emulator status in the bag: unknown (None), not zero."""
    stamps = 1_700_000_000_000_000_000 + np.arange(50, dtype=np.int64) * 10_000_000
    with BagWriter(tmp_path / "bag") as w:
        w.write_series("/stewart/setpoint", "geometry_msgs/msg/PoseStamped", stamps,
                       np.tile([0, 0, 0, 0, 0, 0, 1.0], (50, 1)), "world")
    assert recording_limiting(tmp_path / "bag") is None


def test_the_line_and_the_json():
    lim = Limiting("out/bag", 61, 1400, {"acceleration": 61, "velocity": 12})
    assert lim.text().startswith("out/bag: the emulator's motion limits held the motion back "
                                 "on 61 of 1400 ticks (4.4 %) while the signal ran "
                                 "(acceleration 61, velocity 12): ")
    assert lim.to_json() == {"bag": "out/bag", "limited_ticks": 61, "ticks": 1400,
                             "share": 61 / 1400, "reasons": {"acceleration": 61,
                                                             "velocity": 12}}
    assert Limiting("b", 0, 0).to_json()["share"] is None
