"""Bags: write, read back (ours and rosbags'), survive truncation, clear errors."""

from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from stewart_emulator.errors import BagFormatError
from stewart_emulator.io.bag import BagWriter, list_topics, read_topic, read_topics, schema_text

POSE = "geometry_msgs/msg/PoseStamped"
IMU = "sensor_msgs/msg/Imu"


def make_bag(path, n=2000, seed=0):
    rng = np.random.default_rng(seed)
    stamps = 1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 2_000_000
    pose = rng.normal(size=(n, 6)) * [0.1, 0.1, 0.1, 0.2, 0.2, 0.2]
    imu = np.concatenate([rng.normal(size=(n, 6)), np.tile([0, 0, 0, 1.0], (n, 1))], axis=1)
    with BagWriter(path) as w:
        w.write_series("/p", POSE, stamps, pose, "platform_neutral")
        w.write_series("/i", IMU, stamps, imu, "imu_link")
    return stamps, pose, imu


def test_round_trip_values_and_stamps(tmp_path):
    stamps, pose, imu = make_bag(tmp_path / "b")
    got = read_topics(tmp_path / "b", ["/p", "/i"])
    assert np.allclose(got["/p"].values, pose, atol=1e-12)
    assert np.allclose(got["/i"].values, imu, atol=1e-12)
    assert np.allclose(got["/p"].t_s - got["/p"].t_s[0], (stamps - stamps[0]) * 1e-9, atol=1e-6)
    # (float seconds since the epoch resolve about 0.24 us)
    assert list_topics(tmp_path / "b") == {"/p": POSE, "/i": IMU}
    # a bare .mcap file works too
    mcap = next((tmp_path / "b").glob("*.mcap"))
    assert len(read_topic(mcap, "/p")) == len(stamps)


def test_rosbags_reads_what_we_write(tmp_path):
    stamps, pose, _ = make_bag(tmp_path / "b", n=50)
    ts = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([Path(tmp_path / "b")], default_typestore=ts) as r:
        msgs = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages()
                if c.topic == "/p"]
    assert len(msgs) == 50
    assert msgs[7].pose.position.y == pytest.approx(pose[7, 1])
    assert msgs[7].header.frame_id == "platform_neutral"
    assert msgs[7].header.stamp.nanosec == stamps[7] % 1_000_000_000


def test_truncated_bag_reads_up_to_last_complete_chunk(tmp_path):
    make_bag(tmp_path / "b", n=60000)
    mcap = next((tmp_path / "b").glob("*.mcap"))
    blob = mcap.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(blob[: int(len(blob) * 0.6)])
    ts = read_topic(cut, "/i")  # written after /p, so the cut falls inside it
    assert 1000 < len(ts) < 60000
    assert np.all(np.diff(ts.t_s) > 0)


@pytest.mark.parametrize("content", [b"", b"not an mcap file at all",
                                     b"\x89MCAP0\r\n" + b"\xff" * 40])
def test_corrupt_or_empty_files_raise_bag_format_error(tmp_path, content):
    p = tmp_path / "x.mcap"
    p.write_bytes(content)
    with pytest.raises(BagFormatError):
        read_topic(p, "/p")


def test_missing_topic_and_missing_bag(tmp_path):
    make_bag(tmp_path / "b", n=10)
    with pytest.raises(BagFormatError, match="no topic /nope"):
        read_topic(tmp_path / "b", "/nope")
    with pytest.raises(BagFormatError, match="no bag"):
        read_topic(tmp_path / "missing", "/p")
    with pytest.raises(BagFormatError, match="already exists"):
        BagWriter(tmp_path / "b")


def test_shipped_schemas_match_jazzy_definitions():
    ts = get_typestore(Stores.ROS2_JAZZY)
    for t in (POSE, IMU, "geometry_msgs/msg/TwistStamped", "geometry_msgs/msg/AccelStamped",
              "diagnostic_msgs/msg/DiagnosticArray"):
        assert schema_text(t) == ts.generate_msgdef(t, ros_version=2)[0]


def test_reading_once_reads_the_files_once_and_keeps_nothing_after(tmp_path, monkeypatch):
    """Inside ``reading_once(also=...)`` the first read of a bag takes its topics and
    ``also``; reads of topics among those come from it, the same payloads a fresh read
    gives; a topic outside them reads the files again (with all of them); another bag's read
    replaces it; after the block, every read is a fresh one."""
    from stewart_emulator.io import bag

    stamps, _, _ = make_bag(tmp_path / "b")
    scans = []
    real = bag._read_mcap_files
    monkeypatch.setattr(bag, "_read_mcap_files",
                        lambda src, wanted: scans.append(wanted) or real(src, wanted))
    fresh = bag.read_raw(tmp_path / "b", ["/p", "/i"])
    assert len(scans) == 1
    with bag.reading_once(also=["/i"]):
        first = bag.read_checked(tmp_path / "b", ["/p"])
        assert set(first.raws) == {"/p"} and scans[-1] == {"/p", "/i"}
        again = bag.read_raw(tmp_path / "b", ["/i", "/p"])
        sub = bag.read_series(tmp_path / "b", ["/i"]).series["/i"]
        assert len(scans) == 2  # served from the first read
        for t in ("/p", "/i"):
            assert again[t].data == fresh[t].data and again[t].log_ns == fresh[t].log_ns
        assert len(sub) == len(stamps)
        bag.read_raw(tmp_path / "b", ["/p", "/missing"])  # not among them: read again
        assert len(scans) == 3 and scans[-1] == {"/p", "/i", "/missing"}
        bag.read_raw(tmp_path / "b", ["/missing"])
        assert len(scans) == 3
        make_bag(tmp_path / "c", n=50)  # another bag replaces it: one bag held at a time
        assert len(bag.read_raw(tmp_path / "c", ["/p"])["/p"].data) == 50
        bag.read_raw(tmp_path / "c", ["/i"])
        bag.read_raw(tmp_path / "b", ["/p"])
        assert len(scans) == 5 and scans[-1] == {"/p", "/i"}
    bag.read_raw(tmp_path / "b", ["/p"])
    assert len(scans) == 6 and scans[-1] == {"/p"}
